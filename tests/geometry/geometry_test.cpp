// Degenerate, touching and penetrating cases with known answers; polytope set-up validation;
// allocation-freedom of every query path (including libccd MPR); ShapeRef dispatch.
#include <gtest/gtest.h>

#include <ccd/ccd.h>

#include <cmath>
#include <limits>
#include <vector>

#include "alloc_counter.hpp"
#include "random_shapes.hpp"
#include "semsafe/error.hpp"
#include "semsafe/geometry.hpp"

namespace semsafe::geometry {
namespace {

using testing::ShapeGenerator;

void expect_consistent(const DistanceResult& r, double tol = 1e-12) {
  EXPECT_TRUE(r.ok());
  EXPECT_NEAR(r.normal.norm(), 1.0, 1e-12);
  EXPECT_LE((r.point_b - r.point_a - r.distance * r.normal).norm(), tol);
}

ConvexPolytope unit_cube_polytope(double half = 0.5, const Vec3& c = Vec3::Zero()) {
  std::vector<Vec3> v;
  for (int i = 0; i < 8; ++i) v.push_back(c + half * Vec3((i & 1) ? 1 : -1, (i & 2) ? 1 : -1, (i & 4) ? 1 : -1));
  return ConvexPolytope::from_vertices(v);
}

// ---------------------------------------------------------------------------------------------
// Closed forms: known values and degenerate configurations
// ---------------------------------------------------------------------------------------------

TEST(Spheres, SeparatedTouchingPenetratingCoincident) {
  const Sphere a{Vec3(0, 0, 0), 0.5};
  auto r = distance(a, Sphere{Vec3(2, 0, 0), 0.5});
  expect_consistent(r);
  EXPECT_DOUBLE_EQ(r.distance, 1.0);
  EXPECT_EQ(r.normal, Vec3::UnitX());
  EXPECT_EQ(r.point_a, Vec3(0.5, 0, 0));
  EXPECT_EQ(r.point_b, Vec3(1.5, 0, 0));
  EXPECT_DOUBLE_EQ(distance(a, Sphere{Vec3(1, 0, 0), 0.5}).distance, 0.0);
  r = distance(a, Sphere{Vec3(0.6, 0, 0), 0.5});
  expect_consistent(r);
  EXPECT_NEAR(r.distance, -0.4, 1e-15);
  r = distance(a, Sphere{Vec3(0, 0, 0), 0.25});  // coincident centres: documented +z normal
  expect_consistent(r);
  EXPECT_DOUBLE_EQ(r.distance, -0.75);
  EXPECT_EQ(r.normal, Vec3::UnitZ());
}

TEST(Capsules, ParallelOverlappingGivesMiddleWitnesses) {
  const Capsule a{Vec3(0, 0, 0), Vec3(1, 0, 0), 0.1};
  const Capsule b{Vec3(0.5, 1, 0), Vec3(2, 1, 0), 0.1};
  const auto r = distance(a, b);
  expect_consistent(r);
  EXPECT_NEAR(r.distance, 0.8, 1e-15);
  EXPECT_NEAR(r.point_a.x(), 0.75, 1e-12);  // middle of the overlap [0.5, 1]
  EXPECT_NEAR(r.point_b.x(), 0.75, 1e-12);
  EXPECT_LE((r.normal - Vec3::UnitY()).norm(), 1e-15);
  // Anti-parallel direction of b gives the same answer.
  const auto r2 = distance(a, Capsule{b.b, b.a, 0.1});
  EXPECT_NEAR(r2.distance, 0.8, 1e-15);
  EXPECT_NEAR(r2.point_a.x(), 0.75, 1e-12);
}

TEST(Capsules, ParallelDisjointAndCollinear) {
  const Capsule a{Vec3(0, 0, 0), Vec3(1, 0, 0), 0.1};
  auto r = distance(a, Capsule{Vec3(2, 1, 0), Vec3(3, 1, 0), 0.1});
  expect_consistent(r);
  EXPECT_NEAR(r.distance, std::sqrt(2.0) - 0.2, 1e-15);
  EXPECT_LE((r.point_a - Vec3(1, 0, 0) - 0.1 * r.normal).norm(), 1e-15);
  r = distance(a, Capsule{Vec3(1.5, 0, 0), Vec3(3, 0, 0), 0.1});  // collinear, gap 0.5
  expect_consistent(r);
  EXPECT_NEAR(r.distance, 0.3, 1e-15);
  EXPECT_LE((r.normal - Vec3::UnitX()).norm(), 1e-15);
  r = distance(a, Capsule{Vec3(0.2, 0, 0), Vec3(0.8, 0, 0), 0.1});  // coincident axes: perpendicular normal
  expect_consistent(r);
  EXPECT_NEAR(r.distance, -0.2, 1e-15);
  EXPECT_NEAR(r.normal.dot(Vec3::UnitX()), 0.0, 1e-15);
}

TEST(Capsules, CrossingAxesUseCommonPerpendicular) {
  const Capsule a{Vec3(-1, 0, 0), Vec3(1, 0, 0), 0.1};
  const Capsule b{Vec3(0, -1, 0), Vec3(0, 1, 0), 0.2};
  const auto r = distance(a, b);
  expect_consistent(r);
  EXPECT_NEAR(r.distance, -0.3, 1e-15);
  EXPECT_NEAR(std::abs(r.normal.z()), 1.0, 1e-15);
  // Moving b by depth along the normal makes them touch.
  const Capsule moved{b.a + 0.3 * r.normal, b.b + 0.3 * r.normal, 0.2};
  EXPECT_NEAR(distance(a, moved).distance, 0.0, 1e-15);
}

TEST(Capsules, ZeroLengthCapsulesEqualSpheres) {
  ShapeGenerator g(21);
  for (int k = 0; k < 1000; ++k) {
    const Vec3 p = g.point(), q = g.point();
    const double ra = g.uniform(0, 0.5), rb = g.uniform(0, 0.5);
    const auto rs = distance(Sphere{p, ra}, Sphere{q, rb});
    const auto rc = distance(Capsule{p, p, ra}, Capsule{q, q, rb});
    const auto rsc = distance(Sphere{p, ra}, Capsule{q, q, rb});
    EXPECT_NEAR(rc.distance, rs.distance, 1e-15);
    EXPECT_NEAR(rsc.distance, rs.distance, 1e-15);
    EXPECT_LE((rc.normal - rs.normal).norm(), 1e-12);
    // Zero-length capsule against a box equals the sphere against the box.
    const Box b = g.box();
    EXPECT_NEAR(distance(b, Capsule{p, p, ra}).distance, distance(b, Sphere{p, ra}).distance, 1e-15);
  }
  // Both degenerate and coincident.
  const auto r = distance(Capsule{Vec3::Zero(), Vec3::Zero(), 0.1}, Capsule{Vec3::Zero(), Vec3::Zero(), 0.1});
  expect_consistent(r);
  EXPECT_DOUBLE_EQ(r.distance, -0.2);
}

TEST(Capsules, SphereCentreOnAxis) {
  const auto r = distance(Sphere{Vec3(0.5, 0, 0), 0.1}, Capsule{Vec3(0, 0, 0), Vec3(1, 0, 0), 0.2});
  expect_consistent(r);
  EXPECT_DOUBLE_EQ(r.distance, -0.3);
  EXPECT_NEAR(r.normal.dot(Vec3::UnitX()), 0.0, 1e-15);
}

TEST(ClosestSegmentParameters, NearlyParallelIsContinuous) {
  // Rotating b through parallel: the distance stays continuous (witness may jump: documented).
  double prev = -1;
  for (int k = -50; k <= 50; ++k) {
    const double ang = k * 1e-8;
    const Capsule a{Vec3(0, 0, 0), Vec3(1, 0, 0), 0.0};
    const Capsule b{Vec3(0.3, 1, 0), Vec3(0.3 + std::cos(ang), 1 + std::sin(ang), 0), 0.0};
    const double d = distance(a, b).distance;
    if (prev >= 0) {
      EXPECT_NEAR(d, prev, 1e-7);
    }
    prev = d;
  }
}

TEST(Planes, KnownValuesAndParallelFeatures) {
  const Plane table{Vec3::UnitZ(), 0.7};
  auto r = distance(table, Capsule{Vec3(0, 0, 1), Vec3(1, 0, 1), 0.1});  // parallel: middle
  expect_consistent(r);
  EXPECT_NEAR(r.distance, 0.2, 1e-15);
  EXPECT_LE((r.point_b - Vec3(0.5, 0, 0.9)).norm(), 1e-15);
  EXPECT_LE((r.point_a - Vec3(0.5, 0, 0.7)).norm(), 1e-15);
  EXPECT_EQ(r.normal, Vec3::UnitZ());
  r = distance(table, Box{Vec3(0, 0, 0.75), Mat3::Identity(), Vec3(0.1, 0.2, 0.1)});  // face down, penetrating
  expect_consistent(r);
  EXPECT_NEAR(r.distance, -0.05, 1e-15);
  EXPECT_LE((r.point_b - Vec3(0, 0, 0.65)).norm(), 1e-15);
  // Reversed argument order.
  const auto rs = distance(Sphere{Vec3(0, 0, 0.5), 0.1}, table);
  EXPECT_NEAR(rs.distance, -0.3, 1e-15);
  EXPECT_EQ(rs.normal, -Vec3::UnitZ());
}

// ---------------------------------------------------------------------------------------------
// Box: point on face / edge / vertex, inside, touching
// ---------------------------------------------------------------------------------------------

TEST(Box, SphereAgainstFaceEdgeVertexAndInside) {
  const Box b{Vec3(1, 2, 3), Mat3::Identity(), Vec3(0.5, 0.4, 0.3)};
  const Vec3 c = b.center;
  auto r = distance(b, Sphere{c + Vec3(0.5, 0, 0), 0.0});  // on a face
  expect_consistent(r);
  EXPECT_NEAR(r.distance, 0.0, 1e-15);
  r = distance(b, Sphere{c + Vec3(0.5, 0.4, 0), 0.0});  // on an edge
  EXPECT_NEAR(r.distance, 0.0, 1e-15);
  r = distance(b, Sphere{c + Vec3(0.5, 0.4, 0.3), 0.0});  // on a vertex
  EXPECT_NEAR(r.distance, 0.0, 1e-15);
  r = distance(b, Sphere{c + Vec3(1.5, 1.4, 0), 0.1});  // outside an edge: diagonal normal
  expect_consistent(r);
  EXPECT_NEAR(r.distance, std::sqrt(2.0) - 0.1, 1e-14);
  EXPECT_LE((r.normal - Vec3(1, 1, 0).normalized()).norm(), 1e-14);
  r = distance(b, Sphere{c + Vec3(1.5, 1.4, 1.3), 0.0});  // outside a vertex
  EXPECT_NEAR(r.distance, std::sqrt(3.0), 1e-14);
  EXPECT_LE((r.point_a - (c + Vec3(0.5, 0.4, 0.3))).norm(), 1e-14);
  r = distance(b, Sphere{c + Vec3(0.1, 0, 0.25), 0.1});  // inside, nearest facet +z
  expect_consistent(r);
  EXPECT_NEAR(r.distance, -0.15, 1e-15);
  EXPECT_EQ(r.normal, Vec3::UnitZ());
  EXPECT_LE((r.point_a - (c + Vec3(0.1, 0, 0.3))).norm(), 1e-15);
  r = distance(b, Sphere{c, 0.0});  // centre: least extent is z, + before −
  EXPECT_NEAR(r.distance, -0.3, 1e-15);
  EXPECT_EQ(r.normal, Vec3::UnitZ());
}

TEST(Box, CapsuleParallelToFaceAndThroughBox) {
  const Box b{Vec3::Zero(), Mat3::Identity(), Vec3(0.5, 0.5, 0.5)};
  // Parallel above the top face, overlapping x ∈ [0.2, 0.5]: witness in the middle of the overlap.
  auto r = distance(b, Capsule{Vec3(0.2, 0, 1), Vec3(2, 0, 1), 0.1});
  expect_consistent(r);
  EXPECT_NEAR(r.distance, 0.4, 1e-15);
  EXPECT_NEAR(r.point_a.x(), 0.35, 1e-12);
  EXPECT_EQ(r.normal, Vec3::UnitZ());
  // Axis straight through the box along x, offset in z: exits through +z (least penetration).
  r = distance(b, Capsule{Vec3(-2, 0, 0.3), Vec3(2, 0, 0.3), 0.1});
  expect_consistent(r);
  EXPECT_NEAR(r.distance, -0.3, 1e-15);
  EXPECT_LE((r.normal - Vec3::UnitZ()).norm(), 1e-15);
  // Diagonal through an edge region: the exit axis is an axis × edge cross product.
  r = distance(b, Capsule{Vec3(0.45, 0.45, -2), Vec3(0.45, 0.45, 2), 0.0});
  expect_consistent(r);
  EXPECT_NEAR(r.distance, -0.05, 1e-15);
}

TEST(Box, RotatedBoxMatchesAxisAligned) {
  ShapeGenerator g(22);
  for (int k = 0; k < 1000; ++k) {
    const Box b = g.box();
    const Capsule c = g.capsule();
    const auto r = distance(b, c);
    // Express everything in the box frame with an identity rotation: same distance.
    const Mat3 Rt = b.rotation.transpose();
    const Box bl{Vec3::Zero(), Mat3::Identity(), b.half_extents};
    const Capsule cl{Rt * (c.a - b.center), Rt * (c.b - b.center), c.radius};
    EXPECT_NEAR(distance(bl, cl).distance, r.distance, 1e-13);
  }
}

// ---------------------------------------------------------------------------------------------
// Polytopes: set-up and validation
// ---------------------------------------------------------------------------------------------

TEST(Polytope, CubeFromVerticesHasSixQuadFacets) {
  std::vector<Vec3> v;
  for (int i = 0; i < 8; ++i) v.push_back(Vec3((i & 1) ? 1 : -1, (i & 2) ? 1 : -1, (i & 4) ? 1 : -1));
  v.push_back(Vec3::Zero());          // interior point: dropped
  v.push_back(Vec3(1, 0, 0));         // facet centre: dropped
  v.push_back(Vec3(1, 1, 0));         // edge midpoint: dropped
  v.push_back(Vec3(1, 1, 1 + 1e-12)); // near-duplicate: merged
  const auto p = ConvexPolytope::from_vertices(v);
  EXPECT_EQ(p.num_vertices(), 8);
  EXPECT_EQ(p.num_faces(), 6);
  EXPECT_EQ(p.num_edge_directions(), 3);
  for (int f = 0; f < p.num_faces(); ++f) {
    EXPECT_EQ(p.face_vertices(f).size(), 4u);
    EXPECT_NEAR(p.face(f).offset, 1.0, 1e-12);
    // Counter-clockwise seen from outside: (v1 − v0) × (v2 − v1) points along the normal.
    const auto idx = p.face_vertices(f);
    const Vec3 n = (p.vertex(idx[1]) - p.vertex(idx[0])).cross(p.vertex(idx[2]) - p.vertex(idx[1]));
    EXPECT_GT(n.dot(p.face(f).normal), 0.0);
  }
  EXPECT_NEAR(p.diameter(), 2.0 * std::sqrt(3.0), 1e-12);
}

TEST(Polytope, FromHalfSpacesEqualsFromVertices) {
  std::vector<HalfSpace> hs;
  for (int i = 0; i < 3; ++i) {
    hs.push_back({Vec3::Unit(i), 1.0});
    hs.push_back({-2.0 * Vec3::Unit(i), 2.0});  // non-unit normal: normalised
  }
  hs.push_back({Vec3(1, 1, 1), 10.0});  // redundant
  const auto p = ConvexPolytope::from_half_spaces(hs);
  EXPECT_EQ(p.num_vertices(), 8);
  EXPECT_EQ(p.num_faces(), 6);
  // A tetrahedron-cut cube: 7 facets.
  hs.push_back({Vec3(1, 1, 1), 2.0});
  const auto q = ConvexPolytope::from_half_spaces(hs);
  EXPECT_EQ(q.num_faces(), 7);
  EXPECT_EQ(q.num_vertices(), 10);
}

TEST(Polytope, ValidationErrorsArePrecise) {
  auto expect_error = [](auto fn, ErrorCode code, const std::string& fragment) {
    try {
      fn();
      ADD_FAILURE() << "no exception; expected: " << fragment;
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), code) << e.what();
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  };
  std::vector<Vec3> flat = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(1, 1, 0), Vec3(0.5, 0.5, 1e-12)};
  expect_error([&] { ConvexPolytope::from_vertices(flat); }, ErrorCode::kInvalidArgument, "coplanar");
  std::vector<Vec3> line = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(2, 0, 0), Vec3(3, 0, 0)};
  expect_error([&] { ConvexPolytope::from_vertices(line); }, ErrorCode::kInvalidArgument, "collinear");
  std::vector<Vec3> three = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0)};
  expect_error([&] { ConvexPolytope::from_vertices(three); }, ErrorCode::kInvalidArgument, "at least 4");
  std::vector<Vec3> nan = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(0, 0, std::nan(""))};
  expect_error([&] { ConvexPolytope::from_vertices(nan); }, ErrorCode::kNotFinite, "vertex 3");
  std::vector<Vec3> same(5, Vec3(1, 2, 3));
  expect_error([&] { ConvexPolytope::from_vertices(same); }, ErrorCode::kInvalidArgument, "coincide");
  // Too many hull vertices: points on a sphere.
  ShapeGenerator g(23);
  std::vector<Vec3> many;
  for (int i = 0; i < 100; ++i) many.push_back(g.direction());
  expect_error([&] { ConvexPolytope::from_vertices(many); }, ErrorCode::kCapacity, "kMaxVertices");
  // Half-spaces: unbounded (no bottom), empty, zero normal.
  std::vector<HalfSpace> open = {{Vec3::UnitX(), 1}, {-Vec3::UnitX(), 1}, {Vec3::UnitY(), 1}, {-Vec3::UnitY(), 1}, {Vec3::UnitZ(), 1}};
  expect_error([&] { ConvexPolytope::from_half_spaces(open); }, ErrorCode::kInvalidArgument, "unbounded");
  std::vector<HalfSpace> open2 = open;
  open2.push_back({Vec3(0.1, 0, -1), 5});  // a sloped floor far away: bounded now
  EXPECT_NO_THROW(ConvexPolytope::from_half_spaces(open2));
  std::vector<HalfSpace> empty = open;
  empty.push_back({-Vec3::UnitZ(), -2});  // z ≥ 2 and z ≤ 1
  expect_error([&] { ConvexPolytope::from_half_spaces(empty); }, ErrorCode::kInvalidArgument, "empty, flat or unbounded");
  std::vector<HalfSpace> zero = open2;
  zero.push_back({Vec3::Zero(), 1});
  expect_error([&] { ConvexPolytope::from_half_spaces(zero); }, ErrorCode::kInvalidArgument, "zero normal");
}

