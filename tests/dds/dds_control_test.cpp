// ControlNode in-process (simulated arms, a private DDS domain): the control thread allocates
// nothing over fresh, rejected and stale scenes; a dropped link brings the other arm to rest and
// the loop resumes after the reconnect.
#include <gtest/gtest.h>

#include <memory>
#include <thread>

#include "alloc_counter.hpp"
#include "pacing.hpp"
#include "process.hpp"
#include "semsafe/dds/control.hpp"
#include "semsafe/dds/convert.hpp"
#include "semsafe/dds/transport.hpp"
#include "semsafe/model.hpp"
#include "semsafe/rules.hpp"
#include "paths.hpp"

using namespace semsafe;
using namespace semsafe::dds;

namespace {

const Cell& cell() {
  static const Cell c = Cell::from_json_file(semsafe::testing::model_path("cells/dual_ur.json"));
  return c;
}

Eigen::VectorXd home() {
  Eigen::VectorXd q(6);
  q << 0.0, -1.6, 1.6, -1.6, -1.6, 0.0;
  return q;
}

// A simulated arm whose link can be cut from the test; once cut it is down until the node's
// supervisor reconnects it (try_reconnect succeeds only after the test restored the line).
class FlakyPlant final : public ArmPlant {
 public:
  explicit FlakyPlant(const Model& m) : inner_(m, FilterLevel::kVelocity, 0.002, home()) {}
  int dof() const noexcept override { return 6; }
  bool read(Eigen::Ref<Eigen::VectorXd> q, Eigen::Ref<Eigen::VectorXd> qd) noexcept override { return link && inner_.read(q, qd); }
  bool write(const Eigen::Ref<const Eigen::VectorXd>& c) noexcept override { return link && inner_.write(c); }
  void safe_stop() noexcept override { inner_.safe_stop(); }
  bool connected() const noexcept override { return link; }
  bool try_reconnect() override {
    if (line_cut) return false;
    link = true;
    return true;
  }
  std::string describe() const override { return "flaky simulator"; }
  void cut() {
    line_cut = true;
    link = false;
  }
  void restore() { line_cut = false; }
  std::atomic<bool> link{true}, line_cut{false};

 private:
  SimArmPlant inner_;
};

// A simulated arm whose sensor can be made to report NaN joint velocities from the test.
class PoisonablePlant final : public ArmPlant {
 public:
  explicit PoisonablePlant(const Model& m) : inner_(m, FilterLevel::kVelocity, 0.002, home()) {}
  int dof() const noexcept override { return 6; }
  bool read(Eigen::Ref<Eigen::VectorXd> q, Eigen::Ref<Eigen::VectorXd> qd) noexcept override {
    const bool ok = inner_.read(q, qd);
    if (poison) qd.setConstant(std::numeric_limits<double>::quiet_NaN());
    return ok;
  }
  bool write(const Eigen::Ref<const Eigen::VectorXd>& c) noexcept override { return inner_.write(c); }
  void safe_stop() noexcept override { inner_.safe_stop(); }
  bool connected() const noexcept override { return true; }
  bool try_reconnect() override { return true; }
  std::string describe() const override { return "simulator with a poisonable sensor"; }
  std::atomic<bool> poison{false};

