// Pinocchio side of dbfc::RobotModel. See robot_model.hpp.
#include "robot_model.hpp"

#include <pinocchio/algorithm/center-of-mass.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/multibody/data.hpp>
#include <pinocchio/multibody/model.hpp>
#include <pinocchio/multibody/visitor.hpp>
#include <pinocchio/parsers/mjcf.hpp>

#include <stdexcept>

namespace dbfc {

namespace pin = pinocchio;
using pin::Data;
using pin::JointIndex;
using pin::Model;

namespace {

// One forward and one backward sweep that compute what the DBFC step reads: joint placements,
// world joint Jacobians, M (eq 16), nle, the COM, Ċ and the centroidal momentum, and each body's
// spatial velocity and q̈ = 0 acceleration (the J̇q̇ drifts of eq 17).
//
// The Python reference calls computeAllTerms then forwardKinematics(q, v, 0). These two structs
// take Pinocchio 4.1's CATForwardStep / CATBackwardStep (compute-all-terms.hxx) with the terms
// nobody reads removed (dJ, doYcrb, dAg, per-joint COM, energy, Jcom, g) and with the velocities,
// accelerations and forces in world axes at the world origin instead of each joint's frame:
//
//     v_i = v_λ + X_i v_J,    a_i = a_λ + X_i c_J + v_i × X_i v_J,    (X_i = oMi, λ the parent)
//     f_i = oI_i (a_i - g) + v_i ×* oI_i v_i,   f_λ += f_i,   nle_i = (X_i S_i)ᵀ f_i
//
// (the local recursions mapped by X_i, which preserves the cross products), so the backward
// sweep adds forces instead of transforming each to its parent's frame, and the forward one
// adds velocities instead of transforming the parent's: four spatial transforms a joint fewer,
// the numbers equal to round-off. CRBA is Pinocchio's world-frame form (M[i, subtree(i)] =
// (X_i S_i)ᵀ oYcrb_i X_j S_j); the total momentum is Σ oI_i v_i.
struct WorldSweep {
  pin::container::aligned_vector<pin::Motion> v, a;  // world axes, at the world origin
  pin::container::aligned_vector<pin::Force> f;
  pin::Force h;  // Σ oI_i v_i
};

// dynamics false: the kinematic terms alone (placements, Jacobian columns, velocities, inertias and
// momentum), each computed as in the full step.
struct WorldForwardStep : public pin::fusion::JointUnaryVisitorBase<WorldForwardStep> {
  typedef boost::fusion::vector<const Model&, Data&, WorldSweep&, const Eigen::VectorXd&, const Eigen::VectorXd&,
                                bool>
      ArgsType;

  template <typename JointModel>
  static void algo(const pin::JointModelBase<JointModel>& jmodel,
                   pin::JointDataBase<typename JointModel::JointDataDerived>& jdata, const Model& model,
                   Data& data, WorldSweep& world, const Eigen::VectorXd& q, const Eigen::VectorXd& v, bool dynamics) {
    typedef typename pin::SizeDepType<JointModel::NV>::template ColsReturn<Data::Matrix6x>::Type ColsBlock;
    const JointIndex i = jmodel.id();
    const JointIndex parent = model.parents[i];

    jmodel.calc(jdata.derived(), q, v);
    data.liMi[i] = model.jointPlacements[i] * jdata.M();
    data.oMi[i] = parent > 0 ? data.oMi[parent] * data.liMi[i] : data.liMi[i];
    const pin::SE3& X = data.oMi[i];

    ColsBlock J_cols = jmodel.jointCols(data.J);
    J_cols = X.act(jdata.S());
    const pin::Motion vJ(J_cols * jmodel.jointVelocitySelector(v));  // X v_J = (X S) q̇
    world.v[i] = world.v[parent] + vJ;

    data.oYcrb[i] = X.act(model.inertias[i]);
    const pin::Force h = data.oYcrb[i] * world.v[i];
    world.h += h;
    if (!dynamics) return;
    world.a[i] = world.a[parent] + world.v[i].cross(vJ);
    world.a[i] += X.act(jdata.c());
    world.f[i] = data.oYcrb[i] * (world.a[i] - model.gravity) + world.v[i].cross(h);
  }
};

struct WorldBackwardStep : public pin::fusion::JointUnaryVisitorBase<WorldBackwardStep> {
  typedef boost::fusion::vector<const Model&, Data&, WorldSweep&> ArgsType;

