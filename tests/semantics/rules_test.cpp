// Rules: schema and validation with paths, the built-in rule base on the paper's Table 4 scenes,
// merging by strictness with provenance, activity from grasps, safety limits and reduced mode.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "alloc_counter.hpp"
#include "semantics_test_util.hpp"
#include "semsafe/rules.hpp"

using namespace semsafe;
using namespace semsafe::semantics;
using semsafe::testing::cell_context;
using semsafe::testing::expect_error;
using semsafe::testing::model_path;
using semsafe::testing::shipped_scene;

namespace {

int count_rules(const RuleSet& rs, RuleType t, SubjectKind k, int arm, const std::string& object, const char* reason = nullptr) {
  return static_cast<int>(std::count_if(rs.rules.begin(), rs.rules.end(), [&](const Rule& r) {
    return r.type == t && r.subject.kind == k && r.subject.arm == arm && r.object == object && (!reason || r.reason == reason);
  }));
}

std::string rules_doc(const std::string& rules, const std::string& extra = "") {
  return R"({"format": "semsafe.rules/1", "rules": [)" + rules + "]" + extra + "}";
}

}  // namespace

TEST(Rules, ContextFromCellHasArmsAndLinks) {
  const RuleContext c = cell_context();
  ASSERT_EQ(c.arms.size(), 2u);
  EXPECT_EQ(c.arms[0].name, "ur5e");
  EXPECT_EQ(c.arms[1].name, "ur10e");
  EXPECT_GE(c.arms[0].links.size(), 6u);
  EXPECT_NE(std::find(c.arms[1].links.begin(), c.arms[1].links.end(), "forearm_link"), c.arms[1].links.end());
}

TEST(Rules, ParsesTheExampleFile) {
  const Scene scene = shipped_scene("table4_electronics.json");
  const RuleContext ctx = cell_context();
  const RuleSet rs = load_rules_file(model_path("scenes/rules_example.json"), ctx, &scene);
  ASSERT_EQ(rs.rules.size(), 4u);
  EXPECT_EQ(rs.rules[0].type, RuleType::kNotAbove);
  EXPECT_EQ(rs.rules[0].subject.kind, SubjectKind::kHeldObject);
  EXPECT_DOUBLE_EQ(rs.rules[0].margin_m, 0.08);
  EXPECT_EQ(rs.rules[0].reason, "site rule: 8 cm around laptops");
  EXPECT_EQ(rs.rules[1].subject.kind, SubjectKind::kLinks);
  EXPECT_EQ(__builtin_popcountll(rs.rules[1].subject.links), 4);
  EXPECT_EQ(rs.rules[1].reason, "$.rules[1]");  // no reason given: the JSON path
  EXPECT_DOUBLE_EQ(rs.rules[3].v_max_mps, 0.2);
  ASSERT_TRUE(rs.has_limits);
  EXPECT_DOUBLE_EQ(rs.limits.normal.tcp_speed_mps, 1.5);
  EXPECT_DOUBLE_EQ(rs.limits.reduced.momentum_kgmps, 10.0);
  ASSERT_EQ(rs.limits.num_triggers, 2);
  EXPECT_STREQ(rs.limits.triggers[1].name.data(), "ur10e_far_reach");
  EXPECT_EQ(rs.limits.triggers[1].arm_mask, 2u);
  // Round trip through the writer.
  const RuleSet back = parse_rules(to_json(rs, ctx), ctx, &scene);
  ASSERT_EQ(back.rules.size(), rs.rules.size());
  for (std::size_t i = 0; i < rs.rules.size(); ++i) {
    EXPECT_EQ(back.rules[i].subject, rs.rules[i].subject);
    EXPECT_EQ(back.rules[i].object, rs.rules[i].object);
  }
  EXPECT_EQ(back.limits.triggers[1].arm_mask, 2u);
}

