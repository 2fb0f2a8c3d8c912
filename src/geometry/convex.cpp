// Distances involving boxes and convex polytopes: exact segment–box, GJK for separation, exact
// separating-axis (SAT) penetration where it is cheap, libccd MPR where it is not.
#include <ccd/ccd.h>

#include "geometry/detail.hpp"

namespace semsafe::geometry {

using detail::invalid_result;
using detail::kTinyLength;

namespace {

// ------------------------------------------------------------------------------------------------
// Hull views: the same algorithms run on boxes and polytopes through these two small adaptors.
// ------------------------------------------------------------------------------------------------

struct BoxHull {
  const Box& box;
  int num_faces() const noexcept { return 6; }
  HalfSpace face(int i) const noexcept {
    const int axis = i / 2;
    const double sign = (i % 2 == 0) ? 1.0 : -1.0;
    const Vec3 n = sign * box.rotation.col(axis);
    return {n, n.dot(box.center) + box.half_extents[axis]};
  }
  int num_edge_directions() const noexcept { return 3; }
  Vec3 edge_direction(int i) const noexcept { return box.rotation.col(i); }
  Vec3 support(const Vec3& d) const noexcept {
    Vec3 p = box.center;
    for (int i = 0; i < 3; ++i) {
      const double c = d.dot(box.rotation.col(i));
      p += (c >= 0.0 ? box.half_extents[i] : -box.half_extents[i]) * box.rotation.col(i);
    }
    return p;
  }
  double support_value(const Vec3& d) const noexcept {
    double h = d.dot(box.center);
    for (int i = 0; i < 3; ++i) h += box.half_extents[i] * std::abs(d.dot(box.rotation.col(i)));
    return h;
  }
  // Lowest value of d·x over the hull.
  double min_value(const Vec3& d) const noexcept { return -support_value(-d); }
  Vec3 center() const noexcept { return box.center; }
  double max_violation(const Vec3& p) const noexcept {
    const Vec3 y = box.rotation.transpose() * (p - box.center);
    return (y.cwiseAbs() - box.half_extents).maxCoeff();
  }
  double size() const noexcept { return 2.0 * box.half_extents.norm(); }
  int num_vertices() const noexcept { return 8; }
  Vec3 vertex(int i) const noexcept {
    Vec3 p = box.center;
    for (int k = 0; k < 3; ++k)
      p += (((i >> k) & 1) ? box.half_extents[k] : -box.half_extents[k]) * box.rotation.col(k);
    return p;
  }
};

struct PolyHull {
  const ConvexPolytope& poly;
  int num_faces() const noexcept { return poly.num_faces(); }
  HalfSpace face(int i) const noexcept { return poly.face(i); }
  int num_edge_directions() const noexcept { return poly.num_edge_directions(); }
  Vec3 edge_direction(int i) const noexcept { return poly.edge_direction(i); }
  Vec3 support(const Vec3& d) const noexcept { return poly.support(d); }
  double support_value(const Vec3& d) const noexcept { return d.dot(poly.support(d)); }
  double min_value(const Vec3& d) const noexcept {
    double m = std::numeric_limits<double>::infinity();
    for (int i = 0; i < poly.num_vertices(); ++i) m = std::min(m, d.dot(poly.vertex(i)));
    return m;
  }
  Vec3 center() const noexcept { return poly.centroid(); }
  double max_violation(const Vec3& p) const noexcept { return poly.max_face_violation(p); }
  double size() const noexcept { return poly.diameter(); }
  int num_vertices() const noexcept { return poly.num_vertices(); }
  Vec3 vertex(int i) const noexcept { return poly.vertex(i); }
};

struct SegmentSupport {
  Vec3 p0, p1;
  Vec3 support(const Vec3& d) const noexcept { return d.dot(p1) > d.dot(p0) ? p1 : p0; }
};

bool box_ok(const Box& b) noexcept {
  return b.center.allFinite() && b.rotation.allFinite() && b.half_extents.allFinite();
}

// ------------------------------------------------------------------------------------------------
// GJK (Gilbert–Johnson–Keerthi) distance between two convex sets given by support mappings.
// The simplex lives on the stack; the sub-algorithm is a Voronoi-region search per simplex size.
// On polytopes GJK terminates in finitely many steps; we stop when the duality gap
// |v|² − v·w falls below 1e-13·|v|² (relative distance error ≤ 1e-13), when a support point
// repeats, or when |v| stops decreasing.
// ------------------------------------------------------------------------------------------------

struct Simplex {
  std::array<Vec3, 4> w, a, b;  // Minkowski-difference vertex w = a − b with its sources
  std::array<double, 4> lambda{};
  int n = 0;
};

struct GjkResult {
  bool intersecting = false;
  bool converged = true;
  double distance = 0.0;
  Vec3 point_a = Vec3::Zero();
  Vec3 point_b = Vec3::Zero();
  int iterations = 0;
};

void keep(Simplex& s, std::initializer_list<int> idx, std::initializer_list<double> lam) noexcept {
  Simplex out;
  auto li = lam.begin();
  for (int i : idx) {
    out.w[static_cast<std::size_t>(out.n)] = s.w[static_cast<std::size_t>(i)];
    out.a[static_cast<std::size_t>(out.n)] = s.a[static_cast<std::size_t>(i)];
    out.b[static_cast<std::size_t>(out.n)] = s.b[static_cast<std::size_t>(i)];
    out.lambda[static_cast<std::size_t>(out.n)] = *li++;
    ++out.n;
  }
  s = out;
}

// Closest point of segment s.w[i]–s.w[j] to the origin, as (parameter along i→j).
double segment_param(const Vec3& A, const Vec3& B) noexcept {
  const Vec3 ab = B - A;
  const double den = ab.squaredNorm();
  if (den <= 0.0) return 0.0;
  return std::clamp(-A.dot(ab) / den, 0.0, 1.0);
}

// Closest point of triangle (A, B, C) to the origin: barycentric weights (u, v, w) (Voronoi-region
// search; degenerate triangles fall back to the best edge).
std::array<double, 3> triangle_weights(const Vec3& A, const Vec3& B, const Vec3& C) noexcept {
  const Vec3 ab = B - A, ac = C - A;
  const double d1 = -ab.dot(A), d2 = -ac.dot(A);
  if (d1 <= 0.0 && d2 <= 0.0) return {1.0, 0.0, 0.0};
  const double d3 = -ab.dot(B), d4 = -ac.dot(B);
  if (d3 >= 0.0 && d4 <= d3) return {0.0, 1.0, 0.0};
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) {
    const double v = d1 / (d1 - d3);
    return {1.0 - v, v, 0.0};
  }
  const double d5 = -ab.dot(C), d6 = -ac.dot(C);
  if (d6 >= 0.0 && d5 <= d6) return {0.0, 0.0, 1.0};
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) {
    const double w = d2 / (d2 - d6);
    return {1.0 - w, 0.0, w};
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return {0.0, 1.0 - w, w};
  }
  const double sum = va + vb + vc;
  if (!(sum > 0.0)) {
    // Degenerate (collinear) triangle: best of the three edges.
    std::array<double, 3> best{1.0, 0.0, 0.0};
    double best_d = A.squaredNorm();
    const Vec3* P[3] = {&A, &B, &C};
    for (int e = 0; e < 3; ++e) {
      const int i = e, j = (e + 1) % 3;
      const double t = segment_param(*P[i], *P[j]);
      const double d = ((1.0 - t) * *P[i] + t * *P[j]).squaredNorm();
      if (d < best_d) {
        best_d = d;
        best = {0.0, 0.0, 0.0};
        best[static_cast<std::size_t>(i)] = 1.0 - t;
        best[static_cast<std::size_t>(j)] = t;
      }
    }
    return best;
  }
  const double v = vb / sum, w = vc / sum;
  return {1.0 - v - w, v, w};
}

