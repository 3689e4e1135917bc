// See walker.hpp. Every expression follows WalkingController.stretch, PreviewTrack (sample,
// advance, _start, evaluate), PreviewController.step_along, Gait.desired_feet, Gait.adapt_due,
// Gait.adapt, FootstepPlanner.placement_shift, StepLimits.clamp, RetargetableSwing.retarget,
// FootstepPlan._breakpoints and WalkingController._solve_ik / _extrapolate in order.
#include "walker.hpp"

#include "heading.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace dbfc {

WalkerStretch::WalkerStretch(double com_z, double slack, double touchdown_speed, const preview::Gains& gains,
                             std::vector<double> plan_times, std::vector<double> plan_points, preview::Track preview,
                             WholeBodyIK& engine, StretchIK ik, StretchFeet feet)
    : com_z_(com_z), slack_(slack), touchdown_speed_(touchdown_speed), gains_(&gains),
      plan_times_(std::move(plan_times)), plan_points_(std::move(plan_points)), preview_(preview), engine_(&engine),
      ik_(std::move(ik)), feet_(std::move(feet)) {
  if (plan_times_.empty() || plan_points_.size() != 2 * plan_times_.size())
    throw std::invalid_argument("the plan needs breakpoints");
  const int na = engine.nv() - 6;
  const bool held_ok = ik_.joint_positions.size() == na && ik_.joint_velocities.size() == na;
  if (ik_.q.size() != engine.nq() || (ik_.solved && !held_ok))
    throw std::invalid_argument("the IK state does not match its model");
}

void WalkerStretch::set_adaptation(StretchAdaptation adaptation) {
  if (feet_.swing < 0) throw std::invalid_argument("an adaptation needs a swing");
  if (adaptation.steps.size() < 2 || adaptation.steps.size() % 2 != 0)
    throw std::invalid_argument("the adaptation's plan needs its steps (n x 2)");
  if (2 * (1 + adaptation.steps.size() / 2) != plan_times_.size())
    throw std::invalid_argument("the adaptation's plan does not match the breakpoints");
  if (!(adaptation.omega > 0.0) || !std::isfinite(adaptation.omega) || !std::isfinite(adaptation.gain))
    throw std::invalid_argument("the adaptation needs a finite gain and omega > 0");
  adapt_ = std::move(adaptation);
  adapts_ = true;
}

void WalkerStretch::set_touchdown(StretchTouchdown touchdown) {
  if (feet_.swing < 0) throw std::invalid_argument("a touchdown needs a swing");
  if (touchdown.foot_body < 0 || !(touchdown.search >= 0.0)) throw std::invalid_argument("bad touchdown search");
  touchdown_ = touchdown;
  watches_ = true;
}

bool WalkerStretch::touchdown_found(double t, MujocoLink& link) const {
  // Gait.touchdown_found, once due.
  if (touchdown_.search == 0.0 || t >= feet_.touchdown_time + touchdown_.search) return true;
  if (link.rne_post == nullptr || link.cfrc_ext == nullptr || link.xfrc_applied == nullptr ||
      touchdown_.foot_body >= link.nbody)
    throw std::invalid_argument("the touchdown search reads the feet's loads: the link needs mj_rnePostConstraint");
  link.rne_post(link.model, link.data);  // Plant.foot_normal_forces
  return foot_normal_force(link, touchdown_.foot_body) > touchdown_.threshold;
}

bool WalkerStretch::walker_step(double t, double previous, MujocoLink& link, RobotModel& robot) {
  if (watches_ && t >= feet_.touchdown_time - slack_) {  // Gait.event_due in single support
    if (touchdown_found(t, link)) return false;
    robot.update_from_mujoco(link.qpos, link.qvel, false);  // update_model(): the COM an adaptation reads
  }
  if (!adapts_) return true;
  // Gait.adapt_due (single support with its swing is the stretch's phase).
  const StretchAdaptation& a = adapt_;
  if (a.gain <= 0.0 || t - feet_.trajectory.start_time > a.until * feet_.trajectory.duration) return true;
  if (!(t - a.adapt_time >= a.period - slack_)) return true;
  start_samples(previous);  // WalkingController.advance(previous=): before t's adaptation
  adapt(t, robot);
  return true;
}

void WalkerStretch::set_lift_off(double lift_off) {
  if (feet_.swing >= 0) throw std::invalid_argument("a lift-off ends a double support: the stretch has a swing");
  if (!std::isfinite(lift_off)) throw std::invalid_argument("the lift-off time must be finite");
  lift_off_ = lift_off;
  lifts_ = true;
}

