// ConvexPolytope: set-up (hull from vertices, vertex enumeration from half-spaces, validation)
// and the allocation-free run-time accessors.
//
// The hull is computed by exhaustive supporting-plane search: every non-degenerate point triple
// defines a candidate plane, kept when all points lie on one side. O(n⁴), but exact in the sense
// that matters here (no incremental topology that rounding can corrupt), and n ≤ a few hundred at
// set-up. Facets are the distinct supporting planes, vertices the points incident to three
// independent facets, and the result is checked with Euler's formula V − E + F = 2.
#include <algorithm>
#include <cmath>
#include <sstream>

#include <Eigen/Eigenvalues>
#include <Eigen/LU>

#include "geometry/detail.hpp"
#include "semsafe/error.hpp"

namespace semsafe::geometry {

namespace {

std::string fmt(const Vec3& v) {
  std::ostringstream os;
  os.precision(9);
  os << "(" << v.x() << ", " << v.y() << ", " << v.z() << ")";
  return os.str();
}

[[noreturn]] void fail(ErrorCode code, const std::string& where, const std::string& what) {
  throw Error(code, "ConvexPolytope::" + where + ": " + what);
}

}  // namespace

ConvexPolytope ConvexPolytope::from_vertices(std::span<const Vec3> input) {
  const std::string where = "from_vertices";
  for (std::size_t i = 0; i < input.size(); ++i) {
    if (!input[i].allFinite())
      fail(ErrorCode::kNotFinite, where, "vertex " + std::to_string(i) + " is not finite " + fmt(input[i]));
  }
  if (input.size() < 4)
    fail(ErrorCode::kInvalidArgument, where,
         "got " + std::to_string(input.size()) + " points; a solid polytope needs at least 4 affinely independent points");
  double scale = 0.0;
  for (std::size_t i = 0; i < input.size(); ++i)
    for (std::size_t j = i + 1; j < input.size(); ++j) scale = std::max(scale, (input[i] - input[j]).norm());
  if (scale <= 0.0) fail(ErrorCode::kInvalidArgument, where, "all points coincide");
  const double eps = 1e-9 * scale;

  // Merge duplicates.
  std::vector<Vec3> pts;
  for (const Vec3& p : input) {
    bool dup = false;
    for (const Vec3& q : pts) dup = dup || (p - q).norm() <= eps;
    if (!dup) pts.push_back(p);
  }
  const std::size_t n = pts.size();

  // Thickness: the largest distance of a point from the plane of a well-spread triangle.
  {
    std::size_t i1 = 0;
    for (std::size_t i = 1; i < n; ++i)
      if ((pts[i] - pts[0]).norm() > (pts[i1] - pts[0]).norm()) i1 = i;
    const Vec3 u = (pts[i1] - pts[0]).normalized();
    std::size_t i2 = 0;
    double best = -1.0;
    for (std::size_t i = 0; i < n; ++i) {
      const double d = (pts[i] - pts[0]).cross(u).norm();
      if (d > best) {
        best = d;
        i2 = i;
      }
    }
    if (best <= 1e-9 * scale)
      fail(ErrorCode::kInvalidArgument, where, "all points are collinear (relative width " + std::to_string(best / scale) + "); the hull has no volume");
    const Vec3 nrm = u.cross(pts[i2] - pts[0]).normalized();
    double thick = 0.0;
    for (const Vec3& p : pts) thick = std::max(thick, std::abs(nrm.dot(p - pts[0])));
    if (thick <= 1e-9 * scale)
      fail(ErrorCode::kInvalidArgument, where,
           "all points are coplanar (relative thickness " + std::to_string(thick / scale) + " ≤ 1e-9); the hull has no volume");
  }

  // Supporting planes.
  struct Plane3 {
    Vec3 n;
    double d;
    double area;
  };
  std::vector<Plane3> planes;
  const double min_cross = 2e-10 * scale * scale;
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = i + 1; j < n; ++j) {
      for (std::size_t k = j + 1; k < n; ++k) {
        Vec3 c = (pts[j] - pts[i]).cross(pts[k] - pts[i]);
        const double cn = c.norm();
        if (cn < min_cross) continue;
        c /= cn;
        const double d = c.dot(pts[i]);
        bool pos = false, neg = false;
        for (std::size_t m = 0; m < n && !(pos && neg); ++m) {
          const double s = c.dot(pts[m]) - d;
          pos = pos || s > eps;
          neg = neg || s < -eps;
        }
        if (pos && neg) continue;
        if (pos) c = -c;  // make it outward: all points on the negative side
        const double dd = c.dot(pts[i]);
        bool merged = false;
        for (Plane3& pl : planes) {
          if (pl.n.dot(c) > 1.0 - 1e-9 && std::abs(pl.d - dd) <= eps) {
            if (cn > pl.area) pl = {c, dd, cn};
            merged = true;
            break;
          }
        }
        if (!merged) planes.push_back({c, dd, cn});
      }
    }
  }
  // Offsets: the exact support value of the points (every input point then satisfies n·x ≤ d).
  for (Plane3& pl : planes) {
    double mx = -std::numeric_limits<double>::infinity();
    for (const Vec3& p : pts) mx = std::max(mx, pl.n.dot(p));
    pl.d = mx;
  }

  // Vertices: points on three facets with independent normals. A supporting plane that touches
  // the hull only along an edge (possible when a non-extreme point lies within eps of it) is not a
  // facet: drop planes with fewer than three vertices and repeat until stable.
  std::vector<Vec3> verts;
  for (;;) {
    verts.clear();
    for (const Vec3& p : pts) {
      Mat3 m = Mat3::Zero();
      for (const Plane3& pl : planes)
        if (std::abs(pl.n.dot(p) - pl.d) <= eps) m += pl.n * pl.n.transpose();
      const Eigen::SelfAdjointEigenSolver<Mat3> es(m, Eigen::EigenvaluesOnly);
      if (es.eigenvalues()[0] > 1e-12) verts.push_back(p);
    }
    const std::size_t before = planes.size();
    std::erase_if(planes, [&](const Plane3& pl) {
      int on = 0;
      for (const Vec3& v : verts) on += std::abs(pl.n.dot(v) - pl.d) <= eps ? 1 : 0;
      return on < 3;
    });
    if (planes.size() == before) break;
  }
  if (static_cast<int>(verts.size()) > kMaxVertices)
    fail(ErrorCode::kCapacity, where,
         "the hull has " + std::to_string(verts.size()) + " vertices; capacity is kMaxVertices = " + std::to_string(kMaxVertices) +
             " (simplify the mesh first)");
  if (static_cast<int>(planes.size()) > kMaxFaces)
    fail(ErrorCode::kCapacity, where,
         "the hull has " + std::to_string(planes.size()) + " facets; capacity is kMaxFaces = " + std::to_string(kMaxFaces));

  ConvexPolytope poly;
  poly.num_vertices_ = static_cast<int>(verts.size());
  for (std::size_t i = 0; i < verts.size(); ++i) poly.vertices_[i] = verts[i];
  poly.centroid_ = Vec3::Zero();
  for (const Vec3& v : verts) poly.centroid_ += v;
  poly.centroid_ /= static_cast<double>(verts.size());
  for (const Vec3& a : verts)
    for (const Vec3& b : verts) poly.diameter_ = std::max(poly.diameter_, (a - b).norm());

  // Facet loops (counter-clockwise seen from outside) and edges.
  std::vector<std::pair<int, int>> edges;
  int index_count = 0;
  poly.num_faces_ = 0;
  for (const Plane3& pl : planes) {
    std::vector<int> on;
    for (int i = 0; i < poly.num_vertices_; ++i)
      if (std::abs(pl.n.dot(verts[static_cast<std::size_t>(i)]) - pl.d) <= eps) on.push_back(i);
    if (on.size() < 3)
      fail(ErrorCode::kInvalidArgument, where, "degenerate facet with normal " + fmt(pl.n) + " (fewer than 3 vertices; points too close to flat)");
    Vec3 c = Vec3::Zero();
    for (int i : on) c += verts[static_cast<std::size_t>(i)];
    c /= static_cast<double>(on.size());
    const Vec3 t1 = detail::any_perpendicular(pl.n);
    const Vec3 t2 = pl.n.cross(t1);
    std::sort(on.begin(), on.end(), [&](int x, int y) {
      const Vec3 dx = verts[static_cast<std::size_t>(x)] - c, dy = verts[static_cast<std::size_t>(y)] - c;
      return std::atan2(dx.dot(t2), dx.dot(t1)) < std::atan2(dy.dot(t2), dy.dot(t1));
    });
    if (index_count + static_cast<int>(on.size()) > kMaxFaceIndices)
      fail(ErrorCode::kCapacity, where, "facet index capacity kMaxFaceIndices exceeded");
    const auto f = static_cast<std::size_t>(poly.num_faces_);
    poly.faces_[f] = {pl.n, pl.d};
    poly.face_begin_[f] = static_cast<std::uint16_t>(index_count);
    for (std::size_t k = 0; k < on.size(); ++k) {
      poly.face_indices_[static_cast<std::size_t>(index_count++)] = static_cast<std::uint8_t>(on[k]);
      const int a = on[k], b = on[(k + 1) % on.size()];
      edges.emplace_back(std::min(a, b), std::max(a, b));
    }
    ++poly.num_faces_;
  }
  poly.face_begin_[static_cast<std::size_t>(poly.num_faces_)] = static_cast<std::uint16_t>(index_count);

  // Closedness: every edge shared by exactly two facets, and Euler's formula.
  std::sort(edges.begin(), edges.end());
  for (std::size_t i = 0; i < edges.size(); i += 2) {
    if (i + 1 >= edges.size() || edges[i] != edges[i + 1] || (i + 2 < edges.size() && edges[i + 2] == edges[i]))
      fail(ErrorCode::kInvalidArgument, where,
           "the hull is not a closed 2-manifold (edge " + std::to_string(edges[i].first) + "–" + std::to_string(edges[i].second) +
               " is not shared by exactly two facets); the points are too close to degenerate");
  }
  const int num_edges = static_cast<int>(edges.size() / 2);
  if (poly.num_vertices_ - num_edges + poly.num_faces_ != 2)
    fail(ErrorCode::kInvalidArgument, where,
         "Euler check failed: V − E + F = " + std::to_string(poly.num_vertices_) + " − " + std::to_string(num_edges) + " + " +
             std::to_string(poly.num_faces_) + " ≠ 2");
  poly.num_edge_dirs_ = 0;
  for (std::size_t i = 0; i < edges.size(); i += 2) {
    const Vec3 d = (verts[static_cast<std::size_t>(edges[i].second)] - verts[static_cast<std::size_t>(edges[i].first)]).normalized();
    bool dup = false;
    for (int k = 0; k < poly.num_edge_dirs_ && !dup; ++k)
      dup = std::abs(poly.edge_dirs_[static_cast<std::size_t>(k)].dot(d)) > 1.0 - 1e-12;
    if (!dup) poly.edge_dirs_[static_cast<std::size_t>(poly.num_edge_dirs_++)] = d;
  }
  return poly;
}

