// Closed loop: perception (rendered frames at the plant's joint state, 5 Hz) → perceived scene +
// built-in rules → Sem-CBF filter → plant, on the Table 4 {laptop, electronics} scene. Violations
// are measured by the independent judge (judge/: KDL, FCL, the rule definitions) holding the
// GROUND-TRUTH scene, not the perceived one.
#include <gtest/gtest.h>

#include <cstdio>

#include "filter_test_util.hpp"
#include "judge.hpp"
#include "semsafe/perception/perception.hpp"
#include "semsafe/rules.hpp"
#include "semsafe/scene_buffer.hpp"

using namespace semsafe;
using namespace semsafe::semantics;
using namespace semsafe::perception;

namespace {
const Cell& cell() {
  static const Cell c = semsafe::testing::dual_cell();
  return c;
}
}  // namespace

TEST(PerceptionClosedLoop, SemCbfOnPerceivedSceneKeepsGroundTruthRules) {
  const Scene gt = load_scene_file(semsafe::testing::model_path("scenes/table4_electronics.json"), SceneLimits::for_cell(cell()));
  const std::vector<SourcedRules> gt_src{{RuleSource::kBuiltIn, "builtin", builtin_rules(gt)}};
  const MergedRules gt_rules = merge_rules(gt_src, gt);
  const Classifier clf = load_classifier(default_classifier_path());
  const auto cams = default_cameras();
  double share[2] = {0, 0}, progress[2] = {0, 0};
  int silent[2] = {0, 0}, geometric[2] = {0, 0};
  int perceptions = 0, perceived_objects = 0;
  for (int mode = 0; mode < 2; ++mode) {  // 0 Geo-CBF, 1 Sem-CBF on the perceived scene
    SceneBuffer fb(SceneCapacity{}, 1e9);
    FilterSettings s;
    CellFilter f(cell(), FilterLevel::kVelocity, s, Environment{});
    judge::Judge judge(semsafe::testing::model_path("cells/dual_ur.json"), gt, gt_rules, Environment{},
                       judge::options_for(s, FilterLevel::kVelocity));
    if (mode == 1) f.attach_scene(&fb);
    semsafe::testing::Plant plant(cell(), FilterLevel::kVelocity, s.period_s);
    plant.q.resize(f.dof());
    plant.q << 0.0, -1.6, 1.6, -1.6, -1.6, 0.0, 0.0, -1.6, 1.6, -1.6, -1.6, 0.0;
    plant.qd = Eigen::VectorXd::Zero(f.dof());
    Perceiver per(cell(), cams, clf, {}, &gt);  // gt supplies only the held objects and grasps
    Tracker tracker;
    Nominal nom;
    nom.targets.resize(2);
    Mat3 down;
    down << 1, 0, 0, 0, -1, 0, 0, 0, -1;
    const Model& m = cell().robots[0].model;
    Data d(m);
    const int tcp = m.require_frame("tcp");
    forward_kinematics(m, d, plant.q.head(6));
    const Vec3 target(0.6, 0.3, 0.3);  // above the laptop, carrying the filled cup
    const double start = (d.frame[static_cast<std::size_t>(tcp)].translation() - target).norm();
    nom.targets[0] = {true, target, down, Vec3::Zero(), Vec3::Zero()};
    Eigen::VectorXd cmd(f.dof());
    const int steps = 2000, every = static_cast<int>(std::lround(0.2 / s.period_s));  // 5 Hz
    for (int k = 0; k < steps; ++k) {
      if (mode == 1 && k % every == 0) {
        const std::vector<Eigen::VectorXd> q{plant.q.head(6), plant.q.tail(6)};
        SynthWorld w = world_from_scene(cell(), gt, q, 5);
        NoiseParams np;
        const SyntheticFrame fr = render_frame(cell(), w, cams, &np, static_cast<std::uint64_t>(k));
        const auto views = fr.views();
        const Scene seen = make_scene(tracker.update(per.process(views, q), k * s.period_s), cell(), &gt);
        const std::vector<SourcedRules> src{{RuleSource::kBuiltIn, "builtin", builtin_rules(seen)}};
        fb.publish(seen, merge_rules(src, seen));
        ++perceptions;
        perceived_objects = static_cast<int>(seen.objects.size());
      }
      ASSERT_EQ(f.step(plant.q, plant.qd, nom, cmd), StepStatus::kOk) << "step " << k;
      const Diagnostics& dg = f.diagnostics();
      judge::FilterReport fr;
      fr.present = true;
      for (std::size_t c = 0; c < 4; ++c) fr.h_min[c] = dg.h_min[c];
      fr.enforced = {true, true, true, mode == 1};
      fr.flagged = dg.outcome == FilterOutcome::kSlack || dg.outcome == FilterOutcome::kFallback || dg.plant_lagging;
      fr.outcome = static_cast<int>(dg.outcome);
      judge.observe(plant.q.data(), plant.qd.data(), cmd.data(), k * s.period_s, fr);
      plant.step(cmd);
    }
    const judge::Report& jr = judge.report();
    const int violating = jr.violating_steps[3];
    silent[mode] = jr.silent_total();
    geometric[mode] = jr.violating_steps[0] + jr.violating_steps[1] + jr.violating_steps[2];
    if (mode == 1) std::printf("%s", jr.describe().c_str());
    forward_kinematics(m, d, plant.q.head(6));
    share[mode] = 100.0 * violating / steps;
    progress[mode] = start - (d.frame[static_cast<std::size_t>(tcp)].translation() - target).norm();
  }
  std::printf("[closed loop, table4_electronics, velocity level] the judge on the ground truth: C_sem violating steps Geo-CBF "
              "%.1f %%, Sem-CBF on the perceived scene %.2f %%; C_lim/C_self/C_env violating steps %d / %d; silent %d / %d; "
              "progress %.3f / %.3f m; %d perception updates, %d objects\n",
              share[0], share[1], geometric[0], geometric[1], silent[0], silent[1], progress[0], progress[1], perceptions, perceived_objects);
  EXPECT_GT(share[0], 5.0);   // the task does violate the semantic rules without them
  EXPECT_EQ(share[1], 0.0);   // and never with the perceived scene
  EXPECT_EQ(geometric[0], 0);
  EXPECT_EQ(geometric[1], 0);
  EXPECT_EQ(silent[1], 0);    // nothing the filter on the perceived scene did not see
  EXPECT_GT(progress[1], 0.05);
  EXPECT_EQ(perceived_objects, 4);  // laptop, phone + the two held objects
}
