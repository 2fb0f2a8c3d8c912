// C ABI: semantic scenes (C_sem) — create, publication from JSON or plain structs (the desc,
// object, grasp, rule and safety-limit conversions), rule names, attach to a filter.
#include "semsafe.h"

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "internal.hpp"
#include "semsafe/error.hpp"
#include "semsafe/filter.hpp"
#include "semsafe/geometry.hpp"
#include "semsafe/rules.hpp"
#include "semsafe/scene.hpp"
#include "semsafe/scene_buffer.hpp"

using namespace semsafe::capi;

namespace {

namespace sem = semsafe::semantics;

double stamp_or_now(const SceneHandle& h, double stamp_s) {
  if (!std::isfinite(stamp_s)) fail(SEMSAFE_ERR_NOT_FINITE, "stamp_s is not finite");
  return stamp_s <= 0.0 ? h.buffer.now_s() : stamp_s;
}

const char* subject_part(sem::SubjectKind k) {
  switch (k) {
    case sem::SubjectKind::kTool: return "tool";
    case sem::SubjectKind::kLinks: return "links";
    case sem::SubjectKind::kHeldObject: return "held_object";
  }
  return "?";
}

// Merges (explicit rules, built-in rules) against the scene and publishes; on any error nothing is
// published (SceneBuffer::publish compiles into the private back slot first).
void publish(SceneHandle& h, const sem::Scene& scene, sem::RuleSet* explicit_rules, double stamp_s) {
  std::vector<sem::SourcedRules> sources;
  if (explicit_rules != nullptr) sources.push_back({sem::RuleSource::kExplicit, "rules", std::move(*explicit_rules)});
  if (h.builtin) sources.push_back({sem::RuleSource::kBuiltIn, "builtin", sem::builtin_rules(scene)});
  const sem::MergedRules merged = sem::merge_rules(sources, scene);
  std::vector<std::string> names;
  for (const sem::MergedRule& r : merged.rules) {
    if (!r.active) continue;
    std::string nm = std::string(sem::rule_type_name(r.rule.type)) + "(" + h.context.arms[static_cast<std::size_t>(r.rule.subject.arm)].name +
                     "." + subject_part(r.rule.subject.kind);
    if (!r.rule.object.empty()) nm += ", " + r.rule.object;
    names.push_back(nm + ")");
  }
  if (names.size() > static_cast<std::size_t>(h.buffer.capacity().max_rules))
    fail(SEMSAFE_ERR_CAPACITY, num(names.size()) + " active merged rules exceed the scene's max_rules = " +
                                   num(h.buffer.capacity().max_rules));
  h.buffer.publish(scene, merged, stamp_s);
  h.rule_names = std::move(names);
}

void check_pose(const double* position, const double* rotation, const std::string& where, semsafe::Iso3& out) {
  if (!finite3(position)) fail(SEMSAFE_ERR_NOT_FINITE, where + ".position is not finite");
  for (int i = 0; i < 9; ++i)
    if (!std::isfinite(rotation[i])) fail(SEMSAFE_ERR_NOT_FINITE, where + ".rotation is not finite");
  const Eigen::Matrix3d R = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(rotation);
  if (!rotation_ok(R)) fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".rotation is not a rotation matrix (orthonormal, det +1, row-major)");
  out = semsafe::Iso3::Identity();
  out.linear() = R;
  out.translation() = semsafe::Vec3(position[0], position[1], position[2]);
}

bool in_range(double v, double lo, double hi, bool lo_open) { return (lo_open ? v > lo : v >= lo) && v <= hi; }

