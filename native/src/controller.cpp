// dbfc::Controller: stages 1-4 of the DBFC step. See controller.hpp and, for the reference of
// every formula, dbfc_gym/{centroidal,contact,contact_qp,inverse_dynamics,controller}.py.
#include "controller.hpp"

#include <eiquadprog/eiquadprog-fast.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace dbfc {

using eiquadprog::solvers::EiquadprogFast;
using eiquadprog::solvers::EiquadprogFast_status;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Slack on the clipping flag: an interior-point QP that holds τ at its limit lands a hair past it.
constexpr double kClipSlack = 1e-6;

const char* status_name(EiquadprogFast_status status) {
  switch (status) {
    case eiquadprog::solvers::EIQUADPROG_FAST_OPTIMAL: return "optimal";
    case eiquadprog::solvers::EIQUADPROG_FAST_INFEASIBLE: return "infeasible";
    case eiquadprog::solvers::EIQUADPROG_FAST_UNBOUNDED: return "infeasible_unbounded";
    case eiquadprog::solvers::EIQUADPROG_FAST_MAX_ITER_REACHED: return "iteration_limit";
    case eiquadprog::solvers::EIQUADPROG_FAST_REDUNDANT_EQUALITIES: return "redundant_equalities";
  }
  return "unknown";
}

void check_index(int64_t index, int size, const char* what) {
  if (index < 0 || index >= size)
    throw std::invalid_argument(std::string(what) + " index " + std::to_string(index) + " is out of range [0, " +
                                std::to_string(size) + ")");
}

}  // namespace

// Buffers and solver of one QP shape. EiquadprogFast sizes itself on the first solve of a shape
// and reallocates whenever the shape changes: one workspace per shape keeps steps allocation-free
// when support phases alternate (double support, single support, with and without force limits).
struct Controller::QPWorkspace {
  enum Kind { kContactQP, kLeastSquares, kFullQP, kFullLeastSquares };
  int kind, n, n_eq, n_in;
  bool initialised = false;  // the shape-constant H = 2W of eq (6) is set (contact QP)
  MatrixXd H, CE, CI;
  VectorXd g0, ce0, ci0, x;
  EiquadprogFast solver;

  QPWorkspace(int kind_, int n_, int n_eq_, int n_in_)
      : kind(kind_), n(n_), n_eq(n_eq_), n_in(n_in_), H(MatrixXd::Zero(n_, n_)), CE(MatrixXd::Zero(n_eq_, n_)),
        CI(MatrixXd::Zero(n_in_, n_)), g0(VectorXd::Zero(n_)), ce0(VectorXd::Zero(n_eq_)),
        ci0(VectorXd::Zero(n_in_)), x(VectorXd::Zero(n_)) {
    solver.reset(static_cast<size_t>(n), static_cast<size_t>(n_eq), static_cast<size_t>(n_in));
  }

  // min ½ xᵀHx + g0ᵀx  s.t.  CE x + ce0 = 0,  CI x + ci0 >= 0 (eiquadprog's form).
  EiquadprogFast_status solve() { return solver.solve_quadprog(H, g0, CE, ce0, CI, ci0, x); }

  // A diagonal H: hand eiquadprog its inverse Cholesky factor L⁻ᵀ = diag(1/√h) instead of letting
  // it factor H (the factor is overwritten during a solve, so this is redone every call).
  // Only valid with g0 = 0: eiquadprog's provided-inverse start point has the sign of +H⁻¹g0.
  void provide_diagonal_inverse() {
    solver.m_J.setZero(n, n);
    solver.m_J.diagonal() = H.diagonal().cwiseSqrt().cwiseInverse();
    solver.is_inverse_provided_ = true;
  }
};

