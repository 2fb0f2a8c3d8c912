#pragma once
// semsafe::geometry — convex primitives and signed-distance queries for barrier rows.
//
// Conventions (apply to every function in this header unless stated otherwise)
// ---------------------------------------------------------------------------
// * Units: metres. Frames: every point, vector and pose is expressed in the world frame.
// * A query `distance(A, B)` returns a DistanceResult r with
//     r.distance  signed distance in m: > 0 separated (Euclidean distance between the sets),
//                 = 0 touching, < 0 penetrating (minus the penetration depth, i.e. minus the
//                 length of the smallest translation of B that separates the shapes);
//     r.point_a   witness point on the surface of A, r.point_b witness point on the surface of B;
//     r.normal    unit vector, the direction in which translating B increases the distance fastest:
//                 d(distance)/d(translation of B) = +normal, d(distance)/d(translation of A) = −normal.
//                 For a rigid body attached to B moving with linear velocity v and angular velocity
//                 ω about its origin o, d(distance)/dt = normal · (v + ω × (point_b − o)); for A the
//                 same with a minus sign and point_a. This is the gradient a barrier row needs.
//   and always  point_b − point_a = distance · normal  (so |point_a − point_b| = |distance|).
//   Swapping the arguments swaps the witness points and negates the normal; the distance is the same.
// * Where the distance is not differentiable (coincident sphere centres, crossing capsule axes,
//   a point equidistant to two faces, parallel features) the normal is one valid element of the
//   sub-differential, chosen deterministically; the choices are documented per function.
// * Queries are noexcept, allocate nothing, take no locks, perform no I/O and are re-entrant: any
//   number of threads may run queries concurrently on shared const shapes. Only the set-up
//   functions (ConvexPolytope::from_vertices, ConvexPolytope::from_half_spaces, fit_capsule,
//   read_stl) allocate or throw (semsafe::Error).
// * Non-finite inputs never crash: the result has status kNotFinite, distance = NaN and zero
//   vectors. Callers building constraints must check `ok()`.
//
// Algorithms (which pair uses what; all exact unless marked)
// ----------------------------------------------------------
//   sphere/capsule pairs          closed form (segment–segment closest points, robust for parallel
//                                 and zero-length segments)
//   plane – any bounded shape     closed form (support point in −normal)
//   box – sphere, box – capsule   exact: the squared distance from the segment to the box is a
//                                 convex piecewise quadratic in the segment parameter with at most
//                                 6 breakpoints; each piece is minimised in closed form. Penetration:
//                                 exact separating-axis minimum over the 6 face normals and the
//                                 cross products of the axis with the 3 box edge directions.
//   polytope – sphere/capsule     own GJK (terminates exactly on polytopes; relative tolerance
//                                 1e-13) for separation; exact separating-axis minimum over face
//                                 normals and axis × edge directions for penetration.
//   polytope/box – polytope/box   own GJK for separation. Penetration: exact SAT over both
//                                 shapes' facet normals and all edge-direction cross products
//                                 when (#edge directions A)·(#edge directions B) ≤ 256 (box–box,
//                                 box–small polytope); otherwise libccd MPR (ccdMPRPenetration)
//                                 gives a direction, the facet normals of both are added as
//                                 candidates, and the exact overlap along the best candidate is
//                                 reported (status kApproximate): an upper bound of the true
//                                 depth, so the negative distance is conservative.
//   Witnesses of hull–hull penetration are exact for vertex–facet and edge–edge contacts; for
//   parallel facets/edges the middle of the two deepest features is used, and if that point is not
//   on both shapes (within 1e-9 × size) the status is kApproximate.
//   (libccd 2.1 as shipped by Debian has no GJK distance function, and its EPA allocates; MPR does
//   not — tests/geometry proves it with the allocation counter.)
#include <Eigen/Core>
#include <Eigen/Geometry>

#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace semsafe::geometry {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

// ---------------------------------------------------------------------------------------------
// Primitives (plain aggregates; the caller keeps them valid: radius ≥ 0, unit normal, rotation
// orthonormal, half extents ≥ 0. `is_valid()` checks this for set-up code.)
// ---------------------------------------------------------------------------------------------

// Ball of `radius` m around `center` (world).
struct Sphere {
  Vec3 center = Vec3::Zero();
  double radius = 0.0;
};

// Set of points within `radius` m of the segment a–b (world). a == b is a sphere.
struct Capsule {
  Vec3 a = Vec3::Zero();
  Vec3 b = Vec3::Zero();
  double radius = 0.0;
};

// Half-space obstacle bounded by the plane normal·x = offset. `normal` is a unit vector pointing
// into FREE space: points with normal·x ≥ offset are free, normal·x < offset is inside the obstacle
// (e.g. the table: normal = +z, offset = table height). Its signed distance to a shape is
// min over the shape of (normal·x − offset).
struct Plane {
  Vec3 normal = Vec3::UnitZ();
  double offset = 0.0;
};

