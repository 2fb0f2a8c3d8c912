// semsafe-ursim: the RTDE field table and the sessions — protocol negotiation, output/input
// recipes, data packages in and out, text messages, framing errors, send buffers — and accepting
// RTDE and script-port clients. See ursim_internal.hpp.
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <memory>
#include <string>
#include <string_view>

#include "ursim_internal.hpp"

namespace semsafe::rtde {

using namespace ursim_detail;

namespace ursim_detail {

FieldTable::FieldTable(State& s) {
  auto o = [&](const std::string& n, FieldType t, void* p) { outputs.push_back({n, t, p}); };
  auto i = [&](const std::string& n, FieldType t, void* p) { inputs.push_back({n, t, p}); outputs.push_back({n, t, p}); };
  auto ii = [&](const std::string& n, FieldType t, void* p) { inputs.push_back({n, t, p}); };
  using F = FieldType;
  o("timestamp", F::kDouble, &s.timestamp);
  o("target_q", F::kVector6d, s.target_q);
  o("target_qd", F::kVector6d, s.target_qd);
  o("target_qdd", F::kVector6d, s.target_qdd);
  o("target_current", F::kVector6d, s.target_current);
  o("target_moment", F::kVector6d, s.target_moment);
  o("actual_q", F::kVector6d, s.actual_q);
  o("actual_qd", F::kVector6d, s.actual_qd);
  o("actual_current", F::kVector6d, s.actual_current);
  o("actual_current_as_torque", F::kVector6d, s.actual_current_as_torque);
  o("joint_control_output", F::kVector6d, s.joint_control_output);
  o("actual_TCP_pose", F::kVector6d, s.actual_TCP_pose);
  o("actual_TCP_speed", F::kVector6d, s.actual_TCP_speed);
  o("actual_TCP_force", F::kVector6d, s.actual_TCP_force);
  o("target_TCP_pose", F::kVector6d, s.target_TCP_pose);
  o("target_TCP_speed", F::kVector6d, s.target_TCP_speed);
  o("actual_digital_input_bits", F::kUint64, &s.actual_digital_input_bits);
  o("joint_temperatures", F::kVector6d, s.joint_temperatures);
  o("actual_execution_time", F::kDouble, &s.actual_execution_time);
  o("robot_mode", F::kInt32, &s.robot_mode);
  o("joint_mode", F::kVector6Int32, s.joint_mode);
  o("safety_mode", F::kInt32, &s.safety_mode);
  o("safety_status", F::kInt32, &s.safety_status);
  o("actual_tool_accelerometer", F::kVector3d, s.actual_tool_accelerometer);
  o("speed_scaling", F::kDouble, &s.speed_scaling);
  o("target_speed_fraction", F::kDouble, &s.target_speed_fraction);
  o("actual_main_voltage", F::kDouble, &s.actual_main_voltage);
  o("actual_robot_voltage", F::kDouble, &s.actual_robot_voltage);
  o("actual_robot_current", F::kDouble, &s.actual_robot_current);
  o("actual_joint_voltage", F::kVector6d, s.actual_joint_voltage);
  o("actual_digital_output_bits", F::kUint64, &s.actual_digital_output_bits);
  o("runtime_state", F::kUint32, &s.runtime_state);
  o("robot_status_bits", F::kUint32, &s.robot_status_bits);
  o("safety_status_bits", F::kUint32, &s.safety_status_bits);
  o("standard_analog_input0", F::kDouble, &s.standard_analog_input0);
  o("standard_analog_input1", F::kDouble, &s.standard_analog_input1);
  o("standard_analog_output0", F::kDouble, &s.standard_analog_output0);
  o("standard_analog_output1", F::kDouble, &s.standard_analog_output1);
  o("output_bit_registers0_to_31", F::kUint32, &s.output_bit_registers0_to_31);
  o("output_bit_registers32_to_63", F::kUint32, &s.output_bit_registers32_to_63);
  o("script_control_line", F::kUint32, &s.script_control_line);
  o("tool_output_mode", F::kUint8, &s.tool_output_mode);
  o("semsafe_event_counts", F::kVector6Uint32, s.semsafe_event_counts);  // simulator extension
  for (int k = 0; k < 48; ++k) {
    o("output_int_register_" + std::to_string(k), F::kInt32, &s.output_int_register[k]);
    o("output_double_register_" + std::to_string(k), F::kDouble, &s.output_double_register[k]);
    i("input_int_register_" + std::to_string(k), F::kInt32, &s.input_int_register[k]);
    i("input_double_register_" + std::to_string(k), F::kDouble, &s.input_double_register[k]);
  }
  for (int k = 64; k < 128; ++k) {
    o("output_bit_register_" + std::to_string(k), F::kBool, &s.output_bit_register[k]);
    i("input_bit_register_" + std::to_string(k), F::kBool, &s.input_bit_register[k]);
  }
  i("input_bit_registers0_to_31", F::kUint32, &s.input_bit_registers0_to_31);
  i("input_bit_registers32_to_63", F::kUint32, &s.input_bit_registers32_to_63);
  ii("standard_digital_output_mask", F::kUint8, &s.standard_digital_output_mask);
  ii("standard_digital_output", F::kUint8, &s.standard_digital_output);
  ii("configurable_digital_output_mask", F::kUint8, &s.configurable_digital_output_mask);
  ii("configurable_digital_output", F::kUint8, &s.configurable_digital_output);
  ii("tool_digital_output_mask", F::kUint8, &s.tool_digital_output_mask);
  ii("tool_digital_output", F::kUint8, &s.tool_digital_output);
  ii("standard_analog_output_mask", F::kUint8, &s.standard_analog_output_mask);
  ii("standard_analog_output_type", F::kUint8, &s.standard_analog_output_type);
  ii("speed_slider_mask", F::kUint32, &s.speed_slider_mask);
  ii("speed_slider_fraction", F::kDouble, &s.speed_slider_fraction);
  ii("external_force_torque", F::kVector6d, s.external_force_torque);
  ii("standard_analog_output_0", F::kDouble, &s.analog_out_in[0]);
  ii("standard_analog_output_1", F::kDouble, &s.analog_out_in[1]);
}

}  // namespace ursim_detail

// --- networking ---

void UrSim::Impl::queue(Conn& c, const std::uint8_t* p, std::size_t n, bool droppable) {
  if (c.out_len + n > c.out.size()) {
    if (droppable) {
      count(&UrSimStats::packages_dropped);
      return;
    }
    close_conn(c);
    return;
  }
  std::memcpy(c.out.data() + c.out_len, p, n);
  c.out_len += n;
  flush(c);
}

void UrSim::Impl::flush(Conn& c) {
  while (c.fd >= 0 && c.out_len > 0) {
    const ssize_t n = ::send(c.fd, c.out.data(), c.out_len, MSG_NOSIGNAL);
    if (n > 0) {
      std::memmove(c.out.data(), c.out.data() + n, c.out_len - static_cast<std::size_t>(n));
      c.out_len -= static_cast<std::size_t>(n);
      continue;
    }
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR)) return;
    close_conn(c);
    return;
  }
}

