//! Raw declarations of `capi/semsafe.h` (hand-written: no bindgen offline). Layouts are checked
//! against the library's `*_default()` fillers in this crate's tests; the function list is kept
//! in step with the header by `tests/capi/check_exports.cmake` (header ↔ library) and the
//! `every_function_links` test here (this file ↔ library).
#![allow(non_camel_case_types)]
use std::os::raw::{c_char, c_double, c_int};

pub type semsafe_status_t = c_int;
pub const SEMSAFE_OK: semsafe_status_t = 0;
pub const SEMSAFE_ERR_NULL_ARGUMENT: semsafe_status_t = 1;
pub const SEMSAFE_ERR_INVALID_ARGUMENT: semsafe_status_t = 2;
pub const SEMSAFE_ERR_SIZE_MISMATCH: semsafe_status_t = 3;
pub const SEMSAFE_ERR_NOT_FINITE: semsafe_status_t = 4;
pub const SEMSAFE_ERR_PARSE: semsafe_status_t = 5;
pub const SEMSAFE_ERR_IO: semsafe_status_t = 6;
pub const SEMSAFE_ERR_CAPACITY: semsafe_status_t = 7;
pub const SEMSAFE_ERR_INTERNAL: semsafe_status_t = 8;
pub const SEMSAFE_ERR_OUT_OF_MEMORY: semsafe_status_t = 9;
pub const SEMSAFE_ERR_WRONG_STATE: semsafe_status_t = 10;
pub const SEMSAFE_ERR_PROTECTIVE_STOP: semsafe_status_t = 11;

pub const SEMSAFE_VERSION_MAJOR: u32 = 0;
pub const SEMSAFE_VERSION_MINOR: u32 = 1;
pub const SEMSAFE_VERSION_PATCH: u32 = 0;
pub const SEMSAFE_VERSION_NUMBER: u32 = SEMSAFE_VERSION_MAJOR * 10000 + SEMSAFE_VERSION_MINOR * 100 + SEMSAFE_VERSION_PATCH;
pub const SEMSAFE_ABI_VERSION: u32 = 1;
pub const SEMSAFE_CATEGORY_COUNT: usize = 4;

pub const SEMSAFE_LEVEL_VELOCITY: c_int = 0;
pub const SEMSAFE_LEVEL_TORQUE: c_int = 1;
pub const SEMSAFE_NOMINAL_TASK_TARGETS: i32 = 0;
pub const SEMSAFE_NOMINAL_JOINT_COMMAND: i32 = 1;
pub const SEMSAFE_ROTATION_MATRIX: i32 = 0;
pub const SEMSAFE_ROTATION_QUATERNION: i32 = 1;
pub const SEMSAFE_ACTUATION_TORQUE: i32 = 0;
pub const SEMSAFE_ACTUATION_VELOCITY: i32 = 1;
pub const SEMSAFE_ACTUATION_POSITION: i32 = 2;

#[repr(C)]
pub struct semsafe_model_t {
    _private: [u8; 0],
}
#[repr(C)]
pub struct semsafe_cell_t {
    _private: [u8; 0],
}
#[repr(C)]
pub struct semsafe_filter_t {
    _private: [u8; 0],
}
#[repr(C)]
pub struct semsafe_sim_t {
    _private: [u8; 0],
}

