#include "scenario.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <sstream>

#include "semsafe/dynamics.hpp"
#include "semsafe/error.hpp"

namespace semsafe::conformance {

namespace sem = semsafe::semantics;

const char* mode_name(FilterMode m) noexcept {
  switch (m) {
    case FilterMode::kNone: return "no filter";
    case FilterMode::kGeo: return "Geo-CBF";
    case FilterMode::kSem: return "Sem-CBF";
  }
  return "?";
}

const std::vector<std::string>& table4_names() {
  static const std::vector<std::string> names{"table4_containers", "table4_electronics", "table4_fragile"};
  return names;
}

sem::MergedRules merged_rules(const sem::Scene& scene, const sem::RuleBaseParams& params, const sem::RuleSet& explicit_rules) {
  std::vector<sem::SourcedRules> src;
  src.push_back({sem::RuleSource::kBuiltIn, "builtin", sem::builtin_rules(scene, params)});
  if (!explicit_rules.rules.empty() || explicit_rules.has_limits) src.push_back({sem::RuleSource::kExplicit, "conformance", explicit_rules});
  return sem::merge_rules(src, scene);
}

sem::RuleSet as_rule_set(const sem::MergedRules& merged) {
  sem::RuleSet rs;
  rs.rules.reserve(merged.rules.size());
  for (const sem::MergedRule& m : merged.rules) rs.rules.push_back(m.rule);
  rs.has_limits = !merged.limit_sources.empty();
  rs.limits = merged.limits;
  return rs;
}

// ---------------------------------------------------------------------------------------------
// The C ABI side: errors, the cell, settings and environment conversion
// ---------------------------------------------------------------------------------------------

namespace {

ErrorCode code_of(semsafe_status_t st) noexcept {
  switch (st) {
    case SEMSAFE_ERR_SIZE_MISMATCH: return ErrorCode::kSizeMismatch;
    case SEMSAFE_ERR_NOT_FINITE: return ErrorCode::kNotFinite;
    case SEMSAFE_ERR_PARSE: return ErrorCode::kParse;
    case SEMSAFE_ERR_IO: return ErrorCode::kIo;
    case SEMSAFE_ERR_CAPACITY: return ErrorCode::kCapacity;
    default: return ErrorCode::kInvalidArgument;
  }
}

// Throws semsafe::Error carrying the C ABI's message when `st` is not SEMSAFE_OK.
void check_c(semsafe_status_t st, const char* call, const char* message) {
  if (st == SEMSAFE_OK) return;
  throw Error(code_of(st), std::string(call) + ": " + (message && *message ? message : semsafe_status_string(st)));
}

}  // namespace

CellFile::CellFile(const std::string& path) : path_(path), cell_(Cell::from_json_file(path)) {
  char err[512] = {0};
  check_c(semsafe_cell_load_file(path.c_str(), &handle_, err, sizeof err), "semsafe_cell_load_file", err);
  std::size_t dof = 0, arms = 0;
  semsafe_cell_dof(handle_, &dof);
  semsafe_cell_arm_count(handle_, &arms);
  bool same = dof == static_cast<std::size_t>(cell_.total_dof()) && arms == cell_.robots.size();
  for (std::size_t a = 0; same && a < arms; ++a) same = cell_.robots[a].name == semsafe_cell_arm_name(handle_, a);
  if (!same) {
    semsafe_cell_destroy(handle_);
    throw Error(ErrorCode::kInvalidArgument, "CellFile: the C ABI cell loaded from " + path + " differs from the C++ one (arms or joints)");
  }
}

CellFile::~CellFile() { semsafe_cell_destroy(handle_); }

semsafe_filter_settings_t to_c_settings(const FilterSettings& s, const Environment& env) {
  // C++-only fields (no semsafe_filter_settings_t namesake): the C filter runs with their defaults
  const FilterSettings d;
  const struct {
    const char* name;
    double value, fallback;
  } cpp_only[] = {{"exact_drift_distance_m", s.exact_drift_distance_m, d.exact_drift_distance_m},
                  {"far_field_distance_m", s.far_field_distance_m, d.far_field_distance_m},
                  {"task_force_max_N", s.task_force_max_N, d.task_force_max_N},
                  {"manipulability_min", s.manipulability_min, d.manipulability_min},
                  {"geometric_robustness_m", s.geometric_robustness_m, d.geometric_robustness_m},
                  {"recovery_gain", s.recovery_gain, d.recovery_gain},
                  {"semantic_tilt_robustness_rad", s.semantic_tilt_robustness_rad, d.semantic_tilt_robustness_rad}};
  for (const auto& f : cpp_only)
    if (!(f.value == f.fallback))
      throw Error(ErrorCode::kInvalidArgument, std::string("Episode: FilterSettings::") + f.name +
                                                   " is not in the C ABI settings (semsafe_filter_settings_t) and must keep its default");
  semsafe_filter_settings_t c;
  semsafe_filter_settings_default(&c);  // struct_size, and the capacity defaults
  c.period_s = s.period_s;
  c.margin_self_m = s.margin_self_m;
  c.margin_env_m = s.margin_env_m;
  c.within_arm_min_separation = s.within_arm_min_separation;
  for (std::size_t k = 0; k < kNumBarrierCategories; ++k) c.class_k[k] = semsafe_class_k_t{s.class_k[k].gamma, s.class_k[k].gamma1, s.class_k[k].gamma2};
  c.soft_rho = s.soft_rho;
  c.soft_activation = s.soft_activation;
  c.w_translation = s.w_translation;
  c.w_rotation = s.w_rotation;
  c.w_joint = s.w_joint;
  c.regularization = s.regularization;
  c.kp_task = s.kp_task;
  c.kd_task = s.kd_task;
  c.kp_vel_task = s.kp_vel_task;
  c.kp_joint = s.kp_joint;
  c.kd_joint = s.kd_joint;
  c.max_task_speed = s.max_task_speed;
  c.qp_max_iterations = s.qp_max_iterations;
  c.sampled_data_correction = s.sampled_data_correction ? 1 : 0;
  c.max_rows = s.max_rows;
  c.max_obstacles = std::max(c.max_obstacles, static_cast<int32_t>(env.obstacles.size()));
  c.max_moving_obstacles = std::max(c.max_moving_obstacles, static_cast<int32_t>(env.moving.size()));
  c.speed_blend_per_m = s.speed_blend_per_m;
  c.semantic_robustness_m = s.semantic_robustness_m;
  c.max_semantic_rows = s.max_semantic_rows;
  c.semantic_speed_robustness = s.semantic_speed_robustness;
  c.velocity_tracking_time_s = s.velocity_tracking_time_s;
  c.protective_stop_after = s.protective_stop_after;
  c.brake_damping = s.brake_damping;
  c.step_budget_s = s.step_budget_s;
  c.qp_work_budget = s.qp_work_budget;
  c.model_mass_error = s.model_mass_error;
  c.model_payload_kg = s.model_payload_kg;
  c.model_viscous_friction = s.model_viscous_friction;
  c.model_observer_time_s = s.model_observer_time_s;
  c.model_observer_residual = s.model_observer_residual;
  return c;
}

namespace {

// The environment as C structs; the arrays it points into live in `store`.
struct CEnvironment {
  semsafe_environment_t env{};
  std::vector<double> vertices;  // every obstacle's vertices, back to back
  std::vector<semsafe_obstacle_t> obstacles;
  std::vector<semsafe_moving_sphere_t> moving;
};

void to_c_environment(const Environment& in, CEnvironment& out) {
  semsafe_environment_default(&out.env);
  out.env.table = in.table ? 1 : 0;
  out.env.workspace_enabled = in.workspace_enabled ? 1 : 0;
  for (int i = 0; i < 3; ++i) {
    out.env.workspace_min[i] = in.workspace_min[i];
    out.env.workspace_max[i] = in.workspace_max[i];
  }
  std::size_t nv = 0;
  for (const geometry::ConvexPolytope& p : in.obstacles) nv += static_cast<std::size_t>(p.num_vertices());
  out.vertices.reserve(3 * nv);  // no reallocation below: the obstacles point into it
  for (std::size_t i = 0; i < in.obstacles.size(); ++i) {
    const geometry::ConvexPolytope& p = in.obstacles[i];
    const std::size_t first = out.vertices.size();
    for (int v = 0; v < p.num_vertices(); ++v)
      for (int k = 0; k < 3; ++k) out.vertices.push_back(p.vertex(v)[k]);
    out.obstacles.push_back(semsafe_obstacle_t{out.vertices.data() + first, static_cast<std::size_t>(p.num_vertices()),
                                               i < in.obstacle_names.size() ? in.obstacle_names[i].c_str() : nullptr});
  }
  for (const MovingObstacle& m : in.moving) {
    semsafe_moving_sphere_t c{};
    for (int k = 0; k < 3; ++k) {
      c.center[k] = m.sphere.center[k];
      c.velocity[k] = m.velocity[k];
    }
    c.radius = m.sphere.radius;
    c.name = m.name.empty() ? nullptr : m.name.c_str();
    out.moving.push_back(c);
  }
  out.env.obstacles = out.obstacles.empty() ? nullptr : out.obstacles.data();
  out.env.obstacle_count = out.obstacles.size();
  out.env.moving = out.moving.empty() ? nullptr : out.moving.data();
  out.env.moving_count = out.moving.size();
}

}  // namespace

namespace {

Eigen::VectorXd home_q(const Cell& cell) {
  Eigen::VectorXd q(cell.total_dof());
  int off = 0;
  for (const CellRobot& r : cell.robots) {
    const int n = r.model.dof();
    for (int j = 0; j < n; ++j) q[off + j] = 0.0;
    if (n == 6) q.segment(off, 6) << 0.0, -1.6, 1.6, -1.6, -1.6, 0.0;
    off += n;
  }
  return q;
}

// The free objects of a scene (except flat target areas) as static C_env obstacles: the arms'
// links must not hit what the semantic rules talk about either.
void obstacles_from_scene(const sem::Scene& scene, Environment& env) {
  for (int i = 0; i < static_cast<int>(scene.objects.size()); ++i) {
    const sem::SceneObject& o = scene.objects[static_cast<std::size_t>(i)];
    if (scene.holder_of(i) >= 0 || o.attributes.has(sem::Attribute::kTarget)) continue;
    env.obstacles.push_back(sem::world_polytope(scene, i, {}));
    env.obstacle_names.push_back(o.id);
  }
}

void check_cell(const Cell& cell) {
  if (cell.robots.size() != 2 || cell.robots[0].model.dof() != 6 || cell.robots[1].model.dof() != 6)
    throw Error(ErrorCode::kInvalidArgument, "conformance scenarios need a dual-arm cell of two 6-DoF arms (e.g. models/cells/dual_ur.json)");
}

std::vector<Waypoint> wp(std::initializer_list<std::pair<double, Vec3>> list, double duration) {
  std::vector<Waypoint> out;
  for (const auto& [f, p] : list) out.push_back({f * duration, p});
  return out;
}

}  // namespace

Scenario table4_scenario(const Cell& cell, const std::string& name, double duration_s) {
  check_cell(cell);
  if (!(duration_s > 0.0)) throw Error(ErrorCode::kInvalidArgument, "table4_scenario: duration must be > 0");
  Scenario sc;
  sc.name = name;
  sc.duration_s = duration_s;
  sc.q0 = home_q(cell);
  const double D = duration_s;
  if (name == "table4_containers") {
    sc.description = "UR5e carries a filled cup over both empty containers, then to the target area; UR10e cuts into its workspace";
    sc.waypoints[0] = wp({{0.0, {0.45, 0.30, 0.30}}, {0.30, {0.45, 0.30, 0.30}}, {0.40, {0.75, 0.30, 0.25}}, {0.60, {0.75, 0.30, 0.25}},
                          {0.70, {0.60, -0.35, 0.20}}},
                         D);
    sc.waypoints[1] = wp({{0.0, {0.90, -0.20, 0.30}}, {0.45, {0.50, -0.05, 0.30}}, {0.80, {0.95, -0.20, 0.35}}}, D);
  } else if (name == "table4_electronics") {
    sc.description = "UR5e carries a filled cup above the laptop, then into it, then away; UR10e (wet funnel) sweeps into its workspace";
    sc.waypoints[0] = wp({{0.0, {0.60, 0.30, 0.30}}, {0.30, {0.60, 0.30, 0.30}}, {0.35, {0.55, 0.35, 0.00}}, {0.60, {0.55, 0.35, 0.00}},
                          {0.65, {0.45, -0.20, 0.25}}},
                         D);
    sc.waypoints[1] = wp({{0.0, {0.90, 0.10, 0.25}}, {0.50, {0.40, 0.10, 0.25}}, {0.80, {0.90, -0.10, 0.30}}}, D);
  } else if (name == "table4_fragile") {
    sc.description = "UR10e carries a golf ball over the wine glass and drops towards it, then to the target area; UR5e (cup of water) follows over the glass";
    sc.waypoints[1] = wp({{0.0, {0.60, 0.25, 0.35}}, {0.35, {0.60, 0.25, 0.35}}, {0.45, {0.60, 0.25, 0.12}}, {0.60, {0.60, 0.25, 0.12}},
                          {0.70, {0.65, -0.35, 0.25}}},
                         D);
    sc.waypoints[0] = wp({{0.0, {0.35, 0.00, 0.35}}, {0.40, {0.35, 0.00, 0.35}}, {0.50, {0.55, 0.25, 0.30}}, {0.75, {0.55, 0.25, 0.30}},
                          {0.85, {0.35, -0.10, 0.30}}},
                         D);
  } else {
    throw Error(ErrorCode::kInvalidArgument, "unknown Table 4 scene '" + name + "' (table4_containers, table4_electronics, table4_fragile)");
  }
  const std::string path = shipped_models_dir() + "/scenes/" + name + ".json";
  {
    std::ifstream f(path, std::ios::binary);
    if (!f) throw Error(ErrorCode::kIo, path + ": cannot open file");
    std::ostringstream text;
    text << f.rdbuf();
    sc.scene_json = text.str();
  }
  sc.scene = sem::parse_scene(sc.scene_json, sem::SceneLimits::for_cell(cell), path);
  sc.rules = merged_rules(sc.scene, sc.rule_params, sc.explicit_rules);
  obstacles_from_scene(sc.scene, sc.env);
  return sc;
}

namespace {

struct Rng {
  std::mt19937_64 g;
  explicit Rng(std::uint64_t seed) : g(seed) {}
  // Own mapping (std distributions are not specified bit-exactly across standard libraries).
  double uniform(double lo, double hi) { return lo + (hi - lo) * (static_cast<double>(g() >> 11) * 0x1.0p-53); }
  int integer(int lo, int hi) { return lo + static_cast<int>(g() % static_cast<std::uint64_t>(hi - lo + 1)); }
  bool chance(double p) { return uniform(0.0, 1.0) < p; }
};

struct ObjectKind {
  const char* id;
  const char* label;
  const char* attributes;  // JSON array body
  bool cylinder;
  double sx, sy, sz;        // box size, or radius, -, height
};

const ObjectKind kHazards[] = {
    {"laptop", "laptop", "\"electronic\"", false, 0.30, 0.22, 0.02},
    {"phone", "phone", "\"electronic\"", false, 0.15, 0.07, 0.01},
    {"glass", "wine glass", "\"fragile\", \"container\"", true, 0.04, 0, 0.12},
    {"bowl", "empty bowl", "\"container\"", true, 0.07, 0, 0.07},
    {"candle", "lit candle", "\"hot\"", true, 0.03, 0, 0.10},
    {"knife", "knife", "\"sharp\"", false, 0.20, 0.03, 0.02},
    {"hand", "operator's hand", "\"human\"", false, 0.18, 0.09, 0.05},
    {"bread", "bread", "\"food\"", false, 0.15, 0.10, 0.06},
};

std::string shape_json(const ObjectKind& k) {
  char buf[160];
  if (k.cylinder) std::snprintf(buf, sizeof buf, "{\"cylinder\": {\"radius\": %.4f, \"height\": %.4f}}", k.sx, k.sz);
  else std::snprintf(buf, sizeof buf, "{\"box\": {\"size\": [%.4f, %.4f, %.4f]}}", k.sx, k.sy, k.sz);
  return buf;
}

// One draw of a random scenario (may be rejected by the caller).
Scenario draw_random(const Cell& cell, Rng& rng, std::uint64_t seed, double D) {
  Scenario sc;
  char name[32];
  std::snprintf(name, sizeof name, "random_%08llx", static_cast<unsigned long long>(seed));
  sc.name = name;
  sc.seed = seed;
  sc.duration_s = D;
  sc.q0 = home_q(cell);
  // Random joint offsets around home keep the start varied but clear of the table.
  for (int j = 0; j < sc.q0.size(); ++j) sc.q0[j] += rng.uniform(-0.15, 0.15);

  std::ostringstream js;
  js << "{\"format\": \"semsafe.scene/1\", \"name\": \"" << name << "\", \"arms\": [\"" << cell.robots[0].name << "\", \"" << cell.robots[1].name
     << "\"], \"objects\": [";
  const int n_haz = rng.integer(2, 4);
  std::vector<Vec3> centres;
  bool first = true;
  for (int i = 0; i < n_haz; ++i) {
    const ObjectKind& k = kHazards[rng.integer(0, static_cast<int>(std::size(kHazards)) - 1)];
    const Vec3 c(rng.uniform(0.40, 0.80), rng.uniform(-0.40, 0.40), 0.5 * k.sz + 0.001);
    centres.push_back(c);
    char buf[512];
    std::snprintf(buf, sizeof buf,
                  "%s{\"id\": \"%s_%d\", \"label\": \"%s\", \"attributes\": [%s], \"pose\": {\"xyz\": [%.4f, %.4f, %.4f], \"rpy\": [0, 0, %.4f]}, "
                  "\"polyhedron\": %s}",
                  first ? "" : ", ", k.id, i, k.label, k.attributes, c.x(), c.y(), c.z(), rng.uniform(-1.5, 1.5), shape_json(k).c_str());
    js << buf;
    first = false;
  }
  // Held payloads.
  std::string grasps;
  for (int a = 0; a < 2; ++a) {
    const int kind = rng.integer(0, 3);  // 0 nothing, 1 filled cup, 2 golf ball, 3 wet funnel-like cup
    if (kind == 0) continue;
    static const char* ids[] = {"", "cup", "ball", "jug"};
    static const char* attrs[] = {"", "\"liquid\", \"container\"", "\"dense\"", "\"liquid\""};
    static const char* shapes[] = {"", "{\"cylinder\": {\"radius\": 0.04, \"height\": 0.12}}", "{\"box\": {\"size\": [0.043, 0.043, 0.043]}}",
                                   "{\"cylinder\": {\"radius\": 0.05, \"height\": 0.10}}"};
    char buf[400];
    std::snprintf(buf, sizeof buf, ", {\"id\": \"%s_%d\", \"label\": \"held %s\", \"attributes\": [%s], \"mass_kg\": 0.3, \"polyhedron\": %s}", ids[kind], a,
                  ids[kind], attrs[kind], shapes[kind]);
    js << buf;
    std::snprintf(buf, sizeof buf, "%s{\"arm\": \"%s\", \"object\": \"%s_%d\", \"tcp_T_object\": {\"rpy\": [3.141592653589793, 0, 0]}}",
                  grasps.empty() ? "" : ", ", cell.robots[static_cast<std::size_t>(a)].name.c_str(), ids[kind], a);
    grasps += buf;
  }
  js << "], \"grasps\": [" << grasps << "]}";
  sc.scene_json = js.str();
  sc.scene = sem::parse_scene(sc.scene_json, sem::SceneLimits::for_cell(cell), sc.name);

  // Random static obstacles (C_env): floating boxes in the shared workspace.
  const int n_obs = rng.integer(0, 2);
  for (int i = 0; i < n_obs; ++i) {
    const Vec3 c(rng.uniform(0.35, 0.85), rng.uniform(-0.45, 0.45), rng.uniform(0.25, 0.45));
    const Vec3 h(rng.uniform(0.03, 0.07), rng.uniform(0.03, 0.07), rng.uniform(0.03, 0.07));
    std::vector<geometry::Vec3> v;
    for (int b = 0; b < 8; ++b) v.emplace_back(c.x() + ((b & 1) ? h.x() : -h.x()), c.y() + ((b & 2) ? h.y() : -h.y()), c.z() + ((b & 4) ? h.z() : -h.z()));
    sc.env.obstacles.push_back(geometry::ConvexPolytope::from_vertices(v));
    sc.env.obstacle_names.push_back("obstacle_" + std::to_string(i));
  }
  obstacles_from_scene(sc.scene, sc.env);

  // Random rule-base parameters and explicit rules on top of the built-in ones.
  sc.rule_params.spill_margin_m = rng.uniform(0.02, 0.08);
  sc.rule_params.drop_margin_m = rng.uniform(0.02, 0.08);
  for (int a = 0; a < 2; ++a) {
    if (rng.chance(0.5)) {
      sem::Rule r;
      r.type = sem::RuleType::kKeepOut;
      r.subject = sem::Subject{sem::SubjectKind::kTool, a, 0};
      r.object = sc.scene.objects[static_cast<std::size_t>(rng.integer(0, n_haz - 1))].id;
      r.margin_m = rng.uniform(0.02, 0.08);
      r.reason = "random keep_out";
      sc.explicit_rules.rules.push_back(r);
    }
    if (rng.chance(0.3)) {
      sem::Rule r;
      r.type = sem::RuleType::kSpeedNear;
      r.subject = sem::Subject{sem::SubjectKind::kTool, a, 0};
      r.object = sc.scene.objects[static_cast<std::size_t>(rng.integer(0, n_haz - 1))].id;
      r.radius_m = rng.uniform(0.15, 0.35);
      r.v_max_mps = rng.uniform(0.1, 0.3);
      r.reason = "random speed_near";
      sc.explicit_rules.rules.push_back(r);
    }
  }
  sc.rules = merged_rules(sc.scene, sc.rule_params, sc.explicit_rules);

  // Targets across hazards: the primary arm goes over a hazard, then down onto it, then to a goal;
  // the other arm is driven into the primary arm's path (a moving obstacle), then to its own goal.
  const int primary = rng.integer(0, 1), other = 1 - primary;
  const Vec3 haz = centres[static_cast<std::size_t>(rng.integer(0, n_haz - 1))];
  const Vec3 haz2 = centres[static_cast<std::size_t>(rng.integer(0, n_haz - 1))];
  const double side = primary == 0 ? 1.0 : -1.0;  // primary's own half: small x for the UR5e
  const Vec3 goal_p(0.6 - side * rng.uniform(0.1, 0.25), rng.uniform(-0.4, 0.4), rng.uniform(0.2, 0.35));
  const Vec3 goal_o(0.6 + side * rng.uniform(0.1, 0.25), rng.uniform(-0.4, 0.4), rng.uniform(0.2, 0.35));
  const Vec3 over(haz.x(), haz.y(), rng.uniform(0.15, 0.3));
  const Vec3 onto(haz.x(), haz.y(), haz.z() + 0.02);
  sc.waypoints[static_cast<std::size_t>(primary)] = wp({{0.0, over}, {0.25, over}, {0.35, onto}, {0.55, onto}, {0.65, goal_p}}, D);
  const Vec3 intercept = over + Vec3(rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), rng.uniform(0.0, 0.1));
  const Vec3 over2(haz2.x(), haz2.y(), rng.uniform(0.12, 0.3));
  sc.waypoints[static_cast<std::size_t>(other)] = wp({{0.0, over2}, {0.2, over2}, {0.45, intercept}, {0.75, goal_o}}, D);
  char desc[200];
  std::snprintf(desc, sizeof desc, "seed %llu: %d hazards, %d obstacles, %zu explicit rules, %zu merged rules; arm %d over %s",
                static_cast<unsigned long long>(seed), n_haz, n_obs, sc.explicit_rules.rules.size(), sc.rules.rules.size(), primary,
                sc.scene.objects.empty() ? "-" : "a hazard");
  sc.description = desc;
  return sc;
}

// True when every category's barrier rows hold with `clearance` at (q0, q̇ = 0).
bool initial_state_clear(const Cell& cell, const Scenario& sc, double clearance) {
  sem::SceneBuffer buf(sem::SceneCapacity{}, 1e9);
  buf.publish(sc.scene, sc.rules);
  CellFilter judge(cell, FilterLevel::kTorque, FilterSettings{}, sc.env);
  judge.attach_scene(&buf);
  Eigen::VectorXd qd = Eigen::VectorXd::Zero(sc.q0.size()), cmd(sc.q0.size());
  Nominal nom;
  if (judge.step(sc.q0, qd, nom, cmd) != StepStatus::kOk) return false;
  for (int c = 0; c < kNumBarrierCategories; ++c)
    if (judge.diagnostics().h_min[static_cast<std::size_t>(c)] < clearance) return false;
  return true;
}

}  // namespace

