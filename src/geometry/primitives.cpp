// Closed-form distances: sphere, capsule and plane pairs, and the segment–segment kernel.
#include "geometry/detail.hpp"

namespace semsafe::geometry {

using detail::clamp01;
using detail::from_cores;
using detail::invalid_result;
using detail::valid_radius;

std::array<double, 2> closest_segment_parameters(const Vec3& p0, const Vec3& p1, const Vec3& q0,
                                                 const Vec3& q1) noexcept {
  // Minimise |p0 + s d1 − q0 − t d2|² over the unit square (see e.g. Ericson, Real-Time Collision
  // Detection §5.1.9 for the derivation); written here with an explicit parallel branch that picks
  // the middle of the overlap so that witnesses of sliding parallel capsules move continuously.
  const Vec3 d1 = p1 - p0;
  const Vec3 d2 = q1 - q0;
  const Vec3 r = p0 - q0;
  const double a = d1.squaredNorm();
  const double e = d2.squaredNorm();
  const double f = d2.dot(r);
  constexpr double kDegenerate2 = detail::kTinyLength * detail::kTinyLength;
  if (a <= kDegenerate2 && e <= kDegenerate2) return {0.0, 0.0};
  if (a <= kDegenerate2) return {0.0, clamp01(f / e)};
  const double c = d1.dot(r);
  if (e <= kDegenerate2) return {clamp01(-c / a), 0.0};
  const double b = d1.dot(d2);
  const double denom = a * e - b * b;  // = |d1 × d2|² ≥ 0
  if (denom <= 1e-12 * a * e) {
    // Parallel (sin² of the angle < 1e-12): project q0, q1 on p's line.
    const double s0 = -c / a;
    const double s1 = s0 + b / a;
    const double lo = std::max(0.0, std::min(s0, s1));
    const double hi = std::min(1.0, std::max(s0, s1));
    double s;
    if (lo <= hi) s = 0.5 * (lo + hi);
    else s = std::max(s0, s1) < 0.0 ? 0.0 : 1.0;
    const double t = clamp01((p0 + s * d1 - q0).dot(d2) / e);
    // With t clamped the best s may move (non-overlapping case): one more projection.
    const double s_best = clamp01((q0 + t * d2 - p0).dot(d1) / a);
    return {lo <= hi ? s : s_best, t};
  }
  double s = clamp01((b * f - c * e) / denom);
  double t = (b * s + f) / e;
  if (t < 0.0) {
    t = 0.0;
    s = clamp01(-c / a);
  } else if (t > 1.0) {
    t = 1.0;
    s = clamp01((b - c) / a);
  }
  return {s, t};
}

DistanceResult distance(const Sphere& a, const Sphere& b) noexcept {
  if (!a.center.allFinite() || !b.center.allFinite() || !std::isfinite(a.radius) || !std::isfinite(b.radius))
    return invalid_result(QueryStatus::kNotFinite);
  if (!valid_radius(a.radius) || !valid_radius(b.radius)) return invalid_result(QueryStatus::kInvalidShape);
  return from_cores(a.center, b.center, a.radius, b.radius, Vec3::UnitZ());
}

DistanceResult distance(const Sphere& a, const Capsule& b) noexcept {
  if (!a.center.allFinite() || !b.a.allFinite() || !b.b.allFinite() || !std::isfinite(a.radius) ||
      !std::isfinite(b.radius))
    return invalid_result(QueryStatus::kNotFinite);
  if (!valid_radius(a.radius) || !valid_radius(b.radius)) return invalid_result(QueryStatus::kInvalidShape);
  const Vec3 axis = b.b - b.a;
  const double len2 = axis.squaredNorm();
  const double t = len2 > 0.0 ? clamp01((a.center - b.a).dot(axis) / len2) : 0.0;
  const Vec3 q = b.a + t * axis;
  const Vec3 fallback = len2 > detail::kTinyLength * detail::kTinyLength ? detail::any_perpendicular(axis)
                                                                         : Vec3(Vec3::UnitZ());
  return from_cores(a.center, q, a.radius, b.radius, fallback);
}

DistanceResult distance(const Capsule& a, const Capsule& b) noexcept {
  if (!a.a.allFinite() || !a.b.allFinite() || !b.a.allFinite() || !b.b.allFinite() ||
      !std::isfinite(a.radius) || !std::isfinite(b.radius))
    return invalid_result(QueryStatus::kNotFinite);
  if (!valid_radius(a.radius) || !valid_radius(b.radius)) return invalid_result(QueryStatus::kInvalidShape);
  const auto [s, t] = closest_segment_parameters(a.a, a.b, b.a, b.b);
  const Vec3 p = a.a + s * (a.b - a.a);
  const Vec3 q = b.a + t * (b.b - b.a);
  if ((q - p).norm() > detail::kTinyLength) return from_cores(p, q, a.radius, b.radius, Vec3::UnitZ());  // fallback unused
  // Fallback when the axes touch: the common perpendicular of the axes (moving b along it is the
  // fastest way out), else any perpendicular of a non-degenerate axis; oriented from a to b.
  const Vec3 da = a.b - a.a;
  const Vec3 db = b.b - b.a;
  Vec3 fallback = da.cross(db);
  const double tiny = detail::kTinyLength;
  if (fallback.norm() > tiny * std::max(tiny, da.norm() * db.norm())) fallback.normalize();
  else if (da.norm() > tiny) fallback = detail::any_perpendicular(da);
  else if (db.norm() > tiny) fallback = detail::any_perpendicular(db);
  else fallback = Vec3::UnitZ();
  const Vec3 towards = 0.5 * (b.a + b.b) - 0.5 * (a.a + a.b);
  if (fallback.dot(towards) < 0.0) fallback = -fallback;
  return from_cores(p, q, a.radius, b.radius, fallback);
}

namespace {

bool plane_ok(const Plane& p) noexcept { return p.normal.allFinite() && std::isfinite(p.offset); }

DistanceResult plane_result(const Plane& a, const Vec3& deepest, double dist) noexcept {
  DistanceResult r;
  r.distance = dist;
  r.normal = a.normal;
  r.point_b = deepest;
  r.point_a = deepest - dist * a.normal;
  return r;
}

}  // namespace

DistanceResult distance(const Plane& a, const Sphere& b) noexcept {
  if (!plane_ok(a) || !b.center.allFinite() || !std::isfinite(b.radius))
    return invalid_result(QueryStatus::kNotFinite);
  if (!valid_radius(b.radius)) return invalid_result(QueryStatus::kInvalidShape);
  const Vec3 deepest = b.center - b.radius * a.normal;
  return plane_result(a, deepest, a.normal.dot(b.center) - a.offset - b.radius);
}

DistanceResult distance(const Plane& a, const Capsule& b) noexcept {
  if (!plane_ok(a) || !b.a.allFinite() || !b.b.allFinite() || !std::isfinite(b.radius))
    return invalid_result(QueryStatus::kNotFinite);
  if (!valid_radius(b.radius)) return invalid_result(QueryStatus::kInvalidShape);
  const double ha = a.normal.dot(b.a);
  const double hb = a.normal.dot(b.b);
  Vec3 core;
  if (std::abs(ha - hb) <= detail::kTinyLength) core = 0.5 * (b.a + b.b);
  else core = ha < hb ? b.a : b.b;
  return plane_result(a, core - b.radius * a.normal, std::min(ha, hb) - a.offset - b.radius);
}

DistanceResult distance(const Plane& a, const Box& b) noexcept {
  if (!plane_ok(a) || !b.center.allFinite() || !b.rotation.allFinite() || !b.half_extents.allFinite())
    return invalid_result(QueryStatus::kNotFinite);
  if ((b.half_extents.array() < 0.0).any()) return invalid_result(QueryStatus::kInvalidShape);
  Vec3 deepest = b.center;
  double dist = a.normal.dot(b.center) - a.offset;
  for (int i = 0; i < 3; ++i) {
    const double c = a.normal.dot(b.rotation.col(i));
    dist -= b.half_extents[i] * std::abs(c);
    // Ties (an axis parallel to the plane) keep the middle of the deepest face/edge.
    if (c > detail::kTinyLength) deepest -= b.half_extents[i] * b.rotation.col(i);
    else if (c < -detail::kTinyLength) deepest += b.half_extents[i] * b.rotation.col(i);
  }
  return plane_result(a, deepest, dist);
}

DistanceResult distance(const Plane& a, const ConvexPolytope& b) noexcept {
  if (!plane_ok(a)) return invalid_result(QueryStatus::kNotFinite);
  if (b.num_vertices() == 0) return invalid_result(QueryStatus::kInvalidShape);
  double hmin = std::numeric_limits<double>::infinity();
  for (int i = 0; i < b.num_vertices(); ++i) hmin = std::min(hmin, a.normal.dot(b.vertex(i)));
  // Deepest feature: mean of the vertices at the minimum (the middle of a parallel edge/facet).
  const double tol = 1e-12 * std::max(1.0, b.diameter());
  Vec3 sum = Vec3::Zero();
  int n = 0;
  for (int i = 0; i < b.num_vertices(); ++i) {
    if (a.normal.dot(b.vertex(i)) <= hmin + tol) {
      sum += b.vertex(i);
      ++n;
    }
  }
  Vec3 deepest = sum / n;
  deepest += (hmin - a.normal.dot(deepest)) * a.normal;
  return plane_result(a, deepest, hmin - a.offset);
}

}  // namespace semsafe::geometry
