// The control node: 500 Hz filter loop, DDS thread, plant supervisor (control.hpp).
#include "semsafe/dds/control.hpp"

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <time.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <sstream>
#include <thread>

#include "semsafe/dds/convert.hpp"
#include "semsafe/error.hpp"
#include "semsafe/util/triple_buffer.hpp"

namespace semsafe::dds {

namespace {

constexpr int kMaxJ = semsafe_msg_MAX_JOINTS;
constexpr int kMaxA = semantics::kMaxArms;
constexpr double kInf = std::numeric_limits<double>::infinity();

std::int64_t mono_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

timespec to_timespec(std::int64_t ns) noexcept {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(ns / 1000000000LL);
  ts.tv_nsec = static_cast<long>(ns % 1000000000LL);
  return ts;
}

// The latest nominal command of every arm plus when it arrived (steady seconds).
struct CommandSet {
  std::array<ArmCommand, kMaxA> arm{};
  std::array<double, kMaxA> received_s{};
};

// What the control thread leaves for the DDS thread each cycle (fixed size, no allocation).
struct Snapshot {
  std::uint64_t cycle = 0;
  int num_arms = 0;
  std::array<int, kMaxA> dof{};
  std::array<std::array<double, kMaxJ>, kMaxA> q{}, qd{}, cmd{};
  std::array<bool, kMaxA> connected{};
  std::uint8_t step_status = 0, outcome = 0;
  bool stale = true;
  std::uint64_t scene_sequence = 0;
  std::array<double, 4> h_window{}, h_total{};
  int rows = 0, active_rows = 0, semantic_rows = 0;
  double step_window_max_us = 0.0;
  double period_mean_us = 0.0, period_max_us = 0.0;
  std::uint64_t deadline_misses = 0, stale_cycles = 0, safe_stops = 0;
  std::array<std::uint64_t, 4> outcomes{};
  bool protective_stop = false;
  std::uint64_t protective_stops = 0, protective_stop_resets = 0;
};

}  // namespace

std::string ControlSummary::to_json() const {
  std::ostringstream s;
  s.precision(6);
  s << "{\"cycles\": " << cycles << ", \"period_mean_us\": " << period_mean_us << ", \"period_min_us\": " << period_min_us
    << ", \"period_max_us\": " << period_max_us << ", \"step_mean_us\": " << step_mean_us << ", \"step_max_us\": " << step_max_us
    << ", \"deadline_misses\": " << deadline_misses << ", \"deadline_misses_overrun\": " << deadline_misses_overrun
    << ", \"deadline_misses_wakeup\": " << deadline_misses_wakeup << ", \"scenes_received\": " << scenes_received
    << ", \"scenes_rejected\": " << scenes_rejected << ", \"commands_received\": " << commands_received
    << ", \"commands_rejected\": " << commands_rejected << ", \"stale_cycles\": " << stale_cycles << ", \"fresh_cycles\": " << fresh_cycles
    << ", \"liveliness_lost\": " << liveliness_lost << ", \"deadline_missed_events\": " << deadline_missed_events
    << ", \"sem_violation_cycles\": " << sem_violation_cycles << ", \"h_sem_min_fresh\": "
    << (std::isfinite(h_sem_min_fresh) ? h_sem_min_fresh : 1e9) << ", \"outcomes\": [" << outcome_counts[0] << ", " << outcome_counts[1]
    << ", " << outcome_counts[2] << ", " << outcome_counts[3] << "], \"invalid_steps\": " << invalid_steps
    << ", \"link_down_cycles\": " << link_down_cycles << ", \"safe_stops\": " << safe_stops << ", \"protective_stops\": " << protective_stops
    << ", \"protective_stop_resets\": " << protective_stop_resets << ", \"reconnects\": [";
  for (std::size_t i = 0; i < reconnects.size(); ++i) s << (i ? ", " : "") << reconnects[i];
  s << "], \"rejected_packets\": [";
  for (std::size_t i = 0; i < rejected_packets.size(); ++i) s << (i ? ", " : "") << rejected_packets[i];
  s << "], \"realtime\": " << (realtime_granted ? "true" : "false") << ", \"realtime_note\": \"" << realtime_note << "\"}";
  return s.str();
}

struct ControlNode::Impl {
  const Cell& cell;
  std::vector<std::unique_ptr<ArmPlant>> plants;
  ControlOptions opt;
  int narms;
  double period_s;
  semantics::SceneLimits scene_limits;
  semantics::RuleContext rule_context;
  semantics::SceneBuffer scenes;
  CellFilter filter;
  semantics::TripleBuffer<CommandSet> commands;
  semantics::TripleBuffer<Snapshot> snapshots;
  Participant participant;
  dds_entity_t scene_reader = 0, command_reader = 0, joint_writer = 0, status_writer = 0;

