// The judge's geometry: FCL bodies, a brute-force 3-D hull for FCL's convex faces, 2-D hulls and
// 2-D signed distances (the not_above footprint test). Nothing here is shared with the filter.
#include "shapes.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "judge.hpp"
#include "semsafe/error.hpp"

namespace semsafe::judge {
namespace detail {

using Eigen::Vector3d;

constexpr double kCore = 1e-9;  // the radius of a round body's core [m]

FclBody capsule_body(const Vector3d& a, const Vector3d& b, double radius) {
  FclBody body;
  const Vector3d d = b - a;
  const double len = d.norm();
  if (len > 1e-12) {
    body.geom = std::make_shared<fcl::Capsuled>(kCore, len);
    body.local.linear() = Eigen::Quaterniond::FromTwoVectors(Vector3d::UnitZ(), d).toRotationMatrix();
  } else {
    body.geom = std::make_shared<fcl::Sphered>(kCore);
  }
  body.radius = radius;
  body.local.translation() = 0.5 * (a + b);
  body.center = 0.5 * (a + b);
  body.bound = 0.5 * len + radius;
  return body;
}

FclBody convex_body(const std::vector<Vector3d>& pts) {
  const int n = static_cast<int>(pts.size());
  if (n < 4) throw Error(ErrorCode::kInvalidArgument, "judge: a convex body needs at least 4 points");
  Vector3d c = Vector3d::Zero();
  for (const Vector3d& p : pts) c += p;
  c /= n;
  double diameter = 0.0;
  for (const Vector3d& p : pts) diameter = std::max(diameter, 2.0 * (p - c).norm());
  const double eps = 1e-9 * std::max(diameter, 1e-3);
  // Facet planes: every plane through three points with all points on one side.
  std::vector<std::pair<Vector3d, double>> planes;
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j)
      for (int k = j + 1; k < n; ++k) {
        Vector3d nrm = (pts[j] - pts[i]).cross(pts[k] - pts[i]);
        if (nrm.norm() < 1e-12 * diameter * diameter) continue;
        nrm.normalize();
        double off = nrm.dot(pts[i]);
        if (nrm.dot(c) > off) {
          nrm = -nrm;
          off = -off;
        }
        bool facet = true;
        for (int m = 0; m < n && facet; ++m) facet = nrm.dot(pts[m]) <= off + eps;
        if (!facet) continue;
        bool seen = false;
        for (const auto& [pn, po] : planes) seen = seen || ((pn - nrm).norm() < 1e-7 && std::abs(po - off) < eps * 10);
        if (!seen) planes.emplace_back(nrm, off);
      }
  if (planes.size() < 4) throw Error(ErrorCode::kInvalidArgument, "judge: the points of a convex body are (nearly) flat");
  auto verts = std::make_shared<std::vector<Vector3d>>();
  std::vector<int> index(static_cast<std::size_t>(n), -1);
  auto faces = std::make_shared<std::vector<int>>();
  for (const auto& [nrm, off] : planes) {
    std::vector<int> on;
    for (int m = 0; m < n; ++m)
      if (std::abs(nrm.dot(pts[m]) - off) <= 10 * eps) on.push_back(m);
    // order counter-clockwise about the outward normal; drop points repeated within eps
    Vector3d fc = Vector3d::Zero();
    for (int m : on) fc += pts[m];
    fc /= static_cast<double>(on.size());
    const Vector3d u = (pts[on[0]] - fc).normalized(), v = nrm.cross(u);
    std::sort(on.begin(), on.end(), [&](int x, int y) {
      return std::atan2((pts[x] - fc).dot(v), (pts[x] - fc).dot(u)) < std::atan2((pts[y] - fc).dot(v), (pts[y] - fc).dot(u));
    });
    faces->push_back(static_cast<int>(on.size()));
    for (int m : on) {
      if (index[m] < 0) {
        index[m] = static_cast<int>(verts->size());
        verts->push_back(pts[m]);
      }
      faces->push_back(index[m]);
    }
  }
  FclBody body;
  body.geom = std::make_shared<fcl::Convexd>(verts, static_cast<int>(planes.size()), faces);
  body.center = c;
  for (const Vector3d& p : pts) body.bound = std::max(body.bound, (p - c).norm());
  return body;
}

namespace {
// the radius around a body's FCL geometry: a round body's radius plus its core's
double rounding(const FclBody& b) { return b.radius > 0.0 || b.geom->getNodeType() == fcl::GEOM_SPHERE || b.geom->getNodeType() == fcl::GEOM_CAPSULE ? b.radius + kCore : 0.0; }
}  // namespace

double signed_distance(const FclBody& a, const fcl::Transform3d& wa, const FclBody& b, const fcl::Transform3d& wb) {
  const fcl::Transform3d ta = wa * a.local, tb = wb * b.local;
  fcl::DistanceRequestd req;
  // FCL's own GJK: with libccd's, hull-to-capsule-core distances were off by up to 1 cm against the
  // peer geometry (tests/judge); the independent solver agrees to 1e-6
  req.gjk_solver_type = fcl::GST_INDEP;
  req.distance_tolerance = 1e-9;
  fcl::DistanceResultd res;
  const double d = fcl::distance(a.geom.get(), ta, b.geom.get(), tb, req, res);
  if (d > 0.0) return d - rounding(a) - rounding(b);
  fcl::CollisionRequestd creq(1, true);
  creq.gjk_solver_type = fcl::GST_LIBCCD;
  fcl::CollisionResultd cres;
  fcl::collide(a.geom.get(), ta, b.geom.get(), tb, creq, cres);
  double core = 0.0;  // touching
  if (cres.isCollision()) {
    double depth = 0.0;
    for (std::size_t i = 0; i < cres.numContacts(); ++i) depth = std::max(depth, cres.getContact(i).penetration_depth);
    core = -std::max(depth, 1e-12);
  }
  return core - rounding(a) - rounding(b);
}

}  // namespace detail

