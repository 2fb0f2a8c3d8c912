// Conversions between the IDL samples and the C++ scene / rule / command types (convert.hpp).
#include "semsafe/dds/convert.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <ctime>
#include <numbers>

#include "semsafe/error.hpp"

namespace semsafe::dds {

using semantics::Attribute;
using semantics::MergedRule;
using semantics::MergedRules;
using semantics::Rule;
using semantics::RuleSource;
using semantics::RuleType;
using semantics::Scene;
using semantics::SubjectKind;

namespace {

[[noreturn]] void fail(ErrorCode code, const std::string& what, const std::string& why) {
  throw Error(code, what + ": " + why);
}

void check_finite(double v, const std::string& what) {
  if (!std::isfinite(v)) fail(ErrorCode::kNotFinite, what, "not finite");
}

semsafe_msg_Vec3 to_msg(const Eigen::Vector3d& v) noexcept { return {v.x(), v.y(), v.z()}; }

Eigen::Vector3d from_msg(const semsafe_msg_Vec3& v, const std::string& what) {
  check_finite(v.x, what);
  check_finite(v.y, what);
  check_finite(v.z, what);
  return {v.x, v.y, v.z};
}

// A limit: +inf = none, else (0, hi].
void check_limit(double v, double hi, const std::string& what) {
  if (std::isnan(v)) fail(ErrorCode::kNotFinite, what, "NaN");
  if (v == std::numeric_limits<double>::infinity()) return;
  if (!(v > 0.0 && v <= hi)) fail(ErrorCode::kInvalidArgument, what, "out of range (0, " + std::to_string(hi) + "] or +inf");
}

template <class Seq>
void check_sequence(const Seq& seq, std::uint32_t bound, const std::string& what) {
  if (seq._length > bound) fail(ErrorCode::kCapacity, what, "more than " + std::to_string(bound) + " entries");
  if (seq._length > 0 && seq._buffer == nullptr) fail(ErrorCode::kParse, what, "no buffer");
}

}  // namespace

std::int64_t wall_clock_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

void copy_bounded(char* dst, std::size_t capacity, std::string_view s, const char* what) {
  if (s.size() + 1 > capacity)
    throw Error(ErrorCode::kCapacity, std::string(what) + ": \"" + std::string(s) + "\" longer than " + std::to_string(capacity - 1) + " characters");
  std::memcpy(dst, s.data(), s.size());
  std::memset(dst + s.size(), 0, capacity - s.size());
}

std::string read_bounded(const char* src, std::size_t capacity, const std::string& what) {
  const std::size_t n = strnlen(src, capacity);
  if (n == capacity) fail(ErrorCode::kParse, what, "string not NUL-terminated within its bound");
  return std::string(src, n);
}

semsafe_msg_Pose to_msg(const Iso3& pose) noexcept {
  const Eigen::Quaterniond q(pose.linear());
  semsafe_msg_Pose p{};
  p.position = to_msg(Eigen::Vector3d(pose.translation()));
  p.qw = q.w();
  p.qx = q.x();
  p.qy = q.y();
  p.qz = q.z();
  return p;
}

Iso3 from_msg(const semsafe_msg_Pose& pose, const std::string& what) {
  const Eigen::Vector3d t = from_msg(pose.position, what + ".position");
  for (double c : {pose.qw, pose.qx, pose.qy, pose.qz}) check_finite(c, what + ".orientation");
  Eigen::Quaterniond q(pose.qw, pose.qx, pose.qy, pose.qz);
  if (std::abs(q.norm() - 1.0) > 1e-6) fail(ErrorCode::kInvalidArgument, what, "orientation quaternion is not unit (norm " + std::to_string(q.norm()) + ")");
  q.normalize();
  Iso3 out = Iso3::Identity();
  out.linear() = q.toRotationMatrix();
  out.translation() = t;
  return out;
}

// --- scene ------------------------------------------------------------------------------------

SceneSample::SceneSample() = default;

void encode_scene(const Scene& scene, const MergedRules& rules, std::string_view source, std::uint64_t serial,
                  std::int64_t stamp_ns, SceneSample& out) {
  semsafe_msg_SemanticScene& m = out.msg;
  m = semsafe_msg_SemanticScene{};
  copy_bounded(m.source, sizeof m.source, source, "scene source");
  m.serial = serial;
  m.stamp_ns = stamp_ns;
  copy_bounded(m.name, sizeof m.name, scene.name, "scene name");

  if (scene.arms.size() > static_cast<std::size_t>(semsafe_msg_MAX_ARMS)) throw Error(ErrorCode::kCapacity, "scene arms: more than 8");
  out.arms_.assign(scene.arms.size(), {});
  for (std::size_t i = 0; i < scene.arms.size(); ++i) copy_bounded(out.arms_[i].data(), 32, scene.arms[i], "scene arm name");
  m.arms = {static_cast<std::uint32_t>(out.arms_.size()), static_cast<std::uint32_t>(out.arms_.size()),
            reinterpret_cast<char(*)[32]>(out.arms_.data()), false};

  if (scene.objects.size() > static_cast<std::size_t>(semsafe_msg_MAX_OBJECTS)) throw Error(ErrorCode::kCapacity, "scene objects: more than 32");
  out.objects_.assign(scene.objects.size(), semsafe_msg_SceneObject{});
  out.vertices_.resize(scene.objects.size());
  for (std::size_t i = 0; i < scene.objects.size(); ++i) {
    const semantics::SceneObject& o = scene.objects[i];
    semsafe_msg_SceneObject& mo = out.objects_[i];
    copy_bounded(mo.id, sizeof mo.id, o.id, "object id");
    copy_bounded(mo.label, sizeof mo.label, o.label.substr(0, sizeof mo.label - 1), "object label");
    mo.attributes = o.attributes.bits;
    mo.pose = to_msg(o.pose);
    std::vector<semsafe_msg_Vec3>& v = out.vertices_[i];
    v.clear();
    for (int k = 0; k < o.shape.num_vertices(); ++k) v.push_back(to_msg(o.shape.vertex(k)));
    mo.vertices = {static_cast<std::uint32_t>(v.size()), static_cast<std::uint32_t>(v.size()), v.data(), false};
    mo.up_axis = to_msg(o.up_axis);
    mo.mass_kg = o.mass_kg;
  }
  m.objects = {static_cast<std::uint32_t>(out.objects_.size()), static_cast<std::uint32_t>(out.objects_.size()), out.objects_.data(), false};
  // velocities only when some object moves (a scene at rest sends none)
  out.velocities_.clear();
  const bool moving = std::any_of(scene.objects.begin(), scene.objects.end(), [](const semantics::SceneObject& o) { return o.velocity != Eigen::Vector3d::Zero(); });
  if (moving)
    for (const semantics::SceneObject& o : scene.objects) out.velocities_.push_back(to_msg(o.velocity));
  m.object_velocities = {static_cast<std::uint32_t>(out.velocities_.size()), static_cast<std::uint32_t>(out.velocities_.size()),
                         out.velocities_.data(), false};

  out.grasps_.clear();
  for (const semantics::Grasp& g : scene.grasps) out.grasps_.push_back({g.arm, g.object, to_msg(g.tcp_T_object)});
  if (out.grasps_.size() > static_cast<std::size_t>(semsafe_msg_MAX_ARMS)) throw Error(ErrorCode::kCapacity, "scene grasps: more than 8");
  m.grasps = {static_cast<std::uint32_t>(out.grasps_.size()), static_cast<std::uint32_t>(out.grasps_.size()), out.grasps_.data(), false};

  out.rules_.clear();
  for (const MergedRule& mr : rules.rules) {
    auto add = [&](RuleSource src, const std::string& origin, const std::string& reason, double margin, double tilt, double radius,
                   double vmax) {
      semsafe_msg_Rule r{};
      r.type = static_cast<std::uint8_t>(mr.rule.type);
      r.subject_kind = static_cast<std::uint8_t>(mr.rule.subject.kind);
      r.subject_arm = mr.rule.subject.arm;
      r.subject_links = mr.rule.subject.links;
      copy_bounded(r.object, sizeof r.object, mr.rule.object, "rule object");
      r.margin_m = margin;
      r.max_tilt_rad = tilt;
      r.radius_m = radius;
      r.v_max_mps = vmax;
      r.source = static_cast<std::uint8_t>(src);
      copy_bounded(r.origin, sizeof r.origin, std::string_view(origin).substr(0, sizeof r.origin - 1), "rule origin");
      copy_bounded(r.reason, sizeof r.reason, std::string_view(reason).substr(0, sizeof r.reason - 1), "rule reason");
      out.rules_.push_back(r);
    };
    if (mr.sources.empty())
      add(RuleSource::kExplicit, "dds", mr.rule.reason, mr.rule.margin_m, mr.rule.max_tilt_rad, mr.rule.radius_m, mr.rule.v_max_mps);
    for (const semantics::Provenance& p : mr.sources) add(p.source, p.origin, p.reason, p.margin_m, p.max_tilt_rad, p.radius_m, p.v_max_mps);
  }
  if (out.rules_.size() > static_cast<std::size_t>(semsafe_msg_MAX_RULES))
    throw Error(ErrorCode::kCapacity, "scene rules: " + std::to_string(out.rules_.size()) + " rule contributions, more than 256");
  m.rules = {static_cast<std::uint32_t>(out.rules_.size()), static_cast<std::uint32_t>(out.rules_.size()), out.rules_.data(), false};

  m.has_limits = !rules.limit_sources.empty();
  m.normal_limits = {rules.limits.normal.tcp_speed_mps, rules.limits.normal.elbow_speed_mps, rules.limits.normal.momentum_kgmps};
  m.reduced_limits = {rules.limits.reduced.tcp_speed_mps, rules.limits.reduced.elbow_speed_mps, rules.limits.reduced.momentum_kgmps};
  out.triggers_.clear();
  for (int k = 0; k < rules.limits.num_triggers; ++k) {
    const semantics::TriggerPlane& t = rules.limits.triggers[static_cast<std::size_t>(k)];
    semsafe_msg_TriggerPlane mt{};
    mt.normal = to_msg(t.normal);
    mt.offset = t.offset;
    mt.arm_mask = t.arm_mask;
    std::memcpy(mt.name, t.name.data(), std::min(sizeof mt.name, t.name.size()));
    mt.name[sizeof mt.name - 1] = '\0';
    out.triggers_.push_back(mt);
  }
  m.triggers = {static_cast<std::uint32_t>(out.triggers_.size()), static_cast<std::uint32_t>(out.triggers_.size()), out.triggers_.data(), false};
}

DecodedScene decode_scene(const semsafe_msg_SemanticScene& m, const semantics::SceneLimits& limits, const semantics::RuleContext& context) {
  DecodedScene d;
  d.source = read_bounded(m.source, sizeof m.source, "scene source");
  d.serial = m.serial;
  d.stamp_ns = m.stamp_ns;
  Scene& s = d.scene;
  s.name = read_bounded(m.name, sizeof m.name, "scene name");

  check_sequence(m.arms, semsafe_msg_MAX_ARMS, "scene arms");
  for (std::uint32_t i = 0; i < m.arms._length; ++i) s.arms.push_back(read_bounded(m.arms._buffer[i], 32, "scene arms[" + std::to_string(i) + "]"));
  if (!limits.arms.empty() && s.arms != limits.arms) fail(ErrorCode::kInvalidArgument, "scene arms", "do not match the cell's robots");

  check_sequence(m.objects, static_cast<std::uint32_t>(std::min(limits.max_objects, semsafe_msg_MAX_OBJECTS)), "scene objects");
  for (std::uint32_t i = 0; i < m.objects._length; ++i) {
    const semsafe_msg_SceneObject& mo = m.objects._buffer[i];
    const std::string w = "scene objects[" + std::to_string(i) + "]";
    semantics::SceneObject o;
    o.id = read_bounded(mo.id, sizeof mo.id, w + ".id");
    o.label = read_bounded(mo.label, sizeof mo.label, w + ".label");
    if (mo.attributes >> semantics::kNumAttributes) fail(ErrorCode::kInvalidArgument, w + ".attributes", "unknown attribute bits");
    o.attributes.bits = mo.attributes;
    o.pose = from_msg(mo.pose, w + ".pose");
    check_sequence(mo.vertices, semsafe_msg_MAX_HULL_VERTICES, w + ".vertices");
    if (mo.vertices._length < 4) fail(ErrorCode::kInvalidArgument, w + ".vertices", "fewer than 4 vertices");
    std::vector<geometry::Vec3> pts;
    for (std::uint32_t k = 0; k < mo.vertices._length; ++k) pts.push_back(from_msg(mo.vertices._buffer[k], w + ".vertices[" + std::to_string(k) + "]"));
    try {
      o.shape = geometry::ConvexPolytope::from_vertices(pts);
    } catch (const Error& e) {
      fail(e.code(), w + ".vertices", e.what());
    }
    // every sent point is a hull vertex (the sender sends hull vertices only): a point strictly
    // inside the hull of the others means the sample does not describe the convex polyhedron
    if (o.shape.num_vertices() != static_cast<int>(pts.size()))
      fail(ErrorCode::kInvalidArgument, w + ".vertices", std::to_string(pts.size() - static_cast<std::size_t>(o.shape.num_vertices())) +
                                                             " point(s) are not vertices of the convex hull (non-convex input)");
    const Eigen::Vector3d up = from_msg(mo.up_axis, w + ".up_axis");
    if (std::abs(up.norm() - 1.0) > 1e-6) fail(ErrorCode::kInvalidArgument, w + ".up_axis", "not a unit vector");
    o.up_axis = up.normalized();
    check_finite(mo.mass_kg, w + ".mass_kg");
    if (mo.mass_kg < 0.0) fail(ErrorCode::kInvalidArgument, w + ".mass_kg", "negative");
    o.mass_kg = mo.mass_kg;
    s.objects.push_back(std::move(o));
  }

  check_sequence(m.object_velocities, semsafe_msg_MAX_OBJECTS, "scene object_velocities");
  if (m.object_velocities._length != 0 && m.object_velocities._length != m.objects._length)
    fail(ErrorCode::kSizeMismatch, "scene object_velocities",
         std::to_string(m.object_velocities._length) + " velocities for " + std::to_string(m.objects._length) + " objects (expected 0 or one per object)");
  for (std::uint32_t i = 0; i < m.object_velocities._length; ++i)
    s.objects[i].velocity = from_msg(m.object_velocities._buffer[i], "scene object_velocities[" + std::to_string(i) + "]");

  check_sequence(m.grasps, semsafe_msg_MAX_ARMS, "scene grasps");
  for (std::uint32_t i = 0; i < m.grasps._length; ++i) {
    const semsafe_msg_Grasp& g = m.grasps._buffer[i];
    const std::string w = "scene grasps[" + std::to_string(i) + "]";
    if (g.arm < 0 || g.arm >= static_cast<int>(s.arms.size())) fail(ErrorCode::kInvalidArgument, w + ".arm", "out of range");
    if (g.object < 0 || g.object >= static_cast<int>(s.objects.size())) fail(ErrorCode::kInvalidArgument, w + ".object", "out of range");
    s.grasps.push_back({g.arm, g.object, from_msg(g.tcp_T_object, w + ".tcp_T_object")});
  }
  try {
    semantics::validate_scene(s, limits);
  } catch (const Error& e) {
    fail(e.code(), "scene", e.what());
  }

  // rules: grouped by (source, origin) in order of first appearance, then merged again
  check_sequence(m.rules, semsafe_msg_MAX_RULES, "scene rules");
  std::vector<semantics::SourcedRules> sources;
  for (std::uint32_t i = 0; i < m.rules._length; ++i) {
    const semsafe_msg_Rule& r = m.rules._buffer[i];
    const std::string w = "scene rules[" + std::to_string(i) + "]";
    Rule rule;
    if (r.type > static_cast<std::uint8_t>(RuleType::kSpeedNear)) fail(ErrorCode::kInvalidArgument, w + ".type", "unknown rule type");
    rule.type = static_cast<RuleType>(r.type);
    if (r.subject_kind > static_cast<std::uint8_t>(SubjectKind::kHeldObject)) fail(ErrorCode::kInvalidArgument, w + ".subject_kind", "unknown");
    rule.subject.kind = static_cast<SubjectKind>(r.subject_kind);
    if (r.subject_arm < 0 || r.subject_arm >= static_cast<int>(context.arms.size()) || r.subject_arm >= static_cast<int>(s.arms.size()))
      fail(ErrorCode::kInvalidArgument, w + ".subject_arm", "out of range");
    rule.subject.arm = r.subject_arm;
    const std::size_t nlinks = context.arms[static_cast<std::size_t>(r.subject_arm)].links.size();
    if (rule.subject.kind == SubjectKind::kLinks) {
      const std::uint64_t valid = nlinks >= 64 ? ~0ull : ((1ull << nlinks) - 1ull);
      if (r.subject_links == 0 || (r.subject_links & ~valid)) fail(ErrorCode::kInvalidArgument, w + ".subject_links", "empty or names links the arm does not have");
    } else if (r.subject_links != 0) {
      fail(ErrorCode::kInvalidArgument, w + ".subject_links", "set for a subject that is not a link set");
    }
    rule.subject.links = r.subject_links;
    rule.object = read_bounded(r.object, sizeof r.object, w + ".object");
    for (double v : {r.margin_m, r.max_tilt_rad, r.radius_m, r.v_max_mps}) check_finite(v, w + " parameters");
    auto zero_others = [&](bool margin, bool tilt, bool radius, bool vmax) {
      if ((!margin && r.margin_m != 0) || (!tilt && r.max_tilt_rad != 0) || (!radius && r.radius_m != 0) || (!vmax && r.v_max_mps != 0))
        fail(ErrorCode::kInvalidArgument, w, "a parameter its type does not use is not 0");
    };
    switch (rule.type) {
      case RuleType::kKeepOut:
      case RuleType::kNotAbove:
        if (!(r.margin_m >= 0 && r.margin_m <= 2)) fail(ErrorCode::kInvalidArgument, w + ".margin_m", "out of range [0, 2]");
        zero_others(true, false, false, false);
        break;
      case RuleType::kKeepUpright:
        if (!(r.max_tilt_rad > 0 && r.max_tilt_rad <= std::numbers::pi / 2)) fail(ErrorCode::kInvalidArgument, w + ".max_tilt_rad", "out of range (0, pi/2]");
        if (rule.subject.kind != SubjectKind::kHeldObject) fail(ErrorCode::kInvalidArgument, w, "keep_upright needs a held_object subject");
        if (!rule.object.empty()) fail(ErrorCode::kInvalidArgument, w + ".object", "keep_upright names no object");
        zero_others(false, true, false, false);
        break;
      case RuleType::kSpeedNear:
        if (!(r.radius_m > 0 && r.radius_m <= 5)) fail(ErrorCode::kInvalidArgument, w + ".radius_m", "out of range (0, 5]");
        if (!(r.v_max_mps >= 0 && r.v_max_mps <= 5)) fail(ErrorCode::kInvalidArgument, w + ".v_max_mps", "out of range [0, 5]");
        zero_others(false, false, true, true);
        break;
    }
    if (rule.type != RuleType::kKeepUpright && rule.object.empty()) fail(ErrorCode::kInvalidArgument, w + ".object", "missing");
    rule.margin_m = r.margin_m;
    rule.max_tilt_rad = r.max_tilt_rad;
    rule.radius_m = r.radius_m;
    rule.v_max_mps = r.v_max_mps;
    rule.reason = read_bounded(r.reason, sizeof r.reason, w + ".reason");
    if (r.source > static_cast<std::uint8_t>(RuleSource::kLlm)) fail(ErrorCode::kInvalidArgument, w + ".source", "unknown rule source");
    const RuleSource src = static_cast<RuleSource>(r.source);
    const std::string origin = read_bounded(r.origin, sizeof r.origin, w + ".origin");
    auto it = std::find_if(sources.begin(), sources.end(), [&](const semantics::SourcedRules& x) { return x.source == src && x.origin == origin; });
    if (it == sources.end()) {
      sources.push_back({src, origin, {}});
      it = sources.end() - 1;
    }
    it->rules.rules.push_back(std::move(rule));
  }
  if (m.has_limits) {
    semantics::SourcedRules lim{RuleSource::kExplicit, "dds:" + d.source, {}};
    lim.rules.has_limits = true;
    semantics::SafetyLimits& l = lim.rules.limits;
    auto set = [&](semantics::LimitSet& dst, const semsafe_msg_LimitSet& src, const std::string& w) {
      check_limit(src.tcp_speed_mps, 10, w + ".tcp_speed_mps");
      check_limit(src.elbow_speed_mps, 10, w + ".elbow_speed_mps");
      check_limit(src.momentum_kgmps, 1000, w + ".momentum_kgmps");
      dst = {src.tcp_speed_mps, src.elbow_speed_mps, src.momentum_kgmps};
    };
    set(l.normal, m.normal_limits, "scene normal_limits");
    set(l.reduced, m.reduced_limits, "scene reduced_limits");
    check_sequence(m.triggers, semsafe_msg_MAX_TRIGGERS, "scene triggers");
    for (std::uint32_t k = 0; k < m.triggers._length; ++k) {
      const semsafe_msg_TriggerPlane& t = m.triggers._buffer[k];
      const std::string w = "scene triggers[" + std::to_string(k) + "]";
      semantics::TriggerPlane& p = l.triggers[k];
      p.normal = from_msg(t.normal, w + ".normal");
      if (std::abs(p.normal.norm() - 1.0) > 1e-6) fail(ErrorCode::kInvalidArgument, w + ".normal", "not a unit vector");
      check_finite(t.offset, w + ".offset");
      p.offset = t.offset;
      p.arm_mask = t.arm_mask;
      const std::string name = read_bounded(t.name, sizeof t.name, w + ".name");
      std::memcpy(p.name.data(), name.c_str(), name.size() + 1);
    }
    l.num_triggers = static_cast<int>(m.triggers._length);
    sources.push_back(std::move(lim));
  } else if (m.triggers._length != 0) {
    fail(ErrorCode::kInvalidArgument, "scene triggers", "trigger planes without safety limits");
  }
  try {
    d.rules = semantics::merge_rules(sources, s);
  } catch (const Error& e) {
    fail(e.code(), "scene rules", e.what());
  }
  return d;
}

// --- command ----------------------------------------------------------------------------------

Iso3 ArmCommand::target_at(double t) const noexcept {
  if (num_waypoints <= 0) return Iso3::Identity();
  if (num_waypoints == 1 || t <= waypoints[0].time_from_start_s) return waypoints[0].tcp;
  for (int i = 1; i < num_waypoints; ++i) {
    const Waypoint& a = waypoints[static_cast<std::size_t>(i - 1)];
    const Waypoint& b = waypoints[static_cast<std::size_t>(i)];
    if (t < b.time_from_start_s) {
      const double s = (t - a.time_from_start_s) / (b.time_from_start_s - a.time_from_start_s);
      Iso3 out = Iso3::Identity();
      out.translation() = (1.0 - s) * a.tcp.translation() + s * b.tcp.translation();
      out.linear() = Eigen::Quaterniond(a.tcp.linear()).slerp(s, Eigen::Quaterniond(b.tcp.linear())).toRotationMatrix();
      return out;
    }
  }
  return waypoints[static_cast<std::size_t>(num_waypoints - 1)].tcp;
}

void encode_command(const ArmCommand& c, CommandSample& out) {
  out.msg = semsafe_msg_NominalCommand{};
  out.msg.arm = c.arm;
  out.msg.serial = c.serial;
  out.msg.stamp_ns = c.stamp_ns;
  out.msg.active = c.active;
  out.msg.reset_serial = c.reset_serial;
  out.waypoints_.clear();
  for (int i = 0; i < c.num_waypoints; ++i) {
    const Waypoint& w = c.waypoints[static_cast<std::size_t>(i)];
    semsafe_msg_Waypoint mw{};
    mw.tcp = to_msg(w.tcp);
    mw.time_from_start_s = w.time_from_start_s;
    out.waypoints_.push_back(mw);
  }
  out.msg.waypoints = {static_cast<std::uint32_t>(out.waypoints_.size()), static_cast<std::uint32_t>(out.waypoints_.size()),
                       out.waypoints_.data(), false};
}

ArmCommand decode_command(const semsafe_msg_NominalCommand& m, int num_arms) {
  ArmCommand c;
  if (m.arm < 0 || m.arm >= num_arms) fail(ErrorCode::kInvalidArgument, "command arm", "out of range (" + std::to_string(m.arm) + ")");
  c.arm = m.arm;
  c.serial = m.serial;
  c.stamp_ns = m.stamp_ns;
  c.active = m.active;
  c.reset_serial = m.reset_serial;
  check_sequence(m.waypoints, semsafe_msg_MAX_WAYPOINTS, "command waypoints");
  if (c.active && m.waypoints._length == 0) fail(ErrorCode::kInvalidArgument, "command waypoints", "an active command needs at least one waypoint");
  double last = -1.0;
  for (std::uint32_t i = 0; i < m.waypoints._length; ++i) {
    const semsafe_msg_Waypoint& w = m.waypoints._buffer[i];
    const std::string what = "command waypoints[" + std::to_string(i) + "]";
    Waypoint& out = c.waypoints[i];
    out.tcp = from_msg(w.tcp, what + ".tcp");
    check_finite(w.time_from_start_s, what + ".time_from_start_s");
    if (w.time_from_start_s < 0.0 || w.time_from_start_s <= last)
      fail(ErrorCode::kInvalidArgument, what + ".time_from_start_s", "negative or not strictly increasing");
    if (out.tcp.translation().norm() > 10.0) fail(ErrorCode::kInvalidArgument, what + ".tcp", "position farther than 10 m from the cell origin");
    last = w.time_from_start_s;
    out.time_from_start_s = w.time_from_start_s;
  }
  c.num_waypoints = static_cast<int>(m.waypoints._length);
  return c;
}

}  // namespace semsafe::dds
