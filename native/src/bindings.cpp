// Python bindings (nanobind) of dbfc::RobotModel and dbfc::Controller.
//
// Arrays in: float64 numpy arrays (other dtypes and non-contiguous arrays are converted, lists
// are not accepted), index lists as Python sequences of ints. Arrays out: numpy float64; the
// model's cached terms and a result's fields are read-only views into the C++ object (zero
// copy), frame quantities are fresh copies. Sizes are checked here (ValueError); NaN/inf in a
// command is the Python caller's to reject, but the state is checked for finiteness.
#include "capture_point.hpp"
#include "closed_loop.hpp"
#include "cop_feedback.hpp"
#include "physics.hpp"
#include "controller.hpp"
#include "dense.hpp"
#include "geometry.hpp"
#include "ik.hpp"
#include "preview.hpp"
#include "recover.hpp"
#include "robot_model.hpp"
#include "sensors.hpp"
#include "swing.hpp"
#include "walker.hpp"

#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/array.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/shared_ptr.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/unique_ptr.h>
#include <nanobind/stl/vector.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>

namespace nb = nanobind;
using namespace nb::literals;

namespace dbfc {
namespace {

using DArray = nb::ndarray<const double, nb::c_contig, nb::device::cpu>;
using ROArray = nb::ndarray<nb::numpy, const double>;
using ROBoolArray = nb::ndarray<nb::numpy, const bool>;

std::string shape_of(const DArray& a) {
  std::string s = "(";
  for (size_t i = 0; i < a.ndim(); ++i) s += std::to_string(a.shape(i)) + (a.ndim() == 1 || i + 1 < a.ndim() ? "," : "");
  return s + ")";
}

// A 1-D argument of length n.
const double* vector_arg(const DArray& a, size_t n, const char* name) {
  if (!a.is_valid() || a.ndim() != 1 || a.shape(0) != n)
    throw std::invalid_argument(std::string(name) + " must have shape (" + std::to_string(n) + ",), got " +
                                (a.is_valid() ? shape_of(a) : std::string("None")));
  return a.data();
}

// An (rows, cols) argument; with rows == 0, None or any empty array is accepted too.
const double* matrix_arg(const DArray& a, size_t rows, size_t cols, const char* name) {
  if (rows == 0 && (!a.is_valid() || a.size() == 0)) return nullptr;
  if (!a.is_valid() || a.ndim() != 2 || a.shape(0) != rows || a.shape(1) != cols)
    throw std::invalid_argument(std::string(name) + " must have shape (" + std::to_string(rows) + ", " +
                                std::to_string(cols) + "), got " + (a.is_valid() ? shape_of(a) : std::string("None")));
  return a.data();
}

// A length-na target, or None / empty = not given.
const double* optional_vector_arg(const DArray& a, size_t n, const char* name) {
  if (!a.is_valid() || a.size() == 0) return nullptr;
  return vector_arg(a, n, name);
}

void check_finite(const double* x, size_t n, const char* name) {
  for (size_t i = 0; i < n; ++i)
    if (!std::isfinite(x[i])) throw std::invalid_argument(std::string(name) + " must be finite");
}

int frame_arg(const RobotModel& robot, int64_t fid) {
  if (fid < 0 || fid >= robot.nframes())
    throw std::invalid_argument("frame id " + std::to_string(fid) + " is out of range [0, " +
                                std::to_string(robot.nframes()) + ")");
  return static_cast<int>(fid);
}

Vector3 point_arg(const DArray& point) { return Eigen::Map<const Vector3>(vector_arg(point, 3, "point")); }

// Read-only numpy views, kept alive by `owner`.
ROArray view(const double* data, std::initializer_list<size_t> shape, nb::handle owner) {
  return ROArray(data, shape, owner);
}

ROArray matrix_view(const Eigen::MatrixXd& m, nb::handle owner) {  // column-major storage
  const int64_t strides[2] = {1, static_cast<int64_t>(m.rows())};
  const size_t shape[2] = {static_cast<size_t>(m.rows()), static_cast<size_t>(m.cols())};
  return ROArray(m.data(), 2, shape, owner, strides);
}

// A fresh row-major (rows, cols) float64 numpy array that owns its buffer, written by fill(data).
template <typename Fill>
nb::ndarray<nb::numpy, double> fresh_rows(size_t rows, size_t cols, Fill&& fill) {
  auto* data = new double[std::max<size_t>(rows * cols, 1)];
  nb::capsule owner(data, [](void* p) noexcept { delete[] static_cast<double*>(p); });
  fill(data);
  return nb::ndarray<nb::numpy, double>(data, {rows, cols}, owner);
}

nb::ndarray<nb::numpy, double> copy_rowmajor(const Eigen::MatrixXd& m) {
  return fresh_rows(static_cast<size_t>(m.rows()), static_cast<size_t>(m.cols()), [&m](double* data) {
    Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(data, m.rows(), m.cols()) = m;
  });
}

// PreviewTrack's state (dbfc_gym.walking.preview) from its arrays and back: the sample's X (3 x 2
// row-major) and u (2), its controller's X, X_prev and jerk; C-contiguous, so plain copies.
preview::Track preview_track(double t, double dt, const double* X, const double* u, const double* controller_X,
                             const double* controller_X_prev, const double* controller_jerk) {
  preview::Track track;
  track.t = t;
  track.dt = dt;
  std::copy(X, X + 6, track.X);
  std::copy(u, u + 2, track.u);
  std::copy(controller_X, controller_X + 6, track.controller_X);
  std::copy(controller_X_prev, controller_X_prev + 6, track.controller_X_prev);
  std::copy(controller_jerk, controller_jerk + 2, track.controller_jerk);
  return track;
}

void write_track(const preview::Track& track, double* X, double* u, double* controller_X, double* controller_X_prev,
                 double* controller_jerk) {
  std::copy(track.X, track.X + 6, X);
  std::copy(track.u, track.u + 2, u);
  std::copy(track.controller_X, track.controller_X + 6, controller_X);
  std::copy(track.controller_X_prev, track.controller_X_prev + 6, controller_X_prev);
  std::copy(track.controller_jerk, track.controller_jerk + 2, controller_jerk);
}

const char* path_name(ContactPath path) {
  switch (path) {
    case ContactPath::direct: return "single_support_direct";
    case ContactPath::qp: return "qp";
    case ContactPath::least_squares: return "least_squares";
    case ContactPath::failed: return "failed";
  }
  return "failed";
}

// Controller.solve / solve_full_qp / run arguments -> StepCommand (views into the numpy arrays,
// which it holds: a StepCommand made once in Python can drive many physics steps).
struct CommandArgs {
  StepCommand cmd;
  std::vector<int64_t> contacts, task_frames, swing_contacts, force_limit_contacts;
  DArray arrays[8];

  CommandArgs(const Controller& ctl, std::vector<int64_t> contacts_, const DArray& com_acceleration,
              const DArray& angular_momentum_rate, std::vector<int64_t> task_frames_, const DArray& task_points,
              const DArray& task_wrenches, std::vector<int64_t> swing_contacts_, const DArray& swing_accelerations,
              std::vector<int64_t> force_limit_contacts_, const DArray& force_limits, const DArray& joint_targets,
              const DArray& joint_velocity_targets)
      : contacts(std::move(contacts_)),
        task_frames(std::move(task_frames_)),
        swing_contacts(std::move(swing_contacts_)),
        force_limit_contacts(std::move(force_limit_contacts_)),
        arrays{com_acceleration, angular_momentum_rate, task_points,  task_wrenches,
               swing_accelerations, force_limits, joint_targets, joint_velocity_targets} {
    const size_t na = static_cast<size_t>(ctl.robot()->na());
    cmd.contacts = contacts.data();
    cmd.n_contacts = static_cast<int>(contacts.size());
    cmd.com_acceleration = vector_arg(com_acceleration, 3, "com_acceleration");
    cmd.angular_momentum_rate = vector_arg(angular_momentum_rate, 3, "angular_momentum_rate");
    cmd.task_frames = task_frames.data();
    cmd.n_tasks = static_cast<int>(task_frames.size());
    cmd.task_points = matrix_arg(task_points, task_frames.size(), 3, "task_points");
    cmd.task_wrenches = matrix_arg(task_wrenches, task_frames.size(), 6, "task_wrenches");
    cmd.swing_contacts = swing_contacts.data();
    cmd.n_swing = static_cast<int>(swing_contacts.size());
    cmd.swing_accelerations = matrix_arg(swing_accelerations, swing_contacts.size(), 6, "swing_accelerations");
    cmd.force_limit_contacts = force_limit_contacts.data();
    cmd.n_force_limits = static_cast<int>(force_limit_contacts.size());
    if (force_limit_contacts.empty() && (!force_limits.is_valid() || force_limits.size() == 0))
      cmd.force_limits = nullptr;
    else
      cmd.force_limits = vector_arg(force_limits, force_limit_contacts.size(), "force_limits");
    cmd.joint_targets = optional_vector_arg(joint_targets, na, "joint_targets");
    cmd.joint_velocity_targets = optional_vector_arg(joint_velocity_targets, na, "joint_velocity_targets");
    // A NaN would not crash the step but silently end on the equal-load-share fallback.
    check_finite(cmd.com_acceleration, 3, "com_acceleration");
    check_finite(cmd.angular_momentum_rate, 3, "angular_momentum_rate");
    check_finite(cmd.task_wrenches, 6 * task_frames.size(), "task_wrenches");
    check_finite(cmd.swing_accelerations, 6 * swing_contacts.size(), "swing_accelerations");
    check_finite(cmd.force_limits, force_limit_contacts.size(), "force_limits");
    if (cmd.joint_targets) check_finite(cmd.joint_targets, na, "joint_targets");
    if (cmd.joint_velocity_targets) check_finite(cmd.joint_velocity_targets, na, "joint_velocity_targets");
    for (size_t t = 0; t < task_frames.size(); ++t) {
      const double* p = cmd.task_points + 3 * t;
      if (!(std::isnan(p[0]) && std::isnan(p[1]) && std::isnan(p[2])))
        check_finite(p, 3, "task_points (a row is either finite or all NaN = the frame origin)");
    }
  }
  CommandArgs(const CommandArgs&) = delete;  // cmd points into this object
  CommandArgs& operator=(const CommandArgs&) = delete;
};

// The MjModel, MjData and array views of one simulation for run_closed_loop, kept alive with it.
struct PyMujocoLink {
  using Doubles = nb::ndarray<double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
  using BodyRows = nb::ndarray<const double, nb::shape<-1, 6>, nb::c_contig, nb::device::cpu>;
  using Counts = nb::ndarray<const int32_t, nb::ndim<1>, nb::device::cpu>;
  using PointRows = nb::ndarray<const double, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu>;
  MujocoLink link;
  nb::object model, data;
  Doubles qpos, qvel, ctrl, qvel_all;
  BodyRows cfrc_ext, xfrc_applied, cvel;
  PointRows subtree_com, xipos, site_xpos, xpos;
  nb::ndarray<const double, nb::shape<-1, 9>, nb::c_contig, nb::device::cpu> xmat;
  Counts warnings;
  std::unique_ptr<PhysicsOverlap> overlap;

