// semsafe-semantic-node: publishes the semantic scene and its merged rules at ~5 Hz from a scene
// file, and (optionally) nominal task commands, over Cyclone DDS. The scene file may be live: by
// default the node watches it (and every --rules file) and republishes on change, which is how
// `semsafe-perceive stream` (perception/) feeds it.
//
//   semsafe-semantic-node --scene models/scenes/table4_electronics.json
//       [--cell models/cells/dual_ur.json] [--rules rules.json]... [--no-builtin]
//       [--rate 5] [--domain 0] [--dds-config src/dds/config/loopback.xml] [--name semantic]
//       [--target ARM:x,y,z[@t][;x,y,z@t...]]... [--seconds 0]
//       [--no-watch] [--max-file-age S]
//
// --target gives an arm's nominal TCP path (world, metres; the tool points down), one waypoint or
// a timed list; it is published once (transient-local).
// Watching (default; --no-watch loads once): every 50 ms (or every period if shorter) the scene
// and rules files are stat()ed (device, inode, size, mtime: an atomic rename gives a new inode);
// on a change (settled: unchanged for 20 ms, so a scene + rules pair written one after the other is
// read together) everything is reloaded, the rules re-merged against the new scene and the result
// published at once with a new serial. A file that fails to load or validate is logged with the
// reason, counted (scene_reloads_failed, once per distinct file state) and ignored: the last good
// scene keeps being published.
// --max-file-age S (> 0: the file is a live feed, e.g. perception): the sample's stamp is the good
// scene file's mtime (its capture time, never refreshed by republishing), and while that is older
// than S seconds nothing is published (counted as stale_periods), so the control node's own
// scene age check (which stamps at receipt) fires and its stale policy takes over; publishing
// resumes with the next good file. Without it (a configured, static scene) the stamp is the
// publish time, as before.
// Stops cleanly on SIGINT / SIGTERM (exit 0) and prints SUMMARY {json}. Exit 1 on set-up errors
// (message on stderr), including a scene that does not load at start.
#include <sys/stat.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <sstream>
#include <thread>
#include <vector>

#include "node_util.hpp"
#include "semsafe/dds/convert.hpp"
#include "semsafe/dds/transport.hpp"
#include "semsafe/error.hpp"
#include "semsafe/model.hpp"
#include "semsafe/rules.hpp"
#include "semsafe/scene.hpp"

using namespace semsafe;
using namespace semsafe::dds;

namespace {

void usage() {
  std::fprintf(stderr,
               "usage: semsafe-semantic-node --scene FILE [--cell FILE] [--rules FILE]... [--no-builtin] [--rate HZ]\n"
               "                             [--domain ID] [--dds-config FILE|XML] [--name NAME]\n"
               "                             [--target ARM:x,y,z[@t][;x,y,z@t...]]... [--seconds S]\n"
               "                             [--no-watch] [--max-file-age S]\n");
}

ArmCommand parse_target(const std::string& spec, const Cell& cell, std::uint64_t serial) {
  const auto colon = spec.find(':');
  if (colon == std::string::npos) throw Error(ErrorCode::kInvalidArgument, "--target \"" + spec + "\": expected ARM:x,y,z");
  const std::string arm = spec.substr(0, colon);
  ArmCommand c;
  for (std::size_t a = 0; a < cell.robots.size(); ++a)
    if (cell.robots[a].name == arm) c.arm = static_cast<int>(a);
  if (c.arm < 0) throw Error(ErrorCode::kInvalidArgument, "--target: unknown arm \"" + arm + "\"");
  c.serial = serial;
  c.active = true;
  Eigen::Matrix3d down;
  down << 1, 0, 0, 0, -1, 0, 0, 0, -1;
  std::stringstream ws(spec.substr(colon + 1));
  std::string item;
  while (std::getline(ws, item, ';')) {
    double x, y, z, t = 0.0;
    char extra = 0;
    const int n = std::sscanf(item.c_str(), "%lf,%lf,%lf@%lf%c", &x, &y, &z, &t, &extra);
    if (n != 3 && n != 4) throw Error(ErrorCode::kInvalidArgument, "--target: waypoint \"" + item + "\" is not x,y,z[@t]");
    if (c.num_waypoints >= kMaxWaypoints) throw Error(ErrorCode::kCapacity, "--target: more than 64 waypoints");
    Waypoint& w = c.waypoints[static_cast<std::size_t>(c.num_waypoints++)];
    w.tcp = Iso3::Identity();
    w.tcp.linear() = down;
    w.tcp.translation() = Eigen::Vector3d(x, y, z);
    w.time_from_start_s = t;
  }
  if (c.num_waypoints == 0) throw Error(ErrorCode::kInvalidArgument, "--target: no waypoint");
  return c;
}

// What identifies one version of a file: an atomic rename gives a new inode, an in-place rewrite a
// new mtime / size.
struct FileState {
  bool exists = false;
  dev_t dev = 0;
  ino_t ino = 0;
  off_t size = 0;
  std::int64_t mtime_ns = 0;
  bool operator==(const FileState&) const = default;
};

FileState file_state(const std::string& path) {
  struct stat st {};
  FileState f;
  if (::stat(path.c_str(), &st) != 0) return f;
  f.exists = true;
  f.dev = st.st_dev;
  f.ino = st.st_ino;
  f.size = st.st_size;
  f.mtime_ns = static_cast<std::int64_t>(st.st_mtim.tv_sec) * 1000000000 + st.st_mtim.tv_nsec;
  return f;
}

struct Loaded {
  semantics::Scene scene;
  semantics::MergedRules merged;
};

// Loads and validates the scene, every explicit rules file (against that scene) and the
// built-in rules, and merges them. Throws semsafe::Error naming the file and the problem.
Loaded load_all(const Cell& cell, const std::string& scene_path, const std::vector<std::string>& rules_paths, bool builtin) {
  Loaded l;
  l.scene = semantics::load_scene_file(scene_path, semantics::SceneLimits::for_cell(cell));
  const semantics::RuleContext ctx = semantics::RuleContext::for_cell(cell);
  std::vector<semantics::SourcedRules> sources;
  for (const std::string& p : rules_paths) sources.push_back({semantics::RuleSource::kExplicit, p, semantics::load_rules_file(p, ctx, &l.scene)});
  if (builtin) sources.push_back({semantics::RuleSource::kBuiltIn, "builtin", semantics::builtin_rules(l.scene)});
  l.merged = semantics::merge_rules(sources, l.scene);
  return l;
}

}  // namespace

