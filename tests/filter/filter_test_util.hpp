#pragma once
// Shared helpers for the filter tests and benchmarks: the paper's cell, a few obstacles, random
// safe start states, and a minimal plant (ideal velocity tracking, or semi-implicit Euler on the
// project's forward dynamics with 4 substeps per control period).
#include <random>

#include "semsafe/dynamics.hpp"
#include "semsafe/filter.hpp"
#include "semsafe/sim.hpp"
#include "paths.hpp"

namespace semsafe::testing {

inline Cell dual_cell() { return Cell::from_json_file(model_path("cells/dual_ur.json")); }

inline Environment cell_environment() {
  Environment env;
  env.table = true;
  // a box-shaped obstacle between the arms (a "laptop" on the table) and a tall "bottle"
  std::vector<geometry::Vec3> box, bottle;
  for (int i = 0; i < 8; ++i) {
    box.emplace_back(0.55 + ((i & 1) ? 0.15 : -0.15), 0.35 + ((i & 2) ? 0.1 : -0.1), (i & 4) ? 0.03 : 0.0);
    bottle.emplace_back(0.6 + ((i & 1) ? 0.04 : -0.04), -0.4 + ((i & 2) ? 0.04 : -0.04), (i & 4) ? 0.25 : 0.0);
  }
  env.obstacles.push_back(geometry::ConvexPolytope::from_vertices(box));
  env.obstacles.push_back(geometry::ConvexPolytope::from_vertices(bottle));
  env.obstacle_names = {"laptop", "bottle"};
  return env;
}

inline Eigen::VectorXd random_config(const CellFilter& f, std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::VectorXd q(f.dof());
  for (int a = 0; a < f.arms(); ++a) {
    const int o = f.arm_offset(a);
    // around an upright working posture, so that most samples are collision-free
    const double base[6] = {0.0, -1.6, 1.6, -1.6, -1.6, 0.0};
    const double spread[6] = {1.2, 0.8, 1.0, 1.5, 1.5, 2.0};
    for (int j = 0; j < 6; ++j) q[o + j] = base[j] + spread[j] * u(rng);
  }
  return q;
}

// Plant: torque level — the project's CellSimulator (RK4, 4 kHz, torque held over the period);
// velocity level — ideal velocity tracking (q̇ = command, q += T q̇), the velocity filter's model.
struct Plant {
  const Cell& cell;
  FilterLevel level;
  double dt;
  sim::CellSimulator sim;
  Eigen::VectorXd q, qd;
  Plant(const Cell& c, FilterLevel l, double period) : cell(c), level(l), dt(period), sim(c, sim_settings()) {}
  static sim::SimSettings sim_settings() {
    sim::SimSettings s;
    s.hard_stops = false;  // a violated joint limit must show up in the filter's h, not be hidden
    return s;
  }
  void step(const Eigen::VectorXd& u) {
    if (level == FilterLevel::kVelocity) {
      qd = u;
      q += dt * u;
      return;
    }
    int o = 0;
    for (int a = 0; a < sim.arm_count(); ++a) {
      const int n = sim.dof(a);
      sim.set_state(a, q.segment(o, n), qd.segment(o, n));
      sim.set_torque(a, u.segment(o, n));
      o += n;
    }
    sim.step(dt);
    o = 0;
    for (int a = 0; a < sim.arm_count(); ++a) {
      const int n = sim.dof(a);
      q.segment(o, n) = sim.q(a);
      qd.segment(o, n) = sim.qd(a);
      o += n;
    }
  }
};

}  // namespace semsafe::testing