sem::LimitSet limit_set_from_struct(const semsafe_limit_set_t& in, const std::string& where) {
  struct Field {
    const char* name;
    double value, hi;
    double sem::LimitSet::*member;
  };
  const Field fields[] = {{"tcp_speed_mps", in.tcp_speed_mps, 10.0, &sem::LimitSet::tcp_speed_mps},
                          {"elbow_speed_mps", in.elbow_speed_mps, 10.0, &sem::LimitSet::elbow_speed_mps},
                          {"momentum_kgmps", in.momentum_kgmps, 1000.0, &sem::LimitSet::momentum_kgmps}};
  sem::LimitSet out;
  for (const Field& f : fields) {
    if (std::isnan(f.value)) fail(SEMSAFE_ERR_NOT_FINITE, where + "." + f.name + " is NaN");
    if (f.value == std::numeric_limits<double>::infinity()) continue;  // no limit
    if (!in_range(f.value, 0.0, f.hi, true))
      fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + "." + f.name + " = " + num(f.value) + " is outside (0, " + num(f.hi) + "] (+INFINITY = no limit)");
    out.*f.member = f.value;
  }
  return out;
}

sem::SafetyLimits limits_from_struct(const semsafe_safety_limits_t& in, std::size_t arms) {
  if (in.struct_size < kSafetyLimitsV1)
    fail(SEMSAFE_ERR_INVALID_ARGUMENT, "safety_limits.struct_size " + num(in.struct_size) + " is smaller than the oldest layout (" +
                                           num(kSafetyLimitsV1) + "); fill it with semsafe_safety_limits_default()");
  check_struct_tail(in, "safety_limits");
  if (in.trigger_count > static_cast<std::size_t>(sem::kMaxTriggerPlanes))
    fail(SEMSAFE_ERR_CAPACITY, "safety_limits: " + num(in.trigger_count) + " trigger planes exceed " + num(sem::kMaxTriggerPlanes));
  if (in.trigger_count > 0 && in.triggers == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "safety_limits.triggers is NULL");
  sem::SafetyLimits out;
  out.normal = limit_set_from_struct(in.normal, "safety_limits.normal");
  out.reduced = limit_set_from_struct(in.reduced, "safety_limits.reduced");
  const std::uint32_t arm_bits = arms >= 32 ? 0xffffffffu : (1u << arms) - 1u;
  for (std::size_t i = 0; i < in.trigger_count; ++i) {
    const semsafe_trigger_plane_t& t = in.triggers[i];
    const std::string where = "safety_limits.triggers[" + num(i) + "]";
    sem::TriggerPlane p;
    const std::string name = t.name != nullptr ? std::string(t.name) : "plane" + num(i);
    if (name.empty() || name.size() >= p.name.size()) fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".name must have 1..31 characters");
    std::memcpy(p.name.data(), name.data(), name.size());
    if (!finite3(t.normal) || !std::isfinite(t.offset)) fail(SEMSAFE_ERR_NOT_FINITE, where + ": normal / offset is not finite");
    const semsafe::Vec3 n(t.normal[0], t.normal[1], t.normal[2]);
    if (!(n.norm() > 1e-9)) fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".normal is zero");
    p.normal = n / n.norm();
    p.offset = t.offset / n.norm();
    if (t.arm_mask == 0) fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".arm_mask is empty (SEMSAFE_ALL_ARMS = every arm)");
    if (t.arm_mask != SEMSAFE_ALL_ARMS && (t.arm_mask & ~arm_bits) != 0)
      fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".arm_mask names an arm the cell does not have (" + num(arms) + " arms)");
    p.arm_mask = t.arm_mask;
    out.triggers[static_cast<std::size_t>(out.num_triggers++)] = p;
  }
  return out;
}