// Oriented box: points center + rotation·y with |y_i| ≤ half_extents_i. `rotation` is the box's
// orientation in the world (columns are the box axes, orthonormal, det +1); half extents in m.
struct Box {
  Vec3 center = Vec3::Zero();
  Mat3 rotation = Mat3::Identity();
  Vec3 half_extents = Vec3::Zero();
};

// One half-space n·x ≤ d (n need not be unit at input; polytope faces store unit n, outward).
struct HalfSpace {
  Vec3 normal = Vec3::UnitZ();
  double offset = 0.0;
};

// Bounded, full-dimensional convex polytope in the world frame, stored with fixed capacity so that
// it can live in preallocated arrays and be copied/transformed without allocation. Holds the hull
// vertices, the facet half-spaces (unit outward normals; coplanar triangles are merged so each
// facet is one plane), each facet's vertex loop (counter-clockwise seen from outside) and the
// distinct edge directions (used by the exact separating-axis penetration test).
//
// Only from_vertices/from_half_spaces construct a valid polytope (they validate and throw);
// a default-constructed polytope is empty (num_vertices() == 0) and every query against it
// returns status kInvalidShape.
class ConvexPolytope {
 public:
  static constexpr int kMaxVertices = 64;
  static constexpr int kMaxFaces = 2 * kMaxVertices - 4;       // Euler bound for a 3-polytope
  static constexpr int kMaxFaceIndices = 6 * kMaxVertices - 12;  // Σ facet sizes = 2·edges
  static constexpr int kMaxEdgeDirections = 3 * kMaxVertices - 6;

  ConvexPolytope() = default;

  // Convex hull of `points` (world, m). Interior points, points inside facets or on edges, and
  // duplicates (closer than 1e-9 × the point set's diameter) are dropped. Throws semsafe::Error:
  //   kNotFinite     a coordinate is NaN/Inf (message names the index);
  //   kInvalidArgument  fewer than 4 points, or all points (nearly) coplanar/collinear — the hull
  //                  has no volume (message gives the relative thickness found);
  //   kCapacity      the hull needs more than kMaxVertices vertices or kMaxFaces facets.
  // Set-up only: allocates temporaries, O(n⁴) in the number of input points (fine for n ≤ a few
  // hundred; decimate larger meshes first, e.g. with fit_capsule or an external hull tool).
  static ConvexPolytope from_vertices(std::span<const Vec3> points);

  // Intersection of the half-spaces n_i·x ≤ d_i (world). Vertices are enumerated from plane
  // triples, then the hull is rebuilt and checked against the input. Throws semsafe::Error:
  //   kNotFinite       a normal/offset is NaN/Inf; kInvalidArgument  a zero normal, an empty or
  //   flat intersection, or an unbounded one (message names a direction of unboundedness, or
  //   the hull facet not covered by any input half-space); kCapacity  as above.
  // Redundant half-spaces are allowed (they are dropped). Set-up only: O(m⁴) for m half-spaces.
  static ConvexPolytope from_half_spaces(std::span<const HalfSpace> half_spaces);

  // The polytope moved rigidly: x ↦ rotation·x + translation (rotation orthonormal). noexcept,
  // allocation-free: use it at run time for objects attached to a moving body (store the polytope
  // in the body frame once, transform it each step).
  ConvexPolytope transformed(const Mat3& rotation, const Vec3& translation) const noexcept;

  int num_vertices() const noexcept { return num_vertices_; }
  int num_faces() const noexcept { return num_faces_; }
  int num_edge_directions() const noexcept { return num_edge_dirs_; }
  const Vec3& vertex(int i) const noexcept { return vertices_[static_cast<std::size_t>(i)]; }
  // Facet i as an outward half-space: unit normal, offset (normal·x ≤ offset inside).
  const HalfSpace& face(int i) const noexcept { return faces_[static_cast<std::size_t>(i)]; }
  // Vertex indices of facet i, counter-clockwise seen from outside.
  std::span<const std::uint8_t> face_vertices(int i) const noexcept;
  // Distinct edge directions (unit, sign arbitrary).
  const Vec3& edge_direction(int i) const noexcept { return edge_dirs_[static_cast<std::size_t>(i)]; }
  // Mean of the vertices (an interior point).
  const Vec3& centroid() const noexcept { return centroid_; }
  // Support point: a vertex maximising direction·x (first such vertex on ties). O(V).
  const Vec3& support(const Vec3& direction) const noexcept;
  // max over facets of (n·point − d): ≤ 0 iff `point` is inside; for an inside point, minus this
  // value is its exact distance to the boundary (outside it is only a lower bound of the distance).
  double max_face_violation(const Vec3& point) const noexcept;
  // Largest distance between two vertices (m); 0 for an empty polytope.
  double diameter() const noexcept { return diameter_; }

