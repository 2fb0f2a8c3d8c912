// ArmConnection against semsafe-ursim: program upload and handshake, a closed-loop speedj run
// checked against an in-process replay and the closed form of the velocity loop, servoj, the
// watchdog, unsupported torque mode, allocation-free read/write, and the 500 Hz stream of a
// separate semsafe-ursim process (rate and jitter measured).
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <thread>
#include <cmath>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include "alloc_counter.hpp"
#include "semsafe/error.hpp"
#include "semsafe/model.hpp"
#include "semsafe/rtde/arm_connection.hpp"
#include "semsafe/rtde/ursim.hpp"
#include "semsafe/sim.hpp"
#include "paths.hpp"

using namespace semsafe::rtde;

namespace {

UrSimOptions sim_options() {
  UrSimOptions o;
  o.rtde_port = 0;
  o.script_port = 0;
  o.robot_file = semsafe::testing::model_path("robots/ur5e.json");
  return o;
}

struct Server {
  explicit Server(UrSimOptions o = sim_options()) : sim(o) { sim.start_thread(); }
  ~Server() { sim.stop(); }
  UrSim sim;
  ArmOptions arm_options() const {
    ArmOptions a;
    a.rtde_port = sim.rtde_port();
    a.script_port = sim.script_port();
    return a;
  }
};

struct Sample {
  double t;
  std::int32_t ack, state;
  std::array<double, 6> q, qd;
};

Sample sample(const ArmConnection& arm) {
  const ArmState& s = arm.state();
  return Sample{s.timestamp, s.acked_id, s.script_state, s.q, s.qd};
}

constexpr double kDt = 0.002;

}  // namespace

TEST(RtdeArm, ProgramUploadAndHandshake) {
  Server s;
  ArmConnection arm(s.arm_options());
  arm.connect();
  EXPECT_TRUE(arm.connected());
  EXPECT_TRUE(arm.program_running());
  EXPECT_FALSE(arm.watchdog_tripped());
  EXPECT_TRUE(arm.torque_supported());  // ursim reports 5.23 by default
  EXPECT_EQ(arm.state().robot_mode, 7);   // RUNNING
  EXPECT_EQ(arm.state().safety_mode, 1);  // NORMAL
  EXPECT_EQ(s.sim.stats().semsafe_programs, 1u);
  // the shipped program keeps or strips the torque section
  EXPECT_NE(ArmConnection::control_program(true).find("direct_torque("), std::string::npos);
  EXPECT_EQ(ArmConnection::control_program(false).find("direct_torque("), std::string::npos);
  EXPECT_EQ(ArmConnection::control_program(false).rfind("def semsafe_control():", 0), 0u);
  // a command is acknowledged with its id
  const double v[6] = {0, 0, 0, 0, 0, 0.05};
  ASSERT_EQ(arm.write_command(CommandMode::kSpeedj, v, 4242), Errc::kOk);
  bool acked = false;
  for (int k = 0; k < 100 && !acked; ++k) {
    ASSERT_EQ(arm.read_state(nullptr, nullptr, nullptr, 1.0), Errc::kOk);
    acked = arm.state().acked_id == 4242 && arm.state().script_state == 2;
  }
  EXPECT_TRUE(acked);
  arm.stop();
  // the stop program replaces the control program
  bool stopped = false;
  for (int k = 0; k < 200 && !stopped; ++k) {
    ASSERT_EQ(arm.read_state(nullptr, nullptr, nullptr, 1.0), Errc::kOk);
    stopped = arm.state().runtime_state == 1;
  }
  EXPECT_TRUE(stopped);
  EXPECT_FALSE(arm.program_running());
}

