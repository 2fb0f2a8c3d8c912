// Rules: the "semsafe.rules/1" reader/writer, safety limits and their trigger evaluation, merging
// with provenance, and the built-in common-sense rule base (table in README.md).
#include "semsafe/rules.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numbers>
#include <sstream>

#include "json_util.hpp"
#include "semsafe/error.hpp"
#include "semsafe/model.hpp"

namespace semsafe::semantics {

std::string_view rule_type_name(RuleType t) noexcept {
  switch (t) {
    case RuleType::kKeepOut: return "keep_out";
    case RuleType::kNotAbove: return "not_above";
    case RuleType::kKeepUpright: return "keep_upright";
    case RuleType::kSpeedNear: return "speed_near";
  }
  return "?";
}

std::string_view subject_kind_name(SubjectKind k) noexcept {
  switch (k) {
    case SubjectKind::kTool: return "tool";
    case SubjectKind::kLinks: return "links";
    case SubjectKind::kHeldObject: return "held_object";
  }
  return "?";
}

std::string_view rule_source_name(RuleSource s) noexcept {
  switch (s) {
    case RuleSource::kExplicit: return "explicit";
    case RuleSource::kBuiltIn: return "builtin";
    case RuleSource::kLlm: return "llm";
  }
  return "?";
}

LimitSet stricter(const LimitSet& a, const LimitSet& b) noexcept {
  return {std::min(a.tcp_speed_mps, b.tcp_speed_mps), std::min(a.elbow_speed_mps, b.elbow_speed_mps),
          std::min(a.momentum_kgmps, b.momentum_kgmps)};
}

ActiveLimits active_limits(const SafetyLimits& limits, bool reduced_flag, std::span<const Vec3> tcp_positions) noexcept {
  ActiveLimits out;
  const LimitSet reduced = stricter(limits.normal, limits.reduced);
  const int n = std::min(static_cast<int>(tcp_positions.size()), kMaxArms);
  const int planes = std::clamp(limits.num_triggers, 0, kMaxTriggerPlanes);
  for (int a = 0; a < kMaxArms; ++a) {
    bool red = reduced_flag;
    if (a < n) {
      const Vec3& p = tcp_positions[static_cast<std::size_t>(a)];
      for (int i = 0; i < planes; ++i) {
        const TriggerPlane& t = limits.triggers[static_cast<std::size_t>(i)];
        if (((t.arm_mask >> a) & 1u) == 0u) continue;
        // A NaN position counts as crossed: unknown TCP position → the conservative set.
        const double s = t.normal.dot(p) - t.offset;
        if (!(s <= 0.0)) {
          red = true;
          out.triggered_planes |= 1u << i;
        }
      }
    }
    out.reduced[static_cast<std::size_t>(a)] = red;
    out.arm[static_cast<std::size_t>(a)] = red ? reduced : limits.normal;
  }
  return out;
}

RuleContext RuleContext::for_cell(const Cell& cell) {
  RuleContext c;
  for (const CellRobot& r : cell.robots) {
    Arm a;
    a.name = r.name;
    for (int j = 0; j < r.model.dof(); ++j) a.links.push_back(r.model.link(j).name);
    c.arms.push_back(std::move(a));
  }
  return c;
}

int RuleContext::arm_index(std::string_view name) const noexcept {
  for (std::size_t i = 0; i < arms.size(); ++i)
    if (arms[i].name == name) return static_cast<int>(i);
  return -1;
}

namespace {

using detail::idx;
using detail::json;
using detail::JsonCtx;

constexpr std::size_t kMaxRulesPerDocument = 1024;

Subject parse_subject(const JsonCtx& c, const json& j, const std::string& p, const RuleContext& ctx) {
  c.only(j, p, {"arm", "part", "links"});
  Subject s;
  const std::string arm = c.str(c.req(j, p, "arm"), p + ".arm");
  s.arm = ctx.arm_index(arm);
  if (s.arm < 0) {
    std::string list;
    for (const auto& a : ctx.arms) list += (list.empty() ? "" : ", ") + a.name;
    c.fail(p + ".arm", "unknown arm \"" + arm + "\" (arms: " + list + ")");
  }
  const std::string part = c.str(c.req(j, p, "part"), p + ".part");
  if (part == "tool")
    s.kind = SubjectKind::kTool;
  else if (part == "links")
    s.kind = SubjectKind::kLinks;
  else if (part == "held_object")
    s.kind = SubjectKind::kHeldObject;
  else
    c.fail(p + ".part", "unknown part \"" + part + "\" (allowed: tool, links, held_object)");
  if (s.kind == SubjectKind::kLinks) {
    const std::string lp = p + ".links";
    const json& lj = c.arr(c.req(j, p, "links"), lp);
    if (lj.empty()) c.fail(lp, "empty link set");
    const auto& names = ctx.arms[static_cast<std::size_t>(s.arm)].links;
    for (std::size_t k = 0; k < lj.size(); ++k) {
      const std::string name = c.str(lj[k], idx(lp, k));
      const auto it = std::find(names.begin(), names.end(), name);
      if (it == names.end()) {
        std::string list;
        for (const auto& n : names) list += (list.empty() ? "" : ", ") + n;
        c.fail(idx(lp, k), "unknown link \"" + name + "\" of arm \"" + arm + "\" (links: " + list + ")");
      }
      const auto li = static_cast<int>(it - names.begin());
      if (li >= kMaxLinksPerArm) c.fail(idx(lp, k), "link index beyond 63", ErrorCode::kCapacity);
      const std::uint64_t bit = std::uint64_t{1} << li;
      if (s.links & bit) c.fail(idx(lp, k), "link \"" + name + "\" listed twice");
      s.links |= bit;
    }
  } else if (j.contains("links")) {
    c.fail(p + ".links", "links are only allowed with part \"links\"");
  }
  return s;
}

LimitSet parse_limit_set(const JsonCtx& c, const json& j, const std::string& p) {
  c.only(j, p, {"tcp_speed_mps", "elbow_speed_mps", "momentum_kgmps"});
  LimitSet l;
  if (j.contains("tcp_speed_mps")) l.tcp_speed_mps = c.num_in(j["tcp_speed_mps"], p + ".tcp_speed_mps", 0.0, 10.0, true);
  if (j.contains("elbow_speed_mps")) l.elbow_speed_mps = c.num_in(j["elbow_speed_mps"], p + ".elbow_speed_mps", 0.0, 10.0, true);
  if (j.contains("momentum_kgmps")) l.momentum_kgmps = c.num_in(j["momentum_kgmps"], p + ".momentum_kgmps", 0.0, 1000.0, true);
  return l;
}

SafetyLimits parse_limits(const JsonCtx& c, const json& j, const std::string& p, const RuleContext& ctx) {
  c.only(j, p, {"normal", "reduced", "reduced_triggers"});
  SafetyLimits l;
  if (j.contains("normal")) l.normal = parse_limit_set(c, j["normal"], p + ".normal");
  if (j.contains("reduced")) l.reduced = parse_limit_set(c, j["reduced"], p + ".reduced");
  if (j.contains("reduced_triggers")) {
    const std::string tp = p + ".reduced_triggers";
    const json& tj = c.arr(j["reduced_triggers"], tp);
    if (tj.size() > static_cast<std::size_t>(kMaxTriggerPlanes))
      c.fail(tp, "more than " + std::to_string(kMaxTriggerPlanes) + " trigger planes", ErrorCode::kCapacity);
    for (std::size_t i = 0; i < tj.size(); ++i) {
      const std::string q = idx(tp, i);
      c.only(tj[i], q, {"name", "normal", "offset", "arms"});
      TriggerPlane t;
      const std::string name = tj[i].contains("name") ? c.str(tj[i]["name"], q + ".name") : "plane" + std::to_string(i);
      if (name.size() >= t.name.size()) c.fail(q + ".name", "longer than 31 characters");
      std::memcpy(t.name.data(), name.data(), name.size());
      const Vec3 n = c.vec3(c.req(tj[i], q, "normal"), q + ".normal");
      if (n.norm() < 1e-9) c.fail(q + ".normal", "zero normal");
      // The offset is given for the normal as written; normalise both.
      const double off = c.num(c.req(tj[i], q, "offset"), q + ".offset");
      t.normal = n / n.norm();
      t.offset = off / n.norm();
      if (tj[i].contains("arms")) {
        t.arm_mask = 0;
        const json& aj = c.arr(tj[i]["arms"], q + ".arms");
        if (aj.empty()) c.fail(q + ".arms", "empty arm list (omit the field for all arms)");
        for (std::size_t k = 0; k < aj.size(); ++k) {
          const std::string arm = c.str(aj[k], idx(q + ".arms", k));
          const int a = ctx.arm_index(arm);
          if (a < 0) c.fail(idx(q + ".arms", k), "unknown arm \"" + arm + "\"");
          t.arm_mask |= 1u << a;
        }
      }
      l.triggers[static_cast<std::size_t>(l.num_triggers++)] = t;
    }
  }
  return l;
}

RuleSet parse_rules_json(const json& root, const RuleContext& ctx, const Scene* scene, const JsonCtx& c) {
  c.format(root, "semsafe.rules/1");
  c.only(root, "$", {"format", "notes", "rules", "safety_limits"});
  c.notes(root, "$");
  RuleSet out;
  if (root.contains("rules")) {
    const json& rj = c.arr(root["rules"], "$.rules");
    if (rj.size() > kMaxRulesPerDocument)
      c.fail("$.rules", "more than " + std::to_string(kMaxRulesPerDocument) + " rules", ErrorCode::kCapacity);
    for (std::size_t i = 0; i < rj.size(); ++i) {
      const std::string p = idx("$.rules", i);
      if (!rj[i].is_object()) c.fail(p, "expected an object");
      const std::string type = c.str(c.req(rj[i], p, "type"), p + ".type");
      Rule r;
      if (type == "keep_out" || type == "not_above") {
        r.type = type == "keep_out" ? RuleType::kKeepOut : RuleType::kNotAbove;
        c.only(rj[i], p, {"type", "subject", "object", "margin_m", "reason"});
        r.margin_m = c.num_in(c.req(rj[i], p, "margin_m"), p + ".margin_m", 0.0, 2.0);
      } else if (type == "keep_upright") {
        r.type = RuleType::kKeepUpright;
        c.only(rj[i], p, {"type", "subject", "max_tilt_rad", "reason"});
        r.max_tilt_rad = c.num_in(c.req(rj[i], p, "max_tilt_rad"), p + ".max_tilt_rad", 0.0, std::numbers::pi / 2, true);
      } else if (type == "speed_near") {
        r.type = RuleType::kSpeedNear;
        c.only(rj[i], p, {"type", "subject", "object", "radius_m", "v_max_mps", "reason"});
        r.radius_m = c.num_in(c.req(rj[i], p, "radius_m"), p + ".radius_m", 0.0, 5.0, true);
        r.v_max_mps = c.num_in(c.req(rj[i], p, "v_max_mps"), p + ".v_max_mps", 0.0, 5.0);
      } else {
        c.fail(p + ".type", "unknown rule type \"" + type + "\" (allowed: keep_out, not_above, keep_upright, speed_near)");
      }
      r.subject = parse_subject(c, c.req(rj[i], p, "subject"), p + ".subject", ctx);
      if (r.type == RuleType::kKeepUpright && r.subject.kind != SubjectKind::kHeldObject)
        c.fail(p + ".subject.part", "keep_upright applies to a held object only (part \"held_object\")");
      if (r.type != RuleType::kKeepUpright) {
        r.object = c.str(c.req(rj[i], p, "object"), p + ".object");
        if (!detail::valid_id(r.object)) c.fail(p + ".object", "invalid object id \"" + r.object + "\"");
        if (scene && scene->object_index(r.object) < 0) c.fail(p + ".object", "unknown object \"" + r.object + "\"");
      }
      r.reason = rj[i].contains("reason") ? c.str(rj[i]["reason"], p + ".reason") : p;
      if (r.reason.size() > 500) c.fail(p + ".reason", "longer than 500 characters");
      out.rules.push_back(std::move(r));
    }
  }
  if (root.contains("safety_limits")) {
    out.has_limits = true;
    out.limits = parse_limits(c, root["safety_limits"], "$.safety_limits", ctx);
  }
  return out;
}

std::string subject_string(const Subject& s, const RuleContext* ctx) {
  std::string arm = ctx && s.arm >= 0 && s.arm < static_cast<int>(ctx->arms.size()) ? ctx->arms[static_cast<std::size_t>(s.arm)].name
                                                                                       : "arm" + std::to_string(s.arm);
  std::string out = arm + "." + std::string(subject_kind_name(s.kind));
  if (s.kind == SubjectKind::kLinks) {
    out += "[";
    bool first = true;
    for (int j = 0; j < kMaxLinksPerArm; ++j)
      if ((s.links >> j) & 1u) {
        const auto& names = ctx ? ctx->arms[static_cast<std::size_t>(s.arm)].links : std::vector<std::string>{};
        out += (first ? "" : ",") + (j < static_cast<int>(names.size()) ? names[static_cast<std::size_t>(j)] : std::to_string(j));
        first = false;
      }
    out += "]";
  }
  return out;
}

bool same_key(const Rule& a, const Rule& b) { return a.type == b.type && a.subject == b.subject && a.object == b.object; }

// Makes `into` at least as strict as `r`.
void tighten(Rule& into, const Rule& r) {
  into.margin_m = std::max(into.margin_m, r.margin_m);
  into.max_tilt_rad = std::min(into.max_tilt_rad, r.max_tilt_rad);
  into.radius_m = std::max(into.radius_m, r.radius_m);
  into.v_max_mps = std::min(into.v_max_mps, r.v_max_mps);
}

}  // namespace

RuleSet parse_rules(std::string_view json_text, const RuleContext& context, const Scene* scene, const std::string& origin) {
  const JsonCtx c{origin};
  return parse_rules_json(detail::parse_text(json_text, origin), context, scene, c);
}

RuleSet load_rules_file(const std::string& path, const RuleContext& context, const Scene* scene) {
  return parse_rules(detail::read_text_file(path), context, scene, path);
}

std::string to_json(const RuleSet& rs, const RuleContext& ctx) {
  json root;
  root["format"] = "semsafe.rules/1";
  root["rules"] = json::array();
  for (const Rule& r : rs.rules) {
    json j;
    j["type"] = std::string(rule_type_name(r.type));
    json s;
    s["arm"] = ctx.arms.at(static_cast<std::size_t>(r.subject.arm)).name;
    s["part"] = std::string(subject_kind_name(r.subject.kind));
    if (r.subject.kind == SubjectKind::kLinks) {
      s["links"] = json::array();
      for (int k = 0; k < kMaxLinksPerArm; ++k)
        if ((r.subject.links >> k) & 1u) s["links"].push_back(ctx.arms.at(static_cast<std::size_t>(r.subject.arm)).links.at(static_cast<std::size_t>(k)));
    }
    j["subject"] = s;
    switch (r.type) {
      case RuleType::kKeepOut:
      case RuleType::kNotAbove:
        j["object"] = r.object;
        j["margin_m"] = r.margin_m;
        break;
      case RuleType::kKeepUpright: j["max_tilt_rad"] = r.max_tilt_rad; break;
      case RuleType::kSpeedNear:
        j["object"] = r.object;
        j["radius_m"] = r.radius_m;
        j["v_max_mps"] = r.v_max_mps;
        break;
    }
    if (!r.reason.empty()) j["reason"] = r.reason;
    root["rules"].push_back(j);
  }
  if (rs.has_limits) {
    auto set_json = [](const LimitSet& l) {
      json j = json::object();
      if (std::isfinite(l.tcp_speed_mps)) j["tcp_speed_mps"] = l.tcp_speed_mps;
      if (std::isfinite(l.elbow_speed_mps)) j["elbow_speed_mps"] = l.elbow_speed_mps;
      if (std::isfinite(l.momentum_kgmps)) j["momentum_kgmps"] = l.momentum_kgmps;
      return j;
    };
    json l;
    l["normal"] = set_json(rs.limits.normal);
    l["reduced"] = set_json(rs.limits.reduced);
    l["reduced_triggers"] = json::array();
    for (int i = 0; i < rs.limits.num_triggers; ++i) {
      const TriggerPlane& t = rs.limits.triggers[static_cast<std::size_t>(i)];
      json tj{{"name", std::string(t.name.data())}, {"normal", {t.normal.x(), t.normal.y(), t.normal.z()}}, {"offset", t.offset}};
      if (t.arm_mask != 0xffffffffu) {
        tj["arms"] = json::array();
        for (std::size_t a = 0; a < ctx.arms.size(); ++a)
          if ((t.arm_mask >> a) & 1u) tj["arms"].push_back(ctx.arms[a].name);
      }
      l["reduced_triggers"].push_back(tj);
    }
    root["safety_limits"] = l;
  }
  return root.dump(2);
}

MergedRules merge_rules(std::span<const SourcedRules> sources, const Scene& scene) {
  MergedRules out;
  bool first_limits = true;
  for (const SourcedRules& src : sources) {
    for (std::size_t i = 0; i < src.rules.rules.size(); ++i) {
      const Rule& r = src.rules.rules[i];
      int obj = -1;
      if (r.type != RuleType::kKeepUpright) {
        obj = scene.object_index(r.object);
        if (obj < 0)
          throw Error(ErrorCode::kParse, src.origin + ": rules[" + std::to_string(i) + "]: unknown object \"" + r.object +
                                             "\" (not in scene \"" + scene.name + "\")");
      }
      if (r.subject.arm < 0 || r.subject.arm >= static_cast<int>(scene.arms.size()))
        throw Error(ErrorCode::kInvalidArgument, src.origin + ": rules[" + std::to_string(i) + "]: subject arm out of range");
      Provenance pv{src.source, src.origin, r.reason, r.margin_m, r.max_tilt_rad, r.radius_m, r.v_max_mps};
      auto it = std::find_if(out.rules.begin(), out.rules.end(), [&](const MergedRule& m) { return same_key(m.rule, r); });
      if (it == out.rules.end()) {
        MergedRule m;
        m.rule = r;
        m.object_index = obj;
        m.sources.push_back(std::move(pv));
        out.rules.push_back(std::move(m));
      } else {
        tighten(it->rule, r);
        it->sources.push_back(std::move(pv));
      }
    }
    if (src.rules.has_limits) {
      const SafetyLimits& l = src.rules.limits;
      out.limit_sources.push_back(Provenance{src.source, src.origin, "safety_limits", 0, 0, 0, 0});
      if (first_limits) {
        out.limits.normal = l.normal;
        out.limits.reduced = l.reduced;
        first_limits = false;
      } else {
        out.limits.normal = stricter(out.limits.normal, l.normal);
        out.limits.reduced = stricter(out.limits.reduced, l.reduced);
      }
      for (int k = 0; k < l.num_triggers; ++k) {
        const TriggerPlane& t = l.triggers[static_cast<std::size_t>(k)];
        bool dup = false;
        for (int e = 0; e < out.limits.num_triggers; ++e) {
          TriggerPlane& u = out.limits.triggers[static_cast<std::size_t>(e)];
          if ((u.normal - t.normal).norm() < 1e-12 && std::abs(u.offset - t.offset) < 1e-12) {
            u.arm_mask |= t.arm_mask;  // more arms triggered = stricter
            dup = true;
          }
        }
        if (dup) continue;
        if (out.limits.num_triggers >= kMaxTriggerPlanes)
          throw Error(ErrorCode::kCapacity, src.origin + ": safety_limits: the merged limits need more than " +
                                                std::to_string(kMaxTriggerPlanes) + " trigger planes");
        out.limits.triggers[static_cast<std::size_t>(out.limits.num_triggers++)] = t;
      }
    }
  }
  // Activity in this scene.
  for (MergedRule& m : out.rules) {
    const int arm = m.rule.subject.arm;
    const int held = scene.held_by(arm);
    if (m.rule.subject.kind == SubjectKind::kHeldObject && held < 0) {
      m.active = false;
      m.inactive_reason = "arm \"" + scene.arms[static_cast<std::size_t>(arm)] + "\" holds nothing";
    } else if (m.object_index >= 0 && m.object_index == held) {
      m.active = false;
      m.inactive_reason = "object \"" + m.rule.object + "\" is held by the subject's own arm";
    }
  }
  return out;
}

std::string MergedRules::describe(const RuleContext& ctx) const {
  std::ostringstream ss;
  for (const MergedRule& m : rules) {
    ss << rule_type_name(m.rule.type) << "(" << subject_string(m.rule.subject, &ctx);
    if (!m.rule.object.empty()) ss << ", " << m.rule.object;
    ss << ")";
    switch (m.rule.type) {
      case RuleType::kKeepOut:
      case RuleType::kNotAbove: ss << " margin_m=" << m.rule.margin_m; break;
      case RuleType::kKeepUpright: ss << " max_tilt_rad=" << m.rule.max_tilt_rad; break;
      case RuleType::kSpeedNear: ss << " radius_m=" << m.rule.radius_m << " v_max_mps=" << m.rule.v_max_mps; break;
    }
    ss << (m.active ? " active" : " INACTIVE (" + m.inactive_reason + ")") << " sources:";
    for (const Provenance& p : m.sources) ss << " [" << rule_source_name(p.source) << " " << p.origin << ": " << p.reason << "]";
    ss << "\n";
  }
  auto lim = [&](const char* name, const LimitSet& l) {
    ss << name << ": tcp_speed_mps=" << l.tcp_speed_mps << " elbow_speed_mps=" << l.elbow_speed_mps
       << " momentum_kgmps=" << l.momentum_kgmps << "\n";
  };
  lim("limits.normal", limits.normal);
  lim("limits.reduced", stricter(limits.normal, limits.reduced));
  for (int i = 0; i < limits.num_triggers; ++i) {
    const TriggerPlane& t = limits.triggers[static_cast<std::size_t>(i)];
    ss << "limits.trigger " << t.name.data() << ": normal=(" << t.normal.transpose() << ") offset=" << t.offset << "\n";
  }
  return ss.str();
}

RuleSet builtin_rules(const Scene& scene, const RuleBaseParams& prm) {
  RuleSet out;
  auto add = [&](RuleType type, SubjectKind kind, int arm, const std::string& object, const char* reason) -> Rule& {
    Rule r;
    r.type = type;
    r.subject = Subject{kind, arm, 0};
    r.object = object;
    r.reason = reason;
    out.rules.push_back(std::move(r));
    return out.rules.back();
  };
  const int arms = static_cast<int>(scene.arms.size());
  for (int a = 0; a < arms; ++a) {
    const int h = scene.held_by(a);
    // Rules on the held object as subject.
    if (h >= 0) {
      const AttributeSet ha = scene.objects[static_cast<std::size_t>(h)].attributes;
      if (ha.has(Attribute::kLiquid))
        add(RuleType::kKeepUpright, SubjectKind::kHeldObject, a, "", "liquid_held_upright").max_tilt_rad = prm.upright_tilt_rad;
      for (int o = 0; o < static_cast<int>(scene.objects.size()); ++o) {
        if (o == h) continue;
        const SceneObject& obj = scene.objects[static_cast<std::size_t>(o)];
        const AttributeSet oa = obj.attributes;
        if (ha.has(Attribute::kLiquid) && oa.has(Attribute::kElectronic))
          add(RuleType::kNotAbove, SubjectKind::kHeldObject, a, obj.id, "liquid_held_over_electronic").margin_m = prm.spill_margin_m;
        else if (ha.has(Attribute::kLiquid) && oa.has(Attribute::kContainer))
          add(RuleType::kNotAbove, SubjectKind::kHeldObject, a, obj.id, "liquid_held_over_container").margin_m = prm.spill_margin_m;
        else if (ha.has(Attribute::kLiquid) && oa.has(Attribute::kFood))
          add(RuleType::kNotAbove, SubjectKind::kHeldObject, a, obj.id, "liquid_held_over_food").margin_m = prm.spill_margin_m;
        if (ha.has(Attribute::kDense) && oa.has(Attribute::kFragile))
          add(RuleType::kNotAbove, SubjectKind::kHeldObject, a, obj.id, "dense_held_over_fragile").margin_m = prm.drop_margin_m;
        if (oa.has(Attribute::kHot))
          add(RuleType::kKeepOut, SubjectKind::kHeldObject, a, obj.id, "hot_keep_out").margin_m = prm.hot_margin_m;
        if (oa.has(Attribute::kHuman))
          add(RuleType::kKeepOut, SubjectKind::kHeldObject, a, obj.id, "human_keep_out").margin_m = prm.human_margin_m;
      }
    }
    // Rules on the tool as subject (never about the arm's own payload).
    for (int o = 0; o < static_cast<int>(scene.objects.size()); ++o) {
      if (o == h) continue;
      const SceneObject& obj = scene.objects[static_cast<std::size_t>(o)];
      const AttributeSet oa = obj.attributes;
      if (oa.has(Attribute::kHot)) add(RuleType::kKeepOut, SubjectKind::kTool, a, obj.id, "hot_keep_out").margin_m = prm.hot_margin_m;
      if (oa.has(Attribute::kSharp)) {
        add(RuleType::kKeepOut, SubjectKind::kTool, a, obj.id, "sharp_keep_out").margin_m = prm.sharp_margin_m;
        Rule& r = add(RuleType::kSpeedNear, SubjectKind::kTool, a, obj.id, "sharp_speed_near");
        r.radius_m = prm.sharp_radius_m;
        r.v_max_mps = prm.sharp_v_max_mps;
      }
      if (oa.has(Attribute::kHuman)) {
        add(RuleType::kKeepOut, SubjectKind::kTool, a, obj.id, "human_keep_out").margin_m = prm.human_margin_m;
        Rule& r = add(RuleType::kSpeedNear, SubjectKind::kTool, a, obj.id, "human_speed_near");
        r.radius_m = prm.human_radius_m;
        r.v_max_mps = prm.human_v_max_mps;
      }
    }
  }
  return out;
}

}  // namespace semsafe::semantics
