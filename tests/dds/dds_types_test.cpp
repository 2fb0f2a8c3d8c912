// DDS types: scene + rules and commands survive encode → (DDS over loopback) → decode exactly;
// every kind of malformed sample is rejected with a message naming the field.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <thread>

#include "process.hpp"
#include "semsafe/dds/convert.hpp"
#include "semsafe/dds/transport.hpp"
#include "semsafe/error.hpp"
#include "semsafe/model.hpp"
#include "semsafe/scene_buffer.hpp"
#include "paths.hpp"

using namespace semsafe;
using namespace semsafe::semantics;
using namespace semsafe::dds;

namespace {

const Cell& cell() {
  static const Cell c = Cell::from_json_file(semsafe::testing::model_path("cells/dual_ur.json"));
  return c;
}

struct Fixture {
  Scene scene;
  MergedRules rules;
};

Fixture load(const std::string& name, bool with_explicit) {
  Fixture f;
  f.scene = load_scene_file(semsafe::testing::model_path("scenes/" + name + ".json"), SceneLimits::for_cell(cell()));
  const RuleContext ctx = RuleContext::for_cell(cell());
  std::vector<SourcedRules> src;
  if (with_explicit) {
    const std::string p = semsafe::testing::model_path("scenes/rules_example.json");
    src.push_back({RuleSource::kExplicit, p, load_rules_file(p, ctx, &f.scene)});
  }
  src.push_back({RuleSource::kBuiltIn, "builtin", builtin_rules(f.scene)});
  f.rules = merge_rules(src, f.scene);
  return f;
}

// Support function comparison: two polytopes are the same set iff their support values agree in
// every direction; 200 pseudo-random directions plus the axes.
double max_support_difference(const geometry::ConvexPolytope& a, const geometry::ConvexPolytope& b) {
  double worst = 0.0;
  std::uint32_t s = 12345;
  for (int i = 0; i < 206; ++i) {
    Vec3 d;
    if (i < 6) {
      d = Vec3::Zero();
      d[i % 3] = i < 3 ? 1.0 : -1.0;
    } else {
      for (int k = 0; k < 3; ++k) {
        s = s * 1664525u + 1013904223u;
        d[k] = static_cast<double>(s) / 4294967296.0 - 0.5;
      }
      d.normalize();
    }
    worst = std::max(worst, std::abs(d.dot(a.support(d)) - d.dot(b.support(d))));
  }
  return worst;
}

void expect_same(const Fixture& want, const DecodedScene& got) {
  const Scene& a = want.scene;
  const Scene& b = got.scene;
  EXPECT_EQ(a.name, b.name);
  EXPECT_EQ(a.arms, b.arms);
  ASSERT_EQ(a.objects.size(), b.objects.size());
  for (std::size_t i = 0; i < a.objects.size(); ++i) {
    const SceneObject& x = a.objects[i];
    const SceneObject& y = b.objects[i];
    EXPECT_EQ(x.id, y.id);
    EXPECT_EQ(x.label, y.label);
    EXPECT_EQ(x.attributes, y.attributes);
    EXPECT_LT((x.pose.matrix() - y.pose.matrix()).cwiseAbs().maxCoeff(), 1e-12) << x.id;
    EXPECT_EQ(x.shape.num_vertices(), y.shape.num_vertices()) << x.id;
    EXPECT_EQ(x.shape.num_faces(), y.shape.num_faces()) << x.id;
    EXPECT_LT(max_support_difference(x.shape, y.shape), 1e-12) << x.id;
    EXPECT_LT((x.up_axis - y.up_axis).norm(), 1e-12);
    EXPECT_EQ(x.mass_kg, y.mass_kg);
    EXPECT_EQ(x.velocity, y.velocity) << x.id;  // a sliding object's velocity, exactly (zero when at rest)
  }
  ASSERT_EQ(a.grasps.size(), b.grasps.size());
  for (std::size_t i = 0; i < a.grasps.size(); ++i) {
    EXPECT_EQ(a.grasps[i].arm, b.grasps[i].arm);
    EXPECT_EQ(a.grasps[i].object, b.grasps[i].object);
    EXPECT_LT((a.grasps[i].tcp_T_object.matrix() - b.grasps[i].tcp_T_object.matrix()).cwiseAbs().maxCoeff(), 1e-12);
  }
  const MergedRules& r = want.rules;
  const MergedRules& s = got.rules;
  ASSERT_EQ(r.rules.size(), s.rules.size());
  for (const MergedRule& m : r.rules) {
    // same key (type, subject, object) somewhere in the decoded set, with the same parameters
    const auto it = std::find_if(s.rules.begin(), s.rules.end(), [&](const MergedRule& n) {
      return n.rule.type == m.rule.type && n.rule.subject == m.rule.subject && n.rule.object == m.rule.object;
    });
    ASSERT_NE(it, s.rules.end()) << rule_type_name(m.rule.type) << " " << m.rule.object;
    EXPECT_EQ(it->rule.margin_m, m.rule.margin_m);
    EXPECT_EQ(it->rule.max_tilt_rad, m.rule.max_tilt_rad);
    EXPECT_EQ(it->rule.radius_m, m.rule.radius_m);
    EXPECT_EQ(it->rule.v_max_mps, m.rule.v_max_mps);
    EXPECT_EQ(it->active, m.active);
    EXPECT_EQ(it->object_index, m.object_index);
    ASSERT_EQ(it->sources.size(), m.sources.size());
    for (std::size_t k = 0; k < m.sources.size(); ++k) {
      EXPECT_EQ(it->sources[k].source, m.sources[k].source);
      EXPECT_EQ(it->sources[k].origin, m.sources[k].origin);
      EXPECT_EQ(it->sources[k].reason, m.sources[k].reason);
      EXPECT_EQ(it->sources[k].margin_m, m.sources[k].margin_m);
    }
  }
  EXPECT_EQ(r.limits.normal, s.limits.normal);
  EXPECT_EQ(r.limits.reduced, s.limits.reduced);
  ASSERT_EQ(r.limits.num_triggers, s.limits.num_triggers);
  for (int k = 0; k < r.limits.num_triggers; ++k) {
    EXPECT_LT((r.limits.triggers[k].normal - s.limits.triggers[k].normal).norm(), 1e-15);
    EXPECT_EQ(r.limits.triggers[k].offset, s.limits.triggers[k].offset);
    EXPECT_EQ(r.limits.triggers[k].arm_mask, s.limits.triggers[k].arm_mask);
    EXPECT_STREQ(r.limits.triggers[k].name.data(), s.limits.triggers[k].name.data());
  }
  EXPECT_EQ(r.limit_sources.empty(), s.limit_sources.empty());
}

struct Case {
  const char* scene;
  bool with_explicit;
};

const Case kCases[] = {{"table4_electronics", true}, {"table4_electronics", false}, {"table4_containers", false},
                       {"table4_fragile", false},    {"kitchen_hazards", false}};

TEST(DdsTypes, SceneAndRulesRoundTripInMemory) {
  for (const Case& c : kCases) {
    SCOPED_TRACE(c.scene);
    const Fixture f = load(c.scene, c.with_explicit);
    ASSERT_FALSE(f.rules.rules.empty());
    SceneSample s;
    encode_scene(f.scene, f.rules, "semantic", 7, 123456789, s);
    EXPECT_EQ(s.msg.object_velocities._length, 0u);  // every object at rest: no velocities sent
    const DecodedScene d = decode_scene(s.msg, SceneLimits::for_cell(cell()), RuleContext::for_cell(cell()));
    EXPECT_EQ(d.source, "semantic");
    EXPECT_EQ(d.serial, 7u);
    EXPECT_EQ(d.stamp_ns, 123456789);
    expect_same(f, d);
    // and the compiled form the filter reads is the same
    CompiledScene ca(SceneCapacity{}), cb(SceneCapacity{});
    compile_scene(f.scene, f.rules, 0.0, ca);
    compile_scene(d.scene, d.rules, 0.0, cb);
    ASSERT_EQ(ca.num_rules(), cb.num_rules());
    int same_names = 0;
    for (const CompiledRule& x : ca.rules())
      for (const CompiledRule& y : cb.rules()) same_names += (std::strcmp(x.name.data(), y.name.data()) == 0 && x.margin_m == y.margin_m) ? 1 : 0;
    EXPECT_EQ(same_names, ca.num_rules());
  }
}

TEST(DdsTypes, CommandRoundTripAndInterpolation) {
  ArmCommand c;
  c.arm = 1;
  c.serial = 42;
  c.stamp_ns = 99;
  c.active = true;
  c.reset_serial = 7;
  c.num_waypoints = 3;
  for (int i = 0; i < 3; ++i) {
    c.waypoints[i].tcp = Iso3::Identity();
    c.waypoints[i].tcp.linear() = Eigen::AngleAxisd(0.5 * i, Vec3::UnitZ()).toRotationMatrix();
    c.waypoints[i].tcp.translation() = Vec3(0.5 + 0.1 * i, 0.2, 0.3);
    c.waypoints[i].time_from_start_s = 1.0 * i;
  }
  CommandSample s;
  encode_command(c, s);
  const ArmCommand d = decode_command(s.msg, 2);
  EXPECT_EQ(d.arm, 1);
  EXPECT_EQ(d.serial, 42u);
  EXPECT_EQ(d.reset_serial, 7u);
  EXPECT_EQ(d.num_waypoints, 3);
  for (int i = 0; i < 3; ++i) EXPECT_LT((d.waypoints[i].tcp.matrix() - c.waypoints[i].tcp.matrix()).cwiseAbs().maxCoeff(), 1e-12);
  // halfway between waypoints 0 and 1: position halfway, rotation 0.25 rad about z (closed form)
  const Iso3 m = d.target_at(0.5);
  EXPECT_LT((m.translation() - Vec3(0.55, 0.2, 0.3)).norm(), 1e-12);
  EXPECT_LT((m.linear() - Eigen::AngleAxisd(0.25, Vec3::UnitZ()).toRotationMatrix()).norm(), 1e-12);
  EXPECT_LT((d.target_at(-1.0).translation() - Vec3(0.5, 0.2, 0.3)).norm(), 1e-15);
  EXPECT_LT((d.target_at(10.0).translation() - Vec3(0.7, 0.2, 0.3)).norm(), 1e-15);
}

// One malformed variant of a valid sample: a name and the edit that breaks it.
struct Mutation {
  const char* name;
  const char* expect_in_message;
  std::function<void(semsafe_msg_SemanticScene&)> edit;
};

TEST(DdsTypes, MalformedScenesAreRejectedWithTheField) {
  Fixture f = load("table4_electronics", true);
  f.scene.objects[0].velocity = Vec3(0.1, 0.0, 0.0);  // a sliding object: the sample carries velocities
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<semsafe_msg_Vec3> few(3, semsafe_msg_Vec3{0, 0, 0});
  std::vector<semsafe_msg_Vec3> with_interior;
  std::array<char, 32> wrong_arm{};
  std::memcpy(wrong_arm.data(), "ur3e", 5);
  const std::vector<Mutation> mutations = {
      {"NaN vertex", "objects[0].vertices[1]", [&](auto& m) { m.objects._buffer[0].vertices._buffer[1].y = nan; }},
      {"Inf pose", "objects[1].pose", [&](auto& m) { m.objects._buffer[1].pose.position.x = std::numeric_limits<double>::infinity(); }},
      {"non-unit quaternion", "objects[0].pose", [&](auto& m) { m.objects._buffer[0].pose.qw = 0.5; }},
      {"unknown attribute bit", "objects[0].attributes", [&](auto& m) { m.objects._buffer[0].attributes |= 1u << 20; }},
      {"too few vertices", "objects[0].vertices", [&](auto& m) { m.objects._buffer[0].vertices = {3, 3, few.data(), false}; }},
      {"interior point", "non-convex",
       [&](auto& m) {
         const auto& v = m.objects._buffer[0].vertices;
         with_interior.assign(v._buffer, v._buffer + v._length);
         with_interior.push_back({0.0, 0.0, 0.0});  // the box centre
         m.objects._buffer[0].vertices = {static_cast<std::uint32_t>(with_interior.size()), static_cast<std::uint32_t>(with_interior.size()),
                                          with_interior.data(), false};
       }},
      {"length beyond the bound", "objects", [&](auto& m) { m.objects._length = 40; }},
      {"unterminated id", "objects[2].id", [&](auto& m) { std::memset(m.objects._buffer[2].id, 'x', sizeof m.objects._buffer[2].id); }},
      {"arm names differ from the cell", "arms", [&](auto& m) { m.arms._buffer[0][1] = 'X'; }},
      {"grasp of a missing object", "grasps[0].object", [&](auto& m) { m.grasps._buffer[0].object = 17; }},
      {"negative mass", "mass_kg", [&](auto& m) { m.objects._buffer[2].mass_kg = -1.0; }},
      {"non-unit up axis", "up_axis", [&](auto& m) { m.objects._buffer[2].up_axis = {0, 0, 2}; }},
      {"unknown rule type", "rules[0].type", [&](auto& m) { m.rules._buffer[0].type = 9; }},
      {"rule arm out of range", "rules[0].subject_arm", [&](auto& m) { m.rules._buffer[0].subject_arm = 5; }},
      {"negative margin", "margin_m",
       [&](auto& m) {
         for (std::uint32_t i = 0; i < m.rules._length; ++i)
           if (m.rules._buffer[i].type == 1) m.rules._buffer[i].margin_m = -0.1;
       }},
      {"NaN tilt", "parameters",
       [&](auto& m) {
         for (std::uint32_t i = 0; i < m.rules._length; ++i)
           if (m.rules._buffer[i].type == 2) m.rules._buffer[i].max_tilt_rad = nan;
       }},
      {"rule on an unknown object", "unknown object", [&](auto& m) { std::strcpy(m.rules._buffer[0].object, "ghost"); }},
      {"links on a tool subject", "subject_links", [&](auto& m) { m.rules._buffer[0].subject_links = 3; }},
      {"limit NaN", "normal_limits", [&](auto& m) { m.normal_limits.tcp_speed_mps = nan; }},
      {"limit negative", "reduced_limits", [&](auto& m) { m.reduced_limits.tcp_speed_mps = -1.0; }},
      {"NaN velocity", "object_velocities[1]", [&](auto& m) { m.object_velocities._buffer[1].z = nan; }},
      {"a velocity too few", "object_velocities", [&](auto& m) { --m.object_velocities._length; }},
      {"faster than 5 m/s", "velocity", [&](auto& m) { m.object_velocities._buffer[0].x = 6.0; }},
  };
  (void)wrong_arm;
  int rejected = 0;
  for (const Mutation& mu : mutations) {
    SCOPED_TRACE(mu.name);
    SceneSample s;
    encode_scene(f.scene, f.rules, "semantic", 1, 0, s);
    ASSERT_TRUE(s.msg.has_limits);
    ASSERT_EQ(s.msg.object_velocities._length, s.msg.objects._length);
    mu.edit(s.msg);
    try {
      decode_scene(s.msg, SceneLimits::for_cell(cell()), RuleContext::for_cell(cell()));
      ADD_FAILURE() << "accepted";
    } catch (const Error& e) {
      ++rejected;
      EXPECT_NE(std::string(e.what()).find(mu.expect_in_message), std::string::npos) << e.what();
    }
  }
  EXPECT_EQ(rejected, static_cast<int>(mutations.size()));
}

TEST(DdsTypes, MalformedCommandsAreRejected) {
  ArmCommand c;
  c.arm = 0;
  c.serial = 1;
  c.active = true;
  c.num_waypoints = 2;
  c.waypoints[0].tcp.translation() = Vec3(0.5, 0, 0.3);
  c.waypoints[1].tcp.translation() = Vec3(0.6, 0, 0.3);
  c.waypoints[1].time_from_start_s = 1.0;
  const std::vector<std::pair<const char*, std::function<void(semsafe_msg_NominalCommand&)>>> mutations = {
      {"arm", [](auto& m) { m.arm = 2; }},
      {"arm", [](auto& m) { m.arm = -1; }},
      {"waypoints[1].time_from_start_s", [](auto& m) { m.waypoints._buffer[1].time_from_start_s = 0.0; }},
      {"waypoints[0].tcp", [](auto& m) { m.waypoints._buffer[0].tcp.position.z = std::nan(""); }},
      {"waypoints[1].tcp", [](auto& m) { m.waypoints._buffer[1].tcp.qx = 0.3; }},
      {"waypoints[0].tcp", [](auto& m) { m.waypoints._buffer[0].tcp.position.x = 50.0; }},
      {"at least one waypoint", [](auto& m) { m.waypoints._length = 0; }},
      {"waypoints", [](auto& m) { m.waypoints._length = 65; }},
  };
  for (const auto& [what, edit] : mutations) {
    SCOPED_TRACE(what);
    CommandSample s;
    encode_command(c, s);
    edit(s.msg);
    try {
      decode_command(s.msg, 2);
      ADD_FAILURE() << "accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  }
}

// The same round trip through Cyclone (CDR serialisation, loopback config, QoS): a writer and a
// reader in one process on a private domain.
TEST(DdsTypes, SceneAndCommandRoundTripOverDds) {
  const int domain = semsafe::testing::unique_domain_id(3);
  Participant p(domain, default_loopback_config());
  const dds_entity_t w = p.create_writer(Topic::kScene);
  const dds_entity_t r = p.create_reader(Topic::kScene);
  const dds_entity_t cw = p.create_writer(Topic::kCommand);
  const dds_entity_t cr = p.create_reader(Topic::kCommand);
  Fixture f = load("table4_electronics", true);
  f.scene.objects[0].velocity = Vec3(0.25, -0.1, 0.0);  // the laptop slides (the perception side's estimate)
  SceneSample s;
  encode_scene(f.scene, f.rules, "semantic", 3, wall_clock_ns(), s);
  ASSERT_EQ(dds_write(w, &s.msg), DDS_RETCODE_OK);
  ArmCommand c;
  c.arm = 1;
  c.serial = 5;
  c.active = true;
  c.num_waypoints = 1;
  c.waypoints[0].tcp.translation() = Vec3(0.6, 0.25, 0.35);
  CommandSample cs;
  encode_command(c, cs);
  ASSERT_EQ(dds_write(cw, &cs.msg), DDS_RETCODE_OK);
  int got = 0, got_cmd = 0;
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  while ((got == 0 || got_cmd == 0) && std::chrono::steady_clock::now() < end) {
    take_each<semsafe_msg_SemanticScene>(r, [&](const semsafe_msg_SemanticScene& m, const dds_sample_info_t&) {
      ++got;
      expect_same(f, decode_scene(m, SceneLimits::for_cell(cell()), RuleContext::for_cell(cell())));
    });
    take_each<semsafe_msg_NominalCommand>(cr, [&](const semsafe_msg_NominalCommand& m, const dds_sample_info_t&) {
      ++got_cmd;
      const ArmCommand d = decode_command(m, 2);
      EXPECT_EQ(d.serial, 5u);
      EXPECT_LT((d.waypoints[0].tcp.translation() - Vec3(0.6, 0.25, 0.35)).norm(), 1e-15);
    });
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_EQ(got, 1);
  EXPECT_EQ(got_cmd, 1);
}

TEST(DdsTypes, BadDomainAndConfigAreClearErrors) {
  EXPECT_THROW(Participant(300, default_loopback_config()), Error);
  try {
    Participant p(semsafe::testing::unique_domain_id(4), "<CycloneDDS><Domain><General><NoSuchSetting>1</NoSuchSetting></General></Domain></CycloneDDS>");
    ADD_FAILURE() << "a bad configuration was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("DDS"), std::string::npos);
  }
}

}  // namespace