sem::Scene scene_from_desc(const SceneHandle& h, const semsafe_scene_desc_t& d, sem::RuleSet& rules) {
  if (d.struct_size < kSceneDescV1)
    fail(SEMSAFE_ERR_INVALID_ARGUMENT, "desc.struct_size " + num(d.struct_size) + " is smaller than the oldest layout (" +
                                           num(kSceneDescV1) + "); fill it with semsafe_scene_desc_default()");
  check_struct_tail(d, "desc");
  if (d.object_count > static_cast<std::size_t>(h.limits.max_objects))
    fail(SEMSAFE_ERR_CAPACITY, num(d.object_count) + " objects exceed the scene's max_objects = " + num(h.limits.max_objects));
  if (d.object_count > 0 && d.objects == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "desc.objects is NULL");
  if (d.grasp_count > 0 && d.grasps == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "desc.grasps is NULL");
  if (d.rule_count > 0 && d.rules == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "desc.rules is NULL");
  if (d.rule_count > 4096) fail(SEMSAFE_ERR_CAPACITY, num(d.rule_count) + " explicit rules exceed 4096");
  sem::Scene scene;
  scene.arms = h.limits.arms;
  const std::size_t arms = scene.arms.size();
  for (std::size_t i = 0; i < d.object_count; ++i) {
    const semsafe_scene_object_t& o = d.objects[i];
    const std::string where = "objects[" + num(i) + "]";
    if (o.id == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, where + ".id is NULL");
    sem::SceneObject so;
    so.id = o.id;
    so.label = o.label != nullptr ? o.label : o.id;
    if ((o.attributes & ~SEMSAFE_ATTR_ALL) != 0)
      fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + " ('" + so.id + "').attributes has unknown bits");
    so.attributes.bits = o.attributes;
    check_pose(o.position, o.rotation, where, so.pose);
    std::vector<semsafe::Vec3> pts;
    if (o.shape == SEMSAFE_SHAPE_BOX) {
      if (!finite3(o.box_size)) fail(SEMSAFE_ERR_NOT_FINITE, where + ".box_size is not finite");
      if (!(o.box_size[0] > 0 && o.box_size[1] > 0 && o.box_size[2] > 0))
        fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".box_size must be > 0");
      for (int c = 0; c < 8; ++c)
        pts.emplace_back((c & 1 ? 0.5 : -0.5) * o.box_size[0], (c & 2 ? 0.5 : -0.5) * o.box_size[1], (c & 4 ? 0.5 : -0.5) * o.box_size[2]);
    } else if (o.shape == SEMSAFE_SHAPE_VERTICES) {
      if (o.vertices == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, where + ".vertices is NULL");
      if (o.vertex_count < 4) fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + " needs at least 4 vertices");
      if (o.vertex_count > 256) fail(SEMSAFE_ERR_CAPACITY, where + " has more than 256 vertices");
      for (std::size_t v = 0; v < o.vertex_count; ++v) {
        if (!finite3(o.vertices + 3 * v)) fail(SEMSAFE_ERR_NOT_FINITE, where + " vertex " + num(v) + " is not finite");
        pts.emplace_back(o.vertices[3 * v], o.vertices[3 * v + 1], o.vertices[3 * v + 2]);
      }
    } else {
      fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".shape = " + num(o.shape) + " is not a semsafe_shape_kind_t");
    }
    try {
      so.shape = semsafe::geometry::ConvexPolytope::from_vertices(pts);
    } catch (const semsafe::Error& e) {
      fail(status_of(e.code()), where + ": " + e.what());
    }
    if (!finite3(o.up_axis)) fail(SEMSAFE_ERR_NOT_FINITE, where + ".up_axis is not finite");
    const semsafe::Vec3 up(o.up_axis[0], o.up_axis[1], o.up_axis[2]);
    if (!(up.norm() > 1e-9)) fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".up_axis is zero");
    so.up_axis = up.normalized();
    if (!std::isfinite(o.mass_kg)) fail(SEMSAFE_ERR_NOT_FINITE, where + ".mass_kg is not finite");
    if (o.mass_kg < 0) fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".mass_kg is negative");
    so.mass_kg = o.mass_kg;
    scene.objects.push_back(std::move(so));
  }
  for (std::size_t i = 0; i < d.grasp_count; ++i) {
    const semsafe_grasp_t& g = d.grasps[i];
    const std::string where = "grasps[" + num(i) + "]";
    if (g.arm < 0 || static_cast<std::size_t>(g.arm) >= arms)
      fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".arm = " + num(g.arm) + ", the cell has " + num(arms) + " arms");
    if (g.object < 0 || static_cast<std::size_t>(g.object) >= scene.objects.size())
      fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".object = " + num(g.object) + " is not an object index");
    sem::Grasp sg;
    sg.arm = g.arm;
    sg.object = g.object;
    check_pose(g.position, g.rotation, where, sg.tcp_T_object);
    scene.grasps.push_back(sg);
  }
  sem::validate_scene(scene, h.limits);
  for (std::size_t i = 0; i < d.rule_count; ++i) {
    const semsafe_rule_t& r = d.rules[i];
    const std::string where = "rules[" + num(i) + "]";
    sem::Rule rule;
    switch (r.kind) {
      case SEMSAFE_RULE_KEEP_OUT: rule.type = sem::RuleType::kKeepOut; break;
      case SEMSAFE_RULE_NOT_ABOVE: rule.type = sem::RuleType::kNotAbove; break;
      case SEMSAFE_RULE_KEEP_UPRIGHT: rule.type = sem::RuleType::kKeepUpright; break;
      case SEMSAFE_RULE_SPEED_NEAR: rule.type = sem::RuleType::kSpeedNear; break;
      default: fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".kind = " + num(r.kind) + " is not a semsafe_rule_kind_t");
    }
    switch (r.subject_kind) {
      case SEMSAFE_SUBJECT_TOOL: rule.subject.kind = sem::SubjectKind::kTool; break;
      case SEMSAFE_SUBJECT_LINKS: rule.subject.kind = sem::SubjectKind::kLinks; break;
      case SEMSAFE_SUBJECT_HELD_OBJECT: rule.subject.kind = sem::SubjectKind::kHeldObject; break;
      default: fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".subject_kind = " + num(r.subject_kind) + " is not a semsafe_subject_kind_t");
    }
    if (r.arm < 0 || static_cast<std::size_t>(r.arm) >= arms)
      fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".arm = " + num(r.arm) + ", the cell has " + num(arms) + " arms");
    rule.subject.arm = r.arm;
    if (rule.subject.kind == sem::SubjectKind::kLinks) {
      const std::size_t nl = std::min<std::size_t>(h.context.arms[static_cast<std::size_t>(r.arm)].links.size(), 64);
      if (r.links == 0) fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".links is empty");
      if (nl < 64 && (r.links >> nl) != 0)
        fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".links names a link beyond the arm's " + num(nl) + " links");
      rule.subject.links = r.links;
    }
    const double params[] = {r.margin_m, r.max_tilt_rad, r.radius_m, r.v_max_mps};
    for (double p : params)
      if (!std::isfinite(p)) fail(SEMSAFE_ERR_NOT_FINITE, where + " has a parameter that is not finite");
    if (rule.type == sem::RuleType::kKeepUpright) {
      if (rule.subject.kind != sem::SubjectKind::kHeldObject)
        fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ": keep_upright needs subject_kind SEMSAFE_SUBJECT_HELD_OBJECT");
      if (!in_range(r.max_tilt_rad, 0.0, 1.5707963267948966, true))
        fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".max_tilt_rad is outside (0, pi/2]");
      rule.max_tilt_rad = r.max_tilt_rad;
    } else {
      if (r.object < 0 || static_cast<std::size_t>(r.object) >= scene.objects.size())
        fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".object = " + num(r.object) + " is not an object index");
      rule.object = scene.objects[static_cast<std::size_t>(r.object)].id;
      if (rule.type == sem::RuleType::kSpeedNear) {
        if (!in_range(r.radius_m, 0.0, 5.0, true)) fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".radius_m is outside (0, 5]");
        if (!in_range(r.v_max_mps, 0.0, 5.0, false)) fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".v_max_mps is outside [0, 5]");
        rule.radius_m = r.radius_m;
        rule.v_max_mps = r.v_max_mps;
      } else {
        if (!in_range(r.margin_m, 0.0, 2.0, false)) fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".margin_m is outside [0, 2]");
        rule.margin_m = r.margin_m;
      }
    }
    rule.reason = where;
    rules.rules.push_back(std::move(rule));
  }
  if (SEMSAFE_HAS_FIELD(semsafe_scene_desc_t, d.struct_size, safety_limits) && d.safety_limits != nullptr) {
    rules.limits = limits_from_struct(*d.safety_limits, arms);
    rules.has_limits = true;
  }
  return scene;
}

}  // namespace

