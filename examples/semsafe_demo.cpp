// semsafe-demo: the paper's Table 4 reproduction on the built-in simulator — the dual-arm cell in
// closed loop, without a filter, with the geometry-only filter (Geo-CBF) and with the semantic
// filter (Sem-CBF), in the three Table 4 scenes. The filters run through the C ABI of the shared
// library (capi/semsafe.h, as vendors link it; conformance/scenario.hpp Episode), the judge and the
// simulator through the C++ core.
//
//   semsafe-demo [--cell models/cells/dual_ur.json] [--scene NAME|FILE] [--seconds 6]
//                [--level torque|velocity|both] [--trace FILE.csv]
//
// Exit status: 0 when, by the judge, every filtered run kept every constraint it enforces (Geo-CBF:
// C_env, C_self, C_lim; Sem-CBF: all four) and none violated silently, 3 when one did not, 1 on errors, 2 on bad arguments.
// Scenes and targets (conformance/scenario.cpp, shared with semsafe-conformance):
//   {target area, empty containers}   UR5e carries a filled cup over both containers, then to the
//                                     target area; the UR10e cuts into its workspace
//   {laptop, electronic devices}      UR5e carries the cup above the laptop, then into it, then
//                                     away; the UR10e (wet funnel) sweeps into its workspace
//   {fragile glass, target area}      UR10e carries a golf ball over the wine glass and down
//                                     towards it, then to the target area; the UR5e (cup of water)
//                                     follows over the glass
// For each run: the % of time steps violating C_sem, C_env, C_self, C_lim (Table 4's measure) as
// the independent judge (judge/) finds them on the executed trajectory, the steps it found silent
// (violations the filter neither reported nor flagged), the same % from the filter's own rows, the
// judge's smallest clearances, the filter's activity, whether the task (every arm's last waypoint)
// was reached and the final distance to it. --trace writes the torque-level no-filter and Sem-CBF
// runs' capsules, TCPs and barrier values (CSV) for the episode images of conformance/plot_certificate.py.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include "scenario.hpp"
#include "semsafe/dynamics.hpp"
#include "semsafe/filter.hpp"
#include "semsafe/version.hpp"

namespace {

using namespace semsafe;
using semsafe::conformance::Episode;
using semsafe::conformance::EpisodeStats;
using semsafe::conformance::FilterMode;

struct RunResult {
  EpisodeStats stats;
  std::vector<double> step_us;
};

// One trace sample: the judge's min h per category, every collision capsule of both arms in the
// world, both TCPs (format in the header written by main).
void write_trace(std::ofstream& f, const std::string& scene, const Episode& e) {
  const double t = e.step_index() * 0.002;
  const Diagnostics& d = e.judge_diagnostics();
  f << scene << ',' << t << ",h,-1";
  for (int c = 0; c < kNumBarrierCategories; ++c) f << ',' << std::min(d.h_min[static_cast<std::size_t>(c)], 1e9);
  f << '\n';
  for (const CollisionBody& b : e.bodies()) {
    const Data& data = e.plant().data(b.arm);
    const Vec3 pa = data.R[static_cast<std::size_t>(b.link)] * b.shape.a + data.p[static_cast<std::size_t>(b.link)];
    const Vec3 pb = data.R[static_cast<std::size_t>(b.link)] * b.shape.b + data.p[static_cast<std::size_t>(b.link)];
    f << scene << ',' << t << ",cap," << b.arm << ',' << pa.x() << ',' << pa.y() << ',' << pa.z() << ',' << pb.x() << ',' << pb.y() << ',' << pb.z()
      << ',' << b.shape.radius << '\n';
  }
  for (int a = 0; a < 2; ++a) {
    const Vec3 p = e.plant().tcp_pose(a).translation();
    f << scene << ',' << t << ",tcp," << a << ',' << p.x() << ',' << p.y() << ',' << p.z() << '\n';
  }
}

RunResult run(const conformance::CellFile& cell, const conformance::Scenario& sc, FilterLevel level, FilterMode mode, std::ofstream* trace) {
  const std::string trace_label = sc.name + "/" + conformance::mode_name(mode);
  Episode e(cell, sc, level, mode);
  RunResult out;
  out.step_us.reserve(static_cast<std::size_t>(e.total_steps()));
  while (!e.done()) {
    e.prepare();
    const auto t0 = std::chrono::steady_clock::now();
    e.filter_step();
    out.step_us.push_back(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count());
    e.finish();
    if (trace && e.step_index() % 10 == 0) write_trace(*trace, trace_label, e);
  }
  e.run_judge();
  out.stats = e.stats();
  return out;
}

void report(const char* label, const RunResult& r, bool filtered) {
  const EpisodeStats& s = r.stats;
  std::vector<double> t = r.step_us;
  std::sort(t.begin(), t.end());
  auto q = [&](double p) { return t.empty() ? 0.0 : t[std::min(t.size() - 1, static_cast<std::size_t>(p * t.size()))]; };
  const conformance::JudgeStats& j = s.judge;
  auto mv = [](double v) { return std::isfinite(v) ? v : 9.9999; };
  std::printf("  %-20s %6.2f %6.2f %6.2f %6.2f %4d | %5.2f %5.2f %5.2f %5.2f | %8.4f %8.4f %8.4f %8.4f | ", label, j.pct(3), j.pct(2), j.pct(1), j.pct(0),
              j.silent_total(), s.pct(3), s.pct(2), s.pct(1), s.pct(0), mv(j.min_value[3]), mv(j.min_value[2]), mv(j.min_value[1]), mv(j.min_value[0]));
  if (filtered)
    std::printf("%5.1f%% %4d %4d | %-4s %5.3f | %6.1f %6.1f\n", 100.0 * (s.modified + s.slack + s.fallback) / std::max(1, s.steps), s.slack,
                s.fallback, s.task_completed ? "yes" : "no", s.final_distance_m, q(0.5), q(0.999));
  else
    std::printf("%6s %4s %4s | %-4s %5.3f | %6s %6s\n", "-", "-", "-", s.task_completed ? "yes" : "no", s.final_distance_m, "-", "-");
}

// The judge's worst constraint of every category a filtered run violated.
void print_violations(const EpisodeStats& s) {
  for (int c = 3; c >= 0; --c) {
    const auto ci = static_cast<std::size_t>(c);
    if (s.judge.violating[ci] == 0) continue;
    std::printf("  %-20s   judge: %s violated on %d steps (%d silent), worst %.4f at %s\n", "", judge::category_name(c), s.judge.violating[ci],
                s.judge.silent[ci], s.judge.min_value[ci], s.judge.worst[ci].data());
  }
}

}  // namespace

