#pragma once
// Operational Space Control Barrier Function filters for a cell of N arms, solved as one QP so
// that cross-arm constraints couple the arms (docs/formulation.md).
//
//   VelocityFilter (eqs 20–29): u = q̇ ∈ R^n (n = Σ dof), objective eq 26–27 per arm,
//                               joint-velocity bounds (eq 29) and position limits as bounds.
//   TorqueFilter (eqs 30–33, Algorithm 2 with the errata of docs/formulation.md): u = Γ ∈ R^n,
//                               HOCBF rows, torque bounds, objective in the acceleration metric.
//
// Both solve for the correction δ = u − u_nom (so that with no active row the output equals the
// nominal command exactly), first with every barrier row hard; when that QP is infeasible (at
// velocity level, first without the per-period acceleration bounds, keeping the rows hard), again
// with the barrier rows soft (eq 19, linear penalty ρ); when that fails too, a defined fallback:
// braking (torque: the largest deceleration along −q̇ within the torque limits; velocity: decelerate to zero
// within the acceleration limits). The outcome is always reported in Diagnostics.
//
// The rows come from the barrier layer (semsafe/barriers/): the filter plans them at set-up and,
// per step, validates the input, updates the barrier context, computes the nominal command, builds
// the rows, runs the solve ladder and writes the diagnostics.
//
// Set-up (constructors, set_environment, attach_scene) allocates and may throw semsafe::Error.
// step() is noexcept, allocates nothing, takes no lock and performs no I/O. A filter object is not
// thread-safe; use one per control thread.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <limits>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "semsafe/version.hpp"
#include "semsafe/barriers/environment.hpp"
#include "semsafe/barriers/rows.hpp"
#include "semsafe/geometry.hpp"
#include "semsafe/joint_layout.hpp"
#include "semsafe/model.hpp"
#include "semsafe/scene_buffer.hpp"

