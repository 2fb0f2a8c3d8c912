// Implementation of the C ABI declared in semsafe.h.
//
// Rules kept here: every entry point catches everything (no C++ exception crosses the ABI);
// set-up functions may allocate; the [rt] functions (step, simulator calls, getters) only touch
// storage sized at creation, and format their error messages with snprintf into fixed buffers.
#include "semsafe/version.hpp"

// The project version as CMake configured it; the header's macros must agree (checked below).
namespace {
constexpr unsigned kProjectVersionNumber = SEMSAFE_VERSION_NUMBER;
constexpr const char* kProjectVersionString = SEMSAFE_VERSION_STRING;
}  // namespace
#undef SEMSAFE_VERSION_MAJOR
#undef SEMSAFE_VERSION_MINOR
#undef SEMSAFE_VERSION_PATCH
#undef SEMSAFE_VERSION_NUMBER
#undef SEMSAFE_VERSION_STRING

#include "semsafe.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <exception>
#include <limits>
#include <new>
#include <optional>
#include <string>
#include <type_traits>
#include <vector>

#include "semsafe/dynamics.hpp"
#include "semsafe/error.hpp"
#include "semsafe/filter.hpp"
#include "semsafe/rules.hpp"
#include "semsafe/scene.hpp"
#include "semsafe/scene_buffer.hpp"
#include "semsafe/geometry.hpp"
#include "semsafe/model.hpp"
#include "semsafe/sim.hpp"

static_assert(kProjectVersionNumber == SEMSAFE_VERSION_NUMBER,
              "capi/semsafe.h SEMSAFE_VERSION_* macros differ from the CMake project version");

namespace {

constexpr std::size_t kErrorCapacity = 512;

// Oldest known layouts (struct_size values accepted). These are the sizes of the first released
// layouts and never change; a later version appends fields and reads them only when
// struct_size says they are present.
constexpr uint32_t kUrdfOptionsV1 = sizeof(semsafe_urdf_options_t);
constexpr uint32_t kFilterSettingsV1 = offsetof(semsafe_filter_settings_t, speed_blend_per_m);
constexpr uint32_t kEnvironmentV1 = sizeof(semsafe_environment_t);
constexpr uint32_t kNominalV1 = sizeof(semsafe_nominal_t);
constexpr uint32_t kDiagnosticsV1 = offsetof(semsafe_diagnostics_t, scene_attached);
constexpr uint32_t kSceneSettingsV1 = sizeof(semsafe_scene_settings_t);
constexpr uint32_t kSceneDescV1 = offsetof(semsafe_scene_desc_t, safety_limits);
constexpr uint32_t kSafetyLimitsV1 = sizeof(semsafe_safety_limits_t);
constexpr uint32_t kStalePolicyV1 = sizeof(semsafe_stale_policy_t);
static_assert(kFilterSettingsV1 == 256, "the first released semsafe_filter_settings_t layout is 256 bytes");
static_assert(kDiagnosticsV1 == 112, "the first released semsafe_diagnostics_t layout is 112 bytes");

// True when a caller's struct of `size` bytes contains member `m` (appended fields).
#define SEMSAFE_HAS_FIELD(type, size, m) ((size) >= offsetof(type, m) + sizeof(((type*)nullptr)->m))
constexpr uint32_t kSimSettingsV1 = sizeof(semsafe_sim_settings_t);

void vformat(char* buf, std::size_t cap, const char* fmt, va_list ap) noexcept {
  if (buf == nullptr || cap == 0) return;
  const int r = std::vsnprintf(buf, cap, fmt, ap);
  if (r < 0) buf[0] = '\0';
}

void format(char* buf, std::size_t cap, const char* fmt, ...) noexcept __attribute__((format(printf, 3, 4)));
void format(char* buf, std::size_t cap, const char* fmt, ...) noexcept {
  va_list ap;
  va_start(ap, fmt);
  vformat(buf, cap, fmt, ap);
  va_end(ap);
}

// Carries a status and message out of a set-up helper (caught in the entry point).
struct CapiError {
  semsafe_status_t status;
  std::string message;
};

semsafe_status_t status_of(semsafe::ErrorCode c) noexcept {
  switch (c) {
    case semsafe::ErrorCode::kInvalidArgument: return SEMSAFE_ERR_INVALID_ARGUMENT;
    case semsafe::ErrorCode::kSizeMismatch: return SEMSAFE_ERR_SIZE_MISMATCH;
    case semsafe::ErrorCode::kNotFinite: return SEMSAFE_ERR_NOT_FINITE;
    case semsafe::ErrorCode::kParse: return SEMSAFE_ERR_PARSE;
    case semsafe::ErrorCode::kIo: return SEMSAFE_ERR_IO;
    case semsafe::ErrorCode::kCapacity: return SEMSAFE_ERR_CAPACITY;
  }
  return SEMSAFE_ERR_INTERNAL;
}

// Runs a set-up body, translating every exception into (status, message). The message goes to
// `buf` (a handle's last-error buffer or a caller buffer); `buf2` receives a copy when non-NULL.
template <class F>
semsafe_status_t guarded(char* buf, std::size_t cap, char* buf2, std::size_t cap2, F&& body) noexcept {
  semsafe_status_t st = SEMSAFE_OK;
  auto put = [&](const char* msg) noexcept {
    format(buf, cap, "%s", msg);
    format(buf2, cap2, "%s", msg);
  };
  try {
    body();
    put("");
    return SEMSAFE_OK;
  } catch (const CapiError& e) {
    st = e.status;
    put(e.message.c_str());
  } catch (const semsafe::Error& e) {
    st = status_of(e.code());
    put(e.what());
  } catch (const std::bad_alloc&) {
    st = SEMSAFE_ERR_OUT_OF_MEMORY;
    put("out of memory");
  } catch (const std::exception& e) {
    st = SEMSAFE_ERR_INTERNAL;
    put(e.what());
  } catch (...) {
    st = SEMSAFE_ERR_INTERNAL;
    put("unknown C++ exception");
  }
  return st;
}

// Decimal text of an integer. (Not std::to_string: its libstdc++ implementation instantiates
// function-local statics with default visibility and STB_GNU_UNIQUE binding, which would be
// exported from libsemsafe.so despite -fvisibility=hidden; tests/capi/check_exports.cmake checks.)
template <class T>
std::string num(T v) {
  char buf[32];
  if constexpr (std::is_signed_v<T>) std::snprintf(buf, sizeof buf, "%lld", static_cast<long long>(v));
  else std::snprintf(buf, sizeof buf, "%llu", static_cast<unsigned long long>(v));
  return buf;
}

[[noreturn]] void fail(semsafe_status_t st, std::string msg) { throw CapiError{st, std::move(msg)}; }

bool finite3(const double* v) { return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]); }

std::string c_str_or(const char* s, const std::string& fallback) { return (s != nullptr && *s != '\0') ? std::string(s) : fallback; }

}  // namespace

// --- handle types ------------------------------------------------------------------------------

struct ModelHandle {
  semsafe::Model model;
};

struct CellHandle {
  semsafe::Cell cell;
};

struct SceneHandle;

struct FilterHandle {
  semsafe::CellFilter filter;
  SceneHandle* scene = nullptr;          // attached scene (one reader per scene)
  std::vector<semsafe::Data> gravity_ws;  // per arm, for semsafe_filter_gravity
  std::size_t n = 0, arms = 0;
  std::size_t max_obstacles = 0, max_moving = 0;
  std::vector<std::size_t> offset, dof;
  std::vector<double> qmin, qmax;
  semsafe::Nominal nom_posture;  // posture given (posture sized n)
  semsafe::Nominal nom_free;     // posture empty (= the first q seen)
  Eigen::VectorXd last_cmd;      // previous safe command (zeros before the first accepted step)
  semsafe_status_t last_status = SEMSAFE_ERR_WRONG_STATE;  // no step yet
  uint64_t steps = 0, rejected = 0;
  char last_error[kErrorCapacity] = {0};

  explicit FilterHandle(semsafe::CellFilter f) : filter(std::move(f)) {
    const semsafe::Cell& c = filter.cell();
    n = static_cast<std::size_t>(filter.dof());
    arms = c.robots.size();
    for (std::size_t a = 0; a < arms; ++a) {
      offset.push_back(static_cast<std::size_t>(filter.arm_offset(static_cast<int>(a))));
      const semsafe::Model& m = c.robots[a].model;
      dof.push_back(static_cast<std::size_t>(m.dof()));
      for (int j = 0; j < m.dof(); ++j) {
        qmin.push_back(m.link(j).limits.position_min);
        qmax.push_back(m.link(j).limits.position_max);
      }
    }
    for (semsafe::Nominal* nm : {&nom_posture, &nom_free}) {
      nm->targets.assign(arms, semsafe::TaskTarget{});
      nm->joint_command = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(n));
    }
    nom_posture.posture = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(n));
    last_cmd = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(n));
    gravity_ws.reserve(arms);
    for (std::size_t a = 0; a < arms; ++a) gravity_ws.emplace_back(c.robots[a].model);
  }
  ~FilterHandle();
  FilterHandle(const FilterHandle&) = delete;
  FilterHandle& operator=(const FilterHandle&) = delete;

  // Rejects a step: previous safe command out, message, counters. [rt]
  semsafe_status_t reject(semsafe_status_t st, double* cmd, std::size_t n_out, const char* fmt, ...) noexcept
      __attribute__((format(printf, 5, 6))) {
    if (cmd != nullptr && n_out == n)
      for (std::size_t i = 0; i < n; ++i) cmd[i] = last_cmd[static_cast<Eigen::Index>(i)];
    va_list ap;
    va_start(ap, fmt);
    char tmp[kErrorCapacity - 32];
    vformat(tmp, sizeof tmp, fmt, ap);
    va_end(ap);
    format(last_error, sizeof last_error, "semsafe_filter_step: %s", tmp);
    last_status = st;
    ++rejected;
    return st;
  }
};

struct SimHandle {
  semsafe::sim::CellSimulator sim;
  std::size_t n = 0;
  std::vector<std::size_t> offset, dof;
  std::vector<double> qmin, qmax;
  char last_error[kErrorCapacity] = {0};

  explicit SimHandle(semsafe::sim::CellSimulator s) : sim(std::move(s)) {
    for (int a = 0; a < sim.arm_count(); ++a) {
      offset.push_back(n);
      dof.push_back(static_cast<std::size_t>(sim.dof(a)));
      n += static_cast<std::size_t>(sim.dof(a));
      const semsafe::Model& m = sim.model(a);
      for (int j = 0; j < m.dof(); ++j) {
        qmin.push_back(m.link(j).limits.position_min);
        qmax.push_back(m.link(j).limits.position_max);
      }
    }
  }
  semsafe_status_t error(semsafe_status_t st, const char* fmt, ...) noexcept __attribute__((format(printf, 3, 4))) {
    va_list ap;
    va_start(ap, fmt);
    vformat(last_error, sizeof last_error, fmt, ap);
    va_end(ap);
    return st;
  }
  semsafe_status_t ok() noexcept {
    last_error[0] = '\0';
    return SEMSAFE_OK;
  }
};

// A scene buffer for one cell: the writer side's parse/merge context and the hand-over buffer.
struct SceneHandle {
  semsafe::semantics::SceneBuffer buffer;
  semsafe::semantics::SceneLimits limits;   // max_objects, the cell's arm names
  semsafe::semantics::RuleContext context;  // arm and link names for rule subjects
  bool builtin = true;
  FilterHandle* attached = nullptr;         // the one reader
  std::vector<std::string> rule_names;      // active merged rules of the last publication
  char last_error[kErrorCapacity] = {0};