TEST(RtdeArm, ClosedLoopSpeedjMatchesAnInProcessReplayAndTheClosedForm) {
  Server s;
  ArmConnection arm(s.arm_options());
  arm.connect();
  // phase 1: a constant command (closed form); phase 2: a varying one (replay reference)
  const std::array<double, 6> v0{0.1, -0.1, 0.15, 0.1, -0.1, 0.12};
  std::map<std::int32_t, std::array<double, 6>> commands;
  std::vector<Sample> log;
  ASSERT_EQ(arm.read_state(nullptr, nullptr, nullptr, 1.0), Errc::kOk);
  const Sample start = sample(arm);
  log.push_back(start);
  std::uint64_t allocations = 0;
  const int cycles = 600;
  for (int k = 0; k < cycles; ++k) {
    std::array<double, 6> v = v0;
    if (k >= 300) {
      const double t = (k - 300) * kDt;
      for (int j = 0; j < 6; ++j) v[static_cast<std::size_t>(j)] = 0.1 * std::sin(2.0 * M_PI * 0.7 * t + j);
    }
    const std::int32_t id = 100 + k;
    commands[id] = v;
    if (k >= 100 && k < 300) {
      semsafe::testing::AllocationScope scope;
      ASSERT_EQ(arm.write_command(CommandMode::kSpeedj, v.data(), id), Errc::kOk);
      ASSERT_EQ(arm.read_state(nullptr, nullptr, nullptr, 1.0), Errc::kOk) << arm.client().last_error();
      allocations += scope.allocations();
    } else {
      ASSERT_EQ(arm.write_command(CommandMode::kSpeedj, v.data(), id), Errc::kOk);
      ASSERT_EQ(arm.read_state(nullptr, nullptr, nullptr, 1.0), Errc::kOk) << arm.client().last_error();
    }
    log.push_back(sample(arm));
  }
  // a few more ticks with the last command (fewer than the 25 watchdog cycles)
  for (int k = 0; k < 10; ++k) {
    ASSERT_EQ(arm.write_command(CommandMode::kSpeedj, commands[100 + cycles - 1].data(), 100 + cycles - 1), Errc::kOk);
    ASSERT_EQ(arm.read_state(nullptr, nullptr, nullptr, 1.0), Errc::kOk);
    log.push_back(sample(arm));
  }
  EXPECT_EQ(allocations, 0u) << "read_state/write_command allocated after set-up";
  EXPECT_FALSE(arm.watchdog_tripped());

  // Every package is one 2 ms tick: no gaps in the controller's timestamps.
  int gaps = 0;
  for (std::size_t k = 1; k < log.size(); ++k)
    if (std::abs(log[k].t - log[k - 1].t - kDt) > 1e-9) ++gaps;
  ASSERT_EQ(gaps, 0) << "packages were lost or the timestamps are not consecutive";

  // Reference 1: replay the acknowledged command of every tick in an in-process simulator.
  semsafe::Model model = semsafe::Model::from_json_file(semsafe::testing::model_path("robots/ur5e.json"));
  semsafe::sim::ArmSettings as;
  as.mode = semsafe::sim::ActuationMode::kVelocity;
  semsafe::sim::CellSimulator ref(std::vector<semsafe::Model>{model}, semsafe::sim::SimSettings{},
                                  std::vector<semsafe::sim::ArmSettings>{as});
  Eigen::VectorXd q(6), qd(6), cmd(6);
  for (int j = 0; j < 6; ++j) {
    q[j] = start.q[static_cast<std::size_t>(j)];
    qd[j] = start.qd[static_cast<std::size_t>(j)];
  }
  ASSERT_EQ(ref.set_state(0, q, qd), semsafe::sim::Status::kOk);
  double max_dev = 0.0;
  for (std::size_t k = 1; k < log.size(); ++k) {
    const Sample& p = log[k];
    cmd.setZero();
    if (p.state == 2) {
      auto it = commands.find(p.ack);
      ASSERT_NE(it, commands.end()) << "acked id " << p.ack << " was never sent";
      for (int j = 0; j < 6; ++j) cmd[j] = it->second[static_cast<std::size_t>(j)];
    }
    ASSERT_EQ(ref.set_velocity_command(0, cmd), semsafe::sim::Status::kOk);
    ASSERT_EQ(ref.step(kDt), semsafe::sim::Status::kOk);
    for (int j = 0; j < 6; ++j) max_dev = std::max(max_dev, std::abs(ref.q(0)[j] - p.q[static_cast<std::size_t>(j)]));
  }
  EXPECT_LT(max_dev, 1e-9) << "ursim's arm and the replay differ";
  std::printf("[ speedj ] %zu ticks replayed, max |q_ursim - q_replay| = %.3e rad\n", log.size() - 1, max_dev);

  // Reference 2: closed form of the first-order velocity loop (ω_v = 50 rad/s, no saturation)
  // for the constant phase: q(t) = q_a + v (τ − (1 − e^{−ω τ}) / ω), τ = time since the first tick
  // that applied v (the arm was at rest).
  std::size_t first = 0;
  for (std::size_t k = 1; k < log.size(); ++k)
    if (log[k].state == 2 && log[k].ack >= 100) {
      first = k;
      break;
    }
  ASSERT_GT(first, 0u);
  const double ta = log[first].t - kDt;
  const Sample& a = log[first - 1];
  double max_cf = 0.0;
  for (std::size_t k = first; k < log.size() && log[k].ack < 400; ++k) {
    const double tau = log[k].t - ta;
    for (int j = 0; j < 6; ++j) {
      const double expect = a.q[static_cast<std::size_t>(j)] +
                            v0[static_cast<std::size_t>(j)] * (tau - (1.0 - std::exp(-50.0 * tau)) / 50.0);
      max_cf = std::max(max_cf, std::abs(expect - log[k].q[static_cast<std::size_t>(j)]));
    }
  }
  EXPECT_LT(max_cf, 1e-6);
  std::printf("[ speedj ] constant phase vs closed form: max error %.3e rad\n", max_cf);
}