 private:
  SimArmPlant inner_;
};

struct Publisher {
  Participant p;
  dds_entity_t scene_w, command_w, joint_r;
  semantics::Scene scene;
  semantics::MergedRules rules;
  explicit Publisher(int domain) : p(domain, default_loopback_config()) {
    scene_w = p.create_writer(Topic::kScene);
    command_w = p.create_writer(Topic::kCommand);
    joint_r = p.create_reader(Topic::kJointState);
    scene = semantics::load_scene_file(semsafe::testing::model_path("scenes/table4_electronics.json"), semantics::SceneLimits::for_cell(cell()));
    std::vector<semantics::SourcedRules> src{{semantics::RuleSource::kBuiltIn, "builtin", semantics::builtin_rules(scene)}};
    rules = semantics::merge_rules(src, scene);
  }
  void scene_sample(std::uint64_t serial, bool malformed = false) {
    SceneSample s;
    encode_scene(scene, rules, "test", serial, wall_clock_ns(), s);
    if (malformed) s.msg.grasps._buffer[0].arm = 9;
    ASSERT_EQ(dds_write(scene_w, &s.msg), DDS_RETCODE_OK);
  }
  void command(int arm, const Vec3& p_tcp, std::uint64_t reset_serial = 0) {
    ArmCommand c;
    c.arm = arm;
    c.serial = 1 + reset_serial;
    c.reset_serial = reset_serial;
    c.active = true;
    c.num_waypoints = 1;
    c.waypoints[0].tcp.linear() = Eigen::Vector3d(1, -1, -1).asDiagonal();
    c.waypoints[0].tcp.translation() = p_tcp;
    CommandSample cs;
    encode_command(c, cs);
    ASSERT_EQ(dds_write(command_w, &cs.msg), DDS_RETCODE_OK);
  }
  // ‖q̇‖ of arm 0 in the latest JointState (−1 when none arrived)
  double arm0_speed() {
    double v = -1.0;
    take_each<semsafe_msg_JointState>(joint_r, [&](const semsafe_msg_JointState& m, const dds_sample_info_t&) {
      if (m.arm != 0) return;
      double s = 0;
      for (std::uint32_t j = 0; j < m.qd._length; ++j) s += m.qd._buffer[j] * m.qd._buffer[j];
      v = std::sqrt(s);
    });
    return v;
  }
};

TEST(DdsControl, ControlThreadAllocatesNothingThroughFreshRejectedAndStaleScenes) {
  ASSERT_TRUE(semsafe::testing::interposer_active());
  const int domain = semsafe::testing::unique_domain_id(41);
  Publisher pub(domain);
  std::vector<std::unique_ptr<ArmPlant>> plants;
  for (const CellRobot& r : cell().robots) plants.push_back(std::make_unique<SimArmPlant>(r.model, FilterLevel::kVelocity, 0.002, home()));
  ControlOptions opt;
  opt.domain_id = domain;
  opt.realtime = false;
  opt.scene_max_age_s = 0.3;
  std::unique_ptr<semsafe::testing::AllocationScope> scope;
  std::uint64_t allocations = 999;
  opt.on_control_thread_start = [&] { scope = std::make_unique<semsafe::testing::AllocationScope>(); };
  opt.on_control_thread_end = [&] {
    allocations = scope->allocations();
    scope.reset();
  };
  ControlNode node(cell(), std::move(plants), opt);
  std::atomic<bool> stop{false};
  ControlSummary s;
  std::thread runner([&] { s = node.run(stop); });
  pub.command(0, Vec3(0.6, 0.3, 0.3));
  for (int k = 1; k <= 12; ++k) {  // 1.2 s of scenes at 10 Hz, one of them malformed
    pub.scene_sample(static_cast<std::uint64_t>(k), k == 6);
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(1200));  // stale
  stop = true;
  runner.join();
  std::printf("[control in-process] %s\n[control in-process] control-thread allocations: %llu\n", s.to_json().c_str(),
              static_cast<unsigned long long>(allocations));
  EXPECT_EQ(allocations, 0u);
  SEMSAFE_EXPECT_PACED(EXPECT_GT(s.cycles, 1000u));
  SEMSAFE_EXPECT_PACED(EXPECT_GT(s.fresh_cycles, 300u));
  SEMSAFE_EXPECT_PACED(EXPECT_GT(s.stale_cycles, 300u));
  EXPECT_EQ(s.scenes_rejected, 1u);
  EXPECT_EQ(s.scenes_received, 12u);
  EXPECT_EQ(s.commands_received, 1u);
  EXPECT_EQ(s.invalid_steps, 0u);
  EXPECT_EQ(s.sem_violation_cycles, 0u);
}

// A control node over `plants` on `domain` (table environment, no real-time request) running on
// its own thread until finish(), which returns its summary.
struct RunningNode {
  ControlNode node;
  std::atomic<bool> stop{false};
  ControlSummary summary;
  std::thread runner;
  static ControlOptions options(int domain) {
    ControlOptions opt;
    opt.domain_id = domain;
    opt.realtime = false;
    opt.environment.table = true;
    return opt;
  }
  RunningNode(int domain, std::vector<std::unique_ptr<ArmPlant>> plants) : node(cell(), std::move(plants), options(domain)) {
    runner = std::thread([this] { summary = node.run(stop); });
  }
  const ControlSummary& finish() {
    stop = true;
    if (runner.joinable()) runner.join();
    return summary;
  }
  ~RunningNode() { finish(); }
};

TEST(DdsControl, DroppedLinkBringsTheOtherArmToRestAndTheLoopResumes) {
  const int domain = semsafe::testing::unique_domain_id(43);
  Publisher pub(domain);
  auto a0 = std::make_unique<FlakyPlant>(cell().robots[0].model);
  auto a1 = std::make_unique<FlakyPlant>(cell().robots[1].model);
  FlakyPlant* flaky = a1.get();
  std::vector<std::unique_ptr<ArmPlant>> plants;
  plants.push_back(std::move(a0));
  plants.push_back(std::move(a1));
  RunningNode run(domain, std::move(plants));
  pub.scene_sample(1);
  pub.command(0, Vec3(0.3, -0.4, 0.45));  // a target the UR5e swings towards for a while
  double moving = 0.0;
  for (int i = 0; i < 60; ++i) {  // 0.6 s
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    moving = std::max(moving, pub.arm0_speed());
  }
  flaky->cut();
  const auto t_cut = std::chrono::steady_clock::now();
  std::this_thread::sleep_for(std::chrono::milliseconds(600));
  double resting = 0.0;
  for (int i = 0; i < 40; ++i) {  // 0.6 … 1.0 s after the drop
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    resting = std::max(resting, pub.arm0_speed());
  }
  flaky->restore();
  const double down_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_cut).count();
  std::this_thread::sleep_for(std::chrono::milliseconds(600));
  double moving_again = 0.0;
  for (int i = 0; i < 40; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    moving_again = std::max(moving_again, pub.arm0_speed());
  }
  const ControlSummary& s = run.finish();
  std::printf("[control in-process] %s\n[control in-process] UR5e |qd| before the drop %.3f, 0.6-1.0 s after it %.2e, after the reconnect %.3f rad/s\n",
              s.to_json().c_str(), moving, resting, moving_again);
  EXPECT_GT(moving, 0.05);
  EXPECT_GE(resting, 0.0);  // joint states kept arriving during the drop
  EXPECT_LT(resting, 1e-3);
  EXPECT_GT(moving_again, 0.02);
  EXPECT_EQ(s.safe_stops, 1u);
  // the link was down for down_s (≈ 1 s; this test thread is not real-time, so under load its
  // sleeps run long — measured, not assumed), plus the supervisor's reconnect, retried every 0.2 s
  const double down_cycles = static_cast<double>(s.link_down_cycles);
  std::printf("[control in-process] link down %.3f s by the test's clock: %.0f link-down cycles (%.3f s at 500 Hz)\n", down_s, down_cycles,
              down_cycles / 500.0);
  SEMSAFE_EXPECT_PACED(EXPECT_GE(down_cycles, 0.9 * 500.0 * down_s));
  SEMSAFE_EXPECT_PACED(EXPECT_LE(down_cycles, 500.0 * (down_s + 0.25)));
  ASSERT_EQ(s.reconnects.size(), 2u);
  EXPECT_EQ(s.reconnects[0], 0u);
  EXPECT_EQ(s.reconnects[1], 1u);
}

