/* The C ABI from a C99 program: the bad-input table of semsafe.h (each row), and a closed loop
 * through the C API (torque filter + simulator) whose nominal drives each TCP into the other arm;
 * every barrier must stay non-negative; the scene API (JSON and plain structs, each bad-input row,
 * a closed loop where the scene's not_above rule keeps a held cup off a laptop, staleness); run-
 * time settings, reduced mode and gravity compensation. Compiled with -std=c99 -pedantic -Werror. */
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "semsafe.h"

static int g_failures = 0;
#define CHECK(cond)                                                        \
  do {                                                                     \
    if (!(cond)) {                                                         \
      ++g_failures;                                                        \
      fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #cond); \
    }                                                                      \
  } while (0)
#define CHECK_STATUS(expr, expected)                                                              \
  do {                                                                                            \
    semsafe_status_t st_ = (expr);                                                                \
    if (st_ != (expected)) {                                                                      \
      ++g_failures;                                                                               \
      fprintf(stderr, "%s:%d: %s returned %s, expected %s\n", __FILE__, __LINE__, #expr,          \
              semsafe_status_string(st_), semsafe_status_string(expected));                        \
    }                                                                                             \
  } while (0)

#define N 12
static const double kHome[N] = {0.0, -1.6, 1.6, -1.6, -1.6, 0.0, 0.0, -1.6, 1.6, -1.6, -1.6, 0.0};

static void test_version(void) {
  CHECK(semsafe_version() == SEMSAFE_VERSION_NUMBER);
  CHECK(semsafe_abi_version() == SEMSAFE_ABI_VERSION);
  CHECK(strncmp(semsafe_status_string(SEMSAFE_ERR_OUT_OF_MEMORY), "SEMSAFE_ERR_OUT_OF_MEMORY", 25) == 0);
  CHECK(strncmp(semsafe_status_string((semsafe_status_t)999), "SEMSAFE_ERR_UNKNOWN", 19) == 0);
  CHECK(strcmp(semsafe_category_name(SEMSAFE_CATEGORY_SELF), "C_self") == 0);
  CHECK((semsafe_capabilities() & SEMSAFE_CAP_TORQUE_FILTER) != 0);
}

static void test_loading(const char* models) {
  char path[1024], err[256];
  semsafe_model_t* m = NULL;
  semsafe_cell_t* c = NULL;
  size_t dof = 0;
  /* missing file → IO with the path in the caller buffer */
  CHECK_STATUS(semsafe_model_load_json_file("/nonexistent/robot.json", &m, err, sizeof err), SEMSAFE_ERR_IO);
  CHECK(m == NULL);
  CHECK(strstr(err, "/nonexistent/robot.json") != NULL);
  CHECK_STATUS(semsafe_model_load_urdf_file("/nonexistent/robot.urdf", NULL, &m, err, sizeof err), SEMSAFE_ERR_IO);
  CHECK_STATUS(semsafe_cell_load_file("/nonexistent/cell.json", &c, err, sizeof err), SEMSAFE_ERR_IO);
  /* malformed strings → PARSE */
  CHECK_STATUS(semsafe_model_load_urdf_string("<robot name='x'><link name=", NULL, &m, err, sizeof err), SEMSAFE_ERR_PARSE);
  CHECK(strlen(err) > 0);
  CHECK_STATUS(semsafe_model_load_urdf_string("", NULL, &m, NULL, 0), SEMSAFE_ERR_PARSE);
  /* NULL arguments */
  CHECK_STATUS(semsafe_model_load_json_file(NULL, &m, err, sizeof err), SEMSAFE_ERR_NULL_ARGUMENT);
  snprintf(path, sizeof path, "%s/robots/ur5e.json", models);
  CHECK_STATUS(semsafe_model_load_json_file(path, NULL, err, sizeof err), SEMSAFE_ERR_NULL_ARGUMENT);
  /* a tiny error buffer is truncated and NUL-terminated */
  err[0] = 'x';
  err[1] = 'y';
  CHECK_STATUS(semsafe_model_load_json_file("/nonexistent", &m, err, 1), SEMSAFE_ERR_IO);
  CHECK(err[0] == '\0');
  /* good loads */
  CHECK_STATUS(semsafe_model_load_json_file(path, &m, err, sizeof err), SEMSAFE_OK);
  CHECK_STATUS(semsafe_model_dof(m, &dof), SEMSAFE_OK);
  CHECK(dof == 6);
  CHECK(strlen(semsafe_model_name(m)) > 0);
  CHECK_STATUS(semsafe_cell_from_model(m, 0.0, &c, err, sizeof err), SEMSAFE_OK);
  CHECK_STATUS(semsafe_cell_dof(c, &dof), SEMSAFE_OK);
  CHECK(dof == 6);
  semsafe_cell_destroy(c);
  CHECK_STATUS(semsafe_cell_from_model(m, NAN, &c, err, sizeof err), SEMSAFE_ERR_NOT_FINITE);
  CHECK(c == NULL);
  semsafe_model_destroy(m);
  m = NULL;
  {
    semsafe_urdf_options_t o;
    semsafe_urdf_options_default(&o);
    snprintf(path, sizeof path, "%s/robots/ur10e.urdf", models);
    CHECK_STATUS(semsafe_model_load_urdf_file(path, &o, &m, err, sizeof err), SEMSAFE_OK);
    semsafe_model_destroy(m);
    m = NULL;
    o.struct_size = 4; /* smaller than the oldest layout */
    CHECK_STATUS(semsafe_model_load_urdf_file(path, &o, &m, err, sizeof err), SEMSAFE_ERR_INVALID_ARGUMENT);
    semsafe_urdf_options_default(&o);
    o.acceleration_limit = INFINITY;
    CHECK_STATUS(semsafe_model_load_urdf_file(path, &o, &m, err, sizeof err), SEMSAFE_ERR_NOT_FINITE);
  }
  semsafe_model_destroy(NULL);
  semsafe_cell_destroy(NULL);
  CHECK_STATUS(semsafe_model_dof(NULL, &dof), SEMSAFE_ERR_NULL_ARGUMENT);
  CHECK_STATUS(semsafe_cell_dof(NULL, &dof), SEMSAFE_ERR_NULL_ARGUMENT);
}

static semsafe_cell_t* load_cell(const char* models) {
  char path[1024], err[256];
  semsafe_cell_t* c = NULL;
  snprintf(path, sizeof path, "%s/cells/dual_ur.json", models);
  if (semsafe_cell_load_file(path, &c, err, sizeof err) != SEMSAFE_OK) fprintf(stderr, "cell: %s\n", err);
  return c;
}

