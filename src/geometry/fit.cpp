// Set-up tools: conservative bounding capsules/spheres for link meshes, and an STL vertex reader.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <numbers>
#include <random>
#include <sstream>

#include <Eigen/Eigenvalues>
#include <Eigen/LU>

#include "geometry/detail.hpp"
#include "semsafe/error.hpp"

namespace semsafe::geometry {

namespace {

struct Ball {
  Vec3 c = Vec3::Zero();
  double r = 0.0;
  bool contains(const Vec3& p) const { return (p - c).norm() <= r * (1.0 + 1e-12) + 1e-15; }
};

Ball ball2(const Vec3& a, const Vec3& b) { return {0.5 * (a + b), 0.5 * (a - b).norm()}; }

// Smallest ball with a, b, c on its boundary (their circumcircle); the farthest pair's ball when
// the points are (nearly) collinear.
Ball ball3(const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 u = a - c, v = b - c;
  const Vec3 w = u.cross(v);
  const double w2 = w.squaredNorm();
  if (w2 <= 1e-24 * std::max(u.squaredNorm() * v.squaredNorm(), 1e-300)) {
    Ball best = ball2(a, b);
    for (const Ball& cand : {ball2(a, c), ball2(b, c)})
      if (cand.r > best.r) best = cand;
    return best;
  }
  const Vec3 center = c + (u.squaredNorm() * v - v.squaredNorm() * u).cross(w) / (2.0 * w2);
  return {center, (center - a).norm()};
}

Ball ball4(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  Mat3 m;
  m.row(0) = 2.0 * (b - a).transpose();
  m.row(1) = 2.0 * (c - a).transpose();
  m.row(2) = 2.0 * (d - a).transpose();
  const Vec3 rhs(b.squaredNorm() - a.squaredNorm(), c.squaredNorm() - a.squaredNorm(), d.squaredNorm() - a.squaredNorm());
  const double scale = std::max({(b - a).norm(), (c - a).norm(), (d - a).norm(), 1e-300});
  if (std::abs(m.determinant()) <= 1e-12 * 8.0 * scale * scale * scale) {
    // Coplanar: the largest of the four triangle balls (conservative; containment is re-checked).
    Ball best = ball3(a, b, c);
    for (const Ball& cand : {ball3(a, b, d), ball3(a, c, d), ball3(b, c, d)})
      if (cand.r > best.r) best = cand;
    return best;
  }
  const Vec3 center = m.partialPivLu().solve(rhs);
  return {center, (center - a).norm()};
}

// Minimum enclosing ball (Welzl's randomised incremental algorithm, iterative form, fixed seed so
// the result is reproducible). The radius is finally recomputed as the exact maximum distance.
Ball min_ball(std::vector<Vec3> p) {
  std::mt19937 rng(12345);
  std::shuffle(p.begin(), p.end(), rng);
  Ball b{p[0], 0.0};
  for (std::size_t i = 1; i < p.size(); ++i) {
    if (b.contains(p[i])) continue;
    b = {p[i], 0.0};
    for (std::size_t j = 0; j < i; ++j) {
      if (b.contains(p[j])) continue;
      b = ball2(p[i], p[j]);
      for (std::size_t k = 0; k < j; ++k) {
        if (b.contains(p[k])) continue;
        b = ball3(p[i], p[j], p[k]);
        for (std::size_t l = 0; l < k; ++l) {
          if (b.contains(p[l])) continue;
          b = ball4(p[i], p[j], p[k], p[l]);
        }
      }
    }
  }
  double r = 0.0;
  for (const Vec3& q : p) r = std::max(r, (q - b.c).norm());
  b.r = r;
  return b;
}

void check_points(std::span<const Vec3> points, const char* where) {
  if (points.empty()) throw Error(ErrorCode::kInvalidArgument, std::string(where) + ": empty point set");
  for (std::size_t i = 0; i < points.size(); ++i)
    if (!points[i].allFinite())
      throw Error(ErrorCode::kNotFinite, std::string(where) + ": point " + std::to_string(i) + " is not finite");
}

double extent(std::span<const Vec3> points) {
  Vec3 lo = points[0], hi = points[0];
  for (const Vec3& p : points) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  return (hi - lo).norm();
}

}  // namespace

Sphere fit_sphere(std::span<const Vec3> points, double inflation_m) {
  check_points(points, "fit_sphere");
  if (!(inflation_m >= 0.0) || !std::isfinite(inflation_m))
    throw Error(ErrorCode::kInvalidArgument, "fit_sphere: inflation_m must be finite and ≥ 0");
  const Ball b = min_ball(std::vector<Vec3>(points.begin(), points.end()));
  return {b.c, b.r + inflation_m + 1e-12 * extent(points)};
}

Capsule fit_capsule(std::span<const Vec3> points, double inflation_m) {
  check_points(points, "fit_capsule");
  if (!(inflation_m >= 0.0) || !std::isfinite(inflation_m))
    throw Error(ErrorCode::kInvalidArgument, "fit_capsule: inflation_m must be finite and ≥ 0");
  const double pad = inflation_m + 1e-12 * extent(points);
  const std::size_t n = points.size();
  Vec3 mean = Vec3::Zero();
  for (const Vec3& p : points) mean += p;
  mean /= static_cast<double>(n);
  Mat3 cov = Mat3::Zero();
  for (const Vec3& p : points) cov += (p - mean) * (p - mean).transpose();

  // Candidate axes: principal axes, and the direction of an (approximately) longest chord found by
  // two farthest-point passes.
  std::vector<Vec3> axes;
  const Eigen::SelfAdjointEigenSolver<Mat3> es(cov);
  for (int i = 2; i >= 0; --i) axes.push_back(es.eigenvectors().col(i).normalized());
  {
    std::size_t i0 = 0, i1 = 0;
    for (std::size_t i = 0; i < n; ++i)
      if ((points[i] - points[0]).squaredNorm() > (points[i0] - points[0]).squaredNorm()) i0 = i;
    for (std::size_t i = 0; i < n; ++i)
      if ((points[i] - points[i0]).squaredNorm() > (points[i1] - points[i0]).squaredNorm()) i1 = i;
    const Vec3 chord = points[i1] - points[i0];
    if (chord.norm() > 0.0) axes.push_back(chord.normalized());
  }

  // The minimum enclosing ball (a zero-length capsule) is the first candidate.
  const Ball ball = min_ball(std::vector<Vec3>(points.begin(), points.end()));
  Capsule best{ball.c, ball.c, ball.r};
  double best_volume = 4.0 / 3.0 * std::numbers::pi * ball.r * ball.r * ball.r;
  std::vector<Vec3> projected(n);
  std::vector<double> rho(n), along(n);
  for (const Vec3& u : axes) {
    if (!u.allFinite()) continue;
    for (std::size_t i = 0; i < n; ++i) projected[i] = points[i] - u.dot(points[i]) * u;
    const Ball circle = min_ball(projected);  // coplanar points: the minimum enclosing circle
    const Vec3 c = circle.c - u.dot(circle.c) * u;
    double rmin = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      rho[i] = (projected[i] - c).norm();
      along[i] = u.dot(points[i]);
      rmin = std::max(rmin, rho[i]);
    }
    // A larger radius shortens the segment; volume π r² L + 4/3 π r³ is scanned over a few radii.
    for (double factor : {1.0, 1.02, 1.05, 1.1, 1.2, 1.35, 1.5, 1.75, 2.0, 2.5, 3.0}) {
      const double r = rmin * factor;
      double t_hi = -std::numeric_limits<double>::infinity();
      double t_lo = std::numeric_limits<double>::infinity();
      for (std::size_t i = 0; i < n; ++i) {
        const double s = std::sqrt(std::max(0.0, r * r - rho[i] * rho[i]));
        t_hi = std::max(t_hi, along[i] - s);  // the segment must reach t_i − s_i ...
        t_lo = std::min(t_lo, along[i] + s);  // ... and start before t_i + s_i
      }
      double a, b;
      if (t_hi >= t_lo) {
        a = t_lo;
        b = t_hi;
      } else {
        a = b = 0.5 * (t_lo + t_hi);  // every t in [t_hi, t_lo] contains all points: a sphere
      }
      const double volume = std::numbers::pi * r * r * (b - a) + 4.0 / 3.0 * std::numbers::pi * r * r * r;
      if (volume < best_volume) {
        best_volume = volume;
        best = {c + a * u, c + b * u, r};
      }
    }
  }
  // Exact containment radius for the chosen segment (absorbs rounding in the construction).
  double r = 0.0;
  for (const Vec3& p : points) {
    const Vec3 ab = best.b - best.a;
    const double len2 = ab.squaredNorm();
    const double t = len2 > 0.0 ? detail::clamp01((p - best.a).dot(ab) / len2) : 0.0;
    r = std::max(r, (p - (best.a + t * ab)).norm());
  }
  best.radius = std::max(best.radius, r) + pad;
  return best;
}

