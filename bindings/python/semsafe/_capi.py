"""ctypes declarations of capi/semsafe.h (kept in step with the header by tests/test_semsafe.py,
which compares struct sizes and the exported function list against the library)."""
import ctypes
import os
import pathlib
from ctypes import (POINTER, Structure, c_char, c_char_p, c_double, c_int, c_int32, c_size_t,
                    c_uint32, c_uint64, c_void_p)

# The header version this binding was written against (SEMSAFE_VERSION_* in semsafe.h).
HEADER_VERSION_MAJOR, HEADER_VERSION_MINOR, HEADER_VERSION_PATCH = 0, 1, 0
HEADER_VERSION_NUMBER = HEADER_VERSION_MAJOR * 10000 + HEADER_VERSION_MINOR * 100 + HEADER_VERSION_PATCH
HEADER_ABI_VERSION = 1

# Status codes (semsafe_status_t)
OK = 0
ERR_NULL_ARGUMENT = 1
ERR_INVALID_ARGUMENT = 2
ERR_SIZE_MISMATCH = 3
ERR_NOT_FINITE = 4
ERR_PARSE = 5
ERR_IO = 6
ERR_CAPACITY = 7
ERR_INTERNAL = 8
ERR_OUT_OF_MEMORY = 9
ERR_WRONG_STATE = 10
ERR_PROTECTIVE_STOP = 11

CATEGORY_COUNT = 4


class UrdfOptions(Structure):
    _fields_ = [("struct_size", c_uint32), ("acceleration_limit", c_double), ("armature", c_double),
                ("base_link", c_char_p)]


class ClassK(Structure):
    _fields_ = [("gamma", c_double), ("gamma1", c_double), ("gamma2", c_double)]


class FilterSettings(Structure):
    _fields_ = [("struct_size", c_uint32), ("period_s", c_double), ("margin_self_m", c_double),
                ("margin_env_m", c_double), ("within_arm_min_separation", c_int32),
                ("class_k", ClassK * CATEGORY_COUNT), ("soft_rho", c_double), ("soft_activation", c_double),
                ("w_translation", c_double), ("w_rotation", c_double), ("w_joint", c_double),
                ("regularization", c_double), ("kp_task", c_double), ("kd_task", c_double),
                ("kp_vel_task", c_double), ("kp_joint", c_double), ("kd_joint", c_double),
                ("max_task_speed", c_double), ("qp_max_iterations", c_int32),
                ("sampled_data_correction", c_int32), ("max_rows", c_int32), ("max_obstacles", c_int32),
                ("max_moving_obstacles", c_int32),
                # appended in 0.1 (scene API)
                ("speed_blend_per_m", c_double), ("semantic_robustness_m", c_double),
                ("max_semantic_rows", c_int32),
                # appended in 0.1
                ("semantic_speed_robustness", c_double),
                # appended in 0.1
                ("velocity_tracking_time_s", c_double),
                # appended in 0.1
                ("protective_stop_after", c_int32), ("brake_damping", c_double),
                # appended in 0.1
                ("step_budget_s", c_double), ("qp_work_budget", c_int32),
                # appended in 0.1
                ("model_mass_error", c_double), ("model_payload_kg", c_double),
                ("model_viscous_friction", c_double), ("model_observer_time_s", c_double),
                ("model_observer_residual", c_double)]


class Obstacle(Structure):
    _fields_ = [("vertices", POINTER(c_double)), ("vertex_count", c_size_t), ("name", c_char_p)]


class MovingSphere(Structure):
    _fields_ = [("center", c_double * 3), ("radius", c_double), ("velocity", c_double * 3), ("name", c_char_p)]


class Environment(Structure):
    _fields_ = [("struct_size", c_uint32), ("table", c_int32), ("workspace_enabled", c_int32),
                ("workspace_min", c_double * 3), ("workspace_max", c_double * 3),
                ("obstacles", POINTER(Obstacle)), ("obstacle_count", c_size_t),
                ("moving", POINTER(MovingSphere)), ("moving_count", c_size_t)]


