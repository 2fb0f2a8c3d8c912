#pragma once
// The barrier row builders and the row emitter.
//
// Rows are planned once at set-up (a RowPlan: one RowSpec per fixed row, in a fixed order, so that
// row indices — and with them the QP's warm start — are stable from step to step) and built every
// step from the BarrierContext into a RowEmitter. The C_sem rows follow the fixed rows; their
// number changes with the attached scene, within a capacity fixed at set-up.
//
// Categories and where they are built:
//   limits.cpp     C_lim  joint position (torque level, HOCBF) and velocity limits, task-force
//                         bounds, the manipulability (singularity) barrier
//   collision.cpp  C_self capsule pairs between and within the arms
//                  C_env  table, workspace box, static convex obstacles, moving spheres
//   semantic.cpp   C_sem  the attached scene's rules and UR-style speed/momentum limits
//   emitter.cpp    the row emitter: h, ḣ and ḧ terms → a · u ≥ b at velocity or torque level
// A new category gets its own builder file here, a RowKind (fixed rows) or a step-time builder
// (scene-dependent rows), and a BarrierCategory value.
//
// Planning allocates; building is noexcept and allocation-free.
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "semsafe/barriers/context.hpp"
#include "semsafe/barriers/environment.hpp"
#include "semsafe/barriers/rows.hpp"
#include "semsafe/scene_buffer.hpp"

namespace semsafe::barriers {

enum class RowKind : std::uint8_t {
  kJointPosMin, kJointPosMax, kJointVelMin, kJointVelMax, kTaskForce, kManipulability,  // C_lim
  kPair,                                                                              // C_self
  kTable, kWorkspace, kObstacle, kMoving,                                             // C_env
};

// One fixed row, planned at set-up.
struct RowSpec {
  RowKind kind;
  BarrierCategory category;
  int arm = -1, joint = -1;      // joint rows; workspace: arm + face in `joint`; end rows: end in `joint`
  int body_a = -1, body_b = -1;  // pair rows; env rows use body_b and the obstacle index in body_a
  std::uint32_t name = 0;
};

// The fixed rows and their names.
struct RowPlan {
  std::vector<RowSpec> specs;
  std::vector<std::string> names;
  // What the planner decided not to build, and the proof (e.g. a body that cannot reach an obstacle).
  std::vector<std::string> notes;
  std::uint32_t name(const std::string& text) {
    names.push_back(text);
    return static_cast<std::uint32_t>(names.size() - 1);
  }
};

// --- planning (set-up) ---------------------------------------------------------------------------
// C_lim rows of arm `arm` (joint limits at torque level, manipulability, task force).
void plan_limit_rows(const BarrierContext& ctx, const BarrierParams& p, int arm, RowPlan& plan);
// Self-collision pairs (indices into ctx.bodies): every pair between arms, and pairs within an
// arm whose links are at least `within_arm_min_separation` apart along the chain.
std::vector<std::pair<int, int>> self_pairs(const BarrierContext& ctx, int within_arm_min_separation);
void plan_self_rows(const BarrierContext& ctx, std::span<const std::pair<int, int>> pairs, RowPlan& plan);
// C_env rows: table and obstacles per body, then the workspace faces per arm. Every collision body
// gets rows against every static obstacle unless it provably cannot reach it: the body's points
// stay within the chain's reach of its arm's base (Σ of the joint offsets up to its link plus its
// farthest point in link coordinates), and an obstacle farther from the base than that reach plus
// the margin and kReachSlack is exempt; each exemption is written to plan.notes.
inline constexpr double kReachSlack = 0.25;  // [m], covers margin_env_m raised later at run time
void plan_environment_rows(const BarrierContext& ctx, const BarrierParams& p, RowPlan& plan);
// The radius around arm `arm`'s base origin that body `b` can never leave, whatever q [m].
double body_reach(const BarrierContext& ctx, const CollisionBody& b) noexcept;

// --- the row emitter -------------------------------------------------------------------------------
// Storage for the rows of one step and the rules that turn barrier terms into rows:
//   velocity: ∂h/∂q · (α u + (1 − α) q̇) ≥ −γ h − ḣ_extra, the velocity a first-order drive of
//             time constant τ = velocity_tracking_time_s reaches by the end of the period from the
//             measured q̇ (α = 1 − e^(−dt/τ); α = 1, the row on u alone, for τ = 0), with
//             γ × recovery_gain while h < 0
//   torque:   ∂h/∂q M⁻¹ Γ ≥ −γ₂(ḣ + γ₁h) − γ₁ḣ − bias + ∂h/∂q M⁻¹ nle − ∂h/∂q q̈_corr
//             with γ₂ × recovery_gain while h₂ = ḣ + γ₁h < 0 (an extended class-K function steeper
//             below zero: a region that jumped towards the body is met at once, not in 1/γ₂)
// A builder writes ∂h/∂q into grad() (which is zero on entry and left zero by emit()), then emits.
// At torque level the M⁻¹ parts are applied to all emitted rows at the end, run by run
// (map_torque_rows), with every operand in registers.
class RowEmitter {
 public:
  RowEmitter() = default;
  // Set-up: capacity for the plan's rows plus `max_semantic_rows` C_sem rows; takes the names.
  // `params` must outlive the emitter (it is read at every emit).
  void configure(RowPlan& plan, int max_semantic_rows, int n, FilterLevel level, const BarrierParams* params);