// Replace s by the smallest sub-simplex containing the point closest to the origin; returns that
// point, or sets `inside` when the origin lies inside a (non-degenerate) tetrahedron.
Vec3 reduce(Simplex& s, bool& inside) noexcept {
  inside = false;
  switch (s.n) {
    case 1:
      s.lambda[0] = 1.0;
      return s.w[0];
    case 2: {
      const double t = segment_param(s.w[0], s.w[1]);
      if (t <= 0.0) keep(s, {0}, {1.0});
      else if (t >= 1.0) keep(s, {1}, {1.0});
      else keep(s, {0, 1}, {1.0 - t, t});
      break;
    }
    case 3: {
      const auto l = triangle_weights(s.w[0], s.w[1], s.w[2]);
      Simplex t = s;
      t.n = 0;
      for (int i = 0; i < 3; ++i) {
        if (l[static_cast<std::size_t>(i)] > 0.0) {
          t.w[static_cast<std::size_t>(t.n)] = s.w[static_cast<std::size_t>(i)];
          t.a[static_cast<std::size_t>(t.n)] = s.a[static_cast<std::size_t>(i)];
          t.b[static_cast<std::size_t>(t.n)] = s.b[static_cast<std::size_t>(i)];
          t.lambda[static_cast<std::size_t>(t.n)] = l[static_cast<std::size_t>(i)];
          ++t.n;
        }
      }
      s = t;
      break;
    }
    case 4: {
      // Faces (i, j, k) with the opposite vertex o. The origin is outside a face when it lies on
      // the other side of the face plane than o.
      static constexpr int kFaces[4][4] = {{0, 1, 2, 3}, {0, 3, 1, 2}, {0, 2, 3, 1}, {1, 3, 2, 0}};
      const double vol = (s.w[1] - s.w[0]).dot((s.w[2] - s.w[0]).cross(s.w[3] - s.w[0]));
      const double scale = std::max({(s.w[1] - s.w[0]).norm(), (s.w[2] - s.w[0]).norm(),
                                     (s.w[3] - s.w[0]).norm(), kTinyLength});
      const bool degenerate = std::abs(vol) <= 1e-12 * scale * scale * scale;
      double best = std::numeric_limits<double>::infinity();
      Simplex best_s;
      bool any_outside = false;
      for (const auto& f : kFaces) {
        const Vec3& A = s.w[static_cast<std::size_t>(f[0])];
        const Vec3& B = s.w[static_cast<std::size_t>(f[1])];
        const Vec3& C = s.w[static_cast<std::size_t>(f[2])];
        const Vec3& O = s.w[static_cast<std::size_t>(f[3])];
        const Vec3 nrm = (B - A).cross(C - A);
        const double side_origin = -nrm.dot(A);
        const double side_opposite = nrm.dot(O - A);
        const bool outside = degenerate || side_origin * side_opposite < 0.0 || side_origin == 0.0;
        if (!outside) continue;
        any_outside = true;
        Simplex t;
        for (int k = 0; k < 3; ++k) {
          t.w[static_cast<std::size_t>(k)] = s.w[static_cast<std::size_t>(f[k])];
          t.a[static_cast<std::size_t>(k)] = s.a[static_cast<std::size_t>(f[k])];
          t.b[static_cast<std::size_t>(k)] = s.b[static_cast<std::size_t>(f[k])];
        }
        t.n = 3;
        bool dummy = false;
        const Vec3 v = reduce(t, dummy);
        const double d = v.squaredNorm();
        if (d < best) {
          best = d;
          best_s = t;
        }
      }
      if (!any_outside) {
        inside = true;
        return Vec3::Zero();
      }
      s = best_s;
      break;
    }
    default:
      break;
  }
  Vec3 v = Vec3::Zero();
  for (int i = 0; i < s.n; ++i) v += s.lambda[static_cast<std::size_t>(i)] * s.w[static_cast<std::size_t>(i)];
  return v;
}