namespace semsafe {

// Run-time settings: read at every step, so they may be changed between steps (settings()).
// The barrier parameters (margins, class-K gains, robustness terms, …) are the BarrierParams base.
struct FilterGains : BarrierParams {
  double period_s = 0.002;              // control period (500 Hz)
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
  // Torque level: use the period's mean acceleration under the held command (predicted one
  // period ahead with the previous command) instead of the instantaneous one in every row.
  bool sampled_data_correction = true;
  // velocity_tracking_time_s (velocity level): in the BarrierParams base.
  // Protective stop: this many consecutive rejected steps (default 25 = 50 ms at 500 Hz) latch it;
  // only reset_protective_stop() clears it. 0 = never latch (every rejection still brakes).
  int protective_stop_after = 25;
  // Torque-level braking command: g + c − α · brake_damping · M(q) q̇ [1/s], α ≤ 1 the largest
  // within the torque limits (the joint velocities decay with time constant 1 / (α brake_damping),
  // every joint in proportion: a torque clamped joint by joint would speed some up).
  double brake_damping = 50.0;
};

// Capacities and structure, fixed at set-up: the row storage, the QP's iteration cap and the
// self-collision pair cull. capacity() reads them; nothing changes them after construction.
struct FilterCapacity {
  int max_rows = 512;                      // capacity of the planned (fixed) rows
  int max_semantic_rows = 256;             // C_sem rows reserved for an attached scene's rules
  int qp_max_iterations = 500;
  int within_arm_min_separation = 3;       // self pairs within an arm: links at least this far apart
  // The step's budget: wall time from entry [s] and QP work (active-set changes over the whole solve
  // ladder, hard solve and soft retries together). Checked before every rung and inside every
  // solve (per iteration); when either runs out the step returns the level's braking command
  // (outcome kFallback, Diagnostics::budget_exhausted). 0 = no wall-time bound (the default, the
  // build option SEMSAFE_DEFAULT_STEP_BUDGET_S): a step cut by the wall clock brakes instead of
  // finishing its soft retry, which is safe only where a late command is worse — a real-time
  // loop sets it (the conformance RT loop: 1 ms, half the 500 Hz period). The QP-work budget is
  // deterministic and always on.
  double step_budget_s = SEMSAFE_DEFAULT_STEP_BUDGET_S;
  int qp_work_budget = 1000;
};

// Everything a filter is set up with.
struct FilterSettings : FilterGains, FilterCapacity {};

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

// kProtectiveStop: the input was usable but a protective stop is latched (the command brakes).
enum class StepStatus { kOk = 0, kInvalidInput = 1, kNotReady = 2, kProtectiveStop = 3 };

// Why step() rejected its input (StepStatus::kInvalidInput), as data: the caller (the C ABI, a
// binding) formats its own message. `index` is the joint (q, q̇, posture, joint command) or the arm
// (targets) of the first offending element, −1 for the field as a whole.
enum class InputField : std::uint8_t {
  kNone, kQ, kQd, kCommand, kPosture, kJointCommand, kTargets, kTargetPose, kTargetVelocity, kTargetRotation,
};
enum class InputProblem : std::uint8_t {
  kNone,
  kSize,         // wrong size (value: the size given, limit_hi: the size expected)
  kNotFinite,    // NaN or ±∞
  kOutOfRange,   // q: a joint position outside [limit_lo, limit_hi] by more than JointLayout::kPositionTolerance;
                 // qd: a joint velocity beyond ±kImpossibleVelocityFactor × its limit (no physical state)
  kNotRotation,  // a target rotation that is not orthonormal with det +1 (tolerance kRotationTolerance)
  kResult,       // the input passed, but the step produced a non-finite command: rejected as well
};
struct InputCheck {
  static constexpr double kRotationTolerance = 1e-6;
  static constexpr double kImpossibleVelocityFactor = 2.0;
  StepStatus status = StepStatus::kOk;
  InputField field = InputField::kNone;
  InputProblem problem = InputProblem::kNone;
  int index = -1;
  double value = 0.0, limit_lo = 0.0, limit_hi = 0.0;
  bool ok() const noexcept { return status == StepStatus::kOk; }
};
const char* input_field_name(InputField f) noexcept;  // "q", "qd", "command", "nominal.posture", …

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
  bool acceleration_relaxed = false;  // never set: the acceleration bounds are never dropped (kept for the C ABI field)
  // Velocity level: the measured q̇ departs from the previous command by more than the plant can
  // follow in one step (acceleration_max · max(period, velocity_tracking_time_s), ×1.5 + 1e-3 rad/s):
  // the plant lags the filter (a saturated or disturbed velocity loop, a collision, a stall).
  bool plant_lagging = false;
  double tracking_error = 0.0;        // velocity level: max over joints of |q̇ − previous command| [rad/s]
  bool qp_solution_rejected = false;  // the QP reported a solution that fails the filter's audit (a bound or hard row off): fallback ran
  // Rejections and the protective stop. These (and only these) are updated by a rejected step too;
  // every other field keeps describing the last accepted step.
  bool protective_stop = false;       // latched: every step brakes until reset_protective_stop()
  int consecutive_rejections = 0;     // rejected steps since the last accepted one
  bool braking = false;               // the last step returned the braking command (rejected or stopped)
  // The step ran out of its budget (step_budget_s or qp_work_budget) and braked; how often so far.
  bool budget_exhausted = false;
  std::uint64_t budget_exhaustions = 0;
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

