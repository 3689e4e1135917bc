// The controller's rigid-body model (Pinocchio) and the terms of the floating-base dynamics,
// eq (16)-(17) of Stephens & Atkeson 2010:
//
//     M(q) q̈ + N(q, q̇) = S τ + Jᵀ(q) F,        J q̈ + J̇ q̇ = P̈
//
// A compiled twin of dbfc_gym.robot.RobotModel: same MJCF, same Pinocchio model (frame ids can
// be shared with the Python model), same state conventions and the same numbers (see
// update_from_mujoco). Pinocchio stays out of this header so that only robot_model.cpp pays its
// compile time and memory.
#pragma once

#include <Eigen/Core>

#include <memory>
#include <string>
#include <vector>

namespace dbfc {

using Vector3 = Eigen::Vector3d;
using Vector6 = Eigen::Matrix<double, 6, 1>;
using Matrix3 = Eigen::Matrix3d;
using Matrix6 = Eigen::Matrix<double, 6, 6>;
using Matrix6x = Eigen::Matrix<double, 6, Eigen::Dynamic>;
// A 6 x nv block of a taller column-major matrix (rows of a stacked Jacobian).
using Matrix6xRef = Eigen::Ref<Matrix6x, 0, Eigen::OuterStride<>>;

class RobotModel {
 public:
  explicit RobotModel(const std::string& xml_path);
  ~RobotModel();
  RobotModel(const RobotModel&) = delete;
  RobotModel& operator=(const RobotModel&) = delete;

  int nq() const { return nq_; }
  int nv() const { return nv_; }
  int na() const { return nv_ - 6; }
  int nframes() const;
  double mass() const { return mass_; }
  const Vector3& gravity() const { return gravity_; }
  const std::string& xml_path() const { return xml_path_; }
  std::vector<std::string> frame_names() const;
  std::vector<std::string> joint_names() const;  // actuated joints, Pinocchio order
  const Eigen::VectorXd& damping() const { return damping_; }

  // MuJoCo state (quaternion w, x, y, z; free-joint linear velocity in world axes) -> Pinocchio
  // (q, v), exactly as dbfc_gym.robot.mujoco_to_pinocchio, then update(). Sizes nq and nv.
  void update_from_mujoco(const double* qpos, const double* qvel, bool dynamics = true);
  // Every term at Pinocchio state (q, v): M, N, COM, Ċ, L, joint Jacobians, J̇q̇ (q̈ = 0). With
  // dynamics false the kinematic terms only (placements, Jacobians, velocities, COM, Ċ, L); M, N
  // and J̇q̇ are then computed when first read (the same numbers): an observation needs no more.
  void update(const double* q, const double* v, bool dynamics = true);

  const Eigen::VectorXd& q() const { return q_; }
  const Eigen::VectorXd& v() const { return v_; }
  const Eigen::MatrixXd& M() const;  // eq (16), full symmetric nv x nv
  const Eigen::VectorXd& N() const;  // eq (16): nle + damping q̇
  const Vector3& com() const;
  const Vector3& com_velocity() const;
  const Vector3& angular_momentum() const { return angular_momentum_; }

  // Frame quantities at the last update; fid must be < nframes() (checked by the caller).
  void frame_placement(int fid, Matrix3& rotation, Vector3& position) const;
  Vector3 frame_position(int fid) const;
  Matrix3 frame_rotation(int fid) const;
  // 6 x nv LOCAL_WORLD_ALIGNED Jacobian [v_origin; ω]; J is overwritten (zeros outside the
  // frame's support).
  void frame_jacobian(int fid, Matrix6xRef J) const;
  // J̇q̇ of eq (17): classical acceleration [a_origin; α] at q̈ = 0, world axes.
  Vector6 frame_bias_acceleration(int fid) const;
  // [v_origin; ω], world axes.
  Vector6 frame_velocity(int fid) const;
  // Jacobian of a world point attached to the frame: linear rows shift by -[p - o]× J_ω.
  void point_jacobian(int fid, const Vector3& point, Matrix6xRef J) const;
  // a_p = a_o + α × r + ω × (ω × r), r = p - o.
  Vector6 point_bias_acceleration(int fid, const Vector3& point) const;

 private:
  void ensure_dynamics() const;  // M, N and the drifts at the last update's state

  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::string xml_path_;
  int nq_ = 0;
  int nv_ = 0;
  double mass_ = 0.0;
  Vector3 gravity_ = Vector3::Zero();
  Eigen::VectorXd damping_;
  Eigen::VectorXd q_, v_, N_;
  Vector3 angular_momentum_ = Vector3::Zero();
  bool dynamics_current_ = false;
};

}  // namespace dbfc
