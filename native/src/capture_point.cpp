// See capture_point.hpp.
#include "capture_point.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace dbfc {

CapturePointResult capture_point_law(const Vector3& com, const Vector3& com_velocity, const Vector3& angular_momentum,
                                     double mass, double gravity, const std::vector<geometry::Point>& polygon,
                                     double ground_height, const Vector3& com_target, const CapturePointGains& gains) {
  const Vector3& v = com_velocity;
  const Vector3& L = angular_momentum;
  const int k = static_cast<int>(polygon.size());
  const double* corners = polygon.empty() ? nullptr : polygon.data()->data();
  CapturePointResult out;
  const double height = std::max(com[2] - ground_height, 0.01);
  const double acc_z = gains.height_kp * (com_target[2] - com[2]) - gains.height_kd * v[2];
  const double g_eff = std::max(gravity + acc_z, 0.1 * gravity);
  const double omega = std::sqrt(g_eff / height);
  const geometry::Point xi{com[0] + v[0] / omega, com[1] + v[1] / omega};
  const geometry::Point cmp{xi[0] + gains.xi_gain * (xi[0] - com_target[0]),
                            xi[1] + gains.xi_gain * (xi[1] - com_target[1])};
  geometry::Point cop = geometry::closest_point(corners, k, cmp[0], cmp[1]);
  const double weight = mass * g_eff;
  const bool hip = !(std::abs(cop[0] - cmp[0]) <= 1e-9 && std::abs(cop[1] - cmp[1]) <= 1e-9);
  double rx, ry;  // L̇_xy = m g ẑ × (r - p)
  if (hip) {
    rx = weight * -(cmp[1] - cop[1]);
    ry = weight * (cmp[0] - cop[0]);
    const double size = std::sqrt(rx * rx + ry * ry);
    if (size > gains.hip_rate_limit) {
      const double scale = gains.hip_rate_limit / size;
      rx *= scale;
      ry *= scale;
    }
    if (rx * L[0] + ry * L[1] > 0.0) {
      const double fade = std::min(
          std::max(1.0 - std::sqrt(L[0] * L[0] + L[1] * L[1]) / gains.angular_momentum_limit, 0.0), 1.0);
      rx *= fade;
      ry *= fade;
    }
  } else {
    const double dx = -gains.angular_gain * L[0], dy = -gains.angular_gain * L[1];
    const geometry::Point wanted{cmp[0] + -dy / weight, cmp[1] + dx / weight};
    cop = geometry::closest_point(corners, k, wanted[0], wanted[1]);
    rx = weight * -(cmp[1] - cop[1]);
    ry = weight * (cmp[0] - cop[0]);
  }
  const geometry::Point realised{cop[0] - -ry / weight, cop[1] - rx / weight};  // r = p - (ẑ × L̇)/(m g)
  const double omega2 = omega * omega;
  out.com_acceleration = Vector3(omega2 * (com[0] - realised[0]), omega2 * (com[1] - realised[1]), acc_z);
  out.angular_momentum_rate = Vector3(rx, ry, -gains.angular_gain * L[2]);
  out.capture_point = xi;
  out.cop = cop;
  out.cmp = realised;
  out.omega = omega;
  out.hip = hip;
  return out;
}

std::vector<geometry::Point> robot_support_polygon(const RobotModel& robot, const std::vector<int>& frames,
                                                   const std::vector<std::array<double, 2>>& half_extents,
                                                   double min_share) {
  if (frames.empty() || frames.size() != half_extents.size())
    throw std::invalid_argument("need one half extent (hx, hy) per sole frame, and at least one sole");
  std::vector<geometry::Sole> soles;
  soles.reserve(frames.size());
  Matrix3 R;
  Vector3 p;
  for (size_t i = 0; i < frames.size(); ++i) {
    if (frames[i] < 0 || frames[i] >= robot.nframes()) throw std::invalid_argument("sole frame out of range");
    robot.frame_placement(frames[i], R, p);
    soles.push_back({p[0], p[1], R(0, 0), R(0, 1), R(1, 0), R(1, 1), half_extents[i][0], half_extents[i][1]});
  }
  return geometry::support_polygon(soles, min_share);
}

CapturePointResult capture_point_command(const RobotModel& robot, const std::vector<int>& frames,
                                         const std::vector<std::array<double, 2>>& half_extents,
                                         const Vector3& com_target, double gravity,
                                         const CapturePointGains& gains) {
  const std::vector<geometry::Point> polygon = robot_support_polygon(robot, frames, half_extents, gains.min_share);
  double ground = 0.0;  // numpy's mean of the soles' heights: their sum, then / n
  for (size_t i = 0; i < frames.size(); ++i) {
    const double z = robot.frame_position(frames[i])[2];
    ground = i == 0 ? z : ground + z;
  }
  ground /= static_cast<double>(frames.size());
  return capture_point_law(robot.com(), robot.com_velocity(), robot.angular_momentum(), robot.mass(),
                           gravity, polygon, ground, com_target, gains);
}

}  // namespace dbfc