TEST(RtdeArm, UrsimLoopIsAllocationFreeWhileStreaming) {
  // Count heap allocations of the server thread's loop iterations (network + 500 Hz tick) while an
  // ArmConnection streams speedj commands, after the set-up phase.
  static std::atomic<bool> measuring{false};
  static std::atomic<std::uint64_t> allocs{0}, iterations{0};
  UrSimOptions o = sim_options();
  o.loop_observer = [](bool begin) {
    thread_local std::uint64_t start = 0;
    if (begin) {
      semsafe::testing::arm_thread_counter(true);
      start = semsafe::testing::thread_allocation_count();
    } else {
      semsafe::testing::arm_thread_counter(false);
      if (measuring) {
        allocs += semsafe::testing::thread_allocation_count() - start;
        ++iterations;
      }
    }
  };
  ASSERT_TRUE(semsafe::testing::interposer_active());
  Server s(o);
  ArmConnection arm(s.arm_options());
  arm.connect();
  const double v[6] = {0.05, 0, 0, 0, 0, -0.05};
  for (int k = 0; k < 50; ++k) {  // warm-up (first packets size the buffers)
    ASSERT_EQ(arm.write_command(CommandMode::kSpeedj, v), Errc::kOk);
    ASSERT_EQ(arm.read_state(nullptr, nullptr, nullptr, 1.0), Errc::kOk);
  }
  measuring = true;
  for (int k = 0; k < 250; ++k) {
    ASSERT_EQ(arm.write_command(CommandMode::kSpeedj, v), Errc::kOk);
    ASSERT_EQ(arm.read_state(nullptr, nullptr, nullptr, 1.0), Errc::kOk);
  }
  measuring = false;
  EXPECT_GE(iterations.load(), 240u);  // about one iteration per 2 ms tick
  EXPECT_EQ(allocs.load(), 0u) << "the ursim loop allocated while streaming";
  std::printf("[ ursim ] %llu loop iterations measured, %llu allocations\n",
              static_cast<unsigned long long>(iterations.load()), static_cast<unsigned long long>(allocs.load()));
}

TEST(RtdeArm, ServojReachesTheTarget) {
  Server s;
  ArmConnection arm(s.arm_options());
  arm.connect();
  std::array<double, 6> target = arm.state().q;
  for (double& x : target) x += 0.05;
  for (int k = 0; k < 500; ++k) {
    ASSERT_EQ(arm.write_command(CommandMode::kServoj, target.data()), Errc::kOk);
    ASSERT_EQ(arm.read_state(nullptr, nullptr, nullptr, 1.0), Errc::kOk);
  }
  for (int j = 0; j < 6; ++j)
    EXPECT_NEAR(arm.state().q[static_cast<std::size_t>(j)], target[static_cast<std::size_t>(j)], 1e-3) << j;
}