  std::atomic<bool> done{false};
  std::atomic<std::uint64_t> scenes_received{0}, scenes_rejected{0}, commands_received{0}, commands_rejected{0};
  std::atomic<std::uint64_t> liveliness_lost{0}, deadline_missed_events{0};
  std::vector<std::atomic<std::uint64_t>> reconnects;
  ControlSummary rt;  // control thread's totals (read after join)
  std::string last_rejection;
  std::string mlock_error;

  Impl(const Cell& c, std::vector<std::unique_ptr<ArmPlant>> p, ControlOptions o)
      : cell(c),
        plants(std::move(p)),
        opt(std::move(o)),
        narms(static_cast<int>(c.robots.size())),
        period_s(1.0 / opt.rate_hz),
        scene_limits(semantics::SceneLimits::for_cell(c)),
        rule_context(semantics::RuleContext::for_cell(c)),
        scenes(semantics::SceneCapacity{}, opt.scene_max_age_s),
        filter(c, opt.level, make_settings(opt), opt.environment),
        participant(opt.domain_id, opt.dds_config.empty() ? default_loopback_config() : opt.dds_config, opt.qos),
        reconnects(static_cast<std::size_t>(c.robots.size())) {
    if (!(opt.rate_hz > 0 && opt.rate_hz <= 2000)) throw Error(ErrorCode::kInvalidArgument, "control rate must be in (0, 2000] Hz");
    if (static_cast<int>(plants.size()) != narms) throw Error(ErrorCode::kSizeMismatch, "one plant per robot of the cell is needed");
    if (narms > kMaxA) throw Error(ErrorCode::kCapacity, "more than 8 arms");
    for (int a = 0; a < narms; ++a) {
      if (!plants[static_cast<std::size_t>(a)]) throw Error(ErrorCode::kInvalidArgument, "null plant");
      if (plants[static_cast<std::size_t>(a)]->dof() != c.robots[static_cast<std::size_t>(a)].model.dof() || c.robots[static_cast<std::size_t>(a)].model.dof() > kMaxJ)
        throw Error(ErrorCode::kSizeMismatch, "plant " + std::to_string(a) + " has the wrong number of joints");
    }
    filter.attach_scene(&scenes, opt.stale_policy);
    scene_reader = participant.create_reader(Topic::kScene);
    command_reader = participant.create_reader(Topic::kCommand);
    joint_writer = participant.create_writer(Topic::kJointState);
    status_writer = participant.create_writer(Topic::kStatus);
    dds_set_status_mask(scene_reader, DDS_LIVELINESS_CHANGED_STATUS | DDS_REQUESTED_DEADLINE_MISSED_STATUS | DDS_DATA_AVAILABLE_STATUS);
  }

  static FilterSettings make_settings(const ControlOptions& o) {
    FilterSettings s;
    s.period_s = 1.0 / o.rate_hz;
    return s;
  }

