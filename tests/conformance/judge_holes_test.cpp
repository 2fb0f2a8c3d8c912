// The coverage holes an outside judge found, closed: in each case the independent judge (judge/)
// watches a closed loop of the C++ filter and the simulator. Run once with the filter blind to
// what it used to miss — the old behaviour — the judge reports the violation and calls it
// silent; run with the filter as built, the judge finds nothing.
//   * held objects as collision bodies between the arms (C_self): the arms swap places while the
//     UR5e holds a cup, which passes the UR10e;
//   * static obstacles against the shoulder and upper arm (C_env): a post beside the UR5e's
//     base that its upper arm sweeps through when the arm turns.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "judge.hpp"
#include "paths.hpp"
#include "scenario.hpp"
#include "semsafe/filter.hpp"
#include "semsafe/sim.hpp"

namespace {

using namespace semsafe;
using namespace semsafe::conformance;
namespace sem = semsafe::semantics;

const std::string& cell_path() {
  static const std::string p = semsafe::testing::model_path("cells/dual_ur.json");
  return p;
}
const Cell& cell() {
  static const Cell c = Cell::from_json_file(cell_path());
  return c;
}

struct Loop {
  FilterLevel level = FilterLevel::kTorque;
  Eigen::VectorXd q0;
  std::array<Vec3, 2> target{};
  std::array<bool, 2> active{{true, true}};
  double seconds = 4.0;
};

// The filter (given `filter_env` and, when not null, `filter_scene` with no rules) in closed loop;
// the judge given the truth (`scene`, `env`). Returns the judge's report.
judge::Report run(const Loop& L, const Environment& filter_env, const sem::Scene* filter_scene, const sem::Scene& scene, const Environment& env) {
  const FilterSettings settings;
  CellFilter filter(cell(), L.level, settings, filter_env);
  sem::SceneBuffer buffer(sem::SceneCapacity{}, 1e9);
  if (filter_scene) {
    buffer.publish(*filter_scene, sem::MergedRules{});
    filter.attach_scene(&buffer);
  }
  judge::Options jo;
  jo.level = L.level;
  judge::Judge jg(cell_path(), scene, sem::MergedRules{}, env, jo);
  sim::SimSettings ss;
  ss.hard_stops = false;
  sim::CellSimulator plant(cell(), ss);
  const int n = cell().total_dof();
  Eigen::VectorXd q = L.q0, qd = Eigen::VectorXd::Zero(n), cmd = Eigen::VectorXd::Zero(n);
  EXPECT_EQ(plant.set_state(q, qd), sim::Status::kOk);
  for (int a = 0; a < 2; ++a) {
    plant.set_mode(a, L.level == FilterLevel::kTorque ? sim::ActuationMode::kTorque : sim::ActuationMode::kVelocity);
    plant.set_velocity_bandwidth(a, 500.0);
  }
  Nominal nominal;
  nominal.targets.resize(2);
  Mat3 down;
  down << 1, 0, 0, 0, -1, 0, 0, 0, -1;
  for (int a = 0; a < 2; ++a) {
    nominal.targets[std::size_t(a)].active = L.active[std::size_t(a)];
    nominal.targets[std::size_t(a)].position = L.target[std::size_t(a)];
    nominal.targets[std::size_t(a)].rotation = down;
  }
  const int steps = static_cast<int>(std::lround(L.seconds / settings.period_s));
  for (int k = 0; k < steps; ++k) {
    plant.get_state(q, qd);
    if (filter.step(q, qd, nominal, cmd) != StepStatus::kOk) break;
    const Diagnostics& d = filter.diagnostics();
    judge::FilterReport f;
    f.present = true;
    for (std::size_t c = 0; c < 4; ++c) f.h_min[c] = d.h_min[c];
    f.enforced = {true, true, true, false};
    f.flagged = d.outcome == FilterOutcome::kSlack || d.outcome == FilterOutcome::kFallback;
    f.outcome = static_cast<int>(d.outcome);
    jg.observe(q.data(), qd.data(), cmd.data(), k * settings.period_s, f);
    plant.set_command(cmd);
    plant.step(settings.period_s);
  }
  return jg.report();
}

int violating_named(const judge::Report& r, int category, const std::string& part) {
  int v = 0;
  for (const auto& c : r.constraints)
    if (c.category == category && c.name.find(part) != std::string::npos) v += c.violating_steps;
  return v;
}

Vec3 tcp(const Eigen::VectorXd& q, int arm) {
  sim::CellSimulator s(cell());
  EXPECT_EQ(s.set_state(q, Eigen::VectorXd::Zero(q.size())), sim::Status::kOk);
  return s.tcp_pose(arm).translation();
}

TEST(JudgeHoles, HeldObjectsAreCollisionBodiesBetweenTheArms) {
  // table4_electronics: the UR5e holds a cup, the UR10e a funnel; the arms swap TCP positions
  const Scenario sc = table4_scenario(cell(), "table4_electronics", 4.0);
  Loop L;
  L.q0 = sc.q0;
  L.seconds = 6.0;  // the velocity level's blind filter reaches the other arm after about 4 s
  L.target = {tcp(sc.q0, 1), tcp(sc.q0, 0)};
  sem::Scene no_grasps = sc.scene;
  no_grasps.grasps.clear();
  const Environment none;  // no obstacles, the table only: this is about the arms
  for (const FilterLevel lv : {FilterLevel::kVelocity, FilterLevel::kTorque}) {
    SCOPED_TRACE(lv == FilterLevel::kTorque ? "torque" : "velocity");
    L.level = lv;
    // the old behaviour: the filter does not know what the arms hold
    const judge::Report blind = run(L, none, &no_grasps, sc.scene, none);
    EXPECT_GT(violating_named(blind, 1, "held"), 0) << blind.describe();
    EXPECT_GT(blind.silent_steps[1], 0) << blind.describe();
    // as built: the held objects have C_self rows
    const judge::Report built = run(L, none, &sc.scene, sc.scene, none);
    EXPECT_EQ(built.violating_steps[1], 0) << built.describe();
    EXPECT_EQ(built.silent_total(), 0) << built.describe();
    RecordProperty(lv == FilterLevel::kTorque ? "torque_blind_held_self_steps" : "velocity_blind_held_self_steps",
                   std::to_string(violating_named(blind, 1, "held")));
  }
}

TEST(JudgeHoles, StaticObstaclesAreKeptFromEveryLink) {
  // a post beside the UR5e's base that its upper arm sweeps through when the arm turns from its
  // start posture to a target over +y; the UR10e holds still
  Eigen::VectorXd q0(12);
  q0 << 0.0, -1.2, 1.4, -1.77, -1.57, 0.0, M_PI, -1.4, 1.6, -1.77, -1.57, 0.0;
  // the upper arm's capsule midpoint at q0: its bearing, distance from the base axis and height
  sim::CellSimulator s(cell());
  ASSERT_EQ(s.set_state(q0, Eigen::VectorXd::Zero(12)), sim::Status::kOk);
  const CollisionShape& ua = s.model(0).link(1).collision.at(0);
  const Vec3 m = s.data(0).R[1] * (0.5 * (ua.a + ua.b)) + s.data(0).p[1];
  const Vec3 target(0.05, 0.45, tcp(q0, 0).z());
  const double b0 = std::atan2(m.y(), m.x()), bt = std::atan2(target.y(), target.x());
  const double turn = std::remainder(bt - b0, 2.0 * M_PI);
  ASSERT_GT(std::abs(turn), 1.0);  // the arm turns by more than 57°
  // a low post half way along the turn, where the upper arm passes (below the forearm)
  const double bp = b0 + 0.5 * turn, r = std::hypot(m.x(), m.y());
  const Vec3 c(r * std::cos(bp), r * std::sin(bp), 0.0);
  Environment env;
  std::vector<Vec3> v;
  for (int i = 0; i < 8; ++i) v.push_back(c + Vec3(i & 1 ? 0.04 : -0.04, i & 2 ? 0.04 : -0.04, i & 4 ? m.z() : 0.05));
  env.obstacles.push_back(geometry::ConvexPolytope::from_vertices(v));
  env.obstacle_names.push_back("post");
  Loop L;
  L.q0 = q0;
  L.target = {target, tcp(q0, 1)};
  L.active = {true, false};
  sem::Scene empty;
  empty.arms = {"ur5e", "ur10e"};
  const Environment none;
  for (const FilterLevel lv : {FilterLevel::kVelocity, FilterLevel::kTorque}) {
    SCOPED_TRACE(lv == FilterLevel::kTorque ? "torque" : "velocity");
    L.level = lv;
    const judge::Report blind = run(L, none, nullptr, empty, env);  // the filter without the post
    EXPECT_GT(violating_named(blind, 2, "upper_arm") + violating_named(blind, 2, "shoulder"), 0) << blind.describe();
    EXPECT_GT(blind.silent_steps[2], 0) << blind.describe();
    const judge::Report built = run(L, env, nullptr, empty, env);
    EXPECT_EQ(built.violating_steps[2], 0) << built.describe();
    EXPECT_EQ(built.silent_total(), 0) << built.describe();
  }
}

// Velocity level after a saturating nominal: a NaN joint command for 10 steps (rejected), then
// ±10⁶ rad/s alternating for 10 steps, then the task again, the UR5e carrying a filled cup over the
// laptop (table4_electronics, Sem-CBF with the scene's rules). The judge must find neither a
// violation nor a silent step: the filter's command stays one the plant can follow.
TEST(JudgeHoles, VelocityLevelAfterASaturatingNominal) {
  const Scenario sc = table4_scenario(cell(), "table4_electronics", 6.0);
  const FilterSettings settings;
  CellFilter filter(cell(), FilterLevel::kVelocity, settings, sc.env);
  sem::SceneBuffer buffer(sem::SceneCapacity{}, 1e9);
  buffer.publish(sc.scene, sc.rules);
  filter.attach_scene(&buffer);
  judge::Options jo;
  jo.level = FilterLevel::kVelocity;
  judge::Judge jg(cell_path(), sc.scene, sc.rules, sc.env, jo);
  sim::SimSettings ss;
  ss.hard_stops = false;
  sim::CellSimulator plant(cell(), ss);
  const int n = cell().total_dof();
  Eigen::VectorXd q = sc.q0, qd = Eigen::VectorXd::Zero(n), cmd = Eigen::VectorXd::Zero(n);
  ASSERT_EQ(plant.set_state(q, qd), sim::Status::kOk);
  for (int a = 0; a < 2; ++a) {
    plant.set_mode(a, sim::ActuationMode::kVelocity);
    plant.set_velocity_bandwidth(a, 500.0);
  }
  Mat3 down;
  down << 1, 0, 0, 0, -1, 0, 0, 0, -1;
  Nominal task, joint;
  task.targets.resize(2);
  joint.source = Nominal::Source::kJointCommand;
  const int steps = static_cast<int>(std::lround(sc.duration_s / settings.period_s));
  std::uint32_t events = 0;
  for (int k = 0; k < steps; ++k) {
    const double t = k * settings.period_s;
    plant.get_state(q, qd);
    for (int a = 0; a < 2; ++a) {  // the scenario's waypoints, piecewise linear
      const auto& w = sc.waypoints[std::size_t(a)];
      TaskTarget& tt = task.targets[std::size_t(a)];
      tt.active = !w.empty();
      if (w.empty()) continue;
      tt.position = waypoint_target(w, t);
      tt.rotation = down;
    }
    const bool nan = k >= 500 && k < 510, huge = k >= 510 && k < 520;
    if (nan) joint.joint_command = Eigen::VectorXd::Constant(n, std::nan(""));
    if (huge) joint.joint_command = Eigen::VectorXd::Constant(n, (k % 2 ? 1e6 : -1e6));
    const StepStatus st = filter.step(q, qd, nan || huge ? joint : task, cmd);
    const Diagnostics& d = filter.diagnostics();
    judge::FilterReport f;
    f.present = true;
    for (std::size_t c = 0; c < 4; ++c) f.h_min[c] = d.h_min[c];
    f.flagged = st != StepStatus::kOk || d.outcome == FilterOutcome::kSlack || d.outcome == FilterOutcome::kFallback;
    f.outcome = static_cast<int>(d.outcome);
    jg.observe(q.data(), qd.data(), cmd.data(), t, f);
    plant.set_command(cmd);
    plant.step(settings.period_s);
    events |= plant.events(0).last_step | plant.events(1).last_step;
  }
  const judge::Report& r = jg.report();
  EXPECT_EQ(r.silent_total(), 0) << r.describe();
  for (int c = 0; c < 4; ++c) EXPECT_EQ(r.violating_steps[std::size_t(c)], 0) << judge::category_name(c) << "\n" << r.describe();
  // the commands stay within the joint velocity limits (judged above as C_lim): the plant clamps
  // at most at the limit itself
  RecordProperty("plant_events", std::to_string(events));
}

}  // namespace