template <class SA, class SB>
GjkResult gjk(const SA& A, const SB& B, const Vec3& initial_direction) noexcept {
  constexpr int kMaxIterations = 128;
  constexpr double kRelativeGap = 1e-13;
  GjkResult out;
  Simplex s;
  Vec3 d = initial_direction.squaredNorm() > 0.0 ? initial_direction : Vec3(Vec3::UnitX());
  s.a[0] = A.support(-d);
  s.b[0] = B.support(d);
  s.w[0] = s.a[0] - s.b[0];
  s.lambda[0] = 1.0;
  s.n = 1;
  Vec3 v = s.w[0];
  double vv = v.squaredNorm();
  const double tiny2 = kTinyLength * kTinyLength;
  int it = 0;
  for (; it < kMaxIterations; ++it) {
    if (vv <= tiny2) {
      out.intersecting = true;
      break;
    }
    const Vec3 a = A.support(-v);
    const Vec3 b = B.support(v);
    const Vec3 w = a - b;
    if (vv - v.dot(w) <= kRelativeGap * vv) break;
    bool repeated = false;
    for (int i = 0; i < s.n; ++i) repeated = repeated || (s.w[static_cast<std::size_t>(i)] - w).squaredNorm() <= tiny2;
    if (repeated) break;
    Simplex next = s;
    next.w[static_cast<std::size_t>(next.n)] = w;
    next.a[static_cast<std::size_t>(next.n)] = a;
    next.b[static_cast<std::size_t>(next.n)] = b;
    ++next.n;
    bool inside = false;
    const Vec3 nv = reduce(next, inside);
    if (inside) {
      out.intersecting = true;
      s = next;
      break;
    }
    const double nvv = nv.squaredNorm();
    if (nvv >= vv) break;  // no progress: rounding floor reached, keep the previous simplex
    s = next;
    v = nv;
    vv = nvv;
  }
  out.iterations = it;
  if (it == kMaxIterations) out.converged = false;
  if (out.intersecting) return out;
  out.point_a.setZero();
  out.point_b.setZero();
  for (int i = 0; i < s.n; ++i) {
    out.point_a += s.lambda[static_cast<std::size_t>(i)] * s.a[static_cast<std::size_t>(i)];
    out.point_b += s.lambda[static_cast<std::size_t>(i)] * s.b[static_cast<std::size_t>(i)];
  }
  out.distance = std::sqrt(vv);
  return out;
}

