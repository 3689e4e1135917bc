// The walker's command over a stretch of physics steps, evaluated in C++ at each DBFC step of
// run_closed_loop: the state feedback of dbfc_gym.walking.walker.WalkingController.command on
// references the walker samples in Python for the stretch (they depend on time only there, not
// on the state): eq (34) and L̇ = -K L, the torso posture torque of eq (26), the swing foot's
// acceleration of eq (35) with its task-space PD, the IK joint targets of eq (25) and the
// weight-transfer bounds on F_z.
#pragma once

#include "controller.hpp"

#include <vector>

namespace dbfc {

// M_torso of eq (26), dbfc_gym.laws.feedback.torso_posture_pd: K_p log(R_des Rᵀ) - K_d ω [N·m] for
// the torso's world rotation R and angular velocity ω [rad/s] (kp [N·m/rad], kd [N·m·s/rad]).
Vector3 torso_posture_pd(const Matrix3& rotation, const Vector3& angular_velocity, const Matrix3& target, double kp,
                         double kd);
// cmd's one task wrench: eq (26) for the robot model's `frame` toward `target`, at the frame's
// origin, written as [0; M_torso] into `wrench` (frame and wrench must outlive the solve).
void set_torso_task(const RobotModel& robot, const int64_t& frame, const Matrix3& target, double kp, double kd,
                    Vector6& wrench, StepCommand& cmd);

class WalkerStretch;

struct TrackingNominal {
  // Rows: one per DBFC step of the stretch, in order.
  int rows = 0;
  // Where the rows are written as the loop reaches them (the walker's stretch, walker.hpp): its
  // DBFC steps' times (rows) and every physics step's time (the loop's n), for its adaptations.
  WalkerStretch* live = nullptr;
  std::vector<double> times, step_times;
  // C̈_des, L̇_des: the law plus the command's (residual) or the command's alone.
  bool residual = false;
  std::vector<double> com, com_velocity, com_acceleration;  // C(t), Ċ(t), C̈(t): rows x 3
  Vector3 com_kp = Vector3::Zero(), com_kd = Vector3::Zero();  // eq (34) [1/s², 1/s]
  double angular_gain = 0.0;                                   // K [1/s]
  // Eq (26) on torso_frame (< 0: no torso task), toward torso_target; kp [N·m/rad], kd [N·m·s/rad].
  int64_t torso_frame = -1;
  Matrix3 torso_target = Matrix3::Identity();
  double torso_kp = 0.0, torso_kd = 0.0;
  // Eq (35) for the swinging contact swing_contact (< 0: none), whose sole is swing_frame.
  int64_t swing_contact = -1;
  int swing_frame = -1;
  std::vector<double> swing_position, swing_velocity, swing_acceleration;  // rows x 3
  std::vector<double> swing_rotation;                                      // rows x 9, row-major
  std::vector<double> swing_yaw_rate, swing_yaw_acceleration;              // rows
  double swing_kp = 0.0, swing_kd = 0.0, swing_rot_kp = 0.0, swing_rot_kd = 0.0;
  std::vector<double> joint_targets, joint_velocity_targets;  // rows x na
  std::vector<double> force_limits;                           // rows x supports, NaN = none

  // Check the sizes against the controller, its model and the command's supports.
  void validate(const Controller& controller, int n_contacts) const;

  // Fill command's fields for row (acceleration, rate: the command's C̈_des and L̇_des), pointing
  // into this object and the buffers (kept alive by the caller until the solve is done).
  struct Buffers {
    Vector3 acceleration, rate;
    Vector6 torso_wrench, swing_acceleration;
    std::vector<int64_t> limit_contacts;
    std::vector<double> limits;
  };
  void apply(int row, const RobotModel& robot, const double* acceleration, const double* rate, StepCommand& cmd,
             Buffers& buffers) const;
};

}  // namespace dbfc
