#pragma once
// semsafe::semantics — semantic rules (the data behind the C_sem barrier rows), UR-style safety
// limits with a reduced mode, rule sources with provenance, merging by strictness, and the
// built-in common-sense rule base.
//
// Rule types (docs/constraints.md), between a SUBJECT and (except keep_upright) a scene OBJECT:
//   keep_out(object, margin_m)          signed distance(subject, object) ≥ margin_m
//   not_above(object, margin_m)         the subject stays out of the vertical prism over the
//                                       object's footprint (its xy projection) inflated by margin_m
//   keep_upright(max_tilt_rad)          the held object's up axis stays within max_tilt_rad of
//                                       world +z (subject must be a held object)
//   speed_near(object, radius_m, v_max_mps)  subject speed ≤ v_max_mps while its distance to the
//                                       object is < radius_m
// Subjects: an arm's tool (TCP and the tool's collision capsules), a set of links of an arm
// (by link name), or the object currently held by an arm.
//
// The JSON format "semsafe.rules/1" and the parameter ranges are documented in
// src/semantics/README.md. Parsing throws semsafe::Error whose message names the origin and the
// JSON path ("rules.json: $.rules[3].margin_m: ...").
//
// Merging never relaxes: every source can only add constraints or make one stricter (larger
// margin, smaller tilt, larger radius, smaller v_max, smaller speed/momentum limit). This is what
// makes an LLM source acceptable at all: a wrong but schema-valid LLM answer can over-constrain
// the cell, never under-constrain it relative to the explicit and built-in rules.
//
// Thread-safety: all types are values; the free functions are re-entrant. Parsing, merging and the
// rule base allocate (semantic side). active_limits() and SafetyLimits are allocation-free and
// meant for the 500 Hz side.
#include <array>
#include <cstdint>
#include <limits>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "semsafe/scene.hpp"

namespace semsafe::semantics {

enum class RuleType : std::uint8_t { kKeepOut = 0, kNotAbove = 1, kKeepUpright = 2, kSpeedNear = 3 };
// "keep_out", "not_above", "keep_upright", "speed_near". noexcept.
std::string_view rule_type_name(RuleType t) noexcept;

enum class SubjectKind : std::uint8_t {
  kTool = 0,        // the arm's TCP and its tool's collision shapes
  kLinks = 1,       // the links in `links` (bit j = link j of the arm's model)
  kHeldObject = 2,  // the object the arm currently holds (its polytope, moving with the TCP)
};
// "tool", "links", "held_object". noexcept.
std::string_view subject_kind_name(SubjectKind k) noexcept;

struct Subject {
  SubjectKind kind = SubjectKind::kTool;
  int arm = -1;             // index into the cell's robots (= Scene::arms)
  std::uint64_t links = 0;  // kLinks only: bit j set = link j of that arm; 0 otherwise
  friend bool operator==(const Subject&, const Subject&) = default;
};

// One rule as parsed. Parameters not used by the type are 0.
struct Rule {
  RuleType type = RuleType::kKeepOut;
  Subject subject;
  std::string object;        // scene object id (empty for keep_upright)
  double margin_m = 0.0;     // keep_out, not_above: ≥ 0
  double max_tilt_rad = 0.0; // keep_upright: (0, π/2]
  double radius_m = 0.0;     // speed_near: (0, 5]
  double v_max_mps = 0.0;    // speed_near: [0, 5]
  std::string reason;        // JSON "reason", or the rule-base entry, or the JSON path
};

// Where a rule came from.
enum class RuleSource : std::uint8_t { kExplicit = 0, kBuiltIn = 1, kLlm = 2 };
// "explicit", "builtin", "llm". noexcept.
std::string_view rule_source_name(RuleSource s) noexcept;

struct Provenance {
  RuleSource source = RuleSource::kExplicit;
  std::string origin;  // file name, "builtin", "llm:<model>"
  std::string reason;  // the contributing rule's reason (entry name, JSON path, LLM's explanation)
  // The parameters that source asked for (the merged rule holds the strictest).
  double margin_m = 0.0, max_tilt_rad = 0.0, radius_m = 0.0, v_max_mps = 0.0;
};

// ---------------------------------------------------------------------------------------------
// UR-style safety limits (as rule data; the barrier rows are built by the filter)
// ---------------------------------------------------------------------------------------------

inline constexpr double kNoLimit = std::numeric_limits<double>::infinity();
inline constexpr int kMaxTriggerPlanes = 8;

// One limit set (∞ = no limit). Applied per arm.
struct LimitSet {
  double tcp_speed_mps = kNoLimit;    // ‖v_TCP‖ [m/s]
  double elbow_speed_mps = kNoLimit;  // ‖v_elbow‖ [m/s] (elbow = the forearm link's origin)
  double momentum_kgmps = kNoLimit;   // ‖Σ m_i v_com,i‖ of the arm incl. tool and held object [kg·m/s]
  friend bool operator==(const LimitSet&, const LimitSet&) = default;
};

// Reduced mode is triggered for an arm when its TCP p (world) satisfies normal·p > offset
// (it has crossed into the plane's positive side), like a UR "trigger reduced mode" plane.
struct TriggerPlane {
  Vec3 normal = Vec3::UnitX();          // unit, world
  double offset = 0.0;                  // [m]
  std::uint32_t arm_mask = 0xffffffffu; // arms it applies to (bit a = arm a)
  std::array<char, 32> name{};          // NUL-terminated
};

// Normal and reduced limit sets plus the trigger planes. Trivially copyable, fixed capacity, so it
// travels inside the CompiledScene. The effective reduced set is the field-wise minimum of
// `normal` and `reduced` (reduced mode never loosens a limit).
struct SafetyLimits {
  LimitSet normal;
  LimitSet reduced;
  int num_triggers = 0;
  std::array<TriggerPlane, kMaxTriggerPlanes> triggers{};
};

// Limits in force this control step.
struct ActiveLimits {
  std::array<LimitSet, kMaxArms> arm{};       // per arm
  std::array<bool, kMaxArms> reduced{};       // per arm: reduced mode active
  std::uint32_t triggered_planes = 0;         // bit i: trigger plane i is crossed by some arm
};

// The limits in force: reduced for every arm when `reduced_flag` is set (an operator switch or a
// safety input, changeable every step), otherwise reduced for each arm whose TCP (tcp_positions[a],
// world [m]; one per arm, at most kMaxArms read) has crossed a trigger plane that applies to it,
// otherwise normal. Arms beyond tcp_positions.size() get normal limits unless the flag is set.
// noexcept, allocation-free, O(arms × planes): call it every step.
ActiveLimits active_limits(const SafetyLimits& limits, bool reduced_flag, std::span<const Vec3> tcp_positions) noexcept;

// Field-wise minimum (the stricter of two sets). noexcept.
LimitSet stricter(const LimitSet& a, const LimitSet& b) noexcept;

// ---------------------------------------------------------------------------------------------
// Rule sets, parsing, context
// ---------------------------------------------------------------------------------------------

// What rule subjects may name: the cell's arms and their link names (index = link index).
struct RuleContext {
  struct Arm {
    std::string name;
    std::vector<std::string> links;
  };
  std::vector<Arm> arms;

