/* c_filter_loop.c — the semsafe C ABI in a closed loop (C99).
 *
 * Loads the dual-arm cell, creates a torque-level filter with one static obstacle, and runs it at
 * 500 Hz on the semsafe simulator while each arm's nominal target is the other arm's TCP (an
 * unsafe nominal: the filter has to keep the arms apart). A semantic scene given as plain structs
 * (no JSON) adds a hot space heater standing between the arms — the built-in rule base keeps both
 * tools clear of it — and a UR-style TCP speed limit. Prints min h per category and the active
 * constraints at the closest approach; exits 1 if any barrier went negative.
 *
 *   c_filter_loop [cell.json] [steps]
 *
 * Build against an installed semsafe:  cc -std=c99 c_filter_loop.c $(pkg-config --cflags --libs semsafe) -lm
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <semsafe.h>

#define MAX_DOF 64

static int fail(const char* what, semsafe_status_t st, const char* msg) {
  fprintf(stderr, "%s: %s (%s)\n", what, semsafe_status_string(st), msg);
  return 1;
}

int main(int argc, char** argv) {
  const char* cell_path = argc > 1 ? argv[1] : "models/cells/dual_ur.json";
  const int steps = argc > 2 ? atoi(argv[2]) : 1500;
  char err[512];
  semsafe_cell_t* cell = NULL;
  semsafe_filter_t* filter = NULL;
  semsafe_sim_t* sim = NULL;
  semsafe_filter_settings_t settings;
  semsafe_environment_t env;
  semsafe_obstacle_t laptop;
  semsafe_sim_settings_t sim_settings;
  semsafe_nominal_t nominal;
  semsafe_task_target_t targets[2];
  semsafe_diagnostics_t diag;
  semsafe_scene_t* scene = NULL;
  semsafe_scene_object_t heater;
  semsafe_safety_limits_t limits;
  semsafe_scene_desc_t desc;
  semsafe_scene_settings_t scene_settings;
  double q[MAX_DOF], qd[MAX_DOF], command[MAX_DOF];
  double p0[3], p1[3], R0[9], R1[9];
  double min_h[SEMSAFE_CATEGORY_COUNT] = {INFINITY, INFINITY, INFINITY, INFINITY};
  double closest = INFINITY, printed = INFINITY, worst_time = 0.0;
  size_t n = 0, arms = 0, i;
  int k, c, modified = 0, stale_steps = 0, rc = 0;
  semsafe_status_t st;
  /* a 30 × 20 × 3 cm box on the table between the arms (its 8 corners) */
  const double box[24] = {0.40, 0.25, 0.00, 0.70, 0.25, 0.00, 0.40, 0.45, 0.00, 0.70, 0.45, 0.00,
                          0.40, 0.25, 0.03, 0.70, 0.25, 0.03, 0.40, 0.45, 0.03, 0.70, 0.45, 0.03};
  const double home[12] = {0.0, -1.6, 1.6, -1.6, -1.6, 0.0, 0.0, -1.6, 1.6, -1.6, -1.6, 0.0};

  if (semsafe_version() != SEMSAFE_VERSION_NUMBER) {
    fprintf(stderr, "header %d and library %u versions differ\n", SEMSAFE_VERSION_NUMBER, (unsigned)semsafe_version());
    return 1;
  }
  st = semsafe_cell_load_file(cell_path, &cell, err, sizeof err);
  if (st != SEMSAFE_OK) return fail("load cell", st, err);
  semsafe_cell_dof(cell, &n);
  semsafe_cell_arm_count(cell, &arms);
  if (n != 12 || arms != 2) {
    fprintf(stderr, "this example expects the dual-arm cell (12 joints), got %zu joints\n", n);
    semsafe_cell_destroy(cell);
    return 1;
  }

  semsafe_filter_settings_default(&settings);
  semsafe_environment_default(&env);
  laptop.vertices = box;
  laptop.vertex_count = 8;
  laptop.name = "laptop";
  env.obstacles = &laptop;
  env.obstacle_count = 1;
  st = semsafe_filter_create(cell, SEMSAFE_LEVEL_TORQUE, &settings, &env, &filter, err, sizeof err);
  if (st != SEMSAFE_OK) {
    rc = fail("create filter", st, err);
    goto done;
  }
  semsafe_sim_settings_default(&sim_settings);
  sim_settings.actuation = SEMSAFE_ACTUATION_TORQUE;
  st = semsafe_sim_create(cell, &sim_settings, &sim, err, sizeof err);
  if (st != SEMSAFE_OK) {
    rc = fail("create simulator", st, err);
    goto done;
  }
  for (i = 0; i < n; ++i) {
    q[i] = home[i];
    qd[i] = 0.0;
  }
  semsafe_sim_set_state(sim, q, qd, n);
  semsafe_sim_tcp_pose(sim, 0, p0, R0);
  semsafe_sim_tcp_pose(sim, 1, p1, R1);
  /* The semantic scene: a hot heater column (12 × 12 cm, up to 5 cm below the TCPs' mean height)
   * at the midpoint of the two TCPs, and TCP speed ≤ 0.5 m/s (reduced: 0.25). A perception thread
   * would call semsafe_scene_set at ~5 Hz while the loop runs; this loop republishes every 100
   * steps itself. Staleness is judged on the wall clock, and a simulation need not run in real
   * time, so the scene's max age is 2 s here instead of the default 0.5 s. */
  semsafe_scene_settings_default(&scene_settings);
  scene_settings.max_age_s = 2.0;
  st = semsafe_scene_create(cell, &scene_settings, &scene, err, sizeof err);
  if (st != SEMSAFE_OK) {
    rc = fail("create scene", st, err);
    goto done;
  }
  semsafe_scene_object_default(&heater, "space_heater");
  heater.attributes = SEMSAFE_ATTR_HOT;
  heater.box_size[0] = 0.12;
  heater.box_size[1] = 0.12;
  heater.box_size[2] = 0.5 * (p0[2] + p1[2]) - 0.05;
  heater.position[0] = 0.5 * (p0[0] + p1[0]);
  heater.position[1] = 0.5 * (p0[1] + p1[1]);
  heater.position[2] = 0.5 * heater.box_size[2];
  semsafe_safety_limits_default(&limits);
  limits.normal.tcp_speed_mps = 0.5;
  limits.reduced.tcp_speed_mps = 0.25;
  semsafe_scene_desc_default(&desc);
  desc.objects = &heater;
  desc.object_count = 1;
  desc.safety_limits = &limits;
  st = semsafe_scene_set(scene, &desc);
  if (st == SEMSAFE_OK) st = semsafe_filter_attach_scene(filter, scene, NULL);
  if (st != SEMSAFE_OK) {
    rc = fail("scene", st, semsafe_scene_last_error(scene));
    goto done;
  }
  semsafe_task_target_set(&targets[0], p1, R0); /* UR5e: go where the UR10e's TCP is */
  semsafe_task_target_set(&targets[1], p0, R1); /* UR10e: go where the UR5e's TCP is */
  semsafe_nominal_default(&nominal);
  nominal.targets = targets;
  nominal.target_count = 2;
  diag.struct_size = sizeof diag;

  for (k = 0; k < steps; ++k) {
    if (k > 0 && k % 100 == 0 && (st = semsafe_scene_set(scene, &desc)) != SEMSAFE_OK) { /* the 5 Hz scene update */
      rc = fail("scene", st, semsafe_scene_last_error(scene));
      break;
    }
    semsafe_sim_get_state(sim, q, qd, n);
    st = semsafe_filter_step(filter, q, qd, n, &nominal, command, n);
    if (st != SEMSAFE_OK) { /* command holds the previous safe command; a real controller would stop */
      rc = fail("step", st, semsafe_filter_last_error(filter));
      break;
    }
    semsafe_filter_get_diagnostics(filter, &diag);
    for (c = 0; c < SEMSAFE_CATEGORY_COUNT; ++c)
      if (diag.h_min[c] < min_h[c]) min_h[c] = diag.h_min[c];
    if (diag.outcome != SEMSAFE_OUTCOME_NOMINAL) ++modified;
    stale_steps += diag.scene_stale;
    if (diag.compute_time_s > worst_time) worst_time = diag.compute_time_s;
    if (diag.h_min[SEMSAFE_CATEGORY_SELF] < closest) {
      closest = diag.h_min[SEMSAFE_CATEGORY_SELF];
      if (diag.active_rows > 0 && closest < printed - 0.01) printed = closest, printf("t = %.3f s, min h C_self %.4f m, active: %s%s\n", 0.002 * k, closest,
                                       semsafe_filter_active_row_name(filter, 0), diag.active_rows > 1 ? " ..." : "");
    }
    semsafe_sim_set_command(sim, command, n);
    semsafe_sim_step(sim, 0.0);
  }
  printf("%d steps: min h  C_lim %.4f  C_self %.4f  C_env %.4f  C_sem %.4f (%d C_sem rows, %d dropped); %d steps modified; "
         "worst step %.0f us\n",
         k, min_h[0], min_h[1], min_h[2], min_h[3], diag.semantic_rows, diag.semantic_rows_dropped, modified, 1e6 * worst_time);
  if (rc == 0 && (min_h[0] < -1e-6 || min_h[1] < -1e-6 || min_h[2] < -1e-6 || min_h[3] < -1e-6 || diag.scene_attached != 1 ||
                  stale_steps > 0)) {
    fprintf(stderr, "a barrier was violated\n");
    rc = 1;
  }
done:
  semsafe_sim_destroy(sim);
  semsafe_filter_destroy(filter); /* releases the scene first */
  semsafe_scene_destroy(scene);
  semsafe_cell_destroy(cell);
  return rc;
}
