// semsafe-conformance: certifies the dual-arm torque-level Sem-CBF filter in a closed 500 Hz loop
// on the built-in simulator, on two cores, and writes a versioned certificate (see README.md).
//
//   semsafe-conformance [--quick] [--out DIR] [--duration S] [--seed N] [--threshold key=value ...]
//                       [--stress-cpu N] [--stress-mem MB] [--inject-allocation] [--inject-overrun-us U]
//                       [--cell FILE] [--step-budget-us B] [--deadline-us D] [--cpu C] [--no-plots]
//                       [--table4-seconds S] [--python PATH]
//
// Threads: the control thread (pinned to one core, SCHED_FIFO and mlockall when permitted,
// absolute-deadline clock_nanosleep every 2 ms) runs the episodes — the filter under test is the C
// ABI (capi/semsafe.h) of the shared library, and the timed region is exactly its
// semsafe_filter_step call; the semantic thread (pinned to the other core(s)) re-publishes the
// current episode's scene and rules at 5 Hz, to the filter through semsafe_scene_set_json and to
// the judge through its scene buffer (the wait-free triple-buffer hand-over: one writer, one
// reader each); optional stressor threads share the semantic core. The main thread prints a status
// line every 10 s. Exit status: 0 every threshold passed, 3 a threshold failed, 2 bad arguments,
// 1 an error.
#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <sys/utsname.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <memory>
#include <mutex>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "harness.hpp"
#include "semsafe/error.hpp"
#include "semsafe/version.hpp"

namespace {

using namespace semsafe;
using namespace semsafe::conformance;
namespace sem = semsafe::semantics;

inline std::int64_t ns_of(const timespec& t) { return static_cast<std::int64_t>(t.tv_sec) * 1000000000LL + t.tv_nsec; }
inline timespec ts_of(std::int64_t ns) {
  timespec t;
  t.tv_sec = static_cast<time_t>(ns / 1000000000LL);
  t.tv_nsec = static_cast<long>(ns % 1000000000LL);
  return t;
}
inline std::int64_t now_ns(clockid_t c = CLOCK_MONOTONIC) {
  timespec t;
  clock_gettime(c, &t);
  return ns_of(t);
}

std::string errno_text(int e) { return std::string(strerrorname_np(e) ? strerrorname_np(e) : "E?") + ": " + std::strerror(e); }

bool pin_to(pthread_t th, const std::vector<int>& cpus, std::string* why) {
  cpu_set_t set;
  CPU_ZERO(&set);
  for (int c : cpus) CPU_SET(c, &set);
  const int rc = pthread_setaffinity_np(th, sizeof set, &set);
  if (rc != 0 && why) *why = errno_text(rc);
  return rc == 0;
}

// ---------------------------------------------------------------------------------------------
// Shared state between the threads
// ---------------------------------------------------------------------------------------------
struct Shared {
  std::atomic<bool> stop{false};
  std::atomic<bool> control_done{false};
  // Semantic side: the episode it publishes for. Guarded by `mu`, which only the semantic thread
  // (around a publication) and the control thread (between episodes, never inside a cycle) take.
  std::mutex mu;
  Episode* episode = nullptr;
  std::atomic<std::uint64_t> publications{0}, publication_errors{0};
  std::atomic<double> publish_us_max{0.0};
  std::atomic<double> publish_us_sum{0.0};
  // Progress, written by the control thread (relaxed), read by the status line.
  std::atomic<std::uint64_t> cycles{0}, misses_step{0}, misses_platform{0}, allocations{0}, sem_violations{0};
  std::atomic<int> episodes{0};
  std::atomic<float> wall_max_us{0.0f};
  std::atomic<std::uint64_t> stress_iterations{0};
};

// ---------------------------------------------------------------------------------------------
// Semantic thread: 5 Hz scene + rule updates. The filter gets the scene with a tightened rule base
// (margins drawn in [reference, reference + 2 cm]): the update path is exercised with rules that
// change at run time, and since merging never relaxes, every update is at least as strict as the
// reference rules the judge enforces.
// ---------------------------------------------------------------------------------------------
void semantic_thread(Shared& sh, const RunConfig& cfg, std::uint64_t seed) {
  std::mt19937_64 rng(seed ^ 0x5E5A17ull);
  auto u01 = [&] { return static_cast<double>(rng() >> 11) * 0x1.0p-53; };
  const std::int64_t period = static_cast<std::int64_t>(1e9 / cfg.semantic_rate_hz);
  std::int64_t next = now_ns() + period;
  while (!sh.stop.load(std::memory_order_relaxed)) {
    const timespec ts = ts_of(next);
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
    }
    next += period;
    const std::int64_t now = now_ns();
    if (next < now) next = now + period;
    std::lock_guard<std::mutex> lk(sh.mu);
    if (!sh.episode) continue;
    const Scenario& sc = sh.episode->scenario();
    try {
      const std::int64_t t0 = now_ns();
      sem::RuleBaseParams p = sc.rule_params;
      p.spill_margin_m += 0.02 * u01();
      p.drop_margin_m += 0.02 * u01();
      p.hot_margin_m += 0.02 * u01();
      p.sharp_margin_m += 0.02 * u01();
      p.human_margin_m += 0.02 * u01();
      const sem::MergedRules tightened = merged_rules(sc.scene, p, sc.explicit_rules);
      sh.episode->publish_update(&tightened);
      const double us = static_cast<double>(now_ns() - t0) * 1e-3;
      sh.publish_us_sum.store(sh.publish_us_sum.load() + us);
      if (us > sh.publish_us_max.load()) sh.publish_us_max.store(us);
      sh.publications.fetch_add(1);
    } catch (const std::exception& e) {
      sh.publication_errors.fetch_add(1);
      std::fprintf(stderr, "semsafe-conformance: semantic update rejected: %s\n", e.what());
    }
  }
}