 private:
  std::array<Vec3, kMaxVertices> vertices_{};
  std::array<HalfSpace, kMaxFaces> faces_{};
  std::array<std::uint8_t, kMaxFaceIndices> face_indices_{};
  std::array<std::uint16_t, kMaxFaces + 1> face_begin_{};
  std::array<Vec3, kMaxEdgeDirections> edge_dirs_{};
  Vec3 centroid_ = Vec3::Zero();
  double diameter_ = 0.0;
  int num_vertices_ = 0;
  int num_faces_ = 0;
  int num_edge_dirs_ = 0;
};

// ---------------------------------------------------------------------------------------------
// Distance queries
// ---------------------------------------------------------------------------------------------

enum class QueryStatus : std::uint8_t {
  kOk = 0,        // exact to rounding (closed forms, exact SAT) or GJK converged to 1e-13 relative
  kApproximate,   // hull–hull penetration on the MPR path (depth ≥ true depth: conservative), or a
                  // hull–hull witness pair not verified on both surfaces, or GJK hit its iteration
                  // cap (128; the distance may then over-estimate)
  kNotFinite,     // an input was NaN/Inf; distance = NaN
  kInvalidShape,  // empty polytope, negative radius/extent, or a pair that has no distance
                  // (plane–plane); distance = NaN
};

struct DistanceResult {
  double distance = 0.0;          // signed, m (see the conventions at the top)
  Vec3 point_a = Vec3::Zero();    // on the surface of the first argument, world
  Vec3 point_b = Vec3::Zero();    // on the surface of the second argument, world
  Vec3 normal = Vec3::UnitZ();    // unit; +gradient of distance w.r.t. translating the second shape
  QueryStatus status = QueryStatus::kOk;
  std::uint16_t iterations = 0;   // GJK iterations (0 for closed forms)

  bool ok() const noexcept { return status == QueryStatus::kOk || status == QueryStatus::kApproximate; }
  // The same result seen with the arguments swapped.
  DistanceResult swapped() const noexcept {
    DistanceResult r = *this;
    r.point_a = point_b;
    r.point_b = point_a;
    r.normal = -normal;
    return r;
  }
};

// Sphere–sphere. Coincident centres: normal = +z (world).
DistanceResult distance(const Sphere& a, const Sphere& b) noexcept;
// Sphere–capsule. Centre on the axis: normal ⟂ axis, deterministic.
DistanceResult distance(const Sphere& a, const Capsule& b) noexcept;
// Capsule–capsule. Parallel overlapping axes: witnesses at the middle of the overlap (so they move
// continuously when the capsules slide); crossing axes: normal = ±(axis_a × axis_b), oriented from
// a's centre towards b's.
DistanceResult distance(const Capsule& a, const Capsule& b) noexcept;
// Plane–shape: distance = min over the shape of (normal·x − offset); normal = plane normal;
// point_b = the deepest point of the shape (the middle of the deepest feature when a capsule or
// box is parallel to the plane), point_a its projection on the plane.
DistanceResult distance(const Plane& a, const Sphere& b) noexcept;
DistanceResult distance(const Plane& a, const Capsule& b) noexcept;
DistanceResult distance(const Plane& a, const Box& b) noexcept;
DistanceResult distance(const Plane& a, const ConvexPolytope& b) noexcept;
// Box–sphere/capsule (exact, see the top). A centre/axis inside the box exits through the facet
// or axis × edge direction of least penetration (ties: first box axis x, y, z, + before −).
DistanceResult distance(const Box& a, const Sphere& b) noexcept;
DistanceResult distance(const Box& a, const Capsule& b) noexcept;
// Box–box (GJK; exact SAT penetration).
DistanceResult distance(const Box& a, const Box& b) noexcept;
// Polytope–sphere/capsule (GJK + exact SAT penetration).
DistanceResult distance(const ConvexPolytope& a, const Sphere& b) noexcept;
DistanceResult distance(const ConvexPolytope& a, const Capsule& b) noexcept;
// Polytope–box/polytope (GJK; penetration by exact SAT or MPR, see the top).
DistanceResult distance(const ConvexPolytope& a, const Box& b) noexcept;
DistanceResult distance(const ConvexPolytope& a, const ConvexPolytope& b) noexcept;

