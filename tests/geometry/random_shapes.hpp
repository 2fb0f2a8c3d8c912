#pragma once
// Seeded random primitives for the geometry tests and benchmark, and their FCL counterparts.
#include <Eigen/Geometry>

#include <memory>
#include <random>
#include <vector>

#include "semsafe/geometry.hpp"

#ifdef SEMSAFE_HAVE_FCL
#include <fcl/fcl.h>
#endif

namespace semsafe::geometry::testing {

class ShapeGenerator {
 public:
  explicit ShapeGenerator(std::uint64_t seed) : rng_(seed) {}

  double uniform(double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng_); }
  Vec3 point(double half = 1.0) { return {uniform(-half, half), uniform(-half, half), uniform(-half, half)}; }
  Vec3 direction() {
    std::normal_distribution<double> g;
    Vec3 v(g(rng_), g(rng_), g(rng_));
    return v.normalized();
  }
  Mat3 rotation() {
    std::normal_distribution<double> g;
    Eigen::Quaterniond q(g(rng_), g(rng_), g(rng_), g(rng_));
    q.normalize();
    return q.toRotationMatrix();
  }
  Sphere sphere(double half = 1.0) { return {point(half), uniform(0.01, 0.3)}; }
  Capsule capsule(double half = 1.0, bool allow_zero_length = true) {
    const Vec3 a = point(half);
    const double len = (allow_zero_length && uniform(0, 1) < 0.05) ? 0.0 : uniform(0.0, 0.8);
    return {a, a + len * direction(), uniform(0.01, 0.2)};
  }
  Box box(double half = 1.0) { return {point(half), rotation(), Vec3(uniform(0.02, 0.4), uniform(0.02, 0.4), uniform(0.02, 0.4))}; }
  Plane plane() { return {direction(), uniform(-0.5, 0.5)}; }
  // Hull of 6..20 random points in a random ellipsoid.
  ConvexPolytope polytope(double half = 1.0) {
    const Vec3 c = point(half);
    const Mat3 R = rotation();
    const Vec3 ax(uniform(0.05, 0.4), uniform(0.05, 0.4), uniform(0.05, 0.4));
    const int n = static_cast<int>(uniform(6, 21));
    std::vector<Vec3> pts;
    for (int i = 0; i < n; ++i) pts.push_back(c + R * direction().cwiseProduct(ax) * uniform(0.6, 1.0));
    return ConvexPolytope::from_vertices(pts);
  }

  std::mt19937_64& rng() { return rng_; }

 private:
  std::mt19937_64 rng_;
};

#ifdef SEMSAFE_HAVE_FCL
struct FclShape {
  std::shared_ptr<fcl::CollisionGeometryd> geom;
  fcl::Transform3d tf = fcl::Transform3d::Identity();
};

inline FclShape to_fcl(const Sphere& s) {
  FclShape f{std::make_shared<fcl::Sphered>(s.radius)};
  f.tf.translation() = s.center;
  return f;
}
inline FclShape to_fcl(const Capsule& c) {
  const Vec3 d = c.b - c.a;
  FclShape f{std::make_shared<fcl::Capsuled>(c.radius, d.norm())};
  if (d.norm() > 0) f.tf.linear() = Eigen::Quaterniond::FromTwoVectors(Vec3::UnitZ(), d).toRotationMatrix();
  f.tf.translation() = 0.5 * (c.a + c.b);
  return f;
}
inline FclShape to_fcl(const Box& b) {
  FclShape f{std::make_shared<fcl::Boxd>(2.0 * b.half_extents)};
  f.tf.linear() = b.rotation;
  f.tf.translation() = b.center;
  return f;
}
inline FclShape to_fcl(const Plane& p) {
  // FCL's half-space n·x ≤ d is the solid: the same set as our obstacle side.
  return FclShape{std::make_shared<fcl::Halfspaced>(p.normal, p.offset)};
}
inline FclShape to_fcl(const ConvexPolytope& p) {
  auto verts = std::make_shared<std::vector<Vec3>>();
  for (int i = 0; i < p.num_vertices(); ++i) verts->push_back(p.vertex(i));
  auto faces = std::make_shared<std::vector<int>>();
  for (int f = 0; f < p.num_faces(); ++f) {
    const auto idx = p.face_vertices(f);
    faces->push_back(static_cast<int>(idx.size()));
    for (auto i : idx) faces->push_back(i);
  }
  return FclShape{std::make_shared<fcl::Convexd>(verts, p.num_faces(), faces)};
}

struct FclDistance {
  double distance;
  Vec3 p1, p2;
};
inline FclDistance fcl_distance(const FclShape& a, const FclShape& b, bool signed_distance = false,
                                fcl::GJKSolverType solver = fcl::GST_LIBCCD) {
  fcl::DistanceRequestd req;
  req.enable_nearest_points = true;
  req.enable_signed_distance = signed_distance;
  req.distance_tolerance = 1e-12;
  req.gjk_solver_type = solver;
  fcl::DistanceResultd res;
  fcl::distance(a.geom.get(), a.tf, b.geom.get(), b.tf, req, res);
  return {res.min_distance, res.nearest_points[0], res.nearest_points[1]};
}
// FCL's penetration depth from collide() with contacts (closed forms for sphere/box pairs, MPR
// for GJK-based pairs); NaN when FCL reports no collision. FCL's signed-distance path asserts on
// many random overlapping pairs in 0.7, so it is not used.
inline double fcl_penetration_depth(const FclShape& a, const FclShape& b) {
  fcl::CollisionRequestd req(1, true);
  fcl::CollisionResultd res;
  fcl::collide(a.geom.get(), a.tf, b.geom.get(), b.tf, req, res);
  if (!res.isCollision() || res.numContacts() == 0) return std::numeric_limits<double>::quiet_NaN();
  double depth = 0.0;
  for (std::size_t i = 0; i < res.numContacts(); ++i) depth = std::max(depth, res.getContact(i).penetration_depth);
  return depth;
}
inline bool fcl_collide(const FclShape& a, const FclShape& b) {
  fcl::CollisionRequestd req;
  fcl::CollisionResultd res;
  fcl::collide(a.geom.get(), a.tf, b.geom.get(), b.tf, req, res);
  return res.isCollision();
}
#endif

}  // namespace semsafe::geometry::testing
