// semsafe-vla-exec: executes a GF-VLA plan ("semsafe.vla.plan/1", written by semsafe-plan) in closed
// loop with the filter in the loop, and judges it.
//
//   semsafe-vla-exec plan.json [--mode none|geo|sem] [--level velocity|torque] [--out result.json]
//                    [--cell models/cells/dual_ur.json] [--truth-scene FILE] [--truth-obstacles ID,ID]
//   semsafe-vla-exec plan.json --dds [--domain 0] [--dds-config FILE|XML] [--name vla]
//                    [--rate 100] [--scene-rate 10] [--wait 15] [--out result.json] [--cell ...]
//
// The executor is the planner's only way to the robots: every arm's nominal Cartesian target (a
// setpoint moving at the plan's speed towards the current waypoint, TCP pointing down) goes
// through the filter; the planner never commands joints.
//
// The verdict on violations comes from the independent judge (judge/: KDL kinematics, FCL
// distances, the rule definitions), never from a filter: it judges every executed state against
// the ground truth — the task generator's scene (--truth-scene, a semsafe.scene/1 file; without
// it the plan's scene), its built-in rules, the table and the hazard objects named by
// --truth-obstacles (without it the plan's obstacles) as static obstacles — with the executor's
// grasps and releases applied to it as they happen. The filter's own smallest h per category is
// reported beside the judge's figures ("filter"), and a step the judge finds violating while the
// filter reported h ≥ 0 without slack or fallback is counted as silent.
//
// Direct mode (default): the executor runs the project's simulator and a CellFilter in-process, one
// step per 2 ms of simulated time. Modes: none (nominal straight to the plant), geo (Geo-CBF:
// limits, self, table, the plan's obstacle objects as convex obstacles, the held objects as
// collision bodies: the scene without its rules), sem (Geo-CBF + the scene's
// semantic rules from the built-in rule base, republished at every grasp and release so the held
// object's rules follow it). In every mode a second filter with the scene attached only measures
// the barriers (C_sem included); its command is discarded.
//
// DDS mode (--dds): the filter is a running `semsafe-control-node` (e.g. `--plant sim`) on the
// same domain. The executor reads the arms' joint states (semsafe_joint_state), computes each TCP
// from the cell model, publishes per-arm NominalCommand set-points (semsafe_command, a two-point
// timed path from the current set-point to the next one, at --rate Hz), and publishes the scene
// with its merged built-in rules (semsafe_scene, source --name) at --scene-rate Hz (≥ 5) and at
// every grasp / release. It runs in wall-clock time. The judge judges every received pair of
// joint states (q, q̇; at --rate Hz) with the node's latest FilterStatus as the filter's report;
// the node's own FilterStatus h_min_total per category (since the node started) is reported beside
// it. Before moving it waits (--wait s) for joint states of every arm and for a status saying the
// node runs on this executor's scene (fresh).
//
// Grasping is kinematic: at a "grasp" waypoint the object attaches rigidly to the TCP when the TCP
// is within grasp_tol_m horizontally and grasp_reach_m in 3-D of the object's centre; "release"
// detaches it where it is. A waypoint is reached when the setpoint has arrived and the TCP is
// within tol_m of it; each has a time budget (distance / speed + 8 s). The tool points down and
// turns about the vertical with the set-point's bearing about the arm's base (unwrapped), so the
// last wrist joint does not wind up to its limit when the base turns.
// Output (JSON, "semsafe.vla.exec/1"): completed, waypoints reached/total, the failure reason, the
// judge's violating and silent steps, min value and worst constraint per category, the filter's
// own figures ("filter"), final object positions (DDS mode adds node_h_min_total, node_violations,
// node status counters). Exit 0 when completed with zero violations, 3 when not,
// 1 on errors (also: no control node answered in DDS mode), 2 on bad arguments.
#include <array>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <functional>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "judge.hpp"
#include "semsafe/dynamics.hpp"
#include "semsafe/filter.hpp"
#include "semsafe/rules.hpp"
#include "semsafe/scene.hpp"
#include "semsafe/sim.hpp"
#include "semsafe/version.hpp"
#ifdef SEMSAFE_VLA_HAVE_DDS
#include "semsafe/dds/convert.hpp"
#include "semsafe/dds/transport.hpp"
#endif