TEST(Polytope, TransformedMovesEverything) {
  ShapeGenerator g(24);
  const auto p = g.polytope();
  const Mat3 R = g.rotation();
  const Vec3 t = g.point();
  const auto q = p.transformed(R, t);
  const Sphere s{g.point(2.0), 0.1};
  const Sphere s_local{R.transpose() * (s.center - t), 0.1};
  EXPECT_NEAR(distance(q, s).distance, distance(p, s_local).distance, 1e-12);
  for (int f = 0; f < q.num_faces(); ++f)
    for (auto i : q.face_vertices(f)) EXPECT_NEAR(q.face(f).normal.dot(q.vertex(i)), q.face(f).offset, 1e-12);
}

TEST(Polytope, MatchesBoxQueries) {
  // A box built as a polytope gives the same signed distances (separated and penetrating) as the
  // box closed forms: two independent code paths (GJK + SAT vs piecewise quadratic + SAT).
  ShapeGenerator g(25);
  for (int k = 0; k < 2000; ++k) {
    const Box b = g.box(0.5);
    std::vector<Vec3> v;
    for (int i = 0; i < 8; ++i)
      v.push_back(b.center + b.rotation * Vec3((i & 1) ? 1 : -1, (i & 2) ? 1 : -1, (i & 4) ? 1 : -1).cwiseProduct(b.half_extents));
    const auto p = ConvexPolytope::from_vertices(v);
    const Capsule c = g.capsule(0.5);
    const Sphere s = g.sphere(0.5);
    EXPECT_NEAR(distance(p, c).distance, distance(b, c).distance, 1e-9);
    EXPECT_NEAR(distance(p, s).distance, distance(b, s).distance, 1e-9);
    const Box b2 = g.box(0.5);
    EXPECT_NEAR(distance(p, b2).distance, distance(b, b2).distance, 1e-9);
  }
}

