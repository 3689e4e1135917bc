// The swing foot's minimum-jerk trajectory with its retargeting corrections
// (dbfc_gym.walking.swing.RetargetableSwing.sample), compiled: the walker samples it at every DBFC
// step of a stretch. The same operations in the same order as the Python reference (no FMA in
// this module), except the sums over the corrections, which numpy forms as a matrix product.
#pragma once

namespace dbfc::swing {

// SwingTrajectory: take-off and touchdown sole positions [m], duration T [s], apex height [m],
// take-off time t_0 [s], take-off yaw and the (wrapped) yaw change [rad].
struct Trajectory {
  double start[3];
  double end[3];
  double duration;
  double apex;
  double start_time;
  double start_yaw;
  double yaw_change;
};

// Row i of out (row-major k x 12) is the desired sole motion at times[i]: position, velocity,
// acceleration (3 each) [m, m/s, m/s²], yaw, yaw rate, yaw acceleration [rad, rad/s, rad/s²].
// Corrections: n horizontal shifts deltas (row-major n x 2) [m], each blended in by the
// minimum-jerk profile from starts[j] to touchdown_time; past touchdown_time the sole descends
// at touchdown_speed [m/s].
void sample(const Trajectory& trajectory, const double* starts, const double* deltas, int n, double touchdown_time,
            double touchdown_speed, const double* times, int k, double* out);

}  // namespace dbfc::swing
