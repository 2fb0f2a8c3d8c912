// C ABI: filters — create, environment, step, diagnostics and row names, run-time settings,
// reduced mode, gravity compensation; the settings and environment conversions.
#include "semsafe.h"

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <cstring>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "internal.hpp"
#include "semsafe/dynamics.hpp"
#include "semsafe/error.hpp"
#include "semsafe/filter.hpp"
#include "semsafe/geometry.hpp"
#include "semsafe/model.hpp"

using namespace semsafe::capi;

namespace semsafe::capi {

FilterHandle::~FilterHandle() {
  if (scene != nullptr) scene->attached = nullptr;
}

}  // namespace semsafe::capi

namespace {

// Input points of one obstacle before its hull is computed (as for a scene object's vertices).
constexpr std::size_t kMaxObstacleInputPoints = 256;

std::string c_str_or(const char* s, const std::string& fallback) { return (s != nullptr && *s != '\0') ? std::string(s) : fallback; }

semsafe::FilterSettings convert(const semsafe_filter_settings_t& in) {
  if (in.struct_size < kFilterSettingsV1)
    fail(SEMSAFE_ERR_INVALID_ARGUMENT, "settings.struct_size " + num(in.struct_size) +
                                           " is smaller than the oldest layout (" + num(kFilterSettingsV1) +
                                           "); fill it with semsafe_filter_settings_default()");
  check_struct_tail(in, "settings");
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
  if (SEMSAFE_HAS_FIELD(semsafe_filter_settings_t, size, velocity_tracking_time_s)) {
    if (!std::isfinite(in.velocity_tracking_time_s)) fail(SEMSAFE_ERR_NOT_FINITE, "settings.velocity_tracking_time_s is not finite");
    if (!(in.velocity_tracking_time_s >= 0 && in.velocity_tracking_time_s <= 1.0))
      fail(SEMSAFE_ERR_INVALID_ARGUMENT, "settings.velocity_tracking_time_s must be in [0, 1] s");
    s.velocity_tracking_time_s = in.velocity_tracking_time_s;
  }
  // ranges: validate_settings below
  if (SEMSAFE_HAS_FIELD(semsafe_filter_settings_t, size, protective_stop_after)) s.protective_stop_after = in.protective_stop_after;
  if (SEMSAFE_HAS_FIELD(semsafe_filter_settings_t, size, brake_damping)) s.brake_damping = in.brake_damping;
  if (SEMSAFE_HAS_FIELD(semsafe_filter_settings_t, size, step_budget_s)) s.step_budget_s = in.step_budget_s;
  if (SEMSAFE_HAS_FIELD(semsafe_filter_settings_t, size, qp_work_budget)) s.qp_work_budget = in.qp_work_budget;
  if (SEMSAFE_HAS_FIELD(semsafe_filter_settings_t, size, model_viscous_friction)) {
    s.model_mass_error = in.model_mass_error;
    s.model_payload_kg = in.model_payload_kg;
    s.model_viscous_friction = in.model_viscous_friction;
  }
  if (SEMSAFE_HAS_FIELD(semsafe_filter_settings_t, size, model_observer_residual)) {
    s.model_observer_time_s = in.model_observer_time_s;
    s.model_observer_residual = in.model_observer_residual;
  }
  if (in.max_obstacles > 4096 || in.max_moving_obstacles > 4096)
    fail(SEMSAFE_ERR_INVALID_ARGUMENT, "settings.max_obstacles / max_moving_obstacles must be in [0, 4096]");
  try {
    semsafe::validate_settings(s);  // every field's documented range
  } catch (const semsafe::Error& e) {
    fail(status_of(e.code()), e.what());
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
  out.velocity_tracking_time_s = s.velocity_tracking_time_s;
  out.protective_stop_after = s.protective_stop_after;
  out.brake_damping = s.brake_damping;
  out.step_budget_s = s.step_budget_s;
  out.qp_work_budget = s.qp_work_budget;
  out.model_mass_error = s.model_mass_error;
  out.model_payload_kg = s.model_payload_kg;
  out.model_viscous_friction = s.model_viscous_friction;
  out.model_observer_time_s = s.model_observer_time_s;
  out.model_observer_residual = s.model_observer_residual;
  return out;
}

semsafe::Environment convert(const semsafe_environment_t& in, std::size_t max_obstacles, std::size_t max_moving) {
  if (in.struct_size < kEnvironmentV1)
    fail(SEMSAFE_ERR_INVALID_ARGUMENT, "environment.struct_size " + num(in.struct_size) +
                                           " is smaller than the oldest layout (" + num(kEnvironmentV1) +
                                           "); fill it with semsafe_environment_default()");
  check_struct_tail(in, "environment");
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
    if (o.vertex_count > kMaxObstacleInputPoints)
      fail(SEMSAFE_ERR_CAPACITY, where + ": " + num(o.vertex_count) + " input vertices, more than " + num(kMaxObstacleInputPoints) +
                                     " (decimate first: the hull keeps at most 64)");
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

}  // namespace

extern "C" {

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
  *dof = f->n();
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

}  // extern "C"

namespace {

// The C nominal's representation (pointers, sizes, enums, quaternions) into the handle's Nominal;
// the values themselves (finiteness, ranges, rotations) are checked by the core's validator in
// the step. Returns SEMSAFE_OK or rejects through f.reject.
semsafe_status_t marshal_nominal(FilterHandle& f, const semsafe_nominal_t& in, double* command_out, size_t n_out,
                                 semsafe::Nominal*& out) noexcept {
  const size_t dof = f.n();
  const bool has_posture = in.posture != nullptr;
  if (has_posture && in.posture_size != dof)
    return f.reject(SEMSAFE_ERR_SIZE_MISMATCH, command_out, n_out, "nominal.posture_size = %zu, the cell has %zu joints", in.posture_size, dof);
  semsafe::Nominal& nom = has_posture ? f.nom_posture : f.nom_free;
  if (in.source == SEMSAFE_NOMINAL_JOINT_COMMAND) {
    if (in.joint_command == nullptr) return f.reject(SEMSAFE_ERR_NULL_ARGUMENT, command_out, n_out, "nominal.joint_command is NULL");
    if (in.joint_command_size != dof)
      return f.reject(SEMSAFE_ERR_SIZE_MISMATCH, command_out, n_out, "nominal.joint_command_size = %zu, the cell has %zu joints",
                      in.joint_command_size, dof);
    nom.source = semsafe::Nominal::Source::kJointCommand;
    for (size_t i = 0; i < dof; ++i) nom.joint_command[static_cast<Eigen::Index>(i)] = in.joint_command[i];
  } else if (in.source == SEMSAFE_NOMINAL_TASK_TARGETS) {
    const size_t arms = static_cast<size_t>(f.layout().arms());
    if (in.target_count != 0 && in.targets == nullptr) return f.reject(SEMSAFE_ERR_NULL_ARGUMENT, command_out, n_out, "nominal.targets is NULL");
    if (in.target_count != 0 && in.target_count != arms)
      return f.reject(SEMSAFE_ERR_SIZE_MISMATCH, command_out, n_out,
                      "nominal.target_count = %zu, the cell has %zu arms (or pass 0 to hold every posture)", in.target_count, arms);
    nom.source = semsafe::Nominal::Source::kTaskTargets;
    for (size_t a = 0; a < arms; ++a) {
      semsafe::TaskTarget& dst = nom.targets[a];
      const semsafe_task_target_t* t = a < in.target_count ? &in.targets[a] : nullptr;
      dst.active = t != nullptr && t->active != 0;
      if (!dst.active) continue;
      dst.position = semsafe::Vec3(t->position[0], t->position[1], t->position[2]);
      dst.linear_velocity = semsafe::Vec3(t->linear_velocity[0], t->linear_velocity[1], t->linear_velocity[2]);
      dst.angular_velocity = semsafe::Vec3(t->angular_velocity[0], t->angular_velocity[1], t->angular_velocity[2]);
      if (t->rotation_kind == SEMSAFE_ROTATION_MATRIX) {
        dst.rotation = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(t->rotation);
      } else if (t->rotation_kind == SEMSAFE_ROTATION_QUATERNION) {
        const double* w = t->quaternion;
        if (!std::isfinite(w[0]) || !finite3(w + 1))
          return f.reject(SEMSAFE_ERR_NOT_FINITE, command_out, n_out, "nominal.targets[%zu].quaternion is not finite", a);
        const double norm = std::sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2] + w[3] * w[3]);
        if (!(norm > 1e-9)) return f.reject(SEMSAFE_ERR_INVALID_ARGUMENT, command_out, n_out, "nominal.targets[%zu].quaternion is zero", a);
        dst.rotation = Eigen::Quaterniond(w[0], w[1], w[2], w[3]).normalized().toRotationMatrix();
      } else {
        return f.reject(SEMSAFE_ERR_INVALID_ARGUMENT, command_out, n_out, "nominal.targets[%zu].rotation_kind = %d is unknown", a,
                        t->rotation_kind);
      }
    }
  } else {
    return f.reject(SEMSAFE_ERR_INVALID_ARGUMENT, command_out, n_out, "nominal.source = %d is not a semsafe_nominal_source_t", in.source);
  }
  if (has_posture)
    for (size_t i = 0; i < dof; ++i) nom.posture[static_cast<Eigen::Index>(i)] = in.posture[i];
  out = &nom;
  return SEMSAFE_OK;
}

// The core validator's finding as the C ABI's status and message.
semsafe_status_t reject_input(FilterHandle& f, const semsafe::InputCheck& c, double* command_out, size_t n_out) noexcept {
  using semsafe::InputField;
  using semsafe::InputProblem;
  const size_t i = c.index < 0 ? 0 : static_cast<size_t>(c.index);
  switch (c.problem) {
    case InputProblem::kNotFinite:
      if (c.field == InputField::kTargetPose || c.field == InputField::kTargetVelocity)
        return f.reject(SEMSAFE_ERR_NOT_FINITE, command_out, n_out, "nominal.targets[%zu] position/velocity is not finite", i);
      if (c.field == InputField::kTargetRotation)
        return f.reject(SEMSAFE_ERR_NOT_FINITE, command_out, n_out, "nominal.targets[%zu].rotation is not finite", i);
      return f.reject(SEMSAFE_ERR_NOT_FINITE, command_out, n_out, "%s[%zu] is not finite", semsafe::input_field_name(c.field), i);
    case InputProblem::kOutOfRange:
      if (c.field == InputField::kQd)
        return f.reject(SEMSAFE_ERR_INVALID_ARGUMENT, command_out, n_out,
                        "qd[%zu] = %g rad/s is beyond twice the joint's velocity limit (|qd| <= %g): not a physical state", i, c.value,
                        c.limit_hi);
      return f.reject(SEMSAFE_ERR_INVALID_ARGUMENT, command_out, n_out, "q[%zu] = %g rad is outside its range [%g, %g]", i, c.value,
                      c.limit_lo, c.limit_hi);
    case InputProblem::kNotRotation:
      return f.reject(SEMSAFE_ERR_INVALID_ARGUMENT, command_out, n_out,
                      "nominal.targets[%zu].rotation is not a rotation matrix (orthonormal, det +1, row-major)", i);
    case InputProblem::kSize:
      return f.reject(SEMSAFE_ERR_SIZE_MISMATCH, command_out, n_out, "%s has %g entries, the cell has %g joints",
                      semsafe::input_field_name(c.field), c.value, c.limit_hi);
    case InputProblem::kResult:
      return f.reject(SEMSAFE_ERR_INVALID_ARGUMENT, command_out, n_out,
                      "the step produced a non-finite command from this input (the braking command is returned)");
    case InputProblem::kNone: break;
  }
  return f.reject(SEMSAFE_ERR_INVALID_ARGUMENT, command_out, n_out, "the filter rejected the input");
}

}  // namespace

