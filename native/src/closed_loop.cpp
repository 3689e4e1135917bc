// See closed_loop.hpp.
#include "closed_loop.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

namespace dbfc {

namespace {

bool all_finite(const double* x, int n) {
  for (int i = 0; i < n; ++i)
    if (!std::isfinite(x[i])) return false;
  return true;
}

bool diverged(const MujocoLink& link) {
  for (int w : link.divergence)
    if (link.warning_count[w * link.warning_stride] > 0) return true;
  return false;
}

}  // namespace

LoopResult run_closed_loop(Controller& controller, const StepCommand& command, MujocoLink& link, int n, int every,
                           int phase, bool have_result, bool full_qp, double* applied, StepResult& result) {
  if (n < 0 || every < 1 || phase < 0) throw std::invalid_argument("need n >= 0, every >= 1, phase >= 0");
  RobotModel& robot = *controller.robot();
  const int nq = robot.nq(), nv = robot.nv();
  const int nu = static_cast<int>(controller.config().actuator_dofs.size());
  LoopResult out;
  for (int i = 0; i < n; ++i) {
    if (!have_result || (phase + i) % every == 0) {
      // MuJoCo resets a diverging state itself, so a non-finite one means its arrays were edited.
      if (!all_finite(link.qpos, nq) || !all_finite(link.qvel, nv))
        throw std::invalid_argument("the MuJoCo state (qpos, qvel) must be finite");
      robot.update_from_mujoco(link.qpos, link.qvel);
      if (full_qp)
        controller.solve_full_qp(command, result);
      else
        controller.solve(command, result);
      have_result = true;
      ++out.solves;
    }
    std::copy(result.ctrl.data(), result.ctrl.data() + nu, link.ctrl);
    if (applied != nullptr) std::copy(result.ctrl.data(), result.ctrl.data() + nu, applied + static_cast<size_t>(i) * nu);
    if (link.timed) {
      const auto start = std::chrono::steady_clock::now();
      link.step(link.model, link.data);
      link.physics_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    } else {
      link.step(link.model, link.data);
    }
    ++out.steps;
    if (diverged(link)) {
      out.diverged = true;
      break;
    }
  }
  return out;
}

}  // namespace dbfc
