// The two nodes in two network namespaces joined by a veth pair, each with its own address and
// its own Cyclone configuration (its veth interface, multicast off, the other side as unicast
// peer): the semantic node in one, the control node (in-process simulated arms) in the other.
// Needs CAP_SYS_ADMIN / CAP_NET_ADMIN for `ip netns`; where that is not permitted the test is
// skipped with the reason (never passed silently).
#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>

#include "node_harness.hpp"
#include "pacing.hpp"

using semsafe::testing::Process;

namespace {

int run(const std::string& cmd) { return std::system((cmd + " >/dev/null 2>&1").c_str()); }

std::string capture(const std::string& cmd) {
  std::string out;
  if (FILE* p = ::popen((cmd + " 2>&1").c_str(), "r")) {
    char buf[256];
    while (std::fgets(buf, sizeof buf, p)) out += buf;
    ::pclose(p);
  }
  return out;
}

// Two namespaces and a veth pair; removed (with the pair) on destruction.
struct Netns {
  std::string a, b, va, vb, ip_a, ip_b, error;
  bool ok = false;
  explicit Netns(int salt) {
    const std::string id = std::to_string(::getpid() % 100000);
    a = "ssa" + id;
    b = "ssb" + id;
    va = "sva" + id;
    vb = "svb" + id;
    const int net = 10 + salt % 200;
    ip_a = "10.213." + std::to_string(net) + ".1";
    ip_b = "10.213." + std::to_string(net) + ".2";
    error = capture("ip netns add " + a);
    if (!error.empty() || run("ip netns exec " + a + " true") != 0) {
      if (error.empty()) error = "ip netns exec failed";
      run("ip netns del " + a);
      return;
    }
    ok = run("ip netns add " + b) == 0 && run("ip link add " + va + " type veth peer name " + vb) == 0 &&
         run("ip link set " + va + " netns " + a) == 0 && run("ip link set " + vb + " netns " + b) == 0 &&
         run("ip -n " + a + " addr add " + ip_a + "/24 dev " + va) == 0 && run("ip -n " + b + " addr add " + ip_b + "/24 dev " + vb) == 0 &&
         run("ip -n " + a + " link set " + va + " up") == 0 && run("ip -n " + b + " link set " + vb + " up") == 0 &&
         run("ip -n " + a + " link set lo up") == 0 && run("ip -n " + b + " link set lo up") == 0;
    if (!ok) error = "veth set-up failed: " + capture("ip -n " + a + " addr; ip -n " + b + " addr");
  }
  ~Netns() {
    run("ip netns del " + a);
    run("ip netns del " + b);
    run("ip link del " + va);
  }
};

std::string write_config(const std::string& path, const std::string& iface, const std::string& peer) {
  std::ofstream f(path);
  f << "<CycloneDDS xmlns=\"https://cdds.io/config\"><Domain Id=\"any\"><General><Interfaces><NetworkInterface name=\"" << iface
    << "\"/></Interfaces><AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto</ParticipantIndex>"
       "<MaxAutoParticipantIndex>9</MaxAutoParticipantIndex><Peers><Peer address=\""
    << peer << "\"/></Peers></Discovery></Domain></CycloneDDS>\n";
  return path;
}

TEST(DdsNetns, NodesInTwoNamespacesOverVeth) {
  if (::geteuid() != 0) GTEST_SKIP() << "ip netns needs root (CAP_SYS_ADMIN); not running as root";
  Netns ns(semsafe::testing::unique_domain_id(31));
  if (!ns.ok && ns.error.find("ermission") != std::string::npos) GTEST_SKIP() << "ip netns is not permitted here: " << ns.error;
  if (!ns.ok && ns.error.find("netns exec failed") != std::string::npos) GTEST_SKIP() << "ip netns exec is not permitted here";
  ASSERT_TRUE(ns.ok) << ns.error;
  const int domain = semsafe::testing::unique_domain_id(31);
  const std::string logs = semsafe::testing::log_dir() + "/netns_" + std::to_string(domain);
  const std::string cfg_a = write_config(logs + "_a.xml", ns.va, ns.ip_b);
  const std::string cfg_b = write_config(logs + "_b.xml", ns.vb, ns.ip_a);
  Process control({"/usr/sbin/ip", "netns", "exec", ns.b, SEMSAFE_CONTROL_NODE, "--plant", "sim", "--domain", std::to_string(domain),
                   "--dds-config", cfg_b, "--seconds", "6", "--name", "control_ns"},
                  logs + "_control");
  Process semantic({"/usr/sbin/ip", "netns", "exec", ns.a, SEMSAFE_SEMANTIC_NODE, "--scene",
                    semsafe::testing::model_path("scenes/table4_electronics.json"), "--domain", std::to_string(domain), "--dds-config", cfg_a,
                    "--target", "ur5e:0.6,0.3,0.3", "--name", "semantic_ns"},
                   logs + "_semantic");
  for (int i = 0; i < 1500 && control.running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  EXPECT_EQ(control.stop(SIGTERM), 0) << control.err();
  EXPECT_EQ(semantic.stop(SIGTERM), 0) << semantic.err();
  const nlohmann::json s = semsafe::testing::parse_summary(control);
  ASSERT_TRUE(s.is_object()) << control.out() << control.err();
  std::printf("[netns] %s <-> %s over %s/%s: %s\n", ns.ip_a.c_str(), ns.ip_b.c_str(), ns.va.c_str(), ns.vb.c_str(), s.dump().c_str());
  // the scene stream crossed the veth: scenes at ~5 Hz for most of the 6 s, the command too
  EXPECT_GE(s["scenes_received"].get<int>(), 15);
  EXPECT_EQ(s["scenes_rejected"].get<int>(), 0);
  EXPECT_GE(s["commands_received"].get<int>(), 1);
  SEMSAFE_EXPECT_PACED(EXPECT_GT(s["fresh_cycles"].get<int>(), 1500));
  EXPECT_EQ(s["sem_violation_cycles"].get<int>(), 0);
  SEMSAFE_EXPECT_PACED(EXPECT_NEAR(s["period_mean_us"].get<double>(), 2000.0, 40.0));  // within 2 % (a stall is not caught up: it lengthens the mean)
}

}  // namespace
