#pragma once
// The platform's wake-up lateness, measured next to a node under test: one thread per online CPU,
// pinned to it, in the node's scheduling class (SCHED_FIFO 80 when permitted), running the node's
// absolute-deadline loop (clock_nanosleep on CLOCK_MONOTONIC) with no work, counting the cycles
// that woke more than one period after their deadline. A node whose own loop is sound misses no
// more deadlines by late wake-ups than this peer saw on the CPUs it could have run on; a shared
// or virtualised machine (CI) shows its stalls here as well as in the node.
#include <pthread.h>
#include <sched.h>
#include <time.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <atomic>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <cerrno>
#include <cstdint>
#include <string>
#include <thread>
#include <vector>

#include "pacing.hpp"

namespace semsafe::testing {

class WakeupPeer {
 public:
  explicit WakeupPeer(double period_s = 0.002) : period_ns_(static_cast<std::int64_t>(period_s * 1e9)), per_cpu_(online_cpus()) {
    for (std::size_t c = 0; c < per_cpu_.size(); ++c) threads_.emplace_back([this, c] { loop(static_cast<int>(c)); });
  }
  WakeupPeer(const WakeupPeer&) = delete;
  WakeupPeer& operator=(const WakeupPeer&) = delete;
  ~WakeupPeer() { stop(); }

  void stop() {
    stop_ = true;
    for (std::thread& t : threads_)
      if (t.joinable()) t.join();
  }
  // Late wake-ups summed over the CPUs, cycles of one CPU's loop, and whether every thread got
  // SCHED_FIFO and its CPU (valid after stop()).
  std::uint64_t misses() const {
    std::uint64_t m = 0;
    for (const PerCpu& p : per_cpu_) m += p.misses;
    return m;
  }
  std::uint64_t cycles() const { return per_cpu_.empty() ? 0 : per_cpu_[0].cycles.load(); }
  bool realtime() const {
    for (const PerCpu& p : per_cpu_)
      if (!p.realtime) return false;
    return true;
  }
  std::string describe() const {
    std::string s = "wake-up peer (";
    s += realtime() ? "SCHED_FIFO 80" : "normal scheduling";
    s += "), late wake-ups per CPU:";
    for (const PerCpu& p : per_cpu_) {  // appended piece by piece (GCC 12 -Wrestrict on "x" + to_string)
      s += ' ';
      s += std::to_string(p.misses.load());
      s += '/';
      s += std::to_string(p.cycles.load());
    }
    return s;
  }

 private:
  struct PerCpu {
    std::atomic<std::uint64_t> misses{0}, cycles{0};
    std::atomic<bool> realtime{false};
  };
  static std::size_t online_cpus() {
    const long n = sysconf(_SC_NPROCESSORS_ONLN);
    return static_cast<std::size_t>(n > 0 ? n : 1);
  }
  static std::int64_t now_ns() {
    timespec ts{};
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return static_cast<std::int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
  }
  void loop(int cpu) {
    PerCpu& me = per_cpu_[static_cast<std::size_t>(cpu)];
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(cpu, &set);
    sched_param sp{};
    sp.sched_priority = 80;
    const bool pinned = pthread_setaffinity_np(pthread_self(), sizeof set, &set) == 0;
    me.realtime = pinned && pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) == 0;
    std::int64_t next = now_ns();
    while (!stop_.load(std::memory_order_relaxed)) {
      next += period_ns_;
      timespec ts{};
      ts.tv_sec = static_cast<time_t>(next / 1000000000);
      ts.tv_nsec = static_cast<long>(next % 1000000000);
      while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
      }
      const std::int64_t wake = now_ns();
      if (wake - next > period_ns_) {
        ++me.misses;
        if (wake - next > 10 * period_ns_) next = wake;  // as the node: resynchronise after a long stall
      }
      ++me.cycles;
    }
  }

  std::int64_t period_ns_;
  std::vector<PerCpu> per_cpu_;
  std::vector<std::thread> threads_;
  std::atomic<bool> stop_{false};
};

// The control node's summary `s` against the peer that ran beside it: deadline misses of the
// node's own cycle (its work ran over a period) at most 1 % of the cycles; late wake-ups at most
// 1 % beyond twice what the peer saw on this machine in the same run. Call after peer.stop().
inline void expect_deadline_misses_within(const nlohmann::json& s, const WakeupPeer& peer, const char* tag) {
  const double allowed = 0.01 * s["cycles"].get<double>();
  const double total = s["deadline_misses"].get<double>(), own = s["deadline_misses_overrun"].get<double>(),
               wakeup = s["deadline_misses_wakeup"].get<double>();
  std::printf("[%s] deadline misses %.0f (own cycle %.0f, late wake-ups %.0f); %s\n", tag, total, own, wakeup, peer.describe().c_str());
  EXPECT_EQ(total, own + wakeup);
  SEMSAFE_EXPECT_PACED(EXPECT_LE(own, allowed));
  SEMSAFE_EXPECT_PACED(EXPECT_LE(wakeup, allowed + 2.0 * static_cast<double>(peer.misses())) << peer.describe());
}

}  // namespace semsafe::testing