using Eigen::Vector2d;

std::vector<Vector2d> convex_hull_2d(std::vector<Vector2d> p) {
  std::sort(p.begin(), p.end(), [](const Vector2d& a, const Vector2d& b) { return a.x() < b.x() || (a.x() == b.x() && a.y() < b.y()); });
  p.erase(std::unique(p.begin(), p.end(), [](const Vector2d& a, const Vector2d& b) { return (a - b).norm() < 1e-12; }), p.end());
  if (p.size() < 3) return p;
  auto cross = [](const Vector2d& o, const Vector2d& a, const Vector2d& b) { return (a - o).x() * (b - o).y() - (a - o).y() * (b - o).x(); };
  std::vector<Vector2d> h(2 * p.size());
  std::size_t k = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {  // lower hull
    while (k >= 2 && cross(h[k - 2], h[k - 1], p[i]) <= 1e-15) --k;
    h[k++] = p[i];
  }
  for (std::size_t i = p.size() - 1, t = k + 1; i-- > 0;) {  // upper hull
    while (k >= t && cross(h[k - 2], h[k - 1], p[i]) <= 1e-15) --k;
    h[k++] = p[i];
  }
  h.resize(k - 1);
  return h;
}

namespace {
// Support value: max over the point set of n·x.
double support(const std::vector<Vector2d>& s, const Vector2d& n) {
  double m = -std::numeric_limits<double>::infinity();
  for (const Vector2d& p : s) m = std::max(m, n.dot(p));
  return m;
}
void add_edge_normals(const std::vector<Vector2d>& s, std::vector<Vector2d>& dirs) {
  if (s.size() < 2) return;
  for (std::size_t i = 0; i < s.size(); ++i) {
    const Vector2d e = s[(i + 1) % s.size()] - s[i];
    if (e.norm() < 1e-12) continue;
    const Vector2d nrm = Vector2d(e.y(), -e.x()).normalized();
    dirs.push_back(nrm);
    dirs.push_back(-nrm);
  }
}
}  // namespace

double signed_distance_2d(const std::vector<Vector2d>& a, double ra, const std::vector<Vector2d>& b, double rb) {
  // For convex sets, sd(A, B) = max over unit n of [min_B n·y − max_A n·x]: the gap along the best
  // separating direction (negative: the smallest overlap, the penetration depth). A disc's support
  // is its radius in every direction, so the radii come out of the maximum: sd = sd(A₀, B₀) − ra − rb
  // for the polygons A₀, B₀ (their vertex sets). That maximum is attained at a direction the polygons
  // themselves name: an edge normal of either (overlap, or a vertex facing an edge) or a
  // vertex-to-vertex direction (separated, nearest features two vertices). The candidates are
  // exactly those; a dense fan of directions (a lower bound converging to the same value) is the
  // brute-force reference in the tests.
  std::vector<Vector2d> dirs;
  dirs.reserve(2 * (a.size() + b.size()) + a.size() * b.size() + 1);
  add_edge_normals(a, dirs);
  add_edge_normals(b, dirs);
  for (const Vector2d& p : a)
    for (const Vector2d& q : b)
      if ((q - p).norm() > 1e-12) dirs.push_back((q - p).normalized());
  if (dirs.empty()) dirs.emplace_back(1.0, 0.0);  // two coincident points: every direction is the same
  double best = -std::numeric_limits<double>::infinity();
  for (const Vector2d& n : dirs) best = std::max(best, -support(b, -n) - support(a, n));
  return best - ra - rb;
}

}  // namespace semsafe::judge