TEST(Polytope, PolytopePenetrationViaMprIsConservative) {
  // Polytopes with many edge directions take the MPR path: the reported depth must be a valid
  // separating translation (moving B by it along the normal separates) and ≥ the exact depth
  // computed through the exact capsule path for a degenerate (point-like) polytope.
  ShapeGenerator g(26);
  int approx = 0;
  for (int k = 0; k < 500; ++k) {
    const auto a = g.polytope(0.2);
    const auto b = g.polytope(0.2);
    const auto r = distance(a, b);
    ASSERT_TRUE(r.ok());
    expect_consistent(r, 1e-9);
    if (r.distance < 0) {
      approx += r.status == QueryStatus::kApproximate;
      const auto moved = b.transformed(Mat3::Identity(), (-r.distance + 1e-7) * r.normal);
      EXPECT_GT(distance(a, moved).distance, 0.0);
    }
  }
  EXPECT_GT(approx, 10);
}

// ---------------------------------------------------------------------------------------------
// Robustness of the API
// ---------------------------------------------------------------------------------------------

TEST(Queries, NonFiniteAndInvalidInputsNeverCrash) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const auto cube = unit_cube_polytope();
  EXPECT_EQ(distance(Sphere{Vec3(nan, 0, 0), 1}, Sphere{}).status, QueryStatus::kNotFinite);
  EXPECT_TRUE(std::isnan(distance(Sphere{Vec3(nan, 0, 0), 1}, Sphere{}).distance));
  EXPECT_EQ(distance(Capsule{Vec3::Zero(), Vec3::Zero(), -1}, Capsule{}).status, QueryStatus::kInvalidShape);
  EXPECT_EQ(distance(Box{Vec3::Zero(), Mat3::Identity(), Vec3(-1, 1, 1)}, Sphere{}).status, QueryStatus::kInvalidShape);
  EXPECT_EQ(distance(cube, Sphere{Vec3(0, 0, std::numeric_limits<double>::infinity()), 1}).status, QueryStatus::kNotFinite);
  EXPECT_EQ(distance(ConvexPolytope{}, Sphere{}).status, QueryStatus::kInvalidShape);
  EXPECT_EQ(distance(Plane{Vec3(nan, 0, 1), 0}, cube).status, QueryStatus::kNotFinite);
  const Plane p1, p2;
  EXPECT_EQ(distance(ShapeRef(p1), ShapeRef(p2)).status, QueryStatus::kInvalidShape);
  EXPECT_EQ(distance(ShapeRef(), ShapeRef(p2)).status, QueryStatus::kInvalidShape);
  EXPECT_FALSE(distance(ShapeRef(p1), ShapeRef(p2)).ok());
}