std::vector<Vec3> read_stl_vertices(const std::string& path, double scale) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(ErrorCode::kIo, "read_stl_vertices: cannot open '" + path + "'");
  std::string data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) throw Error(ErrorCode::kIo, "read_stl_vertices: cannot read '" + path + "'");
  if (!std::isfinite(scale) || scale <= 0.0)
    throw Error(ErrorCode::kInvalidArgument, "read_stl_vertices: scale must be finite and > 0");
  std::vector<Vec3> v;
  bool binary = false;
  if (data.size() >= 84) {
    std::uint32_t count = 0;
    std::memcpy(&count, data.data() + 80, 4);
    binary = data.size() == 84 + 50ull * count;
  }
  if (binary) {
    std::uint32_t count = 0;
    std::memcpy(&count, data.data() + 80, 4);
    for (std::uint32_t t = 0; t < count; ++t) {
      const char* tri = data.data() + 84 + 50ull * t + 12;  // skip the facet normal
      for (int k = 0; k < 3; ++k) {
        float xyz[3];
        std::memcpy(xyz, tri + 12 * k, 12);
        const Vec3 p(xyz[0], xyz[1], xyz[2]);
        if (!p.allFinite())
          throw Error(ErrorCode::kParse, "read_stl_vertices: '" + path + "' triangle " + std::to_string(t) + " has a non-finite vertex");
        v.push_back(scale * p);
      }
    }
  } else {
    if (data.compare(0, 5, "solid") != 0)
      throw Error(ErrorCode::kParse, "read_stl_vertices: '" + path +
                                         "' is neither binary STL (size does not match the triangle count) nor ASCII STL (no 'solid')");
    std::istringstream is(data);
    std::string tok;
    std::size_t line_vertices = 0;
    while (is >> tok) {
      if (tok != "vertex") continue;
      double x, y, z;
      if (!(is >> x >> y >> z))
        throw Error(ErrorCode::kParse, "read_stl_vertices: '" + path + "' malformed vertex #" + std::to_string(line_vertices));
      const Vec3 p(x, y, z);
      if (!p.allFinite())
        throw Error(ErrorCode::kParse, "read_stl_vertices: '" + path + "' vertex #" + std::to_string(line_vertices) + " is not finite");
      v.push_back(scale * p);
      ++line_vertices;
    }
    if (v.size() % 3 != 0)
      throw Error(ErrorCode::kParse, "read_stl_vertices: '" + path + "' has " + std::to_string(v.size()) + " vertices, not a multiple of 3");
  }
  if (v.empty()) throw Error(ErrorCode::kParse, "read_stl_vertices: '" + path + "' has no triangles");
  std::sort(v.begin(), v.end(), [](const Vec3& a, const Vec3& b) {
    return std::lexicographical_compare(a.data(), a.data() + 3, b.data(), b.data() + 3);
  });
  v.erase(std::unique(v.begin(), v.end(), [](const Vec3& a, const Vec3& b) { return a == b; }), v.end());
  return v;
}

}  // namespace semsafe::geometry
