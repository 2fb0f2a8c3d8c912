// The conformance Episode runs the filter under test through the C ABI (capi/semsafe.h). Peer
// check: the same episodes run through a plain C++ CellFilter loop written here (the loop the
// Episode had before: the C++ filter on its own SceneBuffer with the scenario's merged rules)
// must send the plant bit-identical commands — equal FNV-1a command digests, step for step.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "scenario.hpp"
#include "paths.hpp"

namespace {

using namespace semsafe;
using namespace semsafe::conformance;
namespace sem = semsafe::semantics;

const CellFile& cell_file() {
  static const CellFile c(semsafe::testing::model_path("cells/dual_ur.json"));
  return c;
}

// The scenario's environment with every obstacle rebuilt from its vertices, as the C ABI receives
// it (semsafe_obstacle_t carries vertices; the library takes their convex hull).
Environment as_the_c_abi_gets_it(const Environment& env) {
  Environment out = env;
  for (geometry::ConvexPolytope& p : out.obstacles) {
    std::vector<Vec3> v;
    for (int i = 0; i < p.num_vertices(); ++i) v.push_back(p.vertex(i));
    p = geometry::ConvexPolytope::from_vertices(v);
  }
  return out;
}

struct Digest {
  std::uint64_t digest = 14695981039346656037ull;
  int steps = 0;
};

// The reference: a plain C++ CellFilter in closed loop with the simulator, nothing shared with
// Episode but the Scenario (the same targets, plant settings and digest definition as EpisodeStats).
Digest cpp_reference(const Scenario& sc, const Environment& env, FilterLevel level, FilterMode mode) {
  const Cell& cell = cell_file().cell();
  FilterSettings settings;
  settings.velocity_tracking_time_s = 1.0 / 500.0;  // the plant's velocity loop below, as Episode tells its filter
  CellFilter filter(cell, level, settings, env);
  sem::SceneBuffer buffer(sem::SceneCapacity{}, 1e9);
  // as Episode does: Sem-CBF gets the scene and its rules, Geo-CBF the scene's geometry (held
  // objects) without rules, no filter nothing
  buffer.publish(sc.scene, mode == FilterMode::kGeo ? sem::MergedRules{} : sc.rules);
  if (mode != FilterMode::kNone) filter.attach_scene(&buffer);
  sim::SimSettings ss;
  ss.hard_stops = false;
  sim::CellSimulator plant(cell, ss);
  const int n = cell.total_dof();
  Eigen::VectorXd q = sc.q0, qd = Eigen::VectorXd::Zero(n), cmd = Eigen::VectorXd::Zero(n);
  for (int a = 0; a < 2; ++a) {
    EXPECT_EQ(plant.set_state(a, q.segment(6 * a, 6), qd.segment(6 * a, 6)), sim::Status::kOk);
    plant.set_mode(a, level == FilterLevel::kTorque ? sim::ActuationMode::kTorque : sim::ActuationMode::kVelocity);
    plant.set_velocity_bandwidth(a, 500.0);
  }
  Mat3 down;
  down << 1, 0, 0, 0, -1, 0, 0, 0, -1;
  Nominal nominal;
  nominal.targets.resize(2);
  Digest run;
  const int total = static_cast<int>(std::lround(sc.duration_s / settings.period_s));
  for (int k = 0; k < total; ++k) {
    const double t = k * settings.period_s;
    for (int a = 0; a < 2; ++a) {
      q.segment(6 * a, 6) = plant.q(a);
      qd.segment(6 * a, 6) = plant.qd(a);
      const std::vector<Waypoint>& w = sc.waypoints[static_cast<std::size_t>(a)];
      TaskTarget& tt = nominal.targets[static_cast<std::size_t>(a)];
      tt.active = !w.empty();
      if (w.empty()) continue;
      Vec3 p = w.back().position;
      for (std::size_t i = 0; i + 1 < w.size(); ++i)
        if (t < w[i + 1].t_s) {
          const double span = w[i + 1].t_s - w[i].t_s;
          const double s = span > 0.0 ? std::clamp((t - w[i].t_s) / span, 0.0, 1.0) : 1.0;
          p = (1.0 - s) * w[i].position + s * w[i + 1].position;
          break;
        }
      tt.position = p;
      tt.rotation = down;
      tt.linear_velocity.setZero();
      tt.angular_velocity.setZero();
    }
    if (filter.step(q, qd, nominal, cmd) != StepStatus::kOk) break;
    const Eigen::VectorXd& u = mode != FilterMode::kNone ? cmd : filter.nominal_command();
    const auto* bytes = reinterpret_cast<const unsigned char*>(u.data());
    for (std::size_t i = 0; i < static_cast<std::size_t>(u.size()) * sizeof(double); ++i) run.digest = (run.digest ^ bytes[i]) * 1099511628211ull;
    for (int a = 0; a < 2; ++a) {
      if (level == FilterLevel::kTorque) plant.set_torque(a, u.segment(6 * a, 6));
      else plant.set_velocity_command(a, u.segment(6 * a, 6));
    }
    plant.step(settings.period_s);
    ++run.steps;
  }
  return run;
}

Digest capi_episode(const Scenario& sc, FilterLevel level, FilterMode mode) {
  Episode e(cell_file(), sc, level, mode);
  while (!e.done()) e.step();
  const EpisodeStats st = e.stats();
  return Digest{st.command_digest, st.steps};
}

void expect_peers(const Scenario& sc, const Environment& reference_env, FilterLevel level, FilterMode mode) {
  SCOPED_TRACE(sc.name + (level == FilterLevel::kTorque ? " torque " : " velocity ") + mode_name(mode));
  const Digest ref = cpp_reference(sc, reference_env, level, mode);
  const Digest c = capi_episode(sc, level, mode);
  EXPECT_EQ(c.steps, ref.steps);
  EXPECT_GT(c.steps, 0);
  EXPECT_EQ(c.digest, ref.digest) << std::hex << "C ABI " << c.digest << ", C++ " << ref.digest;
}

// A Table 4 episode and a random one, Sem-CBF at both levels, against the C++ loop given the
// obstacles as the C ABI gets them (see below).
TEST(CapiEpisode, SameCommandsAsTheCppFilter) {
  const Scenario t4 = table4_scenario(cell_file().cell(), "table4_electronics", 3.0);
  const Scenario rnd = random_scenario(cell_file().cell(), 1, 3.0);
  for (const FilterLevel lv : {FilterLevel::kVelocity, FilterLevel::kTorque}) {
    expect_peers(t4, as_the_c_abi_gets_it(t4.env), lv, FilterMode::kSem);
    expect_peers(rnd, as_the_c_abi_gets_it(rnd.env), lv, FilterMode::kSem);
  }
  expect_peers(t4, as_the_c_abi_gets_it(t4.env), FilterLevel::kTorque, FilterMode::kNone);
  expect_peers(t4, as_the_c_abi_gets_it(t4.env), FilterLevel::kTorque, FilterMode::kGeo);
}

// The scenarios' scene-object obstacles (container cylinders, balls, the laptop) are polytopes
// moved into the world (ConvexPolytope::transformed) while the C ABI rebuilds each from its
// vertices (from_vertices): the same vertices, facets, edge directions and centroid equal only to
// the last bits — enough to change the commands of a long episode (table4_containers at torque
// level, random_00000001 at torque level since held objects have obstacle rows). With the
// reference given the obstacles as the C ABI gets them, the two filters agree exactly: the
// obstacles' hull construction is the only difference.
TEST(CapiEpisode, SameCommandsWithTheObstaclesAsTheCAbiGetsThem) {
  const Scenario sc = table4_scenario(cell_file().cell(), "table4_containers", 6.0);
  expect_peers(sc, as_the_c_abi_gets_it(sc.env), FilterLevel::kTorque, FilterMode::kSem);
  expect_peers(sc, as_the_c_abi_gets_it(sc.env), FilterLevel::kTorque, FilterMode::kGeo);
}

}  // namespace