  // From a cell: robot names and their models' link names. Allocates.
  static RuleContext for_cell(const Cell& cell);
  int arm_index(std::string_view name) const noexcept;
};

// The rules of one source.
struct RuleSet {
  std::vector<Rule> rules;
  bool has_limits = false;  // true when the document had "safety_limits"
  SafetyLimits limits;
};

// Parses and validates a "semsafe.rules/1" document. Subjects are resolved against `context`
// (unknown arm or link = error). When `scene` is given, every object id must exist in it (LLM
// answers are always checked this way); without a scene, ids are only checked for syntax and are
// resolved when the rules are merged with a scene. Throws semsafe::Error (kParse / kNotFinite /
// kCapacity with origin and JSON path). Allocates.
RuleSet parse_rules(std::string_view json_text, const RuleContext& context, const Scene* scene = nullptr,
                    const std::string& origin = "<string>");
// The same from a file (kIo when it cannot be read).
RuleSet load_rules_file(const std::string& path, const RuleContext& context, const Scene* scene = nullptr);
// Serialises a rule set to "semsafe.rules/1" JSON. Allocates.
std::string to_json(const RuleSet& rules, const RuleContext& context);

// ---------------------------------------------------------------------------------------------
// Merging with provenance
// ---------------------------------------------------------------------------------------------

struct SourcedRules {
  RuleSource source = RuleSource::kExplicit;
  std::string origin;  // file name, "builtin", "llm:<model>"
  RuleSet rules;
};

// A rule of the merged set. Rules with the same (type, subject, object) from any number of sources
// are one merged rule holding the strictest parameters; `sources` lists every contribution.
// A merged rule is inactive in the current scene when its subject is a held object and the arm
// holds nothing, or when its object is the one the subject arm holds (a rule between a gripper
// and its own payload is meaningless); `inactive_reason` says which. Inactive rules are kept for
// inspection and are not compiled into barrier data.
struct MergedRule {
  Rule rule;  // strictest parameters; rule.reason = the first source's reason
  std::vector<Provenance> sources;
  bool active = true;
  std::string inactive_reason;
  int object_index = -1;  // index into Scene::objects (−1 for keep_upright)
};

struct MergedRules {
  std::vector<MergedRule> rules;
  SafetyLimits limits;                    // field-wise strictest; trigger planes united
  std::vector<Provenance> limit_sources;  // every source that declared safety_limits
  // Human-readable listing: one line per merged rule with its parameters and sources. Allocates.
  std::string describe(const RuleContext& context) const;
};

// Merges the sources against `scene`: object ids are resolved (unknown id → semsafe::Error kParse
// naming the source origin and rule), duplicates merged by strictness, activity decided from the
// scene's grasps, limits merged. Throws kCapacity when the union needs more than kMaxTriggerPlanes
// trigger planes. Allocates.
MergedRules merge_rules(std::span<const SourcedRules> sources, const Scene& scene);

// ---------------------------------------------------------------------------------------------
// Built-in common-sense rule base (the table is in src/semantics/README.md)
// ---------------------------------------------------------------------------------------------

struct RuleBaseParams {
  double spill_margin_m = 0.05;         // not_above margin for liquid held over electronic / containers / food
  double drop_margin_m = 0.05;          // not_above margin for dense held over fragile
  double hot_margin_m = 0.15;           // keep_out margin around hot objects (wide)
  double sharp_margin_m = 0.05;         // keep_out margin around sharp objects
  double sharp_radius_m = 0.25, sharp_v_max_mps = 0.10;  // speed_near around sharp objects
  double human_margin_m = 0.10;         // keep_out margin around humans
  double human_radius_m = 0.50, human_v_max_mps = 0.25;  // speed_near around humans
  double upright_tilt_rad = 0.2617993877991494;           // 15°: keep_upright for held liquids
};

// The rules the common-sense rule base derives from the scene's attributes and grasps. Each rule's
// `reason` names the table entry ("liquid_held_over_electronic", ...). Deterministic order.
// Allocates.
RuleSet builtin_rules(const Scene& scene, const RuleBaseParams& params = {});

}  // namespace semsafe::semantics