  // ---------------- control thread ----------------
  void control_loop(const std::atomic<bool>& stop) {
    const int n = filter.dof();
    Eigen::VectorXd q = Eigen::VectorXd::Zero(n), qd = Eigen::VectorXd::Zero(n), cmd = Eigen::VectorXd::Zero(n);
    Nominal nominal;
    nominal.targets.resize(static_cast<std::size_t>(narms));
    std::array<bool, kMaxA> ok{};
    bool all_ok_before = true, latched_before = false;
    std::uint64_t reset_seen = 0;  // the largest protective-stop reset serial seen in a command
    const std::int64_t period_ns = static_cast<std::int64_t>(std::llround(period_s * 1e9));
    const std::int64_t start_ns = mono_ns();
    const std::int64_t end_ns = opt.run_seconds > 0 ? start_ns + static_cast<std::int64_t>(opt.run_seconds * 1e9) : std::numeric_limits<std::int64_t>::max();
    std::int64_t next = start_ns, prev_wake = 0, prev_work_ns = 0;
    double period_sum = 0.0, step_sum = 0.0;
    std::uint64_t period_count = 0;
    rt.period_min_us = kInf;
    rt.h_sem_min_fresh = kInf;
    Snapshot local;
    local.num_arms = narms;
    local.h_total.fill(kInf);
    local.h_window.fill(kInf);
    const int window = std::max(1, static_cast<int>(opt.rate_hz / std::max(1.0, opt.status_rate_hz)));
    int in_window = 0;
    std::array<double, 4> hwin;
    hwin.fill(kInf);
    double step_win = 0.0;
    for (int a = 0; a < narms; ++a) local.dof[static_cast<std::size_t>(a)] = plants[static_cast<std::size_t>(a)]->dof();

    if (opt.on_control_thread_start) opt.on_control_thread_start();
    while (!stop.load(std::memory_order_relaxed)) {
      next += period_ns;
      const timespec ts = to_timespec(next);
      while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
      }
      const std::int64_t wake = mono_ns();
      if (wake >= end_ns) break;
      if (wake - next > period_ns) {
        ++rt.deadline_misses;
        // the node's own: the previous cycle's work alone took longer than a period; else the
        // platform's (a late wake-up, or catching up after one)
        if (prev_work_ns > period_ns) ++rt.deadline_misses_overrun;
        else ++rt.deadline_misses_wakeup;
        if (wake - next > 10 * period_ns) next = wake;  // resynchronise after a long stall instead of bursting
      }
      if (prev_wake != 0) {
        const double p_us = 1e-3 * static_cast<double>(wake - prev_wake);
        period_sum += p_us;
        ++period_count;
        rt.period_max_us = std::max(rt.period_max_us, p_us);
        rt.period_min_us = std::min(rt.period_min_us, p_us);
      }
      prev_wake = wake;
      ++rt.cycles;

      // read every arm
      bool all_ok = true;
      for (int a = 0; a < narms; ++a) {
        ArmPlant& p = *plants[static_cast<std::size_t>(a)];
        ok[static_cast<std::size_t>(a)] = p.connected() && p.read(filter.layout().arm(q, a), filter.layout().arm(qd, a));
        all_ok = all_ok && ok[static_cast<std::size_t>(a)];
      }

      if (all_ok) {
        // the latest nominal commands
        commands.acquire();
        const double now_s = semantics::steady_now_s();
        if (commands.has_value()) {
          const CommandSet& cs = commands.reader_slot();
          for (int a = 0; a < narms; ++a) {
            const ArmCommand& c = cs.arm[static_cast<std::size_t>(a)];
            TaskTarget& t = nominal.targets[static_cast<std::size_t>(a)];
            t.active = c.serial != 0 && c.active && c.num_waypoints > 0;
            if (t.active) {
              const Iso3 T = c.target_at(now_s - cs.received_s[static_cast<std::size_t>(a)]);
              t.position = T.translation();
              t.rotation = T.linear();
            }
          }
          // an explicit reset request (a serial not seen before) clears a latched protective stop
          std::uint64_t req = 0;
          for (int a = 0; a < narms; ++a) req = std::max(req, cs.arm[static_cast<std::size_t>(a)].reset_serial);
          if (req > reset_seen) {
            reset_seen = req;
            if (filter.protective_stop()) {
              filter.reset_protective_stop();
              ++rt.protective_stop_resets;
            }
          }
        }
        const std::int64_t t0 = mono_ns();
        const StepStatus st = filter.step(q, qd, nominal, cmd);
        const double step_us = 1e-3 * static_cast<double>(mono_ns() - t0);
        step_sum += step_us;
        rt.step_max_us = std::max(rt.step_max_us, step_us);
        step_win = std::max(step_win, step_us);
        for (int a = 0; a < narms; ++a) plants[static_cast<std::size_t>(a)]->write(filter.layout().arm(cmd, a));
        const Diagnostics& dg = filter.diagnostics();
        if (st != StepStatus::kOk) ++rt.invalid_steps;
        ++rt.outcome_counts[static_cast<int>(dg.outcome) & 3];
        for (int k = 0; k < 4; ++k) {
          hwin[static_cast<std::size_t>(k)] = std::min(hwin[static_cast<std::size_t>(k)], dg.h_min[static_cast<std::size_t>(k)]);
          local.h_total[static_cast<std::size_t>(k)] = std::min(local.h_total[static_cast<std::size_t>(k)], dg.h_min[static_cast<std::size_t>(k)]);
        }
        if (dg.scene_stale) {
          ++rt.stale_cycles;
        } else if (dg.scene_sequence != 0) {
          ++rt.fresh_cycles;
          const double h = dg.h_min[static_cast<std::size_t>(BarrierCategory::kSemantic)];
          rt.h_sem_min_fresh = std::min(rt.h_sem_min_fresh, h);
          if (h < -1e-4) ++rt.sem_violation_cycles;
        }
        local.step_status = static_cast<std::uint8_t>(st);
        local.outcome = static_cast<std::uint8_t>(dg.outcome);
        local.stale = dg.scene_stale;
        local.scene_sequence = dg.scene_sequence;
        const bool latched = filter.protective_stop();
        if (latched && !latched_before) ++rt.protective_stops;
        latched_before = latched;
        local.protective_stop = latched;
        local.protective_stops = rt.protective_stops;
        local.protective_stop_resets = rt.protective_stop_resets;
        local.rows = dg.rows;
        local.active_rows = dg.active_rows;
        local.semantic_rows = dg.semantic_rows;
      } else {
        // a link is down: every arm that still answers is brought to a safe stop
        ++rt.link_down_cycles;
        if (all_ok_before) ++rt.safe_stops;
        for (int a = 0; a < narms; ++a)
          if (ok[static_cast<std::size_t>(a)]) plants[static_cast<std::size_t>(a)]->safe_stop();
        cmd.setZero();
      }
      all_ok_before = all_ok;

      // snapshot for the DDS thread
      if (++in_window >= window) {
        local.h_window = hwin;
        local.step_window_max_us = step_win;
        hwin.fill(kInf);
        step_win = 0.0;
        in_window = 0;
      }
      local.cycle = rt.cycles;
      for (int a = 0; a < narms; ++a) {
        const int o = filter.layout().offset(a);
        for (int j = 0; j < filter.layout().dof(a); ++j) {
          local.q[static_cast<std::size_t>(a)][static_cast<std::size_t>(j)] = q[o + j];
          local.qd[static_cast<std::size_t>(a)][static_cast<std::size_t>(j)] = qd[o + j];
          local.cmd[static_cast<std::size_t>(a)][static_cast<std::size_t>(j)] = cmd[o + j];
        }
        local.connected[static_cast<std::size_t>(a)] = ok[static_cast<std::size_t>(a)];
      }
      local.period_mean_us = period_count ? period_sum / static_cast<double>(period_count) : 0.0;
      local.period_max_us = rt.period_max_us;
      local.deadline_misses = rt.deadline_misses;
      local.stale_cycles = rt.stale_cycles;
      local.safe_stops = rt.safe_stops;
      for (int k = 0; k < 4; ++k) local.outcomes[static_cast<std::size_t>(k)] = rt.outcome_counts[k];
      snapshots.writer_slot() = local;
      snapshots.publish();
      prev_work_ns = mono_ns() - wake;  // the cycle's work ends here (the next cycle's miss is classified by it)
    }
    if (opt.on_control_thread_end) opt.on_control_thread_end();
    rt.period_mean_us = period_count ? period_sum / static_cast<double>(period_count) : 0.0;
    const std::uint64_t steps = rt.outcome_counts[0] + rt.outcome_counts[1] + rt.outcome_counts[2] + rt.outcome_counts[3];
    rt.step_mean_us = steps ? step_sum / static_cast<double>(steps) : 0.0;
    if (!std::isfinite(rt.period_min_us)) rt.period_min_us = 0.0;
    // leave every arm at rest
    for (int a = 0; a < narms; ++a)
      if (plants[static_cast<std::size_t>(a)]->connected()) plants[static_cast<std::size_t>(a)]->safe_stop();
  }

