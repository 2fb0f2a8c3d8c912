// Signed distances, witnesses and normals against FCL (fcl::distance with nearest points) on
// 10 000 seeded random pairs per pair type, plus central finite differences of the distance.
#include <gtest/gtest.h>

#include <cstdio>
#include <functional>
#include <string>

#include "random_shapes.hpp"

namespace semsafe::geometry {
namespace {

using testing::FclShape;
using testing::ShapeGenerator;
using testing::fcl_collide;
using testing::fcl_distance;
using testing::to_fcl;

constexpr int kPairs = 10000;

// Signed residual of "p is on the surface of the shape" (0 on the surface).
double surface_residual(const Sphere& s, const Vec3& p) { return (p - s.center).norm() - s.radius; }
double surface_residual(const Capsule& c, const Vec3& p) {
  const Vec3 ab = c.b - c.a;
  const double t = ab.squaredNorm() > 0 ? std::clamp((p - c.a).dot(ab) / ab.squaredNorm(), 0.0, 1.0) : 0.0;
  return (p - (c.a + t * ab)).norm() - c.radius;
}
double surface_residual(const Box& b, const Vec3& p) {
  const Vec3 y = b.rotation.transpose() * (p - b.center);
  const Vec3 q = y.cwiseAbs() - b.half_extents;
  return q.cwiseMax(0.0).norm() + std::min(q.maxCoeff(), 0.0);
}
double surface_residual(const Plane& pl, const Vec3& p) { return pl.normal.dot(p) - pl.offset; }
double surface_residual(const ConvexPolytope& c, const Vec3& p) { return c.max_face_violation(p); }

template <class S>
S translated(const S& s, const Vec3& d);
template <>
Sphere translated(const Sphere& s, const Vec3& d) { return {s.center + d, s.radius}; }
template <>
Capsule translated(const Capsule& s, const Vec3& d) { return {s.a + d, s.b + d, s.radius}; }
template <>
Box translated(const Box& s, const Vec3& d) { return {s.center + d, s.rotation, s.half_extents}; }
template <>
ConvexPolytope translated(const ConvexPolytope& s, const Vec3& d) { return s.transformed(Mat3::Identity(), d); }

struct Stats {
  int separated = 0, penetrating = 0, approximate = 0, fd_checked = 0;
  double max_err_fcl = 0.0;          // separated: |ours − FCL|
  double max_err_fcl_signed = 0.0;   // penetrating: |ours − FCL signed| (FCL's EPA is approximate)
  double max_witness = 0.0;          // |p_b − p_a − d n|
  double max_surface = 0.0;          // witness off the surfaces
  double max_fd = 0.0;               // |normal − central FD gradient| (B moved)
  double max_fd_a = 0.0;             // |−normal − central FD gradient| (A moved)
  int sign_mismatch = 0;             // penetrating according to us but not to FCL's collide, or vice versa
  int mtd_checked = 0;               // penetrating pairs whose depth was verified by translation
  int mtd_not_separating = 0;        // B moved by (depth + 1e-5)·normal still collides (FCL)
  int mtd_not_minimal = 0;           // B moved by (depth − 1e-5)·m separates for some direction m
};

std::string g_report;

template <class A, class B>
Stats run_pairs(const std::string& name, const std::function<A()>& make_a, const std::function<B()>& make_b,
                bool compare_fcl_distance, bool fd_on_penetration, bool fcl_signed = true) {
  Stats st;
  ShapeGenerator dirs(4242);
  for (int k = 0; k < kPairs; ++k) {
    const A a = make_a();
    const B b = make_b();
    const DistanceResult r = distance(a, b);
    EXPECT_TRUE(r.ok()) << name << " pair " << k;
    EXPECT_NEAR(r.normal.norm(), 1.0, 1e-12) << name << " pair " << k;
    const double wit = (r.point_b - r.point_a - r.distance * r.normal).norm();
    st.max_witness = std::max(st.max_witness, wit);
    EXPECT_LE(wit, 1e-9) << name << " pair " << k;
    const bool approx = r.status == QueryStatus::kApproximate;
    st.approximate += approx ? 1 : 0;
    if (!approx) {
      const double sr = std::max(std::abs(surface_residual(a, r.point_a)), std::abs(surface_residual(b, r.point_b)));
      st.max_surface = std::max(st.max_surface, sr);
      EXPECT_LE(sr, 1e-9) << name << " pair " << k << " d=" << r.distance;
    }
    const FclShape fa = to_fcl(a), fb = to_fcl(b);
    if (r.distance > 1e-9) {
      ++st.separated;
      if (compare_fcl_distance) {
        const auto f = fcl_distance(fa, fb);
        const double err = std::abs(f.distance - r.distance);
        st.max_err_fcl = std::max(st.max_err_fcl, err);
        EXPECT_LE(err, 1e-6) << name << " pair " << k << " ours " << r.distance << " fcl " << f.distance;
      }
      if (r.distance > 1e-6) {
        const bool c = fcl_collide(fa, fb);
        st.sign_mismatch += c ? 1 : 0;
      }
    } else if (r.distance < -1e-9) {
      ++st.penetrating;
      if (r.distance < -1e-6) st.sign_mismatch += fcl_collide(fa, fb) ? 0 : 1;
      // Independent check of the penetration depth with FCL's boolean collide as the judge:
      // translating B by (depth + δ) along the normal must separate, and translating it by
      // (depth − δ) along the normal or any of 16 random directions must not (minimality).
      if (k % 5 == 0 && r.distance < -3e-5) {
        constexpr double delta = 1e-5;
        const double depth = -r.distance;
        ++st.mtd_checked;
        const B out = translated(b, (depth + delta) * r.normal);
        st.mtd_not_separating += fcl_collide(fa, to_fcl(out)) ? 1 : 0;
        if (!approx) {
          bool minimal = !(!fcl_collide(fa, to_fcl(translated(b, (depth - delta) * r.normal))));
          for (int m = 0; m < 16 && minimal; ++m)
            minimal = fcl_collide(fa, to_fcl(translated(b, (depth - delta) * dirs.direction())));
          st.mtd_not_minimal += minimal ? 0 : 1;
        }
      }
      if (compare_fcl_distance && fcl_signed) {
        const double depth = testing::fcl_penetration_depth(fa, fb);
        if (std::isfinite(depth)) st.max_err_fcl_signed = std::max(st.max_err_fcl_signed, std::abs(-depth - r.distance));
      }
    }
    // Central finite differences of the distance when translating B (gradient = normal) and A
    // (gradient = −normal), on every 10th pair.
    if (k % 10 == 0 && (r.distance > 1e-6 || (fd_on_penetration && !approx && r.distance < -1e-6))) {
      constexpr double h = 1e-7;
      Vec3 g_b, g_a;
      for (int i = 0; i < 3; ++i) {
        const Vec3 e = h * Vec3::Unit(i);
        g_b[i] = (distance(a, translated(b, e)).distance - distance(a, translated(b, -e)).distance) / (2 * h);
        g_a[i] = (distance(translated(a, e), b).distance - distance(translated(a, -e), b).distance) / (2 * h);
      }
      ++st.fd_checked;
      st.max_fd = std::max(st.max_fd, (g_b - r.normal).norm());
      st.max_fd_a = std::max(st.max_fd_a, (g_a + r.normal).norm());
      EXPECT_LE((g_b - r.normal).norm(), 1e-5) << name << " pair " << k << " d=" << r.distance;
      EXPECT_LE((g_a + r.normal).norm(), 1e-5) << name << " pair " << k << " d=" << r.distance;
    }
  }
  EXPECT_EQ(st.sign_mismatch, 0) << name;
  EXPECT_EQ(st.mtd_not_separating, 0) << name;
  EXPECT_EQ(st.mtd_not_minimal, 0) << name;
  char line[512];
  std::snprintf(line, sizeof line,
                "%-22s sep %5d pen %5d approx %4d | max|d-fcl| %.2e  max|d+fcl_depth| %.2e | witness %.1e surface %.1e | FD(B) %.1e FD(A) %.1e (n=%d) | depth checks %d, not separating %d, not minimal %d\n",
                name.c_str(), st.separated, st.penetrating, st.approximate, st.max_err_fcl, st.max_err_fcl_signed,
                st.max_witness, st.max_surface, st.max_fd, st.max_fd_a, st.fd_checked, st.mtd_checked,
                st.mtd_not_separating, st.mtd_not_minimal);
  g_report += line;
  std::fputs(line, stdout);
  return st;
}

constexpr double kHalf = 0.5;  // placement cube half-width: ~1/3 of the pairs overlap

TEST(GeometryVsFcl, SphereSphere) {
  ShapeGenerator g(1);
  auto st = run_pairs<Sphere, Sphere>("sphere_sphere", [&] { return g.sphere(kHalf); }, [&] { return g.sphere(kHalf); }, true, true);
  EXPECT_GT(st.separated, 1000);
  EXPECT_GT(st.penetrating, 500);
  EXPECT_LE(st.max_err_fcl_signed, 1e-9);  // FCL has a closed form here
}

TEST(GeometryVsFcl, SphereCapsule) {
  ShapeGenerator g(2);
  auto st = run_pairs<Sphere, Capsule>("sphere_capsule", [&] { return g.sphere(kHalf); }, [&] { return g.capsule(kHalf); }, true, true);
  EXPECT_GT(st.penetrating, 500);
}

TEST(GeometryVsFcl, CapsuleCapsule) {
  ShapeGenerator g(3);
  auto st = run_pairs<Capsule, Capsule>("capsule_capsule", [&] { return g.capsule(kHalf); }, [&] { return g.capsule(kHalf); }, true, true);
  EXPECT_GT(st.penetrating, 500);
}

TEST(GeometryVsFcl, BoxSphere) {
  ShapeGenerator g(4);
  auto st = run_pairs<Box, Sphere>("box_sphere", [&] { return g.box(kHalf); }, [&] { return g.sphere(kHalf); }, true, true);
  EXPECT_GT(st.penetrating, 500);
}

TEST(GeometryVsFcl, BoxCapsule) {
  ShapeGenerator g(5);
  auto st = run_pairs<Box, Capsule>("box_capsule", [&] { return g.box(kHalf); }, [&] { return g.capsule(kHalf); }, true, true);
  EXPECT_GT(st.penetrating, 500);
}

TEST(GeometryVsFcl, BoxBox) {
  ShapeGenerator g(6);
  auto st = run_pairs<Box, Box>("box_box", [&] { return g.box(kHalf); }, [&] { return g.box(kHalf); }, true, true);
  EXPECT_GT(st.penetrating, 500);
}

TEST(GeometryVsFcl, PolytopeSphere) {
  ShapeGenerator g(7);
  auto st = run_pairs<ConvexPolytope, Sphere>("polytope_sphere", [&] { return g.polytope(kHalf); }, [&] { return g.sphere(kHalf); }, true, true);
  EXPECT_GT(st.penetrating, 500);
}

TEST(GeometryVsFcl, PolytopeCapsule) {
  ShapeGenerator g(8);
  auto st = run_pairs<ConvexPolytope, Capsule>("polytope_capsule", [&] { return g.polytope(kHalf); }, [&] { return g.capsule(kHalf); }, true, true);
  EXPECT_GT(st.penetrating, 500);
}

TEST(GeometryVsFcl, PolytopeBox) {
  ShapeGenerator g(9);
  auto st = run_pairs<ConvexPolytope, Box>("polytope_box", [&] { return g.polytope(kHalf); }, [&] { return g.box(kHalf); }, true, true);
  EXPECT_GT(st.penetrating, 500);
}

TEST(GeometryVsFcl, PolytopePolytope) {
  ShapeGenerator g(10);
  auto st = run_pairs<ConvexPolytope, ConvexPolytope>("polytope_polytope", [&] { return g.polytope(kHalf); }, [&] { return g.polytope(kHalf); }, true, true);
  EXPECT_GT(st.penetrating, 500);
}

// Planes: FCL has no distance for half-spaces (only collision), so the distance is checked
// against the support value computed independently, and the sign against FCL's collide.
template <class B>
void plane_pairs(const std::string& name, ShapeGenerator& g, const std::function<B()>& make_b,
                 const std::function<double(const Plane&, const B&)>& reference) {
  double max_err = 0.0;
  int sep = 0, pen = 0, mismatch = 0;
  double max_surface = 0.0, max_fd = 0.0;
  for (int k = 0; k < kPairs; ++k) {
    const Plane p = g.plane();
    const B b = make_b();
    const DistanceResult r = distance(p, b);
    ASSERT_TRUE(r.ok());
    max_err = std::max(max_err, std::abs(r.distance - reference(p, b)));
    EXPECT_LE((r.point_b - r.point_a - r.distance * r.normal).norm(), 1e-12);
    max_surface = std::max({max_surface, std::abs(surface_residual(p, r.point_a)), std::abs(surface_residual(b, r.point_b))});
    (r.distance > 0 ? sep : pen)++;
    if (std::abs(r.distance) > 1e-6) mismatch += (r.distance < 0) != fcl_collide(to_fcl(p), to_fcl(b));
    const DistanceResult rs = distance(b, p);  // swapped order
    EXPECT_EQ(rs.distance, r.distance);
    EXPECT_EQ(rs.normal, -r.normal);
    if (k % 10 == 0) {
      constexpr double h = 1e-7;
      Vec3 gb;
      for (int i = 0; i < 3; ++i) {
        const Vec3 e = h * Vec3::Unit(i);
        gb[i] = (distance(p, translated(b, e)).distance - distance(p, translated(b, -e)).distance) / (2 * h);
      }
      max_fd = std::max(max_fd, (gb - r.normal).norm());
    }
  }
  EXPECT_LE(max_err, 1e-12) << name;
  EXPECT_LE(max_surface, 1e-9) << name;
  EXPECT_LE(max_fd, 1e-6) << name;
  EXPECT_EQ(mismatch, 0) << name;
  EXPECT_GT(sep, 1000);
  EXPECT_GT(pen, 1000);
  char line[256];
  std::snprintf(line, sizeof line, "%-22s sep %5d pen %5d | max|d-ref| %.2e surface %.1e FD %.1e, FCL collide sign mismatches %d\n",
                name.c_str(), sep, pen, max_err, max_surface, max_fd, mismatch);
  g_report += line;
  std::fputs(line, stdout);
}

TEST(GeometryVsFcl, Planes) {
  ShapeGenerator g(11);
  plane_pairs<Sphere>("plane_sphere", g, [&] { return g.sphere(kHalf); },
                      [](const Plane& p, const Sphere& s) { return p.normal.dot(s.center) - p.offset - s.radius; });
  plane_pairs<Capsule>("plane_capsule", g, [&] { return g.capsule(kHalf); }, [](const Plane& p, const Capsule& c) {
    return std::min(p.normal.dot(c.a), p.normal.dot(c.b)) - p.offset - c.radius;
  });
  plane_pairs<Box>("plane_box", g, [&] { return g.box(kHalf); }, [](const Plane& p, const Box& b) {
    double m = 1e300;
    for (int i = 0; i < 8; ++i) {
      Vec3 y((i & 1) ? 1 : -1, (i & 2) ? 1 : -1, (i & 4) ? 1 : -1);
      m = std::min(m, p.normal.dot(b.center + b.rotation * y.cwiseProduct(b.half_extents)));
    }
    return m - p.offset;
  });
  plane_pairs<ConvexPolytope>("plane_polytope", g, [&] { return g.polytope(kHalf); }, [](const Plane& p, const ConvexPolytope& c) {
    double m = 1e300;
    for (int i = 0; i < c.num_vertices(); ++i) m = std::min(m, p.normal.dot(c.vertex(i)));
    return m - p.offset;
  });
}

class ReportPrinter : public ::testing::Environment {
 public:
  void TearDown() override { std::printf("\n=== geometry vs FCL summary ===\n%s", g_report.c_str()); }
};
const auto* const kPrinter = ::testing::AddGlobalTestEnvironment(new ReportPrinter);

}  // namespace
}  // namespace semsafe::geometry
