#pragma once
// semsafe::semantics — the compiled scene (everything the 500 Hz filter needs, in fixed-capacity
// plain form) and the lock-free hand-over from the ≈5 Hz semantic side to the 500 Hz control side.
//
// Hand-over design: TRIPLE BUFFERING with one atomic index word (single writer, single reader;
// the synchronisation itself is TripleBuffer in util/triple_buffer.hpp).
//   Three CompiledScene slots are preallocated at construction. The writer fills its private
//   "back" slot, then publishes it by one atomic exchange with the shared "middle" index (tagged
//   with a fresh bit) and takes the old middle as its next back slot. The reader, in acquire(),
//   checks the fresh bit and, if set, exchanges its private "front" slot with the middle one.
//   The reader therefore never waits, never retries and never copies (acquire() is one load plus
//   at most one exchange: wait-free), and the slot it reads is never written while it holds it
//   (no torn scene). Why not a seqlock: a compiled scene is ~10 kB per object (fixed-capacity
//   polytopes), a seqlock reader would copy all of it every cycle and may have to retry while the
//   writer writes (not wait-free); a mutex is excluded in the 500 Hz path.
//   Memory order: the exchange is acq_rel, so everything the writer wrote to a slot before
//   publishing is visible to the reader after the exchange that hands it the slot.
//
// Thread-safety: exactly ONE writer thread (publish*, writer_slot) and ONE reader thread
// (acquire, current, is_stale, age_s); set_max_age_s / max_age_s / published_count from any thread.
// Allocation: construction allocates the three slots; publish(Scene, MergedRules) allocates nothing
// beyond what compile_scene needs (none: it writes into the preallocated slot; it may throw);
// the reader functions are noexcept and allocation-free.
#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <span>

#include "semsafe/geometry.hpp"
#include "semsafe/rules.hpp"
#include "semsafe/scene.hpp"
#include "semsafe/util/triple_buffer.hpp"

