// See cop_feedback.hpp. The expressions follow Plant.foot_wrenches, Plant.total_cop and
// CopIntegrator.update term by term (plain double arithmetic, no FMA in this module).
#include "cop_feedback.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace dbfc {

namespace {

const double kIdentity[9] = {1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0};

}  // namespace

void CopFeedback::validate(const MujocoLink& link) const {
  if (link.rne_post == nullptr || link.transform_spatial == nullptr || link.cfrc_ext == nullptr)
    throw std::invalid_argument("the COP feedback reads the feet's loads: the link needs mj_rnePostConstraint and "
                                "mju_transformSpatial");
  if (foot_bodies.empty() || sole_sites.size() != foot_bodies.size())
    throw std::invalid_argument("the COP feedback needs one sole site per foot body");
  for (int body : foot_bodies)
    if (body < 0 || body >= link.nbody) throw std::invalid_argument("foot body out of range");
  if (root_body < 0 || root_body >= link.nbody) throw std::invalid_argument("root body out of range");
  for (int site : sole_sites)
    if (site < 0 || site >= link.nsite) throw std::invalid_argument("sole site out of range");
  if (!std::isfinite(gain) || !(dt > 0.0) || !(limit >= 0.0))
    throw std::invalid_argument("the COP feedback needs a finite gain, dt > 0 and limit >= 0");
}

void CopFeedback::update(MujocoLink& link) {
  if (gain == 0.0) return;
  link.rne_post(link.model, link.data);
  const double* com = link.subtree_com + 3 * root_body;
  const int n_feet = static_cast<int>(foot_bodies.size());
  // Plant.total_cop: Σ (F_z p + (-M_y, M_x)) / Σ F_z over the feet's wrenches about their sites.
  double load = 0.0, x = 0.0, y = 0.0;
  double center[3] = {0.0, 0.0, 0.0};  // sole_positions().mean(axis=0)
  for (int k = 0; k < n_feet; ++k) {
    const int body = foot_bodies[k];
    const double* site = link.site_xpos + 3 * sole_sites[k];
    double ext[6];
    std::copy(link.cfrc_ext + 6 * body, link.cfrc_ext + 6 * body + 6, ext);
    const double* applied = link.xfrc_applied + 6 * body;
    if (std::any_of(applied, applied + 6, [](double a) { return a != 0.0; })) {
      const double pushed_in[6] = {applied[3], applied[4], applied[5], applied[0], applied[1], applied[2]};
      double pushed[6];
      link.transform_spatial(pushed, pushed_in, 1, com, link.xipos + 3 * body, kIdentity);
      for (int i = 0; i < 6; ++i) ext[i] = ext[i] - pushed[i];
    }
    double spatial[6];  // [moment about the site; force]
    link.transform_spatial(spatial, ext, 1, site, com, kIdentity);
    const double fz = spatial[5];
    load += fz;
    x += fz * site[0] - spatial[1];
    y += fz * site[1] + spatial[0];
    for (int i = 0; i < 3; ++i) center[i] = k == 0 ? site[i] : center[i] + site[i];
  }
  if (load < min_load) return;
  const double cop[2] = {x / load, y / load};
  if (!std::isfinite(cop[0]) || !std::isfinite(cop[1])) return;
  for (int i = 0; i < 2; ++i) {
    const double target = center[i] / n_feet;
    shift[i] += gain * (target - cop[i]) * dt;
    shift[i] = std::min(std::max(shift[i], -limit), limit);
  }
}

}  // namespace dbfc