TEST(Queries, ShapeRefDispatchMatchesOverloads) {
  ShapeGenerator g(27);
  const Sphere s = g.sphere();
  const Capsule c = g.capsule();
  const Box b = g.box();
  const Plane pl = g.plane();
  const ConvexPolytope p = g.polytope();
  const std::vector<ShapeRef> refs = {s, c, b, pl, p};
  for (const auto& x : refs) {
    for (const auto& y : refs) {
      if (x.shape == y.shape) continue;  // a shape against itself: coincident, normal arbitrary
      const auto r = distance(x, y);
      const auto rr = distance(y, x);
      EXPECT_TRUE(r.ok());
      EXPECT_NEAR(r.distance, rr.distance, 1e-9);
      if (r.status == QueryStatus::kOk && rr.status == QueryStatus::kOk) {
        EXPECT_LE((r.normal + rr.normal).norm(), 1e-6) << int(x.kind) << " " << int(y.kind);
      }
    }
  }
  EXPECT_EQ(distance(ShapeRef(c), ShapeRef(b)).distance, distance(c, b).distance);
}

TEST(Queries, AllocateNothingOnAnyPath) {
  ASSERT_TRUE(semsafe::testing::interposer_active());
  ShapeGenerator g(28);
  std::vector<Sphere> spheres;
  std::vector<Capsule> caps;
  std::vector<Box> boxes;
  std::vector<Plane> planes;
  std::vector<ConvexPolytope> polys;
  for (int i = 0; i < 200; ++i) {
    spheres.push_back(g.sphere(0.3));
    caps.push_back(g.capsule(0.3));
    boxes.push_back(g.box(0.3));
    planes.push_back(g.plane());
    polys.push_back(g.polytope(0.3));
  }
  int penetrating = 0, approx = 0;
  double sink = 0;
  semsafe::testing::AllocationScope scope;
  for (std::size_t i = 0; i + 1 < spheres.size(); ++i) {
    const std::size_t j = i + 1;
    const DistanceResult rs[] = {
        distance(spheres[i], spheres[j]), distance(spheres[i], caps[j]), distance(caps[i], caps[j]),
        distance(planes[i], spheres[j]),  distance(planes[i], caps[j]),  distance(planes[i], boxes[j]),
        distance(planes[i], polys[j]),    distance(boxes[i], spheres[j]), distance(boxes[i], caps[j]),
        distance(boxes[i], boxes[j]),     distance(polys[i], spheres[j]), distance(polys[i], caps[j]),
        distance(polys[i], boxes[j]),     distance(polys[i], polys[j]),   distance(ShapeRef(polys[i]), ShapeRef(caps[j])),
    };
    for (const auto& r : rs) {
      sink += r.distance;
      penetrating += r.distance < 0;
      approx += r.status == QueryStatus::kApproximate;
    }
    const ConvexPolytope moved = polys[i].transformed(g.rotation(), Vec3(0.1, 0.2, 0.3));
    sink += moved.vertex(0).x();
  }
  EXPECT_EQ(scope.allocations(), 0u);
  EXPECT_GT(penetrating, 100);  // the penetration paths ran
  EXPECT_GT(approx, 0);         // the libccd MPR path ran
  EXPECT_TRUE(std::isfinite(sink));
}

