#pragma once
// semsafe::judge — an independent safety judge of an executed trajectory.
//
// The judge decides, from the states the plant actually went through and the commands it was
// sent, whether each constraint of the cell held. It shares no constraint code with the filter:
//   * kinematics: Orocos KDL chains built from the cell, robot and tool JSON files by the judge's
//     own parser (standard DH robots), not semsafe::Model;
//   * distances: FCL (GJK/libccd, and its contact depth for overlaps) on the files' collision
//     capsules and spheres, the scene's held objects and the obstacles' vertices (the judge builds
//     its own convex hulls), not the filter's geometry;
//   * semantic predicates straight from the rule definitions (docs/constraints.md): keep_out as
//     signed distance, not_above as the subject's projection against the exact footprint polygon
//     of the object (not a bounding box), keep_upright as the angle between the object's up axis
//     and world +z, speed_near and the UR-style speed/momentum limits from the measured twist.
// Only data types (Scene, MergedRules, Environment) come from the library.
//
// What is judged (the definitions are in judge/README.md):
//   C_lim  joint positions within their range, |q̇| ≤ velocity limit, the command within its limit
//          (torque level: |τ| ≤ torque limit; velocity level: |q̇_cmd| ≤ velocity limit);
//   C_self every body of one arm (link capsules, tool capsules, held object) against every body of
//          the other, and within an arm the bodies at least `within_arm_min_separation` links apart
//          (tool and held object count as the last link): distance ≥ margin_self;
//   C_env  every body against every static obstacle (distance ≥ margin_env), the bodies of every
//          link but the first against the table plane (height ≥ margin_env) and the held objects
//          too (they may touch it: height ≥ −held_table_allowance), moving spheres, and each TCP
//          inside the workspace box when enabled;
//   C_sem  every active merged rule and the scene's TCP/elbow speed and momentum limits.
// A step violates a constraint when its value is below −tolerance. A step is a *silent violation*
// when the judge sees a violation in a category the filter enforces while the filter reported
// h_min ≥ 0 in that category (it saw nothing wrong) and neither slack nor a fallback.
//
// Set-up allocates and throws semsafe::Error with the file and field. evaluate() and observe()
// allocate (KDL joint arrays, the not_above projections) and are meant for offline use (after an
// episode), not for the 500 Hz loop.
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "semsafe/barriers/environment.hpp"
#include "semsafe/filter.hpp"
#include "semsafe/rules.hpp"
#include "semsafe/scene.hpp"

