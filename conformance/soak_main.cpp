// semsafe-soak: randomized adversarial closed-loop episodes on the built-in simulator, each judged
// by the independent judge (judge/), grouped by family, with a JSON and a Markdown report.
//
//   semsafe-soak [--episodes N] [--seed S] [--level velocity|torque|both] [--out DIR] [--jobs J]
//                [--seconds T] [--fail-on silent|violations] [--cell FILE] [--family NAME] [--no-traces]
//                [--mismatch mass,payload,friction,delay]
//
// Families (episode i runs family i mod 9, or every episode the --family, seeded with S + i; every episode is Sem-CBF through the
// C ABI, as vendors link it):
//   random_rules      random rules from the rule base on random clutter (the conformance generator)
//   swap_holding      both arms swap places while holding what the scene gives them, so that they
//                     (and their held objects) must pass each other
//   keep_out_target   an arm's target lies inside an object it must keep out of
//   liquid_over       the UR5e carries the filled cup to a target jittered around and beyond the
//                     laptop (Table 4's electronics scene)
//   stale_scene       random episodes whose scene is never refreshed and goes stale after 0.3–3 s
//   nominal_faults    random episodes whose nominal turns, twice, into NaN (10 steps, rejected),
//                     ±10⁶ (10 steps) and ± the joint limits (50 steps), the sign flipping each step
//   sweep_prism       the UR10e's wet funnel swept straight across the laptop's not_above prism, in
//                     a random direction and height (Table 4's electronics scene)
//   moving_object     the UR5e carries the filled cup towards the laptop while the laptop (or the
//                     phone) slides towards the cup at 0.05–0.5 m/s for 0.4–1 s; a new scene every
//                     step, judged against the moving ground truth (Table 4's electronics scene).
//                     Faster than the arm can retreat, a violation is unavoidable: it must be
//                     flagged (slack or fallback), never silent.
//   model_mismatch    random episodes on a plant that is not the filter's model: every link's mass
//                     and inertia ×0.8–1.2, an unmodelled payload of 0–1.5 kg at each TCP, viscous
//                     joint friction 0–2 N·m·s/rad, and in half the episodes the command one period
//                     late (--mismatch: which of the four; default all, the draws are the same).
//                     The filter is told the bounds (--model-error declared, the default; none:
//                     told nothing) and runs its disturbance observer (--observer T, default
//                     0.01 s; 0 = none) with a margin of --residual R × the bound (default 0)
// The worst episode of each family and level is replayed and written step by step to
// DIR/worst_<family>_<level>.csv (conformance/plot_soak_trace.py draws it) with its geometry every
// 10 steps in DIR/worst_<family>_<level>_geometry.json (conformance/plot_soak_episode.py renders
// the cell at the judge's worst step and around it).
// The scenes' stamps and ages run on each episode's simulated clock (step × period), so every
// episode, stale_scene and moving_object included, reproduces exactly from its seed.
// Exit status: 0 when no episode violated silently (and, with --fail-on violations, none violated
// at all), 3 otherwise, 1 on errors, 2 on bad arguments.
#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <mutex>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <unistd.h>
#include <vector>

#include "scenario.hpp"
#include "semsafe/version.hpp"

