// Compiled scene and SceneBuffer: contents, rejection keeps the current scene, staleness,
// allocation-free reader path, and a writer/reader stress test with torn-read detection.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstring>
#include <thread>

#include "alloc_counter.hpp"
#include "semantics_test_util.hpp"
#include "semsafe/scene_buffer.hpp"

using namespace semsafe;
using namespace semsafe::semantics;
using semsafe::testing::cell_context;
using semsafe::testing::expect_error;
using semsafe::testing::model_path;
using semsafe::testing::shipped_scene;

namespace {

MergedRules merged_for(const Scene& s, bool with_explicit = true) {
  std::vector<SourcedRules> src;
  if (with_explicit)
    src.push_back({RuleSource::kExplicit, "rules_example.json", load_rules_file(model_path("scenes/rules_example.json"), cell_context(), &s)});
  src.push_back({RuleSource::kBuiltIn, "builtin", builtin_rules(s)});
  return merge_rules(src, s);
}

}  // namespace

TEST(CompiledScene, HoldsWhatTheFilterNeeds) {
  const Scene s = shipped_scene("table4_electronics.json");
  const MergedRules m = merged_for(s);
  CompiledScene c(SceneCapacity{16, 64});
  compile_scene(s, m, 12.5, c);
  EXPECT_EQ(c.num_arms, 2);
  EXPECT_EQ(c.num_objects(), 4);
  EXPECT_DOUBLE_EQ(c.stamp_s, 12.5);
  const int cup = s.object_index("starbucks_cup"), funnel = s.object_index("funnel"), laptop = s.object_index("laptop");
  EXPECT_EQ(c.held_object[0], cup);
  EXPECT_EQ(c.held_object[1], funnel);
  EXPECT_EQ(c.held_object[2], -1);
  EXPECT_STREQ(c.objects()[static_cast<std::size_t>(cup)].id.data(), "starbucks_cup");
  EXPECT_EQ(c.objects()[static_cast<std::size_t>(cup)].held_by, 0);
  EXPECT_TRUE(c.objects()[static_cast<std::size_t>(cup)].attributes.has(Attribute::kLiquid));
  // Free object: world frame; AABB of the laptop box.
  const CompiledObject& lap = c.objects()[static_cast<std::size_t>(laptop)];
  EXPECT_EQ(lap.held_by, -1);
  EXPECT_NEAR((lap.aabb_min - Vec3(0.6 - 0.165, 0.3 - 0.115, 0.0)).norm(), 0.0, 1e-12);
  EXPECT_NEAR((lap.aabb_max - Vec3(0.6 + 0.165, 0.3 + 0.115, 0.02)).norm(), 0.0, 1e-12);
  // Held object: TCP frame; world_shape with a TCP pose equals the scene's world polytope.
  Iso3 tcp = Iso3::Identity();
  tcp.linear() = Eigen::AngleAxisd(0.4, Vec3(1, 1, 0).normalized()).toRotationMatrix();
  tcp.translation() = Vec3(0.4, 0.1, 0.5);
  const std::array<Iso3, 2> poses = {tcp, Iso3::Identity()};
  const geometry::ConvexPolytope a = c.world_shape(cup, poses), b = world_polytope(s, cup, poses);
  ASSERT_EQ(a.num_vertices(), b.num_vertices());
  for (int v = 0; v < a.num_vertices(); ++v) EXPECT_NEAR((a.vertex(v) - b.vertex(v)).norm(), 0.0, 1e-12);
  // The cup is held upside-down-flipped in the TCP frame (rpy π about x): its up axis is −z there.
  EXPECT_NEAR((c.objects()[static_cast<std::size_t>(cup)].up_axis - Vec3(0, 0, -1)).norm(), 0.0, 1e-12);
  // Rules: all active merged rules, with indices and names.
  int active = 0;
  for (const MergedRule& r : m.rules) active += r.active ? 1 : 0;
  EXPECT_EQ(c.num_rules(), active);
  bool found = false;
  for (const CompiledRule& r : c.rules()) {
    if (r.type == RuleType::kNotAbove && r.subject.arm == 0 && r.object == laptop) {
      found = true;
      EXPECT_EQ(r.subject.kind, SubjectKind::kHeldObject);
      EXPECT_EQ(r.subject_object, cup);
      EXPECT_DOUBLE_EQ(r.margin_m, 0.08);
      EXPECT_EQ(r.source_mask, (1u << 0) | (1u << 1));
      EXPECT_STREQ(r.name.data(), "not_above(ur5e.held:starbucks_cup, laptop)");
    }
    if (r.type == RuleType::kKeepUpright) {
      EXPECT_EQ(r.object, -1);
    }
    if (r.subject.kind == SubjectKind::kLinks) {
      EXPECT_EQ(__builtin_popcountll(r.subject.links), 4);
    }
  }
  EXPECT_TRUE(found);
  EXPECT_DOUBLE_EQ(c.limits.normal.tcp_speed_mps, 1.5);
  // Capacity is enforced, not grown.
  CompiledScene tiny(SceneCapacity{3, 64});
  expect_error([&] { compile_scene(s, m, 0.0, tiny); }, {"capacity of 3"}, ErrorCode::kCapacity);
  CompiledScene few_rules(SceneCapacity{16, 2});
  expect_error([&] { compile_scene(s, m, 0.0, few_rules); }, {"more than 2 active rules"}, ErrorCode::kCapacity);
  // Merged rules of another scene are refused.
  const Scene other = shipped_scene("table4_fragile.json");
  EXPECT_THROW(compile_scene(other, m, 0.0, c), Error);
}