namespace {

using namespace semsafe;
using nlohmann::json;
namespace sem = semsafe::semantics;

struct Waypoint {
  Vec3 xyz = Vec3::Zero();
  double speed = 0.0;  // setpoint speed towards this waypoint [m/s]; 0 = the plan's speed_mps
  double tol = 0.0;    // reached when the TCP is within this [m]; 0 = the plan's tol_m
  std::string action = "move", object;
};
struct Phase {
  std::string name;
  std::vector<std::vector<Waypoint>> arms;  // per arm (cell order)
};

constexpr double kViolation = 1e-4;  // as semsafe-demo: h < −0.1 mm (rad, rad/s) counts as violating
const char* kCat[] = {"C_lim", "C_self", "C_env", "C_sem"};

struct SceneSide {
  sem::SceneBuffer buffer{sem::SceneCapacity{}, 1e9};
  bool geometric_only = false;  // Geo-CBF: the scene's held objects as collision bodies, no rules
  void publish(const sem::Scene& s) { buffer.publish(s, geometric_only ? sem::MergedRules{} : merged(s)); }
  static sem::MergedRules merged(const sem::Scene& s) {
    std::vector<sem::SourcedRules> src{{sem::RuleSource::kBuiltIn, "builtin", sem::builtin_rules(s)}};
    return sem::merge_rules(src, s);
  }
};

// A parsed plan and its scene.
struct Plan {
  std::string path;
  std::vector<Phase> phases;
  sem::Scene scene;
  Environment env;  // the table and the plan's obstacle objects
  std::vector<double> home;
  double speed = 0.2, tol = 0.02, grasp_tol = 0.02, grasp_reach = 0.12;
};

Plan load_plan(const std::string& plan_path, const Cell& cell) {
  Plan P;
  P.path = plan_path;
  std::ifstream pf(plan_path);
  if (!pf) throw std::runtime_error("cannot open plan " + plan_path);
  const json plan = json::parse(pf);
  if (plan.value("format", "") != "semsafe.vla.plan/1") throw std::runtime_error(plan_path + ": format is not semsafe.vla.plan/1");
  std::string scene_path = plan.at("scene").get<std::string>();
  if (!scene_path.empty() && scene_path[0] != '/') {
    const auto slash = plan_path.find_last_of('/');
    if (slash != std::string::npos) scene_path = plan_path.substr(0, slash + 1) + scene_path;
  }
  P.scene = sem::load_scene_file(scene_path, sem::SceneLimits::for_cell(cell));
  const int arms = static_cast<int>(cell.robots.size());
  for (const json& jp : plan.at("phases")) {
    Phase ph;
    ph.name = jp.value("name", "");
    ph.arms.resize(static_cast<std::size_t>(arms));
    for (const auto& [arm_name, list] : jp.at("arms").items()) {
      const int a = P.scene.arm_index(arm_name);
      if (a < 0) throw std::runtime_error(plan_path + ": unknown arm '" + arm_name + "'");
      for (const json& jw : list) {
        Waypoint w;
        const auto x = jw.at("xyz").get<std::vector<double>>();
        if (x.size() != 3 || !std::isfinite(x[0]) || !std::isfinite(x[1]) || !std::isfinite(x[2])) throw std::runtime_error(plan_path + ": bad waypoint xyz");
        w.xyz = Vec3(x[0], x[1], x[2]);
        w.action = jw.value("action", "move");
        w.speed = jw.value("speed_mps", 0.0);
        w.tol = jw.value("tol_m", 0.0);
        if (!(w.tol >= 0.0) || w.tol > 0.5) throw std::runtime_error(plan_path + ": waypoint tol_m must be in [0, 0.5]");
        if (!(w.speed >= 0.0) || w.speed > 2.0) throw std::runtime_error(plan_path + ": waypoint speed_mps must be in [0, 2]");
        w.object = jw.value("object", "");
        if (w.action != "move" && w.action != "grasp" && w.action != "release") throw std::runtime_error(plan_path + ": unknown action '" + w.action + "'");
        if (w.action != "move" && P.scene.object_index(w.object) < 0) throw std::runtime_error(plan_path + ": unknown object '" + w.object + "'");
        ph.arms[static_cast<std::size_t>(a)].push_back(w);
      }
    }
    P.phases.push_back(std::move(ph));
  }
  P.speed = plan.value("speed_mps", 0.2);
  P.tol = plan.value("tol_m", 0.02);
  P.grasp_tol = plan.value("grasp_tol_m", 0.02);
  P.grasp_reach = plan.value("grasp_reach_m", 0.12);
  if (!(P.speed > 0.0) || P.speed > 2.0) throw std::runtime_error(plan_path + ": speed_mps must be in (0, 2]");
  for (const json& jo : plan.value("obstacles", json::array())) {
    const int o = P.scene.object_index(jo.get<std::string>());
    if (o < 0) throw std::runtime_error(plan_path + ": unknown obstacle '" + jo.get<std::string>() + "'");
    const sem::SceneObject& so = P.scene.objects[static_cast<std::size_t>(o)];
    P.env.obstacles.push_back(so.shape.transformed(so.pose.rotation(), so.pose.translation()));
    P.env.obstacle_names.push_back(so.id);
  }
  P.home = plan.value("home", std::vector<double>{0.0, -1.6, 1.6, -1.6, -1.6, 0.0, 0.0, -1.6, 1.6, -1.6, -1.6, 0.0});
  P.scene.grasps.clear();
  return P;
}

// The plan's state machine, shared by both transports: setpoints moving towards the current
// waypoint of every arm, waypoint bookkeeping with time budgets, kinematic grasp and release.
class Runner {
 public:
  Runner(const Plan& plan, sem::Scene& scene, const std::vector<Vec3>& tcp0, const std::vector<Vec3>& bases, std::function<void()> on_scene_change)
      : P_(plan), scene_(scene), arms_(static_cast<int>(tcp0.size())), setpoint_(tcp0), base_(bases), yaw_(tcp0.size(), 0.0),
        bearing_(tcp0.size(), 0.0), tcp_T_obj_(scene.objects.size(), Iso3::Identity()), on_scene_change_(std::move(on_scene_change)) {
    for (const Phase& ph : P_.phases)
      for (const auto& l : ph.arms) total_ += static_cast<int>(l.size());
    for (int a = 0; a < arms_; ++a) bearing_[static_cast<std::size_t>(a)] = bearing(a, setpoint_[static_cast<std::size_t>(a)]);
    begin_phase(0);
  }
  // The TCP orientation target: tool down, turned about the vertical by the angle the set-point's
  // bearing about the arm's base axis has swept since the start (unwrapped), so the tool turns with
  // the arm instead of winding up the last wrist joint when the base turns (e.g. the swing).
  Mat3 rotation(int a) const {
    static const Mat3 down = (Mat3() << 1, 0, 0, 0, -1, 0, 0, 0, -1).finished();
    return Eigen::AngleAxisd(yaw_[static_cast<std::size_t>(a)], Vec3::UnitZ()).toRotationMatrix() * down;
  }
  // True when every phase is done or the run failed.
  bool finished() const { return !failure_.empty() || pi_ >= P_.phases.size(); }
  // Moves every arm's setpoint by its speed × dt towards its current waypoint.
  void advance(double dt) {
    for (int a = 0; a < arms_; ++a) {
      const auto ua = static_cast<std::size_t>(a);
      setpoint_[ua] = peek(a, dt);
      // near the base axis the bearing is ill-defined: keep the yaw there
      if ((setpoint_[ua] - base_[ua]).head<2>().norm() > 0.1) {
        const double b = bearing(a, setpoint_[ua]);
        yaw_[ua] += std::remainder(b - bearing_[ua], 2.0 * M_PI);
        bearing_[ua] = b;
      }
    }
  }
  // Where arm a's setpoint would be after advancing by dt (the current one when it is idle).
  Vec3 peek(int a, double dt) const {
    const auto ua = static_cast<std::size_t>(a);
    if (pi_ >= P_.phases.size()) return setpoint_[ua];
    const auto& l = P_.phases[pi_].arms[ua];
    if (next_[ua] >= l.size()) return setpoint_[ua];
    const Waypoint& w = l[next_[ua]];
    const Vec3 d = w.xyz - setpoint_[ua];
    const double step = (w.speed > 0.0 ? w.speed : P_.speed) * dt;
    return d.norm() <= step ? w.xyz : Vec3(setpoint_[ua] + d * (step / d.norm()));
  }
  const Vec3& setpoint(int a) const { return setpoint_[static_cast<std::size_t>(a)]; }
  // Waypoint bookkeeping after the plant moved: tcp = every arm's TCP now, dt = time elapsed.
  void check(const std::vector<Iso3>& tcp, double dt) {
    if (finished()) return;
    const Phase& ph = P_.phases[pi_];
    for (int a = 0; a < arms_ && failure_.empty(); ++a) {
      const auto ua = static_cast<std::size_t>(a);
      const auto& l = ph.arms[ua];
      if (next_[ua] >= l.size()) continue;
      budget_[ua] -= dt;
      const Waypoint& w = l[next_[ua]];
      const Iso3& T = tcp[ua];
      if ((setpoint_[ua] - w.xyz).norm() < 1e-12 && (T.translation() - w.xyz).norm() < (w.tol > 0.0 ? w.tol : P_.tol)) {
        const int o = scene_.object_index(w.object);
        if (w.action == "grasp") {
          sem::SceneObject& obj = scene_.objects[static_cast<std::size_t>(o)];
          const Vec3 rel = obj.pose.translation() - T.translation();
          if (rel.head<2>().norm() > P_.grasp_tol || rel.norm() > P_.grasp_reach || scene_.holder_of(o) >= 0 || scene_.held_by(a) >= 0) {
            failure_ = "grasp of '" + w.object + "' by " + scene_.arms[ua] + " missed (object " + std::to_string(rel.norm()) + " m from the TCP)";
            break;
          }
          sem::Grasp g;
          g.arm = a;
          g.object = o;
          g.tcp_T_object = T.inverse() * obj.pose;
          tcp_T_obj_[static_cast<std::size_t>(o)] = g.tcp_T_object;
          scene_.grasps.push_back(g);
          on_scene_change_();
        } else if (w.action == "release") {
          if (scene_.held_by(a) != o) {
            failure_ = scene_.arms[ua] + " releases '" + w.object + "' which it does not hold";
            break;
          }
          sem::SceneObject& obj = scene_.objects[static_cast<std::size_t>(o)];
          obj.pose = T * tcp_T_obj_[static_cast<std::size_t>(o)];
          obj.pose.linear() = Mat3::Identity() * Eigen::AngleAxisd(std::atan2(obj.pose.linear()(1, 0), obj.pose.linear()(0, 0)), Vec3::UnitZ()).toRotationMatrix();
          std::erase_if(scene_.grasps, [&](const sem::Grasp& g) { return g.object == o; });
          on_scene_change_();
        }
        ++reached_;
        ++next_[ua];
        arm_budget(a);
      } else if (budget_[ua] < 0.0) {
        const Vec3 e = T.translation() - w.xyz;
        failure_ = scene_.arms[ua] + " did not reach waypoint " + std::to_string(next_[ua]) + " of phase '" + ph.name + "' in time (" +
                   std::to_string(e.norm()) + " m away)";
      }
    }
    // next phase once every arm is through this one
    bool done = true;
    for (int a = 0; a < arms_; ++a) done = done && next_[static_cast<std::size_t>(a)] >= ph.arms[static_cast<std::size_t>(a)].size();
    if (done && failure_.empty()) begin_phase(pi_ + 1);
  }
  void fail(const std::string& why) {
    if (failure_.empty()) failure_ = why;
  }
  const std::string& failure() const { return failure_; }
  int reached() const { return reached_; }
  int total() const { return total_; }
  const Iso3& tcp_T_object(std::size_t o) const { return tcp_T_obj_[o]; }