void WalkerStretch::boundary(double t, double previous, MujocoLink& link, RobotModel& robot) {
  if (lifts_)
    continued_ = !(t >= lift_off_ - slack_);  // Gait.event_due in double support: no adaptation there
  else
    continued_ = watches_ && walker_step(t, previous, link, robot);
  if (continued_) start_samples(t);
}

void WalkerStretch::allocate(int k, TrackingNominal& out) const {
  const size_t rows = static_cast<size_t>(k), na = static_cast<size_t>(engine_->nv() - 6);
  out.rows = k;
  out.com.assign(3 * rows, 0.0);
  out.com_velocity.assign(3 * rows, 0.0);
  out.com_acceleration.assign(3 * rows, 0.0);
  out.joint_targets.assign(rows * na, 0.0);
  out.joint_velocity_targets.assign(rows * na, 0.0);
  if (feet_.swing >= 0) {
    out.swing_position.assign(3 * rows, 0.0);
    out.swing_velocity.assign(3 * rows, 0.0);
    out.swing_acceleration.assign(3 * rows, 0.0);
    out.swing_rotation.assign(9 * rows, 0.0);
    out.swing_yaw_rate.assign(rows, 0.0);
    out.swing_yaw_acceleration.assign(rows, 0.0);
  }
}

void WalkerStretch::start_samples(double t) {
  preview::advance(*gains_, plan_times_.data(), plan_points_.data(), static_cast<int>(plan_times_.size()), slack_, t,
                   preview_);
}

void WalkerStretch::row(int r, double t, TrackingNominal& out) {
  if (r < 0 || r >= out.rows) throw std::invalid_argument("stretch row out of range");
  start_samples(t);
  // PreviewTrack.sample: C(t) inside the current sample, held at its end.
  double c[6];
  const double tau = std::min(std::max(t - preview_.t, 0.0), preview_.dt);
  preview::constant_jerk(preview_.X, preview_.u, &tau, 1, c);
  const size_t r3 = 3 * static_cast<size_t>(r);
  out.com[r3] = c[0], out.com[r3 + 1] = c[1], out.com[r3 + 2] = com_z_;
  out.com_velocity[r3] = c[2], out.com_velocity[r3 + 1] = c[3], out.com_velocity[r3 + 2] = 0.0;
  out.com_acceleration[r3] = c[4], out.com_acceleration[r3 + 1] = c[5], out.com_acceleration[r3 + 2] = 0.0;
  if (feet_.swing >= 0) {
    const double* row = swing_row_;
    swing::sample(feet_.trajectory, feet_.starts.data(), feet_.deltas.data(), static_cast<int>(feet_.starts.size()),
                  feet_.touchdown_time, touchdown_speed_, &t, 1, swing_row_);
    std::copy(row, row + 3, &out.swing_position[r3]);
    std::copy(row + 3, row + 6, &out.swing_velocity[r3]);
    std::copy(row + 6, row + 9, &out.swing_acceleration[r3]);
    const Matrix3 R = yaw_rotation(row[9]);
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) out.swing_rotation[9 * static_cast<size_t>(r) + 3 * a + b] = R(a, b);
    out.swing_yaw_rate[r] = row[10];
    out.swing_yaw_acceleration[r] = row[11];
  }
  const int na = engine_->nv() - 6;
  if (!ik_.solved || t - ik_.time >= ik_.period - slack_) {  // _ik_due: after the preview, C(t) is this sample's
    Vector3 position[2], velocity[2];
    double yaw[2];
    for (int side = 0; side < 2; ++side) {
      position[side] = Eigen::Map<const Vector3>(feet_.position[side]);
      velocity[side].setZero();
      yaw[side] = feet_.yaw[side];
    }
    if (feet_.swing >= 0) {
      position[feet_.swing] = Eigen::Map<const Vector3>(swing_row_);
      velocity[feet_.swing] = Eigen::Map<const Vector3>(swing_row_ + 3);
      yaw[feet_.swing] = swing_row_[9];
    }
    engine_->solve_level(ik_.q, Vector3(c[0], c[1], com_z_), Vector3(c[2], c[3], 0.0), position[0], position[1],
                         velocity[0], velocity[1], yaw[0], yaw[1], mean_angle(yaw[0], yaw[1]), ik_.last);
    ik_.q = ik_.last.q;
    ik_.joint_positions = ik_.last.q.tail(na);
    ik_.joint_velocities = ik_.last.v.tail(na);
    ik_.time = t;
    ik_.solved = true;
    ++ik_.solves;
  }
  // WalkingController._extrapolate: q_des = q_des(t_IK) + q̇_des (t - t_IK).
  const double dt = t - ik_.time;
  for (int j = 0; j < na; ++j) {
    out.joint_targets[static_cast<size_t>(r * na + j)] = ik_.joint_positions[j] + ik_.joint_velocities[j] * dt;
    out.joint_velocity_targets[static_cast<size_t>(r * na + j)] = ik_.joint_velocities[j];
  }
}

