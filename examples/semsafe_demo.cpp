// semsafe-demo: the dual-arm cell in closed loop on the built-in simulator, with and without the
// safety filter.
//
//   semsafe-demo [--cell models/cells/dual_ur.json] [--scene models/scenes/table4_electronics.json]
//                [--seconds 6] [--level torque|velocity|both]
//
// Exit status: 0 when every filtered run kept every constraint, 3 when one did not, 1 on errors.
// Scenario (paper Table 4, {laptop, electronic devices}): the UR5e carries a filled cup first to
// above the laptop, then into it, while the UR10e's target sweeps through the UR5e's workspace.
// Runs: no filter, Geo-CBF (geometric rows only) and Sem-CBF (plus the scene's semantic rules),
// at velocity and torque level. For each: the % of time steps violating each category (C_sem,
// C_env, C_self, C_lim), the minimum barrier values, how often the filter acted, its step time.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "semsafe/dynamics.hpp"
#include "semsafe/filter.hpp"
#include "semsafe/rules.hpp"
#include "semsafe/scene.hpp"
#include "semsafe/sim.hpp"
#include "semsafe/version.hpp"

namespace {

using namespace semsafe;

Environment demo_environment() {
  Environment env;
  std::vector<geometry::Vec3> laptop, bottle;
  for (int i = 0; i < 8; ++i) {
    laptop.emplace_back(0.55 + ((i & 1) ? 0.15 : -0.15), 0.35 + ((i & 2) ? 0.1 : -0.1), (i & 4) ? 0.03 : 0.0);
    bottle.emplace_back(0.6 + ((i & 1) ? 0.04 : -0.04), -0.4 + ((i & 2) ? 0.04 : -0.04), (i & 4) ? 0.25 : 0.0);
  }
  env.obstacles.push_back(geometry::ConvexPolytope::from_vertices(laptop));
  env.obstacles.push_back(geometry::ConvexPolytope::from_vertices(bottle));
  env.obstacle_names = {"laptop", "bottle"};
  return env;
}

struct RunResult {
  std::array<int, kNumBarrierCategories> violating{};
  std::array<double, kNumBarrierCategories> h_min{};
  int steps = 0, modified = 0, slack = 0, fallback = 0;
  std::vector<double> step_us;
};

enum class Mode { kNone, kGeo, kSem };

// A time step counts as violating a category when its smallest barrier value is below −0.1 mm
// (or −1e-4 rad, rad/s): the measurement tolerance of a sampled-data loop; the min h columns
// show the actual depths.
constexpr double kViolation = 1e-4;

// The paper's Table 4 scene {laptop, electronic devices}: the UR5e carries a filled cup, the
// UR10e a wet funnel; built-in rules (liquid over electronics → not_above, keep_upright).
struct SemanticSide {
  semantics::SceneBuffer buffer{semantics::SceneCapacity{}, 1e9};
  SemanticSide(const Cell& cell, const std::string& scene_path) {
    const semantics::Scene scene = semantics::load_scene_file(scene_path, semantics::SceneLimits::for_cell(cell));
    std::vector<semantics::SourcedRules> src{{semantics::RuleSource::kBuiltIn, "builtin", semantics::builtin_rules(scene)}};
    buffer.publish(scene, semantics::merge_rules(src, scene));
  }
};

// Runs one episode. kNone: the nominal goes straight to the plant. In every mode a second filter
// with the scene attached only measures the barriers (C_sem included); its command is discarded.
RunResult run(const Cell& cell, FilterLevel level, Mode mode, double seconds, const std::string& scene_path) {
  const bool filtered = mode != Mode::kNone;
  FilterSettings s;
  CellFilter f(cell, level, s, demo_environment());
  CellFilter judge(cell, level, s, demo_environment());
  SemanticSide sem_filter(cell, scene_path), sem_judge(cell, scene_path);  // one reader per buffer
  if (mode == Mode::kSem) f.attach_scene(&sem_filter.buffer);
  judge.attach_scene(&sem_judge.buffer);
  sim::SimSettings ss;
  ss.hard_stops = false;
  sim::CellSimulator plant(cell, ss);
  const int n = f.dof();
  Eigen::VectorXd q(n), qd = Eigen::VectorXd::Zero(n), cmd(n), judge_cmd(n);  // judge_cmd: discarded
  q << 0.0, -1.6, 1.6, -1.6, -1.6, 0.0, 0.0, -1.6, 1.6, -1.6, -1.6, 0.0;
  for (int a = 0; a < 2; ++a) {
    plant.set_state(a, q.segment(6 * a, 6), qd.segment(6 * a, 6));
    plant.set_mode(a, level == FilterLevel::kTorque ? sim::ActuationMode::kTorque : sim::ActuationMode::kVelocity);
    // The velocity filter assumes the drive tracks q̇ within about one control period (a stiff
    // joint velocity loop, as on a UR under speedj); the simulator's loop is set to match.
    plant.set_velocity_bandwidth(a, 500.0);
  }
  Mat3 down;
  down << 1, 0, 0, 0, -1, 0, 0, 0, -1;
  Nominal nom;
  nom.targets.resize(2);
  RunResult out;
  out.h_min.fill(1e9);
  const int steps = static_cast<int>(seconds / s.period_s);
  out.step_us.reserve(static_cast<std::size_t>(steps));
  for (int k = 0; k < steps; ++k) {
    const double t = k * s.period_s;
    // UR5e: first over the laptop with the cup, then down into it
    nom.targets[0] = {true, t < 3.0 ? Vec3(0.6, 0.3, 0.3) : Vec3(0.55, 0.35, 0.0), down, Vec3::Zero(), Vec3::Zero()};
    nom.targets[1] = {true, Vec3(0.9 - 0.5 * std::min(1.0, t / 3.0), 0.1, 0.25), down, Vec3::Zero(), Vec3::Zero()};
    for (int a = 0; a < 2; ++a) {
      q.segment(6 * a, 6) = plant.q(a);
      qd.segment(6 * a, 6) = plant.qd(a);
    }
    const auto t0 = std::chrono::steady_clock::now();
    const StepStatus st = f.step(q, qd, nom, cmd);
    out.step_us.push_back(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count());
    if (st != StepStatus::kOk) break;
    judge.step(q, qd, nom, judge_cmd);
    const Diagnostics& d = judge.diagnostics();
    const Diagnostics& fd = f.diagnostics();
    for (int c = 0; c < kNumBarrierCategories; ++c) {
      const double h = d.h_min[static_cast<std::size_t>(c)];
      if (h < 1e9) out.h_min[static_cast<std::size_t>(c)] = std::min(out.h_min[static_cast<std::size_t>(c)], h);
      if (h < -kViolation) ++out.violating[static_cast<std::size_t>(c)];
    }
    out.modified += fd.outcome == FilterOutcome::kModified;
    out.slack += fd.outcome == FilterOutcome::kSlack;
    out.fallback += fd.outcome == FilterOutcome::kFallback;
    const Eigen::VectorXd& u = filtered ? cmd : f.nominal_command();
    for (int a = 0; a < 2; ++a) {
      if (level == FilterLevel::kTorque) plant.set_torque(a, u.segment(6 * a, 6));
      else plant.set_velocity_command(a, u.segment(6 * a, 6));
    }
    plant.step(s.period_s);
    ++out.steps;
  }
  return out;
}

void report(const char* label, const RunResult& r, bool filtered) {
  auto pct = [&](int c) { return 100.0 * r.violating[static_cast<std::size_t>(c)] / std::max(1, r.steps); };
  std::vector<double> t = r.step_us;
  std::sort(t.begin(), t.end());
  auto q = [&](double p) { return t.empty() ? 0.0 : t[std::min(t.size() - 1, static_cast<std::size_t>(p * t.size()))]; };
  std::printf("  %-20s %6.2f %6.2f %6.2f %6.2f | %8.4f %8.4f %8.4f %8.4f | ", label, pct(3), pct(2), pct(1), pct(0), r.h_min[3],
              r.h_min[2], r.h_min[1], r.h_min[0]);
  if (filtered)
    std::printf("%5.1f%% %4d %4d | %6.1f %6.1f\n", 100.0 * r.modified / std::max(1, r.steps), r.slack, r.fallback, q(0.5), q(0.999));
  else
    std::printf("%6s %4s %4s | %6s %6s\n", "-", "-", "-", "-", "-");
}

}  // namespace