namespace semsafe::judge {

inline constexpr int kCategories = 4;  // C_lim, C_self, C_env, C_sem (BarrierCategory order)
const char* category_name(int category) noexcept;  // "C_lim", …

struct Options {
  FilterLevel level = FilterLevel::kTorque;  // what the command u is (torques or joint velocities)
  double tolerance = 1e-4;                   // [m, rad, rad/s, N·m, kg·m/s]
  double margin_self_m = 0.02;               // C_self: distance ≥ this
  double margin_env_m = 0.02;                // C_env (obstacles, table, moving spheres): distance ≥ this
  int within_arm_min_separation = 3;         // C_self within an arm: links at least this far apart
  double held_table_allowance_m = 0.002;     // a held object may touch the table and sink this far into it
  bool reduced_mode = false;                 // the UR-style reduced limits in force for every arm
};

// The options that judge what a filter with `settings` at `level` is asked to keep: its margins,
// within-arm separation and reduced mode (the constraints' definitions, not the filter's code).
Options options_for(const FilterSettings& settings, FilterLevel level, double tolerance = 1e-4) noexcept;

// What the filter reported for the state of one step (for the silent-violation rule).
struct FilterReport {
  bool present = false;  // false: no filter in the loop (a no-filter baseline): nothing is silent
  std::array<double, kCategories> h_min{{1e9, 1e9, 1e9, 1e9}};  // the filter's own smallest h
  std::array<bool, kCategories> enforced{{true, true, true, true}};  // categories it was asked to keep
  bool flagged = false;  // outcome slack or fallback (or the step was rejected)
  int outcome = 0;       // FilterOutcome, for the report
};

// One judged constraint over the trajectory.
struct ConstraintStats {
  std::string name;  // "C_self ur5e/forearm ~ ur10e/2f85_fingers", "C_sem not_above(ur5e.held_object, laptop)"
  int category = 0;
  int violating_steps = 0, silent_steps = 0;
  double min_value = std::numeric_limits<double>::infinity();  // smallest value (its unit: m, rad, …)
  int min_step = -1, first_step = -1;  // step of the smallest value; first violating step
  double filter_h_at_first = 0.0;      // the filter's h_min of the category at the first violating step
  int filter_outcome_at_first = -1;    // and its outcome (−1: no filter)
};

struct Report {
  int steps = 0;
  std::array<int, kCategories> violating_steps{};  // steps with some violation in the category
  std::array<int, kCategories> silent_steps{};     // of which silent
  std::array<double, kCategories> min_value{};     // smallest value over the trajectory (+∞: none)
  std::array<int, kCategories> worst_constraint{}; // index into constraints (−1: none)
  std::array<int, kCategories> first_step{};       // first violating step (−1: none)
  std::vector<ConstraintStats> constraints;        // every judged constraint, in a fixed order
  int silent_total() const noexcept { return silent_steps[0] + silent_steps[1] + silent_steps[2] + silent_steps[3]; }
  double pct(int c) const noexcept { return steps ? 100.0 * violating_steps[static_cast<std::size_t>(c)] / steps : 0.0; }
  // Multi-line summary for people: per category the violating and silent steps and the worst
  // constraint, then every violated constraint. Allocates.
  std::string describe() const;
};

class Judge {
 public:
  // `cell_file`: a "semsafe.cell/1" file (robots of kinematics "dh_standard", tools mounted on the
  // flange). `scene`/`rules`: the ground truth scene and the rules that hold in it (inactive rules
  // are not judged). `env`: the static environment. Throws semsafe::Error.
  Judge(const std::string& cell_file, const semantics::Scene& scene, const semantics::MergedRules& rules, const Environment& env,
        const Options& options = {});
  ~Judge();
  Judge(Judge&&) noexcept;
  Judge& operator=(Judge&&) noexcept;

  int dof() const noexcept;  // stacked joints (cell order)
  // The value of every constraint (report().constraints order; +∞ for a constraint of an earlier
  // scene that the current one does not have) at one state: q, q̇, command u (size dof each; u may
  // be null: commands not judged), at time t [s] (moving obstacles). Returns the per-category
  // minimum. Non-finite input gives −∞ for C_lim.
  std::array<double, kCategories> evaluate(const double* q, const double* qd, const double* u, double t_s);
  const std::vector<double>& values() const noexcept;  // of the last evaluate()
  // The ground truth changed (an object moved, was grasped or released, the rules changed): the
  // following steps are judged against this scene. The report goes on: a constraint of the new
  // scene with the name of an earlier one (the same bodies, obstacle or rule) continues its
  // statistics; new ones are appended to report().constraints; those the scene no longer has
  // keep their statistics. Throws semsafe::Error (and keeps the previous scene) when the scene's
  // arms do not match the cell or a grasp or rule names an object the scene lacks. Allocates.
  void set_scene(const semantics::Scene& scene, const semantics::MergedRules& rules);
  // Judges one executed step (evaluate + bookkeeping). Returns whether the step was silent.
  bool observe(const double* q, const double* qd, const double* u, double t_s, const FilterReport& filter);
  const Report& report() const noexcept;
  void reset();  // forget the observed steps (and the constraints of earlier scenes)

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The 2-D signed distance between two convex point sets in the plane given by their vertices
// (each a convex polygon, a segment or a point, optionally inflated by a radius): the separation
// when apart, minus the penetration depth when overlapping. Exact for polygons (separating-axis
// candidates: edge normals of both) and for inflated segments (plus the vertex–segment
// directions). Exposed for the tests.
double signed_distance_2d(const std::vector<Eigen::Vector2d>& a, double radius_a, const std::vector<Eigen::Vector2d>& b, double radius_b);
// Convex hull of points in the plane (counter-clockwise, no collinear points). Exposed for tests.
std::vector<Eigen::Vector2d> convex_hull_2d(std::vector<Eigen::Vector2d> points);

}  // namespace semsafe::judge