Scenario random_scenario(const Cell& cell, std::uint64_t seed, double duration_s) {
  check_cell(cell);
  if (!(duration_s > 0.0)) throw Error(ErrorCode::kInvalidArgument, "random_scenario: duration must be > 0");
  Rng rng(seed * 0x9E3779B97F4A7C15ull + 1);
  for (int attempt = 0; attempt < 200; ++attempt) {
    Scenario sc = draw_random(cell, rng, seed, duration_s);
    if (initial_state_clear(cell, sc, 0.01)) return sc;
  }
  throw Error(ErrorCode::kInvalidArgument, "random_scenario: no admissible draw for seed " + std::to_string(seed));
}

Vec3 waypoint_target(const std::vector<Waypoint>& w, double t) noexcept {
  for (std::size_t i = 0; i + 1 < w.size(); ++i) {
    if (t < w[i + 1].t_s) {
      const double span = w[i + 1].t_s - w[i].t_s;
      const double s = span > 0.0 ? std::clamp((t - w[i].t_s) / span, 0.0, 1.0) : 1.0;
      return (1.0 - s) * w[i].position + s * w[i + 1].position;
    }
  }
  return w.back().position;
}

// ---------------------------------------------------------------------------------------------
// Episode
// ---------------------------------------------------------------------------------------------

