// Recover-v0's command while its stepper stands, evaluated in C++ at each DBFC step of
// run_closed_loop: envs.recover.RecoverEnv.nominal_values (the capture-point law on both soles),
// _nominal_task_values (the capture-point stepping trigger and its target) and _torso_task (the
// posture torque of eq (26), upright at the feet's mean heading). The loop stops after the physics
// step that follows a DBFC step whose step_trigger is > 0: the env then requests the step in Python
// and runs the stepper's phases there. The same operations in the same order as the Python
// reference (plain double arithmetic, no FMA in this module), so the same trajectory bit for bit.
#pragma once

#include "capture_point.hpp"
#include "closed_loop.hpp"

#include <array>
#include <vector>

namespace dbfc {

struct RecoverNominal {
  // C̈_des, L̇_des and the step fields: the law's plus the command's (residual), or the command's.
  bool residual = false;
  std::vector<int> soles;                           // controller frames of the two feet (RobotSpec.feet order)
  std::vector<std::array<double, 2>> half_extents;  // the soles' half extents, shrunk by the COP margin [m]
  std::vector<int> foot_bodies;                     // the feet's MjModel bodies (their cfrc_ext rows)
  double com_height = 0.0;                          // z_des and the LIPM's z₀ [m]
  double gravity = 0.0;                             // |g| [m/s²]
  CapturePointGains gains{};
  double horizon = 0.0;         // trigger to touchdown of a step started now [s]
  double trigger_margin = 0.0;  // [m]
  double step_margin = 0.0;     // [m]
  double step_time = 0.0;       // the scripted step's swing time [s]
  double contact_force = 0.0;   // F_z above which a foot is loaded [N]
  double lifted = 0.0;          // sole height above the lowest beyond which a foot is off the ground [m]
  int64_t torso_frame = -1;     // eq (26) on this frame
  double torso_kp = 0.0, torso_kd = 0.0;
  double step_trigger = 0.0, step_target[2] = {0.0, 0.0}, step_duration = 0.0;  // the command's step fields

  // What the last DBFC step executed (RecoverEnv's command values), read back after the loop.
  struct Values {
    Vector3 com_acceleration = Vector3::Zero(), angular_momentum_rate = Vector3::Zero();
    double step_trigger = -1.0, step_target[2] = {0.0, 0.0}, step_duration = 0.0;
  } values;

  // Check the frames, bodies and sizes against the controller and the link.
  void validate(const Controller& controller, const MujocoLink& link) const;
  // The feet's loads (foot_normal_force after mj_rnePostConstraint) that the residual's trigger
  // reads, at the link's state: read before the DBFC step, so that it touches nothing of MjData
  // but qpos and qvel (overlap.hpp).
  void read_loads(MujocoLink& link);
  // Fill command's C̈_des, L̇_des and torso task at the robot's state (acceleration, rate: the
  // command's; the loads of read_loads at this state), into values and wrench (kept alive by the
  // caller until the solve is done).
  void apply(const RobotModel& robot, const double* acceleration, const double* rate, StepCommand& cmd,
             Vector6& wrench);

 private:
  double loads_[2] = {0.0, 0.0};
};

}  // namespace dbfc
