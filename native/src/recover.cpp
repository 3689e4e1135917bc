// See recover.hpp. The expressions follow envs.recover.RecoverEnv (nominal_values, _grounded_feet,
// _predict, _shrunk, _nominal_task_values, _torso_task) in order.
#include "recover.hpp"

#include "geometry.hpp"
#include "heading.hpp"
#include "tracking.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace dbfc {

namespace {

// envs.recover._shrunk: the polygon scaled about its centroid, its edges ~margin inward.
std::vector<geometry::Point> shrunk(const std::vector<geometry::Point>& polygon, double margin) {
  double cx = 0.0, cy = 0.0;
  for (const auto& [x, y] : polygon) {
    cx += x;
    cy += y;
  }
  const double n = static_cast<double>(polygon.size());
  cx = cx / n;
  cy = cy / n;
  double radius = INFINITY;
  for (const auto& [x, y] : polygon) radius = std::min(radius, std::sqrt((x - cx) * (x - cx) + (y - cy) * (y - cy)));
  const double scale = std::max(0.0, 1.0 - margin / radius);
  std::vector<geometry::Point> out;
  out.reserve(polygon.size());
  for (const auto& [x, y] : polygon) out.push_back({cx + (x - cx) * scale, cy + (y - cy) * scale});
  return out;
}

}  // namespace

void RecoverNominal::validate(const Controller& controller, const MujocoLink& link) const {
  const RobotModel& robot = *controller.robot();
  if (soles.size() != 2 || half_extents.size() != 2 || foot_bodies.size() != 2)
    throw std::invalid_argument("the recover nominal needs two soles, their half extents and their bodies");
  for (int frame : soles)
    if (frame < 0 || frame >= robot.nframes()) throw std::invalid_argument("sole frame out of range");
  if (torso_frame < 0 || torso_frame >= robot.nframes()) throw std::invalid_argument("torso frame out of range");
  if (residual) {
    if (link.rne_post == nullptr || link.cfrc_ext == nullptr || link.xfrc_applied == nullptr)
      throw std::invalid_argument("the recover nominal reads the feet's loads: the link needs mj_rnePostConstraint");
    for (int body : foot_bodies)
      if (body < 0 || body >= link.nbody) throw std::invalid_argument("foot body out of range");
    if (!(com_height > 0.0) || !(gravity > 0.0)) throw std::invalid_argument("com_height and gravity must be > 0");
  }
}

void RecoverNominal::read_loads(MujocoLink& link) {
  if (!residual) return;  // only the law's trigger reads them
  link.rne_post(link.model, link.data);
  for (int k = 0; k < 2; ++k) loads_[k] = foot_normal_force(link, foot_bodies[k]);
}

void RecoverNominal::apply(const RobotModel& robot, const double* acceleration, const double* rate, StepCommand& cmd,
                           Vector6& wrench) {
  const Eigen::Map<const Vector3> command_acceleration(acceleration), command_rate(rate);
  if (residual) {
    // nominal_values, standing: the law on both soles toward the centre of the feet at com_height.
    const Vector3 center = (robot.frame_position(soles[0]) + robot.frame_position(soles[1])) / 2.0;
    Vector3 target = center;
    target.z() = com_height;
    const CapturePointResult law = capture_point_command(robot, soles, half_extents, target, gravity, gains);
    values.com_acceleration = law.com_acceleration + command_acceleration;
    values.angular_momentum_rate = law.angular_momentum_rate + command_rate;

    // _nominal_task_values with the stepper standing: ξ, the grounded feet's polygon, ξ predicted
    // at the touchdown of a step started now.
    const double omega = std::sqrt(gravity / com_height);
    const double xx = robot.com().x() + robot.com_velocity().x() / omega;
    const double xy = robot.com().y() + robot.com_velocity().y() / omega;
    std::vector<int> frames;
    std::vector<std::array<double, 2>> halves;
    const double heights[2] = {robot.frame_position(soles[0]).z(), robot.frame_position(soles[1]).z()};
    const double ground = std::min(heights[0], heights[1]);
    for (int k = 0; k < 2; ++k) {
      if (loads_[k] > contact_force || heights[k] - ground <= lifted) {
        frames.push_back(soles[k]);
        halves.push_back(half_extents[k]);
      }
    }
    if (frames.empty()) {
      frames = soles;
      halves = half_extents;
    }
    const std::vector<geometry::Point> polygon = robot_support_polygon(robot, frames, halves, 0.0);
    const int k = static_cast<int>(polygon.size());
    const geometry::Point cop = geometry::closest_point(polygon[0].data(), k, xx, xy);
    const double growth = std::exp(omega * horizon);
    const double x = cop[0] + (xx - cop[0]) * growth, y = cop[1] + (xy - cop[1]) * growth;
    const std::vector<geometry::Point> inner = shrunk(polygon, trigger_margin);
    const bool leaving = !geometry::inside(inner[0].data(), static_cast<int>(inner.size()), x, y, 1e-12);
    double ex = x - cop[0], ey = y - cop[1];
    if (!(std::sqrt(ex * ex + ey * ey) > 1e-3)) {
      ex = x - center.x();
      ey = y - center.y();
    }
    const double distance = std::sqrt(ex * ex + ey * ey);
    double mx = 0.0, my = 0.0;
    if (leaving && distance > 1e-3) {
      mx = step_margin * ex / distance;
      my = step_margin * ey / distance;
    }
    values.step_trigger = (leaving ? 1.0 : -1.0) + step_trigger;
    values.step_target[0] = x - xx + mx + step_target[0];
    values.step_target[1] = y - xy + my + step_target[1];
    values.step_duration = step_time + step_duration;
  } else {
    values.com_acceleration = command_acceleration;
    values.angular_momentum_rate = command_rate;
    values.step_trigger = step_trigger;
    values.step_target[0] = step_target[0];
    values.step_target[1] = step_target[1];
    values.step_duration = step_duration;
  }
  cmd.com_acceleration = values.com_acceleration.data();
  cmd.angular_momentum_rate = values.angular_momentum_rate.data();

  // _torso_task: eq (26) toward upright at the mean of the soles' headings.
  const double heading = mean_angle(yaw_of(robot.frame_rotation(soles[0])), yaw_of(robot.frame_rotation(soles[1])));
  set_torso_task(robot, torso_frame, yaw_rotation(heading), torso_kp, torso_kd, wrench, cmd);
}

}  // namespace dbfc