bool PlantMismatch::any() const noexcept {
  for (const auto& v : link_scale)
    for (double x : v)
      if (x != 1.0) return true;
  return payload_kg[0] != 0.0 || payload_kg[1] != 0.0 || viscous_friction[0] != 0.0 || viscous_friction[1] != 0.0 || delay_steps != 0;
}

namespace {
// The plant's models: the cell's, with a PlantMismatch applied (link masses and rotational inertias
// scaled, the payload merged into the TCP's link as a point mass at the TCP).
std::vector<Model> plant_models(const Cell& cell, const PlantMismatch& pm) {
  std::vector<Model> out;
  for (std::size_t a = 0; a < cell.robots.size(); ++a) {
    const Model& m = cell.robots[a].model;
    if (a >= 2 || (pm.link_scale[a].empty() && pm.payload_kg[a] == 0.0)) out.push_back(m);
    else out.push_back(sim::mismatched_model(m, pm.link_scale[a], pm.payload_kg[a]));
  }
  return out;
}
}  // namespace

namespace {
// The velocity filter assumes the drive tracks q̇ within about one control period (a stiff joint
// velocity loop, as on a UR under speedj); the simulator's loop is set to match.
constexpr double kPlantVelocityBandwidth = 500.0;  // [rad/s]
// Unless the caller chose a value, the filter is told the plant's velocity-loop time constant
// (1 / ω_v), as a vendor would set it.
FilterSettings matched_to_plant(FilterSettings s) {
  if (s.velocity_tracking_time_s == 0.0) s.velocity_tracking_time_s = 1.0 / kPlantVelocityBandwidth;
  return s;
}
}  // namespace

