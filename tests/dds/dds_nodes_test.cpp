// Two processes on loopback with the shipped Cyclone config: semsafe-semantic-node publishes the
// Table 4 {laptop, electronics} scene and the UR5e's nominal target (right above the laptop);
// semsafe-control-node (in-process simulated arms) runs the filter at 500 Hz. The test observes
// the status and joint states over DDS, judges every category independently, and exercises the faults of
// the DDS side: a malformed scene and command sample (rejected, counted, loop unaffected), the
// semantic node killed (conservative mode) and restarted (recovery).
#include <gtest/gtest.h>

#include "node_harness.hpp"
#include "pacing.hpp"
#include "wakeup_peer.hpp"

using namespace semsafe;
using semsafe::testing::Observer;
using semsafe::testing::Process;

namespace {

constexpr const char* kScene = "scenes/table4_electronics.json";

std::vector<std::string> semantic_args(int domain) {
  return {SEMSAFE_SEMANTIC_NODE, "--scene", semsafe::testing::model_path(kScene), "--domain", std::to_string(domain), "--rate", "5",
          "--target", "ur5e:0.6,0.3,0.3"};
}

TEST(DdsNodes, SemanticToControlOnLoopbackWithFaults) {
  const int domain = semsafe::testing::unique_domain_id(11);
  const std::string logs = semsafe::testing::log_dir() + "/nodes_" + std::to_string(domain);
  Observer obs(domain, kScene);
  semsafe::testing::WakeupPeer peer;  // the platform's late wake-ups while the node runs
  Process control({SEMSAFE_CONTROL_NODE, "--plant", "sim", "--level", "velocity", "--domain", std::to_string(domain), "--scene-max-age", "0.5"},
                  logs + "_control");
  Process semantic(semantic_args(domain), logs + "_semantic");

  // 1. scene arrives: the filter runs with a fresh scene
  ASSERT_TRUE(obs.wait_for([&] { return obs.status().seen && !obs.status().stale && obs.status().scene_sequence > 0; }, 15.0))
      << "no fresh scene reached the control node\n" << control.err() << semantic.err();
  const std::uint64_t seq_before = obs.status().scene_sequence;

  // 2. malformed samples: rejected and counted, the loop keeps its fresh scene
  obs.inject_malformed();
  ASSERT_TRUE(obs.wait_for([&] { return obs.status().scenes_rejected >= 1 && obs.status().commands_rejected >= 1; }, 5.0))
      << control.err();
  const std::uint64_t cycle_at_reject = obs.status().cycle;
  ASSERT_TRUE(obs.wait_for([&] { return obs.status().cycle > cycle_at_reject + 250; }, 5.0));
  EXPECT_FALSE(obs.status().stale);
  EXPECT_GT(obs.status().scene_sequence, seq_before);  // the good stream continues
  EXPECT_NE(control.err().find("rejected scene sample: scene objects[0].vertices[0]: not finite"), std::string::npos) << control.err();

  // 3. the semantic node dies: conservative mode within the max age (+ status period)
  ASSERT_TRUE(obs.wait_for([&] { return obs.status().cycle > cycle_at_reject + 1000; }, 5.0));  // let the arm reach the rule boundary
  semantic.stop(SIGKILL);
  const auto killed = std::chrono::steady_clock::now();
  ASSERT_TRUE(obs.wait_for([&] { return obs.status().stale; }, 3.0)) << "no conservative mode after the semantic node died";
  const double to_stale = std::chrono::duration<double>(std::chrono::steady_clock::now() - killed).count();
  const std::uint64_t stale_seq = obs.status().scene_sequence;
  ASSERT_TRUE(obs.wait_for([&] { return obs.status().stale_cycles > 500; }, 5.0));

  // 4. restarted: recovery with a new scene
  semantic.start(semantic_args(domain), logs + "_semantic2");
  ASSERT_TRUE(obs.wait_for([&] { return !obs.status().stale && obs.status().scene_sequence > stale_seq; }, 15.0))
      << "no recovery after the restart\n" << semantic.err();
  const std::uint64_t cycle_recovered = obs.status().cycle;
  ASSERT_TRUE(obs.wait_for([&] { return obs.status().cycle > cycle_recovered + 500; }, 5.0));

  // 5. stop both cleanly (SIGTERM → exit 0, summary printed)
  EXPECT_EQ(semantic.stop(SIGTERM), 0);
  EXPECT_EQ(control.stop(SIGTERM), 0);
  peer.stop();
  const nlohmann::json s = semsafe::testing::parse_summary(control);
  ASSERT_TRUE(s.is_object()) << control.out() << control.err();
  std::printf("[two-process] %s\n[two-process] stale %.2f s after the kill; observer judged %llu joint-state pairs, C_sem min h %.2e, "
              "violations %llu; UR5e TCP at (%.3f, %.3f, %.3f)\n",
              s.dump().c_str(), to_stale, static_cast<unsigned long long>(obs.judged()), obs.h_sem_min(),
              static_cast<unsigned long long>(obs.violations()), obs.last_tcp0().x(), obs.last_tcp0().y(), obs.last_tcp0().z());

  // 500 Hz held: mean period within 2 % of 2 ms, at most 1 % of the cycles late by more than a period
  SEMSAFE_EXPECT_PACED(EXPECT_GT(s["cycles"].get<double>(), 2000));
  SEMSAFE_EXPECT_PACED(EXPECT_NEAR(s["period_mean_us"].get<double>(), 2000.0, 40.0));  // within 2 % (a stall is not caught up: it lengthens the mean)
  semsafe::testing::expect_deadline_misses_within(s, peer, "two-process");
  // faults counted, never applied
  EXPECT_GE(s["scenes_rejected"].get<int>(), 1);
  EXPECT_GE(s["commands_rejected"].get<int>(), 1);
  EXPECT_EQ(s["invalid_steps"].get<int>(), 0);
  EXPECT_GT(s["stale_cycles"].get<int>(), 500);
  EXPECT_GE(s["liveliness_lost"].get<int>() + s["deadline_missed_events"].get<int>(), 1);
  // zero Sem-CBF violations: by the node's filter on fresh-scene cycles and by the independent judge
  EXPECT_EQ(s["sem_violation_cycles"].get<int>(), 0);
  SEMSAFE_EXPECT_PACED(EXPECT_GT(obs.judged(), 200u));
  EXPECT_EQ(obs.violations(), 0u) << obs.verdict();
  EXPECT_EQ(obs.violations_all(), 0u) << obs.verdict();  // every category, by the judge
  EXPECT_EQ(obs.silent(), 0u) << obs.verdict();
  SEMSAFE_EXPECT_PACED(EXPECT_LT(obs.h_sem_min(), 0.01));  // the rule was binding: the cup came within 1 cm of the prism
  SEMSAFE_EXPECT_PACED(EXPECT_LT(s["h_sem_min_fresh"].get<double>(), 0.01));
  // and the task ran: the UR5e carried the cup from its start towards the target above the laptop
  // (it stops at the not_above boundary, so it gets closer but not there)
  const Vec3 target(0.6, 0.3, 0.3);
  const double progress = (obs.first_tcp0() - target).norm() - (obs.last_tcp0() - target).norm();
  std::printf("[two-process] UR5e TCP progress towards the target %.3f m, remaining %.3f m\n", progress, (obs.last_tcp0() - target).norm());
  SEMSAFE_EXPECT_PACED(EXPECT_GT(progress, 0.05));
  EXPECT_GT((obs.last_tcp0() - target).norm(), 0.05);
}

TEST(DdsNodes, NodesRejectBadOptionsAndFiles) {
  Process a({SEMSAFE_SEMANTIC_NODE, "--scene", "/nonexistent.json"}, semsafe::testing::log_dir() + "/bad_scene");
  while (a.running()) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  EXPECT_EQ(a.exit_code(), 1);
  EXPECT_NE(a.err().find("nonexistent"), std::string::npos) << a.err();
  Process b({SEMSAFE_CONTROL_NODE, "--level", "sideways"}, semsafe::testing::log_dir() + "/bad_level");
  while (b.running()) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  EXPECT_EQ(b.exit_code(), 2);
  Process c({SEMSAFE_CONTROL_NODE, "--domain", "999", "--seconds", "1"}, semsafe::testing::log_dir() + "/bad_domain");
  while (c.running()) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  EXPECT_EQ(c.exit_code(), 1);
  EXPECT_NE(c.err().find("domain id 999"), std::string::npos) << c.err();
}

}  // namespace
