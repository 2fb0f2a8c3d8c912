// semsafe-semantic-node watching live scene files: the scene and rules files are
// rewritten while the node runs and the test reads the scene topic over DDS (loopback, a domain
// of its own):
//   * object changes in the scene file and rule changes in a --rules file reach the topic (new
//     serial, published at once), a corrupt file and a file that does not validate are rejected,
//     logged and counted, and the last good scene keeps being published;
//   * live-feed mode (--max-file-age): the stamp is the good file's mtime, never refreshed, and
//     publishing pauses while that file is too old, resuming with the next good file;
//   * the whole chain semsafe-perceive stream → semantic node → control node (--plant sim):
//     scenes reach the control node fresh; perception killed → the control node goes stale.
// Every child process is stopped at the end, also on failure (process.hpp).
#include <gtest/gtest.h>

#include <sys/stat.h>

#include <filesystem>
#include <fstream>
#include <optional>
#include <regex>

#include "node_harness.hpp"
#include "pacing.hpp"

using namespace semsafe;
using semsafe::testing::Observer;
using semsafe::testing::Process;
namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;

double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

void write_atomic(const std::string& path, const std::string& text) {
  {
    std::ofstream f(path + ".tmp", std::ios::trunc);
    f << text;
  }
  fs::rename(path + ".tmp", path);
}

std::int64_t mtime_ns(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return -1;
  return static_cast<std::int64_t>(st.st_mtim.tv_sec) * 1000000000 + st.st_mtim.tv_nsec;
}

std::string shipped_scene() { return Process::slurp(semsafe::testing::model_path("scenes/table4_electronics.json")); }

// The shipped scene with the laptop at x and, optionally, a knife added.
std::string scene_text(double laptop_x, bool knife) {
  std::string s = shipped_scene();
  const std::string from = "\"xyz\": [0.60, 0.30, 0.01]";
  const auto p = s.find(from);
  EXPECT_NE(p, std::string::npos);
  char buf[64];
  std::snprintf(buf, sizeof buf, "\"xyz\": [%.3f, 0.30, 0.01]", laptop_x);
  s.replace(p, from.size(), buf);
  if (knife) {
    const std::string anchor = "\"objects\": [";
    s.insert(s.find(anchor) + anchor.size(),
             "\n    {\"id\": \"knife\", \"label\": \"kitchen knife\", \"attributes\": [\"sharp\"], \"pose\": {\"xyz\": [0.55, -0.05, 0.01]},"
             " \"polyhedron\": {\"box\": {\"size\": [0.20, 0.03, 0.02]}}},");
  }
  return s;
}