void WalkerStretch::adapt(double t, const RobotModel& robot) {
  StretchAdaptation& a = adapt_;
  // The planned ξ from C(t), Ċ(t) (reference_com: the current sample), the measured from the model.
  double c[6];
  const double tau = std::min(std::max(t - preview_.t, 0.0), preview_.dt);
  preview::constant_jerk(preview_.X, preview_.u, &tau, 1, c);
  const double planned[2] = {c[0] + c[2] / a.omega, c[1] + c[3] / a.omega};
  const Vector3& com = robot.com();
  const Vector3& velocity = robot.com_velocity();
  const double measured[2] = {com[0] + velocity[0] / a.omega, com[1] + velocity[1] / a.omega};
  for (double v : {planned[0], planned[1], measured[0], measured[1]})
    if (!std::isfinite(v)) throw std::invalid_argument("capture points must be finite (x, y) vectors");
  a.adapt_time = t;
  // placement_shift: Δ = gain (ξ - ξ_plan) e^{ω Δt}, the moved first step clamped around the stance.
  const double time_left = std::max(feet_.touchdown_time - t, 0.0);
  double growth = 1.0;
  if (time_left != 0.0) growth = std::exp(a.omega * std::max(time_left, 0.0));
  const double scale = a.gain * growth;
  const double first[2] = {a.steps[0], a.steps[1]};
  const double px = first[0] + scale * (measured[0] - planned[0]), py = first[1] + scale * (measured[1] - planned[1]);
  const double cy = std::cos(a.stance[2]), sy = std::sin(a.stance[2]);
  const double dx = px - a.stance[0], dy = py - a.stance[1];
  const double forward = std::min(std::max(cy * dx + sy * dy, -a.max_backward), a.max_forward);
  const double lateral = a.side_sign * std::min(std::max(a.side_sign * (cy * dy - sy * dx), a.min_width), a.max_width);
  const double moved[2] = {a.stance[0] + (cy * forward - sy * lateral), a.stance[1] + (sy * forward + cy * lateral)};
  const double shift[2] = {moved[0] - first[0], moved[1] - first[1]};
  const double target[2] = {first[0] + shift[0], first[1] + shift[1]};
  const double ex = target[0] - a.target[0], ey = target[1] - a.target[1];
  StretchAdaptation::Record record{t, {shift[0], shift[1]}, false};
  if (std::sqrt(ex * ex + ey * ey) > 2e-3) {
    // RetargetableSwing.retarget(t, target), then the plan shifted.
    if (feet_.touchdown_time - t > 1e-3 && (ex != 0.0 || ey != 0.0)) {
      feet_.starts.push_back(t);
      feet_.deltas.push_back(ex);
      feet_.deltas.push_back(ey);
      a.target[0] += ex;
      a.target[1] += ey;
    }
    shift_plan(shift[0], shift[1]);
    record.retargeted = true;
  }
  a.records.push_back(record);
}

void WalkerStretch::shift_plan(double dx, double dy) {
  // FootstepPlan._breakpoints of the plan with its steps moved by (dx, dy): the ZMP at zmp_start,
  // then at each support (the stance foot, the steps) after its double support, held before it;
  // a stopping plan ends between its last two footsteps.
  const StretchAdaptation& a = adapt_;
  const size_t n = a.steps.size() / 2;
  std::vector<double> supports(2 * (n + 1));
  supports[0] = a.stance[0], supports[1] = a.stance[1];
  for (size_t j = 0; j < n; ++j) {
    supports[2 * (j + 1)] = a.steps[2 * j] + dx;
    supports[2 * (j + 1) + 1] = a.steps[2 * j + 1] + dy;
  }
  std::vector<double>& points = plan_points_;
  points[0] = a.zmp_start[0], points[1] = a.zmp_start[1];
  size_t k = 1;
  for (size_t i = 0; i <= n; ++i) {
    double target[2] = {supports[2 * i], supports[2 * i + 1]};
    if (i == n && a.stop && n + 1 >= 2)
      for (int c = 0; c < 2; ++c) target[c] = 0.5 * (supports[2 * n + c] + supports[2 * (n - 1) + c]);
    if (i > 0) {
      points[2 * k] = points[2 * (k - 1)], points[2 * k + 1] = points[2 * (k - 1) + 1];
      ++k;
    }
    points[2 * k] = target[0], points[2 * k + 1] = target[1];
    ++k;
  }
}

}  // namespace dbfc
