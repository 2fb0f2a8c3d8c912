// libFuzzer: the scene API through the C ABI.
//   first byte even: the rest is text "<scene JSON>\x00<rules JSON>" (no NUL: scene only) for
//                    semsafe_scene_set_json;
//   first byte odd:  raw bytes decoded into objects, grasps and rules (counts, kinds, indices,
//                    links, parameters, poses, vertices — often out of range, NaN or Inf) for
//                    semsafe_scene_set;
//   first byte & 15 == 13: the stale policy and the scene clock — a fuzzed semsafe_stale_policy_t
//                    (every field, struct_size too) for semsafe_filter_attach_scene, then a clock
//                    that returns fuzzed times (NaN, ±∞, backwards, 1e300) for
//                    semsafe_scene_set_clock, a keep_out scene published on it and steps run on it;
//                    the defaults and the steady clock are restored afterwards.
// Invariants besides "no crash, no sanitizer report": every rejection carries a message and
// leaves the published count unchanged, every success increments it; after any publication the
// attached filter's step is accepted and its command finite — whatever the policy and the clock
// (a clock that is not finite makes the scene stale, never the command NaN).
#include <cstring>
#include <vector>

#include "fuzz_common.hpp"

namespace {

struct State {
  semsafe_scene_t* scene = nullptr;
  semsafe_filter_t* filter = nullptr;
  State() {
    char err[512];
    semsafe_scene_settings_t s;
    semsafe_scene_settings_default(&s);
    s.max_objects = 8;  // small, so that capacity errors are reachable
    s.max_rules = 24;
    if (semsafe_scene_create(fuzz::dual_cell(), &s, &scene, err, sizeof err) != SEMSAFE_OK ||
        semsafe_filter_create(fuzz::dual_cell(), SEMSAFE_LEVEL_VELOCITY, nullptr, nullptr, &filter, err, sizeof err) != SEMSAFE_OK ||
        semsafe_filter_attach_scene(filter, scene, nullptr) != SEMSAFE_OK) {
      std::fprintf(stderr, "fuzz_scene: set-up failed: %s\n", err);
      std::abort();
    }
  }
};

State& state() {
  static State s;
  return s;
}

uint64_t published(const semsafe_scene_t* s) {
  uint64_t c = 0;
  semsafe_scene_published_count(s, &c);
  return c;
}

void rotation(fuzz::Reader& r, double* R) {
  const uint8_t mode = r.get<uint8_t>();
  for (int i = 0; i < 9; ++i) R[i] = (i % 4 == 0) ? 1.0 : 0.0;
  if (mode % 4 == 1) {  // about z by a fuzzed angle (valid)
    const double a = r.real();
    R[0] = std::cos(a), R[1] = -std::sin(a), R[3] = std::sin(a), R[4] = std::cos(a);
  } else if (mode % 4 == 2) {
    for (int i = 0; i < 9; ++i) R[i] = r.real();  // anything
  }
}

// A clock that replays fuzzed readings, cycling.
struct FuzzClock {
  double t[8] = {};
  int n = 1, i = 0;
};
double fuzz_clock(void* user) {
  FuzzClock& c = *static_cast<FuzzClock*>(user);
  return c.t[c.i++ % c.n];
}

void require_step(semsafe_filter_t* f) {
  static const double q[12] = {0.0, -1.6, 1.6, -1.6, -1.6, 0.0, 0.0, -1.6, 1.6, -1.6, -1.6, 0.0};
  static const double qd[12] = {0.1, 0, 0, 0, 0, 0, 0, -0.1, 0, 0, 0, 0};
  double cmd[12];
  semsafe_nominal_t nom;
  semsafe_nominal_default(&nom);
  fuzz::require(semsafe_filter_step(f, q, qd, 12, &nom, cmd, 12) == SEMSAFE_OK, "the step accepts a valid state");
  for (double c : cmd) fuzz::require(std::isfinite(c), "command finite");
}

void stale_policy_and_clock(State& st, fuzz::Reader& r) {
  fuzz::Padded<semsafe_stale_policy_t> padded{};
  semsafe_stale_policy_t& p = padded.value;
  semsafe_stale_policy_default(&p);
  for (double* x : {&p.extra_margin_m, &p.speed_scale, &p.tcp_speed_max_mps, &p.elbow_speed_max_mps, &p.momentum_max_kgmps,
                    &p.deceleration_mps2, &p.object_speed_mps, &p.margin_growth_max_m})
    if (r.get<uint8_t>() % 2) *x = r.real();
  p.force_reduced_limits = r.get<int8_t>() % 3;
  if (r.get<uint8_t>() == 1) p.struct_size = r.get<uint8_t>();
  if (semsafe_filter_attach_scene(st.filter, st.scene, &p) != SEMSAFE_OK)
    fuzz::require(std::strlen(semsafe_filter_last_error(st.filter)) > 0, "a message with every refused policy");
  static FuzzClock clock;
  clock.n = 1 + r.get<uint8_t>() % 8;
  clock.i = 0;
  for (int k = 0; k < clock.n; ++k) clock.t[k] = r.get<uint8_t>() % 2 ? r.real() : 100.0 + 0.002 * k * r.get<uint8_t>();
  const semsafe_status_t cs = semsafe_scene_set_clock(st.scene, fuzz_clock, &clock);
  // checked once, on its first reading
  fuzz::require(std::isfinite(clock.t[0]) ? cs == SEMSAFE_OK : cs == SEMSAFE_ERR_NOT_FINITE, "set_clock refuses a clock that reads non-finite");
  // a keep_out rule on the UR5e's tool (the margin that grows while stale), published on the clock
  semsafe_scene_object_t box;
  semsafe_scene_object_default(&box, "box");
  box.position[0] = 0.5;
  box.position[2] = 0.1;
  for (double& x : box.box_size) x = 0.1;
  semsafe_rule_t rule{};
  rule.kind = SEMSAFE_RULE_KEEP_OUT;
  rule.subject_kind = SEMSAFE_SUBJECT_TOOL;
  rule.margin_m = 0.05;
  semsafe_scene_desc_t d;
  semsafe_scene_desc_default(&d);
  d.objects = &box;
  d.object_count = 1;
  d.rules = &rule;
  d.rule_count = 1;
  if (r.get<uint8_t>() % 2) d.stamp_s = r.real();
  const uint64_t before = published(st.scene);
  if (semsafe_scene_set(st.scene, &d) == SEMSAFE_OK) fuzz::require(published(st.scene) == before + 1, "published");
  else fuzz::require(std::strlen(semsafe_scene_last_error(st.scene)) > 0, "a message with every refused publication");
  const int steps = 1 + r.get<uint8_t>() % 6;
  for (int k = 0; k < steps; ++k) require_step(st.filter);
  fuzz::require(semsafe_scene_set_clock(st.scene, nullptr, nullptr) == SEMSAFE_OK, "the steady clock restored");
  fuzz::require(semsafe_filter_attach_scene(st.filter, st.scene, nullptr) == SEMSAFE_OK, "the default policy restored");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  State& st = state();
  const uint64_t before = published(st.scene);
  semsafe_status_t status;
  if ((data[0] & 15) == 13) {
    fuzz::Reader r{data + 1, size - 1};
    stale_policy_and_clock(st, r);
    require_step(st.filter);
    return 0;
  }
  if (data[0] % 2 == 0) {
    const std::string all = fuzz::text(data + 1, size - 1);
    const std::size_t nul = all.find('\0');
    const std::string scene_json = all.substr(0, nul);
    const std::string rules_json = nul == std::string::npos ? std::string() : all.substr(nul + 1);
    status = semsafe_scene_set_json(st.scene, scene_json.c_str(), rules_json.empty() ? nullptr : rules_json.c_str(), 0.0);
  } else {
    fuzz::Reader r{data + 1, size - 1};
    const std::size_t n_obj = r.get<uint8_t>() % 12, n_grasp = r.get<uint8_t>() % 4, n_rule = r.get<uint8_t>() % 8;
    static const char* kIds[] = {"laptop", "cup", "knife", "hand", "box.1", "x", "laptop", "bad id", ""};
    std::vector<semsafe_scene_object_t> obj(n_obj);
    std::vector<std::vector<double>> verts(n_obj);
    for (std::size_t i = 0; i < n_obj; ++i) {
      semsafe_scene_object_t& o = obj[i];
      const uint8_t id = r.get<uint8_t>();
      semsafe_scene_object_default(&o, id == 255 ? nullptr : kIds[id % 9]);
      o.attributes = r.get<uint16_t>();
      o.shape = r.get<uint8_t>() % 3;
      for (double& x : o.position) x = r.real();
      rotation(r, o.rotation);
      for (double& x : o.box_size) x = r.real();
      const std::size_t nv = r.get<uint8_t>() % 20;
      verts[i].resize(3 * nv);
      for (double& x : verts[i]) x = r.real();
      o.vertices = r.get<uint8_t>() == 7 ? nullptr : verts[i].data();
      o.vertex_count = nv;
      for (double& x : o.up_axis) x = r.real();
      o.mass_kg = r.real();
    }
    std::vector<semsafe_grasp_t> grasp(n_grasp);
    for (semsafe_grasp_t& g : grasp) {
      g.arm = r.get<int8_t>() % 4;
      g.object = r.get<int8_t>() % 14;
      for (double& x : g.position) x = r.real();
      rotation(r, g.rotation);
    }
    std::vector<semsafe_rule_t> rule(n_rule);
    for (semsafe_rule_t& ru : rule) {
      ru.kind = r.get<int8_t>() % 6;
      ru.subject_kind = r.get<int8_t>() % 4;
      ru.arm = r.get<int8_t>() % 3;
      ru.object = r.get<int8_t>() % 14;
      ru.links = r.get<uint64_t>();
      ru.margin_m = r.real();
      ru.max_tilt_rad = r.real();
      ru.radius_m = r.real();
      ru.v_max_mps = r.real();
    }
    fuzz::Padded<semsafe_scene_desc_t> padded_d{};
    semsafe_scene_desc_t& d = padded_d.value;
    semsafe_scene_desc_default(&d);
    d.objects = obj.data();
    d.object_count = n_obj;
    d.grasps = grasp.data();
    d.grasp_count = n_grasp;
    d.rules = rule.data();
    d.rule_count = n_rule;
    if (r.get<uint8_t>() == 1) d.struct_size = r.get<uint8_t>();
    status = semsafe_scene_set(st.scene, &d);
  }
  const uint64_t after = published(st.scene);
  if (status == SEMSAFE_OK) {
    fuzz::require(after == before + 1, "a successful publication increments the count");
    fuzz::require(std::strcmp(semsafe_scene_last_error(st.scene), "") == 0, "no message after success");
  } else {
    fuzz::require(after == before, "a rejected publication publishes nothing");
    fuzz::require(std::strlen(semsafe_scene_last_error(st.scene)) > 0, "a message with every error");
  }
  require_step(st.filter);  // the filter consumes whatever is published
  return 0;
}