ConvexPolytope ConvexPolytope::from_half_spaces(std::span<const HalfSpace> input) {
  const std::string where = "from_half_spaces";
  std::vector<HalfSpace> hs;
  for (std::size_t i = 0; i < input.size(); ++i) {
    if (!input[i].normal.allFinite() || !std::isfinite(input[i].offset))
      fail(ErrorCode::kNotFinite, where, "half-space " + std::to_string(i) + " is not finite");
    const double len = input[i].normal.norm();
    if (len <= 1e-12) fail(ErrorCode::kInvalidArgument, where, "half-space " + std::to_string(i) + " has a zero normal");
    hs.push_back({input[i].normal / len, input[i].offset / len});
  }
  if (hs.size() < 4)
    fail(ErrorCode::kInvalidArgument, where, "got " + std::to_string(hs.size()) + " half-spaces; a bounded polytope needs at least 4");
  double dscale = 1.0;
  for (const HalfSpace& h : hs) dscale = std::max(dscale, std::abs(h.offset));
  const double eps = 1e-9 * dscale;
  std::vector<Vec3> pts;
  for (std::size_t i = 0; i < hs.size(); ++i) {
    for (std::size_t j = i + 1; j < hs.size(); ++j) {
      for (std::size_t k = j + 1; k < hs.size(); ++k) {
        Mat3 m;
        m.row(0) = hs[i].normal.transpose();
        m.row(1) = hs[j].normal.transpose();
        m.row(2) = hs[k].normal.transpose();
        if (std::abs(m.determinant()) < 1e-9) continue;
        const Vec3 x = m.partialPivLu().solve(Vec3(hs[i].offset, hs[j].offset, hs[k].offset));
        bool inside = x.allFinite();
        for (std::size_t q = 0; q < hs.size() && inside; ++q) inside = hs[q].normal.dot(x) <= hs[q].offset + eps;
        if (inside) pts.push_back(x);
      }
    }
  }
  if (pts.size() < 4)
    fail(ErrorCode::kInvalidArgument, where,
         "the intersection has " + std::to_string(pts.size()) + " vertices: it is empty, flat or unbounded");
  ConvexPolytope poly;
  try {
    poly = from_vertices(pts);
  } catch (const Error& e) {
    fail(e.code(), where, std::string("the intersection is empty, flat or unbounded (") + e.what() + ")");
  }
  // Bounded: every facet of the vertex hull must be one of the input half-spaces, otherwise the
  // hull of the enumerated vertices closes a region the half-spaces leave open.
  for (int f = 0; f < poly.num_faces(); ++f) {
    const HalfSpace& pf = poly.face(f);
    bool backed = false;
    for (const HalfSpace& h : hs) backed = backed || (h.normal.dot(pf.normal) > 1.0 - 1e-7 && std::abs(h.offset - pf.offset) <= 1e-7 * dscale);
    if (!backed)
      fail(ErrorCode::kInvalidArgument, where,
           "the intersection is unbounded: it extends along " + fmt(pf.normal) + " beyond the enumerated vertices");
  }
  return poly;
}