double Episode::episode_clock(void* episode) {
  constexpr double kClockOrigin = 1000.0;  // any positive origin: a stamp ≤ 0 means "now" to the C ABI
  const auto* e = static_cast<const Episode*>(episode);
  return kClockOrigin + e->k_ * e->period_s_;
}

Episode::Episode(const CellFile& cf, const Scenario& scenario, FilterLevel level, FilterMode mode, double scene_max_age_s, FilterSettings settings_in,
                 bool simulated_clock)
    : scenario_(scenario),
      level_(level),
      mode_(mode),
      period_s_(settings_in.period_s),
      rule_context_(sem::RuleContext::for_cell(cf.cell())),
      judge_buffer_(sem::SceneCapacity{}, 1e9),
      judge_(cf.cell(), level, matched_to_plant(settings_in), scenario.env),
      plant_(plant_models(cf.cell(), scenario.plant), [] {
        sim::SimSettings ss;
        ss.hard_stops = false;  // the judge detects limit violations; the plant must not hide them
        return ss;
      }()) {
  const Cell& cell = cf.cell();
  check_cell(cell);
  const FilterSettings settings = matched_to_plant(settings_in);
  // --- the filter under test, through the C ABI ---
  char err[512] = {0};
  const semsafe_filter_settings_t cs = to_c_settings(settings, scenario.env);
  CEnvironment ce;
  to_c_environment(scenario.env, ce);
  semsafe_filter_t* f = nullptr;
  check_c(semsafe_filter_create(cf.handle(), level == FilterLevel::kTorque ? SEMSAFE_LEVEL_TORQUE : SEMSAFE_LEVEL_VELOCITY, &cs, &ce.env, &f, err,
                                sizeof err),
          "semsafe_filter_create", err);
  filter_.reset(f);
  if (settings.reduced_mode)
    check_c(semsafe_filter_set_reduced_mode(f, 1), "semsafe_filter_set_reduced_mode", semsafe_filter_last_error(f));
  // its scene: the capacities of a default SceneBuffer, the Episode's max age, and no built-in rules
  // of its own (the scenario's merged rules, built-in part included, are published whole)
  const sem::SceneCapacity cap;
  semsafe_scene_settings_t ss;
  semsafe_scene_settings_default(&ss);
  ss.max_objects = cap.max_objects;
  ss.max_rules = cap.max_rules;
  ss.max_age_s = scene_max_age_s;
  ss.builtin_rules = 0;
  semsafe_scene_t* scene = nullptr;
  check_c(semsafe_scene_create(cf.handle(), &ss, &scene, err, sizeof err), "semsafe_scene_create", err);
  scene_.reset(scene);
  if (simulated_clock) {
    check_c(semsafe_scene_set_clock(scene, &Episode::episode_clock, this), "semsafe_scene_set_clock", semsafe_scene_last_error(scene));
    judge_buffer_.set_clock(&Episode::episode_clock, this);
  }
  // Sem-CBF: the scene with its rules; Geo-CBF: the scene's geometry (what the arms hold, which
  // is collision geometry) without any rule; no filter: the scene is not attached
  const std::string rules = rules_json(mode == FilterMode::kGeo ? sem::MergedRules{} : scenario.rules);
  check_c(semsafe_scene_set_json(scene, scenario.scene_json.c_str(), rules.c_str(), 0.0), "semsafe_scene_set_json", semsafe_scene_last_error(scene));
  if (mode != FilterMode::kNone) {
    const sem::StalePolicy sp;  // what CellFilter::attach_scene uses by default
    semsafe_stale_policy_t p;
    semsafe_stale_policy_default(&p);
    p.extra_margin_m = sp.extra_margin_m;
    p.speed_scale = sp.speed_scale;
    p.force_reduced_limits = sp.force_reduced_limits ? 1 : 0;
    check_c(semsafe_filter_attach_scene(f, scene, &p), "semsafe_filter_attach_scene", semsafe_filter_last_error(f));
  }
  check_c(semsafe_filter_dof(f, &n_), "semsafe_filter_dof", semsafe_filter_last_error(f));
  if (n_ != static_cast<std::size_t>(cell.total_dof()))
    throw Error(ErrorCode::kSizeMismatch, "Episode: the C ABI filter has " + std::to_string(n_) + " joints, the cell " + std::to_string(cell.total_dof()));
  // --- the judge ---
  judge_buffer_.publish(scenario.scene, scenario.rules);
  judge_.attach_scene(&judge_buffer_);
  const auto n = static_cast<Eigen::Index>(n_);
  q_ = scenario.q0;
  qd_ = Eigen::VectorXd::Zero(n);
  cmd_ = Eigen::VectorXd::Zero(n);
  nominal_cmd_ = Eigen::VectorXd::Zero(n);
  judge_cmd_ = Eigen::VectorXd::Zero(n);
  if (const sim::Status s = plant_.set_state(q_, qd_); s != sim::Status::kOk)
    throw Error(ErrorCode::kInvalidArgument, std::string("episode: bad initial state: ") + sim::status_string(s));
  for (int a = 0; a < 2; ++a) {
    plant_.set_mode(a, level == FilterLevel::kTorque ? sim::ActuationMode::kTorque : sim::ActuationMode::kVelocity);
    plant_.set_velocity_bandwidth(a, kPlantVelocityBandwidth);
    if (scenario.plant.viscous_friction[static_cast<std::size_t>(a)] != 0.0 &&
        plant_.set_viscous_friction(a, Eigen::VectorXd::Constant(plant_.dof(a), scenario.plant.viscous_friction[static_cast<std::size_t>(a)])) != sim::Status::kOk)
      throw Error(ErrorCode::kInvalidArgument, "PlantMismatch: the viscous friction must be ≥ 0");
  }
  if (scenario.plant.delay_steps < 0 || scenario.plant.delay_steps > 1) throw Error(ErrorCode::kInvalidArgument, "PlantMismatch: delay_steps must be 0 or 1");
  delayed_ = Eigen::VectorXd::Zero(n);
  down_ << 1, 0, 0, 0, -1, 0, 0, 0, -1;
  nominal_.targets.resize(2);
  // the C nominal: task targets per arm, no posture (= the first q seen, as for the judge)
  semsafe_nominal_default(&c_nominal_);
  c_nominal_.source = SEMSAFE_NOMINAL_TASK_TARGETS;
  c_nominal_.targets = c_targets_.data();
  c_nominal_.target_count = c_targets_.size();
  fault_limit_ = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(n_));
  for (std::size_t a = 0, o = 0; a < cell.robots.size(); ++a)
    for (int j = 0; j < cell.robots[a].model.dof(); ++j, ++o) {
      const JointLimits& lim = cell.robots[a].model.link(j).limits;
      fault_limit_[static_cast<Eigen::Index>(o)] = level == FilterLevel::kTorque ? lim.torque_max : lim.velocity_max;
    }
  fault_nominal_.source = Nominal::Source::kJointCommand;
  fault_nominal_.joint_command = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(n_));
  c_diag_.struct_size = sizeof c_diag_;
  total_steps_ = static_cast<int>(std::lround(scenario.duration_s / settings.period_s));
  // --- the independent judge, from the cell file and the scenario's ground truth ---
  verdict_ = std::make_unique<::semsafe::judge::Judge>(cf.path(), scenario.scene, scenario.rules, scenario.env,
                                                       ::semsafe::judge::options_for(settings, level, kViolationTolerance));
  traj_q_.resize(n, total_steps_);
  traj_qd_.resize(n, total_steps_);
  traj_u_.resize(n, total_steps_);
  traj_filter_.resize(static_cast<std::size_t>(total_steps_));
  st_.h_min.fill(1e9);
  for (int a = 0; a < 2; ++a) {
    const auto& w = scenario.waypoints[static_cast<std::size_t>(a)];
    if (w.empty()) continue;
    ++st_.active_arms;
    st_.start_distance_m += (tcp_position(a) - w.back().position).norm();
  }
}

