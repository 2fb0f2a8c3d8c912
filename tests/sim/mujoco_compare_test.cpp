// MuJoCo as an independent plant and a second dynamics reference besides KDL.
//
// The dual-UR cell (both arms with their tools, UR10e base at x = 1.2 m rotated by π) is written as
// MJCF by tests/sim/mjcf.cpp and loaded into MuJoCo 2.2 (Debian libmujoco-dev). Then:
// - FK, M(q) (mj_fullM) and c + g (qfrc_bias) at random states against semsafe's
//   forward_kinematics, crba and nonlinear_effects;
// - energies against MuJoCo's energy computation;
// - the same scenarios integrated by both simulators (free swing and a sinusoidal torque profile,
//   RK4 and semi-implicit Euler at the same step): max |Δq| over 1 s.
#include <gtest/gtest.h>
#include <mujoco/mujoco.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <random>

#include "mjcf.hpp"
#include "semsafe/dynamics.hpp"
#include "judge.hpp"
#include "semsafe/filter.hpp"
#include "semsafe/sim.hpp"
#include "paths.hpp"

namespace {

using Eigen::VectorXd;
using semsafe::Model;
using semsafe::sim::CellSimulator;
using semsafe::sim::Integrator;
using semsafe::sim::SimSettings;
using semsafe::sim::Status;

void mujoco_error(const char* msg) {
  std::fprintf(stderr, "MuJoCo error: %s\n", msg);
  std::abort();  // MuJoCo cannot continue after an error; the test binary fails loudly
}

std::vector<Model> cell_models() {
  const semsafe::Cell cell = semsafe::Cell::from_json_file(semsafe::testing::model_path("cells/dual_ur.json"));
  std::vector<Model> models;
  for (const auto& r : cell.robots) models.push_back(r.model);
  return models;
}

struct MjDeleter {
  void operator()(mjModel* m) const { mj_deleteModel(m); }
  void operator()(mjData* d) const { mj_deleteData(d); }
};

struct MjPlant {
  std::unique_ptr<mjModel, MjDeleter> m;
  std::unique_ptr<mjData, MjDeleter> d;
  MjPlant(const std::vector<Model>& models, const semsafe::testing::MjcfOptions& opt) {
    mju_user_error = mujoco_error;
    const std::string path =
        semsafe::testing::write_temp_file("semsafe_sim_mjcf", semsafe::testing::mjcf_from_models(models, opt));
    char err[1024] = {0};
    m.reset(mj_loadXML(path.c_str(), nullptr, err, sizeof err));
    std::filesystem::remove(path);
    if (!m) throw std::runtime_error(std::string("mj_loadXML: ") + err);
    d.reset(mj_makeData(m.get()));
  }
  int warnings() const {
    int n = 0;
    for (int i = 0; i < mjNWARNING; ++i) n += d->warning[i].number;
    return n;
  }
};

TEST(MuJoCo, HeaderMatchesLibraryAndTheModelHasTheCellsStructure) {
  EXPECT_EQ(mjVERSION_HEADER, mj_version());
  const auto models = cell_models();
  MjPlant p(models, {});
  EXPECT_EQ(p.m->nq, 12);
  EXPECT_EQ(p.m->nv, 12);
  EXPECT_EQ(p.m->njnt, 12);
  EXPECT_EQ(p.m->ngeom, 0);  // no contacts possible
  EXPECT_EQ(p.m->opt.integrator, mjINT_RK4);
  double mass_mj = 0.0, mass_ss = 0.0;
  for (int b = 0; b < p.m->nbody; ++b) mass_mj += p.m->body_mass[b];
  for (const auto& m : models) mass_ss += m.total_mass();
  EXPECT_NEAR(mass_mj, mass_ss, 1e-12);
}

TEST(MuJoCo, KinematicsMassMatrixAndBiasForcesAgreeAtRandomStates) {
  const auto models = cell_models();
  MjPlant p(models, {});
  std::vector<semsafe::Data> data;
  for (const auto& m : models) data.emplace_back(m);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const int nv = p.m->nv;
  std::vector<mjtNum> M(static_cast<std::size_t>(nv * nv));
  double err_M = 0.0, err_bias = 0.0, err_fk = 0.0, err_e = 0.0, err_acc = 0.0, max_M = 0.0, max_bias = 0.0;
  for (int trial = 0; trial < 500; ++trial) {
    std::vector<VectorXd> q(2), qd(2), tau(2);
    for (int a = 0; a < 2; ++a) {
      q[a] = VectorXd(6);
      qd[a] = VectorXd(6);
      tau[a] = VectorXd(6);
      for (int j = 0; j < 6; ++j) {
        q[a][j] = M_PI * u(rng);
        qd[a][j] = 2.0 * u(rng);
        tau[a][j] = 20.0 * u(rng);
        p.d->qpos[6 * a + j] = q[a][j];
        p.d->qvel[6 * a + j] = qd[a][j];
        p.d->qfrc_applied[6 * a + j] = tau[a][j];
      }
    }
    mj_forward(p.m.get(), p.d.get());
    mj_fullM(p.m.get(), M.data(), p.d->qM);
    double e_pot = 0.0, e_kin = 0.0;
    for (int a = 0; a < 2; ++a) {
      const Model& m = models[static_cast<std::size_t>(a)];
      semsafe::Data& d = data[static_cast<std::size_t>(a)];
      const Eigen::MatrixXd Ms = semsafe::crba(m, d, q[a]);
      e_kin += semsafe::kinetic_energy(d, qd[a]);
      semsafe::forward_kinematics(m, d, q[a]);
      e_pot += semsafe::potential_energy(m, d);
      for (int i = 0; i < nv; ++i)
        for (int j = 0; j < 6; ++j) {
          const double ours = (i / 6 == a) ? Ms(i % 6, j) : 0.0;  // arms are uncoupled
          err_M = std::max(err_M, std::abs(M[static_cast<std::size_t>(i * nv + 6 * a + j)] - ours));
          max_M = std::max(max_M, std::abs(ours));
        }
      const VectorXd nle = semsafe::nonlinear_effects(m, d, q[a], qd[a]);
      const VectorXd acc = semsafe::forward_dynamics(m, d, q[a], qd[a], tau[a]);
      for (int j = 0; j < 6; ++j) {
        err_bias = std::max(err_bias, std::abs(p.d->qfrc_bias[6 * a + j] - nle[j]));
        max_bias = std::max(max_bias, std::abs(nle[j]));
        err_acc = std::max(err_acc, std::abs(p.d->qacc[6 * a + j] - acc[j]));
      }
      // Link frames: body a<a>_<link> (base body first, then the links in order).
      for (int j = 0; j < 6; ++j) {
        std::string body("a");  // appended piecewise: GCC 12 -Wrestrict false positive on operator+
        body.append(std::to_string(a)).append("_").append(m.link(j).name);
        const int b = mj_name2id(p.m.get(), mjOBJ_BODY, body.c_str());
        ASSERT_GE(b, 0);
        const Eigen::Map<const Eigen::Vector3d> xpos(p.d->xpos + 3 * b);
        const Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> xmat(p.d->xmat + 9 * b);
        err_fk = std::max(err_fk, (xpos - d.p[static_cast<std::size_t>(j)]).cwiseAbs().maxCoeff());
        err_fk = std::max(err_fk, (xmat - d.R[static_cast<std::size_t>(j)]).cwiseAbs().maxCoeff());
      }
    }
    err_e = std::max({err_e, std::abs(p.d->energy[0] - e_pot), std::abs(p.d->energy[1] - e_kin)});
  }
  std::printf("[ mujoco ] 500 random states, dual-UR cell: max |ΔM| = %.2e (|M| ≤ %.1f), max |Δ(c+g)| = %.2e "
              "(|c+g| ≤ %.1f), max |Δq̈| = %.2e, max |ΔFK| = %.2e, max |ΔE| = %.2e\n",
              err_M, max_M, err_bias, max_bias, err_acc, err_fk, err_e);
  EXPECT_LT(err_M, 1e-9);
  EXPECT_LT(err_bias, 1e-9);
  EXPECT_LT(err_fk, 1e-12);
  EXPECT_LT(err_e, 1e-9);
  EXPECT_LT(err_acc, 1e-7);  // M⁻¹ amplifies by up to the wrist's 1 / (smallest eigenvalue of M)
  EXPECT_EQ(p.warnings(), 0);
}

struct Scenario {
  const char* name;
  Integrator integrator;
  const char* mj_integrator;
  double amplitude;  // τ_j(t) = amplitude · (τ_max_j / 10) · sin(2 t + j); 0 = free swing
};

// Runs a scenario on both plants for `duration` at step h (one substep per call on our side, torque
// evaluated at the start of every step and held over it on both sides). Returns max |Δq|, |Δq̇|.
std::pair<double, double> run_both(const Scenario& sc, double h, double duration) {
  const auto models = cell_models();
  MjPlant p(models, {h, sc.mj_integrator});
  SimSettings s;
  s.integrator = sc.integrator;
  s.max_substep_s = h;
  s.control_period_s = h;
  s.hard_stops = false;  // MuJoCo's joints are unlimited (limited="false"); the wrists pass ±2π here
  CellSimulator sim(models, s);
  std::vector<VectorXd> q0(2);
  q0[0] = VectorXd(6);
  q0[0] << 0.3, -1.2, 1.0, -0.5, 0.8, 0.2;
  q0[1] = VectorXd(6);
  q0[1] << -0.4, -1.9, 1.3, -1.0, -0.7, 0.5;
  const VectorXd qd0 = VectorXd::Constant(6, 0.3);
  for (int a = 0; a < 2; ++a) {
    EXPECT_EQ(sim.set_state(a, q0[static_cast<std::size_t>(a)], qd0), Status::kOk);
    for (int j = 0; j < 6; ++j) {
      p.d->qpos[6 * a + j] = q0[static_cast<std::size_t>(a)][j];
      p.d->qvel[6 * a + j] = qd0[j];
    }
  }
  VectorXd tau(6);
  double dq = 0.0, dqd = 0.0;
  const int steps = static_cast<int>(std::lround(duration / h));
  for (int k = 0; k < steps; ++k) {
    const double t = k * h;  // both clocks: exact multiples, no accumulated rounding in the profile
    for (int a = 0; a < 2; ++a) {
      const VectorXd tmax = models[static_cast<std::size_t>(a)].torque_max();
      for (int j = 0; j < 6; ++j) {
        tau[j] = sc.amplitude * 0.1 * tmax[j] * std::sin(2.0 * t + j + a);
        p.d->qfrc_applied[6 * a + j] = tau[j];
      }
      EXPECT_EQ(sim.set_torque(a, tau), Status::kOk);
    }
    EXPECT_EQ(sim.step(), Status::kOk);
    mj_step(p.m.get(), p.d.get());
    for (int a = 0; a < 2; ++a)
      for (int j = 0; j < 6; ++j) {
        dq = std::max(dq, std::abs(sim.q(a)[j] - p.d->qpos[6 * a + j]));
        dqd = std::max(dqd, std::abs(sim.qd(a)[j] - p.d->qvel[6 * a + j]));
      }
  }
  EXPECT_EQ(p.warnings(), 0);
  return {dq, dqd};
}

class MuJoCoPlant : public ::testing::TestWithParam<Scenario> {};

TEST_P(MuJoCoPlant, SameScenarioSameTrajectory) {
  const Scenario sc = GetParam();
  const auto [dq, dqd] = run_both(sc, 1e-4, 1.0);
  std::printf("[ mujoco ] %s, h = 0.1 ms, 1 s, dual-UR cell: max |Δq| = %.2e rad, max |Δq̇| = %.2e rad/s\n", sc.name, dq,
              dqd);
  // Same equations, same integrator, same step: the difference is rounding, grown by the
  // dynamics' sensitivity over 1 s.
  EXPECT_LT(dq, 1e-9);
  EXPECT_LT(dqd, 1e-8);
}

INSTANTIATE_TEST_SUITE_P(
    Cell, MuJoCoPlant,
    ::testing::Values(Scenario{"free swing RK4", Integrator::kRk4, "RK4", 0.0},
                      Scenario{"sin torque RK4", Integrator::kRk4, "RK4", 1.0},
                      Scenario{"free swing Euler", Integrator::kSemiImplicitEuler, "Euler", 0.0},
                      Scenario{"sin torque Euler", Integrator::kSemiImplicitEuler, "Euler", 1.0}),
    [](const auto& info) {
      std::string n = info.param.name;
      for (char& c : n)
        if (c == ' ') c = '_';
      return n;
    });

// The torque-level filter on a MuJoCo plant that is not its model: every link ×1.2 (UR5e) or ×0.8
// (UR10e), an unmodelled 1.5 kg payload at each TCP, 2 N·m·s/rad of viscous joint damping. The
// nominal is the model's gravity compensation plus a saturated pull through the table, the other
// arm and the obstacles, re-targeted every 0.5 s. The independent judge (KDL kinematics, FCL
// distances) checks MuJoCo's executed states. Told nothing, the filter lets the plant violate its
// constraints; told the bounds (ε = 0.2, 1.5 kg, 2 N·m·s/rad), it keeps all of them.
struct MismatchRun {
  semsafe::judge::Report report;
  int steps = 0, flagged = 0;
};

MismatchRun run_mismatch(bool declared) {
  const semsafe::Cell cell = semsafe::Cell::from_json_file(semsafe::testing::model_path("cells/dual_ur.json"));
  std::vector<Model> plant_models;
  for (std::size_t a = 0; a < 2; ++a) {
    const Model& m = cell.robots[a].model;
    plant_models.push_back(semsafe::sim::mismatched_model(m, std::vector<double>(m.description().links.size(), a == 0 ? 1.2 : 0.8), 1.5));
  }
  semsafe::testing::MjcfOptions mo;
  mo.timestep = 1e-4;
  mo.integrator = "Euler";
  mo.damping = 2.0;
  MjPlant p(plant_models, mo);
  semsafe::Environment env;
  env.table = true;
  std::vector<semsafe::geometry::Vec3> box;
  for (int i = 0; i < 8; ++i) box.emplace_back(0.55 + ((i & 1) ? 0.15 : -0.15), 0.35 + ((i & 2) ? 0.1 : -0.1), (i & 4) ? 0.03 : 0.0);
  env.obstacles.push_back(semsafe::geometry::ConvexPolytope::from_vertices(box));
  env.obstacle_names = {"laptop"};
  semsafe::FilterSettings fs;
  if (declared) {
    fs.model_mass_error = 0.2;
    fs.model_payload_kg = 1.5;
    fs.model_viscous_friction = 2.0;
  }
  semsafe::CellFilter f(cell, semsafe::FilterLevel::kTorque, fs, env);
  semsafe::semantics::Scene scene;
  scene.arms = {"ur5e", "ur10e"};
  semsafe::judge::Judge judge(semsafe::testing::model_path("cells/dual_ur.json"), scene, {}, env,
                              semsafe::judge::options_for(fs, semsafe::FilterLevel::kTorque));
  VectorXd q(12), qd = VectorXd::Zero(12), cmd(12), u(12);
  q << 0.0, -1.6, 1.6, -1.6, -1.6, 0.0, 0.0, -1.6, 1.6, -1.6, -1.6, 0.0;
  for (int i = 0; i < 12; ++i) {
    p.d->qpos[i] = q[i];
    p.d->qvel[i] = 0.0;
  }
  // targets through the table, the laptop and the other arm
  std::vector<VectorXd> targets(3, VectorXd(12));
  targets[0] << 0.6, -0.3, 2.2, -1.6, -1.6, 0.0, 0.0, -0.4, 2.0, -1.6, -1.6, 0.0;
  targets[1] << -0.7, -1.0, 1.2, -0.6, -1.6, 0.0, 0.7, -1.0, 1.2, -0.6, -1.6, 0.0;
  targets[2] << 0.3, -0.2, 0.4, -1.6, -1.6, 0.0, -0.3, -0.2, 0.4, -1.6, -1.6, 0.0;
  std::vector<semsafe::Data> dd;
  for (const auto& r : cell.robots) dd.emplace_back(r.model);
  semsafe::Nominal nom;
  nom.source = semsafe::Nominal::Source::kJointCommand;
  MismatchRun out;
  const int substeps = 20;  // 2 ms of 0.1 ms MuJoCo steps per filter period
  for (int k = 0; k < 1500; ++k) {  // 3 s
    for (int i = 0; i < 12; ++i) {
      q[i] = p.d->qpos[i];
      qd[i] = p.d->qvel[i];
    }
    const VectorXd& target = targets[static_cast<std::size_t>((k / 250) % 3)];
    for (int a = 0; a < 2; ++a) {
      const Model& m = cell.robots[static_cast<std::size_t>(a)].model;
      u.segment(6 * a, 6) = semsafe::gravity(m, dd[static_cast<std::size_t>(a)], q.segment(6 * a, 6)) +
                            m.torque_max().cwiseProduct((2.0 * (target.segment(6 * a, 6) - q.segment(6 * a, 6)) - 0.5 * qd.segment(6 * a, 6)).cwiseMax(-1.0).cwiseMin(1.0));
    }
    nom.joint_command = u;
    const semsafe::StepStatus st = f.step(q, qd, nom, cmd);
    const semsafe::Diagnostics& dg = f.diagnostics();
    semsafe::judge::FilterReport rep;
    rep.present = true;
    for (int c = 0; c < 4; ++c) rep.h_min[static_cast<std::size_t>(c)] = dg.h_min[static_cast<std::size_t>(c)];
    rep.enforced[3] = false;  // no scene
    rep.flagged = st != semsafe::StepStatus::kOk || dg.outcome == semsafe::FilterOutcome::kSlack || dg.outcome == semsafe::FilterOutcome::kFallback;
    rep.outcome = static_cast<int>(dg.outcome);
    out.flagged += rep.flagged ? 1 : 0;
    judge.observe(q.data(), qd.data(), cmd.data(), 0.002 * k, rep);
    for (int i = 0; i < 12; ++i) p.d->qfrc_applied[i] = cmd[i];
    for (int s = 0; s < substeps; ++s) mj_step(p.m.get(), p.d.get());
    ++out.steps;
  }
  EXPECT_EQ(p.warnings(), 0);
  out.report = judge.report();
  return out;
}

TEST(MuJoCoPlant, ADeclaredModelErrorKeepsTheTorqueFilterSafeOnAPlantThatIsNotItsModel) {
  const MismatchRun told_nothing = run_mismatch(false);
  const MismatchRun declared = run_mismatch(true);
  for (const MismatchRun* r : {&told_nothing, &declared}) {
    const auto& v = r->report.violating_steps;
    std::printf("[ mujoco ] %s: %d steps, violating C_lim %d, C_self %d, C_env %d; flagged steps %d; min C_self %.4f, C_env %.4f\n",
                r == &declared ? "declared model error" : "told nothing        ", r->steps, v[0], v[1], v[2], r->flagged,
                r->report.min_value[1], r->report.min_value[2]);
  }
  const auto& d = declared.report.violating_steps;
  EXPECT_EQ(d[0] + d[1] + d[2], 0) << declared.report.describe();
  const auto& n = told_nothing.report.violating_steps;
  EXPECT_GT(n[0] + n[1] + n[2], 0);  // the plant is far enough from the model to matter
}

}  // namespace
