// Heap allocations of Perceiver::process per frame after warm-up, measured with the allocation
// counter (tests/support/alloc_counter): stages 1–4 (Perceiver::segment: points, fusion,
// self-point removal, table, clustering) allocate nothing; what the per-detection stages 5–6
// (hull, features, classes) allocate is exactly the core's ConvexPolytope::from_half_spaces, one
// per detection (≈ 86 allocations each: its temporary vectors), measured by repeating those
// constructions outside process().
#include <gtest/gtest.h>

#include <cmath>

#include "alloc_counter.hpp"
#include "semsafe/perception/perception.hpp"
#include "paths.hpp"

using namespace semsafe;
using namespace semsafe::perception;

namespace {
const Cell& cell() {
  static const Cell c = Cell::from_json_file(semsafe::testing::model_path("cells/dual_ur.json"));
  return c;
}
}  // namespace

// Allocations of the core's ConvexPolytope::from_half_spaces (temporary vectors of its vertex
// enumeration and hull) on a 14-plane k-DOP as the pipeline builds it (8 side planes about the
// footprint yaw, 4 tilted at 45°, top, bottom) around a box of the given half extents.
std::uint64_t kdop_allocations(const Vec3& h, double yaw) {
  std::vector<geometry::HalfSpace> hs;
  const Vec3 e1(std::cos(yaw), std::sin(yaw), 0), e2(-std::sin(yaw), std::cos(yaw), 0), e3 = Vec3::UnitZ();
  auto support = [&](const Vec3& d) { return std::abs(d.dot(e1)) * h.x() + std::abs(d.dot(e2)) * h.y() + std::abs(d.dot(e3)) * h.z() + 0.02; };
  for (int i = 0; i < 8; ++i) {
    const double a = 2 * M_PI * i / 8;
    const Vec3 d = std::cos(a) * e1 + std::sin(a) * e2;
    hs.push_back({d, support(d)});
  }
  for (int i = 0; i < 4; ++i) {
    const double a = 2 * M_PI * (i + 0.5) / 4;
    const Vec3 d = (std::cos(a) * e1 + std::sin(a) * e2 + e3).normalized();
    hs.push_back({d, support(d)});
  }
  hs.push_back({e3, support(e3)});
  hs.push_back({-e3, support(-e3)});
  semsafe::testing::AllocationScope scope;
  const geometry::ConvexPolytope p = geometry::ConvexPolytope::from_half_spaces(hs);
  const std::uint64_t n = scope.allocations();
  EXPECT_GE(p.num_faces(), 10);
  return n;
}

TEST(PerceptionAlloc, SegmentationIsAllocationFreeAndDetectionsAreBounded) {
  ASSERT_TRUE(semsafe::testing::interposer_active()) << "the allocation counter is not linked in";
  // the peer measurement: what one hull construction of the core allocates (largest of a few
  // shapes: flat laptop, tall cup, rotated block)
  std::uint64_t hull = 0;
  for (const auto& [h, yaw] : {std::pair{Vec3(0.16, 0.11, 0.01), 0.0}, std::pair{Vec3(0.04, 0.04, 0.06), 0.3}, std::pair{Vec3(0.03, 0.05, 0.025), 0.7}})
    hull = std::max(hull, kdop_allocations(h, yaw));
  std::printf("[alloc] ConvexPolytope::from_half_spaces on a 14-plane k-DOP: %llu allocations\n", static_cast<unsigned long long>(hull));
  const semantics::Scene task =
      semantics::load_scene_file(semsafe::testing::model_path("scenes/kitchen_hazards.json"), semantics::SceneLimits::for_cell(cell()));
  const SynthWorld w = world_from_scene(cell(), task, default_joint_states(), 5);
  const SynthWorld clutter = random_clutter_world(cell(), default_joint_states(), 10, 77);
  NoiseParams np;
  // frames: 3 noisy frames of the kitchen scene, then 2 of a different (denser) clutter scene
  std::vector<SyntheticFrame> frames;
  for (int i = 0; i < 3; ++i) frames.push_back(render_frame(cell(), w, default_cameras(), &np, 100 + static_cast<std::uint64_t>(i)));
  for (int i = 0; i < 2; ++i) frames.push_back(render_frame(cell(), clutter, default_cameras(), &np, 200 + static_cast<std::uint64_t>(i)));
  Perceiver per(cell(), default_cameras(), load_classifier(default_classifier_path()), {}, &task);
  // warm-up: one frame of each scene
  per.process(frames[0].views(), w.q);
  per.process(frames[3].views(), clutter.q);

  std::vector<std::vector<CameraView>> views;
  for (const SyntheticFrame& f : frames) views.push_back(f.views());  // (allocates: outside the scopes)
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const auto& q = i < 3 ? w.q : clutter.q;
    std::uint64_t seg_allocs = 0, proc_allocs = 0;
    int clusters = 0;
    {
      semsafe::testing::AllocationScope scope;
      clusters = per.segment(views[i], q);
      seg_allocs = scope.allocations();
    }
    std::size_t dets = 0;
    const std::vector<Detection>* out = nullptr;
    {
      semsafe::testing::AllocationScope scope;
      out = &per.process(views[i], q);
      proc_allocs = scope.allocations();
    }
    dets = out->size();
    // the same hull constructions outside process(): from the faces of each detection's hull
    std::uint64_t hulls = 0;
    for (const Detection& d : *out) {
      std::vector<geometry::HalfSpace> hs;
      for (int f = 0; f < d.hull.num_faces(); ++f) hs.push_back(d.hull.face(f));
      semsafe::testing::AllocationScope scope;
      const geometry::ConvexPolytope p = geometry::ConvexPolytope::from_half_spaces(hs);
      hulls += scope.allocations();
      EXPECT_EQ(p.num_vertices(), d.hull.num_vertices());
    }
    std::printf("[alloc]   hull constructions on the detections' faces: %llu allocations; the rest of process: %lld\n",
                static_cast<unsigned long long>(hulls), static_cast<long long>(proc_allocs) - static_cast<long long>(hulls));
    std::printf("[alloc] frame %zu (%s): segment %llu allocations (%d clusters); process %llu allocations for %zu detections = %.1f per detection\n",
                i, i < 3 ? "kitchen" : "clutter", static_cast<unsigned long long>(seg_allocs), clusters,
                static_cast<unsigned long long>(proc_allocs), dets, dets ? static_cast<double>(proc_allocs) / static_cast<double>(dets) : 0.0);
    EXPECT_EQ(seg_allocs, 0u) << "frame " << i;
    EXPECT_GE(dets, 3u);
    EXPECT_EQ(static_cast<std::size_t>(clusters), dets);
    // what remains is the core's hull construction, one per detection, and nothing else (the
    // detections' pixel lists live in pooled, reserved buffers; features and classes allocate
    // nothing): process − the same constructions outside it = 0
    EXPECT_EQ(proc_allocs, hulls) << "frame " << i;
    EXPECT_GE(hulls, 60 * dets) << "frame " << i;  // the counter does see the hull constructions
    EXPECT_LE(hulls, (hull + 10) * dets) << "frame " << i;
  }
}
