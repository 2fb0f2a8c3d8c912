/* semsafe.h — the stable C ABI of semsafe (C99, also valid C++).
 *
 * Conventions (see capi/README.md)
 * - Every exported symbol starts with semsafe_, every type with semsafe_ and ends in _t, every
 *   constant with SEMSAFE_. Units are SI (m, rad, s, N, N·m); poses are in the world (cell) frame.
 * - Functions return a semsafe_status_t (did the call work). How a filter step came out (nominal
 *   passed, modified, slack, fallback) is a separate channel: semsafe_diagnostics_t.outcome.
 * - Handles are opaque; every create has a destroy, and destroy accepts NULL.
 * - Input structs begin with `uint32_t struct_size` (set it to sizeof(the struct) — the
 *   semsafe_*_default() fillers do); fields are only ever appended, so a program built against an
 *   older header keeps working. A struct_size smaller than the oldest known layout is rejected
 *   with SEMSAFE_ERR_INVALID_ARGUMENT. Array element structs (semsafe_obstacle_t,
 *   semsafe_moving_sphere_t, semsafe_task_target_t) are frozen: an extension gets a new type.
 *   A semsafe_*_default() filler writes the whole layout of the library's own version, so once a
 *   version is released its fillers never grow: a later release that appends fields to a struct
 *   adds a new filler for the longer layout and keeps the old one writing the old size. (Before
 *   the first release, 0.1, layouts still grow in place; the bindings track them in lockstep and
 *   check every layout size against the library in their tests.)
 * - Errors: each handle keeps the message of its last failed call (semsafe_*_last_error(), never
 *   NULL, "" after a successful call); loaders, which have no handle yet, also write the message
 *   into a caller buffer `err` of `err_len` bytes (both may be NULL/0; always NUL-terminated,
 *   truncated if needed). No C++ exception ever crosses this ABI.
 * - Thread safety: handles are not synchronised. A model or cell handle is immutable after loading
 *   and may be read from several threads at once; a filter or simulator handle must be used by one
 *   thread at a time (one filter per control thread). Distinct handles are independent. Functions
 *   without a handle are thread-safe.
 * - Allocation: every "[setup]" function may allocate (and may fail with SEMSAFE_ERR_OUT_OF_MEMORY);
 *   every "[rt]" function allocates nothing, takes no lock, performs no I/O and is bounded in time
 *   (semsafe_filter_step and the simulator calls among them; tests/capi proves it with a malloc
 *   interposer). "[writer]" functions (scene publication) may allocate and run on the one
 *   semantic-side thread, concurrently with the [rt] step of the filter the scene feeds.
 *
 * Bad input and the answer it gets (each row is a test in tests/capi):
 *   NULL handle or required pointer ............... SEMSAFE_ERR_NULL_ARGUMENT
 *   struct_size below the oldest layout ........... SEMSAFE_ERR_INVALID_ARGUMENT
 *   q/qd/command/nominal array length != model dof  SEMSAFE_ERR_SIZE_MISMATCH
 *   target count != arm count ..................... SEMSAFE_ERR_SIZE_MISMATCH
 *   NaN or Inf anywhere in an input ............... SEMSAFE_ERR_NOT_FINITE
 *   joint position outside its range (> 1e-6 rad)  SEMSAFE_ERR_INVALID_ARGUMENT
 *   non-orthonormal rotation / zero quaternion .... SEMSAFE_ERR_INVALID_ARGUMENT
 *   unknown enum value, non-positive period/gain .. SEMSAFE_ERR_INVALID_ARGUMENT
 *   missing / unreadable file ..................... SEMSAFE_ERR_IO
 *   malformed or invalid JSON / URDF .............. SEMSAFE_ERR_PARSE
 *   flat, non-finite or too large obstacle hull ... SEMSAFE_ERR_INVALID_ARGUMENT / NOT_FINITE / CAPACITY
 *   more obstacles than the declared capacity ..... SEMSAFE_ERR_CAPACITY
 *   arm index out of range ........................ SEMSAFE_ERR_INVALID_ARGUMENT
 *   run-time change of a creation-time capacity ... SEMSAFE_ERR_INVALID_ARGUMENT
 * Scenes (semsafe_scene_*; a rejected publication never replaces the current scene):
 *   NULL scene handle, JSON text, desc, object id or vertex array  SEMSAFE_ERR_NULL_ARGUMENT
 *   malformed JSON, unknown field/attribute/arm/object/link in JSON  SEMSAFE_ERR_PARSE
 *   NaN/Inf in an object or grasp pose, box size, rule parameter, stamp  SEMSAFE_ERR_NOT_FINITE
 *   more objects than max_objects, more active rules than max_rules  SEMSAFE_ERR_CAPACITY
 *   unknown rule kind, subject kind or shape kind . SEMSAFE_ERR_INVALID_ARGUMENT
 *   rule parameter out of range, object/arm index or link bit out of range  SEMSAFE_ERR_INVALID_ARGUMENT
 *   non-orthonormal pose rotation, zero up axis, duplicate id, double grasp  SEMSAFE_ERR_INVALID_ARGUMENT
 *   struct_size below the oldest layout (settings, desc, stale policy)  SEMSAFE_ERR_INVALID_ARGUMENT
 *   scene attached to a second filter, or made for another cell  SEMSAFE_ERR_WRONG_STATE / INVALID_ARGUMENT
 *   safety limits: NaN field, trigger normal/offset  SEMSAFE_ERR_NOT_FINITE; limit ≤ 0 or above its
 *   range, zero normal, empty or out-of-cell arm_mask, name of 0 or > 31 characters  INVALID_ARGUMENT;
 *   > 8 trigger planes  CAPACITY; triggers NULL with a count  NULL_ARGUMENT
 * A rejected semsafe_filter_step writes the braking command into command_out when command_out is
 * usable (non-NULL, n_out == dof), and enough consecutive rejections latch a protective stop: see
 * semsafe_filter_step for the state machine.
 */
#ifndef SEMSAFE_H
#define SEMSAFE_H

#include <stddef.h>
#include <stdint.h>

#if defined(_WIN32)
#  if defined(SEMSAFE_BUILDING_LIBRARY)
#    define SEMSAFE_API __declspec(dllexport)
#  else
#    define SEMSAFE_API __declspec(dllimport)
#  endif
#else
#  define SEMSAFE_API __attribute__((visibility("default")))
#endif

/* Header version; compare SEMSAFE_VERSION_NUMBER with semsafe_version() at start-up (every
 * binding does). The library checks at build time that these match the CMake project version. */
#define SEMSAFE_VERSION_MAJOR 0
#define SEMSAFE_VERSION_MINOR 1
#define SEMSAFE_VERSION_PATCH 0
#define SEMSAFE_VERSION_NUMBER (SEMSAFE_VERSION_MAJOR * 10000 + SEMSAFE_VERSION_MINOR * 100 + SEMSAFE_VERSION_PATCH)
#define SEMSAFE_ABI_VERSION 1

