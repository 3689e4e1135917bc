// The yaw conventions of dbfc_gym.spatial (yaw_rotation, yaw_of) and dbfc_gym.walking.gait
// (mean_angle), for the compiled laws that build level rotations from headings.
#pragma once

#include "robot_model.hpp"

#include <cmath>

namespace dbfc {

// 3 x 3 rotation by yaw [rad] about the world z axis.
inline Matrix3 yaw_rotation(double yaw) {
  const double c = std::cos(yaw), s = std::sin(yaw);
  Matrix3 R;
  R << c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0;
  return R;
}

// Heading [rad] of a rotation: the angle of its x axis projected on the horizontal.
inline double yaw_of(const Matrix3& R) { return std::atan2(R(1, 0), R(0, 0)); }

// The mean of two angles along the shorter arc between them [rad] (2π as math.pi * 2.0).
inline double mean_angle(double a, double b) { return a + 0.5 * std::remainder(b - a, 6.283185307179586); }

}  // namespace dbfc
