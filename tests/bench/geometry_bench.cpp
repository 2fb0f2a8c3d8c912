// Distance queries: semsafe::geometry versus FCL (fcl::distance, nearest points on) on the same
// seeded random pairs, in one run. `geometry/<pair>` and `fcl/<pair>` use separated pairs (plain
// distance); `.../penetrating` uses overlapping pairs (FCL with enable_signed_distance).
// One query per iteration, cycling through 512 prepared pairs. Ratios: divide the fcl/ time by the
// geometry/ time of the same name (see src/geometry/README.md for recorded figures).
#include <benchmark/benchmark.h>

#include <functional>
#include <string>
#include <vector>

#include "random_shapes.hpp"

namespace {

using namespace semsafe::geometry;
using semsafe::geometry::testing::FclShape;
using semsafe::geometry::testing::ShapeGenerator;
using semsafe::geometry::testing::to_fcl;

constexpr std::size_t kPairsPerSet = 512;

template <class A, class B>
struct PairSet {
  std::vector<A> a;
  std::vector<B> b;
  std::vector<FclShape> fa, fb;
};

template <class A, class B>
PairSet<A, B> make_pairs(std::uint64_t seed, const std::function<A(ShapeGenerator&)>& ga,
                         const std::function<B(ShapeGenerator&)>& gb, bool penetrating) {
  ShapeGenerator g(seed);
  PairSet<A, B> s;
  while (s.a.size() < kPairsPerSet) {
    A a = ga(g);
    B b = gb(g);
    const double d = distance(a, b).distance;
    if (penetrating ? d < -1e-4 : d > 1e-4) {
      s.fa.push_back(to_fcl(a));
      s.fb.push_back(to_fcl(b));
      s.a.push_back(std::move(a));
      s.b.push_back(std::move(b));
    }
  }
  return s;
}

template <class A, class B>
void register_pair(const std::string& name, std::uint64_t seed, const std::function<A(ShapeGenerator&)>& ga,
                   const std::function<B(ShapeGenerator&)>& gb, bool with_penetration = true) {
  for (bool pen : {false, true}) {
    if (pen && !with_penetration) continue;
    auto set = std::make_shared<PairSet<A, B>>(make_pairs<A, B>(seed, ga, gb, pen));
    const std::string suffix = pen ? "/penetrating" : "";
    benchmark::RegisterBenchmark(("geometry/" + name + suffix).c_str(), [set](benchmark::State& st) {
      std::size_t i = 0;
      for (auto _ : st) {
        const DistanceResult r = distance(set->a[i], set->b[i]);
        benchmark::DoNotOptimize(r);
        i = (i + 1) % kPairsPerSet;
      }
    });
    benchmark::RegisterBenchmark(("fcl/" + name + suffix).c_str(), [set, pen](benchmark::State& st) {
      fcl::DistanceRequestd req;
      req.enable_nearest_points = true;
      req.enable_signed_distance = pen;
      std::size_t i = 0;
      for (auto _ : st) {
        fcl::DistanceResultd res;
        fcl::distance(set->fa[i].geom.get(), set->fa[i].tf, set->fb[i].geom.get(), set->fb[i].tf, req, res);
        benchmark::DoNotOptimize(res.min_distance);
        i = (i + 1) % kPairsPerSet;
      }
    });
  }
}

// Ours only: plane pairs (FCL has no distance for half-spaces) and the polytope transform.
void register_extras() {
  auto caps = std::make_shared<std::vector<Capsule>>();
  auto planes = std::make_shared<std::vector<Plane>>();
  ShapeGenerator g(99);
  for (std::size_t i = 0; i < kPairsPerSet; ++i) {
    caps->push_back(g.capsule(0.5));
    planes->push_back(g.plane());
  }
  benchmark::RegisterBenchmark("geometry/plane_capsule", [caps, planes](benchmark::State& st) {
    std::size_t i = 0;
    for (auto _ : st) {
      benchmark::DoNotOptimize(distance((*planes)[i], (*caps)[i]));
      i = (i + 1) % kPairsPerSet;
    }
  });
  auto poly = std::make_shared<ConvexPolytope>(g.polytope(0.5));
  const Mat3 R = g.rotation();
  const Vec3 t = g.point();
  benchmark::RegisterBenchmark("geometry/polytope_transform", [poly, R, t](benchmark::State& st) {
    for (auto _ : st) benchmark::DoNotOptimize(poly->transformed(R, t));
  });
}

}  // namespace

int main(int argc, char** argv) {
  using G = ShapeGenerator;
  register_pair<Sphere, Sphere>("sphere_sphere", 1, [](G& g) { return g.sphere(0.5); }, [](G& g) { return g.sphere(0.5); });
  register_pair<Sphere, Capsule>("sphere_capsule", 2, [](G& g) { return g.sphere(0.5); }, [](G& g) { return g.capsule(0.5, false); });
  register_pair<Capsule, Capsule>("capsule_capsule", 3, [](G& g) { return g.capsule(0.5, false); }, [](G& g) { return g.capsule(0.5, false); });
  register_pair<Box, Sphere>("box_sphere", 4, [](G& g) { return g.box(0.5); }, [](G& g) { return g.sphere(0.5); });
  register_pair<Box, Capsule>("box_capsule", 5, [](G& g) { return g.box(0.5); }, [](G& g) { return g.capsule(0.5, false); });
  register_pair<Box, Box>("box_box", 6, [](G& g) { return g.box(0.5); }, [](G& g) { return g.box(0.5); });
  register_pair<ConvexPolytope, Sphere>("polytope_sphere", 7, [](G& g) { return g.polytope(0.5); }, [](G& g) { return g.sphere(0.5); });
  register_pair<ConvexPolytope, Capsule>("polytope_capsule", 8, [](G& g) { return g.polytope(0.5); }, [](G& g) { return g.capsule(0.5, false); });
  register_pair<ConvexPolytope, Box>("polytope_box", 9, [](G& g) { return g.polytope(0.5); }, [](G& g) { return g.box(0.5); });
  register_pair<ConvexPolytope, ConvexPolytope>("polytope_polytope", 10, [](G& g) { return g.polytope(0.5); }, [](G& g) { return g.polytope(0.5); });
  register_extras();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