Controller::Controller(std::shared_ptr<RobotModel> robot, ControllerConfig config)
    : robot_(std::move(robot)), config_(std::move(config)), dense_(dense::kernels()) {
  if (!robot_) throw std::invalid_argument("robot must not be None");
  nv_ = robot_->nv();
  na_ = robot_->na();
  const ControllerConfig& cfg = config_;
  nc_max_ = static_cast<int>(cfg.contact_frames.size());
  if (nc_max_ == 0) throw std::invalid_argument("at least one contact frame is needed");
  if (cfg.local_rows.size() != cfg.contact_frames.size())
    throw std::invalid_argument("local_rows must have one (B, c) pair per contact frame");
  int max_rows = 0;
  for (int i = 0; i < nc_max_; ++i) {
    check_index(cfg.contact_frames[i], robot_->nframes(), "contact frame");
    const ContactRows& rows = cfg.local_rows[i];
    if (rows.B.cols() != 6 || rows.B.rows() != rows.c.size() || rows.B.rows() == 0)
      throw std::invalid_argument("local_rows[" + std::to_string(i) + "]: B must be k x 6 and c of length k >= 1");
    if (!rows.B.allFinite() || !rows.c.allFinite())
      throw std::invalid_argument("local_rows[" + std::to_string(i) + "] must be finite");
    max_rows += static_cast<int>(rows.B.rows()) + 1;  // + a normal force limit row
  }
  auto check_size = [](const VectorXd& x, int n, const char* name) {
    if (x.size() != n)
      throw std::invalid_argument(std::string(name) + " must have length " + std::to_string(n) + ", got " +
                                  std::to_string(x.size()));
  };
  check_size(cfg.joint_kp, na_, "joint_kp");
  check_size(cfg.joint_kd, na_, "joint_kd");
  check_size(cfg.torque_limit, na_, "torque_limit");
  check_size(cfg.default_posture, na_, "default_posture");
  for (int dof : cfg.actuator_dofs) check_index(dof, na_, "actuator dof");
  const auto finite = [](double x) { return std::isfinite(x); };
  if (!finite(cfg.tolerance) || !finite(cfg.qdd_weight) || !finite(cfg.tau_weight) ||
      !cfg.contact_weights.allFinite() || !cfg.residual_weights.allFinite() || !(cfg.tolerance >= 0.0) ||
      !(cfg.qdd_weight > 0.0) || !(cfg.tau_weight >= 0.0) || !(cfg.contact_weights.array() > 0.0).all() ||
      !(cfg.residual_weights.array() >= 0.0).all())
    throw std::invalid_argument(
        "weights must be finite with qdd_weight > 0 (eq 20 is then SPD), contact_weights > 0 (eq 6 strictly "
        "convex), tau_weight, residual_weights, tolerance >= 0");
  if (!cfg.joint_kp.allFinite() || !cfg.joint_kd.allFinite() || !cfg.default_posture.allFinite())
    throw std::invalid_argument("joint_kp, joint_kd and default_posture must be finite");
  if (cfg.torque_limit.hasNaN() || !(cfg.torque_limit.array() >= 0.0).all())
    throw std::invalid_argument("torque_limit must be >= 0 (inf = unlimited)");
  qdd_weights_ = VectorXd::Constant(nv_, cfg.qdd_weight);
  for (size_t i = 0; i < cfg.posture_dofs.size(); ++i) {
    const int dof = cfg.posture_dofs[i];
    if (dof < 6 || dof >= nv_ || std::count(cfg.posture_dofs.begin(), cfg.posture_dofs.begin() + i, dof) > 0)
      throw std::invalid_argument("posture dofs must be distinct joint dofs in [6, nv)");
    qdd_weights_[dof] *= cfg.posture_weight;
  }
  if (!cfg.posture_dofs.empty() &&
      !(finite(cfg.posture_weight) && finite(cfg.posture_kp) && finite(cfg.posture_kd) && cfg.posture_weight > 0.0 &&
        cfg.posture_kp >= 0.0 && cfg.posture_kd >= 0.0))
    throw std::invalid_argument("posture weight must be > 0 and kp, kd >= 0 (finite)");
  qdd_reference_ = VectorXd::Zero(nv_);

  const int n_max = 6 * nc_max_;
  const int k_max = 2 * n_max;  // every contact frame in support and in swing
  support_.reserve(nc_max_);
  swing_.reserve(nc_max_);
  f_max_.assign(nc_max_, kNaN);
  K_ = MatrixXd::Zero(6, n_max);
  B_ = MatrixXd::Zero(max_rows, n_max);
  c_ = VectorXd::Zero(max_rows);
  J_ = MatrixXd::Zero(k_max, nv_);
  drift_ = VectorXd::Zero(k_max);
  foot_acc_ = VectorXd::Zero(k_max);
  task_force_ = VectorXd::Zero(nv_);
  J_task_ = Matrix6x::Zero(6, nv_);
  F_ = VectorXd::Zero(n_max);
  KtQ_ = Eigen::Matrix<double, Eigen::Dynamic, 6>::Zero(n_max, 6);
  KWinv_ = Eigen::Matrix<double, 6, Eigen::Dynamic>::Zero(6, n_max);
  X_ = MatrixXd::Zero(dense::padded_rows(nv_ + k_max), nv_);
  y_ = VectorXd::Zero(X_.rows());
  r_ = VectorXd::Zero(X_.rows());
  A_ = MatrixXd::Zero(nv_, nv_);
  qdd_ = VectorXd::Zero(nv_);
  delta_ = VectorXd::Zero(nv_);
  inv_diag_ = VectorXd::Zero(nv_);
  tau_ff_ = VectorXd::Zero(na_);
  joint_rows_ = VectorXd::Zero(na_);
  f_joint_ = VectorXd::Zero(na_);
  tau_raw_ = VectorXd::Zero(na_);
  lever_ = Eigen::Matrix3Xd::Zero(3, nc_max_);
  external_ = VectorXd::Zero(nv_);
  // Eq (18)'s equalities count as dependent below 1e-10 of the largest pivot (their entries are
  // masses, lever arms and Jacobians of order 1-100): both legs straight make them so.
  equality_qr_.setThreshold(1e-10);
}

Controller::~Controller() = default;

