// See closed_loop.hpp.
#include "closed_loop.hpp"

#include "cop_feedback.hpp"
#include "recover.hpp"
#include "walker.hpp"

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

// Whether mj_step1 leaves qpos and qvel as they are: MuJoCo's checks reset a state past 1e10
// (mjMAXVAL) or NaN, which must not happen while the DBFC step reads it.
bool within_bounds(const double* x, int n) {
  for (int i = 0; i < n; ++i)
    if (!(std::abs(x[i]) < 1e10)) return false;
  return true;
}

bool diverged(const MujocoLink& link) {
  for (int w : link.divergence)
    if (link.warning_count[w * link.warning_stride] > 0) return true;
  return false;
}

}  // namespace

bool physics_step(MujocoLink& link, CopFeedback* feedback, LoopResult& out, double first_half) {
  const MujocoLink::StepFn step = first_half >= 0.0 ? link.step2 : link.step;
  if (link.timed) {
    const auto start = std::chrono::steady_clock::now();
    step(link.model, link.data);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    link.physics_seconds += seconds + std::max(first_half, 0.0);
  } else {
    step(link.model, link.data);
  }
  ++out.steps;
  if (diverged(link)) {
    out.diverged = true;
    return false;
  }
  if (feedback != nullptr) feedback->update(link);
  return true;
}