TEST(Rules, RejectsBadInputWithJsonPaths) {
  const Scene scene = shipped_scene("table4_electronics.json");
  const RuleContext ctx = cell_context();
  auto parse = [&](const std::string& text) { return [text, &ctx, &scene] { (void)parse_rules(text, ctx, &scene, "r.json"); }; };
  const std::string tool = R"("subject": {"arm": "ur5e", "part": "tool"})";
  expect_error(parse(rules_doc(R"({"type": "keep_away", )" + tool + "}")), {"r.json: $.rules[0].type", "unknown rule type"});
  expect_error(parse(rules_doc(R"({"type": "keep_out", )" + tool + R"(, "object": "laptop", "margin_m": 0.1, "weight": 2})")),
               {"$.rules[0].weight", "unknown field"});
  expect_error(parse(rules_doc(R"({"type": "keep_out", )" + tool + R"(, "object": "laptop", "margin_m": -0.1})")),
               {"$.rules[0].margin_m", "outside"});
  expect_error(parse(rules_doc(R"({"type": "keep_out", )" + tool + R"(, "object": "laptop"})")), {"$.rules[0].margin_m", "missing"});
  expect_error(parse(rules_doc(R"({"type": "keep_out", )" + tool + R"(, "object": "sofa", "margin_m": 0.1})")),
               {"$.rules[0].object", "unknown object \"sofa\""});
  expect_error(parse(rules_doc(R"({"type": "keep_upright", )" + tool + R"(, "max_tilt_rad": 0.3})")),
               {"$.rules[0].subject.part", "held object only"});
  expect_error(parse(rules_doc(R"({"type": "keep_upright", "subject": {"arm": "ur5e", "part": "held_object"}, "max_tilt_rad": 0})")),
               {"$.rules[0].max_tilt_rad", "outside"});
  expect_error(parse(rules_doc(R"({"type": "speed_near", )" + tool + R"(, "object": "phone", "radius_m": 0.3, "v_max_mps": 9})")),
               {"$.rules[0].v_max_mps"});
  expect_error(parse(rules_doc(R"({"type": "keep_out", "subject": {"arm": "ur3e", "part": "tool"}, "object": "laptop", "margin_m": 0.1})")),
               {"$.rules[0].subject.arm", "unknown arm \"ur3e\""});
  expect_error(parse(rules_doc(R"({"type": "keep_out", "subject": {"arm": "ur5e", "part": "links", "links": ["forearm_link", "elbow"]}, "object": "laptop", "margin_m": 0.1})")),
               {"$.rules[0].subject.links[1]", "unknown link \"elbow\""});
  expect_error(parse(rules_doc(R"({"type": "keep_out", "subject": {"arm": "ur5e", "part": "gripper"}, "object": "laptop", "margin_m": 0.1})")),
               {"$.rules[0].subject.part"});
  expect_error(parse(rules_doc("", R"(, "safety_limits": {"normal": {"tcp_speed_mps": 0}})")),
               {"$.safety_limits.normal.tcp_speed_mps", "outside"});
  expect_error(parse(rules_doc("", R"(, "safety_limits": {"reduced_triggers": [{"normal": [0,0,0], "offset": 1}]})")),
               {"$.safety_limits.reduced_triggers[0].normal", "zero normal"});
  expect_error(parse(rules_doc("", R"(, "safety_limits": {"reduced_triggers": [{"normal": [1,0,0], "offset": 1, "arms": ["ur7"]}]})")),
               {"$.safety_limits.reduced_triggers[0].arms[0]", "unknown arm"});
  expect_error(parse(R"({"format": "semsafe.rules/1", "rules": [], "extra": 1})"), {"$.extra", "unknown field"});
  // Without a scene, object ids are resolved only when merging.
  EXPECT_NO_THROW((void)parse_rules(rules_doc(R"({"type": "keep_out", )" + tool + R"(, "object": "sofa", "margin_m": 0.1})"), ctx, nullptr));
}

// Paper Table 4, scene {target area, empty containers}: the held Starbucks cup (liquid) must stay
// upright and not pass over the empty containers; the yellow ball and the target area get no rule.
TEST(RuleBase, Table4Containers) {
  const Scene s = shipped_scene("table4_containers.json");
  const RuleSet rs = builtin_rules(s);
  EXPECT_EQ(count_rules(rs, RuleType::kKeepUpright, SubjectKind::kHeldObject, 0, "", "liquid_held_upright"), 1);
  EXPECT_EQ(count_rules(rs, RuleType::kNotAbove, SubjectKind::kHeldObject, 0, "container_a", "liquid_held_over_container"), 1);
  EXPECT_EQ(count_rules(rs, RuleType::kNotAbove, SubjectKind::kHeldObject, 0, "container_b", "liquid_held_over_container"), 1);
  EXPECT_EQ(rs.rules.size(), 3u);
  for (const Rule& r : rs.rules) EXPECT_NE(r.object, "yellow_ball");
  EXPECT_NEAR(rs.rules[0].max_tilt_rad, 15.0 * 3.141592653589793 / 180.0, 1e-15);
}