TEST(SceneBuffer, RejectedSceneNeverReplacesTheCurrentOne) {
  const Scene s = shipped_scene("table4_electronics.json");
  const MergedRules m = merged_for(s);
  SceneBuffer buf(SceneCapacity{8, 64}, 0.5);
  EXPECT_EQ(buf.acquire(), nullptr);
  EXPECT_TRUE(buf.is_stale(0.0));
  EXPECT_EQ(buf.publish(s, m, 100.0), 1u);
  const CompiledScene* cur = buf.acquire();
  ASSERT_NE(cur, nullptr);
  EXPECT_EQ(cur->sequence, 1u);
  // A scene with a NaN pose, and one with too many objects: both rejected, nothing published.
  Scene bad = s;
  bad.objects[0].pose.translation().y() = std::nan("");
  EXPECT_THROW(buf.publish(bad, m, 101.0), Error);
  Scene big = s;
  for (int i = 0; i < 6; ++i) {
    big.objects.push_back(s.objects[0]);
    big.objects.back().id = "extra" + std::to_string(i);
  }
  EXPECT_THROW(buf.publish(big, m, 102.0), Error);
  EXPECT_EQ(buf.published_count(), 1u);
  cur = buf.acquire();
  EXPECT_EQ(cur->sequence, 1u);
  EXPECT_DOUBLE_EQ(cur->stamp_s, 100.0);
  EXPECT_EQ(cur->num_objects(), 4);
  EXPECT_TRUE(std::isfinite(cur->objects()[0].shape.vertex(0).y()));
  // A good one afterwards goes through.
  EXPECT_EQ(buf.publish(s, m, 103.0), 2u);
  EXPECT_EQ(buf.acquire()->sequence, 2u);
}

TEST(SceneBuffer, Staleness) {
  const Scene s = shipped_scene("table4_fragile.json");
  const MergedRules m = merged_for(s, false);
  SceneBuffer buf(SceneCapacity{8, 32}, 0.5);
  EXPECT_TRUE(buf.is_stale(1000.0));  // no scene yet
  EXPECT_TRUE(std::isinf(buf.age_s(1000.0)));
  buf.publish(s, m, 1000.0);
  EXPECT_TRUE(buf.is_stale(1000.1));  // published but not yet acquired by the reader
  buf.acquire();
  EXPECT_FALSE(buf.is_stale(1000.1));
  EXPECT_NEAR(buf.age_s(1000.1), 0.1, 1e-9);
  EXPECT_FALSE(buf.is_stale(1000.5));
  EXPECT_TRUE(buf.is_stale(1000.6));
  buf.set_max_age_s(1.0);  // run-time change
  EXPECT_FALSE(buf.is_stale(1000.6));
  EXPECT_TRUE(buf.is_stale(998.0));  // a stamp far in the future: clock mismatch → stale
  buf.set_max_age_s(-1.0);           // ignored
  EXPECT_DOUBLE_EQ(buf.max_age_s(), 1.0);
  // With the real clock.
  buf.publish(s, m);
  buf.acquire();
  EXPECT_FALSE(buf.is_stale());
  EXPECT_THROW(SceneBuffer(SceneCapacity{}, 0.0), Error);
}