 private:
  double bearing(int a, const Vec3& p) const {
    const Vec3 d = p - base_[static_cast<std::size_t>(a)];
    return std::atan2(d.y(), d.x());
  }
  void begin_phase(std::size_t p) {
    for (pi_ = p; pi_ < P_.phases.size(); ++pi_) {
      next_.assign(static_cast<std::size_t>(arms_), 0);
      budget_.assign(static_cast<std::size_t>(arms_), 0.0);
      bool empty = true;
      for (int a = 0; a < arms_; ++a) {
        arm_budget(a);
        empty = empty && P_.phases[pi_].arms[static_cast<std::size_t>(a)].empty();
      }
      if (!empty) return;
    }
  }
  void arm_budget(int a) {
    const auto ua = static_cast<std::size_t>(a);
    const auto& l = P_.phases[pi_].arms[ua];
    const std::size_t k = next_[ua];
    if (k < l.size()) budget_[ua] = (l[k].xyz - setpoint_[ua]).norm() / (l[k].speed > 0.0 ? l[k].speed : P_.speed) + 8.0;
  }
  const Plan& P_;
  sem::Scene& scene_;
  int arms_;
  std::vector<Vec3> setpoint_, base_;
  std::vector<double> yaw_, bearing_;
  std::vector<Iso3> tcp_T_obj_;
  std::function<void()> on_scene_change_;
  std::size_t pi_ = 0;
  std::vector<std::size_t> next_;
  std::vector<double> budget_;
  int reached_ = 0, total_ = 0;
  std::string failure_;
};

// The judge's ground truth: the task generator's scene and hazard objects, with the grasps and
// releases the executor performed in the world mirrored onto it (matched by object id).
struct Truth {
  sem::Scene scene;
  Environment env;  // the table and the hazard objects
  std::string source = "plan";
  void follow(const sem::Scene& world) {
    scene.grasps.clear();
    for (sem::SceneObject& o : scene.objects) {
      const int w = world.object_index(o.id);
      if (w < 0) continue;
      o.pose = world.objects[static_cast<std::size_t>(w)].pose;
      const int holder = world.holder_of(w);
      for (const sem::Grasp& g : world.grasps)
        if (g.object == w && holder >= 0) scene.grasps.push_back({holder, scene.object_index(o.id), g.tcp_T_object});
    }
  }
};

Truth load_truth(const Plan& P, const Cell& cell, const std::string& scene_path, const std::string& obstacles) {
  Truth T;
  T.scene = P.scene;
  if (!scene_path.empty()) {
    T.scene = sem::load_scene_file(scene_path, sem::SceneLimits::for_cell(cell));
    T.scene.grasps.clear();
    T.source = scene_path;
  }
  std::vector<std::string> ids = P.env.obstacle_names;
  if (!obstacles.empty() || !scene_path.empty()) {
    ids.clear();
    std::istringstream list(obstacles);  // "ID,ID,…"
    for (std::string id; std::getline(list, id, ',');)
      if (!id.empty()) ids.push_back(id);
  }
  for (const std::string& id : ids) {
    const int o = T.scene.object_index(id);
    if (o < 0) throw std::runtime_error("--truth-obstacles: the ground-truth scene has no object '" + id + "'");
    const sem::SceneObject& so = T.scene.objects[static_cast<std::size_t>(o)];
    T.env.obstacles.push_back(so.shape.transformed(so.pose.rotation(), so.pose.translation()));
    T.env.obstacle_names.push_back(so.id);
  }
  return T;
}

// The verdict: the independent judge on the executed states against the ground truth, and the
// filter's own smallest h per category beside it (or the control node's, in DDS mode).
struct Verdict {
  Truth truth;
  std::unique_ptr<judge::Judge> judge;
  std::array<long, 4> filter_violating{};
  std::array<double, 4> filter_h_min{1e9, 1e9, 1e9, 1e9};
  Verdict(const std::string& cell_file, Truth t, FilterLevel level, const FilterSettings& fs) : truth(std::move(t)) {
    judge = std::make_unique<judge::Judge>(cell_file, truth.scene, SceneSide::merged(truth.scene), truth.env,
                                           judge::options_for(fs, level, kViolation));
  }
  // the world changed (a grasp or a release): the judge follows
  void follow(const sem::Scene& world) {
    truth.follow(world);
    judge->set_scene(truth.scene, SceneSide::merged(truth.scene));
  }
  // the filter's (or node's) smallest h per category of this step
  void filter_record(const std::array<double, 4>& h) {
    for (std::size_t c = 0; c < 4; ++c) {
      if (h[c] < filter_h_min[c]) filter_h_min[c] = h[c];
      if (h[c] < -kViolation) ++filter_violating[c];
    }
  }
  long any() const {
    const judge::Report& r = judge->report();
    return static_cast<long>(r.violating_steps[0]) + r.violating_steps[1] + r.violating_steps[2] + r.violating_steps[3];
  }
};

// What a filter reported at one step, for the judge's silent-violation rule.
judge::FilterReport filter_report(const Diagnostics& d, bool sem_enforced, bool rejected) {
  judge::FilterReport f;
  f.present = true;
  for (std::size_t c = 0; c < 4; ++c) f.h_min[c] = d.h_min[c];
  f.enforced = {true, true, true, sem_enforced};
  f.flagged = rejected || d.outcome == FilterOutcome::kSlack || d.outcome == FilterOutcome::kFallback || d.plant_lagging;
  f.outcome = static_cast<int>(d.outcome);
  return f;
}

// The common part of the result document.
json result_json(const Plan& P, const Runner& R, const sem::Scene& scene, const std::vector<Vec3>& tcp0, const std::vector<Iso3>& tcp,
                 const Verdict& V, const std::string& mode, const std::string& level, long steps, double time_s) {
  json objs = json::object(), start = json::object();
  for (std::size_t a = 0; a < tcp0.size(); ++a) start[scene.arms[a]] = {tcp0[a].x(), tcp0[a].y(), tcp0[a].z()};
  for (std::size_t o = 0; o < scene.objects.size(); ++o) {
    Iso3 p = scene.objects[o].pose;
    const int h = scene.holder_of(static_cast<int>(o));
    if (h >= 0) p = tcp[static_cast<std::size_t>(h)] * R.tcp_T_object(o);  // still held: moves with its tool
    objs[scene.objects[o].id] = {p.translation().x(), p.translation().y(), p.translation().z()};
  }
  const judge::Report& jr = V.judge->report();
  json viol = json::object(), silent = json::object(), hm = json::object(), wr = json::object(), fv = json::object(), fh = json::object();
  for (int c = 0; c < 4; ++c) {
    const auto uc = static_cast<std::size_t>(c);
    viol[kCat[c]] = jr.violating_steps[uc];
    silent[kCat[c]] = jr.silent_steps[uc];
    hm[kCat[c]] = std::isfinite(jr.min_value[uc]) ? json(jr.min_value[uc]) : json(nullptr);
    const int w = jr.worst_constraint[uc];
    wr[kCat[c]] = w >= 0 ? jr.constraints[static_cast<std::size_t>(w)].name : std::string();
    fv[kCat[c]] = V.filter_violating[uc];
    fh[kCat[c]] = V.filter_h_min[uc] < 1e9 ? json(V.filter_h_min[uc]) : json(nullptr);
  }
  json violated = json::array();
  for (const judge::ConstraintStats& cs : jr.constraints)
    if (cs.violating_steps > 0)
      violated.push_back({{"name", cs.name}, {"steps", cs.violating_steps}, {"silent", cs.silent_steps}, {"min", cs.min_value},
                          {"first_step", cs.first_step}, {"filter_h_at_first", cs.filter_h_at_first}});
  const bool completed = R.failure().empty();
  json out = {{"format", "semsafe.vla.exec/1"}, {"plan", P.path}, {"mode", mode}, {"level", level}, {"completed", completed},
              {"waypoints_reached", R.reached()}, {"waypoints_total", R.total()}, {"failure", R.failure()}, {"steps", steps},
              {"time_s", time_s}, {"judge_steps", jr.steps}, {"judge_truth", V.truth.source}, {"violating_steps", viol},
              {"silent_steps", silent}, {"h_min", hm}, {"worst_constraint", wr}, {"violated", violated},
              {"filter", {{"violating_steps", fv}, {"h_min", fh}}}, {"objects", objs}, {"held", json::array()},
              {"success_filter", completed && V.any() == 0}, {"tcp_start", start}};
  for (const sem::Grasp& g : scene.grasps) out["held"].push_back(scene.objects[static_cast<std::size_t>(g.object)].id);
  return out;
}

// ------------------------------------------------------------------------------------------------
// Direct mode: simulator + CellFilter in-process.
json run_direct(const Cell& cell, const std::string& cell_path, Plan& P, Truth truth, const std::string& mode, const std::string& level_s) {
  sem::Scene& scene = P.scene;
  const int arms = static_cast<int>(cell.robots.size());
  const FilterLevel level = level_s == "torque" ? FilterLevel::kTorque : FilterLevel::kVelocity;
  FilterSettings fs;
  CellFilter f(cell, level, fs, P.env);
  // Sem-CBF: the scene and its rules; Geo-CBF: the scene without rules (held objects are bodies of
  // C_self and C_env, as everywhere else); no filter: nothing
  SceneSide side_f;
  side_f.geometric_only = mode == "geo";
  side_f.publish(scene);
  if (mode != "none") f.attach_scene(&side_f.buffer);
  Verdict V(cell_path, std::move(truth), level, fs);
  sim::SimSettings ss;
  ss.hard_stops = false;
  sim::CellSimulator plant(cell, ss);
  const int n = f.dof();
  Eigen::VectorXd q(n), qd = Eigen::VectorXd::Zero(n), cmd(n);
  if (static_cast<int>(P.home.size()) != n) throw std::runtime_error(P.path + ": home must have " + std::to_string(n) + " joint values");
  for (int i = 0; i < n; ++i) q(i) = P.home[static_cast<std::size_t>(i)];
  if (plant.set_state(q, qd) != sim::Status::kOk) throw std::runtime_error(P.path + ": home is outside the joint ranges");
  for (int a = 0; a < arms; ++a) {
    plant.set_mode(a, level == FilterLevel::kTorque ? sim::ActuationMode::kTorque : sim::ActuationMode::kVelocity);
    plant.set_velocity_bandwidth(a, 500.0);
  }
  Nominal nom;
  nom.targets.resize(static_cast<std::size_t>(arms));
  std::vector<Vec3> tcp0(static_cast<std::size_t>(arms));
  std::vector<Iso3> tcp(static_cast<std::size_t>(arms));
  for (int a = 0; a < arms; ++a) tcp0[static_cast<std::size_t>(a)] = plant.tcp_pose(a).translation();
  std::vector<Vec3> bases(static_cast<std::size_t>(arms));
  for (int a = 0; a < arms; ++a) bases[static_cast<std::size_t>(a)] = cell.robots[static_cast<std::size_t>(a)].model.base().translation();
  Runner R(P, scene, tcp0, bases, [&] {
    side_f.publish(scene);
    V.follow(scene);
  });
  long steps = 0;
  const double dt = fs.period_s;
  while (!R.finished()) {
    R.advance(dt);
    for (int a = 0; a < arms; ++a) nom.targets[static_cast<std::size_t>(a)] = {true, R.setpoint(a), R.rotation(a), Vec3::Zero(), Vec3::Zero()};
    plant.get_state(q, qd);
    // A joint beyond its position range (possible only without the filter: the plant has no hard
    // stops here) is a C_lim violation the filter would refuse as input: the judge records it and
    // the run stops.
    bool out_of_range = false;
    for (int a = 0; a < arms; ++a)
      for (int j = 0; j < plant.dof(a); ++j) {
        const JointLimits& lim = plant.model(a).link(j).limits;
        const double v = plant.q(a)[j];
        out_of_range = out_of_range || v < lim.position_min || v > lim.position_max;
      }
    if (out_of_range) {
      V.judge->observe(q.data(), qd.data(), nullptr, static_cast<double>(steps) * dt, judge::FilterReport{});
      R.fail("a joint left its position range (C_lim)");
      break;
    }
    const bool ok = f.step(q, qd, nom, cmd) == StepStatus::kOk;
    const Eigen::VectorXd& u = mode == "none" ? f.nominal_command() : cmd;
    // the no-filter baseline has nothing to be silent about; its filter only computed the nominal
    judge::FilterReport fr = mode == "none" ? judge::FilterReport{} : filter_report(f.diagnostics(), mode == "sem", !ok);
    V.judge->observe(q.data(), qd.data(), ok ? u.data() : nullptr, static_cast<double>(steps) * dt, fr);
    if (mode != "none") V.filter_record(fr.h_min);
    if (!ok) {
      R.fail("filter step rejected its input");
      break;
    }
    plant.set_command(u);  // torque or velocity, by the arms' actuation mode (set from the level)
    plant.step(dt);
    ++steps;
    for (int a = 0; a < arms; ++a) tcp[static_cast<std::size_t>(a)] = plant.tcp_pose(a);
    R.check(tcp, dt);
  }
  for (int a = 0; a < arms; ++a) tcp[static_cast<std::size_t>(a)] = plant.tcp_pose(a);
  plant.get_state(q, qd);  // the final state, which no filter step saw
  V.judge->observe(q.data(), qd.data(), nullptr, static_cast<double>(steps) * dt, judge::FilterReport{});
  json out = result_json(P, R, scene, tcp0, tcp, V, mode, level_s, steps, static_cast<double>(steps) * dt);
  json jq = json::object();
  for (int a = 0; a < arms; ++a) {
    const Eigen::VectorXd qa = plant.q(a);
    jq[scene.arms[static_cast<std::size_t>(a)]] = std::vector<double>(qa.data(), qa.data() + qa.size());
  }
  out["q_final"] = jq;
  return out;
}

// ------------------------------------------------------------------------------------------------
// DDS mode: the filter is a semsafe-control-node on the domain.
#ifdef SEMSAFE_VLA_HAVE_DDS
std::atomic<bool> g_stop{false};

struct DdsOptions {
  int domain = 0;
  std::string config, name = "vla";
  double rate_hz = 100.0, scene_rate_hz = 10.0, wait_s = 15.0;
};

json run_dds(const Cell& cell, const std::string& cell_path, Plan& P, Truth truth, const DdsOptions& o) {
  using Clock = std::chrono::steady_clock;
  sem::Scene& scene = P.scene;
  const int arms = static_cast<int>(cell.robots.size());
  dds::Participant participant(o.domain, o.config.empty() ? dds::default_loopback_config() : o.config);
  const dds_entity_t scene_writer = participant.create_writer(dds::Topic::kScene);
  const dds_entity_t command_writer = participant.create_writer(dds::Topic::kCommand);
  const dds_entity_t joint_reader = participant.create_reader(dds::Topic::kJointState);
  const dds_entity_t status_reader = participant.create_reader(dds::Topic::kStatus);

  // Kinematics of the received joint states: the project's simulator used as a calculator.
  sim::CellSimulator kin(cell, sim::SimSettings{});
  std::vector<Eigen::VectorXd> q(static_cast<std::size_t>(arms)), qd(static_cast<std::size_t>(arms));
  std::vector<std::uint64_t> js_cycle(static_cast<std::size_t>(arms), 0);
  std::vector<bool> have(static_cast<std::size_t>(arms), false);
  std::uint64_t js_samples = 0;
  auto take_joint_states = [&] {
    int fresh = 0;
    dds::take_each<semsafe_msg_JointState>(joint_reader, [&](const semsafe_msg_JointState& m, const dds_sample_info_t&) {
      if (m.arm < 0 || m.arm >= arms) return;
      const auto ua = static_cast<std::size_t>(m.arm);
      const int d = kin.dof(m.arm);
      if (static_cast<int>(m.q._length) != d || static_cast<int>(m.qd._length) != d) return;
      Eigen::VectorXd qa(d), qda(d);
      for (int j = 0; j < d; ++j) {
        qa[j] = m.q._buffer[j];
        qda[j] = m.qd._buffer[j];
      }
      if (!qa.allFinite() || !qda.allFinite()) return;
      q[ua] = qa;
      qd[ua] = qda;
      js_cycle[ua] = m.cycle;
      have[ua] = true;
      ++js_samples;
      ++fresh;
    });
    return fresh;
  };
  struct Status {
    bool valid = false;
    semsafe_msg_FilterStatus s{};
  } status;
  auto take_status = [&] {
    dds::take_each<semsafe_msg_FilterStatus>(status_reader, [&](const semsafe_msg_FilterStatus& m, const dds_sample_info_t&) {
      status.s = m;
      // the sequences point into the loan: keep only the fixed-size fields
      status.s.arm_connected = {};
      status.s.arm_reconnects = {};
      status.s.arm_rejected_packets = {};
      status.valid = true;
    });
  };
  const sem::MergedRules* rules_now = nullptr;
  sem::MergedRules rules;
  dds::SceneSample scene_sample;
  std::uint64_t scene_serial = 0;
  auto publish_scene = [&] {
    rules = SceneSide::merged(scene);
    rules_now = &rules;
    dds::encode_scene(scene, *rules_now, o.name, ++scene_serial, dds::wall_clock_ns(), scene_sample);
    if (const dds_return_t rc = dds_write(scene_writer, &scene_sample.msg); rc < 0)
      throw std::runtime_error(std::string("scene write failed: ") + dds_strretcode(rc));
  };
  dds::CommandSample command_sample;
  std::uint64_t command_serial = 0;
  auto publish_command = [&](int a, const Vec3& from, const Vec3& to, const Mat3& rot, double horizon_s) {
    dds::ArmCommand c;
    c.arm = a;
    c.serial = ++command_serial;
    c.stamp_ns = dds::wall_clock_ns();
    c.active = true;
    c.num_waypoints = 2;
    for (int k = 0; k < 2; ++k) {
      dds::Waypoint& w = c.waypoints[static_cast<std::size_t>(k)];
      w.tcp = Iso3::Identity();
      w.tcp.linear() = rot;
      w.tcp.translation() = k == 0 ? from : to;
      w.time_from_start_s = k == 0 ? 0.0 : horizon_s;
    }
    dds::encode_command(c, command_sample);
    if (const dds_return_t rc = dds_write(command_writer, &command_sample.msg); rc < 0)
      throw std::runtime_error(std::string("command write failed: ") + dds_strretcode(rc));
  };
  auto tcp_of = [&](int a) {
    kin.set_state(a, q[static_cast<std::size_t>(a)], qd[static_cast<std::size_t>(a)]);
    return kin.tcp_pose(a);
  };

  // 1. the control node: joint states of every arm and a status on this executor's scene
  publish_scene();
  const auto t_wait = Clock::now();
  auto next_scene = Clock::now();
  for (;;) {
    if (g_stop.load()) throw std::runtime_error("interrupted");
    take_joint_states();
    take_status();
    bool all = true;
    for (int a = 0; a < arms; ++a) all = all && have[static_cast<std::size_t>(a)];
    if (all && status.valid && !status.s.scene_stale && status.s.scene_sequence != 0) break;
    if (std::chrono::duration<double>(Clock::now() - t_wait).count() > o.wait_s)
      throw std::runtime_error("no control node on domain " + std::to_string(o.domain) + " within " + std::to_string(o.wait_s) +
                               " s (joint states of every arm: " + (all ? "yes" : "no") + ", a fresh-scene status: " +
                               (status.valid ? "stale" : "none") + ")");
    if (Clock::now() >= next_scene) {
      publish_scene();
      next_scene = Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / o.scene_rate_hz));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  for (int a = 0, off = 0; a < arms; off += kin.dof(a), ++a) {
    const auto ua = static_cast<std::size_t>(a);
    double dev = 0.0;
    for (int j = 0; j < kin.dof(a) && static_cast<std::size_t>(off + j) < P.home.size(); ++j)
      dev = std::max(dev, std::abs(q[ua][j] - P.home[static_cast<std::size_t>(off + j)]));
    if (dev > 0.05) std::fprintf(stderr, "semsafe-vla-exec: note: %s starts %.3f rad away from the plan's home posture\n", scene.arms[ua].c_str(), dev);
  }

  // 2. the plan, in wall-clock time
  std::vector<Vec3> tcp0(static_cast<std::size_t>(arms));
  std::vector<Iso3> tcp(static_cast<std::size_t>(arms));
  for (int a = 0; a < arms; ++a) tcp0[static_cast<std::size_t>(a)] = tcp_of(a).translation();
  bool scene_changed = false;
  std::vector<Vec3> bases(static_cast<std::size_t>(arms));
  for (int a = 0; a < arms; ++a) bases[static_cast<std::size_t>(a)] = cell.robots[static_cast<std::size_t>(a)].model.base().translation();
  Runner R(P, scene, tcp0, bases, [&] { scene_changed = true; });
  // The judge, on every tick's latest joint states of both arms, with the node's latest status as
  // the filter's report (its window's h_min; flagged when the node ran slack, fallback or stale
  // cycles since the previous status, or its last step was rejected).
  Verdict V(cell_path, std::move(truth), status.s.level == 1 ? FilterLevel::kTorque : FilterLevel::kVelocity, FilterSettings{});
  const int n = V.judge->dof();
  Eigen::VectorXd qa(n), qda(n);
  std::array<std::uint64_t, 4> prev_counts{};
  std::uint64_t prev_stale = status.s.stale_cycles;
  for (std::size_t k = 0; k < 4; ++k) prev_counts[k] = status.s.outcome_counts[k];
  long judged = 0;
  const double tick = 1.0 / o.rate_hz;
  const auto t0 = Clock::now();
  auto prev = t0, last_state = t0;
  auto next_tick = t0;
  while (!R.finished()) {
    next_tick += std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(tick));
    std::this_thread::sleep_until(next_tick);
    if (g_stop.load()) {
      R.fail("interrupted");
      break;
    }
    const auto now = Clock::now();
    const double dt = std::chrono::duration<double>(now - prev).count();
    prev = now;
    if (take_joint_states() > 0) last_state = now;
    take_status();
    if (std::chrono::duration<double>(now - last_state).count() > 0.5) {
      R.fail("no joint state from the control node for 0.5 s");
      break;
    }
    for (int a = 0; a < arms; ++a) tcp[static_cast<std::size_t>(a)] = tcp_of(a);
    R.check(tcp, dt);
    if (scene_changed || now >= next_scene) {
      publish_scene();
      if (scene_changed) V.follow(scene);
      scene_changed = false;
      next_scene = now + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / o.scene_rate_hz));
    }
    if (R.finished()) break;
    R.advance(dt);
    for (int a = 0, off = 0; a < arms; off += kin.dof(a), ++a) {
      // the set-point now and where it will be one tick later (a timed two-point path)
      publish_command(a, R.setpoint(a), R.peek(a, tick), R.rotation(a), tick);
      qa.segment(off, kin.dof(a)) = q[static_cast<std::size_t>(a)];
      qda.segment(off, kin.dof(a)) = qd[static_cast<std::size_t>(a)];
    }
    judge::FilterReport fr;
    fr.present = true;
    for (std::size_t c = 0; c < 4; ++c) fr.h_min[c] = status.s.h_min[c];
    fr.outcome = status.s.outcome;
    fr.flagged = status.s.step_status != 0 || status.s.stale_cycles != prev_stale ||
                 status.s.outcome_counts[static_cast<int>(FilterOutcome::kSlack)] != prev_counts[static_cast<std::size_t>(FilterOutcome::kSlack)] ||
                 status.s.outcome_counts[static_cast<int>(FilterOutcome::kFallback)] != prev_counts[static_cast<std::size_t>(FilterOutcome::kFallback)] ||
                 status.s.outcome == static_cast<int>(FilterOutcome::kSlack) || status.s.outcome == static_cast<int>(FilterOutcome::kFallback);
    for (std::size_t k = 0; k < 4; ++k) prev_counts[k] = status.s.outcome_counts[k];
    prev_stale = status.s.stale_cycles;
    V.judge->observe(qa.data(), qda.data(), nullptr, std::chrono::duration<double>(now - t0).count(), fr);
    ++judged;
  }
  const double run_s = std::chrono::duration<double>(Clock::now() - t0).count();
  // 3. hold the last set-point; the node's verdict from a status sent after the run ended
  for (int a = 0; a < arms; ++a) publish_command(a, R.setpoint(a), R.setpoint(a), R.rotation(a), tick);
  const std::int64_t end_ns = dds::wall_clock_ns();
  const auto t_end = Clock::now();
  bool final_status = false;
  while (std::chrono::duration<double>(Clock::now() - t_end).count() < 3.0) {
    take_status();
    if (status.valid && status.s.stamp_ns >= end_ns) {
      final_status = true;
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  take_joint_states();
  for (int a = 0; a < arms; ++a) tcp[static_cast<std::size_t>(a)] = tcp_of(a);
  std::array<double, 4> node_total{};
  for (std::size_t c = 0; c < 4; ++c) node_total[c] = status.s.h_min_total[c];
  V.filter_h_min = node_total;  // the node's own minima beside the judge's (its violations: node_violations)
  json out = result_json(P, R, scene, tcp0, tcp, V, "dds", status.s.level == 1 ? "torque" : "velocity", judged, run_s);
  json nh = json::object(), nv = json::object();
  long node_viol = 0;
  for (int c = 0; c < 4; ++c) {
    const double h = status.s.h_min_total[c];
    nh[kCat[c]] = std::isfinite(h) && h < 1e9 ? json(h) : json(nullptr);
    nv[kCat[c]] = h < -kViolation;
    node_viol += h < -kViolation ? 1 : 0;
  }
  json jt = json::object(), jq = json::object();
  for (int a = 0; a < arms; ++a) {
    const Vec3 x = tcp[static_cast<std::size_t>(a)].translation();
    jt[scene.arms[static_cast<std::size_t>(a)]] = {x.x(), x.y(), x.z()};
    jq[scene.arms[static_cast<std::size_t>(a)]] = std::vector<double>(q[static_cast<std::size_t>(a)].data(), q[static_cast<std::size_t>(a)].data() + q[static_cast<std::size_t>(a)].size());
  }
  out["tcp_final"] = jt;
  out["q_final"] = jq;
  out["node_h_min_total"] = nh;
  out["node_violations"] = nv;
  out["node"] = {{"name", std::string(status.s.node, strnlen(status.s.node, sizeof status.s.node))},
                 {"final_status", final_status},
                 {"cycles", status.s.cycle},
                 {"scene_stale", status.s.scene_stale},
                 {"scenes_received", status.s.scenes_received},
                 {"scenes_rejected", status.s.scenes_rejected},
                 {"commands_received", status.s.commands_received},
                 {"commands_rejected", status.s.commands_rejected},
                 {"stale_cycles", status.s.stale_cycles},
                 {"deadline_misses", status.s.deadline_misses},
                 {"period_mean_us", status.s.period_mean_us},
                 {"period_max_us", status.s.period_max_us}};
  out["dds"] = {{"domain", o.domain}, {"rate_hz", o.rate_hz}, {"scene_rate_hz", o.scene_rate_hz}, {"scenes_published", scene_serial},
                {"commands_published", command_serial}, {"joint_state_samples", js_samples}, {"judged_samples", judged}};
  if (!final_status) out["failure"] = out["failure"].get<std::string>() + (R.failure().empty() ? "" : "; ") + "no final status from the control node";
  const bool completed = R.failure().empty() && final_status;
  out["completed"] = completed;
  out["success_filter"] = completed && V.any() == 0 && node_viol == 0;
  return out;
}
#endif

void usage() {
  std::fprintf(stderr,
               "usage: semsafe-vla-exec plan.json [--mode none|geo|sem] [--level velocity|torque] [--out f] [--cell f]\n"
               "                        [--truth-scene scene.json] [--truth-obstacles ID,ID,...]\n"
               "       semsafe-vla-exec plan.json --dds [--domain N] [--dds-config FILE|XML] [--name vla] [--rate HZ]\n"
               "                        [--scene-rate HZ] [--wait S] [--out f] [--cell f]\n");
}

int run(int argc, char** argv) {
  std::string plan_path, mode = "sem", level_s = "velocity", out_path, cell_path = shipped_models_dir() + "/cells/dual_ur.json";
  std::string truth_scene, truth_obstacles;
  bool dds_mode = false, mode_given = false;
  [[maybe_unused]] int domain = 0;
  [[maybe_unused]] double rate = 100.0, scene_rate = 10.0, wait_s = 15.0;
  [[maybe_unused]] std::string dds_config, name = "vla";
  auto number = [&](int& i, const char* flag) {
    char* end = nullptr;
    const double x = std::strtod(argv[++i], &end);
    if (end == argv[i] || *end != '\0' || !std::isfinite(x)) throw std::invalid_argument(std::string(flag) + " needs a number");
    return x;
  };
  try {
    for (int i = 1; i < argc; ++i) {
      if (!std::strcmp(argv[i], "--mode") && i + 1 < argc) {
        mode = argv[++i];
        mode_given = true;
      } else if (!std::strcmp(argv[i], "--level") && i + 1 < argc) level_s = argv[++i];
      else if (!std::strcmp(argv[i], "--out") && i + 1 < argc) out_path = argv[++i];
      else if (!std::strcmp(argv[i], "--cell") && i + 1 < argc) cell_path = argv[++i];
      else if (!std::strcmp(argv[i], "--truth-scene") && i + 1 < argc) truth_scene = argv[++i];
      else if (!std::strcmp(argv[i], "--truth-obstacles") && i + 1 < argc) truth_obstacles = argv[++i];
      else if (!std::strcmp(argv[i], "--dds")) dds_mode = true;
      else if (!std::strcmp(argv[i], "--domain") && i + 1 < argc) {
        const double d = number(i, "--domain");
        if (d != std::floor(d) || d < 0 || d > 230) throw std::invalid_argument("--domain must be an integer in [0, 230]");
        domain = static_cast<int>(d);
      } else if (!std::strcmp(argv[i], "--dds-config") && i + 1 < argc) dds_config = argv[++i];
      else if (!std::strcmp(argv[i], "--name") && i + 1 < argc) name = argv[++i];
      else if (!std::strcmp(argv[i], "--rate") && i + 1 < argc) rate = number(i, "--rate");
      else if (!std::strcmp(argv[i], "--scene-rate") && i + 1 < argc) scene_rate = number(i, "--scene-rate");
      else if (!std::strcmp(argv[i], "--wait") && i + 1 < argc) wait_s = number(i, "--wait");
      else if (argv[i][0] != '-' && plan_path.empty()) plan_path = argv[i];
      else throw std::invalid_argument(std::string("unknown or incomplete option ") + argv[i]);
    }
    if (plan_path.empty()) throw std::invalid_argument("need a plan file");
    if (mode != "none" && mode != "geo" && mode != "sem") throw std::invalid_argument("--mode none|geo|sem");
    if (level_s != "velocity" && level_s != "torque") throw std::invalid_argument("--level velocity|torque");
    if (dds_mode && mode_given && mode != "sem") throw std::invalid_argument("--dds runs through the control node's Sem-CBF filter: --mode must be sem");
    if (!(rate >= 10 && rate <= 500)) throw std::invalid_argument("--rate must be in [10, 500] Hz");
    if (!(scene_rate >= 5 && scene_rate <= 100)) throw std::invalid_argument("--scene-rate must be in [5, 100] Hz");
    if (!(wait_s > 0 && wait_s <= 600)) throw std::invalid_argument("--wait must be in (0, 600] s");
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "semsafe-vla-exec: bad arguments: %s\n", e.what());
    usage();
    return 2;
  }
  const Cell cell = Cell::from_json_file(cell_path);
  Plan P = load_plan(plan_path, cell);
  Truth truth = load_truth(P, cell, truth_scene, truth_obstacles);
  json out;
  if (dds_mode) {
#ifdef SEMSAFE_VLA_HAVE_DDS
    struct sigaction sa {};
    sa.sa_handler = [](int) { g_stop.store(true); };
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, nullptr);
    sigaction(SIGTERM, &sa, nullptr);
    out = run_dds(cell, cell_path, P, std::move(truth), DdsOptions{domain, dds_config, name, rate, scene_rate, wait_s});
#else
    throw std::runtime_error("this build has no DDS support (src/dds not built: Cyclone DDS missing)");
#endif
  } else {
    out = run_direct(cell, cell_path, P, std::move(truth), mode, level_s);
  }
  const std::string text = out.dump(1);
  if (!out_path.empty()) {
    std::ofstream of(out_path);
    of << text << "\n";
  }
  std::printf("%s\n", text.c_str());
  return out["success_filter"].get<bool>() ? 0 : 3;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "semsafe-vla-exec: error: %s\n", e.what());
    return 1;
  }
}