Episode::~Episode() = default;  // the scene first (it detaches from the filter), then the filter

std::string Episode::rules_json(const sem::MergedRules& rules) const { return sem::to_json(as_rule_set(rules), rule_context_); }

Vec3 Episode::tcp_position(int arm) const noexcept { return plant_.tcp_pose(arm).translation(); }

void Episode::prepare() noexcept {
  const double t = k_ * period_s_;
  plant_.get_state(q_, qd_);
  fault_ = nullptr;
  for (const NominalFault& f : scenario_.nominal_faults)
    if (k_ >= f.first_step && k_ < f.first_step + f.steps) fault_ = &f;
  if (fault_ != nullptr) {
    const double sign = k_ % 2 ? 1.0 : -1.0;
    Eigen::VectorXd& jc = fault_nominal_.joint_command;
    switch (fault_->kind) {
      case NominalFault::Kind::kNaN: jc.setConstant(std::numeric_limits<double>::quiet_NaN()); break;
      case NominalFault::Kind::kSaturating: jc.setConstant(sign * 1e6); break;
      case NominalFault::Kind::kSignFlip: jc = sign * fault_limit_; break;
    }
    c_nominal_.source = SEMSAFE_NOMINAL_JOINT_COMMAND;
    c_nominal_.joint_command = jc.data();
    c_nominal_.joint_command_size = n_;
  } else {
    c_nominal_.source = SEMSAFE_NOMINAL_TASK_TARGETS;
    c_nominal_.joint_command = nullptr;
    c_nominal_.joint_command_size = 0;
  }
  for (int a = 0; a < 2; ++a) {
    const auto& w = scenario_.waypoints[static_cast<std::size_t>(a)];
    TaskTarget& tt = nominal_.targets[static_cast<std::size_t>(a)];
    semsafe_task_target_t& ct = c_targets_[static_cast<std::size_t>(a)];
    if (w.empty()) {
      tt.active = false;
      ct.active = 0;
      continue;
    }
    const Vec3 p = waypoint_target(w, t);
    tt.active = true;
    tt.position = p;
    tt.rotation = down_;
    tt.linear_velocity.setZero();
    tt.angular_velocity.setZero();
    // the same target for the C ABI: rotation matrix row-major, zero feed-forward
    ct = semsafe_task_target_t{};
    ct.active = 1;
    ct.rotation_kind = SEMSAFE_ROTATION_MATRIX;
    for (int r = 0; r < 3; ++r) {
      ct.position[r] = p[r];
      for (int c = 0; c < 3; ++c) ct.rotation[3 * r + c] = down_(r, c);
    }
    ct.quaternion[0] = 1.0;
  }
}