class TaskTarget(Structure):
    _fields_ = [("active", c_int32), ("rotation_kind", c_int32), ("position", c_double * 3),
                ("rotation", c_double * 9), ("quaternion", c_double * 4), ("linear_velocity", c_double * 3),
                ("angular_velocity", c_double * 3)]


class Nominal(Structure):
    _fields_ = [("struct_size", c_uint32), ("source", c_int32), ("joint_command", POINTER(c_double)),
                ("joint_command_size", c_size_t), ("targets", POINTER(TaskTarget)), ("target_count", c_size_t),
                ("posture", POINTER(c_double)), ("posture_size", c_size_t)]


class Diagnostics(Structure):
    _fields_ = [("struct_size", c_uint32), ("step_status", c_int32), ("outcome", c_int32),
                ("h_min", c_double * CATEGORY_COUNT), ("rows", c_int32), ("active_rows", c_int32),
                ("slack_max", c_double), ("slack_sum", c_double), ("qp_status", c_int32),
                ("qp_iterations", c_int32), ("compute_time_s", c_double), ("correction_norm", c_double),
                ("steps", c_uint64), ("rejected_steps", c_uint64),
                # appended in 0.1 (scene API)
                ("scene_attached", c_int32), ("scene_stale", c_int32), ("scene_sequence", c_uint64),
                ("scene_age_s", c_double), ("semantic_rows", c_int32), ("reduced_mode", c_int32),
                ("acceleration_relaxed", c_int32), ("semantic_rows_dropped", c_int32),
                # appended in 0.1
                ("plant_lagging", c_int32), ("tracking_error", c_double),
                # appended in 0.1
                ("protective_stop", c_int32), ("consecutive_rejections", c_int32), ("braking", c_int32),
                # appended in 0.1
                ("budget_exhausted", c_int32), ("budget_exhaustions", c_uint64)]


ATTRIBUTES = ("electronic", "fragile", "liquid", "hot", "sharp", "dense", "human", "container", "target", "food",
              "flammable", "soft")  # bit i = SEMSAFE_ATTR_<NAME>
SHAPE_BOX, SHAPE_VERTICES = 0, 1
RULE_KINDS = {"keep_out": 0, "not_above": 1, "keep_upright": 2, "speed_near": 3}
SUBJECT_KINDS = {"tool": 0, "links": 1, "held_object": 2}


class SceneSettings(Structure):
    _fields_ = [("struct_size", c_uint32), ("max_objects", c_int32), ("max_rules", c_int32), ("max_age_s", c_double),
                ("builtin_rules", c_int32)]


class SceneObject(Structure):
    _fields_ = [("id", c_char_p), ("label", c_char_p), ("attributes", c_uint32), ("shape", c_int32),
                ("position", c_double * 3), ("rotation", c_double * 9), ("box_size", c_double * 3),
                ("vertices", POINTER(c_double)), ("vertex_count", c_size_t), ("up_axis", c_double * 3),
                ("mass_kg", c_double)]


class Grasp(Structure):
    _fields_ = [("arm", c_int32), ("object", c_int32), ("position", c_double * 3), ("rotation", c_double * 9)]


class Rule(Structure):
    _fields_ = [("kind", c_int32), ("subject_kind", c_int32), ("arm", c_int32), ("object", c_int32),
                ("links", c_uint64), ("margin_m", c_double), ("max_tilt_rad", c_double), ("radius_m", c_double),
                ("v_max_mps", c_double)]


class LimitSet(Structure):
    _fields_ = [("tcp_speed_mps", c_double), ("elbow_speed_mps", c_double), ("momentum_kgmps", c_double)]


class TriggerPlane(Structure):
    _fields_ = [("normal", c_double * 3), ("offset", c_double), ("arm_mask", c_uint32), ("name", c_char_p)]


ALL_ARMS = 0xFFFFFFFF


class SafetyLimits(Structure):
    _fields_ = [("struct_size", c_uint32), ("normal", LimitSet), ("reduced", LimitSet),
                ("triggers", POINTER(TriggerPlane)), ("trigger_count", c_size_t)]