int main(int argc, char** argv) {
  node::Args args(argc, argv);
  std::string cell_path = SEMSAFE_DDS_MODELS_DIR "/cells/dual_ur.json", scene_path, config, name = "semantic";
  std::vector<std::string> rules_paths, targets;
  bool builtin = true, watch = true;
  double rate = 5.0, seconds = 0.0, max_file_age = 0.0;
  int domain = 0;
  while (args.more()) {
    const std::string f = args.next_flag();
    if (f == "--scene") scene_path = args.value(f);
    else if (f == "--cell") cell_path = args.value(f);
    else if (f == "--rules") rules_paths.push_back(args.value(f));
    else if (f == "--no-builtin") builtin = false;
    else if (f == "--rate") rate = args.number(f);
    else if (f == "--domain") domain = args.integer(f);
    else if (f == "--dds-config") config = args.value(f);
    else if (f == "--name") name = args.value(f);
    else if (f == "--target") targets.push_back(args.value(f));
    else if (f == "--seconds") seconds = args.number(f);
    else if (f == "--watch") watch = true;
    else if (f == "--no-watch") watch = false;
    else if (f == "--max-file-age") max_file_age = args.number(f);
    else if (f == "--help" || f == "-h") {
      usage();
      return 0;
    } else {
      std::fprintf(stderr, "error: unknown option %s\n", f.c_str());
      usage();
      return 2;
    }
  }
  if (scene_path.empty()) {
    usage();
    return 2;
  }
  if (!(rate > 0 && rate <= 100)) {
    std::fprintf(stderr, "error: --rate must be in (0, 100] Hz\n");
    return 2;
  }
  if (!(max_file_age >= 0 && max_file_age < 1e6)) {
    std::fprintf(stderr, "error: --max-file-age must be >= 0 s (0 = off)\n");
    return 2;
  }
  node::install_stop_handlers();
  try {
    const Cell cell = Cell::from_json_file(cell_path);
    std::vector<std::string> watched{scene_path};
    watched.insert(watched.end(), rules_paths.begin(), rules_paths.end());
    auto states_now = [&] {
      std::vector<FileState> v;
      for (const std::string& p : watched) v.push_back(file_state(p));
      return v;
    };
    std::vector<FileState> states = states_now();
    Loaded cur = load_all(cell, scene_path, rules_paths, builtin);
    std::int64_t scene_mtime_ns = states[0].mtime_ns;  // of the good scene file being published
    std::vector<ArmCommand> commands;
    for (const std::string& t : targets) commands.push_back(parse_target(t, cell, 1));

    Participant participant(domain, config.empty() ? default_loopback_config() : config);
    const dds_entity_t scene_writer = participant.create_writer(Topic::kScene);
    const dds_entity_t command_writer = participant.create_writer(Topic::kCommand);
    std::fprintf(stderr, "[%s] domain %d: scene \"%s\" (%zu objects, %zu merged rules), %zu nominal command(s), %.1f Hz%s%s\n", name.c_str(), domain,
                 cur.scene.name.c_str(), cur.scene.objects.size(), cur.merged.rules.size(), commands.size(), rate, watch ? ", watching the files" : "",
                 max_file_age > 0 ? ", live feed (max file age set)" : "");

    SceneSample sample;
    CommandSample csample;
    std::uint64_t serial = 0, reloads = 0, reloads_failed = 0, stale_periods = 0, commands_sent = 0;
    std::vector<FileState> failed_states;  // the file state whose load last failed (counted once)
    bool paused = false;
    const auto period = std::chrono::nanoseconds(static_cast<std::int64_t>(1e9 / rate));
    const auto check_every = std::min<std::chrono::nanoseconds>(period, std::chrono::milliseconds(50));
    const auto start = std::chrono::steady_clock::now();
    auto next = start, next_check = start + check_every;

    auto publish = [&] {
      const std::int64_t now_ns = wall_clock_ns();
      if (max_file_age > 0 && static_cast<double>(now_ns - scene_mtime_ns) * 1e-9 > max_file_age) {
        ++stale_periods;
        if (!paused)
          std::fprintf(stderr, "[%s] scene file %s is %.2f s old (> --max-file-age %.2f s): publishing paused until a new good file\n", name.c_str(),
                       scene_path.c_str(), static_cast<double>(now_ns - scene_mtime_ns) * 1e-9, max_file_age);
        paused = true;
        return;
      }
      if (paused) std::fprintf(stderr, "[%s] fresh scene file again: publishing resumed\n", name.c_str());
      paused = false;
      encode_scene(cur.scene, cur.merged, name, ++serial, max_file_age > 0 ? scene_mtime_ns : now_ns, sample);
      if (const dds_return_t rc = dds_write(scene_writer, &sample.msg); rc < 0)
        std::fprintf(stderr, "[%s] scene write failed: %s\n", name.c_str(), dds_strretcode(rc));
      if (commands_sent == 0)
        for (const ArmCommand& c : commands) {
          encode_command(c, csample);
          if (const dds_return_t rc = dds_write(command_writer, &csample.msg); rc < 0)
            std::fprintf(stderr, "[%s] command write failed: %s\n", name.c_str(), dds_strretcode(rc));
          ++commands_sent;
        }
    };

    // Returns true when a changed file set was loaded successfully.
    auto check_files = [&]() -> bool {
      std::vector<FileState> now = states_now();
      if (now == states) return false;
      for (int settle = 0; settle < 10 && !node::g_stop.load(); ++settle) {  // settled: unchanged for 20 ms
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
        std::vector<FileState> again = states_now();
        if (again == now) break;
        now = std::move(again);
      }
      states = now;
      try {
        Loaded l = load_all(cell, scene_path, rules_paths, builtin);
        encode_scene(l.scene, l.merged, name, serial + 1, 0, sample);  // IDL bounds checked before the switch
        cur = std::move(l);
        scene_mtime_ns = states[0].mtime_ns;
        failed_states.clear();
        ++reloads;
        std::fprintf(stderr, "[%s] reloaded: scene \"%s\" (%zu objects, %zu merged rules)\n", name.c_str(), cur.scene.name.c_str(),
                     cur.scene.objects.size(), cur.merged.rules.size());
        return true;
      } catch (const std::exception& e) {
        if (states != failed_states) {
          ++reloads_failed;
          failed_states = states;
          std::fprintf(stderr, "[%s] scene reload failed, keeping the last good scene \"%s\": %s\n", name.c_str(), cur.scene.name.c_str(), e.what());
        }
        return false;
      }
    };

    while (!node::g_stop.load()) {
      publish();
      next += period;
      if (seconds > 0 && next - start >= std::chrono::duration<double>(seconds)) break;
      while (!node::g_stop.load() && std::chrono::steady_clock::now() < next) {
        if (watch && std::chrono::steady_clock::now() >= next_check) {
          next_check = std::chrono::steady_clock::now() + check_every;
          if (check_files()) {  // publish the new scene at once; the period restarts
            publish();
            next = std::chrono::steady_clock::now() + period;
          }
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
      }
    }
    std::fprintf(stderr, "[%s] stopped after %llu scene samples\n", name.c_str(), static_cast<unsigned long long>(serial));
    std::printf("SUMMARY {\"scenes_published\": %llu, \"scene_reloads\": %llu, \"scene_reloads_failed\": %llu, \"stale_periods\": %llu}\n",
                static_cast<unsigned long long>(serial), static_cast<unsigned long long>(reloads), static_cast<unsigned long long>(reloads_failed),
                static_cast<unsigned long long>(stale_periods));
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "semsafe-semantic-node: %s\n", e.what());
    return 1;
  }
}
