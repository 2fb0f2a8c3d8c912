// Step time through the C ABI (libsemsafe.so: validation, marshalling into the preallocated
// Nominal, the C++ step) against the C++ CellFilter::step on the same cell, environment, state and
// targets. Google Benchmark; JSON via --benchmark_format=json. Not a ctest timing assertion.
#include <benchmark/benchmark.h>

#include <array>

#include "semsafe.h"
#include "semsafe/filter.hpp"
#include "paths.hpp"

namespace {

const std::array<double, 12> kHome = {0.0, -1.6, 1.6, -1.6, -1.6, 0.0, 0.0, -1.6, 1.6, -1.6, -1.6, 0.0};
const std::array<double, 24> kBox = {0.4, 0.25, 0, 0.7, 0.25, 0, 0.4, 0.45, 0, 0.7, 0.45, 0,
                                     0.4, 0.25, 0.03, 0.7, 0.25, 0.03, 0.4, 0.45, 0.03, 0.7, 0.45, 0.03};
const double kP0[3] = {0.5, 0.3, 0.1}, kP1[3] = {0.3, 0.0, 0.4};

void BM_CApiStep(benchmark::State& st) {
  const auto level = static_cast<semsafe_filter_level_t>(st.range(0));
  semsafe_cell_t* cell = nullptr;
  semsafe_cell_load_file(semsafe::testing::model_path("cells/dual_ur.json").c_str(), &cell, nullptr, 0);
  semsafe_obstacle_t obs{kBox.data(), 8, "laptop"};
  semsafe_environment_t env;
  semsafe_environment_default(&env);
  env.obstacles = &obs;
  env.obstacle_count = 1;
  semsafe_filter_t* f = nullptr;
  if (semsafe_filter_create(cell, level, nullptr, &env, &f, nullptr, 0) != SEMSAFE_OK) st.SkipWithError("create");
  semsafe_task_target_t t[2];
  semsafe_task_target_set(&t[0], kP0, nullptr);
  semsafe_task_target_set(&t[1], kP1, nullptr);
  semsafe_nominal_t nom;
  semsafe_nominal_default(&nom);
  nom.targets = t;
  nom.target_count = 2;
  std::array<double, 12> q = kHome, qd{}, u{};
  qd.fill(0.1);
  for (auto _ : st) {
    semsafe_filter_step(f, q.data(), qd.data(), 12, &nom, u.data(), 12);
    benchmark::DoNotOptimize(u.data());
  }
  semsafe_filter_destroy(f);
  semsafe_cell_destroy(cell);
}

void BM_CxxStep(benchmark::State& st) {
  using namespace semsafe;
  const Cell cell = Cell::from_json_file(testing::model_path("cells/dual_ur.json"));
  Environment env;
  std::vector<Vec3> pts;
  for (int i = 0; i < 8; ++i) pts.emplace_back(kBox[3 * i], kBox[3 * i + 1], kBox[3 * i + 2]);
  env.obstacles.push_back(geometry::ConvexPolytope::from_vertices(pts));
  env.obstacle_names = {"laptop"};
  CellFilter f(cell, st.range(0) ? FilterLevel::kTorque : FilterLevel::kVelocity, {}, env);
  Nominal nom;
  nom.targets.resize(2);
  nom.targets[0] = {true, Vec3(kP0[0], kP0[1], kP0[2]), Mat3::Identity(), Vec3::Zero(), Vec3::Zero()};
  nom.targets[1] = {true, Vec3(kP1[0], kP1[1], kP1[2]), Mat3::Identity(), Vec3::Zero(), Vec3::Zero()};
  Eigen::VectorXd q = Eigen::Map<const Eigen::VectorXd>(kHome.data(), 12), qd = Eigen::VectorXd::Constant(12, 0.1), u(12);
  for (auto _ : st) {
    f.step(q, qd, nom, u);
    benchmark::DoNotOptimize(u.data());
  }
}

BENCHMARK(BM_CApiStep)->Arg(0)->Arg(1)->ArgName("torque")->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_CxxStep)->Arg(0)->Arg(1)->ArgName("torque")->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
