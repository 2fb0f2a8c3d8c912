#pragma once
// Operational Space Control Barrier Function filters for a cell of N arms, solved as one QP so
// that cross-arm constraints couple the arms.
//
//   VelocityFilter (eqs 20–29): u = q̇ ∈ R^n (n = Σ dof), objective eq 26–27 per arm,
//                               joint-velocity bounds (eq 29) and position limits as bounds.
//   TorqueFilter (eqs 30–33, Algorithm 2 with the SPEC §3 errata): u = Γ ∈ R^n, HOCBF rows,
//                               torque bounds, objective in the acceleration metric.
//
// Both solve for the correction δ = u − u_nom (so that with no active row the output equals the
// nominal command exactly), first with every barrier row hard; when that QP is infeasible (at
// velocity level, first without the per-period acceleration bounds, keeping the rows hard), again
// with the barrier rows soft (eq 19, linear penalty ρ); when that fails too, a defined fallback:
// braking (torque: maximal deceleration within the torque limits; velocity: decelerate to zero
// within the acceleration limits). The outcome is always reported in Diagnostics.
//
// Set-up (constructors, set_environment) allocates and may throw semsafe::Error. step() is
// noexcept, allocates nothing, takes no lock and performs no I/O. A filter object is not
// thread-safe; use one per control thread.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <limits>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "semsafe/barrier.hpp"
#include "semsafe/geometry.hpp"
#include "semsafe/model.hpp"
#include "semsafe/scene_buffer.hpp"