void UrSim::Impl::close_conn(Conn& c) {
  if (c.fd < 0) return;
  for (auto& o : input_owner)
    if (o == c.fd) o = -1;
  ::close(c.fd);
  c.fd = -1;
  count(&UrSimStats::clients_closed);
}

Writer UrSim::Impl::begin(PacketType t) {
  Writer w(tx.data(), tx.size());
  w.begin(t);
  return w;
}

void UrSim::Impl::send(Conn& c, Writer& w, bool droppable) {
  if (!w.finish()) return;
  queue(c, w.data(), w.size(), droppable);
}

void UrSim::Impl::text(Conn& c, std::string_view msg, MessageLevel level) {
  Writer w = begin(PacketType::kTextMessage);
  const std::size_t n = msg.size() > 255 ? 255 : msg.size();
  w.u8(static_cast<std::uint8_t>(n));
  w.bytes(msg.data(), n);
  w.u8(13);
  w.str("semsafe-ursim");
  w.u8(static_cast<std::uint8_t>(level));
  send(c, w);
}

void UrSim::Impl::broadcast_text(std::string_view msg, MessageLevel level) {
  for (auto& c : conns)
    if (c->fd >= 0 && !c->script && c->negotiated) text(*c, msg, level);
}

void UrSim::Impl::reject(Conn& c, const std::string& why) {
  count(&UrSimStats::rejected);
  log("rejected: %s", why.c_str());
  text(c, "rejected: " + why, MessageLevel::kWarning);
}