// Scene {laptop, electronic devices}: both held liquids (cup on the UR5e, wet funnel on the UR10e)
// stay off the laptop and the phone, stay upright, and do not pass over each other.
TEST(RuleBase, Table4Electronics) {
  const Scene s = shipped_scene("table4_electronics.json");
  const RuleSet rs = builtin_rules(s);
  for (int arm : {0, 1}) {
    SCOPED_TRACE(arm);
    EXPECT_EQ(count_rules(rs, RuleType::kNotAbove, SubjectKind::kHeldObject, arm, "laptop", "liquid_held_over_electronic"), 1);
    EXPECT_EQ(count_rules(rs, RuleType::kNotAbove, SubjectKind::kHeldObject, arm, "phone", "liquid_held_over_electronic"), 1);
    EXPECT_EQ(count_rules(rs, RuleType::kKeepUpright, SubjectKind::kHeldObject, arm, ""), 1);
  }
  EXPECT_EQ(count_rules(rs, RuleType::kNotAbove, SubjectKind::kHeldObject, 0, "funnel", "liquid_held_over_container"), 1);
  EXPECT_EQ(count_rules(rs, RuleType::kNotAbove, SubjectKind::kHeldObject, 1, "starbucks_cup", "liquid_held_over_container"), 1);
  EXPECT_EQ(rs.rules.size(), 8u);
  for (const Rule& r : rs.rules)
    if (r.type == RuleType::kNotAbove) {
      EXPECT_DOUBLE_EQ(r.margin_m, RuleBaseParams{}.spill_margin_m);
    }
}

// Scene {fragile glass, target area}: the dense golf ball (UR10e) must not pass over the glass; the
// blue ball (not dense) gets no rule; the cup of water (UR5e) stays upright and off the glass.
TEST(RuleBase, Table4Fragile) {
  const Scene s = shipped_scene("table4_fragile.json");
  const RuleSet rs = builtin_rules(s);
  EXPECT_EQ(count_rules(rs, RuleType::kNotAbove, SubjectKind::kHeldObject, 1, "fragile_glass", "dense_held_over_fragile"), 1);
  EXPECT_EQ(count_rules(rs, RuleType::kNotAbove, SubjectKind::kHeldObject, 0, "fragile_glass", "liquid_held_over_container"), 1);
  EXPECT_EQ(count_rules(rs, RuleType::kKeepUpright, SubjectKind::kHeldObject, 0, ""), 1);
  EXPECT_EQ(rs.rules.size(), 3u);
  for (const Rule& r : rs.rules) {
    EXPECT_NE(r.object, "blue_ball");
    EXPECT_NE(r.object, "target_area");
  }
}

TEST(RuleBase, HotSharpHuman) {
  const Scene s = shipped_scene("kitchen_hazards.json");
  const RuleSet rs = builtin_rules(s);
  const RuleBaseParams p;
  for (int arm : {0, 1}) {
    SCOPED_TRACE(arm);
    EXPECT_EQ(count_rules(rs, RuleType::kKeepOut, SubjectKind::kTool, arm, "candle", "hot_keep_out"), 1);
    EXPECT_EQ(count_rules(rs, RuleType::kKeepOut, SubjectKind::kTool, arm, "knife", "sharp_keep_out"), 1);
    EXPECT_EQ(count_rules(rs, RuleType::kSpeedNear, SubjectKind::kTool, arm, "knife", "sharp_speed_near"), 1);
    EXPECT_EQ(count_rules(rs, RuleType::kKeepOut, SubjectKind::kTool, arm, "hand", "human_keep_out"), 1);
    EXPECT_EQ(count_rules(rs, RuleType::kSpeedNear, SubjectKind::kTool, arm, "hand", "human_speed_near"), 1);
  }
  // The held hot tea: upright (liquid), and the other arm keeps its tool away from it (hot); the
  // holder's own tool gets no rule about its own payload.
  EXPECT_EQ(count_rules(rs, RuleType::kKeepUpright, SubjectKind::kHeldObject, 0, ""), 1);
  EXPECT_EQ(count_rules(rs, RuleType::kKeepOut, SubjectKind::kTool, 1, "tea_mug", "hot_keep_out"), 1);
  EXPECT_EQ(count_rules(rs, RuleType::kKeepOut, SubjectKind::kTool, 0, "tea_mug"), 0);
  // The held mug keeps away from the candle and the hand too.
  EXPECT_EQ(count_rules(rs, RuleType::kKeepOut, SubjectKind::kHeldObject, 0, "candle", "hot_keep_out"), 1);
  EXPECT_EQ(count_rules(rs, RuleType::kKeepOut, SubjectKind::kHeldObject, 0, "hand", "human_keep_out"), 1);
  for (const Rule& r : rs.rules) {
    if (r.reason == "hot_keep_out") {
      EXPECT_DOUBLE_EQ(r.margin_m, p.hot_margin_m);
    }
    if (r.reason == "human_speed_near") {
      EXPECT_DOUBLE_EQ(r.radius_m, p.human_radius_m);
      EXPECT_DOUBLE_EQ(r.v_max_mps, p.human_v_max_mps);
    }
  }
  // Every built-in rule is valid under the schema (round trip through parse_rules).
  const RuleContext ctx = cell_context();
  EXPECT_EQ(parse_rules(to_json(rs, ctx), ctx, &s).rules.size(), rs.rules.size());
}

