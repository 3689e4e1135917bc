// dbfc::Sensors: what envs.observation and dbfc_gym.sim.plant measure once per env step, in one
// call: the plant's foot wrenches and their COPs (eq 9-10) from MuJoCo's cfrc_ext, and the shared
// observation terms from the controller's model. A compiled twin of the Python reference
// (Plant.foot_wrenches, Plant.foot_cops, envs.observation.base_observation), the same numbers to
// round-off. MuJoCo is reached through views of one MjData's arrays only, as in closed_loop.hpp.
#pragma once

#include "robot_model.hpp"

#include <vector>

namespace dbfc {

// Rows of MjData arrays (row-major, C-contiguous views kept alive by the caller).
struct SensorViews {
  const double* cfrc_ext = nullptr;      // nbody x 6: [moment about the tree's COM; force], world
  const double* xfrc_applied = nullptr;  // nbody x 6: [force; torque] at the body's COM, world
  const double* subtree_com = nullptr;   // nbody x 3
  const double* xipos = nullptr;         // nbody x 3
  const double* site_xpos = nullptr;     // nsite x 3
  const double* xmat = nullptr;          // nbody x 9
  const double* cvel = nullptr;          // nbody x 6: [ω; v] at the subtree COM, world axes
};

struct SensorConfig {
  int root_body = 0;               // the robot's root body (its subtree COM is cfrc_ext's point)
  int torso_body = 0;              // the body of torso_gravity and torso_angular_velocity
  std::vector<int> foot_bodies;    // per foot: the body whose cfrc_ext is the foot's contact
  std::vector<int> sole_sites;     // per foot: the MuJoCo site the wrench is taken about
  std::vector<int> sole_frames;    // per foot: the controller model's sole frame
  Eigen::VectorXd nominal;         // joint angles the joint_positions term is relative to [rad]
  double weight = 1.0;             // m g [N]: the foot_wrenches term's scale
  double min_force = 1.0;          // F_z [N] below which a foot has no COP
  int observation_size() const { return 15 + 2 * static_cast<int>(nominal.size()) + 8 * static_cast<int>(foot_bodies.size()); }
};

// After mj_rnePostConstraint and the model's update from the same state: foot wrenches
// (n_feet x 6, [F; M about the sole site], world axes) [N, N·m], their world COPs (n_feet x 3,
// the sole site where F_z < min_force) [m], the sole sites (n_feet x 3) [m], the centre of the
// sole frames (3) [m] and the observation terms of envs.observation.observation_layout in order
// (observation_size() entries).
void measure(const RobotModel& robot, const SensorViews& views, const SensorConfig& config, double* wrenches,
             double* cops, double* sites, double* support_center, double* observation);

}  // namespace dbfc
