// Compiled scene (fixed-capacity barrier data) and the SceneBuffer hand-over (scene_buffer.hpp).
#include "semsafe/scene_buffer.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <string>
#include <utility>

#include "semsafe/error.hpp"

namespace semsafe::semantics {

void validate(const StalePolicy& p) {
  const auto check = [](const char* name, double v, bool inf_ok) {
    if (std::isnan(v) || (std::isinf(v) && !(inf_ok && v > 0.0)))
      throw Error(ErrorCode::kNotFinite, std::string("stale policy.") + name + " is not finite");
  };
  const auto bad = [](const char* what) { throw Error(ErrorCode::kInvalidArgument, std::string("stale policy.") + what); };
  for (const auto& [name, v] : {std::pair{"extra_margin_m", p.extra_margin_m}, {"ramp_s", p.ramp_s}, {"deceleration_mps2", p.deceleration_mps2},
                                {"object_speed_mps", p.object_speed_mps}, {"margin_growth_max_m", p.margin_growth_max_m}}) {
    check(name, v, false);
    if (v < 0.0) bad((std::string(name) + " must be >= 0").c_str());
  }
  check("speed_scale", p.speed_scale, false);
  if (!(p.speed_scale > 0.0 && p.speed_scale <= 1.0)) bad("speed_scale must be in (0, 1]");
  for (const auto& [name, v] : {std::pair{"tcp_speed_mps", p.limits.tcp_speed_mps}, {"elbow_speed_mps", p.limits.elbow_speed_mps},
                                {"momentum_kgmps", p.limits.momentum_kgmps}}) {
    check(name, v, true);
    if (!(v > 0.0)) bad((std::string(name) + " must be > 0 (infinity: none)").c_str());
  }
}

static_assert(std::atomic<double>::is_always_lock_free, "SceneBuffer needs a lock-free atomic<double>");
static_assert(std::atomic<std::uint32_t>::is_always_lock_free, "TripleBuffer needs a lock-free atomic<uint32_t>");
// CompiledObject/SafetyLimits hold fixed-size Eigen members (not trivially copyable, but copying
// them never allocates — tests/semantics proves it with the allocation counter).
static_assert(std::is_trivially_copyable_v<CompiledRule>, "CompiledRule must copy without allocating");

double steady_now_s() noexcept {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

CompiledScene::CompiledScene(const SceneCapacity& capacity) : capacity_(capacity) {
  if (capacity.max_objects < 0 || capacity.max_rules < 0)
    throw Error(ErrorCode::kInvalidArgument, "SceneCapacity: negative capacity");
  objects_.resize(static_cast<std::size_t>(capacity.max_objects));
  rules_.resize(static_cast<std::size_t>(capacity.max_rules));
  held_object.fill(-1);
}

void CompiledScene::clear() noexcept {
  num_objects_ = 0;
  num_rules_ = 0;
  num_arms = 0;
  held_object.fill(-1);
  limits = SafetyLimits{};
  user_tag = 0;
}

CompiledObject& CompiledScene::add_object() {
  if (num_objects_ >= capacity_.max_objects)
    throw Error(ErrorCode::kCapacity, "compiled scene: more than " + std::to_string(capacity_.max_objects) + " objects");
  CompiledObject& o = objects_[static_cast<std::size_t>(num_objects_++)];
  o = CompiledObject{};
  return o;
}

CompiledRule& CompiledScene::add_rule() {
  if (num_rules_ >= capacity_.max_rules)
    throw Error(ErrorCode::kCapacity, "compiled scene: more than " + std::to_string(capacity_.max_rules) + " active rules");
  CompiledRule& r = rules_[static_cast<std::size_t>(num_rules_++)];
  r = CompiledRule{};
  return r;
}

void CompiledScene::copy_from(const CompiledScene& other) {
  if (other.num_objects_ > capacity_.max_objects || other.num_rules_ > capacity_.max_rules)
    throw Error(ErrorCode::kCapacity, "compiled scene does not fit the destination capacity");
  sequence = other.sequence;
  stamp_s = other.stamp_s;
  num_arms = other.num_arms;
  held_object = other.held_object;
  limits = other.limits;
  user_tag = other.user_tag;
  num_objects_ = other.num_objects_;
  num_rules_ = other.num_rules_;
  std::copy_n(other.objects_.begin(), num_objects_, objects_.begin());
  std::copy_n(other.rules_.begin(), num_rules_, rules_.begin());
}

geometry::ConvexPolytope CompiledScene::world_shape(int i, std::span<const Iso3> tcp_poses) const noexcept {
  if (i < 0 || i >= num_objects_) return {};
  const CompiledObject& o = objects_[static_cast<std::size_t>(i)];
  if (o.held_by < 0) return o.shape;
  if (o.held_by >= static_cast<int>(tcp_poses.size())) return {};
  const Iso3& t = tcp_poses[static_cast<std::size_t>(o.held_by)];
  return o.shape.transformed(t.linear(), t.translation());
}

namespace {
template <std::size_t N>
void copy_name(std::array<char, N>& dst, const std::string& s) {
  const std::size_t n = std::min(s.size(), N - 1);
  std::memcpy(dst.data(), s.data(), n);
  dst[n] = '\0';
}
}  // namespace

void compile_scene(const Scene& scene, const MergedRules& rules, double stamp_s, CompiledScene& out) {
  SceneLimits lim;
  lim.max_objects = out.capacity().max_objects;
  validate_scene(scene, lim);
  if (!std::isfinite(stamp_s)) throw Error(ErrorCode::kNotFinite, "compile_scene: stamp_s is not finite");
  out.clear();
  out.stamp_s = stamp_s;
  out.num_arms = static_cast<int>(scene.arms.size());
  out.limits = rules.limits;
  for (const Grasp& g : scene.grasps) out.held_object[static_cast<std::size_t>(g.arm)] = g.object;
  for (std::size_t i = 0; i < scene.objects.size(); ++i) {
    const SceneObject& so = scene.objects[i];
    CompiledObject& o = out.add_object();
    copy_name(o.id, so.id);
    o.attributes = so.attributes;
    o.mass_kg = so.mass_kg;
    o.held_by = scene.holder_of(static_cast<int>(i));
    o.velocity = o.held_by >= 0 ? Vec3::Zero() : so.velocity;
    Iso3 place = so.pose;
    if (o.held_by >= 0)
      for (const Grasp& g : scene.grasps)
        if (g.object == static_cast<int>(i)) place = g.tcp_T_object;
    o.shape = so.shape.transformed(place.linear(), place.translation());
    o.up_axis = place.linear() * so.up_axis;
    const geometry::ConvexPolytope world = so.shape.transformed(so.pose.linear(), so.pose.translation());
    o.aabb_min = Vec3::Constant(std::numeric_limits<double>::infinity());
    o.aabb_max = -o.aabb_min;
    for (int v = 0; v < world.num_vertices(); ++v) {
      o.aabb_min = o.aabb_min.cwiseMin(world.vertex(v));
      o.aabb_max = o.aabb_max.cwiseMax(world.vertex(v));
    }
  }
  for (std::size_t k = 0; k < rules.rules.size(); ++k) {
    const MergedRule& m = rules.rules[k];
    if (!m.active) continue;
    const std::string where = "compile_scene: merged rule " + std::to_string(k) + ": ";
    const Rule& r = m.rule;
    if (r.subject.arm < 0 || r.subject.arm >= out.num_arms) throw Error(ErrorCode::kInvalidArgument, where + "subject arm out of range");
    if (r.type != RuleType::kKeepUpright) {
      if (m.object_index < 0 || m.object_index >= static_cast<int>(scene.objects.size()) ||
          scene.objects[static_cast<std::size_t>(m.object_index)].id != r.object)
        throw Error(ErrorCode::kInvalidArgument, where + "object \"" + r.object + "\" does not match the scene (merged for another scene?)");
    }
    const int held = scene.held_by(r.subject.arm);
    if (r.subject.kind == SubjectKind::kHeldObject && held < 0)
      throw Error(ErrorCode::kInvalidArgument, where + "held-object subject but the arm holds nothing (merged for another scene?)");
    CompiledRule& c = out.add_rule();
    c.type = r.type;
    c.subject = r.subject;
    c.object = r.type == RuleType::kKeepUpright ? -1 : m.object_index;
    c.subject_object = r.subject.kind == SubjectKind::kHeldObject ? held : -1;
    c.margin_m = r.margin_m;
    c.max_tilt_rad = r.max_tilt_rad;
    c.radius_m = r.radius_m;
    c.v_max_mps = r.v_max_mps;
    for (const Provenance& p : m.sources) c.source_mask = static_cast<std::uint8_t>(c.source_mask | (1u << static_cast<unsigned>(p.source)));
    std::string subject = scene.arms[static_cast<std::size_t>(r.subject.arm)] + "." +
                          (r.subject.kind == SubjectKind::kTool        ? std::string("tool")
                           : r.subject.kind == SubjectKind::kLinks     ? std::string("links")
                                                                       : "held:" + scene.objects[static_cast<std::size_t>(held)].id);
    std::string name = std::string(rule_type_name(r.type)) + "(" + subject + (r.object.empty() ? "" : ", " + r.object) + ")";
    copy_name(c.name, name);
  }
}

SceneBuffer::SceneBuffer(const SceneCapacity& capacity, double max_age_s)
    : capacity_(capacity), buffer_(CompiledScene(capacity)), max_age_s_(max_age_s) {
  if (!(max_age_s > 0.0)) throw Error(ErrorCode::kInvalidArgument, "SceneBuffer: max_age_s must be > 0");
}

std::uint64_t SceneBuffer::publish(const Scene& scene, const MergedRules& rules, double stamp_s) {
  CompiledScene& slot = buffer_.writer_slot();
  compile_scene(scene, rules, stamp_s, slot);  // throws → nothing published
  return publish_writer_slot(stamp_s);
}

std::uint64_t SceneBuffer::publish(const CompiledScene& compiled) {
  CompiledScene& slot = buffer_.writer_slot();
  slot.copy_from(compiled);
  return publish_writer_slot(compiled.stamp_s);
}

CompiledScene& SceneBuffer::writer_slot() noexcept { return buffer_.writer_slot(); }

std::uint64_t SceneBuffer::publish_writer_slot(double stamp_s) noexcept {
  CompiledScene& slot = buffer_.writer_slot();
  slot.stamp_s = stamp_s;
  slot.sequence = next_sequence_++;
  const std::uint64_t seq = slot.sequence;
  buffer_.publish();
  published_.fetch_add(1, std::memory_order_relaxed);
  return seq;
}

const CompiledScene* SceneBuffer::acquire() noexcept {
  buffer_.acquire();
  return current();
}

const CompiledScene* SceneBuffer::current() const noexcept { return buffer_.has_value() ? &buffer_.reader_slot() : nullptr; }

void SceneBuffer::set_clock(ClockFn clock, void* user) noexcept {
  clock_ = clock;
  clock_user_ = clock != nullptr ? user : nullptr;
}

double SceneBuffer::age_s(double now_s) const noexcept {
  if (!buffer_.has_value()) return std::numeric_limits<double>::infinity();
  return now_s - buffer_.reader_slot().stamp_s;
}

bool SceneBuffer::is_stale(double now_s) const noexcept {
  const double age = age_s(now_s);
  const double max_age = max_age_s_.load(std::memory_order_relaxed);
  // A stamp further in the future than max_age means a clock mismatch: treat as stale too.
  return !(age <= max_age) || age < -max_age;
}

void SceneBuffer::set_max_age_s(double max_age_s) noexcept {
  if (max_age_s > 0.0) max_age_s_.store(max_age_s, std::memory_order_relaxed);
}
double SceneBuffer::max_age_s() const noexcept { return max_age_s_.load(std::memory_order_relaxed); }
std::uint64_t SceneBuffer::published_count() const noexcept { return published_.load(std::memory_order_relaxed); }

}  // namespace semsafe::semantics
