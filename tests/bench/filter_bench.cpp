// Full filter step on the paper's dual-arm cell (both arms' dynamics, all rows, QP), in closed loop
// with a plant and an adversarial nominal (task targets through the laptop and the other arm).
// Reports p50/p99/p99.9/max of the step time [µs], rows and QP iterations as counters.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>

#include "filter_test_util.hpp"

namespace {

using namespace semsafe;

void filter_step(benchmark::State& st, FilterLevel level) {
  static const Cell cell = semsafe::testing::dual_cell();
  FilterSettings s;
  CellFilter f(cell, level, s, semsafe::testing::cell_environment());
  semsafe::testing::Plant plant(cell, level, s.period_s);
  plant.q.resize(12);
  plant.q << 0.0, -1.6, 1.6, -1.6, -1.6, 0.0, 0.0, -1.6, 1.6, -1.6, -1.6, 0.0;
  plant.qd = Eigen::VectorXd::Zero(12);
  const Eigen::VectorXd q0 = plant.q;
  Nominal nom;
  nom.targets.resize(2);
  nom.targets[0] = {true, Vec3(0.55, 0.35, 0.05), Mat3::Identity(), Vec3::Zero(), Vec3::Zero()};  // onto the laptop
  nom.targets[1] = {true, Vec3(0.35, 0.0, 0.35), Mat3::Identity(), Vec3::Zero(), Vec3::Zero()};   // towards the UR5e
  Eigen::VectorXd cmd(12);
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
  std::sort(samples.begin(), samples.end());
  auto pct = [&](double p) { return samples.empty() ? 0.0 : samples[std::min(samples.size() - 1, static_cast<std::size_t>(p * samples.size()))]; };
  st.counters["p50_us"] = pct(0.50);
  st.counters["p99_us"] = pct(0.99);
  st.counters["p999_us"] = pct(0.999);
  st.counters["max_us"] = samples.empty() ? 0.0 : samples.back();
  st.counters["rows"] = rows / static_cast<double>(k);
  st.counters["qp_iterations"] = iters / static_cast<double>(k);
  st.counters["active_rows"] = active / static_cast<double>(k);
}

BENCHMARK_CAPTURE(filter_step, velocity, FilterLevel::kVelocity)->Name("filter/velocity/dual_ur")->UseManualTime()->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(filter_step, torque, FilterLevel::kTorque)->Name("filter/torque/dual_ur")->UseManualTime()->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
