// Conservative bounding capsules/spheres and the STL reader.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstring>
#include <fstream>

#include "random_shapes.hpp"
#include "semsafe/error.hpp"
#include "semsafe/geometry.hpp"

namespace semsafe::geometry {
namespace {

using testing::ShapeGenerator;

double segment_distance(const Capsule& c, const Vec3& p) {
  const Vec3 ab = c.b - c.a;
  const double t = ab.squaredNorm() > 0 ? std::clamp((p - c.a).dot(ab) / ab.squaredNorm(), 0.0, 1.0) : 0.0;
  return (p - (c.a + t * ab)).norm();
}

double volume(const Capsule& c) {
  return M_PI * c.radius * c.radius * (c.b - c.a).norm() + 4.0 / 3.0 * M_PI * std::pow(c.radius, 3);
}

std::vector<Vec3> box_mesh(const Vec3& h, const Mat3& R, const Vec3& c, int subdiv) {
  // Surface grid of an oriented box (what a tessellated link mesh looks like).
  std::vector<Vec3> v;
  for (int i = 0; i <= subdiv; ++i)
    for (int j = 0; j <= subdiv; ++j)
      for (int k = 0; k <= subdiv; ++k) {
        if (i != 0 && i != subdiv && j != 0 && j != subdiv && k != 0 && k != subdiv) continue;
        const Vec3 y(-h.x() + 2 * h.x() * i / subdiv, -h.y() + 2 * h.y() * j / subdiv, -h.z() + 2 * h.z() * k / subdiv);
        v.push_back(c + R * y);
      }
  return v;
}

TEST(FitCapsule, ContainsRandomPointClouds) {
  ShapeGenerator g(31);
  for (int trial = 0; trial < 200; ++trial) {
    const Mat3 R = g.rotation();
    const Vec3 axes(g.uniform(0.01, 0.5), g.uniform(0.01, 0.5), g.uniform(0.01, 0.5));
    const Vec3 c = g.point();
    const int n = static_cast<int>(g.uniform(1, 400));
    std::vector<Vec3> pts;
    for (int i = 0; i < n; ++i) pts.push_back(c + R * g.point().cwiseProduct(axes));
    const Capsule cap = fit_capsule(pts, 0.0);
    for (const Vec3& p : pts) EXPECT_LE(segment_distance(cap, p), cap.radius) << "trial " << trial;
    // Not absurdly loose: within the bounding sphere's volume.
    const Sphere s = fit_sphere(pts, 0.0);
    for (const Vec3& p : pts) EXPECT_LE((p - s.center).norm(), s.radius);
    EXPECT_LE(volume(cap), 4.0 / 3.0 * M_PI * std::pow(s.radius, 3) * (1 + 1e-9) + 1e-12);
  }
}

TEST(FitCapsule, BoxMeshIsContainedAndTight) {
  ShapeGenerator g(32);
  const Vec3 h(0.05, 0.05, 0.3);  // a link-like slender box
  const Mat3 R = g.rotation();
  const Vec3 c(0.2, -0.1, 0.5);
  const auto mesh = box_mesh(h, R, c, 6);
  const Capsule cap = fit_capsule(mesh);
  for (const Vec3& p : mesh) EXPECT_LE(segment_distance(cap, p), cap.radius);
  // The whole solid box is inside: its corners are mesh points and the capsule is convex.
  EXPECT_GT(std::abs((cap.b - cap.a).normalized().dot(R.col(2))), 1.0 - 1e-9);  // axis = long box axis
  EXPECT_NEAR(cap.radius, std::hypot(h.x(), h.y()), 1e-6);                      // circumscribed square
}

TEST(FitCapsule, DegenerateInputs) {
  const std::vector<Vec3> one = {Vec3(1, 2, 3)};
  const Capsule c = fit_capsule(one, 1e-3);
  EXPECT_EQ(c.a, c.b);
  EXPECT_NEAR(c.radius, 1e-3, 1e-12);
  const std::vector<Vec3> seg = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0.5, 0, 0)};
  const Capsule cs = fit_capsule(seg, 0.0);
  EXPECT_NEAR(cs.radius, 0.0, 1e-9);
  EXPECT_NEAR((cs.b - cs.a).norm(), 1.0, 1e-9);
  EXPECT_THROW(fit_capsule(std::vector<Vec3>{}), Error);
  EXPECT_THROW(fit_capsule(std::vector<Vec3>{Vec3(0, 0, std::nan(""))}), Error);
}

