#pragma once
// Shared by the multi-process tests: an observer on the test's DDS domain that follows the
// control node's FilterStatus, judges every received JointState pair (both arms of one control
// cycle) with the independent judge (judge/: KDL, FCL, the rule definitions; the scene file as the
// ground truth) with the node's latest status as the filter's report, and can inject malformed
// scene / command samples.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <functional>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>

#include "judge.hpp"
#include "process.hpp"
#include "semsafe/dds/convert.hpp"
#include "semsafe/dds/transport.hpp"
#include "semsafe/dynamics.hpp"
#include "semsafe/filter.hpp"
#include "semsafe/model.hpp"
#include "paths.hpp"

namespace semsafe::testing {

inline const Cell& dds_cell() {
  static const Cell c = Cell::from_json_file(model_path("cells/dual_ur.json"));
  return c;
}

struct StatusView {
  bool seen = false;
  std::uint64_t cycle = 0, scene_sequence = 0, scenes_received = 0, scenes_rejected = 0, commands_rejected = 0, liveliness_lost = 0;
  std::uint64_t deadline_misses = 0, stale_cycles = 0;
  bool stale = true;
  std::vector<bool> connected;
  std::vector<std::uint64_t> reconnects, rejected_packets;
  std::uint32_t safe_stops = 0;
  double period_mean_us = 0;
};

class Observer {
 public:
  Observer(int domain, const std::string& scene_file)
      : participant_(domain, dds::default_loopback_config()) {
    status_reader_ = participant_.create_reader(dds::Topic::kStatus);
    joint_reader_ = participant_.create_reader(dds::Topic::kJointState);
    scene_writer_ = participant_.create_writer(dds::Topic::kScene);
    command_writer_ = participant_.create_writer(dds::Topic::kCommand);
    scene_ = semantics::load_scene_file(model_path(scene_file), semantics::SceneLimits::for_cell(dds_cell()));
    std::vector<semantics::SourcedRules> src{{semantics::RuleSource::kBuiltIn, "builtin", semantics::builtin_rules(scene_)}};
    rules_ = semantics::merge_rules(src, scene_);
    // the control node's default settings
    judge_ = std::make_unique<judge::Judge>(model_path("cells/dual_ur.json"), scene_, rules_, Environment{},
                                            judge::options_for(FilterSettings{}, FilterLevel::kVelocity));
    q_ = Eigen::VectorXd::Zero(judge_->dof());
    qd_ = Eigen::VectorXd::Zero(judge_->dof());
    have_.assign(2, 0);
  }

  // Takes everything available; judges complete joint-state pairs.
  void poll() {
    dds::take_each<semsafe_msg_FilterStatus>(status_reader_, [&](const semsafe_msg_FilterStatus& m, const dds_sample_info_t&) {
      StatusView& s = status_;
      s.seen = true;
      s.cycle = m.cycle;
      s.scene_sequence = m.scene_sequence;
      s.scenes_received = m.scenes_received;
      s.scenes_rejected = m.scenes_rejected;
      s.commands_rejected = m.commands_rejected;
      s.liveliness_lost = m.liveliness_lost;
      s.deadline_misses = m.deadline_misses;
      s.stale_cycles = m.stale_cycles;
      s.stale = m.scene_stale;
      s.period_mean_us = m.period_mean_us;
      s.safe_stops = m.safe_stops;
      for (std::size_t c = 0; c < 4; ++c) report_.h_min[c] = m.h_min[c];
      report_.present = true;
      report_.outcome = m.outcome;
      // flagged: a rejected step, a slack or fallback cycle or a stale cycle since the last status
      report_.flagged = m.step_status != 0 || m.scene_stale || m.stale_cycles != last_stale_ ||
                        m.outcome_counts[static_cast<int>(FilterOutcome::kSlack)] != last_slack_ ||
                        m.outcome_counts[static_cast<int>(FilterOutcome::kFallback)] != last_fallback_;
      last_stale_ = m.stale_cycles;
      last_slack_ = m.outcome_counts[static_cast<int>(FilterOutcome::kSlack)];
      last_fallback_ = m.outcome_counts[static_cast<int>(FilterOutcome::kFallback)];
      s.connected.assign(m.arm_connected._buffer, m.arm_connected._buffer + m.arm_connected._length);
      s.reconnects.assign(m.arm_reconnects._buffer, m.arm_reconnects._buffer + m.arm_reconnects._length);
      s.rejected_packets.assign(m.arm_rejected_packets._buffer, m.arm_rejected_packets._buffer + m.arm_rejected_packets._length);
    });
    dds::take_each<semsafe_msg_JointState>(joint_reader_, [&](const semsafe_msg_JointState& m, const dds_sample_info_t&) {
      if (m.arm < 0 || m.arm > 1 || m.q._length != 6 || !m.connected) return;
      if (m.arm == 0) {
        double v = 0.0;
        for (int j = 0; j < 6; ++j) v += m.qd._buffer[j] * m.qd._buffer[j];
        arm0_speed_max_ = std::max(arm0_speed_max_, std::sqrt(v));
        ++arm0_samples_;
      }
      for (int j = 0; j < 6; ++j) {
        q_[6 * m.arm + j] = m.q._buffer[j];
        qd_[6 * m.arm + j] = m.qd._buffer[j];
      }
      cycle_[m.arm] = m.cycle;
      have_[static_cast<std::size_t>(m.arm)] = 1;
      if (have_[0] && have_[1] && cycle_[0] == cycle_[1]) {
        // no status yet: no filter report to be silent against
        const double t = 0.002 * static_cast<double>(m.cycle);
        judge_->observe(q_.data(), qd_.data(), nullptr, t, status_.seen ? report_ : judge::FilterReport{});
        judged_cycle_.push_back({m.cycle, status_.safe_stops, status_.stale});
        const double h = category_min(3);
        ++judged_;
        h_sem_min_ = std::min(h_sem_min_, h);
        const Model& m0 = dds_cell().robots[0].model;
        Data d(m0);
        forward_kinematics(m0, d, q_.head(6));
        last_tcp0_ = d.frame[static_cast<std::size_t>(m0.require_frame("tcp"))].translation();
        if (judged_ == 1) first_tcp0_ = last_tcp0_;
        have_.assign(2, 0);
      }
    });
  }

