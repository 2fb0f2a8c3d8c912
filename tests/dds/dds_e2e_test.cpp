// End to end: two semsafe-ursim (UR5e and UR10e of the dual cell), semsafe-control-node
// over RTDE and semsafe-semantic-node over DDS, all separate processes on loopback. A Table 4
// episode ({laptop, electronics}: the UR5e carries a filled cup towards a target right above the
// laptop) with the faults:
//   malformed DDS scene / command samples and malformed RTDE packets → rejected, counted, the loop
//   is unaffected;  the semantic node killed → conservative mode, restarted → recovery;
//   the UR10e's RTDE connection cut with its controller running (ss -K), and then its controller
//   killed → each time the UR5e is brought to a safe stop (measured: it holds still), the client
//   reconnects (to the running controller / to the restarted simulator) and the loop resumes.
// Measured: the control loop's period (500 Hz held), zero Sem-CBF violations (by the node on
// fresh-scene cycles and by an independent judge on the published joint states).
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include <regex>

#include "node_harness.hpp"
#include "pacing.hpp"
#include "wakeup_peer.hpp"

using namespace semsafe;
using semsafe::testing::Observer;
using semsafe::testing::Process;

namespace {

constexpr const char* kScene = "scenes/table4_electronics.json";

struct Ports {
  unsigned rtde = 0, script = 0;
};

// Starts a simulator for arm `arm` of the cell; with ports 0 it picks free ones and reports them.
Ports start_ursim(Process& p, int arm, Ports want, const std::string& log) {
  p.start({SEMSAFE_URSIM, "--cell", semsafe::testing::model_path("cells/dual_ur.json"), "--arm", std::to_string(arm), "--q0",
           "0,-1.6,1.6,-1.6,-1.6,0", "--port", std::to_string(want.rtde), "--script-port", std::to_string(want.script)},
          log);
  Ports got;
  const std::regex re("rtde_port=([0-9]+) script_port=([0-9]+)");
  for (int i = 0; i < 500 && p.running(); ++i) {
    std::smatch m;
    const std::string out = p.out();
    if (std::regex_search(out, m, re)) {
      got.rtde = static_cast<unsigned>(std::stoul(m[1]));
      got.script = static_cast<unsigned>(std::stoul(m[2]));
      return got;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return got;
}

// Opens a TCP connection to the simulator's RTDE port and sends `bytes` as they are.
bool send_raw(unsigned port, const std::vector<std::uint8_t>& bytes) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) return false;
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  bool ok = ::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0 &&
            ::send(fd, bytes.data(), bytes.size(), MSG_NOSIGNAL) == static_cast<ssize_t>(bytes.size());
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  ::close(fd);
  return ok;
}

std::uint64_t ursim_counter(const std::string& out, const std::string& what) {
  const std::regex re("([0-9]+) " + what);
  std::smatch m;
  return std::regex_search(out, m, re) ? std::stoull(m[1]) : 0;
}

class DdsEndToEnd : public ::testing::TestWithParam<std::string> {};

// The filter level is the parameter: velocity (speedj) and torque (direct_torque).
TEST_P(DdsEndToEnd, Table4EpisodeOverRtdeAndDdsWithFaults) {
  const std::string level = GetParam();
  const int domain = semsafe::testing::unique_domain_id(level == "torque" ? 29 : 23);
  const std::string logs = semsafe::testing::log_dir() + "/e2e_" + level + "_" + std::to_string(domain);
  Process sim5, sim10;
  const Ports p5 = start_ursim(sim5, 0, {}, logs + "_ursim_ur5e");
  const Ports p10 = start_ursim(sim10, 1, {}, logs + "_ursim_ur10e");
  ASSERT_NE(p5.rtde, 0u) << sim5.err();
  ASSERT_NE(p10.rtde, 0u) << sim10.err();
  Observer obs(domain, kScene);
  semsafe::testing::WakeupPeer peer;  // the platform's late wake-ups while the node runs
  Process control({SEMSAFE_CONTROL_NODE, "--level", level, "--domain", std::to_string(domain), "--scene-max-age", "0.5", "--arm",
                   "ur5e=127.0.0.1:" + std::to_string(p5.rtde) + "," + std::to_string(p5.script), "--arm",
                   "ur10e=127.0.0.1:" + std::to_string(p10.rtde) + "," + std::to_string(p10.script)},
                  logs + "_control");
  const std::vector<std::string> sem_args = {SEMSAFE_SEMANTIC_NODE, "--scene", semsafe::testing::model_path(kScene), "--domain",
                                             std::to_string(domain), "--target", "ur5e:0.6,0.3,0.3"};
  Process semantic(sem_args, logs + "_semantic");

  ASSERT_TRUE(obs.wait_for([&] { return obs.status().seen && !obs.status().stale && obs.status().scene_sequence > 0; }, 20.0))
      << "no fresh scene at the control node\n" << control.err() << semantic.err();
  ASSERT_EQ(obs.status().connected.size(), 2u);
  SEMSAFE_EXPECT_PACED(EXPECT_TRUE(obs.status().connected[0] && obs.status().connected[1]));  // no watchdog drop
  const std::uint64_t c0 = obs.status().cycle;

  // the episode runs (5 s: the cup reaches the laptop's not_above boundary) ...
  ASSERT_TRUE(obs.wait_for([&] { return obs.status().cycle > c0 + 2500; }, 10.0));

  // malformed DDS samples and RTDE packets: rejected, counted, the loop unaffected
  obs.inject_malformed();
  EXPECT_TRUE(send_raw(p5.rtde, {0x00, 0x03, 0x42}));                    // unknown packet type 'B'
  EXPECT_TRUE(send_raw(p5.rtde, {0xff, 0xff, 0x55, 0x01, 0x02}));        // oversized, truncated
  EXPECT_TRUE(send_raw(p10.rtde, {0x00, 0x02}));                         // size below the header
  ASSERT_TRUE(obs.wait_for([&] { return obs.status().scenes_rejected >= 1 && obs.status().commands_rejected >= 1; }, 5.0));
  const std::uint64_t c1 = obs.status().cycle;
  ASSERT_TRUE(obs.wait_for([&] { return obs.status().cycle > c1 + 500; }, 5.0));
  EXPECT_FALSE(obs.status().stale);
  SEMSAFE_EXPECT_PACED(EXPECT_TRUE(obs.status().connected[0] && obs.status().connected[1]));  // no watchdog drop
  SEMSAFE_EXPECT_PACED(EXPECT_EQ(obs.status().reconnects[0] + obs.status().reconnects[1], 0u));  // the control node's RTDE links were not disturbed

  // semantic node killed → conservative mode; restarted → recovery
  semantic.stop(SIGKILL);
  ASSERT_TRUE(obs.wait_for([&] { return obs.status().stale; }, 3.0)) << "no conservative mode";
  const std::uint64_t stale_seq = obs.status().scene_sequence;
  ASSERT_TRUE(obs.wait_for([&] { return obs.status().stale_cycles > 250; }, 5.0));
  semantic.start(sem_args, logs + "_semantic2");
  ASSERT_TRUE(obs.wait_for([&] { return !obs.status().stale && obs.status().scene_sequence > stale_seq; }, 15.0)) << semantic.err();

  // the UR10e's RTDE connection is cut while its controller keeps running (ss -K destroys the
  // control node's socket) → safe stop of the UR5e, the client reconnects to the running controller
  const std::uint32_t stops_before_cut = obs.status().safe_stops;
  const std::uint64_t reconnects_before_cut = obs.status().reconnects[1];
  ASSERT_EQ(std::system(("ss -K dst 127.0.0.1 dport = :" + std::to_string(p10.rtde) + " >/dev/null 2>&1").c_str()), 0);
  ASSERT_TRUE(obs.wait_for([&] { return obs.status().reconnects[1] > reconnects_before_cut && obs.status().connected[1]; }, 10.0))
      << "no reconnect after the connection was cut\n" << control.err();
  EXPECT_GT(obs.status().safe_stops, stops_before_cut);
  EXPECT_NE(control.err().find("[rtde ur10e] link down"), std::string::npos);
  const std::uint64_t c_cut = obs.status().cycle;
  ASSERT_TRUE(obs.wait_for([&] { return obs.status().cycle > c_cut + 250; }, 5.0));

  // the UR10e's controller dies (simulator killed) → safe stop of the UR5e; back → reconnect, resume
  const std::uint32_t stops_before = obs.status().safe_stops;
  sim10.stop(SIGKILL);
  ASSERT_TRUE(obs.wait_for([&] { return obs.status().connected.size() == 2 && !obs.status().connected[1]; }, 3.0));
  ASSERT_TRUE(obs.wait_for([&] { return obs.status().safe_stops > stops_before; }, 2.0));
  // the UR5e (still connected) decelerates and holds still: 0.5 … 0.8 s after the drop
  obs.wait_for([] { return false; }, 0.5);
  obs.reset_arm0_speed();
  obs.wait_for([] { return false; }, 0.3);
  const double ur5e_speed_while_stopped = obs.arm0_speed_max();
  const std::uint64_t ur5e_samples_while_stopped = obs.arm0_samples();
  start_ursim(sim10, 1, p10, logs + "_ursim_ur10e_2");
  ASSERT_TRUE(obs.wait_for([&] { return obs.status().connected[1] && obs.status().reconnects.size() == 2 && obs.status().reconnects[1] >= 1; },
                           15.0))
      << "no reconnect\n" << control.err();
  const std::uint64_t c2 = obs.status().cycle;
  ASSERT_TRUE(obs.wait_for([&] { return obs.status().cycle > c2 + 750; }, 5.0));
  SEMSAFE_EXPECT_PACED(EXPECT_TRUE(obs.status().connected[0] && obs.status().connected[1]));  // no watchdog drop

  // every process stopped
  EXPECT_EQ(semantic.stop(SIGTERM), 0);
  EXPECT_EQ(control.stop(SIGTERM), 0);
  peer.stop();
  EXPECT_EQ(sim5.stop(SIGTERM), 0);
  EXPECT_EQ(sim10.stop(SIGTERM), 0);
  const nlohmann::json s = semsafe::testing::parse_summary(control);
  ASSERT_TRUE(s.is_object()) << control.out() << control.err();
  const std::string o5 = sim5.out(), o10 = sim10.out();
  std::printf("[e2e %s] %s\n[e2e] judge: %llu joint-state pairs, C_sem min h %.2e, violations %llu; UR5e TCP (%.3f, %.3f, %.3f) -> (%.3f, %.3f, %.3f)\n"
              "[e2e] ursim ur5e: %s[e2e] ursim ur10e: %s",
              level.c_str(), s.dump().c_str(), static_cast<unsigned long long>(obs.judged()), obs.h_sem_min(), static_cast<unsigned long long>(obs.violations()),
              obs.first_tcp0().x(), obs.first_tcp0().y(), obs.first_tcp0().z(), obs.last_tcp0().x(), obs.last_tcp0().y(), obs.last_tcp0().z(),
              o5.substr(o5.find("stopped")).c_str(), o10.substr(o10.find("stopped")).c_str());

  // 500 Hz held
  SEMSAFE_EXPECT_PACED(EXPECT_GT(s["cycles"].get<double>(), 4500));
  SEMSAFE_EXPECT_PACED(EXPECT_NEAR(s["period_mean_us"].get<double>(), 2000.0, 40.0));  // within 2 % (a stall is not caught up: it lengthens the mean)
  semsafe::testing::expect_deadline_misses_within(s, peer, "e2e");
  // zero Sem-CBF violations
  EXPECT_EQ(s["sem_violation_cycles"].get<int>(), 0);
  SEMSAFE_EXPECT_PACED(EXPECT_GT(s["fresh_cycles"].get<int>(), 2000));
  SEMSAFE_EXPECT_PACED(EXPECT_GT(obs.judged(), 300u));
  EXPECT_EQ(obs.violations(), 0u) << obs.verdict();
  // every violation the judge finds in any category was flagged by the node (slack, fallback,
  // stale): none silent. (At the velocity level over RTDE the judge finds the held cup and the
  // gripper a few mm into the UR5e's own forearm while the scene is stale, every such step under
  // slack: printed here, an open finding.)
  EXPECT_EQ(obs.silent(), 0u) << obs.verdict();
  std::printf("[e2e %s] the judge:\n%s", level.c_str(), obs.verdict().c_str());
  // ... and the rule was binding, not vacuous: the cup came within 1 cm of the prism
  SEMSAFE_EXPECT_PACED(EXPECT_LT(s["h_sem_min_fresh"].get<double>(), 0.01));
  // (the judge measures not_above on the exact footprint polygon; the filter's row is the more
  // conservative one: the judge's smallest value lies up to ~1.3 cm above the node's)
  SEMSAFE_EXPECT_PACED(EXPECT_LT(obs.h_sem_min(), 0.02));
  // faults: counted and handled
  EXPECT_GE(s["scenes_rejected"].get<int>(), 1);
  EXPECT_GE(s["commands_rejected"].get<int>(), 1);
  EXPECT_GT(s["stale_cycles"].get<int>(), 250);
  EXPECT_GE(s["safe_stops"].get<int>(), 1);
  EXPECT_GT(s["link_down_cycles"].get<int>(), 0);
  EXPECT_GE(s["reconnects"][1].get<int>(), 2);
  EXPECT_GE(s["safe_stops"].get<int>(), 2);
  SEMSAFE_EXPECT_PACED(EXPECT_EQ(s["reconnects"][0].get<int>(), 0));
  EXPECT_EQ(s["invalid_steps"].get<int>(), 0);
  EXPECT_GE(ursim_counter(o5, "rejected") + ursim_counter(o5, "framing errors"), 2u) << o5;
  std::printf("[e2e] UR5e max |qd| 0.5-0.8 s after the UR10e link dropped: %.2e rad/s (%llu joint states)\n", ur5e_speed_while_stopped,
              static_cast<unsigned long long>(ur5e_samples_while_stopped));
  EXPECT_GT(ur5e_samples_while_stopped, 5u);
  EXPECT_LT(ur5e_speed_while_stopped, 1e-2);
  // the task ran: the cup moved towards the target and stopped short of the laptop's prism
  const Vec3 target(0.6, 0.3, 0.3);
  SEMSAFE_EXPECT_PACED(EXPECT_GT((obs.first_tcp0() - target).norm() - (obs.last_tcp0() - target).norm(), 0.05));
}

INSTANTIATE_TEST_SUITE_P(Levels, DdsEndToEnd, ::testing::Values(std::string("velocity"), std::string("torque")),
                         [](const auto& info) { return info.param; });

}  // namespace
