// Whole-body IK of a biped, compiled: a twin of dbfc_gym.walking.ik.WholeBodyIK (its docstring
// has the method). Damped weighted least squares over [left foot 6; right foot 6; COM 3; torso
// orientation 3], Gauss-Newton on Pinocchio's configuration space (a step that does not lower the
// objective is halved), q̇_des from the same weighted problem on the task velocities. Pinocchio
// stays out of this header, as in robot_model.hpp.
#pragma once

#include "dense.hpp"
#include "robot_model.hpp"

#include <memory>
#include <string>

namespace dbfc {

using Vector18 = Eigen::Matrix<double, 18, 1>;

// dbfc_gym.walking.ik.MAX_HALVINGS: halvings of a step that does not lower Φ before the IK stops.
constexpr int kMaxHalvings = 10;

struct IKConfig {
  int left_frame = 0, right_frame = 0, torso_frame = 0;  // sole sites and torso, Pinocchio frame ids
  Vector18 row_weights = Vector18::Ones();                // w_i per task row
  Eigen::VectorXd regulariser;                            // λ² (+ w_p on the joints), nv
  double posture = 0.0;                                   // w_p
  Eigen::VectorXd nominal;                                // q_nom, nq
  double tolerance = 1e-5;                                // on max |e|
  int max_iterations = 50;                                // trial steps, halved ones included
  double max_step = 0.5;                                  // on ||Δq||
};

struct IKTargetValues {
  Vector3 com, left_position, right_position;
  Matrix3 left_rotation, right_rotation, torso_rotation;
  Vector18 velocity;  // ẋ: [left 6; right 6; COM 3; torso angular 3]
};

struct IKResult {
  Eigen::VectorXd q, v;  // q_des (nq), v_des (nv)
  Vector18 errors;       // e at q_des
  int iterations = 0;
};

class WholeBodyIK {
 public:
  WholeBodyIK(const std::string& xml_path, IKConfig config);
  ~WholeBodyIK();
  WholeBodyIK(const WholeBodyIK&) = delete;
  WholeBodyIK& operator=(const WholeBodyIK&) = delete;

  int nq() const { return nq_; }
  int nv() const { return nv_; }
  // From q_init (nq, a unit quaternion: the caller normalises it).
  void solve(const IKTargetValues& targets, const Eigen::VectorXd& q_init, IKResult& out);
  // dbfc_gym.walking.ik.WholeBodyIK.solve_level: level soles at headings left_yaw, right_yaw moving
  // at the linear velocities given, an upright torso at torso_yaw, the COM at com moving at
  // com_velocity [m, m/s, rad]; q_init's quaternion normalised here. Throws std::invalid_argument on
  // non-finite targets or a q_init that is not a configuration.
  void solve_level(const Eigen::VectorXd& q_init, const Vector3& com, const Vector3& com_velocity,
                   const Vector3& left_position, const Vector3& right_position, const Vector3& left_velocity,
                   const Vector3& right_velocity, double left_yaw, double right_yaw, double torso_yaw, IKResult& out);

 private:
  void kinematics(const Eigen::VectorXd& q);
  void errors(const IKTargetValues& targets, Vector18& e) const;
  double objective(const Eigen::VectorXd& q, const Vector18& e) const;
  void factor();
  void solve_weighted(const Vector18& x, Eigen::VectorXd& out);

  struct Impl;
  std::unique_ptr<Impl> impl_;
  IKConfig config_;
  int nq_ = 0, nv_ = 0;
  Eigen::Matrix<double, 18, Eigen::Dynamic> J_;
  Matrix6x J6_;  // one frame's Jacobian
  // The normal matrix H = Jᵀ diag(w) J + diag(λ²) through dense.hpp's kernels: X = diag(√w) J
  // padded to dense::padded_rows rows (the extra rows zero), H's lower Cholesky factor in H_.
  const dense::Kernels& dense_;
  Eigen::MatrixXd X_, H_;
  Vector18 sqrt_weights_;
  Eigen::VectorXd y_, inv_diag_, dq_, q_next_, lower_, upper_;
};

}  // namespace dbfc