TEST(ReadStl, BinaryAndAsciiGiveTheSameVertices) {
  const auto mesh = box_mesh(Vec3(1, 2, 3), Mat3::Identity(), Vec3::Zero(), 1);  // 8 corners
  ASSERT_EQ(mesh.size(), 8u);
  // Two triangles per face, 12 triangles, from the 8 corners (index bits = sign of x, y, z).
  const int tris[12][3] = {{0, 1, 3}, {0, 3, 2}, {4, 6, 7}, {4, 7, 5}, {0, 4, 5}, {0, 5, 1},
                           {2, 3, 7}, {2, 7, 6}, {0, 2, 6}, {0, 6, 4}, {1, 5, 7}, {1, 7, 3}};
  auto corner = [](int i) { return Vec3((i & 4) ? 1 : -1, (i & 2) ? 2 : -2, (i & 1) ? 3 : -3); };
  const std::string dir = ::testing::TempDir();
  const std::string bin = dir + "/semsafe_box.stl", ascii = dir + "/semsafe_box_ascii.stl";
  {
    std::ofstream f(bin, std::ios::binary);
    char header[80] = {};
    std::memcpy(header, "binary box", 10);
    f.write(header, 80);
    const std::uint32_t n = 12;
    f.write(reinterpret_cast<const char*>(&n), 4);
    for (const auto& t : tris) {
      float data[12] = {};
      for (int k = 0; k < 3; ++k)
        for (int d = 0; d < 3; ++d) data[3 + 3 * k + d] = static_cast<float>(corner(t[k])[d]);
      f.write(reinterpret_cast<const char*>(data), 48);
      const std::uint16_t attr = 0;
      f.write(reinterpret_cast<const char*>(&attr), 2);
    }
  }
  {
    std::ofstream f(ascii);
    f << "solid box\n";
    for (const auto& t : tris) {
      f << " facet normal 0 0 0\n  outer loop\n";
      for (int k = 0; k < 3; ++k) f << "   vertex " << corner(t[k]).x() << " " << corner(t[k]).y() << " " << corner(t[k]).z() << "\n";
      f << "  endloop\n endfacet\n";
    }
    f << "endsolid box\n";
  }
  const auto vb = read_stl_vertices(bin, 0.5);
  const auto va = read_stl_vertices(ascii, 0.5);
  ASSERT_EQ(vb.size(), 8u);
  ASSERT_EQ(va.size(), 8u);
  for (std::size_t i = 0; i < 8; ++i) EXPECT_LE((va[i] - vb[i]).norm(), 1e-12);
  // The pipeline a new arm uses: mesh → capsule, conservative.
  const Capsule cap = fit_capsule(vb);
  for (const Vec3& p : vb) EXPECT_LE(segment_distance(cap, p), cap.radius);
  // And the mesh → polytope path.
  const auto poly = ConvexPolytope::from_vertices(vb);
  EXPECT_EQ(poly.num_faces(), 6);
  // Errors.
  EXPECT_THROW(read_stl_vertices(dir + "/does_not_exist.stl"), Error);
  {
    std::ofstream f(dir + "/semsafe_bad.stl");
    f << "not an stl";
  }
  try {
    read_stl_vertices(dir + "/semsafe_bad.stl");
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::kParse);
  }
  std::remove(bin.c_str());
  std::remove(ascii.c_str());
}

}  // namespace
}  // namespace semsafe::geometry