static void test_filter_bad_input(const semsafe_cell_t* cell) {
  semsafe_filter_settings_t s;
  semsafe_environment_t env;
  semsafe_filter_t* f = NULL;
  semsafe_nominal_t nom;
  semsafe_task_target_t t[2];
  double q[N], qd[N], cmd[N], safe[N];
  char err[256];
  size_t i;
  const double box[24] = {0.4, 0.25, 0, 0.7, 0.25, 0, 0.4, 0.45, 0, 0.7, 0.45, 0,
                          0.4, 0.25, 0.03, 0.7, 0.25, 0.03, 0.4, 0.45, 0.03, 0.7, 0.45, 0.03};
  const double flat[12] = {0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0};
  semsafe_obstacle_t obs[2];
  obs[0].vertices = box;
  obs[0].vertex_count = 8;
  obs[0].name = "laptop";
  semsafe_filter_settings_default(&s);
  semsafe_environment_default(&env);
  env.obstacles = obs;
  env.obstacle_count = 1;

  /* creation */
  CHECK_STATUS(semsafe_filter_create(NULL, SEMSAFE_LEVEL_TORQUE, &s, &env, &f, err, sizeof err), SEMSAFE_ERR_NULL_ARGUMENT);
  CHECK_STATUS(semsafe_filter_create(cell, SEMSAFE_LEVEL_TORQUE, &s, &env, NULL, err, sizeof err), SEMSAFE_ERR_NULL_ARGUMENT);
  CHECK_STATUS(semsafe_filter_create(cell, (semsafe_filter_level_t)7, &s, &env, &f, err, sizeof err), SEMSAFE_ERR_INVALID_ARGUMENT);
  /* negative enum values are defined too (the C++ side sees a value of the enum type: UBSan checks it) */
  CHECK_STATUS(semsafe_filter_create(cell, (semsafe_filter_level_t)-1, &s, &env, &f, err, sizeof err), SEMSAFE_ERR_INVALID_ARGUMENT);
  CHECK(strstr(err, "level -1 is not") != NULL);
  CHECK(strcmp(semsafe_category_name((semsafe_category_t)-1), "unknown") == 0);
  CHECK(strstr(semsafe_status_string((semsafe_status_t)-7), "unknown status") != NULL);
  s.struct_size = 8;
  CHECK_STATUS(semsafe_filter_create(cell, SEMSAFE_LEVEL_TORQUE, &s, &env, &f, err, sizeof err), SEMSAFE_ERR_INVALID_ARGUMENT);
  CHECK(strstr(err, "struct_size") != NULL);
  semsafe_filter_settings_default(&s);
  s.period_s = -1.0;
  CHECK_STATUS(semsafe_filter_create(cell, SEMSAFE_LEVEL_TORQUE, &s, &env, &f, err, sizeof err), SEMSAFE_ERR_INVALID_ARGUMENT);
  s.period_s = NAN;
  CHECK_STATUS(semsafe_filter_create(cell, SEMSAFE_LEVEL_TORQUE, &s, &env, &f, err, sizeof err), SEMSAFE_ERR_NOT_FINITE);
  semsafe_filter_settings_default(&s);
  {
    /* a caller built against a newer header: its unknown fields must be zero, never ignored */
    struct {
      semsafe_filter_settings_t s;
      double future_safety_field;
    } newer;
    memset(&newer, 0, sizeof newer);
    semsafe_filter_settings_default(&newer.s);
    newer.s.struct_size = (uint32_t)sizeof newer;
    newer.future_safety_field = 1.0;
    CHECK_STATUS(semsafe_filter_create(cell, SEMSAFE_LEVEL_TORQUE, &newer.s, &env, &f, err, sizeof err), SEMSAFE_ERR_INVALID_ARGUMENT);
    CHECK(strstr(err, "of the unknown tail is set") != NULL);
    newer.s.struct_size = 100000;
    CHECK_STATUS(semsafe_filter_create(cell, SEMSAFE_LEVEL_TORQUE, &newer.s, &env, &f, err, sizeof err), SEMSAFE_ERR_INVALID_ARGUMENT);
    CHECK(strstr(err, "is not a layout size") != NULL);
    newer.s.struct_size = (uint32_t)sizeof newer;
    newer.future_safety_field = 0.0;
    CHECK_STATUS(semsafe_filter_create(cell, SEMSAFE_LEVEL_TORQUE, &newer.s, &env, &f, err, sizeof err), SEMSAFE_OK);
    semsafe_filter_destroy(f);
    f = NULL;
  }
  env.struct_size = 4;
  CHECK_STATUS(semsafe_filter_create(cell, SEMSAFE_LEVEL_TORQUE, &s, &env, &f, err, sizeof err), SEMSAFE_ERR_INVALID_ARGUMENT);
  semsafe_environment_default(&env);
  env.obstacles = obs;
  env.obstacle_count = 2;
  obs[1].vertices = flat;
  obs[1].vertex_count = 4;
  obs[1].name = NULL;
  CHECK_STATUS(semsafe_filter_create(cell, SEMSAFE_LEVEL_TORQUE, &s, &env, &f, err, sizeof err), SEMSAFE_ERR_INVALID_ARGUMENT);
  CHECK(strstr(err, "obstacles[1]") != NULL);
  obs[1].vertices = NULL;
  CHECK_STATUS(semsafe_filter_create(cell, SEMSAFE_LEVEL_TORQUE, &s, &env, &f, err, sizeof err), SEMSAFE_ERR_NULL_ARGUMENT);
  s.max_obstacles = 1;
  CHECK_STATUS(semsafe_filter_create(cell, SEMSAFE_LEVEL_TORQUE, &s, &env, &f, err, sizeof err), SEMSAFE_ERR_CAPACITY);
  CHECK(f == NULL);
  semsafe_filter_settings_default(&s);
  env.obstacle_count = 1;
  CHECK_STATUS(semsafe_filter_create(cell, SEMSAFE_LEVEL_TORQUE, &s, &env, &f, err, sizeof err), SEMSAFE_OK);
  if (f == NULL) return;

  /* steps */
  memcpy(q, kHome, sizeof q);
  memset(qd, 0, sizeof qd);
  semsafe_nominal_default(&nom);
  CHECK(semsafe_filter_row_name(f, 0) == NULL); /* before any step */
  CHECK_STATUS(semsafe_filter_row_info(f, 0, NULL, NULL), SEMSAFE_ERR_WRONG_STATE);
  CHECK(strstr(semsafe_filter_last_error(f), "no step yet") != NULL); /* every failing call says why */
  CHECK_STATUS(semsafe_filter_nominal_command(f, cmd, N), SEMSAFE_ERR_WRONG_STATE);
  CHECK_STATUS(semsafe_filter_step(f, q, qd, N, &nom, cmd, N), SEMSAFE_OK);
  CHECK(strcmp(semsafe_filter_last_error(f), "") == 0);
  memcpy(safe, cmd, sizeof safe);
  for (i = 0; i < N; ++i) cmd[i] = -12345.0;
  CHECK_STATUS(semsafe_filter_step(NULL, q, qd, N, &nom, cmd, N), SEMSAFE_ERR_NULL_ARGUMENT);
  CHECK_STATUS(semsafe_filter_step(f, NULL, qd, N, &nom, cmd, N), SEMSAFE_ERR_NULL_ARGUMENT);
  CHECK(memcmp(cmd, safe, sizeof safe) == 0); /* the previous safe command, not garbage */
  CHECK(strstr(semsafe_filter_last_error(f), "q is NULL") != NULL);
  {
    double fast[N];
    for (i = 0; i < N; ++i) fast[i] = 1e308;
    CHECK_STATUS(semsafe_filter_step(f, q, fast, N, &nom, cmd, N), SEMSAFE_ERR_INVALID_ARGUMENT);
    CHECK(memcmp(cmd, safe, sizeof safe) == 0);
    CHECK(strstr(semsafe_filter_last_error(f), "qd[0] = 1e+308 rad/s is beyond twice the joint's velocity limit") != NULL);
  }
  CHECK_STATUS(semsafe_filter_step(f, q, NULL, N, &nom, cmd, N), SEMSAFE_ERR_NULL_ARGUMENT);
  CHECK_STATUS(semsafe_filter_step(f, q, qd, N, NULL, cmd, N), SEMSAFE_ERR_NULL_ARGUMENT);
  CHECK_STATUS(semsafe_filter_step(f, q, qd, N, &nom, NULL, N), SEMSAFE_ERR_NULL_ARGUMENT);
  {
    struct {
      semsafe_nominal_t n;
      int64_t future_field;
    } newer;
    memset(&newer, 0, sizeof newer);
    newer.n = nom;
    newer.n.struct_size = (uint32_t)sizeof newer;
    newer.future_field = 7;
    CHECK_STATUS(semsafe_filter_step(f, q, qd, N, &newer.n, cmd, N), SEMSAFE_ERR_INVALID_ARGUMENT);
    CHECK(memcmp(cmd, safe, sizeof safe) == 0);
    CHECK(strstr(semsafe_filter_last_error(f), "unknown tail is set") != NULL);
  }
  CHECK_STATUS(semsafe_filter_step(f, q, qd, N - 1, &nom, cmd, N), SEMSAFE_ERR_SIZE_MISMATCH);
  CHECK_STATUS(semsafe_filter_step(f, q, qd, N, &nom, cmd, N + 1), SEMSAFE_ERR_SIZE_MISMATCH);
  q[3] = NAN;
  CHECK_STATUS(semsafe_filter_step(f, q, qd, N, &nom, cmd, N), SEMSAFE_ERR_NOT_FINITE);
  CHECK(strstr(semsafe_filter_last_error(f), "q[3]") != NULL);
  CHECK(memcmp(cmd, safe, sizeof safe) == 0);
  q[3] = kHome[3];
  qd[5] = INFINITY;
  CHECK_STATUS(semsafe_filter_step(f, q, qd, N, &nom, cmd, N), SEMSAFE_ERR_NOT_FINITE);
  qd[5] = 0.0;
  q[2] = 100.0; /* beyond ±2π */
  CHECK_STATUS(semsafe_filter_step(f, q, qd, N, &nom, cmd, N), SEMSAFE_ERR_INVALID_ARGUMENT);
  CHECK(strstr(semsafe_filter_last_error(f), "outside its range") != NULL);
  q[2] = kHome[2];
  nom.struct_size = 4;
  CHECK_STATUS(semsafe_filter_step(f, q, qd, N, &nom, cmd, N), SEMSAFE_ERR_INVALID_ARGUMENT);
  semsafe_nominal_default(&nom);
  nom.source = 9;
  CHECK_STATUS(semsafe_filter_step(f, q, qd, N, &nom, cmd, N), SEMSAFE_ERR_INVALID_ARGUMENT);
  nom.source = SEMSAFE_NOMINAL_JOINT_COMMAND;
  CHECK_STATUS(semsafe_filter_step(f, q, qd, N, &nom, cmd, N), SEMSAFE_ERR_NULL_ARGUMENT);
  nom.joint_command = qd;
  nom.joint_command_size = N - 2;
  CHECK_STATUS(semsafe_filter_step(f, q, qd, N, &nom, cmd, N), SEMSAFE_ERR_SIZE_MISMATCH);
  nom.joint_command_size = N;
  qd[0] = NAN;
  CHECK_STATUS(semsafe_filter_step(f, q, qd, N, &nom, cmd, N), SEMSAFE_ERR_NOT_FINITE);
  qd[0] = 0.0;
  semsafe_nominal_default(&nom);
  nom.targets = t;
  nom.target_count = 1;
  semsafe_task_target_set(&t[0], NULL, NULL);
  semsafe_task_target_set(&t[1], NULL, NULL);
  CHECK_STATUS(semsafe_filter_step(f, q, qd, N, &nom, cmd, N), SEMSAFE_ERR_SIZE_MISMATCH);
  nom.target_count = 2;
  nom.targets = NULL;
  CHECK_STATUS(semsafe_filter_step(f, q, qd, N, &nom, cmd, N), SEMSAFE_ERR_NULL_ARGUMENT);
  nom.targets = t;
  t[1].rotation[0] = 2.0; /* not orthonormal */
  CHECK_STATUS(semsafe_filter_step(f, q, qd, N, &nom, cmd, N), SEMSAFE_ERR_INVALID_ARGUMENT);
  t[1].rotation[0] = NAN;
  CHECK_STATUS(semsafe_filter_step(f, q, qd, N, &nom, cmd, N), SEMSAFE_ERR_NOT_FINITE);
  t[1].rotation_kind = SEMSAFE_ROTATION_QUATERNION;
  t[1].quaternion[0] = 0.0;
  CHECK_STATUS(semsafe_filter_step(f, q, qd, N, &nom, cmd, N), SEMSAFE_ERR_INVALID_ARGUMENT);
  t[1].rotation_kind = 5;
  CHECK_STATUS(semsafe_filter_step(f, q, qd, N, &nom, cmd, N), SEMSAFE_ERR_INVALID_ARGUMENT);
  t[1].rotation_kind = SEMSAFE_ROTATION_QUATERNION;
  t[1].quaternion[0] = 2.0; /* normalised by the filter */
  t[0].position[1] = INFINITY;
  CHECK_STATUS(semsafe_filter_step(f, q, qd, N, &nom, cmd, N), SEMSAFE_ERR_NOT_FINITE);
  t[0].active = 0; /* inactive targets are not read */
  nom.posture = q;
  nom.posture_size = 3;
  CHECK_STATUS(semsafe_filter_step(f, q, qd, N, &nom, cmd, N), SEMSAFE_ERR_SIZE_MISMATCH);
  nom.posture_size = N;
  CHECK(memcmp(cmd, safe, sizeof safe) == 0);
  CHECK_STATUS(semsafe_filter_step(f, q, qd, N, &nom, cmd, N), SEMSAFE_OK);
  for (i = 0; i < N; ++i) CHECK(isfinite(cmd[i]));
  {
    semsafe_diagnostics_t d;
    memset(&d, 0, sizeof d);
    CHECK_STATUS(semsafe_filter_get_diagnostics(f, &d), SEMSAFE_ERR_INVALID_ARGUMENT); /* struct_size 0 */
    d.struct_size = sizeof d;
    CHECK_STATUS(semsafe_filter_get_diagnostics(NULL, &d), SEMSAFE_ERR_NULL_ARGUMENT);
    CHECK_STATUS(semsafe_filter_get_diagnostics(f, NULL), SEMSAFE_ERR_NULL_ARGUMENT);
    CHECK_STATUS(semsafe_filter_get_diagnostics(f, &d), SEMSAFE_OK);
    CHECK(d.step_status == SEMSAFE_OK);
    CHECK(d.steps == 2);
    CHECK(d.rejected_steps >= 20);
    CHECK(d.rows >= 100);
    CHECK(d.h_min[SEMSAFE_CATEGORY_SELF] > 0.0 && d.h_min[SEMSAFE_CATEGORY_ENVIRONMENT] > 0.0);
    CHECK(isinf(d.h_min[SEMSAFE_CATEGORY_SEMANTIC]));
    CHECK(semsafe_filter_row_name(f, 0) != NULL);
    CHECK(semsafe_filter_row_name(f, (size_t)d.rows) == NULL);
    CHECK(semsafe_filter_active_row_name(f, (size_t)d.active_rows) == NULL);
    {
      semsafe_category_t cat;
      double h;
      CHECK_STATUS(semsafe_filter_row_info(f, 0, &cat, &h), SEMSAFE_OK);
      CHECK(cat <= SEMSAFE_CATEGORY_SEMANTIC && isfinite(h));
      CHECK_STATUS(semsafe_filter_row_info(f, (size_t)d.rows, &cat, &h), SEMSAFE_ERR_INVALID_ARGUMENT);
    }
  }
  CHECK_STATUS(semsafe_filter_nominal_command(f, cmd, N - 1), SEMSAFE_ERR_SIZE_MISMATCH);
  CHECK_STATUS(semsafe_filter_nominal_command(f, NULL, N), SEMSAFE_ERR_NULL_ARGUMENT);
  CHECK_STATUS(semsafe_filter_nominal_command(f, cmd, N), SEMSAFE_OK);
  /* set_environment: bad input keeps the old environment */
  env.obstacle_count = 5;
  CHECK_STATUS(semsafe_filter_set_environment(f, &env), SEMSAFE_ERR_NULL_ARGUMENT); /* obstacles[1] NULL */
  CHECK(strlen(semsafe_filter_last_error(f)) > 0);
  CHECK_STATUS(semsafe_filter_set_environment(f, NULL), SEMSAFE_ERR_NULL_ARGUMENT);
  CHECK_STATUS(semsafe_filter_set_environment(NULL, &env), SEMSAFE_ERR_NULL_ARGUMENT);
  {
    /* input points are capped before the hull (4 000 points ran the hull for 17 s to minutes
       before any answer): 256 pass — a cube's corners and points inside it — 257 are refused */
    static double pts[3 * 4000];
    semsafe_obstacle_t big = {pts, 256, "cloud"};
    semsafe_environment_t e2;
    size_t k;
    semsafe_environment_default(&e2);
    for (k = 0; k < 4000; ++k) {
      const int corner = k < 8;
      pts[3 * k + 0] = 0.6 + (corner ? ((k & 1) ? 0.05 : -0.05) : 0.04 * sin(1.0 * k));
      pts[3 * k + 1] = 0.3 + (corner ? ((k & 2) ? 0.05 : -0.05) : 0.04 * cos(1.3 * k));
      pts[3 * k + 2] = 0.05 + (corner ? ((k & 4) ? 0.05 : -0.05) : 0.04 * sin(0.7 * k));
    }
    e2.obstacles = &big;
    e2.obstacle_count = 1;
    CHECK_STATUS(semsafe_filter_set_environment(f, &e2), SEMSAFE_OK);
    big.vertex_count = 257;
    CHECK_STATUS(semsafe_filter_set_environment(f, &e2), SEMSAFE_ERR_CAPACITY);
    CHECK(strstr(semsafe_filter_last_error(f), "257 input vertices, more than 256") != NULL);
    big.vertex_count = 4000;
    CHECK_STATUS(semsafe_filter_set_environment(f, &e2), SEMSAFE_ERR_CAPACITY);
  }
  env.obstacle_count = 0;
  env.workspace_enabled = 1;
  env.workspace_min[0] = 3.0;
  CHECK_STATUS(semsafe_filter_set_environment(f, &env), SEMSAFE_ERR_INVALID_ARGUMENT);
  semsafe_environment_default(&env);
  CHECK_STATUS(semsafe_filter_set_environment(f, &env), SEMSAFE_OK);
  CHECK(semsafe_filter_active_row_name(NULL, 0) == NULL);
  CHECK(strlen(semsafe_filter_last_error(NULL)) > 0);
  semsafe_filter_destroy(f);
  semsafe_filter_destroy(NULL);
}

static void test_sim_bad_input(const semsafe_cell_t* cell) {
  semsafe_sim_settings_t s;
  semsafe_sim_t* sim = NULL;
  double q[N], qd[N], p[3], R[9], t;
  uint32_t ev;
  char err[256];
  semsafe_sim_settings_default(&s);
  s.struct_size = 2;
  CHECK_STATUS(semsafe_sim_create(cell, &s, &sim, err, sizeof err), SEMSAFE_ERR_INVALID_ARGUMENT);
  semsafe_sim_settings_default(&s);
  s.actuation = 9;
  CHECK_STATUS(semsafe_sim_create(cell, &s, &sim, err, sizeof err), SEMSAFE_ERR_INVALID_ARGUMENT);
  semsafe_sim_settings_default(&s);
  s.max_substep_s = 0.01; /* > 1 ms: rejected by the simulator */
  CHECK_STATUS(semsafe_sim_create(cell, &s, &sim, err, sizeof err), SEMSAFE_ERR_INVALID_ARGUMENT);
  CHECK_STATUS(semsafe_sim_create(NULL, NULL, &sim, err, sizeof err), SEMSAFE_ERR_NULL_ARGUMENT);
  CHECK_STATUS(semsafe_sim_create(cell, NULL, NULL, err, sizeof err), SEMSAFE_ERR_NULL_ARGUMENT);
  CHECK_STATUS(semsafe_sim_create(cell, NULL, &sim, err, sizeof err), SEMSAFE_OK);
  if (sim == NULL) return;
  memcpy(q, kHome, sizeof q);
  memset(qd, 0, sizeof qd);
  CHECK_STATUS(semsafe_sim_set_state(NULL, q, qd, N), SEMSAFE_ERR_NULL_ARGUMENT);
  CHECK_STATUS(semsafe_sim_set_state(sim, NULL, qd, N), SEMSAFE_ERR_NULL_ARGUMENT);
  CHECK_STATUS(semsafe_sim_set_state(sim, q, qd, N + 1), SEMSAFE_ERR_SIZE_MISMATCH);
  q[0] = NAN;
  CHECK_STATUS(semsafe_sim_set_state(sim, q, qd, N), SEMSAFE_ERR_NOT_FINITE);
  q[0] = 50.0;
  CHECK_STATUS(semsafe_sim_set_state(sim, q, qd, N), SEMSAFE_ERR_INVALID_ARGUMENT);
  CHECK(strstr(semsafe_sim_last_error(sim), "q[0]") != NULL);
  q[0] = 0.0;
  CHECK_STATUS(semsafe_sim_set_state(sim, q, qd, N), SEMSAFE_OK);
  CHECK(strcmp(semsafe_sim_last_error(sim), "") == 0);
  CHECK_STATUS(semsafe_sim_set_command(sim, NULL, N), SEMSAFE_ERR_NULL_ARGUMENT);
  CHECK_STATUS(semsafe_sim_set_command(sim, qd, 3), SEMSAFE_ERR_SIZE_MISMATCH);
  qd[1] = INFINITY;
  CHECK_STATUS(semsafe_sim_set_command(sim, qd, N), SEMSAFE_ERR_NOT_FINITE);
  qd[1] = 0.0;
  CHECK_STATUS(semsafe_sim_set_command(sim, qd, N), SEMSAFE_OK);
  CHECK_STATUS(semsafe_sim_step(sim, -1.0), SEMSAFE_ERR_INVALID_ARGUMENT);
  CHECK_STATUS(semsafe_sim_step(sim, NAN), SEMSAFE_ERR_NOT_FINITE);
  CHECK_STATUS(semsafe_sim_step(NULL, 0.0), SEMSAFE_ERR_NULL_ARGUMENT);
  CHECK_STATUS(semsafe_sim_step(sim, 0.0), SEMSAFE_OK);
  CHECK_STATUS(semsafe_sim_time(sim, &t), SEMSAFE_OK);
  CHECK(fabs(t - 0.002) < 1e-12);
  CHECK_STATUS(semsafe_sim_time(sim, NULL), SEMSAFE_ERR_NULL_ARGUMENT);
  CHECK_STATUS(semsafe_sim_get_state(sim, q, NULL, N), SEMSAFE_OK);
  CHECK_STATUS(semsafe_sim_get_state(sim, q, qd, 2), SEMSAFE_ERR_SIZE_MISMATCH);
  CHECK_STATUS(semsafe_sim_get_state(NULL, q, qd, N), SEMSAFE_ERR_NULL_ARGUMENT);
  CHECK_STATUS(semsafe_sim_tcp_pose(sim, 1, p, R), SEMSAFE_OK);
  CHECK(fabs(R[0] * R[0] + R[1] * R[1] + R[2] * R[2] - 1.0) < 1e-9);
  CHECK_STATUS(semsafe_sim_tcp_pose(sim, 2, p, R), SEMSAFE_ERR_INVALID_ARGUMENT);
  CHECK(strstr(semsafe_sim_last_error(sim), "arm 2, the cell has 2 arms") != NULL);
  CHECK_STATUS(semsafe_sim_events(sim, 0, &ev), SEMSAFE_OK);
  CHECK_STATUS(semsafe_sim_events(sim, 7, &ev), SEMSAFE_ERR_INVALID_ARGUMENT);
  CHECK_STATUS(semsafe_sim_events(sim, 0, NULL), SEMSAFE_ERR_NULL_ARGUMENT);
  semsafe_sim_destroy(sim);
  semsafe_sim_destroy(NULL);
}