void UrSim::Impl::handle_setup(Conn& c, const PacketView& p, bool outputs) {
  Reader r(p.payload, p.payload_size);
  double freq = 0;
  const char* what = outputs ? "SETUP_OUTPUTS" : "SETUP_INPUTS";
  if (outputs && !r.f64(freq)) {
    reject(c, std::string(what) + ": truncated (no frequency)");
    Writer w = begin(PacketType::kSetupOutputs);
    w.u8(0);
    send(c, w);
    return;
  }
  const std::string_view names = r.rest();
  std::string types;
  std::vector<int> idx;
  bool ok = true;
  std::size_t bytes = 0;
  const auto& list = outputs ? table.outputs : table.inputs;
  for_each_csv(names, [&](std::string_view n) {
    const int k = FieldTable::find(list, n);
    if (!types.empty()) types += ',';
    if (k < 0) {
      types += "NOT_FOUND";
      ok = false;
    } else if (!outputs && input_owner[static_cast<std::size_t>(k)] >= 0 && input_owner[static_cast<std::size_t>(k)] != c.fd) {
      types += "IN_USE";
      ok = false;
    } else {
      types += field_type_name(list[static_cast<std::size_t>(k)].type);
      bytes += field_type_size(list[static_cast<std::size_t>(k)].type);
    }
    idx.push_back(k);
  });
  std::string why;
  if (names.empty()) {
    ok = false;
    why = "empty field list";
  }
  if (outputs && !(freq >= 1.0 && freq <= 1.0 / opt.period_s + 1e-9)) {
    ok = false;
    why = "frequency must lie in [1, " + std::to_string(1.0 / opt.period_s) + "] Hz";
  }
  if (c.started) {
    ok = false;
    why = "setup while synchronisation is running (pause first)";
  }
  if (bytes + 1 + kHeaderSize > kMaxPacketSize) {
    ok = false;
    why = "recipe too large";
  }
  if (c.next_recipe_id == 255) {
    ok = false;
    why = "no recipe ids left";
  }
  std::uint8_t id = 0;
  if (ok) {
    id = c.next_recipe_id++;
    if (outputs) {
      OutRecipe o{id, idx, bytes, std::max(1, static_cast<int>(std::lround((1.0 / opt.period_s) / freq)))};
      c.outs.push_back(o);
    } else {
      for (int k : idx) input_owner[static_cast<std::size_t>(k)] = c.fd;
      c.ins.push_back(InRecipe{id, idx, bytes});
    }
  } else if (!why.empty()) {
    text(c, std::string(what) + ": " + why, MessageLevel::kError);
  }
  Writer w = begin(outputs ? PacketType::kSetupOutputs : PacketType::kSetupInputs);
  w.u8(id);
  w.str(types);
  send(c, w);
}

void UrSim::Impl::handle_packet(Conn& c, const PacketView& p) {
  switch (static_cast<PacketType>(p.type)) {
    case PacketType::kRequestProtocolVersion: {
      std::uint16_t v = 0;
      Reader r(p.payload, p.payload_size);
      const bool ok = r.u16(v) && r.remaining() == 0 && v == kProtocolVersion;
      if (ok) c.negotiated = true;
      if (p.payload_size != 2) count(&UrSimStats::rejected);
      Writer w = begin(PacketType::kRequestProtocolVersion);
      w.u8(ok ? 1 : 0);
      send(c, w);
      return;
    }
    case PacketType::kGetUrcontrolVersion: {
      Writer w = begin(PacketType::kGetUrcontrolVersion);
      w.u32(opt.version.major);
      w.u32(opt.version.minor);
      w.u32(opt.version.bugfix);
      w.u32(opt.version.build);
      send(c, w);
      return;
    }
    case PacketType::kTextMessage: {
      Reader r(p.payload, p.payload_size);
      std::uint8_t ml = 0, sl = 0, lvl = 0;
      std::string_view m, src;
      if (!r.u8(ml) || !r.bytes(ml, m) || !r.u8(sl) || !r.bytes(sl, src) || !r.u8(lvl) || r.remaining() != 0 || lvl > 3) {
        reject(c, "TEXT_MESSAGE with inconsistent lengths or level");
        return;
      }
      count(&UrSimStats::text_messages);
      log("text from client [%.*s]: %.*s", static_cast<int>(src.size()), src.data(), static_cast<int>(m.size()), m.data());
      return;
    }
    case PacketType::kSetupOutputs: handle_setup(c, p, true); return;
    case PacketType::kSetupInputs: handle_setup(c, p, false); return;
    case PacketType::kStart: {
      const bool ok = p.payload_size == 0;
      if (ok) c.started = true;
      else reject(c, "START with a payload");
      Writer w = begin(PacketType::kStart);
      w.u8(ok ? 1 : 0);
      send(c, w);
      return;
    }
    case PacketType::kPause: {
      const bool ok = p.payload_size == 0;
      if (ok) c.started = false;
      else reject(c, "PAUSE with a payload");
      Writer w = begin(PacketType::kPause);
      w.u8(ok ? 1 : 0);
      send(c, w);
      return;
    }
    case PacketType::kDataPackage: {
      if (p.payload_size < 1) {
        reject(c, "DATA_PACKAGE without a recipe id");
        return;
      }
      const std::uint8_t id = p.payload[0];
      const InRecipe* in = nullptr;
      for (const auto& r : c.ins)
        if (r.id == id) in = &r;
      if (in == nullptr) {
        reject(c, "DATA_PACKAGE for unknown input recipe " + std::to_string(id));
        return;
      }
      if (p.payload_size - 1 != in->bytes) {
        reject(c, "DATA_PACKAGE recipe " + std::to_string(id) + ": " + std::to_string(p.payload_size - 1) +
                      " value bytes, expected " + std::to_string(in->bytes));
        return;
      }
      const std::uint8_t* w = p.payload + 1;
      for (int k : in->fields) {
        const FieldDef& f = table.inputs[static_cast<std::size_t>(k)];
        decode_field(f.type, w, f.ptr);
        w += field_type_size(f.type);
      }
      count(&UrSimStats::inputs_received);
      return;
    }
  }
  reject(c, "unknown packet type " + std::to_string(p.type));
}