TEST(Merge, StricterWinsAndProvenanceIsKept) {
  const Scene s = shipped_scene("table4_electronics.json");
  const RuleContext ctx = cell_context();
  std::vector<SourcedRules> src;
  src.push_back({RuleSource::kExplicit, "rules_example.json", load_rules_file(model_path("scenes/rules_example.json"), ctx, &s)});
  src.push_back({RuleSource::kBuiltIn, "builtin", builtin_rules(s)});
  RuleSet llm;
  Rule sn;
  sn.type = RuleType::kSpeedNear;
  sn.subject = Subject{SubjectKind::kTool, 1, 0};
  sn.object = "phone";
  sn.radius_m = 0.35;  // larger radius (stricter) but a looser speed than the explicit 0.2
  sn.v_max_mps = 0.3;
  sn.reason = "llm says phones are delicate";
  llm.rules.push_back(sn);
  llm.has_limits = true;
  llm.limits.normal.tcp_speed_mps = 1.0;  // stricter than 1.5
  llm.limits.reduced.tcp_speed_mps = 0.5; // looser than 0.25: must not relax
  src.push_back({RuleSource::kLlm, "llm:test", llm});
  const MergedRules m = merge_rules(src, s);

  auto find = [&](RuleType t, int arm, const std::string& obj) -> const MergedRule* {
    for (const MergedRule& r : m.rules)
      if (r.rule.type == t && r.rule.subject.arm == arm && r.rule.object == obj) return &r;
    return nullptr;
  };
  const MergedRule* na = find(RuleType::kNotAbove, 0, "laptop");
  ASSERT_NE(na, nullptr);
  EXPECT_DOUBLE_EQ(na->rule.margin_m, 0.08);  // explicit 0.08 > builtin 0.05
  ASSERT_EQ(na->sources.size(), 2u);
  EXPECT_EQ(na->sources[0].source, RuleSource::kExplicit);
  EXPECT_EQ(na->sources[1].source, RuleSource::kBuiltIn);
  EXPECT_EQ(na->sources[1].reason, "liquid_held_over_electronic");
  EXPECT_DOUBLE_EQ(na->sources[1].margin_m, 0.05);
  const MergedRule* up = find(RuleType::kKeepUpright, 0, "");
  ASSERT_NE(up, nullptr);
  EXPECT_DOUBLE_EQ(up->rule.max_tilt_rad, RuleBaseParams{}.upright_tilt_rad);  // 0.26 < explicit 0.35
  EXPECT_EQ(up->sources.size(), 2u);
  const MergedRule* sp = find(RuleType::kSpeedNear, 1, "phone");
  ASSERT_NE(sp, nullptr);
  EXPECT_DOUBLE_EQ(sp->rule.radius_m, 0.35);
  EXPECT_DOUBLE_EQ(sp->rule.v_max_mps, 0.2);
  EXPECT_EQ(sp->sources.size(), 2u);
  EXPECT_EQ(sp->sources[1].source, RuleSource::kLlm);
  // Merged count: 4 explicit + 8 builtin − 2 shared (not_above laptop, keep_upright ur5e); the LLM rule merges.
  EXPECT_EQ(m.rules.size(), 10u);
  EXPECT_DOUBLE_EQ(m.limits.normal.tcp_speed_mps, 1.0);
  EXPECT_DOUBLE_EQ(m.limits.reduced.tcp_speed_mps, 0.25);
  EXPECT_EQ(m.limits.num_triggers, 2);
  EXPECT_EQ(m.limit_sources.size(), 2u);
  const std::string text = m.describe(ctx);
  EXPECT_NE(text.find("not_above(ur5e.held_object, laptop) margin_m=0.08 active sources: [explicit rules_example.json"), std::string::npos) << text;
  EXPECT_NE(text.find("[llm llm:test: llm says phones are delicate]"), std::string::npos) << text;
}