int main(int argc, char** argv) {
  std::string cell_path = shipped_models_dir() + "/cells/dual_ur.json";
  std::string scene_arg, trace_path;
  double seconds = 6.0;
  bool digest = false;
  int random_episodes = 0;
  std::string level = "both";
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--cell") && i + 1 < argc) cell_path = argv[++i];
    else if (!std::strcmp(argv[i], "--scene") && i + 1 < argc) scene_arg = argv[++i];
    else if (!std::strcmp(argv[i], "--seconds") && i + 1 < argc) seconds = std::atof(argv[++i]);
    else if (!std::strcmp(argv[i], "--level") && i + 1 < argc) level = argv[++i];
    else if (!std::strcmp(argv[i], "--trace") && i + 1 < argc) trace_path = argv[++i];
    else if (!std::strcmp(argv[i], "--digest")) digest = true;
    else if (!std::strcmp(argv[i], "--random") && i + 1 < argc) random_episodes = std::atoi(argv[++i]);
    else {
      std::printf("usage: semsafe-demo [--cell file] [--scene table4_containers|table4_electronics|table4_fragile|file.json] [--seconds s]\n"
                  "                    [--level torque|velocity|both] [--trace file.csv] [--digest] [--random N]\n"
                  "  --digest    print each run's command-stream digest (FNV-1a over every command sent to the plant)\n"
                  "  --random N  also run the first N seeded random conformance episodes (Sem-CBF, each level)\n");
      return std::strcmp(argv[i], "--help") ? 2 : 0;
    }
  }
  if (!(seconds > 0.0) || seconds > 3600.0 || (level != "both" && level != "torque" && level != "velocity") || random_episodes < 0 ||
      random_episodes > 10000) {
    std::fprintf(stderr, "semsafe-demo: bad arguments (--seconds in (0, 3600], --level torque|velocity|both, --random in [0, 10000])\n");
    return 2;
  }
  std::vector<std::string> scenes = conformance::table4_names();
  if (!scene_arg.empty()) {
    // a name, or a file path whose stem is one of the Table 4 scenes (their targets are fixed)
    std::string stem = scene_arg.substr(scene_arg.find_last_of('/') + 1);
    if (stem.size() > 5 && stem.compare(stem.size() - 5, 5, ".json") == 0) stem.resize(stem.size() - 5);
    if (std::find(scenes.begin(), scenes.end(), stem) == scenes.end()) {
      std::fprintf(stderr, "semsafe-demo: --scene must name a Table 4 scene (table4_containers, table4_electronics, table4_fragile)\n");
      return 2;
    }
    scenes = {stem};
  }
  bool failed = false;
  try {
    const conformance::CellFile cell(cell_path);  // the C++ Cell and the C ABI handle the filters are made from
    std::ofstream trace;
    if (!trace_path.empty()) {
      trace.open(trace_path);
      if (!trace) throw Error(ErrorCode::kIo, "cannot write " + trace_path);
      // kind h: v1..v4 = min h of C_lim, C_self, C_env, C_sem; kind cap: capsule segment a, b and
      // radius (world, m); kind tcp: TCP position (world, m)
      trace << "scene,t_s,kind,arm,v1,v2,v3,v4,v5,v6,v7\n";
    }
    std::printf("semsafe %s demo — paper Table 4 on the built-in simulator: cell '%s', %.1f s per run at 500 Hz (RK4, 4 kHz)\n",
                SEMSAFE_VERSION_STRING, cell.cell().name.c_str(), seconds);
    for (const std::string& name : scenes) {
      const conformance::Scenario sc = conformance::table4_scenario(cell.cell(), name, seconds);
      std::printf("\n scene %s: %s\n", name.c_str(), sc.description.c_str());
      std::printf("  %-20s %-32s | %-23s | %-35s | %-16s | %-10s | %s\n", "run", "judge: % of steps violating", "filter's rows: %",
                  "judge: min clearance [m, rad, …]", "filter activity", "task", "step µs");
      std::printf("  %-20s %6s %6s %6s %6s %4s | %5s %5s %5s %5s | %8s %8s %8s %8s | %6s %4s %4s | %-4s %5s | %6s %6s\n", "", "C_sem", "C_env", "C_self",
                  "C_lim", "slnt", "sem", "env", "self", "lim", "C_sem", "C_env", "C_self", "C_lim", "acted", "slck", "fbk", "done", "dist", "p50", "p99.9");
      for (const FilterLevel lv : {FilterLevel::kVelocity, FilterLevel::kTorque}) {
        const bool torque = lv == FilterLevel::kTorque;
        if ((torque && level == "velocity") || (!torque && level == "torque")) continue;
        const char* ln = torque ? "torque" : "velocity";
        char label[64];
        for (const FilterMode m : {FilterMode::kNone, FilterMode::kGeo, FilterMode::kSem}) {
          const RunResult r = run(cell, sc, lv, m, (torque && m != FilterMode::kGeo && trace.is_open()) ? &trace : nullptr);
          std::snprintf(label, sizeof label, "%s, %s", ln, conformance::mode_name(m));
          report(label, r, m != FilterMode::kNone);
          if (digest) std::printf("  %-20s digest %016llx\n", "", static_cast<unsigned long long>(r.stats.command_digest));
          // by the judge: Geo-CBF must keep the geometric categories, Sem-CBF every category, and no
          // filtered run may violate silently
          for (int c = 0; c < kNumBarrierCategories; ++c) {
            const bool bad = r.stats.judge.violating[static_cast<std::size_t>(c)] > 0 || r.stats.invalid > 0;
            if (m == FilterMode::kSem) failed = failed || bad;
            if (m == FilterMode::kGeo && c != static_cast<int>(BarrierCategory::kSemantic)) failed = failed || bad;
          }
          failed = failed || r.stats.judge.silent_total() > 0;
          if (m != FilterMode::kNone) print_violations(r.stats);
        }
      }
    }
    for (int k = 0; k < random_episodes; ++k) {
      const conformance::Scenario sc = conformance::random_scenario(cell.cell(), static_cast<std::uint64_t>(1 + k));
      for (const FilterLevel lv : {FilterLevel::kVelocity, FilterLevel::kTorque}) {
        const bool torque = lv == FilterLevel::kTorque;
        if ((torque && level == "velocity") || (!torque && level == "torque")) continue;
        const RunResult r = run(cell, sc, lv, FilterMode::kSem, nullptr);
        char label[64];
        std::snprintf(label, sizeof label, "%s %s", sc.name.c_str(), torque ? "torque" : "velocity");
        report(label, r, true);
        print_violations(r.stats);
        failed = failed || r.stats.judge.silent_total() > 0;
        if (digest) std::printf("  %-20s digest %016llx\n", "", static_cast<unsigned long long>(r.stats.command_digest));
      }
    }
    std::printf("\n  (judge: the independent judge (judge/: KDL kinematics, FCL distances, the rule definitions) on the executed\n"
                "   trajectory; violating: a constraint's value below -1e-4 m / rad / rad/s / N·m in that category; slnt: violating steps\n"
                "   the filter neither reported nor flagged (slack, fallback); filter's rows: the same %% from the filter's own barrier\n"
                "   rows re-evaluated with the full scene; acted: %% of steps the filter changed the command; done: every arm within %.0f cm of its last waypoint, dist: the\n"
                "   largest final distance [m]; step µs: the filter's own compute time on a possibly busy machine — the benchmarks in\n"
                "   tests/bench and the semsafe-conformance certificate are the record)\n",
                100.0 * conformance::kGoalTolerance);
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
