#pragma once
// Internal helpers shared by the geometry translation units (not installed).
#include <algorithm>
#include <cmath>
#include <limits>

#include "semsafe/geometry.hpp"

namespace semsafe::geometry::detail {

// Lengths below this (m) are treated as zero when a direction must be normalised. World
// coordinates of a robot cell are O(1 m), so rounding noise is ~1e-16 m; 1e-12 m leaves four orders
// of magnitude of margin while being far below any physically meaningful gap.
inline constexpr double kTinyLength = 1e-12;
inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

inline DistanceResult invalid_result(QueryStatus status) noexcept {
  DistanceResult r;
  r.distance = kNaN;
  r.point_a = Vec3::Zero();
  r.point_b = Vec3::Zero();
  r.normal = Vec3::Zero();
  r.status = status;
  return r;
}

inline double clamp01(double t) noexcept { return std::clamp(t, 0.0, 1.0); }

// A unit vector orthogonal to u (u ≠ 0), deterministic: u × (the world axis least aligned with u).
inline Vec3 any_perpendicular(const Vec3& u) noexcept {
  const Vec3 a = u.cwiseAbs();
  Vec3 axis = Vec3::UnitX();
  if (a.y() < a.x() && a.y() <= a.z()) axis = Vec3::UnitY();
  else if (a.z() < a.x() && a.z() < a.y()) axis = Vec3::UnitZ();
  return u.cross(axis).normalized();
}

// Result from the closest points p (on A's core) and q (on B's core) of two shapes that are the
// cores inflated by radii ra and rb; `fallback` is the unit normal used when p ≈ q.
inline DistanceResult from_cores(const Vec3& p, const Vec3& q, double ra, double rb,
                                 const Vec3& fallback) noexcept {
  DistanceResult r;
  const Vec3 d = q - p;
  const double len = d.norm();
  r.normal = len > kTinyLength ? Vec3(d / len) : fallback;
  r.distance = len - ra - rb;
  r.point_a = p + ra * r.normal;
  r.point_b = q - rb * r.normal;
  return r;
}

inline bool valid_radius(double r) noexcept { return std::isfinite(r) && r >= 0.0; }

}  // namespace semsafe::geometry::detail