Controller::QPWorkspace& Controller::workspace(int kind, int n, int n_eq, int n_in) {
  for (auto& ws : workspaces_)
    if (ws->kind == kind && ws->n == n && ws->n_eq == n_eq && ws->n_in == n_in) return *ws;
  workspaces_.emplace_back(new QPWorkspace(kind, n, n_eq, n_in));
  return *workspaces_.back();
}

// Stage 1 (DBFCController.formulate): K, u of eq (1)-(5) with the task offsets of eq (21);
// B, c of eq (8) (the contact's local rows rotated to world axes, plus F_z <= f_max rows);
// J, J̇q̇, P̈_des of every constrained foot for eq (19)/(35); Σ J_taskᵀ W_task of eq (22).
void Controller::formulate(const StepCommand& cmd) {
  const RobotModel& robot = *robot_;
  if (cmd.n_contacts < 1) throw std::invalid_argument("at least one supporting contact is needed");
  if (cmd.n_contacts > nc_max_ || cmd.n_swing > nc_max_)
    throw std::invalid_argument("more contacts than contact frames (each may appear once)");
  nc_ = cmd.n_contacts;
  ns_ = cmd.n_swing;
  support_.clear();
  for (int i = 0; i < nc_; ++i) {
    check_index(cmd.contacts[i], nc_max_, "contact");
    const int index = static_cast<int>(cmd.contacts[i]);
    if (std::find(support_.begin(), support_.end(), index) != support_.end())
      throw std::invalid_argument("contact " + std::to_string(index) + " is listed twice");
    support_.push_back(index);
  }
  swing_.clear();
  for (int j = 0; j < ns_; ++j) {
    check_index(cmd.swing_contacts[j], nc_max_, "swing contact");
    const int index = static_cast<int>(cmd.swing_contacts[j]);
    if (std::find(swing_.begin(), swing_.end(), index) != swing_.end())
      throw std::invalid_argument("swing contact " + std::to_string(index) + " is listed twice");
    swing_.push_back(index);
  }
  std::fill(f_max_.begin(), f_max_.begin() + nc_, kNaN);
  for (int l = 0; l < cmd.n_force_limits; ++l) {
    check_index(cmd.force_limit_contacts[l], nc_max_, "force limit contact");
    const auto slot = std::find(support_.begin(), support_.end(), static_cast<int>(cmd.force_limit_contacts[l]));
    if (slot == support_.end())
      throw std::invalid_argument("normal force limit for contact " + std::to_string(cmd.force_limit_contacts[l]) +
                                  ", which is not a supporting contact");
    double& f_max = f_max_[static_cast<size_t>(slot - support_.begin())];
    if (!std::isnan(f_max)) throw std::invalid_argument("a contact has two normal force limits");
    f_max = cmd.force_limits[l];
  }

  const int n = 6 * nc_;
  n_rows_ = 0;
  for (int i = 0; i < nc_; ++i)
    n_rows_ += static_cast<int>(config_.local_rows[support_[i]].c.size()) + (std::isnan(f_max_[i]) ? 0 : 1);

  const Vector3& com = robot.com();
  auto B = B_.topLeftCorner(n_rows_, n);
  B.setZero();
  int row = 0;
  Matrix3 R;
  Vector3 p;
  for (int i = 0; i < nc_; ++i) {
    const int frame = config_.contact_frames[support_[i]];
    const ContactRows& local = config_.local_rows[support_[i]];
    const int k = static_cast<int>(local.c.size());
    robot.frame_placement(frame, R, p);
    // rotate_rows: f_local = blkdiag(Rᵀ, Rᵀ) f_world, so B_world = [B_F Rᵀ, B_M Rᵀ].
    B.block(row, 6 * i, k, 3).noalias() = local.B.leftCols<3>() * R.transpose();
    B.block(row, 6 * i + 3, k, 3).noalias() = local.B.rightCols<3>() * R.transpose();
    c_.segment(row, k) = local.c;
    row += k;
    if (!std::isnan(f_max_[i])) {
      // [0 0 1 0 0 0] Rᵀ: F_z in the contact frame <= f_max.
      B.block(row, 6 * i, 1, 3) = R.col(2).transpose();
      c_[row] = f_max_[i];
      ++row;
    }
    // K = [D_1; D_2] of eq (2)-(3): identity blocks, (P_i - C)× in rows 3-5.
    const Vector3 r = p - com;
    lever_.col(i) = r;
    auto Ki = K_.middleCols<6>(6 * i);
    Ki.setZero();
    Ki.topLeftCorner<3, 3>().setIdentity();
    Ki.bottomRightCorner<3, 3>().setIdentity();
    Ki(3, 1) = -r.z();
    Ki(3, 2) = r.y();
    Ki(4, 0) = r.z();
    Ki(4, 2) = -r.x();
    Ki(5, 0) = -r.y();
    Ki(5, 1) = r.x();
    robot.frame_jacobian(frame, J_.middleRows<6>(6 * i));
    drift_.segment<6>(6 * i) = robot.frame_bias_acceleration(frame);
    foot_acc_.segment<6>(6 * i).setZero();
  }
  for (int j = 0; j < ns_; ++j) {
    const int frame = config_.contact_frames[swing_[j]];
    const int at = 6 * (nc_ + j);
    robot.frame_jacobian(frame, J_.middleRows<6>(at));
    drift_.segment<6>(at) = robot.frame_bias_acceleration(frame);
    foot_acc_.segment<6>(at) = Eigen::Map<const Vector6>(cmd.swing_accelerations + 6 * j);
  }

  // u of eq (5) with the task offsets of eq (21); Σ J_taskᵀ W_task for eq (22).
  u_.head<3>() = robot.mass() * (Eigen::Map<const Vector3>(cmd.com_acceleration) - robot.gravity());
  u_.tail<3>() = Eigen::Map<const Vector3>(cmd.angular_momentum_rate);
  task_force_.setZero();
  for (int t = 0; t < cmd.n_tasks; ++t) {
    check_index(cmd.task_frames[t], robot.nframes(), "task frame");
    const int frame = static_cast<int>(cmd.task_frames[t]);
    const double* point_in = cmd.task_points + 3 * t;
    const int n_nan = std::isnan(point_in[0]) + std::isnan(point_in[1]) + std::isnan(point_in[2]);
    if (n_nan != 0 && n_nan != 3)
      throw std::invalid_argument("task point " + std::to_string(t) + " must be all NaN (frame origin) or finite");
    const Vector3 point = n_nan == 3 ? robot.frame_position(frame) : Vector3(Eigen::Map<const Vector3>(point_in));
    const Eigen::Map<const Vector6> wrench(cmd.task_wrenches + 6 * t);
    robot.point_jacobian(frame, point, J_task_);
    task_force_.noalias() += J_task_.transpose() * wrench;
    u_.head<3>() += wrench.head<3>();
    u_.tail<3>() += (point - com).cross(wrench.head<3>()) + wrench.tail<3>();
  }

  // q̈_ref of the posture reference: kp (q_des - q) - kd q̇ on its joints, q_des of eq (25).
  const ControllerConfig& cfg = config_;
  const double* q_des = cmd.joint_targets != nullptr ? cmd.joint_targets : cfg.default_posture.data();
  for (int dof : cfg.posture_dofs) {
    const int j = dof - 6;
    qdd_reference_[dof] = cfg.posture_kp * (q_des[j] - robot.q()[7 + j]) - cfg.posture_kd * robot.v()[dof];
  }
}

