// semsafe-ursim: see include/semsafe/rtde/ursim.hpp. This file: construction (model, simulated
// arm, listening sockets), the arm's state as RTDE outputs, the server loop (network, 500 Hz tick)
// and the UrSim API. ursim_internal.hpp lists the other parts.
#include "semsafe/rtde/ursim.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <ctime>
#include <mutex>

#include "semsafe/error.hpp"
#include "semsafe/model.hpp"
#include "semsafe/sim.hpp"
#include "ursim_internal.hpp"

namespace semsafe::rtde {

using namespace ursim_detail;

namespace {

double now_s() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

}  // namespace

int UrSim::Impl::listen_on(const std::string& addr, std::uint16_t port, std::uint16_t& bound) {
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd < 0) throw Error(ErrorCode::kIo, std::string("semsafe-ursim: socket(): ") + std::strerror(errno));
  int one = 1;
  ::setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(port);
  if (::inet_pton(AF_INET, addr.c_str(), &a.sin_addr) != 1) {
    ::close(fd);
    throw Error(ErrorCode::kInvalidArgument, "semsafe-ursim: bind address '" + addr + "' is not an IPv4 address");
  }
  if (::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 || ::listen(fd, 16) != 0) {
    const int err = errno;
    ::close(fd);
    throw Error(ErrorCode::kIo, "semsafe-ursim: bind " + addr + ":" + std::to_string(port) + ": " + std::strerror(err));
  }
  socklen_t len = sizeof a;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  bound = ntohs(a.sin_port);
  return fd;
}

UrSim::Impl::Impl(const UrSimOptions& o) : opt(o) {
  input_owner.assign(table.inputs.size(), -1);
  std::vector<Model> models;
  if (!opt.cell_file.empty()) {
    Cell cell = Cell::from_json_file(opt.cell_file);
    if (opt.arm < 0 || opt.arm >= static_cast<int>(cell.robots.size()))
      throw Error(ErrorCode::kInvalidArgument, "semsafe-ursim: arm " + std::to_string(opt.arm) + " not in cell '" +
                                                   opt.cell_file + "' (" + std::to_string(cell.robots.size()) + " robots)");
    models.push_back(cell.robots[static_cast<std::size_t>(opt.arm)].model);
  } else {
    const std::string file = opt.robot_file.empty() ? shipped_models_dir() + "/robots/ur5e.json" : opt.robot_file;
    models.push_back(Model::from_json_file(file));
  }
  if (models[0].dof() != 6)
    throw Error(ErrorCode::kInvalidArgument, "semsafe-ursim: the arm has " + std::to_string(models[0].dof()) +
                                                 " joints; a UR controller has 6");
  base_inv = models[0].base().inverse();
  sim::ArmSettings as;
  as.mode = sim::ActuationMode::kVelocity;
  sim = std::make_unique<sim::CellSimulator>(models, sim::SimSettings{}, std::vector<sim::ArmSettings>{as});
  Eigen::VectorXd q0(6);
  for (int k = 0; k < 6; ++k) q0[k] = opt.q0[static_cast<std::size_t>(k)];
  if (sim->set_state(0, q0, Eigen::VectorXd::Zero(6)) != sim::Status::kOk)
    throw Error(ErrorCode::kInvalidArgument, "semsafe-ursim: q0 outside the joint position range");
  if (!(opt.period_s > 0 && opt.period_s <= 0.1))
    throw Error(ErrorCode::kInvalidArgument, "semsafe-ursim: period must lie in (0, 0.1] s");
  prev_tcp = base_inv * sim->tcp_pose(0);
  update_outputs();
  listen_rtde = listen_on(opt.bind_address, opt.rtde_port, port_rtde);
  try {
    listen_script = listen_on(opt.bind_address, opt.script_port, port_script);
  } catch (...) {
    ::close(listen_rtde);
    throw;
  }
}

UrSim::Impl::~Impl() {
  for (auto& c : conns)
    if (c->fd >= 0) ::close(c->fd);
  if (listen_rtde >= 0) ::close(listen_rtde);
  if (listen_script >= 0) ::close(listen_script);
}

