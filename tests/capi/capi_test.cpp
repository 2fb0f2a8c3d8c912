// The C ABI from C++ (the header is valid C++): zero allocations in the real-time calls through
// the shared library, struct_size versioning, equivalence of the rotation encodings, URDF from a
// string, the velocity filter through the C API, and error reporting details.
#include <gtest/gtest.h>

#include <array>
#include <atomic>
#include <chrono>
#include <cstddef>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "alloc_counter.hpp"
#include "semsafe.h"

namespace {

constexpr std::size_t kN = 12;
const std::array<double, kN> kHome = {0.0, -1.6, 1.6, -1.6, -1.6, 0.0, 0.0, -1.6, 1.6, -1.6, -1.6, 0.0};

std::string models(const std::string& rel) { return std::string(SEMSAFE_TEST_MODELS_DIR) + "/" + rel; }

struct Cell {
  semsafe_cell_t* c = nullptr;
  Cell() {
    char err[512];
    EXPECT_EQ(semsafe_cell_load_file(models("cells/dual_ur.json").c_str(), &c, err, sizeof err), SEMSAFE_OK) << err;
  }
  ~Cell() { semsafe_cell_destroy(c); }
};

const std::array<double, 24> kBox = {0.4, 0.25, 0, 0.7, 0.25, 0, 0.4, 0.45, 0, 0.7, 0.45, 0,
                                     0.4, 0.25, 0.03, 0.7, 0.25, 0.03, 0.4, 0.45, 0.03, 0.7, 0.45, 0.03};

semsafe_environment_t environment(semsafe_obstacle_t* obs, semsafe_moving_sphere_t* mov) {
  semsafe_environment_t env;
  semsafe_environment_default(&env);
  obs->vertices = kBox.data();
  obs->vertex_count = 8;
  obs->name = "laptop";
  *mov = semsafe_moving_sphere_t{{0.6, -0.5, 0.4}, 0.05, {0.0, 0.1, 0.0}, "ball"};
  env.obstacles = obs;
  env.obstacle_count = 1;
  env.moving = mov;
  env.moving_count = 1;
  return env;
}

class Levels : public ::testing::TestWithParam<semsafe_filter_level_t> {};

// docs/c-abi.md, [rt]: the step allocates nothing — through the shared library, the C
// marshalling included, for accepted and rejected steps (error messages are formatted into fixed
// buffers), diagnostics, row names and the simulator calls.
TEST_P(Levels, RealTimeCallsAllocateNothing) {
#ifdef SEMSAFE_NO_ALLOC_COUNTER
  GTEST_SKIP() << "SEMSAFE_NO_ALLOC_COUNTER: no allocation counter in this build";
#else
  ASSERT_TRUE(semsafe::testing::interposer_active());
  Cell cell;
  semsafe_obstacle_t obs;
  semsafe_moving_sphere_t mov;
  const semsafe_environment_t env = environment(&obs, &mov);
  semsafe_filter_t* f = nullptr;
  semsafe_sim_t* sim = nullptr;
  char err[512];
  ASSERT_EQ(semsafe_filter_create(cell.c, GetParam(), nullptr, &env, &f, err, sizeof err), SEMSAFE_OK) << err;
  semsafe_sim_settings_t ss;
  semsafe_sim_settings_default(&ss);
  ss.actuation = GetParam() == SEMSAFE_LEVEL_TORQUE ? SEMSAFE_ACTUATION_TORQUE : SEMSAFE_ACTUATION_VELOCITY;
  ASSERT_EQ(semsafe_sim_create(cell.c, &ss, &sim, err, sizeof err), SEMSAFE_OK) << err;
  std::array<double, kN> q = kHome, qd{}, cmd{}, posture = kHome;
  ASSERT_EQ(semsafe_sim_set_state(sim, q.data(), qd.data(), kN), SEMSAFE_OK);
  semsafe_task_target_t t[2];
  const double p0[3] = {0.5, 0.3, 0.1};  // into the laptop
  const double p1[3] = {0.3, 0.0, 0.4};  // towards the UR5e
  semsafe_task_target_set(&t[0], p0, nullptr);
  semsafe_task_target_set(&t[1], p1, nullptr);
  t[1].rotation_kind = SEMSAFE_ROTATION_QUATERNION;
  semsafe_nominal_t nom;
  semsafe_nominal_default(&nom);
  nom.targets = t;
  nom.target_count = 2;
  nom.posture = posture.data();
  nom.posture_size = kN;
  semsafe_diagnostics_t d;
  d.struct_size = sizeof d;
  ASSERT_EQ(semsafe_filter_step(f, q.data(), qd.data(), kN, &nom, cmd.data(), kN), SEMSAFE_OK);
  std::array<double, kN> bad = q;
  bad[4] = std::numeric_limits<double>::quiet_NaN();
  std::size_t names = 0;
  {
    semsafe::testing::AllocationScope scope;
    for (int k = 0; k < 400; ++k) {
      ASSERT_EQ(semsafe_sim_get_state(sim, q.data(), qd.data(), kN), SEMSAFE_OK);
      ASSERT_EQ(semsafe_filter_step(f, q.data(), qd.data(), kN, &nom, cmd.data(), kN), SEMSAFE_OK);
      ASSERT_EQ(semsafe_filter_get_diagnostics(f, &d), SEMSAFE_OK);
      for (std::size_t r = 0; r < static_cast<std::size_t>(d.active_rows); ++r)
        names += semsafe_filter_active_row_name(f, r) != nullptr;
      EXPECT_EQ(semsafe_filter_step(f, bad.data(), qd.data(), kN, &nom, cmd.data(), kN), SEMSAFE_ERR_NOT_FINITE);
      EXPECT_EQ(semsafe_filter_step(f, q.data(), qd.data(), kN - 1, &nom, cmd.data(), kN), SEMSAFE_ERR_SIZE_MISMATCH);
      ASSERT_EQ(semsafe_sim_set_command(sim, cmd.data(), kN), SEMSAFE_OK);
      ASSERT_EQ(semsafe_sim_step(sim, 0.0), SEMSAFE_OK);
      double p[3], R[9];
      ASSERT_EQ(semsafe_sim_tcp_pose(sim, 0, p, R), SEMSAFE_OK);
    }
    EXPECT_EQ(scope.allocations(), 0u);
  }
  EXPECT_GT(d.rows, 100);
  std::printf("[%s] %zu active row names read, last compute %.1f us\n", GetParam() == SEMSAFE_LEVEL_TORQUE ? "torque" : "velocity",
              names, 1e6 * d.compute_time_s);
  semsafe_sim_destroy(sim);
  semsafe_filter_destroy(f);
#endif
}

std::string read_file(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// The same with a scene attached: the filter's step (the reader) allocates nothing while a writer
// thread keeps publishing new scenes through the C API (JSON path, explicit rules + UR-style
// limits + the built-in rule base), and the step sees them (the sequence number advances).
TEST_P(Levels, StepWithAttachedSceneAllocatesNothingWhileAWriterPublishes) {
#ifdef SEMSAFE_NO_ALLOC_COUNTER
  GTEST_SKIP() << "SEMSAFE_NO_ALLOC_COUNTER: no allocation counter in this build";
#else
  ASSERT_TRUE(semsafe::testing::interposer_active());
  Cell cell;
  char err[512];
  semsafe_filter_t* f = nullptr;
  semsafe_scene_t* scene = nullptr;
  ASSERT_EQ(semsafe_filter_create(cell.c, GetParam(), nullptr, nullptr, &f, err, sizeof err), SEMSAFE_OK) << err;
  ASSERT_EQ(semsafe_scene_create(cell.c, nullptr, &scene, err, sizeof err), SEMSAFE_OK) << err;
  const std::string scene_json = read_file(models("scenes/table4_electronics.json"));
  const std::string rules_json = read_file(models("scenes/rules_example.json"));
  ASSERT_EQ(semsafe_scene_set_json(scene, scene_json.c_str(), rules_json.c_str(), 0.0), SEMSAFE_OK) << semsafe_scene_last_error(scene);
  ASSERT_EQ(semsafe_filter_attach_scene(f, scene, nullptr), SEMSAFE_OK) << semsafe_filter_last_error(f);
  std::array<double, kN> q = kHome, qd{}, cmd{};
  qd[0] = 0.3;
  qd[7] = -0.2;
  semsafe_task_target_t t[2];
  const double p0[3] = {0.6, 0.3, 0.15};  // the held cup above the laptop
  const double p1[3] = {0.75, -0.25, 0.2};  // the UR10e's tool to the phone
  semsafe_task_target_set(&t[0], p0, nullptr);
  semsafe_task_target_set(&t[1], p1, nullptr);
  semsafe_nominal_t nom;
  semsafe_nominal_default(&nom);
  nom.targets = t;
  nom.target_count = 2;
  semsafe_diagnostics_t d;
  d.struct_size = sizeof d;
  ASSERT_EQ(semsafe_filter_step(f, q.data(), qd.data(), kN, &nom, cmd.data(), kN), SEMSAFE_OK);
  ASSERT_EQ(semsafe_filter_get_diagnostics(f, &d), SEMSAFE_OK);
  const uint64_t first_seq = d.scene_sequence;
  EXPECT_EQ(first_seq, 1u);
  EXPECT_GT(d.semantic_rows, 0);
  std::atomic<bool> stop{false};
  std::atomic<int> writer_errors{0};
  std::thread writer([&] {  // the semantic side: its allocations are on its own thread
    while (!stop.load()) {
      if (semsafe_scene_set_json(scene, scene_json.c_str(), rules_json.c_str(), 0.0) != SEMSAFE_OK) ++writer_errors;
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
  });
  int sem_rows_min = 1 << 30, stale = 0, reduced = 0;
  uint64_t last_seq = first_seq;
  {
    semsafe::testing::AllocationScope scope;
    for (int k = 0; k < 300; ++k) {
      semsafe_filter_set_reduced_mode(f, k % 100 < 50 ? 0 : 1);
      ASSERT_EQ(semsafe_filter_step(f, q.data(), qd.data(), kN, &nom, cmd.data(), kN), SEMSAFE_OK) << semsafe_filter_last_error(f);
      ASSERT_EQ(semsafe_filter_get_diagnostics(f, &d), SEMSAFE_OK);
      for (std::size_t r = 0; r < static_cast<std::size_t>(d.active_rows); ++r) (void)semsafe_filter_active_row_name(f, r);
      sem_rows_min = std::min(sem_rows_min, d.semantic_rows);
      stale += d.scene_stale;
      reduced += d.reduced_mode;
      EXPECT_GE(d.scene_sequence, last_seq);
      last_seq = d.scene_sequence;
      double g[kN];
      ASSERT_EQ(semsafe_filter_gravity(f, q.data(), kN, g, kN), SEMSAFE_OK);
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
    EXPECT_EQ(scope.allocations(), 0u);
  }
  stop = true;
  writer.join();
  EXPECT_EQ(writer_errors.load(), 0);
  EXPECT_GT(last_seq, first_seq + 5) << "the step did not pick up the writer's publications";
  EXPECT_GT(sem_rows_min, 0);
  EXPECT_EQ(stale, 0);
  EXPECT_EQ(reduced, 150);
  std::printf("[%s] scene sequence %llu -> %llu during 300 steps, >= %d C_sem rows per step\n",
              GetParam() == SEMSAFE_LEVEL_TORQUE ? "torque" : "velocity", static_cast<unsigned long long>(first_seq),
              static_cast<unsigned long long>(last_seq), sem_rows_min);
  semsafe_filter_destroy(f);
  semsafe_scene_destroy(scene);
#endif
}

// The velocity filter closed loop through the C API on the simulator's velocity interface: the
// nominal drives the UR5e's TCP into the laptop and the UR10e towards the UR5e.
TEST(CApi, VelocityFilterKeepsBarriersOnTheSimulator) {
  Cell cell;
  semsafe_obstacle_t obs;
  semsafe_moving_sphere_t mov;
  semsafe_environment_t env = environment(&obs, &mov);
  env.moving_count = 0;
  semsafe_filter_t* f = nullptr;
  semsafe_sim_t* sim = nullptr;
  char err[512];
  ASSERT_EQ(semsafe_filter_create(cell.c, SEMSAFE_LEVEL_VELOCITY, nullptr, &env, &f, err, sizeof err), SEMSAFE_OK) << err;
  semsafe_sim_settings_t ss;
  semsafe_sim_settings_default(&ss);
  ss.actuation = SEMSAFE_ACTUATION_VELOCITY;
  ss.hard_stops = 0;
  ss.velocity_bandwidth_rad_s = 1000.0;  // near-ideal tracking: the velocity filter's plant model
  ASSERT_EQ(semsafe_sim_create(cell.c, &ss, &sim, err, sizeof err), SEMSAFE_OK) << err;
  std::array<double, kN> q = kHome, qd{}, cmd{};
  ASSERT_EQ(semsafe_sim_set_state(sim, q.data(), qd.data(), kN), SEMSAFE_OK);
  semsafe_task_target_t t[2];
  const double p0[3] = {0.55, 0.35, 0.0}, p1[3] = {0.0, 0.0, 0.5};
  semsafe_task_target_set(&t[0], p0, nullptr);
  semsafe_task_target_set(&t[1], p1, nullptr);
  semsafe_nominal_t nom;
  semsafe_nominal_default(&nom);
  nom.targets = t;
  nom.target_count = 2;
  semsafe_diagnostics_t d;
  d.struct_size = sizeof d;
  double min_h[4] = {1e9, 1e9, 1e9, 1e9};
  int modified = 0;
  for (int k = 0; k < 1500; ++k) {
    ASSERT_EQ(semsafe_sim_get_state(sim, q.data(), qd.data(), kN), SEMSAFE_OK);
    ASSERT_EQ(semsafe_filter_step(f, q.data(), qd.data(), kN, &nom, cmd.data(), kN), SEMSAFE_OK) << semsafe_filter_last_error(f);
    ASSERT_EQ(semsafe_filter_get_diagnostics(f, &d), SEMSAFE_OK);
    for (int c = 0; c < 4; ++c) min_h[c] = std::min(min_h[c], d.h_min[c]);
    modified += d.outcome != SEMSAFE_OUTCOME_NOMINAL;
    ASSERT_EQ(semsafe_sim_set_command(sim, cmd.data(), kN), SEMSAFE_OK);
    ASSERT_EQ(semsafe_sim_step(sim, 0.0), SEMSAFE_OK);
  }
  std::printf("velocity closed loop: min h lim %.2e self %.2e env %.2e, %d modified steps\n", min_h[0], min_h[1], min_h[2], modified);
  EXPECT_GT(modified, 50);
  EXPECT_GE(min_h[SEMSAFE_CATEGORY_SELF], -1e-4);
  EXPECT_GE(min_h[SEMSAFE_CATEGORY_ENVIRONMENT], -1e-4);
  EXPECT_LT(min_h[SEMSAFE_CATEGORY_ENVIRONMENT], 0.05);
  semsafe_sim_destroy(sim);
  semsafe_filter_destroy(f);
}

INSTANTIATE_TEST_SUITE_P(CApi, Levels, ::testing::Values(SEMSAFE_LEVEL_VELOCITY, SEMSAFE_LEVEL_TORQUE),
                         [](const auto& info) { return info.param == SEMSAFE_LEVEL_TORQUE ? std::string("torque") : std::string("velocity"); });

// A caller built against a newer header passes a larger struct_size: accepted, extra bytes ignored.
TEST(CApi, LargerStructSizeFromANewerHeaderIsAccepted) {
  Cell cell;
  struct Newer {
    semsafe_filter_settings_t base;
    double appended_field;
  } s{};
  semsafe_filter_settings_default(&s.base);
  s.base.struct_size = sizeof s;
  semsafe_filter_t* f = nullptr;
  EXPECT_EQ(semsafe_filter_create(cell.c, SEMSAFE_LEVEL_TORQUE, &s.base, nullptr, &f, nullptr, 0), SEMSAFE_OK);
  semsafe_filter_destroy(f);
  // the first released layout (before the scene fields were appended) is still accepted
  s.base.struct_size = static_cast<uint32_t>(offsetof(semsafe_filter_settings_t, speed_blend_per_m));
  s.base.max_semantic_rows = -5;  // beyond that layout: not read
  EXPECT_EQ(semsafe_filter_create(cell.c, SEMSAFE_LEVEL_TORQUE, &s.base, nullptr, &f, nullptr, 0), SEMSAFE_OK);
  semsafe_filter_settings_t got;
  got.struct_size = sizeof got;
  ASSERT_EQ(semsafe_filter_get_settings(f, &got), SEMSAFE_OK);
  semsafe_filter_settings_t def;
  semsafe_filter_settings_default(&def);
  EXPECT_EQ(got.max_semantic_rows, def.max_semantic_rows);
  semsafe_filter_destroy(f);
  s.base.struct_size = static_cast<uint32_t>(offsetof(semsafe_filter_settings_t, speed_blend_per_m)) - 1;
  char err[256];
  EXPECT_EQ(semsafe_filter_create(cell.c, SEMSAFE_LEVEL_TORQUE, &s.base, nullptr, &f, err, sizeof err), SEMSAFE_ERR_INVALID_ARGUMENT);
  EXPECT_NE(std::string(err).find("semsafe_filter_settings_default"), std::string::npos);
  EXPECT_EQ(f, nullptr);
}

// A quaternion and the equivalent row-major matrix give the same command.
TEST(CApi, QuaternionAndMatrixTargetsAgree) {
  Cell cell;
  semsafe_filter_t *a = nullptr, *b = nullptr;
  ASSERT_EQ(semsafe_filter_create(cell.c, SEMSAFE_LEVEL_TORQUE, nullptr, nullptr, &a, nullptr, 0), SEMSAFE_OK);
  ASSERT_EQ(semsafe_filter_create(cell.c, SEMSAFE_LEVEL_TORQUE, nullptr, nullptr, &b, nullptr, 0), SEMSAFE_OK);
  // 90° about z, then row-major: R = [[0,-1,0],[1,0,0],[0,0,1]]; q = (cos 45°, 0, 0, sin 45°)
  const double R[9] = {0, -1, 0, 1, 0, 0, 0, 0, 1};
  const double p[3] = {0.4, 0.2, 0.4};
  semsafe_task_target_t tm[2], tq[2];
  semsafe_task_target_set(&tm[0], p, R);
  tm[1] = semsafe_task_target_t{};
  tq[0] = tm[0];
  tq[1] = tm[1];
  tq[0].rotation_kind = SEMSAFE_ROTATION_QUATERNION;
  const double s = std::sqrt(0.5);
  tq[0].quaternion[0] = 3 * s;  // not normalised on purpose
  tq[0].quaternion[1] = 0;
  tq[0].quaternion[2] = 0;
  tq[0].quaternion[3] = 3 * s;
  std::fill(std::begin(tq[0].rotation), std::end(tq[0].rotation), std::nan(""));  // ignored
  semsafe_nominal_t nm, nq;
  semsafe_nominal_default(&nm);
  nm.targets = tm;
  nm.target_count = 2;
  nq = nm;
  nq.targets = tq;
  std::array<double, kN> q = kHome, qd{}, ca{}, cb{};
  ASSERT_EQ(semsafe_filter_step(a, q.data(), qd.data(), kN, &nm, ca.data(), kN), SEMSAFE_OK) << semsafe_filter_last_error(a);
  ASSERT_EQ(semsafe_filter_step(b, q.data(), qd.data(), kN, &nq, cb.data(), kN), SEMSAFE_OK) << semsafe_filter_last_error(b);
  for (std::size_t i = 0; i < kN; ++i) EXPECT_NEAR(ca[i], cb[i], 1e-9 * (1 + std::abs(ca[i]))) << i;
  // the transposed (column-major) matrix is a different rotation and gives a different command
  const double Rt[9] = {0, 1, 0, -1, 0, 0, 0, 0, 1};
  semsafe_task_target_set(&tm[0], p, Rt);
  ASSERT_EQ(semsafe_filter_step(a, q.data(), qd.data(), kN, &nm, ca.data(), kN), SEMSAFE_OK);
  double diff = 0;
  for (std::size_t i = 0; i < kN; ++i) diff = std::max(diff, std::abs(ca[i] - cb[i]));
  EXPECT_GT(diff, 1e-3);
  semsafe_filter_destroy(a);
  semsafe_filter_destroy(b);
}

// A joint command that needs no correction passes unchanged (minimal invasiveness via the C API).
TEST(CApi, SafeJointCommandPassesUnchanged) {
  Cell cell;
  semsafe_filter_t* f = nullptr;
  ASSERT_EQ(semsafe_filter_create(cell.c, SEMSAFE_LEVEL_VELOCITY, nullptr, nullptr, &f, nullptr, 0), SEMSAFE_OK);
  std::array<double, kN> q = kHome, qd{}, u{}, cmd{};
  u[0] = 0.01;
  u[7] = -0.01;
  semsafe_nominal_t nom;
  semsafe_nominal_default(&nom);
  nom.source = SEMSAFE_NOMINAL_JOINT_COMMAND;
  nom.joint_command = u.data();
  nom.joint_command_size = kN;
  ASSERT_EQ(semsafe_filter_step(f, q.data(), qd.data(), kN, &nom, cmd.data(), kN), SEMSAFE_OK);
  semsafe_diagnostics_t d;
  d.struct_size = sizeof d;
  ASSERT_EQ(semsafe_filter_get_diagnostics(f, &d), SEMSAFE_OK);
  EXPECT_EQ(d.outcome, SEMSAFE_OUTCOME_NOMINAL);
  for (std::size_t i = 0; i < kN; ++i) EXPECT_NEAR(cmd[i], u[i], 1e-12);
  std::array<double, kN> un{};
  ASSERT_EQ(semsafe_filter_nominal_command(f, un.data(), kN), SEMSAFE_OK);
  for (std::size_t i = 0; i < kN; ++i) EXPECT_EQ(un[i], u[i]);
  // a rejected step reports FALLBACK and the rejection, then recovers
  q[0] = std::numeric_limits<double>::infinity();
  EXPECT_EQ(semsafe_filter_step(f, q.data(), qd.data(), kN, &nom, cmd.data(), kN), SEMSAFE_ERR_NOT_FINITE);
  ASSERT_EQ(semsafe_filter_get_diagnostics(f, &d), SEMSAFE_OK);
  EXPECT_EQ(d.step_status, SEMSAFE_ERR_NOT_FINITE);
  EXPECT_EQ(d.outcome, SEMSAFE_OUTCOME_FALLBACK);
  EXPECT_EQ(d.rejected_steps, 1u);
  q[0] = 0.0;
  EXPECT_EQ(semsafe_filter_step(f, q.data(), qd.data(), kN, &nom, cmd.data(), kN), SEMSAFE_OK);
  EXPECT_STREQ(semsafe_filter_last_error(f), "");
  semsafe_filter_destroy(f);
}

TEST(CApi, UrdfStringSingleRobotCell) {
  std::ifstream in(models("robots/ur5e.urdf"));
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string xml = ss.str();
  semsafe_model_t* m = nullptr;
  char err[512];
  ASSERT_EQ(semsafe_model_load_urdf_string(xml.c_str(), nullptr, &m, err, sizeof err), SEMSAFE_OK) << err;
  std::size_t dof = 0;
  ASSERT_EQ(semsafe_model_dof(m, &dof), SEMSAFE_OK);
  EXPECT_EQ(dof, 6u);
  semsafe_cell_t* c = nullptr;
  ASSERT_EQ(semsafe_cell_from_model(m, -0.5, &c, err, sizeof err), SEMSAFE_OK) << err;
  semsafe_model_destroy(m);  // the cell keeps its own copy
  semsafe_filter_t* f = nullptr;
  ASSERT_EQ(semsafe_filter_create(c, SEMSAFE_LEVEL_TORQUE, nullptr, nullptr, &f, err, sizeof err), SEMSAFE_OK) << err;
  semsafe_cell_destroy(c);  // the filter keeps its own copy
  std::array<double, 6> q = {0.0, -1.6, 1.6, -1.6, -1.6, 0.0}, qd{}, cmd{};
  semsafe_nominal_t nom;
  semsafe_nominal_default(&nom);
  EXPECT_EQ(semsafe_filter_step(f, q.data(), qd.data(), 6, &nom, cmd.data(), 6), SEMSAFE_OK) << semsafe_filter_last_error(f);
  semsafe_filter_destroy(f);
  // a broken document: PARSE with a message; an unknown base link: an error, not a crash
  const std::string broken = xml.substr(0, xml.size() / 2);
  EXPECT_EQ(semsafe_model_load_urdf_string(broken.c_str(), nullptr, &m, err, sizeof err), SEMSAFE_ERR_PARSE);
  EXPECT_GT(std::strlen(err), 0u);
  semsafe_urdf_options_t o;
  semsafe_urdf_options_default(&o);
  o.base_link = "no_such_link";
  EXPECT_NE(semsafe_model_load_urdf_string(xml.c_str(), &o, &m, err, sizeof err), SEMSAFE_OK);
  EXPECT_EQ(m, nullptr);
}

TEST(CApi, MalformedJsonFiles) {
  const std::string dir = ::testing::TempDir();
  const std::string bad_json = dir + "/semsafe_capi_bad.json";
  const std::string bad_cell = dir + "/semsafe_capi_bad_cell.json";
  std::ofstream(bad_json) << "{ \"format\": \"semsafe.robot/1\", \"name\": ";
  std::ofstream(bad_cell) << R"({"format": "semsafe.cell/1", "name": "x", "robots": [{"name": "a", "model": "missing.json"}]})";
  semsafe_model_t* m = nullptr;
  semsafe_cell_t* c = nullptr;
  char err[512];
  EXPECT_EQ(semsafe_model_load_json_file(bad_json.c_str(), &m, err, sizeof err), SEMSAFE_ERR_PARSE);
  EXPECT_NE(std::string(err).find("semsafe_capi_bad.json"), std::string::npos) << err;
  EXPECT_NE(semsafe_cell_load_file(bad_cell.c_str(), &c, err, sizeof err), SEMSAFE_OK);
  EXPECT_EQ(c, nullptr);
  EXPECT_GT(std::strlen(err), 0u);
  // a URDF file given to the JSON loader
  EXPECT_EQ(semsafe_model_load_json_file(models("robots/ur5e.urdf").c_str(), &m, err, sizeof err), SEMSAFE_ERR_PARSE);
}

// Header table row "too large obstacle hull": more than 64 hull vertices is a capacity error.
TEST(CApi, ObstacleHullBeyondCapacity) {
  Cell cell;
  std::vector<double> pts;
  for (int i = 0; i < 200; ++i) {  // a Fibonacci sphere: every point is a hull vertex
    const double z = 1.0 - 2.0 * (i + 0.5) / 200.0, r = std::sqrt(1.0 - z * z), phi = 2.399963229728653 * i;
    pts.insert(pts.end(), {0.5 + 0.1 * r * std::cos(phi), 0.1 * r * std::sin(phi), 0.5 + 0.1 * z});
  }
  semsafe_obstacle_t obs{pts.data(), 200, "ball"};
  semsafe_environment_t env;
  semsafe_environment_default(&env);
  env.obstacles = &obs;
  env.obstacle_count = 1;
  semsafe_filter_t* f = nullptr;
  char err[512];
  EXPECT_EQ(semsafe_filter_create(cell.c, SEMSAFE_LEVEL_VELOCITY, nullptr, &env, &f, err, sizeof err), SEMSAFE_ERR_CAPACITY) << err;
  EXPECT_NE(std::string(err).find("'ball'"), std::string::npos) << err;
  EXPECT_EQ(f, nullptr);
}

TEST(CApi, TheCellKeepsItsArrays) {
  Cell cell;
  std::array<double, kN> lo{}, hi{}, v{}, tau{};
  ASSERT_EQ(semsafe_cell_joint_limits(cell.c, lo.data(), hi.data(), v.data(), tau.data(), kN), SEMSAFE_OK);
  for (std::size_t i = 0; i < kN; ++i) {
    EXPECT_LT(lo[i], hi[i]);
    EXPECT_GT(v[i], 0.0);
    EXPECT_GT(tau[i], 0.0);
  }
  EXPECT_EQ(semsafe_cell_joint_limits(nullptr, lo.data(), hi.data(), v.data(), tau.data(), kN), SEMSAFE_ERR_NULL_ARGUMENT);
}

}  // namespace
