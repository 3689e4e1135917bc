#include "geometry.hpp"

#include <algorithm>
#include <cmath>

namespace dbfc::geometry {

namespace {

// Andrew's monotone chain over sorted points, as capture_point.convex_hull's half(): the chain
// without its last point (the next half's first).
void half(const std::vector<Point>& points, bool reversed, std::vector<Point>& hull) {
  std::vector<Point> out;
  out.reserve(points.size());
  const int n = static_cast<int>(points.size());
  for (int k = 0; k < n; ++k) {
    const Point& p = points[reversed ? n - 1 - k : k];
    while (out.size() >= 2) {
      const Point& o = out[out.size() - 2];
      const Point& a = out.back();
      if ((a[0] - o[0]) * (p[1] - o[1]) - (a[1] - o[1]) * (p[0] - o[0]) > 1e-12) break;
      out.pop_back();
    }
    out.push_back(p);
  }
  if (!out.empty()) out.pop_back();
  hull.insert(hull.end(), out.begin(), out.end());
}

}  // namespace

std::vector<Point> convex_hull(const double* xy, int n) {
  std::vector<Point> points(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) points[static_cast<size_t>(i)] = {xy[2 * i], xy[2 * i + 1]};
  // Lexicographic and stable, as Python sorts tuples: of equal points (0.0 and -0.0) the first stays first.
  std::stable_sort(points.begin(), points.end());
  std::vector<Point> hull;
  half(points, false, hull);
  half(points, true, hull);
  return hull;
}

std::vector<Point> support_polygon(const std::vector<Sole>& soles, double min_share) {
  // The corners in the reference's order: (-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy) about each centre.
  constexpr double kSigns[4][2] = {{-1.0, -1.0}, {1.0, -1.0}, {1.0, 1.0}, {-1.0, 1.0}};
  std::vector<std::array<Point, 4>> corners(soles.size());
  std::vector<double> xy;
  xy.reserve(8 * soles.size());
  for (size_t i = 0; i < soles.size(); ++i) {
    const Sole& s = soles[i];
    for (int c = 0; c < 4; ++c) {
      const double lx = kSigns[c][0] * s.hx, ly = kSigns[c][1] * s.hy;
      corners[i][c] = {s.x + (lx * s.r00 + ly * s.r01), s.y + (lx * s.r10 + ly * s.r11)};
      xy.push_back(corners[i][c][0]);
      xy.push_back(corners[i][c][1]);
    }
  }
  std::vector<Point> hull = convex_hull(xy.data(), static_cast<int>(xy.size() / 2));
  if (min_share <= 0.0) return hull;
  const double free_share = 1.0 - static_cast<double>(soles.size()) * min_share;
  std::vector<Point> points(hull.size());
  for (size_t k = 0; k < hull.size(); ++k) points[k] = {free_share * hull[k][0], free_share * hull[k][1]};
  for (const auto& sole : corners) {  // Minkowski sum with s·sole, vertex by vertex (row k·4 + c)
    std::vector<Point> sum;
    sum.reserve(4 * points.size());
    for (const Point& p : points)
      for (const Point& c : sole) sum.push_back({p[0] + min_share * c[0], p[1] + min_share * c[1]});
    points.swap(sum);
  }
  return convex_hull(points.data()->data(), static_cast<int>(points.size()));
}

bool inside(const double* polygon, int k, double x, double y, double tol) {
  if (k == 0) return true;  // numpy's all() of nothing
  double ox = polygon[2 * (k - 1)], oy = polygon[2 * (k - 1) + 1];
  for (int i = 0; i < k; ++i) {
    const double ax = polygon[2 * i], ay = polygon[2 * i + 1];
    if ((ax - ox) * (y - oy) - (ay - oy) * (x - ox) < -tol) return false;
    ox = ax;
    oy = ay;
  }
  return true;
}

Point closest_point(const double* polygon, int k, double x, double y) {
  if (inside(polygon, k, x, y, 1e-12)) return {x, y};
  Point best{x, y};
  double best_distance = 0.0;
  for (int i = 0; i < k; ++i) {
    const int j = (i + 1) % k;
    const double ax = polygon[2 * i], ay = polygon[2 * i + 1];
    const double ex = polygon[2 * j] - ax, ey = polygon[2 * j + 1] - ay;
    const double t = std::min(std::max(((x - ax) * ex + (y - ay) * ey) / (ex * ex + ey * ey), 0.0), 1.0);
    const double cx = ax + t * ex, cy = ay + t * ey;
    const double dx = cx - x, dy = cy - y;
    const double distance = dx * dx + dy * dy;
    // np.argmin's choice: the first minimum, a NaN (a zero-length edge) before any number.
    if (i == 0 || distance < best_distance || (std::isnan(distance) && !std::isnan(best_distance))) {
      best = {cx, cy};
      best_distance = distance;
    }
  }
  return best;
}

}  // namespace dbfc::geometry