TEST(RtdeArm, WatchdogStopsTheArmWhenCommandsCease) {
  Server s;
  ArmOptions ao = s.arm_options();
  ao.watchdog_cycles = 10;
  ArmConnection arm(ao);
  arm.connect();
  const double v[6] = {0.2, 0.0, 0.0, 0.0, 0.0, 0.0};
  std::vector<std::pair<std::int32_t, double>> acks;  // (acked id, timestamp) of every package
  for (int k = 0; k < 100; ++k) {
    ASSERT_EQ(arm.write_command(CommandMode::kSpeedj, v), Errc::kOk);
    ASSERT_EQ(arm.read_state(nullptr, nullptr, nullptr, 1.0), Errc::kOk);
    acks.emplace_back(arm.state().acked_id, arm.state().timestamp);
  }
  EXPECT_GT(std::abs(arm.state().qd[0]), 0.15);
  // commands cease: find the tick of the last acknowledgement and the tick of the trip
  const std::int32_t last = arm.last_command_id();
  double t_ack = -1, t_trip = -1;
  for (int k = 0; k < 200 && t_trip < 0; ++k) {
    ASSERT_EQ(arm.read_state(nullptr, nullptr, nullptr, 1.0), Errc::kOk);
    acks.emplace_back(arm.state().acked_id, arm.state().timestamp);
    if (arm.watchdog_tripped()) t_trip = arm.state().timestamp;
  }
  for (const auto& [id, t] : acks)
    if (id == last) {
      t_ack = t;
      break;
    }
  ASSERT_GT(t_trip, 0) << "the watchdog never tripped";
  ASSERT_GT(t_ack, 0);
  EXPECT_NEAR((t_trip - t_ack) / kDt, 10.0, 1e-6) << "the trip must come exactly watchdog_cycles ticks after the last new id";
  for (int k = 0; k < 250; ++k) ASSERT_EQ(arm.read_state(nullptr, nullptr, nullptr, 1.0), Errc::kOk);
  for (int j = 0; j < 6; ++j) EXPECT_LT(std::abs(arm.state().qd[static_cast<std::size_t>(j)]), 1e-3);
  EXPECT_TRUE(arm.watchdog_tripped());  // latched
  EXPECT_GE(s.sim.stats().watchdog_trips, 1u);
  // speedj while latched is ignored; an idle command re-arms, then speedj runs again
  ASSERT_EQ(arm.write_command(CommandMode::kSpeedj, v), Errc::kOk);
  for (int k = 0; k < 5; ++k) ASSERT_EQ(arm.read_state(nullptr, nullptr, nullptr, 1.0), Errc::kOk);
  EXPECT_TRUE(arm.watchdog_tripped());
  ASSERT_EQ(arm.write_command(CommandMode::kIdle, nullptr), Errc::kOk);
  for (int k = 0; k < 5; ++k) ASSERT_EQ(arm.read_state(nullptr, nullptr, nullptr, 1.0), Errc::kOk);
  EXPECT_EQ(arm.state().script_state, 1);
  for (int k = 0; k < 5; ++k) {
    ASSERT_EQ(arm.write_command(CommandMode::kSpeedj, v), Errc::kOk);
    ASSERT_EQ(arm.read_state(nullptr, nullptr, nullptr, 1.0), Errc::kOk);
  }
  EXPECT_EQ(arm.state().script_state, 2);
}

TEST(RtdeArm, TorqueModeAppliesTheCommandedTorque) {
  Server s;
  ArmConnection arm(s.arm_options());
  arm.connect();
  ASSERT_TRUE(arm.torque_supported());
  // a second RTDE client watches the applied joint torque
  Client watch;
  watch.connect("127.0.0.1", s.sim.rtde_port());
  const std::uint8_t wid = watch.setup_outputs({"actual_current_as_torque", "output_int_register_25"}, 500.0);
  watch.start();
  const double tau[6] = {5.0, -4.0, 3.0, -2.0, 1.0, -0.5};
  std::array<double, 6> applied{};
  std::int32_t st = 0;
  for (int k = 0; k < 20; ++k) {
    ASSERT_EQ(arm.write_command(CommandMode::kTorque, tau), Errc::kOk);
    ASSERT_EQ(arm.read_state(nullptr, nullptr, nullptr, 1.0), Errc::kOk);
  }
  for (int k = 0; k < 5; ++k) ASSERT_EQ(watch.receive(1.0), Errc::kOk);
  watch.output(wid).get(0, applied);
  watch.output(wid).get(1, st);
  EXPECT_EQ(st, 2);
  for (int j = 0; j < 6; ++j) EXPECT_EQ(applied[static_cast<std::size_t>(j)], tau[j]) << j;
  ASSERT_EQ(arm.write_command(CommandMode::kIdle, nullptr), Errc::kOk);
}