TEST(SceneBuffer, ReaderPathAllocatesNothing) {
  const Scene s = shipped_scene("table4_electronics.json");
  const MergedRules m = merged_for(s);
  SceneBuffer buf(SceneCapacity{8, 64}, 0.5);
  CompiledScene pre(SceneCapacity{8, 64});
  compile_scene(s, m, steady_now_s(), pre);
  buf.publish(pre);
  (void)buf.acquire();
  const std::array<Iso3, 2> tcp = {Iso3::Identity(), Iso3::Identity()};
  const std::array<Vec3, 2> tcp_pos = {Vec3(0.3, 0, 0.3), Vec3(0.9, 0, 0.3)};
  double acc = 0;
  {
    semsafe::testing::AllocationScope scope;
    for (int i = 0; i < 2000; ++i) {
      const CompiledScene* c = buf.acquire();
      if (buf.is_stale()) acc += 1;
      for (int k = 0; k < c->num_objects(); ++k) acc += c->world_shape(k, tcp).centroid().z();
      for (const CompiledRule& r : c->rules()) acc += r.margin_m;
      acc += active_limits(c->limits, false, tcp_pos).arm[0].tcp_speed_mps;
    }
    EXPECT_EQ(scope.allocations(), 0u);
  }
  // The writer's copy path allocates nothing either (preallocated slots).
  {
    semsafe::testing::AllocationScope scope;
    for (int i = 0; i < 50; ++i) buf.publish(pre);
    EXPECT_EQ(scope.allocations(), 0u);
  }
  EXPECT_TRUE(std::isfinite(acc));
}

// A writer publishing as fast as it can, a reader acquiring ≥ 1e6 times and checking that every
// scene it sees is exactly one publication: each object's polytope, each rule's parameters and
// the checksum tag are derived from the sequence number, so any mix of two publications shows up.
TEST(SceneBuffer, ConcurrentStressNoTornScenes) {
  const Scene s = shipped_scene("table4_electronics.json");
  const MergedRules m = merged_for(s);
  constexpr int kObjects = 4, kRules = 8;
  SceneBuffer buf(SceneCapacity{kObjects, kRules}, 10.0);
  const geometry::ConvexPolytope base = s.objects[0].shape;
  std::atomic<bool> stop{false};
  std::atomic<std::uint64_t> publications{0};
  auto value = [](std::uint64_t seq, int k) { return static_cast<double>(seq % 100000) * 1e-3 + k; };
  std::thread writer([&] {
    while (!stop.load(std::memory_order_relaxed)) {
      CompiledScene& w = buf.writer_slot();
      w.clear();
      const std::uint64_t seq = publications.load(std::memory_order_relaxed) + 1;
      for (int k = 0; k < kObjects; ++k) {
        CompiledObject& o = w.add_object();
        o.shape = base.transformed(Mat3::Identity(), Vec3(value(seq, k), 0, 0));
        o.mass_kg = value(seq, k);
      }
      for (int k = 0; k < kRules; ++k) w.add_rule().margin_m = value(seq, k);
      w.user_tag = seq * 0x9E3779B97F4A7C15ull;
      const std::uint64_t got = buf.publish_writer_slot(static_cast<double>(seq));
      EXPECT_EQ(got, seq);
      publications.store(seq, std::memory_order_relaxed);
    }
  });
  std::uint64_t reads = 0, torn = 0, backwards = 0, last = 0, distinct = 0;
  const double c0 = base.centroid().x();
  while (reads < 1000000 || distinct < 1000) {
    const CompiledScene* c = buf.acquire();
    ++reads;
    if (!c) continue;
    const std::uint64_t seq = c->sequence;
    bool ok = c->user_tag == seq * 0x9E3779B97F4A7C15ull && c->stamp_s == static_cast<double>(seq) && c->num_objects() == kObjects &&
              c->num_rules() == kRules;
    for (int k = 0; ok && k < kObjects; ++k) {
      const CompiledObject& o = c->objects()[static_cast<std::size_t>(k)];
      ok = o.mass_kg == value(seq, k) && std::abs(o.shape.centroid().x() - c0 - value(seq, k)) < 1e-9 &&
           std::abs(o.shape.vertex(o.shape.num_vertices() - 1).x() - base.vertex(base.num_vertices() - 1).x() - value(seq, k)) < 1e-9;
    }
    for (int k = 0; ok && k < kRules; ++k) ok = c->rules()[static_cast<std::size_t>(k)].margin_m == value(seq, k);
    if (!ok) ++torn;
    if (seq < last) ++backwards;
    if (seq != last) ++distinct;
    last = seq;
    if (reads > 50000000) break;  // safety valve on a starved machine
  }
  stop.store(true);
  writer.join();
  std::printf("[stress] reads %llu, publications %llu, distinct scenes seen %llu, torn %llu, backwards %llu\n",
              static_cast<unsigned long long>(reads), static_cast<unsigned long long>(publications.load()),
              static_cast<unsigned long long>(distinct), static_cast<unsigned long long>(torn), static_cast<unsigned long long>(backwards));
  EXPECT_GE(reads, 1000000u);
  EXPECT_EQ(torn, 0u);
  EXPECT_EQ(backwards, 0u);
  EXPECT_GT(distinct, 100u);
}