  SceneHandle(const semsafe::Cell& cell, const semsafe::semantics::SceneCapacity& cap, double max_age_s, bool use_builtin)
      : buffer(cap, max_age_s),
        limits(semsafe::semantics::SceneLimits::for_cell(cell, cap.max_objects)),
        context(semsafe::semantics::RuleContext::for_cell(cell)),
        builtin(use_builtin) {}
  ~SceneHandle() {
    if (attached != nullptr) {
      attached->filter.attach_scene(nullptr);
      attached->scene = nullptr;
    }
  }
};

FilterHandle::~FilterHandle() {
  if (scene != nullptr) scene->attached = nullptr;
}

// The opaque C handle types are only declared in this translation unit (never defined), so that
// their debug information, which abidw reads for the ABI check, stays opaque; the objects behind
// them are the *Handle types above, reached through these casts.
#define SEMSAFE_HANDLE_CASTS(c_type, cpp_type)                                                    \
  [[maybe_unused]] inline cpp_type* H(c_type* p) noexcept { return reinterpret_cast<cpp_type*>(p); } \
  [[maybe_unused]] inline const cpp_type* H(const c_type* p) noexcept { return reinterpret_cast<const cpp_type*>(p); } \
  [[maybe_unused]] inline c_type* C(cpp_type* p) noexcept { return reinterpret_cast<c_type*>(p); }
SEMSAFE_HANDLE_CASTS(semsafe_model_t, ModelHandle)
SEMSAFE_HANDLE_CASTS(semsafe_cell_t, CellHandle)
SEMSAFE_HANDLE_CASTS(semsafe_filter_t, FilterHandle)
SEMSAFE_HANDLE_CASTS(semsafe_sim_t, SimHandle)
SEMSAFE_HANDLE_CASTS(semsafe_scene_t, SceneHandle)
#undef SEMSAFE_HANDLE_CASTS

namespace {

semsafe::FilterSettings convert(const semsafe_filter_settings_t& in) {
  if (in.struct_size < kFilterSettingsV1)
    fail(SEMSAFE_ERR_INVALID_ARGUMENT, "settings.struct_size " + num(in.struct_size) +
                                           " is smaller than the oldest layout (" + num(kFilterSettingsV1) +
                                           "); fill it with semsafe_filter_settings_default()");
  const double reals[] = {in.period_s, in.margin_self_m, in.margin_env_m, in.soft_rho, in.soft_activation,
                          in.w_translation, in.w_rotation, in.w_joint, in.regularization, in.kp_task,
                          in.kd_task, in.kp_vel_task, in.kp_joint, in.kd_joint, in.max_task_speed};
  const char* names[] = {"period_s", "margin_self_m", "margin_env_m", "soft_rho", "soft_activation",
                         "w_translation", "w_rotation", "w_joint", "regularization", "kp_task",
                         "kd_task", "kp_vel_task", "kp_joint", "kd_joint", "max_task_speed"};
  for (std::size_t i = 0; i < sizeof reals / sizeof reals[0]; ++i) {
    if (!std::isfinite(reals[i])) fail(SEMSAFE_ERR_NOT_FINITE, std::string("settings.") + names[i] + " is not finite");
    if (reals[i] < 0.0) fail(SEMSAFE_ERR_INVALID_ARGUMENT, std::string("settings.") + names[i] + " is negative");
  }
  if (in.period_s <= 0.0) fail(SEMSAFE_ERR_INVALID_ARGUMENT, "settings.period_s must be > 0");
  if (in.soft_rho <= 0.0) fail(SEMSAFE_ERR_INVALID_ARGUMENT, "settings.soft_rho must be > 0");
  if (in.max_task_speed <= 0.0) fail(SEMSAFE_ERR_INVALID_ARGUMENT, "settings.max_task_speed must be > 0");
  if (in.max_rows <= 0) fail(SEMSAFE_ERR_INVALID_ARGUMENT, "settings.max_rows must be > 0");
  if (in.qp_max_iterations <= 0) fail(SEMSAFE_ERR_INVALID_ARGUMENT, "settings.qp_max_iterations must be > 0");
  if (in.max_obstacles < 0 || in.max_moving_obstacles < 0)
    fail(SEMSAFE_ERR_INVALID_ARGUMENT, "settings.max_obstacles / max_moving_obstacles must be >= 0");
  if (in.within_arm_min_separation < 1)
    fail(SEMSAFE_ERR_INVALID_ARGUMENT, "settings.within_arm_min_separation must be >= 1");
  semsafe::FilterSettings s;
  s.period_s = in.period_s;
  s.margin_self_m = in.margin_self_m;
  s.margin_env_m = in.margin_env_m;
  s.within_arm_min_separation = in.within_arm_min_separation;
  for (int c = 0; c < SEMSAFE_CATEGORY_COUNT; ++c) {
    const semsafe_class_k_t& k = in.class_k[c];
    if (!std::isfinite(k.gamma) || !std::isfinite(k.gamma1) || !std::isfinite(k.gamma2))
      fail(SEMSAFE_ERR_NOT_FINITE, "settings.class_k[" + num(c) + "] is not finite");
    if (k.gamma < 0 || k.gamma1 < 0 || k.gamma2 < 0)
      fail(SEMSAFE_ERR_INVALID_ARGUMENT, "settings.class_k[" + num(c) + "] has a negative gain");
    s.class_k[static_cast<std::size_t>(c)] = semsafe::ClassK{k.gamma, k.gamma1, k.gamma2};
  }
  s.soft_rho = in.soft_rho;
  s.soft_activation = in.soft_activation;
  s.w_translation = in.w_translation;
  s.w_rotation = in.w_rotation;
  s.w_joint = in.w_joint;
  s.regularization = in.regularization;
  s.kp_task = in.kp_task;
  s.kd_task = in.kd_task;
  s.kp_vel_task = in.kp_vel_task;
  s.kp_joint = in.kp_joint;
  s.kd_joint = in.kd_joint;
  s.max_task_speed = in.max_task_speed;
  s.max_rows = in.max_rows;
  s.qp_max_iterations = in.qp_max_iterations;
  s.sampled_data_correction = in.sampled_data_correction != 0;
  const uint32_t size = in.struct_size;
  if (SEMSAFE_HAS_FIELD(semsafe_filter_settings_t, size, speed_blend_per_m)) {
    if (!std::isfinite(in.speed_blend_per_m)) fail(SEMSAFE_ERR_NOT_FINITE, "settings.speed_blend_per_m is not finite");
    if (in.speed_blend_per_m < 0) fail(SEMSAFE_ERR_INVALID_ARGUMENT, "settings.speed_blend_per_m is negative");
    s.speed_blend_per_m = in.speed_blend_per_m;
  }
  if (SEMSAFE_HAS_FIELD(semsafe_filter_settings_t, size, semantic_robustness_m)) {
    if (!std::isfinite(in.semantic_robustness_m)) fail(SEMSAFE_ERR_NOT_FINITE, "settings.semantic_robustness_m is not finite");
    if (in.semantic_robustness_m < 0) fail(SEMSAFE_ERR_INVALID_ARGUMENT, "settings.semantic_robustness_m is negative");
    s.semantic_robustness_m = in.semantic_robustness_m;
  }
  if (SEMSAFE_HAS_FIELD(semsafe_filter_settings_t, size, max_semantic_rows)) {
    if (in.max_semantic_rows < 0) fail(SEMSAFE_ERR_INVALID_ARGUMENT, "settings.max_semantic_rows must be >= 0");
    s.max_semantic_rows = in.max_semantic_rows;
  }
  if (SEMSAFE_HAS_FIELD(semsafe_filter_settings_t, size, semantic_speed_robustness)) {
    if (!std::isfinite(in.semantic_speed_robustness)) fail(SEMSAFE_ERR_NOT_FINITE, "settings.semantic_speed_robustness is not finite");
    if (!(in.semantic_speed_robustness >= 0 && in.semantic_speed_robustness <= 0.5))
      fail(SEMSAFE_ERR_INVALID_ARGUMENT, "settings.semantic_speed_robustness must be in [0, 0.5]");
    s.semantic_speed_robustness = in.semantic_speed_robustness;
  }
  return s;
}

// The C view of C++ settings plus the handle's capacities (all fields of this header's layout).
semsafe_filter_settings_t to_c(const semsafe::FilterSettings& s, std::size_t max_obstacles, std::size_t max_moving) noexcept {
  semsafe_filter_settings_t out{};
  out.struct_size = sizeof(semsafe_filter_settings_t);
  out.period_s = s.period_s;
  out.margin_self_m = s.margin_self_m;
  out.margin_env_m = s.margin_env_m;
  out.within_arm_min_separation = s.within_arm_min_separation;
  for (int c = 0; c < SEMSAFE_CATEGORY_COUNT; ++c) {
    const semsafe::ClassK& k = s.class_k[static_cast<std::size_t>(c)];
    out.class_k[c] = semsafe_class_k_t{k.gamma, k.gamma1, k.gamma2};
  }
  out.soft_rho = s.soft_rho;
  out.soft_activation = s.soft_activation;
  out.w_translation = s.w_translation;
  out.w_rotation = s.w_rotation;
  out.w_joint = s.w_joint;
  out.regularization = s.regularization;
  out.kp_task = s.kp_task;
  out.kd_task = s.kd_task;
  out.kp_vel_task = s.kp_vel_task;
  out.kp_joint = s.kp_joint;
  out.kd_joint = s.kd_joint;
  out.max_task_speed = s.max_task_speed;
  out.qp_max_iterations = s.qp_max_iterations;
  out.sampled_data_correction = s.sampled_data_correction ? 1 : 0;
  out.max_rows = s.max_rows;
  out.max_obstacles = static_cast<int32_t>(max_obstacles);
  out.max_moving_obstacles = static_cast<int32_t>(max_moving);
  out.speed_blend_per_m = s.speed_blend_per_m;
  out.semantic_robustness_m = s.semantic_robustness_m;
  out.max_semantic_rows = s.max_semantic_rows;
  out.semantic_speed_robustness = s.semantic_speed_robustness;
  return out;
}

semsafe::Environment convert(const semsafe_environment_t& in, std::size_t max_obstacles, std::size_t max_moving) {
  if (in.struct_size < kEnvironmentV1)
    fail(SEMSAFE_ERR_INVALID_ARGUMENT, "environment.struct_size " + num(in.struct_size) +
                                           " is smaller than the oldest layout (" + num(kEnvironmentV1) +
                                           "); fill it with semsafe_environment_default()");
  semsafe::Environment env;
  env.table = in.table != 0;
  env.workspace_enabled = in.workspace_enabled != 0;
  if (!finite3(in.workspace_min) || !finite3(in.workspace_max))
    fail(SEMSAFE_ERR_NOT_FINITE, "environment.workspace_min/max is not finite");
  for (int i = 0; i < 3; ++i)
    if (in.workspace_min[i] >= in.workspace_max[i])
      fail(SEMSAFE_ERR_INVALID_ARGUMENT, "environment.workspace_min[" + num(i) + "] >= workspace_max");
  env.workspace_min = semsafe::Vec3(in.workspace_min[0], in.workspace_min[1], in.workspace_min[2]);
  env.workspace_max = semsafe::Vec3(in.workspace_max[0], in.workspace_max[1], in.workspace_max[2]);
  if (in.obstacle_count > max_obstacles)
    fail(SEMSAFE_ERR_CAPACITY, num(in.obstacle_count) + " obstacles exceed settings.max_obstacles = " +
                                   num(max_obstacles));
  if (in.moving_count > max_moving)
    fail(SEMSAFE_ERR_CAPACITY, num(in.moving_count) + " moving spheres exceed settings.max_moving_obstacles = " +
                                   num(max_moving));
  if (in.obstacle_count > 0 && in.obstacles == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "environment.obstacles is NULL");
  if (in.moving_count > 0 && in.moving == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "environment.moving is NULL");
  for (std::size_t i = 0; i < in.obstacle_count; ++i) {
    const semsafe_obstacle_t& o = in.obstacles[i];
    const std::string name = c_str_or(o.name, "obstacle" + num(i));
    const std::string where = "environment.obstacles[" + num(i) + "] ('" + name + "')";
    if (o.vertices == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, where + ".vertices is NULL");
    if (o.vertex_count < 4) fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + " needs at least 4 vertices");
    std::vector<semsafe::Vec3> pts(o.vertex_count);
    for (std::size_t v = 0; v < o.vertex_count; ++v) {
      if (!finite3(o.vertices + 3 * v)) fail(SEMSAFE_ERR_NOT_FINITE, where + " vertex " + num(v) + " is not finite");
      pts[v] = semsafe::Vec3(o.vertices[3 * v], o.vertices[3 * v + 1], o.vertices[3 * v + 2]);
    }
    try {
      env.obstacles.push_back(semsafe::geometry::ConvexPolytope::from_vertices(pts));
    } catch (const semsafe::Error& e) {
      fail(status_of(e.code()), where + ": " + e.what());
    }
    env.obstacle_names.push_back(name);
  }
  for (std::size_t i = 0; i < in.moving_count; ++i) {
    const semsafe_moving_sphere_t& m = in.moving[i];
    const std::string name = c_str_or(m.name, "moving" + num(i));
    const std::string where = "environment.moving[" + num(i) + "] ('" + name + "')";
    if (!finite3(m.center) || !finite3(m.velocity) || !std::isfinite(m.radius)) fail(SEMSAFE_ERR_NOT_FINITE, where + " is not finite");
    if (m.radius <= 0.0) fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".radius must be > 0");
    semsafe::MovingObstacle mo;
    mo.sphere.center = semsafe::Vec3(m.center[0], m.center[1], m.center[2]);
    mo.sphere.radius = m.radius;
    mo.velocity = semsafe::Vec3(m.velocity[0], m.velocity[1], m.velocity[2]);
    mo.name = name;
    env.moving.push_back(std::move(mo));
  }
  return env;
}