namespace semsafe {

enum class FilterLevel { kVelocity, kTorque };

// A moving obstacle: a sphere with a known constant linear velocity (world frame).
struct MovingObstacle {
  geometry::Sphere sphere;
  Vec3 velocity = Vec3::Zero();  // [m/s]
  std::string name;
};

// Static environment of the cell (C_env).
struct Environment {
  bool table = true;                 // plane z = cell.table_height; every link but the first keeps above it
  bool workspace_enabled = false;    // keep every TCP inside the axis-aligned box
  Vec3 workspace_min = Vec3(-2, -2, -1), workspace_max = Vec3(2, 2, 2);  // [m]
  std::vector<geometry::ConvexPolytope> obstacles;  // static convex obstacles
  std::vector<std::string> obstacle_names;
  std::vector<MovingObstacle> moving;
};

struct FilterSettings {
  double period_s = 0.002;              // control period (500 Hz)
  double margin_self_m = 0.02;          // extra clearance for C_self
  double margin_env_m = 0.02;           // extra clearance for C_env
  int within_arm_min_separation = 3;    // self pairs within an arm: links at least this far apart
  // Class-K gains per category (C_lim, C_self, C_env, C_sem). Torque level, C_self and C_env:
  // γ₁ = 4, γ₂ = 20 — with γ₁ = γ₂ = 10 the torque limits could not stop re-targeted arms in
  // time (h_self −2.4 mm over 200 × 10 s episodes); these gains gave h ≥ +0.1 mm (the row margin)
  // with 54 soft-retry steps in 10⁶ (src/filter/README.md).
  std::array<ClassK, kNumBarrierCategories> class_k{{ClassK{}, ClassK{5.0, 4.0, 20.0}, ClassK{5.0, 4.0, 20.0}, ClassK{}}};
  double soft_rho = 1e6;                // eq 19 penalty for the soft retry
  double soft_activation = 0.1;         // rows with h below this (or violated by the nominal) are soft in the retry
  // Objective weights (eqs 25–27): task (translation, rotation) and null-space joint weights.
  double w_translation = 1.0, w_rotation = 0.3, w_joint = 0.05;
  double regularization = 1e-6;         // relative Tikhonov term added to P (strict convexity)
  // Built-in operational-space nominal controller (eqs 20–23, 30–31).
  double kp_task = 40.0, kd_task = 12.0;   // [1/s²], [1/s] (torque); velocity uses kp_vel_task
  double kp_vel_task = 4.0;                // [1/s] (eq 20)
  double kp_joint = 10.0, kd_joint = 5.0;  // null-space posture (eq 21 / 31)
  double max_task_speed = 0.5;             // clamp of the nominal task twist's linear part [m/s]
  int max_rows = 512;                      // row capacity
  int qp_max_iterations = 500;
  // Torque level: use the period's mean acceleration under the held command (predicted one
  // period ahead with the previous command) instead of the instantaneous one in every row.
  bool sampled_data_correction = true;
  // Torque level: rows closer than this [m] get the exact drift term (witness sliding, normal
  // turning) by a directional difference; farther rows, far from active, keep the point term.
  double exact_drift_distance_m = 0.25;
  // C_self / C_env pair rows whose bounding spheres are farther apart than this (plus the margin)
  // use the bounding spheres' distance, a smooth lower bound of the true one (conservative), in
  // place of the exact query; never below exact_drift_distance_m. 0 = exact everywhere [m].
  double far_field_distance_m = 0.3;
  // Torque level: bound on each component of the operational (TCP) force the command produces,
  // F = J̄ᵀ(Γ − c − g) (Algorithm 2 line 16) [N]; +∞ disables these rows.
  double task_force_max_N = std::numeric_limits<double>::infinity();
  // Singularity barrier (C_lim, one row per arm): keeps the Yoshikawa manipulability of each TCP
  // Jacobian, w = √det(J Jᵀ), at or above this value; 0 disables the rows. For the UR arms w is
  // of the order of 0.01–0.1 away from singularities (units: m³ for the 6×6 [v; ω] Jacobian).
  double manipulability_min = 0.0;
  // C_sem: rows reserved for the semantic rules of an attached scene (fixed at set-up).
  int max_semantic_rows = 256;
  // speed_near: outside the rule's radius the allowed speed grows by this rate per metre of
  // distance, so the bound fades in continuously instead of switching at the radius [1/s].
  double speed_blend_per_m = 4.0;
  // C_sem distance rows (keep_out, not_above) act this far inside the rule's boundary [m], so that
  // the sampled-data and linearisation errors of a sustained push (~0.3 mm at 500 Hz) stay on the
  // safe side; h in the diagnostics is the rule's own value.
  double semantic_robustness_m = 1e-3;
  // C_self / C_env rows act this far inside their boundary [m]: a contact held while sliding
  // along a curved surface (capsule on capsule, capsule end on an obstacle edge) leaves the
  // held-command period's curvature error, measured at −2.7 µm over 10 s adversarial episodes
  // (tests/filter ForwardInvariance) without it. h in the diagnostics is the geometric value.
  // Not in the C ABI settings struct (the default applies there).
  double geometric_robustness_m = 1e-4;
  // Torque level: C_sem speed rows (speed_near, TCP/elbow speed and momentum limits) act this
  // fraction of their bound below it. Γ is held over the period while the Jacobian keeps turning,
  // so a row held active drifts (≈ jerk·T/2, which grows with the speed itself), and the first-
  // order class-K term settles that drift at −drift/γ (measured: −0.39 mm/s = 0.13 % of the
  // bound at γ = 5, 500 Hz, the TCP at its 0.5 m/s limit while a joint sits at its velocity
  // limit); the velocity level needs no margin (its rows are exact in q̇). h in the diagnostics
  // is the rule's own value.
  double semantic_speed_robustness = 0.01;
  // UR-style reduced mode switch (operator or safety input): when true every arm uses the scene's
  // reduced limit set. May be changed between steps (settings()), no new set-up needed.
  bool reduced_mode = false;
};

// Nominal input for one step.
struct TaskTarget {
  bool active = false;              // false: this arm holds its null-space posture only
  Vec3 position = Vec3::Zero();     // desired TCP position, world [m]
  Mat3 rotation = Mat3::Identity(); // desired TCP orientation, world
  Vec3 linear_velocity = Vec3::Zero(), angular_velocity = Vec3::Zero();  // feed-forward
};

struct Nominal {
  enum class Source { kTaskTargets, kJointCommand };
  Source source = Source::kTaskTargets;
  std::vector<TaskTarget> targets;          // one per arm (kTaskTargets)
  Eigen::VectorXd posture;                  // null-space posture q_des (n); empty = the initial q
  Eigen::VectorXd joint_command;            // n: q̇ or Γ supplied by the caller (kJointCommand)
};

enum class StepStatus { kOk = 0, kInvalidInput = 1, kNotReady = 2 };

enum class FilterOutcome {
  kNominal = 0,    // no row active: command == nominal
  kModified = 1,   // QP with hard rows modified the command
  kSlack = 2,      // hard QP infeasible; soft rows (eq 19) used
  kFallback = 3,   // QP failed; braking fallback applied
};

struct Diagnostics {
  StepStatus status = StepStatus::kNotReady;
  FilterOutcome outcome = FilterOutcome::kNominal;
  std::array<double, kNumBarrierCategories> h_min{};  // min h per category (∞ when no row)
  int rows = 0;
  int active_rows = 0;
  std::vector<int> active;          // indices of active rows (capacity max_rows; size = active_rows)
  double slack_max = 0.0, slack_sum = 0.0;
  int qp_status = 0;                // semsafe::qp::Status of the last solve
  int qp_iterations = 0;
  double compute_time_s = 0.0;
  double correction_norm = 0.0;     // ‖u − u_nom‖
  bool scene_stale = false;         // an attached scene is missing or older than its max age
  std::uint64_t scene_sequence = 0; // sequence number of the scene used (0 = none)
  int semantic_rows = 0;            // C_sem rows this step
  int semantic_rows_dropped = 0;    // C_sem rows not built this step because max_semantic_rows was reached (> 0: raise it)
  bool reduced_mode = false;        // some arm ran under the reduced limit set this step
  bool acceleration_relaxed = false;  // velocity level: the acceleration bounds were dropped to keep every barrier row hard
  bool qp_solution_rejected = false;  // the QP reported a solution that fails the filter's audit (a bound or hard row off): fallback ran
};

// One collision body of the cell: a capsule (or sphere) fixed to an arm's link.
struct CollisionBody {
  int arm = -1, link = -1;
  CollisionShape shape;  // in link coordinates
  std::string name;      // "<robot>/<shape>"
};

class CellFilter {
 public:
  CellFilter(const Cell& cell, FilterLevel level, FilterSettings settings = {}, Environment env = {});
  ~CellFilter();
  CellFilter(CellFilter&&) noexcept;
  CellFilter& operator=(CellFilter&&) noexcept;