  // A new step of period `period_s`: no rows, grad zero, no C_sem rows; α from the period and
  // velocity_tracking_time_s.
  void begin(double period_s) noexcept;
  // Velocity level: the share α of a command step the drive follows within the period (1 = all).
  double plant_follow() const noexcept { return follow_; }
  Eigen::VectorXd& grad() noexcept { return grad_; }
  RowSet& rows() noexcept { return rows_; }
  const RowSet& rows() const noexcept { return rows_; }
  const std::string& name(int row) const noexcept { return names_[rows_.name_id[static_cast<std::size_t>(row)]]; }
  FilterLevel level() const noexcept { return level_; }
  const BarrierParams& params() const noexcept { return *params_; }

  int push(BarrierCategory c, std::uint32_t name, double h, bool zero_row = true) noexcept { return rows_.push(c, name, h, zero_row); }
  // Writes row r from grad() and the terms (see above), and zeroes grad().
  void emit(int r, BarrierCategory c, double h, double hdot_extra, double bias, const Eigen::VectorXd& qd) noexcept {
    const ClassK& k = params_->class_k[static_cast<std::size_t>(c)];
    double* dst = rows_.A.data() + r;
    const Eigen::Index ld = rows_.A.outerStride();
    if (level_ == FilterLevel::kVelocity) {
      rows_.b[r] = -(h < 0.0 ? k.gamma * params_->recovery_gain : k.gamma) * h - hdot_extra;
      if (follow_ < 1.0) rows_.b[r] = (rows_.b[r] - (1.0 - follow_) * grad_.dot(qd)) / follow_;
    } else {
      const double hdot = grad_.dot(qd) + hdot_extra;
      const double h2 = hdot + k.gamma1 * h;
      rows_.b[r] = -(h2 < 0.0 ? k.gamma2 * params_->recovery_gain : k.gamma2) * h2 - k.gamma1 * hdot - bias;
      to_map_[static_cast<std::size_t>(r)] = 1;
    }
    double* g = grad_.data();
    for (int j = 0; j < n_; ++j, dst += ld) {
      *dst = g[j];
      g[j] = 0.0;
    }
  }
  // A new C_sem row named "C_sem <rule><detail>", or −1 when the C_sem capacity is exhausted
  // (counted in semantic_rows_dropped(): the rule is not enforced, and the diagnostics say so).
  int push_semantic(double h, const char* rule_name, const char* detail) noexcept { return push_dynamic(BarrierCategory::kSemantic, h, rule_name, detail); }
  // The same for a scene-dependent row of another category (a held object's C_self and C_env
  // rows), named "<category> <name><detail>", from the same capacity.
  int push_dynamic(BarrierCategory category, double h, const char* name, const char* detail) noexcept;
  int semantic_rows() const noexcept { return semantic_rows_; }
  int semantic_rows_dropped() const noexcept { return semantic_rows_dropped_; }