class SceneDesc(Structure):
    _fields_ = [("struct_size", c_uint32), ("objects", POINTER(SceneObject)), ("object_count", c_size_t),
                ("grasps", POINTER(Grasp)), ("grasp_count", c_size_t), ("rules", POINTER(Rule)),
                ("rule_count", c_size_t), ("stamp_s", c_double),
                # appended in 0.1
                ("safety_limits", POINTER(SafetyLimits))]


class StalePolicy(Structure):
    _fields_ = [("struct_size", c_uint32), ("extra_margin_m", c_double), ("speed_scale", c_double),
                ("force_reduced_limits", c_int32), ("tcp_speed_max_mps", c_double), ("elbow_speed_max_mps", c_double),
                ("momentum_max_kgmps", c_double), ("deceleration_mps2", c_double), ("object_speed_mps", c_double),
                ("margin_growth_max_m", c_double)]


class SimSettings(Structure):
    _fields_ = [("struct_size", c_uint32), ("control_period_s", c_double), ("max_substep_s", c_double),
                ("integrator", c_int32), ("hard_stops", c_int32), ("actuation", c_int32),
                ("velocity_bandwidth_rad_s", c_double)]


def _candidates():
    env = os.environ.get("SEMSAFE_LIBRARY")
    if env:
        yield env
        return
    here = pathlib.Path(__file__).resolve().parent
    for name in sorted(here.glob("libsemsafe.so*")):
        yield str(name)
    import ctypes.util
    found = ctypes.util.find_library("semsafe")
    if found:
        yield found
    yield "libsemsafe.so.0"
    yield "libsemsafe.so"


def load_library():
    """Finds libsemsafe.so: $SEMSAFE_LIBRARY, then next to this package, then the system loader."""
    errors = []
    for cand in _candidates():
        try:
            return ctypes.CDLL(cand), cand
        except OSError as e:
            errors.append(f"{cand}: {e}")
    raise ImportError("semsafe: cannot load libsemsafe.so (set SEMSAFE_LIBRARY to its path): " + "; ".join(errors))


DP = POINTER(c_double)
H = c_void_p  # every handle is an opaque pointer
ERRBUF = POINTER(c_char)

