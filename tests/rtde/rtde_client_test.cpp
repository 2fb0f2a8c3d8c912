// Client ↔ semsafe-ursim (in-process server thread on ephemeral loopback ports): negotiation,
// every field type over the wire, NOT_FOUND / IN_USE, malformed and truncated packets to both
// sides, disconnect + bounded reconnect, the 500 Hz stream.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <thread>
#include <vector>

#include "semsafe/error.hpp"
#include "semsafe/model.hpp"
#include "semsafe/sim.hpp"
#include <Eigen/Geometry>
#include "semsafe/rtde/client.hpp"
#include "semsafe/rtde/ursim.hpp"
#include "paths.hpp"

using namespace semsafe::rtde;

namespace {

UrSimOptions sim_options() {
  UrSimOptions o;
  o.rtde_port = 0;
  o.script_port = 0;
  o.robot_file = semsafe::testing::model_path("robots/ur5e.json");
  return o;
}

struct Server {
  explicit Server(UrSimOptions o = sim_options()) : sim(o) { sim.start_thread(); }
  ~Server() { sim.stop(); }
  UrSim sim;
  std::uint16_t port() const { return sim.rtde_port(); }
};

template <class F>
bool wait_for(F&& pred, double seconds) {
  const auto t0 = std::chrono::steady_clock::now();
  while (std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() < seconds) {
    if (pred()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return pred();
}

}  // namespace

TEST(RtdeClient, NegotiatesV2AndReadsTheControllerVersion) {
  UrSimOptions o = sim_options();
  o.version = {5, 19, 3, 1234};
  Server s(o);
  Client c;
  c.connect("127.0.0.1", s.port(), 2.0);
  EXPECT_TRUE(c.connected());
  const ControllerVersion v = c.controller_version();
  EXPECT_EQ(v.major, 5u);
  EXPECT_EQ(v.minor, 19u);
  EXPECT_EQ(v.bugfix, 3u);
  EXPECT_EQ(v.build, 1234u);
  c.send_text("hello from the test", "rtde_client_test", MessageLevel::kInfo);
  EXPECT_TRUE(wait_for([&] { return s.sim.stats().text_messages == 1; }, 2.0));
}

TEST(RtdeClient, ConnectFailsCleanlyWhenNothingListens) {
  std::uint16_t port = 0;
  {
    Server s;  // take a free port, then close it
    port = s.port();
  }
  Client c;
  try {
    c.connect("127.0.0.1", port, 0.5);
    FAIL() << "connected to a closed port";
  } catch (const semsafe::Error& e) {
    EXPECT_NE(std::string(e.what()).find("RTDE connect"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(c.connected());
  EXPECT_EQ(c.receive(0.01), Errc::kClosed);
}

TEST(RtdeClient, EveryFieldTypeCrossesTheWire) {
  Server s;
  Client c;
  c.connect("127.0.0.1", s.port());
  const std::uint8_t in = c.setup_inputs({"input_int_register_30", "input_double_register_31",
                                          "input_bit_register_70", "input_bit_registers0_to_31"});
  const std::uint8_t out = c.setup_outputs(
      {"timestamp", "input_int_register_30", "input_double_register_31", "input_bit_register_70",
       "input_bit_registers0_to_31", "actual_digital_input_bits", "tool_output_mode", "actual_tool_accelerometer",
       "actual_q", "joint_mode", "semsafe_event_counts", "runtime_state"},
      500.0);
  Recipe& ri = c.input(in);
  ASSERT_EQ(ri.set(0, std::int32_t{-123456}), Errc::kOk);
  ASSERT_EQ(ri.set(1, -0.125), Errc::kOk);
  ASSERT_EQ(ri.set(2, true), Errc::kOk);
  ASSERT_EQ(ri.set(3, std::uint32_t{0xA5A5F00Fu}), Errc::kOk);
  EXPECT_EQ(ri.set(0, 1.0), Errc::kTypeMismatch);
  c.start();
  ASSERT_EQ(c.send_inputs(in), Errc::kOk);
  Recipe& ro = c.output(out);
  std::int32_t i32 = 0;
  double d = 0;
  bool b = false;
  std::uint32_t u32 = 0;
  bool seen = false;
  for (int k = 0; k < 200 && !seen; ++k) {
    ASSERT_EQ(c.receive(1.0), Errc::kOk) << c.last_error();
    ro.get(1, i32);
    seen = i32 == -123456;
  }
  ASSERT_TRUE(seen) << "the written input register never came back";
  EXPECT_EQ(ro.get(2, d), Errc::kOk);
  EXPECT_EQ(d, -0.125);
  EXPECT_EQ(ro.get(3, b), Errc::kOk);
  EXPECT_TRUE(b);
  EXPECT_EQ(ro.get(4, u32), Errc::kOk);
  EXPECT_EQ(u32, 0xA5A5F00Fu);
  std::uint64_t u64 = 1;
  EXPECT_EQ(ro.get(5, u64), Errc::kOk);
  EXPECT_EQ(u64, 0u);  // documented constant: no digital inputs set
  std::uint8_t u8 = 9;
  EXPECT_EQ(ro.get(6, u8), Errc::kOk);
  EXPECT_EQ(u8, 0u);
  std::array<double, 3> acc{};
  EXPECT_EQ(ro.get(7, acc), Errc::kOk);
  EXPECT_DOUBLE_EQ(acc[2], 9.81);
  std::array<double, 6> q{};
  EXPECT_EQ(ro.get(8, q), Errc::kOk);
  const UrSimOptions o = sim_options();
  for (int j = 0; j < 6; ++j) EXPECT_NEAR(q[static_cast<std::size_t>(j)], o.q0[static_cast<std::size_t>(j)], 1e-3);
  std::array<std::int32_t, 6> jm{};
  EXPECT_EQ(ro.get(9, jm), Errc::kOk);
  for (int v : jm) EXPECT_EQ(v, 253);  // JOINT_RUNNING_MODE
  std::array<std::uint32_t, 6> ev{};
  EXPECT_EQ(ro.get(10, ev), Errc::kOk);
  EXPECT_EQ(ev[4], 0u);  // no rejected packets so far
  EXPECT_EQ(ro.get(11, u32), Errc::kOk);
  EXPECT_EQ(u32, 1u);  // STOPPED: no program
  EXPECT_EQ(ro.get(0, i32), Errc::kTypeMismatch);
  c.pause();
  EXPECT_FALSE(c.started());
}

TEST(RtdeClient, NotFoundAndInUseAreClearErrors) {
  Server s;
  Client a, b;
  a.connect("127.0.0.1", s.port());
  b.connect("127.0.0.1", s.port());
  try {
    a.setup_outputs({"timestamp", "actual_qq"}, 125.0);
    FAIL();
  } catch (const semsafe::Error& e) {
    EXPECT_NE(std::string(e.what()).find("'actual_qq' NOT_FOUND"), std::string::npos) << e.what();
  }
  a.setup_inputs({"input_int_register_24", "input_double_register_24"});
  try {
    b.setup_inputs({"input_double_register_25", "input_int_register_24"});
    FAIL();
  } catch (const semsafe::Error& e) {
    EXPECT_NE(std::string(e.what()).find("'input_int_register_24' IN_USE"), std::string::npos) << e.what();
  }
  // The owner leaves: the input is free again.
  a.disconnect();
  EXPECT_TRUE(wait_for([&] { return s.sim.stats().clients_closed >= 1; }, 2.0));
  EXPECT_NO_THROW(b.setup_inputs({"input_int_register_24"}));
  // A frequency outside [1, 500] Hz is refused.
  EXPECT_THROW(b.setup_outputs({"timestamp"}, 1000.0), semsafe::Error);
}

TEST(RtdeClient, MalformedPacketsToTheServerAreRejectedOrCloseCleanly) {
  Server s;
  Client c;
  c.connect("127.0.0.1", s.port());
  const std::uint8_t in = c.setup_inputs({"input_int_register_40"});
  c.setup_outputs({"timestamp"}, 500.0);
  c.start();
  ASSERT_EQ(c.receive(1.0), Errc::kOk);
  const std::uint64_t r0 = s.sim.stats().rejected;
  // unknown packet type 'X'
  const std::uint8_t unknown[] = {0, 4, 'X', 1};
  ASSERT_EQ(c.send_raw(unknown, sizeof unknown), Errc::kOk);
  // data package for the input recipe with 2 value bytes instead of 4
  const std::uint8_t short_data[] = {0, 6, 'U', in, 0, 1};
  ASSERT_EQ(c.send_raw(short_data, sizeof short_data), Errc::kOk);
  // data package for a recipe id that does not exist
  const std::uint8_t bad_id[] = {0, 8, 'U', 77, 0, 0, 0, 1};
  ASSERT_EQ(c.send_raw(bad_id, sizeof bad_id), Errc::kOk);
  // text message whose length byte exceeds the packet
  const std::uint8_t bad_text[] = {0, 7, 'M', 200, 'h', 'i', 0};
  ASSERT_EQ(c.send_raw(bad_text, sizeof bad_text), Errc::kOk);
  EXPECT_TRUE(wait_for([&] { return s.sim.stats().rejected == r0 + 4; }, 2.0)) << s.sim.stats().rejected;
  // the connection survives: data keeps flowing, the server's warnings arrive as text messages
  for (int k = 0; k < 20; ++k) ASSERT_EQ(c.receive(1.0), Errc::kOk) << c.last_error();
  EXPECT_GE(c.stats().text_messages, 4u);
  EXPECT_NE(std::string(c.last_text().message.data()).find("rejected"), std::string::npos);
  EXPECT_EQ(s.sim.stats().framing_errors, 0u);
  // a header declaring 2 bytes loses the framing: the server closes the connection
  const std::uint8_t bad_header[] = {0, 2, 'U'};
  ASSERT_EQ(c.send_raw(bad_header, sizeof bad_header), Errc::kOk);
  Errc e = Errc::kOk;
  for (int k = 0; k < 2000 && e != Errc::kClosed; ++k) e = c.receive(1.0);
  EXPECT_EQ(e, Errc::kClosed);
  EXPECT_FALSE(c.connected());
  EXPECT_TRUE(wait_for([&] { return s.sim.stats().framing_errors == 1; }, 2.0));
  // a truncated packet (the peer closes inside it) is counted and closed as well
  Client t;
  t.connect("127.0.0.1", s.port());
  const std::uint8_t half[] = {0, 40, 'O', 0x40};
  ASSERT_EQ(t.send_raw(half, sizeof half), Errc::kOk);
  t.disconnect();
  EXPECT_TRUE(wait_for([&] { return s.sim.stats().framing_errors == 2; }, 2.0));
  // and the server still serves new clients
  Client n;
  EXPECT_NO_THROW(n.connect("127.0.0.1", s.port()));
}

namespace {
// A hand-written misbehaving RTDE server: accepts one client, answers the protocol request and one
// output setup (recipe 1 = one DOUBLE), then sends a fixed byte script and closes.
struct FakeServer {
  int lfd = -1;
  std::uint16_t port = 0;
  std::thread th;
  std::vector<std::uint8_t> script;
  FakeServer() {
    lfd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ::bind(lfd, reinterpret_cast<sockaddr*>(&a), sizeof a);
    ::listen(lfd, 1);
    socklen_t len = sizeof a;
    ::getsockname(lfd, reinterpret_cast<sockaddr*>(&a), &len);
    port = ntohs(a.sin_port);
  }
  void serve() {
    th = std::thread([this] {
      const int fd = ::accept(lfd, nullptr, nullptr);
      if (fd < 0) return;
      auto read_packet = [&] {
        std::uint8_t h[3];
        if (::recv(fd, h, 3, MSG_WAITALL) != 3) return -1;
        const int n = (h[0] << 8 | h[1]) - 3;
        std::vector<std::uint8_t> b(static_cast<std::size_t>(n > 0 ? n : 0));
        if (n > 0) ::recv(fd, b.data(), b.size(), MSG_WAITALL);
        return static_cast<int>(h[2]);
      };
      if (read_packet() == 'V') {
        const std::uint8_t ok[] = {0, 4, 'V', 1};
        ::send(fd, ok, sizeof ok, MSG_NOSIGNAL);
      }
      if (read_packet() == 'O') {
        const std::uint8_t ans[] = {0, 10, 'O', 1, 'D', 'O', 'U', 'B', 'L', 'E'};
        ::send(fd, ans, sizeof ans, MSG_NOSIGNAL);
      }
      ::send(fd, script.data(), script.size(), MSG_NOSIGNAL);
      std::this_thread::sleep_for(std::chrono::milliseconds(300));
      ::close(fd);
    });
  }
  ~FakeServer() {
    if (th.joinable()) th.join();
    ::close(lfd);
  }
};
void push(std::vector<std::uint8_t>& v, std::initializer_list<int> b) {
  for (int x : b) v.push_back(static_cast<std::uint8_t>(x));
}
}  // namespace

TEST(RtdeClient, MalformedPacketsFromTheServerAreRejectedAndCounted) {
  FakeServer f;
  push(f.script, {0, 12, 'U', 1, 0x3F, 0xF0, 0, 0, 0, 0, 0, 0});           // valid: 1.0
  push(f.script, {0, 8, 'U', 1, 0, 0, 0, 0});                              // 4 value bytes, recipe has 8
  push(f.script, {0, 12, 'U', 9, 0, 0, 0, 0, 0, 0, 0, 0});                 // unknown recipe 9
  push(f.script, {0, 5, 'X', 1, 2});                                       // unknown packet type
  push(f.script, {0, 6, 'M', 9, 'a', 'b'});                                // text: length beyond packet
  push(f.script, {0, 10, 'M', 2, 'h', 'i', 3, 'f', 'a', 'k'});             // text: no level byte
  push(f.script, {0, 14, 'M', 2, 'h', 'i', 3, 'f', 'a', 'k', 'e', 2, 0, 0}); // text: trailing bytes
  push(f.script, {0, 12, 'M', 2, 'h', 'i', 4, 'f', 'a', 'k', 'e', 2});     // valid warning text
  push(f.script, {0, 12, 'U', 1, 0x40, 0, 0, 0, 0, 0, 0, 0});              // valid: 2.0
  push(f.script, {0xFF, 0xF0, 'U'});                                       // oversized header
  f.serve();
  Client c;
  c.connect("127.0.0.1", f.port);
  const std::uint8_t id = c.setup_outputs({"timestamp"}, 500.0);
  double v = 0;
  ASSERT_EQ(c.receive(1.0), Errc::kOk) << c.last_error();
  c.output(id).get(0, v);
  EXPECT_EQ(v, 1.0);
  ASSERT_EQ(c.receive(1.0), Errc::kOk) << c.last_error();
  c.output(id).get(0, v);
  EXPECT_EQ(v, 2.0);
  EXPECT_EQ(c.stats().rejected, 6u);
  EXPECT_EQ(c.stats().text_messages, 1u);
  EXPECT_STREQ(c.last_text().message.data(), "hi");
  EXPECT_STREQ(c.last_text().source.data(), "fake");
  EXPECT_EQ(c.last_text().level, MessageLevel::kWarning);
  EXPECT_EQ(c.receive(1.0), Errc::kOversized);
  EXPECT_NE(std::string(c.last_error()).find("65520"), std::string::npos) << c.last_error();
  EXPECT_FALSE(c.connected());
  EXPECT_EQ(c.receive(0.01), Errc::kClosed);
  EXPECT_EQ(c.stats().framing_errors, 1u);
}

TEST(RtdeClient, TruncatedPacketAtDisconnectIsReported) {
  FakeServer f;
  push(f.script, {0, 12, 'U', 1, 0x3F, 0xF0, 0});  // 7 of 12 bytes, then the server closes
  f.serve();
  Client c;
  c.connect("127.0.0.1", f.port);
  c.setup_outputs({"timestamp"}, 500.0);
  EXPECT_EQ(c.receive(2.0), Errc::kTruncated) << c.last_error();
  EXPECT_FALSE(c.connected());
}

TEST(RtdeClient, DisconnectIsDetectedAndReconnectRestoresTheSetup) {
  auto server = std::make_unique<Server>();
  const std::uint16_t port = server->port();
  ClientOptions co;
  co.reconnect_attempts = 20;
  co.reconnect_backoff_s = 0.02;
  co.reconnect_backoff_max_s = 0.1;
  Client c(co);
  c.connect("127.0.0.1", port);
  const std::uint8_t in = c.setup_inputs({"input_double_register_40"});
  const std::uint8_t out = c.setup_outputs({"timestamp", "input_double_register_40"}, 250.0);
  c.start();
  ASSERT_EQ(c.receive(1.0), Errc::kOk);
  server.reset();  // the controller goes away
  Errc e = Errc::kOk;
  for (int k = 0; k < 1000 && e == Errc::kOk; ++k) e = c.receive(1.0);
  EXPECT_EQ(e, Errc::kClosed) << c.last_error();
  EXPECT_FALSE(c.connected());
  EXPECT_EQ(c.stats().disconnects, 1u);
  // a new controller on the same port; reconnect re-runs v2, both recipes and START
  UrSimOptions o = sim_options();
  o.rtde_port = port;
  server = std::make_unique<Server>(o);
  c.reconnect();
  EXPECT_EQ(c.stats().reconnects, 1u);
  EXPECT_TRUE(c.started());
  Recipe& ri = c.input_at(0);
  ri.set(0, 4.25);
  ASSERT_EQ(c.send_inputs(ri.id()), Errc::kOk);
  double v = 0;
  for (int k = 0; k < 200 && v != 4.25; ++k) {
    ASSERT_EQ(c.receive(1.0), Errc::kOk) << c.last_error();
    c.output_at(0).get(1, v);
  }
  EXPECT_EQ(v, 4.25);
  (void)in;
  (void)out;
  // Bounded policy: with nothing listening, reconnect gives up after the configured attempts
  // (backoff 0.02, 0.04, 0.08, then 0.1 s: ≈ 1.84 s for 20 attempts).
  server.reset();
  for (int k = 0; k < 1000 && c.connected(); ++k) c.receive(1.0);
  const auto t0 = std::chrono::steady_clock::now();
  try {
    c.reconnect();
    FAIL() << "reconnected to nothing";
  } catch (const semsafe::Error& ex) {
    EXPECT_NE(std::string(ex.what()).find("failed after 20 attempts"), std::string::npos) << ex.what();
  }
  const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_GT(dt, 1.5);
  EXPECT_LT(dt, 6.0);
  EXPECT_FALSE(c.connected());
}

TEST(RtdeClient, MaskedDigitalAndAnalogOutputsReachTheOutputFields) {
  Server s;
  Client c;
  c.connect("127.0.0.1", s.port());
  const std::uint8_t in = c.setup_inputs({"standard_digital_output_mask", "standard_digital_output",
                                          "standard_analog_output_mask", "standard_analog_output_0"});
  const std::uint8_t out = c.setup_outputs({"actual_digital_output_bits", "standard_analog_output0"}, 500.0);
  c.start();
  Recipe& ri = c.input(in);
  ri.set(0, std::uint8_t{0x0F});  // only the low nibble is written
  ri.set(1, std::uint8_t{0xA5});
  ri.set(2, std::uint8_t{0x01});
  ri.set(3, 0.75);
  ASSERT_EQ(c.send_inputs(in), Errc::kOk);
  std::uint64_t bits = 0;
  double ao = 0;
  for (int k = 0; k < 200 && bits == 0; ++k) {
    ASSERT_EQ(c.receive(1.0), Errc::kOk);
    c.output(out).get(0, bits);
    c.output(out).get(1, ao);
  }
  EXPECT_EQ(bits, 0x05u);  // 0xA5 under mask 0x0F
  EXPECT_EQ(ao, 0.75);
}

TEST(RtdeClient, UrsimLoadsAnArmOfTheCellFile) {
  UrSimOptions o = sim_options();
  o.robot_file.clear();
  o.cell_file = semsafe::testing::model_path("cells/dual_ur.json");
  o.arm = 1;
  Server s(o);
  Client c;
  c.connect("127.0.0.1", s.port());
  const std::uint8_t out = c.setup_outputs({"actual_q", "actual_TCP_pose"}, 100.0);
  c.start();
  ASSERT_EQ(c.receive(1.0), Errc::kOk);
  std::array<double, 6> q{}, pose{};
  c.output(out).get(0, q);
  c.output(out).get(1, pose);
  for (int j = 0; j < 6; ++j) EXPECT_NEAR(q[static_cast<std::size_t>(j)], o.q0[static_cast<std::size_t>(j)], 1e-3);
  // The TCP pose is reported in the arm's base frame (as on a UR): the same arm with its base at
  // the origin must give the same pose in world coordinates.
  semsafe::Cell cell = semsafe::Cell::from_json_file(o.cell_file);
  ASSERT_EQ(cell.robots.size(), 2u);
  semsafe::Model at_origin = cell.robots[1].model.with_base(semsafe::Iso3::Identity());
  semsafe::sim::CellSimulator ref(std::vector<semsafe::Model>{at_origin});
  Eigen::VectorXd q0(6);
  for (int j = 0; j < 6; ++j) q0[j] = q[static_cast<std::size_t>(j)];
  ASSERT_EQ(ref.set_state(0, q0, Eigen::VectorXd::Zero(6)), semsafe::sim::Status::kOk);
  const semsafe::Iso3 T = ref.tcp_pose(0);
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(pose[static_cast<std::size_t>(k)], T.translation()[k], 1e-9);
  const Eigen::Vector3d rv(pose[3], pose[4], pose[5]);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(rv.norm(), rv.normalized()).toRotationMatrix();
  EXPECT_LT((R - T.rotation()).norm(), 1e-9);
  EXPECT_GT(cell.robots[1].model.base().translation().norm(), 0.1);  // the cell does move the base
  o.arm = 5;
  EXPECT_THROW(UrSim bad(o), semsafe::Error);
}

TEST(RtdeClient, RandomPacketsNeverBreakTheServer) {
  // Framed packets with random types and random contents (fixed seed): every one is answered,
  // rejected or ignored; the server keeps serving this and other clients.
  Server s;
  std::uint32_t seed = 12345;
  auto rnd = [&] {
    seed = seed * 1664525u + 1013904223u;
    return seed >> 8;
  };
  const std::uint8_t types[] = {'V', 'v', 'M', 'U', 'O', 'I', 'S', 'P', 'X', 0};
  Client c;
  c.connect("127.0.0.1", s.port());
  for (int k = 0; k < 400; ++k) {
    std::vector<std::uint8_t> p(3 + rnd() % 60);
    for (auto& b : p) b = static_cast<std::uint8_t>(rnd());
    p[0] = 0;
    p[1] = static_cast<std::uint8_t>(p.size());
    p[2] = types[rnd() % sizeof types];
    if (p[2] == 'V' || p[2] == 'S') continue;  // keep the session v2 and paused
    ASSERT_EQ(c.send_raw(p.data(), p.size()), Errc::kOk) << k;
  }
  // Whatever came back (answers, warnings) is consumed; the connection is still up.
  for (int k = 0; k < 50; ++k) {
    const Errc e = c.receive(0.02);
    if (e == Errc::kClosed) FAIL() << c.last_error();
  }
  EXPECT_TRUE(c.connected());
  EXPECT_GT(s.sim.stats().rejected, 50u);
  Client n;
  n.connect("127.0.0.1", s.port());
  const std::uint8_t out = n.setup_outputs({"timestamp"}, 500.0);
  n.start();
  EXPECT_EQ(n.receive(1.0), Errc::kOk);
  (void)out;
}