  void set_overlap(uintptr_t step1_address, uintptr_t step2_address) {
    if ((step1_address == 0) != (step2_address == 0))
      throw std::invalid_argument("the overlap needs both mj_step1's and mj_step2's addresses (or neither)");
    link.overlap = nullptr;
    link.step1 = link.step2 = nullptr;
    overlap.reset();
    if (step1_address == 0) return;
    overlap = std::make_unique<PhysicsOverlap>();
    link.step1 = reinterpret_cast<MujocoLink::StepFn>(step1_address);
    link.step2 = reinterpret_cast<MujocoLink::StepFn>(step2_address);
    link.overlap = overlap.get();
  }

  PyMujocoLink(uintptr_t step_address, nb::object model_, nb::object data_, Doubles qpos_, Doubles qvel_,
               std::vector<int> divergence, uintptr_t rne_post_address, uintptr_t transform_address)
      : model(std::move(model_)), data(std::move(data_)), qpos(std::move(qpos_)), qvel(std::move(qvel_)) {
    if (step_address == 0) throw std::invalid_argument("mj_step's address must not be 0");
    // No conversion: a copy of MjData's arrays would be written to and read from, silently.
    ctrl = nb::cast<Doubles>(data.attr("ctrl"), false);
    warnings = nb::cast<Counts>(data.attr("warning").attr("number"), false);
    for (int w : divergence)
      if (w < 0 || static_cast<size_t>(w) >= warnings.shape(0))
        throw std::invalid_argument("divergence warning index " + std::to_string(w) + " is out of range");
    link.step = reinterpret_cast<MujocoLink::StepFn>(step_address);
    link.model = reinterpret_cast<const void*>(nb::cast<uintptr_t>(model.attr("_address")));
    link.data = reinterpret_cast<void*>(nb::cast<uintptr_t>(data.attr("_address")));
    link.qpos = qpos.data();
    link.qvel = qvel.data();
    link.ctrl = ctrl.data();
    link.warning_count = warnings.data();
    link.warning_stride = warnings.stride(0);
    link.divergence = std::move(divergence);
    xmat = nb::cast<decltype(xmat)>(data.attr("xmat"), false);
    cvel = nb::cast<BodyRows>(data.attr("cvel"), false);
    link.xmat = xmat.data();
    link.cvel = cvel.data();
    link.nbody = static_cast<int>(cvel.shape(0));
    xpos = nb::cast<PointRows>(data.attr("xpos"), false);
    qvel_all = nb::cast<Doubles>(data.attr("qvel"), false);
    link.xpos = xpos.data();
    link.qvel_all = qvel_all.data();
    link.nv_all = static_cast<int>(qvel_all.shape(0));
    if (rne_post_address != 0) {
      cfrc_ext = nb::cast<BodyRows>(data.attr("cfrc_ext"), false);
      xfrc_applied = nb::cast<BodyRows>(data.attr("xfrc_applied"), false);
      link.rne_post = reinterpret_cast<MujocoLink::StepFn>(rne_post_address);
      link.cfrc_ext = cfrc_ext.data();
      link.xfrc_applied = xfrc_applied.data();
      if (transform_address != 0) {
        subtree_com = nb::cast<PointRows>(data.attr("subtree_com"), false);
        xipos = nb::cast<PointRows>(data.attr("xipos"), false);
        site_xpos = nb::cast<PointRows>(data.attr("site_xpos"), false);
        link.transform_spatial = reinterpret_cast<MujocoLink::TransformFn>(transform_address);
        link.subtree_com = subtree_com.data();
        link.xipos = xipos.data();
        link.site_xpos = site_xpos.data();
        link.nsite = static_cast<int>(site_xpos.shape(0));
      }
    }
  }
};

// One MjData's arrays as Sensors reads them, with the controller's model, kept alive with it.
struct PySensors {
  using Rows = nb::ndarray<const double, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
  using Out = nb::ndarray<double, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
  using OutVector = nb::ndarray<double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
  std::shared_ptr<RobotModel> robot;
  nb::object data;
  Rows arrays[7];
  SensorViews views;
  SensorConfig config;

  PySensors(std::shared_ptr<RobotModel> robot_, nb::object data_, SensorConfig config_)
      : robot(std::move(robot_)), data(std::move(data_)), config(std::move(config_)) {
    const char* names[7] = {"cfrc_ext", "xfrc_applied", "subtree_com", "xipos", "site_xpos", "xmat", "cvel"};
    const size_t cols[7] = {6, 6, 3, 3, 3, 9, 6};
    for (int i = 0; i < 7; ++i) {
      // No conversion: a copy would be read once and never again.
      arrays[i] = nb::cast<Rows>(data.attr(names[i]), false);
      if (arrays[i].shape(1) != cols[i]) throw std::invalid_argument(std::string("MjData.") + names[i] + " has the wrong width");
    }
    const size_t nbody = arrays[0].shape(0), nsite = arrays[4].shape(0);
    const size_t n_feet = config.foot_bodies.size();
    if (n_feet == 0 || config.sole_sites.size() != n_feet || config.sole_frames.size() != n_feet)
      throw std::invalid_argument("foot_bodies, sole_sites and sole_frames need one entry per foot");
    if (config.nominal.size() != robot->na()) throw std::invalid_argument("nominal must have one angle per joint");
    const auto check = [](int id, size_t n, const char* what) {
      if (id < 0 || static_cast<size_t>(id) >= n) throw std::invalid_argument(std::string(what) + " id out of range");
    };
    check(config.root_body, nbody, "root body");
    check(config.torso_body, nbody, "torso body");
    for (size_t k = 0; k < n_feet; ++k) {
      check(config.foot_bodies[k], nbody, "foot body");
      check(config.sole_sites[k], nsite, "sole site");
      check(config.sole_frames[k], static_cast<size_t>(robot->nframes()), "sole frame");
    }
    views = {arrays[0].data(), arrays[1].data(), arrays[2].data(), arrays[3].data(),
             arrays[4].data(), arrays[5].data(), arrays[6].data()};
  }

  void measure(Out wrenches, Out cops, Out sites, OutVector support_center, OutVector observation) const {
    const size_t n_feet = config.foot_bodies.size();
    if (wrenches.shape(0) != n_feet || wrenches.shape(1) != 6 || cops.shape(0) != n_feet || cops.shape(1) != 3 ||
        sites.shape(0) != n_feet || sites.shape(1) != 3 || support_center.shape(0) != 3 ||
        observation.shape(0) != static_cast<size_t>(config.observation_size()))
      throw std::invalid_argument(
          "wrenches, cops, sites, support_center and observation must be (n_feet, 6), (n_feet, 3), (n_feet, 3), "
          "(3,) and (observation_size,)");
    dbfc::measure(*robot, views, config, wrenches.data(), cops.data(), sites.data(), support_center.data(),
                  observation.data());
  }
};

/// Binds one of the Controller's solves (same command arguments, a StepResult back) as ``name``.
template <void (Controller::*Solve)(const StepCommand&, StepResult&)>
void def_solve(nb::class_<Controller>& cls, const char* name, const char* doc) {
  cls.def(
      name,
      [](Controller& ctl, std::vector<int64_t> contacts, const DArray& com_acceleration,
         const DArray& angular_momentum_rate, std::vector<int64_t> task_frames, const DArray& task_points,
         const DArray& task_wrenches, std::vector<int64_t> swing_contacts, const DArray& swing_accelerations,
         std::vector<int64_t> force_limit_contacts, const DArray& force_limits, const DArray& joint_targets,
         const DArray& joint_velocity_targets) {
        CommandArgs args(ctl, std::move(contacts), com_acceleration, angular_momentum_rate, std::move(task_frames),
                         task_points, task_wrenches, std::move(swing_contacts), swing_accelerations,
                         std::move(force_limit_contacts), force_limits, joint_targets, joint_velocity_targets);
        auto result = std::make_unique<StepResult>();
        (ctl.*Solve)(args.cmd, *result);
        return result;
      },
      "contacts"_a, "com_acceleration"_a, "angular_momentum_rate"_a, "task_frames"_a = std::vector<int64_t>(),
      "task_points"_a.none() = nb::none(), "task_wrenches"_a.none() = nb::none(),
      "swing_contacts"_a = std::vector<int64_t>(), "swing_accelerations"_a.none() = nb::none(),
      "force_limit_contacts"_a = std::vector<int64_t>(), "force_limits"_a.none() = nb::none(),
      "joint_targets"_a.none() = nb::none(), "joint_velocity_targets"_a.none() = nb::none(),
      doc);
}

}  // namespace
}  // namespace dbfc

