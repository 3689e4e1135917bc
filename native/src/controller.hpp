// One DBFC control step (Stephens & Atkeson 2010, Fig. 1), compiled: a twin of
// dbfc_gym.controller.DBFCController.solve with the same numbers.
//
//     centroidal model K F = u with task offsets              eq (1)-(5), (21)
//     contact wrenches F̂ (direct, QP or least squares)        eq (6)-(15)
//     z = [q̈, τ_ff] by the weighted pseudo-inverse            eq (19)-(20), (22), (35)
//       or q̈, τ, F together: the constrained QP               eq (18)
//     τ = τ_ff + τ_fb, clipped to the actuator limits          eq (25)
//
// Every buffer is sized at construction (for all contacts in support and in swing at once) or
// on the first call with a new problem shape, so a step allocates only its result.
#pragma once

#include "dense.hpp"
#include "robot_model.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/QR>
#include <eiquadprog/eiquadprog-fast.hpp>

#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace eiquadprog {
namespace solvers {
class EiquadprogFast;
}
}  // namespace eiquadprog

namespace dbfc {

using Eigen::MatrixXd;
using Eigen::VectorXd;

// Which branch produced F̂ (dbfc_gym.contact_qp.ContactPath).
enum class ContactPath : int { direct = 0, qp = 1, least_squares = 2, failed = 3 };

// Contact constraint rows B f <= c (eq 8-13) on the local wrench f = [F; M] in the contact frame,
// as ContactSurface.local_inequalities gives them.
struct ContactRows {
  MatrixXd B;  // k x 6
  VectorXd c;  // k
};

struct ControllerConfig {
  std::vector<int> contact_frames;
  std::vector<ContactRows> local_rows;
  Vector6 contact_weights;   // diag of W per contact, eq (6)/(14)
  Vector6 residual_weights;  // diag of Q, eq (14)
  double tolerance = 1e-6;
  double qdd_weight = 1e-6;  // W of eq (20) on q̈
  double tau_weight = 1e-8;  // W of eq (20) on τ
  VectorXd joint_kp, joint_kd, torque_limit, default_posture;  // na each
  std::vector<int> actuator_dofs;                             // nu
  // Posture reference of eq (20) (dbfc_gym.inverse_dynamics.PostureReference): velocity indices of
  // the joints held, their W as a multiple of qdd_weight, q̈_ref = kp (q_des - q) - kd q̇. None held:
  // the paper's eq (20).
  std::vector<int> posture_dofs;
  double posture_weight = 1.0, posture_kp = 0.0, posture_kd = 0.0;
};

// The command of one step, as raw views (validated by the caller: sizes are checked again here).
struct StepCommand {
  const int64_t* contacts = nullptr;  // indices into contact_frames, supporting, in order
  int n_contacts = 0;
  const double* com_acceleration = nullptr;       // 3
  const double* angular_momentum_rate = nullptr;  // 3
  const int64_t* task_frames = nullptr;           // frame ids
  const double* task_points = nullptr;            // n x 3 row-major; a NaN row = frame origin
  const double* task_wrenches = nullptr;          // n x 6 row-major
  int n_tasks = 0;
  const int64_t* swing_contacts = nullptr;     // indices into contact_frames
  const double* swing_accelerations = nullptr;  // m x 6 row-major
  int n_swing = 0;
  const int64_t* force_limit_contacts = nullptr;  // indices into contact_frames, in support
  const double* force_limits = nullptr;
  int n_force_limits = 0;
  const double* joint_targets = nullptr;           // na, or null = default posture
  const double* joint_velocity_targets = nullptr;  // na, or null = none (q̇_des = 0)
};

struct StepResult {
  VectorXd tau, ctrl, tau_ff, tau_fb;
  Eigen::Matrix<bool, Eigen::Dynamic, 1> clipped;
  VectorXd wrenches;  // 6 n_contacts: [F; M] per contact, world axes, moment about the frame
  int n_contacts = 0;
  ContactPath path = ContactPath::failed;
  std::string status;
  double residual = 0.0;   // ||K F̂ - u||
  double violation = 0.0;  // max(B F̂ - c, 0)
  VectorXd qdd;
  double dynamics_residual = 0.0;  // ||G z - f||
  Vector6 centroidal_target = Vector6::Zero();  // u
  Vector3 com_acceleration = Vector3::Zero();       // the command's C̈_des [m/s²]
  Vector3 angular_momentum_rate = Vector3::Zero();  // the command's L̇_des [N·m]
};

class Controller {
 public:
  Controller(std::shared_ptr<RobotModel> robot, ControllerConfig config);
  ~Controller();
  Controller(const Controller&) = delete;
  Controller& operator=(const Controller&) = delete;

