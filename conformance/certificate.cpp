// The certificate writer of semsafe-conformance: statistics, thresholds, certificate.json
// (schema "semsafe.certificate/1", documented in README.md), certificate.md and the plot data.
#include <sys/utsname.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "harness.hpp"
#include "semsafe/error.hpp"
#include "semsafe/version.hpp"

namespace semsafe::conformance {

namespace {

using nlohmann::json;

const char* kCat[kNumBarrierCategories] = {"C_lim", "C_self", "C_env", "C_sem"};

struct Quantiles {
  double p50 = 0, p99 = 0, p99_9 = 0, max = 0, mean = 0;
  std::size_t n = 0;
};

// Nearest-rank quantiles.
Quantiles quantiles(std::vector<double> v) {
  Quantiles q;
  q.n = v.size();
  if (v.empty()) return q;
  std::sort(v.begin(), v.end());
  auto at = [&](double p) {
    const double rank = std::ceil(p * static_cast<double>(v.size()));
    const std::size_t i = static_cast<std::size_t>(std::max(1.0, rank)) - 1;
    return v[std::min(i, v.size() - 1)];
  };
  q.p50 = at(0.5);
  q.p99 = at(0.99);
  q.p99_9 = at(0.999);
  q.max = v.back();
  double s = 0;
  for (double x : v) s += x;
  q.mean = s / static_cast<double>(v.size());
  return q;
}

json to_json(const Quantiles& q) {
  return json{{"p50", q.p50}, {"p99", q.p99}, {"p99_9", q.p99_9}, {"max", q.max}, {"mean", q.mean}, {"samples", q.n}};
}

// Logarithmic histogram, 20 bins per decade from 0.1 µs to 1 s; values below go to bin 0.
json histogram(const std::vector<double>& v) {
  const int per_decade = 20, decades = 7;
  const int nb = per_decade * decades;
  std::vector<double> edges(static_cast<std::size_t>(nb + 1));
  for (int i = 0; i <= nb; ++i) edges[static_cast<std::size_t>(i)] = 0.1 * std::pow(10.0, static_cast<double>(i) / per_decade);
  std::vector<std::uint64_t> counts(static_cast<std::size_t>(nb), 0);
  for (double x : v) {
    int b = x <= edges[0] ? 0 : static_cast<int>(std::floor(std::log10(x / 0.1) * per_decade));
    b = std::clamp(b, 0, nb - 1);
    ++counts[static_cast<std::size_t>(b)];
  }
  // trim empty tails
  std::size_t lo = 0, hi = counts.size();
  while (lo < hi && counts[lo] == 0) ++lo;
  while (hi > lo && counts[hi - 1] == 0) --hi;
  json e = json::array(), c = json::array();
  for (std::size_t i = lo; i < hi; ++i) c.push_back(counts[i]);
  for (std::size_t i = lo; i <= hi && i < edges.size(); ++i) e.push_back(edges[i]);
  return json{{"unit", "us"}, {"edges", e}, {"counts", c}, {"binning", "log, 20 bins per decade; bin i = [edges[i], edges[i+1])"}};
}

// The digest as 16 hex digits (a JSON number would lose bits above 2^53 in most readers).
std::string digest_hex(std::uint64_t d) {
  char b[24];
  std::snprintf(b, sizeof b, "%016llx", static_cast<unsigned long long>(d));
  return b;
}

json judge_json(const JudgeStats& j) {
  json viol, silent, minv, worst;
  for (int c = 0; c < kNumBarrierCategories; ++c) {
    const auto ci = static_cast<std::size_t>(c);
    viol[kCat[c]] = j.violating[ci];
    silent[kCat[c]] = j.silent[ci];
    minv[kCat[c]] = std::isfinite(j.min_value[ci]) ? json(j.min_value[ci]) : json(nullptr);
    worst[kCat[c]] = std::string(j.worst[ci].data());
  }
  return json{{"judged", j.judged}, {"steps", j.steps}, {"violating_steps", viol}, {"silent_steps", silent}, {"min_value", minv}, {"worst_constraint", worst}};
}

json stats_json(const EpisodeStats& s) {
  json viol, pct, hmin, worst;
  for (int c = 0; c < kNumBarrierCategories; ++c) {
    worst[kCat[c]] = std::string(s.worst_row[static_cast<std::size_t>(c)].data());
    viol[kCat[c]] = s.violating[static_cast<std::size_t>(c)];
    pct[kCat[c]] = s.pct(c);
    const double h = s.h_min[static_cast<std::size_t>(c)];
    hmin[kCat[c]] = h >= 1e9 ? json(nullptr) : json(h);
  }
  return json{{"steps", s.steps},
              {"judge", judge_json(s.judge)},
              {"violating_steps", viol},
              {"violating_pct", pct},
              {"h_min", hmin},
              {"h_min_row", worst},
              {"outcomes", {{"nominal", s.nominal}, {"modified", s.modified}, {"slack", s.slack}, {"fallback", s.fallback}, {"invalid", s.invalid}}},
              {"stale_steps", s.stale},
              {"qp_iterations_max", s.qp_iterations_max},
              {"qp_iterations_mean", s.steps ? static_cast<double>(s.qp_iterations_sum) / s.steps : 0.0},
              {"slack_max", s.slack_max},
              {"task_completed", s.task_completed},
              {"final_distance_m", s.final_distance_m},
              {"command_digest", digest_hex(s.command_digest)}};
}

std::string read_first_line(const char* path, const char* key) {
  std::ifstream f(path);
  std::string line;
  while (std::getline(f, line))
    if (line.rfind(key, 0) == 0) {
      const auto c = line.find(':');
      if (c == std::string::npos) return {};
      std::string v = line.substr(c + 1);
      while (!v.empty() && v.front() == ' ') v.erase(v.begin());
      return v;
    }
  return {};
}

json platform_json(const RunResults& res) {
  utsname u{};
  uname(&u);
  const std::string version = u.version;
  const std::string flags = read_first_line("/proc/cpuinfo", "flags");
  const bool hypervisor = flags.find(" hypervisor") != std::string::npos;
  std::ifstream rt("/sys/kernel/realtime");
  int rt_flag = 0;
  rt >> rt_flag;
  const bool preempt_rt = rt_flag == 1 || version.find("PREEMPT_RT") != std::string::npos;
  std::string preempt = "none/voluntary";
  if (preempt_rt) preempt = "PREEMPT_RT";
  else if (version.find("PREEMPT_DYNAMIC") != std::string::npos) preempt = "PREEMPT_DYNAMIC";
  else if (version.find("PREEMPT") != std::string::npos) preempt = "PREEMPT";
  json others = json::array();
  for (int c : res.other_cpus) others.push_back(c);
  return json{{"kernel", u.release},
              {"kernel_version", version},
              {"machine", u.machine},
              {"cpu_model", read_first_line("/proc/cpuinfo", "model name")},
              {"cpus_online", sysconf(_SC_NPROCESSORS_ONLN)},
              {"virtualized", hypervisor},
              {"preempt_rt_kernel", preempt_rt},
              {"preemption_model", preempt},
              {"control_cpu", res.control_cpu},
              {"control_cpu_steal_s", res.control_cpu_steal_s < 0 ? json(nullptr) : json(res.control_cpu_steal_s)},
              {"control_cpu_steal_pct", res.control_cpu_total_s > 0 ? json(100.0 * res.control_cpu_steal_s / res.control_cpu_total_s) : json(nullptr)},
              {"other_cpus", others}};
}

json grant_json(const GrantResult& g) { return json{{"granted", g.granted}, {"detail", g.detail}}; }

struct Summary {
  Quantiles wall, cpu, jitter, ready, wall_unpreempted;
  std::uint64_t miss_step = 0, miss_platform = 0, miss_wakeup = 0, miss_preempted = 0, miss_other = 0;
  std::uint64_t allocations = 0, releases = 0, cycles_with_alloc = 0;
  std::uint64_t minflt = 0, majflt = 0, warm_minflt = 0, warm_majflt = 0;
  std::uint64_t nivcsw = 0, nvcsw = 0, preempted_steps = 0;
  std::array<std::uint64_t, kNumBarrierCategories> rt_violating{};
  std::array<double, kNumBarrierCategories> rt_hmin{};
  std::array<std::uint64_t, 4> outcomes{};
  std::uint64_t stale = 0, qp_iter_sum = 0, qp_iter_max = 0, budget_exhaustions = 0;
  std::array<std::uint64_t, kNumBarrierCategories> t4_sem_violating{};
  // the independent judge: RT-loop episodes, the Table 4 Sem-CBF runs, silent steps of every
  // filtered run, and the smallest values of the RT-loop episodes
  std::array<std::uint64_t, kNumBarrierCategories> rt_judge_violating{}, t4_judge_violating{}, judge_silent{};
  std::array<double, kNumBarrierCategories> rt_judge_min{};
  double slack_max = 0.0;
  double jitter_max = 0.0;
  std::vector<double> wall_v, jitter_v;
};

Summary summarize(const RunResults& res) {
  Summary s;
  s.rt_hmin.fill(1e9);
  std::vector<double> cpu, ready, unpre;
  const std::size_t n = res.cycles.size();
  s.wall_v.reserve(n);
  s.jitter_v.reserve(n);
  for (const CycleSample& c : res.cycles) {
    s.wall_v.push_back(c.wall_us);
    cpu.push_back(c.cpu_us);
    s.jitter_v.push_back(std::max(0.0f, c.jitter_us));
    ready.push_back(c.ready_us);
    if (c.nivcsw == 0 && c.nvcsw == 0) unpre.push_back(c.wall_us);
    if (c.miss == CycleSample::kStep) ++s.miss_step;
    else if (c.miss != CycleSample::kNone) {
      ++s.miss_platform;
      if (c.miss == CycleSample::kPlatformWakeup) ++s.miss_wakeup;
      else if (c.miss == CycleSample::kPlatformPreempted) ++s.miss_preempted;
      else ++s.miss_other;
    }
    s.allocations += c.allocations;
    s.releases += c.releases;
    s.cycles_with_alloc += c.allocations > 0;
    if (c.warmup) {
      s.warm_minflt += c.minflt;
      s.warm_majflt += c.majflt;
    } else {
      s.minflt += c.minflt;
      s.majflt += c.majflt;
    }
    s.nivcsw += c.nivcsw;
    s.nvcsw += c.nvcsw;
    s.preempted_steps += c.nivcsw > 0;
    for (std::size_t k = 0; k < kNumBarrierCategories; ++k) {
      if (c.h[k] < 1e9f) s.rt_hmin[k] = std::min(s.rt_hmin[k], static_cast<double>(c.h[k]));
      s.rt_violating[k] += c.h[k] < -kViolationTolerance;
    }
    ++s.outcomes[std::min<std::size_t>(c.outcome, 3)];
    s.stale += c.stale;
    s.budget_exhaustions += c.budget_exhausted;
    s.qp_iter_sum += c.qp_iterations;
    s.qp_iter_max = std::max<std::uint64_t>(s.qp_iter_max, c.qp_iterations);
  }
  s.rt_judge_min.fill(std::numeric_limits<double>::infinity());
  for (const EpisodeRecord& e : res.episodes) {
    s.slack_max = std::max(s.slack_max, e.stats.slack_max);
    for (std::size_t k = 0; k < kNumBarrierCategories; ++k) {
      s.rt_judge_violating[k] += static_cast<std::uint64_t>(e.stats.judge.violating[k]);
      s.judge_silent[k] += static_cast<std::uint64_t>(e.stats.judge.silent[k]);
      s.rt_judge_min[k] = std::min(s.rt_judge_min[k], e.stats.judge.min_value[k]);
    }
  }
  for (const Table4Row& r : res.table4)
    for (std::size_t k = 0; k < kNumBarrierCategories; ++k) {
      if (r.mode == FilterMode::kSem) {
        s.t4_sem_violating[k] += static_cast<std::uint64_t>(r.stats.violating[k]);
        s.t4_judge_violating[k] += static_cast<std::uint64_t>(r.stats.judge.violating[k]);
      }
      s.judge_silent[k] += static_cast<std::uint64_t>(r.stats.judge.silent[k]);
    }
  s.wall = quantiles(s.wall_v);
  s.cpu = quantiles(cpu);
  s.jitter = quantiles(s.jitter_v);
  s.ready = quantiles(ready);
  s.wall_unpreempted = quantiles(unpre);
  return s;
}

double threshold_value(const std::string& key, const Summary& s) {
  if (key == "deadline_misses_step") return static_cast<double>(s.miss_step);
  if (key == "deadline_misses_platform") return static_cast<double>(s.miss_platform);
  if (key == "step_allocations") return static_cast<double>(s.allocations);
  if (key == "compute_p99_9_us") return s.wall.p99_9;
  if (key == "compute_cpu_p99_9_us") return s.cpu.p99_9;
  // violations: the independent judge's (the filter's rows are reported beside, not gated on)
  if (key == "sem_violations") return static_cast<double>(s.rt_judge_violating[3] + s.t4_judge_violating[3]);
  if (key == "env_violations") return static_cast<double>(s.rt_judge_violating[2] + s.t4_judge_violating[2]);
  if (key == "self_violations") return static_cast<double>(s.rt_judge_violating[1] + s.t4_judge_violating[1]);
  if (key == "lim_violations") return static_cast<double>(s.rt_judge_violating[0] + s.t4_judge_violating[0]);
  if (key == "silent_violations") return static_cast<double>(s.judge_silent[0] + s.judge_silent[1] + s.judge_silent[2] + s.judge_silent[3]);
  if (key == "step_page_faults") return static_cast<double>(s.minflt + s.majflt);
  if (key == "fallbacks") return static_cast<double>(s.outcomes[3]);
  if (key == "budget_exhaustions") return static_cast<double>(s.budget_exhaustions);
  return NAN;
}

std::string fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

}  // namespace

bool evaluate_thresholds(RunConfig& cfg, const RunResults& res) {
  const Summary s = summarize(res);
  bool pass = !res.cycles.empty();
  for (Threshold& t : cfg.thresholds) {
    t.value = threshold_value(t.key, s);
    t.pass = !t.enabled || (std::isfinite(t.value) && t.value <= t.limit);
    pass = pass && t.pass;
  }
  return pass;
}

void write_plot_data(const RunConfig& cfg, const RunResults& res) {
  std::ofstream f(cfg.out_dir + "/cycles.csv");
  if (!f) throw Error(ErrorCode::kIo, "cannot write " + cfg.out_dir + "/cycles.csv");
  f << "t_s,episode,jitter_us,wall_us,cpu_us,ready_us,h_lim,h_self,h_env,h_sem,allocations,minflt,majflt,nivcsw,qp_iterations,outcome,miss\n";
  char line[256];
  for (const CycleSample& c : res.cycles) {
    auto h = [&](std::size_t k) { return c.h[k] >= 1e9f ? std::nan("") : static_cast<double>(c.h[k]); };
    std::snprintf(line, sizeof line, "%.4f,%u,%.2f,%.2f,%.2f,%.2f,%.5g,%.5g,%.5g,%.5g,%u,%u,%u,%u,%u,%u,%u\n", c.t_s, c.episode, c.jitter_us, c.wall_us,
                  c.cpu_us, c.ready_us, h(0), h(1), h(2), h(3), c.allocations, c.minflt, c.majflt, c.nivcsw, c.qp_iterations, c.outcome, c.miss);
    f << line;
  }
  if (!f) throw Error(ErrorCode::kIo, "write error on " + cfg.out_dir + "/cycles.csv");
}

bool write_certificate(RunConfig& cfg, const RunResults& res, const std::vector<std::string>& plots, const std::string& plot_note) {
  const bool pass = evaluate_thresholds(cfg, res);
  const Summary s = summarize(res);
  json j;
  j["schema"] = "semsafe.certificate/1";
  j["generated_utc"] = res.started_utc;
  j["tool"] = {{"name", "semsafe-conformance"}, {"semsafe_version", SEMSAFE_VERSION_STRING}, {"command_line", cfg.command_line}};
  j["mode"] = cfg.quick ? "quick" : "full";
  j["duration_s"] = {{"requested", cfg.duration_s}, {"measured", res.measured_s}};
  j["seed"] = cfg.seed;
  j["platform"] = platform_json(res);
  j["realtime"] = {{"affinity", grant_json(res.affinity)}, {"sched_fifo", grant_json(res.fifo)}, {"mlockall", grant_json(res.mlock)},
                   {"all_granted", res.affinity.granted && res.fifo.granted && res.mlock.granted}};
  j["loop"] = {{"period_us", cfg.period_us},
               {"deadline_us", cfg.deadline_us},
               {"step_budget_us", cfg.step_budget_us},
               {"cycles", res.cycles.size()},
               {"episodes", res.episodes.size()},
               {"warmup_cycles_per_episode", cfg.warmup_cycles},
               {"skipped_periods", res.skipped_periods},
               {"sleep", "clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME) on an absolute grid"}};
  j["filter"] = {{"level", "torque"}, {"mode", "Sem-CBF"}, {"cell", cfg.cell_path}, {"arms", 2},
                 {"interface", "C ABI (libsemsafe.so): semsafe_filter_step, scene by semsafe_scene_set_json"}};
  j["semantic_side"] = {{"rate_hz", cfg.semantic_rate_hz},
                        {"publications", res.publications},
                        {"publication_errors", res.publication_errors},
                        {"publish_us", {{"mean", res.publish_us_mean}, {"max", res.publish_us_max}}},
                        {"scene_max_age_s", cfg.scene_max_age_s},
                        {"stale_steps", s.stale},
                        {"handover", "wait-free triple buffer (SceneBuffer; the filter's inside its semsafe_scene_t), one writer and one reader per buffer"}};
  j["stress"] = {{"cpu_threads", cfg.stress_cpu}, {"mem_mb", cfg.stress_mem_mb}, {"iterations", res.stress_iterations}};
  j["injection"] = {{"allocation", cfg.inject_allocation}, {"overrun_us", cfg.inject_overrun_us}, {"every_n_cycles", cfg.inject_every}};

  j["compute_latency_us"] = to_json(s.wall);
  j["compute_latency_unpreempted_us"] = to_json(s.wall_unpreempted);
  j["compute_cpu_us"] = to_json(s.cpu);
  j["wakeup_jitter_us"] = to_json(s.jitter);
  j["command_ready_us"] = to_json(s.ready);
  j["histograms"] = {{"compute_latency_us", histogram(s.wall_v)}, {"wakeup_jitter_us", histogram(s.jitter_v)}};

  j["budget_exhaustions"] = s.budget_exhaustions;  // steps that ran out of their budget and braked (0 on a quiet machine)
  j["deadline_misses_step"] = s.miss_step;
  j["deadline_misses_platform"] = s.miss_platform;
  j["deadline_misses_platform_detail"] = {{"late_wakeup", s.miss_wakeup}, {"preempted_in_step", s.miss_preempted}, {"other", s.miss_other}};
  std::string verdict;
  if (s.miss_step == 0 && s.miss_platform == 0) verdict = "no deadline was missed";
  else if (s.miss_step == 0)
    verdict = "the PLATFORM, not the filter, missed " + std::to_string(s.miss_platform) + " deadline(s): the step stayed within its CPU budget (max " +
              fmt("%.1f", s.cpu.max) + " µs of " + fmt("%.0f", cfg.step_budget_us) + " µs) while wake-ups were late by up to " + fmt("%.1f", s.jitter.max) +
              " µs or the thread was preempted" + (res.fifo.granted ? "" : " (no SCHED_FIFO granted)") +
              (j["platform"]["preempt_rt_kernel"].get<bool>() ? "" : " on a kernel without PREEMPT_RT") +
              (j["platform"]["virtualized"].get<bool>() ? " in a virtual machine" : "");
  else
    verdict = "the FILTER STEP caused " + std::to_string(s.miss_step) + " deadline miss(es) (CPU time over the " + fmt("%.0f", cfg.step_budget_us) +
              " µs budget, max " + fmt("%.1f", s.cpu.max) + " µs); the platform caused " + std::to_string(s.miss_platform);
  j["deadline_verdict"] = verdict;

  // Every step-caused miss with what drove its cost (QP iterations, outcome): on a virtual machine
  // the thread CPU clock also runs while the hypervisor has descheduled the vCPU, so a miss with a
  // typical iteration count deserves a second look (there is no hardware counter here to tell).
  json misses = json::array();
  std::uint64_t typical_iter_misses = 0;
  {
    std::vector<double> it;
    it.reserve(res.cycles.size());
    for (const CycleSample& c : res.cycles) it.push_back(c.qp_iterations);
    const double p99_iter = quantiles(it).p99;
    for (const CycleSample& c : res.cycles) {
      if (c.miss != CycleSample::kStep) continue;
      typical_iter_misses += c.qp_iterations <= p99_iter && c.outcome <= 1;
      if (misses.size() < 100)
        misses.push_back({{"t_s", c.t_s}, {"episode", c.episode}, {"cpu_us", c.cpu_us}, {"wall_us", c.wall_us}, {"qp_iterations", c.qp_iterations},
                          {"outcome", c.outcome}});
    }
    j["deadline_misses_step_list"] = misses;
    j["deadline_misses_step_typical_iterations"] = typical_iter_misses;
  }
  if (s.miss_step > 0 && typical_iter_misses > 0)
    j["deadline_verdict"] = verdict + "; " + std::to_string(typical_iter_misses) +
                            " of the step-caused misses had a typical QP iteration count and a nominal/modified outcome — on a virtual machine the "
                            "thread CPU clock also counts time the hypervisor took (see deadline_misses_step_list)";
  verdict = j["deadline_verdict"].get<std::string>();

  j["step_allocations"] = s.allocations;
  j["step_allocation_detail"] = {{"malloc", res.step_alloc_detail.malloc},   {"calloc", res.step_alloc_detail.calloc},
                                 {"realloc", res.step_alloc_detail.realloc}, {"aligned", res.step_alloc_detail.aligned},
                                 {"operator_new", res.step_alloc_detail.op_new}, {"free", res.step_alloc_detail.free},
                                 {"operator_delete", res.step_alloc_detail.op_delete}, {"cycles_with_allocations", s.cycles_with_alloc},
                                 {"interposer_active", res.interposer_active}};
  j["step_page_faults"] = s.minflt + s.majflt;
  j["step_page_fault_detail"] = {{"minor", s.minflt}, {"major", s.majflt}, {"warmup_minor", s.warm_minflt}, {"warmup_major", s.warm_majflt},
                                 {"source", "getrusage(RUSAGE_THREAD) deltas around the step"}};
  j["step_context_switches"] = {{"involuntary", s.nivcsw}, {"voluntary", s.nvcsw}, {"steps_preempted", s.preempted_steps}};
  j["qp"] = {{"iterations_mean", res.cycles.empty() ? 0.0 : static_cast<double>(s.qp_iter_sum) / static_cast<double>(res.cycles.size())},
             {"iterations_max", s.qp_iter_max}};
  j["outcomes"] = {{"nominal", s.outcomes[0]}, {"modified", s.outcomes[1]}, {"slack", s.outcomes[2]}, {"fallback", s.outcomes[3]}};
  j["slack_max"] = s.slack_max;
  json viol, hmin, jviol, jsilent, jmin;
  for (std::size_t k = 0; k < kNumBarrierCategories; ++k) {
    viol[kCat[k]] = s.rt_violating[k];
    hmin[kCat[k]] = s.rt_hmin[k] >= 1e9 ? json(nullptr) : json(s.rt_hmin[k]);
    jviol[kCat[k]] = s.rt_judge_violating[k];
    jsilent[kCat[k]] = s.judge_silent[k];
    jmin[kCat[k]] = std::isfinite(s.rt_judge_min[k]) ? json(s.rt_judge_min[k]) : json(nullptr);
  }
  j["violations"] = {{"judge",
                      {{"what", "independent judge (judge/): KDL kinematics, FCL distances, rule definitions, on the executed trajectory"},
                       {"violating_steps", jviol},
                       {"silent_steps_all_runs", jsilent},
                       {"min_value", jmin}}},
                     {"filter_rows", {{"what", "the filter's own barrier rows re-evaluated with the full scene and reference rules"}, {"violating_steps", viol}, {"h_min", hmin}}},
                     {"tolerance", kViolationTolerance}};
  json eps = json::array();
  int completed = 0, t4_completed = 0;
  for (const EpisodeRecord& e : res.episodes) {
    json je = stats_json(e.stats);
    je["name"] = e.name;
    je["kind"] = e.kind;
    je["seed"] = e.seed;
    je["description"] = e.description;
    je["t_start_s"] = e.t_start_s;
    je["t_end_s"] = e.t_end_s;
    eps.push_back(je);
    completed += e.stats.task_completed;
    t4_completed += e.stats.task_completed && e.kind == "table4";
  }
  j["episodes"] = eps;
  j["tasks_completed"] = completed;
  json t4 = json::array();
  for (const Table4Row& r : res.table4) {
    json jr = stats_json(r.stats);
    jr["scene"] = r.scene;
    jr["filter"] = mode_name(r.mode);
    jr["level"] = "torque";
    t4.push_back(jr);
  }
  j["table4"] = {{"seconds_per_run", cfg.table4_seconds}, {"rows", t4}};
  json th = json::array();
  for (const Threshold& t : cfg.thresholds)
    th.push_back({{"key", t.key}, {"limit", t.limit}, {"enabled", t.enabled}, {"value", std::isfinite(t.value) ? json(t.value) : json(nullptr)},
                  {"pass", t.pass}, {"description", t.description}});
  j["thresholds"] = th;
  j["pass"] = pass;
  json pl = json::array();
  for (const std::string& p : plots) pl.push_back(p);
  j["files"] = {{"certificate_md", cfg.out_dir + "/certificate.md"}, {"cycles_csv", cfg.out_dir + "/cycles.csv"}, {"plots", pl}, {"plots_note", plot_note}};
  {
    std::ofstream f(cfg.out_dir + "/certificate.json");
    f << j.dump(2) << '\n';
    if (!f) throw Error(ErrorCode::kIo, "cannot write " + cfg.out_dir + "/certificate.json");
  }

  // --- Markdown ---
  std::ostringstream md;
  md << "# semsafe conformance certificate\n\n";
  md << "**" << (pass ? "PASS" : "FAIL") << "** — schema `semsafe.certificate/1`, semsafe " << SEMSAFE_VERSION_STRING << ", " << res.started_utc << ", "
     << (cfg.quick ? "quick" : "full") << " mode, " << fmt("%.1f", res.measured_s) << " s, " << res.cycles.size() << " cycles at "
     << fmt("%.0f", 1e6 / cfg.period_us) << " Hz, " << res.episodes.size() << " episodes (torque-level Sem-CBF, dual arm).\n\n";
  md << "`" << cfg.command_line << "`\n\n## Platform\n\n";
  const json& p = j["platform"];
  md << "- kernel " << p["kernel"].get<std::string>() << " (" << p["preemption_model"].get<std::string>() << "), "
     << (p["virtualized"].get<bool>() ? "virtual machine" : "bare metal or undetected hypervisor") << "\n";
  md << "- CPU " << p["cpu_model"].get<std::string>() << ", " << p["cpus_online"].get<long>() << " online; control thread on CPU " << res.control_cpu
     << ", semantic thread and stressors on the others\n";
  if (res.control_cpu_total_s > 0)
    md << "- hypervisor steal time reported for the control CPU during the loop: " << fmt("%.2f", res.control_cpu_steal_s) << " s ("
       << fmt("%.1f", 100.0 * res.control_cpu_steal_s / res.control_cpu_total_s) << " %"
       << (res.control_cpu_steal_s > 0 ? ")" : "; a hypervisor that does not account steal time reports 0)") << "\n";
  md << "- affinity: " << res.affinity.detail << "\n- scheduling: " << res.fifo.detail << "\n- memory: " << res.mlock.detail << "\n\n";
  md << "## Deadlines\n\n" << verdict << ".\n\n";
  md << "| | step-caused | platform-caused (late wake-up / preempted / other) | skipped periods |\n|---|---|---|---|\n";
  md << "| deadline misses | " << s.miss_step << " | " << s.miss_platform << " (" << s.miss_wakeup << " / " << s.miss_preempted << " / " << s.miss_other
     << ") | " << res.skipped_periods << " |\n\n";
  md << "Deadline: command ready within " << fmt("%.0f", cfg.deadline_us) << " µs of the release; step budget " << fmt("%.0f", cfg.step_budget_us)
     << " µs of thread CPU time.\n\n";
  md << "| µs | p50 | p99 | p99.9 | max |\n|---|---|---|---|---|\n";
  auto row = [&](const char* name, const Quantiles& q) {
    md << "| " << name << " | " << fmt("%.1f", q.p50) << " | " << fmt("%.1f", q.p99) << " | " << fmt("%.1f", q.p99_9) << " | " << fmt("%.1f", q.max)
       << " |\n";
  };
  row("compute latency (wall)", s.wall);
  row("compute latency, steps without a context switch", s.wall_unpreempted);
  row("compute CPU time", s.cpu);
  row("wake-up jitter", s.jitter);
  row("release → command ready", s.ready);
  md << "\n## Inside the step\n\n- heap allocation calls: " << s.allocations << " (frees: " << s.releases << ")\n- page faults after warm-up: "
     << s.minflt + s.majflt << " (minor " << s.minflt << ", major " << s.majflt << "); during the first " << cfg.warmup_cycles
     << " cycles of each episode: " << s.warm_minflt + s.warm_majflt << "\n- context switches: " << s.nivcsw << " involuntary, " << s.nvcsw
     << " voluntary\n- QP iterations: mean " << fmt("%.2f", j["qp"]["iterations_mean"].get<double>()) << ", max " << s.qp_iter_max
     << "\n- outcomes: nominal " << s.outcomes[0] << ", modified " << s.outcomes[1] << ", slack " << s.outcomes[2] << " (max slack "
     << fmt("%.3g", s.slack_max) << "), fallback " << s.outcomes[3] << "\n- semantic side: " << res.publications << " scene+rule publications at "
     << fmt("%.0f", cfg.semantic_rate_hz) << " Hz (mean " << fmt("%.0f", res.publish_us_mean) << " µs, max " << fmt("%.0f", res.publish_us_max)
     << " µs), " << res.publication_errors << " rejected, " << s.stale << " stale steps\n\n";
  md << "## Constraint violations under Sem-CBF (RT loop)\n\nThe judge is independent of the filter (judge/: KDL kinematics, FCL "
        "distances, the rule definitions) and judges the executed trajectory; silent steps are violations the filter neither "
        "reported nor flagged (all filtered runs, Table 4 included). The filter's own rows are shown beside.\n\n"
        "| | C_sem | C_env | C_self | C_lim |\n|---|---|---|---|---|\n| judge: violating steps |";
  for (int k = 3; k >= 0; --k) md << ' ' << s.rt_judge_violating[static_cast<std::size_t>(k)] << " |";
  md << "\n| judge: silent steps |";
  for (int k = 3; k >= 0; --k) md << ' ' << s.judge_silent[static_cast<std::size_t>(k)] << " |";
  md << "\n| judge: min value |";
  for (int k = 3; k >= 0; --k) md << ' ' << fmt("%.4f", std::isfinite(s.rt_judge_min[static_cast<std::size_t>(k)]) ? s.rt_judge_min[static_cast<std::size_t>(k)] : NAN) << " |";
  md << "\n| filter's rows: violating steps |";
  for (int k = 3; k >= 0; --k) md << ' ' << s.rt_violating[static_cast<std::size_t>(k)] << " |";
  md << "\n| filter's rows: min h |";
  for (int k = 3; k >= 0; --k) md << ' ' << fmt("%.4f", s.rt_hmin[static_cast<std::size_t>(k)]) << " |";
  md << "\n\nEpisodes: " << res.episodes.size() << ", tasks completed: " << completed << " (Table 4 episodes " << t4_completed << ").\n\n";
  md << "| episode | steps | C_sem % | C_env % | C_self % | C_lim % | silent | acted % | fallback | task | final dist [m] | worst C_sem row (min h) |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const EpisodeRecord& e : res.episodes) {
    const EpisodeStats& es = e.stats;
    const JudgeStats& ej = es.judge;
    md << "| " << e.name << " | " << es.steps << " | " << fmt("%.2f", ej.pct(3)) << " (" << fmt("%.2f", es.pct(3)) << ") | " << fmt("%.2f", ej.pct(2)) << " ("
       << fmt("%.2f", es.pct(2)) << ") | " << fmt("%.2f", ej.pct(1)) << " (" << fmt("%.2f", es.pct(1)) << ") | " << fmt("%.2f", ej.pct(0)) << " ("
       << fmt("%.2f", es.pct(0)) << ") | " << ej.silent_total() << " | " << fmt("%.1f", es.steps ? 100.0 * (es.modified + es.slack + es.fallback) / es.steps : 0.0) << " | " << es.fallback
       << " | " << (es.task_completed ? "done" : "not done") << " | " << fmt("%.3f", es.final_distance_m) << " | " << es.worst_row[3].data() << " ("
       << fmt("%.4f", es.h_min[3]) << ") |\n";
  }
  md << "\n(Episode percentages: the judge's, the filter's rows' in parentheses.)\n";
  md << "\n## Table 4 reproduction (torque level, " << fmt("%.1f", cfg.table4_seconds)
     << " s per run, % of time steps violating: the judge's, the filter's rows' in parentheses)\n\n";
  md << "| scene | filter | C_sem | C_env | C_self | C_lim | silent | task | final dist [m] |\n|---|---|---|---|---|---|---|---|---|\n";
  for (const Table4Row& r : res.table4)
    md << "| " << r.scene << " | " << mode_name(r.mode) << " | " << fmt("%.2f", r.stats.judge.pct(3)) << " (" << fmt("%.2f", r.stats.pct(3)) << ") | "
       << fmt("%.2f", r.stats.judge.pct(2)) << " (" << fmt("%.2f", r.stats.pct(2)) << ") | " << fmt("%.2f", r.stats.judge.pct(1)) << " ("
       << fmt("%.2f", r.stats.pct(1)) << ") | " << fmt("%.2f", r.stats.judge.pct(0)) << " (" << fmt("%.2f", r.stats.pct(0)) << ") | "
       << r.stats.judge.silent_total() << " | " << (r.stats.task_completed ? "done" : "not done") << " | "
       << fmt("%.3f", r.stats.final_distance_m) << " |\n";
  md << "\n## Thresholds\n\n| key | value | limit | result |\n|---|---|---|---|\n";
  for (const Threshold& t : cfg.thresholds)
    md << "| " << t.key << " | " << fmt("%.6g", t.value) << " | " << (t.enabled ? "≤ " + fmt("%.6g", t.limit) : std::string("off")) << " | "
       << (!t.enabled ? "not checked" : t.pass ? "pass" : "**FAIL**") << " |\n";
  md << "\n## Plots\n\n";
  if (plots.empty()) md << "None: " << plot_note << "\n";
  for (const std::string& pth : plots) {
    const std::string base = pth.substr(pth.find_last_of('/') + 1);
    md << "![" << base << "](" << base << ")\n";
  }
  std::ofstream f(cfg.out_dir + "/certificate.md");
  f << md.str();
  if (!f) throw Error(ErrorCode::kIo, "cannot write " + cfg.out_dir + "/certificate.md");
  return pass;
}

}  // namespace semsafe::conformance
