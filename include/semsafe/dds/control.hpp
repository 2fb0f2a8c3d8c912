#pragma once
// semsafe::dds — the control node (docs/evaluation.md, transport): a 500 Hz loop that reads every
// arm's state from its plant, takes the latest scene (lock-free) and nominal commands, runs the
// filter, writes the commands, and a DDS thread that feeds it and publishes joint states and the
// filter status.
//
// Threads
//   control (real time)  absolute-deadline loop on CLOCK_MONOTONIC (clock_nanosleep TIMER_ABSTIME);
//                        SCHED_FIFO + mlockall + CPU pinning when permitted (falls back cleanly,
//                        reported). Per cycle: read plants → SceneBuffer::acquire (inside the
//                        filter) → latest commands (TripleBuffer) → CellFilter::step → write.
//                        No allocation, no lock, no DDS call.
//   dds                  takes scenes (decode + validate → SceneBuffer::publish; malformed samples
//                        counted, never applied) and commands (→ TripleBuffer), watches the scene
//                        writer's liveliness / deadline, publishes JointState (100 Hz) and
//                        FilterStatus (20 Hz) from a snapshot the control thread leaves in a
//                        TripleBuffer.
//   supervisor           reconnects plants whose link is down (bounded attempts, 0.2 s apart).
//
// Faults
//   scene stream stops (semantic node dead): the scene ages past scene_max_age_s → the filter's
//   StalePolicy conservative mode (diagnostics.scene_stale); a new scene ends it.
//   an arm's link drops: every other arm gets safe_stop() each cycle, the dropped arm is
//   reconnected by the supervisor; the filter resumes once every arm reads again.
//   malformed scene / command sample: rejected and counted; the loop is unaffected.
//   a state the filter rejects (NaN, impossible velocity): the filter's braking command; after
//   protective_stop_after consecutive rejections its protective stop latches (FilterStatus
//   .protective_stop) and holds until a command carries a reset_serial larger than any seen.
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "semsafe/dds/plant.hpp"
#include "semsafe/dds/transport.hpp"
#include "semsafe/filter.hpp"
#include "semsafe/scene_buffer.hpp"

namespace semsafe::dds {

struct ControlOptions {
  std::string node_name = "control";
  FilterLevel level = FilterLevel::kVelocity;
  double rate_hz = 500.0;
  double scene_max_age_s = 0.5;     // older scene → conservative mode
  semantics::StalePolicy stale_policy{};
  int domain_id = 0;
  std::string dds_config;           // empty = shipped loopback config
  QosSettings qos{};
  double run_seconds = 0.0;         // 0 = until stop is requested
  bool realtime = true;             // try SCHED_FIFO / mlockall / pinning
  int rt_priority = 80;
  int cpu = -1;                     // pin the control thread to this CPU (−1 = no pinning)
  double joint_state_rate_hz = 100.0;
  double status_rate_hz = 20.0;
  Environment environment{};        // static environment of the filter (table etc.)
  // Called on the control thread right before its first cycle and right after its last one
  // (tests arm a per-thread allocation counter here). Empty = none.
  std::function<void()> on_control_thread_start, on_control_thread_end;
};

// Totals since start (also what the node prints as its summary line).
struct ControlSummary {
  std::uint64_t cycles = 0;
  double period_mean_us = 0.0, period_max_us = 0.0, period_min_us = 0.0;
  double step_mean_us = 0.0, step_max_us = 0.0;
  std::uint64_t deadline_misses = 0;  // cycles that woke more than one period after their deadline (= the two below)
  // ... because the previous cycle's own work (read, step, write) took longer than a period: the
  // node's fault (a slow step, a blocking plant) or preemption inside it
  std::uint64_t deadline_misses_overrun = 0;
  // ... otherwise: the thread was woken late, or is catching up after that (the platform: another
  // real-time task, a hypervisor stall, no real-time kernel)
  std::uint64_t deadline_misses_wakeup = 0;
  std::uint64_t scenes_received = 0, scenes_rejected = 0, commands_received = 0, commands_rejected = 0;
  std::uint64_t stale_cycles = 0, fresh_cycles = 0, liveliness_lost = 0, deadline_missed_events = 0;
  std::uint64_t sem_violation_cycles = 0;  // fresh-scene cycles with h(C_sem) < −1e-4
  double h_sem_min_fresh = 0.0;            // min h(C_sem) over fresh-scene cycles
  std::uint64_t outcome_counts[4] = {0, 0, 0, 0};
  std::uint64_t invalid_steps = 0;
  std::uint64_t link_down_cycles = 0, safe_stops = 0;
  // the filter's protective stop (consecutive rejected steps, e.g. a sensor fault): times it
  // latched, and reset requests applied (NominalCommand.reset_serial)
  std::uint64_t protective_stops = 0, protective_stop_resets = 0;
  std::vector<std::uint64_t> reconnects, rejected_packets;
  bool realtime_granted = false;
  std::string realtime_note;
  std::string to_json() const;
};

class ControlNode {
 public:
  // `plants`: one per robot of `cell`, in cell order. Set-up: allocates, may throw.
  ControlNode(const Cell& cell, std::vector<std::unique_ptr<ArmPlant>> plants, ControlOptions options);
  ~ControlNode();
  ControlNode(const ControlNode&) = delete;
  ControlNode& operator=(const ControlNode&) = delete;

  // Runs until `stop` becomes true (or run_seconds elapse); returns the summary.
  ControlSummary run(const std::atomic<bool>& stop);

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace semsafe::dds
