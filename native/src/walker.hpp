// The walker's references over a stretch of physics steps (dbfc_gym.walking.walker.WalkingController
// .stretch), compiled: C(t) of the preview controller's samples (stepping it where a sample starts
// inside the stretch), the swing sole's trajectory, q_des and q̇_des of the IK (solving it where it
// falls due, extrapolated in between), written as the rows of a TrackingNominal. The same
// operations in the same order as the Python reference, so the same rows bit for bit; the preview
// controller's and the IK's states come back for the walker to keep.
#pragma once

#include "ik.hpp"
#include "preview.hpp"
#include "swing.hpp"
#include "tracking.hpp"

#include <vector>

namespace dbfc {

// PreviewTrack: the current sample (start time t [s], state X 3 x 2 row-major, jerk u) and its
// PreviewController's state (X, X_prev, jerk), updated as the stretch starts samples.
struct StretchPreview {
  double t = 0.0, dt = 0.0;
  double X[6] = {0}, u[2] = {0};
  double controller_X[6] = {0}, controller_X_prev[6] = {0}, controller_jerk[2] = {0};
};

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

// Fill out's rows at `times` (ascending, one stretch): com (at height com_z), com_velocity,
// com_acceleration, the swing rows (when feet.swing >= 0), joint targets; preview and ik advance.
// slack: CLOCK_SLACK [s]; the plan's ZMP breakpoints (times m, points m x 2 row-major).
void walker_stretch(const std::vector<double>& times, double com_z, double slack, double touchdown_speed,
                    const preview::Gains& gains, const std::vector<double>& plan_times,
                    const std::vector<double>& plan_points, StretchPreview& preview, WholeBodyIK& engine,
                    StretchIK& ik, const StretchFeet& feet, TrackingNominal& out);

}  // namespace dbfc