int main(int argc, char** argv) {
  std::string cell_path = shipped_models_dir() + "/cells/dual_ur.json";
  std::string scene_path = shipped_models_dir() + "/scenes/table4_electronics.json";
  double seconds = 6.0;
  std::string level = "both";
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--cell") && i + 1 < argc) cell_path = argv[++i];
    else if (!std::strcmp(argv[i], "--scene") && i + 1 < argc) scene_path = argv[++i];
    else if (!std::strcmp(argv[i], "--seconds") && i + 1 < argc) seconds = std::atof(argv[++i]);
    else if (!std::strcmp(argv[i], "--level") && i + 1 < argc) level = argv[++i];
    else {
      std::printf("usage: semsafe-demo [--cell file] [--scene file] [--seconds s] [--level torque|velocity|both]\n");
      return std::strcmp(argv[i], "--help") ? 2 : 0;
    }
  }
  if (!(seconds > 0.0) || (level != "both" && level != "torque" && level != "velocity")) {
    std::fprintf(stderr, "semsafe-demo: bad arguments\n");
    return 2;
  }
  bool failed = false;
  try {
    const Cell cell = Cell::from_json_file(cell_path);
    std::printf("semsafe %s demo: cell '%s', %.1f s at 500 Hz on the built-in simulator (RK4, 4 kHz)\n", SEMSAFE_VERSION_STRING,
                cell.name.c_str(), seconds);
    std::printf("  scene %s: the UR5e carries a filled cup to above the laptop, then into it;\n", scene_path.c_str());
    std::printf("  the UR10e (wet funnel) sweeps into the UR5e's workspace\n\n");
    std::printf("  %-20s %-27s | %-35s | %-16s | %s\n", "run", "% of time steps violating", "min h [m, rad, rad/s]", "filter activity", "step µs");
    std::printf("  %-20s %6s %6s %6s %6s | %8s %8s %8s %8s | %6s %4s %4s | %6s %6s\n", "", "C_sem", "C_env", "C_self", "C_lim", "C_sem",
                "C_env", "C_self", "C_lim", "modif", "slck", "fbk", "p50", "p99.9");
    for (const FilterLevel lv : {FilterLevel::kVelocity, FilterLevel::kTorque}) {
      const bool torque = lv == FilterLevel::kTorque;
      if ((torque && level == "velocity") || (!torque && level == "torque")) continue;
      report(torque ? "torque, no filter" : "velocity, no filter", run(cell, lv, Mode::kNone, seconds, scene_path), false);
      const RunResult geo = run(cell, lv, Mode::kGeo, seconds, scene_path);
      report(torque ? "torque, Geo-CBF" : "velocity, Geo-CBF", geo, true);
      const RunResult sem = run(cell, lv, Mode::kSem, seconds, scene_path);
      report(torque ? "torque, Sem-CBF" : "velocity, Sem-CBF", sem, true);
      // Geo-CBF must keep the geometric categories; Sem-CBF every category
      for (int c = 0; c < kNumBarrierCategories; ++c) {
        failed = failed || sem.violating[static_cast<std::size_t>(c)] > 0;
        if (c != static_cast<int>(BarrierCategory::kSemantic)) failed = failed || geo.violating[static_cast<std::size_t>(c)] > 0;
      }
    }
    std::printf("\n  (violating: h < -1e-4 m / rad / rad/s in that category; step µs: the filter's own compute time per step,\n"
                "   measured here on a possibly busy machine; the benchmarks in tests/bench are the record)\n");
    if (failed) {
      std::printf("FAIL: a filtered run violated a constraint it enforces\n");
      return 3;
    }
    std::printf("OK: every filtered run kept every constraint it enforces (Sem-CBF: all of them)\n");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "semsafe-demo: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
