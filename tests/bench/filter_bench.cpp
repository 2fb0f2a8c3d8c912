// Full filter step on the paper's dual-arm cell (both arms' dynamics, all rows, QP), in closed loop
// with a plant and an adversarial nominal (task targets through the laptop and the other arm).
// Reports p50/p99/p99.9/max of the step time [µs], the same over replay minima (the step's own
// work without the machine's interruptions), rows and QP iterations as counters.
#include <benchmark/benchmark.h>
#include <sched.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <fstream>
#include <limits>
#include <string>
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

constexpr long kEpisodeSteps = 2500;  // the closed loop restarts from the same state every 5 s

// The p-quantile of sorted `v`.
double quantile(const std::vector<double>& v, double p) {
  return v.empty() ? 0.0 : v[std::min(v.size() - 1, static_cast<std::size_t>(p * static_cast<double>(v.size())))];
}

// p50/p99/p99.9/max of the per-step times [µs] as counters (sorts `samples`), and the same
// percentiles of the replay minima: `replay_min[i]` is the fastest of all the runs of step i of the
// (deterministic, repeated) episode. The machine's interruptions (timer ticks, hypervisor exits:
// thousands per second of 10–40 µs on the development VM) land on random steps, so the minimum over
// replays removes them and leaves what the step's own work costs; its p99.9 is the step's
// intrinsic tail (costly steps: contact, active-set changes), the wall p99.9 is what a real-time
// loop on this machine sees.
void report_percentiles(benchmark::State& st, std::vector<double>& samples, std::vector<double> replay_min) {
  std::sort(samples.begin(), samples.end());
  st.counters["p50_us"] = quantile(samples, 0.50);
  st.counters["p99_us"] = quantile(samples, 0.99);
  st.counters["p999_us"] = quantile(samples, 0.999);
  st.counters["max_us"] = samples.empty() ? 0.0 : samples.back();
  // only when every step index was replayed at least twice
  if (static_cast<long>(samples.size()) < 2 * kEpisodeSteps) return;
  std::sort(replay_min.begin(), replay_min.end());
  st.counters["replay_min_p50_us"] = quantile(replay_min, 0.50);
  st.counters["replay_min_p999_us"] = quantile(replay_min, 0.999);
  st.counters["replay_min_max_us"] = replay_min.back();
}

// Times one step into `samples` and into the replay minimum of its index in the episode.
struct StepClock {
  std::vector<double> samples, replay_min;
  long k = 0;
  StepClock() : replay_min(kEpisodeSteps, std::numeric_limits<double>::infinity()) { samples.reserve(1 << 22); }
  void record(benchmark::State& st, double us) {
    st.SetIterationTime(us * 1e-6);
    if (samples.size() < samples.capacity()) samples.push_back(us);
    double& m = replay_min[static_cast<std::size_t>(k % kEpisodeSteps)];
    m = std::min(m, us);
    ++k;
  }
  void report(benchmark::State& st) { report_percentiles(st, samples, replay_min); }
};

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
  StepClock clock;
  double rows = 0, iters = 0, active = 0;
  for (auto _ : st) {
    const auto t0 = std::chrono::steady_clock::now();
    f.step(plant.q, plant.qd, nom, cmd);
    const auto t1 = std::chrono::steady_clock::now();
    clock.record(st, std::chrono::duration<double, std::micro>(t1 - t0).count());
    rows += f.diagnostics().rows;
    iters += f.diagnostics().qp_iterations;
    active += f.diagnostics().active_rows;
    plant.step(cmd);
    if (clock.k % kEpisodeSteps == 0) {  // restart the episode every 5 s of simulated time
      plant.q = q0;
      plant.qd.setZero();
    }
  }
  clock.report(st);
  const double steps = static_cast<double>(std::max(1L, clock.k));
  st.counters["rows"] = rows / steps;
  st.counters["qp_iterations"] = iters / steps;
  st.counters["active_rows"] = active / steps;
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

// Runs `work(n)` (n units of fixed work, returning a value to keep) as a peer step: n is
// calibrated so that the step's median takes st.range(0) µs, then each run is timed exactly like
// a filter step. Every run is the same work, so its replay minima are all ≈ its p50.
template <class Work>
void peer_steps(benchmark::State& st, Work&& work) {
  const double target_us = static_cast<double>(st.range(0));
  auto time_us = [&](long n) {
    const auto t0 = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(work(n));
    return std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
  };
  auto median_us = [&](long n) {
    std::vector<double> t(101);
    for (double& x : t) x = time_us(n);
    std::nth_element(t.begin(), t.begin() + 50, t.end());
    return t[50];
  };
  long n = 1000;
  for (int k = 0; k < 6; ++k) n = std::max(1L, static_cast<long>(static_cast<double>(n) * target_us / std::max(1e-3, median_us(n))));
  StepClock clock;
  for (auto _ : st) clock.record(st, time_us(n));
  clock.report(st);
  st.counters["work_units"] = static_cast<double>(n);
}