TEST(RtdeArm, TorqueModeNeedsDirectTorque) {
  UrSimOptions o = sim_options();
  o.version = {5, 11, 0, 0};
  Server s(o);
  ArmConnection arm(s.arm_options());
  arm.connect();
  EXPECT_FALSE(arm.torque_supported());
  const double tau[6] = {0, 0, 0, 0, 0, 0};
  ASSERT_EQ(arm.write_command(CommandMode::kTorque, tau), Errc::kOk);
  for (int k = 0; k < 5; ++k) ASSERT_EQ(arm.read_state(nullptr, nullptr, nullptr, 1.0), Errc::kOk);
  EXPECT_EQ(arm.state().script_state, static_cast<int>(ScriptState::kUnsupportedMode));
  // a program with direct_torque is refused by a < 5.23 controller (compile error)
  EXPECT_THROW(
      {
        ArmConnection::send_script("127.0.0.1", s.sim.script_port(), ArmConnection::control_program(true));
        for (int k = 0; k < 20; ++k) arm.read_state(nullptr, nullptr, nullptr, 1.0);
        if (!arm.program_running()) throw semsafe::Error(semsafe::ErrorCode::kIo, "refused");
      },
      semsafe::Error);
  // non-finite values never reach the wire
  const double bad[6] = {0, NAN, 0, 0, 0, 0};
  EXPECT_EQ(arm.write_command(CommandMode::kSpeedj, bad), Errc::kInvalidArgument);
}

TEST(RtdeArm, ReconnectAfterAnRtdeDropRearmsTheProgram) {
  Server s;
  ArmOptions ao = s.arm_options();
  ao.client.reconnect_backoff_s = 0.01;
  ArmConnection arm(ao);
  arm.connect();
  const double v[6] = {0.1, 0, 0, 0, 0, 0};
  for (int k = 0; k < 20; ++k) {
    ASSERT_EQ(arm.write_command(CommandMode::kSpeedj, v), Errc::kOk);
    ASSERT_EQ(arm.read_state(nullptr, nullptr, nullptr, 1.0), Errc::kOk);
  }
  arm.disconnect();  // the RTDE link drops; the program keeps running and its watchdog trips
  EXPECT_FALSE(arm.connected());
  EXPECT_EQ(arm.read_state(nullptr, nullptr, nullptr, 0.01), Errc::kClosed);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_GE(s.sim.stats().watchdog_trips, 1u);
  arm.reconnect();
  EXPECT_TRUE(arm.connected());
  EXPECT_EQ(arm.state().script_state, 1);
  for (int k = 0; k < 5; ++k) {
    ASSERT_EQ(arm.write_command(CommandMode::kSpeedj, v), Errc::kOk);
    ASSERT_EQ(arm.read_state(nullptr, nullptr, nullptr, 1.0), Errc::kOk);
  }
  EXPECT_EQ(arm.state().script_state, 2);
  EXPECT_EQ(s.sim.stats().semsafe_programs, 1u);  // re-armed, not re-uploaded
}

TEST(RtdeArm, InjectedFaultsAreRejectedOrDetected) {
  Server s;
  ArmConnection arm(s.arm_options());
  arm.connect();
  const double v[6] = {0.1, 0, 0, 0, 0, 0};
  for (int k = 0; k < 10; ++k) {
    ASSERT_EQ(arm.write_command(CommandMode::kSpeedj, v), Errc::kOk);
    ASSERT_EQ(arm.read_state(nullptr, nullptr, nullptr, 1.0), Errc::kOk);
  }
  const std::uint64_t rejected = arm.client().stats().rejected;
  s.sim.inject_malformed();
  for (int k = 0; k < 100; ++k) {  // the loop keeps running at full rate through the bad packets
    ASSERT_EQ(arm.write_command(CommandMode::kSpeedj, v), Errc::kOk);
    ASSERT_EQ(arm.read_state(nullptr, nullptr, nullptr, 1.0), Errc::kOk) << arm.client().last_error();
  }
  EXPECT_EQ(arm.client().stats().rejected, rejected + 2);
  EXPECT_EQ(arm.state().script_state, 2);
  s.sim.inject_drop();
  Errc e = Errc::kOk;
  for (int k = 0; k < 100 && e == Errc::kOk; ++k) e = arm.read_state(nullptr, nullptr, nullptr, 1.0);
  EXPECT_EQ(e, Errc::kClosed);
  EXPECT_FALSE(arm.connected());
  arm.reconnect();
  EXPECT_TRUE(arm.program_running());
}

