// The walker's ZMP preview control (dbfc_gym.walking.preview), compiled: one step of
// PreviewController.step on a footstep plan's ZMP reference (FootstepPlan.zmp_reference, the
// breakpoints interpolated as np.interp does), and the constant-jerk sample PreviewTrack._at.
// The walker runs a step every preview sample (10 ms) and samples C(t) at every DBFC step of a
// stretch. The same operations as the reference, in plain double arithmetic (no FMA in this
// module); the sums over the horizon and the 3 x 3 products in sequential order, where numpy's
// matrix products may group them otherwise (round-off).
#pragma once

#include <vector>

namespace dbfc::preview {

// The controller's constants: A (3 x 3 row-major), B, C (3), G_i, G_x (3), G_p (N).
struct Gains {
  double A[9];
  double B[3];
  double C[3];
  double integral;
  double state[3];
  std::vector<double> preview;
};

// PreviewController.step with zmp_reference = p_ref(t_start + k dt), k = 0..N, p_ref the linear
// interpolation of the breakpoints (times (m), points (m x 2 row-major), held outside them).
// X, X_prev (3 x 2 row-major: rows x, ẋ, ẍ) and jerk (2) are the controller's state, updated.
void step(const Gains& gains, const double* times, const double* points, int m, double t_start, double dt,
          double* X, double* X_prev, double* jerk);

// PreviewTrack's state: the current sample's start t [s] and length dt, its X_k (3 x 2 row-major)
// and jerk u_k (2), and the controller's X, X_prev and jerk (PreviewController._X, _X_prev, _jerk).
struct Track {
  double t = 0.0, dt = 0.0;
  double X[6] = {0}, u[2] = {0};
  double controller_X[6] = {0}, controller_X_prev[6] = {0}, controller_jerk[2] = {0};
};

// PreviewTrack.advance to t [s]: every sample due (t >= its start + dt - slack) started in turn, as
// _start(_t + dt) starts it (X_k, then the step's jerk u_k), on the breakpoints' reference.
void advance(const Gains& gains, const double* times, const double* points, int m, double slack, double t,
             Track& track);

// PreviewTrack._at: C(τ), Ċ(τ), C̈(τ) of the sample X (3 x 2) with jerk u (2) at k offsets τ [s]
// into it, rows of out (k x 6 row-major): position, velocity, acceleration (x, y each).
void constant_jerk(const double* X, const double* u, const double* tau, int k, double* out);

}  // namespace dbfc::preview