  // Torque level, after every row is built: A ← G M⁻¹ and b += G M⁻¹ nle − G q̈_corr for the
  // emitted rows, per arm.
  void map_torque_rows(const BarrierContext& ctx) noexcept;

 private:
  template <int D>
  void map_block(const ArmContext& a, int r, int len) noexcept;

  RowSet rows_;
  std::vector<std::uint8_t> to_map_;  // torque level: row r still holds ∂h/∂q
  Eigen::VectorXd grad_;
  std::vector<std::string> names_;   // the plan's names, then max_semantic_rows C_sem slots
  int first_semantic_name_ = 0;
  int max_semantic_rows_ = 0;
  int semantic_rows_ = 0, semantic_rows_dropped_ = 0;
  int n_ = 0;
  double follow_ = 1.0;
  FilterLevel level_ = FilterLevel::kVelocity;
  const BarrierParams* params_ = nullptr;
};

// --- building (per step) ---------------------------------------------------------------------------
// Every planned row, in plan order, from the context's current update(); `last_command` is the
// command of the previous step (task-force rows). Returns false when a geometry query failed
// (non-finite) or the row storage is full.
bool build_planned_rows(BarrierContext& ctx, std::span<const RowSpec> plan, const Eigen::VectorXd& last_command,
                        RowEmitter& out) noexcept;

// C_sem rows of an attached scene (after the planned rows).
class SemanticRowBuilder {
 public:
  SemanticRowBuilder() = default;
  // Set-up: per-arm row names; a held object (a body on its arm's TCP link) gets C_self rows
  // against its own arm's links at least `within_arm_min_separation` links from the TCP link.
  explicit SemanticRowBuilder(const BarrierContext& ctx, int within_arm_min_separation = 3);
  // Builds the rows of `scene`. A stale scene applies `policy` (extra margins, scaled speeds,
  // reduced limits) to the fraction `stale_fraction` ∈ [0, 1] (0: fresh), which grows at
  // `stale_rate` [1/s] (the ramp): the rows enforce the tightened bounds with the tightening's rate,
  // while every row's h (the diagnostics) stays measured against the rule's own margin and limits.
  // Returns whether some arm ran under its reduced limit set.
  // `scene_age_s`: how long ago the scene was captured; a free object with a velocity is placed
  // where it is now (pose + v · age, the age clamped to [0, kMaxExtrapolation]).
  // While stale the policy's limits apply too, phased in from the speeds of the stale phase's first
  // step (`stale_steps`: how many consecutive stale steps, this one included) when no normal limit
  // is there to blend from; margins grow
  // with the age (StalePolicy::object_speed_mps). A filter whose scene was never published builds
  // from an empty CompiledScene, stale.
  bool build(const BarrierContext& ctx, const semantics::CompiledScene& scene, double stale_fraction, double stale_rate,
             const semantics::StalePolicy& policy, RowEmitter& out, double scene_age_s = 0.0, long stale_steps = 0) noexcept;
  static constexpr double kMaxExtrapolation = 0.5;  // [s]