// Peer for the tails: a fixed amount of work (a dependent floating-point chain, no memory
// traffic) calibrated to take `us` microseconds, timed exactly like a filter step. On a quiet
// dedicated core its p99.9 would equal its p50; the excess is what the machine (timer interrupts,
// the hypervisor) adds to any step of that length — compare the filter's percentiles with it.
void fixed_work(benchmark::State& st) {
  volatile double seed = 1.0;
  peer_steps(st, [&](long iters) {
    double x = seed;
    for (long i = 0; i < iters; ++i) x = x * 1.0000001 + 1e-9;
    return x;
  });
}

// Second peer: the same fixed-length step made of dependent loads (a pointer chase through a
// random cycle over 512 KiB, beyond L1, about the size of the filter's working set). The
// arithmetic peer above does not see a neighbour on the host that competes for the shared caches
// and memory; this one slows down with the filter when one does (compare the p50s across runs).
void fixed_memory_work(benchmark::State& st) {
  const std::size_t n = (512 * 1024) / sizeof(std::size_t);
  std::vector<std::size_t> next(n);
  {
    std::vector<std::size_t> order(n);
    for (std::size_t i = 0; i < n; ++i) order[i] = i;
    std::uint64_t r = 88172645463325252ULL;  // xorshift64: a fixed random cycle
    for (std::size_t i = n - 1; i > 0; --i) {
      r ^= r << 13, r ^= r >> 7, r ^= r << 17;
      std::swap(order[i], order[r % (i + 1)]);
    }
    for (std::size_t i = 0; i < n; ++i) next[order[i]] = order[(i + 1) % n];
  }
  std::size_t at = 0;
  peer_steps(st, [&](long hops) {
    for (long i = 0; i < hops; ++i) at = next[at];
    return at;
  });
}

// The machine's interruptions, measured directly: a loop that only reads steady_clock, where any
// gap between two consecutive reads beyond 2 µs is time the core spent elsewhere (timer ticks,
// interrupts, hypervisor exits, preemption). One iteration = 10 ms of reading. Counters: gaps per
// second by length, the share of the core's time lost, the longest gap. Run it beside the filter
// steps (same core, same policy) to read their tails: a step of length T is hit by a gap with
// probability ≈ rate × T.
void interruptions(benchmark::State& st) {
  using Clock = std::chrono::steady_clock;
  double lost_us = 0, max_gap_us = 0, total_s = 0;
  long over2 = 0, over10 = 0, over20 = 0, over40 = 0;
  for (auto _ : st) {
    const auto t0 = Clock::now();
    auto prev = t0;
    for (;;) {
      const auto t = Clock::now();
      const double gap = std::chrono::duration<double, std::micro>(t - prev).count();
      prev = t;
      if (gap > 2.0) {
        lost_us += gap;
        max_gap_us = std::max(max_gap_us, gap);
        ++over2;
        over10 += gap > 10.0;
        over20 += gap > 20.0;
        over40 += gap > 40.0;
      }
      if (t - t0 >= std::chrono::milliseconds(10)) break;
    }
    const double s = std::chrono::duration<double>(prev - t0).count();
    total_s += s;
    st.SetIterationTime(s);
  }
  const double secs = std::max(total_s, 1e-9);
  st.counters["gaps_over_2us_per_s"] = static_cast<double>(over2) / secs;
  st.counters["gaps_over_10us_per_s"] = static_cast<double>(over10) / secs;
  st.counters["gaps_over_20us_per_s"] = static_cast<double>(over20) / secs;
  st.counters["gaps_over_40us_per_s"] = static_cast<double>(over40) / secs;
  st.counters["time_lost_pct"] = 100.0 * lost_us * 1e-6 / secs;
  st.counters["max_gap_us"] = max_gap_us;
}

// the peers, at about the filter steps' medians (velocity, torque)
BENCHMARK(fixed_work)->Name("machine/fixed_work/us")->Arg(15)->Arg(37)->UseManualTime()->Unit(benchmark::kMicrosecond);
BENCHMARK(fixed_memory_work)->Name("machine/fixed_memory_work/us")->Arg(15)->Arg(37)->UseManualTime()->Unit(benchmark::kMicrosecond);
BENCHMARK(interruptions)->Name("machine/interruptions")->UseManualTime()->Unit(benchmark::kMillisecond);

// The run's scheduling facts, into the JSON context. Under SCHED_FIFO a benchmark that never sleeps
// is throttled by the kernel's real-time bandwidth limit (kernel.sched_rt_runtime_us, 950000 of
// every 1000000 µs by default): one ≈ 50 ms stall per second, which becomes every benchmark's
// max_us (the percentiles are unaffected). A 500 Hz control loop sleeps and is never throttled.
// For a meaningful max under FIFO, run with `sysctl kernel.sched_rt_runtime_us=-1` and restore it.
void add_scheduling_context() {
  const int policy = sched_getscheduler(0);
  benchmark::AddCustomContext("sched_policy", policy == SCHED_FIFO ? "SCHED_FIFO" : policy == SCHED_RR ? "SCHED_RR" : "SCHED_OTHER");
  std::ifstream rt("/proc/sys/kernel/sched_rt_runtime_us");
  std::string v;
  if (rt >> v) benchmark::AddCustomContext("sched_rt_runtime_us", v);
}

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  add_scheduling_context();
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