namespace {
// semsafe-ursim as a separate process (--port 0 --script-port 0), stopped in the destructor.
struct UrsimProcess {
  pid_t pid = -1;
  int out = -1;
  std::uint16_t rtde = 0, script = 0;
  UrsimProcess() {
    int p[2];
    if (::pipe(p) != 0) return;
    pid = ::fork();
    if (pid == 0) {
      ::dup2(p[1], 1);
      ::close(p[0]);
      ::close(p[1]);
      const std::string robot = semsafe::testing::model_path("robots/ur5e.json");
      ::execl(SEMSAFE_URSIM_EXE, SEMSAFE_URSIM_EXE, "--port", "0", "--script-port", "0", "--robot", robot.c_str(),
              static_cast<char*>(nullptr));
      ::_exit(127);
    }
    ::close(p[1]);
    out = p[0];
    std::string line;
    char c;
    pollfd pf{out, POLLIN, 0};
    while (line.find('\n') == std::string::npos && ::poll(&pf, 1, 5000) > 0 && ::read(out, &c, 1) == 1) line += c;
    unsigned a = 0, b = 0;
    if (std::sscanf(line.c_str(), "semsafe-ursim: rtde_port=%u script_port=%u", &a, &b) == 2) {
      rtde = static_cast<std::uint16_t>(a);
      script = static_cast<std::uint16_t>(b);
    }
  }
  std::string finish() {
    std::string rest;
    if (pid > 0) {
      ::kill(pid, SIGTERM);
      char buf[512];
      ssize_t n;
      while ((n = ::read(out, buf, sizeof buf)) > 0) rest.append(buf, static_cast<std::size_t>(n));
      int st = 0;
      ::waitpid(pid, &st, 0);
      pid = -1;
    }
    return rest;
  }
  ~UrsimProcess() {
    finish();
    if (out >= 0) ::close(out);
  }
};
}  // namespace

TEST(RtdeArm, SeparateProcessStreamsAt500Hz) {
  UrsimProcess proc;
  ASSERT_GT(proc.rtde, 0) << "semsafe-ursim did not print its ports";
  Client c;
  c.connect("127.0.0.1", proc.rtde);
  const std::uint8_t id = c.setup_outputs({"timestamp", "actual_q", "actual_qd", "robot_mode", "actual_execution_time"}, 500.0);
  c.start();
  ASSERT_EQ(c.receive(2.0), Errc::kOk);
  const int n = 1000;
  std::vector<double> wall(n), stamp(n), exec(n);
  const auto t0 = std::chrono::steady_clock::now();
  for (int k = 0; k < n; ++k) {
    ASSERT_EQ(c.receive(1.0), Errc::kOk) << c.last_error();
    wall[static_cast<std::size_t>(k)] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    c.output(id).get(0, stamp[static_cast<std::size_t>(k)]);
    c.output(id).get(4, exec[static_cast<std::size_t>(k)]);
  }
  const double rate = (n - 1) / (wall.back() - wall.front());
  std::vector<double> dt;
  int gaps = 0;
  for (int k = 1; k < n; ++k) {
    dt.push_back(wall[static_cast<std::size_t>(k)] - wall[static_cast<std::size_t>(k - 1)]);
    if (std::abs(stamp[static_cast<std::size_t>(k)] - stamp[static_cast<std::size_t>(k - 1)] - kDt) > 1e-9) ++gaps;
  }
  std::sort(dt.begin(), dt.end());
  auto pct = [&](double p) { return dt[static_cast<std::size_t>(p * static_cast<double>(dt.size() - 1))] * 1e3; };
  std::printf("[ stream ] %d packages: %.1f Hz wall, inter-arrival p50 %.3f ms p99 %.3f ms max %.3f ms, "
              "%d timestamp gaps\n", n, rate, pct(0.5), pct(0.99), dt.back() * 1e3, gaps);
  // SIGUSR1: the process drops the RTDE connection (fault injection for end-to-end tests)
  ::kill(proc.pid, SIGUSR1);
  Errc dropped = Errc::kOk;
  for (int k = 0; k < 500 && dropped == Errc::kOk; ++k) dropped = c.receive(1.0);
  EXPECT_EQ(dropped, Errc::kClosed);
  std::sort(exec.begin(), exec.end());
  std::printf("[ stream ] ursim tick (simulation step + outputs): median %.3f ms, max %.3f ms\n",
              exec[static_cast<std::size_t>(n / 2)], exec.back());
  const std::string tail = proc.finish();
  std::printf("[ stream ] %s", tail.c_str());
  EXPECT_NEAR(rate, 500.0, 50.0);  // ±10 % on a shared, loaded machine
  EXPECT_EQ(gaps, 0) << "the controller's timestamps skipped ticks";
}