void cpu_stressor(Shared& sh) {
  volatile double x = 1.0;
  std::uint64_t n = 0;
  while (!sh.stop.load(std::memory_order_relaxed)) {
    for (int i = 0; i < 100000; ++i) x = std::sqrt(x * 1.0000001 + 1e-9);
    ++n;
  }
  sh.stress_iterations.fetch_add(n);
}

void mem_stressor(Shared& sh, int mb) {
  const std::size_t bytes = static_cast<std::size_t>(mb) << 20;
  std::vector<unsigned char> buf(bytes);
  std::uint64_t n = 0;
  unsigned char v = 1;
  while (!sh.stop.load(std::memory_order_relaxed)) {
    for (std::size_t i = 0; i < bytes; i += 64) buf[i] = static_cast<unsigned char>(buf[i] + v);
    ++v;
    ++n;
  }
  sh.stress_iterations.fetch_add(n);
}

// ---------------------------------------------------------------------------------------------
// Control thread
// ---------------------------------------------------------------------------------------------
struct ControlArgs {
  const CellFile* cell;  // the C++ Cell and the C ABI handle, from the one cell file
  const RunConfig* cfg;
  RunResults* res;
  Shared* sh;
  std::vector<Scenario>* table4;  // the three Table 4 scenarios (built before the loop)
};

// Keeps the optimizer from removing the injected work.
inline void escape(void* p) { asm volatile("" : : "g"(p) : "memory"); }

