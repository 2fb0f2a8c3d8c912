// libFuzzer: raw bytes over semsafe_filter_settings_t / semsafe_environment_t (struct_size and all
// fields fuzzed; obstacle vertex arrays and moving spheres taken from the input) → filter create on
// the dual-arm cell. A created filter must take a finite step at the home posture.
#include <cstring>
#include <vector>

#include "fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  fuzz::Reader r{data, size};
  fuzz::Padded<semsafe_filter_settings_t> padded_s{};
  semsafe_filter_settings_t& s = padded_s.value;
  semsafe_filter_settings_default(&s);
  const uint8_t mode = r.get<uint8_t>();
  if (mode & 1) {  // overwrite the whole struct with raw bytes
    unsigned char* raw = reinterpret_cast<unsigned char*>(&s);
    for (size_t i = 0; i < sizeof s; ++i) raw[i] = r.get<uint8_t>();
  } else {  // perturb a few fields with interesting values
    s.period_s = (mode & 2) ? r.real() : s.period_s;
    s.margin_self_m = (mode & 4) ? r.real() : s.margin_self_m;
    s.class_k[r.get<uint8_t>() % SEMSAFE_CATEGORY_COUNT].gamma1 = r.real();
    s.max_rows = (mode & 8) ? r.get<int16_t>() : s.max_rows;
    s.max_obstacles = r.get<uint8_t>() % 8;
  }
  fuzz::Padded<semsafe_environment_t> padded_env{};
  semsafe_environment_t& env = padded_env.value;
  semsafe_environment_default(&env);
  env.table = r.get<uint8_t>() & 1;
  env.workspace_enabled = r.get<uint8_t>() & 1;
  for (int i = 0; i < 3; ++i) {
    env.workspace_min[i] = r.real();
    env.workspace_max[i] = r.real();
  }
  const size_t nobs = r.get<uint8_t>() % 4;
  std::vector<std::vector<double>> verts(nobs);
  std::vector<semsafe_obstacle_t> obs(nobs);
  for (size_t o = 0; o < nobs; ++o) {
    const size_t nv = r.get<uint8_t>() % 12;
    for (size_t v = 0; v < 3 * nv; ++v) verts[o].push_back(r.real() * 0.1 + (v % 3 == 2 ? 0.2 : 0.5));
    obs[o] = semsafe_obstacle_t{verts[o].empty() ? nullptr : verts[o].data(), nv, nullptr};
  }
  semsafe_moving_sphere_t mov[2];
  const size_t nmov = r.get<uint8_t>() % 3;
  for (size_t k = 0; k < nmov; ++k)
    mov[k] = semsafe_moving_sphere_t{{r.real(), r.real(), r.real()}, r.real(), {r.real(), r.real(), r.real()}, "m"};
  env.obstacles = obs.empty() ? nullptr : obs.data();
  env.obstacle_count = nobs;
  env.moving = nmov ? mov : nullptr;
  env.moving_count = nmov;
  if (r.get<uint8_t>() == 0xff) env.struct_size = r.get<uint32_t>();
  const semsafe_filter_level_t level = static_cast<semsafe_filter_level_t>(r.get<uint8_t>() % 3);  // 2 is invalid
  semsafe_filter_t* f = nullptr;
  char err[256];
  const semsafe_status_t st = semsafe_filter_create(fuzz::dual_cell(), level, &s, &env, &f, err, sizeof err);
  fuzz::require((st == SEMSAFE_OK) == (f != nullptr), "handle iff OK");
  if (f != nullptr) {
    double q[12] = {0.0, -1.6, 1.6, -1.6, -1.6, 0.0, 0.0, -1.6, 1.6, -1.6, -1.6, 0.0}, qd[12] = {0}, u[12];
    semsafe_nominal_t nom;
    semsafe_nominal_default(&nom);
    if (semsafe_filter_step(f, q, qd, 12, &nom, u, 12) == SEMSAFE_OK)
      for (double v : u) fuzz::require(std::isfinite(v), "command finite");
  }
  semsafe_filter_destroy(f);
  return 0;
}
