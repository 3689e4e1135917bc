// Planar support-polygon geometry of dbfc_gym.laws.capture_point, compiled: the monotone-chain
// convex hull, the point-in-polygon test and the nearest point of a polygon. The same operations
// in the same order as the Python reference (plain double arithmetic, no FMA in this module), so
// the results are the same bit for bit: the capture-point law and the stepper ask for them
// several times every physics step.
#pragma once

#include <array>
#include <vector>

namespace dbfc::geometry {

using Point = std::array<double, 2>;

// Corners of the convex hull of n points (x, y) (row-major n x 2), counter-clockwise from the
// lowest (x, y); points that make no left turn beyond 1e-12 (collinear, duplicates) are dropped.
std::vector<Point> convex_hull(const double* xy, int n);

// Whether (x, y) is not right of any edge of the counter-clockwise polygon (k x 2) by more than tol.
bool inside(const double* polygon, int k, double x, double y, double tol);

// The polygon's point nearest to (x, y): itself when inside (tol 1e-12), else the nearest point
// of the nearest edge (the first edge among equals).
Point closest_point(const double* polygon, int k, double x, double y);

}  // namespace dbfc::geometry