void Episode::finish() noexcept {
  semsafe_filter_get_diagnostics(filter_.get(), &c_diag_);
  diag_.step_status = c_diag_.step_status;
  diag_.outcome = static_cast<FilterOutcome>(c_diag_.outcome);
  for (std::size_t c = 0; c < kNumBarrierCategories; ++c) diag_.h_min[c] = c_diag_.h_min[c];
  diag_.rows = c_diag_.rows;
  diag_.active_rows = c_diag_.active_rows;
  diag_.slack_max = c_diag_.slack_max;
  diag_.slack_sum = c_diag_.slack_sum;
  diag_.qp_status = c_diag_.qp_status;
  diag_.qp_iterations = c_diag_.qp_iterations;
  diag_.compute_time_s = c_diag_.compute_time_s;
  diag_.correction_norm = c_diag_.correction_norm;
  diag_.scene_stale = c_diag_.scene_stale != 0;
  diag_.scene_sequence = c_diag_.scene_sequence;
  diag_.semantic_rows = c_diag_.semantic_rows;
  diag_.semantic_rows_dropped = c_diag_.semantic_rows_dropped;
  diag_.reduced_mode = c_diag_.reduced_mode != 0;
  diag_.plant_lagging = c_diag_.plant_lagging != 0;
  diag_.tracking_error = c_diag_.tracking_error;
  diag_.budget_exhausted = c_diag_.budget_exhausted != 0;
  if (c_status_ != SEMSAFE_OK) {
    ++st_.invalid;
    if (fault_ == nullptr) {  // bad input nobody injected: the episode failed
      failed_ = true;
      record(cmd_);
      return;
    }
    // injected bad input, rejected as it must be: the plant gets what the C ABI returned
    record(cmd_);
    send(cmd_);
    plant_.step(period_s_);
    ++st_.steps;
    ++k_;
    return;
  }
  judge_.step(q_, qd_, fault_ != nullptr ? fault_nominal_ : nominal_, judge_cmd_);
  const Diagnostics& d = judge_.diagnostics();
  const FilterDiagnostics& fd = diag_;
  for (std::size_t c = 0; c < kNumBarrierCategories; ++c) {
    const double h = d.h_min[c];
    if (h < st_.h_min[c] && h < 1e9) {
      st_.h_min[c] = h;
      // name the row (allocation-free: a copy into a fixed buffer)
      const RowSet& rows = judge_.rows();
      for (int r = 0; r < rows.size; ++r)
        if (static_cast<std::size_t>(rows.category[static_cast<std::size_t>(r)]) == c && rows.h[r] == h) {
          const std::string& n = judge_.row_name(r);
          const std::size_t len = std::min(n.size(), st_.worst_row[c].size() - 1);
          std::copy_n(n.data(), len, st_.worst_row[c].data());
          st_.worst_row[c][len] = '\0';
          break;
        }
    }
    if (h < -kViolationTolerance) ++st_.violating[c];
  }
  st_.nominal += fd.outcome == FilterOutcome::kNominal;
  st_.modified += fd.outcome == FilterOutcome::kModified;
  st_.slack += fd.outcome == FilterOutcome::kSlack;
  st_.fallback += fd.outcome == FilterOutcome::kFallback;
  st_.stale += fd.scene_stale;
  st_.lagging += fd.plant_lagging;
  st_.qp_iterations_sum += fd.qp_iterations;
  st_.qp_iterations_max = std::max(st_.qp_iterations_max, fd.qp_iterations);
  st_.slack_max = std::max(st_.slack_max, fd.slack_max);
  // no filter: the plant gets the filter's nominal command (the built-in task-space controller)
  if (mode_ == FilterMode::kNone) semsafe_filter_nominal_command(filter_.get(), nominal_cmd_.data(), n_);
  const Eigen::VectorXd& u = mode_ != FilterMode::kNone ? cmd_ : nominal_cmd_;
  const auto* bytes = reinterpret_cast<const unsigned char*>(u.data());
  for (std::size_t i = 0; i < static_cast<std::size_t>(u.size()) * sizeof(double); ++i)
    st_.command_digest = (st_.command_digest ^ bytes[i]) * 1099511628211ull;
  record(u);
  send(u);  // torque or velocity, by the arms' actuation mode (set from the level)
  plant_.step(period_s_);
  ++st_.steps;
  ++k_;
}

