// Internal header of semsafe-ursim (src/rtde, not installed): the controller state and its RTDE
// field table, the recipes and connections, and UrSim::Impl, whose members are defined in
//   ursim.cpp          construction, the simulated arm's outputs, the server loop, the UrSim API
//   ursim_session.cpp  the RTDE field table, sessions (recipes, packets, sending), accepting clients
//   ursim_program.cpp  the script port and the emulated semsafe control program
#pragma once

#include <Eigen/Geometry>
#include <array>
#include <atomic>
#include <cstdarg>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

#include "semsafe/model.hpp"
#include "semsafe/rtde/protocol.hpp"
#include "semsafe/rtde/ursim.hpp"
#include "semsafe/sim.hpp"

namespace semsafe::rtde {

namespace ursim_detail {

// Controller state in host representation; every RTDE field points into it.
struct State {
  double timestamp = 0;
  double target_q[6]{}, target_qd[6]{}, target_qdd[6]{}, target_current[6]{}, target_moment[6]{};
  double actual_q[6]{}, actual_qd[6]{}, actual_current[6]{}, actual_current_as_torque[6]{};
  double joint_control_output[6]{};
  double actual_TCP_pose[6]{}, actual_TCP_speed[6]{}, actual_TCP_force[6]{}, target_TCP_pose[6]{},
      target_TCP_speed[6]{};
  double joint_temperatures[6]{}, actual_joint_voltage[6]{};
  std::uint64_t actual_digital_input_bits = 0, actual_digital_output_bits = 0;
  double actual_execution_time = 0, speed_scaling = 1, target_speed_fraction = 1;
  double actual_main_voltage = 48.0, actual_robot_voltage = 48.0, actual_robot_current = 0;
  double standard_analog_input0 = 0, standard_analog_input1 = 0;
  double standard_analog_output0 = 0, standard_analog_output1 = 0;
  double actual_tool_accelerometer[3]{0, 0, 9.81};
  std::int32_t robot_mode = 7, safety_mode = 1, safety_status = 1;
  std::int32_t joint_mode[6]{253, 253, 253, 253, 253, 253};
  std::uint32_t runtime_state = 1, robot_status_bits = 1, safety_status_bits = 1;
  std::uint32_t output_bit_registers0_to_31 = 0, output_bit_registers32_to_63 = 0;
  std::uint32_t input_bit_registers0_to_31 = 0, input_bit_registers32_to_63 = 0;
  std::uint32_t script_control_line = 0;
  std::uint8_t output_bit_register[128]{}, input_bit_register[128]{};
  std::int32_t output_int_register[48]{}, input_int_register[48]{};
  double output_double_register[48]{}, input_double_register[48]{};
  std::uint32_t semsafe_event_counts[6]{};
  std::uint8_t tool_output_mode = 0;
  // inputs only
  std::uint8_t standard_digital_output_mask = 0, standard_digital_output = 0;
  std::uint8_t configurable_digital_output_mask = 0, configurable_digital_output = 0;
  std::uint8_t tool_digital_output_mask = 0, tool_digital_output = 0;
  std::uint8_t standard_analog_output_mask = 0, standard_analog_output_type = 0;
  std::uint32_t speed_slider_mask = 0;
  double speed_slider_fraction = 1.0;
  double external_force_torque[6]{};
  double analog_out_in[2]{};  // standard_analog_output_0/1 (inputs)
};

struct FieldDef {
  std::string name;
  FieldType type;
  void* ptr;
};

struct FieldTable {
  std::vector<FieldDef> outputs, inputs;
  explicit FieldTable(State& s);  // every field of the guide this simulator serves (ursim_session.cpp)
  static int find(const std::vector<FieldDef>& list, std::string_view name) {
    for (std::size_t k = 0; k < list.size(); ++k)
      if (list[k].name == name) return static_cast<int>(k);
    return -1;
  }
};

struct OutRecipe {
  std::uint8_t id = 0;
  std::vector<int> fields;
  std::size_t bytes = 0;
  int divider = 1;
};
struct InRecipe {
  std::uint8_t id = 0;
  std::vector<int> fields;  // into FieldTable::inputs
  std::size_t bytes = 0;
};

struct Conn {
  int fd = -1;
  bool script = false;   // script-port connection
  std::string script_text;
  PacketFramer<> rx;
  bool negotiated = false;
  bool started = false;
  std::uint8_t next_recipe_id = 1;
  std::vector<OutRecipe> outs;
  std::vector<InRecipe> ins;
  std::vector<std::uint8_t> out;  // pending bytes
  std::size_t out_len = 0;
  Conn() : out(1 << 18) {}
};

}  // namespace ursim_detail

struct UrSim::Impl {
  UrSimOptions opt;
  ursim_detail::State s;
  ursim_detail::FieldTable table{s};
  std::vector<int> input_owner;  // per input field: fd of the owning connection or −1
  std::unique_ptr<sim::CellSimulator> sim;
  Iso3 base_inv = Iso3::Identity();
  int listen_rtde = -1, listen_script = -1;
  std::uint16_t port_rtde = 0, port_script = 0;
  std::vector<std::unique_ptr<ursim_detail::Conn>> conns;
  std::atomic<bool> stop{false};
  std::atomic<bool> want_drop{false}, want_malformed{false};
  mutable std::mutex stats_mutex;
  UrSimStats st;
  // emulated program
  bool program = false;
  bool program_torque = false;
  std::int32_t last_id = 0, state = 0, stale = 0;
  sim::ActuationMode mode = sim::ActuationMode::kVelocity;
  Eigen::VectorXd vec6 = Eigen::VectorXd::Zero(6);
  Eigen::VectorXd zero6 = Eigen::VectorXd::Zero(6);
  Iso3 prev_tcp = Iso3::Identity();
  std::uint64_t tick = 0;
  std::array<std::uint8_t, kMaxPacketSize> tx{};
  std::array<std::uint8_t, kMaxPacketSize> scratch{};

