// The capture-point balance law of dbfc_gym.laws.capture_point (capture_point_law and
// capture_point_command), compiled: Recover-v0's nominal evaluates it every physics step. The same
// operations in the same order as the Python reference (plain double arithmetic, no FMA in this
// module), so the command is the same bit for bit.
#pragma once

#include <vector>

#include "geometry.hpp"
#include "robot_model.hpp"

namespace dbfc {

// CapturePointGains of capture_point.py.
struct CapturePointGains {
  double xi_gain, height_kp, height_kd, angular_gain, hip_rate_limit, angular_momentum_limit, min_share;
};

// CapturePointCommand of capture_point.py.
struct CapturePointResult {
  Vector3 com_acceleration, angular_momentum_rate;  // C̈_des [m/s²], L̇_des [N·m]
  geometry::Point capture_point, cop, cmp;           // ξ, p, r [m]
  double omega;                                     // ω [1/s]
  bool hip;
};

// capture_point_law: the law at COM C [m], Ċ [m/s], L [N·m·s] of a robot of mass m [kg] under |g|
// [m/s²], with the COP kept in the counter-clockwise polygon (k x 2) on the ground at ground_height
// [m], towards com_target (ξ_des x, y; z_des) [m].
CapturePointResult capture_point_law(const Vector3& com, const Vector3& com_velocity, const Vector3& angular_momentum,
                                     double mass, double gravity, const std::vector<geometry::Point>& polygon,
                                     double ground_height, const Vector3& com_target, const CapturePointGains& gains);

// capture_point_command: the law at the robot's last update under |g| [m/s²] (the Python model's), on the support polygon of the soles
// at its frames (half extents already shrunk by the margin) with the gains' min_share.
CapturePointResult capture_point_command(const RobotModel& robot, const std::vector<int>& frames,
                                         const std::vector<std::array<double, 2>>& half_extents,
                                         const Vector3& com_target, double gravity,
                                         const CapturePointGains& gains);

// The support polygon of the soles at the robot's frames (support_polygon of capture_point.py).
std::vector<geometry::Point> robot_support_polygon(const RobotModel& robot, const std::vector<int>& frames,
                                                   const std::vector<std::array<double, 2>>& half_extents,
                                                   double min_share);

}  // namespace dbfc
