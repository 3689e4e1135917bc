// See walker.hpp. Every expression follows WalkingController.stretch, PreviewTrack (sample,
// advance, _start, evaluate), PreviewController.step_along, Gait.desired_feet and
// WalkingController._solve_ik / _extrapolate in order.
#include "walker.hpp"

#include "heading.hpp"

#include <algorithm>
#include <stdexcept>

namespace dbfc {

namespace {

// PreviewTrack.sample into rows [from, to) of out: C(t) inside the current sample, held at its end.
void sample_rows(const StretchPreview& p, const std::vector<double>& times, int from, int to, double com_z,
                 TrackingNominal& out) {
  for (int i = from; i < to; ++i) {
    const double tau = std::min(std::max(times[i] - p.t, 0.0), p.dt);
    double row[6];
    preview::constant_jerk(p.X, p.u, &tau, 1, row);
    const size_t r = 3 * static_cast<size_t>(i);
    out.com[r] = row[0], out.com[r + 1] = row[1], out.com[r + 2] = com_z;
    out.com_velocity[r] = row[2], out.com_velocity[r + 1] = row[3], out.com_velocity[r + 2] = 0.0;
    out.com_acceleration[r] = row[4], out.com_acceleration[r + 1] = row[5], out.com_acceleration[r + 2] = 0.0;
  }
}

// WalkingController._extrapolate into rows [from, to): q_des = q_des(t_IK) + q̇_des (t - t_IK).
void extrapolate_rows(const StretchIK& ik, const std::vector<double>& times, int from, int to, TrackingNominal& out) {
  const Eigen::Index na = ik.joint_positions.size();
  for (int i = from; i < to; ++i) {
    const double dt = times[i] - ik.time;
    for (Eigen::Index j = 0; j < na; ++j) {
      out.joint_targets[static_cast<size_t>(i * na + j)] = ik.joint_positions[j] + ik.joint_velocities[j] * dt;
      out.joint_velocity_targets[static_cast<size_t>(i * na + j)] = ik.joint_velocities[j];
    }
  }
}

}  // namespace

void walker_stretch(const std::vector<double>& times, double com_z, double slack, double touchdown_speed,
                    const preview::Gains& gains, const std::vector<double>& plan_times,
                    const std::vector<double>& plan_points, StretchPreview& preview, WholeBodyIK& engine,
                    StretchIK& ik, const StretchFeet& feet, TrackingNominal& out) {
  const int k = static_cast<int>(times.size());
  const int na = engine.nv() - 6;
  const int m = static_cast<int>(plan_times.size());
  if (m < 1 || plan_points.size() != 2 * plan_times.size()) throw std::invalid_argument("the plan needs breakpoints");
  const bool held_ok = ik.joint_positions.size() == na && ik.joint_velocities.size() == na;
  if (ik.q.size() != engine.nq() || (ik.solved && !held_ok))
    throw std::invalid_argument("the IK state does not match its model");
  out.rows = k;
  out.com.assign(3 * static_cast<size_t>(k), 0.0);
  out.com_velocity.assign(3 * static_cast<size_t>(k), 0.0);
  out.com_acceleration.assign(3 * static_cast<size_t>(k), 0.0);
  out.joint_targets.assign(static_cast<size_t>(k * na), 0.0);
  out.joint_velocity_targets.assign(static_cast<size_t>(k * na), 0.0);
  std::vector<double> swing_rows;
  if (feet.swing >= 0) {
    swing_rows.resize(12 * static_cast<size_t>(k));
    swing::sample(feet.trajectory, feet.starts.data(), feet.deltas.data(), static_cast<int>(feet.starts.size()),
                  feet.touchdown_time, touchdown_speed, times.data(), k, swing_rows.data());
    out.swing_position.resize(3 * static_cast<size_t>(k));
    out.swing_velocity.resize(3 * static_cast<size_t>(k));
    out.swing_acceleration.resize(3 * static_cast<size_t>(k));
    out.swing_rotation.resize(9 * static_cast<size_t>(k));
    out.swing_yaw_rate.resize(static_cast<size_t>(k));
    out.swing_yaw_acceleration.resize(static_cast<size_t>(k));
    for (int i = 0; i < k; ++i) {
      const double* row = &swing_rows[12 * static_cast<size_t>(i)];
      std::copy(row, row + 3, &out.swing_position[3 * static_cast<size_t>(i)]);
      std::copy(row + 3, row + 6, &out.swing_velocity[3 * static_cast<size_t>(i)]);
      std::copy(row + 6, row + 9, &out.swing_acceleration[3 * static_cast<size_t>(i)]);
      const Matrix3 R = yaw_rotation(row[9]);
      for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) out.swing_rotation[9 * static_cast<size_t>(i) + 3 * a + b] = R(a, b);
      out.swing_yaw_rate[i] = row[10];
      out.swing_yaw_acceleration[i] = row[11];
    }
  }
  int sampled = 0, held = 0;
  for (int i = 0; i < k; ++i) {
    const double t = times[i];
    if (t >= preview.t + preview.dt - slack) {  // PreviewTrack.sample_due, then advance
      sample_rows(preview, times, sampled, i, com_z, out);
      while (t >= preview.t + preview.dt - slack) {  // _start(_t + dt): X_k, then the step's jerk u_k
        preview.t = preview.t + preview.dt;
        std::copy(preview.controller_X, preview.controller_X + 6, preview.X);
        preview::step(gains, plan_times.data(), plan_points.data(), m, preview.t, preview.dt, preview.controller_X,
                      preview.controller_X_prev, preview.controller_jerk);
        std::copy(preview.controller_jerk, preview.controller_jerk + 2, preview.u);
      }
      sampled = i;
    }
    if (!ik.solved || t - ik.time >= ik.period - slack) {  // _ik_due: after the preview, C(t) is this sample's
      if (ik.solved) extrapolate_rows(ik, times, held, i, out);
      double c[6];
      const double tau = std::min(std::max(t - preview.t, 0.0), preview.dt);
      preview::constant_jerk(preview.X, preview.u, &tau, 1, c);
      Vector3 position[2], velocity[2];
      double yaw[2];
      for (int side = 0; side < 2; ++side) {
        position[side] = Eigen::Map<const Vector3>(feet.position[side]);
        velocity[side].setZero();
        yaw[side] = feet.yaw[side];
      }
      if (feet.swing >= 0) {
        const double* row = &swing_rows[12 * static_cast<size_t>(i)];
        position[feet.swing] = Eigen::Map<const Vector3>(row);
        velocity[feet.swing] = Eigen::Map<const Vector3>(row + 3);
        yaw[feet.swing] = row[9];
      }
      engine.solve_level(ik.q, Vector3(c[0], c[1], com_z), Vector3(c[2], c[3], 0.0), position[0], position[1],
                         velocity[0], velocity[1], yaw[0], yaw[1], mean_angle(yaw[0], yaw[1]), ik.last);
      ik.q = ik.last.q;
      ik.joint_positions = ik.last.q.tail(na);
      ik.joint_velocities = ik.last.v.tail(na);
      ik.time = t;
      ik.solved = true;
      ++ik.solves;
      held = i;
    }
  }
  sample_rows(preview, times, sampled, k, com_z, out);
  extrapolate_rows(ik, times, held, k, out);
}

}  // namespace dbfc