// ------------------------------------------------------------------------------------------------
// Exact penetration of a segment (p0, p1) into a hull by the separating-axis theorem. The
// Minkowski difference hull − segment is a polytope whose facet normals are the hull's facet
// normals and ±(segment direction × hull edge directions), so the least overlap over these
// candidate axes is the exact penetration depth. Returns the axis n (the direction to move the
// segment), the depth δ ≥ 0 and a segment point s with s + δ n on the hull's boundary.
// ------------------------------------------------------------------------------------------------

struct Penetration {
  Vec3 normal = Vec3::UnitZ();
  double depth = 0.0;
  Vec3 point_on_b = Vec3::Zero();  // on the moving shape's core (segment)
  Vec3 point_on_a = Vec3::Zero();  // point_on_b + depth·normal, on the hull boundary
};

template <class Hull>
Penetration segment_penetration(const Hull& hull, const Vec3& p0, const Vec3& p1) noexcept {
  Penetration best;
  best.depth = std::numeric_limits<double>::infinity();
  const Vec3 u = p1 - p0;
  auto consider = [&](const Vec3& n, double hull_max) {
    const double overlap = hull_max - std::min(n.dot(p0), n.dot(p1));
    if (overlap < best.depth) {
      best.depth = overlap;
      best.normal = n;
    }
  };
  for (int i = 0; i < hull.num_faces(); ++i) {
    const HalfSpace f = hull.face(i);
    consider(f.normal, f.offset);
  }
  const double ulen = u.norm();
  if (ulen > kTinyLength) {
    for (int i = 0; i < hull.num_edge_directions(); ++i) {
      Vec3 c = u.cross(hull.edge_direction(i));
      const double cn = c.norm();
      if (cn <= 1e-9 * ulen) continue;  // edge parallel to the segment: covered by facet normals
      c /= cn;
      consider(c, hull.support_value(c));
      consider(-c, hull.support_value(-c));
    }
  }
  best.depth = std::max(best.depth, 0.0);
  // Witness: the sub-segment of points s with s + δ n inside the hull (clip against every facet);
  // its middle. Non-empty in exact arithmetic; rounding can make it empty by ~1e-15, in which case
  // the nearest parameter is used.
  const Vec3 shift = best.depth * best.normal;
  double lo = 0.0, hi = 1.0;
  for (int i = 0; i < hull.num_faces(); ++i) {
    const HalfSpace f = hull.face(i);
    const double g0 = f.normal.dot(p0 + shift) - f.offset;  // ≤ 0 inside
    const double gu = f.normal.dot(u);
    if (std::abs(gu) <= 1e-15) {
      continue;  // parallel: either always inside or the slack is ~rounding
    }
    const double t = -g0 / gu;
    if (gu > 0.0) hi = std::min(hi, t);
    else lo = std::max(lo, t);
  }
  const double t = lo <= hi ? 0.5 * (lo + hi) : std::clamp(0.5 * (lo + hi), 0.0, 1.0);
  best.point_on_b = p0 + t * u;
  best.point_on_a = best.point_on_b + shift;
  return best;
}