/* Closed loop: torque filter on the simulator; each arm's nominal target is the other arm's TCP. */
static void test_closed_loop(const semsafe_cell_t* cell) {
  semsafe_filter_t* f = NULL;
  semsafe_sim_t* sim = NULL;
  semsafe_sim_settings_t ss;
  semsafe_nominal_t nom;
  semsafe_task_target_t t[2];
  semsafe_diagnostics_t d;
  double q[N], qd[N], cmd[N], p0[3], p1[3], R0[9], R1[9];
  double min_h[SEMSAFE_CATEGORY_COUNT] = {1e9, 1e9, 1e9, 1e9};
  int k, c, modified = 0, active_named = 0;
  char err[256];
  semsafe_sim_settings_default(&ss);
  ss.hard_stops = 0; /* a violated joint limit must show up in h, not be hidden by the plant */
  CHECK_STATUS(semsafe_filter_create(cell, SEMSAFE_LEVEL_TORQUE, NULL, NULL, &f, err, sizeof err), SEMSAFE_OK);
  CHECK_STATUS(semsafe_sim_create(cell, &ss, &sim, err, sizeof err), SEMSAFE_OK);
  if (f == NULL || sim == NULL) return;
  memcpy(q, kHome, sizeof q);
  memset(qd, 0, sizeof qd);
  CHECK_STATUS(semsafe_sim_set_state(sim, q, qd, N), SEMSAFE_OK);
  CHECK_STATUS(semsafe_sim_tcp_pose(sim, 0, p0, R0), SEMSAFE_OK);
  CHECK_STATUS(semsafe_sim_tcp_pose(sim, 1, p1, R1), SEMSAFE_OK);
  semsafe_task_target_set(&t[0], p1, R0); /* UR5e → the UR10e's TCP */
  semsafe_task_target_set(&t[1], p0, R1); /* UR10e → the UR5e's TCP */
  semsafe_nominal_default(&nom);
  nom.targets = t;
  nom.target_count = 2;
  d.struct_size = sizeof d;
  for (k = 0; k < 1500; ++k) { /* 3 s at 500 Hz */
    CHECK_STATUS(semsafe_sim_get_state(sim, q, qd, N), SEMSAFE_OK);
    if (semsafe_filter_step(f, q, qd, N, &nom, cmd, N) != SEMSAFE_OK) {
      ++g_failures;
      fprintf(stderr, "step %d: %s\n", k, semsafe_filter_last_error(f));
      break;
    }
    CHECK_STATUS(semsafe_filter_get_diagnostics(f, &d), SEMSAFE_OK);
    for (c = 0; c < SEMSAFE_CATEGORY_COUNT; ++c)
      if (d.h_min[c] < min_h[c]) min_h[c] = d.h_min[c];
    if (d.outcome != SEMSAFE_OUTCOME_NOMINAL) ++modified;
    if (d.active_rows > 0 && semsafe_filter_active_row_name(f, 0) != NULL &&
        strncmp(semsafe_filter_active_row_name(f, 0), "C_", 2) == 0)
      ++active_named;
    CHECK_STATUS(semsafe_sim_set_command(sim, cmd, N), SEMSAFE_OK);
    CHECK_STATUS(semsafe_sim_step(sim, 0.0), SEMSAFE_OK);
  }
  printf("closed loop (torque, C API): min h lim %.3e self %.3e env %.3e; %d of 1500 steps modified, %d with named active rows\n",
         min_h[0], min_h[1], min_h[2], modified, active_named);
  CHECK(min_h[SEMSAFE_CATEGORY_LIMIT] >= -1e-6);
  CHECK(min_h[SEMSAFE_CATEGORY_SELF] >= -1e-6);
  CHECK(min_h[SEMSAFE_CATEGORY_ENVIRONMENT] >= -1e-6);
  CHECK(min_h[SEMSAFE_CATEGORY_SELF] < 0.05); /* the nominal really drove the arms together */
  CHECK(modified > 100);
  CHECK(active_named > 0);
  semsafe_sim_destroy(sim);
  semsafe_filter_destroy(f);
}

/* A sensor that fails for 2 s (1000 NaN states) in the middle of a motion, then recovers, at both
 * levels, the returned commands driving the simulator: each rejection brakes (velocity level: every
 * joint's command falls towards 0 by at most what the drive follows — the simulator never limits
 * its acceleration; torque level: within the torque limits, the arm stops and is held against
 * gravity, never dropped), the 25th consecutive rejection latches the protective stop, a good
 * state then still brakes with SEMSAFE_ERR_PROTECTIVE_STOP, reset resumes, and the first filtered
 * step after it finds every barrier non-negative (the arm did not coast into anything). */
static void protective_stop_run(const semsafe_cell_t* cell, semsafe_filter_level_t level) {
  semsafe_filter_t* f = NULL;
  semsafe_sim_t* sim = NULL;
  semsafe_sim_settings_t ss;
  semsafe_nominal_t nom;
  semsafe_task_target_t t[2];
  semsafe_diagnostics_t d;
  double q[N], qd[N], cmd[N], prev[N], p0[3], R0[9], p1[3], R1[9], pf[3], Rf[9], pe[3], Re[9], vmax[N], tmax[N], nanv[N];
  double max_speed_at_fault = 0.0, moved = 0.0;
  int k, c, latched_at = -1, rose = 0, over_torque = 0;
  uint32_t ev0[2] = {0, 0}, ev1[2] = {0, 0};
  char err[256];
  const int torque = level == SEMSAFE_LEVEL_TORQUE;
  semsafe_filter_settings_t fs;
  semsafe_sim_settings_default(&ss);
  semsafe_filter_settings_default(&fs);
  CHECK(fs.protective_stop_after == 25 && fs.brake_damping == 50.0);
  CHECK(fs.step_budget_s == 0.0 && fs.qp_work_budget == 1000);
  if (!torque) { /* a stiff velocity loop, and the filter told its time constant */
    ss.actuation = SEMSAFE_ACTUATION_VELOCITY;
    ss.velocity_bandwidth_rad_s = 500.0;
    fs.velocity_tracking_time_s = 1.0 / 500.0;
  }
  CHECK_STATUS(semsafe_filter_create(cell, level, &fs, NULL, &f, err, sizeof err), SEMSAFE_OK);
  CHECK_STATUS(semsafe_sim_create(cell, &ss, &sim, err, sizeof err), SEMSAFE_OK);
  if (f == NULL || sim == NULL) return;
  CHECK_STATUS(semsafe_cell_joint_limits(cell, NULL, NULL, vmax, tmax, N), SEMSAFE_OK);
  for (c = 0; c < N; ++c) nanv[c] = NAN;
  memcpy(q, kHome, sizeof q);
  memset(qd, 0, sizeof qd);
  CHECK_STATUS(semsafe_sim_set_state(sim, q, qd, N), SEMSAFE_OK);
  CHECK_STATUS(semsafe_sim_tcp_pose(sim, 0, p0, R0), SEMSAFE_OK);
  CHECK_STATUS(semsafe_sim_tcp_pose(sim, 1, p1, R1), SEMSAFE_OK);
  p0[1] += 0.3; /* a target 30 cm away for each arm: they are moving when the sensor fails */
  p1[1] -= 0.3;
  semsafe_task_target_set(&t[0], p0, R0);
  semsafe_task_target_set(&t[1], p1, R1);
  semsafe_nominal_default(&nom);
  nom.targets = t;
  nom.target_count = 2;
  d.struct_size = sizeof d;
  CHECK(sizeof d == 192);
  for (k = 0; k < 150; ++k) { /* 0.3 s of motion */
    CHECK_STATUS(semsafe_sim_get_state(sim, q, qd, N), SEMSAFE_OK);
    CHECK_STATUS(semsafe_filter_step(f, q, qd, N, &nom, cmd, N), SEMSAFE_OK);
    CHECK_STATUS(semsafe_sim_set_command(sim, cmd, N), SEMSAFE_OK);
    CHECK_STATUS(semsafe_sim_step(sim, 0.0), SEMSAFE_OK);
  }
  CHECK_STATUS(semsafe_sim_get_state(sim, q, qd, N), SEMSAFE_OK);
  for (c = 0; c < N; ++c) max_speed_at_fault = fmax(max_speed_at_fault, fabs(qd[c]));
  CHECK_STATUS(semsafe_sim_tcp_pose(sim, 0, pf, Rf), SEMSAFE_OK);
  CHECK_STATUS(semsafe_sim_events(sim, 0, &ev0[0]), SEMSAFE_OK);
  CHECK_STATUS(semsafe_sim_events(sim, 1, &ev0[1]), SEMSAFE_OK);
  memcpy(prev, cmd, sizeof prev);
  for (k = 0; k < 1000; ++k) { /* the sensor fails: NaN q and qd */
    const semsafe_status_t st = semsafe_filter_step(f, nanv, nanv, N, &nom, cmd, N);
    CHECK(st == SEMSAFE_ERR_NOT_FINITE);
    CHECK_STATUS(semsafe_filter_get_diagnostics(f, &d), SEMSAFE_OK);
    CHECK(d.braking == 1);
    CHECK(d.consecutive_rejections == k + 1);
    if (d.protective_stop && latched_at < 0) latched_at = k + 1;
    for (c = 0; c < N; ++c) {
      CHECK(isfinite(cmd[c]));
      if (torque) {
        if (fabs(cmd[c]) > tmax[c] + 1e-9) ++over_torque;
      } else if (fabs(cmd[c]) > fabs(prev[c]) + 1e-15 || cmd[c] * prev[c] < 0.0) {
        ++rose; /* a braking command never speeds a joint up or reverses it */
      }
    }
    memcpy(prev, cmd, sizeof prev);
    CHECK_STATUS(semsafe_sim_set_command(sim, cmd, N), SEMSAFE_OK);
    CHECK_STATUS(semsafe_sim_step(sim, 0.0), SEMSAFE_OK);
  }
  CHECK(latched_at == 25);
  CHECK(rose == 0);
  CHECK(over_torque == 0);
  CHECK_STATUS(semsafe_sim_get_state(sim, q, qd, N), SEMSAFE_OK);
  CHECK_STATUS(semsafe_sim_tcp_pose(sim, 0, pe, Re), SEMSAFE_OK);
  moved = sqrt((pe[0] - pf[0]) * (pe[0] - pf[0]) + (pe[1] - pf[1]) * (pe[1] - pf[1]) + (pe[2] - pf[2]) * (pe[2] - pf[2]));
  for (c = 0; c < N; ++c) CHECK(fabs(qd[c]) < 1e-3); /* stopped */
  CHECK(moved < 0.05);                                  /* and held, not dropped (0.5 m before) */
  CHECK_STATUS(semsafe_sim_events(sim, 0, &ev1[0]), SEMSAFE_OK);
  CHECK_STATUS(semsafe_sim_events(sim, 1, &ev1[1]), SEMSAFE_OK);
  for (c = 0; c < 2; ++c) {
    CHECK(((ev1[c] & ~ev0[c]) & (2u | 4u | 32u)) == 0); /* no hard stop, no overspeed, no acceleration limiting */
    if (torque) CHECK(((ev1[c] & ~ev0[c]) & 1u) == 0);   /* no torque clamping */
  }
  printf("protective stop (%s, C API): |qd| %.3f rad/s at the fault, TCP moved %.4f m over 1000 NaN states, latched at %d\n",
         torque ? "torque" : "velocity", max_speed_at_fault, moved, latched_at);
  /* the sensor is back: still stopped until reset */
  CHECK_STATUS(semsafe_filter_step(f, q, qd, N, &nom, cmd, N), SEMSAFE_ERR_PROTECTIVE_STOP);
  CHECK(strstr(semsafe_filter_last_error(f), "protective stop") != NULL);
  CHECK_STATUS(semsafe_filter_get_diagnostics(f, &d), SEMSAFE_OK);
  CHECK(d.protective_stop == 1 && d.braking == 1);
  CHECK_STATUS(semsafe_filter_reset_protective_stop(NULL), SEMSAFE_ERR_NULL_ARGUMENT);
  CHECK_STATUS(semsafe_filter_reset_protective_stop(f), SEMSAFE_OK);
  CHECK_STATUS(semsafe_filter_step(f, q, qd, N, &nom, cmd, N), SEMSAFE_OK);
  CHECK_STATUS(semsafe_filter_get_diagnostics(f, &d), SEMSAFE_OK);
  CHECK(d.protective_stop == 0 && d.consecutive_rejections == 0 && d.braking == 0);
  for (c = 0; c < SEMSAFE_CATEGORY_COUNT; ++c) CHECK(d.h_min[c] >= -1e-6);
  /* rejections the C ABI finds itself (NULL arrays, a wrong size) brake and count as well */
  CHECK_STATUS(semsafe_filter_step(f, NULL, qd, N, &nom, cmd, N), SEMSAFE_ERR_NULL_ARGUMENT);
  CHECK_STATUS(semsafe_filter_step(f, q, qd, N - 1, &nom, cmd, N), SEMSAFE_ERR_SIZE_MISMATCH);
  CHECK_STATUS(semsafe_filter_get_diagnostics(f, &d), SEMSAFE_OK);
  CHECK(d.consecutive_rejections == 2 && d.braking == 1);
  for (c = 0; c < N; ++c) CHECK(isfinite(cmd[c]) && fabs(cmd[c]) <= (torque ? tmax[c] : vmax[c]));
  semsafe_sim_destroy(sim);
  semsafe_filter_destroy(f);
}

static void test_protective_stop(const semsafe_cell_t* cell) {
  protective_stop_run(cell, SEMSAFE_LEVEL_VELOCITY);
  protective_stop_run(cell, SEMSAFE_LEVEL_TORQUE);
}

/* ---------------------------------------------------------------------------------------------- */
/* Scenes and rules                                                                               */
/* ---------------------------------------------------------------------------------------------- */

/* Reads a whole text file into buf (NUL-terminated); 0 on failure. */
static int read_text(const char* path, char* buf, size_t cap) {
  FILE* fp = fopen(path, "rb");
  size_t n;
  if (fp == NULL) return 0;
  n = fread(buf, 1, cap - 1, fp);
  fclose(fp);
  buf[n] = '\0';
  return n > 0 && n < cap - 1;
}

static uint64_t published(const semsafe_scene_t* s) {
  uint64_t c = 0;
  CHECK_STATUS(semsafe_scene_published_count(s, &c), SEMSAFE_OK);
  return c;
}