semsafe::UrdfOptions convert(const semsafe_urdf_options_t* in) {
  semsafe::UrdfOptions o;
  if (in == nullptr) return o;
  if (in->struct_size < kUrdfOptionsV1)
    fail(SEMSAFE_ERR_INVALID_ARGUMENT, "urdf options.struct_size " + num(in->struct_size) +
                                           " is smaller than the oldest layout (" + num(kUrdfOptionsV1) + ")");
  if (!std::isfinite(in->acceleration_limit) || !std::isfinite(in->armature))
    fail(SEMSAFE_ERR_NOT_FINITE, "urdf options: acceleration_limit/armature is not finite");
  if (in->acceleration_limit <= 0.0) fail(SEMSAFE_ERR_INVALID_ARGUMENT, "urdf options: acceleration_limit must be > 0");
  if (in->armature < 0.0) fail(SEMSAFE_ERR_INVALID_ARGUMENT, "urdf options: armature must be >= 0");
  o.acceleration_limit = in->acceleration_limit;
  o.armature = in->armature;
  if (in->base_link != nullptr) o.base_link = in->base_link;
  return o;
}

template <class F>
semsafe_status_t load_model(semsafe_model_t** out, char* err, std::size_t err_len, F&& make) noexcept {
  if (out != nullptr) *out = nullptr;
  return guarded(err, err_len, nullptr, 0, [&] {
    if (out == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "out is NULL");
    *out = C(new ModelHandle{make()});
  });
}

bool rotation_ok(const Eigen::Matrix3d& R) {
  return ((R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() <= 1e-6) &&
         std::abs(R.determinant() - 1.0) <= 1e-6;
}

}  // namespace

