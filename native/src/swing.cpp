// See swing.hpp; every expression follows dbfc_gym.walking.swing (minimum_jerk,
// SwingTrajectory.sample, RetargetableSwing.sample and _corrections).
#include "swing.hpp"

#include <algorithm>

namespace dbfc::swing {

namespace {

struct Profile {
  double s, ds, dds;
};

// minimum_jerk: (s, ds/dτ, d²s/dτ²) at τ clamped to [0, 1].
Profile minimum_jerk(double tau) {
  tau = std::min(std::max(tau, 0.0), 1.0);
  const double t2 = tau * tau;
  const double t3 = t2 * tau;
  return {t3 * (10.0 - 15.0 * tau + 6.0 * t2), 30.0 * t2 * (1.0 - 2.0 * tau + t2),
          60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2)};
}

}  // namespace

void sample(const Trajectory& tr, const double* starts, const double* deltas, int n, double touchdown_time,
            double touchdown_speed, const double* times, int k, double* out) {
  const double T = tr.duration, half = 0.5 * T;
  const double delta[3] = {tr.end[0] - tr.start[0], tr.end[1] - tr.start[1], tr.end[2] - tr.start[2]};
  for (int i = 0; i < k; ++i) {
    const double t = times[i];
    double* row = out + 12 * i;
    const double tau = (t - tr.start_time) / T;
    const double inside = (tau > 0.0 && tau < 1.0) ? 1.0 : 0.0;
    const bool up = tau < 0.5;
    const Profile h = minimum_jerk(tau);
    const Profile v = minimum_jerk(up ? 2.0 * tau : 2.0 * tau - 1.0);
    const double ds = h.ds * inside / T, dds = h.dds * inside / (T * T);
    for (int a = 0; a < 2; ++a) {
      row[a] = tr.start[a] + h.s * delta[a];
      row[3 + a] = ds * delta[a];
      row[6 + a] = dds * delta[a];
    }
    const double z_from = up ? tr.start[2] : tr.apex;
    const double dz = up ? tr.apex - tr.start[2] : tr.end[2] - tr.apex;
    row[2] = z_from + dz * v.s;
    row[5] = dz * v.ds * inside / half;
    row[8] = dz * v.dds * inside / (half * half);
    row[9] = tr.start_yaw + tr.yaw_change * h.s;
    row[10] = tr.yaw_change * ds;
    row[11] = tr.yaw_change * dds;
    double shift[3][2] = {{0.0, 0.0}, {0.0, 0.0}, {0.0, 0.0}};
    for (int j = 0; j < n; ++j) {
      const double Tj = touchdown_time - starts[j];
      const double tau_j = (t - starts[j]) / Tj;
      const Profile c = minimum_jerk(tau_j);
      const double on = tau_j > 0.0 ? 1.0 : 0.0;
      const double in = on * (tau_j < 1.0 ? 1.0 : 0.0);
      const double weights[3] = {c.s * on, c.ds * in / Tj, c.dds * in / (Tj * Tj)};
      for (int d = 0; d < 3; ++d)
        for (int a = 0; a < 2; ++a) shift[d][a] += weights[d] * deltas[2 * j + a];
    }
    if (n > 0)
      for (int d = 0; d < 3; ++d)
        for (int a = 0; a < 2; ++a) row[3 * d + a] += shift[d][a];
    if (t > touchdown_time) {  // the ground search after the planned touchdown
      row[2] -= touchdown_speed * (t - touchdown_time);
      row[3] = row[4] = 0.0;
      row[5] = -touchdown_speed;
      row[6] = row[7] = row[8] = 0.0;
    }
  }
}

}  // namespace dbfc::swing