static const double kIdentity[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
/* A cup of 0.09 × 0.09 × 0.15 m as 8 vertices (object frame, centred). */
static const double kCupVerts[24] = {-0.045, -0.045, -0.075, 0.045, -0.045, -0.075, -0.045, 0.045, -0.075, 0.045, 0.045, -0.075,
                                     -0.045, -0.045, 0.075,  0.045, -0.045, 0.075,  -0.045, 0.045, 0.075,  0.045, 0.045, 0.075};

/* objects: laptop (box, electronic) and cup (vertices, liquid, held by arm 0 at 0.1 m below the TCP) */
static void make_plain_scene(semsafe_scene_object_t obj[2], semsafe_grasp_t* grasp, semsafe_rule_t* rule, semsafe_scene_desc_t* d) {
  semsafe_scene_object_default(&obj[0], "laptop");
  obj[0].attributes = SEMSAFE_ATTR_ELECTRONIC;
  obj[0].position[0] = 0.6;
  obj[0].position[1] = 0.3;
  obj[0].position[2] = 0.01;
  obj[0].box_size[0] = 0.33;
  obj[0].box_size[1] = 0.23;
  obj[0].box_size[2] = 0.02;
  semsafe_scene_object_default(&obj[1], "cup");
  obj[1].label = "cup of water";
  obj[1].attributes = SEMSAFE_ATTR_LIQUID | SEMSAFE_ATTR_CONTAINER;
  obj[1].shape = SEMSAFE_SHAPE_VERTICES;
  obj[1].vertices = kCupVerts;
  obj[1].vertex_count = 8;
  obj[1].mass_kg = 0.3;
  memset(grasp, 0, sizeof *grasp);
  grasp->arm = 0;
  grasp->object = 1;
  memcpy(grasp->rotation, kIdentity, sizeof kIdentity);
  grasp->position[2] = 0.1;
  memset(rule, 0, sizeof *rule);
  rule->kind = SEMSAFE_RULE_NOT_ABOVE;
  rule->subject_kind = SEMSAFE_SUBJECT_HELD_OBJECT;
  rule->arm = 0;
  rule->object = 0;
  rule->margin_m = 0.05;
  semsafe_scene_desc_default(d);
  d->objects = obj;
  d->object_count = 2;
  d->grasps = grasp;
  d->grasp_count = 1;
  d->rules = rule;
  d->rule_count = 1;
}

/* The header's scene rows of the bad-input table, one by one; a rejection never publishes. */
static void test_scene_bad_input(const semsafe_cell_t* cell, const char* models) {
  static char scene_json[65536], rules_json[65536], bad[65536];
  char path[1024], err[512];
  semsafe_scene_settings_t ss;
  semsafe_scene_t* s = NULL;
  semsafe_scene_t* small = NULL;
  semsafe_scene_object_t obj[5];
  semsafe_grasp_t g;
  semsafe_rule_t r[2];
  semsafe_scene_desc_t d;
  size_t count = 0;
  const char* p;
  snprintf(path, sizeof path, "%s/scenes/table4_electronics.json", models);
  CHECK(read_text(path, scene_json, sizeof scene_json));
  snprintf(path, sizeof path, "%s/scenes/rules_example.json", models);
  CHECK(read_text(path, rules_json, sizeof rules_json));

  /* creation */
  CHECK(semsafe_capabilities() & SEMSAFE_CAP_SCENE);
  CHECK_STATUS(semsafe_scene_create(NULL, NULL, &s, err, sizeof err), SEMSAFE_ERR_NULL_ARGUMENT);
  CHECK_STATUS(semsafe_scene_create(cell, NULL, NULL, err, sizeof err), SEMSAFE_ERR_NULL_ARGUMENT);
  semsafe_scene_settings_default(&ss);
  ss.struct_size = 4;
  CHECK_STATUS(semsafe_scene_create(cell, &ss, &s, err, sizeof err), SEMSAFE_ERR_INVALID_ARGUMENT);
  CHECK(strstr(err, "struct_size") != NULL);
  semsafe_scene_settings_default(&ss);
  ss.max_objects = 0;
  CHECK_STATUS(semsafe_scene_create(cell, &ss, &s, err, sizeof err), SEMSAFE_ERR_INVALID_ARGUMENT);
  semsafe_scene_settings_default(&ss);
  ss.max_age_s = NAN;
  CHECK_STATUS(semsafe_scene_create(cell, &ss, &s, err, sizeof err), SEMSAFE_ERR_NOT_FINITE);
  CHECK(s == NULL);
  semsafe_scene_settings_default(&ss);
  ss.max_objects = 4;
  CHECK_STATUS(semsafe_scene_create(cell, &ss, &s, err, sizeof err), SEMSAFE_OK);
  ss.max_objects = 3;
  CHECK_STATUS(semsafe_scene_create(cell, &ss, &small, err, sizeof err), SEMSAFE_OK);
  if (s == NULL || small == NULL) return;

  /* JSON path */
  CHECK_STATUS(semsafe_scene_set_json(NULL, scene_json, NULL, 0.0), SEMSAFE_ERR_NULL_ARGUMENT);
  CHECK_STATUS(semsafe_scene_set_json(s, NULL, NULL, 0.0), SEMSAFE_ERR_NULL_ARGUMENT);
  CHECK(strstr(semsafe_scene_last_error(s), "scene_json is NULL") != NULL);
  CHECK_STATUS(semsafe_scene_set_json(s, "{\"format\": \"semsafe.scene/1\", \"objects\": [", NULL, 0.0), SEMSAFE_ERR_PARSE);
  CHECK(strlen(semsafe_scene_last_error(s)) > 0);
  CHECK_STATUS(semsafe_scene_set_json(s, scene_json, NULL, NAN), SEMSAFE_ERR_NOT_FINITE);
  CHECK_STATUS(semsafe_scene_set_json(small, scene_json, NULL, 0.0), SEMSAFE_ERR_CAPACITY); /* 4 objects, capacity 3 */
  /* unknown attribute: the message names the JSON path */
  strcpy(bad, scene_json);
  p = strstr(bad, "\"electronic\"");
  CHECK(p != NULL);
  if (p != NULL) memcpy(bad + (p - bad), "\"electronix\"", 12);
  CHECK_STATUS(semsafe_scene_set_json(s, bad, NULL, 0.0), SEMSAFE_ERR_PARSE);
  CHECK(strstr(semsafe_scene_last_error(s), "$.objects[0].attributes") != NULL);
  /* unknown rule kind in the rules JSON */
  strcpy(bad, rules_json);
  p = strstr(bad, "\"keep_upright\"");
  CHECK(p != NULL);
  if (p != NULL) memcpy(bad + (p - bad), "\"keep_upwrong\"", 14);
  CHECK_STATUS(semsafe_scene_set_json(s, scene_json, bad, 0.0), SEMSAFE_ERR_PARSE);
  CHECK(strstr(semsafe_scene_last_error(s), "rules") != NULL);
  /* a rule naming an object the scene does not have */
  strcpy(bad, rules_json);
  p = strstr(bad, "\"phone\"");
  CHECK(p != NULL);
  if (p != NULL) memcpy(bad + (p - bad), "\"phony\"", 7);
  CHECK_STATUS(semsafe_scene_set_json(s, scene_json, bad, 0.0), SEMSAFE_ERR_PARSE);
  CHECK(published(s) == 0);
  CHECK_STATUS(semsafe_scene_rule_count(s, &count), SEMSAFE_OK);
  CHECK(count == 0);
  /* the good pair */
  CHECK_STATUS(semsafe_scene_set_json(s, scene_json, rules_json, 0.0), SEMSAFE_OK);
  CHECK(strcmp(semsafe_scene_last_error(s), "") == 0);
  CHECK(published(s) == 1);
  CHECK_STATUS(semsafe_scene_rule_count(s, &count), SEMSAFE_OK);
  {
    /* explicit not_above(ur5e.held_object, laptop) merged with the built-in liquid rule; keep_upright; speed_near */
    size_t k;
    int not_above = 0, upright = 0, speed = 0;
    for (k = 0; k < count; ++k) {
      const char* nm = semsafe_scene_rule_name(s, k);
      CHECK(nm != NULL);
      if (nm == NULL) continue;
      not_above += strcmp(nm, "not_above(ur5e.held_object, laptop)") == 0;
      upright += strcmp(nm, "keep_upright(ur5e.held_object)") == 0;
      speed += strcmp(nm, "speed_near(ur10e.tool, phone)") == 0;
    }
    CHECK(not_above == 1 && upright == 1 && speed == 1);
    CHECK(semsafe_scene_rule_name(s, count) == NULL);
  }
  CHECK_STATUS(semsafe_scene_rule_count(NULL, &count), SEMSAFE_ERR_NULL_ARGUMENT);
  CHECK_STATUS(semsafe_scene_published_count(s, NULL), SEMSAFE_ERR_NULL_ARGUMENT);
  CHECK_STATUS(semsafe_scene_set_max_age(s, 0.0), SEMSAFE_ERR_INVALID_ARGUMENT);
  CHECK_STATUS(semsafe_scene_set_max_age(s, INFINITY), SEMSAFE_ERR_NOT_FINITE);
  CHECK_STATUS(semsafe_scene_set_max_age(NULL, 1.0), SEMSAFE_ERR_NULL_ARGUMENT);

  /* plain-struct path */
  make_plain_scene(obj, &g, r, &d);
  CHECK_STATUS(semsafe_scene_set(NULL, &d), SEMSAFE_ERR_NULL_ARGUMENT);
  CHECK_STATUS(semsafe_scene_set(s, NULL), SEMSAFE_ERR_NULL_ARGUMENT);
  d.struct_size = 4;
  CHECK_STATUS(semsafe_scene_set(s, &d), SEMSAFE_ERR_INVALID_ARGUMENT);
  d.struct_size = sizeof d;
  d.stamp_s = NAN;
  CHECK_STATUS(semsafe_scene_set(s, &d), SEMSAFE_ERR_NOT_FINITE);
  d.stamp_s = 0.0;
  obj[0].id = NULL;
  CHECK_STATUS(semsafe_scene_set(s, &d), SEMSAFE_ERR_NULL_ARGUMENT);
  CHECK(strstr(semsafe_scene_last_error(s), "objects[0].id") != NULL);
  obj[0].id = "laptop";
  obj[0].position[1] = NAN; /* NaN pose */
  CHECK_STATUS(semsafe_scene_set(s, &d), SEMSAFE_ERR_NOT_FINITE);
  CHECK(strstr(semsafe_scene_last_error(s), "objects[0].position") != NULL);
  obj[0].position[1] = 0.3;
  obj[0].rotation[1] = 0.5; /* not orthonormal */
  CHECK_STATUS(semsafe_scene_set(s, &d), SEMSAFE_ERR_INVALID_ARGUMENT);
  obj[0].rotation[1] = 0.0;
  obj[0].box_size[2] = -1.0;
  CHECK_STATUS(semsafe_scene_set(s, &d), SEMSAFE_ERR_INVALID_ARGUMENT);
  obj[0].box_size[2] = 0.02;
  obj[0].attributes = 1u << 20;
  CHECK_STATUS(semsafe_scene_set(s, &d), SEMSAFE_ERR_INVALID_ARGUMENT);
  obj[0].attributes = SEMSAFE_ATTR_ELECTRONIC;
  obj[0].shape = 7;
  CHECK_STATUS(semsafe_scene_set(s, &d), SEMSAFE_ERR_INVALID_ARGUMENT);
  obj[0].shape = SEMSAFE_SHAPE_BOX;
  obj[1].vertices = NULL;
  CHECK_STATUS(semsafe_scene_set(s, &d), SEMSAFE_ERR_NULL_ARGUMENT);
  obj[1].vertices = kCupVerts;
  obj[1].up_axis[2] = 0.0;
  CHECK_STATUS(semsafe_scene_set(s, &d), SEMSAFE_ERR_INVALID_ARGUMENT);
  obj[1].up_axis[2] = 1.0;
  obj[1].id = "laptop"; /* duplicate id */
  CHECK_STATUS(semsafe_scene_set(s, &d), SEMSAFE_ERR_INVALID_ARGUMENT);
  obj[1].id = "cup";
  semsafe_scene_object_default(&obj[2], "a");
  semsafe_scene_object_default(&obj[3], "b");
  semsafe_scene_object_default(&obj[4], "c");
  d.object_count = 5; /* capacity 4 */
  CHECK_STATUS(semsafe_scene_set(s, &d), SEMSAFE_ERR_CAPACITY);
  CHECK(strstr(semsafe_scene_last_error(s), "max_objects") != NULL);
  d.object_count = 2;
  g.object = 9;
  CHECK_STATUS(semsafe_scene_set(s, &d), SEMSAFE_ERR_INVALID_ARGUMENT);
  g.object = 1;
  g.position[0] = INFINITY;
  CHECK_STATUS(semsafe_scene_set(s, &d), SEMSAFE_ERR_NOT_FINITE);
  g.position[0] = 0.0;
  r[0].kind = 9; /* unknown rule kind */
  CHECK_STATUS(semsafe_scene_set(s, &d), SEMSAFE_ERR_INVALID_ARGUMENT);
  CHECK(strstr(semsafe_scene_last_error(s), "rules[0].kind") != NULL);
  r[0].kind = SEMSAFE_RULE_NOT_ABOVE;
  r[0].subject_kind = 5;
  CHECK_STATUS(semsafe_scene_set(s, &d), SEMSAFE_ERR_INVALID_ARGUMENT);
  r[0].subject_kind = SEMSAFE_SUBJECT_LINKS;
  r[0].links = 1ull << 40; /* the UR5e has 6 links */
  CHECK_STATUS(semsafe_scene_set(s, &d), SEMSAFE_ERR_INVALID_ARGUMENT);
  r[0].links = 0;
  CHECK_STATUS(semsafe_scene_set(s, &d), SEMSAFE_ERR_INVALID_ARGUMENT);
  r[0].subject_kind = SEMSAFE_SUBJECT_HELD_OBJECT;
  r[0].arm = 2;
  CHECK_STATUS(semsafe_scene_set(s, &d), SEMSAFE_ERR_INVALID_ARGUMENT);
  r[0].arm = 0;
  r[0].margin_m = 3.0;
  CHECK_STATUS(semsafe_scene_set(s, &d), SEMSAFE_ERR_INVALID_ARGUMENT);
  r[0].margin_m = NAN;
  CHECK_STATUS(semsafe_scene_set(s, &d), SEMSAFE_ERR_NOT_FINITE);
  r[0].margin_m = 0.05;
  r[0].object = 2;
  CHECK_STATUS(semsafe_scene_set(s, &d), SEMSAFE_ERR_INVALID_ARGUMENT);
  r[0].object = 0;
  r[0].kind = SEMSAFE_RULE_KEEP_UPRIGHT;
  r[0].subject_kind = SEMSAFE_SUBJECT_TOOL; /* keep_upright needs a held object */
  r[0].max_tilt_rad = 0.3;
  CHECK_STATUS(semsafe_scene_set(s, &d), SEMSAFE_ERR_INVALID_ARGUMENT);
  r[0].subject_kind = SEMSAFE_SUBJECT_HELD_OBJECT;
  r[0].max_tilt_rad = 2.0;
  CHECK_STATUS(semsafe_scene_set(s, &d), SEMSAFE_ERR_INVALID_ARGUMENT);
  r[0].kind = SEMSAFE_RULE_SPEED_NEAR;
  r[0].radius_m = 0.0;
  CHECK_STATUS(semsafe_scene_set(s, &d), SEMSAFE_ERR_INVALID_ARGUMENT);
  CHECK(published(s) == 1); /* none of the rejections published */
  make_plain_scene(obj, &g, r, &d);
  CHECK_STATUS(semsafe_scene_set(s, &d), SEMSAFE_OK);
  CHECK(published(s) == 2);
  /* more active rules than max_rules */
  {
    semsafe_scene_t* one = NULL;
    semsafe_scene_settings_default(&ss);
    ss.max_rules = 1;
    ss.builtin_rules = 0;
    CHECK_STATUS(semsafe_scene_create(cell, &ss, &one, err, sizeof err), SEMSAFE_OK);
    r[1] = r[0];
    r[1].kind = SEMSAFE_RULE_KEEP_OUT;
    r[1].subject_kind = SEMSAFE_SUBJECT_TOOL;
    r[1].arm = 1;
    d.rule_count = 2;
    CHECK_STATUS(semsafe_scene_set(one, &d), SEMSAFE_ERR_CAPACITY);
    CHECK(strstr(semsafe_scene_last_error(one), "max_rules") != NULL);
    d.rule_count = 1;
    CHECK_STATUS(semsafe_scene_set(one, &d), SEMSAFE_OK);
    CHECK_STATUS(semsafe_scene_rule_count(one, &count), SEMSAFE_OK);
    CHECK(count == 1);
    semsafe_scene_destroy(one);
  }

  /* attach */
  {
    semsafe_filter_t* f1 = NULL;
    semsafe_filter_t* f2 = NULL;
    semsafe_stale_policy_t pol;
    semsafe_model_t* m = NULL;
    semsafe_cell_t* single = NULL;
    semsafe_scene_t* other = NULL;
    CHECK_STATUS(semsafe_filter_create(cell, SEMSAFE_LEVEL_VELOCITY, NULL, NULL, &f1, err, sizeof err), SEMSAFE_OK);
    CHECK_STATUS(semsafe_filter_create(cell, SEMSAFE_LEVEL_VELOCITY, NULL, NULL, &f2, err, sizeof err), SEMSAFE_OK);
    CHECK_STATUS(semsafe_filter_attach_scene(NULL, s, NULL), SEMSAFE_ERR_NULL_ARGUMENT);
    semsafe_stale_policy_default(&pol);
    pol.struct_size = 2;
    CHECK_STATUS(semsafe_filter_attach_scene(f1, s, &pol), SEMSAFE_ERR_INVALID_ARGUMENT);
    semsafe_stale_policy_default(&pol);
    pol.speed_scale = 0.0;
    CHECK_STATUS(semsafe_filter_attach_scene(f1, s, &pol), SEMSAFE_ERR_INVALID_ARGUMENT);
    pol.speed_scale = NAN;
    CHECK_STATUS(semsafe_filter_attach_scene(f1, s, &pol), SEMSAFE_ERR_NOT_FINITE);
    pol.speed_scale = 0.5;
    pol.extra_margin_m = -0.1;
    CHECK_STATUS(semsafe_filter_attach_scene(f1, s, &pol), SEMSAFE_ERR_INVALID_ARGUMENT);
    semsafe_stale_policy_default(&pol);
    CHECK_STATUS(semsafe_filter_attach_scene(f1, s, &pol), SEMSAFE_OK);
    CHECK_STATUS(semsafe_filter_attach_scene(f1, s, &pol), SEMSAFE_OK); /* again: same reader */
    CHECK_STATUS(semsafe_filter_attach_scene(f2, s, NULL), SEMSAFE_ERR_WRONG_STATE);
    CHECK(strstr(semsafe_filter_last_error(f2), "another filter") != NULL);
    /* a scene made for a single-robot cell does not fit the dual-arm filter */
    snprintf(path, sizeof path, "%s/robots/ur5e.json", models);
    CHECK_STATUS(semsafe_model_load_json_file(path, &m, err, sizeof err), SEMSAFE_OK);
    CHECK_STATUS(semsafe_cell_from_model(m, 0.0, &single, err, sizeof err), SEMSAFE_OK);
    CHECK_STATUS(semsafe_scene_create(single, NULL, &other, err, sizeof err), SEMSAFE_OK);
    CHECK_STATUS(semsafe_filter_attach_scene(f2, other, NULL), SEMSAFE_ERR_INVALID_ARGUMENT);
    /* detaching frees the scene for another filter; destroying an attached scene detaches it */
    CHECK_STATUS(semsafe_filter_attach_scene(f1, NULL, NULL), SEMSAFE_OK);
    CHECK_STATUS(semsafe_filter_attach_scene(f2, s, NULL), SEMSAFE_OK);
    {
      semsafe_diagnostics_t dg;
      double q[N], qd[N], cmd[N];
      semsafe_nominal_t nom;
      memcpy(q, kHome, sizeof q);
      memset(qd, 0, sizeof qd);
      semsafe_nominal_default(&nom);
      dg.struct_size = sizeof dg;
      CHECK_STATUS(semsafe_filter_step(f2, q, qd, N, &nom, cmd, N), SEMSAFE_OK);
      CHECK_STATUS(semsafe_filter_get_diagnostics(f2, &dg), SEMSAFE_OK);
      CHECK(dg.scene_attached == 1 && dg.scene_sequence == 2 && dg.scene_stale == 0 && dg.semantic_rows > 0);
      CHECK(isfinite(dg.h_min[SEMSAFE_CATEGORY_SEMANTIC]) && dg.scene_age_s >= 0.0 && dg.scene_age_s < 60.0);
      semsafe_scene_destroy(s);
      s = NULL;
      CHECK_STATUS(semsafe_filter_step(f2, q, qd, N, &nom, cmd, N), SEMSAFE_OK);
      CHECK_STATUS(semsafe_filter_get_diagnostics(f2, &dg), SEMSAFE_OK);
      CHECK(dg.scene_attached == 0 && dg.scene_sequence == 0 && dg.semantic_rows == 0 && isinf(dg.h_min[SEMSAFE_CATEGORY_SEMANTIC]));
      /* an older caller's shorter diagnostics struct: the appended fields are not written */
      {
        unsigned char raw[sizeof(semsafe_diagnostics_t) + 8];
        semsafe_diagnostics_t* old = (semsafe_diagnostics_t*)(void*)raw;
        const size_t v1 = offsetof(semsafe_diagnostics_t, scene_attached);
        memset(raw, 0xAB, sizeof raw);
        old->struct_size = (uint32_t)v1;
        CHECK_STATUS(semsafe_filter_get_diagnostics(f2, old), SEMSAFE_OK);
        CHECK(old->steps == 2 && raw[v1] == 0xAB && raw[sizeof raw - 1] == 0xAB);
        old->struct_size = (uint32_t)v1 - 8;
        CHECK_STATUS(semsafe_filter_get_diagnostics(f2, old), SEMSAFE_ERR_INVALID_ARGUMENT);
      }
    }
    semsafe_filter_destroy(f1);
    semsafe_filter_destroy(f2);
    semsafe_scene_destroy(other);
    semsafe_cell_destroy(single);
    semsafe_model_destroy(m);
  }
  semsafe_scene_destroy(small);
  semsafe_scene_destroy(s);
  semsafe_scene_destroy(NULL);
  CHECK(strlen(semsafe_scene_last_error(NULL)) > 0);
}

/* Closed loop with the plain-struct scene (velocity filter on the simulator's velocity interface):
 * the UR5e's nominal carries the held cup to 0.2 m above the laptop's centre. The cup's centre
 * (from the simulator's TCP pose and the grasp, independent of the filter) must never enter the
 * laptop's footprint prism inflated by the rule's margin with the scene attached, and must enter
 * it in the same loop without the scene (so the check can fail). Also: staleness. */
static double test_clock(void* user) { return *(const double*)user; }

static double run_cup_loop(const semsafe_cell_t* cell, semsafe_scene_t* scene, double* min_h_sem, int* stale_steps) {
  semsafe_filter_t* f = NULL;
  semsafe_sim_t* sim = NULL;
  semsafe_sim_settings_t ss;
  semsafe_nominal_t nom;
  semsafe_task_target_t t[2];
  semsafe_diagnostics_t d;
  double q[N], qd[N], cmd[N], p0[3], R0[9], p1[3], R1[9], target[3];
  double deepest = -1e9; /* max over steps of how far the cup centre is inside the inflated footprint */
  char err[256];
  int k;
  const double lo[2] = {0.6 - 0.165 - 0.05, 0.3 - 0.115 - 0.05}, hi[2] = {0.6 + 0.165 + 0.05, 0.3 + 0.115 + 0.05};
  *min_h_sem = 1e9;
  *stale_steps = 0;
  semsafe_sim_settings_default(&ss);
  ss.actuation = SEMSAFE_ACTUATION_VELOCITY;
  CHECK_STATUS(semsafe_filter_create(cell, SEMSAFE_LEVEL_VELOCITY, NULL, NULL, &f, err, sizeof err), SEMSAFE_OK);
  CHECK_STATUS(semsafe_sim_create(cell, &ss, &sim, err, sizeof err), SEMSAFE_OK);
  if (f == NULL || sim == NULL) return 0.0;
  if (scene != NULL) CHECK_STATUS(semsafe_filter_attach_scene(f, scene, NULL), SEMSAFE_OK);
  memcpy(q, kHome, sizeof q);
  q[0] = 3.14159265358979 - 0.15; /* the UR5e faces +x: the cup starts 6 cm outside the laptop's inflated footprint */
  memset(qd, 0, sizeof qd);
  CHECK_STATUS(semsafe_sim_set_state(sim, q, qd, N), SEMSAFE_OK);
  CHECK_STATUS(semsafe_sim_tcp_pose(sim, 0, p0, R0), SEMSAFE_OK);
  CHECK_STATUS(semsafe_sim_tcp_pose(sim, 1, p1, R1), SEMSAFE_OK);
  target[0] = 0.6;
  target[1] = 0.3;
  target[2] = 0.2;
  semsafe_task_target_set(&t[0], target, R0);
  semsafe_task_target_set(&t[1], p1, R1);
  semsafe_nominal_default(&nom);
  nom.targets = t;
  nom.target_count = 2;
  d.struct_size = sizeof d;
  for (k = 0; k < 2000; ++k) { /* 4 s */
    double c[3];
    int i;
    CHECK_STATUS(semsafe_sim_get_state(sim, q, qd, N), SEMSAFE_OK);
    if (semsafe_filter_step(f, q, qd, N, &nom, cmd, N) != SEMSAFE_OK) {
      ++g_failures;
      fprintf(stderr, "cup loop step %d: %s\n", k, semsafe_filter_last_error(f));
      break;
    }
    CHECK_STATUS(semsafe_filter_get_diagnostics(f, &d), SEMSAFE_OK);
    if (d.h_min[SEMSAFE_CATEGORY_SEMANTIC] < *min_h_sem) *min_h_sem = d.h_min[SEMSAFE_CATEGORY_SEMANTIC];
    *stale_steps += d.scene_stale;
    CHECK_STATUS(semsafe_sim_set_command(sim, cmd, N), SEMSAFE_OK);
    CHECK_STATUS(semsafe_sim_step(sim, 0.0), SEMSAFE_OK);
    CHECK_STATUS(semsafe_sim_tcp_pose(sim, 0, p0, R0), SEMSAFE_OK);
    for (i = 0; i < 3; ++i) c[i] = p0[i] + R0[3 * i + 2] * 0.1; /* world_T_tcp · (0, 0, 0.1) */
    {
      /* depth inside the inflated footprint: min over the 4 sides (positive = inside) */
      double depth = c[0] - lo[0];
      if (hi[0] - c[0] < depth) depth = hi[0] - c[0];
      if (c[1] - lo[1] < depth) depth = c[1] - lo[1];
      if (hi[1] - c[1] < depth) depth = hi[1] - c[1];
      if (depth > deepest) deepest = depth;
    }
  }
  semsafe_sim_destroy(sim);
  semsafe_filter_destroy(f);
  return deepest;
}

static void test_scene_closed_loop(const semsafe_cell_t* cell) {
  semsafe_scene_settings_t ss;
  semsafe_scene_t* s = NULL;
  semsafe_scene_object_t obj[2];
  semsafe_grasp_t g;
  semsafe_rule_t r;
  semsafe_scene_desc_t d;
  double min_h, depth_free, depth_sem;
  int stale;
  char err[256];
  semsafe_scene_settings_default(&ss);
  ss.builtin_rules = 0; /* only the explicit not_above rule */
  ss.max_age_s = 1e6;
  CHECK_STATUS(semsafe_scene_create(cell, &ss, &s, err, sizeof err), SEMSAFE_OK);
  if (s == NULL) return;
  make_plain_scene(obj, &g, &r, &d);
  CHECK_STATUS(semsafe_scene_set(s, &d), SEMSAFE_OK);
  depth_free = run_cup_loop(cell, NULL, &min_h, &stale);
  depth_sem = run_cup_loop(cell, s, &min_h, &stale);
  printf("cup over laptop (velocity, C API, plain-struct scene): cup centre depth inside the inflated footprint: "
         "no scene %+.3f m, with scene %+.3f m; min h C_sem %.3e; %d stale steps\n",
         depth_free, depth_sem, min_h, stale);
  CHECK(depth_free > 0.05); /* the nominal really carries the cup over the laptop */
  CHECK(depth_sem < 0.0);   /* the filter kept its centre out of the prism */
  CHECK(min_h >= -1e-6 && min_h < 0.05);
  CHECK(stale == 0);
  /* staleness: a max age of 1 ms, 5 ms later → the stale policy applies; a new publication clears it */
  {
    semsafe_filter_t* f = NULL;
    semsafe_diagnostics_t dg;
    semsafe_nominal_t nom;
    double q[N], qd[N], cmd[N], t0;
    memcpy(q, kHome, sizeof q);
    memset(qd, 0, sizeof qd);
    semsafe_nominal_default(&nom);
    dg.struct_size = sizeof dg;
    CHECK_STATUS(semsafe_filter_create(cell, SEMSAFE_LEVEL_VELOCITY, NULL, NULL, &f, err, sizeof err), SEMSAFE_OK);
    CHECK_STATUS(semsafe_filter_attach_scene(f, s, NULL), SEMSAFE_OK);
    CHECK_STATUS(semsafe_filter_step(f, q, qd, N, &nom, cmd, N), SEMSAFE_OK);
    CHECK_STATUS(semsafe_filter_get_diagnostics(f, &dg), SEMSAFE_OK);
    CHECK(dg.scene_stale == 0 && dg.scene_sequence == 1);
    CHECK_STATUS(semsafe_scene_set_max_age(s, 1e-3), SEMSAFE_OK);
    t0 = semsafe_steady_time_s();
    while (semsafe_steady_time_s() - t0 < 5e-3) {
    }
    CHECK_STATUS(semsafe_filter_step(f, q, qd, N, &nom, cmd, N), SEMSAFE_OK);
    CHECK_STATUS(semsafe_filter_get_diagnostics(f, &dg), SEMSAFE_OK);
    CHECK(dg.scene_stale == 1 && dg.scene_age_s >= 5e-3);
    CHECK(dg.reduced_mode == 1); /* the default stale policy forces the reduced limit set */
    CHECK_STATUS(semsafe_scene_set_max_age(s, 10.0), SEMSAFE_OK);
    CHECK_STATUS(semsafe_scene_set(s, &d), SEMSAFE_OK);
    CHECK_STATUS(semsafe_filter_step(f, q, qd, N, &nom, cmd, N), SEMSAFE_OK);
    CHECK_STATUS(semsafe_filter_get_diagnostics(f, &dg), SEMSAFE_OK);
    CHECK(dg.scene_stale == 0 && dg.scene_sequence == 2 && dg.scene_age_s < 5.0);
    /* the scene's own clock: stamps (stamp_s 0 = now) and ages on it, the wall clock irrelevant */
    {
      double now = 50.0;
      CHECK_STATUS(semsafe_scene_set_clock(s, test_clock, &now), SEMSAFE_OK);
      CHECK(semsafe_scene_time_s(s) == 50.0);
      CHECK(isnan(semsafe_scene_time_s(NULL)));
      CHECK_STATUS(semsafe_scene_set_max_age(s, 0.1), SEMSAFE_OK);
      CHECK_STATUS(semsafe_scene_set(s, &d), SEMSAFE_OK); /* d.stamp_s = 0: stamped 50.0 */
      now = 50.08;
      CHECK_STATUS(semsafe_filter_step(f, q, qd, N, &nom, cmd, N), SEMSAFE_OK);
      CHECK_STATUS(semsafe_filter_get_diagnostics(f, &dg), SEMSAFE_OK);
      CHECK(dg.scene_stale == 0 && fabs(dg.scene_age_s - 0.08) < 1e-12);
      now = 50.1 + 1e-9;
      CHECK_STATUS(semsafe_filter_step(f, q, qd, N, &nom, cmd, N), SEMSAFE_OK);
      CHECK_STATUS(semsafe_filter_get_diagnostics(f, &dg), SEMSAFE_OK);
      CHECK(dg.scene_stale == 1 && fabs(dg.scene_age_s - (0.1 + 1e-9)) < 1e-12);
      now = NAN; /* a clock that fails is refused when set */
      CHECK_STATUS(semsafe_scene_set_clock(s, test_clock, &now), SEMSAFE_ERR_NOT_FINITE);
      CHECK(strstr(semsafe_scene_last_error(s), "non-finite") != NULL);
      CHECK_STATUS(semsafe_scene_set_clock(NULL, test_clock, &now), SEMSAFE_ERR_NULL_ARGUMENT);
      CHECK_STATUS(semsafe_scene_set_clock(s, NULL, NULL), SEMSAFE_OK); /* the steady clock again */
      CHECK(fabs(semsafe_scene_time_s(s) - semsafe_steady_time_s()) < 1.0);
      CHECK_STATUS(semsafe_filter_step(f, q, qd, N, &nom, cmd, N), SEMSAFE_OK);
      CHECK_STATUS(semsafe_filter_get_diagnostics(f, &dg), SEMSAFE_OK);
      CHECK(dg.scene_stale == 1); /* stamped 50 s on the other clock: far from now */
    }
    /* the stale policy's appended fields: defaults, range checks, an older caller's layout */
    {
      semsafe_stale_policy_t p;
      semsafe_stale_policy_default(&p);
      CHECK(p.struct_size == sizeof p && p.tcp_speed_max_mps == 0.25 && p.elbow_speed_max_mps == 0.25 && p.momentum_max_kgmps == 10.0);
      CHECK(p.deceleration_mps2 == 0.5 && p.object_speed_mps == 0.0 && p.margin_growth_max_m == 0.2);
      p.tcp_speed_max_mps = NAN;
      CHECK_STATUS(semsafe_filter_attach_scene(f, s, &p), SEMSAFE_ERR_NOT_FINITE);
      semsafe_stale_policy_default(&p);
      p.object_speed_mps = -0.1;
      CHECK_STATUS(semsafe_filter_attach_scene(f, s, &p), SEMSAFE_ERR_INVALID_ARGUMENT);
      CHECK(strstr(semsafe_filter_last_error(f), "object_speed_mps") != NULL);
      semsafe_stale_policy_default(&p);
      p.momentum_max_kgmps = 0.0;
      CHECK_STATUS(semsafe_filter_attach_scene(f, s, &p), SEMSAFE_ERR_INVALID_ARGUMENT);
      semsafe_stale_policy_default(&p);
      p.tcp_speed_max_mps = INFINITY; /* none */
      CHECK_STATUS(semsafe_filter_attach_scene(f, s, &p), SEMSAFE_OK);
      p.struct_size = (uint32_t)offsetof(semsafe_stale_policy_t, elbow_speed_max_mps); /* cuts the appended block */
      CHECK_STATUS(semsafe_filter_attach_scene(f, s, &p), SEMSAFE_ERR_INVALID_ARGUMENT);
      p.struct_size = (uint32_t)offsetof(semsafe_stale_policy_t, tcp_speed_max_mps); /* the first layout: defaults for the rest */
      CHECK_STATUS(semsafe_filter_attach_scene(f, s, &p), SEMSAFE_OK);
    }
    semsafe_filter_destroy(f);
  }
  semsafe_scene_destroy(s);
}

/* Safety limits through the plain structs: the same limits given as "safety_limits" JSON (the
 * peer) must produce bit-identical commands; the TCP speed measured on the simulator (finite
 * differences of its TCP pose, independent of the filter) must stay below the limit in force,
 * which the unlimited nominal exceeds; trigger planes switch the reduced set; every bad field is
 * rejected with a message and publishes nothing. */
static double limits_loop(const semsafe_cell_t* cell, semsafe_scene_t* a, semsafe_scene_t* b, int reduced, double* max_diff,
                          double* max_axis) {
  semsafe_filter_t *fa = NULL, *fb = NULL;
  semsafe_sim_t* sim = NULL;
  semsafe_sim_settings_t ss;
  semsafe_nominal_t nom;
  semsafe_task_target_t t[2];
  double q[N], qd[N], ua[N], ub[N], p0[3], R0[9], p1[3], R1[9], prev[3], target[3], vmax = 0.0;
  char err[256];
  int k, i;
  *max_diff = 0.0;
  *max_axis = 0.0;
  semsafe_sim_settings_default(&ss);
  ss.actuation = SEMSAFE_ACTUATION_VELOCITY;
  CHECK_STATUS(semsafe_filter_create(cell, SEMSAFE_LEVEL_VELOCITY, NULL, NULL, &fa, err, sizeof err), SEMSAFE_OK);
  CHECK_STATUS(semsafe_filter_create(cell, SEMSAFE_LEVEL_VELOCITY, NULL, NULL, &fb, err, sizeof err), SEMSAFE_OK);
  CHECK_STATUS(semsafe_sim_create(cell, &ss, &sim, err, sizeof err), SEMSAFE_OK);
  if (fa == NULL || fb == NULL || sim == NULL) return 0.0;
  if (a != NULL) CHECK_STATUS(semsafe_filter_attach_scene(fa, a, NULL), SEMSAFE_OK);
  if (b != NULL) CHECK_STATUS(semsafe_filter_attach_scene(fb, b, NULL), SEMSAFE_OK);
  CHECK_STATUS(semsafe_filter_set_reduced_mode(fa, reduced), SEMSAFE_OK);
  CHECK_STATUS(semsafe_filter_set_reduced_mode(fb, reduced), SEMSAFE_OK);
  memcpy(q, kHome, sizeof q);
  memset(qd, 0, sizeof qd);
  CHECK_STATUS(semsafe_sim_set_state(sim, q, qd, N), SEMSAFE_OK);
  CHECK_STATUS(semsafe_sim_tcp_pose(sim, 0, p0, R0), SEMSAFE_OK);
  CHECK_STATUS(semsafe_sim_tcp_pose(sim, 1, p1, R1), SEMSAFE_OK);
  memcpy(prev, p0, sizeof prev);
  target[0] = p0[0];
  target[1] = p0[1] + 0.35;
  target[2] = p0[2] + 0.1;
  semsafe_task_target_set(&t[0], target, R0);
  semsafe_task_target_set(&t[1], p1, R1);
  semsafe_nominal_default(&nom);
  nom.targets = t;
  nom.target_count = 2;
  for (k = 0; k < 600; ++k) { /* 1.2 s */
    double v2 = 0.0;
    CHECK_STATUS(semsafe_sim_get_state(sim, q, qd, N), SEMSAFE_OK);
    if (semsafe_filter_step(fa, q, qd, N, &nom, ua, N) != SEMSAFE_OK || semsafe_filter_step(fb, q, qd, N, &nom, ub, N) != SEMSAFE_OK) {
      ++g_failures;
      fprintf(stderr, "limits loop step %d: %s / %s\n", k, semsafe_filter_last_error(fa), semsafe_filter_last_error(fb));
      break;
    }
    for (i = 0; i < N; ++i)
      if (fabs(ua[i] - ub[i]) > *max_diff) *max_diff = fabs(ua[i] - ub[i]);
    CHECK_STATUS(semsafe_sim_set_command(sim, ua, N), SEMSAFE_OK);
    CHECK_STATUS(semsafe_sim_step(sim, 0.0), SEMSAFE_OK);
    CHECK_STATUS(semsafe_sim_tcp_pose(sim, 0, p0, R0), SEMSAFE_OK);
    for (i = 0; i < 3; ++i) {
      v2 += (p0[i] - prev[i]) * (p0[i] - prev[i]);
      if (fabs(p0[i] - prev[i]) / 0.002 > *max_axis) *max_axis = fabs(p0[i] - prev[i]) / 0.002;
    }
    memcpy(prev, p0, sizeof prev);
    if (sqrt(v2) / 0.002 > vmax) vmax = sqrt(v2) / 0.002;
  }
  semsafe_sim_destroy(sim);
  semsafe_filter_destroy(fa);
  semsafe_filter_destroy(fb);
  return vmax;
}

static void test_scene_safety_limits(const semsafe_cell_t* cell) {
  static const char* kEmptyScene = "{\"format\": \"semsafe.scene/1\", \"arms\": [\"ur5e\", \"ur10e\"], \"objects\": []}";
  static const char* kRules =
      "{\"format\": \"semsafe.rules/1\", \"rules\": [], \"safety_limits\": {\"normal\": {\"tcp_speed_mps\": 0.25}, "
      "\"reduced\": {\"tcp_speed_mps\": 0.1}}}";
  semsafe_scene_settings_t ss;
  semsafe_scene_t *a = NULL, *b = NULL, *c = NULL;
  semsafe_scene_desc_t d;
  semsafe_safety_limits_t lim;
  semsafe_trigger_plane_t tp[9];
  semsafe_filter_t* f = NULL;
  semsafe_diagnostics_t dg;
  semsafe_nominal_t nom;
  double q[N], qd[N], u[N], diff = 0.0, v_free, v_normal, v_reduced, ax_free, ax_normal, ax_reduced;
  const double inv_sqrt3 = 0.57735026918962576;
  uint64_t before;
  char err[256];
  int i;
  semsafe_scene_settings_default(&ss);
  ss.builtin_rules = 0;
  ss.max_age_s = 1e6;
  CHECK_STATUS(semsafe_scene_create(cell, &ss, &a, err, sizeof err), SEMSAFE_OK);
  CHECK_STATUS(semsafe_scene_create(cell, &ss, &b, err, sizeof err), SEMSAFE_OK);
  CHECK_STATUS(semsafe_scene_create(cell, &ss, &c, err, sizeof err), SEMSAFE_OK);
  if (a == NULL || b == NULL || c == NULL) return;
  semsafe_safety_limits_default(&lim);
  CHECK(lim.struct_size == sizeof lim && isinf(lim.normal.tcp_speed_mps) && isinf(lim.reduced.momentum_kgmps) && lim.trigger_count == 0);
  lim.normal.tcp_speed_mps = 0.25;
  lim.reduced.tcp_speed_mps = 0.1;
  semsafe_scene_desc_default(&d);
  CHECK(d.safety_limits == NULL);
  d.safety_limits = &lim;
  CHECK_STATUS(semsafe_scene_set(a, &d), SEMSAFE_OK);
  CHECK_STATUS(semsafe_scene_set_json(b, kEmptyScene, kRules, 0.0), SEMSAFE_OK);
  CHECK_STATUS(semsafe_scene_set(c, &d), SEMSAFE_OK); /* c: the same limits, for the unlimited peer run below */

  /* The filter keeps ‖v‖ ≤ v_lim through the inscribed box |v_i| ≤ v_lim/√3 (linear rows;
   * conservative): measured on the simulator, the speed stays ≤ v_lim, every component ≤ v_lim/√3,
   * and the box binds (a component reaches it: the limit slows, it does not stop). */
  v_free = limits_loop(cell, NULL, NULL, 0, &diff, &ax_free);
  v_normal = limits_loop(cell, a, b, 0, &diff, &ax_normal);
  printf("safety limits (plain structs vs JSON): max |u_struct - u_json| %.3e; TCP speed / largest component: no limits %.3f / %.3f, "
         "normal (0.25) %.3f / %.3f",
         diff, v_free, ax_free, v_normal, ax_normal);
  CHECK(diff == 0.0);
  v_reduced = limits_loop(cell, a, b, 1, &diff, &ax_reduced);
  printf(", reduced (0.1) %.3f / %.3f m/s; max diff %.3e\n", v_reduced, ax_reduced, diff);
  CHECK(diff == 0.0);
  CHECK(v_free > 0.35 && ax_free > 0.25 * inv_sqrt3 * 1.5); /* the nominal is faster than the limit: the checks can fail */
  CHECK(v_normal <= 0.25);                                   /* simulator-measured TCP speed */
  CHECK(ax_normal <= 0.25 * inv_sqrt3 * 1.02);               /* inner velocity loop lag: 2 % */
  CHECK(ax_normal > 0.25 * inv_sqrt3 * 0.95);
  CHECK(v_reduced <= 0.1);
  CHECK(ax_reduced <= 0.1 * inv_sqrt3 * 1.02);
  CHECK(ax_reduced > 0.1 * inv_sqrt3 * 0.95);

  /* trigger planes: one every TCP is past (n·p > -10) → reduced for arm 0 only; one none is past → normal */
  semsafe_filter_create(cell, SEMSAFE_LEVEL_VELOCITY, NULL, NULL, &f, err, sizeof err);
  CHECK(f != NULL);
  if (f != NULL) {
    memcpy(q, kHome, sizeof q);
    memset(qd, 0, sizeof qd);
    semsafe_nominal_default(&nom);
    dg.struct_size = sizeof dg;
    CHECK_STATUS(semsafe_filter_attach_scene(f, c, NULL), SEMSAFE_OK);
    memset(tp, 0, sizeof tp);
    tp[0].normal[2] = 2.0; /* not unit: normalised with the offset (−20 / 2 = −10 m) */
    tp[0].offset = -20.0;
    tp[0].arm_mask = 1u;
    tp[0].name = "everywhere";
    lim.triggers = tp;
    lim.trigger_count = 1;
    CHECK_STATUS(semsafe_scene_set(c, &d), SEMSAFE_OK);
    CHECK_STATUS(semsafe_filter_step(f, q, qd, N, &nom, u, N), SEMSAFE_OK);
    CHECK_STATUS(semsafe_filter_get_diagnostics(f, &dg), SEMSAFE_OK);
    CHECK(dg.reduced_mode == 1);
    tp[0].offset = 20.0;
    CHECK_STATUS(semsafe_scene_set(c, &d), SEMSAFE_OK);
    CHECK_STATUS(semsafe_filter_step(f, q, qd, N, &nom, u, N), SEMSAFE_OK);
    CHECK_STATUS(semsafe_filter_get_diagnostics(f, &dg), SEMSAFE_OK);
    CHECK(dg.reduced_mode == 0);
    CHECK(dg.semantic_rows_dropped == 0);
    semsafe_filter_destroy(f);
  }

  /* bad fields: each one rejected with a message, nothing published */
  before = published(c);
#define LIMITS_BAD(mutate, expected)                                     \
  do {                                                                   \
    semsafe_safety_limits_default(&lim);                                 \
    memset(tp, 0, sizeof tp);                                            \
    for (i = 0; i < 9; ++i) {                                            \
      tp[i].normal[0] = 1.0;                                             \
      tp[i].arm_mask = SEMSAFE_ALL_ARMS;                                 \
    }                                                                    \
    lim.triggers = tp;                                                   \
    lim.trigger_count = 1;                                               \
    mutate;                                                              \
    CHECK_STATUS(semsafe_scene_set(c, &d), expected);                    \
    CHECK(strlen(semsafe_scene_last_error(c)) > 10);                     \
  } while (0)
  LIMITS_BAD(lim.normal.tcp_speed_mps = NAN, SEMSAFE_ERR_NOT_FINITE);
  LIMITS_BAD(lim.reduced.elbow_speed_mps = 0.0, SEMSAFE_ERR_INVALID_ARGUMENT);
  LIMITS_BAD(lim.normal.momentum_kgmps = 1001.0, SEMSAFE_ERR_INVALID_ARGUMENT);
  LIMITS_BAD(lim.normal.tcp_speed_mps = -INFINITY, SEMSAFE_ERR_INVALID_ARGUMENT);
  LIMITS_BAD(lim.struct_size = 8, SEMSAFE_ERR_INVALID_ARGUMENT);
  LIMITS_BAD(lim.trigger_count = 9, SEMSAFE_ERR_CAPACITY);
  LIMITS_BAD(lim.triggers = NULL, SEMSAFE_ERR_NULL_ARGUMENT);
  LIMITS_BAD(tp[0].normal[0] = 0.0, SEMSAFE_ERR_INVALID_ARGUMENT);
  LIMITS_BAD(tp[0].offset = NAN, SEMSAFE_ERR_NOT_FINITE);
  LIMITS_BAD(tp[0].arm_mask = 0, SEMSAFE_ERR_INVALID_ARGUMENT);
  LIMITS_BAD(tp[0].arm_mask = 4u, SEMSAFE_ERR_INVALID_ARGUMENT);
  LIMITS_BAD(tp[0].name = "a_name_that_is_longer_than_31_chars", SEMSAFE_ERR_INVALID_ARGUMENT);
  LIMITS_BAD(tp[0].name = "", SEMSAFE_ERR_INVALID_ARGUMENT);
#undef LIMITS_BAD
  CHECK(published(c) == before);
  /* an older caller's desc (without the safety_limits field) still works and carries none */
  semsafe_safety_limits_default(&lim);
  d.struct_size = (uint32_t)offsetof(semsafe_scene_desc_t, safety_limits);
  CHECK_STATUS(semsafe_scene_set(c, &d), SEMSAFE_OK);
  d.struct_size = (uint32_t)offsetof(semsafe_scene_desc_t, safety_limits) - 1;
  CHECK_STATUS(semsafe_scene_set(c, &d), SEMSAFE_ERR_INVALID_ARGUMENT);
  semsafe_scene_destroy(a);
  semsafe_scene_destroy(b);
  semsafe_scene_destroy(c);
}

/* C_sem rows that do not fit max_semantic_rows are counted, not silently dropped: a filter with
 * capacity 4 reports semantic_rows == 4 and semantic_rows_dropped == (rows a large filter builds) − 4. */
static void test_semantic_rows_dropped(const semsafe_cell_t* cell) {
  semsafe_scene_settings_t ss;
  semsafe_scene_t *s1 = NULL, *s2 = NULL;
  semsafe_scene_object_t obj[2];
  semsafe_grasp_t g;
  semsafe_rule_t r;
  semsafe_scene_desc_t d;
  semsafe_filter_settings_t fs;
  semsafe_filter_t *big = NULL, *small = NULL;
  semsafe_diagnostics_t db, dsm;
  semsafe_nominal_t nom;
  double q[N], qd[N], u[N];
  char err[256];
  semsafe_scene_settings_default(&ss); /* built-in rules on: many C_sem rows */
  ss.max_age_s = 1e6;
  CHECK_STATUS(semsafe_scene_create(cell, &ss, &s1, err, sizeof err), SEMSAFE_OK);
  CHECK_STATUS(semsafe_scene_create(cell, &ss, &s2, err, sizeof err), SEMSAFE_OK);
  if (s1 == NULL || s2 == NULL) return;
  make_plain_scene(obj, &g, &r, &d);
  CHECK_STATUS(semsafe_scene_set(s1, &d), SEMSAFE_OK);
  CHECK_STATUS(semsafe_scene_set(s2, &d), SEMSAFE_OK);
  semsafe_filter_settings_default(&fs);
  CHECK_STATUS(semsafe_filter_create(cell, SEMSAFE_LEVEL_VELOCITY, &fs, NULL, &big, err, sizeof err), SEMSAFE_OK);
  fs.max_semantic_rows = 4;
  CHECK_STATUS(semsafe_filter_create(cell, SEMSAFE_LEVEL_VELOCITY, &fs, NULL, &small, err, sizeof err), SEMSAFE_OK);
  if (big != NULL && small != NULL) {
    CHECK_STATUS(semsafe_filter_attach_scene(big, s1, NULL), SEMSAFE_OK);
    CHECK_STATUS(semsafe_filter_attach_scene(small, s2, NULL), SEMSAFE_OK);
    memcpy(q, kHome, sizeof q);
    memset(qd, 0, sizeof qd);
    semsafe_nominal_default(&nom);
    db.struct_size = sizeof db;
    dsm.struct_size = sizeof dsm;
    CHECK_STATUS(semsafe_filter_step(big, q, qd, N, &nom, u, N), SEMSAFE_OK);
    CHECK_STATUS(semsafe_filter_step(small, q, qd, N, &nom, u, N), SEMSAFE_OK);
    CHECK_STATUS(semsafe_filter_get_diagnostics(big, &db), SEMSAFE_OK);
    CHECK_STATUS(semsafe_filter_get_diagnostics(small, &dsm), SEMSAFE_OK);
    printf("C_sem capacity: %d rows needed; capacity 4: %d built, %d dropped\n", db.semantic_rows, dsm.semantic_rows, dsm.semantic_rows_dropped);
    CHECK(db.semantic_rows > 4 && db.semantic_rows_dropped == 0);
    CHECK(dsm.semantic_rows == 4);
    CHECK(dsm.semantic_rows_dropped == db.semantic_rows - 4);
    /* an older caller's struct (without the field) is not written beyond its end */
    {
      unsigned char raw[sizeof(semsafe_diagnostics_t)];
      semsafe_diagnostics_t* old = (semsafe_diagnostics_t*)(void*)raw;
      memset(raw, 0xAB, sizeof raw);
      old->struct_size = (uint32_t)offsetof(semsafe_diagnostics_t, semantic_rows_dropped);
      CHECK_STATUS(semsafe_filter_get_diagnostics(small, old), SEMSAFE_OK);
      CHECK(raw[offsetof(semsafe_diagnostics_t, semantic_rows_dropped)] == 0xAB);
      CHECK(old->semantic_rows == 4);
    }
  }
  semsafe_filter_destroy(big);
  semsafe_filter_destroy(small);
  semsafe_scene_destroy(s1);
  semsafe_scene_destroy(s2);
}

/* Torque level, TCP speed limit 0.5 m/s while each arm's nominal goes to the other's TCP around a
 * hot column (the scenario of examples/c_filter_loop.c): with Γ held over the period, a speed row
 * held active drifts, and without a margin the class-K term settles it below zero (measured
 * −0.39 mm/s). semantic_speed_robustness (default 1 % of the bound) keeps it ≥ 0; 0 shows the drift. */
static double torque_speed_limit_run(const semsafe_cell_t* cell, double robustness) {
  semsafe_filter_settings_t fs;
  semsafe_filter_t* f = NULL;
  semsafe_sim_t* sim = NULL;
  semsafe_scene_t* scene = NULL;
  semsafe_scene_object_t heater;
  semsafe_safety_limits_t lim;
  semsafe_scene_desc_t d;
  semsafe_nominal_t nom;
  semsafe_task_target_t t[2];
  semsafe_diagnostics_t dg;
  semsafe_scene_settings_t ss;
  double q[N], qd[N], u[N], p0[3], R0[9], p1[3], R1[9], min_sem = 1e9;
  char err[256];
  int k;
  semsafe_scene_settings_default(&ss);
  ss.max_age_s = 1e6; /* published once; never stale however slowly the loop runs */
  semsafe_filter_settings_default(&fs);
  CHECK(fs.semantic_speed_robustness == 0.01);
  fs.semantic_speed_robustness = 0.6; /* out of [0, 0.5] */
  CHECK_STATUS(semsafe_filter_create(cell, SEMSAFE_LEVEL_TORQUE, &fs, NULL, &f, err, sizeof err), SEMSAFE_ERR_INVALID_ARGUMENT);
  CHECK(f == NULL && strstr(err, "semantic_speed_robustness") != NULL);
  fs.semantic_speed_robustness = NAN;
  CHECK_STATUS(semsafe_filter_create(cell, SEMSAFE_LEVEL_TORQUE, &fs, NULL, &f, err, sizeof err), SEMSAFE_ERR_NOT_FINITE);
  fs.semantic_speed_robustness = robustness;
  CHECK_STATUS(semsafe_filter_create(cell, SEMSAFE_LEVEL_TORQUE, &fs, NULL, &f, err, sizeof err), SEMSAFE_OK);
  CHECK_STATUS(semsafe_sim_create(cell, NULL, &sim, err, sizeof err), SEMSAFE_OK);
  CHECK_STATUS(semsafe_scene_create(cell, &ss, &scene, err, sizeof err), SEMSAFE_OK);
  if (f == NULL || sim == NULL || scene == NULL) return -1e9;
  memcpy(q, kHome, sizeof q);
  memset(qd, 0, sizeof qd);
  CHECK_STATUS(semsafe_sim_set_state(sim, q, qd, N), SEMSAFE_OK);
  CHECK_STATUS(semsafe_sim_tcp_pose(sim, 0, p0, R0), SEMSAFE_OK);
  CHECK_STATUS(semsafe_sim_tcp_pose(sim, 1, p1, R1), SEMSAFE_OK);
  semsafe_scene_object_default(&heater, "space_heater");
  heater.attributes = SEMSAFE_ATTR_HOT;
  heater.box_size[0] = heater.box_size[1] = 0.12;
  heater.box_size[2] = 0.5 * (p0[2] + p1[2]) - 0.05;
  heater.position[0] = 0.5 * (p0[0] + p1[0]);
  heater.position[1] = 0.5 * (p0[1] + p1[1]);
  heater.position[2] = 0.5 * heater.box_size[2];
  semsafe_safety_limits_default(&lim);
  lim.normal.tcp_speed_mps = 0.5;
  semsafe_scene_desc_default(&d);
  d.objects = &heater;
  d.object_count = 1;
  d.safety_limits = &lim;
  CHECK_STATUS(semsafe_scene_set(scene, &d), SEMSAFE_OK);
  CHECK_STATUS(semsafe_filter_attach_scene(f, scene, NULL), SEMSAFE_OK);
  semsafe_task_target_set(&t[0], p1, R0);
  semsafe_task_target_set(&t[1], p0, R1);
  semsafe_nominal_default(&nom);
  nom.targets = t;
  nom.target_count = 2;
  dg.struct_size = sizeof dg;
  for (k = 0; k < 1500; ++k) {
    CHECK_STATUS(semsafe_sim_get_state(sim, q, qd, N), SEMSAFE_OK);
    if (semsafe_filter_step(f, q, qd, N, &nom, u, N) != SEMSAFE_OK) {
      ++g_failures;
      fprintf(stderr, "torque speed-limit run step %d: %s\n", k, semsafe_filter_last_error(f));
      break;
    }
    CHECK_STATUS(semsafe_filter_get_diagnostics(f, &dg), SEMSAFE_OK);
    if (dg.h_min[SEMSAFE_CATEGORY_SEMANTIC] < min_sem) min_sem = dg.h_min[SEMSAFE_CATEGORY_SEMANTIC];
    CHECK_STATUS(semsafe_sim_set_command(sim, u, N), SEMSAFE_OK);
    CHECK_STATUS(semsafe_sim_step(sim, 0.0), SEMSAFE_OK);
  }
  semsafe_filter_destroy(f);
  semsafe_scene_destroy(scene);
  semsafe_sim_destroy(sim);
  return min_sem;
}

static void test_torque_speed_limit_robustness(const semsafe_cell_t* cell) {
  const double without = torque_speed_limit_run(cell, 0.0);
  const double with = torque_speed_limit_run(cell, 0.01);
  printf("torque level, TCP speed limit held active: min h C_sem without speed margin %.2e m/s, with 1 %% %.2e m/s\n", without, with);
  CHECK(without < -1e-4); /* the drift is real: the margin is not decoration */
  CHECK(with >= -1e-6);
}

/* Run-time settings, reduced mode and gravity compensation. */
static void test_runtime_settings(const semsafe_cell_t* cell, const char* models) {
  semsafe_filter_t* f = NULL;
  semsafe_filter_settings_t s, got;
  semsafe_nominal_t nom;
  semsafe_task_target_t t[2];
  semsafe_sim_t* sim = NULL;
  semsafe_sim_settings_t simset;
  double q[N], qd[N], cmd[N], u4[N], u8[N], p0[3], R0[9], p1[3], R1[9], g[N], q1[N];
  double worst = 0.0, fall = 0.0;
  char err[256], path[1024];
  static char scene_json[65536], rules_json[65536];
  int i, k;
  semsafe_filter_settings_default(&s);
  CHECK_STATUS(semsafe_filter_create(cell, SEMSAFE_LEVEL_VELOCITY, &s, NULL, &f, err, sizeof err), SEMSAFE_OK);
  CHECK_STATUS(semsafe_sim_create(cell, NULL, &sim, err, sizeof err), SEMSAFE_OK);
  if (f == NULL || sim == NULL) return;
  memcpy(q, kHome, sizeof q);
  memset(qd, 0, sizeof qd);
  CHECK_STATUS(semsafe_sim_set_state(sim, q, qd, N), SEMSAFE_OK);
  CHECK_STATUS(semsafe_sim_tcp_pose(sim, 0, p0, R0), SEMSAFE_OK);
  CHECK_STATUS(semsafe_sim_tcp_pose(sim, 1, p1, R1), SEMSAFE_OK);
  p0[2] += 0.02; /* 2 cm: the nominal twist stays below max_task_speed, linear in kp_vel_task */
  semsafe_task_target_set(&t[0], p0, R0);
  semsafe_task_target_set(&t[1], p1, R1);
  semsafe_nominal_default(&nom);
  nom.targets = t;
  nom.target_count = 2;
  nom.posture = kHome;
  nom.posture_size = N;
  CHECK_STATUS(semsafe_filter_step(f, q, qd, N, &nom, cmd, N), SEMSAFE_OK);
  CHECK_STATUS(semsafe_filter_nominal_command(f, u4, N), SEMSAFE_OK);
  got.struct_size = sizeof got;
  CHECK_STATUS(semsafe_filter_get_settings(f, &got), SEMSAFE_OK);
  CHECK(got.kp_vel_task == s.kp_vel_task && got.max_rows == s.max_rows && got.max_semantic_rows == s.max_semantic_rows);
  got.kp_vel_task = 2.0 * s.kp_vel_task;
  CHECK_STATUS(semsafe_filter_update_settings(f, &got), SEMSAFE_OK);
  CHECK_STATUS(semsafe_filter_step(f, q, qd, N, &nom, cmd, N), SEMSAFE_OK);
  CHECK_STATUS(semsafe_filter_nominal_command(f, u8, N), SEMSAFE_OK);
  for (i = 0; i < N; ++i) {
    double e = fabs(u8[i] - 2.0 * u4[i]);
    if (e > worst) worst = e;
  }
  CHECK(fabs(u4[2]) + fabs(u4[1]) > 1e-3); /* the target really asked for motion */
  CHECK(worst < 1e-9);
  /* fields fixed at creation */
  got.max_rows = 100;
  CHECK_STATUS(semsafe_filter_update_settings(f, &got), SEMSAFE_ERR_INVALID_ARGUMENT);
  CHECK(strstr(semsafe_filter_last_error(f), "max_rows") != NULL);
  got.max_rows = s.max_rows;
  got.max_semantic_rows = 3;
  CHECK_STATUS(semsafe_filter_update_settings(f, &got), SEMSAFE_ERR_INVALID_ARGUMENT);
  got.max_semantic_rows = s.max_semantic_rows;
  got.step_budget_s = 0.5e-3;
  CHECK_STATUS(semsafe_filter_update_settings(f, &got), SEMSAFE_ERR_INVALID_ARGUMENT);
  CHECK(strstr(semsafe_filter_last_error(f), "step_budget_s") != NULL);
  got.step_budget_s = s.step_budget_s;
  got.qp_work_budget = 7;
  CHECK_STATUS(semsafe_filter_update_settings(f, &got), SEMSAFE_ERR_INVALID_ARGUMENT);
  got.qp_work_budget = s.qp_work_budget;
  got.period_s = -1.0;
  CHECK_STATUS(semsafe_filter_update_settings(f, &got), SEMSAFE_ERR_INVALID_ARGUMENT);
  got.period_s = NAN;
  CHECK_STATUS(semsafe_filter_update_settings(f, &got), SEMSAFE_ERR_NOT_FINITE);
  /* every setting has a range: absurd but finite values are refused, naming field, value and range */
  got.period_s = 1e308;
  CHECK_STATUS(semsafe_filter_update_settings(f, &got), SEMSAFE_ERR_INVALID_ARGUMENT);
  CHECK(strstr(semsafe_filter_last_error(f), "settings.period_s = 1e+308 is outside its range (0, 0.1]") != NULL);
  got.period_s = s.period_s;
  got.class_k[SEMSAFE_CATEGORY_SELF].gamma2 = 1e300;
  CHECK_STATUS(semsafe_filter_update_settings(f, &got), SEMSAFE_ERR_INVALID_ARGUMENT);
  CHECK(strstr(semsafe_filter_last_error(f), "settings.class_k[1].gamma2 = 1e+300") != NULL);
  got.class_k[SEMSAFE_CATEGORY_SELF].gamma2 = s.class_k[SEMSAFE_CATEGORY_SELF].gamma2;
  got.soft_rho = 1e-300;
  CHECK_STATUS(semsafe_filter_update_settings(f, &got), SEMSAFE_ERR_INVALID_ARGUMENT);
  CHECK(strstr(semsafe_filter_last_error(f), "settings.soft_rho = 1e-300 is outside its range [0.001, 1e+12]") != NULL);
  got.soft_rho = s.soft_rho;
  /* the declared model error: defaults (none, observer 10 ms), a change that round-trips, ranges */
  CHECK(s.model_mass_error == 0.0 && s.model_payload_kg == 0.0 && s.model_viscous_friction == 0.0);
  CHECK(s.model_observer_time_s == 0.01 && s.model_observer_residual == 0.0);
  got.model_payload_kg = 1.5;
  CHECK_STATUS(semsafe_filter_update_settings(f, &got), SEMSAFE_OK);
  {
    semsafe_filter_settings_t back;
    back.struct_size = sizeof back;
    CHECK_STATUS(semsafe_filter_get_settings(f, &back), SEMSAFE_OK);
    CHECK(back.model_payload_kg == 1.5);
  }
  got.model_mass_error = 0.6;
  CHECK_STATUS(semsafe_filter_update_settings(f, &got), SEMSAFE_ERR_INVALID_ARGUMENT);
  CHECK(strstr(semsafe_filter_last_error(f), "settings.model_mass_error = 0.6 is outside its range [0, 0.5]") != NULL);
  got.model_mass_error = 0.0;
  got.model_observer_residual = -0.1;
  CHECK_STATUS(semsafe_filter_update_settings(f, &got), SEMSAFE_ERR_INVALID_ARGUMENT);
  got.model_observer_residual = 0.0;
  got.model_payload_kg = 0.0;
  CHECK_STATUS(semsafe_filter_update_settings(f, &got), SEMSAFE_OK);
  CHECK_STATUS(semsafe_filter_update_settings(f, NULL), SEMSAFE_ERR_NULL_ARGUMENT);
  CHECK_STATUS(semsafe_filter_update_settings(NULL, &got), SEMSAFE_ERR_NULL_ARGUMENT);
  got.struct_size = 8;
  CHECK_STATUS(semsafe_filter_get_settings(f, &got), SEMSAFE_ERR_INVALID_ARGUMENT);
  CHECK(strstr(semsafe_filter_last_error(f), "struct_size 8 is smaller than the oldest layout") != NULL);
  got.struct_size = sizeof got;
  CHECK_STATUS(semsafe_filter_get_settings(f, &got), SEMSAFE_OK);
  CHECK(got.kp_vel_task == 2.0 * s.kp_vel_task); /* the rejected updates changed nothing */

  /* reduced mode: with rules_example.json's safety limits, the operator flag switches every arm */
  {
    semsafe_scene_t* sc = NULL;
    semsafe_diagnostics_t d;
    d.struct_size = sizeof d;
    snprintf(path, sizeof path, "%s/scenes/table4_electronics.json", models);
    CHECK(read_text(path, scene_json, sizeof scene_json));
    snprintf(path, sizeof path, "%s/scenes/rules_example.json", models);
    CHECK(read_text(path, rules_json, sizeof rules_json));
    CHECK_STATUS(semsafe_scene_create(cell, NULL, &sc, err, sizeof err), SEMSAFE_OK);
    CHECK_STATUS(semsafe_scene_set_json(sc, scene_json, rules_json, 0.0), SEMSAFE_OK);
    CHECK_STATUS(semsafe_filter_attach_scene(f, sc, NULL), SEMSAFE_OK);
    CHECK_STATUS(semsafe_filter_step(f, q, qd, N, &nom, cmd, N), SEMSAFE_OK);
    CHECK_STATUS(semsafe_filter_get_diagnostics(f, &d), SEMSAFE_OK);
    CHECK(d.reduced_mode == 0 && d.scene_stale == 0);
    CHECK_STATUS(semsafe_filter_set_reduced_mode(f, 1), SEMSAFE_OK);
    CHECK_STATUS(semsafe_filter_step(f, q, qd, N, &nom, cmd, N), SEMSAFE_OK);
    CHECK_STATUS(semsafe_filter_get_diagnostics(f, &d), SEMSAFE_OK);
    CHECK(d.reduced_mode == 1);
    CHECK_STATUS(semsafe_filter_set_reduced_mode(f, 0), SEMSAFE_OK);
    CHECK_STATUS(semsafe_filter_step(f, q, qd, N, &nom, cmd, N), SEMSAFE_OK);
    CHECK_STATUS(semsafe_filter_get_diagnostics(f, &d), SEMSAFE_OK);
    CHECK(d.reduced_mode == 0);
    CHECK_STATUS(semsafe_filter_set_reduced_mode(NULL, 1), SEMSAFE_ERR_NULL_ARGUMENT);
    semsafe_scene_destroy(sc);
  }

  /* gravity compensation: Γ = g(q) holds the simulated cell still (q̈ = 0), Γ = 0 lets it fall */
  CHECK_STATUS(semsafe_filter_gravity(f, q, N, g, N), SEMSAFE_OK);
  CHECK(fabs(g[1]) > 1.0); /* the UR5e's shoulder carries real load at home */
  semsafe_sim_settings_default(&simset);
  simset.hard_stops = 0;
  for (k = 0; k < 2; ++k) {
    semsafe_sim_t* s2 = NULL;
    double drift = 0.0;
    int step;
    CHECK_STATUS(semsafe_sim_create(cell, &simset, &s2, err, sizeof err), SEMSAFE_OK);
    if (s2 == NULL) break;
    CHECK_STATUS(semsafe_sim_set_state(s2, q, qd, N), SEMSAFE_OK);
    for (step = 0; step < 50; ++step) { /* 0.1 s */
      CHECK_STATUS(semsafe_sim_get_state(s2, q1, NULL, N), SEMSAFE_OK);
      if (k == 0) CHECK_STATUS(semsafe_filter_gravity(f, q1, N, g, N), SEMSAFE_OK);
      else memset(g, 0, sizeof g);
      CHECK_STATUS(semsafe_sim_set_command(s2, g, N), SEMSAFE_OK);
      CHECK_STATUS(semsafe_sim_step(s2, 0.0), SEMSAFE_OK);
    }
    CHECK_STATUS(semsafe_sim_get_state(s2, q1, NULL, N), SEMSAFE_OK);
    for (i = 0; i < N; ++i)
      if (fabs(q1[i] - q[i]) > drift) drift = fabs(q1[i] - q[i]);
    if (k == 0) worst = drift;
    else fall = drift;
    semsafe_sim_destroy(s2);
  }
  printf("gravity compensation through the C API: max |dq| after 0.1 s: compensated %.2e rad, uncompensated %.2e rad\n", worst,
         fall);
  CHECK(worst < 1e-6);
  CHECK(fall > 1e-2);
  CHECK_STATUS(semsafe_filter_gravity(f, q, N - 1, g, N), SEMSAFE_ERR_SIZE_MISMATCH);
  CHECK_STATUS(semsafe_filter_gravity(f, NULL, N, g, N), SEMSAFE_ERR_NULL_ARGUMENT);
  q[0] = NAN;
  CHECK_STATUS(semsafe_filter_gravity(f, q, N, g, N), SEMSAFE_ERR_NOT_FINITE);
  CHECK_STATUS(semsafe_filter_gravity(NULL, q, N, g, N), SEMSAFE_ERR_NULL_ARGUMENT);
  semsafe_sim_destroy(sim);
  semsafe_filter_destroy(f);
}

/* Velocity level on the simulator's default velocity loop (ω_v = 50 rad/s, a 20 ms time constant),
 * through the C ABI only. velocity_tracking_time_s is validated; with the default 0 (the plant
 * should follow within one period) the 20 ms loop trails the ramped command by more than
 * 1.5 · a_max · period + 1e-3 and plant_lagging says so; told the plant's 20 ms, the same run is
 * never reported lagging, and tracking_error stays below 1.5 · a_max · 20 ms + 1e-3. */
static void velocity_lag_run(const semsafe_cell_t* cell, double tau, int* lagging_steps, double* max_error) {
  semsafe_filter_settings_t fs;
  semsafe_sim_settings_t ss;
  semsafe_filter_t* f = NULL;
  semsafe_sim_t* sim = NULL;
  semsafe_nominal_t nom;
  semsafe_diagnostics_t dg;
  double q[N], qd[N], u[N], jc[N];
  char err[256];
  int k, j;
  *lagging_steps = 0;
  *max_error = 0.0;
  semsafe_filter_settings_default(&fs);
  fs.velocity_tracking_time_s = tau;
  CHECK_STATUS(semsafe_filter_create(cell, SEMSAFE_LEVEL_VELOCITY, &fs, NULL, &f, err, sizeof err), SEMSAFE_OK);
  semsafe_sim_settings_default(&ss);
  CHECK(ss.velocity_bandwidth_rad_s == 50.0);
  ss.actuation = SEMSAFE_ACTUATION_VELOCITY;
  CHECK_STATUS(semsafe_sim_create(cell, &ss, &sim, err, sizeof err), SEMSAFE_OK);
  if (f == NULL || sim == NULL) {
    semsafe_filter_destroy(f);
    semsafe_sim_destroy(sim);
    return;
  }
  memcpy(q, kHome, sizeof q);
  memset(qd, 0, sizeof qd);
  CHECK_STATUS(semsafe_sim_set_state(sim, q, qd, N), SEMSAFE_OK);
  semsafe_nominal_default(&nom);
  nom.source = SEMSAFE_NOMINAL_JOINT_COMMAND;
  nom.joint_command = jc;
  nom.joint_command_size = N;
  dg.struct_size = sizeof dg;
  for (k = 0; k < 400; ++k) {
    for (j = 0; j < N; ++j) jc[j] = (k / 100) % 2 ? -0.3 : 0.3; /* a square wave: every joint ramps */
    CHECK_STATUS(semsafe_sim_get_state(sim, q, qd, N), SEMSAFE_OK);
    CHECK_STATUS(semsafe_filter_step(f, q, qd, N, &nom, u, N), SEMSAFE_OK);
    CHECK_STATUS(semsafe_filter_get_diagnostics(f, &dg), SEMSAFE_OK);
    *lagging_steps += dg.plant_lagging;
    if (dg.tracking_error > *max_error) *max_error = dg.tracking_error;
    CHECK_STATUS(semsafe_sim_set_command(sim, u, N), SEMSAFE_OK);
    CHECK_STATUS(semsafe_sim_step(sim, 0.0), SEMSAFE_OK);
  }
  semsafe_filter_destroy(f);
  semsafe_sim_destroy(sim);
}

static void test_velocity_tracking(const semsafe_cell_t* cell) {
  semsafe_filter_settings_t fs, got;
  semsafe_filter_t* f = NULL;
  char err[256];
  double max_error = 0.0;
  int lagging = 0;
  semsafe_filter_settings_default(&fs);
  CHECK(fs.velocity_tracking_time_s == 0.0);
  fs.velocity_tracking_time_s = -0.01;
  CHECK_STATUS(semsafe_filter_create(cell, SEMSAFE_LEVEL_VELOCITY, &fs, NULL, &f, err, sizeof err), SEMSAFE_ERR_INVALID_ARGUMENT);
  CHECK(f == NULL && strstr(err, "velocity_tracking_time_s") != NULL);
  fs.velocity_tracking_time_s = 2.0;
  CHECK_STATUS(semsafe_filter_create(cell, SEMSAFE_LEVEL_VELOCITY, &fs, NULL, &f, err, sizeof err), SEMSAFE_ERR_INVALID_ARGUMENT);
  fs.velocity_tracking_time_s = NAN;
  CHECK_STATUS(semsafe_filter_create(cell, SEMSAFE_LEVEL_VELOCITY, &fs, NULL, &f, err, sizeof err), SEMSAFE_ERR_NOT_FINITE);
  fs.velocity_tracking_time_s = 0.02;
  CHECK_STATUS(semsafe_filter_create(cell, SEMSAFE_LEVEL_VELOCITY, &fs, NULL, &f, err, sizeof err), SEMSAFE_OK);
  got.struct_size = sizeof got;
  CHECK_STATUS(semsafe_filter_get_settings(f, &got), SEMSAFE_OK);
  CHECK(got.velocity_tracking_time_s == 0.02);
  semsafe_filter_destroy(f);
  /* a_max = 10 rad/s² on every joint of models/robots/ur5e.json and ur10e.json (the C ABI does not list it) */
  velocity_lag_run(cell, 0.0, &lagging, &max_error);
  printf("velocity level, 20 ms plant, tracking time 0: %d lagging steps, max tracking error %.4f rad/s\n", lagging, max_error);
  CHECK(lagging > 0);
  CHECK(max_error > 1.5 * 10.0 * 0.002 + 1e-3);
  velocity_lag_run(cell, 0.02, &lagging, &max_error);
  printf("velocity level, 20 ms plant, tracking time 20 ms: %d lagging steps, max tracking error %.4f rad/s\n", lagging, max_error);
  CHECK(lagging == 0);
  CHECK(max_error > 0.0 && max_error <= 1.5 * 10.0 * 0.02 + 1e-3);
}

int main(int argc, char** argv) {
  semsafe_cell_t* cell;
  const char* models = argc > 1 ? argv[1] : SEMSAFE_TEST_MODELS_DIR;
  test_version();
  test_loading(models);
  cell = load_cell(models);
  CHECK(cell != NULL);
  if (cell != NULL) {
    size_t arms = 0, dof = 0, off = 0;
    CHECK_STATUS(semsafe_cell_arm_count(cell, &arms), SEMSAFE_OK);
    CHECK(arms == 2);
    CHECK_STATUS(semsafe_cell_arm_info(cell, 1, &dof, &off), SEMSAFE_OK);
    CHECK(dof == 6 && off == 6);
    CHECK_STATUS(semsafe_cell_arm_info(cell, 2, &dof, &off), SEMSAFE_ERR_INVALID_ARGUMENT);
    CHECK(strcmp(semsafe_cell_arm_name(cell, 1), "ur10e") == 0);
    CHECK(semsafe_cell_arm_name(cell, 2) == NULL);
    {
      double lo[N], hi[N];
      CHECK_STATUS(semsafe_cell_joint_limits(cell, lo, hi, NULL, NULL, N), SEMSAFE_OK);
      CHECK(lo[0] < hi[0]);
      CHECK_STATUS(semsafe_cell_joint_limits(cell, lo, hi, NULL, NULL, 6), SEMSAFE_ERR_SIZE_MISMATCH);
    }
    test_filter_bad_input(cell);
    test_sim_bad_input(cell);
    test_closed_loop(cell);
    test_scene_bad_input(cell, models);
    test_scene_closed_loop(cell);
    test_scene_safety_limits(cell);
    test_semantic_rows_dropped(cell);
    test_torque_speed_limit_robustness(cell);
    test_runtime_settings(cell, models);
    test_velocity_tracking(cell);
    test_protective_stop(cell);
  }
  semsafe_cell_destroy(cell);
  if (g_failures != 0) {
    fprintf(stderr, "%d check(s) failed\n", g_failures);
    return 1;
  }
  printf("capi_c_test: all checks passed\n");
  return 0;
}