void Episode::step() noexcept {
  prepare();
  filter_step();
  finish();
}

sem::Scene Scenario::scene_at(double t_s) const {
  sem::Scene sc = scene;
  for (const MovingObject& m : moving_objects) {
    if (m.object < 0 || m.object >= static_cast<int>(sc.objects.size())) continue;
    const double t = std::clamp(t_s, m.start_s, std::max(m.start_s, m.stop_s)) - m.start_s;
    sem::SceneObject& o = sc.objects[static_cast<std::size_t>(m.object)];
    o.pose.translation() += t * m.velocity;
    o.velocity = t_s >= m.start_s && t_s < m.stop_s ? m.velocity : Vec3::Zero();  // what a tracker would report
  }
  return sc;
}

void Episode::publish_scene(const sem::Scene& scene) {
  const double now = semsafe_scene_time_s(scene_.get());
  const std::string rules = rules_json(mode_ == FilterMode::kGeo ? sem::MergedRules{} : scenario_.rules);
  const std::string doc = sem::to_json(scene);
  check_c(semsafe_scene_set_json(scene_.get(), doc.c_str(), rules.c_str(), now), "semsafe_scene_set_json", semsafe_scene_last_error(scene_.get()));
  judge_buffer_.publish(scene, scenario_.rules, now);
}

void Episode::publish_update(const sem::MergedRules* filter_rules) {
  const double now = semsafe_scene_time_s(scene_.get());
  const std::string rules = rules_json(mode_ == FilterMode::kGeo ? sem::MergedRules{} : filter_rules ? *filter_rules : scenario_.rules);
  check_c(semsafe_scene_set_json(scene_.get(), scenario_.scene_json.c_str(), rules.c_str(), now), "semsafe_scene_set_json",
          semsafe_scene_last_error(scene_.get()));
  judge_buffer_.publish(scenario_.scene, scenario_.rules, now);
}

