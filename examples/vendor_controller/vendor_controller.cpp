// vendor_controller.cpp — how a robot vendor's controller embeds semsafe through the C ABI.
//
// A 500 Hz loop: read state → semsafe_filter_step → write command, here with the semsafe
// simulator standing in for the robot interface. Set-up (loading, creating) happens before the
// loop; inside it only real-time-safe calls are made (semsafe.h marks them [rt]: no allocation,
// no lock, no I/O). The loop runs on its own thread with SCHED_FIFO and mlockall when permitted,
// falling back cleanly (and saying so) when not, and sleeps to absolute deadlines.
//
//   vendor_controller <cell.json> [steps=1500] [--no-sleep]
//
// Output: the scheduling obtained, per-step filter latency (p50 / p99 / max, measured here with
// CLOCK_MONOTONIC around semsafe_filter_step), deadline misses, min h per category.
#include <semsafe.h>
#include <sched.h>
#include <sys/mman.h>
#include <time.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <thread>
#include <vector>

namespace {

constexpr long kPeriodNs = 2'000'000;  // 500 Hz

double now_s() {
  timespec t{};
  clock_gettime(CLOCK_MONOTONIC, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

void add_ns(timespec& t, long ns) {
  t.tv_nsec += ns;
  while (t.tv_nsec >= 1'000'000'000) {
    t.tv_nsec -= 1'000'000'000;
    ++t.tv_sec;
  }
}

// RAII owners of the C handles.
struct Cell { semsafe_cell_t* p = nullptr; ~Cell() { semsafe_cell_destroy(p); } };
struct Filter { semsafe_filter_t* p = nullptr; ~Filter() { semsafe_filter_destroy(p); } };
struct Sim { semsafe_sim_t* p = nullptr; ~Sim() { semsafe_sim_destroy(p); } };

struct LoopResult {
  std::vector<double> latency_s;  // preallocated before the loop
  int misses = 0, rejected = 0, steps = 0;
  std::array<double, SEMSAFE_CATEGORY_COUNT> min_h{};
  const char* sched = "SCHED_OTHER";
};

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s <cell.json> [steps] [--no-sleep]\n", argv[0]);
    return 2;
  }
  const int steps = argc > 2 ? std::atoi(argv[2]) : 1500;
  const bool sleep = !(argc > 3 && std::strcmp(argv[3], "--no-sleep") == 0);
  if (semsafe_version() / 100 != SEMSAFE_VERSION_NUMBER / 100 || semsafe_abi_version() != SEMSAFE_ABI_VERSION) {
    std::fprintf(stderr, "semsafe library %s does not match the header (%d)\n", semsafe_version_string(), SEMSAFE_VERSION_NUMBER);
    return 1;
  }
  char err[512];
  Cell cell;
  if (semsafe_status_t st = semsafe_cell_load_file(argv[1], &cell.p, err, sizeof err); st != SEMSAFE_OK) {
    std::fprintf(stderr, "%s: %s\n", semsafe_status_string(st), err);
    return 1;
  }
  size_t n = 0, arms = 0;
  semsafe_cell_dof(cell.p, &n);
  semsafe_cell_arm_count(cell.p, &arms);

  // --- set-up: everything that allocates happens here ---
  semsafe_filter_settings_t settings;
  semsafe_filter_settings_default(&settings);
  settings.margin_self_m = 0.03;
  const double laptop[24] = {0.40, 0.25, 0.00, 0.70, 0.25, 0.00, 0.40, 0.45, 0.00, 0.70, 0.45, 0.00,
                             0.40, 0.25, 0.03, 0.70, 0.25, 0.03, 0.40, 0.45, 0.03, 0.70, 0.45, 0.03};
  semsafe_obstacle_t obstacle{laptop, 8, "laptop"};
  semsafe_moving_sphere_t person{{0.6, -0.8, 0.5}, 0.15, {0.0, 0.05, 0.0}, "person_hand"};
  semsafe_environment_t env;
  semsafe_environment_default(&env);
  env.obstacles = &obstacle;
  env.obstacle_count = 1;
  env.moving = &person;
  env.moving_count = 1;
  Filter filter;
  if (semsafe_status_t st = semsafe_filter_create(cell.p, SEMSAFE_LEVEL_TORQUE, &settings, &env, &filter.p, err, sizeof err);
      st != SEMSAFE_OK) {
    std::fprintf(stderr, "filter: %s: %s\n", semsafe_status_string(st), err);
    return 1;
  }
  Sim sim;
  if (semsafe_status_t st = semsafe_sim_create(cell.p, nullptr, &sim.p, err, sizeof err); st != SEMSAFE_OK) {
    std::fprintf(stderr, "simulator: %s: %s\n", semsafe_status_string(st), err);
    return 1;
  }
  std::vector<double> q(n, 0.0), qd(n, 0.0), command(n, 0.0);
  const double home[6] = {0.0, -1.6, 1.6, -1.6, -1.6, 0.0};
  for (size_t i = 0; i < n; ++i) q[i] = home[i % 6];
  semsafe_sim_set_state(sim.p, q.data(), qd.data(), n);
  // The vendor's own motion: each TCP to a point near the middle of the cell (the arms meet there).
  std::vector<semsafe_task_target_t> targets(arms);
  for (size_t a = 0; a < arms; ++a) {
    double p[3], R[9];
    semsafe_sim_tcp_pose(sim.p, a, p, R);
    const double goal[3] = {0.6, a == 0 ? 0.05 : -0.05, 0.35};
    semsafe_task_target_set(&targets[a], goal, R);
  }
  semsafe_nominal_t nominal;
  semsafe_nominal_default(&nominal);
  nominal.targets = targets.data();
  nominal.target_count = arms;

  LoopResult res;
  res.latency_s.reserve(static_cast<size_t>(steps));
  res.min_h.fill(INFINITY);
  const bool locked = mlockall(MCL_CURRENT | MCL_FUTURE) == 0;

  // --- the control loop, on its own thread ---
  std::thread loop([&] {
    sched_param sp{};
    sp.sched_priority = 80;
    if (sched_setscheduler(0, SCHED_FIFO, &sp) == 0) res.sched = "SCHED_FIFO 80";
    semsafe_diagnostics_t diag;
    diag.struct_size = sizeof diag;
    timespec next{};
    clock_gettime(CLOCK_MONOTONIC, &next);
    for (int k = 0; k < steps; ++k) {
      semsafe_sim_get_state(sim.p, q.data(), qd.data(), n);             // read state (RTDE in a real cell)
      const double t0 = now_s();
      const semsafe_status_t st = semsafe_filter_step(filter.p, q.data(), qd.data(), n, &nominal, command.data(), n);
      res.latency_s.push_back(now_s() - t0);                            // reserved: no allocation
      if (st != SEMSAFE_OK) ++res.rejected;                             // command = the braking command
      semsafe_filter_get_diagnostics(filter.p, &diag);
      for (int c = 0; c < SEMSAFE_CATEGORY_COUNT; ++c) res.min_h[static_cast<size_t>(c)] = std::min(res.min_h[static_cast<size_t>(c)], diag.h_min[c]);
      semsafe_sim_set_command(sim.p, command.data(), n);                // write command
      semsafe_sim_step(sim.p, 0.0);                                     // (the robot moves)
      ++res.steps;
      add_ns(next, kPeriodNs);
      if (sleep) {
        timespec t{};
        clock_gettime(CLOCK_MONOTONIC, &t);
        if (t.tv_sec > next.tv_sec || (t.tv_sec == next.tv_sec && t.tv_nsec > next.tv_nsec)) ++res.misses;
        clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, nullptr);
      }
    }
  });
  loop.join();

  std::vector<double> lat = res.latency_s;
  std::sort(lat.begin(), lat.end());
  auto pct = [&](double p) { return lat.empty() ? 0.0 : 1e6 * lat[std::min(lat.size() - 1, static_cast<size_t>(p * static_cast<double>(lat.size())))]; };
  std::printf("semsafe %s: %d steps, %s, memory %s\n", semsafe_version_string(), res.steps, res.sched,
              locked ? "locked (mlockall)" : "not locked (mlockall not permitted)");
  std::printf("filter step latency: p50 %.0f us, p99 %.0f us, max %.0f us; deadline misses %d%s; rejected %d\n", pct(0.5),
              pct(0.99), lat.empty() ? 0.0 : 1e6 * lat.back(), res.misses, sleep ? "" : " (not sleeping)", res.rejected);
  std::printf("min h: C_lim %.4f  C_self %.4f  C_env %.4f\n", res.min_h[0], res.min_h[1], res.min_h[2]);
  const bool ok = res.rejected == 0 && res.min_h[0] >= -1e-6 && res.min_h[1] >= -1e-6 && res.min_h[2] >= -1e-6;
  return ok ? 0 : 1;
}