// --- outputs ---

void UrSim::Impl::pose_vec(const Iso3& T, double* out) {
  const Eigen::AngleAxisd aa(T.rotation());
  const Eigen::Vector3d rv = aa.axis() * aa.angle();
  for (int k = 0; k < 3; ++k) {
    out[k] = T.translation()[k];
    out[3 + k] = rv[k];
  }
}

void UrSim::Impl::update_outputs() {
  const auto& q = sim->q(0);
  const auto& qd = sim->qd(0);
  const auto& tau = sim->applied_torque(0);
  const auto& qdd = sim->qdd(0);
  s.timestamp = sim->time();
  for (int k = 0; k < 6; ++k) {
    s.actual_q[k] = q[k];
    s.actual_qd[k] = qd[k];
    s.target_qdd[k] = qdd[k];
    s.actual_current[k] = tau[k];
    s.actual_current_as_torque[k] = tau[k];
    s.target_current[k] = tau[k];
    s.target_moment[k] = tau[k];
    s.joint_control_output[k] = tau[k];
    s.joint_temperatures[k] = 30.0;
    s.actual_joint_voltage[k] = 48.0;
    switch (mode) {
      case sim::ActuationMode::kPosition:
        s.target_q[k] = sim->position_command(0)[k];
        s.target_qd[k] = qd[k];
        break;
      case sim::ActuationMode::kVelocity:
        s.target_q[k] = q[k];
        s.target_qd[k] = sim->velocity_command(0)[k];
        break;
      case sim::ActuationMode::kTorque:
        s.target_q[k] = q[k];
        s.target_qd[k] = qd[k];
        break;
    }
  }
  const Iso3 tcp = base_inv * sim->tcp_pose(0);
  pose_vec(tcp, s.actual_TCP_pose);
  std::memcpy(s.target_TCP_pose, s.actual_TCP_pose, sizeof s.target_TCP_pose);
  const Eigen::Vector3d v = (tcp.translation() - prev_tcp.translation()) / opt.period_s;
  const Eigen::AngleAxisd dr(tcp.rotation() * prev_tcp.rotation().transpose());
  const Eigen::Vector3d w = dr.axis() * dr.angle() / opt.period_s;
  for (int k = 0; k < 3; ++k) {
    s.actual_TCP_speed[k] = v[k];
    s.actual_TCP_speed[3 + k] = w[k];
  }
  std::memcpy(s.target_TCP_speed, s.actual_TCP_speed, sizeof s.target_TCP_speed);
  prev_tcp = tcp;
  s.runtime_state = program ? 2u : 1u;
  s.robot_status_bits = 1u | (program ? 2u : 0u);
  const auto& ev = sim->events(0);
  auto sat = [](std::uint64_t x) { return static_cast<std::uint32_t>(x > 0xffffffffull ? 0xffffffffull : x); };
  std::lock_guard<std::mutex> g(stats_mutex);
  s.semsafe_event_counts[0] = sat(ev.position_limit_hits);
  s.semsafe_event_counts[1] = sat(ev.torque_clamps);
  s.semsafe_event_counts[2] = sat(ev.rejected_commands);
  s.semsafe_event_counts[3] = sat(st.watchdog_trips);
  s.semsafe_event_counts[4] = sat(st.rejected + st.framing_errors);
  s.semsafe_event_counts[5] = sat(st.late_ticks);
  st.script_state = state;
  st.runtime_state = s.runtime_state;
}

// --- the server loop ---

