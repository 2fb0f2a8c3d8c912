#pragma once
// semsafe::conformance — the scenario library shared by semsafe-demo and semsafe-conformance.
//
// A Scenario is one closed-loop episode of the dual-arm cell: a semantic scene with its merged
// rules, a static environment (C_env obstacles), an initial joint state and, per arm, a list of
// timed TCP waypoints (the naive nominal "task": it deliberately leads the arms across hazards and
// into each other; the last waypoint of each active arm is that arm's goal). Two sources:
//   * table4_scenario(): the paper's three Table 4 scenes (docs/evaluation.md) with fixed targets;
//   * random_scenario(seed): seeded randomized adversarial episodes — random hazard objects and
//     static obstacles, random held payloads, random explicit rules on top of the built-in rule
//     base, waypoints above the hazards, and the other arm driven into the first one's workspace.
// An Episode runs one Scenario with one filter mode (no filter / Geo-CBF / Sem-CBF) on the
// built-in simulator. The filter under test is the product vendors link: the C ABI of the shared
// library (capi/semsafe.h) — semsafe_filter_create from the cell file (semsafe_cell_load_file), the
// settings and environment converted field by field, a semsafe_scene_t fed with the scenario's
// scene document and its merged rules as JSON (semsafe_scene_set_json, built-in rules off: the
// merged rules are passed whole), every step through semsafe_filter_step. A second "judge"
// filter (the C++ CellFilter), always with the full scene attached and its own scene buffer,
// measures every category's barrier values on the executed trajectory; its command is discarded.
// The episode's step is split into prepare() / filter_step() / finish() so that a real-time harness
// can time exactly the filter step: filter_step() is the one semsafe_filter_step call.
//
// Set-up (constructors, scenario builders) allocates and may throw semsafe::Error (a C ABI failure
// carries the C ABI's message). prepare(), filter_step() and finish() allocate nothing (the filter
// step is the product's allocation-free [rt] step). Thread-safety: an Episode belongs to one
// control thread, except publish_update(), which is the single writer of both scenes (one writer,
// one reader each: the C scene handle is read by the filter under test, the judge's buffer by the
// judge, both on the control thread; capi/semsafe.h: the [writer] functions may run concurrently
// with semsafe_filter_step).
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "semsafe/filter.hpp"
#include "semsafe/model.hpp"
#include "semsafe/rules.hpp"
#include "semsafe/scene.hpp"
#include "semsafe/scene_buffer.hpp"
#include "semsafe/sim.hpp"
#include "judge.hpp"   // the independent judge (judge/)
#include "semsafe.h"  // the C ABI (capi/), the filter under test

namespace semsafe::conformance {

enum class FilterMode { kNone = 0, kGeo = 1, kSem = 2 };
const char* mode_name(FilterMode m) noexcept;  // "no filter", "Geo-CBF", "Sem-CBF"

// Arm `arm` heads for `position` from time t_s on (until the next waypoint's time).
struct Waypoint {
  double t_s = 0.0;
  Vec3 position = Vec3::Zero();
};

// The target of one arm at time t [s]: piecewise linear through the waypoints, holding the first
// before its time and the last after it. `waypoints` must not be empty. noexcept, no allocation.
Vec3 waypoint_target(const std::vector<Waypoint>& waypoints, double t) noexcept;

// Bad nominal input over a window of steps (adversarial episodes): the nominal becomes a joint
// command of NaN (rejected by the filter: the episode goes on with the command the C ABI returns),
// of ±10⁶ (saturating, sign flipping every step) or of ± the joint limit (velocity or torque,
// sign flipping every step).
struct NominalFault {
  enum class Kind { kNaN, kSaturating, kSignFlip };
  int first_step = 0;
  int steps = 0;
  Kind kind = Kind::kNaN;
};

// A free scene object that slides (translates, world frame) at `velocity` [m/s] from `start_s` to
// `stop_s`: the ground truth changes while the arms move (the perception side publishes a new scene
// every step, Episode::publish_scene).
struct MovingObject {
  int object = -1;  // index into Scenario::scene.objects (not held)
  Vec3 velocity = Vec3::Zero();
  double start_s = 0.0, stop_s = 0.0;
};

// The plant is not the filter's model (the soak's model_mismatch family): every link's mass and
// rotational inertia scaled (CoM kept), a payload at the TCP that neither the filter nor the scene
// knows of, viscous joint friction the model lacks, and the command applied some periods late.
// The defaults: the plant is the model.
struct PlantMismatch {
  std::array<std::vector<double>, 2> link_scale;       // per arm, one factor per link; empty = 1
  std::array<double, 2> payload_kg{0.0, 0.0};          // a point mass at each TCP
  std::array<double, 2> viscous_friction{0.0, 0.0};    // [N·m·s/rad], every joint of the arm
  int delay_steps = 0;                                  // 0 or 1: the plant gets the previous command
  bool any() const noexcept;
};

struct Scenario {
  std::string name;         // "table4_electronics", "random_0000002a"
  std::string description;  // one line for people
  semantics::Scene scene;
  std::string scene_json;   // the "semsafe.scene/1" document `scene` was parsed from (what the C ABI gets)
  semantics::MergedRules rules;  // the reference rules the judge enforces
  semantics::RuleBaseParams rule_params;  // what built the built-in part of `rules`
  semantics::RuleSet explicit_rules;      // the explicit part (random episodes), merged into `rules`
  Environment env;
  Eigen::VectorXd q0;       // initial joint positions (stacked, n)
  std::array<std::vector<Waypoint>, 2> waypoints;  // per arm; empty = hold the posture
  double duration_s = 6.0;
  std::uint64_t seed = 0;   // random episodes: the seed; Table 4: 0
  std::vector<NominalFault> nominal_faults;  // none by default
  std::vector<MovingObject> moving_objects;  // none by default: the scene is static
  PlantMismatch plant;      // none by default: the plant is the model
  // The ground-truth scene at time t [s]: `scene` with every moving object displaced and, while it
  // moves, its velocity set (what a tracking perception side reports). Allocates.
  semantics::Scene scene_at(double t_s) const;
};

// A cell file loaded twice: the C++ Cell (scenarios, simulator, judge) and the C ABI cell handle the
// filter under test is created from (semsafe_cell_load_file), checked to have the same arms.
// Set-up only; throws semsafe::Error (the C ABI's message when semsafe_cell_load_file fails).
class CellFile {
 public:
  explicit CellFile(const std::string& path);
  CellFile(const CellFile&) = delete;
  CellFile& operator=(const CellFile&) = delete;
  ~CellFile();
  const std::string& path() const noexcept { return path_; }
  const Cell& cell() const noexcept { return cell_; }
  const semsafe_cell_t* handle() const noexcept { return handle_; }