  // the smallest C_sem value of the last judged pair
  double category_min(int c) const {
    double v = std::numeric_limits<double>::infinity();
    const auto& cs = judge_->report().constraints;
    for (std::size_t i = 0; i < cs.size(); ++i)
      if (cs[i].category == c) v = std::min(v, judge_->values()[i]);
    return v;
  }

  // Polls until pred() holds or `timeout_s` passes; returns pred().
  bool wait_for(const std::function<bool()>& pred, double timeout_s) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    while (std::chrono::steady_clock::now() < end) {
      poll();
      if (pred()) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    poll();
    return pred();
  }

  // Publishes a scene whose first object has a NaN vertex (source "intruder"); and a command for
  // arm 7 (out of range).
  void inject_malformed() {
    dds::SceneSample s;
    encode_scene(scene_, rules_, "intruder", 1, dds::wall_clock_ns(), s);
    s.msg.objects._buffer[0].vertices._buffer[0].x = std::numeric_limits<double>::quiet_NaN();
    ASSERT_EQ(dds_write(scene_writer_, &s.msg), DDS_RETCODE_OK);
    dds::ArmCommand c;
    c.arm = 7;
    c.serial = 1;
    c.active = true;
    c.num_waypoints = 1;
    dds::CommandSample cs;
    encode_command(c, cs);
    ASSERT_EQ(dds_write(command_writer_, &cs.msg), DDS_RETCODE_OK);
  }

  const StatusView& status() const { return status_; }
  std::uint64_t judged() const { return judged_; }
  // judged pairs violating C_sem (the judge: value < −1e-4); in every category; silent ones
  std::uint64_t violations() const { return static_cast<std::uint64_t>(judge_->report().violating_steps[3]); }
  std::uint64_t violations_all() const {
    const auto& v = judge_->report().violating_steps;
    return static_cast<std::uint64_t>(v[0] + v[1] + v[2] + v[3]);
  }
  std::uint64_t silent() const { return static_cast<std::uint64_t>(judge_->report().silent_total()); }
  // the judge's summary, then the control cycle of each violated constraint's first violation
  std::string verdict() const {
    std::string out = judge_->report().describe();
    for (const judge::ConstraintStats& c : judge_->report().constraints) {
      if (c.violating_steps == 0 || c.first_step < 0 || static_cast<std::size_t>(c.first_step) >= judged_cycle_.size()) continue;
      const JudgedAt& at = judged_cycle_[static_cast<std::size_t>(c.first_step)];
      out += "  " + c.name + ": first at control cycle " + std::to_string(at.cycle) + " (safe stops so far " + std::to_string(at.safe_stops) +
             (at.stale ? ", stale scene" : "") + ")\n";
    }
    return out;
  }
  double h_sem_min() const { return h_sem_min_; }
  Vec3 last_tcp0() const { return last_tcp0_; }
  Vec3 first_tcp0() const { return first_tcp0_; }
  // max ‖q̇‖ of arm 0 over its joint states since the last reset, and their number
  void reset_arm0_speed() {
    arm0_speed_max_ = 0.0;
    arm0_samples_ = 0;
  }
  double arm0_speed_max() const { return arm0_speed_max_; }
  std::uint64_t arm0_samples() const { return arm0_samples_; }

 private:
  dds::Participant participant_;
  dds_entity_t status_reader_ = 0, joint_reader_ = 0, scene_writer_ = 0, command_writer_ = 0;
  semantics::Scene scene_;
  semantics::MergedRules rules_;
  std::unique_ptr<judge::Judge> judge_;
  judge::FilterReport report_;
  std::uint64_t last_stale_ = 0, last_slack_ = 0, last_fallback_ = 0;
  Eigen::VectorXd q_, qd_;
  std::vector<int> have_;
  std::uint64_t cycle_[2] = {0, 0};
  StatusView status_;
  std::uint64_t judged_ = 0;
  struct JudgedAt {
    std::uint64_t cycle;
    std::uint32_t safe_stops;
    bool stale;
  };
  std::vector<JudgedAt> judged_cycle_;
  double h_sem_min_ = std::numeric_limits<double>::infinity();
  Vec3 last_tcp0_ = Vec3::Zero(), first_tcp0_ = Vec3::Zero();
  double arm0_speed_max_ = 0.0;
  std::uint64_t arm0_samples_ = 0;
};

inline nlohmann::json parse_summary(const Process& p) {
  const std::string s = p.summary();
  if (s.empty()) return nlohmann::json();
  return nlohmann::json::parse(s, nullptr, false);
}

inline std::string log_dir() {
  const char* d = std::getenv("SEMSAFE_TEST_LOG_DIR");
  return d ? d : SEMSAFE_DDS_TEST_LOG_DIR;
}

}  // namespace semsafe::testing