LoopResult run_closed_loop(Controller& controller, const StepCommand& command, MujocoLink& link, int n, int every,
                           int phase, bool have_result, bool full_qp, BalanceNominal* nominal,
                           TrackingNominal* tracking, RecoverNominal* recover, CopFeedback* feedback,
                           double* applied, StepResult& result) {
  if (n < 0 || every < 1 || phase < 0) throw std::invalid_argument("need n >= 0, every >= 1, phase >= 0");
  RobotModel& robot = *controller.robot();
  const int nq = robot.nq(), nv = robot.nv();
  const int nu = static_cast<int>(controller.config().actuator_dofs.size());
  LoopResult out;
  StepCommand cmd = command;
  Vector3 acceleration, rate;
  Vector6 task_wrench;  // the one task of a posture or recover nominal
  std::vector<double> lift_wrenches(nominal != nullptr && nominal->lift.body >= 0 ? 6 * command.n_tasks : 0);
  if (nominal != nullptr) {
    if (nominal->frames.empty()) throw std::invalid_argument("the balance nominal needs at least one sole frame");
    for (int frame : nominal->frames)
      if (frame < 0 || frame >= robot.nframes()) throw std::invalid_argument("sole frame out of range");
    if (nominal->cop_shift && feedback == nullptr)
      throw std::invalid_argument("the balance nominal's target follows the COP feedback: the loop needs one");
    if (nominal->lift.body >= 0) {
      if (nominal->lift.body >= link.nbody || nominal->lift.velocity_dof < 0 || nominal->lift.velocity_dof >= link.nv_all)
        throw std::invalid_argument("lift body or velocity dof out of range");
      if (command.n_tasks < 1) throw std::invalid_argument("the lift nominal needs the command's task wrenches (the hands)");
      if (nominal->torso_body >= 0) throw std::invalid_argument("a balance nominal has a torso task or a lift task");
    }
    if (nominal->torso_body >= 0) {
      if (nominal->torso_body >= link.nbody || link.xmat == nullptr || link.cvel == nullptr)
        throw std::invalid_argument("torso body out of range");
      if (command.n_tasks != 1 || command.task_frames[0] != nominal->torso_frame)
        throw std::invalid_argument("the posture nominal needs the command's one task wrench on its torso frame");
    }
    cmd.com_acceleration = acceleration.data();
    cmd.angular_momentum_rate = rate.data();
  }
  TrackingNominal::Buffers buffers;
  if ((nominal != nullptr) + (tracking != nullptr) + (recover != nullptr) > 1)
    throw std::invalid_argument("a loop takes one nominal: a balance, a tracking or a recover one");
  if (tracking != nullptr) {
    tracking->validate(controller, command.n_contacts);
    if (tracking->live != nullptr &&
        (tracking->times.size() != static_cast<size_t>(tracking->rows) || tracking->step_times.size() < static_cast<size_t>(n)))
      throw std::invalid_argument("the live stretch needs a time per row and per physics step");
  }
  WalkerStretch* live = tracking != nullptr ? tracking->live : nullptr;
  if (link.overlap != nullptr && (link.step1 == nullptr || link.step2 == nullptr))
    throw std::invalid_argument("the link's overlap needs mj_step1 and mj_step2");
  const bool lifts = nominal != nullptr && nominal->lift.body >= 0;
  const bool holds_torso = nominal != nullptr && nominal->torso_body >= 0;
  double lift_height = 0.0, lift_velocity = 0.0;
  Matrix3 torso_rotation;
  Vector3 torso_omega;
  if (feedback != nullptr) feedback->validate(link);
  if (recover != nullptr) {
    recover->validate(controller, link);
    recover->values.step_trigger = -1.0;  // held steps before this loop's first solve: no step was asked for
  }
  for (int i = 0; i < n; ++i) {
    // The walker's adaptation at this step reads the model as the last DBFC step left it.
    if (live != nullptr && i > 0 &&
        !live->walker_step(tracking->step_times[i], tracking->step_times[i - 1], link, robot)) {
      out.triggered = true;  // the touchdown is found: the walker takes it, in Python
      break;
    }
    double first_half = -1.0;  // mj_step1's seconds where it has run with the DBFC step
    if (!have_result || (phase + i) % every == 0) {
      // MuJoCo resets a diverging state itself, so a non-finite one means its arrays were edited.
      if (!all_finite(link.qpos, nq) || !all_finite(link.qvel, nv))
        throw std::invalid_argument("the MuJoCo state (qpos, qvel) must be finite");
      // What the DBFC step reads of MjData beyond qpos and qvel, as the last physics step left it,
      // read before mj_step1 may rewrite it.
      if (recover != nullptr) recover->read_loads(link);
      if (lifts) {
        lift_height = link.xpos[3 * nominal->lift.body + 2];
        lift_velocity = link.qvel_all[nominal->lift.velocity_dof];
      }
      if (holds_torso) {
        torso_rotation = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(link.xmat + 9 * nominal->torso_body);
        torso_omega = Eigen::Map<const Vector3>(link.cvel + 6 * nominal->torso_body);
      }
      auto dbfc_step = [&] {
        robot.update_from_mujoco(link.qpos, link.qvel);
        if (nominal != nullptr) {
          Vector3 target = robot.frame_position(nominal->frames[0]);
          for (size_t k = 1; k < nominal->frames.size(); ++k) target += robot.frame_position(nominal->frames[k]);
          target /= static_cast<double>(nominal->frames.size());
          target.z() = nominal->com_height;
          if (nominal->cop_shift) {
            target.x() += feedback->shift[0];
            target.y() += feedback->shift[1];
          }
          const Vector3 pd = nominal->com_kp * (target - robot.com()) - nominal->com_kd * robot.com_velocity();
          acceleration = pd + Eigen::Map<const Vector3>(command.com_acceleration);
          rate = -nominal->angular_gain * robot.angular_momentum() + Eigen::Map<const Vector3>(command.angular_momentum_rate);
          if (lifts) {
            BalanceNominal::Lift& lift = nominal->lift;
            const double law = lift.kp * (lift.target - lift_height) - lift.kd * lift_velocity + lift.mass * lift.gravity;
            lift.force = law + lift.residual;
            const double share = lift.force / command.n_tasks;
            std::fill(lift_wrenches.begin(), lift_wrenches.end(), 0.0);
            for (int t = 0; t < command.n_tasks; ++t) lift_wrenches[6 * t + 2] = share;
            cmd.task_wrenches = lift_wrenches.data();
          }
          if (holds_torso) {
            const Vector3 torque =
                torso_posture_pd(torso_rotation, torso_omega, nominal->torso_target, nominal->torso_kp, nominal->torso_kd);
            task_wrench = Eigen::Map<const Vector6>(command.task_wrenches);
            task_wrench.tail<3>() = torque + task_wrench.tail<3>();
            nominal->torso_torque = task_wrench.tail<3>();
            cmd.task_wrenches = task_wrench.data();
          }
        }
        if (tracking != nullptr) {
          if (out.solves >= tracking->rows) throw std::invalid_argument("the tracking nominal has a row per DBFC step: too few");
          if (live != nullptr) live->row(out.solves, tracking->times[out.solves], *tracking);
          tracking->apply(out.solves, robot, command.com_acceleration, command.angular_momentum_rate, cmd, buffers);
        }
        if (recover != nullptr)
          recover->apply(robot, command.com_acceleration, command.angular_momentum_rate, cmd, task_wrench);
        if (full_qp)
          controller.solve_full_qp(cmd, result);
        else
          controller.solve(cmd, result);
        have_result = true;
        ++out.solves;
      };
      if (link.overlap != nullptr && within_bounds(link.qpos, nq) && within_bounds(link.qvel, nv)) {
        // The DBFC step on the helper while mj_step1 runs here (overlap.hpp); join() rethrows.
        link.overlap->begin([](void* step) { (*static_cast<decltype(dbfc_step)*>(step))(); }, &dbfc_step);
        const auto start = std::chrono::steady_clock::now();
        link.step1(link.model, link.data);
        first_half = link.timed ? std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() : 0.0;
        link.overlap->join();
      } else {
        dbfc_step();
      }
    }
    std::copy(result.ctrl.data(), result.ctrl.data() + nu, link.ctrl);
    if (applied != nullptr) std::copy(result.ctrl.data(), result.ctrl.data() + nu, applied + static_cast<size_t>(i) * nu);
    if (!physics_step(link, feedback, out, first_half)) break;
    if (recover != nullptr && recover->values.step_trigger > 0.0) {
      out.triggered = true;
      break;
    }
  }
  // The walker's step after the last physics step, where the stretch can take it (walker.hpp).
  if (live != nullptr && out.steps == n && n > 0 && !out.diverged && !out.triggered &&
      tracking->step_times.size() > static_cast<size_t>(n))
    live->boundary(tracking->step_times[n], tracking->step_times[n - 1], link, robot);
  return out;
}

}  // namespace dbfc
