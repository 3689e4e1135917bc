// See physics.hpp.
#include "physics.hpp"

#include <algorithm>
#include <stdexcept>

namespace dbfc {

void PdLaw::validate(int nq, int nv, int nu) const {
  const size_t n = static_cast<size_t>(nu);
  if (static_cast<size_t>(kp.size()) != n || static_cast<size_t>(kd.size()) != n ||
      static_cast<size_t>(limit.size()) != n || qpos_index.size() != n || qvel_index.size() != n)
    throw std::invalid_argument("the PD law needs K_p, K_d, a limit and a qpos and qvel index per actuator");
  for (size_t i = 0; i < n; ++i)
    if (qpos_index[i] < 0 || qpos_index[i] >= nq || qvel_index[i] < 0 || qvel_index[i] >= nv)
      throw std::invalid_argument("PD law index out of range of the link's qpos / qvel");
}

void PdLaw::control(const MujocoLink& link, const double* targets, double* ctrl) const {
  for (Eigen::Index i = 0; i < kp.size(); ++i) {
    const double tau = kp[i] * (targets[i] - link.qpos[qpos_index[i]]) - kd[i] * link.qvel[qvel_index[i]];
    ctrl[i] = std::min(std::max(tau, -limit[i]), limit[i]);
  }
}

LoopResult run_physics(MujocoLink& link, int n, CopFeedback* feedback, const PdLaw* pd, const double* targets,
                       double* applied, int nu) {
  if (n < 0) throw std::invalid_argument("need n >= 0");
  if (feedback != nullptr) feedback->validate(link);
  if (pd != nullptr && targets == nullptr) throw std::invalid_argument("the PD law needs its targets");
  LoopResult out;
  for (int i = 0; i < n; ++i) {
    if (pd != nullptr) pd->control(link, targets, link.ctrl);
    if (applied != nullptr) std::copy(link.ctrl, link.ctrl + nu, applied + static_cast<size_t>(i) * nu);
    if (!physics_step(link, feedback, out)) break;
  }
  return out;
}

}  // namespace dbfc