 private:
  std::string path_;
  Cell cell_;
  semsafe_cell_t* handle_ = nullptr;
};

// Names of the three Table 4 scenes, in the paper's order.
const std::vector<std::string>& table4_names();
// The Table 4 scenario `name` (one of table4_names()), scene from models/scenes/<name>.json.
// Waypoint times scale with duration_s. Throws semsafe::Error for an unknown name.
Scenario table4_scenario(const Cell& cell, const std::string& name, double duration_s = 6.0);
// A seeded randomized adversarial scenario (same seed → same scenario). The generator re-draws
// (deterministically) until the initial state keeps every constraint with 1 cm of clearance.
Scenario random_scenario(const Cell& cell, std::uint64_t seed, double duration_s = 4.0);

// Merged rules for `scene` from the built-in rule base with `params` plus `explicit_rules`.
semantics::MergedRules merged_rules(const semantics::Scene& scene, const semantics::RuleBaseParams& params,
                                    const semantics::RuleSet& explicit_rules);
// The merged rules as one rule set (every merged rule, active or not, in merge order, with its
// strictest parameters, and the merged safety limits). Merged alone against the same scene — the C
// ABI's publication with built-in rules off — it gives back the same merged rules (merging keeps the
// first-seen order and the strictest parameters; activity comes from the scene).
semantics::RuleSet as_rule_set(const semantics::MergedRules& merged);

// The C ABI settings for `s`: every field of semsafe_filter_settings_t from its FilterSettings
// namesake; the capacities for obstacles and moving spheres at least the defaults and at least what
// `env` holds. Throws semsafe::Error when `s` sets a C++-only field (one semsafe_filter_settings_t
// does not have) to other than its default: the C filter would silently run with the default.
// (reduced_mode is the exception: Episode applies it with semsafe_filter_set_reduced_mode.)
semsafe_filter_settings_t to_c_settings(const FilterSettings& s, const Environment& env);

// The C++ view of the C ABI diagnostics the Episode and the harness read (semsafe_diagnostics_t).
struct FilterDiagnostics {
  int step_status = SEMSAFE_ERR_WRONG_STATE;  // semsafe_status_t of the last semsafe_filter_step
  FilterOutcome outcome = FilterOutcome::kNominal;
  std::array<double, kNumBarrierCategories> h_min{};
  int rows = 0, active_rows = 0;
  double slack_max = 0.0, slack_sum = 0.0;
  int qp_status = 0, qp_iterations = 0;
  double compute_time_s = 0.0, correction_norm = 0.0;
  bool scene_stale = false;
  std::uint64_t scene_sequence = 0;
  int semantic_rows = 0, semantic_rows_dropped = 0;
  bool reduced_mode = false;
  bool plant_lagging = false;   // velocity level: the plant did not follow the previous command
  double tracking_error = 0.0;  // [rad/s]
  bool budget_exhausted = false;  // the step ran out of its time or QP-work budget and braked
};

// A time step violates a category when its smallest barrier value is below −kViolationTolerance
// (m, rad or rad/s): the measurement tolerance of a sampled-data loop.
inline constexpr double kViolationTolerance = 1e-4;
// An arm's task is complete when its TCP ends within this distance of its goal [m].
inline constexpr double kGoalTolerance = 0.05;

// The independent judge's verdict on an episode's executed trajectory (judge/judge.hpp): every
// state the filter was given plus the final one. The published figures.
struct JudgeStats {
  bool judged = false;
  int steps = 0;                                         // judged states
  std::array<int, kNumBarrierCategories> violating{};    // states violating, by category
  std::array<int, kNumBarrierCategories> silent{};       // of which the filter neither saw nor flagged
  std::array<double, kNumBarrierCategories> min_value{}; // smallest value (+inf: no such constraint)
  std::array<std::array<char, 96>, kNumBarrierCategories> worst{};  // the constraint attaining it
  int silent_total() const noexcept { return silent[0] + silent[1] + silent[2] + silent[3]; }
  double pct(int category) const noexcept { return steps ? 100.0 * violating[static_cast<std::size_t>(category)] / steps : 0.0; }
};

struct EpisodeStats {
  JudgeStats judge;  // the independent judge (after Episode::run_judge); the rest: the filter's rows
  int steps = 0;
  std::array<int, kNumBarrierCategories> violating{};   // steps with h < −tolerance, by category
  std::array<double, kNumBarrierCategories> h_min{};    // over the episode (1e9 = no row)
  // The judge's row that attained h_min, per category ("" = no row), NUL-terminated.
  std::array<std::array<char, 96>, kNumBarrierCategories> worst_row{};
  int nominal = 0, modified = 0, slack = 0, fallback = 0, stale = 0, invalid = 0;
  int lagging = 0;  // velocity level: steps the filter diagnosed the plant lagging its command
  long long qp_iterations_sum = 0;
  int qp_iterations_max = 0;
  double slack_max = 0.0;
  int active_arms = 0;
  double start_distance_m = 0.0;  // Σ over active arms of |TCP − goal| at the start
  double final_distance_m = 0.0;  // max over active arms of |TCP − goal| at the end
  bool task_completed = false;    // every active arm within kGoalTolerance of its goal
  // FNV-1a (64 bit) over the bytes of every command sent to the plant, in order: two builds, or the
  // C++ and the C ABI path, filter bit-identically when their digests agree.
  std::uint64_t command_digest = 14695981039346656037ull;
  double pct(int category) const noexcept { return steps ? 100.0 * violating[static_cast<std::size_t>(category)] / steps : 0.0; }
};

class Episode {
 public:
  // `scene_max_age_s`: the filter's scene is stale after this age (the judge never goes stale).
  // `simulated_clock`: the scenes' stamps and ages run on the episode's own time (step × period)
  // instead of the steady clock, so that staleness and the prediction of moving objects do not
  // depend on how fast the machine runs (the soak; a real-time harness keeps the steady clock).
  Episode(const CellFile& cell, const Scenario& scenario, FilterLevel level, FilterMode mode, double scene_max_age_s = 1e9,
          FilterSettings settings = {}, bool simulated_clock = false);
  Episode(const Episode&) = delete;
  ~Episode();
  Episode& operator=(const Episode&) = delete;