  // Replaces the environment (set-up time: allocates; pair lists rebuilt). Throws on bad input.
  void set_environment(Environment env);

  // C_sem: reads the latest scene from `buffer` (wait-free) at every step and adds a barrier row
  // set for its merged rules — keep_out (object vs subject), not_above (the vertical prism over
  // the object's footprint inflated by the margin, bounded by an axis-aligned box that contains
  // it), keep_upright (held object's up axis within max_tilt of world z) and speed_near (TCP
  // speed per world axis ≤ v/√3, a conservative inner box of ‖v‖ ≤ v, faded in outside the
  // radius). While the scene is stale, `policy` applies (extra margins, scaled speeds). The
  // buffer must outlive the filter or be detached with nullptr. Set-up call (not real-time).
  void attach_scene(semantics::SceneBuffer* buffer, semantics::StalePolicy policy = {});

  // One control step. q, qd: stacked joint positions [rad] and velocities [rad/s] (n each);
  // command: n, receives q̇* [rad/s] or Γ* [N·m]. On kInvalidInput (wrong sizes, NaN/Inf, joint
  // values out of their range by more than 1e-6) the command is the last safe one (or the
  // fallback), never NaN. noexcept, allocation-free.
  StepStatus step(const Eigen::Ref<const Eigen::VectorXd>& q, const Eigen::Ref<const Eigen::VectorXd>& qd,
                  const Nominal& nominal, Eigen::Ref<Eigen::VectorXd> command) noexcept;

  const Diagnostics& diagnostics() const noexcept;
  const RowSet& rows() const noexcept;
  const std::string& row_name(int row) const noexcept;  // valid after a step for 0 ≤ row < rows
  const Eigen::VectorXd& nominal_command() const noexcept;  // u_nom of the last step
  FilterLevel level() const noexcept;
  int dof() const noexcept;
  int arms() const noexcept;
  int arm_offset(int arm) const noexcept;
  const Cell& cell() const noexcept;
  const std::vector<CollisionBody>& bodies() const noexcept;
  // Self-collision pairs (indices into bodies()) kept after the set-up cull.
  const std::vector<std::pair<int, int>>& self_pairs() const noexcept;
  FilterSettings& settings() noexcept;  // gains may be changed between steps

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

// The two formulations by name.
class VelocityFilter : public CellFilter {
 public:
  explicit VelocityFilter(const Cell& cell, FilterSettings s = {}, Environment env = {})
      : CellFilter(cell, FilterLevel::kVelocity, s, std::move(env)) {}
};
class TorqueFilter : public CellFilter {
 public:
  explicit TorqueFilter(const Cell& cell, FilterSettings s = {}, Environment env = {})
      : CellFilter(cell, FilterLevel::kTorque, s, std::move(env)) {}
};

}  // namespace semsafe
