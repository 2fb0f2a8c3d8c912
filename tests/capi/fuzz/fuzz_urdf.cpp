// libFuzzer: URDF text → semsafe_model_load_urdf_string; an accepted model becomes a single-robot
// cell and a velocity filter that takes one step at the middle of the joint ranges.
#include <cstring>
#include <vector>

#include "fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string xml = fuzz::text(data, size);
  semsafe_model_t* m = nullptr;
  char err[256];
  const semsafe_status_t st = semsafe_model_load_urdf_string(xml.c_str(), nullptr, &m, err, sizeof err);
  fuzz::require((st == SEMSAFE_OK) == (m != nullptr), "handle iff OK");
  fuzz::require(err[sizeof err - 1] == '\0' || std::strlen(err) < sizeof err, "error buffer terminated");
  if (m == nullptr) return 0;
  semsafe_cell_t* c = nullptr;
  semsafe_filter_t* f = nullptr;
  if (semsafe_cell_from_model(m, 0.0, &c, nullptr, 0) == SEMSAFE_OK &&
      semsafe_filter_create(c, SEMSAFE_LEVEL_VELOCITY, nullptr, nullptr, &f, nullptr, 0) == SEMSAFE_OK) {
    size_t n = 0;
    semsafe_cell_dof(c, &n);
    std::vector<double> lo(n), hi(n), q(n), qd(n, 0.0), u(n);
    semsafe_cell_joint_limits(c, lo.data(), hi.data(), nullptr, nullptr, n);
    for (size_t i = 0; i < n; ++i) q[i] = std::isfinite(lo[i] + hi[i]) ? 0.5 * (lo[i] + hi[i]) : 0.0;
    semsafe_nominal_t nom;
    semsafe_nominal_default(&nom);
    semsafe_filter_step(f, q.data(), qd.data(), n, &nom, u.data(), n);
    for (double v : u) fuzz::require(std::isfinite(v), "command finite");
  }
  semsafe_filter_destroy(f);
  semsafe_cell_destroy(c);
  semsafe_model_destroy(m);
  return 0;
}
