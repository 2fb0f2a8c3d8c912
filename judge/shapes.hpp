#pragma once
// The judge's geometry: FCL shapes and signed distances, convex hulls of its own. Internal.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <fcl/fcl.h>
#include <memory>
#include <vector>

namespace semsafe::judge::detail {

// An FCL collision geometry with its pose in a carrier frame (link, object or world) and a
// bounding sphere in that frame.
// Round bodies (capsules, spheres) are kept as their core (the segment or centre, as an FCL capsule
// or sphere of negligible radius) plus the radius: the signed distance of two such bodies is that
// of their cores minus the radii, exact also for deep overlaps, where FCL's contact depth of the
// full shapes is only approximate.
struct FclBody {
  std::shared_ptr<fcl::CollisionGeometryd> geom;  // the core (round bodies) or the convex hull
  double radius = 0.0;                            // round bodies: the radius around the core
  fcl::Transform3d local = fcl::Transform3d::Identity();  // carrier_T_geometry
  Eigen::Vector3d center = Eigen::Vector3d::Zero();        // bounding sphere, carrier frame
  double bound = 0.0;
};

// A capsule between a and b (a sphere when a == b), carrier frame.
FclBody capsule_body(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double radius);
// The convex hull of `points` (carrier frame): faces found by the judge itself. Throws
// semsafe::Error (kInvalidArgument) for fewer than 4 points or a flat set.
FclBody convex_body(const std::vector<Eigen::Vector3d>& points);

// Signed distance between two posed FCL geometries: the GJK distance when apart, minus FCL's
// contact penetration depth when they overlap.
double signed_distance(const FclBody& a, const fcl::Transform3d& world_a, const FclBody& b, const fcl::Transform3d& world_b);

}  // namespace semsafe::judge::detail
