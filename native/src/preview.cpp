// See preview.hpp; every expression follows dbfc_gym.walking.preview (PreviewController.step,
// PreviewTrack._at) and np.interp (numpy/_core/src/multiarray/compiled_base.c, arr_interp).
#include "preview.hpp"

#include <algorithm>
#include <cmath>

namespace dbfc::preview {

namespace {

// np.interp(x, times, points[:, a]) for both columns: the left / right end value outside the
// breakpoints, else slope (x - t_j) + p_j on the segment with t_j <= x < t_{j+1}.
void interp(const double* times, const double* points, int m, double x, double* out) {
  if (x < times[0]) {
    out[0] = points[0];
    out[1] = points[1];
    return;
  }
  if (x >= times[m - 1]) {
    out[0] = points[2 * (m - 1)];
    out[1] = points[2 * (m - 1) + 1];
    return;
  }
  const int j = static_cast<int>(std::upper_bound(times, times + m, x) - times) - 1;
  for (int a = 0; a < 2; ++a) {
    const double y0 = points[2 * j + a], y1 = points[2 * (j + 1) + a];
    const double slope = (y1 - y0) / (times[j + 1] - times[j]);
    double y = slope * (x - times[j]) + y0;
    if (std::isnan(y)) {  // numpy's retry from the right end, then the flat segment
      y = slope * (x - times[j + 1]) + y1;
      if (std::isnan(y) && y0 == y1) y = y0;
    }
    out[a] = y;
  }
}

}  // namespace

void step(const Gains& g, const double* times, const double* points, int m, double t_start, double dt, double* X,
          double* X_prev, double* jerk) {
  const int n = static_cast<int>(g.preview.size());
  double ref[2], next[2], preview[2] = {0.0, 0.0};
  interp(times, points, m, t_start, ref);
  const double ref0[2] = {ref[0], ref[1]};
  for (int j = 0; j < n; ++j) {  // Σ_j G_p(j) (p_ref(k+j+1) - p_ref(k+j))
    interp(times, points, m, t_start + dt * static_cast<double>(j + 1), next);
    for (int a = 0; a < 2; ++a) {
      preview[a] += g.preview[j] * (next[a] - ref[a]);
      ref[a] = next[a];
    }
  }
  double u[2];
  for (int a = 0; a < 2; ++a) {
    const double zmp = g.C[0] * X[a] + g.C[1] * X[2 + a] + g.C[2] * X[4 + a];
    const double state = g.state[0] * (X[a] - X_prev[a]) + g.state[1] * (X[2 + a] - X_prev[2 + a]) +
                         g.state[2] * (X[4 + a] - X_prev[4 + a]);
    u[a] = jerk[a] + (-g.integral * (zmp - ref0[a]) - state - preview[a]);
  }
  double next_X[6];
  for (int r = 0; r < 3; ++r)
    for (int a = 0; a < 2; ++a)
      next_X[2 * r + a] = g.A[3 * r] * X[a] + g.A[3 * r + 1] * X[2 + a] + g.A[3 * r + 2] * X[4 + a] + g.B[r] * u[a];
  std::copy(X, X + 6, X_prev);
  std::copy(next_X, next_X + 6, X);
  jerk[0] = u[0];
  jerk[1] = u[1];
}

void advance(const Gains& gains, const double* times, const double* points, int m, double slack, double t,
             Track& p) {
  while (t >= p.t + p.dt - slack) {
    p.t = p.t + p.dt;
    std::copy(p.controller_X, p.controller_X + 6, p.X);
    step(gains, times, points, m, p.t, p.dt, p.controller_X, p.controller_X_prev, p.controller_jerk);
    std::copy(p.controller_jerk, p.controller_jerk + 2, p.u);
  }
}

void constant_jerk(const double* X, const double* u, const double* tau, int k, double* out) {
  for (int i = 0; i < k; ++i) {
    const double t = tau[i];
    double* row = out + 6 * i;
    for (int a = 0; a < 2; ++a) {
      const double x = X[a], v = X[2 + a], acc = X[4 + a];
      row[a] = x + v * t + 0.5 * acc * t * t + u[a] * (t * t * t) / 6.0;
      row[2 + a] = v + acc * t + 0.5 * u[a] * t * t;
      row[4 + a] = acc + u[a] * t;
    }
  }
}

}  // namespace dbfc::preview