  void log(const char* fmt, ...) __attribute__((format(printf, 2, 3))) {
    if (!opt.verbose) return;
    va_list ap;
    va_start(ap, fmt);
    std::fprintf(stderr, "semsafe-ursim: ");
    std::vfprintf(stderr, fmt, ap);
    std::fprintf(stderr, "\n");
    va_end(ap);
  }
  void count(std::uint64_t UrSimStats::*m, std::uint64_t n = 1) {
    std::lock_guard<std::mutex> g(stats_mutex);
    st.*m += n;
  }

  static int listen_on(const std::string& addr, std::uint16_t port, std::uint16_t& bound);
  explicit Impl(const UrSimOptions& o);
  ~Impl();

  // --- outputs (ursim.cpp) ---
  static void pose_vec(const Iso3& T, double* out);
  void update_outputs();

  // --- the emulated semsafe program (ursim_program.cpp) ---
  void set_mode(sim::ActuationMode m);
  void hold();
  void apply_io();
  void program_cycle();
  void on_script(const std::string& text);

  // --- networking (ursim_session.cpp) ---
  void queue(ursim_detail::Conn& c, const std::uint8_t* p, std::size_t n, bool droppable);
  void flush(ursim_detail::Conn& c);
  void close_conn(ursim_detail::Conn& c);
  Writer begin(PacketType t);
  void send(ursim_detail::Conn& c, Writer& w, bool droppable = false);
  void text(ursim_detail::Conn& c, std::string_view msg, MessageLevel level);
  void broadcast_text(std::string_view msg, MessageLevel level);
  void reject(ursim_detail::Conn& c, const std::string& why);
  void handle_setup(ursim_detail::Conn& c, const PacketView& p, bool outputs);
  void handle_packet(ursim_detail::Conn& c, const PacketView& p);
  void on_readable(ursim_detail::Conn& c);
  void accept_on(int lfd, bool script);
  void publish();

  // --- the server loop (ursim.cpp) ---
  void run();
};

}  // namespace semsafe::rtde