  // ---------------- DDS thread ----------------
  void take_scenes() {
    take_each<semsafe_msg_SemanticScene>(scene_reader, [&](const semsafe_msg_SemanticScene& m, const dds_sample_info_t&) {
      ++scenes_received;
      try {
        const DecodedScene d = decode_scene(m, scene_limits, rule_context);
        scenes.publish(d.scene, d.rules, semantics::steady_now_s());
      } catch (const std::exception& e) {
        ++scenes_rejected;
        last_rejection = e.what();
        std::fprintf(stderr, "[%s] rejected scene sample: %s\n", opt.node_name.c_str(), e.what());
      }
    });
  }

  void take_commands(CommandSet& latest) {
    bool changed = false;
    take_each<semsafe_msg_NominalCommand>(command_reader, [&](const semsafe_msg_NominalCommand& m, const dds_sample_info_t&) {
      ++commands_received;
      try {
        const ArmCommand c = decode_command(m, narms);
        latest.arm[static_cast<std::size_t>(c.arm)] = c;
        latest.received_s[static_cast<std::size_t>(c.arm)] = semantics::steady_now_s();
        changed = true;
      } catch (const std::exception& e) {
        ++commands_rejected;
        std::fprintf(stderr, "[%s] rejected command sample: %s\n", opt.node_name.c_str(), e.what());
      }
    });
    if (changed) {
      commands.writer_slot() = latest;
      commands.publish();
    }
  }