extern "C" {

// --- version, status ---------------------------------------------------------------------------

uint32_t semsafe_version(void) { return kProjectVersionNumber; }
const char* semsafe_version_string(void) { return kProjectVersionString; }
uint32_t semsafe_abi_version(void) { return SEMSAFE_ABI_VERSION; }
uint32_t semsafe_capabilities(void) {
  return SEMSAFE_CAP_VELOCITY_FILTER | SEMSAFE_CAP_TORQUE_FILTER | SEMSAFE_CAP_URDF | SEMSAFE_CAP_SIMULATOR | SEMSAFE_CAP_SCENE;
}

const char* semsafe_status_string(semsafe_status_t status) {
  switch (status) {
    case SEMSAFE_OK: return "SEMSAFE_OK: success";
    case SEMSAFE_ERR_NULL_ARGUMENT: return "SEMSAFE_ERR_NULL_ARGUMENT: a required pointer was NULL";
    case SEMSAFE_ERR_INVALID_ARGUMENT: return "SEMSAFE_ERR_INVALID_ARGUMENT: an argument is out of its valid range";
    case SEMSAFE_ERR_SIZE_MISMATCH: return "SEMSAFE_ERR_SIZE_MISMATCH: an array has the wrong length";
    case SEMSAFE_ERR_NOT_FINITE: return "SEMSAFE_ERR_NOT_FINITE: an input contains NaN or Inf";
    case SEMSAFE_ERR_PARSE: return "SEMSAFE_ERR_PARSE: a file or string could not be parsed or validated";
    case SEMSAFE_ERR_IO: return "SEMSAFE_ERR_IO: a file could not be read or written";
    case SEMSAFE_ERR_CAPACITY: return "SEMSAFE_ERR_CAPACITY: a capacity declared at set-up was exceeded";
    case SEMSAFE_ERR_INTERNAL: return "SEMSAFE_ERR_INTERNAL: internal error (please report)";
    case SEMSAFE_ERR_OUT_OF_MEMORY: return "SEMSAFE_ERR_OUT_OF_MEMORY: memory allocation failed";
    case SEMSAFE_ERR_WRONG_STATE: return "SEMSAFE_ERR_WRONG_STATE: the call is not valid in the object's current state";
    case SEMSAFE_STATUS_FORCE_INT32: break;
  }
  return "SEMSAFE_ERR_UNKNOWN: unknown status code";
}

const char* semsafe_category_name(semsafe_category_t category) {
  switch (category) {
    case SEMSAFE_CATEGORY_LIMIT: return "C_lim";
    case SEMSAFE_CATEGORY_SELF: return "C_self";
    case SEMSAFE_CATEGORY_ENVIRONMENT: return "C_env";
    case SEMSAFE_CATEGORY_SEMANTIC: return "C_sem";
    case SEMSAFE_CATEGORY_FORCE_INT32: break;
  }
  return "unknown";
}

// --- models --------------------------------------------------------------------------------------

void semsafe_urdf_options_default(semsafe_urdf_options_t* o) {
  if (o == nullptr) return;
  const semsafe::UrdfOptions d;
  *o = semsafe_urdf_options_t{};
  o->struct_size = sizeof(semsafe_urdf_options_t);
  o->acceleration_limit = d.acceleration_limit;
  o->armature = d.armature;
  o->base_link = nullptr;
}

semsafe_status_t semsafe_model_load_json_file(const char* path, semsafe_model_t** out, char* err, size_t err_len) {
  return load_model(out, err, err_len, [&] {
    if (path == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "path is NULL");
    return semsafe::Model::from_json_file(path);
  });
}

semsafe_status_t semsafe_model_load_urdf_file(const char* path, const semsafe_urdf_options_t* options,
                                              semsafe_model_t** out, char* err, size_t err_len) {
  return load_model(out, err, err_len, [&] {
    if (path == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "path is NULL");
    const semsafe::UrdfOptions o = convert(options);
    // URDF parsing of a missing file would otherwise read as a parse error: say it is I/O.
    if (std::FILE* fp = std::fopen(path, "rb")) std::fclose(fp);
    else fail(SEMSAFE_ERR_IO, std::string("cannot open '") + path + "'");
    return semsafe::Model::from_urdf_file(path, o);
  });
}

semsafe_status_t semsafe_model_load_urdf_string(const char* xml, const semsafe_urdf_options_t* options,
                                                semsafe_model_t** out, char* err, size_t err_len) {
  return load_model(out, err, err_len, [&] {
    if (xml == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "xml is NULL");
    const semsafe::UrdfOptions o = convert(options);
    return semsafe::Model::from_urdf_string(xml, o);
  });
}

void semsafe_model_destroy(semsafe_model_t* model) { delete H(model); }

semsafe_status_t semsafe_model_dof(const semsafe_model_t* model_, size_t* dof) {
  auto* model = H(model_);
  if (model == nullptr || dof == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  *dof = static_cast<size_t>(model->model.dof());
  return SEMSAFE_OK;
}

const char* semsafe_model_name(const semsafe_model_t* model) { return model == nullptr ? "" : H(model)->model.name().c_str(); }

// --- cells ---------------------------------------------------------------------------------------

semsafe_status_t semsafe_cell_load_file(const char* path, semsafe_cell_t** out, char* err, size_t err_len) {
  if (out != nullptr) *out = nullptr;
  return guarded(err, err_len, nullptr, 0, [&] {
    if (path == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "path is NULL");
    if (out == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "out is NULL");
    *out = C(new CellHandle{semsafe::Cell::from_json_file(path)});
  });
}

semsafe_status_t semsafe_cell_from_model(const semsafe_model_t* model_, double table_height, semsafe_cell_t** out,
                                         char* err, size_t err_len) {
  auto* model = H(model_);
  if (out != nullptr) *out = nullptr;
  return guarded(err, err_len, nullptr, 0, [&] {
    if (model == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "model is NULL");
    if (out == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "out is NULL");
    if (!std::isfinite(table_height)) fail(SEMSAFE_ERR_NOT_FINITE, "table_height is not finite");
    semsafe::Cell c;
    c.name = model->model.name();
    c.table_height = table_height;
    c.robots.push_back(semsafe::CellRobot{model->model.name(), "single", model->model, ""});
    *out = C(new CellHandle{std::move(c)});
  });
}

void semsafe_cell_destroy(semsafe_cell_t* cell) { delete H(cell); }

semsafe_status_t semsafe_cell_dof(const semsafe_cell_t* cell_, size_t* dof) {
  auto* cell = H(cell_);
  if (cell == nullptr || dof == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  *dof = static_cast<size_t>(cell->cell.total_dof());
  return SEMSAFE_OK;
}

semsafe_status_t semsafe_cell_arm_count(const semsafe_cell_t* cell_, size_t* arms) {
  auto* cell = H(cell_);
  if (cell == nullptr || arms == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  *arms = cell->cell.robots.size();
  return SEMSAFE_OK;
}

semsafe_status_t semsafe_cell_arm_info(const semsafe_cell_t* cell_, size_t arm, size_t* dof, size_t* offset) {
  auto* cell = H(cell_);
  if (cell == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  if (arm >= cell->cell.robots.size()) return SEMSAFE_ERR_INVALID_ARGUMENT;
  size_t o = 0;
  for (size_t a = 0; a < arm; ++a) o += static_cast<size_t>(cell->cell.robots[a].model.dof());
  if (dof != nullptr) *dof = static_cast<size_t>(cell->cell.robots[arm].model.dof());
  if (offset != nullptr) *offset = o;
  return SEMSAFE_OK;
}

const char* semsafe_cell_arm_name(const semsafe_cell_t* cell_, size_t arm) {
  auto* cell = H(cell_);
  if (cell == nullptr || arm >= cell->cell.robots.size()) return nullptr;
  return cell->cell.robots[arm].name.c_str();
}

semsafe_status_t semsafe_cell_joint_limits(const semsafe_cell_t* cell_, double* position_min, double* position_max,
                                           double* velocity_max, double* torque_max, size_t n) {
  auto* cell = H(cell_);
  if (cell == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  if (n != static_cast<size_t>(cell->cell.total_dof())) return SEMSAFE_ERR_SIZE_MISMATCH;
  size_t i = 0;
  for (const semsafe::CellRobot& r : cell->cell.robots)
    for (int j = 0; j < r.model.dof(); ++j, ++i) {
      const semsafe::JointLimits& l = r.model.link(j).limits;
      if (position_min != nullptr) position_min[i] = l.position_min;
      if (position_max != nullptr) position_max[i] = l.position_max;
      if (velocity_max != nullptr) velocity_max[i] = l.velocity_max;
      if (torque_max != nullptr) torque_max[i] = l.torque_max;
    }
  return SEMSAFE_OK;
}

// --- filters -------------------------------------------------------------------------------------

void semsafe_filter_settings_default(semsafe_filter_settings_t* out) {
  if (out == nullptr) return;
  *out = to_c(semsafe::FilterSettings{}, 32, 16);
}

void semsafe_environment_default(semsafe_environment_t* env) {
  if (env == nullptr) return;
  const semsafe::Environment d;
  *env = semsafe_environment_t{};
  env->struct_size = sizeof(semsafe_environment_t);
  env->table = d.table ? 1 : 0;
  env->workspace_enabled = d.workspace_enabled ? 1 : 0;
  for (int i = 0; i < 3; ++i) {
    env->workspace_min[i] = d.workspace_min[i];
    env->workspace_max[i] = d.workspace_max[i];
  }
}

semsafe_status_t semsafe_filter_create(const semsafe_cell_t* cell_, semsafe_filter_level_t level,
                                       const semsafe_filter_settings_t* settings, const semsafe_environment_t* env,
                                       semsafe_filter_t** out, char* err, size_t err_len) {
  auto* cell = H(cell_);
  if (out != nullptr) *out = nullptr;
  return guarded(err, err_len, nullptr, 0, [&] {
    if (cell == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "cell is NULL");
    if (out == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "out is NULL");
    if (level != SEMSAFE_LEVEL_VELOCITY && level != SEMSAFE_LEVEL_TORQUE)
      fail(SEMSAFE_ERR_INVALID_ARGUMENT, "level " + num(static_cast<int>(level)) + " is not a semsafe_filter_level_t");
    semsafe_filter_settings_t cs;
    semsafe_filter_settings_default(&cs);
    const semsafe_filter_settings_t& sin = settings != nullptr ? *settings : cs;
    semsafe::FilterSettings s = convert(sin);
    semsafe_environment_t ce;
    semsafe_environment_default(&ce);
    const std::size_t max_obs = static_cast<std::size_t>(sin.max_obstacles);
    const std::size_t max_mov = static_cast<std::size_t>(sin.max_moving_obstacles);
    semsafe::Environment e = convert(env != nullptr ? *env : ce, max_obs, max_mov);
    semsafe::CellFilter f(cell->cell,
                          level == SEMSAFE_LEVEL_TORQUE ? semsafe::FilterLevel::kTorque : semsafe::FilterLevel::kVelocity,
                          s, std::move(e));
    auto* h = new FilterHandle(std::move(f));
    h->max_obstacles = max_obs;
    h->max_moving = max_mov;
    *out = C(h);
  });
}

void semsafe_filter_destroy(semsafe_filter_t* filter) { delete H(filter); }

semsafe_status_t semsafe_filter_set_environment(semsafe_filter_t* f_, const semsafe_environment_t* env) {
  auto* f = H(f_);
  if (f == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  return guarded(f->last_error, sizeof f->last_error, nullptr, 0, [&] {
    if (env == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "semsafe_filter_set_environment: env is NULL");
    f->filter.set_environment(convert(*env, f->max_obstacles, f->max_moving));
  });
}

const char* semsafe_filter_last_error(const semsafe_filter_t* f_) {
  auto* f = H(f_);
  return f == nullptr ? "semsafe_filter_last_error: filter is NULL" : f->last_error;
}

semsafe_status_t semsafe_filter_dof(const semsafe_filter_t* f_, size_t* dof) {
  auto* f = H(f_);
  if (f == nullptr || dof == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  *dof = f->n;
  return SEMSAFE_OK;
}

void semsafe_nominal_default(semsafe_nominal_t* nominal) {
  if (nominal == nullptr) return;
  *nominal = semsafe_nominal_t{};
  nominal->struct_size = sizeof(semsafe_nominal_t);
  nominal->source = SEMSAFE_NOMINAL_TASK_TARGETS;
}

void semsafe_task_target_set(semsafe_task_target_t* t, const double* position, const double* rotation_row_major) {
  if (t == nullptr) return;
  *t = semsafe_task_target_t{};
  t->active = 1;
  t->rotation_kind = SEMSAFE_ROTATION_MATRIX;
  for (int i = 0; i < 3; ++i) t->position[i] = position != nullptr ? position[i] : 0.0;
  for (int i = 0; i < 9; ++i) t->rotation[i] = rotation_row_major != nullptr ? rotation_row_major[i] : (i % 4 == 0 ? 1.0 : 0.0);
  t->quaternion[0] = 1.0;
}

semsafe_status_t semsafe_filter_step(semsafe_filter_t* f_, const double* q, const double* qd, size_t n,
                                     const semsafe_nominal_t* nominal, double* command_out, size_t n_out) {
  auto* f = H(f_);
  if (f == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  const size_t dof = f->n;
  if (command_out == nullptr) return f->reject(SEMSAFE_ERR_NULL_ARGUMENT, nullptr, 0, "command_out is NULL");
  if (n_out != dof)
    return f->reject(SEMSAFE_ERR_SIZE_MISMATCH, command_out, n_out, "n_out = %zu, the cell has %zu joints", n_out, dof);
  if (q == nullptr || qd == nullptr || nominal == nullptr)
    return f->reject(SEMSAFE_ERR_NULL_ARGUMENT, command_out, n_out, "%s is NULL",
                     q == nullptr ? "q" : qd == nullptr ? "qd" : "nominal");
  if (nominal->struct_size < kNominalV1)
    return f->reject(SEMSAFE_ERR_INVALID_ARGUMENT, command_out, n_out,
                     "nominal.struct_size %u is smaller than the oldest layout (%u)", nominal->struct_size, kNominalV1);
  if (n != dof) return f->reject(SEMSAFE_ERR_SIZE_MISMATCH, command_out, n_out, "n = %zu, the cell has %zu joints", n, dof);
  for (size_t i = 0; i < dof; ++i) {
    if (!std::isfinite(q[i])) return f->reject(SEMSAFE_ERR_NOT_FINITE, command_out, n_out, "q[%zu] is not finite", i);
    if (!std::isfinite(qd[i])) return f->reject(SEMSAFE_ERR_NOT_FINITE, command_out, n_out, "qd[%zu] is not finite", i);
    if (q[i] < f->qmin[i] - 1e-6 || q[i] > f->qmax[i] + 1e-6)
      return f->reject(SEMSAFE_ERR_INVALID_ARGUMENT, command_out, n_out, "q[%zu] = %g rad is outside its range [%g, %g]", i,
                       q[i], f->qmin[i], f->qmax[i]);
  }
  const bool has_posture = nominal->posture != nullptr;
  if (has_posture) {
    if (nominal->posture_size != dof)
      return f->reject(SEMSAFE_ERR_SIZE_MISMATCH, command_out, n_out, "nominal.posture_size = %zu, the cell has %zu joints",
                       nominal->posture_size, dof);
    for (size_t i = 0; i < dof; ++i)
      if (!std::isfinite(nominal->posture[i]))
        return f->reject(SEMSAFE_ERR_NOT_FINITE, command_out, n_out, "nominal.posture[%zu] is not finite", i);
  }
  semsafe::Nominal& nom = has_posture ? f->nom_posture : f->nom_free;
  if (nominal->source == SEMSAFE_NOMINAL_JOINT_COMMAND) {
    if (nominal->joint_command == nullptr)
      return f->reject(SEMSAFE_ERR_NULL_ARGUMENT, command_out, n_out, "nominal.joint_command is NULL");
    if (nominal->joint_command_size != dof)
      return f->reject(SEMSAFE_ERR_SIZE_MISMATCH, command_out, n_out, "nominal.joint_command_size = %zu, the cell has %zu joints",
                       nominal->joint_command_size, dof);
    for (size_t i = 0; i < dof; ++i)
      if (!std::isfinite(nominal->joint_command[i]))
        return f->reject(SEMSAFE_ERR_NOT_FINITE, command_out, n_out, "nominal.joint_command[%zu] is not finite", i);
    nom.source = semsafe::Nominal::Source::kJointCommand;
    for (size_t i = 0; i < dof; ++i) nom.joint_command[static_cast<Eigen::Index>(i)] = nominal->joint_command[i];
  } else if (nominal->source == SEMSAFE_NOMINAL_TASK_TARGETS) {
    if (nominal->target_count != 0 && nominal->targets == nullptr)
      return f->reject(SEMSAFE_ERR_NULL_ARGUMENT, command_out, n_out, "nominal.targets is NULL");
    if (nominal->target_count != 0 && nominal->target_count != f->arms)
      return f->reject(SEMSAFE_ERR_SIZE_MISMATCH, command_out, n_out,
                       "nominal.target_count = %zu, the cell has %zu arms (or pass 0 to hold every posture)",
                       nominal->target_count, f->arms);
    for (size_t a = 0; a < nominal->target_count; ++a) {
      const semsafe_task_target_t& t = nominal->targets[a];
      if (t.active == 0) continue;
      if (!finite3(t.position) || !finite3(t.linear_velocity) || !finite3(t.angular_velocity))
        return f->reject(SEMSAFE_ERR_NOT_FINITE, command_out, n_out, "nominal.targets[%zu] position/velocity is not finite", a);
      if (t.rotation_kind == SEMSAFE_ROTATION_MATRIX) {
        for (int i = 0; i < 9; ++i)
          if (!std::isfinite(t.rotation[i]))
            return f->reject(SEMSAFE_ERR_NOT_FINITE, command_out, n_out, "nominal.targets[%zu].rotation is not finite", a);
        const Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> R(t.rotation);
        if (!rotation_ok(R))
          return f->reject(SEMSAFE_ERR_INVALID_ARGUMENT, command_out, n_out,
                           "nominal.targets[%zu].rotation is not a rotation matrix (orthonormal, det +1, row-major)", a);
      } else if (t.rotation_kind == SEMSAFE_ROTATION_QUATERNION) {
        const double* w = t.quaternion;
        if (!std::isfinite(w[0]) || !finite3(w + 1))
          return f->reject(SEMSAFE_ERR_NOT_FINITE, command_out, n_out, "nominal.targets[%zu].quaternion is not finite", a);
        const double norm = std::sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2] + w[3] * w[3]);
        if (!(norm > 1e-9))
          return f->reject(SEMSAFE_ERR_INVALID_ARGUMENT, command_out, n_out, "nominal.targets[%zu].quaternion is zero", a);
      } else {
        return f->reject(SEMSAFE_ERR_INVALID_ARGUMENT, command_out, n_out, "nominal.targets[%zu].rotation_kind = %d is unknown", a,
                         t.rotation_kind);
      }
    }
    nom.source = semsafe::Nominal::Source::kTaskTargets;
    for (size_t a = 0; a < f->arms; ++a) {
      semsafe::TaskTarget& dst = nom.targets[a];
      const semsafe_task_target_t* t = a < nominal->target_count ? &nominal->targets[a] : nullptr;
      dst.active = t != nullptr && t->active != 0;
      if (!dst.active) continue;
      dst.position = semsafe::Vec3(t->position[0], t->position[1], t->position[2]);
      dst.linear_velocity = semsafe::Vec3(t->linear_velocity[0], t->linear_velocity[1], t->linear_velocity[2]);
      dst.angular_velocity = semsafe::Vec3(t->angular_velocity[0], t->angular_velocity[1], t->angular_velocity[2]);
      if (t->rotation_kind == SEMSAFE_ROTATION_MATRIX) {
        dst.rotation = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(t->rotation);
      } else {
        const Eigen::Quaterniond qt(t->quaternion[0], t->quaternion[1], t->quaternion[2], t->quaternion[3]);
        dst.rotation = qt.normalized().toRotationMatrix();
      }
    }
  } else {
    return f->reject(SEMSAFE_ERR_INVALID_ARGUMENT, command_out, n_out, "nominal.source = %d is not a semsafe_nominal_source_t",
                     nominal->source);
  }
  if (has_posture)
    for (size_t i = 0; i < dof; ++i) nom.posture[static_cast<Eigen::Index>(i)] = nominal->posture[i];

  const auto N = static_cast<Eigen::Index>(dof);
  const Eigen::Map<const Eigen::VectorXd> qm(q, N), qdm(qd, N);
  Eigen::Map<Eigen::VectorXd> cm(command_out, N);
  const semsafe::StepStatus st = f->filter.step(qm, qdm, nom, cm);
  if (st != semsafe::StepStatus::kOk || !cm.allFinite())
    return f->reject(SEMSAFE_ERR_INVALID_ARGUMENT, command_out, n_out, "the filter rejected the input (status %d)",
                     static_cast<int>(st));
  f->last_cmd = cm;
  f->last_status = SEMSAFE_OK;
  f->last_error[0] = '\0';
  ++f->steps;
  return SEMSAFE_OK;
}

semsafe_status_t semsafe_filter_get_diagnostics(const semsafe_filter_t* f_, semsafe_diagnostics_t* out) {
  auto* f = H(f_);
  if (f == nullptr || out == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  if (out->struct_size < kDiagnosticsV1) return SEMSAFE_ERR_INVALID_ARGUMENT;
  const semsafe::Diagnostics& d = f->filter.diagnostics();
  const uint32_t size = out->struct_size;
  semsafe_diagnostics_t full{};
  full.step_status = static_cast<int32_t>(f->last_status);
  const bool accepted = f->last_status == SEMSAFE_OK;
  full.outcome = accepted ? static_cast<int32_t>(d.outcome) : static_cast<int32_t>(SEMSAFE_OUTCOME_FALLBACK);
  for (int c = 0; c < SEMSAFE_CATEGORY_COUNT; ++c)
    full.h_min[c] = f->steps > 0 ? d.h_min[static_cast<std::size_t>(c)] : std::numeric_limits<double>::infinity();
  full.rows = d.rows;
  full.active_rows = d.active_rows;
  full.slack_max = d.slack_max;
  full.slack_sum = d.slack_sum;
  full.qp_status = d.qp_status;
  full.qp_iterations = d.qp_iterations;
  full.compute_time_s = d.compute_time_s;
  full.correction_norm = d.correction_norm;
  full.steps = f->steps;
  full.rejected_steps = f->rejected;
  full.scene_attached = f->scene != nullptr ? 1 : 0;
  full.scene_stale = f->steps > 0 && d.scene_stale ? 1 : 0;
  full.scene_sequence = f->steps > 0 ? d.scene_sequence : 0;
  // age_s reads the reader's current slot: this runs on the filter's (the reader's) thread
  full.scene_age_s = f->scene != nullptr ? f->scene->buffer.age_s() : std::numeric_limits<double>::infinity();
  full.semantic_rows = f->steps > 0 ? d.semantic_rows : 0;
  full.reduced_mode = f->steps > 0 && d.reduced_mode ? 1 : 0;
  full.acceleration_relaxed = f->steps > 0 && d.acceleration_relaxed ? 1 : 0;
  full.semantic_rows_dropped = f->steps > 0 ? d.semantic_rows_dropped : 0;
  // only the fields the caller's layout has are written (an older, shorter struct stays intact)
  std::memcpy(out, &full, std::min<std::size_t>(size, sizeof full));
  out->struct_size = size;
  return SEMSAFE_OK;
}

const char* semsafe_filter_active_row_name(const semsafe_filter_t* f_, size_t k) {
  auto* f = H(f_);
  if (f == nullptr || f->steps == 0) return nullptr;
  const semsafe::Diagnostics& d = f->filter.diagnostics();
  if (k >= static_cast<size_t>(d.active_rows) || k >= d.active.size()) return nullptr;
  return f->filter.row_name(d.active[k]).c_str();
}

const char* semsafe_filter_row_name(const semsafe_filter_t* f_, size_t row) {
  auto* f = H(f_);
  if (f == nullptr || f->steps == 0 || row >= static_cast<size_t>(f->filter.rows().size)) return nullptr;
  return f->filter.row_name(static_cast<int>(row)).c_str();
}

semsafe_status_t semsafe_filter_row_info(const semsafe_filter_t* f_, size_t row, semsafe_category_t* category, double* h) {
  auto* f = H(f_);
  if (f == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  if (f->steps == 0) return SEMSAFE_ERR_WRONG_STATE;
  const semsafe::RowSet& rs = f->filter.rows();
  if (row >= static_cast<size_t>(rs.size)) return SEMSAFE_ERR_INVALID_ARGUMENT;
  if (category != nullptr) *category = static_cast<semsafe_category_t>(rs.category[row]);
  if (h != nullptr) *h = rs.h[static_cast<Eigen::Index>(row)];
  return SEMSAFE_OK;
}

semsafe_status_t semsafe_filter_nominal_command(const semsafe_filter_t* f_, double* out, size_t n) {
  auto* f = H(f_);
  if (f == nullptr || out == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  if (n != f->n) return SEMSAFE_ERR_SIZE_MISMATCH;
  if (f->steps == 0) return SEMSAFE_ERR_WRONG_STATE;
  const Eigen::VectorXd& u = f->filter.nominal_command();
  for (size_t i = 0; i < n; ++i) out[i] = u[static_cast<Eigen::Index>(i)];
  return SEMSAFE_OK;
}

// --- run-time settings, reduced mode, gravity ----------------------------------------------------

semsafe_status_t semsafe_filter_update_settings(semsafe_filter_t* f_, const semsafe_filter_settings_t* settings) {
  auto* f = H(f_);
  if (f == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  return guarded(f->last_error, sizeof f->last_error, nullptr, 0, [&] {
    if (settings == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "semsafe_filter_update_settings: settings is NULL");
    const semsafe::FilterSettings in = convert(*settings);
    semsafe::FilterSettings& cur = f->filter.settings();
    const char* fixed = nullptr;
    if (in.max_rows != cur.max_rows) fixed = "max_rows";
    else if (in.within_arm_min_separation != cur.within_arm_min_separation) fixed = "within_arm_min_separation";
    else if (static_cast<std::size_t>(settings->max_obstacles) != f->max_obstacles) fixed = "max_obstacles";
    else if (static_cast<std::size_t>(settings->max_moving_obstacles) != f->max_moving) fixed = "max_moving_obstacles";
    else if (SEMSAFE_HAS_FIELD(semsafe_filter_settings_t, settings->struct_size, max_semantic_rows) &&
             in.max_semantic_rows != cur.max_semantic_rows)
      fixed = "max_semantic_rows";
    if (fixed != nullptr)
      fail(SEMSAFE_ERR_INVALID_ARGUMENT, std::string("semsafe_filter_update_settings: settings.") + fixed +
                                             " is fixed at creation and cannot change between steps");
    // every tunable; the C++-only fields (reduced_mode, exact drift distance, task force bound) stay
    const bool reduced = cur.reduced_mode;
    const double drift = cur.exact_drift_distance_m, force = cur.task_force_max_N;
    const int sem_rows = cur.max_semantic_rows;
    cur = in;
    cur.reduced_mode = reduced;
    cur.exact_drift_distance_m = drift;
    cur.task_force_max_N = force;
    cur.max_semantic_rows = sem_rows;
  });
}

semsafe_status_t semsafe_filter_get_settings(const semsafe_filter_t* f_, semsafe_filter_settings_t* out) {
  auto* f = H(f_);
  if (f == nullptr || out == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  if (out->struct_size < kFilterSettingsV1) return SEMSAFE_ERR_INVALID_ARGUMENT;
  const uint32_t size = out->struct_size;
  const semsafe_filter_settings_t full = to_c(const_cast<FilterHandle*>(f)->filter.settings(), f->max_obstacles, f->max_moving);
  std::memcpy(out, &full, std::min<std::size_t>(size, sizeof full));
  out->struct_size = size;
  return SEMSAFE_OK;
}

semsafe_status_t semsafe_filter_set_reduced_mode(semsafe_filter_t* f_, int32_t reduced) {
  auto* f = H(f_);
  if (f == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  f->filter.settings().reduced_mode = reduced != 0;
  return SEMSAFE_OK;
}

semsafe_status_t semsafe_filter_gravity(semsafe_filter_t* f_, const double* q, size_t n, double* torque_out, size_t n_out) {
  auto* f = H(f_);
  if (f == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  auto err = [&](semsafe_status_t st, const char* fmt, auto... args) noexcept {
    char tmp[kErrorCapacity - 32];
    std::snprintf(tmp, sizeof tmp, fmt, args...);
    format(f->last_error, sizeof f->last_error, "semsafe_filter_gravity: %s", tmp);
    return st;
  };
  if (q == nullptr || torque_out == nullptr) return err(SEMSAFE_ERR_NULL_ARGUMENT, "%s is NULL", q == nullptr ? "q" : "torque_out");
  if (n != f->n || n_out != f->n) return err(SEMSAFE_ERR_SIZE_MISMATCH, "n = %zu, n_out = %zu, the cell has %zu joints", n, n_out, f->n);
  for (size_t i = 0; i < n; ++i)
    if (!std::isfinite(q[i])) return err(SEMSAFE_ERR_NOT_FINITE, "q[%zu] is not finite", i);
  const semsafe::Cell& cell = f->filter.cell();
  for (size_t a = 0; a < f->arms; ++a) {
    const auto d = static_cast<Eigen::Index>(f->dof[a]);
    const Eigen::Map<const Eigen::VectorXd> qa(q + f->offset[a], d);
    const Eigen::VectorXd& g = semsafe::gravity(cell.robots[a].model, f->gravity_ws[a], qa);
    for (Eigen::Index j = 0; j < d; ++j) torque_out[f->offset[a] + static_cast<size_t>(j)] = g[j];
  }
  f->last_error[0] = '\0';
  return SEMSAFE_OK;
}

// --- scenes --------------------------------------------------------------------------------------

double semsafe_steady_time_s(void) { return semsafe::semantics::steady_now_s(); }

void semsafe_scene_settings_default(semsafe_scene_settings_t* s) {
  if (s == nullptr) return;
  const semsafe::semantics::SceneCapacity cap;
  *s = semsafe_scene_settings_t{};
  s->struct_size = sizeof(semsafe_scene_settings_t);
  s->max_objects = cap.max_objects;
  s->max_rules = cap.max_rules;
  s->max_age_s = 0.5;
  s->builtin_rules = 1;
}

semsafe_status_t semsafe_scene_create(const semsafe_cell_t* cell_, const semsafe_scene_settings_t* settings, semsafe_scene_t** out,
                                      char* err, size_t err_len) {
  auto* cell = H(cell_);
  if (out != nullptr) *out = nullptr;
  return guarded(err, err_len, nullptr, 0, [&] {
    if (cell == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "cell is NULL");
    if (out == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "out is NULL");
    semsafe_scene_settings_t d;
    semsafe_scene_settings_default(&d);
    const semsafe_scene_settings_t& in = settings != nullptr ? *settings : d;
    if (in.struct_size < kSceneSettingsV1)
      fail(SEMSAFE_ERR_INVALID_ARGUMENT, "scene settings.struct_size " + num(in.struct_size) + " is smaller than the oldest layout (" +
                                             num(kSceneSettingsV1) + "); fill it with semsafe_scene_settings_default()");
    if (in.max_objects < 1 || in.max_objects > 1024)
      fail(SEMSAFE_ERR_INVALID_ARGUMENT, "scene settings.max_objects = " + num(in.max_objects) + " is outside [1, 1024]");
    if (in.max_rules < 1 || in.max_rules > 4096)
      fail(SEMSAFE_ERR_INVALID_ARGUMENT, "scene settings.max_rules = " + num(in.max_rules) + " is outside [1, 4096]");
    if (!std::isfinite(in.max_age_s)) fail(SEMSAFE_ERR_NOT_FINITE, "scene settings.max_age_s is not finite");
    if (in.max_age_s <= 0) fail(SEMSAFE_ERR_INVALID_ARGUMENT, "scene settings.max_age_s must be > 0");
    if (cell->cell.robots.size() > static_cast<std::size_t>(semsafe::semantics::kMaxArms))
      fail(SEMSAFE_ERR_CAPACITY, "the cell has more arms than the scene layer supports (" + num(semsafe::semantics::kMaxArms) + ")");
    semsafe::semantics::SceneCapacity cap;
    cap.max_objects = in.max_objects;
    cap.max_rules = in.max_rules;
    *out = C(new SceneHandle(cell->cell, cap, in.max_age_s, in.builtin_rules != 0));
  });
}

void semsafe_scene_destroy(semsafe_scene_t* scene) { delete H(scene); }

const char* semsafe_scene_last_error(const semsafe_scene_t* s) {
  return s == nullptr ? "semsafe_scene_last_error: scene is NULL" : H(s)->last_error;
}

}  // extern "C"

namespace {

namespace sem = semsafe::semantics;

double stamp_or_now(double stamp_s) {
  if (!std::isfinite(stamp_s)) fail(SEMSAFE_ERR_NOT_FINITE, "stamp_s is not finite");
  return stamp_s <= 0.0 ? sem::steady_now_s() : stamp_s;
}

const char* subject_part(sem::SubjectKind k) {
  switch (k) {
    case sem::SubjectKind::kTool: return "tool";
    case sem::SubjectKind::kLinks: return "links";
    case sem::SubjectKind::kHeldObject: return "held_object";
  }
  return "?";
}

// Merges (explicit rules, built-in rules) against the scene and publishes; on any error nothing is
// published (SceneBuffer::publish compiles into the private back slot first).
void publish(SceneHandle& h, const sem::Scene& scene, sem::RuleSet* explicit_rules, double stamp_s) {
  std::vector<sem::SourcedRules> sources;
  if (explicit_rules != nullptr) sources.push_back({sem::RuleSource::kExplicit, "rules", std::move(*explicit_rules)});
  if (h.builtin) sources.push_back({sem::RuleSource::kBuiltIn, "builtin", sem::builtin_rules(scene)});
  const sem::MergedRules merged = sem::merge_rules(sources, scene);
  std::vector<std::string> names;
  for (const sem::MergedRule& r : merged.rules) {
    if (!r.active) continue;
    std::string nm = std::string(sem::rule_type_name(r.rule.type)) + "(" + h.context.arms[static_cast<std::size_t>(r.rule.subject.arm)].name +
                     "." + subject_part(r.rule.subject.kind);
    if (!r.rule.object.empty()) nm += ", " + r.rule.object;
    names.push_back(nm + ")");
  }
  if (names.size() > static_cast<std::size_t>(h.buffer.capacity().max_rules))
    fail(SEMSAFE_ERR_CAPACITY, num(names.size()) + " active merged rules exceed the scene's max_rules = " +
                                   num(h.buffer.capacity().max_rules));
  h.buffer.publish(scene, merged, stamp_s);
  h.rule_names = std::move(names);
}

void check_pose(const double* position, const double* rotation, const std::string& where, semsafe::Iso3& out) {
  if (!finite3(position)) fail(SEMSAFE_ERR_NOT_FINITE, where + ".position is not finite");
  for (int i = 0; i < 9; ++i)
    if (!std::isfinite(rotation[i])) fail(SEMSAFE_ERR_NOT_FINITE, where + ".rotation is not finite");
  const Eigen::Matrix3d R = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(rotation);
  if (!rotation_ok(R)) fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".rotation is not a rotation matrix (orthonormal, det +1, row-major)");
  out = semsafe::Iso3::Identity();
  out.linear() = R;
  out.translation() = semsafe::Vec3(position[0], position[1], position[2]);
}

bool in_range(double v, double lo, double hi, bool lo_open) { return (lo_open ? v > lo : v >= lo) && v <= hi; }

sem::LimitSet limit_set_from_struct(const semsafe_limit_set_t& in, const std::string& where) {
  struct Field {
    const char* name;
    double value, hi;
    double sem::LimitSet::*member;
  };
  const Field fields[] = {{"tcp_speed_mps", in.tcp_speed_mps, 10.0, &sem::LimitSet::tcp_speed_mps},
                          {"elbow_speed_mps", in.elbow_speed_mps, 10.0, &sem::LimitSet::elbow_speed_mps},
                          {"momentum_kgmps", in.momentum_kgmps, 1000.0, &sem::LimitSet::momentum_kgmps}};
  sem::LimitSet out;
  for (const Field& f : fields) {
    if (std::isnan(f.value)) fail(SEMSAFE_ERR_NOT_FINITE, where + "." + f.name + " is NaN");
    if (f.value == std::numeric_limits<double>::infinity()) continue;  // no limit
    if (!in_range(f.value, 0.0, f.hi, true))
      fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + "." + f.name + " = " + num(f.value) + " is outside (0, " + num(f.hi) + "] (+INFINITY = no limit)");
    out.*f.member = f.value;
  }
  return out;
}

sem::SafetyLimits limits_from_struct(const semsafe_safety_limits_t& in, std::size_t arms) {
  if (in.struct_size < kSafetyLimitsV1)
    fail(SEMSAFE_ERR_INVALID_ARGUMENT, "safety_limits.struct_size " + num(in.struct_size) + " is smaller than the oldest layout (" +
                                           num(kSafetyLimitsV1) + "); fill it with semsafe_safety_limits_default()");
  if (in.trigger_count > static_cast<std::size_t>(sem::kMaxTriggerPlanes))
    fail(SEMSAFE_ERR_CAPACITY, "safety_limits: " + num(in.trigger_count) + " trigger planes exceed " + num(sem::kMaxTriggerPlanes));
  if (in.trigger_count > 0 && in.triggers == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "safety_limits.triggers is NULL");
  sem::SafetyLimits out;
  out.normal = limit_set_from_struct(in.normal, "safety_limits.normal");
  out.reduced = limit_set_from_struct(in.reduced, "safety_limits.reduced");
  const std::uint32_t arm_bits = arms >= 32 ? 0xffffffffu : (1u << arms) - 1u;
  for (std::size_t i = 0; i < in.trigger_count; ++i) {
    const semsafe_trigger_plane_t& t = in.triggers[i];
    const std::string where = "safety_limits.triggers[" + num(i) + "]";
    sem::TriggerPlane p;
    const std::string name = t.name != nullptr ? std::string(t.name) : "plane" + num(i);
    if (name.empty() || name.size() >= p.name.size()) fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".name must have 1..31 characters");
    std::memcpy(p.name.data(), name.data(), name.size());
    if (!finite3(t.normal) || !std::isfinite(t.offset)) fail(SEMSAFE_ERR_NOT_FINITE, where + ": normal / offset is not finite");
    const semsafe::Vec3 n(t.normal[0], t.normal[1], t.normal[2]);
    if (!(n.norm() > 1e-9)) fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".normal is zero");
    p.normal = n / n.norm();
    p.offset = t.offset / n.norm();
    if (t.arm_mask == 0) fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".arm_mask is empty (SEMSAFE_ALL_ARMS = every arm)");
    if (t.arm_mask != SEMSAFE_ALL_ARMS && (t.arm_mask & ~arm_bits) != 0)
      fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".arm_mask names an arm the cell does not have (" + num(arms) + " arms)");
    p.arm_mask = t.arm_mask;
    out.triggers[static_cast<std::size_t>(out.num_triggers++)] = p;
  }
  return out;
}

sem::Scene scene_from_desc(const SceneHandle& h, const semsafe_scene_desc_t& d, sem::RuleSet& rules) {
  if (d.struct_size < kSceneDescV1)
    fail(SEMSAFE_ERR_INVALID_ARGUMENT, "desc.struct_size " + num(d.struct_size) + " is smaller than the oldest layout (" +
                                           num(kSceneDescV1) + "); fill it with semsafe_scene_desc_default()");
  if (d.object_count > static_cast<std::size_t>(h.limits.max_objects))
    fail(SEMSAFE_ERR_CAPACITY, num(d.object_count) + " objects exceed the scene's max_objects = " + num(h.limits.max_objects));
  if (d.object_count > 0 && d.objects == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "desc.objects is NULL");
  if (d.grasp_count > 0 && d.grasps == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "desc.grasps is NULL");
  if (d.rule_count > 0 && d.rules == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "desc.rules is NULL");
  if (d.rule_count > 4096) fail(SEMSAFE_ERR_CAPACITY, num(d.rule_count) + " explicit rules exceed 4096");
  sem::Scene scene;
  scene.arms = h.limits.arms;
  const std::size_t arms = scene.arms.size();
  for (std::size_t i = 0; i < d.object_count; ++i) {
    const semsafe_scene_object_t& o = d.objects[i];
    const std::string where = "objects[" + num(i) + "]";
    if (o.id == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, where + ".id is NULL");
    sem::SceneObject so;
    so.id = o.id;
    so.label = o.label != nullptr ? o.label : o.id;
    if ((o.attributes & ~SEMSAFE_ATTR_ALL) != 0)
      fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + " ('" + so.id + "').attributes has unknown bits");
    so.attributes.bits = o.attributes;
    check_pose(o.position, o.rotation, where, so.pose);
    std::vector<semsafe::Vec3> pts;
    if (o.shape == SEMSAFE_SHAPE_BOX) {
      if (!finite3(o.box_size)) fail(SEMSAFE_ERR_NOT_FINITE, where + ".box_size is not finite");
      if (!(o.box_size[0] > 0 && o.box_size[1] > 0 && o.box_size[2] > 0))
        fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".box_size must be > 0");
      for (int c = 0; c < 8; ++c)
        pts.emplace_back((c & 1 ? 0.5 : -0.5) * o.box_size[0], (c & 2 ? 0.5 : -0.5) * o.box_size[1], (c & 4 ? 0.5 : -0.5) * o.box_size[2]);
    } else if (o.shape == SEMSAFE_SHAPE_VERTICES) {
      if (o.vertices == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, where + ".vertices is NULL");
      if (o.vertex_count < 4) fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + " needs at least 4 vertices");
      if (o.vertex_count > 256) fail(SEMSAFE_ERR_CAPACITY, where + " has more than 256 vertices");
      for (std::size_t v = 0; v < o.vertex_count; ++v) {
        if (!finite3(o.vertices + 3 * v)) fail(SEMSAFE_ERR_NOT_FINITE, where + " vertex " + num(v) + " is not finite");
        pts.emplace_back(o.vertices[3 * v], o.vertices[3 * v + 1], o.vertices[3 * v + 2]);
      }
    } else {
      fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".shape = " + num(o.shape) + " is not a semsafe_shape_kind_t");
    }
    try {
      so.shape = semsafe::geometry::ConvexPolytope::from_vertices(pts);
    } catch (const semsafe::Error& e) {
      fail(status_of(e.code()), where + ": " + e.what());
    }
    if (!finite3(o.up_axis)) fail(SEMSAFE_ERR_NOT_FINITE, where + ".up_axis is not finite");
    const semsafe::Vec3 up(o.up_axis[0], o.up_axis[1], o.up_axis[2]);
    if (!(up.norm() > 1e-9)) fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".up_axis is zero");
    so.up_axis = up.normalized();
    if (!std::isfinite(o.mass_kg)) fail(SEMSAFE_ERR_NOT_FINITE, where + ".mass_kg is not finite");
    if (o.mass_kg < 0) fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".mass_kg is negative");
    so.mass_kg = o.mass_kg;
    scene.objects.push_back(std::move(so));
  }
  for (std::size_t i = 0; i < d.grasp_count; ++i) {
    const semsafe_grasp_t& g = d.grasps[i];
    const std::string where = "grasps[" + num(i) + "]";
    if (g.arm < 0 || static_cast<std::size_t>(g.arm) >= arms)
      fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".arm = " + num(g.arm) + ", the cell has " + num(arms) + " arms");
    if (g.object < 0 || static_cast<std::size_t>(g.object) >= scene.objects.size())
      fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".object = " + num(g.object) + " is not an object index");
    sem::Grasp sg;
    sg.arm = g.arm;
    sg.object = g.object;
    check_pose(g.position, g.rotation, where, sg.tcp_T_object);
    scene.grasps.push_back(sg);
  }
  sem::validate_scene(scene, h.limits);
  for (std::size_t i = 0; i < d.rule_count; ++i) {
    const semsafe_rule_t& r = d.rules[i];
    const std::string where = "rules[" + num(i) + "]";
    sem::Rule rule;
    switch (r.kind) {
      case SEMSAFE_RULE_KEEP_OUT: rule.type = sem::RuleType::kKeepOut; break;
      case SEMSAFE_RULE_NOT_ABOVE: rule.type = sem::RuleType::kNotAbove; break;
      case SEMSAFE_RULE_KEEP_UPRIGHT: rule.type = sem::RuleType::kKeepUpright; break;
      case SEMSAFE_RULE_SPEED_NEAR: rule.type = sem::RuleType::kSpeedNear; break;
      default: fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".kind = " + num(r.kind) + " is not a semsafe_rule_kind_t");
    }
    switch (r.subject_kind) {
      case SEMSAFE_SUBJECT_TOOL: rule.subject.kind = sem::SubjectKind::kTool; break;
      case SEMSAFE_SUBJECT_LINKS: rule.subject.kind = sem::SubjectKind::kLinks; break;
      case SEMSAFE_SUBJECT_HELD_OBJECT: rule.subject.kind = sem::SubjectKind::kHeldObject; break;
      default: fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".subject_kind = " + num(r.subject_kind) + " is not a semsafe_subject_kind_t");
    }
    if (r.arm < 0 || static_cast<std::size_t>(r.arm) >= arms)
      fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".arm = " + num(r.arm) + ", the cell has " + num(arms) + " arms");
    rule.subject.arm = r.arm;
    if (rule.subject.kind == sem::SubjectKind::kLinks) {
      const std::size_t nl = std::min<std::size_t>(h.context.arms[static_cast<std::size_t>(r.arm)].links.size(), 64);
      if (r.links == 0) fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".links is empty");
      if (nl < 64 && (r.links >> nl) != 0)
        fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".links names a link beyond the arm's " + num(nl) + " links");
      rule.subject.links = r.links;
    }
    const double params[] = {r.margin_m, r.max_tilt_rad, r.radius_m, r.v_max_mps};
    for (double p : params)
      if (!std::isfinite(p)) fail(SEMSAFE_ERR_NOT_FINITE, where + " has a parameter that is not finite");
    if (rule.type == sem::RuleType::kKeepUpright) {
      if (rule.subject.kind != sem::SubjectKind::kHeldObject)
        fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ": keep_upright needs subject_kind SEMSAFE_SUBJECT_HELD_OBJECT");
      if (!in_range(r.max_tilt_rad, 0.0, 1.5707963267948966, true))
        fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".max_tilt_rad is outside (0, pi/2]");
      rule.max_tilt_rad = r.max_tilt_rad;
    } else {
      if (r.object < 0 || static_cast<std::size_t>(r.object) >= scene.objects.size())
        fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".object = " + num(r.object) + " is not an object index");
      rule.object = scene.objects[static_cast<std::size_t>(r.object)].id;
      if (rule.type == sem::RuleType::kSpeedNear) {
        if (!in_range(r.radius_m, 0.0, 5.0, true)) fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".radius_m is outside (0, 5]");
        if (!in_range(r.v_max_mps, 0.0, 5.0, false)) fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".v_max_mps is outside [0, 5]");
        rule.radius_m = r.radius_m;
        rule.v_max_mps = r.v_max_mps;
      } else {
        if (!in_range(r.margin_m, 0.0, 2.0, false)) fail(SEMSAFE_ERR_INVALID_ARGUMENT, where + ".margin_m is outside [0, 2]");
        rule.margin_m = r.margin_m;
      }
    }
    rule.reason = where;
    rules.rules.push_back(std::move(rule));
  }
  if (SEMSAFE_HAS_FIELD(semsafe_scene_desc_t, d.struct_size, safety_limits) && d.safety_limits != nullptr) {
    rules.limits = limits_from_struct(*d.safety_limits, arms);
    rules.has_limits = true;
  }
  return scene;
}

}  // namespace

