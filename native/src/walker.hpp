// The walker's references over a stretch of physics steps (dbfc_gym.walking.walker.WalkingController
// .stretch), compiled: C(t) of the preview controller's samples (stepping it where a sample starts
// inside the stretch), the swing sole's trajectory, q_des and q̇_des of the IK (solving it where it
// falls due, extrapolated in between), written as the rows of a TrackingNominal, row by row as the
// closed loop reaches each DBFC step; and the capture-point adaptations of the swing target that
// fall due inside the stretch (Gait.adapt at the physics steps WalkingController.advance would take
// them), which move the swing's rows and the plan's ZMP reference for the rows after them. The same
// operations in the same order as the Python reference, so the same rows bit for bit; the preview
// controller's and the IK's states and the adaptations come back for the walker to keep.
#pragma once

#include "closed_loop.hpp"
#include "ik.hpp"
#include "preview.hpp"
#include "swing.hpp"
#include "tracking.hpp"

#include <utility>
#include <vector>

namespace dbfc {

// The walker's IK: the held solution (solved: one is held; its time [s], q and q_des, q̇_des) and
// its period [s]; solves counts the IK solves of the stretch, last holds the latest.
struct StretchIK {
  bool solved = false;
  double time = 0.0, period = 0.0;
  Eigen::VectorXd q, joint_positions, joint_velocities;
  int solves = 0;
  IKResult last;
};

// Gait.desired_feet: the placed feet (left, right: sole position [m] and yaw [rad]) and the swing
// (side 0 left, 1 right, -1 none: its trajectory and retargeting corrections, as swing::sample).
struct StretchFeet {
  double position[2][3] = {{0}}, yaw[2] = {0};
  int swing = -1;
  swing::Trajectory trajectory{};
  std::vector<double> starts, deltas;
  double touchdown_time = 0.0;
};

// Gait.adapt_due / Gait.adapt with FootstepPlanner.placement_shift and StepLimits.clamp on the plan
// made at touchdown (Gait._unadapted_plan), and the shifted plan's ZMP breakpoints
// (FootstepPlan._breakpoints, whose times a shift leaves as they are): the plan's stance foot (x, y,
// yaw), its steps (x, y; the first is the swing's target), its ZMP start and whether it stops. The
// state: the last adaptation's time and the swing's target; each adaptation is recorded.
struct StretchAdaptation {
  double gain = 0.0, until = 0.0, period = 0.0, omega = 0.0;  // adapt_gain, adapt_until, preview_dt, ω
  double max_forward = 0.0, max_backward = 0.0, min_width = 0.0, max_width = 0.0;
  double side_sign = 1.0;  // lateral_sign of the swinging side
  double stance[3] = {0.0, 0.0, 0.0};
  std::vector<double> steps;  // n x 2
  double zmp_start[2] = {0.0, 0.0};
  bool stop = false;
  double adapt_time = 0.0, target[2] = {0.0, 0.0};
  struct Record {
    double t;
    double shift[2];
    bool retargeted;
  };
  std::vector<Record> records;
};

// The touchdown search (Gait.touchdown_found with the plant's contact flags, envs.walk.WalkEnv
// ._after_physics_step): past the planned touchdown, the swing foot (its MjModel body) is down when
// its normal force (MjData.cfrc_ext's F_z less a push's, after mj_rnePostConstraint) exceeds
// threshold [N], or the search (search [s], 0: none) is over.
struct StretchTouchdown {
  int foot_body = -1;
  double search = 0.0, threshold = 0.0;
};

class WalkerStretch {
 public:
  // slack: CLOCK_SLACK [s]; the plan's ZMP breakpoints (times m, points m x 2 row-major). engine
  // and gains must outlive this object.
  WalkerStretch(double com_z, double slack, double touchdown_speed, const preview::Gains& gains,
                std::vector<double> plan_times, std::vector<double> plan_points, preview::Track preview,
                WholeBodyIK& engine, StretchIK ik, StretchFeet feet);

  // Adapt the swing target inside the stretch (without: the plan and the swing stay as they are).
  void set_adaptation(StretchAdaptation adaptation);

  // Row r of out at time t (rows in order): the preview samples due by t, C(t), the swing row, the
  // IK where due, q_des extrapolated. out must have its rows allocated.
  void row(int r, double t, TrackingNominal& out);

  // Watch for the swing's touchdown (without: the stretch holds no touchdown).
  void set_touchdown(StretchTouchdown touchdown);

  // The walker's step at the physics step at time t (previous: the one before), MjData as that
  // step left it (WalkEnv._after_physics_step, WalkingController.advance): once the touchdown is
  // due, its search (the model updated from MjData, as the walker does then), then the
  // adaptation where it falls due, on the robot model as last updated. False where the touchdown
  // is found: the loop stops and the walker takes it.
  bool walker_step(double t, double previous, MujocoLink& link, RobotModel& robot);

  // A double-support stretch that ends before the lift-off at lift_off [s] (Gait.next_event_time):
  // its boundary can go on (without: the stretch ends at its loop's last step).
  void set_lift_off(double lift_off);

  // The walker's step at time t after the stretch's last physics step, taken here with its preview
  // samples in single support, unless the touchdown is found then, and in double support (set_lift_off),
  // unless the lift-off falls due then: the walker's own step at t finds nothing left to do and the
  // stretch can go on in the next loop (continued).
  void boundary(double t, double previous, MujocoLink& link, RobotModel& robot);
  bool continued() const { return continued_; }

  // Allocate out's rows for k DBFC steps.
  void allocate(int k, TrackingNominal& out) const;

  const preview::Track& preview() const { return preview_; }
  const StretchIK& ik() const { return ik_; }
  const StretchFeet& feet() const { return feet_; }
  const StretchAdaptation& adaptation() const { return adapt_; }
  // The adaptations recorded since the last call, forgotten here.
  std::vector<StretchAdaptation::Record> take_records() { return std::exchange(adapt_.records, {}); }

 private:
  void start_samples(double t);  // PreviewTrack.advance(t): every sample that starts by t
  bool touchdown_found(double t, MujocoLink& link) const;
  void adapt(double t, const RobotModel& robot);
  void shift_plan(double dx, double dy);

  double com_z_, slack_, touchdown_speed_;
  const preview::Gains* gains_;
  std::vector<double> plan_times_, plan_points_;
  preview::Track preview_;
  WholeBodyIK* engine_;
  StretchIK ik_;
  StretchFeet feet_;
  bool adapts_ = false, watches_ = false, lifts_ = false, continued_ = false;
  double lift_off_ = 0.0;
  StretchAdaptation adapt_;
  StretchTouchdown touchdown_;
  double swing_row_[12] = {0};
};

}  // namespace dbfc