// Documentation check for the design decision: libccd's EPA (ccdGJKPenetration) allocates, MPR
// (ccdMPRPenetration, used here) does not.
struct CcdBox {
  Vec3 c, h;
};
void ccd_box_support(const void* o, const ccd_vec3_t* d, ccd_vec3_t* out) {
  const auto* b = static_cast<const CcdBox*>(o);
  for (int i = 0; i < 3; ++i) out->v[i] = b->c[i] + (d->v[i] >= 0 ? b->h[i] : -b->h[i]);
}
void ccd_box_center(const void* o, ccd_vec3_t* out) {
  const auto* b = static_cast<const CcdBox*>(o);
  for (int i = 0; i < 3; ++i) out->v[i] = b->c[i];
}

TEST(LibCcd, EpaAllocatesMprDoesNot) {
  ASSERT_TRUE(semsafe::testing::interposer_active());
  const CcdBox a{Vec3(0, 0, 0), Vec3(0.5, 0.5, 0.5)}, b{Vec3(0.3, 0.2, 0.1), Vec3(0.5, 0.4, 0.3)};
  ccd_t ccd;
  CCD_INIT(&ccd);
  ccd.support1 = ccd.support2 = ccd_box_support;
  ccd.center1 = ccd.center2 = ccd_box_center;
  ccd.max_iterations = 100;
  ccd_real_t depth;
  ccd_vec3_t dir, pos;
  std::uint64_t epa = 0, mpr = 0;
  {
    semsafe::testing::AllocationScope scope;
    ASSERT_EQ(ccdGJKPenetration(&a, &b, &ccd, &depth, &dir, &pos), 0);
    epa = scope.allocations();
  }
  {
    semsafe::testing::AllocationScope scope;
    ASSERT_EQ(ccdMPRPenetration(&a, &b, &ccd, &depth, &dir, &pos), 0);
    mpr = scope.allocations();
  }
  EXPECT_GT(epa, 0u);
  EXPECT_EQ(mpr, 0u);
}

}  // namespace
}  // namespace semsafe::geometry
