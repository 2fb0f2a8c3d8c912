// QP benchmarks on filter-shaped problems (tests/qp/cbf_problem.hpp). Every iteration is one
// control tick: the problem changes a little (untimed), then one solve is timed. Counters give
// latency percentiles in microseconds (p50, p99, p99.9, max), the mean number of active-set
// changes (dense) or ADMM iterations (sparse), and the fraction of solves that reached kSolved.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <vector>

#include "../qp/cbf_problem.hpp"
#include "semsafe/qp.hpp"
#include "semsafe/qp_sparse.hpp"

namespace {

using semsafe::qp::DenseQpSolver;
using semsafe::qp::Result;
using semsafe::qp::SparseQpSolver;
using semsafe::qp::Status;
using semsafe::qp::WarmStart;
using semsafe::qp::test::CbfProblem;
using Clock = std::chrono::steady_clock;

struct Shape {
  int arms, dof, rows, active;
};

void report(benchmark::State& state, std::vector<double>& samples, double iters, double solved) {
  if (samples.empty()) return;
  std::sort(samples.begin(), samples.end());
  auto pct = [&](double p) {
    const size_t k = std::min(samples.size() - 1, size_t(p * double(samples.size() - 1) + 0.5));
    return samples[k] * 1e6;
  };
  state.counters["p50_us"] = pct(0.50);
  state.counters["p99_us"] = pct(0.99);
  state.counters["p999_us"] = pct(0.999);
  state.counters["max_us"] = samples.back() * 1e6;
  state.counters["qp_iters"] = iters / double(samples.size());
  state.counters["solved_frac"] = solved / double(samples.size());
  state.counters["samples"] = double(samples.size());
}

void dense(benchmark::State& state, Shape s, bool warm) {
  CbfProblem prob(s.arms, s.dof, s.rows, s.active, 42);
  DenseQpSolver solver(prob.n(), prob.m());
  Result r(prob.n(), prob.m());
  solver.solve(prob.view(), r);
  std::vector<double> samples;
  samples.reserve(size_t(state.max_iterations));
  double iters = 0, solved = 0;
  for (auto _ : state) {
    prob.step();
    const semsafe::qp::ProblemView v = prob.view();
    const auto t0 = Clock::now();
    const Status st = warm ? solver.solve(v, r, WarmStart{r.row_active(), r.bound_active()}) : solver.solve(v, r);
    const double dt = std::chrono::duration<double>(Clock::now() - t0).count();
    state.SetIterationTime(dt);
    samples.push_back(dt);
    iters += r.iterations;
    solved += st == Status::kSolved;
  }
  report(state, samples, iters, solved);
}

void sparse(benchmark::State& state, Shape s) {
  CbfProblem prob(s.arms, s.dof, s.rows, s.active, 42);
  SparseQpSolver solver(semsafe::qp::CscView::of(prob.P_upper_sparse()), semsafe::qp::CscView::of(prob.A_sparse()));
  Result r(prob.n(), prob.m());
  auto view = [&] {
    return semsafe::qp::SparseProblemView{semsafe::qp::CscView::of(prob.P_upper_sparse()), prob.q(),
                                          semsafe::qp::CscView::of(prob.A_sparse()), prob.l(), prob.u(),
                                          prob.lb(), prob.ub()};
  };
  solver.solve(view(), r, false);
  std::vector<double> samples;
  samples.reserve(size_t(state.max_iterations));
  double iters = 0, solved = 0;
  for (auto _ : state) {
    prob.step();
    const semsafe::qp::SparseProblemView v = view();
    const auto t0 = Clock::now();
    const Status st = solver.solve(v, r, true);
    const double dt = std::chrono::duration<double>(Clock::now() - t0).count();
    state.SetIterationTime(dt);
    samples.push_back(dt);
    iters += r.iterations;
    solved += st == Status::kSolved;
  }
  report(state, samples, iters, solved);
}

// Sizes: n = arms·dof variables, rows barrier rows (+ n bounds).
constexpr Shape k12x100{2, 6, 100, 6};
constexpr Shape k14x200{2, 7, 200, 6};
constexpr Shape k24x400{4, 6, 400, 6};
constexpr Shape k48x800{8, 6, 800, 6};
constexpr Shape k96x2000{16, 6, 2000, 6};

void reg_dense(const char* name, Shape s, bool warm) {
  benchmark::RegisterBenchmark(name, [s, warm](benchmark::State& st) { dense(st, s, warm); })
      ->UseManualTime()
      ->Unit(benchmark::kMicrosecond);
}
void reg_sparse(const char* name, Shape s) {
  benchmark::RegisterBenchmark(name, [s](benchmark::State& st) { sparse(st, s); })
      ->UseManualTime()
      ->Unit(benchmark::kMicrosecond);
}

}  // namespace

int main(int argc, char** argv) {
  reg_dense("qp/dense/12x100/cold", k12x100, false);
  reg_dense("qp/dense/12x100/warm", k12x100, true);
  reg_dense("qp/dense/14x200/warm", k14x200, true);
  reg_dense("qp/dense/24x400/warm", k24x400, true);
  reg_dense("qp/dense/48x800/warm", k48x800, true);
  reg_dense("qp/dense/96x2000/warm", k96x2000, true);
  reg_sparse("qp/sparse/12x100/warm", k12x100);
  reg_sparse("qp/sparse/24x400/warm", k24x400);
  reg_sparse("qp/sparse/48x800/warm", k48x800);
  reg_sparse("qp/sparse/96x2000/warm", k96x2000);
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