 private:
  struct WeightedPoint {
    int link;
    Vec3 p;
    double w;
  };
  // The stale tightening in force this step: the extra margin and the speed scale, and their rates.
  struct Tightening {
    double margin = 0.0, margin_rate = 0.0;  // [m], [m/s]
    double scale = 1.0, scale_rate = 0.0;    // speed bounds × scale; [1/s]
    double reduced = 0.0, reduced_rate = 0.0;  // the share of the way from the normal to the reduced limits
    double stale = 0.0, stale_rate = 0.0;      // the same share towards the policy's limits
    bool onset = false;                        // the stale phase's first step: capture the speeds
    double since_onset = 0.0;                  // [s] of control time since it
  };
  Tightening tight_;
  const semantics::StalePolicy* policy_ = nullptr;  // of the build in progress
  // Per arm, the TCP, elbow and momentum "box" speeds (√3 · the largest axis component, what the
  // per-axis rows bound) at the stale phase's first step: where a limit without a normal value to
  // blend from starts its ramp.
  std::array<std::array<double, 3>, semantics::kMaxArms> onset_speed_{};
  double scene_age_ = 0.0;  // [s], clamped
  // One distance row: r's side b is a material point of `arm`'s `link` (radius_b off its witness);
  // side a is fixed in the world, or — region_arm ≥ 0 — moves with that arm's TCP link (a rule's
  // region around an object another arm holds) with the velocity of its witness, or of
  // region_point when given (region_point_eps: the same at q + ε q̇, for r_eps).
  // `extra`, `extra_rate`: a tightening the row enforces (the stale margin, growing at its rate) on
  // top of `margin`; the row's h (diagnostics) is against `margin` alone.
  void distance_row(const BarrierContext& ctx, const geometry::DistanceResult& r, const geometry::DistanceResult* r_eps, int arm,
                    int link, double radius_b, double margin, const char* rule_name, const char* detail, RowEmitter& out,
                    BarrierCategory category = BarrierCategory::kSemantic, int region_arm = -1, const Vec3* region_point = nullptr,
                    const Vec3* region_point_eps = nullptr, double extra = 0.0, double extra_rate = 0.0,
                    const Vec3* region_velocity = nullptr) noexcept;
  // C_env (static obstacles) and C_self (the other arms' bodies and held objects, the own arm's
  // distant links) rows of every held object.
  void held_body_rows(const BarrierContext& ctx, const semantics::CompiledScene& scene, RowEmitter& out) noexcept;
  struct Held {
    bool valid = false;
    geometry::ConvexPolytope world, eps;  // at q and at q + ε q̇ (torque level)
    Vec3 center = Vec3::Zero();           // bounding sphere (centroid, a material point of the object)
    double bound = 0.0;
  };
  void held_pair_row(const BarrierContext& ctx, int arm_a, const Held& A, int arm_b, int link_b, const geometry::Capsule* capsule_b,
                     const Held* held_b, const Vec3& center_b, double bound_b, const char* detail, RowEmitter& out) noexcept;
  // v_allow: the bound the rows enforce (tightened); v_rule: the rule's own bound, which the rows'
  // h (diagnostics) are measured against.
  void speed_rows(const BarrierContext& ctx, int arm, std::span<const WeightedPoint> pts, double v_allow, const char* rule_name,
                  double v_allow_rate, RowEmitter& out, double v_rule, bool tightened = false) noexcept;
  bool ur_limit_rows(const BarrierContext& ctx, const semantics::CompiledScene& scene, RowEmitter& out) noexcept;
  void held_table_rows(const BarrierContext& ctx, const semantics::CompiledScene& scene, RowEmitter& out) noexcept;
  void region_rows(const BarrierContext& ctx, const semantics::CompiledRule& rule, const semantics::CompiledObject* obj, bool held_subject,
                   RowEmitter& out) noexcept;
  void rule_rows(const BarrierContext& ctx, const semantics::CompiledScene& scene, const semantics::CompiledRule& rule, RowEmitter& out) noexcept;

  geometry::ConvexPolytope held_world_;      // scratch: a held object in the world
  geometry::ConvexPolytope held_world_eps_;  // the same at q + ε q̇
  geometry::ConvexPolytope region_world_;    // scratch: a rule's object held by another arm, in the world
  geometry::ConvexPolytope region_world_eps_;  // the same at q + ε q̇
  std::vector<std::string> held_table_names_;  // per arm: "held_above_table(<arm>.held_object)"
  std::vector<std::string> held_names_;        // per arm: "<arm>.held_object ~ "
  std::vector<std::string> held_detail_;       // per arm: "<arm>.held_object" (the other side of a held pair)
  std::array<Held, semantics::kMaxArms> held_{};
  int within_arm_sep_ = 3;
  std::array<Iso3, semantics::kMaxArms> tcp_pose_{};
};

}  // namespace semsafe::barriers