// A sensor fault latches the filter's protective stop; the arm comes to rest and stays there after
// the fault is gone, until a command carries a reset request; then it moves again. The latch and
// the reset are counted in the summary.
TEST(DdsControl, AProtectiveStopHoldsUntilACommandResetsIt) {
  const int domain = semsafe::testing::unique_domain_id(44);
  Publisher pub(domain);
  auto a0 = std::make_unique<PoisonablePlant>(cell().robots[0].model);
  PoisonablePlant* sensor = a0.get();
  std::vector<std::unique_ptr<ArmPlant>> plants;
  plants.push_back(std::move(a0));
  plants.push_back(std::make_unique<SimArmPlant>(cell().robots[1].model, FilterLevel::kVelocity, 0.002, home()));
  RunningNode run(domain, std::move(plants));
  pub.scene_sample(1);
  const Vec3 target(0.3, -0.4, 0.45);
  pub.command(0, target);
  auto max_speed = [&](int ms) {
    double v = 0.0;
    for (int i = 0; i < ms / 10; ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
      v = std::max(v, pub.arm0_speed());
    }
    return v;
  };
  const double moving = max_speed(400);
  sensor->poison = true;  // 0.2 s of NaN velocities: 100 rejected steps, the latch needs 25
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  sensor->poison = false;
  std::this_thread::sleep_for(std::chrono::milliseconds(400));
  const double latched = max_speed(300);  // the sensor is fine again, the stop holds
  pub.command(0, target, /*reset_serial=*/1);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  const double moving_again = max_speed(300);
  pub.command(0, target, /*reset_serial=*/1);  // the same request again resets nothing
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  const ControlSummary& s = run.finish();
  std::printf("[control in-process] %s\n[control in-process] UR5e |qd| before the fault %.3f, latched %.2e, after the reset %.3f rad/s\n",
              s.to_json().c_str(), moving, latched, moving_again);
  EXPECT_GT(moving, 0.05);
  EXPECT_GE(latched, 0.0);  // joint states kept arriving
  EXPECT_LT(latched, 1e-3);
  EXPECT_GT(moving_again, 0.02);
  EXPECT_EQ(s.protective_stops, 1u);
  EXPECT_EQ(s.protective_stop_resets, 1u);
  EXPECT_GE(s.invalid_steps, 25u);
}

}  // namespace