namespace semsafe::semantics {

struct SceneCapacity {
  int max_objects = 32;  // objects per scene
  int max_rules = 128;   // active merged rules per scene
};

// One object, ready for barrier rows.
struct CompiledObject {
  std::array<char, 48> id{};       // NUL-terminated object id
  AttributeSet attributes;
  int held_by = -1;                // arm index holding it, or −1 (free)
  // Free object: polytope in the WORLD frame (pose applied). Held object: in the holder's TCP
  // frame (tcp_T_object applied) — transform it with the arm's current world_T_tcp each step
  // (ConvexPolytope::transformed, allocation-free), see world_shape().
  geometry::ConvexPolytope shape;
  Vec3 up_axis = Vec3::UnitZ();    // unit; world frame (free) or TCP frame (held)
  double mass_kg = 0.0;            // 0 = unknown
  Vec3 velocity = Vec3::Zero();    // a free object's translational velocity [m/s, world] (held: 0)
  // Axis-aligned world bounding box of a FREE object's polytope (for not_above footprints and
  // culling); for held objects it is the box at scene time (informational).
  Vec3 aabb_min = Vec3::Zero(), aabb_max = Vec3::Zero();
};

// One active merged rule, ready for barrier rows.
struct CompiledRule {
  RuleType type = RuleType::kKeepOut;
  Subject subject;             // kind, arm, link mask
  int object = -1;             // index into CompiledScene objects (−1 for keep_upright)
  int subject_object = -1;     // kHeldObject: index of the held object; −1 otherwise
  double margin_m = 0.0;       // keep_out, not_above
  double max_tilt_rad = 0.0;   // keep_upright
  double radius_m = 0.0;       // speed_near
  double v_max_mps = 0.0;      // speed_near
  std::uint8_t source_mask = 0;  // bit s set = a RuleSource s contributed
  std::array<char, 64> name{};   // e.g. "not_above(ur5e.held:cup, laptop)", NUL-terminated
};

// Declared conservative mode for a stale scene: what the filter should apply while
// SceneBuffer::is_stale() is true (documented here so that every consumer applies the same).
struct StalePolicy {
  double extra_margin_m = 0.05;      // added to every keep_out / not_above margin
  double speed_scale = 0.5;          // multiplies every speed_near v_max and every speed limit
  bool force_reduced_limits = true;  // use the reduced limit set for every arm
  // The tightening phases in linearly over this much control time after the scene goes stale
  // (0: at once), its rate entering the rows as a moving boundary, so that a rule kept at its
  // boundary stays feasible instead of starting the stale phase violated by the whole margin.
  double ramp_s = 0.5;
  // Limits in force for every arm while stale, whether or not the scene carried speed rules or
  // limits, and also while no scene was ever published (each applies with the stricter of the
  // scene's own and `speed_scale`). Defaults: UR's recovery-mode limits (250 mm/s at the TCP and the
  // elbow, 10 kg·m/s), the most conservative fixed set UR documents for moving an arm whose
  // surroundings are uncertain. ∞ disables one. The held object's point farthest from the TCP is
  // held to the TCP limit as well.
  LimitSet limits{0.25, 0.25, 10.0};
  // Where a limit has no normal value to blend from, it comes down from the speed of the stale
  // phase's first step (so that the first stale step is feasible) at this TCP deceleration, or over
  // ramp_s when that is longer (momentum and elbow follow the TCP's schedule).
  double deceleration_mps2 = 0.5;
  // While stale, every keep_out / not_above margin grows by object_speed_mps × the scene's age
  // (capped at margin_growth_max_m): what an object no one sees may have moved since the capture.
  // Off by default (0): with the recovery-mode limits above, growth as slow as 0.02 m/s outran
  // what the arms could retreat in the soak's stale_scene family (the conflict ended with
  // keep_upright relaxed); declare it with limits that let the arm retreat faster than it grows.
  double object_speed_mps = 0.0;
  double margin_growth_max_m = 0.2;
};

// Every field in its range (extra_margin_m, ramp_s, deceleration_mps2, object_speed_mps,
// margin_growth_max_m finite and ≥ 0; speed_scale in (0, 1]; each limit > 0, +∞ = none). Throws
// semsafe::Error naming the field: kNotFinite for NaN (or an infinity where none is allowed),
// kInvalidArgument for a value outside its range.
void validate(const StalePolicy& policy);

// Everything the 500 Hz side reads. Sized at construction to a SceneCapacity; never resized.
class CompiledScene {
 public:
  CompiledScene() = default;  // capacity 0 (holds nothing)
  explicit CompiledScene(const SceneCapacity& capacity);  // allocates the fixed arrays

  std::uint64_t sequence = 0;  // 0 = never published; then 1, 2, … per publication
  double stamp_s = 0.0;        // steady-clock seconds (steady_now_s()) of the scene's capture
  int num_arms = 0;
  std::array<int, kMaxArms> held_object{};  // per arm: index of the held object or −1
  SafetyLimits limits;
  std::uint64_t user_tag = 0;  // free for the writer (tests put a checksum here)

  // Views of the valid entries (no allocation).
  std::span<const CompiledObject> objects() const noexcept { return {objects_.data(), static_cast<std::size_t>(num_objects_)}; }
  std::span<const CompiledRule> rules() const noexcept { return {rules_.data(), static_cast<std::size_t>(num_rules_)}; }
  int num_objects() const noexcept { return num_objects_; }
  int num_rules() const noexcept { return num_rules_; }
  const SceneCapacity& capacity() const noexcept { return capacity_; }
  bool valid() const noexcept { return sequence != 0; }

  // Writer-side editing (no allocation; throws semsafe::Error kCapacity beyond capacity).
  void clear() noexcept;
  CompiledObject& add_object();
  CompiledRule& add_rule();
  std::span<CompiledObject> mutable_objects() noexcept { return {objects_.data(), static_cast<std::size_t>(num_objects_)}; }
  // Copies `other` into this (element-wise, no allocation). Throws kCapacity when it does not fit.
  void copy_from(const CompiledScene& other);

  // World polytope of object i for the current TCP poses (world_T_tcp per arm). noexcept,
  // allocation-free. Free objects are returned as stored.
  geometry::ConvexPolytope world_shape(int i, std::span<const Iso3> tcp_poses) const noexcept;