// ContactSolution: F̂ with its residual ||K F̂ - u|| and violation max(B F̂ - c, 0).
void Controller::contact_solution(const VectorXd& F, ContactPath path, const char* status) {
  const int n = 6 * nc_;
  F_.head(n) = F.head(n);
  path_ = path;
  status_ = status;
  const auto Fn = F_.head(n);
  violation_ = std::max((B_.topLeftCorner(n_rows_, n) * Fn - c_.head(n_rows_)).maxCoeff(), 0.0);
  residual_ = (K_.leftCols(n) * Fn - u_).norm();
}

// Stage 2 (ContactWrenchQP.solve), eq (6)-(15):
// - single support: F̂ = K⁻¹u when it satisfies B F <= c (to the tolerance);
// - otherwise min Fᵀ W F s.t. K F = u, B F <= c (6)-(8), accepted if ||K F̂ - u|| <= tol·max(1, |u|);
// - otherwise the constrained least squares min (KF - u)ᵀQ(KF - u) + FᵀWF s.t. B F <= c (14)-(15);
// - should that fail too, an equal share of the vertical load per contact (never NaN).
void Controller::solve_contact_qp() {
  const int n = 6 * nc_;
  const double tol = config_.tolerance;
  const auto K = K_.leftCols(n);
  const auto B = B_.topLeftCorner(n_rows_, n);
  const auto c = c_.head(n_rows_);
  if (nc_ == 1) {
    // K = [[I, 0], [r×, I]]: K⁻¹u = [u_F; u_M - r × u_F].
    VectorXd& F = F_;
    F.head<3>() = u_.head<3>();
    F.segment<3>(3) = u_.tail<3>() - lever_.col(0).cross(u_.head<3>());
    if ((B * F.head(n) - c).maxCoeff() <= tol) {
      contact_solution(F_, ContactPath::direct, "direct");
      return;
    }
  } else {
    // The minimum of eq (6) under K F = u alone, F = W⁻¹Kᵀ(KW⁻¹Kᵀ)⁻¹u, is the QP's optimum whenever
    // it meets B F <= c (a strictly convex problem: the one minimum over a larger set, inside the
    // smaller). It is the point eiquadprog starts its active-set search from; standing, the
    // search usually has nothing to add, and this skips it for a 6 x 6 Cholesky factorisation.
    auto KWinv = KWinv_.leftCols(n);
    for (int i = 0; i < nc_; ++i)
      KWinv.middleCols<6>(6 * i).noalias() = K.middleCols<6>(6 * i) * config_.contact_weights.cwiseInverse().asDiagonal();
    llt_K_.compute(KWinv * K.transpose());
    if (llt_K_.info() == Eigen::Success) {
      F_.head(n).noalias() = KWinv.transpose() * llt_K_.solve(u_);
      // contact_solution computes max(B F - c, 0) itself: the test needs no product of its own.
      contact_solution(F_, ContactPath::qp, status_name(eiquadprog::solvers::EIQUADPROG_FAST_OPTIMAL));
      if (violation_ <= 0.0 && residual_ <= tol * std::max(1.0, u_.norm())) return;
    }
    QPWorkspace& ws = workspace(QPWorkspace::kContactQP, n, 6, n_rows_);
    if (!ws.initialised) {  // H = 2W of eq (6) is constant per shape
      for (int i = 0; i < nc_; ++i) ws.H.diagonal().segment<6>(6 * i) = 2.0 * config_.contact_weights;
      ws.initialised = true;
    }
    ws.CE = K;
    ws.ce0 = -u_;
    ws.CI = -B;
    ws.ci0 = c;
    ws.provide_diagonal_inverse();
    const EiquadprogFast_status status = ws.solve();
    if (status == eiquadprog::solvers::EIQUADPROG_FAST_OPTIMAL) {
      contact_solution(ws.x, ContactPath::qp, status_name(status));
      if (residual_ <= tol * std::max(1.0, u_.norm())) return;
    }
  }
  // Eq (14): H = 2(KᵀQK + W), g = -2KᵀQu, subject to B F <= c only.
  QPWorkspace& ws = workspace(QPWorkspace::kLeastSquares, n, 0, n_rows_);
  auto KtQ = KtQ_.topRows(n);
  KtQ.noalias() = K.transpose() * config_.residual_weights.asDiagonal();
  ws.H.noalias() = KtQ * K;
  for (int i = 0; i < nc_; ++i) ws.H.diagonal().segment<6>(6 * i) += config_.contact_weights;
  ws.H *= 2.0;
  ws.g0.noalias() = -2.0 * KtQ * u_;
  ws.CI = -B;
  ws.ci0 = c;
  ws.solver.is_inverse_provided_ = false;
  const EiquadprogFast_status status = ws.solve();
  if (status == eiquadprog::solvers::EIQUADPROG_FAST_OPTIMAL && ws.x.allFinite()) {
    contact_solution(ws.x, ContactPath::least_squares, status_name(status));
    return;
  }
  // equal_load_share: each contact carries u_z / n (if positive) along world z.
  VectorXd& F = F_;
  F.head(n).setZero();
  for (int i = 0; i < nc_; ++i) F[6 * i + 2] = std::max(u_[2], 0.0) / nc_;
  contact_solution(F_, ContactPath::failed, status_name(status));
}

