/* The C ABI from a C99 program: the bad-input table of semsafe.h (each row), and a closed loop
 * through the C API (torque filter + simulator) whose nominal drives each TCP into the other arm;
 * every barrier must stay non-negative. Compiled with -std=c99 -pedantic -Werror. */
#include <math.h>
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
  s.struct_size = 8;
  CHECK_STATUS(semsafe_filter_create(cell, SEMSAFE_LEVEL_TORQUE, &s, &env, &f, err, sizeof err), SEMSAFE_ERR_INVALID_ARGUMENT);
  CHECK(strstr(err, "struct_size") != NULL);
  semsafe_filter_settings_default(&s);
  s.period_s = -1.0;
  CHECK_STATUS(semsafe_filter_create(cell, SEMSAFE_LEVEL_TORQUE, &s, &env, &f, err, sizeof err), SEMSAFE_ERR_INVALID_ARGUMENT);
  s.period_s = NAN;
  CHECK_STATUS(semsafe_filter_create(cell, SEMSAFE_LEVEL_TORQUE, &s, &env, &f, err, sizeof err), SEMSAFE_ERR_NOT_FINITE);
  semsafe_filter_settings_default(&s);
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
  CHECK_STATUS(semsafe_filter_nominal_command(f, cmd, N), SEMSAFE_ERR_WRONG_STATE);
  CHECK_STATUS(semsafe_filter_step(f, q, qd, N, &nom, cmd, N), SEMSAFE_OK);
  CHECK(strcmp(semsafe_filter_last_error(f), "") == 0);
  memcpy(safe, cmd, sizeof safe);
  for (i = 0; i < N; ++i) cmd[i] = -12345.0;
  CHECK_STATUS(semsafe_filter_step(NULL, q, qd, N, &nom, cmd, N), SEMSAFE_ERR_NULL_ARGUMENT);
  CHECK_STATUS(semsafe_filter_step(f, NULL, qd, N, &nom, cmd, N), SEMSAFE_ERR_NULL_ARGUMENT);
  CHECK(memcmp(cmd, safe, sizeof safe) == 0); /* the previous safe command, not garbage */
  CHECK(strstr(semsafe_filter_last_error(f), "q is NULL") != NULL);
  CHECK_STATUS(semsafe_filter_step(f, q, NULL, N, &nom, cmd, N), SEMSAFE_ERR_NULL_ARGUMENT);
  CHECK_STATUS(semsafe_filter_step(f, q, qd, N, NULL, cmd, N), SEMSAFE_ERR_NULL_ARGUMENT);
  CHECK_STATUS(semsafe_filter_step(f, q, qd, N, &nom, NULL, N), SEMSAFE_ERR_NULL_ARGUMENT);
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
  }
  semsafe_cell_destroy(cell);
  if (g_failures != 0) {
    fprintf(stderr, "%d check(s) failed\n", g_failures);
    return 1;
  }
  printf("test_capi_c: all checks passed\n");
  return 0;
}
