// dbfc::run_physics: physics steps of one MjData without Python between them, for the action modes
// without a DBFC step (torque, PD), with what must still happen at each physics step: the PD law of
// envs.actions.PDMode.control (its compiled twin, the same operations in the same order) and a
// task's COP feedback (cop_feedback.hpp).
#pragma once

#include "closed_loop.hpp"
#include "cop_feedback.hpp"

#include <vector>

namespace dbfc {

// τ_i = clip(K_p,i (q_des,i - q_i) - K_d,i q̇_i, ±τ_max,i) per actuator i, q_i = MjData.qpos[qpos_index[i]],
// q̇_i = MjData.qvel[qvel_index[i]] (of the link's qpos and qvel views).
struct PdLaw {
  Eigen::VectorXd kp, kd, limit;  // [N·m/rad], [N·m·s/rad], [N·m]
  std::vector<int> qpos_index, qvel_index;

  void validate(int nq, int nv, int nu) const;
  void control(const MujocoLink& link, const double* targets, double* ctrl) const;
};

// n physics steps: with pd (and its targets, one per actuator), the PD law writes MjData.ctrl before
// each, else MjData.ctrl stays as it is; each step's ctrl goes to row i of applied (n x nu) where
// not null; the COP feedback (if any) is updated after each. Stops early after a step that raised a
// divergence warning (LoopResult.diverged; no update after it).
LoopResult run_physics(MujocoLink& link, int n, CopFeedback* feedback, const PdLaw* pd, const double* targets,
                       double* applied, int nu);

}  // namespace dbfc