// Stage 3 (DBFCInverseDynamics.solve), eq (19)-(20) with the VMC reaction (22) and swing feet (35):
// z = [q̈; τ] = (GᵀG + W)⁻¹Gᵀf through its Schur complement on q̈,
//     (M_bᵀM_b + γ M_jᵀM_j + JᵀJ + w_q I) q̈ = M_bᵀf_b + γ M_jᵀf_j + Jᵀf_c,   γ = w_τ/(1 + w_τ),
//     τ = (M_j q̈ - f_j)/(1 + w_τ),
// with f = [-N + J_cᵀF̂ - Σ J_taskᵀW_task; P̈_des - J̇q̇]; the residual is ||G z - f||. The reference
// (DBFCInverseDynamics.solve) stops after the Cholesky solve; the refinement step below is the
// one deliberate difference (see dense::regularized_least_squares).
void Controller::solve_inverse_dynamics() {
  const RobotModel& robot = *robot_;
  const MatrixXd& M = robot.M();
  const VectorXd& N = robot.N();
  const int n = 6 * nc_;
  const int k = 6 * (nc_ + ns_);
  const int m = nv_ + k;
  const double w_tau = config_.tau_weight;
  const double gamma = w_tau / (1.0 + w_tau);
  const double sqrt_gamma = std::sqrt(gamma);

  external_.noalias() = J_.topRows(n).transpose() * F_.head(n);
  external_ -= task_force_;

  auto X = X_.topRows(m);
  auto y = y_.head(m);
  X.topRows<6>() = M.topRows<6>();
  X.middleRows(6, na_) = sqrt_gamma * M.bottomRows(na_);
  X.bottomRows(k) = J_.topRows(k);
  y.head<6>() = external_.head<6>() - N.head<6>();
  f_joint_ = external_.tail(na_) - N.tail(na_);
  y.segment(6, na_) = sqrt_gamma * f_joint_;
  y.tail(k) = foot_acc_.head(k) - drift_.head(k);

  // Rows m..rows-1 of X and y are zero: they add exact zeros to every product below.
  const int rows = dense::padded_rows(m);
  X_.middleRows(m, rows - m).setZero();
  y_.segment(m, rows - m).setZero();
  const int ldx = static_cast<int>(X_.rows());
  const double* reference = config_.posture_dofs.empty() ? nullptr : qdd_reference_.data();
  if (!dense::regularized_least_squares(dense_, X_.data(), ldx, rows, nv_, y_.data(), qdd_weights_.data(), reference,
                                        qdd_.data(), A_.data(), r_.data(), delta_.data(), inv_diag_.data()))
    throw std::runtime_error("eq (20) system is not positive definite: non-finite model terms?");

  // joint_rows = M_j q̈ - f_j; τ = joint_rows / (1 + w_τ).
  joint_rows_.noalias() = M.bottomRows(na_) * qdd_;
  joint_rows_ -= f_joint_;
  tau_ff_ = joint_rows_ / (1.0 + w_tau);
  // G z - f: base and foot rows are rows of X q̈ - y (the norm ignores the sign); joint rows are
  // γ (M_j q̈ - f_j).
  dense_.residual(X_.data(), ldx, rows, nv_, qdd_.data(), y_.data(), r_.data());
  r_.segment(6, na_) = gamma * joint_rows_;
  dynamics_residual_ = r_.head(m).norm();
}