// Hull (A) versus capsule/sphere core segment (B) with radius r: GJK, then SAT when touching.
template <class Hull>
DistanceResult hull_segment(const Hull& hull, const Vec3& p0, const Vec3& p1, double r) noexcept {
  const SegmentSupport seg{p0, p1};
  const GjkResult g = gjk(hull, seg, hull.center() - 0.5 * (p0 + p1));
  DistanceResult res;
  res.iterations = static_cast<std::uint16_t>(g.iterations);
  if (!g.intersecting && g.distance > kTinyLength) {
    res.normal = (g.point_b - g.point_a) / g.distance;
    res.distance = g.distance - r;
    res.point_a = g.point_a;
    res.point_b = g.point_b - r * res.normal;
    res.status = g.converged ? QueryStatus::kOk : QueryStatus::kApproximate;
    return res;
  }
  const Penetration p = segment_penetration(hull, p0, p1);
  res.normal = p.normal;
  res.distance = -(p.depth + r);
  res.point_a = p.point_on_a;
  res.point_b = p.point_on_b - r * p.normal;
  res.status = QueryStatus::kOk;
  return res;
}

// Exact segment–box distance in the box frame: f(t) = Σ_i max(0, |x_i(t)| − h_i)² is a convex
// piecewise quadratic on t ∈ [0, 1] with breakpoints where a coordinate crosses ±h_i. Each piece
// is minimised in closed form; the middle of the (interval) set of minimisers is returned so that
// witnesses of a segment parallel to a face stay in the middle of the overlap.
double segment_box_parameter(const Vec3& p0, const Vec3& u, const Vec3& h) noexcept {
  std::array<double, 8> bp{};
  int nb = 0;
  bp[static_cast<std::size_t>(nb++)] = 0.0;
  for (int i = 0; i < 3; ++i) {
    if (u[i] == 0.0) continue;
    for (double s : {-h[i], h[i]}) {
      const double t = (s - p0[i]) / u[i];
      if (t > 0.0 && t < 1.0) bp[static_cast<std::size_t>(nb++)] = t;
    }
  }
  bp[static_cast<std::size_t>(nb++)] = 1.0;
  for (int i = 2; i < nb - 1; ++i) {  // insertion sort of the ≤ 6 interior breakpoints
    const double x = bp[static_cast<std::size_t>(i)];
    int j = i - 1;
    for (; j >= 1 && bp[static_cast<std::size_t>(j)] > x; --j) bp[static_cast<std::size_t>(j + 1)] = bp[static_cast<std::size_t>(j)];
    bp[static_cast<std::size_t>(j + 1)] = x;
  }
  auto f = [&](double t) {
    double sum = 0.0;
    for (int i = 0; i < 3; ++i) {
      const double x = p0[i] + t * u[i];
      const double e = std::max(0.0, std::abs(x) - h[i]);
      sum += e * e;
    }
    return sum;
  };
  std::array<double, 16> cand_t{};
  std::array<double, 16> cand_f{};
  int nc = 0;
  for (int k = 0; k + 1 < nb; ++k) {
    const double lo = bp[static_cast<std::size_t>(k)], hi = bp[static_cast<std::size_t>(k + 1)];
    const double tm = 0.5 * (lo + hi);
    double A = 0.0, B = 0.0;
    for (int i = 0; i < 3; ++i) {
      const double x = p0[i] + tm * u[i];
      double c = 0.0;
      if (x > h[i]) c = p0[i] - h[i];
      else if (x < -h[i]) c = p0[i] + h[i];
      else continue;
      A += u[i] * u[i];
      B += c * u[i];
    }
    if (A > 0.0) {
      const double t = std::clamp(-B / A, lo, hi);
      cand_t[static_cast<std::size_t>(nc)] = t;
      cand_f[static_cast<std::size_t>(nc++)] = f(t);
    } else {  // constant on this piece
      cand_t[static_cast<std::size_t>(nc)] = lo;
      cand_f[static_cast<std::size_t>(nc++)] = f(lo);
      cand_t[static_cast<std::size_t>(nc)] = hi;
      cand_f[static_cast<std::size_t>(nc++)] = f(hi);
    }
  }
  double fmin = std::numeric_limits<double>::infinity();
  for (int k = 0; k < nc; ++k) fmin = std::min(fmin, cand_f[static_cast<std::size_t>(k)]);
  const double tol = 1e-12 * fmin + 1e-300;
  double tlo = 1.0, thi = 0.0;
  for (int k = 0; k < nc; ++k) {
    if (cand_f[static_cast<std::size_t>(k)] <= fmin + tol) {
      tlo = std::min(tlo, cand_t[static_cast<std::size_t>(k)]);
      thi = std::max(thi, cand_t[static_cast<std::size_t>(k)]);
    }
  }
  return 0.5 * (tlo + thi);
}