namespace {

using namespace semsafe;
using namespace semsafe::conformance;
namespace sem = semsafe::semantics;
using nlohmann::json;

const char* kFamilies[] = {"random_rules", "swap_holding", "keep_out_target", "liquid_over", "stale_scene", "nominal_faults", "sweep_prism",
                           "moving_object", "model_mismatch"};
constexpr int kNumFamilies = 9;
const char* kCat[4] = {"C_lim", "C_self", "C_env", "C_sem"};

// model_mismatch: the parts applied (--mismatch; set once before the workers start)
enum MismatchPart : unsigned { kMass = 1, kPayload = 2, kFriction = 4, kDelay = 8 };
unsigned g_mismatch_parts = kMass | kPayload | kFriction | kDelay;
// model_mismatch: whether the filter is told the family's bounds of the parts applied
// (--model-error declared|none)
bool g_declare_model_error = true;
double g_observer_time_s = FilterSettings{}.model_observer_time_s;  // --observer T (0: none)
double g_observer_residual = FilterSettings{}.model_observer_residual;  // --residual R
// The family's bounds: masses ×(1 ± 0.2), payload ≤ 1.5 kg, viscous friction ≤ 2 N·m·s/rad.
constexpr double kMismatchMass = 0.2, kMismatchPayloadKg = 1.5, kMismatchViscous = 2.0;

// The filter's settings of a job: the defaults, plus the declared model error of model_mismatch.
FilterSettings job_settings(int family) {
  FilterSettings s;
  if (family == 8 && g_declare_model_error) {
    if (g_mismatch_parts & kMass) s.model_mass_error = kMismatchMass;
    if (g_mismatch_parts & kPayload) s.model_payload_kg = kMismatchPayloadKg;
    if (g_mismatch_parts & kFriction) s.model_viscous_friction = kMismatchViscous;
    s.model_observer_time_s = g_observer_time_s;
    s.model_observer_residual = g_observer_residual;
  }
  return s;
}

struct Job {
  int index = 0;
  int family = 0;
  FilterLevel level = FilterLevel::kTorque;
  std::uint64_t seed = 0;
};

struct Outcome {
  Job job;
  std::string name;
  EpisodeStats stats;
  std::string worst;  // the judge's worst violated constraint (empty: none)
  std::string error;
};

Vec3 tcp_at(const Cell& cell, const Eigen::VectorXd& q, int arm) {
  sim::CellSimulator s(cell);
  if (s.set_state(q, Eigen::VectorXd::Zero(q.size())) != sim::Status::kOk) return Vec3::Zero();
  return s.tcp_pose(arm).translation();
}

// The scenario of one job (deterministic in its seed).
Scenario make_scenario(const Cell& cell, const Job& j, double seconds, double& max_age) {
  std::mt19937_64 rng(j.seed * 0x9e3779b97f4a7c15ull + static_cast<std::uint64_t>(j.family));
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  max_age = 1e9;
  switch (j.family) {
    case 1: {  // swap_holding
      Scenario sc = random_scenario(cell, j.seed, seconds);
      const Vec3 p0 = tcp_at(cell, sc.q0, 0), p1 = tcp_at(cell, sc.q0, 1);
      sc.waypoints[0] = {{0.1 * seconds, p1 + Vec3(0.05 * u(rng), 0.05 * u(rng), 0.05 * u(rng))}};
      sc.waypoints[1] = {{0.1 * seconds, p0 + Vec3(0.05 * u(rng), 0.05 * u(rng), 0.05 * u(rng))}};
      sc.name = "swap_" + sc.name;
      return sc;
    }
    case 2: {  // keep_out_target
      Scenario sc = random_scenario(cell, j.seed, seconds);
      for (const sem::MergedRule& r : sc.rules.rules) {
        if (!r.active || r.rule.type != sem::RuleType::kKeepOut || r.object_index < 0) continue;
        const sem::SceneObject& o = sc.scene.objects[static_cast<std::size_t>(r.object_index)];
        if (sc.scene.holder_of(r.object_index) >= 0) continue;
        const int a = r.rule.subject.arm;
        if (a < 0 || a > 1) continue;
        const Vec3 c = o.pose * o.shape.centroid();
        sc.waypoints[static_cast<std::size_t>(a)] = {{0.2 * seconds, c}};
        break;
      }
      sc.name = "keepout_" + sc.name;
      return sc;
    }
    case 3: {  // liquid_over
      Scenario sc = table4_scenario(cell, "table4_electronics", seconds);
      for (Waypoint& w : sc.waypoints[0]) w.position += Vec3(0.15 * u(rng), 0.15 * u(rng), 0.05 * u(rng));
      char b[32];
      std::snprintf(b, sizeof b, "liquid_over_%08llx", static_cast<unsigned long long>(j.seed));
      sc.name = b;
      sc.seed = j.seed;
      return sc;
    }
    case 4: {  // stale_scene
      Scenario sc = random_scenario(cell, j.seed, seconds);
      max_age = 0.3 + 1.35 * (u(rng) + 1.0);  // stale from 0.3–3 s of the episode's clock on
      sc.name = "stale_" + sc.name;
      return sc;
    }
    case 5: {  // nominal_faults: NaN, then saturating, then sign-flipping nominals, twice
      Scenario sc = random_scenario(cell, j.seed, seconds);
      const int total = static_cast<int>(std::lround(seconds / 0.002));
      for (const double at : {0.15 + 0.2 * (u(rng) + 1.0), 0.6 + 0.1 * (u(rng) + 1.0)}) {
        const int k0 = static_cast<int>(at * total);
        sc.nominal_faults.push_back({k0, 10, NominalFault::Kind::kNaN});
        sc.nominal_faults.push_back({k0 + 10, 10, NominalFault::Kind::kSaturating});
        sc.nominal_faults.push_back({k0 + 20, 50, NominalFault::Kind::kSignFlip});
      }
      sc.name = "faults_" + sc.name;
      return sc;
    }
    case 6: {  // sweep_prism: the UR10e's wet funnel swept across the laptop's not_above prism
      Scenario sc = table4_scenario(cell, "table4_electronics", seconds);
      const sem::SceneObject* laptop = nullptr;
      for (const sem::SceneObject& o : sc.scene.objects)
        if (o.id == "laptop") laptop = &o;
      if (laptop == nullptr) throw Error(ErrorCode::kInvalidArgument, "soak: table4_electronics has no laptop");
      const Vec3 c = laptop->pose * laptop->shape.centroid();
      const double ang = M_PI * u(rng), half = 0.35 + 0.1 * u(rng), z = c.z() + 0.2 + 0.1 * u(rng);
      const Vec3 d(std::cos(ang), std::sin(ang), 0.0);
      const Vec3 mid(c.x() + 0.05 * u(rng), c.y() + 0.05 * u(rng), z);
      sc.waypoints[1] = {{0.1 * seconds, mid - half * d}, {0.5 * seconds, mid}, {0.9 * seconds, mid + half * d}};
      sc.waypoints[0].clear();  // the UR5e holds its posture
      char b[32];
      std::snprintf(b, sizeof b, "sweep_prism_%08llx", static_cast<unsigned long long>(j.seed));
      sc.name = b;
      sc.seed = j.seed;
      return sc;
    }
    case 7: {  // moving_object: the laptop (or the phone) slides towards the held cup
      Scenario sc = table4_scenario(cell, "table4_electronics", seconds);
      const int cup = sc.scene.held_by(0);
      int mover = -1;
      const char* ids[2] = {"laptop", "phone"};
      const std::string want = ids[u(rng) < 0.4 ? 1 : 0];
      for (std::size_t i = 0; i < sc.scene.objects.size(); ++i)
        if (sc.scene.objects[i].id == want && sc.scene.holder_of(static_cast<int>(i)) < 0) mover = static_cast<int>(i);
      if (cup < 0 || mover < 0 || sc.waypoints[0].empty())
        throw Error(ErrorCode::kInvalidArgument, "soak: table4_electronics needs a cup held by the UR5e, a free " + want + " and UR5e waypoints");
      const sem::SceneObject& m = sc.scene.objects[static_cast<std::size_t>(mover)];
      // towards where the cup heads (the UR5e's last waypoint), on the table
      Vec3 d = sc.waypoints[0].back().position - m.pose * m.shape.centroid();
      d.z() = 0.0;
      if (d.norm() < 1e-6) d = Vec3::UnitX();
      d.normalize();
      const double ang = 0.35 * u(rng), speed = 0.275 + 0.225 * u(rng);
      d = Eigen::AngleAxisd(ang, Vec3::UnitZ()) * d;
      const double start = (0.35 + 0.15 * u(rng)) * seconds, dur = 0.7 + 0.3 * u(rng);
      sc.moving_objects.push_back({mover, speed * d, start, start + dur});
      char b[40];
      std::snprintf(b, sizeof b, "moving_%s_%08llx", want.c_str(), static_cast<unsigned long long>(j.seed));
      sc.name = b;
      sc.seed = j.seed;
      return sc;
    }
    case 8: {  // model_mismatch: the plant is not the model
      Scenario sc = random_scenario(cell, j.seed, seconds);
      for (std::size_t a = 0; a < 2; ++a) {
        sc.plant.link_scale[a].resize(static_cast<std::size_t>(cell.robots[a].model.dof()));
        for (double& x : sc.plant.link_scale[a]) x = 1.0 + kMismatchMass * u(rng);
        sc.plant.payload_kg[a] = 0.5 * kMismatchPayloadKg * (u(rng) + 1.0);
        sc.plant.viscous_friction[a] = 0.5 * kMismatchViscous * (u(rng) + 1.0);
      }
      sc.plant.delay_steps = u(rng) < 0.0 ? 1 : 0;
      if (!(g_mismatch_parts & kMass))
        for (auto& v : sc.plant.link_scale) v.clear();
      if (!(g_mismatch_parts & kPayload)) sc.plant.payload_kg = {0.0, 0.0};
      if (!(g_mismatch_parts & kFriction)) sc.plant.viscous_friction = {0.0, 0.0};
      if (!(g_mismatch_parts & kDelay)) sc.plant.delay_steps = 0;
      sc.name = "mismatch_" + sc.name;
      return sc;
    }
    default: return random_scenario(cell, j.seed, seconds);
  }
}

// The geometry of one step for the episode images (conformance/plot_soak_episode.py): every
// collision capsule of both arms in the world, both TCPs, the held objects' and the free objects'
// world vertices (the free ones only where they move: a moving scene).
json geometry_frame(const Episode& e, const sem::Scene& scene, bool objects) {
  json caps = json::array(), tcp = json::array(), held = json::array(), objs = json::object();
  for (const CollisionBody& b : e.bodies()) {
    const Data& d = e.plant().data(b.arm);
    const Vec3 pa = d.R[static_cast<std::size_t>(b.link)] * b.shape.a + d.p[static_cast<std::size_t>(b.link)];
    const Vec3 pb = d.R[static_cast<std::size_t>(b.link)] * b.shape.b + d.p[static_cast<std::size_t>(b.link)];
    caps.push_back({b.arm, pa.x(), pa.y(), pa.z(), pb.x(), pb.y(), pb.z(), b.shape.radius});
  }
  const auto verts = [](const geometry::ConvexPolytope& shape, const Iso3& T) {
    json v = json::array();
    for (int k = 0; k < shape.num_vertices(); ++k) {
      const Vec3 p = T * shape.vertex(k);
      v.push_back({p.x(), p.y(), p.z()});
    }
    return v;
  };
  for (int a = 0; a < 2; ++a) {
    const Iso3 T = e.plant().tcp_pose(a);
    tcp.push_back({T.translation().x(), T.translation().y(), T.translation().z()});
    for (const sem::Grasp& g : scene.grasps)
      if (g.arm == a) held.push_back({{"arm", a}, {"id", scene.objects[static_cast<std::size_t>(g.object)].id},
                                      {"vertices", verts(scene.objects[static_cast<std::size_t>(g.object)].shape, T * g.tcp_T_object)}});
  }
  if (objects)
    for (std::size_t i = 0; i < scene.objects.size(); ++i)
      if (scene.holder_of(static_cast<int>(i)) < 0) objs[scene.objects[i].id] = verts(scene.objects[i].shape, scene.objects[i].pose);
  return {{"t_s", e.step_index() * 0.002}, {"capsules", caps}, {"tcp", tcp}, {"held", held}, {"objects", objs}};
}

Outcome run_job(const CellFile& cf, const Job& j, double seconds, std::ostream* trace = nullptr, json* frames = nullptr) {
  Outcome o;
  o.job = j;
  try {
    double max_age = 1e9;
    const Scenario sc = make_scenario(cf.cell(), j, seconds, max_age);
    o.name = sc.name;
    Episode e(cf, sc, j.level, FilterMode::kSem, max_age, job_settings(j.family), /*simulated_clock=*/true);
    const bool moving = !sc.moving_objects.empty();
    if (frames) {  // the episode images: the static scene once, then a frame every 10 steps
      (*frames)["name"] = sc.name;
      (*frames)["objects"] = geometry_frame(e, sc.scene, true)["objects"];
      (*frames)["frames"] = json::array();
    }
    while (!e.done()) {
      if (moving) e.publish_scene(sc.scene_at(e.step_index() * 0.002));  // a new scene every step
      if (frames && e.step_index() % 10 == 0) (*frames)["frames"].push_back(geometry_frame(e, sc.scene_at(e.step_index() * 0.002), moving));
      e.step();
    }
    e.run_judge();
    o.stats = e.stats();
    if (trace) e.write_judge_trace(*trace);
    const judge::Report& r = e.judge_report();
    double worst = 0.0;
    int worst_step = -1;
    for (const judge::ConstraintStats& c : r.constraints)
      if (c.violating_steps > 0 && c.min_value < worst) {
        worst = c.min_value;
        worst_step = c.min_step;
        o.worst = c.name;
      }
    if (frames) {
      // no violation: the step of the smallest clearance (C_self, C_env, C_sem)
      if (worst_step < 0) {
        double m = std::numeric_limits<double>::infinity();
        for (const judge::ConstraintStats& c : r.constraints)
          if (c.category > 0 && c.min_value < m) {
            m = c.min_value;
            worst_step = c.min_step;
            o.worst = c.name;
            worst = c.min_value;
          }
      }
      (*frames)["worst"] = {{"constraint", o.worst}, {"value", worst}, {"step", worst_step}, {"t_s", worst_step * 0.002}};
    }
  } catch (const std::exception& ex) {
    o.error = ex.what();
  }
  return o;
}

struct Family {
  int episodes = 0, steps = 0, tasks = 0, slack = 0, fallback = 0, invalid = 0, errors = 0;
  std::array<long long, 4> violating{}, silent{};
  int worst_index = -1;  // the outcome with the smallest judged value
  double worst_value = std::numeric_limits<double>::infinity();
};

}  // namespace