#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct semsafe_urdf_options_t {
    pub struct_size: u32,
    pub acceleration_limit: c_double,
    pub armature: c_double,
    pub base_link: *const c_char,
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
pub struct semsafe_class_k_t {
    pub gamma: c_double,
    pub gamma1: c_double,
    pub gamma2: c_double,
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
pub struct semsafe_filter_settings_t {
    pub struct_size: u32,
    pub period_s: c_double,
    pub margin_self_m: c_double,
    pub margin_env_m: c_double,
    pub within_arm_min_separation: i32,
    pub class_k: [semsafe_class_k_t; SEMSAFE_CATEGORY_COUNT],
    pub soft_rho: c_double,
    pub soft_activation: c_double,
    pub w_translation: c_double,
    pub w_rotation: c_double,
    pub w_joint: c_double,
    pub regularization: c_double,
    pub kp_task: c_double,
    pub kd_task: c_double,
    pub kp_vel_task: c_double,
    pub kp_joint: c_double,
    pub kd_joint: c_double,
    pub max_task_speed: c_double,
    pub qp_max_iterations: i32,
    pub sampled_data_correction: i32,
    pub max_rows: i32,
    pub max_obstacles: i32,
    pub max_moving_obstacles: i32,
    // appended in 0.1 (scene API)
    pub speed_blend_per_m: c_double,
    pub semantic_robustness_m: c_double,
    pub max_semantic_rows: i32,
    // appended in 0.1
    pub semantic_speed_robustness: c_double,
    // appended in 0.1
    pub velocity_tracking_time_s: c_double,
    // appended in 0.1
    pub protective_stop_after: i32,
    pub brake_damping: c_double,
    // appended in 0.1
    pub step_budget_s: c_double,
    pub qp_work_budget: i32,
    // appended in 0.1
    pub model_mass_error: c_double,
    pub model_payload_kg: c_double,
    pub model_viscous_friction: c_double,
    pub model_observer_time_s: c_double,
    pub model_observer_residual: c_double,
}

#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct semsafe_obstacle_t {
    pub vertices: *const c_double,
    pub vertex_count: usize,
    pub name: *const c_char,
}

#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct semsafe_moving_sphere_t {
    pub center: [c_double; 3],
    pub radius: c_double,
    pub velocity: [c_double; 3],
    pub name: *const c_char,
}

#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct semsafe_environment_t {
    pub struct_size: u32,
    pub table: i32,
    pub workspace_enabled: i32,
    pub workspace_min: [c_double; 3],
    pub workspace_max: [c_double; 3],
    pub obstacles: *const semsafe_obstacle_t,
    pub obstacle_count: usize,
    pub moving: *const semsafe_moving_sphere_t,
    pub moving_count: usize,
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
pub struct semsafe_task_target_t {
    pub active: i32,
    pub rotation_kind: i32,
    pub position: [c_double; 3],
    pub rotation: [c_double; 9],
    pub quaternion: [c_double; 4],
    pub linear_velocity: [c_double; 3],
    pub angular_velocity: [c_double; 3],
}

#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct semsafe_nominal_t {
    pub struct_size: u32,
    pub source: i32,
    pub joint_command: *const c_double,
    pub joint_command_size: usize,
    pub targets: *const semsafe_task_target_t,
    pub target_count: usize,
    pub posture: *const c_double,
    pub posture_size: usize,
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
pub struct semsafe_diagnostics_t {
    pub struct_size: u32,
    pub step_status: i32,
    pub outcome: i32,
    pub h_min: [c_double; SEMSAFE_CATEGORY_COUNT],
    pub rows: i32,
    pub active_rows: i32,
    pub slack_max: c_double,
    pub slack_sum: c_double,
    pub qp_status: i32,
    pub qp_iterations: i32,
    pub compute_time_s: c_double,
    pub correction_norm: c_double,
    pub steps: u64,
    pub rejected_steps: u64,
    // appended in 0.1 (scene API)
    pub scene_attached: i32,
    pub scene_stale: i32,
    pub scene_sequence: u64,
    pub scene_age_s: c_double,
    pub semantic_rows: i32,
    pub reduced_mode: i32,
    pub acceleration_relaxed: i32,
    // appended in 0.1
    pub semantic_rows_dropped: i32,
    // appended in 0.1
    pub plant_lagging: i32,
    pub tracking_error: c_double,
    // appended in 0.1
    pub protective_stop: i32,
    pub consecutive_rejections: i32,
    pub braking: i32,
    // appended in 0.1
    pub budget_exhausted: i32,
    pub budget_exhaustions: u64,
}

pub enum semsafe_scene_t {}

