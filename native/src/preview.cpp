// See preview.hpp; every expression follows dbfc_gym.walking.preview (PreviewController.step,
// PreviewTrack._at) and np.interp (numpy/_core/src/multiarray/compiled_base.c, arr_interp).
#include "preview.hpp"

#include <algorithm>
#include <cmath>

namespace dbfc::preview {

namespace {

// np.interp(x, times, points[:, a]) for both columns at increasing x: the left / right end value
// outside the breakpoints, else slope (x - t_j) + p_j on the segment with t_j <= x < t_{j+1}. The
// segment is found by walking on from the last one (upper_bound's j at increasing x) and its slope
// is computed once per segment: np.interp's numbers, without a search and a division per point.
class Interpolator {
 public:
  Interpolator(const double* times, const double* points, int m) : times_(times), points_(points), m_(m) {}

  void operator()(double x, double* out) {
    if (x < times_[0]) {
      out[0] = points_[0];
      out[1] = points_[1];
      return;
    }
    if (x >= times_[m_ - 1]) {
      out[0] = points_[2 * (m_ - 1)];
      out[1] = points_[2 * (m_ - 1) + 1];
      return;
    }
    if (j_ < 0 || x < times_[j_])
      j_ = static_cast<int>(std::upper_bound(times_, times_ + m_, x) - times_) - 1;
    else
      while (times_[j_ + 1] <= x) ++j_;
    if (j_ != slope_j_) {
      for (int a = 0; a < 2; ++a)
        slope_[a] = (points_[2 * (j_ + 1) + a] - points_[2 * j_ + a]) / (times_[j_ + 1] - times_[j_]);
      slope_j_ = j_;
    }
    for (int a = 0; a < 2; ++a) {
      const double y0 = points_[2 * j_ + a], y1 = points_[2 * (j_ + 1) + a];
      double y = slope_[a] * (x - times_[j_]) + y0;
      if (std::isnan(y)) {  // numpy's retry from the right end, then the flat segment
        y = slope_[a] * (x - times_[j_ + 1]) + y1;
        if (std::isnan(y) && y0 == y1) y = y0;
      }
      out[a] = y;
    }
  }

 private:
  const double* times_;
  const double* points_;
  int m_, j_ = -1, slope_j_ = -1;
  double slope_[2] = {0.0, 0.0};
};

}  // namespace

void step(const Gains& g, const double* times, const double* points, int m, double t_start, double dt, double* X,
          double* X_prev, double* jerk) {
  const int n = static_cast<int>(g.preview.size());
  Interpolator interp(times, points, m);
  double ref[2], next[2], preview[2] = {0.0, 0.0};
  interp(t_start, ref);
  const double ref0[2] = {ref[0], ref[1]};
  for (int j = 0; j < n; ++j) {  // Σ_j G_p(j) (p_ref(k+j+1) - p_ref(k+j))
    interp(t_start + dt * static_cast<double>(j + 1), next);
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
