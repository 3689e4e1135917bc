// dbfc::run_closed_loop: the controller and MuJoCo stepping each other in C++, no Python between
// physics steps. MuJoCo is reached through its C entry point mj_step (the address comes from the
// mujoco package's own libmujoco, resolved by the Python side) and through views of one MjData's
// arrays, so no MuJoCo header, library or struct layout is compiled into this module.
#pragma once

#include "controller.hpp"
#include "overlap.hpp"
#include "tracking.hpp"

#include <cstdint>
#include <vector>

namespace dbfc {

struct MujocoLink {
  using StepFn = void (*)(const void* model, void* data);  // mj_step(const mjModel*, mjData*)
  StepFn step = nullptr;
  const void* model = nullptr;
  void* data = nullptr;
  const double* qpos = nullptr;  // nq, MuJoCo's convention (world-axes free-joint velocity)
  const double* qvel = nullptr;  // nv
  double* ctrl = nullptr;        // nu
  const int32_t* warning_count = nullptr;  // MjData.warning[w].number at warning_count[w * stride]
  int64_t warning_stride = 1;
  std::vector<int> divergence;  // the warnings after which MuJoCo has reset the state itself
  // mj_rnePostConstraint(const mjModel*, mjData*) and MjData's cfrc_ext, xfrc_applied (nbody x 6),
  // where a nominal reads the feet's loads (RecoverNominal); null where none is linked.
  StepFn rne_post = nullptr;
  const double* cfrc_ext = nullptr;
  const double* xfrc_applied = nullptr;
  // With rne_post, mju_transformSpatial(res, vec, flg_force, newpos, oldpos, rotnew2old) and the
  // views the feet's wrenches are moved with (nbody x 3, nbody x 3, nsite x 3): CopFeedback.
  using TransformFn = void (*)(double*, const double*, int, const double*, const double*, const double*);
  TransformFn transform_spatial = nullptr;
  const double* subtree_com = nullptr;
  const double* xipos = nullptr;
  const double* site_xpos = nullptr;
  int nbody = 0, nsite = 0;
  const double* xmat = nullptr;  // MjData.xmat (nbody x 9) and cvel (nbody x 6)
  const double* cvel = nullptr;
  const double* xpos = nullptr;      // MjData.xpos (nbody x 3) and the whole qvel (nv_all)
  const double* qvel_all = nullptr;
  int nv_all = 0;
  bool timed = false;            // add the wall-clock seconds inside mj_step to physics_seconds
  double physics_seconds = 0.0;  // (benchmarks: an env step as a multiple of its own physics)
  // mj_step1, mj_step2 and the helper that runs a DBFC step while mj_step1 runs on the calling
  // thread (overlap.hpp); null: none, every physics step is one mj_step after its DBFC step.
  StepFn step1 = nullptr, step2 = nullptr;
  PhysicsOverlap* overlap = nullptr;
};

// The standing law of dbfc_gym.laws.balance.balance_command as the nominal a residual command is
// added to, evaluated at each solve's model update: C̈_des = residual + K_p (C_des - C) - K_d Ċ,
// eq (24), and L̇_des = residual - K_L L, with C_des above the centre of the sole frames at
// com_height (DBFCEnv.com_target). The same operations in the same order as the Python law.
// With a torso body (>= 0, Posture-v0's nominal): the torso torque of eq (26) from MuJoCo's state
// of that body (MjData.xmat, the angular part of cvel: envs.posture.PostureEnv._torso_state) toward
// torso_target, added to the command's one task wrench (the residual, on torso_frame).
// With cop_shift (Lift-v0's com_target): C_des's x and y shifted by the loop's COP feedback of eq
// (32). With a lift body (>= 0, Lift-v0's _nominal_task_values): F_lift of eq (29),
// K_p (P_des - P) - K_d Ṗ + m_ff g with P the body's height (MjData.xpos) and Ṗ its free joint's
// vertical velocity (MjData.qvel), plus the command's residual lift_residual, shared by the
// command's task wrenches (the hands) as vertical forces (dbfc_gym.laws.lift.lift_task_wrenches).
struct BalanceNominal {
  double com_kp = 0.0;        // K_p [1/s²]
  double com_kd = 0.0;        // K_d [1/s]
  double angular_gain = 0.0;  // K_L [1/s]
  double com_height = 0.0;    // C_des z [m]
  std::vector<int> frames;    // sole frames (controller model)
  int torso_body = -1;        // MjModel body (< 0: no posture task)
  int64_t torso_frame = -1;   // the task's controller frame
  Matrix3 torso_target = Matrix3::Identity();
  double torso_kp = 0.0, torso_kd = 0.0;  // [N·m/rad], [N·m·s/rad]
  Vector3 torso_torque = Vector3::Zero();  // out: the last DBFC step's task torque (law + residual) [N·m]
  bool cop_shift = false;
  struct Lift {
    int body = -1;                // MjModel body of the held object (< 0: no lift task)
    int velocity_dof = 0;         // its vertical velocity's index in MjData.qvel
    double target = 0.0;          // P_des [m]
    double kp = 0.0, kd = 0.0;    // [N/m], [N·s/m]
    double mass = 0.0;            // m_ff [kg]
    double gravity = 0.0;         // |g| [m/s²]
    double residual = 0.0;        // the command's lift_force [N]
    double force = 0.0;           // out: the last DBFC step's F_lift, law + residual [N]
  } lift;
};

// The floor's F_z [N] on body, from MjData.cfrc_ext as mj_rnePostConstraint last left it, a push on
// the body taken out (Plant.foot_normal_forces).
inline double foot_normal_force(const MujocoLink& link, int body) {
  return link.cfrc_ext[6 * body + 5] - link.xfrc_applied[6 * body + 2];
}

struct LoopResult {
  int steps = 0;          // physics steps taken
  bool diverged = false;  // stopped after a step that raised a divergence warning
  int solves = 0;         // controller steps taken (model update + solve)
  bool triggered = false;  // stopped for the task: after the step a recover nominal's step_trigger asked
                           // for, or after the step at whose end a live stretch's swing foot touched down
};

struct RecoverNominal;
struct CopFeedback;

// One mj_step (timed into physics_seconds where the link is timed), counted in out.steps; false
// after a divergence warning (out.diverged), else the COP feedback (if any) updated after it.
// first_half >= 0: this step's mj_step1 has run (its seconds, added where timed): mj_step2 only.
bool physics_step(MujocoLink& link, CopFeedback* feedback, LoopResult& out, double first_half = -1.0);

// n physics steps of (update from MuJoCo's state, solve, write ctrl, mj_step) with one command.
// A controller step runs at the loop's substeps s = phase, phase + 1, ... where s % every == 0 or
// no result is held yet (have_result false); in between its ctrl is held, as the env's Python loop
// does at a DBFC rate below the physics rate. Each step's ctrl goes to row i of applied (n x nu,
// row-major) when applied is not null. full_qp: the joint QP of eq (18) instead of the two-stage
// step. nominal: the command's C̈_des and L̇_des are residuals on it (null: absolute). tracking:
// the walker's command, row k at the k-th DBFC step of the loop (it needs a row per DBFC step; null:
// none; not with nominal); with a live stretch (walker.hpp), each row is written as the loop
// reaches it, after the capture-point adaptations due at the physics steps before it, and the loop
// stops after the physics step at whose end the swing foot is found down (triggered). recover: Recover-v0's command with its stepper standing (recover.hpp;
// not with the others): the loop stops after the physics step that follows a DBFC step whose
// step_trigger is > 0, and its values hold what the last DBFC step executed. feedback: Lift-v0's COP
// integral, updated after each physics step (cop_feedback.hpp; null: none). Stops early after a
// divergence warning.
LoopResult run_closed_loop(Controller& controller, const StepCommand& command, MujocoLink& link, int n, int every,
                           int phase, bool have_result, bool full_qp, BalanceNominal* nominal,
                           TrackingNominal* tracking, RecoverNominal* recover, CopFeedback* feedback,
                           double* applied, StepResult& result);

}  // namespace dbfc