void UrSim::Impl::run() {
  double next = now_s();
  std::vector<pollfd> pfds;
  while (!stop.load(std::memory_order_relaxed)) {
    if (opt.loop_observer) opt.loop_observer(true);
    if (want_drop.exchange(false)) {
      for (auto& c : conns)
        if (!c->script) close_conn(*c);
      log("fault injection: every RTDE connection dropped");
    }
    if (want_malformed.exchange(false)) {
      for (auto& c : conns) {
        if (c->fd < 0 || c->script || !c->started) continue;
        const std::uint8_t unknown_recipe[] = {0, 12, 'U', 250, 0, 0, 0, 0, 0, 0, 0, 0};
        queue(*c, unknown_recipe, sizeof unknown_recipe, false);
        if (!c->outs.empty()) {
          const std::uint8_t short_pkg[] = {0, 5, 'U', c->outs.front().id, 0};
          queue(*c, short_pkg, sizeof short_pkg, false);
        }
      }
      log("fault injection: malformed packets sent");
    }
    // drop closed connections
    for (std::size_t k = 0; k < conns.size();)
      if (conns[k]->fd < 0) conns.erase(conns.begin() + static_cast<std::ptrdiff_t>(k));
      else ++k;
    pfds.clear();
    pfds.push_back({listen_rtde, POLLIN, 0});
    pfds.push_back({listen_script, POLLIN, 0});
    for (auto& c : conns) pfds.push_back({c->fd, static_cast<short>(POLLIN | (c->out_len ? POLLOUT : 0)), 0});
    const double wait = next - now_s();
    const int ms = wait <= 0 ? 0 : static_cast<int>(std::ceil(wait * 1000.0 - 0.3));
    ::poll(pfds.data(), pfds.size(), ms > 0 ? ms : 0);
    if (pfds[0].revents & POLLIN) accept_on(listen_rtde, false);
    if (pfds[1].revents & POLLIN) accept_on(listen_script, true);
    for (std::size_t k = 2; k < pfds.size(); ++k) {
      Conn& c = *conns[k - 2];
      if (c.fd < 0) continue;
      if (pfds[k].revents & POLLOUT) flush(c);
      if (pfds[k].revents & (POLLIN | POLLHUP | POLLERR)) on_readable(c);
    }
    double t = now_s();
    if (t < next) {
      // sub-millisecond remainder: spin-sleep precisely
      const double rem = next - t;
      if (rem > 0) {
        timespec ts{0, static_cast<long>(rem * 1e9)};
        ::nanosleep(&ts, nullptr);
      }
      t = now_s();
    }
    if (t >= next) {
      const double t0 = now_s();
      program_cycle();
      sim->step(opt.period_s);
      ++tick;
      update_outputs();
      s.actual_execution_time = (now_s() - t0) * 1e3;  // ms, as on a UR
      publish();
      count(&UrSimStats::ticks);
      next += opt.period_s;
      if (now_s() - next > 5.0 * opt.period_s) {  // > 10 ms behind: resynchronise (ticks lost)
        count(&UrSimStats::late_ticks);
        next = now_s() + opt.period_s;
      }
    }
    if (opt.loop_observer) opt.loop_observer(false);
  }
}

UrSim::UrSim(const UrSimOptions& options) : impl_(std::make_unique<Impl>(options)) {}
UrSim::~UrSim() { stop(); }
std::uint16_t UrSim::rtde_port() const noexcept { return impl_->port_rtde; }
std::uint16_t UrSim::script_port() const noexcept { return impl_->port_script; }
void UrSim::run() { impl_->run(); }
void UrSim::start_thread() {
  impl_->stop = false;
  thread_ = std::thread([this] { impl_->run(); });
}
void UrSim::stop() noexcept {
  impl_->stop = true;
  if (thread_.joinable()) thread_.join();
}
void UrSim::inject_drop() noexcept { impl_->want_drop = true; }
void UrSim::inject_malformed() noexcept { impl_->want_malformed = true; }
UrSimStats UrSim::stats() const noexcept {
  std::lock_guard<std::mutex> g(impl_->stats_mutex);
  return impl_->st;
}
std::vector<std::string> UrSim::output_field_names() {
  State s;
  FieldTable t(s);
  std::vector<std::string> n;
  for (const auto& f : t.outputs) n.push_back(f.name);
  return n;
}
std::vector<std::string> UrSim::input_field_names() {
  State s;
  FieldTable t(s);
  std::vector<std::string> n;
  for (const auto& f : t.inputs) n.push_back(f.name);
  return n;
}

}  // namespace semsafe::rtde