  void watch_scene_stream() {
    dds_liveliness_changed_status_t lc{};
    if (dds_get_liveliness_changed_status(scene_reader, &lc) == DDS_RETCODE_OK && lc.not_alive_count_change > 0)
      liveliness_lost += static_cast<std::uint64_t>(lc.not_alive_count_change);
    dds_requested_deadline_missed_status_t dm{};
    if (dds_get_requested_deadline_missed_status(scene_reader, &dm) == DDS_RETCODE_OK && dm.total_count_change > 0)
      deadline_missed_events += static_cast<std::uint64_t>(dm.total_count_change);
  }

  void publish_joint_states(const Snapshot& s) {
    for (int a = 0; a < s.num_arms; ++a) {
      semsafe_msg_JointState js{};
      js.arm = a;
      js.cycle = s.cycle;
      js.stamp_ns = wall_clock_ns();
      js.connected = s.connected[static_cast<std::size_t>(a)];
      const auto d = static_cast<std::uint32_t>(s.dof[static_cast<std::size_t>(a)]);
      std::array<double, kMaxJ> q = s.q[static_cast<std::size_t>(a)], qd = s.qd[static_cast<std::size_t>(a)], c = s.cmd[static_cast<std::size_t>(a)];
      js.q = {d, d, q.data(), false};
      js.qd = {d, d, qd.data(), false};
      js.command = {d, d, c.data(), false};
      dds_write(joint_writer, &js);
    }
  }