  int total_steps() const noexcept { return total_steps_; }
  int step_index() const noexcept { return k_; }
  bool done() const noexcept { return k_ >= total_steps_ || failed_; }

  // One control step in three parts (allocation-free): read the plant state and set the nominal
  // targets; the filter step (the part a harness times: exactly one semsafe_filter_step call);
  // diagnostics (semsafe_filter_get_diagnostics), judge, bookkeeping, command to the plant, plant
  // integration.
  void prepare() noexcept;
  StepStatus filter_step() noexcept {
    c_status_ = semsafe_filter_step(filter_.get(), q_.data(), qd_.data(), n_, &c_nominal_, cmd_.data(), n_);
    return c_status_ == SEMSAFE_OK ? StepStatus::kOk : StepStatus::kInvalidInput;
  }
  void finish() noexcept;
  // prepare + filter_step + finish.
  void step() noexcept;

  // Semantic side (single writer of both scenes): re-publishes the scene with fresh stamps — the
  // judge's with the reference rules, the filter's (semsafe_scene_set_json) with `filter_rules` (a
  // tightened variant, or the reference when null). Allocates (semantic side); may throw
  // semsafe::Error (the C ABI's message when the C scene rejects the publication).
  void publish_update(const semantics::MergedRules* filter_rules = nullptr);
  // Semantic side: publishes `scene` (the scenario's objects, moved: Scenario::scene_at) with the
  // scenario's rules to both scenes, fresh stamps. Allocates; may throw semsafe::Error.
  void publish_scene(const semantics::Scene& scene);

