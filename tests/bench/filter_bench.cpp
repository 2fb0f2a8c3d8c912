// Full filter step on the paper's dual-arm cell (both arms' dynamics, all rows, QP), in closed loop
// with a plant and an adversarial nominal (task targets through the laptop and the other arm).
// Reports p50/p99/p99.9/max of the step time [µs], rows and QP iterations as counters.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <vector>

#include "filter_test_util.hpp"

namespace {

using namespace semsafe;

// A cell of `arms` arms: the paper's pair, repeated along y every 1.5 m.
Cell scaled_cell(int arms) {
  const Cell base = semsafe::testing::dual_cell();
  if (arms == 2) return base;
  Cell c = base;
  c.robots.clear();
  for (int k = 0; k < arms; ++k) {
    CellRobot r = base.robots[static_cast<std::size_t>(k % 2)];
    Iso3 pose = r.model.base();
    pose.translation().y() += 1.5 * (k / 2);
    r.model = r.model.with_base(pose);
    r.name.push_back('_');
    r.name.append(std::to_string(k));
    c.robots.push_back(std::move(r));
  }
  return c;
}

// The standard environment plus `extra` small boxes on the table (each adds rows per body).
Environment scaled_environment(int extra) {
  Environment env = semsafe::testing::cell_environment();
  for (int k = 0; k < extra; ++k) {
    std::vector<geometry::Vec3> v;
    const double x = -0.6 + 0.3 * (k % 8), y = -0.9 + 0.25 * (k / 8);
    for (int i = 0; i < 8; ++i) v.emplace_back(x + ((i & 1) ? 0.03 : -0.03), y + ((i & 2) ? 0.03 : -0.03), (i & 4) ? 0.05 : 0.0);
    env.obstacles.push_back(geometry::ConvexPolytope::from_vertices(v));
    env.obstacle_names.push_back("box" + std::to_string(k));
  }
  return env;
}

// p50/p99/p99.9/max of the per-step times [µs] as counters (sorts `samples`).
void report_percentiles(benchmark::State& st, std::vector<double>& samples) {
  std::sort(samples.begin(), samples.end());
  auto pct = [&](double p) { return samples.empty() ? 0.0 : samples[std::min(samples.size() - 1, static_cast<std::size_t>(p * samples.size()))]; };
  st.counters["p50_us"] = pct(0.50);
  st.counters["p99_us"] = pct(0.99);
  st.counters["p999_us"] = pct(0.999);
  st.counters["max_us"] = samples.empty() ? 0.0 : samples.back();
}

void filter_step(benchmark::State& st, FilterLevel level, int arms, int extra_obstacles) {
  const Cell cell = scaled_cell(arms);
  FilterSettings s;
  s.max_rows = 4096;
  CellFilter f(cell, level, s, scaled_environment(extra_obstacles));
  semsafe::testing::Plant plant(cell, level, s.period_s);
  const int n = f.dof();
  plant.q.resize(n);
  for (int a = 0; a < arms; ++a) plant.q.segment(6 * a, 6) << 0.0, -1.6, 1.6, -1.6, -1.6, 0.0;
  plant.qd = Eigen::VectorXd::Zero(n);
  const Eigen::VectorXd q0 = plant.q;
  Nominal nom;
  nom.targets.resize(static_cast<std::size_t>(arms));
  for (int a = 0; a < arms; ++a) {
    const double y = 1.5 * (a / 2);
    nom.targets[static_cast<std::size_t>(a)] = a % 2 == 0 ? TaskTarget{true, Vec3(0.55, 0.35 + y, 0.05), Mat3::Identity(), Vec3::Zero(), Vec3::Zero()}  // onto the laptop
                                                          : TaskTarget{true, Vec3(0.35, y, 0.35), Mat3::Identity(), Vec3::Zero(), Vec3::Zero()};  // towards the other arm
  }
  Eigen::VectorXd cmd(n);
  std::vector<double> samples;
  samples.reserve(1 << 22);
  double rows = 0, iters = 0, active = 0;
  long k = 0;
  for (auto _ : st) {
    const auto t0 = std::chrono::steady_clock::now();
    f.step(plant.q, plant.qd, nom, cmd);
    const auto t1 = std::chrono::steady_clock::now();
    const double us = std::chrono::duration<double, std::micro>(t1 - t0).count();
    st.SetIterationTime(us * 1e-6);
    if (samples.size() < samples.capacity()) samples.push_back(us);
    rows += f.diagnostics().rows;
    iters += f.diagnostics().qp_iterations;
    active += f.diagnostics().active_rows;
    plant.step(cmd);
    if (++k % 2500 == 0) {  // restart the episode every 5 s of simulated time
      plant.q = q0;
      plant.qd.setZero();
    }
  }
  report_percentiles(st, samples);
  st.counters["rows"] = rows / static_cast<double>(k);
  st.counters["qp_iterations"] = iters / static_cast<double>(k);
  st.counters["active_rows"] = active / static_cast<double>(k);
}

// Peer for the tails: a fixed amount of work (a dependent floating-point chain, no memory
// traffic) calibrated to take `us` microseconds, timed exactly like a filter step. On a quiet
// dedicated core its p99.9 would equal its p50; the excess is what the machine (timer interrupts,
// the hypervisor) adds to any step of that length — compare the filter's percentiles with it.
void fixed_work(benchmark::State& st) {
  const double target_us = static_cast<double>(st.range(0));
  volatile double seed = 1.0;
  auto chain = [&](long iters) {
    double x = seed;
    for (long i = 0; i < iters; ++i) x = x * 1.0000001 + 1e-9;
    return x;
  };
  auto median_us = [&](long iters) {
    std::vector<double> t;
    for (int k = 0; k < 101; ++k) {
      const auto t0 = std::chrono::steady_clock::now();
      benchmark::DoNotOptimize(chain(iters));
      t.push_back(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count());
    }
    std::nth_element(t.begin(), t.begin() + 50, t.end());
    return t[50];
  };
  long iters = 1000;
  for (int k = 0; k < 6; ++k) iters = std::max(1L, static_cast<long>(static_cast<double>(iters) * target_us / std::max(1e-3, median_us(iters))));
  std::vector<double> samples;
  samples.reserve(1 << 22);
  for (auto _ : st) {
    const auto t0 = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(chain(iters));
    const double us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
    st.SetIterationTime(us * 1e-6);
    if (samples.size() < samples.capacity()) samples.push_back(us);
  }
  report_percentiles(st, samples);
}

BENCHMARK_CAPTURE(filter_step, velocity, FilterLevel::kVelocity, 2, 0)->Name("filter/velocity/dual_ur")->UseManualTime()->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(filter_step, torque, FilterLevel::kTorque, 2, 0)->Name("filter/torque/dual_ur")->UseManualTime()->Unit(benchmark::kMicrosecond);
// rows: extra obstacles add 3 rows per moving body each (≈ 36 rows per obstacle for the pair)
BENCHMARK_CAPTURE(filter_step, rows_500, FilterLevel::kTorque, 2, 8)->Name("filter/torque/dual_ur/rows=500")->UseManualTime()->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(filter_step, rows_1000, FilterLevel::kTorque, 2, 22)->Name("filter/torque/dual_ur/rows=1000")->UseManualTime()->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(filter_step, rows_2000, FilterLevel::kTorque, 2, 50)->Name("filter/torque/dual_ur/rows=2000")->UseManualTime()->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(filter_step, arms_2, FilterLevel::kTorque, 2, 0)->Name("filter/torque/arms=2")->UseManualTime()->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(filter_step, arms_4, FilterLevel::kTorque, 4, 0)->Name("filter/torque/arms=4")->UseManualTime()->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(filter_step, arms_8, FilterLevel::kTorque, 8, 0)->Name("filter/torque/arms=8")->UseManualTime()->Unit(benchmark::kMicrosecond);

// the peers, at about the filter steps' medians (velocity, torque)
BENCHMARK(fixed_work)->Name("machine/fixed_work/us")->Arg(15)->Arg(37)->UseManualTime()->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