NB_MODULE(_core, m) {
  using namespace dbfc;
  m.doc() = "Compiled DBFC controller step (Stephens & Atkeson 2010) on Pinocchio and eiquadprog.";
  m.attr("PINOCCHIO_VERSION") = DBFC_PINOCCHIO_VERSION;
  m.def(
      "dense_kernels", [] { return std::string(dense::kernels().name); },
      "The eq (20) kernels this process runs: 'avx2' (AVX2 + FMA) or 'generic' (DBFC_NATIVE_KERNELS=generic forces it).");
  m.def(
      "regularized_least_squares",
      [](const Eigen::MatrixXd& X, const Eigen::VectorXd& y, double w, const std::string& kernels) {
        if (y.size() != X.rows()) throw std::invalid_argument("y must have one entry per row of X");
        const dense::Kernels& k = kernels.empty() ? dense::kernels() : dense::kernels(kernels.c_str());
        const int n = static_cast<int>(X.cols());
        const int rows = dense::padded_rows(static_cast<int>(X.rows()));
        Eigen::MatrixXd Xp = Eigen::MatrixXd::Zero(rows, n);
        Eigen::VectorXd yp = Eigen::VectorXd::Zero(rows);
        Xp.topRows(X.rows()) = X;
        yp.head(y.size()) = y;
        Eigen::MatrixXd A(n, n);
        Eigen::VectorXd q(n), r(rows), s(n), d(n);
        const Eigen::VectorXd weights = Eigen::VectorXd::Constant(n, w);
        if (!dense::regularized_least_squares(k, Xp.data(), rows, rows, n, yp.data(), weights.data(), nullptr, q.data(),
                                              A.data(), r.data(), s.data(), d.data()))
          throw std::invalid_argument("XᵀX + w I is not positive definite");
        return q;
      },
      "X"_a, "y"_a, "w"_a, "kernels"_a = "",
      "argmin ||X q - y||² + w ||q||², as eq (20) is solved (normal matrix, Cholesky, one refinement step);\n"
      "kernels: '' (this process's), 'generic' or 'avx2'.");

  using Polygon = nb::ndarray<const double, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
  const auto corners = [](const Polygon& a, const char* name) {
    if (a.shape(1) != 2) throw std::invalid_argument(std::string(name) + " must have shape (n, 2)");
    return static_cast<int>(a.shape(0));
  };
  m.def(
      "convex_hull",
      [corners](const Polygon& points) {
        const auto hull = geometry::convex_hull(points.data(), corners(points, "points"));
        Eigen::MatrixXd out(static_cast<Eigen::Index>(hull.size()), 2);
        for (size_t i = 0; i < hull.size(); ++i) out.row(static_cast<Eigen::Index>(i)) << hull[i][0], hull[i][1];
        return copy_rowmajor(out);
      },
      "points"_a, "dbfc_gym.laws.capture_point.convex_hull of (n, 2) points: corners (k, 2), counter-clockwise.");
  m.def(
      "polygon_contains",
      [corners](const Polygon& polygon, double x, double y, double tol) {
        return geometry::inside(polygon.data(), corners(polygon, "polygon"), x, y, tol);
      },
      "polygon"_a, "x"_a, "y"_a, "tol"_a, "dbfc_gym.laws.capture_point.inside of the point (x, y).");
  m.def(
      "closest_point",
      [corners](const Polygon& polygon, double x, double y) {
        const auto p = geometry::closest_point(polygon.data(), corners(polygon, "polygon"), x, y);
        return Eigen::Vector2d(p[0], p[1]);
      },
      "polygon"_a, "x"_a, "y"_a, "dbfc_gym.laws.capture_point.closest_point of the point (x, y): (2,).");
  // CapturePointGains from its fields in capture_point.py's order.
  const auto capture_point_gains = [](const std::array<double, 7>& g) {
    return CapturePointGains{g[0], g[1], g[2], g[3], g[4], g[5], g[6]};
  };
  // The capture-point law's soles: (n, 2) half extents, one row per sole frame.
  const auto halves = [corners](const Polygon& a) {
    std::vector<std::array<double, 2>> out(static_cast<size_t>(corners(a, "half_extents")));
    for (size_t i = 0; i < out.size(); ++i) out[i] = {a.data()[2 * i], a.data()[2 * i + 1]};
    return out;
  };
  const auto polygon_rows = [](const std::vector<geometry::Point>& polygon) {
    Eigen::MatrixXd out(static_cast<Eigen::Index>(polygon.size()), 2);
    for (size_t i = 0; i < polygon.size(); ++i) out.row(static_cast<Eigen::Index>(i)) << polygon[i][0], polygon[i][1];
    return copy_rowmajor(out);
  };
  m.def(
      "robot_support_polygon",
      [halves, polygon_rows](const RobotModel& robot, const std::vector<int>& frames, const Polygon& half_extents,
                             double min_share) {
        return polygon_rows(robot_support_polygon(robot, frames, halves(half_extents), min_share));
      },
      "robot"_a, "frames"_a, "half_extents"_a, "min_share"_a,
      "dbfc_gym.laws.capture_point.robot_support_polygon of the sole frames, soles of (n, 2) half extents\n"
      "(already shrunk by the margin): corners (k, 2), counter-clockwise.");
  m.def(
      "capture_point_command",
      [halves, capture_point_gains](const RobotModel& robot, const std::vector<int>& frames, const Polygon& half_extents,
                                    const Eigen::Vector3d& com_target, double gravity, const std::array<double, 7>& gains) {
        const CapturePointResult r =
            capture_point_command(robot, frames, halves(half_extents), com_target, gravity, capture_point_gains(gains));
        return nb::make_tuple(Eigen::Vector3d(r.com_acceleration), Eigen::Vector3d(r.angular_momentum_rate),
                              Eigen::Vector2d(r.capture_point[0], r.capture_point[1]),
                              Eigen::Vector2d(r.cop[0], r.cop[1]), Eigen::Vector2d(r.cmp[0], r.cmp[1]), r.omega, r.hip);
      },
      "robot"_a, "frames"_a, "half_extents"_a, "com_target"_a, "gravity"_a, "gains"_a,
      "dbfc_gym.laws.capture_point.capture_point_command at the robot's last update; gains in\n"
      "CapturePointGains' field order. (C̈_des, L̇_des, ξ, p, r, ω, hip).");

  using Vector = nb::ndarray<const double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
  m.def(
      "swing_sample",
      [corners](const Vector& times, const Eigen::Vector3d& start, const Eigen::Vector3d& end, double duration,
                double apex, double start_time, double start_yaw, double yaw_change, const Vector& starts,
                const Polygon& deltas, double touchdown_time, double touchdown_speed) {
        const int n = corners(deltas, "deltas");
        if (static_cast<int>(starts.shape(0)) != n)
          throw std::invalid_argument("starts and deltas must have one row per correction");
        swing::Trajectory trajectory{{start[0], start[1], start[2]}, {end[0], end[1], end[2]}, duration, apex,
                                     start_time, start_yaw, yaw_change};
        const size_t k = times.shape(0);
        return fresh_rows(k, 12, [&](double* data) {
          swing::sample(trajectory, starts.data(), deltas.data(), n, touchdown_time, touchdown_speed, times.data(),
                        static_cast<int>(k), data);
        });
      },
      "times"_a, "start"_a, "end"_a, "duration"_a, "apex"_a, "start_time"_a, "start_yaw"_a, "yaw_change"_a,
      "starts"_a, "deltas"_a, "touchdown_time"_a, "touchdown_speed"_a,
      "dbfc_gym.walking.swing.RetargetableSwing.sample at K times: (K, 12) rows [position, velocity,\n"
      "acceleration (3 each), yaw, yaw rate, yaw acceleration].");

  using Matrix32 = Eigen::Matrix<double, 3, 2, Eigen::RowMajor>;
  using State32 = nb::ndarray<double, nb::shape<3, 2>, nb::c_contig, nb::device::cpu>;
  using State2 = nb::ndarray<double, nb::shape<2>, nb::c_contig, nb::device::cpu>;
  nb::class_<preview::Gains>(m, "PreviewKernel",
                             "The constants of dbfc_gym.walking.preview.PreviewController, for its compiled step.")
      .def(
          "__init__",
          [](preview::Gains* self, const Eigen::Matrix3d& A, const Eigen::Vector3d& B, const Eigen::Vector3d& C,
             double integral, const Eigen::Vector3d& state, const Eigen::VectorXd& gains) {
            if (gains.size() < 1) throw std::invalid_argument("need at least one preview gain");
            auto* g = new (self) preview::Gains();
            for (int r = 0; r < 3; ++r) {
              for (int c = 0; c < 3; ++c) g->A[3 * r + c] = A(r, c);
              g->B[r] = B[r];
              g->C[r] = C[r];
              g->state[r] = state[r];
            }
            g->integral = integral;
            g->preview.assign(gains.data(), gains.data() + gains.size());
          },
          "A"_a, "B"_a, "C"_a, "gain_integral"_a, "gain_state"_a, "gain_preview"_a)
      .def(
          "step",
          [corners](const preview::Gains& self, const Polygon& points, const Vector& times, double t_start, double dt,
                    const Matrix32& X, const Matrix32& X_prev, const Eigen::Vector2d& jerk) {
            const int m = corners(points, "points");
            if (m < 1 || static_cast<int>(times.shape(0)) != m)
              throw std::invalid_argument("need one breakpoint time per point, at least one");
            Matrix32 x = X, x_prev = X_prev;
            Eigen::Vector2d u = jerk;
            preview::step(self, times.data(), points.data(), m, t_start, dt, x.data(), x_prev.data(), u.data());
            return std::make_tuple(x, u);
          },
          "points"_a, "times"_a, "t_start"_a, "dt"_a, "X"_a, "X_prev"_a, "jerk"_a,
          "PreviewController.step on the reference p_ref(t_start + k dt), k = 0..N, interpolated between the\n"
          "breakpoints (FootstepPlan.zmp_breakpoints): the next state X (3, 2) and its jerk u (2,).")
      .def(
          "advance",
          [corners](const preview::Gains& self, const Polygon& points, const Vector& times, double t, double slack,
                    double sample_time, double dt, State32 X_sample, State2 u, State32 X, State32 X_prev, State2 jerk) {
            const int m = corners(points, "points");
            if (m < 1 || static_cast<int>(times.shape(0)) != m)
              throw std::invalid_argument("need one breakpoint time per point, at least one");
            if (!(dt > 0.0)) throw std::invalid_argument("the sample time dt must be > 0");
            if (!(t >= sample_time + dt - slack)) throw std::invalid_argument("no preview sample is due by t");
            preview::Track track =
                preview_track(sample_time, dt, X_sample.data(), u.data(), X.data(), X_prev.data(), jerk.data());
            preview::advance(self, times.data(), points.data(), m, slack, t, track);
            write_track(track, X_sample.data(), u.data(), X.data(), X_prev.data(), jerk.data());
            return track.t;
          },
          "points"_a, "times"_a, "t"_a, "slack"_a, "sample_time"_a, "dt"_a, "X_sample"_a.noconvert(),
          "u"_a.noconvert(), "X"_a.noconvert(), "X_prev"_a.noconvert(), "jerk"_a.noconvert(),
          "PreviewTrack.advance to t: every sample due (t >= its start + dt - slack) from the one that\n"
          "started at sample_time, each a step on the breakpoints' reference (at least one must be due).\n"
          "Writes the last sample's X_k (3, 2) and jerk u_k (2,) and the controller's X, X_prev and jerk in\n"
          "place (C-contiguous float64 arrays, not copied in) and returns that sample's start [s].");
  m.def(
      "constant_jerk",
      [](const Matrix32& X, const Eigen::Vector2d& u, const Vector& tau) {
        const size_t k = tau.shape(0);
        return fresh_rows(k, 6, [&](double* data) {
          preview::constant_jerk(X.data(), u.data(), tau.data(), static_cast<int>(k), data);
        });
      },
      "X"_a, "u"_a, "tau"_a,
      "dbfc_gym.walking.preview.PreviewTrack._at at K offsets tau into the sample: (K, 6) rows [C, Ċ, C̈ (x, y each)].");

  nb::class_<WholeBodyIK>(m, "WholeBodyIK",
                          "The whole-body IK of dbfc_gym.walking.ik.WholeBodyIK on its own Pinocchio model and data,\n"
                          "built from the same MJCF (the same frame ids).")
      .def(
          "__init__",
          [](WholeBodyIK* self, const std::string& xml_path, int left_frame, int right_frame, int torso_frame,
             const Vector18& row_weights, const Eigen::VectorXd& regulariser, double posture,
             const Eigen::VectorXd& nominal, double tolerance, int max_iterations, double max_step) {
            IKConfig config;
            config.left_frame = left_frame;
            config.right_frame = right_frame;
            config.torso_frame = torso_frame;
            config.row_weights = row_weights;
            config.regulariser = regulariser;
            config.posture = posture;
            config.nominal = nominal;
            config.tolerance = tolerance;
            config.max_iterations = max_iterations;
            config.max_step = max_step;
            new (self) WholeBodyIK(xml_path, std::move(config));
          },
          "xml_path"_a, "left_frame"_a, "right_frame"_a, "torso_frame"_a, "row_weights"_a, "regulariser"_a,
          "posture"_a, "nominal"_a, "tolerance"_a, "max_iterations"_a, "max_step"_a)
      .def(
          "solve",
          [](WholeBodyIK& ik, const Eigen::VectorXd& q_init, const Vector3& com, const Vector3& left_position,
             const Matrix3& left_rotation, const Vector3& right_position, const Matrix3& right_rotation,
             const Matrix3& torso_rotation, const Vector18& velocity) {
            IKTargetValues targets{com, left_position, right_position, left_rotation, right_rotation, torso_rotation,
                                   velocity};
            IKResult result;
            ik.solve(targets, q_init, result);
            return nb::make_tuple(result.q, result.v, Vector18(result.errors), result.iterations);
          },
          "q_init"_a, "com"_a, "left_position"_a, "left_rotation"_a, "right_position"_a, "right_rotation"_a,
          "torso_rotation"_a, "velocity"_a,
          "(q_des, v_des, task errors e (18), Gauss-Newton iterations) from q_init (a unit quaternion).")
      .def(
          "solve_level",
          [](WholeBodyIK& ik, const Eigen::VectorXd& q_init, const Vector3& com, const Vector3& com_velocity,
             const Vector3& left_position, const Vector3& right_position, const Vector3& left_velocity,
             const Vector3& right_velocity, double left_yaw, double right_yaw, double torso_yaw) {
            IKResult result;
            ik.solve_level(q_init, com, com_velocity, left_position, right_position, left_velocity, right_velocity,
                           left_yaw, right_yaw, torso_yaw, result);
            return nb::make_tuple(result.q, result.v, Vector18(result.errors), result.iterations);
          },
          "q_init"_a, "com"_a, "com_velocity"_a, "left_position"_a, "right_position"_a, "left_velocity"_a,
          "right_velocity"_a, "left_yaw"_a, "right_yaw"_a, "torso_yaw"_a,
          "solve for level soles and an upright torso at headings (yaws) [rad], linear velocities only\n"
          "(dbfc_gym.walking.ik.WholeBodyIK.solve_level); q_init's quaternion is normalised here.");

  nb::class_<RobotModel>(m, "RobotModel",
                         "The humanoid's Pinocchio model built from its MJCF (free-flyer from <freejoint>),\n"
                         "with the terms of eq (16)-(17) at the last update; frame ids are Pinocchio's, the same\n"
                         "as pin.buildModelFromMJCF(xml_path) gives in Python.")
      .def(nb::init<const std::string&>(), "xml_path"_a)
      .def_prop_ro("xml_path", &RobotModel::xml_path)
      .def_prop_ro("nq", &RobotModel::nq)
      .def_prop_ro("nv", &RobotModel::nv)
      .def_prop_ro("na", &RobotModel::na)
      .def_prop_ro("nframes", &RobotModel::nframes)
      .def_prop_ro("mass", &RobotModel::mass, "total mass m [kg]")
      .def_prop_ro("gravity", [](const RobotModel& r) { return Eigen::Vector3d(r.gravity()); })
      .def_prop_ro("damping", [](const RobotModel& r) { return Eigen::VectorXd(r.damping()); })
      .def_prop_ro("frame_names", &RobotModel::frame_names)
      .def_prop_ro("joint_names", &RobotModel::joint_names, "actuated joints in Pinocchio order")
      .def(
          "update_from_mujoco",
          [](RobotModel& r, const DArray& qpos, const DArray& qvel, bool dynamics) {
            const double* p = vector_arg(qpos, static_cast<size_t>(r.nq()), "qpos");
            const double* v = vector_arg(qvel, static_cast<size_t>(r.nv()), "qvel");
            check_finite(p, static_cast<size_t>(r.nq()), "qpos");
            check_finite(v, static_cast<size_t>(r.nv()), "qvel");
            r.update_from_mujoco(p, v, dynamics);
          },
          "qpos"_a, "qvel"_a, "dynamics"_a = true,
          "Convert a MuJoCo state (quaternion w,x,y,z; free-joint linear velocity in world axes) to\n"
          "Pinocchio's (q, v) and compute M, N, COM, Ċ, L, Jacobians and J̇q̇ (dynamics False: the\n"
          "kinematic terms now, M, N and J̇q̇ when first read).")
      .def(
          "update",
          [](RobotModel& r, const DArray& q, const DArray& v, bool dynamics) {
            const double* qp = vector_arg(q, static_cast<size_t>(r.nq()), "q");
            const double* vp = vector_arg(v, static_cast<size_t>(r.nv()), "v");
            check_finite(qp, static_cast<size_t>(r.nq()), "q");
            check_finite(vp, static_cast<size_t>(r.nv()), "v");
            r.update(qp, vp, dynamics);
          },
          "q"_a, "v"_a, "dynamics"_a = true,
          "Compute every term at the Pinocchio state (q, v) (dynamics False: M, N and J̇q̇ when first read).")
      .def_prop_ro("q", [](nb::handle self) {
        const RobotModel& r = nb::cast<const RobotModel&>(self);
        return view(r.q().data(), {static_cast<size_t>(r.nq())}, self);
      })
      .def_prop_ro("v", [](nb::handle self) {
        const RobotModel& r = nb::cast<const RobotModel&>(self);
        return view(r.v().data(), {static_cast<size_t>(r.nv())}, self);
      })
      .def_prop_ro(
          "M", [](nb::handle self) { return matrix_view(nb::cast<const RobotModel&>(self).M(), self); },
          "mass matrix of eq (16), nv x nv, symmetric (read-only view)")
      .def_prop_ro(
          "N",
          [](nb::handle self) {
            const RobotModel& r = nb::cast<const RobotModel&>(self);
            return view(r.N().data(), {static_cast<size_t>(r.nv())}, self);
          },
          "bias of eq (16): nonlinear effects + joint damping q̇")
      .def_prop_ro("com", [](nb::handle self) { return view(nb::cast<const RobotModel&>(self).com().data(), {3}, self); })
      .def_prop_ro("com_velocity", [](nb::handle self) {
        return view(nb::cast<const RobotModel&>(self).com_velocity().data(), {3}, self);
      })
      .def_prop_ro(
          "angular_momentum",
          [](nb::handle self) { return view(nb::cast<const RobotModel&>(self).angular_momentum().data(), {3}, self); },
          "centroidal angular momentum L (world axes, about the COM)")
      .def(
          "frame_position",
          [](const RobotModel& r, int64_t fid) { return Eigen::Vector3d(r.frame_position(frame_arg(r, fid))); },
          "frame"_a)
      .def(
          "frame_rotation",
          [](const RobotModel& r, int64_t fid) {
            Eigen::MatrixXd R = r.frame_rotation(frame_arg(r, fid));
            return copy_rowmajor(R);
          },
          "frame"_a)
      .def(
          "frame_jacobian",
          [](const RobotModel& r, int64_t fid) {
            Eigen::MatrixXd J(6, r.nv());
            r.frame_jacobian(frame_arg(r, fid), J);
            return copy_rowmajor(J);
          },
          "frame"_a, "6 x nv LOCAL_WORLD_ALIGNED Jacobian: rows [v_origin; ω] in world axes")
      .def(
          "frame_bias_acceleration",
          [](const RobotModel& r, int64_t fid) { return Vector6(r.frame_bias_acceleration(frame_arg(r, fid))); },
          "frame"_a, "J̇q̇ of eq (17): classical acceleration [a_origin; α] at q̈ = 0, world axes")
      .def(
          "frame_velocity",
          [](const RobotModel& r, int64_t fid) { return Vector6(r.frame_velocity(frame_arg(r, fid))); }, "frame"_a,
          "[v_origin; ω] in world axes")
      .def(
          "point_jacobian",
          [](const RobotModel& r, int64_t fid, const DArray& point) {
            Eigen::MatrixXd J(6, r.nv());
            r.point_jacobian(frame_arg(r, fid), point_arg(point), J);
            return copy_rowmajor(J);
          },
          "frame"_a, "point"_a, "Jacobian of a world point rigidly attached to the frame")
      .def(
          "point_bias_acceleration",
          [](const RobotModel& r, int64_t fid, const DArray& point) {
            return Vector6(r.point_bias_acceleration(frame_arg(r, fid), point_arg(point)));
          },
          "frame"_a, "point"_a, "J̇q̇ of a world point attached to the frame");

  nb::class_<StepResult>(m, "SolveResult",
                         "One controller step's torques and diagnostics; array fields are read-only views.")
      .def_prop_ro("tau", [](nb::handle s) {
        const auto& r = nb::cast<const StepResult&>(s);
        return view(r.tau.data(), {static_cast<size_t>(r.tau.size())}, s);
      }, "clipped torques in joint order (na,) [N·m]")
      .def_prop_ro("ctrl", [](nb::handle s) {
        const auto& r = nb::cast<const StepResult&>(s);
        return view(r.ctrl.data(), {static_cast<size_t>(r.ctrl.size())}, s);
      }, "clipped torques in actuator order (nu,): write to MjData.ctrl")
      .def_prop_ro("tau_ff", [](nb::handle s) {
        const auto& r = nb::cast<const StepResult&>(s);
        return view(r.tau_ff.data(), {static_cast<size_t>(r.tau_ff.size())}, s);
      }, "feed-forward torques of eq (20)/(18), before clipping")
      .def_prop_ro("tau_fb", [](nb::handle s) {
        const auto& r = nb::cast<const StepResult&>(s);
        return view(r.tau_fb.data(), {static_cast<size_t>(r.tau_fb.size())}, s);
      }, "joint feedback of eq (25)")
      .def_prop_ro("clipped", [](nb::handle s) {
        const auto& r = nb::cast<const StepResult&>(s);
        return ROBoolArray(r.clipped.data(), {static_cast<size_t>(r.clipped.size())}, s);
      })
      .def_prop_ro("wrenches", [](nb::handle s) {
        const auto& r = nb::cast<const StepResult&>(s);
        return view(r.wrenches.data(), {static_cast<size_t>(r.n_contacts), 6}, s);
      }, "F̂ (n_contacts, 6): [F; M] per supporting contact, world axes, moment about the contact frame")
      .def_prop_ro("path", [](const StepResult& r) { return static_cast<int>(r.path); },
                   "0 direct, 1 qp, 2 least_squares, 3 failed")
      .def_prop_ro("path_name", [](const StepResult& r) { return std::string(path_name(r.path)); },
                   "the ContactPath value: single_support_direct, qp, least_squares or failed")
      .def_ro("status", &StepResult::status, "the QP solver's status (eiquadprog), or 'direct'")
      .def_ro("residual", &StepResult::residual, "||K F̂ - u||")
      .def_ro("violation", &StepResult::violation, "max(B F̂ - c, 0)")
      .def_prop_ro("qdd", [](nb::handle s) {
        const auto& r = nb::cast<const StepResult&>(s);
        return view(r.qdd.data(), {static_cast<size_t>(r.qdd.size())}, s);
      }, "q̈ (nv,) in Pinocchio's velocity convention")
      .def_ro("dynamics_residual", &StepResult::dynamics_residual, "||G z - f|| of eq (19)/(20)")
      .def_prop_ro("centroidal_target", [](nb::handle s) {
        return view(nb::cast<const StepResult&>(s).centroidal_target.data(), {6}, s);
      }, "u of eq (5)/(21)")
      .def_prop_ro("com_acceleration", [](const StepResult& r) { return Vector3(r.com_acceleration); },
                   "the executed command's C̈_des [m/s²]")
      .def_prop_ro("angular_momentum_rate", [](const StepResult& r) { return Vector3(r.angular_momentum_rate); },
                   "the executed command's L̇_des [N·m]");

  auto controller = nb::class_<Controller>(m, "Controller",
                                           "DBFC with VMC tasks, compiled: the two-stage step (contact QP, eq 6-15, then eq 20)\n"
                                           "and the joint QP of eq (18), at the robot's last update.")
      .def(
          "__init__",
          [](Controller* self, std::shared_ptr<RobotModel> robot, std::vector<int> contact_frames,
             std::vector<std::pair<Eigen::MatrixXd, Eigen::VectorXd>> local_rows, const Vector6& contact_weights,
             const Vector6& residual_weights, double tolerance, double qdd_weight, double tau_weight,
             const Eigen::VectorXd& joint_kp, const Eigen::VectorXd& joint_kd, const Eigen::VectorXd& torque_limit,
             std::vector<int> actuator_dofs, const Eigen::VectorXd& default_posture, std::vector<int> posture_dofs,
             double posture_weight, double posture_kp, double posture_kd) {
            ControllerConfig cfg;
            cfg.contact_frames = std::move(contact_frames);
            for (auto& rows : local_rows) cfg.local_rows.push_back(ContactRows{std::move(rows.first), std::move(rows.second)});
            cfg.contact_weights = contact_weights;
            cfg.residual_weights = residual_weights;
            cfg.tolerance = tolerance;
            cfg.qdd_weight = qdd_weight;
            cfg.tau_weight = tau_weight;
            cfg.joint_kp = joint_kp;
            cfg.joint_kd = joint_kd;
            cfg.torque_limit = torque_limit;
            cfg.actuator_dofs = std::move(actuator_dofs);
            cfg.default_posture = default_posture;
            cfg.posture_dofs = std::move(posture_dofs);
            cfg.posture_weight = posture_weight;
            cfg.posture_kp = posture_kp;
            cfg.posture_kd = posture_kd;
            new (self) Controller(std::move(robot), std::move(cfg));
          },
          "robot"_a, "contact_frames"_a, "local_rows"_a, "contact_weights"_a, "residual_weights"_a, "tolerance"_a,
          "qdd_weight"_a, "tau_weight"_a, "joint_kp"_a, "joint_kd"_a, "torque_limit"_a, "actuator_dofs"_a,
          "default_posture"_a, "posture_dofs"_a = std::vector<int>(), "posture_weight"_a = 1.0, "posture_kp"_a = 0.0,
          "posture_kd"_a = 0.0,
          "contact_frames: Pinocchio frame ids of the contact surfaces; local_rows: per contact the rows\n"
          "(B_local (k x 6), c_local (k,)) of B f <= c on its local wrench (ContactSurface.local_inequalities);\n"
          "posture_dofs, posture_weight, posture_kp, posture_kd: eq (20)'s posture reference (PostureReference).")
      .def_prop_ro("robot", &Controller::robot)
      .def_prop_ro("contact_frames", [](const Controller& c) { return c.config().contact_frames; });
  def_solve<&Controller::solve>(
      controller, "solve", "The two-stage DBFC step: contact wrenches by eq (6)-(15), then eq (20), feedback (25), clipping.");
  def_solve<&Controller::solve_full_qp>(
      controller, "solve_full_qp",
      "The joint QP of eq (18): q̈, τ, F̂ together, torque limits as inequalities (pyramid friction).");

  nb::class_<CommandArgs>(m, "StepCommand",
                          "A command in the arguments of Controller.solve, checked and held for Controller.run.")
      .def(nb::init<const Controller&, std::vector<int64_t>, const DArray&, const DArray&, std::vector<int64_t>,
                    const DArray&, const DArray&, std::vector<int64_t>, const DArray&, std::vector<int64_t>,
                    const DArray&, const DArray&, const DArray&>(),
           "controller"_a, "contacts"_a, "com_acceleration"_a, "angular_momentum_rate"_a,
           "task_frames"_a = std::vector<int64_t>(), "task_points"_a.none() = nb::none(),
           "task_wrenches"_a.none() = nb::none(), "swing_contacts"_a = std::vector<int64_t>(),
           "swing_accelerations"_a.none() = nb::none(), "force_limit_contacts"_a = std::vector<int64_t>(),
           "force_limits"_a.none() = nb::none(), "joint_targets"_a.none() = nb::none(),
           "joint_velocity_targets"_a.none() = nb::none());

  nb::class_<PyMujocoLink>(m, "MujocoLink",
                           "One MuJoCo simulation as Controller.run steps it: mj_step's address (from the mujoco\n"
                           "package's libmujoco), the MjModel and MjData (through their _address), views of the\n"
                           "robot's qpos and qvel in MjData (a scene may hold more), the MjData.warning indices that\n"
                           "mean a divergence.")
      .def(nb::init<uintptr_t, nb::object, nb::object, PyMujocoLink::Doubles, PyMujocoLink::Doubles,
                    std::vector<int>, uintptr_t, uintptr_t>(),
           "mj_step_address"_a, "model"_a, "data"_a, "qpos"_a.noconvert(), "qvel"_a.noconvert(), "divergence"_a,
           "rne_post_address"_a = 0, "transform_address"_a = 0,
           "rne_post_address: mj_rnePostConstraint's (0: none), for a RecoverNominal to read the feet's loads\n"
           "from MjData.cfrc_ext and xfrc_applied; transform_address: with it, mju_transformSpatial's (0: none),\n"
           "for a CopFeedback to move them to the sole sites.")
      .def_prop_rw(
          "timed", [](const PyMujocoLink& l) { return l.link.timed; }, [](PyMujocoLink& l, bool on) { l.link.timed = on; },
          "time every mj_step of Controller.run into physics_seconds")
      .def_prop_rw(
          "physics_seconds", [](const PyMujocoLink& l) { return l.link.physics_seconds; },
          [](PyMujocoLink& l, double s) { l.link.physics_seconds = s; }, "wall-clock seconds inside mj_step (when timed)")
      .def("set_overlap", &PyMujocoLink::set_overlap, "mj_step1_address"_a, "mj_step2_address"_a,
           "Run each DBFC step of Controller.run on a helper thread while this one runs its physics step's\n"
           "mj_step1, then mj_step2 with its torques (mj_step bit for bit with the Euler and implicit\n"
           "integrators; not RK4). 0, 0 stops it.")
      .def_prop_ro(
          "overlapped", [](const PyMujocoLink& l) { return l.link.overlap != nullptr; },
          "whether DBFC steps run beside mj_step1 (set_overlap)");

  controller.def(
      "run",
      [](Controller& ctl, const CommandArgs& command, PyMujocoLink& sim, int n, int every, int phase,
         const StepResult* previous, bool full_qp, BalanceNominal* nominal, TrackingNominal* tracking,
         RecoverNominal* recover, CopFeedback* feedback,
         nb::ndarray<double, nb::ndim<2>, nb::c_contig, nb::device::cpu> applied) {
        const RobotModel& robot = *ctl.robot();
        const size_t nu = ctl.config().actuator_dofs.size();
        if (sim.qpos.shape(0) != static_cast<size_t>(robot.nq()) || sim.qvel.shape(0) != static_cast<size_t>(robot.nv()) ||
            sim.ctrl.shape(0) != nu)
          throw std::invalid_argument("the link's qpos, qvel and MjData.ctrl do not match the controller's model");
        double* rows = nullptr;
        if (applied.is_valid()) {
          if (applied.shape(0) < static_cast<size_t>(std::max(n, 0)) || applied.shape(1) != nu)
            throw std::invalid_argument("applied must have shape (>= n, nu)");
          rows = applied.data();
        }
        auto result = std::make_unique<StepResult>();
        if (previous != nullptr) *result = *previous;  // its ctrl is held until the next solve
        LoopResult done;
        {
          // The DBFC step on the helper thread touches no Python object; what other Python threads do
          // meanwhile cannot wait on this one.
          std::optional<nb::gil_scoped_release> unlocked;
          if (sim.link.overlap != nullptr) unlocked.emplace();
          done = run_closed_loop(ctl, command.cmd, sim.link, n, every, phase, previous != nullptr, full_qp, nominal,
                                 tracking, recover, feedback, rows, *result);
        }
        return std::make_tuple(done.steps, done.diverged, done.solves, std::move(result), done.triggered);
      },
      "command"_a, "link"_a, "n"_a, "every"_a = 1, "phase"_a = 0, "previous"_a.none() = nb::none(),
      "full_qp"_a = false, "nominal"_a.none() = nb::none(), "tracking"_a.none() = nb::none(),
      "recover"_a.none() = nb::none(), "cop_feedback"_a.none() = nb::none(), "applied"_a.noconvert().none() = nb::none(),
      "n physics steps of (model update from MjData, solve, write MjData.ctrl, mj_step) in C++, with\n"
      "one command; a solve at the steps s = phase, phase + 1, ... with s % every == 0 (and at the first\n"
      "when previous is None), previous's ctrl held in between. Returns (steps, diverged, solves, the\n"
      "last SolveResult, triggered); stops after a step that raised a divergence warning. nominal: a\n"
      "BalanceNominal the command's C̈_des and L̇_des are residuals on. tracking: a TrackingNominal, the\n"
      "walker's command (a row per DBFC step). recover: a RecoverNominal, Recover-v0's command with its\n"
      "stepper standing; the loop stops after the step that follows a solve whose step_trigger is > 0\n"
      "(returned last: triggered). cop_feedback: a CopFeedback updated after each step. applied: (>= n, nu)\n"
      "gets each step's ctrl.");

  nb::class_<CopFeedback>(m, "CopFeedback",
                          "Lift-v0's COP force feedback of eq (32) (dbfc_gym.laws.lift.CopIntegrator) integrated in C++\n"
                          "after every physics step of Controller.run and run_physics, the COP from the feet's cfrc_ext as\n"
                          "Plant.total_cop measures it.")
      .def(
          "__init__",
          [](CopFeedback* self, double gain, double limit, double dt, std::vector<int> foot_bodies,
             std::vector<int> sole_sites, int root_body, double min_load) {
            new (self) CopFeedback();
            self->gain = gain;
            self->limit = limit;
            self->dt = dt;
            self->foot_bodies = std::move(foot_bodies);
            self->sole_sites = std::move(sole_sites);
            self->root_body = root_body;
            self->min_load = min_load;
          },
          "gain"_a, "limit"_a, "dt"_a, "foot_bodies"_a, "sole_sites"_a, "root_body"_a, "min_load"_a = 1.0,
          "gain: K_i / T_0 [1/s]; limit: the bound on each component of the shift [m]; dt: the physics step [s];\n"
          "foot_bodies, sole_sites: per foot its body and sole site; root_body: the robot's root; min_load: the\n"
          "total F_z [N] below which there is no COP.")
      .def_prop_rw(
          "shift", [](const CopFeedback& f) { return std::make_tuple(f.shift[0], f.shift[1]); },
          [](CopFeedback& f, std::tuple<double, double> s) {
            f.shift[0] = std::get<0>(s);
            f.shift[1] = std::get<1>(s);
          },
          "the integral's state (x, y) [m]");

  nb::class_<PdLaw>(m, "PdLaw",
                    "PD mode's law (envs.actions.PDMode.control) for run_physics: per actuator i,\n"
                    "clip(kp[i] (target[i] - qpos[qpos_index[i]]) - kd[i] qvel[qvel_index[i]], ±limit[i]).")
      .def(
          "__init__",
          [](PdLaw* self, Eigen::VectorXd kp, Eigen::VectorXd kd, Eigen::VectorXd limit, std::vector<int> qpos_index,
             std::vector<int> qvel_index) {
            new (self) PdLaw{std::move(kp), std::move(kd), std::move(limit), std::move(qpos_index), std::move(qvel_index)};
          },
          "kp"_a, "kd"_a, "limit"_a, "qpos_index"_a, "qvel_index"_a);

  m.def(
      "run_physics",
      [](PyMujocoLink& sim, int n, CopFeedback* feedback, const PdLaw* pd,
         nb::ndarray<const double, nb::ndim<1>, nb::c_contig, nb::device::cpu> targets,
         nb::ndarray<double, nb::ndim<2>, nb::c_contig, nb::device::cpu> applied) {
        const int nu = static_cast<int>(sim.ctrl.shape(0));
        const double* target = nullptr;
        if (pd != nullptr) {
          pd->validate(static_cast<int>(sim.qpos.shape(0)), static_cast<int>(sim.qvel.shape(0)), nu);
          if (!targets.is_valid() || targets.shape(0) != static_cast<size_t>(nu))
            throw std::invalid_argument("the PD law needs one target per actuator");
          target = targets.data();
        }
        double* rows = nullptr;
        if (applied.is_valid()) {
          if (applied.shape(0) < static_cast<size_t>(std::max(n, 0)) || applied.shape(1) != static_cast<size_t>(nu))
            throw std::invalid_argument("applied must have shape (>= n, nu)");
          rows = applied.data();
        }
        const LoopResult done = run_physics(sim.link, n, feedback, pd, target, rows, nu);
        return std::make_tuple(done.steps, done.diverged);
      },
      "link"_a, "n"_a, "cop_feedback"_a.none() = nb::none(), "pd"_a.none() = nb::none(),
      "targets"_a.none() = nb::none(), "applied"_a.noconvert().none() = nb::none(),
      "n physics steps; with pd (a PdLaw) and its targets (one per actuator) the PD law writes MjData.ctrl\n"
      "before each, else MjData.ctrl stays as it is; cop_feedback (a CopFeedback) is updated after each;\n"
      "applied (>= n, nu) gets each step's ctrl. Returns (steps, diverged), stopping after a step that\n"
      "raised a divergence warning.");

  using Rows = nb::ndarray<const double, nb::c_contig, nb::device::cpu>;
  const auto flat = [](const Rows& a) { return std::vector<double>(a.data(), a.data() + a.size()); };
  nb::class_<TrackingNominal>(m, "TrackingNominal",
                              "The walker's command over a stretch (dbfc_gym.walking.walker.WalkingController.stretch):\n"
                              "references per DBFC step, the state feedback of eq (34), (26), (35) evaluated in C++.")
      .def(
          "__init__",
          [flat](TrackingNominal* self, bool residual, const Rows& com, const Rows& com_velocity,
                 const Rows& com_acceleration, const Vector3& com_kp, const Vector3& com_kd, double angular_gain,
                 int64_t torso_frame, const Matrix3& torso_target, double torso_kp, double torso_kd,
                 int64_t swing_contact, int swing_frame, const Rows& swing_position, const Rows& swing_velocity,
                 const Rows& swing_acceleration, const Rows& swing_rotation, const Rows& swing_yaw_rate,
                 const Rows& swing_yaw_acceleration, const Eigen::Vector4d& swing_gains, const Rows& joint_targets,
                 const Rows& joint_velocity_targets, const Rows& force_limits) {
            auto* t = new (self) TrackingNominal();
            t->rows = com.ndim() > 0 ? static_cast<int>(com.shape(0)) : 0;
            t->residual = residual;
            t->com = flat(com);
            t->com_velocity = flat(com_velocity);
            t->com_acceleration = flat(com_acceleration);
            t->com_kp = com_kp;
            t->com_kd = com_kd;
            t->angular_gain = angular_gain;
            t->torso_frame = torso_frame;
            t->torso_target = torso_target;
            t->torso_kp = torso_kp;
            t->torso_kd = torso_kd;
            t->swing_contact = swing_contact;
            t->swing_frame = swing_frame;
            t->swing_position = flat(swing_position);
            t->swing_velocity = flat(swing_velocity);
            t->swing_acceleration = flat(swing_acceleration);
            t->swing_rotation = flat(swing_rotation);
            t->swing_yaw_rate = flat(swing_yaw_rate);
            t->swing_yaw_acceleration = flat(swing_yaw_acceleration);
            t->swing_kp = swing_gains[0];
            t->swing_kd = swing_gains[1];
            t->swing_rot_kp = swing_gains[2];
            t->swing_rot_kd = swing_gains[3];
            t->joint_targets = flat(joint_targets);
            t->joint_velocity_targets = flat(joint_velocity_targets);
            t->force_limits = flat(force_limits);
          },
          "residual"_a, "com"_a, "com_velocity"_a, "com_acceleration"_a, "com_kp"_a, "com_kd"_a, "angular_gain"_a,
          "torso_frame"_a, "torso_target"_a, "torso_kp"_a, "torso_kd"_a, "swing_contact"_a, "swing_frame"_a,
          "swing_position"_a, "swing_velocity"_a, "swing_acceleration"_a, "swing_rotation"_a, "swing_yaw_rate"_a,
          "swing_yaw_acceleration"_a, "swing_gains"_a, "joint_targets"_a, "joint_velocity_targets"_a, "force_limits"_a,
          "Rows of (rows, k) arrays, one per DBFC step; torso_frame / swing_contact -1: none; swing_gains:\n"
          "(kp, kd, rot_kp, rot_kd); force_limits: (rows, supports), NaN = none.")
      .def_ro("rows", &TrackingNominal::rows);

  using StretchVector = nb::ndarray<const double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
  using StretchRows = nb::ndarray<const double, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
  using StretchOut = nb::ndarray<double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
  using Matrix32R = Eigen::Matrix<double, 3, 2, Eigen::RowMajor>;
  nb::class_<WalkerStretch>(m, "WalkerStretch",
                            "The walker's stretch (dbfc_gym.walking.walker.WalkingController.stretch) compiled\n"
                            "(native/src/walker.hpp): the rows of a TrackingNominal written as Controller.run reaches\n"
                            "each DBFC step (TrackingNominal.follow), or all at once (fill), with the capture-point\n"
                            "adaptations due inside the stretch (set_adaptation); state and adaptations read back.")
      .def(
          "__init__",
          [](WalkerStretch* self, double com_z, double slack, double touchdown_speed, const preview::Gains& kernel,
             const StretchVector& plan_times, const StretchRows& plan_points, double preview_t, double preview_dt,
             const Matrix32R& X, const Eigen::Vector2d& u, const Matrix32R& controller_X,
             const Matrix32R& controller_X_prev, const Eigen::Vector2d& controller_jerk, WholeBodyIK& engine,
             bool ik_solved, double ik_time, double ik_period, const Eigen::VectorXd& ik_q,
             const Eigen::VectorXd& joint_positions, const Eigen::VectorXd& joint_velocities,
             const Eigen::Vector3d& left_position, double left_yaw, const Eigen::Vector3d& right_position,
             double right_yaw, int swing_side, const Eigen::Vector3d& swing_start, const Eigen::Vector3d& swing_end,
             double swing_duration, double swing_apex, double swing_start_time, double swing_start_yaw,
             double swing_yaw_change, const StretchVector& swing_starts, const StretchRows& swing_deltas,
             double touchdown_time) {
            if (plan_points.shape(0) != plan_times.shape(0) || plan_points.shape(1) != 2)
              throw std::invalid_argument("plan_points must be (m, 2) for m plan_times");
            if (swing_side < -1 || swing_side > 1) throw std::invalid_argument("swing_side must be -1, 0 or 1");
            const preview::Track preview = preview_track(preview_t, preview_dt, X.data(), u.data(), controller_X.data(),
                                                         controller_X_prev.data(), controller_jerk.data());
            StretchIK ik;
            ik.solved = ik_solved;
            ik.time = ik_time;
            ik.period = ik_period;
            ik.q = ik_q;
            ik.joint_positions = joint_positions;
            ik.joint_velocities = joint_velocities;
            StretchFeet feet;
            for (int a = 0; a < 3; ++a) {
              feet.position[0][a] = left_position[a];
              feet.position[1][a] = right_position[a];
            }
            feet.yaw[0] = left_yaw;
            feet.yaw[1] = right_yaw;
            feet.swing = swing_side;
            if (swing_side >= 0) {
              if (swing_deltas.shape(0) != swing_starts.shape(0) ||
                  (swing_deltas.shape(0) > 0 && swing_deltas.shape(1) != 2))
                throw std::invalid_argument("swing_starts and swing_deltas must have one row per correction");
              feet.trajectory = {{swing_start[0], swing_start[1], swing_start[2]},
                                 {swing_end[0], swing_end[1], swing_end[2]},
                                 swing_duration, swing_apex, swing_start_time, swing_start_yaw, swing_yaw_change};
              feet.starts.assign(swing_starts.data(), swing_starts.data() + swing_starts.shape(0));
              feet.deltas.assign(swing_deltas.data(), swing_deltas.data() + swing_deltas.size());
              feet.touchdown_time = touchdown_time;
            }
            new (self) WalkerStretch(
                com_z, slack, touchdown_speed, kernel,
                std::vector<double>(plan_times.data(), plan_times.data() + plan_times.shape(0)),
                std::vector<double>(plan_points.data(), plan_points.data() + plan_points.size()), preview, engine,
                std::move(ik), std::move(feet));
          },
          nb::keep_alive<1, 5>(), nb::keep_alive<1, 15>(), "com_z"_a, "slack"_a, "touchdown_speed"_a, "kernel"_a,
          "plan_times"_a, "plan_points"_a, "preview_t"_a, "preview_dt"_a, "X"_a, "u"_a, "controller_X"_a,
          "controller_X_prev"_a, "controller_jerk"_a, "engine"_a, "ik_solved"_a, "ik_time"_a, "ik_period"_a,
          "ik_q"_a, "joint_positions"_a, "joint_velocities"_a, "left_position"_a, "left_yaw"_a, "right_position"_a,
          "right_yaw"_a, "swing_side"_a, "swing_start"_a, "swing_end"_a, "swing_duration"_a, "swing_apex"_a,
          "swing_start_time"_a, "swing_start_yaw"_a, "swing_yaw_change"_a, "swing_starts"_a, "swing_deltas"_a,
          "touchdown_time"_a)
      .def(
          "set_adaptation",
          [](WalkerStretch& w, double gain, double until, double period, double omega, double max_forward,
             double max_backward, double min_width, double max_width, double side_sign, const Eigen::Vector3d& stance,
             const StretchRows& steps, const Eigen::Vector2d& zmp_start, bool stop, double adapt_time,
             const Eigen::Vector2d& target) {
            if (steps.shape(1) != 2) throw std::invalid_argument("steps must be (n, 2)");
            StretchAdaptation a;
            a.gain = gain, a.until = until, a.period = period, a.omega = omega;
            a.max_forward = max_forward, a.max_backward = max_backward, a.min_width = min_width, a.max_width = max_width;
            a.side_sign = side_sign;
            std::copy(stance.data(), stance.data() + 3, a.stance);
            a.steps.assign(steps.data(), steps.data() + steps.size());
            std::copy(zmp_start.data(), zmp_start.data() + 2, a.zmp_start);
            a.stop = stop;
            a.adapt_time = adapt_time;
            std::copy(target.data(), target.data() + 2, a.target);
            w.set_adaptation(std::move(a));
          },
          "gain"_a, "until"_a, "period"_a, "omega"_a, "max_forward"_a, "max_backward"_a, "min_width"_a, "max_width"_a,
          "side_sign"_a, "stance"_a, "steps"_a, "zmp_start"_a, "stop"_a, "adapt_time"_a, "target"_a,
          "Gait.adapt inside the stretch: its parameters (adapt_gain, adapt_until, preview_dt, ω, the StepLimits,\n"
          "the swinging side's lateral sign), the plan made at touchdown (stance x, y, yaw; steps (n, 2); its ZMP\n"
          "start; whether it stops), the last adaptation's time and the swing's target (x, y).")
      .def(
          "set_touchdown",
          [](WalkerStretch& w, int foot_body, double search, double threshold) {
            w.set_touchdown(StretchTouchdown{foot_body, search, threshold});
          },
          "foot_body"_a, "search"_a, "threshold"_a,
          "Watch for the swing's touchdown (Gait.touchdown_found): the swing foot's MjModel body, the search\n"
          "time [s] (touchdown_search) and the F_z [N] above which it is down; Controller.run then stops after\n"
          "the physics step at whose end it is found (triggered).")
      .def("set_lift_off", &WalkerStretch::set_lift_off, "lift_off"_a,
           "A double-support stretch: the lift-off time [s] (Gait.next_event_time) after which it cannot go on;\n"
           "its boundary takes the walker's step (preview samples) where the lift-off is not due then.")
      .def(
          "fill",
          [](WalkerStretch& w, TrackingNominal& nominal, const StretchVector& times) {
            const int k = static_cast<int>(times.shape(0));
            w.allocate(k, nominal);
            for (int i = 0; i < k; ++i) w.row(i, times.data()[i], nominal);
          },
          "nominal"_a, "times"_a, "Every row of nominal at times (no adaptation inside): the stretch at once.")
      .def(
          "drive",
          [](WalkerStretch& w, TrackingNominal& nominal, const StretchVector& times, const StretchVector& step_times,
             std::optional<StretchRows> force_limits) {
            w.allocate(static_cast<int>(times.shape(0)), nominal);
            if (force_limits) nominal.force_limits.assign(force_limits->data(), force_limits->data() + force_limits->size());
            nominal.times.assign(times.data(), times.data() + times.shape(0));
            nominal.step_times.assign(step_times.data(), step_times.data() + step_times.shape(0));
            nominal.live = &w;
          },
          nb::keep_alive<2, 1>(), "nominal"_a, "times"_a, "step_times"_a, "force_limits"_a.none() = nb::none(),
          "nominal's rows at times (its DBFC steps) written by Controller.run as it reaches each, after the\n"
          "adaptations due at the physics steps at step_times (one per physics step of the run, and the time\n"
          "after the last: the walker's step there, where the stretch takes it: continued); force_limits:\n"
          "nominal's F_z bound rows anew (rows, supports), for a stretch driven again.")
      .def_prop_ro("continued", &WalkerStretch::continued,
                   "The stretch took the walker's step after its last loop: it can be driven on.")
      .def(
          "preview_into",
          [](const WalkerStretch& w, State32 X_sample, State2 u, State32 X, State32 X_prev, State2 jerk) {
            write_track(w.preview(), X_sample.data(), u.data(), X.data(), X_prev.data(), jerk.data());
            return w.preview().t;
          },
          "X_sample"_a.noconvert(), "u"_a.noconvert(), "X"_a.noconvert(), "X_prev"_a.noconvert(),
          "jerk"_a.noconvert(),
          "The preview's state written into the PreviewTrack's (X_sample, u) and its controller's (X, X_prev,\n"
          "jerk) arrays in place (C-contiguous float64); returns the current sample's start [s].")
      .def(
          "ik_into",
          [](const WalkerStretch& w, StretchOut q, StretchOut v, StretchOut errors) {
            const StretchIK& ik = w.ik();
            if (ik.solves > 0) {
              const auto fill = [](const Eigen::VectorXd& from, StretchOut& to, const char* name) {
                if (static_cast<Eigen::Index>(to.shape(0)) != from.size())
                  throw std::invalid_argument(std::string(name) + " has the wrong size");
                std::copy(from.data(), from.data() + from.size(), to.data());
              };
              fill(ik.last.q, q, "q");
              fill(ik.last.v, v, "v");
              fill(ik.last.errors, errors, "errors");
            }
            return std::make_tuple(ik.solves, ik.time, ik.last.iterations);
          },
          "q"_a.noconvert(), "v"_a.noconvert(), "errors"_a.noconvert(),
          "The IK's last solve written into q (nq), v (nv) and errors (18) in place, where it solved; returns\n"
          "(solves, the last solve's time [s], its iterations).")
      .def(
          "take_adaptations",
          [](WalkerStretch& w) -> nb::object {
            const auto records = w.take_records();
            if (records.empty()) return nb::none();
            int retargeted = 0;
            nb::object shift = nb::none();
            for (const auto& r : records)
              if (r.retargeted) {
                ++retargeted;
                shift = nb::cast(Eigen::Vector2d(r.shift[0], r.shift[1]));
              }
            return nb::make_tuple(static_cast<int>(records.size()), retargeted, records.back().t, shift);
          },
          "The adaptations since the last call, forgotten here: None, or (how many, how many retargeted the\n"
          "swing, the last one's time, the last retargeting shift (2) or None).")
      .def_prop_ro(
          "swing_corrections",
          [](const WalkerStretch& w) {
            const StretchFeet& f = w.feet();
            const size_t k = f.starts.size();
            Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor> deltas(static_cast<Eigen::Index>(k), 2);
            std::copy(f.deltas.begin(), f.deltas.end(), deltas.data());
            const double* target = w.adaptation().target;
            return nb::make_tuple(Eigen::VectorXd(Eigen::Map<const Eigen::VectorXd>(f.starts.data(), static_cast<Eigen::Index>(k))),
                                  deltas, Eigen::Vector2d(target[0], target[1]));
          },
          "The swing's retargeting corrections (starts (k,), deltas (k, 2)) and target (x, y) as the stretch left them.");

  nb::class_<BalanceNominal>(m, "BalanceNominal",
                             "The standing law (dbfc_gym.laws.balance.balance_command, C_des above the centre of\n"
                             "the sole frames at com_height) that Controller.run adds a residual command to.")
      .def(
          "__init__",
          [](BalanceNominal* self, double com_kp, double com_kd, double angular_gain, double com_height,
             std::vector<int> frames, int torso_body, int64_t torso_frame, const Matrix3& torso_target, double torso_kp,
             double torso_kd) {
            new (self) BalanceNominal{com_kp,     com_kd,      angular_gain, com_height, std::move(frames),
                                      torso_body, torso_frame, torso_target, torso_kp,   torso_kd};
          },
          "com_kp"_a, "com_kd"_a, "angular_gain"_a, "com_height"_a, "frames"_a, "torso_body"_a = -1,
          "torso_frame"_a = -1, "torso_target"_a = Matrix3::Identity().eval(), "torso_kp"_a = 0.0, "torso_kd"_a = 0.0,
          "torso_body >= 0: Posture-v0's torso torque of eq (26) from MjData's state of that body toward\n"
          "torso_target (the command's one task wrench, on torso_frame, its residual).")
      .def_prop_ro("torso_torque", [](const BalanceNominal& b) { return Eigen::Vector3d(b.torso_torque); },
                   "the last DBFC step's torso torque, nominal + residual [N·m]")
      .def(
          "set_lift",
          [](BalanceNominal& b, int body, int velocity_dof, double target, double kp, double kd, double mass,
             double gravity, double residual) {
            b.cop_shift = true;
            b.lift = BalanceNominal::Lift{body, velocity_dof, target, kp, kd, mass, gravity, residual, 0.0};
          },
          "lift_body"_a, "velocity_dof"_a, "target"_a, "kp"_a, "kd"_a, "mass"_a, "gravity"_a, "residual"_a,
          "Lift-v0's nominal: C_des shifted by the loop's CopFeedback (eq 32) and F_lift of eq (29) on lift_body\n"
          "(its height from MjData.xpos, its vertical velocity MjData.qvel[velocity_dof]; P_des, K_p, K_d, m_ff,\n"
          "|g|) plus the command's residual, shared by the command's task wrenches as vertical forces.")
      .def_prop_ro("lift_force", [](const BalanceNominal& b) { return b.lift.force; },
                   "the last DBFC step's F_lift, nominal + residual [N]");

  nb::class_<RecoverNominal>(m, "RecoverNominal",
                             "Recover-v0's command with its stepper standing (envs.recover.RecoverEnv): the\n"
                             "capture-point law and stepping trigger (residual) and the torso posture torque,\n"
                             "evaluated in C++ at each DBFC step of Controller.run; step_trigger, step_target and\n"
                             "step_duration: the last DBFC step's (RecoverEnv reads them back).")
      .def(
          "__init__",
          [capture_point_gains](RecoverNominal* self, bool residual, std::vector<int> soles,
                                std::vector<std::array<double, 2>> half_extents,
             std::vector<int> foot_bodies, double com_height, double gravity, const std::array<double, 7>& gains,
             double horizon, double trigger_margin, double step_margin, double step_time, double contact_force,
             double lifted, int64_t torso_frame, double torso_kp, double torso_kd, double step_trigger,
             const std::array<double, 2>& step_target, double step_duration) {
            auto* r = new (self) RecoverNominal();
            r->residual = residual;
            r->soles = std::move(soles);
            r->half_extents = std::move(half_extents);
            r->foot_bodies = std::move(foot_bodies);
            r->com_height = com_height;
            r->gravity = gravity;
            r->gains = capture_point_gains(gains);
            r->horizon = horizon;
            r->trigger_margin = trigger_margin;
            r->step_margin = step_margin;
            r->step_time = step_time;
            r->contact_force = contact_force;
            r->lifted = lifted;
            r->torso_frame = torso_frame;
            r->torso_kp = torso_kp;
            r->torso_kd = torso_kd;
            r->step_trigger = step_trigger;
            r->step_target[0] = step_target[0];
            r->step_target[1] = step_target[1];
            r->step_duration = step_duration;
          },
          "residual"_a, "soles"_a, "half_extents"_a, "foot_bodies"_a, "com_height"_a, "gravity"_a, "gains"_a,
          "horizon"_a, "trigger_margin"_a, "step_margin"_a, "step_time"_a, "contact_force"_a, "lifted"_a,
          "torso_frame"_a, "torso_kp"_a, "torso_kd"_a, "step_trigger"_a, "step_target"_a, "step_duration"_a)
      .def_prop_ro("step_trigger", [](const RecoverNominal& r) { return r.values.step_trigger; })
      .def_prop_ro("step_target",
                   [](const RecoverNominal& r) { return Eigen::Vector2d(r.values.step_target[0], r.values.step_target[1]); })
      .def_prop_ro("step_duration", [](const RecoverNominal& r) { return r.values.step_duration; });

  nb::class_<PySensors>(m, "Sensors",
                        "The plant's foot wrenches and COPs and the shared observation terms (envs.observation),\n"
                        "read from one MjData's arrays and the controller's model in one call.")
      .def(
          "__init__",
          [](PySensors* self, std::shared_ptr<RobotModel> robot, nb::object data, int root_body, int torso_body,
             std::vector<int> foot_bodies, std::vector<int> sole_sites, std::vector<int> sole_frames,
             const Eigen::VectorXd& nominal, double weight, double min_force) {
            SensorConfig config{root_body, torso_body, std::move(foot_bodies), std::move(sole_sites),
                                std::move(sole_frames), nominal, weight, min_force};
            new (self) PySensors(std::move(robot), std::move(data), std::move(config));
          },
          "robot"_a, "data"_a, "root_body"_a, "torso_body"_a, "foot_bodies"_a, "sole_sites"_a, "sole_frames"_a,
          "nominal"_a, "weight"_a, "min_force"_a = 1.0)
      .def_prop_ro("observation_size", [](const PySensors& s) { return s.config.observation_size(); })
      .def("measure", &PySensors::measure, "wrenches"_a.noconvert(), "cops"_a.noconvert(), "sites"_a.noconvert(),
           "support_center"_a.noconvert(), "observation"_a.noconvert(),
           "After mj_rnePostConstraint and the model's update from the same state: write the foot wrenches\n"
           "(n_feet, 6) [N, N·m], their world COPs (n_feet, 3) [m], the sole sites (n_feet, 3) [m], the\n"
           "centre of the sole frames (3,) [m] and the shared observation terms.");
}