// Reversed argument orders (same contract; witnesses swapped, normal negated).
inline DistanceResult distance(const Capsule& a, const Sphere& b) noexcept { return distance(b, a).swapped(); }
inline DistanceResult distance(const Sphere& a, const Plane& b) noexcept { return distance(b, a).swapped(); }
inline DistanceResult distance(const Capsule& a, const Plane& b) noexcept { return distance(b, a).swapped(); }
inline DistanceResult distance(const Box& a, const Plane& b) noexcept { return distance(b, a).swapped(); }
inline DistanceResult distance(const ConvexPolytope& a, const Plane& b) noexcept { return distance(b, a).swapped(); }
inline DistanceResult distance(const Sphere& a, const Box& b) noexcept { return distance(b, a).swapped(); }
inline DistanceResult distance(const Capsule& a, const Box& b) noexcept { return distance(b, a).swapped(); }
inline DistanceResult distance(const Sphere& a, const ConvexPolytope& b) noexcept { return distance(b, a).swapped(); }
inline DistanceResult distance(const Capsule& a, const ConvexPolytope& b) noexcept { return distance(b, a).swapped(); }
inline DistanceResult distance(const Box& a, const ConvexPolytope& b) noexcept { return distance(b, a).swapped(); }

// A non-owning tagged reference to any primitive, for pair lists assembled at set-up and evaluated
// in the real-time loop without virtual dispatch. The referenced shape must outlive the ShapeRef.
enum class ShapeKind : std::uint8_t { kSphere, kCapsule, kPlane, kBox, kPolytope };
struct ShapeRef {
  ShapeKind kind = ShapeKind::kSphere;
  const void* shape = nullptr;
  ShapeRef() = default;
  ShapeRef(const Sphere& s) noexcept : kind(ShapeKind::kSphere), shape(&s) {}          // NOLINT
  ShapeRef(const Capsule& s) noexcept : kind(ShapeKind::kCapsule), shape(&s) {}        // NOLINT
  ShapeRef(const Plane& s) noexcept : kind(ShapeKind::kPlane), shape(&s) {}            // NOLINT
  ShapeRef(const Box& s) noexcept : kind(ShapeKind::kBox), shape(&s) {}                // NOLINT
  ShapeRef(const ConvexPolytope& s) noexcept : kind(ShapeKind::kPolytope), shape(&s) {}  // NOLINT
};
// Dispatches to the overloads above. Null shape or plane–plane → status kInvalidShape.
DistanceResult distance(ShapeRef a, ShapeRef b) noexcept;

// ---------------------------------------------------------------------------------------------
// Small exact helpers (noexcept, allocation-free), also used by the queries.
// ---------------------------------------------------------------------------------------------

// Closest points between segments p0–p1 and q0–q1: returns parameters (s, t) in [0, 1] of the
// closest points p0 + s(p1 − p0), q0 + t(q1 − q0). Degenerate (zero-length) segments and parallel
// segments are handled; for parallel overlapping segments the middle of the overlap is returned.
std::array<double, 2> closest_segment_parameters(const Vec3& p0, const Vec3& p1, const Vec3& q0,
                                                 const Vec3& q1) noexcept;

// ---------------------------------------------------------------------------------------------
// Set-up tools: collision geometry from vertices / meshes
// ---------------------------------------------------------------------------------------------

// Conservative bounding capsule of `points` (any frame; the result is in the same frame).
// Method: candidate axes = the three principal axes of the point covariance (PCA) plus the
// direction of the longest point pair; for each axis, the radius is the exact minimum enclosing
// circle of the points projected on the orthogonal plane (Welzl), then radii up to 3× that are
// scanned and for each the segment is the shortest one along the axis for which every point lies
// inside (end caps included). The candidate of smallest volume wins; the minimum enclosing ball
// (a zero-length capsule) is a candidate too, so the result is never larger than fit_sphere's. Every input point is guaranteed to lie within radius of the segment: the
// radius is finally inflated by `inflation_m` (default 1e-9 m plus relative 1e-12) to absorb
// rounding. Throws semsafe::Error (kInvalidArgument) for an empty set, kNotFinite for NaN/Inf.
// A single point (or coincident points) gives a zero-length capsule of radius inflation_m.
// Set-up only (allocates).
Capsule fit_capsule(std::span<const Vec3> points, double inflation_m = 1e-9);

// Conservative bounding sphere of `points` (exact minimum enclosing ball by Welzl's algorithm,
// inflated like fit_capsule). Set-up only.
Sphere fit_sphere(std::span<const Vec3> points, double inflation_m = 1e-9);

// Vertices of an STL file (binary or ASCII, detected from the content), scaled by `scale`
// (e.g. 0.001 for a mesh in mm). Duplicated vertices of adjacent triangles are merged exactly.
// Throws semsafe::Error kIo (cannot open/read) or kParse (malformed, truncated, non-finite,
// no triangles; message says where). Set-up only.
std::vector<Vec3> read_stl_vertices(const std::string& path, double scale = 1.0);

}  // namespace semsafe::geometry