ConvexPolytope ConvexPolytope::transformed(const Mat3& rotation, const Vec3& translation) const noexcept {
  ConvexPolytope out = *this;
  for (int i = 0; i < num_vertices_; ++i) {
    const auto k = static_cast<std::size_t>(i);
    out.vertices_[k] = rotation * vertices_[k] + translation;
  }
  for (int i = 0; i < num_faces_; ++i) {
    const auto k = static_cast<std::size_t>(i);
    const Vec3 n = rotation * faces_[k].normal;
    out.faces_[k] = {n, faces_[k].offset + n.dot(translation)};
  }
  for (int i = 0; i < num_edge_dirs_; ++i) {
    const auto k = static_cast<std::size_t>(i);
    out.edge_dirs_[k] = rotation * edge_dirs_[k];
  }
  out.centroid_ = rotation * centroid_ + translation;
  return out;
}

std::span<const std::uint8_t> ConvexPolytope::face_vertices(int i) const noexcept {
  const auto k = static_cast<std::size_t>(i);
  return {face_indices_.data() + face_begin_[k], static_cast<std::size_t>(face_begin_[k + 1] - face_begin_[k])};
}

const Vec3& ConvexPolytope::support(const Vec3& d) const noexcept {
  int best = 0;
  double bv = d.dot(vertices_[0]);
  for (int i = 1; i < num_vertices_; ++i) {
    const double v = d.dot(vertices_[static_cast<std::size_t>(i)]);
    if (v > bv) {
      bv = v;
      best = i;
    }
  }
  return vertices_[static_cast<std::size_t>(best)];
}

double ConvexPolytope::max_face_violation(const Vec3& p) const noexcept {
  double m = -std::numeric_limits<double>::infinity();
  for (int i = 0; i < num_faces_; ++i) {
    const auto& f = faces_[static_cast<std::size_t>(i)];
    m = std::max(m, f.normal.dot(p) - f.offset);
  }
  return m;
}

}  // namespace semsafe::geometry
