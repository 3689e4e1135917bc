// See tracking.hpp. The expressions follow dbfc_gym.laws.feedback.com_pd / torso_posture_pd /
// angular_momentum_damping and dbfc_gym.walking.swing.swing_foot_acceleration in order.
#include "tracking.hpp"

#include <pinocchio/spatial/explog.hpp>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace dbfc {

namespace {

const double kNaN = std::numeric_limits<double>::quiet_NaN();
const double kOrigin[3] = {kNaN, kNaN, kNaN};  // a task point of NaN: the frame's origin

void check_rows(const std::vector<double>& v, size_t rows, size_t width, const char* name) {
  if (v.size() != rows * width)
    throw std::invalid_argument(std::string("tracking ") + name + " must have " + std::to_string(width) +
                                " entries per row");
}

}  // namespace

Vector3 torso_posture_pd(const Matrix3& rotation, const Vector3& angular_velocity, const Matrix3& target, double kp,
                         double kd) {
  const Vector3 error = pinocchio::log3(Matrix3(target * rotation.transpose()));
  return kp * error - kd * angular_velocity;
}

void set_torso_task(const RobotModel& robot, const int64_t& frame, const Matrix3& target, double kp, double kd,
                    Vector6& wrench, StepCommand& cmd) {
  const int f = static_cast<int>(frame);
  wrench.head<3>().setZero();
  wrench.tail<3>() = torso_posture_pd(robot.frame_rotation(f), robot.frame_velocity(f).tail<3>(), target, kp, kd);
  cmd.task_frames = &frame;
  cmd.task_points = kOrigin;
  cmd.task_wrenches = wrench.data();
  cmd.n_tasks = 1;
}

void TrackingNominal::validate(const Controller& controller, int n_contacts) const {
  const RobotModel& robot = *controller.robot();
  const size_t r = static_cast<size_t>(rows), na = static_cast<size_t>(robot.na());
  if (rows < 0) throw std::invalid_argument("tracking rows must be >= 0");
  check_rows(com, r, 3, "com");
  check_rows(com_velocity, r, 3, "com_velocity");
  check_rows(com_acceleration, r, 3, "com_acceleration");
  check_rows(joint_targets, r, na, "joint_targets");
  check_rows(joint_velocity_targets, r, na, "joint_velocity_targets");
  check_rows(force_limits, r, static_cast<size_t>(n_contacts), "force_limits");
  if (torso_frame >= robot.nframes()) throw std::invalid_argument("tracking torso frame out of range");
  if (swing_contact >= 0) {
    if (swing_frame < 0 || swing_frame >= robot.nframes()) throw std::invalid_argument("tracking swing frame out of range");
    check_rows(swing_position, r, 3, "swing_position");
    check_rows(swing_velocity, r, 3, "swing_velocity");
    check_rows(swing_acceleration, r, 3, "swing_acceleration");
    check_rows(swing_rotation, r, 9, "swing_rotation");
    check_rows(swing_yaw_rate, r, 1, "swing_yaw_rate");
    check_rows(swing_yaw_acceleration, r, 1, "swing_yaw_acceleration");
  }
}

void TrackingNominal::apply(int row, const RobotModel& robot, const double* acceleration, const double* rate,
                            StepCommand& cmd, Buffers& b) const {
  const size_t i3 = 3 * static_cast<size_t>(row);
  const Eigen::Map<const Vector3> command_acceleration(acceleration), command_rate(rate);
  if (residual) {
    // com_pd: kp (C(t) - C), + C̈(t), + kd (Ċ(t) - Ċ); then nominal + residual.
    Vector3 law = com_kp.cwiseProduct(Eigen::Map<const Vector3>(&com[i3]) - robot.com());
    law = Eigen::Map<const Vector3>(&com_acceleration[i3]) + law;
    law = law + com_kd.cwiseProduct(Eigen::Map<const Vector3>(&com_velocity[i3]) - robot.com_velocity());
    b.acceleration = law + command_acceleration;
    b.rate = -angular_gain * robot.angular_momentum() + command_rate;
  } else {
    b.acceleration = command_acceleration;
    b.rate = command_rate;
  }
  cmd.com_acceleration = b.acceleration.data();
  cmd.angular_momentum_rate = b.rate.data();

  if (torso_frame >= 0) {
    set_torso_task(robot, torso_frame, torso_target, torso_kp, torso_kd, b.torso_wrench, cmd);
  } else {
    cmd.n_tasks = 0;
  }

  if (swing_contact >= 0) {
    const Vector6 twist = robot.frame_velocity(swing_frame);
    const Eigen::Map<const Vector3> position(&swing_position[i3]), velocity(&swing_velocity[i3]),
        acc(&swing_acceleration[i3]);
    b.swing_acceleration.head<3>() =
        acc + swing_kp * (position - robot.frame_position(swing_frame)) + swing_kd * (velocity - twist.head<3>());
    const Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> target(&swing_rotation[9 * static_cast<size_t>(row)]);
    const Vector3 rot_error = pinocchio::log3(Matrix3(target * robot.frame_rotation(swing_frame).transpose()));
    const Vector3 omega_des(0.0, 0.0, swing_yaw_rate[row]);
    b.swing_acceleration.tail<3>() = Vector3(0.0, 0.0, swing_yaw_acceleration[row]) + swing_rot_kp * rot_error +
                                     swing_rot_kd * (omega_des - twist.tail<3>());
    cmd.swing_contacts = &swing_contact;
    cmd.swing_accelerations = b.swing_acceleration.data();
    cmd.n_swing = 1;
  } else {
    cmd.n_swing = 0;
  }

  const size_t na = static_cast<size_t>(robot.na());
  cmd.joint_targets = joint_targets.data() + na * static_cast<size_t>(row);
  cmd.joint_velocity_targets = joint_velocity_targets.data() + na * static_cast<size_t>(row);

  b.limit_contacts.clear();
  b.limits.clear();
  const double* limits = force_limits.data() + static_cast<size_t>(cmd.n_contacts) * static_cast<size_t>(row);
  for (int c = 0; c < cmd.n_contacts; ++c)
    if (!std::isnan(limits[c])) {
      b.limit_contacts.push_back(cmd.contacts[c]);
      b.limits.push_back(limits[c]);
    }
  cmd.force_limit_contacts = b.limit_contacts.data();
  cmd.force_limits = b.limits.data();
  cmd.n_force_limits = static_cast<int>(b.limits.size());
}

}  // namespace dbfc