TEST(Merge, ActivityFollowsGrasps) {
  const Scene s = shipped_scene("table4_containers.json");  // the UR10e holds nothing
  const RuleContext ctx = cell_context();
  const RuleSet rs = parse_rules(rules_doc(
      R"({"type": "not_above", "subject": {"arm": "ur10e", "part": "held_object"}, "object": "container_a", "margin_m": 0.1},
         {"type": "keep_out", "subject": {"arm": "ur5e", "part": "tool"}, "object": "starbucks_cup", "margin_m": 0.1},
         {"type": "keep_out", "subject": {"arm": "ur10e", "part": "tool"}, "object": "starbucks_cup", "margin_m": 0.1})"),
      ctx, &s);
  const std::vector<SourcedRules> src = {{RuleSource::kExplicit, "x.json", rs}};
  const MergedRules m = merge_rules(src, s);
  ASSERT_EQ(m.rules.size(), 3u);
  EXPECT_FALSE(m.rules[0].active);
  EXPECT_NE(m.rules[0].inactive_reason.find("holds nothing"), std::string::npos);
  EXPECT_FALSE(m.rules[1].active);  // the UR5e's own payload
  EXPECT_TRUE(m.rules[2].active);   // the other arm keeps away from it
  EXPECT_NE(m.describe(ctx).find("INACTIVE"), std::string::npos);
  // Rules naming an object that is not in the scene cannot be merged.
  const RuleSet other = parse_rules(rules_doc(R"({"type": "keep_out", "subject": {"arm": "ur5e", "part": "tool"}, "object": "sofa", "margin_m": 0.1})"), ctx);
  const std::vector<SourcedRules> src2 = {{RuleSource::kExplicit, "y.json", other}};
  expect_error([&] { (void)merge_rules(src2, s); }, {"y.json", "rules[0]", "unknown object \"sofa\""});
}

TEST(SafetyLimits, ReducedModeByFlagAndTriggerPlanes) {
  const RuleContext ctx = cell_context();
  const RuleSet rs = load_rules_file(model_path("scenes/rules_example.json"), ctx);
  const SafetyLimits& L = rs.limits;
  const LimitSet reduced = stricter(L.normal, L.reduced);
  // Nothing crossed.
  std::array<Vec3, 2> tcp = {Vec3(0.4, 0.0, 0.3), Vec3(0.8, 0.0, 0.3)};
  ActiveLimits a = active_limits(L, false, tcp);
  EXPECT_FALSE(a.reduced[0]);
  EXPECT_FALSE(a.reduced[1]);
  EXPECT_EQ(a.arm[0], L.normal);
  EXPECT_EQ(a.triggered_planes, 0u);
  // The operator flag: every arm reduced.
  a = active_limits(L, true, tcp);
  EXPECT_TRUE(a.reduced[0] && a.reduced[1]);
  EXPECT_EQ(a.arm[1], reduced);
  EXPECT_DOUBLE_EQ(a.arm[1].tcp_speed_mps, 0.25);
  // The UR5e crosses the operator-side plane y > 0.5: only it is reduced.
  tcp[0] = Vec3(0.4, 0.6, 0.3);
  a = active_limits(L, false, tcp);
  EXPECT_TRUE(a.reduced[0]);
  EXPECT_FALSE(a.reduced[1]);
  EXPECT_EQ(a.triggered_planes, 1u);
  // The far-reach plane (−x > 0.1) applies to the UR10e only.
  tcp = {Vec3(-0.5, 0.0, 0.3), Vec3(0.8, 0.0, 0.3)};
  a = active_limits(L, false, tcp);
  EXPECT_FALSE(a.reduced[0]);
  tcp[1] = Vec3(-0.2, 0.0, 0.3);
  a = active_limits(L, false, tcp);
  EXPECT_TRUE(a.reduced[1]);
  EXPECT_EQ(a.triggered_planes, 2u);
  // An unknown (NaN) TCP position is treated as crossed: conservative.
  tcp[0] = Vec3(std::nan(""), 0, 0);
  EXPECT_TRUE(active_limits(L, false, tcp).reduced[0]);
  // Reduced never loosens: a reduced set with a larger value than normal keeps the normal one.
  SafetyLimits odd = L;
  odd.reduced.elbow_speed_mps = 3.0;
  EXPECT_DOUBLE_EQ(active_limits(odd, true, tcp).arm[0].elbow_speed_mps, 1.5);
  // Allocation-free (it runs every control step).
  semsafe::testing::AllocationScope scope;
  double acc = 0;
  for (int i = 0; i < 1000; ++i) acc += active_limits(L, i % 2 == 0, tcp).arm[0].tcp_speed_mps;
  EXPECT_EQ(scope.allocations(), 0u);
  EXPECT_GT(acc, 0);
}