extern "C" {

semsafe_status_t semsafe_scene_set_json(semsafe_scene_t* s_, const char* scene_json, const char* rules_json, double stamp_s) {
  auto* h = H(s_);
  if (h == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  return guarded(h->last_error, sizeof h->last_error, nullptr, 0, [&] {
    if (scene_json == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "semsafe_scene_set_json: scene_json is NULL");
    const double stamp = stamp_or_now(stamp_s);
    const sem::Scene scene = sem::parse_scene(scene_json, h->limits, "scene");
    if (rules_json != nullptr && *rules_json != '\0') {
      sem::RuleSet rules = sem::parse_rules(rules_json, h->context, &scene, "rules");
      publish(*h, scene, &rules, stamp);
    } else {
      publish(*h, scene, nullptr, stamp);
    }
  });
}

void semsafe_scene_object_default(semsafe_scene_object_t* o, const char* id) {
  if (o == nullptr) return;
  *o = semsafe_scene_object_t{};
  o->id = id;
  o->shape = SEMSAFE_SHAPE_BOX;
  o->rotation[0] = o->rotation[4] = o->rotation[8] = 1.0;
  o->box_size[0] = o->box_size[1] = o->box_size[2] = 0.1;
  o->up_axis[2] = 1.0;
}

void semsafe_safety_limits_default(semsafe_safety_limits_t* l) {
  if (l == nullptr) return;
  *l = semsafe_safety_limits_t{};
  l->struct_size = sizeof(semsafe_safety_limits_t);
  const double inf = std::numeric_limits<double>::infinity();
  l->normal = {inf, inf, inf};
  l->reduced = {inf, inf, inf};
}

void semsafe_scene_desc_default(semsafe_scene_desc_t* d) {
  if (d == nullptr) return;
  *d = semsafe_scene_desc_t{};
  d->struct_size = sizeof(semsafe_scene_desc_t);
  d->stamp_s = 0.0;
}

semsafe_status_t semsafe_scene_set(semsafe_scene_t* s_, const semsafe_scene_desc_t* desc) {
  auto* h = H(s_);
  if (h == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  return guarded(h->last_error, sizeof h->last_error, nullptr, 0, [&] {
    if (desc == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "semsafe_scene_set: desc is NULL");
    if (desc->struct_size >= kSceneDescV1 && !std::isfinite(desc->stamp_s)) fail(SEMSAFE_ERR_NOT_FINITE, "desc.stamp_s is not finite");
    sem::RuleSet rules;
    const sem::Scene scene = scene_from_desc(*h, *desc, rules);
    publish(*h, scene, &rules, stamp_or_now(desc->stamp_s));
  });
}

semsafe_status_t semsafe_scene_published_count(const semsafe_scene_t* s_, uint64_t* count) {
  auto* h = H(s_);
  if (h == nullptr || count == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  *count = h->buffer.published_count();
  return SEMSAFE_OK;
}

semsafe_status_t semsafe_scene_set_max_age(semsafe_scene_t* s_, double max_age_s) {
  auto* h = H(s_);
  if (h == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  if (!std::isfinite(max_age_s)) return SEMSAFE_ERR_NOT_FINITE;
  if (max_age_s <= 0) return SEMSAFE_ERR_INVALID_ARGUMENT;
  h->buffer.set_max_age_s(max_age_s);
  return SEMSAFE_OK;
}

semsafe_status_t semsafe_scene_rule_count(const semsafe_scene_t* s_, size_t* count) {
  auto* h = H(s_);
  if (h == nullptr || count == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  *count = h->rule_names.size();
  return SEMSAFE_OK;
}

const char* semsafe_scene_rule_name(const semsafe_scene_t* s_, size_t k) {
  auto* h = H(s_);
  if (h == nullptr || k >= h->rule_names.size()) return nullptr;
  return h->rule_names[k].c_str();
}

void semsafe_stale_policy_default(semsafe_stale_policy_t* p) {
  if (p == nullptr) return;
  const sem::StalePolicy d;
  *p = semsafe_stale_policy_t{};
  p->struct_size = sizeof(semsafe_stale_policy_t);
  p->extra_margin_m = d.extra_margin_m;
  p->speed_scale = d.speed_scale;
  p->force_reduced_limits = d.force_reduced_limits ? 1 : 0;
}

semsafe_status_t semsafe_filter_attach_scene(semsafe_filter_t* f_, semsafe_scene_t* s_, const semsafe_stale_policy_t* policy) {
  auto* f = H(f_);
  auto* h = H(s_);
  if (f == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  return guarded(f->last_error, sizeof f->last_error, nullptr, 0, [&] {
    if (h == nullptr) {  // detach
      if (f->scene != nullptr) f->scene->attached = nullptr;
      f->scene = nullptr;
      f->filter.attach_scene(nullptr);
      return;
    }
    semsafe_stale_policy_t d;
    semsafe_stale_policy_default(&d);
    const semsafe_stale_policy_t& in = policy != nullptr ? *policy : d;
    if (in.struct_size < kStalePolicyV1)
      fail(SEMSAFE_ERR_INVALID_ARGUMENT, "stale policy.struct_size " + num(in.struct_size) + " is smaller than the oldest layout (" +
                                             num(kStalePolicyV1) + "); fill it with semsafe_stale_policy_default()");
    if (!std::isfinite(in.extra_margin_m) || !std::isfinite(in.speed_scale))
      fail(SEMSAFE_ERR_NOT_FINITE, "stale policy: extra_margin_m / speed_scale is not finite");
    if (in.extra_margin_m < 0) fail(SEMSAFE_ERR_INVALID_ARGUMENT, "stale policy.extra_margin_m must be >= 0");
    if (!(in.speed_scale > 0 && in.speed_scale <= 1)) fail(SEMSAFE_ERR_INVALID_ARGUMENT, "stale policy.speed_scale must be in (0, 1]");
    if (h->attached != nullptr && h->attached != f)
      fail(SEMSAFE_ERR_WRONG_STATE, "semsafe_filter_attach_scene: the scene already feeds another filter (one reader per scene)");
    const semsafe::Cell& cell = f->filter.cell();
    bool same = cell.robots.size() == h->limits.arms.size();
    for (std::size_t a = 0; same && a < cell.robots.size(); ++a) same = cell.robots[a].name == h->limits.arms[a];
    if (!same) fail(SEMSAFE_ERR_INVALID_ARGUMENT, "semsafe_filter_attach_scene: the scene was made for a cell with other arms");
    sem::StalePolicy p;
    p.extra_margin_m = in.extra_margin_m;
    p.speed_scale = in.speed_scale;
    p.force_reduced_limits = in.force_reduced_limits != 0;
    if (f->scene != nullptr && f->scene != h) f->scene->attached = nullptr;
    f->filter.attach_scene(&h->buffer, p);
    f->scene = h;
    h->attached = f;
  });
}

// --- simulator -----------------------------------------------------------------------------------

void semsafe_sim_settings_default(semsafe_sim_settings_t* out) {
  if (out == nullptr) return;
  const semsafe::sim::SimSettings s;
  const semsafe::sim::ArmSettings a;
  *out = semsafe_sim_settings_t{};
  out->struct_size = sizeof(semsafe_sim_settings_t);
  out->control_period_s = s.control_period_s;
  out->max_substep_s = s.max_substep_s;
  out->integrator = s.integrator == semsafe::sim::Integrator::kRk4 ? SEMSAFE_INTEGRATOR_RK4 : SEMSAFE_INTEGRATOR_SEMI_IMPLICIT_EULER;
  out->hard_stops = s.hard_stops ? 1 : 0;
  out->actuation = SEMSAFE_ACTUATION_TORQUE;
  out->velocity_bandwidth_rad_s = a.velocity_bandwidth_rad_s;
}

semsafe_status_t semsafe_sim_create(const semsafe_cell_t* cell_, const semsafe_sim_settings_t* settings, semsafe_sim_t** out,
                                    char* err, size_t err_len) {
  auto* cell = H(cell_);
  if (out != nullptr) *out = nullptr;
  return guarded(err, err_len, nullptr, 0, [&] {
    if (cell == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "cell is NULL");
    if (out == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "out is NULL");
    semsafe_sim_settings_t d;
    semsafe_sim_settings_default(&d);
    const semsafe_sim_settings_t& in = settings != nullptr ? *settings : d;
    if (in.struct_size < kSimSettingsV1)
      fail(SEMSAFE_ERR_INVALID_ARGUMENT, "sim settings.struct_size " + num(in.struct_size) +
                                             " is smaller than the oldest layout (" + num(kSimSettingsV1) + ")");
    if (!std::isfinite(in.control_period_s) || !std::isfinite(in.max_substep_s) || !std::isfinite(in.velocity_bandwidth_rad_s))
      fail(SEMSAFE_ERR_NOT_FINITE, "sim settings: a period or bandwidth is not finite");
    if (in.control_period_s <= 0 || in.max_substep_s <= 0 || in.velocity_bandwidth_rad_s <= 0)
      fail(SEMSAFE_ERR_INVALID_ARGUMENT, "sim settings: periods and bandwidth must be > 0");
    if (in.integrator != SEMSAFE_INTEGRATOR_RK4 && in.integrator != SEMSAFE_INTEGRATOR_SEMI_IMPLICIT_EULER)
      fail(SEMSAFE_ERR_INVALID_ARGUMENT, "sim settings: unknown integrator " + num(in.integrator));
    if (in.actuation < SEMSAFE_ACTUATION_TORQUE || in.actuation > SEMSAFE_ACTUATION_POSITION)
      fail(SEMSAFE_ERR_INVALID_ARGUMENT, "sim settings: unknown actuation " + num(in.actuation));
    semsafe::sim::SimSettings s;
    s.control_period_s = in.control_period_s;
    s.max_substep_s = in.max_substep_s;
    s.integrator = in.integrator == SEMSAFE_INTEGRATOR_RK4 ? semsafe::sim::Integrator::kRk4
                                                           : semsafe::sim::Integrator::kSemiImplicitEuler;
    s.hard_stops = in.hard_stops != 0;
    semsafe::sim::ArmSettings a;
    a.mode = in.actuation == SEMSAFE_ACTUATION_TORQUE     ? semsafe::sim::ActuationMode::kTorque
             : in.actuation == SEMSAFE_ACTUATION_VELOCITY ? semsafe::sim::ActuationMode::kVelocity
                                                          : semsafe::sim::ActuationMode::kPosition;
    a.velocity_bandwidth_rad_s = in.velocity_bandwidth_rad_s;
    std::vector<semsafe::sim::ArmSettings> arms(cell->cell.robots.size(), a);
    *out = C(new SimHandle(semsafe::sim::CellSimulator(cell->cell, s, arms)));
  });
}

void semsafe_sim_destroy(semsafe_sim_t* sim) { delete H(sim); }

const char* semsafe_sim_last_error(const semsafe_sim_t* sim_) {
  auto* sim = H(sim_);
  return sim == nullptr ? "semsafe_sim_last_error: sim is NULL" : sim->last_error;
}

semsafe_status_t semsafe_sim_set_state(semsafe_sim_t* s_, const double* q, const double* qd, size_t n) {
  auto* s = H(s_);
  if (s == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  if (q == nullptr || qd == nullptr) return s->error(SEMSAFE_ERR_NULL_ARGUMENT, "semsafe_sim_set_state: q or qd is NULL");
  if (n != s->n) return s->error(SEMSAFE_ERR_SIZE_MISMATCH, "semsafe_sim_set_state: n = %zu, the cell has %zu joints", n, s->n);
  for (size_t i = 0; i < n; ++i) {
    if (!std::isfinite(q[i]) || !std::isfinite(qd[i]))
      return s->error(SEMSAFE_ERR_NOT_FINITE, "semsafe_sim_set_state: q[%zu] or qd[%zu] is not finite", i, i);
    if (q[i] < s->qmin[i] || q[i] > s->qmax[i])
      return s->error(SEMSAFE_ERR_INVALID_ARGUMENT, "semsafe_sim_set_state: q[%zu] = %g is outside [%g, %g]", i, q[i], s->qmin[i],
                      s->qmax[i]);
  }
  for (size_t a = 0; a < s->dof.size(); ++a) {
    const auto d = static_cast<Eigen::Index>(s->dof[a]);
    const Eigen::Map<const Eigen::VectorXd> qa(q + s->offset[a], d), qda(qd + s->offset[a], d);
    const auto st = s->sim.set_state(static_cast<int>(a), qa, qda);
    if (st != semsafe::sim::Status::kOk)
      return s->error(SEMSAFE_ERR_INVALID_ARGUMENT, "semsafe_sim_set_state: arm %zu: %s", a, semsafe::sim::status_string(st));
  }
  return s->ok();
}

semsafe_status_t semsafe_sim_get_state(const semsafe_sim_t* s_, double* q, double* qd, size_t n) {
  auto* s = H(s_);
  if (s == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  if (n != s->n) return SEMSAFE_ERR_SIZE_MISMATCH;
  for (size_t a = 0; a < s->dof.size(); ++a)
    for (size_t j = 0; j < s->dof[a]; ++j) {
      if (q != nullptr) q[s->offset[a] + j] = s->sim.q(static_cast<int>(a))[static_cast<Eigen::Index>(j)];
      if (qd != nullptr) qd[s->offset[a] + j] = s->sim.qd(static_cast<int>(a))[static_cast<Eigen::Index>(j)];
    }
  return SEMSAFE_OK;
}

semsafe_status_t semsafe_sim_set_command(semsafe_sim_t* s_, const double* u, size_t n) {
  auto* s = H(s_);
  if (s == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  if (u == nullptr) return s->error(SEMSAFE_ERR_NULL_ARGUMENT, "semsafe_sim_set_command: command is NULL");
  if (n != s->n) return s->error(SEMSAFE_ERR_SIZE_MISMATCH, "semsafe_sim_set_command: n = %zu, the cell has %zu joints", n, s->n);
  for (size_t i = 0; i < n; ++i)
    if (!std::isfinite(u[i])) return s->error(SEMSAFE_ERR_NOT_FINITE, "semsafe_sim_set_command: command[%zu] is not finite", i);
  for (size_t a = 0; a < s->dof.size(); ++a) {
    const int arm = static_cast<int>(a);
    const Eigen::Map<const Eigen::VectorXd> ua(u + s->offset[a], static_cast<Eigen::Index>(s->dof[a]));
    semsafe::sim::Status st = semsafe::sim::Status::kOk;
    switch (s->sim.arm_settings(arm).mode) {
      case semsafe::sim::ActuationMode::kTorque: st = s->sim.set_torque(arm, ua); break;
      case semsafe::sim::ActuationMode::kVelocity: st = s->sim.set_velocity_command(arm, ua); break;
      case semsafe::sim::ActuationMode::kPosition: st = s->sim.set_position_command(arm, ua); break;
    }
    if (st != semsafe::sim::Status::kOk)
      return s->error(SEMSAFE_ERR_INVALID_ARGUMENT, "semsafe_sim_set_command: arm %zu: %s", a, semsafe::sim::status_string(st));
  }
  return s->ok();
}

semsafe_status_t semsafe_sim_step(semsafe_sim_t* s_, double period_s) {
  auto* s = H(s_);
  if (s == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  if (!std::isfinite(period_s)) return s->error(SEMSAFE_ERR_NOT_FINITE, "semsafe_sim_step: period_s is not finite");
  if (period_s < 0.0) return s->error(SEMSAFE_ERR_INVALID_ARGUMENT, "semsafe_sim_step: period_s = %g must be >= 0", period_s);
  const auto st = period_s == 0.0 ? s->sim.step() : s->sim.step(period_s);
  if (st != semsafe::sim::Status::kOk)
    return s->error(st == semsafe::sim::Status::kNumericalFailure ? SEMSAFE_ERR_INTERNAL : SEMSAFE_ERR_INVALID_ARGUMENT,
                    "semsafe_sim_step: %s", semsafe::sim::status_string(st));
  return s->ok();
}

semsafe_status_t semsafe_sim_time(const semsafe_sim_t* s_, double* t) {
  auto* s = H(s_);
  if (s == nullptr || t == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  *t = s->sim.time();
  return SEMSAFE_OK;
}

semsafe_status_t semsafe_sim_tcp_pose(const semsafe_sim_t* s_, size_t arm, double* position, double* rotation) {
  auto* s = H(s_);
  if (s == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  if (arm >= s->dof.size()) return SEMSAFE_ERR_INVALID_ARGUMENT;
  const semsafe::Iso3 T = s->sim.tcp_pose(static_cast<int>(arm));
  if (position != nullptr)
    for (int i = 0; i < 3; ++i) position[i] = T.translation()[i];
  if (rotation != nullptr)
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) rotation[3 * r + c] = T.linear()(r, c);
  return SEMSAFE_OK;
}

semsafe_status_t semsafe_sim_events(const semsafe_sim_t* s_, size_t arm, uint32_t* accumulated) {
  auto* s = H(s_);
  if (s == nullptr || accumulated == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  if (arm >= s->dof.size()) return SEMSAFE_ERR_INVALID_ARGUMENT;
  *accumulated = s->sim.events(static_cast<int>(arm)).accumulated;
  return SEMSAFE_OK;
}

}  // extern "C"