// Reads the scene topic of `domain` and decodes every sample like the control node does.
class SceneReader {
 public:
  explicit SceneReader(int domain) : participant_(domain, dds::default_loopback_config()) {
    reader_ = participant_.create_reader(dds::Topic::kScene);
  }
  void poll() {
    dds::take_each<semsafe_msg_SemanticScene>(reader_, [&](const semsafe_msg_SemanticScene& m, const dds_sample_info_t& info) {
      if (!info.valid_data) return;
      last_ = dds::decode_scene(m, semantics::SceneLimits::for_cell(semsafe::testing::dds_cell()),
                                semantics::RuleContext::for_cell(semsafe::testing::dds_cell()));
      ++count_;
      last_receipt_ = Clock::now();
    });
  }
  bool wait_for(const std::function<bool()>& pred, double timeout_s) {
    const auto end = Clock::now() + std::chrono::duration<double>(timeout_s);
    while (Clock::now() < end) {
      poll();
      if (last_ && pred()) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    poll();
    return last_ && pred();
  }
  // Polls for `seconds`; returns the longest gap between received samples in that time (from its
  // start when none arrives).
  double longest_gap(double seconds) {
    const auto t0 = Clock::now();
    auto prev = t0;
    double gap = 0;
    const std::uint64_t c0 = count_;
    std::uint64_t c = c0;
    while (since(t0) < seconds) {
      poll();
      if (count_ != c) {
        gap = std::max(gap, std::chrono::duration<double>(last_receipt_ - prev).count());
        prev = last_receipt_;
        c = count_;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return std::max(gap, std::chrono::duration<double>(Clock::now() - prev).count());
  }
  const dds::DecodedScene& last() const { return *last_; }
  std::uint64_t count() const { return count_; }

  const semantics::SceneObject* object(const std::string& id) const {
    for (const semantics::SceneObject& o : last_->scene.objects)
      if (o.id == id) return &o;
    return nullptr;
  }

 private:
  dds::Participant participant_;
  dds_entity_t reader_ = 0;
  std::optional<dds::DecodedScene> last_;
  std::uint64_t count_ = 0;
  Clock::time_point last_receipt_ = Clock::now();
};

std::string work_dir(const std::string& name) {
  const std::string d = semsafe::testing::log_dir() + "/" + name;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

TEST(DdsWatch, FileChangesReachTheTopicAndBadFilesAreRejected) {
  const int domain = semsafe::testing::unique_domain_id(31);
  const std::string dir = work_dir("watch_files_" + std::to_string(domain));
  const std::string scene = dir + "/scene.json", rules = dir + "/rules.json";
  write_atomic(scene, scene_text(0.60, false));
  write_atomic(rules, "{\"format\": \"semsafe.rules/1\", \"rules\": []}\n");
  SceneReader rd(domain);
  Process node({SEMSAFE_SEMANTIC_NODE, "--scene", scene, "--rules", rules, "--domain", std::to_string(domain), "--rate", "5"}, dir + "/node");

  // 1. the file as started
  ASSERT_TRUE(rd.wait_for([&] { return rd.object("laptop") != nullptr; }, 15.0)) << node.err();
  EXPECT_NEAR(rd.object("laptop")->pose.translation().x(), 0.60, 1e-12);
  EXPECT_EQ(rd.last().scene.objects.size(), 4u);
  EXPECT_EQ(rd.object("knife"), nullptr);

  // 2. the laptop moves and a knife appears: published at once with a new serial
  std::uint64_t serial = rd.last().serial;
  auto t_write = Clock::now();
  write_atomic(scene, scene_text(0.45, true));
  ASSERT_TRUE(rd.wait_for([&] { return rd.object("knife") != nullptr; }, 3.0)) << node.err();
  const double latency = since(t_write);
  EXPECT_NEAR(rd.object("laptop")->pose.translation().x(), 0.45, 1e-12);
  EXPECT_EQ(rd.last().scene.objects.size(), 5u);
  EXPECT_TRUE(rd.object("knife")->attributes.has(semantics::Attribute::kSharp));
  EXPECT_GT(rd.last().serial, serial);
  // at once: file check every 50 ms + 20 ms settling, not the next 200 ms period (generous bound
  // for the shared machine)
  EXPECT_LT(latency, 0.6);

  // 3. a rule on the knife in the --rules file: re-merged against the new scene
  write_atomic(rules,
               "{\"format\": \"semsafe.rules/1\", \"rules\": [{\"type\": \"keep_out\", \"subject\": {\"arm\": \"ur5e\", \"part\": \"tool\"},"
               " \"object\": \"knife\", \"margin_m\": 0.123, \"reason\": \"test: blade\"}]}\n");
  auto has_rule = [&] {
    for (const semantics::MergedRule& r : rd.last().rules.rules)
      if (r.rule.object == "knife" && r.rule.type == semantics::RuleType::kKeepOut)
        for (const semantics::Provenance& p : r.sources)
          if (p.margin_m == 0.123) return true;
    return false;
  };
  ASSERT_TRUE(rd.wait_for(has_rule, 3.0)) << node.err();

  // 4. a corrupt (truncated) scene file: rejected, counted, the last good scene stays published
  const std::string good = scene_text(0.45, true);
  write_atomic(scene, good.substr(0, good.size() / 2));
  const std::uint64_t c_corrupt = rd.count();
  std::this_thread::sleep_for(std::chrono::milliseconds(1200));
  ASSERT_TRUE(rd.wait_for([&] { return rd.count() >= c_corrupt + 4; }, 2.0)) << "publishing stopped after a corrupt file\n" << node.err();
  EXPECT_NEAR(rd.object("laptop")->pose.translation().x(), 0.45, 1e-12);
  EXPECT_NE(rd.object("knife"), nullptr);
  EXPECT_TRUE(has_rule());
  EXPECT_NE(node.err().find("scene reload failed, keeping the last good scene"), std::string::npos) << node.err();
  EXPECT_NE(node.err().find("not valid JSON"), std::string::npos) << node.err();

  // 5. valid JSON that does not validate (an attribute outside the vocabulary): rejected too
  std::string bad = scene_text(0.30, true);
  bad.replace(bad.find("[\"sharp\"]"), 9, "[\"radioactive\"]");
  write_atomic(scene, bad);
  const std::uint64_t c_bad = rd.count();
  std::this_thread::sleep_for(std::chrono::milliseconds(1000));
  ASSERT_TRUE(rd.wait_for([&] { return rd.count() >= c_bad + 3; }, 2.0)) << node.err();
  EXPECT_NEAR(rd.object("laptop")->pose.translation().x(), 0.45, 1e-12);
  EXPECT_NE(node.err().find("radioactive"), std::string::npos) << node.err();

  // 6. a good pair again, the scene without the knife and the rules without the knife's rule,
  // written one right after the other: the settling reads them together (the new scene with the
  // old rules would not resolve "knife")
  write_atomic(scene, scene_text(0.70, false));
  write_atomic(rules, "{\"format\": \"semsafe.rules/1\", \"rules\": []}\n");
  ASSERT_TRUE(rd.wait_for([&] { return rd.object("knife") == nullptr && std::abs(rd.object("laptop")->pose.translation().x() - 0.70) < 1e-12; }, 3.0))
      << node.err();
  EXPECT_FALSE(has_rule());

  EXPECT_EQ(node.stop(SIGTERM), 0);
  const nlohmann::json s = semsafe::testing::parse_summary(node);
  ASSERT_TRUE(s.is_object()) << node.out() << node.err();
  std::printf("[watch] %s; change → topic %.0f ms\n", s.dump().c_str(), latency * 1e3);
  // exactly 2 failed and 3 good reloads unless the machine stalled the test > 20 ms between the
  // two writes of step 6 (then the half-written pair fails once more and is counted)
  EXPECT_GE(s["scene_reloads_failed"].get<int>(), 2);
  EXPECT_LE(s["scene_reloads_failed"].get<int>(), 3);
  EXPECT_GE(s["scene_reloads"].get<int>(), 3);
  EXPECT_LE(s["scene_reloads"].get<int>(), 4);
  EXPECT_EQ(s["stale_periods"].get<int>(), 0);
}

TEST(DdsWatch, LiveFeedKeepsTheCaptureStampAndPausesWhenStale) {
  const int domain = semsafe::testing::unique_domain_id(37);
  const std::string dir = work_dir("watch_live_" + std::to_string(domain));
  const std::string scene = dir + "/scene.json";
  write_atomic(scene, scene_text(0.60, false));
  SceneReader rd(domain);
  Process node({SEMSAFE_SEMANTIC_NODE, "--scene", scene, "--domain", std::to_string(domain), "--rate", "10", "--max-file-age", "0.6"},
               dir + "/node");
  // a feed at 5 Hz for 2 s: samples keep coming, stamped with the file's mtime
  ASSERT_TRUE(rd.wait_for([&] { return true; }, 15.0)) << node.err();
  const auto t0 = Clock::now();
  int written = 0;
  double feed_gap = 0;
  auto prev = Clock::now();
  std::uint64_t c = rd.count();
  while (since(t0) < 2.0) {
    write_atomic(scene, scene_text(0.50 + 0.01 * (written % 10), false));
    ++written;
    const auto tw = Clock::now();
    while (since(tw) < 0.2) {
      rd.poll();
      if (rd.count() != c) {
        feed_gap = std::max(feed_gap, since(prev));
        prev = Clock::now();
        c = rd.count();
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(150));
  ASSERT_TRUE(rd.wait_for([&] { return true; }, 1.0));
  rd.poll();
  const std::int64_t good_mtime = mtime_ns(scene);
  EXPECT_LT(feed_gap, 0.55);  // 10 Hz plus reloads: no pause while the feed is alive (slack for a loaded machine)
  EXPECT_EQ(rd.last().stamp_ns, good_mtime);  // capture time = the good file's mtime

  // corrupt file: the last good scene stays, with its original stamp
  write_atomic(scene, "{\"format\": \"semsafe.scene/1\", \"objects\": [");
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  rd.poll();
  EXPECT_EQ(rd.last().stamp_ns, good_mtime);
  // ... until it is older than 0.6 s: then nothing is published
  const double t_last_good = static_cast<double>(dds::wall_clock_ns() - good_mtime) * 1e-9;
  std::this_thread::sleep_for(std::chrono::duration<double>(std::max(0.0, 0.6 - t_last_good) + 0.25));
  rd.poll();
  const double gap = rd.longest_gap(1.5);
  EXPECT_GE(gap, 1.5) << "samples kept coming from a stale file";
  EXPECT_EQ(rd.last().stamp_ns, good_mtime);

  // a good file: publishing resumes with its mtime
  write_atomic(scene, scene_text(0.65, false));
  const std::int64_t new_mtime = mtime_ns(scene);
  ASSERT_TRUE(rd.wait_for([&] { return rd.last().stamp_ns == new_mtime; }, 2.0)) << node.err();
  EXPECT_NEAR(rd.object("laptop")->pose.translation().x(), 0.65, 1e-12);

  EXPECT_EQ(node.stop(SIGTERM), 0);
  const nlohmann::json s = semsafe::testing::parse_summary(node);
  ASSERT_TRUE(s.is_object()) << node.out() << node.err();
  std::printf("[watch-live] %s; longest gap while fed %.3f s, while stale %.3f s\n", s.dump().c_str(), feed_gap, gap);
  EXPECT_EQ(s["scene_reloads_failed"].get<int>(), 1);
  EXPECT_GE(s["scene_reloads"].get<int>(), written / 2);  // each distinct file (11 of 10–11 here; files may coalesce under load)
  EXPECT_GE(s["stale_periods"].get<int>(), 10);            // ≥ 1.5 s at 10 Hz, minus slack
  EXPECT_NE(node.err().find("publishing paused"), std::string::npos);
  EXPECT_NE(node.err().find("publishing resumed"), std::string::npos);
}

TEST(DdsWatch, PerceptionStreamToSemanticToControlNode) {
  const int domain = semsafe::testing::unique_domain_id(41);
  const std::string dir = work_dir("watch_chain_" + std::to_string(domain));
  const std::string scene = dir + "/perceived.json", rules = dir + "/unknown_rules.json";
  Process perceive({SEMSAFE_PERCEIVE, "stream", "--scene", semsafe::testing::model_path("scenes/table4_electronics.json"), "--out", scene,
                    "--rules", rules, "--hz", "5", "--frames", "0"},
                   dir + "/perceive");
  const auto t0 = Clock::now();
  while (since(t0) < 30.0 && !(fs::exists(scene) && fs::exists(rules)) && perceive.running())
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  ASSERT_TRUE(fs::exists(scene) && fs::exists(rules)) << perceive.err();

  Observer obs(domain, "scenes/table4_electronics.json");
  SceneReader rd(domain);
  Process control({SEMSAFE_CONTROL_NODE, "--plant", "sim", "--level", "velocity", "--domain", std::to_string(domain), "--scene-max-age", "0.5"},
                  dir + "/control");
  Process semantic({SEMSAFE_SEMANTIC_NODE, "--scene", scene, "--rules", rules, "--domain", std::to_string(domain), "--rate", "5",
                    "--max-file-age", "3"},
                   dir + "/semantic");
  ASSERT_TRUE(obs.wait_for([&] { return obs.status().seen && !obs.status().stale && obs.status().scene_sequence > 0; }, 20.0))
      << "no fresh scene reached the control node\n" << control.err() << semantic.err() << perceive.err();
  // the perceived scene is what travels: tracked ids of the pipeline ("laptop_1"), not the file's
  ASSERT_TRUE(rd.wait_for([&] { return rd.object("laptop_1") != nullptr; }, 5.0)) << semantic.err();
  EXPECT_TRUE(rd.object("laptop_1")->attributes.has(semantics::Attribute::kElectronic));

  // 4 s of the chain: scenes keep arriving, never stale
  const std::uint64_t rx0 = obs.status().scenes_received, seq0 = obs.status().scene_sequence;
  int stale_seen = 0;
  const auto t1 = Clock::now();
  while (since(t1) < 4.0) {
    obs.poll();
    rd.poll();
    if (obs.status().stale) ++stale_seen;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  const std::uint64_t rx = obs.status().scenes_received - rx0;
  std::printf("[chain] %llu scenes received by the control node in 4 s, scene sequence %llu → %llu\n", static_cast<unsigned long long>(rx),
              static_cast<unsigned long long>(seq0), static_cast<unsigned long long>(obs.status().scene_sequence));
  SEMSAFE_EXPECT_PACED(EXPECT_EQ(stale_seen, 0));
  SEMSAFE_EXPECT_PACED(EXPECT_GE(rx, 12u));  // 5 Hz + a reload per perceived frame
  EXPECT_GT(obs.status().scene_sequence, seq0);
  EXPECT_EQ(obs.status().scenes_rejected, 0u);

  // perception dies: the file ages, the semantic node pauses, the control node goes stale
  // (max file age 3 s: a frame takes ≈ 0.3 s of CPU here, several times that on a loaded CI machine)
  perceive.stop(SIGKILL);
  const auto killed = Clock::now();
  ASSERT_TRUE(obs.wait_for([&] { return obs.status().stale; }, 8.0)) << "control node not stale after perception died\n" << semantic.err();
  const double to_stale = since(killed);
  std::printf("[chain] perception killed → control node stale after %.2f s (file max age 3 s + scene max age 0.5 s)\n", to_stale);
  SEMSAFE_EXPECT_PACED(EXPECT_GT(to_stale, 0.5));

  EXPECT_EQ(semantic.stop(SIGTERM), 0);
  EXPECT_EQ(control.stop(SIGTERM), 0);
  const nlohmann::json s = semsafe::testing::parse_summary(semantic);
  ASSERT_TRUE(s.is_object()) << semantic.out() << semantic.err();
  std::printf("[chain] semantic node %s\n", s.dump().c_str());
  SEMSAFE_EXPECT_PACED(EXPECT_GE(s["scene_reloads"].get<int>(), 8));
  EXPECT_GT(s["stale_periods"].get<int>(), 0);
}

}  // namespace