void control_loop(ControlArgs a) {
  const RunConfig& cfg = *a.cfg;
  RunResults& res = *a.res;
  Shared& sh = *a.sh;
  const std::int64_t period = static_cast<std::int64_t>(cfg.period_us * 1e3);
  const std::size_t capacity = res.cycles.capacity();
  const std::int64_t loop_start = now_ns();
  const std::int64_t loop_end = loop_start + static_cast<std::int64_t>(cfg.duration_s * 1e9);
  std::uint64_t next_seed = cfg.seed;
  int episode_index = 0;
  std::unique_ptr<Scenario> random_sc;
  testing::AllocationCounts alloc_total{};
  std::uint64_t inject_counter = 0;
  while (now_ns() < loop_end && res.cycles.size() < capacity && !sh.stop.load()) {
    // --- episode set-up (outside the timed cycles; allocates) ---
    const Scenario* sc;
    EpisodeRecord rec;
    if (episode_index < static_cast<int>(a.table4->size())) {
      sc = &(*a.table4)[static_cast<std::size_t>(episode_index)];
      rec.kind = "table4";
    } else {
      random_sc = std::make_unique<Scenario>(random_scenario(a.cell->cell(), next_seed, cfg.random_episode_s));
      ++next_seed;
      sc = random_sc.get();
      rec.kind = "random";
    }
    rec.name = sc->name;
    rec.seed = sc->seed;
    rec.description = sc->description;
    // the real-time loop runs the filter with its wall-time budget at the certificate's step budget
    FilterSettings fs;
    fs.step_budget_s = cfg.step_budget_us * 1e-6;
    auto ep = std::make_unique<Episode>(*a.cell, *sc, FilterLevel::kTorque, FilterMode::kSem, cfg.scene_max_age_s, fs);
    {
      std::lock_guard<std::mutex> lk(sh.mu);
      sh.episode = ep.get();
    }
    std::int64_t release = now_ns() + period;
    rec.t_start_s = static_cast<double>(release - loop_start) * 1e-9;
    int k_in_episode = 0;
    while (!ep->done() && res.cycles.size() < capacity) {
      const timespec ts = ts_of(release);
      while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
      }
      const std::int64_t wake = now_ns();
      ep->prepare();
      const bool inject = (inject_counter++ % static_cast<std::uint64_t>(cfg.inject_every)) == 0;
      rusage r0, r1;
      getrusage(RUSAGE_THREAD, &r0);
      const testing::AllocationCounts c0 = testing::thread_allocation_counts();
      const std::int64_t cpu0 = now_ns(CLOCK_THREAD_CPUTIME_ID);
      const std::int64_t t0 = now_ns();
      testing::arm_thread_counter(true);
      if (inject && cfg.inject_overrun_us > 0.0) {  // deliberate overrun: burn CPU inside the step
        const std::int64_t until = cpu0 + static_cast<std::int64_t>(cfg.inject_overrun_us * 1e3);
        while (now_ns(CLOCK_THREAD_CPUTIME_ID) < until) {
        }
      }
      if (inject && cfg.inject_allocation) {  // deliberate allocation inside the step
        void* p = std::malloc(256);
        escape(p);
        std::free(p);
      }
      ep->filter_step();  // exactly one semsafe_filter_step call (inline)
      testing::arm_thread_counter(false);
      const std::int64_t t1 = now_ns();
      const std::int64_t cpu1 = now_ns(CLOCK_THREAD_CPUTIME_ID);
      const testing::AllocationCounts c1 = testing::thread_allocation_counts();
      getrusage(RUSAGE_THREAD, &r1);
      ep->finish();

      CycleSample s;
      s.t_s = static_cast<double>(release - loop_start) * 1e-9;
      s.jitter_us = static_cast<float>(static_cast<double>(wake - release) * 1e-3);
      s.wall_us = static_cast<float>(static_cast<double>(t1 - t0) * 1e-3);
      s.cpu_us = static_cast<float>(static_cast<double>(cpu1 - cpu0) * 1e-3);
      s.ready_us = static_cast<float>(static_cast<double>(t1 - release) * 1e-3);
      s.allocations = static_cast<std::uint32_t>(c1.allocations() - c0.allocations());
      s.releases = static_cast<std::uint32_t>(c1.releases() - c0.releases());
      s.minflt = static_cast<std::uint16_t>(r1.ru_minflt - r0.ru_minflt);
      s.majflt = static_cast<std::uint16_t>(r1.ru_majflt - r0.ru_majflt);
      s.nivcsw = static_cast<std::uint16_t>(r1.ru_nivcsw - r0.ru_nivcsw);
      s.nvcsw = static_cast<std::uint16_t>(r1.ru_nvcsw - r0.ru_nvcsw);
      const FilterDiagnostics& fd = ep->filter_diagnostics();
      s.qp_iterations = static_cast<std::uint16_t>(std::min(fd.qp_iterations, 65535));
      s.outcome = static_cast<std::uint8_t>(fd.outcome);
      s.stale = fd.scene_stale;
      s.budget_exhausted = fd.budget_exhausted;
      s.episode = static_cast<std::uint16_t>(episode_index);
      s.warmup = k_in_episode < cfg.warmup_cycles;
      const Diagnostics& jd = ep->judge_diagnostics();
      for (std::size_t c = 0; c < kNumBarrierCategories; ++c) s.h[c] = static_cast<float>(std::min(jd.h_min[c], 1e9));
      // Deadline misses: step-caused when the step's own CPU time exceeded its budget (it would
      // miss on a platform that wakes on time); platform-caused when the command was late with
      // the step inside its budget — a late wake-up, or the thread preempted during the step.
      if (s.cpu_us > cfg.step_budget_us) s.miss = CycleSample::kStep;
      else if (s.ready_us > cfg.deadline_us) {
        if (s.jitter_us + s.cpu_us > cfg.deadline_us) s.miss = CycleSample::kPlatformWakeup;
        else if (s.nivcsw > 0 || s.wall_us > s.cpu_us + 50.0f) s.miss = CycleSample::kPlatformPreempted;
        else s.miss = CycleSample::kPlatformOther;
      }
      res.cycles.push_back(s);  // capacity reserved: no allocation
      alloc_total.malloc += c1.malloc - c0.malloc;
      alloc_total.calloc += c1.calloc - c0.calloc;
      alloc_total.realloc += c1.realloc - c0.realloc;
      alloc_total.aligned += c1.aligned - c0.aligned;
      alloc_total.free += c1.free - c0.free;
      alloc_total.op_new += c1.op_new - c0.op_new;
      alloc_total.op_delete += c1.op_delete - c0.op_delete;

      sh.cycles.fetch_add(1, std::memory_order_relaxed);
      if (s.miss == CycleSample::kStep) sh.misses_step.fetch_add(1, std::memory_order_relaxed);
      else if (s.miss != CycleSample::kNone) sh.misses_platform.fetch_add(1, std::memory_order_relaxed);
      if (s.allocations) sh.allocations.fetch_add(s.allocations, std::memory_order_relaxed);
      if (s.h[3] < -kViolationTolerance) sh.sem_violations.fetch_add(1, std::memory_order_relaxed);
      if (s.wall_us > sh.wall_max_us.load(std::memory_order_relaxed)) sh.wall_max_us.store(s.wall_us, std::memory_order_relaxed);
      ++k_in_episode;

      // Next release on the absolute 2 ms grid; when the whole cycle overran past the next
      // release, the missed releases are skipped (and counted) instead of run back to back.
      release += period;
      const std::int64_t after = now_ns();
      if (after > release) {
        const std::int64_t behind = (after - release) / period + 1;
        res.skipped_periods += static_cast<std::uint64_t>(behind);
        release += behind * period;
      }
      if (after >= loop_end) break;
    }
    {
      std::lock_guard<std::mutex> lk(sh.mu);
      sh.episode = nullptr;
    }
    ep->run_judge();  // between episodes, outside the timed cycles (allocates)
    rec.stats = ep->stats();
    rec.t_end_s = static_cast<double>(now_ns() - loop_start) * 1e-9;
    res.episodes.push_back(rec);
    sh.episodes.fetch_add(1);
    ++episode_index;
  }
  res.measured_s = static_cast<double>(now_ns() - loop_start) * 1e-9;
  res.step_alloc_detail = alloc_total;
  sh.control_done.store(true);
}