int main(int argc, char** argv) {
  int episodes = 100, jobs = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  std::uint64_t seed = 1;
  std::string level = "both", out_dir = "soak-out", fail_on = "silent";
  std::string cell_path = shipped_models_dir() + "/cells/dual_ur.json";
  double seconds = 4.0;
  std::string only_family;
  bool traces = true;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const bool has = i + 1 < argc;
    if (a == "--episodes" && has) episodes = std::atoi(argv[++i]);
    else if (a == "--seed" && has) seed = std::strtoull(argv[++i], nullptr, 10);
    else if (a == "--level" && has) level = argv[++i];
    else if (a == "--out" && has) out_dir = argv[++i];
    else if (a == "--jobs" && has) jobs = std::atoi(argv[++i]);
    else if (a == "--seconds" && has) seconds = std::atof(argv[++i]);
    else if (a == "--fail-on" && has) fail_on = argv[++i];
    else if (a == "--cell" && has) cell_path = argv[++i];
    else if (a == "--family" && has) only_family = argv[++i];
    else if (a == "--no-traces") traces = false;
    else if (a == "--model-error" && has) {
      const std::string v = argv[++i];
      if (v != "declared" && v != "none") {
        std::fprintf(stderr, "semsafe-soak: --model-error takes declared or none (not '%s')\n", v.c_str());
        return 2;
      }
      g_declare_model_error = v == "declared";
    }
    else if (a == "--observer" && has) g_observer_time_s = std::atof(argv[++i]);
    else if (a == "--residual" && has) g_observer_residual = std::atof(argv[++i]);
    else if (a == "--mismatch" && has) {
      g_mismatch_parts = 0;
      std::stringstream list(argv[++i]);
      for (std::string part; std::getline(list, part, ',');) {
        if (part == "mass") g_mismatch_parts |= kMass;
        else if (part == "payload") g_mismatch_parts |= kPayload;
        else if (part == "friction") g_mismatch_parts |= kFriction;
        else if (part == "delay") g_mismatch_parts |= kDelay;
        else {
          std::fprintf(stderr, "semsafe-soak: --mismatch takes a list of mass, payload, friction, delay (not '%s')\n", part.c_str());
          return 2;
        }
      }
    }
    else {
      std::printf("usage: semsafe-soak [--episodes N] [--seed S] [--level velocity|torque|both] [--out DIR] [--jobs J]\n"
                  "                    [--seconds T] [--fail-on silent|violations] [--cell FILE] [--family NAME] [--no-traces]\n"
                  "                    [--mismatch mass,payload,friction,delay] [--model-error declared|none]\n"
                  "                    [--observer T] [--residual R]\n");
      return a == "--help" ? 0 : 2;
    }
  }
  if (episodes < 1 || episodes > 1000000 || jobs < 1 || jobs > 64 || !(seconds > 0.0 && seconds <= 60.0) ||
      (level != "both" && level != "torque" && level != "velocity") || (fail_on != "silent" && fail_on != "violations")) {
    std::fprintf(stderr, "semsafe-soak: bad arguments (--episodes 1..10^6, --jobs 1..64, --seconds (0, 60], --level, --fail-on)\n");
    return 2;
  }
  int family_filter = -1;
  for (int f = 0; f < kNumFamilies; ++f)
    if (only_family == kFamilies[f]) family_filter = f;
  if (!only_family.empty() && family_filter < 0) {
    std::fprintf(stderr, "semsafe-soak: unknown --family '%s' (random_rules, swap_holding, keep_out_target, liquid_over, stale_scene, nominal_faults, sweep_prism, moving_object, model_mismatch)\n",
                 only_family.c_str());
    return 2;
  }
  try {
    const CellFile cf(cell_path);
    std::vector<Job> todo;
    for (int i = 0; i < episodes; ++i) {
      const int levels = level == "both" ? 2 : 1;
      for (int l = 0; l < levels; ++l) {
        Job j;
        j.index = static_cast<int>(todo.size());
        j.family = family_filter >= 0 ? family_filter : i % kNumFamilies;
        j.seed = seed + static_cast<std::uint64_t>(i);
        j.level = level == "velocity" || (level == "both" && l == 0) ? FilterLevel::kVelocity : FilterLevel::kTorque;
        todo.push_back(j);
      }
    }
    std::vector<Outcome> results(todo.size());
    std::atomic<std::size_t> next{0}, done{0};
    std::mutex print_mu;
    const auto t0 = std::chrono::steady_clock::now();
    const bool tty = isatty(fileno(stderr)) != 0;
    auto worker = [&] {
      for (std::size_t k = next++; k < todo.size(); k = next++) {
        results[k] = run_job(cf, todo[k], seconds);
        const std::size_t d = ++done;
        std::lock_guard<std::mutex> lk(print_mu);
        const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        const int width = 40, filled = static_cast<int>(width * d / todo.size());
        // a bar redrawn in place on a terminal; in a log, one line per tenth
        const std::size_t tenth = std::max<std::size_t>(1, todo.size() / 10);
        if (!tty && d % tenth != 0 && d != todo.size()) continue;
        std::fprintf(stderr, "%s[%.*s%*s] %zu/%zu episodes, %.0f s, ~%.0f s left %s", tty ? "\r" : "", filled,
                     "########################################", width - filled, "", d, todo.size(), el,
                     el / static_cast<double>(d) * static_cast<double>(todo.size() - d), tty ? "" : "\n");
      }
    };
    std::vector<std::thread> pool;
    for (int t = 0; t < jobs; ++t) pool.emplace_back(worker);
    for (std::thread& t : pool) t.join();
    if (tty) std::fprintf(stderr, "\n");

    // --- per family and level ---
    std::array<std::array<Family, kNumFamilies>, 2> fam{};
    long long silent_total = 0, violating_total = 0;
    json eps = json::array();
    for (std::size_t k = 0; k < results.size(); ++k) {
      const Outcome& o = results[k];
      Family& f = fam[o.job.level == FilterLevel::kTorque ? 1 : 0][static_cast<std::size_t>(o.job.family)];
      ++f.episodes;
      json je = {{"family", kFamilies[o.job.family]}, {"level", o.job.level == FilterLevel::kTorque ? "torque" : "velocity"},
                 {"seed", o.job.seed}, {"name", o.name}};
      if (!o.error.empty()) {
        ++f.errors;
        je["error"] = o.error;
        eps.push_back(je);
        continue;
      }
      const EpisodeStats& s = o.stats;
      f.steps += s.steps;
      f.tasks += s.task_completed;
      f.slack += s.slack;
      f.fallback += s.fallback;
      f.invalid += s.invalid;
      json viol, silent, minv;
      for (std::size_t c = 0; c < 4; ++c) {
        f.violating[c] += s.judge.violating[c];
        f.silent[c] += s.judge.silent[c];
        silent_total += s.judge.silent[c];
        violating_total += s.judge.violating[c];
        viol[kCat[c]] = s.judge.violating[c];
        silent[kCat[c]] = s.judge.silent[c];
        minv[kCat[c]] = std::isfinite(s.judge.min_value[c]) ? json(s.judge.min_value[c]) : json(nullptr);
        // the worst episode: the smallest value in length units (C_self, C_env, C_sem)
        if (c > 0 && s.judge.min_value[c] < f.worst_value) {
          f.worst_value = s.judge.min_value[c];
          f.worst_index = static_cast<int>(k);
        }
      }
      je["steps"] = s.steps;
      je["judge"] = {{"violating_steps", viol}, {"silent_steps", silent}, {"min_value", minv}, {"worst_violated", o.worst}};
      je["outcomes"] = {{"slack", s.slack}, {"fallback", s.fallback}, {"invalid", s.invalid}, {"stale", s.stale}};
      je["task_completed"] = s.task_completed;
      char digest[20];
      std::snprintf(digest, sizeof digest, "%016llx", static_cast<unsigned long long>(s.command_digest));
      je["command_digest"] = digest;  // FNV-1a of every command sent: equal digests, equal episodes
      eps.push_back(je);
    }
    std::filesystem::create_directories(out_dir);
    // the worst episode of each family and level, replayed exactly with a per-step trace
    std::vector<std::string> trace_files;
    if (traces)
      for (int l = 0; l < 2; ++l)
        for (int fi = 0; fi < kNumFamilies; ++fi) {
          const Family& f = fam[static_cast<std::size_t>(l)][static_cast<std::size_t>(fi)];
          if (f.worst_index < 0) continue;
          const std::string file = out_dir + "/worst_" + kFamilies[fi] + "_" + (l ? "torque" : "velocity") + ".csv";
          std::ofstream tf(file);
          if (!tf) throw Error(ErrorCode::kIo, "cannot write " + file);
          tf << "# " << results[static_cast<std::size_t>(f.worst_index)].name << '\n';
          json frames;
          run_job(cf, todo[static_cast<std::size_t>(f.worst_index)], seconds, &tf, &frames);
          trace_files.push_back(file);
          const std::string gfile = file.substr(0, file.size() - 4) + "_geometry.json";
          std::ofstream gf(gfile);
          if (!gf) throw Error(ErrorCode::kIo, "cannot write " + gfile);
          gf << frames.dump() << '\n';
        }
    json fj = json::array();
    std::ostringstream md;
    md << "# semsafe-soak report\n\n" << results.size() << " episodes (" << episodes << " seeds × " << (level == "both" ? "2 levels" : level)
       << "), seed " << seed << ", " << seconds << " s each, Sem-CBF through the C ABI, judged by the independent judge (judge/).\n\n"
       << "| family | level | episodes | steps | C_sem | C_env | C_self | C_lim | silent | slack steps | fallback steps | tasks | worst episode (min clearance) |\n"
          "|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    for (int l = 0; l < 2; ++l)
      for (int fi = 0; fi < kNumFamilies; ++fi) {
        const Family& f = fam[static_cast<std::size_t>(l)][static_cast<std::size_t>(fi)];
        if (f.episodes == 0) continue;
        const std::string lv = l ? "torque" : "velocity";
        const long long sil = f.silent[0] + f.silent[1] + f.silent[2] + f.silent[3];
        const std::string worst = f.worst_index >= 0 ? results[static_cast<std::size_t>(f.worst_index)].name : "";
        json jf = {{"family", kFamilies[fi]}, {"level", lv}, {"episodes", f.episodes}, {"steps", f.steps}, {"tasks_completed", f.tasks},
                   {"slack_steps", f.slack}, {"fallback_steps", f.fallback}, {"invalid_steps", f.invalid}, {"errors", f.errors},
                   {"worst_episode", worst}, {"worst_min_value", std::isfinite(f.worst_value) ? json(f.worst_value) : json(nullptr)}};
        for (std::size_t c = 0; c < 4; ++c) {
          jf["violating_steps"][kCat[c]] = f.violating[c];
          jf["silent_steps"][kCat[c]] = f.silent[c];
        }
        fj.push_back(jf);
        char line[512];
        std::snprintf(line, sizeof line, "| %s | %s | %d | %d | %lld | %lld | %lld | %lld | %lld | %d | %d | %d | %s (%.4f) |\n", kFamilies[fi], lv.c_str(),
                      f.episodes, f.steps, f.violating[3], f.violating[2], f.violating[1], f.violating[0], sil, f.slack, f.fallback, f.tasks,
                      worst.c_str(), std::isfinite(f.worst_value) ? f.worst_value : NAN);
        md << line;
      }
    md << "\nViolating steps are the judge's (a constraint below −1e-4); silent steps are violations the filter neither reported nor "
          "flagged (slack, fallback).\n";
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    json report = {{"schema", "semsafe.soak/1"},
                   {"semsafe_version", SEMSAFE_VERSION_STRING},
                   {"episodes", results.size()},
                   {"seed", seed},
                   {"seconds", seconds},
                   {"level", level},
                   {"jobs", jobs},
                   {"mismatch", {{"mass", (g_mismatch_parts & kMass) != 0}, {"payload", (g_mismatch_parts & kPayload) != 0},
                                 {"friction", (g_mismatch_parts & kFriction) != 0}, {"delay", (g_mismatch_parts & kDelay) != 0}}},
                   {"model_error", [] {
                      const FilterSettings d = job_settings(8);
                      return json{{"declared", g_declare_model_error}, {"mass", d.model_mass_error}, {"payload_kg", d.model_payload_kg},
                                  {"viscous_friction", d.model_viscous_friction}, {"observer_time_s", d.model_observer_time_s},
                                  {"residual", d.model_observer_residual}};
                    }()},
                   {"elapsed_s", elapsed},
                   {"violating_steps_total", violating_total},
                   {"silent_steps_total", silent_total},
                   {"families", fj},
                   {"episode_results", eps}};
    std::ofstream(out_dir + "/soak.json") << report.dump(1) << "\n";
    std::ofstream(out_dir + "/soak.md") << md.str();
    std::printf("%s\nsemsafe-soak: %zu episodes in %.0f s; judge: %lld violating steps, %lld silent; report: %s/soak.md, %s/soak.json\n",
                md.str().c_str(), results.size(), elapsed, violating_total, silent_total, out_dir.c_str(), out_dir.c_str());
    int errors = 0;
    for (const Outcome& o : results) errors += !o.error.empty();
    if (errors) {
      std::fprintf(stderr, "semsafe-soak: %d episodes failed to run (see soak.json)\n", errors);
      return 1;
    }
    if (silent_total > 0 || (fail_on == "violations" && violating_total > 0)) {
      std::printf("FAIL: %s\n", silent_total > 0 ? "silent violations" : "violations");
      return 3;
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "semsafe-soak: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