// Stage 4 (DBFCController.finish): joint feedback of eq (25), clipping, packaging.
void Controller::finish(const StepCommand& cmd, StepResult& res) {
  const RobotModel& robot = *robot_;
  const auto q = robot.q().tail(na_);
  const auto qd = robot.v().tail(na_);
  const ControllerConfig& cfg = config_;
  res.tau_fb.resize(na_);
  if (cmd.joint_targets != nullptr)
    res.tau_fb = cfg.joint_kp.cwiseProduct(Eigen::Map<const VectorXd>(cmd.joint_targets, na_) - q);
  else
    res.tau_fb = cfg.joint_kp.cwiseProduct(cfg.default_posture - q);
  if (cmd.joint_velocity_targets != nullptr)
    res.tau_fb += cfg.joint_kd.cwiseProduct(Eigen::Map<const VectorXd>(cmd.joint_velocity_targets, na_) - qd);
  else
    res.tau_fb += cfg.joint_kd.cwiseProduct(-qd);

  const int n = 6 * nc_;
  res.tau_ff = tau_ff_;
  VectorXd& tau_raw = tau_raw_;
  tau_raw = tau_ff_ + res.tau_fb;
  if (!tau_raw.allFinite() || !F_.head(n).allFinite() || !qdd_.allFinite())
    throw std::runtime_error("non-finite torques from finite inputs: please report this state");
  const VectorXd& limit = cfg.torque_limit;
  res.tau = tau_raw.cwiseMax(-limit).cwiseMin(limit);
  res.clipped = (tau_raw.cwiseAbs().array() > (limit.array() + kClipSlack)).matrix();
  res.ctrl.resize(static_cast<Eigen::Index>(cfg.actuator_dofs.size()));
  for (size_t i = 0; i < cfg.actuator_dofs.size(); ++i) res.ctrl[i] = res.tau[cfg.actuator_dofs[i]];
  res.wrenches = F_.head(n);
  res.n_contacts = nc_;
  res.path = path_;
  res.status = status_;
  res.residual = residual_;
  res.violation = violation_;
  res.qdd = qdd_;
  res.dynamics_residual = dynamics_residual_;
  res.centroidal_target = u_;
  res.com_acceleration = Eigen::Map<const Vector3>(cmd.com_acceleration);
  res.angular_momentum_rate = Eigen::Map<const Vector3>(cmd.angular_momentum_rate);
}

void Controller::solve(const StepCommand& command, StepResult& result) {
  formulate(command);
  solve_contact_qp();
  solve_inverse_dynamics();
  finish(command, result);
}