  template <typename JointModel>
  static void algo(const pin::JointModelBase<JointModel>& jmodel,
                   pin::JointDataBase<typename JointModel::JointDataDerived>&, const Model& model, Data& data,
                   WorldSweep& world) {
    typedef typename pin::SizeDepType<JointModel::NV>::template ColsReturn<Data::Matrix6x>::Type ColsBlock;
    const JointIndex i = jmodel.id();
    const JointIndex parent = model.parents[i];

    ColsBlock J_cols = jmodel.jointCols(data.J);
    ColsBlock Ag_cols = jmodel.jointCols(data.Ag);
    pin::motionSet::inertiaAction(data.oYcrb[i], J_cols, Ag_cols);
    // Upper triangle only, as in Pinocchio: M[i, subtree(i)] = (X_i S_i)ᵀ F[subtree(i)].
    data.M.block(jmodel.idx_v(), jmodel.idx_v(), jmodel.nv(), data.nvSubtree[i]).noalias() =
        J_cols.transpose() * data.Ag.middleCols(jmodel.idx_v(), data.nvSubtree[i]);
    jmodel.jointVelocitySelector(data.nle).noalias() = J_cols.transpose() * world.f[i].toVector();

    data.oYcrb[parent] += data.oYcrb[i];
    world.f[parent] += world.f[i];
  }
};

}  // namespace

struct RobotModel::Impl {
  Model model;
  Data data;
  WorldSweep world;
  Eigen::VectorXd q, v;  // Pinocchio state, contiguous for the joint visitors
};

RobotModel::RobotModel(const std::string& xml_path) : impl_(new Impl), xml_path_(xml_path) {
  // Same as pin.buildModelFromMJCF(path) in Python: the MJCF's <freejoint> is the free-flyer.
  pin::mjcf::buildModel(xml_path, impl_->model);
  Model& model = impl_->model;
  if (model.njoints < 2 || model.joints[1].nq() != 7 || model.joints[1].nv() != 6)
    throw std::invalid_argument("the MJCF model must have a free joint at its root: " + xml_path);
  if (!model.mimicking_joints.empty())
    throw std::invalid_argument("mimic joints are not supported: " + xml_path);
  impl_->data = Data(model);
  impl_->world.v.assign(model.njoints, pin::Motion::Zero());
  impl_->world.a.assign(model.njoints, pin::Motion::Zero());
  impl_->world.f.assign(model.njoints, pin::Force::Zero());
  nq_ = model.nq;
  nv_ = model.nv;
  mass_ = pin::computeTotalMass(model);
  gravity_ = model.gravity.linear();
  damping_ = model.damping;
  q_ = pin::neutral(model);
  v_ = Eigen::VectorXd::Zero(nv_);
  N_ = Eigen::VectorXd::Zero(nv_);
  impl_->q = q_;
  impl_->v = v_;
  update(q_.data(), v_.data());
}

RobotModel::~RobotModel() = default;

int RobotModel::nframes() const { return static_cast<int>(impl_->model.nframes); }

std::vector<std::string> RobotModel::frame_names() const {
  std::vector<std::string> names;
  for (const auto& frame : impl_->model.frames) names.push_back(frame.name);
  return names;
}

std::vector<std::string> RobotModel::joint_names() const {
  const Model& model = impl_->model;
  return std::vector<std::string>(model.names.begin() + 2, model.names.end());
}

void RobotModel::update_from_mujoco(const double* qpos, const double* qvel, bool dynamics) {
  // mju_quat2Mat of qpos[3:7] = (w, x, y, z), written out term by term as MuJoCo does.
  const double w = qpos[3], x = qpos[4], y = qpos[5], z = qpos[6];
  Matrix3 R;
  if (w == 1.0 && x == 0.0 && y == 0.0 && z == 0.0) {
    R.setIdentity();
  } else {
    const double ww = w * w, wx = w * x, wy = w * y, wz = w * z;
    const double xx = x * x, xy = x * y, xz = x * z, yy = y * y, yz = y * z, zz = z * z;
    R << ww + xx - yy - zz, 2 * (xy - wz), 2 * (xz + wy),  //
        2 * (xy + wz), ww - xx + yy - zz, 2 * (yz - wx),  //
        2 * (xz - wy), 2 * (yz + wx), ww - xx - yy + zz;
  }
  Eigen::VectorXd& q = impl_->q;
  Eigen::VectorXd& v = impl_->v;
  std::copy(qpos, qpos + nq_, q.data());
  q[3] = x;  // Pinocchio stores the quaternion as (x, y, z, w)
  q[4] = y;
  q[5] = z;
  q[6] = w;
  std::copy(qvel, qvel + nv_, v.data());
  // The free joint's linear velocity is in world axes in MuJoCo, in pelvis axes in Pinocchio.
  const Vector3 lin(qvel[0], qvel[1], qvel[2]);
  v.head<3>().noalias() = R.transpose() * lin;
  update(q.data(), v.data(), dynamics);
}

void RobotModel::update(const double* q_in, const double* v_in, bool dynamics) {
  const Model& model = impl_->model;
  Data& data = impl_->data;
  Eigen::VectorXd& q = impl_->q;
  Eigen::VectorXd& v = impl_->v;
  if (q_in != q.data()) std::copy(q_in, q_in + nq_, q.data());
  if (v_in != v.data()) std::copy(v_in, v_in + nv_, v.data());

  WorldSweep& world = impl_->world;
  world.h.setZero();
  world.f[0].setZero();
  data.oYcrb[0].setZero();
  for (JointIndex i = 1; i < static_cast<JointIndex>(model.njoints); ++i)
    WorldForwardStep::run(model.joints[i], data.joints[i],
                          WorldForwardStep::ArgsType(model, data, world, q, v, dynamics));
  if (dynamics) {
    for (JointIndex i = static_cast<JointIndex>(model.njoints - 1); i > 0; --i)
      WorldBackwardStep::run(model.joints[i], data.joints[i], WorldBackwardStep::ArgsType(model, data, world));
  } else {  // the subtree inertias alone, summed in the same order (the COM)
    for (JointIndex i = static_cast<JointIndex>(model.njoints - 1); i > 0; --i)
      data.oYcrb[model.parents[i]] += data.oYcrb[i];
  }

  data.mass[0] = data.oYcrb[0].mass();
  data.com[0] = data.oYcrb[0].lever();
  data.vcom[0] = world.h.linear() / data.mass[0];
  data.hg = world.h;
  data.hg.angular() += data.hg.linear().cross(data.com[0]);
  q_ = q;
  v_ = v;
  angular_momentum_ = data.hg.angular();
  dynamics_current_ = dynamics;
  if (!dynamics) return;
  data.M.diagonal() += model.armature;
  // The reference's M is symmetric (the Python binding mirrors the upper triangle).
  data.M.triangularView<Eigen::StrictlyLower>() = data.M.transpose();
  N_ = data.nle + damping_.cwiseProduct(v);
}

void RobotModel::ensure_dynamics() const {
  // The same sweep at the same state: the terms a full update would have given.
  if (!dynamics_current_) const_cast<RobotModel*>(this)->update(q_.data(), v_.data(), true);
}

const Eigen::MatrixXd& RobotModel::M() const {
  ensure_dynamics();
  return impl_->data.M;
}

const Eigen::VectorXd& RobotModel::N() const {
  ensure_dynamics();
  return N_;
}
const Vector3& RobotModel::com() const { return impl_->data.com[0]; }
const Vector3& RobotModel::com_velocity() const { return impl_->data.vcom[0]; }

void RobotModel::frame_placement(int fid, Matrix3& rotation, Vector3& position) const {
  const pin::Frame& frame = impl_->model.frames[static_cast<size_t>(fid)];
  const pin::SE3 oMf = impl_->data.oMi[frame.parentJoint] * frame.placement;
  rotation = oMf.rotation();
  position = oMf.translation();
}

Vector3 RobotModel::frame_position(int fid) const {
  Matrix3 R;
  Vector3 p;
  frame_placement(fid, R, p);
  return p;
}

Matrix3 RobotModel::frame_rotation(int fid) const {
  Matrix3 R;
  Vector3 p;
  frame_placement(fid, R, p);
  return R;
}

void RobotModel::frame_jacobian(int fid, Matrix6xRef J) const {
  J.setZero();
  pin::getFrameJacobian(impl_->model, impl_->data, static_cast<pin::FrameIndex>(fid),
                        pin::LOCAL_WORLD_ALIGNED, J);
}

// The body's world velocity (v_O, ω) and q̈ = 0 acceleration (a_O, α) at the world origin, at the
// frame's origin p: v_p = v_O + ω × p, and the classical acceleration a_O + α × p + ω × v_p.
Vector6 RobotModel::frame_bias_acceleration(int fid) const {
  ensure_dynamics();
  const pin::Frame& frame = impl_->model.frames[static_cast<size_t>(fid)];
  const pin::Motion& v = impl_->world.v[frame.parentJoint];
  const pin::Motion& a = impl_->world.a[frame.parentJoint];
  const Vector3 p = impl_->data.oMi[frame.parentJoint].act(frame.placement.translation());
  const Vector3 v_p = v.linear() + v.angular().cross(p);
  Vector6 out;
  out << a.linear() + a.angular().cross(p) + v.angular().cross(v_p), a.angular();
  return out;
}

Vector6 RobotModel::frame_velocity(int fid) const {
  const pin::Frame& frame = impl_->model.frames[static_cast<size_t>(fid)];
  const pin::Motion& v = impl_->world.v[frame.parentJoint];
  const Vector3 p = impl_->data.oMi[frame.parentJoint].act(frame.placement.translation());
  Vector6 out;
  out << v.linear() + v.angular().cross(p), v.angular();
  return out;
}

void RobotModel::point_jacobian(int fid, const Vector3& point, Matrix6xRef J) const {
  frame_jacobian(fid, J);
  const Vector3 r = point - frame_position(fid);
  // J_lin -= r× J_ω, column by column: (r× ω) = r × ω.
  for (Eigen::Index j = 0; j < J.cols(); ++j) {
    const Vector3 w = J.col(j).tail<3>();
    J.col(j).head<3>() -= r.cross(w);
  }
}

Vector6 RobotModel::point_bias_acceleration(int fid, const Vector3& point) const {
  Vector6 acc = frame_bias_acceleration(fid);
  const Vector3 r = point - frame_position(fid);
  const Vector3 omega = frame_velocity(fid).tail<3>();
  const Vector3 alpha = acc.tail<3>();
  acc.head<3>() += alpha.cross(r) + omega.cross(omega.cross(r));
  return acc;
}

}  // namespace dbfc
