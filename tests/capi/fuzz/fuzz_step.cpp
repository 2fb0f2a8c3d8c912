// libFuzzer: the step arrays. One filter per level (created once, as in a controller); the input
// chooses q, q̇, sizes, the nominal (source, joint command, targets, rotation encodings, posture)
// and the output size. Invariants: no crash, the command is always finite and within the joint
// limits (a rejected step writes the braking command), and a message comes with every rejection.
#include <cstring>

#include "fuzz_common.hpp"

namespace {
constexpr size_t kCap = 16;  // every array the filter may read is this long (sizes are fuzzed up to it)
semsafe_filter_t* filter(int level) {
  static semsafe_filter_t* f[2] = {nullptr, nullptr};
  if (f[level] == nullptr)
    semsafe_filter_create(fuzz::dual_cell(), static_cast<semsafe_filter_level_t>(level), nullptr, nullptr, &f[level], nullptr, 0);
  return f[level];
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  fuzz::Reader r{data, size};
  const int level = r.get<uint8_t>() & 1;
  semsafe_filter_t* f = filter(level);
  static const double home[12] = {0.0, -1.6, 1.6, -1.6, -1.6, 0.0, 0.0, -1.6, 1.6, -1.6, -1.6, 0.0};
  double q[kCap], qd[kCap], jc[kCap], posture[kCap], u[kCap], before[kCap];
  for (size_t i = 0; i < kCap; ++i) {
    const uint8_t how = r.get<uint8_t>();
    q[i] = (i < 12 ? home[i] : 0.0) + ((how & 1) ? r.real() * 0.2 : 0.0);
    if (how == 0xee) q[i] = r.real() * 100.0;
    qd[i] = (how & 2) ? r.real() : 0.0;
    jc[i] = (how & 4) ? r.real() * 10.0 : 0.0;
    posture[i] = (how & 8) ? q[i] + r.real() * 0.1 : q[i];
  }
  const size_t n = (r.get<uint8_t>() & 0x80) ? r.get<uint8_t>() % (kCap + 1) : 12;
  const size_t n_out = (r.get<uint8_t>() & 0x80) ? r.get<uint8_t>() % (kCap + 1) : 12;
  semsafe_task_target_t t[kCap];
  std::memset(t, 0, sizeof t);
  for (size_t a = 0; a < 2; ++a) {
    t[a].active = r.get<uint8_t>() % 3;  // 2: "true" but not 1
    t[a].rotation_kind = r.get<uint8_t>() % 3;
    for (double& v : t[a].position) v = r.real() * 0.2 + 0.4;
    for (int i = 0; i < 9; ++i) t[a].rotation[i] = (r.get<uint8_t>() & 1) ? r.real() : (i % 4 == 0 ? 1.0 : 0.0);
    for (double& v : t[a].quaternion) v = r.real();
    for (double& v : t[a].linear_velocity) v = (r.get<uint8_t>() & 1) ? r.real() : 0.0;
    for (double& v : t[a].angular_velocity) v = (r.get<uint8_t>() & 1) ? r.real() : 0.0;
  }
  fuzz::Padded<semsafe_nominal_t> padded_nom{};
  semsafe_nominal_t& nom = padded_nom.value;
  semsafe_nominal_default(&nom);
  nom.source = r.get<uint8_t>() % 3;
  nom.joint_command = (r.get<uint8_t>() & 7) ? jc : nullptr;
  nom.joint_command_size = (r.get<uint8_t>() & 0x80) ? r.get<uint8_t>() % (kCap + 1) : 12;
  nom.targets = (r.get<uint8_t>() & 7) ? t : nullptr;
  nom.target_count = r.get<uint8_t>() % 4;
  if (r.get<uint8_t>() & 1) {
    nom.posture = posture;
    nom.posture_size = (r.get<uint8_t>() & 0x80) ? r.get<uint8_t>() % (kCap + 1) : 12;
  }
  if (r.get<uint8_t>() == 0xff) nom.struct_size = r.get<uint8_t>();
  for (size_t i = 0; i < kCap; ++i) u[i] = before[i] = -777.0;
  const semsafe_status_t st = semsafe_filter_step(f, q, qd, n, &nom, u, n_out);
  if (n_out == 12) {
    static double vmax[12], tmax[12];
    static const bool have_limits = semsafe_cell_joint_limits(fuzz::dual_cell(), nullptr, nullptr, vmax, tmax, 12) == SEMSAFE_OK;
    fuzz::require(have_limits, "joint limits");
    // torque: within ±τ_max; velocity: within ±v_max, or — when the measured q̇ is already beyond it
    // (accepted up to twice the limit) — the reachable value nearest it, so never past 2 v_max
    const double* lim = level == 1 ? tmax : vmax;
    const double factor = level == 1 ? 1.0 : 2.0;
    for (size_t i = 0; i < 12; ++i)
      fuzz::require(std::isfinite(u[i]) && std::abs(u[i]) <= factor * lim[i] * (1.0 + 1e-12), "command finite, within the limits");
  } else {
    fuzz::require(std::memcmp(u, before, sizeof u) == 0, "a short output array is not written");
  }
  fuzz::require(st == SEMSAFE_OK || std::strlen(semsafe_filter_last_error(f)) > 0, "a message with every rejection");
  semsafe_diagnostics_t d;
  d.struct_size = sizeof d;
  fuzz::require(semsafe_filter_get_diagnostics(f, &d) == SEMSAFE_OK, "diagnostics");
  for (size_t k = 0; k < static_cast<size_t>(d.active_rows); ++k) (void)semsafe_filter_active_row_name(f, k);
  fuzz::require(st != SEMSAFE_OK || (d.consecutive_rejections == 0 && d.braking == 0), "an accepted step resets the rejection count");
  if (d.protective_stop) fuzz::require(semsafe_filter_reset_protective_stop(f) == SEMSAFE_OK, "reset");  // keep fuzzing the filter itself
  return 0;
}
