// dbfc::CopFeedback: Lift-v0's COP force feedback of eq (32) integrated after every physics step in
// C++ (in run_closed_loop and run_physics, physics.hpp), the compiled twin of
// dbfc_gym.laws.lift.CopIntegrator.update fed with Plant.total_cop and the sole sites' centre
// (envs.lift.LiftEnv._after_physics_step). The COP comes from MuJoCo's cfrc_ext as
// Plant.foot_wrenches measures it (mj_rnePostConstraint, then mju_transformSpatial called through
// its address, as the Python binding calls it), so the same numbers in the same order: the same
// trajectory bit for bit.
#pragma once

#include "closed_loop.hpp"

#include <vector>

namespace dbfc {

struct CopFeedback {
  double gain = 0.0;   // K_i / T_0 [1/s] (0: the feedback is off, the shift stays)
  double limit = 0.0;  // bound on each component of the shift [m]
  double dt = 0.0;     // the physics time step the integral advances by [s]
  double min_load = 1.0;          // total F_z [N] below which there is no COP
  int root_body = 0;              // the robot's root body (its subtree COM is cfrc_ext's point)
  std::vector<int> foot_bodies;   // per foot: the body whose cfrc_ext is the foot's contact
  std::vector<int> sole_sites;    // per foot: the MuJoCo site its wrench is taken about
  double shift[2] = {0.0, 0.0};   // the state: (K_i / T_0) ∫ (COP_des - COP) dt, x and y [m]

  // The link's views and functions this needs, and the ids within its model.
  void validate(const MujocoLink& link) const;
  // One step of the integral at MjData's current state: COP_des the sole sites' centre, COP the
  // total of the feet's contact wrenches (no update without load).
  void update(MujocoLink& link);
};

}  // namespace dbfc
