// Planar support-polygon geometry of dbfc_gym.laws.capture_point, compiled: the monotone-chain
// convex hull, the support polygon of rectangular soles, the point-in-polygon test and the
// nearest point of a polygon. The same operations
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

// A rectangular sole: centre (x, y) [m], the top-left 2 x 2 block of its world rotation (row-major),
// half extents (hx, hy) [m] along its own x and y (already shrunk by any margin).
struct Sole {
  double x, y;
  double r00, r01, r10, r11;
  double hx, hy;
};

// support_polygon of capture_point.py: the hull of the soles' corners; with a share s > 0, the hull
// of (1 - n s) hull ⊕ s sole_1 ⊕ ... ⊕ s sole_n (each foot keeps at least s of the load).
std::vector<Point> support_polygon(const std::vector<Sole>& soles, double min_share);

// Whether (x, y) is not right of any edge of the counter-clockwise polygon (k x 2) by more than tol.
bool inside(const double* polygon, int k, double x, double y, double tol);

// The polygon's point nearest to (x, y): itself when inside (tol 1e-12), else the nearest point
// of the nearest edge (the first edge among equals).
Point closest_point(const double* polygon, int k, double x, double y);

}  // namespace dbfc::geometry