void UrSim::Impl::on_readable(Conn& c) {
  for (int guard = 0; guard < 64 && c.fd >= 0; ++guard) {
    if (c.script) {
      char buf[4096];
      const ssize_t n = ::recv(c.fd, buf, sizeof buf, 0);
      if (n > 0) {
        c.script_text.append(buf, static_cast<std::size_t>(n));
        if (c.script_text.size() > (1u << 20)) {
          log("script larger than 1 MiB refused");
          close_conn(c);
        }
        continue;
      }
      if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR)) return;
      on_script(c.script_text);
      close_conn(c);
      return;
    }
    if (c.rx.write_space() == 0) {  // cannot happen with valid framing; defensive
      count(&UrSimStats::framing_errors);
      close_conn(c);
      return;
    }
    const ssize_t n = ::recv(c.fd, c.rx.write_area(), c.rx.write_space(), 0);
    if (n > 0) {
      c.rx.commit(static_cast<std::size_t>(n));
      PacketView p;
      Errc e;
      while ((e = c.rx.next(p)) == Errc::kOk) handle_packet(c, p);
      if (e == Errc::kMalformed || e == Errc::kOversized) {
        count(&UrSimStats::framing_errors);
        log("framing error (%s); closing the connection", errc_string(e));
        text(c, e == Errc::kMalformed ? "packet size below the header; closing" : "oversized packet; closing",
             MessageLevel::kError);
        flush(c);
        close_conn(c);
      }
      continue;
    }
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR)) return;
    if (c.rx.buffered() > 0) {
      count(&UrSimStats::framing_errors);
      log("connection closed inside a packet (%zu bytes)", c.rx.buffered());
    }
    close_conn(c);
    return;
  }
}

void UrSim::Impl::accept_on(int lfd, bool script) {
  for (;;) {
    const int fd = ::accept4(lfd, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
    if (fd < 0) return;
    int live = 0;
    for (auto& c : conns) live += c->fd >= 0 ? 1 : 0;
    if (live >= opt.max_clients) {
      ::close(fd);
      continue;
    }
    int one = 1;
    ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    auto c = std::make_unique<Conn>();
    c->fd = fd;
    c->script = script;
    conns.push_back(std::move(c));
    count(&UrSimStats::clients_accepted);
    log("%s client connected", script ? "script" : "RTDE");
  }
}

void UrSim::Impl::publish() {
  for (auto& cp : conns) {
    Conn& c = *cp;
    if (c.fd < 0 || c.script || !c.started) continue;
    for (const auto& o : c.outs) {
      if (tick % static_cast<std::uint64_t>(o.divider) != 0) continue;
      Writer w = begin(PacketType::kDataPackage);
      w.u8(o.id);
      std::size_t off = 0;
      for (int k : o.fields) {
        const FieldDef& f = table.outputs[static_cast<std::size_t>(k)];
        encode_field(f.type, f.ptr, scratch.data() + off);
        off += field_type_size(f.type);
      }
      w.bytes(scratch.data(), off);
      if (!w.finish()) continue;
      queue(c, w.data(), w.size(), true);
      count(&UrSimStats::packages_sent);
    }
  }
}

}  // namespace semsafe::rtde