DistanceResult box_segment(const Box& box, const Vec3& a, const Vec3& b, double r) noexcept {
  if (!box_ok(box) || !a.allFinite() || !b.allFinite() || !std::isfinite(r))
    return invalid_result(QueryStatus::kNotFinite);
  if (!detail::valid_radius(r) || (box.half_extents.array() < 0.0).any())
    return invalid_result(QueryStatus::kInvalidShape);
  const Mat3& R = box.rotation;
  const Vec3 p0 = R.transpose() * (a - box.center);
  const Vec3 u = R.transpose() * (b - a);
  const Vec3& h = box.half_extents;
  const double t = segment_box_parameter(p0, u, h);
  const Vec3 p = p0 + t * u;
  const Vec3 q = p.cwiseMax(-h).cwiseMin(h);
  const double dcore = (p - q).norm();
  DistanceResult res;
  if (dcore > kTinyLength) {
    res.normal = R * ((p - q) / dcore);
    res.point_a = box.center + R * q;
    res.point_b = box.center + R * p - r * res.normal;
    res.distance = dcore - r;
    return res;
  }
  const Penetration pen = segment_penetration(BoxHull{box}, a, b);
  res.normal = pen.normal;
  res.distance = -(pen.depth + r);
  res.point_a = pen.point_on_a;
  res.point_b = pen.point_on_b - r * pen.normal;
  return res;
}

// ------------------------------------------------------------------------------------------------
// Hull–hull penetration. Exact SAT (facet normals of both, cross products of all edge-direction
// pairs) when the number of edge pairs is small; otherwise libccd MPR gives a direction, refined by
// the facet normals, and the exact overlap along the best direction is reported (conservative).
// ------------------------------------------------------------------------------------------------

template <class H>
void ccd_support(const void* obj, const ccd_vec3_t* dir, ccd_vec3_t* out) {
  const H& h = *static_cast<const H*>(obj);
  const Vec3 p = h.support(Vec3(dir->v[0], dir->v[1], dir->v[2]));
  out->v[0] = p.x();
  out->v[1] = p.y();
  out->v[2] = p.z();
}

template <class H>
void ccd_center(const void* obj, ccd_vec3_t* out) {
  const H& h = *static_cast<const H*>(obj);
  const Vec3 c = h.center();
  out->v[0] = c.x();
  out->v[1] = c.y();
  out->v[2] = c.z();
}

constexpr int kMaxExactEdgePairs = 256;