#ifdef __cplusplus
extern "C" {
#endif

/* ============================================================================================== */
/* Status codes, version, capabilities                                                           */
/* ============================================================================================== */

/* Status codes. Values are stable and never reused. */
typedef enum semsafe_status_t {
  SEMSAFE_OK = 0,
  SEMSAFE_ERR_NULL_ARGUMENT = 1,
  SEMSAFE_ERR_INVALID_ARGUMENT = 2,
  SEMSAFE_ERR_SIZE_MISMATCH = 3,
  SEMSAFE_ERR_NOT_FINITE = 4,
  SEMSAFE_ERR_PARSE = 5,
  SEMSAFE_ERR_IO = 6,
  SEMSAFE_ERR_CAPACITY = 7,
  SEMSAFE_ERR_INTERNAL = 8,
  SEMSAFE_ERR_OUT_OF_MEMORY = 9,
  SEMSAFE_ERR_WRONG_STATE = 10, /* a call in the wrong order (e.g. row names before any step) */
  SEMSAFE_ERR_PROTECTIVE_STOP = 11, /* semsafe_filter_step: a protective stop is latched; the command brakes
                                       until semsafe_filter_reset_protective_stop() */
  /* Not statuses. The pair keeps every enum of this header 32-bit with every int32 value
   * representable, negative ones included, so that an unknown value from a caller (say -1) is
   * well-defined in C++ too and rejected as such (found by UBSan fuzzing). */
  SEMSAFE_STATUS_FORCE_INT32 = 0x7fffffff,
  SEMSAFE_STATUS_FORCE_INT32_MIN = -0x7fffffff - 1
} semsafe_status_t;

/* Library version as MAJOR*10000 + MINOR*100 + PATCH. Thread-safe, [rt]. */
SEMSAFE_API uint32_t semsafe_version(void);
/* Library version as a static string, e.g. "0.1.0". Thread-safe, [rt]. */
SEMSAFE_API const char* semsafe_version_string(void);
/* ABI generation; changes only on an incompatible ABI change. Thread-safe, [rt]. */
SEMSAFE_API uint32_t semsafe_abi_version(void);
/* A static, human-readable name for a status code ("SEMSAFE_ERR_PARSE: ..."); never NULL; an
 * unknown value gives "SEMSAFE_ERR_UNKNOWN: ...". Thread-safe, [rt]. */
SEMSAFE_API const char* semsafe_status_string(semsafe_status_t status);

/* Capability flags of this build (semsafe_capabilities()). */
#define SEMSAFE_CAP_VELOCITY_FILTER (1u << 0)
#define SEMSAFE_CAP_TORQUE_FILTER (1u << 1)
#define SEMSAFE_CAP_URDF (1u << 2)
#define SEMSAFE_CAP_SIMULATOR (1u << 3)
#define SEMSAFE_CAP_SCENE (1u << 4) /* the semantic scene/rules API (semsafe_scene_*) */
/* Bit set of SEMSAFE_CAP_*. Thread-safe, [rt]. */
SEMSAFE_API uint32_t semsafe_capabilities(void);

/* ============================================================================================== */
/* Models (one robot) and cells (robots placed in a work cell)                                   */
/* ============================================================================================== */

typedef struct semsafe_model_t semsafe_model_t; /* an immutable robot model */
typedef struct semsafe_cell_t semsafe_cell_t;   /* an immutable cell: robots, bases, tools, table */

/* Options for URDF loading (URDF lacks these quantities). */
typedef struct semsafe_urdf_options_t {
  uint32_t struct_size;         /* sizeof(semsafe_urdf_options_t) */
  double acceleration_limit;    /* [rad/s²] used for every joint; default 10 */
  double armature;              /* reflected rotor inertia [kg·m²] for every joint; default 0 */
  const char* base_link;        /* link taken as the robot base; NULL or "" = the URDF root */
} semsafe_urdf_options_t;
/* Fills defaults (and struct_size). NULL is ignored. Thread-safe, [rt]. */
SEMSAFE_API void semsafe_urdf_options_default(semsafe_urdf_options_t* options);

/* Loads a robot from a semsafe robot JSON file (format "semsafe.robot/1", DH or tree; see
 * models/README.md). path: NUL-terminated. *out receives a new handle (NULL on failure).
 * err/err_len: optional caller buffer for the message. Thread-safe (distinct outputs), [setup]. */
SEMSAFE_API semsafe_status_t semsafe_model_load_json_file(const char* path, semsafe_model_t** out, char* err,
                                                          size_t err_len);
/* Loads a robot from a URDF file. options may be NULL (defaults). Thread-safe, [setup]. */
SEMSAFE_API semsafe_status_t semsafe_model_load_urdf_file(const char* path, const semsafe_urdf_options_t* options,
                                                          semsafe_model_t** out, char* err, size_t err_len);
/* Loads a robot from a NUL-terminated URDF XML string. options may be NULL. Thread-safe, [setup]. */
SEMSAFE_API semsafe_status_t semsafe_model_load_urdf_string(const char* xml, const semsafe_urdf_options_t* options,
                                                            semsafe_model_t** out, char* err, size_t err_len);
/* Frees a model; NULL is ignored. Cells and filters made from it keep their own copies. [setup] */
SEMSAFE_API void semsafe_model_destroy(semsafe_model_t* model);
/* Number of joints (degrees of freedom). [rt] */
SEMSAFE_API semsafe_status_t semsafe_model_dof(const semsafe_model_t* model, size_t* dof);
/* The model's name, owned by the handle (valid until destroy); "" for a NULL handle. [rt] */
SEMSAFE_API const char* semsafe_model_name(const semsafe_model_t* model);

/* Loads a cell JSON file (format "semsafe.cell/1"); robot and tool files resolve relative to it.
 * Thread-safe (distinct outputs), [setup]. */
SEMSAFE_API semsafe_status_t semsafe_cell_load_file(const char* path, semsafe_cell_t** out, char* err, size_t err_len);
/* A single-robot cell around a model (name = the model's name, no tool) with the table plane at
 * z = table_height [m]. The model is copied. [setup] */
SEMSAFE_API semsafe_status_t semsafe_cell_from_model(const semsafe_model_t* model, double table_height,
                                                     semsafe_cell_t** out, char* err, size_t err_len);
/* Frees a cell; NULL is ignored. Filters and simulators made from it keep their own copies. */
SEMSAFE_API void semsafe_cell_destroy(semsafe_cell_t* cell);
/* Total joints of all arms (the length of every stacked q, q̇, command array). [rt] */
SEMSAFE_API semsafe_status_t semsafe_cell_dof(const semsafe_cell_t* cell, size_t* dof);
/* Number of arms (robots). [rt] */
SEMSAFE_API semsafe_status_t semsafe_cell_arm_count(const semsafe_cell_t* cell, size_t* arms);
/* Joints of arm `arm` and its first index in the stacked arrays. Either output may be NULL. [rt] */
SEMSAFE_API semsafe_status_t semsafe_cell_arm_info(const semsafe_cell_t* cell, size_t arm, size_t* dof, size_t* offset);
/* Name of arm `arm` ("ur5e"), owned by the handle; NULL when the handle is NULL or arm is out of range. [rt] */
SEMSAFE_API const char* semsafe_cell_arm_name(const semsafe_cell_t* cell, size_t arm);
/* Stacked joint limits (n = dof): position range [rad], |q̇| [rad/s], |Γ| [N·m]. Any output may be
 * NULL (not written). A continuous joint has ±inf position limits. [rt] */
SEMSAFE_API semsafe_status_t semsafe_cell_joint_limits(const semsafe_cell_t* cell, double* position_min,
                                                       double* position_max, double* velocity_max,
                                                       double* torque_max, size_t n);

/* ============================================================================================== */
/* Filters                                                                                        */
/* ============================================================================================== */

typedef struct semsafe_filter_t semsafe_filter_t;

typedef enum semsafe_filter_level_t {
  SEMSAFE_LEVEL_VELOCITY = 0, /* u = q̇ [rad/s] (eqs 20–29) */
  SEMSAFE_LEVEL_TORQUE = 1,   /* u = Γ [N·m]   (eqs 30–33, HOCBF rows) */
  SEMSAFE_LEVEL_FORCE_INT32 = 0x7fffffff, /* not a level (see SEMSAFE_STATUS_FORCE_INT32) */
  SEMSAFE_LEVEL_FORCE_INT32_MIN = -0x7fffffff - 1
} semsafe_filter_level_t;

/* Barrier categories (index into semsafe_diagnostics_t.h_min). */
typedef enum semsafe_category_t {
  SEMSAFE_CATEGORY_LIMIT = 0,       /* C_lim: joint limits */
  SEMSAFE_CATEGORY_SELF = 1,        /* C_self: arm–arm and within-arm collisions */
  SEMSAFE_CATEGORY_ENVIRONMENT = 2, /* C_env: table, obstacles, moving spheres, workspace */
  SEMSAFE_CATEGORY_SEMANTIC = 3,    /* C_sem: semantic rules of an attached scene (semsafe_scene_t) */
  SEMSAFE_CATEGORY_FORCE_INT32 = 0x7fffffff, /* not a category (see SEMSAFE_STATUS_FORCE_INT32) */
  SEMSAFE_CATEGORY_FORCE_INT32_MIN = -0x7fffffff - 1
} semsafe_category_t;
#define SEMSAFE_CATEGORY_COUNT 4
/* "C_lim", "C_self", "C_env", "C_sem"; "unknown" otherwise. Thread-safe, [rt]. */
SEMSAFE_API const char* semsafe_category_name(semsafe_category_t category);

/* Linear class-K gains of one category [1/s]. */
typedef struct semsafe_class_k_t {
  double gamma;  /* velocity level: ḣ ≥ −γ h */
  double gamma1; /* torque level: h₂ = ḣ + γ₁ h */
  double gamma2; /* torque level: ḣ₂ ≥ −γ₂ h₂ */
} semsafe_class_k_t;

typedef struct semsafe_filter_settings_t {
  uint32_t struct_size;              /* sizeof(semsafe_filter_settings_t) */
  double period_s;                   /* control period [s] (> 0; default 0.002, 500 Hz) */
  double margin_self_m;              /* extra clearance for C_self [m] (≥ 0) */
  double margin_env_m;               /* extra clearance for C_env [m] (≥ 0) */
  int32_t within_arm_min_separation; /* self pairs within an arm: links at least this far apart */
  /* per category (index = semsafe_category_t). Defaults: γ = 5; torque level γ₁ = γ₂ = 10 for
     C_lim and C_sem, γ₁ = 4, γ₂ = 20 for C_self and C_env */
  semsafe_class_k_t class_k[SEMSAFE_CATEGORY_COUNT];
  double soft_rho;                   /* eq 19 slack penalty for the soft retry (> 0) */
  double soft_activation;            /* rows with h below this are soft in the retry */
  double w_translation, w_rotation, w_joint; /* objective weights (eqs 25–27), ≥ 0 */
  double regularization;             /* relative Tikhonov term on P (≥ 0) */
  double kp_task, kd_task;           /* torque-level task PD [1/s²], [1/s] */
  double kp_vel_task;                /* velocity-level task gain [1/s] (eq 20) */
  double kp_joint, kd_joint;         /* null-space posture PD */
  double max_task_speed;             /* clamp of the nominal TCP speed [m/s] (> 0) */
  int32_t qp_max_iterations;         /* > 0 */
  int32_t sampled_data_correction;   /* torque level: 1 = use the period's mean acceleration */
  /* Capacities fixed at creation (exceeding one returns SEMSAFE_ERR_CAPACITY, never a resize). */
  int32_t max_rows;                  /* constraint rows (> 0; default 512) */
  int32_t max_obstacles;             /* static convex obstacles (≥ 0; default 32) */
  int32_t max_moving_obstacles;      /* moving spheres (≥ 0; default 16) */
  /* --- appended in 0.1 (scene API); read only when struct_size covers them --- */
  double speed_blend_per_m;          /* speed_near: allowed speed grows by this per metre outside the radius [1/s] (≥ 0) */
  double semantic_robustness_m;      /* C_sem distance rows act this far inside the rule's boundary [m] (≥ 0) */
  int32_t max_semantic_rows;         /* rows reserved for C_sem (≥ 0; default 256; fixed at creation) */
  /* --- appended in 0.1 --- */
  double semantic_speed_robustness;  /* C_sem speed/momentum rows act this fraction of their bound below it ([0, 0.5]; default 0.01) */
  /* --- appended in 0.1 --- */
  double velocity_tracking_time_s;   /* velocity level: the plant's velocity-loop time constant [s] ([0, 1]; default 0 = follows
                                        within one period). The command changes by at most acceleration_max · period_s per step;
                                        this sets how far q̇ may trail it before plant_lagging is reported, and every
                                        row bounds the velocity such a loop reaches by the end of the period */
  /* --- appended in 0.1 --- */
  int32_t protective_stop_after;     /* consecutive rejected steps that latch the protective stop ([0, 10⁶]; default 25 =
                                        50 ms at 500 Hz; 0 = never latch, every rejection still brakes) */
  double brake_damping;              /* torque-level braking: g + c − α · brake_damping · M(q) q̇, α ≤ 1 the largest
                                        within the torque limits (every joint slows in proportion) [1/s]
                                        ([0, 1000]; default 50) */
  /* --- appended in 0.1 --- */
  double step_budget_s;              /* wall-time budget of one step from its entry [s] ([0, 1]; default 0 = none, the step is
                                        deterministic; a real-time loop sets it, e.g. 0.001; fixed at creation). Checked before
                                        every solve and on every QP iteration: when it runs out the step returns the braking
                                        fallback (outcome FALLBACK, budget_exhausted) */
  int32_t qp_work_budget;            /* QP work budget of one step: active-set changes over the hard solve and the soft retries
                                        together ([1, 10⁷]; default 1000; fixed at creation) */
  /* --- appended in 0.1 --- */
  /* Torque level: the declared error of the dynamic model (all 0, the default: the plant is the model). Every torque
     row then holds for the worst joint-acceleration error the declaration allows at the state (the robustness margin,
     docs/model-error.md). */
  double model_mass_error;           /* every link's mass and inertia within 1 ± this of the model's ([0, 0.5]) */
  double model_payload_kg;           /* an unmodelled point payload at each TCP of up to this mass [kg] ([0, 100]) */
  double model_viscous_friction;     /* unmodelled viscous joint friction up to this per joint [N·m·s/rad] ([0, 100]) */
  double model_observer_time_s;      /* with a declared error: the disturbance observer's time constant [s] ([0, 1]; default
                                        0.01; 0 = none, the rows keep the whole declared bound as their margin) */
  double model_observer_residual;    /* with the observer: the fraction of the declared bound the margin keeps ([0, 1]; default 0) */
} semsafe_filter_settings_t;
/* Fills the defaults of the C++ FilterSettings (and struct_size). NULL is ignored. [rt] */
SEMSAFE_API void semsafe_filter_settings_default(semsafe_filter_settings_t* settings);

/* A static convex obstacle: the convex hull of `vertex_count` points (4…256, not coplanar, at most
 * 64 hull vertices; more points: SEMSAFE_ERR_CAPACITY before any hull work), `vertices` =
 * x0,y0,z0,x1,... world [m]. name may be NULL ("obstacle<i>"). */
typedef struct semsafe_obstacle_t {
  const double* vertices;
  size_t vertex_count;
  const char* name;
} semsafe_obstacle_t;

/* A sphere moving with constant linear velocity (world frame). name may be NULL. */
typedef struct semsafe_moving_sphere_t {
  double center[3];   /* [m] at the time the environment is set */
  double radius;      /* [m] (> 0) */
  double velocity[3]; /* [m/s] */
  const char* name;
} semsafe_moving_sphere_t;

/* The static environment (C_env). Plain data, no text parsing; arrays are copied. */
typedef struct semsafe_environment_t {
  uint32_t struct_size;     /* sizeof(semsafe_environment_t) */
  int32_t table;            /* 1: every link but the first keeps above z = table_height */
  int32_t workspace_enabled;/* 1: every TCP stays inside [workspace_min, workspace_max] */
  double workspace_min[3];  /* [m] */
  double workspace_max[3];  /* [m] */
  const semsafe_obstacle_t* obstacles; /* may be NULL when obstacle_count == 0 */
  size_t obstacle_count;
  const semsafe_moving_sphere_t* moving; /* may be NULL when moving_count == 0 */
  size_t moving_count;
} semsafe_environment_t;
/* Table on, workspace off (box ±2 m, z ∈ [−1, 2]), no obstacles. NULL is ignored. [rt] */
SEMSAFE_API void semsafe_environment_default(semsafe_environment_t* env);

/* Creates a filter for every arm of `cell` at `level`. settings and env may be NULL (defaults).
 * The cell is copied (it may be destroyed afterwards). Thread-safe (distinct outputs), [setup]. */
SEMSAFE_API semsafe_status_t semsafe_filter_create(const semsafe_cell_t* cell, semsafe_filter_level_t level,
                                                   const semsafe_filter_settings_t* settings,
                                                   const semsafe_environment_t* env, semsafe_filter_t** out,
                                                   char* err, size_t err_len);
/* Frees a filter; NULL is ignored. [setup] */
SEMSAFE_API void semsafe_filter_destroy(semsafe_filter_t* filter);
/* Replaces the environment (rebuilds the pair lists). On failure the old environment stays.
 * Not for the control loop: [setup]. */
SEMSAFE_API semsafe_status_t semsafe_filter_set_environment(semsafe_filter_t* filter, const semsafe_environment_t* env);
/* Message of the last failed call on this filter; "" after a successful one; never NULL. [rt] */
SEMSAFE_API const char* semsafe_filter_last_error(const semsafe_filter_t* filter);
/* Stacked dof n of the filter's cell. [rt] */
SEMSAFE_API semsafe_status_t semsafe_filter_dof(const semsafe_filter_t* filter, size_t* dof);

/* How a rotation target is given. */
typedef enum semsafe_rotation_kind_t {
  SEMSAFE_ROTATION_MATRIX = 0,    /* rotation[9], row-major: R[r][c] = rotation[3r + c] */
  SEMSAFE_ROTATION_QUATERNION = 1 /* quaternion[4] = (w, x, y, z); normalised by the filter */
} semsafe_rotation_kind_t;

/* Task-space target of one arm's TCP (world frame). Frozen layout. */
typedef struct semsafe_task_target_t {
  int32_t active;          /* 0: this arm holds its null-space posture only (other fields ignored) */
  int32_t rotation_kind;   /* semsafe_rotation_kind_t */
  double position[3];      /* desired TCP position [m] */
  double rotation[9];      /* SEMSAFE_ROTATION_MATRIX: orthonormal, det +1 (tolerance 1e-6) */
  double quaternion[4];    /* SEMSAFE_ROTATION_QUATERNION: (w, x, y, z), non-zero */
  double linear_velocity[3];  /* feed-forward [m/s] */
  double angular_velocity[3]; /* feed-forward [rad/s] */
} semsafe_task_target_t;

typedef enum semsafe_nominal_source_t {
  SEMSAFE_NOMINAL_TASK_TARGETS = 0, /* the built-in operational-space controller tracks `targets` */
  SEMSAFE_NOMINAL_JOINT_COMMAND = 1 /* the caller's joint command (q̇ or Γ, length dof) */
} semsafe_nominal_source_t;

/* The nominal input of one step. Pointers are read during the call only. */
typedef struct semsafe_nominal_t {
  uint32_t struct_size;            /* sizeof(semsafe_nominal_t) */
  int32_t source;                  /* semsafe_nominal_source_t */
  const double* joint_command;     /* JOINT_COMMAND: length joint_command_size == dof */
  size_t joint_command_size;
  const semsafe_task_target_t* targets; /* TASK_TARGETS: one per arm, target_count == arm count */
  size_t target_count;
  const double* posture;           /* null-space posture q_des (length dof); NULL = the first q seen */
  size_t posture_size;
} semsafe_nominal_t;
/* Task targets source, no targets (every arm holds its posture), no posture. NULL is ignored. [rt] */
SEMSAFE_API void semsafe_nominal_default(semsafe_nominal_t* nominal);
/* An active target at `position` (3) with rotation matrix `rotation_row_major` (9; NULL = identity),
 * zero feed-forward. NULL target is ignored. [rt] */
SEMSAFE_API void semsafe_task_target_set(semsafe_task_target_t* target, const double* position,
                                         const double* rotation_row_major);

/* One control step. q [rad], qd [rad/s]: stacked joint state, n == dof each. nominal: see above.
 * command_out (n_out == dof) receives q̇* [rad/s] (velocity level) or Γ* [N·m] (torque level).
 * Returns SEMSAFE_OK when the inputs were accepted — the command is then the filtered one, whatever
 * the outcome (see semsafe_filter_get_diagnostics). Not thread-safe per handle; [rt]:
 * allocation-free, lock-free, no I/O, bounded.
 *
 * Rejections and the protective stop (a state machine, UR-style):
 *   RUNNING, input accepted ........ SEMSAFE_OK, the filtered command; rejection count back to 0
 *   RUNNING, input rejected ........ the error (the message names the problem), the BRAKING command;
 *                                    the count grows; at settings.protective_stop_after consecutive
 *                                    rejections (default 25 = 50 ms) the filter enters STOPPED
 *   STOPPED, any input ............. SEMSAFE_ERR_PROTECTIVE_STOP (usable input) or the input's error,
 *                                    the BRAKING command
 *   STOPPED, semsafe_filter_reset_protective_stop() ... RUNNING
 * The braking command never replays a command open loop:
 *   velocity level: from the measured qd (when finite and within twice the velocity limits; else from
 *     the last command returned, which the drive follows) towards 0 by at most
 *     acceleration_max · period_s per step;
 *   torque level: g(q) + c(q, qd) − α · brake_damping · M(q) qd, α ≤ 1 the largest within the torque
 *     limits (every joint slows in proportion, none is sped up), at the measured
 *     state when usable, else at the model's prediction of it (the last usable state carried forward
 *     by the forward dynamics under the commands sent since) — also before the first accepted step:
 *     gravity is compensated from the first usable q on. Only when no usable q was ever passed is
 *     the torque command zero. Without measurements the hold is open loop and lasts as long as the
 *     model matches the arm: a latched protective stop is the cue to engage the mechanical brakes.
 * When the state (q, qd) is usable and only the nominal is bad, or while STOPPED with a usable state,
 * the braking command is not sent as it is: it is the nominal of a full filter step, so every barrier
 * holds while the arm brakes (the diagnostics then describe that step: outcome FALLBACK, braking 1).
 * With a bad state no barrier can be evaluated and the braking command is sent as it is.
 * The braking command is written whenever command_out is usable (non-NULL, n_out == dof): the output
 * is never NaN and never uninitialised. A rejected state leaves the filter's other state (warm start,
 * last safe command, nominal, the diagnostics other than the rejection fields) as it was, also when
 * the input passed validation and the step produced a non-finite result. */
SEMSAFE_API semsafe_status_t semsafe_filter_step(semsafe_filter_t* filter, const double* q, const double* qd, size_t n,
                                                 const semsafe_nominal_t* nominal, double* command_out, size_t n_out);
/* Clears a latched protective stop and the rejection count: the next step runs the filter again.
 * The caller decides when the cause is gone (on a UR, the operator's reset). NULL: SEMSAFE_ERR_NULL_ARGUMENT. [rt] */
SEMSAFE_API semsafe_status_t semsafe_filter_reset_protective_stop(semsafe_filter_t* filter);

typedef enum semsafe_outcome_t {
  SEMSAFE_OUTCOME_NOMINAL = 0,  /* no row active: command == nominal */
  SEMSAFE_OUTCOME_MODIFIED = 1, /* the QP with hard rows modified the command */
  SEMSAFE_OUTCOME_SLACK = 2,    /* hard QP infeasible; soft rows (eq 19) used */
  SEMSAFE_OUTCOME_FALLBACK = 3  /* QP failed, input rejected or protective stop: a braking command */
} semsafe_outcome_t;

/* Diagnostics of the last step (output struct: set struct_size before the call; only the fields
 * that fit are written). */
typedef struct semsafe_diagnostics_t {
  uint32_t struct_size;          /* sizeof(semsafe_diagnostics_t), set by the caller */
  int32_t step_status;           /* semsafe_status_t of the last semsafe_filter_step */
  int32_t outcome;               /* semsafe_outcome_t */
  double h_min[SEMSAFE_CATEGORY_COUNT]; /* min barrier value per category; +inf when no row */
  int32_t rows;                  /* constraint rows assembled */
  int32_t active_rows;           /* rows active at the solution */
  double slack_max, slack_sum;   /* slack of the soft retry (0 otherwise) */
  int32_t qp_status;             /* QP solver status code of the last solve */
  int32_t qp_iterations;
  double compute_time_s;         /* wall time of the step [s] (measured inside the filter) */
  double correction_norm;        /* ‖u − u_nom‖ */
  uint64_t steps;                /* accepted steps since creation */
  uint64_t rejected_steps;       /* rejected steps since creation */
  /* --- appended in 0.1 (scene API); written only when struct_size covers them --- */
  int32_t scene_attached;        /* 1: a scene handle is attached (semsafe_filter_attach_scene) */
  int32_t scene_stale;           /* 1: the attached scene was missing or older than its max age at the last step (stale policy applied) */
  uint64_t scene_sequence;       /* sequence number of the scene the last step used (0 = none yet) */
  double scene_age_s;            /* age of that scene now [s] (+inf when none) */
  int32_t semantic_rows;         /* C_sem rows assembled in the last step */
  int32_t reduced_mode;          /* 1: some arm ran under the reduced (UR-style) limit set */
  int32_t acceleration_relaxed;  /* always 0: the velocity level never drops its acceleration bounds (plant_lagging) */
  /* --- appended in 0.1 --- */
  int32_t semantic_rows_dropped; /* C_sem rows NOT built in the last step because max_semantic_rows was reached (> 0: raise it) */
  /* --- appended in 0.1 --- */
  int32_t plant_lagging;         /* velocity level, 1: the measured q̇ departs from the previous command by more than the plant
                                    can follow in one period (1.5 · acceleration_max · max(period_s, velocity_tracking_time_s)
                                    + 1e-3 rad/s): a saturated or disturbed velocity loop; the command is then bounded from
                                    the measured q̇ instead of the previous command */
  double tracking_error;         /* velocity level: max over joints of |q̇ − previous command| [rad/s] */
  /* --- appended in 0.1 --- (updated by rejected steps too; every field above describes the last accepted step) */
  int32_t protective_stop;        /* 1: latched (semsafe_filter_step returns SEMSAFE_ERR_PROTECTIVE_STOP and brakes) */
  int32_t consecutive_rejections; /* rejected steps since the last accepted one */
  int32_t braking;                /* 1: the last step returned the braking command (rejected or stopped) */
  /* --- appended in 0.1 --- */
  int32_t budget_exhausted;       /* 1: the last accepted step ran out of step_budget_s or qp_work_budget and braked */
  uint64_t budget_exhaustions;    /* accepted steps that ran out of their budget since creation */
} semsafe_diagnostics_t;
/* Copies the diagnostics of the last step. [rt] */
SEMSAFE_API semsafe_status_t semsafe_filter_get_diagnostics(const semsafe_filter_t* filter, semsafe_diagnostics_t* out);
/* Name of the k-th active row of the last step (0 ≤ k < active_rows), e.g.
 * "C_self ur5e/wrist3 - ur10e/forearm"; owned by the filter, valid until the next step; NULL when
 * out of range or the handle is NULL. [rt] */
SEMSAFE_API const char* semsafe_filter_active_row_name(const semsafe_filter_t* filter, size_t k);
/* Name of row `row` (0 ≤ row < rows) of the last step; NULL when out of range. [rt] */
SEMSAFE_API const char* semsafe_filter_row_name(const semsafe_filter_t* filter, size_t row);
/* Category and barrier value h of row `row` of the last step; either output may be NULL. [rt] */
SEMSAFE_API semsafe_status_t semsafe_filter_row_info(const semsafe_filter_t* filter, size_t row,
                                                     semsafe_category_t* category, double* h);
/* The nominal command u_nom of the last accepted step (n == dof). [rt] */
SEMSAFE_API semsafe_status_t semsafe_filter_nominal_command(const semsafe_filter_t* filter, double* out, size_t n);

/* Run-time changes between steps (on the filter's thread; no new set-up, nothing allocated when
 * accepted). Every tunable of semsafe_filter_settings_t may change (gains, margins, weights,
 * period, QP iterations, max task speed, C_sem tuning); the fields fixed at creation — max_rows,
 * max_obstacles, max_moving_obstacles, max_semantic_rows, within_arm_min_separation — must keep
 * their values (SEMSAFE_ERR_INVALID_ARGUMENT naming the field otherwise). On failure nothing
 * changes. [rt] when accepted (a rejection formats its message and may allocate). */
SEMSAFE_API semsafe_status_t semsafe_filter_update_settings(semsafe_filter_t* filter, const semsafe_filter_settings_t* settings);
/* The settings in force (fills struct_size-many bytes; set out->struct_size first). [rt] */
SEMSAFE_API semsafe_status_t semsafe_filter_get_settings(const semsafe_filter_t* filter, semsafe_filter_settings_t* out);
/* UR-style reduced-mode switch (operator or safety input): 1 = every arm uses the attached scene's
 * reduced limit set from the next step on, 0 = normal/trigger planes. [rt] */
SEMSAFE_API semsafe_status_t semsafe_filter_set_reduced_mode(semsafe_filter_t* filter, int32_t reduced);
/* Gravity compensation: g(q) [N·m] of every arm (stacked, n == n_out == dof), with the tools'
 * masses (not a held object's). The torque that holds the cell still at q. Uses workspace
 * preallocated in the filter: on the filter's thread, [rt]. */
SEMSAFE_API semsafe_status_t semsafe_filter_gravity(semsafe_filter_t* filter, const double* q, size_t n, double* torque_out,
                                                    size_t n_out);

/* ============================================================================================== */
/* Semantic scene and rules (C_sem)                                                               */
/* ============================================================================================== */
/* A semsafe_scene_t owns a wait-free hand-over buffer (three preallocated compiled scenes, see
 * include/semsafe/scene_buffer.hpp) between ONE writer thread — the semantic side (≈5 Hz), which
 * calls semsafe_scene_set_json / semsafe_scene_set — and ONE reader, the filter it is attached to
 * (semsafe_filter_step acquires the newest scene without waiting, copying or allocating). Each
 * publication is validated whole: a rejected scene or rule set never replaces the current one
 * (the filter keeps the last accepted scene; it goes stale after max_age_s and the stale policy
 * applies). Rules are merged by strictness with the built-in common-sense rule base (optional),
 * so no source can relax another. create/destroy/attach are [setup]; the set functions are
 * [writer]: they may allocate and must not be called from two threads at once, but may run
 * concurrently with semsafe_filter_step on the filter's thread. */
typedef struct semsafe_scene_t semsafe_scene_t;

/* Object attribute bits (semsafe_scene_object_t.attributes); names as in "semsafe.scene/1". */
#define SEMSAFE_ATTR_ELECTRONIC (1u << 0)
#define SEMSAFE_ATTR_FRAGILE (1u << 1)
#define SEMSAFE_ATTR_LIQUID (1u << 2)
#define SEMSAFE_ATTR_HOT (1u << 3)
#define SEMSAFE_ATTR_SHARP (1u << 4)
#define SEMSAFE_ATTR_DENSE (1u << 5)
#define SEMSAFE_ATTR_HUMAN (1u << 6)
#define SEMSAFE_ATTR_CONTAINER (1u << 7)
#define SEMSAFE_ATTR_TARGET (1u << 8)
#define SEMSAFE_ATTR_FOOD (1u << 9)
#define SEMSAFE_ATTR_FLAMMABLE (1u << 10)
#define SEMSAFE_ATTR_SOFT (1u << 11)
#define SEMSAFE_ATTR_ALL ((1u << 12) - 1u)

typedef struct semsafe_scene_settings_t {
  uint32_t struct_size;  /* sizeof(semsafe_scene_settings_t) */
  int32_t max_objects;   /* capacity: objects per scene (1..1024; default 32) */
  int32_t max_rules;     /* capacity: active merged rules per scene (1..4096; default 128) */
  double max_age_s;      /* a scene older than this is stale (> 0; default 0.5 s) */
  int32_t builtin_rules; /* 1 (default): merge the built-in common-sense rule base into every publication */
} semsafe_scene_settings_t;
/* Fills defaults. NULL is ignored. Thread-safe, [rt]. */
SEMSAFE_API void semsafe_scene_settings_default(semsafe_scene_settings_t* settings);

/* A scene buffer for the arms of `cell` (grasps and rule subjects name its robots and links).
 * settings may be NULL. Thread-safe (distinct outputs), [setup]: preallocates every slot. */
SEMSAFE_API semsafe_status_t semsafe_scene_create(const semsafe_cell_t* cell, const semsafe_scene_settings_t* settings,
                                                  semsafe_scene_t** out, char* err, size_t err_len);
/* Frees a scene; NULL is ignored. A scene still attached is detached from its filter first (so
 * this must not run concurrently with that filter's step). [setup] */
SEMSAFE_API void semsafe_scene_destroy(semsafe_scene_t* scene);
/* Message of the last failed call on this scene; "" after a successful one; never NULL. Read it
 * on the writer thread. */
SEMSAFE_API const char* semsafe_scene_last_error(const semsafe_scene_t* scene);
/* Seconds on the steady clock the scene stamps use (for stamp_s). Thread-safe, [rt]. */
SEMSAFE_API double semsafe_steady_time_s(void);

/* Publishes a scene from JSON text: scene_json in "semsafe.scene/1", rules_json in
 * "semsafe.rules/1" (explicit rules and UR-style safety limits; NULL or "" = none), both NUL-
 * terminated (formats: src/semantics/README.md, examples in models/scenes/). stamp_s: capture
 * time on semsafe_steady_time_s()'s clock; ≤ 0 = now. Errors name the JSON path
 * ("scene: $.objects[2].polyhedron...: ..."). [writer] */
SEMSAFE_API semsafe_status_t semsafe_scene_set_json(semsafe_scene_t* scene, const char* scene_json, const char* rules_json,
                                                    double stamp_s);

/* --- the plain-struct path (no text parsing) --- */
typedef enum semsafe_shape_kind_t {
  SEMSAFE_SHAPE_BOX = 0,      /* box of box_size centred on the object origin */
  SEMSAFE_SHAPE_VERTICES = 1, /* convex hull of vertices (x0,y0,z0,x1,...; ≥ 4, ≤ 256 points, ≤ 64 hull vertices) */
  SEMSAFE_SHAPE_FORCE_INT32 = 0x7fffffff,
  SEMSAFE_SHAPE_FORCE_INT32_MIN = -0x7fffffff - 1
} semsafe_shape_kind_t;

/* One object. Frozen layout. Pointers are read during the call only. */
typedef struct semsafe_scene_object_t {
  const char* id;            /* unique, [A-Za-z0-9_.-]{1,47} */
  const char* label;         /* free text; NULL = the id */
  uint32_t attributes;       /* SEMSAFE_ATTR_* bits */
  int32_t shape;             /* semsafe_shape_kind_t */
  double position[3];        /* world_T_object translation [m] (for a held object: where it was seen) */
  double rotation[9];        /* world_T_object rotation, row-major, orthonormal det +1 */
  double box_size[3];        /* SEMSAFE_SHAPE_BOX: edge lengths [m] (> 0) */
  const double* vertices;    /* SEMSAFE_SHAPE_VERTICES: object frame [m] */
  size_t vertex_count;
  double up_axis[3];         /* object frame; the axis keep_upright keeps near world +z (normalised; non-zero) */
  double mass_kg;            /* ≥ 0; 0 = unknown */
} semsafe_scene_object_t;
/* An identity-pose box of 0.1 m, up axis +z, no attributes, the given id. NULL object ignored. [rt] */
SEMSAFE_API void semsafe_scene_object_default(semsafe_scene_object_t* object, const char* id);

/* Arm `arm` (cell order) holds object `object` (index into the objects array) rigidly at
 * tcp_T_object. Frozen layout. */
typedef struct semsafe_grasp_t {
  int32_t arm;
  int32_t object;
  double position[3];  /* tcp_T_object translation [m] */
  double rotation[9];  /* tcp_T_object rotation, row-major */
} semsafe_grasp_t;

typedef enum semsafe_rule_kind_t {
  SEMSAFE_RULE_KEEP_OUT = 0,     /* signed distance(subject, object) ≥ margin_m            margin_m ∈ [0, 2] */
  SEMSAFE_RULE_NOT_ABOVE = 1,    /* subject outside the prism over the object's footprint + margin_m ∈ [0, 2] */
  SEMSAFE_RULE_KEEP_UPRIGHT = 2, /* held object's up axis within max_tilt_rad of +z; max_tilt_rad ∈ (0, π/2]; subject HELD_OBJECT */
  SEMSAFE_RULE_SPEED_NEAR = 3,   /* subject speed ≤ v_max_mps ∈ [0, 5] within radius_m ∈ (0, 5] of the object */
  SEMSAFE_RULE_FORCE_INT32 = 0x7fffffff,
  SEMSAFE_RULE_FORCE_INT32_MIN = -0x7fffffff - 1
} semsafe_rule_kind_t;

typedef enum semsafe_subject_kind_t {
  SEMSAFE_SUBJECT_TOOL = 0,        /* the arm's TCP and tool collision shapes */
  SEMSAFE_SUBJECT_LINKS = 1,       /* links of the arm: bit j of `links` = link j of its model */
  SEMSAFE_SUBJECT_HELD_OBJECT = 2, /* whatever the arm holds */
  SEMSAFE_SUBJECT_FORCE_INT32 = 0x7fffffff,
  SEMSAFE_SUBJECT_FORCE_INT32_MIN = -0x7fffffff - 1
} semsafe_subject_kind_t;

/* One explicit rule. Parameters a kind does not use are ignored. Frozen layout. */
typedef struct semsafe_rule_t {
  int32_t kind;          /* semsafe_rule_kind_t */
  int32_t subject_kind;  /* semsafe_subject_kind_t */
  int32_t arm;           /* subject arm (cell order) */
  int32_t object;        /* index into the objects array; ignored by KEEP_UPRIGHT */
  uint64_t links;        /* SUBJECT_LINKS: link bit set (non-zero, only links the arm has) */
  double margin_m, max_tilt_rad, radius_m, v_max_mps;
} semsafe_rule_t;

/* UR-style safety limits (the plain-struct form of "safety_limits" in "semsafe.rules/1"; the
 * barrier rows are built by the filter, per arm). +INFINITY = no limit. Frozen layout.
 * A norm limit ‖v‖ ≤ L is enforced through the inscribed box |v_x|, |v_y|, |v_z| ≤ L/√3 (six
 * linear rows per limit; conservative: a motion along one world axis is held to 58 % of L, along
 * a diagonal it may reach L). */
typedef struct semsafe_limit_set_t {
  double tcp_speed_mps;    /* ‖v_TCP‖ ∈ (0, 10] or +INFINITY */
  double elbow_speed_mps;  /* ‖v_elbow‖ (the forearm link's origin) ∈ (0, 10] or +INFINITY */
  double momentum_kgmps;   /* ‖Σ m_i v_com,i‖ incl. tool and held object ∈ (0, 1000] or +INFINITY */
} semsafe_limit_set_t;

#define SEMSAFE_ALL_ARMS 0xffffffffu
/* An arm whose TCP p satisfies normal·p > offset runs under the reduced set (a UR "trigger reduced
 * mode" plane). Frozen layout. */
typedef struct semsafe_trigger_plane_t {
  double normal[3];   /* world, non-zero (normalised, with offset, on input) */
  double offset;      /* [m], for the normal as given */
  uint32_t arm_mask;  /* bit a = arm a (cell order), or SEMSAFE_ALL_ARMS; non-zero */
  const char* name;   /* ≤ 31 characters; NULL = "plane<i>" */
} semsafe_trigger_plane_t;

typedef struct semsafe_safety_limits_t {
  uint32_t struct_size;                      /* sizeof(semsafe_safety_limits_t) */
  semsafe_limit_set_t normal;                /* in force normally */
  semsafe_limit_set_t reduced;               /* in reduced mode (field-wise min with normal: never looser) */
  const semsafe_trigger_plane_t* triggers;   /* may be NULL when trigger_count == 0 */
  size_t trigger_count;                      /* ≤ 8 */
} semsafe_safety_limits_t;
/* No limits (every field +INFINITY), no trigger planes. NULL is ignored. [rt] */
SEMSAFE_API void semsafe_safety_limits_default(semsafe_safety_limits_t* limits);

/* A whole scene publication. Arrays are copied. */
typedef struct semsafe_scene_desc_t {
  uint32_t struct_size;                    /* sizeof(semsafe_scene_desc_t) */
  const semsafe_scene_object_t* objects;   /* may be NULL when object_count == 0 */
  size_t object_count;                     /* ≤ settings.max_objects, else SEMSAFE_ERR_CAPACITY */
  const semsafe_grasp_t* grasps;           /* ≤ 1 per arm and per object */
  size_t grasp_count;
  const semsafe_rule_t* rules;             /* explicit rules (merged with the built-in ones) */
  size_t rule_count;
  double stamp_s;                          /* capture time (semsafe_steady_time_s clock); ≤ 0 = now */
  /* --- appended in 0.1 (plain-struct safety limits); read only when struct_size covers it --- */
  const semsafe_safety_limits_t* safety_limits; /* NULL = none from this source (merged by strictness with the other sources) */
} semsafe_scene_desc_t;
/* Empty scene, stamp "now". NULL is ignored. [rt] */
SEMSAFE_API void semsafe_scene_desc_default(semsafe_scene_desc_t* desc);
/* Publishes a scene given as plain structs (validated like the JSON path). [writer] */
SEMSAFE_API semsafe_status_t semsafe_scene_set(semsafe_scene_t* scene, const semsafe_scene_desc_t* desc);

/* Successful publications so far (each gets sequence number = this count). Any thread, [rt]. */
SEMSAFE_API semsafe_status_t semsafe_scene_published_count(const semsafe_scene_t* scene, uint64_t* count);
/* Changes the max age (> 0, finite). Any thread, [rt]. */
SEMSAFE_API semsafe_status_t semsafe_scene_set_max_age(semsafe_scene_t* scene, double max_age_s);
/* The clock of this scene's stamps and ages [s]: by default semsafe_steady_time_s(). A loop that
 * runs on another time base (a simulator faster than real time, the robot controller's clock) sets
 * its own: the filter reads the scene's age (staleness, the prediction of moving objects) on it, and
 * a stamp_s ≤ 0 means clock(user). The clock must be callable from the control thread without a lock
 * or I/O and return finite seconds (checked once here: SEMSAFE_ERR_NOT_FINITE). Set it before the
 * first publication, while no writer and no filter step runs. NULL restores the steady clock. [setup] */
typedef double (*semsafe_clock_fn)(void* user);
SEMSAFE_API semsafe_status_t semsafe_scene_set_clock(semsafe_scene_t* scene, semsafe_clock_fn clock, void* user);
/* The scene's clock now [s] (NaN for NULL). [rt] */
SEMSAFE_API double semsafe_scene_time_s(const semsafe_scene_t* scene);
/* Number of active merged rules of the last successful publication and the name of rule k
 * ("not_above(ur5e.held:starbucks_cup, laptop)"; NULL when out of range; owned by the scene, valid
 * until the next publication). [writer] */
SEMSAFE_API semsafe_status_t semsafe_scene_rule_count(const semsafe_scene_t* scene, size_t* count);
SEMSAFE_API const char* semsafe_scene_rule_name(const semsafe_scene_t* scene, size_t k);

/* What the filter does while the scene is stale (missing or older than max_age_s). The tightening
 * phases in linearly over 0.5 s of control time (counted in steps) from the first stale step, its
 * rate entering the rows (a rule kept at its boundary stays feasible); the diagnostics' h stay
 * measured against the rules' own margins and limits, so a stale phase is not reported as a
 * violation of the rules by the extra margin. */
typedef struct semsafe_stale_policy_t {
  uint32_t struct_size;          /* sizeof(semsafe_stale_policy_t) */
  double extra_margin_m;         /* added to every keep_out / not_above margin (≥ 0; default 0.05) */
  double speed_scale;            /* multiplies every speed_near v_max and speed limit ((0, 1]; default 0.5) */
  int32_t force_reduced_limits;  /* 1 (default): the reduced limit set for every arm */
  /* --- appended in 0.1 (a stale scene slows the arms); read only when struct_size covers them ---
   * Limits in force for every arm while the scene is stale — also when it carried no speed rule or
   * limit, and while no scene was ever published — each the stricter of the scene's and this, times
   * speed_scale; INFINITY disables one. The TCP limit also holds the held object's point farthest
   * from the TCP. Where the scene has no normal limit to blend from, a limit comes down from the
   * speed the arm had on the first stale step at deceleration_mps2 (or over the 0.5 s ramp when that
   * is longer), so that no stale step starts infeasible. Defaults: UR's recovery-mode limits. */
  double tcp_speed_max_mps;      /* > 0 (default 0.25) */
  double elbow_speed_max_mps;    /* > 0 (default 0.25) */
  double momentum_max_kgmps;     /* > 0 (default 10) */
  double deceleration_mps2;      /* ≥ 0, finite (default 0.5; 0: over the ramp alone) */
  /* while stale every keep_out / not_above margin also grows by object_speed_mps × the scene's age,
   * up to margin_growth_max_m: what an object nobody sees may have moved since the capture */
  double object_speed_mps;       /* ≥ 0, finite (default 0: off; the arm must be able to retreat faster) */
  double margin_growth_max_m;    /* ≥ 0, finite (default 0.2) */
} semsafe_stale_policy_t;
/* Fills defaults. NULL is ignored. [rt] */
SEMSAFE_API void semsafe_stale_policy_default(semsafe_stale_policy_t* policy);
/* Attaches `scene` to `filter` (its C_sem rows then come from the newest published scene at each
 * step); scene NULL detaches. policy may be NULL (defaults). A scene feeds one filter (one reader):
 * attaching it to a second filter is SEMSAFE_ERR_WRONG_STATE; it must be made for the filter's
 * cell (same arm names, else SEMSAFE_ERR_INVALID_ARGUMENT). [setup] */
SEMSAFE_API semsafe_status_t semsafe_filter_attach_scene(semsafe_filter_t* filter, semsafe_scene_t* scene,
                                                         const semsafe_stale_policy_t* policy);

/* ============================================================================================== */
/* Simulator (for examples and tests: the plant a filter keeps safe)                             */
/* ============================================================================================== */

typedef struct semsafe_sim_t semsafe_sim_t;

typedef enum semsafe_actuation_t {
  SEMSAFE_ACTUATION_TORQUE = 0,   /* command = Γ [N·m], held over the period */
  SEMSAFE_ACTUATION_VELOCITY = 1, /* command = q̇ [rad/s], tracked by an inner loop (speedj-like) */
  SEMSAFE_ACTUATION_POSITION = 2  /* command = q [rad], tracked by an inner loop (servoj-like) */
} semsafe_actuation_t;

typedef enum semsafe_integrator_t {
  SEMSAFE_INTEGRATOR_SEMI_IMPLICIT_EULER = 0,
  SEMSAFE_INTEGRATOR_RK4 = 1
} semsafe_integrator_t;

typedef struct semsafe_sim_settings_t {
  uint32_t struct_size;              /* sizeof(semsafe_sim_settings_t) */
  double control_period_s;           /* period used by semsafe_sim_step(sim, 0) [s]; default 0.002 */
  double max_substep_s;              /* largest integration step [s] (≤ 1e-3); default 0.00025 */
  int32_t integrator;                /* semsafe_integrator_t; default RK4 */
  int32_t hard_stops;                /* 1: joint-limit hard stops (default) */
  int32_t actuation;                 /* semsafe_actuation_t for every arm; default TORQUE */
  double velocity_bandwidth_rad_s;   /* inner velocity loop bandwidth (> 0); default 50 */
} semsafe_sim_settings_t;
/* Fills defaults. NULL is ignored. [rt] */
SEMSAFE_API void semsafe_sim_settings_default(semsafe_sim_settings_t* settings);

/* A simulator of every arm of `cell`, starting at q = 0 (clamped into range), q̇ = 0, zero command.
 * settings may be NULL. The cell is copied. [setup] */
SEMSAFE_API semsafe_status_t semsafe_sim_create(const semsafe_cell_t* cell, const semsafe_sim_settings_t* settings,
                                                semsafe_sim_t** out, char* err, size_t err_len);
/* Frees a simulator; NULL is ignored. [setup] */
SEMSAFE_API void semsafe_sim_destroy(semsafe_sim_t* sim);
/* Message of the last failed call on this simulator; "" after a successful one; never NULL. [rt] */
SEMSAFE_API const char* semsafe_sim_last_error(const semsafe_sim_t* sim);
/* Sets the stacked state (n == dof); q must lie in the joint ranges. Nothing changes on failure. [rt] */
SEMSAFE_API semsafe_status_t semsafe_sim_set_state(semsafe_sim_t* sim, const double* q, const double* qd, size_t n);
/* Reads the stacked state (n == dof); either output may be NULL. [rt] */
SEMSAFE_API semsafe_status_t semsafe_sim_get_state(const semsafe_sim_t* sim, double* q, double* qd, size_t n);
/* Sets the stacked command (n == dof) in every arm's actuation mode (clamped to the limits, as the
 * real interface would). Nothing changes on failure. [rt] */
SEMSAFE_API semsafe_status_t semsafe_sim_set_command(semsafe_sim_t* sim, const double* command, size_t n);
/* Advances by period_s [s] (0 = the settings' control period; otherwise > 0, finite). [rt] */
SEMSAFE_API semsafe_status_t semsafe_sim_step(semsafe_sim_t* sim, double period_s);
/* Simulated time [s]. [rt] */
SEMSAFE_API semsafe_status_t semsafe_sim_time(const semsafe_sim_t* sim, double* time_s);
/* World pose of arm `arm`'s TCP: position[3] [m] and rotation[9] row-major; either may be NULL. [rt] */
SEMSAFE_API semsafe_status_t semsafe_sim_tcp_pose(const semsafe_sim_t* sim, size_t arm, double* position,
                                                  double* rotation);
/* Event flags accumulated by arm `arm` since creation (bit set; see include/semsafe/sim.hpp
 * EventFlag: 1 torque clamped, 2 position limit hit, 4 velocity limit exceeded, ...). [rt] */
SEMSAFE_API semsafe_status_t semsafe_sim_events(const semsafe_sim_t* sim, size_t arm, uint32_t* accumulated);

/* ============================================================================================== */
/* Experimental (not covered by the ABI promise; compiled only with SEMSAFE_EXPERIMENTAL)          */
/* ============================================================================================== */
#if defined(SEMSAFE_EXPERIMENTAL)
/* Nothing experimental at the moment. */
#endif

#ifdef __cplusplus
}
#endif
#endif /* SEMSAFE_H */
