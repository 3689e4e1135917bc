// See ik.hpp. Every expression follows dbfc_gym.walking.ik.WholeBodyIK.solve in order.
#include "ik.hpp"

#include "heading.hpp"

#include <pinocchio/algorithm/center-of-mass.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/multibody/data.hpp>
#include <pinocchio/multibody/model.hpp>
#include <pinocchio/parsers/mjcf.hpp>
#include <pinocchio/spatial/explog.hpp>

#include <stdexcept>

namespace dbfc {

namespace pin = pinocchio;

struct WholeBodyIK::Impl {
  pin::Model model;
  pin::Data data;
};

WholeBodyIK::WholeBodyIK(const std::string& xml_path, IKConfig config)
    : impl_(new Impl), config_(std::move(config)), dense_(dense::kernels()) {
  pin::mjcf::buildModel(xml_path, impl_->model);
  const pin::Model& model = impl_->model;
  impl_->data = pin::Data(model);
  nq_ = model.nq;
  nv_ = model.nv;
  const int nframes = static_cast<int>(model.nframes);
  for (int fid : {config_.left_frame, config_.right_frame, config_.torso_frame})
    if (fid < 0 || fid >= nframes) throw std::invalid_argument("IK frame id out of range");
  if (config_.regulariser.size() != nv_ || config_.nominal.size() != nq_)
    throw std::invalid_argument("IK regulariser must have nv entries and nominal nq");
  if (!(config_.row_weights.array() >= 0.0).all())
    throw std::invalid_argument("IK row weights must be >= 0");
  if (!(config_.tolerance > 0.0) || config_.max_iterations < 1 || !(config_.max_step > 0.0))
    throw std::invalid_argument("IK tolerance and max_step must be > 0, max_iterations >= 1");
  J_.setZero(18, nv_);
  J6_.setZero(6, nv_);
  X_.setZero(dense::padded_rows(18), nv_);
  y_.setZero(X_.rows());
  H_.setZero(nv_, nv_);
  inv_diag_.setZero(nv_);
  sqrt_weights_ = config_.row_weights.cwiseSqrt();
  dq_.setZero(nv_);
  q_next_.setZero(nq_);
  lower_ = model.lowerPositionLimit.tail(nv_ - 6);
  upper_ = model.upperPositionLimit.tail(nv_ - 6);
}

WholeBodyIK::~WholeBodyIK() = default;

// WholeBodyIK._kinematics: frames at q and the stacked task Jacobian (world axes). The Python
// reference updates every frame and runs the COM Jacobian's own forward pass; only the three task
// frames are read, and computeJointJacobians has placed the joints already (round-off equal).
void WholeBodyIK::kinematics(const Eigen::VectorXd& q) {
  const pin::Model& model = impl_->model;
  pin::Data& data = impl_->data;
  pin::computeJointJacobians(model, data, q);
  int row = 0;
  for (const int fid : {config_.left_frame, config_.right_frame, config_.torso_frame}) {
    pin::updateFramePlacement(model, data, static_cast<pin::FrameIndex>(fid));
    J6_.setZero();
    pin::getFrameJacobian(model, data, static_cast<pin::FrameIndex>(fid), pin::LOCAL_WORLD_ALIGNED, J6_);
    if (row < 12) {
      J_.middleRows<6>(row) = J6_;
      row += 6;
    } else {
      J_.bottomRows<3>() = J6_.bottomRows<3>();
    }
  }
  J_.middleRows<3>(12) = pin::jacobianCenterOfMass(model, data, false);
}

// WholeBodyIK._errors: [left pos, left rot, right pos, right rot, COM, torso rot].
void WholeBodyIK::errors(const IKTargetValues& t, Vector18& e) const {
  const pin::Data& data = impl_->data;
  const pin::SE3& left = data.oMf[config_.left_frame];
  const pin::SE3& right = data.oMf[config_.right_frame];
  e.segment<3>(0) = t.left_position - left.translation();
  e.segment<3>(3) = pin::log3(Matrix3(t.left_rotation * left.rotation().transpose()));
  e.segment<3>(6) = t.right_position - right.translation();
  e.segment<3>(9) = pin::log3(Matrix3(t.right_rotation * right.rotation().transpose()));
  e.segment<3>(12) = t.com - data.com[0];
  e.segment<3>(15) = pin::log3(Matrix3(t.torso_rotation * data.oMf[config_.torso_frame].rotation().transpose()));
}

// WholeBodyIK._objective: Φ(q) = Σ w_i e_i² + w_p ||(q_nom - q)_j||².
double WholeBodyIK::objective(const Eigen::VectorXd& q, const Vector18& e) const {
  const int na = nv_ - 6;
  return e.dot(config_.row_weights.cwiseProduct(e)) + config_.posture * (config_.nominal.tail(na) - q.tail(na)).squaredNorm();
}

// H = XᵀX + diag(λ²) with X = diag(√w) J at the last kinematics, factored in place.
void WholeBodyIK::factor() {
  X_.topRows<18>() = sqrt_weights_.asDiagonal() * J_;
  dense_.gram(X_.data(), static_cast<int>(X_.rows()), static_cast<int>(X_.rows()), nv_, config_.regulariser.data(),
              H_.data());
  if (!dense_.cholesky(H_.data(), nv_, inv_diag_.data()))
    throw std::runtime_error("IK normal matrix is not positive definite");
}

// out = Jᵀ diag(w) x (nv) = Xᵀ (√w ∘ x), the right-hand side of a step or of v_des.
void WholeBodyIK::solve_weighted(const Vector18& x, Eigen::VectorXd& out) {
  y_.head<18>() = sqrt_weights_.cwiseProduct(x);
  dense_.gemv_transposed(X_.data(), static_cast<int>(X_.rows()), static_cast<int>(X_.rows()), nv_, y_.data(),
                         out.data());
}

void WholeBodyIK::solve(const IKTargetValues& targets, const Eigen::VectorXd& q_init, IKResult& out) {
  if (q_init.size() != nq_) throw std::invalid_argument("q_init must have nq entries");
  const pin::Model& model = impl_->model;
  const int na = nv_ - 6;
  Eigen::VectorXd q = q_init;
  Vector18& e = out.errors;
  Vector18 e_next;
  int iterations = 0, halvings = 0;
  bool new_step = true;  // dq_ is the step from q, halved while it does not lower Φ
  kinematics(q);
  errors(targets, e);
  double cost = objective(q, e);
  while (e.cwiseAbs().maxCoeff() >= config_.tolerance && iterations < config_.max_iterations) {
    if (new_step) {
      factor();
      solve_weighted(e, dq_);
      dq_.tail(na) += config_.posture * (config_.nominal.tail(na) - q.tail(na));
      dense_.cholesky_solve(H_.data(), inv_diag_.data(), nv_, dq_.data());
      const double norm = dq_.norm();
      if (norm > config_.max_step) dq_ *= config_.max_step / norm;
    }
    q_next_ = pin::integrate(model, q, dq_);
    q_next_.tail(na) = q_next_.tail(na).cwiseMax(lower_).cwiseMin(upper_);
    kinematics(q_next_);
    errors(targets, e_next);
    const double cost_next = objective(q_next_, e_next);
    ++iterations;
    if (cost_next < cost) {
      q.swap(q_next_);
      e = e_next;
      cost = cost_next;
      new_step = true;
      halvings = 0;
    } else if (halvings == kMaxHalvings) {
      break;
    } else {
      dq_ *= 0.5;
      new_step = false;
      ++halvings;
    }
  }
  if (!new_step) kinematics(q);  // J_ back at q from the rejected trial, for v_des
  // WholeBodyIK._velocities at q_des, with the Jacobian of the last evaluation.
  factor();
  out.v.resize(nv_);
  solve_weighted(targets.velocity, out.v);
  dense_.cholesky_solve(H_.data(), inv_diag_.data(), nv_, out.v.data());
  out.q = q;
  out.iterations = iterations;
}

void WholeBodyIK::solve_level(const Eigen::VectorXd& q_init, const Vector3& com, const Vector3& com_velocity,
                              const Vector3& left_position, const Vector3& right_position,
                              const Vector3& left_velocity, const Vector3& right_velocity, double left_yaw,
                              double right_yaw, double torso_yaw, IKResult& out) {
  if (!com.allFinite() || !com_velocity.allFinite() || !left_position.allFinite() || !right_position.allFinite() ||
      !left_velocity.allFinite() || !right_velocity.allFinite() || !std::isfinite(left_yaw + right_yaw + torso_yaw))
    throw std::invalid_argument("IK targets must be finite");
  if (q_init.size() != nq_ || !q_init.allFinite()) throw std::invalid_argument("q_init must be a finite configuration (nq)");
  // WholeBodyIK._configuration: the quaternion normalised.
  Eigen::VectorXd q = q_init;
  const double norm = q.segment<4>(3).norm();
  if (!(norm > 0.5 && norm < 2.0)) throw std::invalid_argument("q_init[3:7] must be a unit quaternion");
  q.segment<4>(3) /= norm;
  Vector18 velocity = Vector18::Zero();  // the soles' and the torso's angular rates zero
  velocity.segment<3>(0) = left_velocity;
  velocity.segment<3>(6) = right_velocity;
  velocity.segment<3>(12) = com_velocity;
  const IKTargetValues targets{com, left_position, right_position, yaw_rotation(left_yaw), yaw_rotation(right_yaw),
                               yaw_rotation(torso_yaw), velocity};
  solve(targets, q, out);
}

}  // namespace dbfc