  // One control step. q, qd: stacked joint positions [rad] and velocities [rad/s] (n each, in
  // layout() order); command: n, receives q̇* [rad/s] or Γ* [N·m]. The input is validated first
  // (validate_step_input). noexcept, allocation-free.
  //
  // The state machine (the C ABI documents the same in semsafe.h):
  //   RUNNING --valid input--> kOk, the filtered command; the rejection count returns to 0
  //   RUNNING --rejected input--> kInvalidInput (input_check() says why), the braking command;
  //            the count grows, and at protective_stop_after consecutive rejections: STOPPED
  //   STOPPED --any input--> kProtectiveStop (valid input) or kInvalidInput, the braking command
  //   STOPPED --reset_protective_stop()--> RUNNING
  // The braking command never replays a command open loop. Velocity level: from the measured q̇
  // (when it is usable; else from the last command returned, which the drive follows) towards 0
  // by at most acceleration_max · period per step. Torque level: g(q) + c(q, q̇) − α brake_damping ·
  // M(q) q̇ (α ≤ 1 as the torque limits allow), at the measured state when usable, else at the model's
  // prediction of it (the last usable state carried forward by the forward dynamics under the
  // commands sent since, RK4) — before the first accepted step too: gravity is compensated as soon
  // as one usable q was seen. Only when no usable q was ever given is the torque command zero
  // (nothing is known to hold the arm up). Without measurements the hold is open loop: it stops
  // and holds the arm as long as the model matches the plant (the simulator: 1.1 cm of TCP travel
  // from 1.2 rad/s, then still, over 2 s of NaN states); on a real arm a latched protective stop
  // is the cue to engage the mechanical brakes.
  // With a usable state and a bad nominal, and while STOPPED with a usable state, the braking
  // command is the nominal of a full filter step (every barrier row holds while the arm brakes;
  // the diagnostics describe that step, outcome kFallback, braking set; last_safe_command() is
  // its result). With a bad state no row can be built and the braking command goes out as it is.
  // A rejected state leaves every other piece of filter state (warm start, last_safe_command(),
  // nominal_command(), the diagnostics but the rejection fields) exactly as it was, also when
  // the step is rejected after the core ran (a non-finite result).
  StepStatus step(const Eigen::Ref<const Eigen::VectorXd>& q, const Eigen::Ref<const Eigen::VectorXd>& qd,
                  const Nominal& nominal, Eigen::Ref<Eigen::VectorXd> command) noexcept;
  // A step whose input the caller already rejected (a binding that got a NULL array or a wrong
  // size): the braking command from whatever part of the state is usable (q and qd may be
  // nullptr; otherwise dof() values each), counted as a rejection like one of step().
  // command must have dof() entries. noexcept, allocation-free.
  void reject_step(const double* q, const double* qd, Eigen::Ref<Eigen::VectorXd> command) noexcept;
  bool protective_stop() const noexcept;
  // Clears a latched protective stop and the rejection count; the next step runs the filter. The
  // caller decides when the cause is gone (UR: the operator's "reset" after a protective stop).
  void reset_protective_stop() noexcept;

  const Diagnostics& diagnostics() const noexcept;
  const InputCheck& input_check() const noexcept;           // of the last step
  const Eigen::VectorXd& last_safe_command() const noexcept;  // the last command an accepted step returned
  // Torque level with a declared model error and model_observer_time_s > 0: the disturbance
  // torque the observer estimates (the plant's torque the model does not explain, clamped to the
  // declared bound), per joint, as of the last step whose command was sent; zero otherwise.
  // `out` has dof() entries (other sizes: nothing is written).
  void disturbance_estimate(Eigen::Ref<Eigen::VectorXd> out) const noexcept;
  const RowSet& rows() const noexcept;
  const std::string& row_name(int row) const noexcept;  // valid after a step for 0 ≤ row < rows
  const Eigen::VectorXd& nominal_command() const noexcept;  // u_nom of the last step
  FilterLevel level() const noexcept;
  int dof() const noexcept;
  int arms() const noexcept;
  int arm_offset(int arm) const noexcept;
  const JointLayout& layout() const noexcept;
  const Cell& cell() const noexcept;
  const std::vector<CollisionBody>& bodies() const noexcept;
  // Self-collision pairs (indices into bodies()) kept after the set-up cull.
  const std::vector<std::pair<int, int>>& self_pairs() const noexcept;
  // What the row planner left out at set-up and why (e.g. "C_env laptop ~ ur5e/shoulder: no rows,
  // the body cannot reach the obstacle (…)"); re-planned by set_environment.
  const std::vector<std::string>& plan_notes() const noexcept;
  FilterGains& settings() noexcept;  // run-time settings: may be changed between steps
  const FilterGains& settings() const noexcept;
  const FilterCapacity& capacity() const noexcept;  // fixed at set-up
  FilterSettings current_settings() const;          // both, as one struct

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

// Checks one step's input against `layout` (sizes, finiteness, joint ranges, the nominal's posture,
// joint command and task targets) in a fixed order — per joint q_i, q̇_i, then range; posture;
// joint command or targets — and reports the first problem. noexcept, allocation-free.
InputCheck validate_step_input(const JointLayout& layout, const Eigen::Ref<const Eigen::VectorXd>& q,
                               const Eigen::Ref<const Eigen::VectorXd>& qd, const Nominal& nominal, Eigen::Index command_size) noexcept;

// Every setting's documented range (docs/settings.md): the filter refuses a value outside it at
// creation (and the C ABI at every settings change), naming the field, its value and the range —
// kNotFinite for NaN or an infinity the field does not allow, kInvalidArgument otherwise. Ranges are
// wide (a period up to 0.1 s, gains up to 10⁴ /s, penalties 10⁻³…10¹²) but finite: 1e308 periods,
// 1e300 gains or 1e-300 penalties are mistakes, not tunings.
void validate_settings(const FilterSettings& s);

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