  // The two-stage DBFC step at the robot's last update: contact QP, then eq (20).
  void solve(const StepCommand& command, StepResult& result);
  // The joint QP of eq (18) (pyramid friction, torque limits as inequalities).
  void solve_full_qp(const StepCommand& command, StepResult& result);

  const std::shared_ptr<RobotModel>& robot() const { return robot_; }
  const ControllerConfig& config() const { return config_; }
  int n_contact_frames() const { return static_cast<int>(config_.contact_frames.size()); }

 private:
  struct QPWorkspace;
  void formulate(const StepCommand& command);
  void solve_contact_qp();
  void solve_inverse_dynamics();
  void finish(const StepCommand& command, StepResult& result);
  QPWorkspace& workspace(int kind, int n, int n_eq, int n_in);
  eiquadprog::solvers::EiquadprogFast_status solve_in_null_space(int me, int kind, bool least_squares);
  void contact_solution(const VectorXd& F, ContactPath path, const char* status);

  std::shared_ptr<RobotModel> robot_;
  ControllerConfig config_;
  int nv_, na_, nc_max_;

  // Stage 1 (formulate): sized for every contact frame in support (+ every one in swing).
  int nc_ = 0, ns_ = 0, n_rows_ = 0;
  std::vector<int> support_, swing_;
  std::vector<double> f_max_;  // per support slot, NaN = no limit
  MatrixXd K_, B_;             // 6 x 6nc, rows x 6nc
  Eigen::Matrix3Xd lever_;     // P_i - C per support
  VectorXd c_;
  Vector6 u_;
  MatrixXd J_;  // 6(nc + ns) x nv: supports first (J_contact), then swing feet
  VectorXd drift_, foot_acc_;
  VectorXd task_force_;  // Σ J_taskᵀ W_task
  Matrix6x J_task_;

  // Stage 2 (contact QP).
  VectorXd F_;
  Eigen::Matrix<double, Eigen::Dynamic, 6> KtQ_;  // Kᵀ Q of eq (14)
  Eigen::Matrix<double, 6, Eigen::Dynamic> KWinv_;  // K W⁻¹ of the equality-constrained optimum
  Eigen::LLT<Matrix6> llt_K_;                        // of K W⁻¹ Kᵀ
  ContactPath path_ = ContactPath::failed;
  const char* status_ = "";
  std::string fallback_status_;  // the joint QP's failure and the two-stage step's status
  double residual_ = 0.0, violation_ = 0.0;
  std::vector<std::unique_ptr<QPWorkspace>> workspaces_;

  // Stage 3 (eq 20): X = [M_b; √γ M_j; J], y, A = XᵀX + w_q I and its Cholesky factor (in place).
  // X, y and r have dense::padded_rows rows, those past the step's own kept zero.
  const dense::Kernels& dense_;
  MatrixXd X_, A_;
  VectorXd y_, qdd_, delta_, inv_diag_, tau_ff_, joint_rows_, f_joint_, tau_raw_, r_, external_;
  VectorXd qdd_weights_, qdd_reference_;  // W_q (nv) and, with a posture reference, q̈_ref (nv)

  // Eq (18): τ = P [q̈; F] + p0 (the joint rows of eq 16); its equalities CE z + ce0 = 0, their QR,
  // null space Z (with 2W Z, P Z, K Z), least-norm point z_p, τ there, and the solution z
  // (solve_in_null_space).
  MatrixXd P_;
  VectorXd p0_;
  int n_limited_ = 0;  // joints with a finite torque limit (two inequality rows each)
  MatrixXd CE_;
  VectorXd ce0_, pce0_;
  Eigen::ColPivHouseholderQR<MatrixXd> equality_qr_;
  MatrixXd Z_, WZ_, PZ_;
  Eigen::Matrix<double, 6, Eigen::Dynamic> KZ_;
  VectorXd z_p_, tau_p_, z_;
  double dynamics_residual_ = 0.0;
};

}  // namespace dbfc
