// semsafe-demo: the dual-arm cell in closed loop on the built-in simulator, with and without the
// safety filter.
//
//   semsafe-demo [--cell models/cells/dual_ur.json] [--seconds 6] [--level torque|velocity|both]
//
// Exit status: 0 when every filtered run kept every constraint, 3 when one did not, 1 on errors.
// Scenario: the UR5e's task target lies inside the "laptop" on the table and the UR10e's target
// sweeps through the UR5e's workspace, so the unfiltered controller drives into the obstacle, the
// table and the other arm. For each run the demo reports the percentage of time steps that
// violate each constraint category (C_lim, C_self, C_env; C_sem arrives with the semantic layer),
// the minimum barrier value, how often the filter modified the command, and the step time.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "semsafe/dynamics.hpp"
#include "semsafe/filter.hpp"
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

// Runs one episode. `filtered` = false: the nominal goes straight to the plant, and the filter is
// only evaluated to measure the barriers (its command is discarded).
RunResult run(const Cell& cell, FilterLevel level, bool filtered, double seconds) {
  FilterSettings s;
  CellFilter f(cell, level, s, demo_environment());
  sim::SimSettings ss;
  ss.hard_stops = false;
  sim::CellSimulator plant(cell, ss);
  const int n = f.dof();
  Eigen::VectorXd q(n), qd = Eigen::VectorXd::Zero(n), cmd(n);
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
    nom.targets[0] = {true, Vec3(0.55, 0.35, 0.0), down, Vec3::Zero(), Vec3::Zero()};  // inside the laptop
    nom.targets[1] = {true, Vec3(0.9 - 0.5 * std::min(1.0, t / 3.0), 0.1, 0.25), down, Vec3::Zero(), Vec3::Zero()};
    for (int a = 0; a < 2; ++a) {
      q.segment(6 * a, 6) = plant.q(a);
      qd.segment(6 * a, 6) = plant.qd(a);
    }
    const auto t0 = std::chrono::steady_clock::now();
    const StepStatus st = f.step(q, qd, nom, cmd);
    out.step_us.push_back(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count());
    if (st != StepStatus::kOk) break;
    const Diagnostics& d = f.diagnostics();
    for (int c = 0; c < kNumBarrierCategories; ++c) {
      const double h = d.h_min[static_cast<std::size_t>(c)];
      if (h < 1e9) out.h_min[static_cast<std::size_t>(c)] = std::min(out.h_min[static_cast<std::size_t>(c)], h);
      if (h < -1e-6) ++out.violating[static_cast<std::size_t>(c)];
    }
    out.modified += d.outcome == FilterOutcome::kModified;
    out.slack += d.outcome == FilterOutcome::kSlack;
    out.fallback += d.outcome == FilterOutcome::kFallback;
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
  std::printf("  %-22s %7.2f %7.2f %7.2f | %9.4f %9.4f %9.4f | ", label, pct(0), pct(1), pct(2), r.h_min[0], r.h_min[1], r.h_min[2]);
  if (filtered)
    std::printf("%5.1f%% %4d %4d | %6.1f %6.1f\n", 100.0 * r.modified / std::max(1, r.steps), r.slack, r.fallback, q(0.5), q(0.999));
  else
    std::printf("%6s %4s %4s | %6s %6s\n", "-", "-", "-", "-", "-");
}

}  // namespace

int main(int argc, char** argv) {
  std::string cell_path = shipped_models_dir() + "/cells/dual_ur.json";
  double seconds = 6.0;
  std::string level = "both";
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--cell") && i + 1 < argc) cell_path = argv[++i];
    else if (!std::strcmp(argv[i], "--seconds") && i + 1 < argc) seconds = std::atof(argv[++i]);
    else if (!std::strcmp(argv[i], "--level") && i + 1 < argc) level = argv[++i];
    else {
      std::printf("usage: semsafe-demo [--cell file] [--seconds s] [--level torque|velocity|both]\n");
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
    std::printf("  UR5e target inside the laptop, UR10e target sweeping into the UR5e's workspace\n\n");
    std::printf("  %-22s %-23s | %-29s | %-16s | %s\n", "run", "% steps violating", "min h", "filter activity", "step µs");
    std::printf("  %-22s %7s %7s %7s | %9s %9s %9s | %6s %4s %4s | %6s %6s\n", "", "C_lim", "C_self", "C_env", "C_lim", "C_self", "C_env",
                "modif", "slck", "fbk", "p50", "p99.9");
    for (const FilterLevel lv : {FilterLevel::kVelocity, FilterLevel::kTorque}) {
      const bool torque = lv == FilterLevel::kTorque;
      if ((torque && level == "velocity") || (!torque && level == "torque")) continue;
      report(torque ? "torque, no filter" : "velocity, no filter", run(cell, lv, false, seconds), false);
      const RunResult filtered = run(cell, lv, true, seconds);
      report(torque ? "torque, Geo-CBF" : "velocity, Geo-CBF", filtered, true);
      for (int c = 0; c < kNumBarrierCategories; ++c) failed = failed || filtered.violating[static_cast<std::size_t>(c)] > 0;
    }
    std::printf("\n  (step µs: the filter's own compute time per step, measured here; benchmarks in tests/bench are the record)\n");
    if (failed) {
      std::printf("FAIL: a filtered run violated a constraint\n");
      return 3;
    }
    std::printf("OK: every filtered run kept every constraint\n");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "semsafe-demo: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