// ---------------------------------------------------------------------------------------------
// Platform facts
// ---------------------------------------------------------------------------------------------

bool parse_threshold(const std::string& kv, std::vector<Threshold>& th) {
  const auto eq = kv.find('=');
  if (eq == std::string::npos) return false;
  const std::string key = kv.substr(0, eq), val = kv.substr(eq + 1);
  for (Threshold& t : th) {
    if (t.key != key) continue;
    if (val == "off" || val == "none") {
      t.enabled = false;
      return true;
    }
    char* end = nullptr;
    const double v = std::strtod(val.c_str(), &end);
    if (end == val.c_str() || *end || !std::isfinite(v)) return false;
    t.limit = v;
    t.enabled = true;
    return true;
  }
  return false;
}

std::vector<Threshold> default_thresholds() {
  return {
      {"deadline_misses_step", 0, true, "deadline misses caused by the step (step CPU time over its budget)"},
      {"step_allocations", 0, true, "heap allocation calls inside the filter step"},
      {"compute_p99_9_us", 100, true, "p99.9 of the filter step's compute latency (wall clock) [µs]"},
      {"compute_cpu_p99_9_us", 1000, false, "p99.9 of the filter step's thread CPU time [µs] (off by default; for shared hosts)"},
      {"sem_violations", 0, true, "time steps the judge finds violating C_sem under Sem-CBF (RT loop and Table 4)"},
      {"env_violations", 0, true, "time steps the judge finds violating C_env under Sem-CBF (RT loop and Table 4)"},
      {"self_violations", 0, true, "time steps the judge finds violating C_self under Sem-CBF (RT loop and Table 4)"},
      {"lim_violations", 0, true, "time steps the judge finds violating C_lim under Sem-CBF (RT loop and Table 4)"},
      {"silent_violations", 0, true, "violating steps the filter neither reported nor flagged (every filtered run)"},
      {"step_page_faults", 0, true, "page faults (minor + major) inside the step after each episode's warm-up cycles"},
      {"fallbacks", 0, false, "steps on which the filter fell back to braking (off by default)"},
      {"budget_exhaustions", 0, false, "steps that ran out of their time or QP-work budget and braked (off by default; 0 expected on a quiet machine)"},
      {"deadline_misses_platform", 0, false, "deadline misses the platform caused (off by default; an RT kernel is needed)"},
  };
}