pub const SEMSAFE_SHAPE_BOX: i32 = 0;
pub const SEMSAFE_SHAPE_VERTICES: i32 = 1;
pub const SEMSAFE_RULE_KEEP_OUT: i32 = 0;
pub const SEMSAFE_RULE_NOT_ABOVE: i32 = 1;
pub const SEMSAFE_RULE_KEEP_UPRIGHT: i32 = 2;
pub const SEMSAFE_RULE_SPEED_NEAR: i32 = 3;
pub const SEMSAFE_SUBJECT_TOOL: i32 = 0;
pub const SEMSAFE_SUBJECT_LINKS: i32 = 1;
pub const SEMSAFE_SUBJECT_HELD_OBJECT: i32 = 2;
pub const SEMSAFE_CAP_SCENE: u32 = 1 << 4;
pub const SEMSAFE_ATTR_ELECTRONIC: u32 = 1 << 0;
pub const SEMSAFE_ATTR_FRAGILE: u32 = 1 << 1;
pub const SEMSAFE_ATTR_LIQUID: u32 = 1 << 2;
pub const SEMSAFE_ATTR_HOT: u32 = 1 << 3;
pub const SEMSAFE_ATTR_SHARP: u32 = 1 << 4;
pub const SEMSAFE_ATTR_DENSE: u32 = 1 << 5;
pub const SEMSAFE_ATTR_HUMAN: u32 = 1 << 6;
pub const SEMSAFE_ATTR_CONTAINER: u32 = 1 << 7;
pub const SEMSAFE_ATTR_TARGET: u32 = 1 << 8;
pub const SEMSAFE_ATTR_FOOD: u32 = 1 << 9;
pub const SEMSAFE_ATTR_FLAMMABLE: u32 = 1 << 10;
pub const SEMSAFE_ATTR_SOFT: u32 = 1 << 11;

#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
pub struct semsafe_scene_settings_t {
    pub struct_size: u32,
    pub max_objects: i32,
    pub max_rules: i32,
    pub max_age_s: c_double,
    pub builtin_rules: i32,
}

#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct semsafe_scene_object_t {
    pub id: *const c_char,
    pub label: *const c_char,
    pub attributes: u32,
    pub shape: i32,
    pub position: [c_double; 3],
    pub rotation: [c_double; 9],
    pub box_size: [c_double; 3],
    pub vertices: *const c_double,
    pub vertex_count: usize,
    pub up_axis: [c_double; 3],
    pub mass_kg: c_double,
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
pub struct semsafe_grasp_t {
    pub arm: i32,
    pub object: i32,
    pub position: [c_double; 3],
    pub rotation: [c_double; 9],
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
pub struct semsafe_rule_t {
    pub kind: i32,
    pub subject_kind: i32,
    pub arm: i32,
    pub object: i32,
    pub links: u64,
    pub margin_m: c_double,
    pub max_tilt_rad: c_double,
    pub radius_m: c_double,
    pub v_max_mps: c_double,
}

#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct semsafe_limit_set_t {
    pub tcp_speed_mps: c_double,
    pub elbow_speed_mps: c_double,
    pub momentum_kgmps: c_double,
}

pub const SEMSAFE_ALL_ARMS: u32 = 0xffff_ffff;

#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct semsafe_trigger_plane_t {
    pub normal: [c_double; 3],
    pub offset: c_double,
    pub arm_mask: u32,
    pub name: *const c_char,
}

#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct semsafe_safety_limits_t {
    pub struct_size: u32,
    pub normal: semsafe_limit_set_t,
    pub reduced: semsafe_limit_set_t,
    pub triggers: *const semsafe_trigger_plane_t,
    pub trigger_count: usize,
}