extern "C" {

// --- scenes --------------------------------------------------------------------------------------

double semsafe_steady_time_s(void) { return semsafe::semantics::steady_now_s(); }

void semsafe_scene_settings_default(semsafe_scene_settings_t* s) {
  if (s == nullptr) return;
  const semsafe::semantics::SceneCapacity cap;
  *s = semsafe_scene_settings_t{};
  s->struct_size = sizeof(semsafe_scene_settings_t);
  s->max_objects = cap.max_objects;
  s->max_rules = cap.max_rules;
  s->max_age_s = 0.5;
  s->builtin_rules = 1;
}

semsafe_status_t semsafe_scene_create(const semsafe_cell_t* cell_, const semsafe_scene_settings_t* settings, semsafe_scene_t** out,
                                      char* err, size_t err_len) {
  auto* cell = H(cell_);
  if (out != nullptr) *out = nullptr;
  return guarded(err, err_len, nullptr, 0, [&] {
    if (cell == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "cell is NULL");
    if (out == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "out is NULL");
    semsafe_scene_settings_t d;
    semsafe_scene_settings_default(&d);
    const semsafe_scene_settings_t& in = settings != nullptr ? *settings : d;
    if (in.struct_size < kSceneSettingsV1)
      fail(SEMSAFE_ERR_INVALID_ARGUMENT, "scene settings.struct_size " + num(in.struct_size) + " is smaller than the oldest layout (" +
                                             num(kSceneSettingsV1) + "); fill it with semsafe_scene_settings_default()");
    check_struct_tail(in, "scene settings");
    if (in.max_objects < 1 || in.max_objects > 1024)
      fail(SEMSAFE_ERR_INVALID_ARGUMENT, "scene settings.max_objects = " + num(in.max_objects) + " is outside [1, 1024]");
    if (in.max_rules < 1 || in.max_rules > 4096)
      fail(SEMSAFE_ERR_INVALID_ARGUMENT, "scene settings.max_rules = " + num(in.max_rules) + " is outside [1, 4096]");
    if (!std::isfinite(in.max_age_s)) fail(SEMSAFE_ERR_NOT_FINITE, "scene settings.max_age_s is not finite");
    if (in.max_age_s <= 0) fail(SEMSAFE_ERR_INVALID_ARGUMENT, "scene settings.max_age_s must be > 0");
    if (cell->cell.robots.size() > static_cast<std::size_t>(semsafe::semantics::kMaxArms))
      fail(SEMSAFE_ERR_CAPACITY, "the cell has more arms than the scene layer supports (" + num(semsafe::semantics::kMaxArms) + ")");
    semsafe::semantics::SceneCapacity cap;
    cap.max_objects = in.max_objects;
    cap.max_rules = in.max_rules;
    *out = C(new SceneHandle(cell->cell, cap, in.max_age_s, in.builtin_rules != 0));
  });
}

void semsafe_scene_destroy(semsafe_scene_t* scene) { delete H(scene); }

const char* semsafe_scene_last_error(const semsafe_scene_t* s) {
  return s == nullptr ? "semsafe_scene_last_error: scene is NULL" : H(s)->last_error;
}

semsafe_status_t semsafe_scene_set_json(semsafe_scene_t* s_, const char* scene_json, const char* rules_json, double stamp_s) {
  auto* h = H(s_);
  if (h == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  return guarded(h->last_error, sizeof h->last_error, nullptr, 0, [&] {
    if (scene_json == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "semsafe_scene_set_json: scene_json is NULL");
    const double stamp = stamp_or_now(*h, stamp_s);
    const sem::Scene scene = sem::parse_scene(scene_json, h->limits, "scene");
    if (rules_json != nullptr && *rules_json != '\0') {
      sem::RuleSet rules = sem::parse_rules(rules_json, h->context, &scene, "rules");
      publish(*h, scene, &rules, stamp);
    } else {
      publish(*h, scene, nullptr, stamp);
    }
  });
}

void semsafe_scene_object_default(semsafe_scene_object_t* o, const char* id) {
  if (o == nullptr) return;
  *o = semsafe_scene_object_t{};
  o->id = id;
  o->shape = SEMSAFE_SHAPE_BOX;
  o->rotation[0] = o->rotation[4] = o->rotation[8] = 1.0;
  o->box_size[0] = o->box_size[1] = o->box_size[2] = 0.1;
  o->up_axis[2] = 1.0;
}

void semsafe_safety_limits_default(semsafe_safety_limits_t* l) {
  if (l == nullptr) return;
  *l = semsafe_safety_limits_t{};
  l->struct_size = sizeof(semsafe_safety_limits_t);
  const double inf = std::numeric_limits<double>::infinity();
  l->normal = {inf, inf, inf};
  l->reduced = {inf, inf, inf};
}

void semsafe_scene_desc_default(semsafe_scene_desc_t* d) {
  if (d == nullptr) return;
  *d = semsafe_scene_desc_t{};
  d->struct_size = sizeof(semsafe_scene_desc_t);
  d->stamp_s = 0.0;
}

semsafe_status_t semsafe_scene_set(semsafe_scene_t* s_, const semsafe_scene_desc_t* desc) {
  auto* h = H(s_);
  if (h == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  return guarded(h->last_error, sizeof h->last_error, nullptr, 0, [&] {
    if (desc == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "semsafe_scene_set: desc is NULL");
    if (desc->struct_size >= kSceneDescV1 && !std::isfinite(desc->stamp_s)) fail(SEMSAFE_ERR_NOT_FINITE, "desc.stamp_s is not finite");
    sem::RuleSet rules;
    const sem::Scene scene = scene_from_desc(*h, *desc, rules);
    publish(*h, scene, &rules, stamp_or_now(*h, desc->stamp_s));
  });
}

semsafe_status_t semsafe_scene_published_count(const semsafe_scene_t* s_, uint64_t* count) {
  auto* h = H(s_);
  if (h == nullptr || count == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  *count = h->buffer.published_count();
  return SEMSAFE_OK;
}

semsafe_status_t semsafe_scene_set_max_age(semsafe_scene_t* s_, double max_age_s) {
  auto* h = H(s_);
  if (h == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  if (!std::isfinite(max_age_s)) return report(h->last_error, sizeof h->last_error, SEMSAFE_ERR_NOT_FINITE, "semsafe_scene_set_max_age: max_age_s is not finite");
  if (max_age_s <= 0) return report(h->last_error, sizeof h->last_error, SEMSAFE_ERR_INVALID_ARGUMENT, "semsafe_scene_set_max_age: max_age_s = %g must be > 0", max_age_s);
  h->buffer.set_max_age_s(max_age_s);
  return SEMSAFE_OK;
}

semsafe_status_t semsafe_scene_set_clock(semsafe_scene_t* s_, semsafe_clock_fn clock, void* user) {
  auto* h = H(s_);
  if (h == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  if (clock != nullptr && !std::isfinite(clock(user)))
    return report(h->last_error, sizeof h->last_error, SEMSAFE_ERR_NOT_FINITE, "semsafe_scene_set_clock: the clock returned a non-finite time");
  h->buffer.set_clock(clock, user);
  return SEMSAFE_OK;
}

double semsafe_scene_time_s(const semsafe_scene_t* s_) {
  const auto* h = H(s_);
  return h != nullptr ? h->buffer.now_s() : std::numeric_limits<double>::quiet_NaN();
}

semsafe_status_t semsafe_scene_rule_count(const semsafe_scene_t* s_, size_t* count) {
  auto* h = H(s_);
  if (h == nullptr || count == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  *count = h->rule_names.size();
  return SEMSAFE_OK;
}

const char* semsafe_scene_rule_name(const semsafe_scene_t* s_, size_t k) {
  auto* h = H(s_);
  if (h == nullptr || k >= h->rule_names.size()) return nullptr;
  return h->rule_names[k].c_str();
}

void semsafe_stale_policy_default(semsafe_stale_policy_t* p) {
  if (p == nullptr) return;
  const sem::StalePolicy d;
  *p = semsafe_stale_policy_t{};
  p->struct_size = sizeof(semsafe_stale_policy_t);
  p->extra_margin_m = d.extra_margin_m;
  p->speed_scale = d.speed_scale;
  p->force_reduced_limits = d.force_reduced_limits ? 1 : 0;
  p->tcp_speed_max_mps = d.limits.tcp_speed_mps;
  p->elbow_speed_max_mps = d.limits.elbow_speed_mps;
  p->momentum_max_kgmps = d.limits.momentum_kgmps;
  p->deceleration_mps2 = d.deceleration_mps2;
  p->object_speed_mps = d.object_speed_mps;
  p->margin_growth_max_m = d.margin_growth_max_m;
}

semsafe_status_t semsafe_filter_attach_scene(semsafe_filter_t* f_, semsafe_scene_t* s_, const semsafe_stale_policy_t* policy) {
  auto* f = H(f_);
  auto* h = H(s_);
  if (f == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  return guarded(f->last_error, sizeof f->last_error, nullptr, 0, [&] {
    if (h == nullptr) {  // detach
      if (f->scene != nullptr) f->scene->attached = nullptr;
      f->scene = nullptr;
      f->filter.attach_scene(nullptr);
      return;
    }
    semsafe_stale_policy_t d;
    semsafe_stale_policy_default(&d);
    const semsafe_stale_policy_t& in = policy != nullptr ? *policy : d;
    if (in.struct_size < kStalePolicyV1)
      fail(SEMSAFE_ERR_INVALID_ARGUMENT, "stale policy.struct_size " + num(in.struct_size) + " is smaller than the oldest layout (" +
                                             num(kStalePolicyV1) + "); fill it with semsafe_stale_policy_default()");
    check_struct_tail(in, "stale policy");
    if (h->attached != nullptr && h->attached != f)
      fail(SEMSAFE_ERR_WRONG_STATE, "semsafe_filter_attach_scene: the scene already feeds another filter (one reader per scene)");
    const semsafe::Cell& cell = f->filter.cell();
    bool same = cell.robots.size() == h->limits.arms.size();
    for (std::size_t a = 0; same && a < cell.robots.size(); ++a) same = cell.robots[a].name == h->limits.arms[a];
    if (!same) fail(SEMSAFE_ERR_INVALID_ARGUMENT, "semsafe_filter_attach_scene: the scene was made for a cell with other arms");
    sem::StalePolicy p;
    p.extra_margin_m = in.extra_margin_m;
    p.speed_scale = in.speed_scale;
    p.force_reduced_limits = in.force_reduced_limits != 0;
    if (in.struct_size >= sizeof(semsafe_stale_policy_t)) {  // the appended fields (an older caller: the defaults)
      p.limits = {in.tcp_speed_max_mps, in.elbow_speed_max_mps, in.momentum_max_kgmps};
      p.deceleration_mps2 = in.deceleration_mps2;
      p.object_speed_mps = in.object_speed_mps;
      p.margin_growth_max_m = in.margin_growth_max_m;
    } else if (in.struct_size > kStalePolicyV1) {
      fail(SEMSAFE_ERR_INVALID_ARGUMENT, "stale policy.struct_size " + num(in.struct_size) + " cuts a field in two (" + num(kStalePolicyV1) +
                                             " or " + num(sizeof(semsafe_stale_policy_t)) + ")");
    }
    sem::validate(p);  // every field's range, by name (before anything changes)
    if (f->scene != nullptr && f->scene != h) f->scene->attached = nullptr;
    f->filter.attach_scene(&h->buffer, p);
    f->scene = h;
    h->attached = f;
  });
}

}  // extern "C"
