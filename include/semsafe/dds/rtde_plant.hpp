#pragma once
// semsafe::dds::RtdeArmPlant — one UR arm (a UR controller or semsafe-ursim) over RTDE, through
// semsafe::rtde::ArmConnection (src/rtde), as a plant of the control node. Built when src/rtde is
// (SEMSAFE_DDS_HAVE_RTDE).
//
// An I/O thread per arm owns the ArmConnection (it is single-threaded by contract) and runs at the
// controller's clock: it blocks on each 500 Hz data package, leaves (q, q̇, arrival time) in a
// TripleBuffer for the control thread, and writes the control thread's latest command (or an idle
// command while a safe stop is requested; an idle command also re-arms a tripped watchdog).
// The control thread's read()/write() only touch the triple buffers: wait-free, no allocation,
// no system call. read() reports the link down when the connection closed or no package arrived
// for `stale_after_s` (default 20 ms = 10 packages); the I/O thread then reconnects by itself
// (ArmConnection::reconnect: bounded attempts with backoff, repeated 0.2 s apart) and the link
// is up again with the next package.
#include <atomic>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "semsafe/dds/plant.hpp"
#include "semsafe/rtde/arm_connection.hpp"
#include "semsafe/util/triple_buffer.hpp"

namespace semsafe::dds {

class RtdeArmPlant final : public ArmPlant {
 public:
  // Connects (throws semsafe::Error naming the step) and starts the I/O thread. Velocity level →
  // speedj, torque level → direct_torque (refused unless the controller supports it).
  RtdeArmPlant(std::string name, const rtde::ArmOptions& options, FilterLevel level, double stale_after_s = 0.02);
  ~RtdeArmPlant() override;  // idle command, program stopped, thread joined

  int dof() const noexcept override { return 6; }
  bool read(Eigen::Ref<Eigen::VectorXd> q, Eigen::Ref<Eigen::VectorXd> qd) noexcept override;
  bool write(const Eigen::Ref<const Eigen::VectorXd>& command) noexcept override;
  void safe_stop() noexcept override;
  bool connected() const noexcept override;
  bool try_reconnect() override { return false; }  // the I/O thread reconnects by itself
  std::uint64_t reconnects() const noexcept override { return reconnects_.load(); }
  std::uint64_t rejected_packets() const noexcept override { return rejected_.load(); }
  std::string describe() const override;

 private:
  struct State {
    std::array<double, 6> q{}, qd{};
    std::int64_t arrival_ns = 0;
  };
  struct Command {
    std::uint64_t seq = 0;
    bool stop = true;
    std::array<double, 6> values{};
  };
  void io_loop() noexcept;

  std::string name_;
  rtde::ArmOptions options_;
  FilterLevel level_;
  std::int64_t stale_after_ns_;
  rtde::ArmConnection arm_;
  semantics::TripleBuffer<State> state_;
  semantics::TripleBuffer<Command> command_;
  std::uint64_t seq_ = 0;  // control thread
  std::atomic<bool> up_{false}, quit_{false};
  std::atomic<std::uint64_t> rejected_{0}, reconnects_{0};
  std::thread io_;
};

// One plant per robot of `cell` from specs "NAME=HOST:RTDE_PORT[,SCRIPT_PORT]" (script port
// default 30002). Every robot needs a spec. A controller that refuses the connection is retried
// for up to 10 s (it may still be starting). Throws semsafe::Error.
std::vector<std::unique_ptr<ArmPlant>> make_rtde_plants(const Cell& cell, const std::vector<std::string>& specs, FilterLevel level,
                                                        double period_s);

}  // namespace semsafe::dds