#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct semsafe_scene_desc_t {
    pub struct_size: u32,
    pub objects: *const semsafe_scene_object_t,
    pub object_count: usize,
    pub grasps: *const semsafe_grasp_t,
    pub grasp_count: usize,
    pub rules: *const semsafe_rule_t,
    pub rule_count: usize,
    pub stamp_s: c_double,
    // appended in 0.1
    pub safety_limits: *const semsafe_safety_limits_t,
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
pub struct semsafe_stale_policy_t {
    pub struct_size: u32,
    pub extra_margin_m: c_double,
    pub speed_scale: c_double,
    pub force_reduced_limits: i32,
    pub tcp_speed_max_mps: c_double,
    pub elbow_speed_max_mps: c_double,
    pub momentum_max_kgmps: c_double,
    pub deceleration_mps2: c_double,
    pub object_speed_mps: c_double,
    pub margin_growth_max_m: c_double,
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
pub struct semsafe_sim_settings_t {
    pub struct_size: u32,
    pub control_period_s: c_double,
    pub max_substep_s: c_double,
    pub integrator: i32,
    pub hard_stops: i32,
    pub actuation: i32,
    pub velocity_bandwidth_rad_s: c_double,
}

extern "C" {
    pub fn semsafe_version() -> u32;
    pub fn semsafe_version_string() -> *const c_char;
    pub fn semsafe_abi_version() -> u32;
    pub fn semsafe_status_string(status: semsafe_status_t) -> *const c_char;
    pub fn semsafe_capabilities() -> u32;
    pub fn semsafe_urdf_options_default(options: *mut semsafe_urdf_options_t);
    pub fn semsafe_model_load_json_file(path: *const c_char, out: *mut *mut semsafe_model_t, err: *mut c_char, err_len: usize) -> semsafe_status_t;
    pub fn semsafe_model_load_urdf_file(path: *const c_char, options: *const semsafe_urdf_options_t, out: *mut *mut semsafe_model_t, err: *mut c_char, err_len: usize) -> semsafe_status_t;
    pub fn semsafe_model_load_urdf_string(xml: *const c_char, options: *const semsafe_urdf_options_t, out: *mut *mut semsafe_model_t, err: *mut c_char, err_len: usize) -> semsafe_status_t;
    pub fn semsafe_model_destroy(model: *mut semsafe_model_t);
    pub fn semsafe_model_dof(model: *const semsafe_model_t, dof: *mut usize) -> semsafe_status_t;
    pub fn semsafe_model_name(model: *const semsafe_model_t) -> *const c_char;
    pub fn semsafe_cell_load_file(path: *const c_char, out: *mut *mut semsafe_cell_t, err: *mut c_char, err_len: usize) -> semsafe_status_t;
    pub fn semsafe_cell_from_model(model: *const semsafe_model_t, table_height: c_double, out: *mut *mut semsafe_cell_t, err: *mut c_char, err_len: usize) -> semsafe_status_t;
    pub fn semsafe_cell_destroy(cell: *mut semsafe_cell_t);
    pub fn semsafe_cell_dof(cell: *const semsafe_cell_t, dof: *mut usize) -> semsafe_status_t;
    pub fn semsafe_cell_arm_count(cell: *const semsafe_cell_t, arms: *mut usize) -> semsafe_status_t;
    pub fn semsafe_cell_arm_info(cell: *const semsafe_cell_t, arm: usize, dof: *mut usize, offset: *mut usize) -> semsafe_status_t;
    pub fn semsafe_cell_arm_name(cell: *const semsafe_cell_t, arm: usize) -> *const c_char;
    pub fn semsafe_cell_joint_limits(cell: *const semsafe_cell_t, position_min: *mut c_double, position_max: *mut c_double, velocity_max: *mut c_double, torque_max: *mut c_double, n: usize) -> semsafe_status_t;
    pub fn semsafe_category_name(category: c_int) -> *const c_char;
    pub fn semsafe_filter_settings_default(settings: *mut semsafe_filter_settings_t);
    pub fn semsafe_environment_default(env: *mut semsafe_environment_t);
    pub fn semsafe_filter_create(cell: *const semsafe_cell_t, level: c_int, settings: *const semsafe_filter_settings_t, env: *const semsafe_environment_t, out: *mut *mut semsafe_filter_t, err: *mut c_char, err_len: usize) -> semsafe_status_t;
    pub fn semsafe_filter_destroy(filter: *mut semsafe_filter_t);
    pub fn semsafe_filter_set_environment(filter: *mut semsafe_filter_t, env: *const semsafe_environment_t) -> semsafe_status_t;
    pub fn semsafe_filter_last_error(filter: *const semsafe_filter_t) -> *const c_char;
    pub fn semsafe_filter_dof(filter: *const semsafe_filter_t, dof: *mut usize) -> semsafe_status_t;
    pub fn semsafe_nominal_default(nominal: *mut semsafe_nominal_t);
    pub fn semsafe_task_target_set(target: *mut semsafe_task_target_t, position: *const c_double, rotation_row_major: *const c_double);
    pub fn semsafe_filter_step(filter: *mut semsafe_filter_t, q: *const c_double, qd: *const c_double, n: usize, nominal: *const semsafe_nominal_t, command_out: *mut c_double, n_out: usize) -> semsafe_status_t;
    pub fn semsafe_filter_reset_protective_stop(filter: *mut semsafe_filter_t) -> semsafe_status_t;
    pub fn semsafe_filter_get_diagnostics(filter: *const semsafe_filter_t, out: *mut semsafe_diagnostics_t) -> semsafe_status_t;
    pub fn semsafe_filter_active_row_name(filter: *const semsafe_filter_t, k: usize) -> *const c_char;
    pub fn semsafe_filter_row_name(filter: *const semsafe_filter_t, row: usize) -> *const c_char;
    pub fn semsafe_filter_row_info(filter: *const semsafe_filter_t, row: usize, category: *mut c_int, h: *mut c_double) -> semsafe_status_t;
    pub fn semsafe_filter_nominal_command(filter: *const semsafe_filter_t, out: *mut c_double, n: usize) -> semsafe_status_t;
    pub fn semsafe_filter_update_settings(filter: *mut semsafe_filter_t, settings: *const semsafe_filter_settings_t) -> semsafe_status_t;
    pub fn semsafe_filter_get_settings(filter: *const semsafe_filter_t, out: *mut semsafe_filter_settings_t) -> semsafe_status_t;
    pub fn semsafe_filter_set_reduced_mode(filter: *mut semsafe_filter_t, reduced: i32) -> semsafe_status_t;
    pub fn semsafe_filter_gravity(filter: *mut semsafe_filter_t, q: *const c_double, n: usize, torque_out: *mut c_double, n_out: usize) -> semsafe_status_t;
    pub fn semsafe_steady_time_s() -> c_double;
    pub fn semsafe_scene_settings_default(settings: *mut semsafe_scene_settings_t);
    pub fn semsafe_scene_create(cell: *const semsafe_cell_t, settings: *const semsafe_scene_settings_t, out: *mut *mut semsafe_scene_t, err: *mut c_char, err_len: usize) -> semsafe_status_t;
    pub fn semsafe_scene_destroy(scene: *mut semsafe_scene_t);
    pub fn semsafe_scene_last_error(scene: *const semsafe_scene_t) -> *const c_char;
    pub fn semsafe_scene_set_json(scene: *mut semsafe_scene_t, scene_json: *const c_char, rules_json: *const c_char, stamp_s: c_double) -> semsafe_status_t;
    pub fn semsafe_scene_object_default(object: *mut semsafe_scene_object_t, id: *const c_char);
    pub fn semsafe_scene_desc_default(desc: *mut semsafe_scene_desc_t);
    pub fn semsafe_safety_limits_default(limits: *mut semsafe_safety_limits_t);
    pub fn semsafe_scene_set(scene: *mut semsafe_scene_t, desc: *const semsafe_scene_desc_t) -> semsafe_status_t;
    pub fn semsafe_scene_published_count(scene: *const semsafe_scene_t, count: *mut u64) -> semsafe_status_t;
    pub fn semsafe_scene_set_max_age(scene: *mut semsafe_scene_t, max_age_s: c_double) -> semsafe_status_t;
    pub fn semsafe_scene_rule_count(scene: *const semsafe_scene_t, count: *mut usize) -> semsafe_status_t;
    pub fn semsafe_scene_rule_name(scene: *const semsafe_scene_t, k: usize) -> *const c_char;
    pub fn semsafe_stale_policy_default(policy: *mut semsafe_stale_policy_t);
    pub fn semsafe_filter_attach_scene(filter: *mut semsafe_filter_t, scene: *mut semsafe_scene_t, policy: *const semsafe_stale_policy_t) -> semsafe_status_t;
    pub fn semsafe_sim_settings_default(settings: *mut semsafe_sim_settings_t);
    pub fn semsafe_sim_create(cell: *const semsafe_cell_t, settings: *const semsafe_sim_settings_t, out: *mut *mut semsafe_sim_t, err: *mut c_char, err_len: usize) -> semsafe_status_t;
    pub fn semsafe_sim_destroy(sim: *mut semsafe_sim_t);
    pub fn semsafe_sim_last_error(sim: *const semsafe_sim_t) -> *const c_char;
    pub fn semsafe_sim_set_state(sim: *mut semsafe_sim_t, q: *const c_double, qd: *const c_double, n: usize) -> semsafe_status_t;
    pub fn semsafe_sim_get_state(sim: *const semsafe_sim_t, q: *mut c_double, qd: *mut c_double, n: usize) -> semsafe_status_t;
    pub fn semsafe_sim_set_command(sim: *mut semsafe_sim_t, command: *const c_double, n: usize) -> semsafe_status_t;
    pub fn semsafe_sim_step(sim: *mut semsafe_sim_t, period_s: c_double) -> semsafe_status_t;
    pub fn semsafe_sim_time(sim: *const semsafe_sim_t, time_s: *mut c_double) -> semsafe_status_t;
    pub fn semsafe_sim_tcp_pose(sim: *const semsafe_sim_t, arm: usize, position: *mut c_double, rotation: *mut c_double) -> semsafe_status_t;
    pub fn semsafe_sim_events(sim: *const semsafe_sim_t, arm: usize, accumulated: *mut u32) -> semsafe_status_t;
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::mem::{size_of, MaybeUninit};

    #[test]
    fn layouts_match_the_library() {
        unsafe {
            let mut s = MaybeUninit::<semsafe_filter_settings_t>::zeroed();
            semsafe_filter_settings_default(s.as_mut_ptr());
            assert_eq!(s.assume_init().struct_size as usize, size_of::<semsafe_filter_settings_t>());
            let mut e = MaybeUninit::<semsafe_environment_t>::zeroed();
            semsafe_environment_default(e.as_mut_ptr());
            assert_eq!(e.assume_init().struct_size as usize, size_of::<semsafe_environment_t>());
            let mut n = MaybeUninit::<semsafe_nominal_t>::zeroed();
            semsafe_nominal_default(n.as_mut_ptr());
            assert_eq!(n.assume_init().struct_size as usize, size_of::<semsafe_nominal_t>());
            let mut m = MaybeUninit::<semsafe_sim_settings_t>::zeroed();
            semsafe_sim_settings_default(m.as_mut_ptr());
            assert_eq!(m.assume_init().struct_size as usize, size_of::<semsafe_sim_settings_t>());
            let mut u = MaybeUninit::<semsafe_urdf_options_t>::zeroed();
            semsafe_urdf_options_default(u.as_mut_ptr());
            assert_eq!(u.assume_init().struct_size as usize, size_of::<semsafe_urdf_options_t>());
        }
        unsafe {
            let mut s = MaybeUninit::<semsafe_scene_settings_t>::zeroed();
            semsafe_scene_settings_default(s.as_mut_ptr());
            assert_eq!(s.assume_init().struct_size as usize, size_of::<semsafe_scene_settings_t>());
            let mut d = MaybeUninit::<semsafe_scene_desc_t>::zeroed();
            semsafe_scene_desc_default(d.as_mut_ptr());
            assert_eq!(d.assume_init().struct_size as usize, size_of::<semsafe_scene_desc_t>());
            let mut l = MaybeUninit::<semsafe_safety_limits_t>::zeroed();
            semsafe_safety_limits_default(l.as_mut_ptr());
            let l = l.assume_init();
            assert_eq!(l.struct_size as usize, size_of::<semsafe_safety_limits_t>());
            assert!(l.normal.tcp_speed_mps.is_infinite() && l.reduced.momentum_kgmps.is_infinite());
            let mut p = MaybeUninit::<semsafe_stale_policy_t>::zeroed();
            semsafe_stale_policy_default(p.as_mut_ptr());
            assert_eq!(p.assume_init().struct_size as usize, size_of::<semsafe_stale_policy_t>());
        }
        assert_eq!(size_of::<semsafe_diagnostics_t>(), 192);
        assert_eq!(size_of::<semsafe_stale_policy_t>(), 8 * 10);
        assert_eq!(size_of::<semsafe_scene_object_t>(), 8 * 24);
        assert_eq!(size_of::<semsafe_rule_t>(), 56);
        assert_eq!(size_of::<semsafe_task_target_t>(), 8 + 8 * 22);
    }

    #[test]
    fn version_matches_the_header_copy() {
        unsafe {
            assert_eq!(semsafe_version(), SEMSAFE_VERSION_NUMBER);
            assert_eq!(semsafe_abi_version(), SEMSAFE_ABI_VERSION);
        }
    }
}