// steal and total ticks of one CPU from /proc/stat; false when unavailable.
bool cpu_ticks(int cpu, double& steal, double& total) {
  std::FILE* f = std::fopen("/proc/stat", "r");
  if (!f) return false;
  char line[512];
  const std::string key = "cpu" + std::to_string(cpu) + " ";
  bool found = false;
  while (std::fgets(line, sizeof line, f)) {
    if (std::strncmp(line, key.c_str(), key.size()) != 0) continue;
    unsigned long long v[8] = {0, 0, 0, 0, 0, 0, 0, 0};
    const int n = std::sscanf(line + key.size(), "%llu %llu %llu %llu %llu %llu %llu %llu", &v[0], &v[1], &v[2], &v[3], &v[4], &v[5], &v[6], &v[7]);
    if (n >= 8) {
      total = 0;
      for (unsigned long long x : v) total += static_cast<double>(x);
      steal = static_cast<double>(v[7]);
      found = true;
    }
    break;
  }
  std::fclose(f);
  return found;
}

int usage(int rc) {
  std::printf(
      "usage: semsafe-conformance [--quick] [--out DIR] [--duration S] [--seed N] [--threshold key=value ...]\n"
      "                           [--stress-cpu N] [--stress-mem MB] [--inject-allocation] [--inject-overrun-us U]\n"
      "                           [--cell FILE] [--step-budget-us B] [--deadline-us D] [--cpu C] [--no-plots]\n"
      "                           [--table4-seconds S] [--python PATH]\n"
      "  --quick            CI mode: 60 s of RT loop unless --duration is given (full mode: 600 s)\n"
      "  --threshold k=v    k one of:");
  for (const Threshold& t : default_thresholds()) std::printf(" %s", t.key.c_str());
  std::printf("\n                     (v a number: pass when the measured value <= v; 'off' disables)\n");
  return rc;
}

