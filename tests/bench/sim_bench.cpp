// Simulator cost per 2 ms control period (8 substeps at 4 kHz) for the dual-UR cell (both arms),
// per integrator and actuation mode.
//   semsafe_bench_sim --benchmark_format=json > sim.json
#include <benchmark/benchmark.h>

#include "semsafe/sim.hpp"
#include "paths.hpp"

namespace {

using semsafe::sim::ActuationMode;
using semsafe::sim::ArmSettings;
using semsafe::sim::CellSimulator;
using semsafe::sim::Integrator;
using semsafe::sim::SimSettings;

const semsafe::Cell& cell() {
  static const semsafe::Cell c = semsafe::Cell::from_json_file(semsafe::testing::model_path("cells/dual_ur.json"));
  return c;
}

void run(benchmark::State& state, Integrator integ, ActuationMode mode) {
  SimSettings s;
  s.integrator = integ;
  ArmSettings a;
  a.mode = mode;
  CellSimulator sim(cell(), s, {a, a});
  Eigen::VectorXd q(6), zero = Eigen::VectorXd::Zero(6), cmd = Eigen::VectorXd::Constant(6, 0.1);
  q << 0.3, -1.2, 1.0, -0.5, 0.8, 0.2;
  for (int arm = 0; arm < 2; ++arm) (void)sim.set_state(arm, q, zero);
  for (auto _ : state) {
    for (int arm = 0; arm < 2; ++arm) {
      if (mode == ActuationMode::kVelocity) (void)sim.set_velocity_command(arm, cmd);
      else (void)sim.set_torque(arm, zero);
    }
    benchmark::DoNotOptimize(sim.step());
    if (sim.time() > 1.0) {  // keep the arms in a bounded region of the state space
      state.PauseTiming();
      for (int arm = 0; arm < 2; ++arm) (void)sim.set_state(arm, q, zero);
      (void)sim.set_time(0.0);
      state.ResumeTiming();
    }
  }
  state.counters["substeps_per_period"] = static_cast<double>(sim.substeps_taken()) / static_cast<double>(state.iterations());
}

}  // namespace

int main(int argc, char** argv) {
  benchmark::RegisterBenchmark("sim/dual_ur/rk4/torque", run, Integrator::kRk4, ActuationMode::kTorque);
  benchmark::RegisterBenchmark("sim/dual_ur/rk4/velocity", run, Integrator::kRk4, ActuationMode::kVelocity);
  benchmark::RegisterBenchmark("sim/dual_ur/euler/torque", run, Integrator::kSemiImplicitEuler, ActuationMode::kTorque);
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