template <class HA, class HB>
DistanceResult hull_hull_penetration(const HA& A, const HB& B, int gjk_iterations) noexcept {
  DistanceResult res;
  res.status = QueryStatus::kOk;
  // overlap(n): translation of B along n that separates the projections on n.
  auto overlap = [&](const Vec3& n) { return A.support_value(n) - B.min_value(n); };
  double best = std::numeric_limits<double>::infinity();
  Vec3 best_n = Vec3::UnitZ();
  auto consider = [&](const Vec3& n) {
    const double o = overlap(n);
    if (o < best) {
      best = o;
      best_n = n;
    }
  };
  for (int i = 0; i < A.num_faces(); ++i) consider(A.face(i).normal);
  for (int i = 0; i < B.num_faces(); ++i) consider(-B.face(i).normal);
  const bool exact = A.num_edge_directions() * B.num_edge_directions() <= kMaxExactEdgePairs;
  int iterations = gjk_iterations;
  if (exact) {
    for (int i = 0; i < A.num_edge_directions(); ++i) {
      for (int j = 0; j < B.num_edge_directions(); ++j) {
        Vec3 c = A.edge_direction(i).cross(B.edge_direction(j));
        const double cn = c.norm();
        if (cn <= 1e-9) continue;  // parallel edges: covered by facet normals
        c /= cn;
        consider(c);
        consider(-c);
      }
    }
  } else {
    ccd_t ccd;
    CCD_INIT(&ccd);
    ccd.support1 = ccd_support<HA>;
    ccd.support2 = ccd_support<HB>;
    ccd.center1 = ccd_center<HA>;
    ccd.center2 = ccd_center<HB>;
    ccd.max_iterations = 200;
    ccd.mpr_tolerance = 1e-10 * std::max({A.size(), B.size(), 1e-3});
    ccd_real_t depth = 0.0;
    ccd_vec3_t dir, pos;
    if (ccdMPRPenetration(&A, &B, &ccd, &depth, &dir, &pos) == 0) {
      Vec3 n(dir.v[0], dir.v[1], dir.v[2]);
      const double nn = n.norm();
      if (nn > 0.0 && std::isfinite(nn)) consider(n / nn);
    }
    res.status = QueryStatus::kApproximate;
  }
  best = std::max(best, 0.0);
  // Witnesses from the deepest features: A's support set along n and B's along −n. A single
  // vertex on either side gives the exact pair (vertex–facet contact); two edges give the
  // closest points of the edges (edge–edge contact); otherwise (parallel facets/edges) the means
  // of the two feature sets are used and checked: if they do not lie on the shapes within
  // tolerance the status is kApproximate.
  const double tol = 1e-9 * std::max({A.size(), B.size(), 1e-3});
  const double amax = A.support_value(best_n);
  const double bmin = B.min_value(best_n);
  std::array<Vec3, 8> fa{}, fb{};
  int na = 0, nb = 0;
  Vec3 sum_a = Vec3::Zero(), sum_b = Vec3::Zero();
  int ca = 0, cb = 0;
  for (int i = 0; i < A.num_vertices(); ++i) {
    const Vec3 v = A.vertex(i);
    if (best_n.dot(v) >= amax - tol) {
      if (na < 8) fa[static_cast<std::size_t>(na++)] = v;
      sum_a += v;
      ++ca;
    }
  }
  for (int i = 0; i < B.num_vertices(); ++i) {
    const Vec3 v = B.vertex(i);
    if (best_n.dot(v) <= bmin + tol) {
      if (nb < 8) fb[static_cast<std::size_t>(nb++)] = v;
      sum_b += v;
      ++cb;
    }
  }
  if (ca == 1) {
    res.point_a = fa[0];
    res.point_b = res.point_a - best * best_n;
  } else if (cb == 1) {
    res.point_b = fb[0];
    res.point_a = res.point_b + best * best_n;
  } else if (ca == 2 && cb == 2) {
    const auto st = closest_segment_parameters(fa[0], fa[1], fb[0], fb[1]);
    res.point_a = fa[0] + st[0] * (fa[1] - fa[0]);
    res.point_b = res.point_a - best * best_n;
  } else {
    const Vec3 ma = ca > 0 ? Vec3(sum_a / ca) : A.support(best_n);
    const Vec3 mb = cb > 0 ? Vec3(sum_b / cb) : B.support(-best_n);
    // Middle of the two feature centroids, projected on each supporting plane.
    const Vec3 m = 0.5 * (ma + mb);
    res.point_a = m + (amax - best_n.dot(m)) * best_n;
    res.point_b = res.point_a - best * best_n;
  }
  if (A.max_violation(res.point_a) > tol || B.max_violation(res.point_b) > tol)
    res.status = QueryStatus::kApproximate;
  res.normal = best_n;
  res.distance = -best;
  res.iterations = static_cast<std::uint16_t>(iterations);
  return res;
}

template <class HA, class HB>
DistanceResult hull_hull(const HA& A, const HB& B) noexcept {
  const GjkResult g = gjk(A, B, A.center() - B.center());
  if (!g.intersecting && g.distance > kTinyLength) {
    DistanceResult res;
    res.normal = (g.point_b - g.point_a) / g.distance;
    res.distance = g.distance;
    res.point_a = g.point_a;
    res.point_b = g.point_b;
    res.status = g.converged ? QueryStatus::kOk : QueryStatus::kApproximate;
    res.iterations = static_cast<std::uint16_t>(g.iterations);
    return res;
  }
  return hull_hull_penetration(A, B, g.iterations);
}

bool poly_ok(const ConvexPolytope& p) noexcept { return p.num_vertices() > 0; }
bool poly_finite(const ConvexPolytope& p) noexcept {
  return p.vertex(0).allFinite() && p.centroid().allFinite();
}

}  // namespace