extern "C" {

semsafe_status_t semsafe_filter_step(semsafe_filter_t* f_, const double* q, const double* qd, size_t n,
                                     const semsafe_nominal_t* nominal, double* command_out, size_t n_out) {
  auto* f = H(f_);
  if (f == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  const size_t dof = f->n();
  // what a rejection before the core may brake with (arrays of the cell's length only)
  f->step_q = n == dof ? q : nullptr;
  f->step_qd = n == dof ? qd : nullptr;
  f->core_braked = false;
  if (command_out == nullptr) return f->reject(SEMSAFE_ERR_NULL_ARGUMENT, nullptr, 0, "command_out is NULL");
  if (n_out != dof)
    return f->reject(SEMSAFE_ERR_SIZE_MISMATCH, command_out, n_out, "n_out = %zu, the cell has %zu joints", n_out, dof);
  if (q == nullptr || qd == nullptr || nominal == nullptr)
    return f->reject(SEMSAFE_ERR_NULL_ARGUMENT, command_out, n_out, "%s is NULL",
                     q == nullptr ? "q" : qd == nullptr ? "qd" : "nominal");
  if (nominal->struct_size < kNominalV1)
    return f->reject(SEMSAFE_ERR_INVALID_ARGUMENT, command_out, n_out,
                     "nominal.struct_size %u is smaller than the oldest layout (%u)", nominal->struct_size, kNominalV1);
  if (nominal->struct_size > kMaxStructSize)
    return f->reject(SEMSAFE_ERR_INVALID_ARGUMENT, command_out, n_out, "nominal.struct_size %u is not a layout size (at most %u)",
                     nominal->struct_size, kMaxStructSize);
  if (const std::size_t at = unknown_tail_byte(*nominal); at != 0)
    return f->reject(SEMSAFE_ERR_INVALID_ARGUMENT, command_out, n_out,
                     "nominal.struct_size %u is larger than this library's layout (%zu bytes) and byte %zu of the unknown tail is set",
                     nominal->struct_size, sizeof(semsafe_nominal_t), at);
  if (n != dof) return f->reject(SEMSAFE_ERR_SIZE_MISMATCH, command_out, n_out, "n = %zu, the cell has %zu joints", n, dof);
  semsafe::Nominal* nom = nullptr;
  if (const semsafe_status_t st = marshal_nominal(*f, *nominal, command_out, n_out, nom); st != SEMSAFE_OK) return st;
  const auto N = static_cast<Eigen::Index>(dof);
  const Eigen::Map<const Eigen::VectorXd> qm(q, N), qdm(qd, N);
  Eigen::Map<Eigen::VectorXd> cm(command_out, N);
  const semsafe::StepStatus core = f->filter.step(qm, qdm, *nom, cm);
  if (core == semsafe::StepStatus::kProtectiveStop) {
    f->last_status = SEMSAFE_ERR_PROTECTIVE_STOP;
    format(f->last_error, sizeof f->last_error,
           "semsafe_filter_step: a protective stop is latched (%d consecutive rejected steps); the command brakes until "
           "semsafe_filter_reset_protective_stop()",
           f->filter.diagnostics().consecutive_rejections);
    return SEMSAFE_ERR_PROTECTIVE_STOP;
  }
  if (core != semsafe::StepStatus::kOk) {
    f->core_braked = true;  // the core wrote the braking command and counted the rejection
    return reject_input(*f, f->filter.input_check(), command_out, n_out);
  }
  f->last_status = SEMSAFE_OK;
  f->last_error[0] = '\0';
  ++f->steps;
  return SEMSAFE_OK;
}

semsafe_status_t semsafe_filter_reset_protective_stop(semsafe_filter_t* f_) {
  auto* f = H(f_);
  if (f == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  f->filter.reset_protective_stop();
  f->last_error[0] = '\0';
  return SEMSAFE_OK;
}

semsafe_status_t semsafe_filter_get_diagnostics(const semsafe_filter_t* f_, semsafe_diagnostics_t* out) {
  auto* f = H(f_);
  if (f == nullptr || out == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  if (out->struct_size < kDiagnosticsV1)
    return report(f->last_error, sizeof f->last_error, SEMSAFE_ERR_INVALID_ARGUMENT, "semsafe_filter_get_diagnostics: out->struct_size %u is smaller than the oldest layout (%u)",
                  out->struct_size, kDiagnosticsV1);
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
  full.scene_age_s = f->scene != nullptr ? f->scene->buffer.age_s(f->scene->buffer.now_s()) : std::numeric_limits<double>::infinity();
  full.semantic_rows = f->steps > 0 ? d.semantic_rows : 0;
  full.reduced_mode = f->steps > 0 && d.reduced_mode ? 1 : 0;
  full.acceleration_relaxed = f->steps > 0 && d.acceleration_relaxed ? 1 : 0;
  full.semantic_rows_dropped = f->steps > 0 ? d.semantic_rows_dropped : 0;
  full.plant_lagging = f->steps > 0 && accepted && d.plant_lagging ? 1 : 0;
  full.tracking_error = f->steps > 0 ? d.tracking_error : 0.0;
  full.protective_stop = d.protective_stop ? 1 : 0;
  full.consecutive_rejections = d.consecutive_rejections;
  full.braking = d.braking ? 1 : 0;
  full.budget_exhausted = f->steps > 0 && accepted && d.budget_exhausted ? 1 : 0;
  full.budget_exhaustions = d.budget_exhaustions;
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
  if (f->steps == 0) return report(f->last_error, sizeof f->last_error, SEMSAFE_ERR_WRONG_STATE, "semsafe_filter_row_info: no step yet");
  const semsafe::RowSet& rs = f->filter.rows();
  if (row >= static_cast<size_t>(rs.size))
    return report(f->last_error, sizeof f->last_error, SEMSAFE_ERR_INVALID_ARGUMENT, "semsafe_filter_row_info: row %zu, the last step had %d rows", row, rs.size);
  if (category != nullptr) *category = static_cast<semsafe_category_t>(rs.category[row]);
  if (h != nullptr) *h = rs.h[static_cast<Eigen::Index>(row)];
  return SEMSAFE_OK;
}

semsafe_status_t semsafe_filter_nominal_command(const semsafe_filter_t* f_, double* out, size_t n) {
  auto* f = H(f_);
  if (f == nullptr || out == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  if (n != f->n()) return report(f->last_error, sizeof f->last_error, SEMSAFE_ERR_SIZE_MISMATCH, "semsafe_filter_nominal_command: n = %zu, the cell has %zu joints", n, f->n());
  if (f->steps == 0) return report(f->last_error, sizeof f->last_error, SEMSAFE_ERR_WRONG_STATE, "semsafe_filter_nominal_command: no accepted step yet");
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
    const semsafe::FilterCapacity& cap = f->filter.capacity();
    const char* fixed = nullptr;
    if (in.max_rows != cap.max_rows) fixed = "max_rows";
    else if (in.within_arm_min_separation != cap.within_arm_min_separation) fixed = "within_arm_min_separation";
    else if (in.qp_max_iterations != cap.qp_max_iterations) fixed = "qp_max_iterations";
    else if (static_cast<std::size_t>(settings->max_obstacles) != f->max_obstacles) fixed = "max_obstacles";
    else if (static_cast<std::size_t>(settings->max_moving_obstacles) != f->max_moving) fixed = "max_moving_obstacles";
    else if (SEMSAFE_HAS_FIELD(semsafe_filter_settings_t, settings->struct_size, max_semantic_rows) &&
             in.max_semantic_rows != cap.max_semantic_rows)
      fixed = "max_semantic_rows";
    else if (SEMSAFE_HAS_FIELD(semsafe_filter_settings_t, settings->struct_size, step_budget_s) && in.step_budget_s != cap.step_budget_s)
      fixed = "step_budget_s";
    else if (SEMSAFE_HAS_FIELD(semsafe_filter_settings_t, settings->struct_size, qp_work_budget) && in.qp_work_budget != cap.qp_work_budget)
      fixed = "qp_work_budget";
    if (fixed != nullptr)
      fail(SEMSAFE_ERR_INVALID_ARGUMENT, std::string("semsafe_filter_update_settings: settings.") + fixed +
                                             " is fixed at creation and cannot change between steps");
    // every run-time setting; the C++-only fields (reduced_mode, exact drift distance, task force
    // bound) stay
    semsafe::FilterGains& cur = f->filter.settings();
    const bool reduced = cur.reduced_mode;
    const double drift = cur.exact_drift_distance_m, force = cur.task_force_max_N;
    cur = static_cast<const semsafe::FilterGains&>(in);
    cur.reduced_mode = reduced;
    cur.exact_drift_distance_m = drift;
    cur.task_force_max_N = force;
  });
}

semsafe_status_t semsafe_filter_get_settings(const semsafe_filter_t* f_, semsafe_filter_settings_t* out) {
  auto* f = H(f_);
  if (f == nullptr || out == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  if (out->struct_size < kFilterSettingsV1)
    return report(f->last_error, sizeof f->last_error, SEMSAFE_ERR_INVALID_ARGUMENT, "semsafe_filter_get_settings: out->struct_size %u is smaller than the oldest layout (%u)",
                  out->struct_size, kFilterSettingsV1);
  const uint32_t size = out->struct_size;
  const semsafe_filter_settings_t full = to_c(f->filter.current_settings(), f->max_obstacles, f->max_moving);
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
  if (n != f->n() || n_out != f->n()) return err(SEMSAFE_ERR_SIZE_MISMATCH, "n = %zu, n_out = %zu, the cell has %zu joints", n, n_out, f->n());
  for (size_t i = 0; i < n; ++i)
    if (!std::isfinite(q[i])) return err(SEMSAFE_ERR_NOT_FINITE, "q[%zu] is not finite", i);
  const semsafe::Cell& cell = f->filter.cell();
  const semsafe::JointLayout& L = f->layout();
  const auto N = static_cast<Eigen::Index>(n);
  const Eigen::Map<const Eigen::VectorXd> qm(q, N);
  Eigen::Map<Eigen::VectorXd> tm(torque_out, N);
  for (int a = 0; a < L.arms(); ++a)
    L.arm(tm, a) = semsafe::gravity(cell.robots[static_cast<std::size_t>(a)].model, f->gravity_ws[static_cast<std::size_t>(a)], L.arm(qm, a));
  f->last_error[0] = '\0';
  return SEMSAFE_OK;
}

}  // extern "C"