 private:
  SceneCapacity capacity_{0, 0};
  int num_objects_ = 0;
  int num_rules_ = 0;
  std::vector<CompiledObject> objects_;  // size = capacity.max_objects, fixed
  std::vector<CompiledRule> rules_;      // size = capacity.max_rules, fixed
};

// Compiles a validated scene and its merged rules into `out` (which keeps its capacity; nothing is
// allocated). Validates the scene again (validate_scene) and checks that every active rule's
// object/arm indices are consistent with it. Throws semsafe::Error (kCapacity when the scene or
// the active rules exceed out's capacity; kInvalidArgument/kParse on inconsistency); `out` is
// then unspecified (which is harmless for a SceneBuffer back slot: it is not published).
// sequence is left unchanged; stamp_s is set to `stamp_s`.
void compile_scene(const Scene& scene, const MergedRules& rules, double stamp_s, CompiledScene& out);

// Seconds on std::chrono::steady_clock (the clock SceneBuffer stamps use). noexcept.
double steady_now_s() noexcept;

class SceneBuffer {
 public:
  // Preallocates three slots of `capacity`. `max_age_s` > 0: a scene older than this is stale.
  explicit SceneBuffer(const SceneCapacity& capacity, double max_age_s = 0.5);
  SceneBuffer(const SceneBuffer&) = delete;
  SceneBuffer& operator=(const SceneBuffer&) = delete;

  // --- writer thread ---
  // Compiles (scene, rules) into the back slot and publishes it. If compile_scene throws, nothing
  // is published and the reader keeps the current scene (a rejected scene never replaces the
  // current one); the exception propagates. Returns the new sequence number.
  std::uint64_t publish(const Scene& scene, const MergedRules& rules, double stamp_s);
  std::uint64_t publish(const Scene& scene, const MergedRules& rules) { return publish(scene, rules, now_s()); }
  // Copies an already compiled scene into the back slot and publishes it (throws kCapacity if it
  // does not fit; then nothing is published).
  std::uint64_t publish(const CompiledScene& compiled);
  // Zero-copy path: fill writer_slot() (after clear()), then publish_writer_slot(stamp).
  CompiledScene& writer_slot() noexcept;
  std::uint64_t publish_writer_slot(double stamp_s) noexcept;

  // --- reader thread (500 Hz) --- wait-free, noexcept, allocation-free
  // The latest published scene; nullptr before the first publication. The returned scene stays
  // valid and unchanged until the reader's next acquire().
  const CompiledScene* acquire() noexcept;
  // The scene returned by the last acquire() (nullptr if none yet). Does not look for a newer one.
  const CompiledScene* current() const noexcept;
  // Age of the current scene [s] at `now_s` (default: now_s()) (∞ when there is none).
  double age_s(double now_s) const noexcept;
  double age_s() const noexcept { return age_s(now_s()); }
  // True when there is no current scene or it is older than max_age_s(): the filter must then
  // apply the declared StalePolicy.
  bool is_stale(double now_s) const noexcept;
  bool is_stale() const noexcept { return is_stale(now_s()); }

  // --- the clock of stamps and ages ---
  // By default steady_now_s(). A caller whose control loop runs on another time base (a simulator
  // stepping faster than real time, the robot controller's own clock) sets `clock(user)` [s]: the
  // filter then reads the scene's age on it, and publish() without a stamp uses it. Set it before
  // the first publication, from the set-up thread (not while a writer or the reader runs); nullptr
  // restores the steady clock. The clock must be callable from the 500 Hz thread (no lock, no I/O).
  using ClockFn = double (*)(void* user);
  void set_clock(ClockFn clock, void* user) noexcept;
  double now_s() const noexcept { return clock_ != nullptr ? clock_(clock_user_) : steady_now_s(); }

  // --- any thread ---
  void set_max_age_s(double max_age_s) noexcept;
  double max_age_s() const noexcept;
  std::uint64_t published_count() const noexcept;  // number of successful publications
  const SceneCapacity& capacity() const noexcept { return capacity_; }

 private:
  SceneCapacity capacity_;
  TripleBuffer<CompiledScene> buffer_;
  std::uint64_t next_sequence_ = 1;  // writer-owned
  ClockFn clock_ = nullptr;
  void* clock_user_ = nullptr;
  alignas(64) std::atomic<double> max_age_s_;
  std::atomic<std::uint64_t> published_{0};
};

}  // namespace semsafe::semantics
