#pragma once
// Data shared by the conformance harness (conformance_main.cpp) and the certificate writer
// (certificate.cpp). Internal to semsafe-conformance.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "alloc_counter.hpp"
#include "scenario.hpp"

namespace semsafe::conformance {

// One control cycle as measured. Float is plenty for microseconds.
struct CycleSample {
  double t_s = 0.0;          // release time since the loop started [s]
  float jitter_us = 0;       // actual wake-up − scheduled release
  float wall_us = 0;         // CLOCK_MONOTONIC around the filter step
  float cpu_us = 0;          // CLOCK_THREAD_CPUTIME_ID around the filter step
  float ready_us = 0;        // release → command ready (end of the filter step)
  std::array<float, kNumBarrierCategories> h{};  // judge's min h per category (1e9: no row)
  std::uint32_t allocations = 0;  // allocation calls inside the step
  std::uint32_t releases = 0;     // free / delete calls inside the step
  std::uint16_t minflt = 0, majflt = 0;  // page faults inside the step (getrusage RUSAGE_THREAD)
  std::uint16_t nivcsw = 0, nvcsw = 0;   // context switches inside the step
  std::uint16_t qp_iterations = 0;
  std::uint16_t episode = 0;
  std::uint8_t outcome = 0;       // FilterOutcome
  bool warmup = false;            // one of the first cycles of its episode
  bool stale = false;
  bool budget_exhausted = false;  // the step ran out of its budget (step_budget_s, qp_work_budget) and braked
  enum Miss : std::uint8_t { kNone = 0, kStep = 1, kPlatformWakeup = 2, kPlatformPreempted = 3, kPlatformOther = 4 };
  std::uint8_t miss = kNone;
};

struct EpisodeRecord {
  std::string name, kind, description;  // kind: "table4" | "random"
  std::uint64_t seed = 0;
  EpisodeStats stats;
  double t_start_s = 0.0, t_end_s = 0.0;
};

struct Table4Row {
  std::string scene;
  FilterMode mode = FilterMode::kNone;
  EpisodeStats stats;
};

struct GrantResult {
  bool requested = true;
  bool granted = false;
  std::string detail;  // what was obtained, or why not (errno text)
};

struct Threshold {
  std::string key;
  double limit = 0.0;      // value must be ≤ limit
  bool enabled = true;
  std::string description;
  double value = 0.0;
  bool pass = true;
};

struct RunConfig {
  bool quick = false;
  std::string out_dir = "conformance-out";
  double duration_s = 0.0;
  std::uint64_t seed = 1;
  int stress_cpu = 0;
  int stress_mem_mb = 0;
  bool inject_allocation = false;
  double inject_overrun_us = 0.0;
  int inject_every = 250;  // inject into every N-th cycle (and the first)
  double period_us = 2000.0;
  double deadline_us = 2000.0;
  double step_budget_us = 1000.0;
  int warmup_cycles = 5;
  int control_cpu = -1;    // −1: the last online CPU
  int rt_priority = 80;
  double semantic_rate_hz = 5.0;
  double scene_max_age_s = 0.5;
  double table4_seconds = 6.0;
  double random_episode_s = 4.0;
  bool plots = true;
  std::string python = "/usr/bin/python3";
  std::string cell_path;
  std::string command_line;
  std::vector<Threshold> thresholds;
};

struct RunResults {
  std::vector<CycleSample> cycles;
  std::vector<EpisodeRecord> episodes;
  std::vector<Table4Row> table4;
  GrantResult affinity, fifo, mlock;
  int control_cpu = -1;
  std::vector<int> other_cpus;
  double measured_s = 0.0;
  std::uint64_t skipped_periods = 0;  // periods skipped after an overrun of the whole cycle
  std::uint64_t publications = 0, publication_errors = 0;
  double publish_us_max = 0.0, publish_us_mean = 0.0;
  bool interposer_active = false;
  testing::AllocationCounts step_alloc_detail;
  std::uint64_t stress_iterations = 0;
  std::string started_utc;
  // /proc/stat of the control CPU over the RT loop [USER_HZ ticks]: the hypervisor's steal time
  // is invisible to the thread's clocks but shows here.
  double control_cpu_steal_s = -1.0, control_cpu_total_s = -1.0;
};

// Writes certificate.json, certificate.md, cycles.csv (decimated) and h_trace.csv into
// cfg.out_dir, evaluates the thresholds (filled in cfg.thresholds) and returns the overall pass.
// `plots` lists the PNG files the plot script produced (empty when skipped), `plot_note` why.
bool write_certificate(RunConfig& cfg, const RunResults& res, const std::vector<std::string>& plots, const std::string& plot_note);
// Writes the raw data the plot script reads (cycles.csv, h_trace.csv, table4 in certificate.json).
void write_plot_data(const RunConfig& cfg, const RunResults& res);
// Evaluates thresholds into cfg.thresholds; returns the overall pass.
bool evaluate_thresholds(RunConfig& cfg, const RunResults& res);

}  // namespace semsafe::conformance