DistanceResult distance(const Box& a, const Sphere& b) noexcept {
  return box_segment(a, b.center, b.center, b.radius);
}

DistanceResult distance(const Box& a, const Capsule& b) noexcept { return box_segment(a, b.a, b.b, b.radius); }

DistanceResult distance(const Box& a, const Box& b) noexcept {
  if (!box_ok(a) || !box_ok(b)) return invalid_result(QueryStatus::kNotFinite);
  if ((a.half_extents.array() < 0.0).any() || (b.half_extents.array() < 0.0).any())
    return invalid_result(QueryStatus::kInvalidShape);
  return hull_hull(BoxHull{a}, BoxHull{b});
}

DistanceResult distance(const ConvexPolytope& a, const Sphere& b) noexcept {
  if (!poly_ok(a)) return invalid_result(QueryStatus::kInvalidShape);
  if (!poly_finite(a) || !b.center.allFinite() || !std::isfinite(b.radius))
    return invalid_result(QueryStatus::kNotFinite);
  if (!detail::valid_radius(b.radius)) return invalid_result(QueryStatus::kInvalidShape);
  return hull_segment(PolyHull{a}, b.center, b.center, b.radius);
}

DistanceResult distance(const ConvexPolytope& a, const Capsule& b) noexcept {
  if (!poly_ok(a)) return invalid_result(QueryStatus::kInvalidShape);
  if (!poly_finite(a) || !b.a.allFinite() || !b.b.allFinite() || !std::isfinite(b.radius))
    return invalid_result(QueryStatus::kNotFinite);
  if (!detail::valid_radius(b.radius)) return invalid_result(QueryStatus::kInvalidShape);
  return hull_segment(PolyHull{a}, b.a, b.b, b.radius);
}

DistanceResult distance(const ConvexPolytope& a, const Box& b) noexcept {
  if (!poly_ok(a)) return invalid_result(QueryStatus::kInvalidShape);
  if (!poly_finite(a) || !box_ok(b)) return invalid_result(QueryStatus::kNotFinite);
  if ((b.half_extents.array() < 0.0).any()) return invalid_result(QueryStatus::kInvalidShape);
  return hull_hull(PolyHull{a}, BoxHull{b});
}

DistanceResult distance(const ConvexPolytope& a, const ConvexPolytope& b) noexcept {
  if (!poly_ok(a) || !poly_ok(b)) return invalid_result(QueryStatus::kInvalidShape);
  if (!poly_finite(a) || !poly_finite(b)) return invalid_result(QueryStatus::kNotFinite);
  return hull_hull(PolyHull{a}, PolyHull{b});
}

DistanceResult distance(ShapeRef a, ShapeRef b) noexcept {
  if (a.shape == nullptr || b.shape == nullptr) return invalid_result(QueryStatus::kInvalidShape);
  auto with_b = [&](const auto& sa) -> DistanceResult {
    switch (b.kind) {
      case ShapeKind::kSphere: return distance(sa, *static_cast<const Sphere*>(b.shape));
      case ShapeKind::kCapsule: return distance(sa, *static_cast<const Capsule*>(b.shape));
      case ShapeKind::kBox: return distance(sa, *static_cast<const Box*>(b.shape));
      case ShapeKind::kPolytope: return distance(sa, *static_cast<const ConvexPolytope*>(b.shape));
      case ShapeKind::kPlane:
        if constexpr (std::is_same_v<std::decay_t<decltype(sa)>, Plane>) {
          return invalid_result(QueryStatus::kInvalidShape);
        } else {
          return distance(sa, *static_cast<const Plane*>(b.shape));
        }
    }
    return invalid_result(QueryStatus::kInvalidShape);
  };
  switch (a.kind) {
    case ShapeKind::kSphere: return with_b(*static_cast<const Sphere*>(a.shape));
    case ShapeKind::kCapsule: return with_b(*static_cast<const Capsule*>(a.shape));
    case ShapeKind::kPlane: return with_b(*static_cast<const Plane*>(a.shape));
    case ShapeKind::kBox: return with_b(*static_cast<const Box*>(a.shape));
    case ShapeKind::kPolytope: return with_b(*static_cast<const ConvexPolytope*>(a.shape));
  }
  return invalid_result(QueryStatus::kInvalidShape);
}

}  // namespace semsafe::geometry