std::string plot_script_path() {
  if (const char* env = std::getenv("SEMSAFE_CONFORMANCE_PLOT_SCRIPT")) return env;
  for (const std::string& dir : {std::string(SEMSAFE_CONFORMANCE_SOURCE_DIR), std::string(SEMSAFE_CONFORMANCE_INSTALL_DIR)}) {
    const std::string p = dir + "/plot_certificate.py";
    if (std::filesystem::exists(p)) return p;
  }
  return {};
}

std::string shell_quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) {
    if (c == '\'') out += "'\\''";
    else out += c;
  }
  return out + "'";
}

}  // namespace

int main(int argc, char** argv) {
  RunConfig cfg;
  cfg.thresholds = default_thresholds();
  cfg.cell_path = shipped_models_dir() + "/cells/dual_ur.json";
  for (int i = 0; i < argc; ++i) cfg.command_line += (i ? " " : "") + std::string(argv[i]);
  double duration = -1.0;
  auto num = [&](int& i, double lo, double hi, double& out) {
    if (i + 1 >= argc) return false;
    char* end = nullptr;
    out = std::strtod(argv[++i], &end);
    return end != argv[i] && !*end && std::isfinite(out) && out >= lo && out <= hi;
  };
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    double v = 0.0;
    bool ok = true;
    if (a == "--quick") cfg.quick = true;
    else if (a == "--out" && i + 1 < argc) cfg.out_dir = argv[++i];
    else if (a == "--cell" && i + 1 < argc) cfg.cell_path = argv[++i];
    else if (a == "--python" && i + 1 < argc) cfg.python = argv[++i];
    else if (a == "--duration") ok = num(i, 0.5, 86400, duration);
    else if (a == "--seed") ok = num(i, 0, 1e15, v), cfg.seed = static_cast<std::uint64_t>(v);
    else if (a == "--stress-cpu") ok = num(i, 0, 64, v), cfg.stress_cpu = static_cast<int>(v);
    else if (a == "--stress-mem") ok = num(i, 0, 65536, v), cfg.stress_mem_mb = static_cast<int>(v);
    else if (a == "--inject-allocation") cfg.inject_allocation = true;
    else if (a == "--inject-overrun-us") ok = num(i, 0, 1e6, cfg.inject_overrun_us);
    else if (a == "--step-budget-us") ok = num(i, 1, 1e6, cfg.step_budget_us);
    else if (a == "--deadline-us") ok = num(i, 1, 1e6, cfg.deadline_us);
    else if (a == "--table4-seconds") ok = num(i, 0.1, 600, cfg.table4_seconds);
    else if (a == "--cpu") ok = num(i, 0, 4095, v), cfg.control_cpu = static_cast<int>(v);
    else if (a == "--no-plots") cfg.plots = false;
    else if (a == "--threshold" && i + 1 < argc) {
      ok = parse_threshold(argv[++i], cfg.thresholds);
      if (!ok) std::fprintf(stderr, "semsafe-conformance: bad --threshold '%s'\n", argv[i]);
    } else if (a == "--help" || a == "-h") return usage(0);
    else {
      std::fprintf(stderr, "semsafe-conformance: unknown or incomplete option '%s'\n", a.c_str());
      return usage(2);
    }
    if (!ok) {
      std::fprintf(stderr, "semsafe-conformance: bad value for %s\n", a.c_str());
      return 2;
    }
  }
  cfg.duration_s = duration > 0 ? duration : (cfg.quick ? 60.0 : 600.0);

  try {
    RunResults res;
    {
      const std::time_t t = std::time(nullptr);
      char buf[32];
      std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
      res.started_utc = buf;
    }
    std::filesystem::create_directories(cfg.out_dir);
    res.interposer_active = testing::interposer_active();
    if (!res.interposer_active) throw Error(ErrorCode::kInvalidArgument, "the allocation interposer is not active (sanitizer build?): cannot certify allocations");
    const CellFile cell(cfg.cell_path);

    std::printf("semsafe-conformance %s (%s mode): %.0f s RT loop at %.0f Hz, torque-level Sem-CBF, out: %s\n", SEMSAFE_VERSION_STRING,
                cfg.quick ? "quick" : "full", cfg.duration_s, 1e6 / cfg.period_us, cfg.out_dir.c_str());

    // --- CPUs ---
    const int ncpu = static_cast<int>(sysconf(_SC_NPROCESSORS_ONLN));
    res.control_cpu = cfg.control_cpu >= 0 ? cfg.control_cpu : ncpu - 1;
    for (int c = 0; c < ncpu; ++c)
      if (c != res.control_cpu) res.other_cpus.push_back(c);
    if (res.other_cpus.empty()) res.other_cpus.push_back(res.control_cpu);  // one CPU: everything shares it

    // --- memory locking (before the big allocations, so MCL_FUTURE covers them) ---
    if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0) {
      res.mlock.granted = true;
      res.mlock.detail = "mlockall(MCL_CURRENT|MCL_FUTURE) granted";
    } else {
      res.mlock.detail = "mlockall refused: " + errno_text(errno) + " (needs CAP_IPC_LOCK or a larger RLIMIT_MEMLOCK)";
    }

    // --- Table 4 reproduction (offline: no filter / Geo-CBF / Sem-CBF, torque level) ---
    std::vector<Scenario> table4;
    for (const std::string& name : table4_names()) table4.push_back(table4_scenario(cell.cell(), name, cfg.table4_seconds));
    std::printf("  Table 4 reproduction (%.1f s per run, torque level):\n", cfg.table4_seconds);
    std::printf("    %-20s %-9s %6s %6s %6s %6s | %s\n", "scene", "filter", "C_sem", "C_env", "C_self", "C_lim", "task (final distance)");
    for (const Scenario& sc : table4)
      for (const FilterMode m : {FilterMode::kNone, FilterMode::kGeo, FilterMode::kSem}) {
        Table4Row row{sc.name, m, run_episode(cell, sc, FilterLevel::kTorque, m)};
        std::printf("    %-20s %-9s %6.2f %6.2f %6.2f %6.2f | %s (%.3f m)\n", sc.name.c_str(), mode_name(m), row.stats.pct(3), row.stats.pct(2),
                    row.stats.pct(1), row.stats.pct(0), row.stats.task_completed ? "done" : "not done", row.stats.final_distance_m);
        res.table4.push_back(row);
      }

    // --- preallocate and touch the sample store ---
    const std::size_t capacity = static_cast<std::size_t>(cfg.duration_s * 1e6 / cfg.period_us) + 16;
    res.cycles.reserve(capacity);
    res.episodes.reserve(static_cast<std::size_t>(cfg.duration_s / std::min(cfg.random_episode_s, cfg.table4_seconds)) + 16);
    std::memset(static_cast<void*>(res.cycles.data()), 0, capacity * sizeof(CycleSample));

    Shared sh;
    // --- threads on the other core: semantic side and stressors ---
    std::vector<std::thread> others;
    others.emplace_back(semantic_thread, std::ref(sh), std::cref(cfg), cfg.seed);
    for (int i = 0; i < cfg.stress_cpu; ++i) others.emplace_back(cpu_stressor, std::ref(sh));
    if (cfg.stress_mem_mb > 0) others.emplace_back(mem_stressor, std::ref(sh), cfg.stress_mem_mb);
    for (std::thread& t : others) pin_to(t.native_handle(), res.other_cpus, nullptr);
    pin_to(pthread_self(), res.other_cpus, nullptr);  // the status line too

    double steal0 = 0, total0 = 0;
    const bool have_ticks = cpu_ticks(res.control_cpu, steal0, total0);
    // --- the control thread: pinned, SCHED_FIFO when permitted ---
    std::thread control([&] {
      std::string why;
      res.affinity.granted = pin_to(pthread_self(), {res.control_cpu}, &why);
      res.affinity.detail = res.affinity.granted ? "pinned to CPU " + std::to_string(res.control_cpu) : "pthread_setaffinity_np refused: " + why;
      sched_param sp{};
      sp.sched_priority = cfg.rt_priority;
      const int rc = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
      res.fifo.granted = rc == 0;
      res.fifo.detail = rc == 0 ? "SCHED_FIFO priority " + std::to_string(cfg.rt_priority)
                                : "pthread_setschedparam(SCHED_FIFO, " + std::to_string(cfg.rt_priority) + ") refused: " + errno_text(rc) +
                                      " (needs CAP_SYS_NICE or RLIMIT_RTPRIO); running SCHED_OTHER";
      control_loop(ControlArgs{&cell, &cfg, &res, &sh, &table4});
    });

    // --- status line every 10 s ---
    const auto t_start = std::chrono::steady_clock::now();
    auto last = t_start;
    while (!sh.control_done.load()) {
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      const auto now = std::chrono::steady_clock::now();
      if (now - last >= std::chrono::seconds(10)) {
        last = now;
        const double el = std::chrono::duration<double>(now - t_start).count();
        std::printf("  [%5.0f / %.0f s] cycles %llu, episodes %d, step max %.1f µs, misses step %llu / platform %llu, step allocations %llu, "
                    "C_sem violating steps %llu\n",
                    el, cfg.duration_s, static_cast<unsigned long long>(sh.cycles.load()), sh.episodes.load(), sh.wall_max_us.load(),
                    static_cast<unsigned long long>(sh.misses_step.load()), static_cast<unsigned long long>(sh.misses_platform.load()),
                    static_cast<unsigned long long>(sh.allocations.load()), static_cast<unsigned long long>(sh.sem_violations.load()));
        std::fflush(stdout);
      }
    }
    control.join();
    double steal1 = 0, total1 = 0;
    if (have_ticks && cpu_ticks(res.control_cpu, steal1, total1)) {
      const double hz = static_cast<double>(sysconf(_SC_CLK_TCK));
      res.control_cpu_steal_s = (steal1 - steal0) / hz;
      res.control_cpu_total_s = (total1 - total0) / hz;
    }
    sh.stop.store(true);
    for (std::thread& t : others) t.join();
    res.publications = sh.publications.load();
    res.publication_errors = sh.publication_errors.load();
    res.publish_us_max = sh.publish_us_max.load();
    res.publish_us_mean = res.publications ? sh.publish_us_sum.load() / static_cast<double>(res.publications) : 0.0;
    res.stress_iterations = sh.stress_iterations.load();
    munlockall();

    // --- certificate, plots ---
    write_plot_data(cfg, res);
    bool pass = write_certificate(cfg, res, {}, "plots not run yet");
    std::vector<std::string> plots;
    std::string note;
    if (!cfg.plots) {
      note = "plots disabled (--no-plots)";
    } else {
      const std::string script = plot_script_path();
      if (script.empty()) note = "plot script plot_certificate.py not found";
      else {
        const std::string cmd = shell_quote(cfg.python) + " " + shell_quote(script) + " " + shell_quote(cfg.out_dir);
        const int rc = std::system(cmd.c_str());
        if (rc != 0) note = "plot script failed (exit " + std::to_string(rc) + "): " + cmd;
        else
          for (const char* f : {"latency_histogram.png", "h_over_time.png", "table4.png"})
            if (std::filesystem::exists(cfg.out_dir + "/" + f)) plots.push_back(cfg.out_dir + "/" + f);
        if (rc == 0 && plots.empty()) note = "plot script produced no plots (matplotlib missing?)";
      }
    }
    if (!note.empty()) std::printf("WARNING: %s\n", note.c_str());
    pass = write_certificate(cfg, res, plots, note);
    std::printf("  certificate: %s/certificate.json\n  summary:     %s/certificate.md\n", cfg.out_dir.c_str(), cfg.out_dir.c_str());
    for (const std::string& p : plots) std::printf("  plot:        %s\n", p.c_str());
    std::printf("%s\n", pass ? "PASS: every threshold met" : "FAIL: a threshold was missed (see the certificate)");
    return pass ? 0 : 3;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "semsafe-conformance: error: %s\n", e.what());
    return 1;
  }
}