# name: (restype, argtypes)
PROTOTYPES = {
    "semsafe_version": (c_uint32, []),
    "semsafe_version_string": (c_char_p, []),
    "semsafe_abi_version": (c_uint32, []),
    "semsafe_status_string": (c_char_p, [c_int]),
    "semsafe_capabilities": (c_uint32, []),
    "semsafe_urdf_options_default": (None, [POINTER(UrdfOptions)]),
    "semsafe_model_load_json_file": (c_int, [c_char_p, POINTER(H), ERRBUF, c_size_t]),
    "semsafe_model_load_urdf_file": (c_int, [c_char_p, POINTER(UrdfOptions), POINTER(H), ERRBUF, c_size_t]),
    "semsafe_model_load_urdf_string": (c_int, [c_char_p, POINTER(UrdfOptions), POINTER(H), ERRBUF, c_size_t]),
    "semsafe_model_destroy": (None, [H]),
    "semsafe_model_dof": (c_int, [H, POINTER(c_size_t)]),
    "semsafe_model_name": (c_char_p, [H]),
    "semsafe_cell_load_file": (c_int, [c_char_p, POINTER(H), ERRBUF, c_size_t]),
    "semsafe_cell_from_model": (c_int, [H, c_double, POINTER(H), ERRBUF, c_size_t]),
    "semsafe_cell_destroy": (None, [H]),
    "semsafe_cell_dof": (c_int, [H, POINTER(c_size_t)]),
    "semsafe_cell_arm_count": (c_int, [H, POINTER(c_size_t)]),
    "semsafe_cell_arm_info": (c_int, [H, c_size_t, POINTER(c_size_t), POINTER(c_size_t)]),
    "semsafe_cell_arm_name": (c_char_p, [H, c_size_t]),
    "semsafe_cell_joint_limits": (c_int, [H, DP, DP, DP, DP, c_size_t]),
    "semsafe_category_name": (c_char_p, [c_int]),
    "semsafe_filter_settings_default": (None, [POINTER(FilterSettings)]),
    "semsafe_environment_default": (None, [POINTER(Environment)]),
    "semsafe_filter_create": (c_int, [H, c_int, POINTER(FilterSettings), POINTER(Environment), POINTER(H), ERRBUF,
                                      c_size_t]),
    "semsafe_filter_destroy": (None, [H]),
    "semsafe_filter_set_environment": (c_int, [H, POINTER(Environment)]),
    "semsafe_filter_last_error": (c_char_p, [H]),
    "semsafe_filter_dof": (c_int, [H, POINTER(c_size_t)]),
    "semsafe_nominal_default": (None, [POINTER(Nominal)]),
    "semsafe_task_target_set": (None, [POINTER(TaskTarget), DP, DP]),
    "semsafe_filter_step": (c_int, [H, DP, DP, c_size_t, POINTER(Nominal), DP, c_size_t]),
    "semsafe_filter_reset_protective_stop": (c_int, [H]),
    "semsafe_filter_get_diagnostics": (c_int, [H, POINTER(Diagnostics)]),
    "semsafe_filter_active_row_name": (c_char_p, [H, c_size_t]),
    "semsafe_filter_row_name": (c_char_p, [H, c_size_t]),
    "semsafe_filter_row_info": (c_int, [H, c_size_t, POINTER(c_int), DP]),
    "semsafe_filter_nominal_command": (c_int, [H, DP, c_size_t]),
    "semsafe_filter_update_settings": (c_int, [H, POINTER(FilterSettings)]),
    "semsafe_filter_get_settings": (c_int, [H, POINTER(FilterSettings)]),
    "semsafe_filter_set_reduced_mode": (c_int, [H, c_int32]),
    "semsafe_filter_gravity": (c_int, [H, DP, c_size_t, DP, c_size_t]),
    "semsafe_steady_time_s": (c_double, []),
    "semsafe_scene_settings_default": (None, [POINTER(SceneSettings)]),
    "semsafe_scene_create": (c_int, [H, POINTER(SceneSettings), POINTER(H), ERRBUF, c_size_t]),
    "semsafe_scene_destroy": (None, [H]),
    "semsafe_scene_last_error": (c_char_p, [H]),
    "semsafe_scene_set_json": (c_int, [H, c_char_p, c_char_p, c_double]),
    "semsafe_scene_object_default": (None, [POINTER(SceneObject), c_char_p]),
    "semsafe_safety_limits_default": (None, [POINTER(SafetyLimits)]),
    "semsafe_scene_desc_default": (None, [POINTER(SceneDesc)]),
    "semsafe_scene_set": (c_int, [H, POINTER(SceneDesc)]),
    "semsafe_scene_published_count": (c_int, [H, POINTER(c_uint64)]),
    "semsafe_scene_set_max_age": (c_int, [H, c_double]),
    "semsafe_scene_rule_count": (c_int, [H, POINTER(c_size_t)]),
    "semsafe_scene_rule_name": (c_char_p, [H, c_size_t]),
    "semsafe_stale_policy_default": (None, [POINTER(StalePolicy)]),
    "semsafe_filter_attach_scene": (c_int, [H, H, POINTER(StalePolicy)]),
    "semsafe_sim_settings_default": (None, [POINTER(SimSettings)]),
    "semsafe_sim_create": (c_int, [H, POINTER(SimSettings), POINTER(H), ERRBUF, c_size_t]),
    "semsafe_sim_destroy": (None, [H]),
    "semsafe_sim_last_error": (c_char_p, [H]),
    "semsafe_sim_set_state": (c_int, [H, DP, DP, c_size_t]),
    "semsafe_sim_get_state": (c_int, [H, DP, DP, c_size_t]),
    "semsafe_sim_set_command": (c_int, [H, DP, c_size_t]),
    "semsafe_sim_step": (c_int, [H, c_double]),
    "semsafe_sim_time": (c_int, [H, DP]),
    "semsafe_sim_tcp_pose": (c_int, [H, c_size_t, DP, DP]),
    "semsafe_sim_events": (c_int, [H, c_size_t, POINTER(c_uint32)]),
}


def bind(lib):
    for name, (res, args) in PROTOTYPES.items():
        fn = getattr(lib, name)  # AttributeError here: the library is older than this binding
        fn.restype = res
        fn.argtypes = args
    return lib