  void publish_status(const Snapshot& s) {
    semsafe_msg_FilterStatus st{};
    copy_bounded(st.node, sizeof st.node, opt.node_name.substr(0, sizeof st.node - 1), "node");
    st.cycle = s.cycle;
    st.stamp_ns = wall_clock_ns();
    st.level = opt.level == FilterLevel::kTorque ? 1 : 0;
    st.step_status = s.step_status;
    st.outcome = s.outcome;
    st.scene_stale = s.stale;
    st.scene_sequence = s.scene_sequence;
    for (int k = 0; k < 4; ++k) {
      st.h_min[k] = s.h_window[static_cast<std::size_t>(k)];
      st.h_min_total[k] = s.h_total[static_cast<std::size_t>(k)];
    }
    st.rows = s.rows;
    st.active_rows = s.active_rows;
    st.semantic_rows = s.semantic_rows;
    st.step_time_max_us = s.step_window_max_us;
    st.period_mean_us = s.period_mean_us;
    st.period_max_us = s.period_max_us;
    st.deadline_misses = s.deadline_misses;
    st.scenes_received = scenes_received;
    st.scenes_rejected = scenes_rejected;
    st.commands_received = commands_received;
    st.commands_rejected = commands_rejected;
    st.stale_cycles = s.stale_cycles;
    st.liveliness_lost = liveliness_lost;
    for (int k = 0; k < 4; ++k) st.outcome_counts[k] = s.outcomes[static_cast<std::size_t>(k)];
    std::array<bool, kMaxA> conn{};
    std::array<std::uint64_t, kMaxA> rec{}, rej{};
    for (int a = 0; a < s.num_arms; ++a) {
      conn[static_cast<std::size_t>(a)] = s.connected[static_cast<std::size_t>(a)];
      rec[static_cast<std::size_t>(a)] = reconnects[static_cast<std::size_t>(a)] + plants[static_cast<std::size_t>(a)]->reconnects();
      rej[static_cast<std::size_t>(a)] = plants[static_cast<std::size_t>(a)]->rejected_packets();
    }
    const auto na = static_cast<std::uint32_t>(s.num_arms);
    st.arm_connected = {na, na, conn.data(), false};
    st.arm_reconnects = {na, na, rec.data(), false};
    st.arm_rejected_packets = {na, na, rej.data(), false};
    st.safe_stops = static_cast<std::uint32_t>(s.safe_stops);
    st.protective_stop = s.protective_stop;
    st.protective_stops = s.protective_stops;
    st.protective_stop_resets = s.protective_stop_resets;
    dds_write(status_writer, &st);
  }