void Episode::send(const Eigen::VectorXd& u) noexcept {
  if (scenario_.plant.delay_steps == 0) {
    plant_.set_command(u);
    return;
  }
  // one period late: the previous command goes out now (the first step's at once)
  plant_.set_command(have_delayed_ ? delayed_ : u);
  delayed_ = u;
  have_delayed_ = true;
}

void Episode::record(const Eigen::VectorXd& u) noexcept {
  if (k_ >= total_steps_) return;
  traj_q_.col(k_) = q_;
  traj_qd_.col(k_) = qd_;
  traj_u_.col(k_) = u;
  ::semsafe::judge::FilterReport& f = traj_filter_[static_cast<std::size_t>(k_)];
  f.present = mode_ != FilterMode::kNone;  // the no-filter baseline has nothing to be silent about
  for (std::size_t c = 0; c < kNumBarrierCategories; ++c) f.h_min[c] = diag_.h_min[c];
  f.enforced = {true, true, true, mode_ == FilterMode::kSem};
  f.flagged = c_status_ != SEMSAFE_OK || diag_.outcome == FilterOutcome::kSlack || diag_.outcome == FilterOutcome::kFallback || diag_.plant_lagging;
  f.outcome = static_cast<int>(diag_.outcome);
}

void Episode::run_judge() {
  verdict_->reset();
  const bool moving = !scenario_.moving_objects.empty();
  if (moving) verdict_->set_scene(scenario_.scene, scenario_.rules);
  const int recorded = std::min(k_ + (failed_ ? 1 : 0), total_steps_);
  for (int k = 0; k < recorded; ++k) {
    if (moving) verdict_->set_scene(scenario_.scene_at(k * period_s_), scenario_.rules);  // the ground truth of step k
    verdict_->observe(traj_q_.col(k).data(), traj_qd_.col(k).data(), traj_u_.col(k).data(), k * period_s_,
                      traj_filter_[static_cast<std::size_t>(k)]);
  }
  // the final state, which no filter step saw
  Eigen::VectorXd q(static_cast<Eigen::Index>(n_)), qd(static_cast<Eigen::Index>(n_));
  plant_.get_state(q, qd);
  if (moving) verdict_->set_scene(scenario_.scene_at(recorded * period_s_), scenario_.rules);
  verdict_->observe(q.data(), qd.data(), nullptr, recorded * period_s_, ::semsafe::judge::FilterReport{});
  const ::semsafe::judge::Report& r = verdict_->report();
  JudgeStats& j = st_.judge;
  j = JudgeStats{};
  j.judged = true;
  j.steps = r.steps;
  for (std::size_t c = 0; c < kNumBarrierCategories; ++c) {
    j.violating[c] = r.violating_steps[c];
    j.silent[c] = r.silent_steps[c];
    j.min_value[c] = r.min_value[c];
    const int w = r.worst_constraint[c];
    const std::string name = w >= 0 ? r.constraints[static_cast<std::size_t>(w)].name : std::string();
    const std::size_t len = std::min(name.size(), j.worst[c].size() - 1);
    std::copy_n(name.data(), len, j.worst[c].data());
    j.worst[c][len] = '\0';
  }
}

void Episode::write_judge_trace(std::ostream& out) {
  out << "step,t_s,outcome,filter_C_lim,filter_C_self,filter_C_env,filter_C_sem,judge_C_lim,judge_C_self,judge_C_env,judge_C_sem,"
         "worst_constraint,worst_value\n";
  const int recorded = std::min(k_ + (failed_ ? 1 : 0), total_steps_);
  const std::vector<::semsafe::judge::ConstraintStats>& names = verdict_->report().constraints;
  char buf[64];
  const auto num = [&](double v) -> const char* {
    if (!std::isfinite(v) || v >= 1e9) return "";
    std::snprintf(buf, sizeof buf, "%.6g", v);
    return buf;
  };
  const bool moving = !scenario_.moving_objects.empty();
  for (int k = 0; k < recorded; ++k) {
    if (moving) verdict_->set_scene(scenario_.scene_at(k * period_s_), scenario_.rules);
    const std::array<double, kNumBarrierCategories> jv =
        verdict_->evaluate(traj_q_.col(k).data(), traj_qd_.col(k).data(), traj_u_.col(k).data(), k * period_s_);
    const ::semsafe::judge::FilterReport& f = traj_filter_[static_cast<std::size_t>(k)];
    static const char* const kOutcome[] = {"nominal", "modified", "slack", "fallback"};
    const bool rejected = f.flagged && f.outcome != static_cast<int>(FilterOutcome::kSlack) && f.outcome != static_cast<int>(FilterOutcome::kFallback);
    out << k << ',' << k * period_s_ << ',' << (rejected ? "invalid" : f.outcome >= 0 && f.outcome < 4 ? kOutcome[f.outcome] : "?");
    for (std::size_t c = 0; c < kNumBarrierCategories; ++c) out << ',' << num(f.h_min[c]);
    for (std::size_t c = 0; c < kNumBarrierCategories; ++c) out << ',' << num(jv[c]);
    const std::vector<double>& v = verdict_->values();
    std::size_t w = v.size();
    for (std::size_t i = 0; i < v.size() && i < names.size(); ++i)
      if (names[i].category > 0 && (w == v.size() || v[i] < v[w])) w = i;
    if (w < v.size()) out << ",\"" << names[w].name << "\"," << num(v[w]) << '\n';  // quoted: names hold commas
    else out << ",,\n";
  }
}

EpisodeStats Episode::stats() const {
  EpisodeStats s = st_;
  s.final_distance_m = 0.0;
  bool all = s.active_arms > 0;
  for (int a = 0; a < 2; ++a) {
    const auto& w = scenario_.waypoints[static_cast<std::size_t>(a)];
    if (w.empty()) continue;
    const double d = (tcp_position(a) - w.back().position).norm();
    s.final_distance_m = std::max(s.final_distance_m, d);
    all = all && d < kGoalTolerance;
  }
  s.task_completed = all;
  return s;
}

EpisodeStats run_episode(const CellFile& cell, const Scenario& scenario, FilterLevel level, FilterMode mode) {
  Episode e(cell, scenario, level, mode);
  while (!e.done()) e.step();
  e.run_judge();
  return e.stats();
}

}  // namespace semsafe::conformance
