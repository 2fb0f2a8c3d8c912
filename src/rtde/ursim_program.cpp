// semsafe-ursim: the script port's programs (on_script) and the emulated semsafe control program
// (program_cycle: the register protocol of src/rtde/README.md, watchdog, latched faults, digital
// and analog outputs). See ursim_internal.hpp.
#include <algorithm>
#include <cstdint>
#include <string>
#include <string_view>

#include "semsafe/rtde/arm_connection.hpp"
#include "semsafe/sim.hpp"
#include "ursim_internal.hpp"

namespace semsafe::rtde {

// --- the emulated semsafe program ---

void UrSim::Impl::set_mode(sim::ActuationMode m) {
  if (m != mode) {
    sim->set_mode(0, m);
    mode = m;
  }
}

void UrSim::Impl::hold() {
  set_mode(sim::ActuationMode::kVelocity);
  sim->set_velocity_command(0, zero6);
}

// Masked digital outputs into actual_digital_output_bits (standard 0–7, configurable 8–15,
// tool 16–17), as the controller applies them; masks are consumed like on a UR (one-shot).
void UrSim::Impl::apply_io() {
  auto put = [&](std::uint8_t& mask, std::uint8_t value, int shift, std::uint64_t width) {
    const std::uint64_t m = (static_cast<std::uint64_t>(mask) & width) << shift;
    s.actual_digital_output_bits = (s.actual_digital_output_bits & ~m) | ((static_cast<std::uint64_t>(value) << shift) & m);
    mask = 0;
  };
  put(s.standard_digital_output_mask, s.standard_digital_output, 0, 0xFF);
  put(s.configurable_digital_output_mask, s.configurable_digital_output, 8, 0xFF);
  put(s.tool_digital_output_mask, s.tool_digital_output, 16, 0x3);
  if (s.standard_analog_output_mask & 1) s.standard_analog_output0 = s.analog_out_in[0];
  if (s.standard_analog_output_mask & 2) s.standard_analog_output1 = s.analog_out_in[1];
  s.standard_analog_output_mask = 0;
  if (s.speed_slider_mask & 1) s.target_speed_fraction = std::clamp(s.speed_slider_fraction, 0.0, 1.0);
  s.speed_slider_mask = 0;
}

void UrSim::Impl::program_cycle() {
  apply_io();
  if (!program) {
    hold();
    return;
  }
  const std::int32_t m = s.input_int_register[kRegMode];
  const std::int32_t cid = s.input_int_register[kRegCommandId];
  std::int32_t wd = s.input_int_register[kRegWatchdog];
  if (wd <= 0) wd = 25;
  for (int k = 0; k < 6; ++k) vec6[k] = s.input_double_register[kRegVector + k];
  if (cid != last_id) {
    last_id = cid;
    stale = 0;
    if (state == 3 || state == 4) {
      if (m == 0) {
        state = 1;
        s.output_int_register[kRegAckId] = cid;
      }
    } else {
      if (m == 0) state = 1;
      else if (m == 1 || m == 2 || (m == 3 && program_torque)) state = 2;
      else state = 4;
      s.output_int_register[kRegAckId] = cid;
    }
  } else if (state == 2) {
    if (++stale >= wd) {
      state = 3;
      count(&UrSimStats::watchdog_trips);
      log("watchdog tripped after %d cycles without a new command id", stale);
    }
  }
  s.output_int_register[kRegState] = state;
  sim::Status r = sim::Status::kOk;
  if (state == 2 && m == 1) {
    set_mode(sim::ActuationMode::kVelocity);
    r = sim->set_velocity_command(0, vec6);
  } else if (state == 2 && m == 2) {
    set_mode(sim::ActuationMode::kPosition);
    r = sim->set_position_command(0, vec6);
  } else if (state == 2 && m == 3) {
    set_mode(sim::ActuationMode::kTorque);
    r = sim->set_torque(0, vec6);
  } else {
    hold();
  }
  if (r != sim::Status::kOk) {  // a non-finite command: the program faults to a latched stop
    state = 4;
    s.output_int_register[kRegState] = state;
    hold();
    broadcast_text("semsafe_control: invalid command values", MessageLevel::kError);
  }
}

void UrSim::Impl::on_script(const std::string& text) {
  count(&UrSimStats::scripts);
  std::size_t b = text.find_first_not_of(" \t\r\n");
  const std::string_view head = b == std::string::npos ? std::string_view() : std::string_view(text).substr(b);
  if (head.rfind("sec ", 0) == 0) {
    log("secondary program ignored");
    return;
  }
  if (head.rfind("def semsafe_control():", 0) == 0) {
    const bool torque = text.find("direct_torque(") != std::string::npos;
    const bool has = opt.version.major > 5 || (opt.version.major == 5 && opt.version.minor >= 23);
    if (torque && !has) {
      program = false;
      state = 0;
      hold();
      broadcast_text("compile error: unknown function direct_torque (controller < 5.23)", MessageLevel::kError);
      return;
    }
    count(&UrSimStats::semsafe_programs);
    program = true;
    program_torque = torque;
    last_id = s.input_int_register[kRegCommandId];
    state = 1;
    stale = 0;
    s.output_int_register[kRegAckId] = last_id;
    s.output_int_register[kRegState] = state;
    hold();
    broadcast_text("semsafe_control: ready", MessageLevel::kInfo);
    log("semsafe control program started (torque section: %s)", torque ? "yes" : "no");
    return;
  }
  // Any other program replaces the running one (as on a real controller); it is not executed.
  if (program) log("another program replaced the semsafe program (not executed)");
  program = false;
  hold();
}

}  // namespace semsafe::rtde