// Eq (18)'s QP in z (solve_full_qp) solved in the null space of its first `me` equalities
// CE z + ce0 = 0 (CE_, ce0_): CEᵀΠ = Q R (rank-revealing Householder QR, rank r), z = z_p + Z y with
// Z = Q₂ (orthonormal, n - r columns, CE Z = 0) and z_p = Q₁s₁, R₁₁ᵀs₁ = -(Πᵀce0)₁ (the least-norm
// point of the equalities), then eiquadprog on y alone with the cost and the inequalities carried
// over: ½yᵀZᵀHZy + (Zᵀ(H z_p + g))ᵀy, CI Z y + CI z_p + ci0 >= 0. The same optimum (the QP is
// strictly convex) without eiquadprog taking the equalities one by one (24 for two feet, each a
// Givens sweep over all 41 variables: most of its time), and redundant but consistent equalities
// (both legs straight) are solved as the reference's daqp solves them, not refused. H and CI are
// never formed: their products with Z go through τ = P z + p0 and W's diagonal. Equalities that
// contradict each other are infeasible.
EiquadprogFast_status Controller::solve_in_null_space(int me, int kind, bool least_squares) {
  const int n = nv_ + 6 * nc_, nf = 6 * nc_;
  const auto CE = CE_.topLeftCorner(me, n);
  const auto ce0 = ce0_.head(me);
  equality_qr_.compute(CE.transpose());
  const int r = static_cast<int>(equality_qr_.rank());
  const int nr = n - r;
  pce0_.noalias() = equality_qr_.colsPermutation().transpose() * ce0;  // Πᵀce0
  z_p_.setZero(n);
  z_p_.head(r) = -pce0_.head(r);
  equality_qr_.matrixQR().topLeftCorner(r, r).triangularView<Eigen::Upper>().transpose().solveInPlace(z_p_.head(r));
  // The dependent equalities must hold at z_p too: R₁₂ᵀs₁ = -(Πᵀce0)₂.
  const double scale = std::max(1.0, ce0.cwiseAbs().maxCoeff());
  if (r < me) {
    const auto R12 = equality_qr_.matrixQR().block(0, r, r, me - r);
    if (((R12.transpose() * z_p_.head(r)).eval() + pce0_.tail(me - r)).cwiseAbs().maxCoeff() > 1e-9 * scale)
      return eiquadprog::solvers::EIQUADPROG_FAST_INFEASIBLE;
  }
  z_p_.applyOnTheLeft(equality_qr_.householderQ());
  Z_.setZero(n, nr);
  Z_.bottomRows(nr).setIdentity();
  Z_.applyOnTheLeft(equality_qr_.householderQ());
  const auto Z_F = Z_.bottomRows(nf);
  const auto z_F = z_p_.tail(nf);

  QPWorkspace& ws = workspace(kind, nr, 0, n_rows_ + 2 * n_limited_);
  // H = 2 diag(W_q, W_F) + 2 w_τ PᵀP [+ 2 KᵀQK on F], g = 2 w_τ Pᵀp0 [- 2 KᵀQu on F].
  const double w_tau = config_.tau_weight;
  PZ_.noalias() = P_ * Z_;
  tau_p_ = p0_;
  tau_p_.noalias() += P_ * z_p_;  // τ at z_p
  WZ_ = Z_;
  WZ_.topRows(nv_) *= 2.0 * config_.qdd_weight;
  for (int i = 0; i < nc_; ++i)
    WZ_.middleRows<6>(nv_ + 6 * i).array().colwise() *= 2.0 * config_.contact_weights.array();
  ws.H.noalias() = Z_.transpose() * WZ_;
  ws.H.noalias() += (2.0 * w_tau) * PZ_.transpose() * PZ_;
  ws.g0.noalias() = WZ_.transpose() * z_p_;
  ws.g0.noalias() += (2.0 * w_tau) * PZ_.transpose() * tau_p_;
  if (least_squares) {  // eq (14) in the cost: + (KF - u)ᵀQ(KF - u)
    const auto K = K_.leftCols(nf);
    const auto Q = config_.residual_weights.asDiagonal();
    KZ_.noalias() = K * Z_F;
    Vector6 residual = -u_;
    residual.noalias() += K * z_F;
    ws.H.noalias() += 2.0 * KZ_.transpose() * Q * KZ_;
    ws.g0.noalias() += 2.0 * KZ_.transpose() * (Q * residual);
  }
  // B F <= c; τ_max ∓ τ >= 0.
  const auto B = B_.topLeftCorner(n_rows_, nf);
  ws.CI.topRows(n_rows_).noalias() = -B * Z_F;
  ws.ci0.head(n_rows_) = c_.head(n_rows_);
  ws.ci0.head(n_rows_).noalias() -= B * z_F;
  const VectorXd& limit = config_.torque_limit;
  int row = n_rows_;
  for (int j = 0; j < na_; ++j) {
    if (!std::isfinite(limit[j])) continue;
    ws.CI.row(row) = -PZ_.row(j);
    ws.ci0[row++] = limit[j] - tau_p_[j];
    ws.CI.row(row) = PZ_.row(j);
    ws.ci0[row++] = limit[j] + tau_p_[j];
  }
  EiquadprogFast_status status;
  if (nr == 0) {  // the equalities alone fix z: feasible or not
    status = ws.ci0.size() == 0 || ws.ci0.minCoeff() >= -1e-9 ? eiquadprog::solvers::EIQUADPROG_FAST_OPTIMAL
                                                               : eiquadprog::solvers::EIQUADPROG_FAST_INFEASIBLE;
  } else {
    ws.solver.is_inverse_provided_ = false;
    status = ws.solve();
  }
  z_ = z_p_;
  if (nr > 0) z_.noalias() += Z_ * ws.x;
  return status;
}