  // The filter under test (C ABI handle, owned by the Episode) and its last step's diagnostics.
  const semsafe_filter_t* filter() const noexcept { return filter_.get(); }
  const FilterDiagnostics& filter_diagnostics() const noexcept { return diag_; }
  const Diagnostics& judge_diagnostics() const noexcept { return judge_.diagnostics(); }
  // The cell's collision bodies (the judge's, built from the same cell as the filter under test).
  const std::vector<CollisionBody>& bodies() const noexcept { return judge_.bodies(); }
  const Scenario& scenario() const noexcept { return scenario_; }
  FilterMode mode() const noexcept { return mode_; }
  const sim::CellSimulator& plant() const noexcept { return plant_; }
  // The command of the last filter_step (what the C ABI returned; the plant gets it in finish(),
  // PlantMismatch::delay_steps late).
  const Eigen::VectorXd& command() const noexcept { return cmd_; }
  // Statistics so far (final distances are those of the current state).
  EpisodeStats stats() const;
  // Runs the independent judge over the executed trajectory so far (the states the filter was given,
  // the commands sent, what the filter reported, and the current state) and keeps its verdict in
  // stats().judge. Set-up side: allocates; call it when the episode is done (outside a timed loop).
  void run_judge();
  // The judge's full report (every constraint) of the last run_judge().
  const ::semsafe::judge::Report& judge_report() const noexcept { return verdict_->report(); }
  // Writes the judged trajectory as CSV, one row per recorded step: step, t_s, the filter's outcome
  // and h_min per category, the judge's minimum per category, and the judge's smallest C_self /
  // C_env / C_sem constraint (name, value). Set-up side (allocates, re-evaluates every step).
  void write_judge_trace(std::ostream& out);

 private:
  Vec3 tcp_position(int arm) const noexcept;
  std::string rules_json(const semantics::MergedRules& rules) const;
  const Scenario& scenario_;
  FilterLevel level_;
  FilterMode mode_;
  double period_s_ = 0.002;
  semantics::RuleContext rule_context_;  // the cell's arm and link names, for the rules JSON
  struct FilterDelete {
    void operator()(semsafe_filter_t* f) const noexcept { semsafe_filter_destroy(f); }
  };
  struct SceneDelete {
    void operator()(semsafe_scene_t* s) const noexcept { semsafe_scene_destroy(s); }
  };
  std::unique_ptr<semsafe_filter_t, FilterDelete> filter_;  // the filter under test
  std::unique_ptr<semsafe_scene_t, SceneDelete> scene_;     // its scene (attached in Sem-CBF mode)
  semantics::SceneBuffer judge_buffer_;
  CellFilter judge_;
  sim::CellSimulator plant_;
  std::size_t n_ = 0;
  Eigen::VectorXd q_, qd_, cmd_, nominal_cmd_, judge_cmd_;
  Eigen::VectorXd fault_limit_;  // per joint: velocity_max (velocity level) or torque_max
  const NominalFault* fault_ = nullptr;  // the fault active this step (prepare), or none
  Nominal nominal_;  // the judge's nominal (the same targets as c_targets_)
  Nominal fault_nominal_;  // a joint command while a fault is active
  std::array<semsafe_task_target_t, 2> c_targets_{};
  semsafe_nominal_t c_nominal_{};
  semsafe_status_t c_status_ = SEMSAFE_ERR_WRONG_STATE;
  semsafe_diagnostics_t c_diag_{};
  FilterDiagnostics diag_;
  Mat3 down_;
  int total_steps_ = 0, k_ = 0;
  static double episode_clock(void* episode);  // the simulated clock [s]: kClockOrigin + k · period
  bool failed_ = false;
  EpisodeStats st_;
  // the executed trajectory for the independent judge (capacity: total_steps_, set up front)
  std::unique_ptr<::semsafe::judge::Judge> verdict_;
  Eigen::MatrixXd traj_q_, traj_qd_, traj_u_;
  std::vector<::semsafe::judge::FilterReport> traj_filter_;
  void record(const Eigen::VectorXd& u) noexcept;
  // the command to the plant, PlantMismatch::delay_steps late (allocation-free)
  void send(const Eigen::VectorXd& u) noexcept;
  Eigen::VectorXd delayed_;
  bool have_delayed_ = false;
};

// Runs one whole episode (no timing), judges it and returns its statistics.
EpisodeStats run_episode(const CellFile& cell, const Scenario& scenario, FilterLevel level, FilterMode mode);

}  // namespace semsafe::conformance
