#include "sensors.hpp"

#include <Eigen/Geometry>

namespace dbfc {

namespace {

Eigen::Map<const Vector3> row3(const double* a, int i) { return Eigen::Map<const Vector3>(a + 3 * i); }

}  // namespace

void measure(const RobotModel& robot, const SensorViews& views, const SensorConfig& config, double* wrenches,
             double* cops, double* sites, double* support_center, double* observation) {
  const int n_feet = static_cast<int>(config.foot_bodies.size());
  const Vector3 tree_com = row3(views.subtree_com, config.root_body);
  Vector3 support = Vector3::Zero();
  for (int k = 0; k < n_feet; ++k) support += robot.frame_position(config.sole_frames[k]);
  support /= n_feet;
  for (int i = 0; i < 3; ++i) support_center[i] = support[i];

  const int na = static_cast<int>(config.nominal.size());
  double* obs = observation;
  const auto put = [&obs](const auto& v) {
    for (Eigen::Index i = 0; i < v.size(); ++i) *obs++ = v[i];
  };
  put(robot.com() - support);
  put(robot.com_velocity());
  put(robot.angular_momentum() / robot.mass());
  // R_torsoᵀ (0, 0, -1) and R_torsoᵀ ω: xmat is row-major, so its columns are Rᵀ's rows.
  const Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> R_torso(views.xmat + 9 * config.torso_body);
  put(-R_torso.row(2).transpose());
  put(R_torso.transpose() * Eigen::Map<const Vector3>(views.cvel + 6 * config.torso_body));
  put(robot.q().tail(na) - config.nominal);
  put(robot.v().tail(na));

  double* local_cops = obs + 6 * n_feet;
  for (int k = 0; k < n_feet; ++k) {
    const int body = config.foot_bodies[k];
    const double* ext = views.cfrc_ext + 6 * body;
    Vector3 moment(ext[0], ext[1], ext[2]);
    Vector3 force(ext[3], ext[4], ext[5]);
    const double* applied = views.xfrc_applied + 6 * body;
    const Vector3 push_force(applied[0], applied[1], applied[2]);
    const Vector3 push_torque(applied[3], applied[4], applied[5]);
    if (!push_force.isZero(0.0) || !push_torque.isZero(0.0)) {
      // A push on the foot is in cfrc_ext but is not a contact: take it out, moved to the tree's COM.
      moment -= push_torque - (tree_com - row3(views.xipos, body)).cross(push_force);
      force -= push_force;
    }
    const Vector3 site = row3(views.site_xpos, config.sole_sites[k]);
    moment -= (site - tree_com).cross(force);
    double* w = wrenches + 6 * k;
    for (int i = 0; i < 3; ++i) {
      w[i] = force[i];
      w[3 + i] = moment[i];
    }
    double* cop = cops + 3 * k;
    for (int i = 0; i < 3; ++i) cop[i] = sites[3 * k + i] = site[i];
    const double fz = force[2];
    if (fz >= config.min_force) {
      cop[0] -= moment[1] / fz;
      cop[1] += moment[0] / fz;
    }
    for (int i = 0; i < 6; ++i) obs[6 * k + i] = w[i] / config.weight;
    double* local = local_cops + 2 * k;
    if (fz <= config.min_force) {
      local[0] = local[1] = 0.0;
    } else {
      const Vector3 m_local = robot.frame_rotation(config.sole_frames[k]).transpose() * moment;
      local[0] = -m_local[1] / fz;
      local[1] = m_local[0] / fz;
    }
  }
}

}  // namespace dbfc