// The joint QP of eq (18) (WholeBodyQP.solve) over x = [q̈; τ; F]:
//     min  q̈ᵀW_q q̈ + τᵀW_τ τ + FᵀW_F F
//     s.t. M q̈ - S τ - J_cᵀF = -N - Σ J_taskᵀW_task     (16) with the VMC reaction (22)
//          J q̈ = P̈_des - J̇q̇                               (17), (35)
//          K F = u                                        (1), (21)
//          B F <= c,  |τ| <= τ_max                          (8), actuator limits
// accepted if ||K F - u|| <= 1e-4·max(1, |u|); otherwise K F = u moves into the cost as in eq (14);
// should that fail too, F is the equal load share and q̈ = τ = 0 (never NaN). W_q, W_τ are the
// controller's qdd_weight, tau_weight (the reference's WholeBodyQP keeps its own defaults 1e-6,
// 1e-8 whatever the controller's: the same numbers with the default weights).
//
// The joint rows of (16) give τ exactly, τ = P z + p0 with z = [q̈; F], P = [M_j, -J_c,jᵀ],
// p0 = N_j + Σ J_task,jᵀW_task, so τ is substituted out: the same optimum from a QP in z with
// 6 + k + 6 equalities instead of nv + k + 6 (41 variables instead of 64 for two feet), about 3x
// faster in eiquadprog; and those equalities are eliminated in turn (solve_in_null_space: eiquadprog
// on the 17 free variables for two feet, 2x faster again). Joints with an infinite torque limit get
// no limit rows (the reference passes +inf bounds: the same problem).
void Controller::solve_full_qp(const StepCommand& command, StepResult& result) {
  if (!config_.posture_dofs.empty())
    throw std::invalid_argument("the posture reference is a term of eq (20): the two-stage step only");
  formulate(command);
  const RobotModel& robot = *robot_;
  const MatrixXd& M = robot.M();
  const VectorXd& N = robot.N();
  const int nf = 6 * nc_;
  const int k = 6 * (nc_ + ns_);
  const int n = nv_ + nf;  // z = [q̈; F]
  const VectorXd& limit = config_.torque_limit;
  n_limited_ = 0;
  for (int j = 0; j < na_; ++j) n_limited_ += std::isfinite(limit[j]) ? 1 : 0;
  const auto K = K_.leftCols(nf);
  const auto J_c = J_.topRows(nf);

  // τ = P z + p0.
  P_.resize(na_, n);  // no allocation once the shape repeats
  P_.leftCols(nv_) = M.bottomRows(na_);
  P_.rightCols(nf).noalias() = -J_c.rightCols(na_).transpose();
  p0_ = N.tail(na_) + task_force_.tail(na_);

  // Equalities: base rows of (16), M_b q̈ - J_c,bᵀF + N_b + t_b = 0; (17), J q̈ + J̇q̇ - P̈_des = 0;
  // then K F = u (the least-squares QP leaves it out).
  const int me = 6 + k;
  CE_.setZero(me + 6, n);  // no allocation once the shape repeats
  ce0_.resize(me + 6);
  CE_.topLeftCorner(6, nv_) = M.topRows<6>();
  CE_.block(0, nv_, 6, nf).noalias() = -J_c.leftCols<6>().transpose();
  ce0_.head<6>() = N.head<6>() + task_force_.head<6>();
  CE_.block(6, 0, k, nv_) = J_.topRows(k);
  ce0_.segment(6, k) = drift_.head(k) - foot_acc_.head(k);
  CE_.block(me, nv_, 6, nf) = K;
  ce0_.tail<6>() = -u_;

  EiquadprogFast_status status = solve_in_null_space(me + 6, QPWorkspace::kFullQP, false);
  ContactPath path = ContactPath::qp;
  if (!(status == eiquadprog::solvers::EIQUADPROG_FAST_OPTIMAL &&
        (K * z_.tail(nf) - u_).norm() <= 1e-4 * std::max(1.0, u_.norm()))) {
    status = solve_in_null_space(me, QPWorkspace::kFullLeastSquares, true);
    path = ContactPath::least_squares;
  }
  const VectorXd& z = z_;
  if (status == eiquadprog::solvers::EIQUADPROG_FAST_OPTIMAL && z.allFinite()) {
    qdd_ = z.head(nv_);
    F_.head(nf) = z.tail(nf);
    tau_ff_.noalias() = P_ * z;
    tau_ff_ += p0_;
    contact_solution(F_, path, status_name(status));
    // ||A_eq x - b_eq|| over (16) and (17) with x = [q̈; τ; F], as the reference reports it.
    auto r = r_.head(nv_ + k);
    r.head(nv_).noalias() = M * qdd_;
    r.head(nv_).noalias() -= J_c.transpose() * F_.head(nf);
    r.head(nv_) += N + task_force_;
    r.segment(6, na_) -= tau_ff_;
    r.tail(k).noalias() = J_.topRows(k) * qdd_;
    r.tail(k) += drift_.head(k) - foot_acc_.head(k);
    dynamics_residual_ = r.norm();
  } else {
    // No q̈, τ, F meets (16)-(17), the contacts and the torque limits together: the two-stage
    // step (its torques clipped in finish), as DBFCController.solve falls back, not zero torque.
    const std::string failed = status_name(status);
    solve_contact_qp();
    solve_inverse_dynamics();
    fallback_status_ = "joint QP " + failed + "; two-stage " + status_;
    status_ = fallback_status_.c_str();
  }
  finish(command, result);
}

}  // namespace dbfc
