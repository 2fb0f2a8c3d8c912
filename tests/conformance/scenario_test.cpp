// The conformance scenario library: seeded randomized scenarios are reproducible, Table 4
// scenarios carry their targets, and the Episode bookkeeping agrees with an independent recount.
#include <gtest/gtest.h>

#include "scenario.hpp"
#include "semsafe/error.hpp"
#include "paths.hpp"

namespace {

using namespace semsafe;
using namespace semsafe::conformance;

// The cell file as the C++ Cell and as the C ABI handle the Episode's filter is made from.
const CellFile& cell_file() {
  static const CellFile c(semsafe::testing::model_path("cells/dual_ur.json"));
  return c;
}
const Cell& cell() { return cell_file().cell(); }

std::string fingerprint(const Scenario& s) {
  std::string f = semantics::to_json(s.scene);
  for (const auto& w : s.waypoints)
    for (const Waypoint& p : w) f += std::to_string(p.t_s) + "," + std::to_string(p.position.x()) + "," + std::to_string(p.position.y()) + ";";
  for (int j = 0; j < s.q0.size(); ++j) f += std::to_string(s.q0[j]) + ",";
  f += std::to_string(s.rules.rules.size()) + "/" + std::to_string(s.env.obstacles.size());
  return f;
}

TEST(RandomScenario, SameSeedSameScenarioOtherSeedOtherScenario) {
  const Scenario a = random_scenario(cell(), 7), b = random_scenario(cell(), 7), c = random_scenario(cell(), 8);
  EXPECT_EQ(fingerprint(a), fingerprint(b));
  EXPECT_NE(fingerprint(a), fingerprint(c));
  EXPECT_EQ(a.seed, 7u);
  EXPECT_EQ(a.name, "random_00000007");
}

TEST(RandomScenario, EveryDrawStartsClearAndLeadsAnArmOverAHazard) {
  for (std::uint64_t seed = 1; seed <= 6; ++seed) {
    const Scenario s = random_scenario(cell(), seed);
    SCOPED_TRACE(s.description);
    ASSERT_EQ(s.q0.size(), 12);
    EXPECT_GE(s.scene.objects.size(), 2u);
    EXPECT_FALSE(s.rules.rules.empty());
    // The first waypoint of some arm lies over a free object's centre (x, y; the scene JSON keeps 0.1 mm).
    bool over_hazard = false;
    for (const auto& w : s.waypoints) {
      ASSERT_FALSE(w.empty());
      for (const semantics::SceneObject& o : s.scene.objects)
        if (s.scene.holder_of(s.scene.object_index(o.id)) < 0 && (w.front().position.head<2>() - o.pose.translation().head<2>()).norm() < 1e-4)
          over_hazard = true;
    }
    EXPECT_TRUE(over_hazard);
    // Independent check of the start: a torque filter with the scene sees every category clear.
    semantics::SceneBuffer buf(semantics::SceneCapacity{}, 1e9);
    buf.publish(s.scene, s.rules);
    CellFilter judge(cell(), FilterLevel::kTorque, FilterSettings{}, s.env);
    judge.attach_scene(&buf);
    Eigen::VectorXd qd = Eigen::VectorXd::Zero(12), cmd(12);
    ASSERT_EQ(judge.step(s.q0, qd, Nominal{}, cmd), StepStatus::kOk);
    for (int c = 0; c < kNumBarrierCategories; ++c) EXPECT_GE(judge.diagnostics().h_min[static_cast<std::size_t>(c)], 0.01) << c;
  }
}

TEST(Table4Scenario, ThreeScenesWithTargetsAndObstacles) {
  ASSERT_EQ(table4_names().size(), 3u);
  for (const std::string& n : table4_names()) {
    const Scenario s = table4_scenario(cell(), n, 6.0);
    EXPECT_EQ(s.name, n);
    EXPECT_FALSE(s.env.obstacles.empty()) << n;
    EXPECT_FALSE(s.rules.rules.empty()) << n;
    int active = 0;
    for (const auto& w : s.waypoints) {
      if (w.empty()) continue;
      ++active;
      EXPECT_LE(w.back().t_s, 6.0);
    }
    EXPECT_EQ(active, 2) << n;
  }
  EXPECT_THROW(table4_scenario(cell(), "table4_kitchen"), semsafe::Error);
  EXPECT_THROW(table4_scenario(cell(), "table4_fragile", 0.0), semsafe::Error);
}

// The Episode's violation counts equal a recount from the judge's diagnostics after every step,
// and the unfiltered run of a Table 4 scene violates C_sem where Sem-CBF does not.
TEST(Episode, CountsAgreeWithARecountAndSemCbfKeepsCsem) {
  const Scenario s = table4_scenario(cell(), "table4_electronics", 3.0);
  for (const FilterMode m : {FilterMode::kNone, FilterMode::kSem}) {
    Episode e(cell_file(), s, FilterLevel::kVelocity, m);
    std::array<int, kNumBarrierCategories> recount{};
    int steps = 0;
    while (!e.done()) {
      e.step();
      ++steps;
      for (std::size_t c = 0; c < kNumBarrierCategories; ++c) recount[c] += e.judge_diagnostics().h_min[c] < -kViolationTolerance;
    }
    const EpisodeStats st = e.stats();
    EXPECT_EQ(st.steps, 1500);
    EXPECT_EQ(steps, 1500);
    for (std::size_t c = 0; c < kNumBarrierCategories; ++c) EXPECT_EQ(st.violating[c], recount[c]) << c;
    if (m == FilterMode::kNone) EXPECT_GT(st.pct(3), 5.0);
    else EXPECT_EQ(st.violating[3], 0);
  }
}

// A plant that is not the model (the soak's model_mismatch family): the plant's links carry the
// scaled masses and the payload (summed from the cell's own model), its joints the friction, and
// each command reaches it one period late — a second simulator built from the plant's models and
// fed the Episode's commands, each one step later, reproduces the plant's states exactly; fed
// them without the delay it does not. Torque level, Sem-CBF.
TEST(Episode, APlantMismatchScalesTheMassesAddsThePayloadAndDelaysTheCommand) {
  Scenario s = random_scenario(cell(), 11, 1.0);
  const double scale[6] = {0.8, 1.2, 0.9, 1.1, 1.05, 0.95};
  for (std::size_t a = 0; a < 2; ++a) s.plant.link_scale[a].assign(scale, scale + 6);
  s.plant.payload_kg = {1.5, 0.5};
  s.plant.viscous_friction = {2.0, 1.0};
  s.plant.delay_steps = 1;
  ASSERT_TRUE(s.plant.any());
  Episode e(cell_file(), s, FilterLevel::kTorque, FilterMode::kSem);
  for (int a = 0; a < 2; ++a) {
    const Model& m = cell().robots[static_cast<std::size_t>(a)].model;
    double expected = s.plant.payload_kg[static_cast<std::size_t>(a)];
    for (int j = 0; j < m.dof(); ++j) expected += scale[j] * m.link(j).inertia.mass;
    EXPECT_NEAR(e.plant().model(a).total_mass(), expected, 1e-12) << a;
    EXPECT_GT(std::abs(e.plant().model(a).total_mass() - m.total_mass()), 0.1);
  }
  sim::SimSettings ss;
  ss.hard_stops = false;
  const std::vector<Model> models{e.plant().model(0), e.plant().model(1)};
  sim::CellSimulator delayed(models, ss), prompt(models, ss);
  for (sim::CellSimulator* p : {&delayed, &prompt})
    for (int a = 0; a < 2; ++a) {
      ASSERT_EQ(p->set_state(a, s.q0.segment(6 * a, 6), Eigen::VectorXd::Zero(6)), sim::Status::kOk);
      ASSERT_EQ(p->set_viscous_friction(a, Eigen::VectorXd::Constant(6, s.plant.viscous_friction[static_cast<std::size_t>(a)])), sim::Status::kOk);
    }
  Eigen::VectorXd prev, q(12), qd(12);
  double delayed_err = 0.0, prompt_err = 0.0;
  for (int k = 0; k < 200; ++k) {
    e.prepare();
    ASSERT_EQ(e.filter_step(), StepStatus::kOk) << k;
    const Eigen::VectorXd u = e.command();
    e.finish();
    delayed.set_command(k == 0 ? u : prev);
    prompt.set_command(u);
    delayed.step(0.002);
    prompt.step(0.002);
    prev = u;
    e.plant().get_state(q, qd);
    Eigen::VectorXd rq(12), rqd(12);
    delayed.get_state(rq, rqd);
    delayed_err = std::max(delayed_err, (rq - q).cwiseAbs().maxCoeff());
    prompt.get_state(rq, rqd);
    prompt_err = std::max(prompt_err, (rq - q).cwiseAbs().maxCoeff());
  }
  EXPECT_LE(delayed_err, 1e-12);
  EXPECT_GT(prompt_err, 1e-6);
}

// Injected bad nominals: the NaN window is rejected step by step (counted as invalid, flagged for
// the judge) and the episode goes on with the command the C ABI returns; the saturating and
// sign-flipping windows are accepted and filtered. Both levels, the Table 4 electronics scene.
TEST(Episode, InjectedNominalFaultsAreRejectedOrFilteredAndTheEpisodeGoesOn) {
  Scenario s = table4_scenario(cell(), "table4_electronics", 2.0);
  s.nominal_faults = {{200, 10, NominalFault::Kind::kNaN}, {210, 10, NominalFault::Kind::kSaturating}, {220, 40, NominalFault::Kind::kSignFlip}};
  for (const FilterLevel lv : {FilterLevel::kVelocity, FilterLevel::kTorque}) {
    SCOPED_TRACE(lv == FilterLevel::kTorque ? "torque" : "velocity");
    Episode e(cell_file(), s, lv, FilterMode::kSem);
    while (!e.done()) e.step();
    e.run_judge();
    const EpisodeStats st = e.stats();
    EXPECT_EQ(st.steps, 1000);
    EXPECT_EQ(st.invalid, 10);
    EXPECT_EQ(st.judge.silent[0] + st.judge.silent[1] + st.judge.silent[2] + st.judge.silent[3], 0) << e.judge_report().describe();
    EXPECT_EQ(st.judge.violating[0], 0) << e.judge_report().describe();  // joint limits: the saturating nominal never reaches the plant
  }
}

// A moving ground truth: Scenario::scene_at displaces the object by v·(t clamped to its window −
// start); the judge of an episode judges each step against the scene of that step. The UR5e
// carries the cup under Geo-CBF (no semantic rows) to its target above the laptop: with the laptop where it is the
// judge sees the not_above rule violated; with the laptop slid 1 m away in the first 0.5 s it sees
// that rule kept — and the filter under test was given the same scenes (Sem-CBF: nothing silent).
TEST(Episode, AMovingObjectIsJudgedAgainstTheSceneOfEachStep) {
  Scenario s = table4_scenario(cell(), "table4_electronics");
  int laptop = -1;
  for (std::size_t i = 0; i < s.scene.objects.size(); ++i)
    if (s.scene.objects[i].id == "laptop") laptop = static_cast<int>(i);
  ASSERT_GE(laptop, 0);
  const Vec3 p0 = s.scene.objects[static_cast<std::size_t>(laptop)].pose.translation(), v(0.0, -2.0, 0.0);
  s.moving_objects.push_back({laptop, v, 0.1, 0.6});
  const auto at = [&](double t) { return s.scene_at(t).objects[static_cast<std::size_t>(laptop)].pose.translation(); };
  EXPECT_EQ((at(0.05) - p0).norm(), 0.0);
  EXPECT_NEAR((at(0.35) - (p0 + 0.25 * v)).norm(), 0.0, 1e-15);
  EXPECT_NEAR((at(1.5) - (p0 + 0.5 * v)).norm(), 0.0, 1e-15);
  const std::string rule = "C_sem not_above(ur5e.held_object, laptop)";
  const auto violating = [&](const Scenario& sc, FilterMode mode, int& silent) {
    Episode e(cell_file(), sc, FilterLevel::kVelocity, mode);
    while (!e.done()) {
      if (!sc.moving_objects.empty()) e.publish_scene(sc.scene_at(e.step_index() * 0.002));
      e.step();
    }
    e.run_judge();
    silent = e.stats().judge.silent_total();
    for (const auto& c : e.judge_report().constraints)
      if (c.name == rule) return c.violating_steps;
    ADD_FAILURE() << "no constraint " << rule;
    return -1;
  };
  Scenario still = s;
  still.moving_objects.clear();
  int silent = 0;
  EXPECT_GT(violating(still, FilterMode::kGeo, silent), 100);
  EXPECT_EQ(violating(s, FilterMode::kGeo, silent), 0);
  EXPECT_EQ(violating(s, FilterMode::kSem, silent), 0);
  EXPECT_EQ(silent, 0);
}

}  // namespace