  void dds_loop() {
    auto latest = std::make_unique<CommandSet>();
    const std::int64_t js_period = static_cast<std::int64_t>(1e9 / std::max(1.0, opt.joint_state_rate_hz));
    const std::int64_t st_period = static_cast<std::int64_t>(1e9 / std::max(0.1, opt.status_rate_hz));
    std::int64_t next_js = mono_ns(), next_st = mono_ns();
    while (!done.load()) {
      take_scenes();
      take_commands(*latest);
      watch_scene_stream();
      const std::int64_t now = mono_ns();
      snapshots.acquire();
      if (snapshots.has_value()) {
        if (now >= next_js) {
          publish_joint_states(snapshots.reader_slot());
          next_js = now + js_period;
        }
        if (now >= next_st) {
          publish_status(snapshots.reader_slot());
          next_st = now + st_period;
        }
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    snapshots.acquire();
    if (snapshots.has_value()) publish_status(snapshots.reader_slot());
  }

  // ---------------- supervisor ----------------
  void supervisor_loop() {
    while (!done.load()) {
      for (int a = 0; a < narms; ++a) {
        ArmPlant& p = *plants[static_cast<std::size_t>(a)];
        if (p.connected()) continue;
        try {
          if (p.try_reconnect()) {
            ++reconnects[static_cast<std::size_t>(a)];
            std::fprintf(stderr, "[%s] arm %d (%s) reconnected\n", opt.node_name.c_str(), a, p.describe().c_str());
          }
        } catch (const std::exception& e) {
          std::fprintf(stderr, "[%s] arm %d reconnect failed: %s\n", opt.node_name.c_str(), a, e.what());
        }
      }
      for (int i = 0; i < 20 && !done.load(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  }

  bool make_realtime(std::thread& t, std::string& note) {
    if (!opt.realtime) {
      note = "real-time scheduling not requested";
      return false;
    }
    bool ok = true;
    std::string msg;
    if (!mlock_error.empty()) {
      ok = false;
      msg += "mlockall: " + mlock_error + "; ";
    }
    sched_param sp{};
    sp.sched_priority = opt.rt_priority;
    if (const int rc = pthread_setschedparam(t.native_handle(), SCHED_FIFO, &sp); rc != 0) {
      ok = false;
      msg += std::string("SCHED_FIFO: ") + std::strerror(rc) + "; ";
    }
    if (opt.cpu >= 0) {
      cpu_set_t set;
      CPU_ZERO(&set);
      CPU_SET(opt.cpu, &set);
      if (const int rc = pthread_setaffinity_np(t.native_handle(), sizeof set, &set); rc != 0) {
        ok = false;
        msg += std::string("affinity: ") + std::strerror(rc) + "; ";
      }
    }
    note = ok ? "SCHED_FIFO " + std::to_string(opt.rt_priority) + ", mlockall" : "fallback to normal scheduling (" + msg + ")";
    return ok;
  }
};

ControlNode::ControlNode(const Cell& cell, std::vector<std::unique_ptr<ArmPlant>> plants, ControlOptions options)
    : impl_(std::make_unique<Impl>(cell, std::move(plants), std::move(options))) {}

ControlNode::~ControlNode() = default;

ControlSummary ControlNode::run(const std::atomic<bool>& stop) {
  Impl& m = *impl_;
  m.done = false;
  if (m.opt.realtime && mlockall(MCL_CURRENT | MCL_FUTURE) != 0) m.mlock_error = std::strerror(errno);
  std::thread dds([&] { m.dds_loop(); });
  std::thread sup([&] { m.supervisor_loop(); });
  // mlockall before the control thread exists (paging everything in stalls the caller), then
  // the scheduling class is set before the thread's first cycle
  std::atomic<bool> go{false};
  std::thread ctl([&] {
    while (!go.load()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    m.control_loop(stop);
  });
  std::string note;
  const bool granted = m.make_realtime(ctl, note);
  go = true;
  ctl.join();
  m.done = true;
  sup.join();
  dds.join();
  ControlSummary s = m.rt;
  s.realtime_granted = granted;
  s.realtime_note = note;
  s.scenes_received = m.scenes_received;
  s.scenes_rejected = m.scenes_rejected;
  s.commands_received = m.commands_received;
  s.commands_rejected = m.commands_rejected;
  s.liveliness_lost = m.liveliness_lost;
  s.deadline_missed_events = m.deadline_missed_events;
  for (int a = 0; a < m.narms; ++a) {
    s.reconnects.push_back(m.reconnects[static_cast<std::size_t>(a)] + m.plants[static_cast<std::size_t>(a)]->reconnects());
    s.rejected_packets.push_back(m.plants[static_cast<std::size_t>(a)]->rejected_packets());
  }
  return s;
}

}  // namespace semsafe::dds
