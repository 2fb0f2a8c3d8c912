// The OSCBF filters on the paper's dual-arm cell: minimal invasiveness, forward invariance under
// adversarial nominal commands, task convergence, bad input, no allocation in step, and the
// structure of the row set.
#include <gtest/gtest.h>

#include <type_traits>

#include "alloc_counter.hpp"
#include "filter_test_util.hpp"

namespace {

using namespace semsafe;
using semsafe::testing::dual_cell;

const Cell& cell() {
  static const Cell c = dual_cell();
  return c;
}

Eigen::VectorXd home(const CellFilter& f) {
  Eigen::VectorXd q(f.dof());
  q << 0.0, -1.6, 1.6, -1.6, -1.6, 0.0, 0.0, -1.6, 1.6, -1.6, -1.6, 0.0;
  return q;
}

// Settings under which every row expresses the instantaneous ḣ (velocity level) or ḧ (torque
// level) exactly: class-K gains zero, no sampled-data correction, exact drift term on every row.
FilterSettings exact_row_settings() {
  FilterSettings s;
  for (auto& k : s.class_k) k = ClassK{0.0, 0.0, 0.0};
  s.sampled_data_correction = false;
  s.exact_drift_distance_m = std::numeric_limits<double>::infinity();
  return s;
}

struct RowCheck {
  int disabled = 0;  // far-field end-sphere rows (b = −∞), skipped
  double worst = 0.0;
  std::string worst_name;
  int checked = 0;
};

// A random state: q around the working posture, |q̇| ≤ 0.5 rad/s, |Γ| ≤ 10 N·m.
void random_state(const CellFilter& f, std::mt19937& rng, Eigen::VectorXd& q, Eigen::VectorXd& qd, Eigen::VectorXd& tau) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  q = semsafe::testing::random_config(f, rng);
  qd.resize(f.dof());
  tau.resize(f.dof());
  for (int j = 0; j < f.dof(); ++j) {
    qd[j] = 0.5 * u(rng);
    tau[j] = 10.0 * u(rng);
  }
}

// Steps `f` at (q, q̇) and compares each row selected by `select(name)` with finite differences of
// its own h, obtained by stepping `g` (same set-up) along q(t) = q + t q̇ + ½t² q̈ with q̈ the
// forward dynamics under Γ = tau (torque level) or 0 (velocity level). A velocity-level row reads
// a·q̇ − b = ḣ, a torque-level row a·Γ − b = ḧ (ḣ for the relative-degree-one joint-velocity rows).
template <typename Select>
void check_rows_fd(CellFilter& f, CellFilter& g, const Eigen::VectorXd& q, const Eigen::VectorXd& qd, const Eigen::VectorXd& tau,
                   Select select, RowCheck& out) {
  const FilterLevel level = f.level();
  Nominal nom;
  Eigen::VectorXd cmd(f.dof()), cmd2(f.dof());
  ASSERT_EQ(f.step(q, qd, nom, cmd), StepStatus::kOk);
  const RowSet& R = f.rows();
  Eigen::VectorXd qdd = Eigen::VectorXd::Zero(f.dof());
  if (level == FilterLevel::kTorque)
    for (int a = 0; a < 2; ++a) {
      const Model& m = cell().robots[static_cast<std::size_t>(a)].model;
      Data d(m);
      qdd.segment(6 * a, 6) = forward_dynamics(m, d, q.segment(6 * a, 6), qd.segment(6 * a, 6), tau.segment(6 * a, 6));
    }
  const double dt = 1e-5;
  auto h_at = [&](double t, Eigen::VectorXd& h) {
    EXPECT_EQ(g.step(q + t * qd + 0.5 * t * t * qdd, qd + t * qdd, nom, cmd2), StepStatus::kOk);
    h = g.rows().h.head(g.rows().size);
  };
  Eigen::VectorXd hp, h0, hm;
  h_at(dt, hp);
  h_at(0.0, h0);
  h_at(-dt, hm);
  for (int r = 0; r < R.size; ++r) {
    const std::string& name = f.row_name(r);
    if (R.b[r] == -std::numeric_limits<double>::infinity()) {  // a disabled row: it enforces nothing
      EXPECT_EQ(R.A.row(r).cwiseAbs().maxCoeff(), 0.0) << name;
      ++out.disabled;
      continue;
    }
    if (!select(name)) continue;
    if (std::abs(hp[r] - hm[r]) > 1e-3) continue;  // a witness feature switched inside the stencil
    // relative degree one at torque level: joint-velocity limits and the speed rows (the bound
    // v_allow(q) − s(q, q̇) involves q̇, so Γ enters its first derivative)
    const bool first_order = level == FilterLevel::kVelocity || name.find("qd_max") != std::string::npos || name.find("(v_") != std::string::npos ||
                             name.find("(|v|)") != std::string::npos;
    const double fd = first_order ? (hp[r] - hm[r]) / (2 * dt) : (hp[r] - 2 * h0[r] + hm[r]) / (dt * dt);
    const double row = R.A.row(r).dot(level == FilterLevel::kTorque ? tau : qd) - R.b[r];
    const double err = std::abs(fd - row) / std::max(1.0, std::abs(fd));
    ++out.checked;
    if (err > out.worst) {
      out.worst = err;
      out.worst_name = name;
    }
  }
}

class BothLevels : public ::testing::TestWithParam<FilterLevel> {};

TEST_P(BothLevels, RowSetCoversEveryCategoryWithNames) {
  CellFilter f(cell(), GetParam(), {}, semsafe::testing::cell_environment());
  Eigen::VectorXd q = home(f), qd = Eigen::VectorXd::Zero(f.dof()), cmd(f.dof());
  Nominal nom;
  ASSERT_EQ(f.step(q, qd, nom, cmd), StepStatus::kOk);
  const Diagnostics& d = f.diagnostics();
  EXPECT_GE(d.rows, 100);  // docs/realtime.md: about 100–150 rows for the dual-arm cell
  for (int c = 0; c < kNumBarrierCategories - 1; ++c) EXPECT_TRUE(std::isfinite(d.h_min[static_cast<std::size_t>(c)])) << c;
  EXPECT_GT(d.h_min[1], 0.0);  // home posture is collision-free
  EXPECT_GT(d.h_min[2], 0.0);
  std::printf("[%s] %d rows, %zu self pairs, h_min: lim %.3f self %.3f env %.3f\n", GetParam() == FilterLevel::kTorque ? "torque" : "velocity",
              d.rows, f.self_pairs().size(), d.h_min[0], d.h_min[1], d.h_min[2]);
  EXPECT_NE(f.row_name(0).find("C_"), std::string::npos);
  EXPECT_TRUE(f.row_name(d.rows).empty());
}

TEST_P(BothLevels, MinimallyInvasiveWhenNothingIsActive) {
  CellFilter f(cell(), GetParam(), {}, semsafe::testing::cell_environment());
  Eigen::VectorXd q = home(f), qd = Eigen::VectorXd::Zero(f.dof()), cmd(f.dof());
  Nominal nom;
  nom.source = Nominal::Source::kJointCommand;
  nom.joint_command = Eigen::VectorXd::Zero(f.dof());
  if (GetParam() == FilterLevel::kTorque) {
    // gravity compensation plus a small torque: safe, well inside every limit
    Data d(cell().robots[0].model), d2(cell().robots[1].model);
    nom.joint_command.head(6) = gravity(cell().robots[0].model, d, q.head(6));
    nom.joint_command.tail(6) = gravity(cell().robots[1].model, d2, q.tail(6));
    nom.joint_command[0] += 0.5;
  } else {
    nom.joint_command[0] = 0.01;
    nom.joint_command[7] = -0.01;
  }
  ASSERT_EQ(f.step(q, qd, nom, cmd), StepStatus::kOk);
  EXPECT_EQ(f.diagnostics().outcome, FilterOutcome::kNominal);
  EXPECT_LE((cmd - nom.joint_command).cwiseAbs().maxCoeff(), 1e-12);
}

TEST_P(BothLevels, RejectsBadInputAndBrakes) {
  CellFilter f(cell(), GetParam(), {}, semsafe::testing::cell_environment());
  Eigen::VectorXd q = home(f), qd = Eigen::VectorXd::Zero(f.dof()), cmd(f.dof());
  Nominal nom;
  ASSERT_EQ(f.step(q, qd, nom, cmd), StepStatus::kOk);
  const Eigen::VectorXd safe = cmd;
  Eigen::VectorXd bad = q;
  bad[3] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(f.step(bad, qd, nom, cmd), StepStatus::kInvalidInput);
  EXPECT_TRUE(cmd.allFinite());
  EXPECT_TRUE(f.diagnostics().braking);
  EXPECT_EQ(f.diagnostics().consecutive_rejections, 1);
  bad = q;
  bad[2] = 100.0;  // beyond ±2π
  EXPECT_EQ(f.step(bad, qd, nom, cmd), StepStatus::kInvalidInput);
  Eigen::VectorXd shortq = q.head(6);
  EXPECT_EQ(f.step(shortq, qd, nom, cmd), StepStatus::kInvalidInput);
  nom.source = Nominal::Source::kJointCommand;
  nom.joint_command = Eigen::VectorXd::Constant(f.dof(), std::numeric_limits<double>::infinity());
  EXPECT_EQ(f.last_safe_command(), safe);  // a bad state leaves the last filtered command untouched
  EXPECT_EQ(f.step(q, qd, nom, cmd), StepStatus::kInvalidInput);
  EXPECT_EQ(f.diagnostics().consecutive_rejections, 4);
  EXPECT_EQ(f.last_safe_command(), cmd);  // a bad nominal at a good state: the filtered brake
  // at rest the braking command holds the arm: zero velocity, or the torque that holds it
  // against gravity (RNEA at q̇ = q̈ = 0, computed apart from the filter)
  for (int a = 0; a < f.arms(); ++a) {
    const Model& m = cell().robots[static_cast<std::size_t>(a)].model;
    Data d(m);
    const Eigen::VectorXd zero = Eigen::VectorXd::Zero(6);
    const Eigen::VectorXd hold = GetParam() == FilterLevel::kTorque ? rnea(m, d, q.segment(6 * a, 6), zero, zero) : zero;
    EXPECT_LE((cmd.segment(6 * a, 6) - hold).cwiseAbs().maxCoeff(), 1e-9);
  }
}

// The braking command, level by level, against closed forms and a peer: velocity level — towards
// zero by a_max·T per step from the measured q̇, or from the last command while q̇ is unusable;
// torque level — g + c − D M q̇ (RNEA with q̈ = −D q̇, a different algorithm from the filter's CRBA
// + nle) at the measured state, or, while the sensor fails, at the filter's own prediction of the
// state under the commands it sent, compared with the simulator (its own RK4 at 4 kHz) driven by
// those commands.
TEST_P(BothLevels, BrakingCommandMatchesItsClosedForm) {
  const FilterLevel level = GetParam();
  FilterSettings s;
  CellFilter f(cell(), level, s, semsafe::testing::cell_environment());
  const JointLayout& L = f.layout();
  const int n = f.dof();
  Eigen::VectorXd q = home(f), qd(n), cmd(n);
  for (int c = 0; c < n; ++c) qd[c] = (c % 2 ? -0.3 : 0.3) * L.velocity_max()[c] / 3.14;
  Nominal nom;
  ASSERT_EQ(f.step(q, qd, nom, cmd), StepStatus::kOk);
  // velocity level: the drive followed the command (else the acceleration bounds start from the
  // last command, and the braking nominal of a good state is filtered like any other)
  if (level == FilterLevel::kVelocity) qd = cmd;
  Nominal broken = nom;
  broken.source = Nominal::Source::kJointCommand;
  broken.joint_command = Eigen::VectorXd::Constant(n, std::numeric_limits<double>::quiet_NaN());
  const auto expect_torque = [&](const Eigen::VectorXd& qs, const Eigen::VectorXd& qds, const Eigen::VectorXd& got, double tol) {
    for (int a = 0; a < f.arms(); ++a) {
      const Model& m = cell().robots[static_cast<std::size_t>(a)].model;
      Data d(m);
      const Eigen::VectorXd qdd = -s.brake_damping * qds.segment(6 * a, 6);
      Eigen::VectorXd tau = rnea(m, d, qs.segment(6 * a, 6), qds.segment(6 * a, 6), qdd);
      for (int j = 0; j < 6; ++j) tau[j] = std::clamp(tau[j], -L.torque_max()[6 * a + j], L.torque_max()[6 * a + j]);
      EXPECT_LE((got.segment(6 * a, 6) - tau).cwiseAbs().maxCoeff(), tol * (1.0 + tau.cwiseAbs().maxCoeff()));
    }
  };
  // measured state usable, nominal broken
  ASSERT_EQ(f.step(q, qd, broken, cmd), StepStatus::kInvalidInput);
  if (level == FilterLevel::kVelocity) {
    for (int c = 0; c < n; ++c) {
      const double dv = L.acceleration_max()[c] * s.period_s;
      EXPECT_NEAR(cmd[c], qd[c] - std::clamp(qd[c], -dv, dv), 1e-12);
    }
    EXPECT_TRUE(f.diagnostics().braking);
    EXPECT_EQ(f.diagnostics().outcome, FilterOutcome::kFallback);
    // then the sensor fails: the ramp goes on from the last command, to zero
    const Eigen::VectorXd nan_qd = Eigen::VectorXd::Constant(n, std::numeric_limits<double>::quiet_NaN());
    Eigen::VectorXd prev = cmd;
    for (int k = 0; k < 200; ++k) {
      ASSERT_EQ(f.step(q, nan_qd, nom, cmd), StepStatus::kInvalidInput);
      for (int c = 0; c < n; ++c) {
        const double dv = L.acceleration_max()[c] * s.period_s;
        EXPECT_NEAR(cmd[c], prev[c] - std::clamp(prev[c], -dv, dv), 1e-15);
      }
      prev = cmd;
    }
    EXPECT_EQ(cmd, Eigen::VectorXd::Zero(n));
    return;
  }
  expect_torque(q, qd, cmd, 1e-9);
  // torque level: the plant runs on under these commands while the sensor reports NaN — first q̇
  // only, then q and q̇
  sim::SimSettings ss;
  ss.hard_stops = false;
  sim::CellSimulator plant(cell(), ss);
  for (int a = 0; a < 2; ++a) {
    ASSERT_EQ(plant.set_state(a, q.segment(6 * a, 6), qd.segment(6 * a, 6)), sim::Status::kOk);
    plant.set_mode(a, sim::ActuationMode::kTorque);
  }
  const Eigen::VectorXd nan_v = Eigen::VectorXd::Constant(n, std::numeric_limits<double>::quiet_NaN());
  Eigen::VectorXd pq(n), pqd(n);
  for (int k = 0; k < 60; ++k) {
    for (int a = 0; a < 2; ++a) plant.set_torque(a, cmd.segment(6 * a, 6));
    plant.step(s.period_s);
    for (int a = 0; a < 2; ++a) {
      pq.segment(6 * a, 6) = plant.q(a);
      pqd.segment(6 * a, 6) = plant.qd(a);
    }
    ASSERT_EQ(f.step(k < 30 ? pq : nan_v, nan_v, nom, cmd), StepStatus::kInvalidInput);
    expect_torque(pq, pqd, cmd, 1e-6);  // the filter's prediction of the state is the plant's
  }
  for (int c = 0; c < n; ++c) EXPECT_LT(std::abs(pqd[c]), 0.02 * std::abs(qd[c]) + 1e-9);  // braked (D = 50/s, 0.12 s)
}

// A bad nominal at a good state brakes through the filter: the command is exactly the one the
// same filter returns for the braking command given as its nominal (a peer filter fed the closed
// form: velocity level q̇ − clamp(q̇, ±a_max·T), torque level RNEA with q̈ = −α D q̇, α ≤ 1 the
// largest the torque limits allow), so every row
// holds while the arm brakes; counted as a rejection all the same. The arms are driven into the
// table and each other first, so that the rows are active when the nominal breaks.
TEST_P(BothLevels, ABadNominalBrakesThroughTheRows) {
  const FilterLevel level = GetParam();
  FilterSettings s;
  s.protective_stop_after = 0;  // not latched here: only the braking matters
  CellFilter f(cell(), level, s, semsafe::testing::cell_environment());
  CellFilter peer(cell(), level, s, semsafe::testing::cell_environment());
  const JointLayout& L = f.layout();
  const int n = f.dof();
  sim::SimSettings ss;
  ss.hard_stops = false;
  sim::CellSimulator plant(cell(), ss);
  Eigen::VectorXd q = home(f), qd = Eigen::VectorXd::Zero(n), cmd(n), cmd_peer(n);
  for (int a = 0; a < 2; ++a) {
    ASSERT_EQ(plant.set_state(a, q.segment(6 * a, 6), qd.segment(6 * a, 6)), sim::Status::kOk);
    plant.set_mode(a, level == FilterLevel::kTorque ? sim::ActuationMode::kTorque : sim::ActuationMode::kVelocity);
  }
  Nominal nom, broken, closed;
  nom.source = broken.source = closed.source = Nominal::Source::kJointCommand;
  broken.joint_command = Eigen::VectorXd::Constant(n, std::numeric_limits<double>::quiet_NaN());
  closed.joint_command.resize(n);
  int braked = 0, constrained = 0;
  double worst = 0.0;
  for (int k = 0; k < 400; ++k) {
    plant.get_state(q, qd);
    const bool fault = k >= 100 && k % 10 < 4;
    if (level == FilterLevel::kVelocity) nom.joint_command = 3.0 * (-q);
    else nom.joint_command = Eigen::VectorXd::Zero(n);  // torque: no gravity compensation, the arms fall
    if (fault) {
      for (int a = 0; a < f.arms(); ++a) {
        if (level == FilterLevel::kVelocity) {
          for (int c = 6 * a; c < 6 * a + 6; ++c) {
            const double dv = L.acceleration_max()[c] * s.period_s;
            closed.joint_command[c] = std::clamp(qd[c] - std::clamp(qd[c], -dv, dv), -L.velocity_max()[c], L.velocity_max()[c]);
          }
        } else {
          const Model& m = cell().robots[static_cast<std::size_t>(a)].model;
          Data d(m);
          // Γ = nle + α (RNEA(q̈ = −D q̇) − nle), α ≤ 1 the largest the torque limits allow
          const Eigen::VectorXd qdd = -s.brake_damping * qd.segment(6 * a, 6);
          const Eigen::VectorXd full = rnea(m, d, q.segment(6 * a, 6), qd.segment(6 * a, 6), qdd);
          const Eigen::VectorXd nle = rnea(m, d, q.segment(6 * a, 6), qd.segment(6 * a, 6), Eigen::VectorXd::Zero(6));
          double alpha = 1.0;
          for (int j = 0; j < 6; ++j) {
            const double t = L.torque_max()[6 * a + j], b = full[j] - nle[j];
            if (b != 0.0) alpha = std::min(alpha, ((b > 0.0 ? t : -t) - nle[j]) / b);
          }
          closed.joint_command.segment(6 * a, 6) = nle + alpha * (full - nle);
        }
      }
      ASSERT_EQ(f.step(q, qd, broken, cmd), StepStatus::kInvalidInput) << k;
      ASSERT_EQ(peer.step(q, qd, closed, cmd_peer), StepStatus::kOk) << k;
      EXPECT_TRUE(f.diagnostics().braking);
      EXPECT_EQ(f.diagnostics().outcome, FilterOutcome::kFallback);
      EXPECT_GT(f.diagnostics().consecutive_rejections, 0);
      const double scale = level == FilterLevel::kTorque ? 1.0 + cmd_peer.cwiseAbs().maxCoeff() : 1.0;
      worst = std::max(worst, (cmd - cmd_peer).cwiseAbs().maxCoeff() / scale);
      ++braked;
      constrained += (cmd - closed.joint_command).cwiseAbs().maxCoeff() > 1e-6;  // the rows changed the brake
    } else {
      ASSERT_EQ(f.step(q, qd, nom, cmd), StepStatus::kOk) << k;
      ASSERT_EQ(peer.step(q, qd, nom, cmd_peer), StepStatus::kOk) << k;
    }
    plant.set_command(cmd);
    plant.step(s.period_s);
  }
  std::printf("%d filtered braking steps, %d of them changed by the rows, largest difference to the peer %.3g\n", braked, constrained,
              worst);
  EXPECT_EQ(braked, 120);
  EXPECT_GT(constrained, 0);
  EXPECT_LE(worst, 1e-9);
}

// Consecutive rejections latch the protective stop at the configured count; while latched even
// a good input brakes (and says so); only reset clears it; an accepted step resets the count.
TEST_P(BothLevels, ProtectiveStopLatchesAndOnlyResetClearsIt) {
  FilterSettings s;
  s.protective_stop_after = 7;
  CellFilter f(cell(), GetParam(), s, semsafe::testing::cell_environment());
  const int n = f.dof();
  Eigen::VectorXd q = home(f), qd = Eigen::VectorXd::Zero(n), cmd(n), nan_q = Eigen::VectorXd::Constant(n, std::nan(""));
  Nominal nom;
  ASSERT_EQ(f.step(q, qd, nom, cmd), StepStatus::kOk);
  for (int k = 0; k < 6; ++k) ASSERT_EQ(f.step(nan_q, qd, nom, cmd), StepStatus::kInvalidInput);
  EXPECT_FALSE(f.protective_stop());
  ASSERT_EQ(f.step(q, qd, nom, cmd), StepStatus::kOk);  // 6 < 7: a good step resumes and resets the count
  EXPECT_EQ(f.diagnostics().consecutive_rejections, 0);
  EXPECT_FALSE(f.diagnostics().braking);
  for (int k = 0; k < 7; ++k) ASSERT_EQ(f.step(nan_q, qd, nom, cmd), StepStatus::kInvalidInput);
  EXPECT_TRUE(f.protective_stop());
  EXPECT_TRUE(f.diagnostics().protective_stop);
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(f.step(q, qd, nom, cmd), StepStatus::kProtectiveStop);
    EXPECT_TRUE(f.diagnostics().braking);
    EXPECT_TRUE(cmd.allFinite());
  }
  EXPECT_EQ(f.step(nan_q, qd, nom, cmd), StepStatus::kInvalidInput);  // still latched
  EXPECT_TRUE(f.protective_stop());
  f.reset_protective_stop();
  EXPECT_FALSE(f.protective_stop());
  EXPECT_EQ(f.step(q, qd, nom, cmd), StepStatus::kOk);
  // 0 = never latch
  f.settings().protective_stop_after = 0;
  for (int k = 0; k < 100; ++k) ASSERT_EQ(f.step(nan_q, qd, nom, cmd), StepStatus::kInvalidInput);
  EXPECT_FALSE(f.protective_stop());
  // reject_step (a binding's own rejection) counts and brakes like step()'s
  f.settings().protective_stop_after = 2;
  f.reject_step(nullptr, nullptr, cmd);
  EXPECT_TRUE(cmd.allFinite());
  EXPECT_TRUE(f.protective_stop());
}

// The step's budget: QP work (active-set changes over the whole ladder) and wall time. A step that
// runs out of either returns the braking fallback, flagged and counted; with the budget the same
// step is solved (the problem really needs more than one active-set change, and the rows take
// longer than a nanosecond to build).
TEST_P(BothLevels, StepBudgetExhaustionBrakesAndIsReported) {
  const FilterLevel level = GetParam();
  Eigen::VectorXd qd0;
  const auto run = [&](FilterSettings s, Eigen::VectorXd& cmd) {
    CellFilter f(cell(), level, s, semsafe::testing::cell_environment());
    Eigen::VectorXd q = home(f), qd = Eigen::VectorXd::Constant(f.dof(), 0.2);
    qd0 = qd;
    cmd.resize(f.dof());
    Nominal nom;
    nom.source = Nominal::Source::kJointCommand;  // every joint pushed far past its limits: many rows and bounds active
    nom.joint_command = Eigen::VectorXd::Constant(f.dof(), level == FilterLevel::kTorque ? 500.0 : 3.0);
    EXPECT_EQ(f.step(q, qd, nom, cmd), StepStatus::kOk);
    return f.diagnostics();
  };
  FilterSettings ample;
  ample.step_budget_s = 0.0;  // no wall bound: deterministic
  Eigen::VectorXd solved, braked;
  const Diagnostics d0 = run(ample, solved);
  EXPECT_FALSE(d0.budget_exhausted);
  EXPECT_NE(d0.outcome, FilterOutcome::kFallback);
  ASSERT_GT(d0.qp_iterations, 1);
  FilterSettings tight = ample;
  tight.qp_work_budget = 1;
  const Diagnostics d1 = run(tight, braked);
  EXPECT_TRUE(d1.budget_exhausted);
  EXPECT_EQ(d1.budget_exhaustions, 1u);
  EXPECT_EQ(d1.outcome, FilterOutcome::kFallback);
  EXPECT_LE(d1.qp_iterations, 1);
  // the braking fallback: velocity level q̇ − clamp(q̇, ±a_max T); torque level within the limits
  const JointLayout L(cell());
  for (int c = 0; c < L.dof(); ++c) {
    if (level == FilterLevel::kVelocity) {
      const double dv = L.acceleration_max()[c] * ample.period_s;
      EXPECT_NEAR(braked[c], qd0[c] - std::clamp(qd0[c], -dv, dv), 1e-15);
    } else {
      EXPECT_LE(std::abs(braked[c]), L.torque_max()[c] + 1e-12);
    }
  }
  FilterSettings instant = ample;
  instant.step_budget_s = 1e-9;  // gone before the first solve
  const Diagnostics d2 = run(instant, braked);
  EXPECT_TRUE(d2.budget_exhausted);
  EXPECT_EQ(d2.outcome, FilterOutcome::kFallback);
  EXPECT_EQ(d2.qp_iterations, 0);
}

// Before any accepted step the torque level compensates gravity from the first usable q on; with
// no usable q ever given the command is zero (nothing is known about what holds the arm up).
TEST(TorqueFilter, BrakesAgainstGravityBeforeTheFirstAcceptedStep) {
  CellFilter f(cell(), FilterLevel::kTorque, {}, semsafe::testing::cell_environment());
  const int n = f.dof();
  Eigen::VectorXd q = home(f), cmd(n), nan_v = Eigen::VectorXd::Constant(n, std::nan(""));
  Nominal nom;
  ASSERT_EQ(f.step(nan_v, nan_v, nom, cmd), StepStatus::kInvalidInput);
  EXPECT_EQ(cmd, Eigen::VectorXd::Zero(n));
  ASSERT_EQ(f.step(q, nan_v, nom, cmd), StepStatus::kInvalidInput);  // q usable, q̇ not
  // the arm held by this command does not move: the simulator, from rest, for 0.1 s
  sim::SimSettings ss;
  ss.hard_stops = false;
  sim::CellSimulator plant(cell(), ss);
  for (int a = 0; a < 2; ++a) {
    ASSERT_EQ(plant.set_state(a, q.segment(6 * a, 6), Eigen::VectorXd::Zero(6)), sim::Status::kOk);
    plant.set_mode(a, sim::ActuationMode::kTorque);
    plant.set_torque(a, cmd.segment(6 * a, 6));
  }
  for (int k = 0; k < 50; ++k) plant.step(0.002);
  for (int a = 0; a < 2; ++a) EXPECT_LE((plant.q(a) - q.segment(6 * a, 6)).cwiseAbs().maxCoeff(), 1e-9);
}

// The validator names the first problem (field, index, kind, the offending value and range) in a
// fixed order, and the step reports the same finding.
TEST_P(BothLevels, InputCheckNamesTheFirstProblem) {
  CellFilter f(cell(), GetParam(), {}, semsafe::testing::cell_environment());
  const JointLayout& L = f.layout();
  Eigen::VectorXd q = home(f), qd = Eigen::VectorXd::Zero(f.dof()), cmd(f.dof());
  Nominal nom;
  EXPECT_TRUE(validate_step_input(L, q, qd, nom, cmd.size()).ok());
  Eigen::VectorXd bad = q;
  bad[8] = L.position_max()[8] + 2e-6;  // past the 1e-6 tolerance
  InputCheck c = validate_step_input(L, bad, qd, nom, cmd.size());
  EXPECT_EQ(c.field, InputField::kQ);
  EXPECT_EQ(c.problem, InputProblem::kOutOfRange);
  EXPECT_EQ(c.index, 8);
  EXPECT_EQ(c.value, bad[8]);
  EXPECT_EQ(c.limit_hi, L.position_max()[8]);
  bad[8] = L.position_max()[8] + 0.5e-6;  // inside it
  EXPECT_TRUE(validate_step_input(L, bad, qd, nom, cmd.size()).ok());
  Eigen::VectorXd badv = qd;
  badv[4] = std::numeric_limits<double>::infinity();
  bad = q;
  bad[5] = std::numeric_limits<double>::quiet_NaN();  // a later joint: q̇_4 comes first
  c = validate_step_input(L, bad, badv, nom, cmd.size());
  EXPECT_EQ(c.field, InputField::kQd);
  EXPECT_EQ(c.index, 4);
  EXPECT_EQ(c.problem, InputProblem::kNotFinite);
  c = validate_step_input(L, q, qd, nom, 11);
  EXPECT_EQ(c.field, InputField::kCommand);
  EXPECT_EQ(c.problem, InputProblem::kSize);
  // a task target whose rotation is not a rotation (a scaled identity): rejected, as the C ABI did
  nom.targets.assign(2, TaskTarget{});
  nom.targets[1].active = true;
  nom.targets[1].rotation = 1.01 * Mat3::Identity();
  ASSERT_EQ(f.step(q, qd, nom, cmd), StepStatus::kInvalidInput);
  EXPECT_EQ(f.input_check().field, InputField::kTargetRotation);
  EXPECT_EQ(f.input_check().problem, InputProblem::kNotRotation);
  EXPECT_EQ(f.input_check().index, 1);
  EXPECT_STREQ(input_field_name(f.input_check().field), "nominal.targets.rotation");
  EXPECT_TRUE(cmd.allFinite());  // the braking command (its values: BrakingCommandMatchesItsClosedForm)
}

// A finite but absurd state whose step cannot produce a finite command is rejected before the core
// runs: the braking command comes back and the last safe command stays what it was.
TEST(TorqueFilter, AnImpossibleVelocityIsRefusedBeforeTheStepRuns) {
  CellFilter f(cell(), FilterLevel::kTorque, {}, semsafe::testing::cell_environment());
  Eigen::VectorXd q = home(f), qd = Eigen::VectorXd::Zero(f.dof()), cmd(f.dof());
  Nominal nom;
  ASSERT_EQ(f.step(q, qd, nom, cmd), StepStatus::kOk);
  const Eigen::VectorXd safe = cmd;
  EXPECT_EQ(f.last_safe_command(), safe);
  // 1e308 rad/s ran the whole step and ended in a non-finite command (a late rejection that had
  // changed the filter's state); a velocity beyond twice the limit is no physical state and is
  // refused before anything runs, at the first such joint, with the bound
  Eigen::VectorXd fast = Eigen::VectorXd::Constant(f.dof(), 1e308);
  ASSERT_EQ(f.step(q, fast, nom, cmd), StepStatus::kInvalidInput);
  EXPECT_EQ(f.input_check().problem, InputProblem::kOutOfRange);
  EXPECT_EQ(f.input_check().field, InputField::kQd);
  EXPECT_EQ(f.input_check().index, 0);
  const double vmax = f.layout().velocity_max()[0];
  EXPECT_EQ(f.input_check().limit_hi, 2.0 * vmax);
  EXPECT_TRUE(f.diagnostics().braking);
  EXPECT_TRUE(cmd.allFinite());
  EXPECT_EQ(f.last_safe_command(), safe);
  // the bound itself: twice the limit passes, just beyond it does not
  Eigen::VectorXd edge = Eigen::VectorXd::Zero(f.dof());
  edge[3] = 2.0 * f.layout().velocity_max()[3];
  EXPECT_EQ(validate_step_input(f.layout(), q, edge, nom, f.dof()).problem, InputProblem::kNone);
  edge[3] = std::nextafter(edge[3], 1e9);
  EXPECT_EQ(validate_step_input(f.layout(), q, edge, nom, f.dof()).index, 3);
  // and the filter's next good step is the step of a filter that never saw the bad one
  CellFilter ref(cell(), FilterLevel::kTorque, {}, semsafe::testing::cell_environment());
  Eigen::VectorXd c1(f.dof()), c2(f.dof());
  ASSERT_EQ(ref.step(q, qd, nom, c2), StepStatus::kOk);
  Eigen::VectorXd qd1 = Eigen::VectorXd::Constant(f.dof(), 0.1);
  ASSERT_EQ(f.step(q, qd1, nom, c1), StepStatus::kOk);
  ASSERT_EQ(ref.step(q, qd1, nom, c2), StepStatus::kOk);
  EXPECT_EQ(c1, c2);
}

// Capacities are fixed at set-up: the run-time settings do not reach them.
TEST(Filter, CapacitiesAreFixedAndGainsAreNot) {
  FilterSettings s;
  s.max_semantic_rows = 17;
  s.qp_max_iterations = 123;
  CellFilter f(cell(), FilterLevel::kVelocity, s, semsafe::testing::cell_environment());
  EXPECT_EQ(f.capacity().max_semantic_rows, 17);
  EXPECT_EQ(f.capacity().qp_max_iterations, 123);
  f.settings().margin_env_m = 0.05;  // a gain: changes between steps
  EXPECT_EQ(f.current_settings().margin_env_m, 0.05);
  EXPECT_EQ(f.current_settings().max_semantic_rows, 17);
  static_assert(!std::is_assignable_v<decltype((f.capacity().max_rows)), int>, "capacity() is read-only");
}

// Every setting has a range; the filter refuses a value just outside it, naming the field (the
// defaults and the range ends themselves pass).
TEST(Filter, SettingsOutsideTheirRangeAreRefusedByName) {
  using namespace semsafe;
  EXPECT_NO_THROW(validate_settings(FilterSettings{}));
  struct Case {
    const char* name;
    double FilterSettings::*field;
    double lo, hi;
  };
  const Case cases[] = {{"period_s", &FilterSettings::period_s, 0.0, 0.1},
                        {"margin_self_m", &FilterSettings::margin_self_m, 0.0, 1.0},
                        {"soft_rho", &FilterSettings::soft_rho, 1e-3, 1e12},
                        {"regularization", &FilterSettings::regularization, 0.0, 1.0},
                        {"kp_task", &FilterSettings::kp_task, 0.0, 1e5},
                        {"max_task_speed", &FilterSettings::max_task_speed, 0.0, 10.0},
                        {"semantic_robustness_m", &FilterSettings::semantic_robustness_m, 0.0, 0.1},
                        {"recovery_gain", &FilterSettings::recovery_gain, 1.0, 100.0}};
  for (const Case& c : cases) {
    FilterSettings s;
    s.*(c.field) = c.hi;
    EXPECT_NO_THROW(validate_settings(s)) << c.name;
    for (const double bad : {c.lo - 1e-9 * std::max(1.0, c.lo), c.hi * (1 + 1e-9) + 1e-12, 1e300, -1e300}) {
      s.*(c.field) = bad;
      try {
        validate_settings(s);
        ADD_FAILURE() << c.name << " = " << bad << " accepted";
      } catch (const Error& e) {
        EXPECT_EQ(e.code(), ErrorCode::kInvalidArgument);
        EXPECT_NE(std::string(e.what()).find(std::string("settings.") + c.name + " = "), std::string::npos) << e.what();
      }
    }
    s.*(c.field) = std::numeric_limits<double>::quiet_NaN();
    EXPECT_THROW(validate_settings(s), Error) << c.name;
  }
  FilterSettings s;
  s.class_k[2].gamma1 = 1e300;
  EXPECT_THROW(validate_settings(s), Error);
  s = FilterSettings{};
  s.exact_drift_distance_m = std::numeric_limits<double>::infinity();  // allowed: exact drift everywhere
  EXPECT_NO_THROW(validate_settings(s));
  s.period_s = std::numeric_limits<double>::infinity();
  EXPECT_THROW(validate_settings(s), Error);
  s = FilterSettings{};
  s.max_rows = 0;
  EXPECT_THROW(CellFilter(cell(), FilterLevel::kVelocity, s), Error);  // the constructor checks too
}

TEST_P(BothLevels, StepAllocatesNothing) {
  ASSERT_TRUE(semsafe::testing::interposer_active());
  FilterSettings s;
  s.manipulability_min = 0.01;  // the optional singularity rows too
  s.model_mass_error = 0.2;      // torque level: the model-error bound, observer and margin too
  s.model_payload_kg = 1.5;
  s.model_viscous_friction = 2.0;
  s.model_observer_residual = 0.05;
  CellFilter f(cell(), GetParam(), s, semsafe::testing::cell_environment());
  Eigen::VectorXd q = home(f), qd = Eigen::VectorXd::Constant(f.dof(), 0.1), cmd(f.dof());
  Nominal nom;
  nom.targets.resize(2);
  nom.targets[0] = {true, Vec3(0.5, 0.3, 0.1), Mat3::Identity(), Vec3::Zero(), Vec3::Zero()};  // into the laptop
  nom.targets[1] = {true, Vec3(0.3, 0.0, 0.4), Mat3::Identity(), Vec3::Zero(), Vec3::Zero()};  // towards the UR5e
  f.step(q, qd, nom, cmd);
  const Eigen::VectorXd nan_v = Eigen::VectorXd::Constant(f.dof(), std::numeric_limits<double>::quiet_NaN());
  semsafe::testing::AllocationScope scope;
  for (int k = 0; k < 20; ++k) {
    f.step(q, qd, nom, cmd);
    q += 0.002 * cmd.cwiseMin(1.0).cwiseMax(-1.0);
  }
  // rejections, the braking command, the latch, a stopped step, reset: none allocates either
  for (int k = 0; k < 30; ++k) f.step(k % 2 ? nan_v : q, nan_v, nom, cmd);
  EXPECT_TRUE(f.protective_stop());
  EXPECT_EQ(f.step(q, qd, nom, cmd), StepStatus::kProtectiveStop);
  f.reject_step(nullptr, qd.data(), cmd);
  f.reset_protective_stop();
  EXPECT_EQ(f.step(q, qd, nom, cmd), StepStatus::kOk);
  EXPECT_EQ(scope.allocations(), 0u);
}

// The adversary of the closed-loop torque tests: gravity compensation plus a PD pull towards a
// target posture saturated at the torque limits (it pushes through the other arm, the table and
// the obstacles); the caller re-targets it.
struct TorqueAdversary {
  std::vector<std::unique_ptr<Data>> dd;
  TorqueAdversary() {
    for (const auto& r : cell().robots) dd.push_back(std::make_unique<Data>(r.model));
  }
  void command(const Eigen::VectorXd& q, const Eigen::VectorXd& qd, const Eigen::VectorXd& target, Eigen::VectorXd& u) {
    for (int a = 0, o = 0; a < 2; ++a, o += 6) {
      const Model& m = cell().robots[static_cast<std::size_t>(a)].model;
      u.segment(o, 6) = gravity(m, *dd[static_cast<std::size_t>(a)], q.segment(o, 6)) +
                        m.torque_max().cwiseProduct((2.0 * (target.segment(o, 6) - q.segment(o, 6)) - 0.5 * qd.segment(o, 6)).cwiseMax(-1.0).cwiseMin(1.0));
    }
  }
};

// A random start posture with 2 cm of clearance to the arms and the environment (the filter's own
// h at rest): the draw in q0, and whether it qualifies.
bool safe_start(CellFilter& f, std::mt19937& rng, Eigen::VectorXd& q0) {
  q0 = semsafe::testing::random_config(f, rng);
  Eigen::VectorXd cmd(f.dof());
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(f.dof());
  f.step(q0, zero, Nominal{}, cmd);
  const auto& d = f.diagnostics();
  return d.status == StepStatus::kOk && d.h_min[1] >= 0.02 && d.h_min[2] >= 0.02;
}

// The closed-loop episodes of the adversarial tests: up to `max_episodes` episodes from safe
// starts (at most `max_draws` draws), each with the plant at rest at its start, a joint-command
// nominal (zero) and a random target posture, re-drawn every `retarget` of its `steps` steps.
// step(episode, k, target, nom) runs one step and returns whether to go on (false ends the run).
// Returns the episodes run.
template <typename Step>
int adversarial_episodes(CellFilter& f, semsafe::testing::Plant& plant, std::mt19937& rng, int max_episodes, int max_draws, int steps, int retarget,
                         Step step) {
  Eigen::VectorXd q0;
  int episodes = 0;
  for (int e = 0; episodes < max_episodes && e < max_draws; ++e) {
    if (!safe_start(f, rng, q0)) continue;
    ++episodes;
    Eigen::VectorXd target = semsafe::testing::random_config(f, rng);
    plant.q = q0;
    plant.qd = Eigen::VectorXd::Zero(f.dof());
    Nominal nom;
    nom.source = Nominal::Source::kJointCommand;
    nom.joint_command = Eigen::VectorXd::Zero(f.dof());
    for (int k = 0; k < steps; ++k) {
      if (k > 0 && k % retarget == 0) target = semsafe::testing::random_config(f, rng);
      if (!step(episodes, k, target, nom)) return episodes;
    }
  }
  return episodes;
}

// Forward invariance: from random safe starts, adversarial nominal commands drive each arm to a
// random target posture (through the other arm, the table and the obstacles) for 10 s; every
// barrier stays non-negative in closed loop.
TEST_P(BothLevels, ForwardInvarianceUnderAdversarialNominal) {
  const FilterLevel level = GetParam();
  FilterSettings s;
  CellFilter f(cell(), level, s, semsafe::testing::cell_environment());
  semsafe::testing::Plant plant(cell(), level, s.period_s);
  std::mt19937 rng(level == FilterLevel::kTorque ? 21 : 12);
  // A new adversarial target every 2 s at both levels. (At the torque level with γ₁ = γ₂ = 10 for
  // C_self/C_env the torque limits could not realise the HOCBF from some of the states this
  // reaches: h_self −2.4 mm; the default gains are now γ₁ = 4, γ₂ = 20, src/filter/README.md.)
  const int retarget = 1000;
#if defined(SEMSAFE_SANITIZER_BUILD)
  const int starts = 20, steps = 1000;  // sanitizer build (tests/CMakeLists.txt): memory/UB, not statistics
#else
  const int starts = 200, steps = 5000;  // 10 s each at 500 Hz
#endif
  Eigen::VectorXd cmd(f.dof());
  double min_h[kNumBarrierCategories] = {1e9, 1e9, 1e9, 1e9};
  int modified_steps = 0, slack_steps = 0, fallback_steps = 0;
  double max_tau_ratio = 0.0, max_qd_ratio = 0.0;
  TorqueAdversary adversary;
  const int episodes = adversarial_episodes(f, plant, rng, starts, 20 * starts, steps, retarget, [&](int episode, int k, const Eigen::VectorXd& target, Nominal& nom) {
    if (level == FilterLevel::kVelocity) nom.joint_command = 3.0 * (target - plant.q);  // aggressive, saturating
    else adversary.command(plant.q, plant.qd, target, nom.joint_command);
    EXPECT_EQ(f.step(plant.q, plant.qd, nom, cmd), StepStatus::kOk) << "episode " << episode << " step " << k;
    const auto& d = f.diagnostics();
    for (int c = 0; c < kNumBarrierCategories; ++c) min_h[c] = std::min(min_h[c], d.h_min[static_cast<std::size_t>(c)]);
    modified_steps += d.outcome == FilterOutcome::kModified;
    slack_steps += d.outcome == FilterOutcome::kSlack;
    fallback_steps += d.outcome == FilterOutcome::kFallback;
    EXPECT_TRUE(cmd.allFinite());
    for (int j = 0; j < f.dof(); ++j) {
      const auto& lim = cell().robots[static_cast<std::size_t>(j / 6)].model.link(j % 6).limits;
      if (level == FilterLevel::kTorque) max_tau_ratio = std::max(max_tau_ratio, std::abs(cmd[j]) / lim.torque_max);
      max_qd_ratio = std::max(max_qd_ratio, std::abs(plant.qd[j]) / lim.velocity_max);
    }
    plant.step(cmd);
    return !::testing::Test::HasFailure();  // stop at the first failing step, as the assertions did
  });
  std::printf("[%s] %d episodes × %d steps: min h lim %.2e self %.2e env %.2e; modified %d, slack %d, fallback %d steps; "
              "max |τ|/τmax %.3f, max |q̇|/q̇max %.3f\n",
              level == FilterLevel::kTorque ? "torque" : "velocity", episodes, steps, min_h[0], min_h[1], min_h[2], modified_steps,
              slack_steps, fallback_steps, max_tau_ratio, max_qd_ratio);
  ASSERT_EQ(episodes, starts);
  EXPECT_GT(modified_steps, steps);  // the adversary really pushed against the barriers
  EXPECT_GE(min_h[1], -1e-6);
  EXPECT_GE(min_h[2], -1e-6);
  EXPECT_GE(min_h[0], -1e-6);
  EXPECT_LE(max_tau_ratio, 1.0 + 1e-9);
  EXPECT_LE(max_qd_ratio, 1.0 + 1e-6);
}

// The declared model error's margin: for plants drawn inside the declaration (masses ×0.8–1.2, a
// payload of 0–1.5 kg at each TCP, viscous friction 0–2 N·m·s/rad), every torque row's ḧ on the
// plant, G q̈', stays above what the row enforces on the model, i.e. G (q̈' − q̈) ≥ −margin with
// margin = b_declared − b_exact and G = A M the row's coefficients on q̈. The plant's q̈' is the
// forward dynamics of the perturbed model under the same torque, minus the friction.
TEST(TorqueFilter, TheModelErrorMarginCoversThePlantsAccelerationError) {
  std::mt19937 rng(4242);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  FilterSettings exact = exact_row_settings();
  FilterSettings declared = exact;
  declared.model_mass_error = 0.2;
  declared.model_payload_kg = 1.5;
  declared.model_viscous_friction = 2.0;
  declared.model_observer_time_s = 0.0;  // the whole declared bound as the margin
  const Environment env = semsafe::testing::cell_environment();
  int checked = 0;
  double worst_ratio = 0.0, tightest = 0.0;  // max of −G e / margin (must stay ≤ 1), and of |G e| / margin
  for (int trial = 0; trial < 40; ++trial) {
    CellFilter f0(cell(), FilterLevel::kTorque, exact, env), f1(cell(), FilterLevel::kTorque, declared, env);
    Eigen::VectorXd q, qd, tau, cmd(f0.dof());
    random_state(f0, rng, q, qd, tau);
    // the first step's command Γ is the second step's "previous command": the margin is computed
    // for the model's acceleration under Γ, which the plant is then driven with
    Nominal nom;
    nom.source = Nominal::Source::kJointCommand;
    nom.joint_command = tau;
    for (int a = 0; a < 2; ++a) {
      const Model& m = cell().robots[static_cast<std::size_t>(a)].model;
      Data d(m);
      nom.joint_command.segment(6 * a, 6) += nonlinear_effects(m, d, q.segment(6 * a, 6), qd.segment(6 * a, 6));
    }
    ASSERT_EQ(f1.step(q, qd, nom, cmd), StepStatus::kOk);
    const Eigen::VectorXd gamma = cmd;
    ASSERT_EQ(f1.step(q, qd, nom, cmd), StepStatus::kOk);
    ASSERT_EQ(f0.step(q, qd, nom, cmd), StepStatus::kOk);
    const RowSet& R0 = f0.rows();
    const RowSet& R1 = f1.rows();
    ASSERT_EQ(R0.size, R1.size);
    Eigen::VectorXd e(f0.dof());
    Eigen::MatrixXd M = Eigen::MatrixXd::Zero(f0.dof(), f0.dof());
    for (int a = 0; a < 2; ++a) {
      const Model& m = cell().robots[static_cast<std::size_t>(a)].model;
      std::vector<double> scale(m.description().links.size());
      for (double& x : scale) x = 1.0 + 0.2 * u(rng);
      const Model plant = sim::mismatched_model(m, scale, 0.75 * (u(rng) + 1.0));
      const double viscous = u(rng) + 1.0;
      Data dm(m), dp(plant);
      const auto qa = q.segment(6 * a, 6), qda = qd.segment(6 * a, 6);
      const Eigen::VectorXd g = gamma.segment(6 * a, 6);
      const Eigen::VectorXd qdd_model = forward_dynamics(m, dm, qa, qda, g);
      const Eigen::VectorXd qdd_plant = forward_dynamics(plant, dp, qa, qda, g - viscous * qda);
      e.segment(6 * a, 6) = qdd_plant - qdd_model;
      M.block(6 * a, 6 * a, 6, 6) = crba(m, dm, qa);
    }
    for (int r = 0; r < R0.size; ++r) {
      if (R0.b[r] == -std::numeric_limits<double>::infinity()) continue;
      const std::string& name = f0.row_name(r);
      ASSERT_EQ(name, f1.row_name(r));
      ASSERT_LT((R0.A.row(r) - R1.A.row(r)).cwiseAbs().maxCoeff(), 1e-12) << name;  // the margin moves b only
      const double margin = R1.b[r] - R0.b[r];
      ASSERT_GE(margin, 0.0) << name;
      // q̈ coefficients: the joint-velocity rows are A = ±M⁻¹ rows as well
      const double Ge = (R0.A.row(r) * M).dot(e);
      if (margin <= 0.0) {
        EXPECT_EQ(Ge, 0.0) << name;
        continue;
      }
      EXPECT_GE(Ge, -margin * (1.0 + 1e-9)) << name << " trial " << trial;
      worst_ratio = std::max(worst_ratio, -Ge / margin);
      tightest = std::max(tightest, std::abs(Ge) / margin);
      ++checked;
    }
  }
  EXPECT_GT(checked, 1000);
  EXPECT_LE(worst_ratio, 1.0);
  EXPECT_GT(tightest, 0.2);  // the margin is not vacuous: some plant uses a fifth of it or more
  std::printf("rows checked %d, worst use of the margin %.3f, largest |G e| / margin %.3f\n", checked, worst_ratio, tightest);
}

// The disturbance observer against the plant's own dynamics: a 1.5 kg payload the model does not
// know at each TCP, a model gravity-compensation nominal, the plant integrated from the perturbed
// model. After 0.1 s (ten observer time constants) the estimate matches the torque the model does
// not explain, Γ − n(q, q̇) − M q̈' with q̈' the plant's forward dynamics, within 10 % of its size,
// and stays within the declared bound.
TEST(TorqueFilter, TheDisturbanceObserverFindsAnUnmodelledPayload) {
  FilterSettings s;
  s.model_payload_kg = 2.0;
  s.model_observer_time_s = 0.01;
  s.model_observer_residual = 0.0;
  CellFilter f(cell(), FilterLevel::kTorque, s, semsafe::testing::cell_environment());
  std::vector<Model> plant;
  for (int a = 0; a < 2; ++a) {
    const Model& m = cell().robots[static_cast<std::size_t>(a)].model;
    plant.push_back(sim::mismatched_model(m, {}, 1.5));
  }
  Eigen::VectorXd q = home(f), qd = Eigen::VectorXd::Zero(f.dof()), cmd(f.dof()), est(f.dof()), truth(f.dof());
  Nominal nom;
  nom.source = Nominal::Source::kJointCommand;
  nom.joint_command = Eigen::VectorXd::Zero(f.dof());
  const double dt = s.period_s;
  for (int k = 0; k < 50; ++k) {
    for (int a = 0; a < 2; ++a) {
      Data d(cell().robots[static_cast<std::size_t>(a)].model);
      nom.joint_command.segment(6 * a, 6) = nonlinear_effects(cell().robots[static_cast<std::size_t>(a)].model, d, q.segment(6 * a, 6), qd.segment(6 * a, 6));
    }
    ASSERT_EQ(f.step(q, qd, nom, cmd), StepStatus::kOk);
    for (int a = 0; a < 2; ++a) {  // the plant: semi-implicit Euler on the perturbed model
      Data dp(plant[static_cast<std::size_t>(a)]);
      const Eigen::VectorXd qdd = forward_dynamics(plant[static_cast<std::size_t>(a)], dp, q.segment(6 * a, 6), qd.segment(6 * a, 6), cmd.segment(6 * a, 6));
      qd.segment(6 * a, 6) += dt * qdd;
      q.segment(6 * a, 6) += dt * qd.segment(6 * a, 6);
    }
  }
  f.disturbance_estimate(est);
  for (int a = 0; a < 2; ++a) {  // what the model does not explain at the last step's state and command
    const Model& m = cell().robots[static_cast<std::size_t>(a)].model;
    Data dm(m), dp(plant[static_cast<std::size_t>(a)]);
    const auto qa = q.segment(6 * a, 6), qda = qd.segment(6 * a, 6);
    const Eigen::VectorXd qdd = forward_dynamics(plant[static_cast<std::size_t>(a)], dp, qa, qda, cmd.segment(6 * a, 6));
    const Eigen::MatrixXd M = crba(m, dm, qa);
    truth.segment(6 * a, 6) = cmd.segment(6 * a, 6) - nonlinear_effects(m, dm, qa, qda) - M * qdd;
  }
  EXPECT_GT(truth.cwiseAbs().maxCoeff(), 5.0);  // a 1.5 kg payload on a UR arm: several N·m at the shoulder
  EXPECT_LT((est - truth).cwiseAbs().maxCoeff(), 0.1 * truth.cwiseAbs().maxCoeff()) << "estimate\n" << est.transpose() << "\ntruth\n" << truth.transpose();
  // without an observer the estimate is zero
  FilterSettings s0 = s;
  s0.model_observer_time_s = 0.0;
  CellFilter g(cell(), FilterLevel::kTorque, s0, semsafe::testing::cell_environment());
  ASSERT_EQ(g.step(q, qd, nom, cmd), StepStatus::kOk);
  ASSERT_EQ(g.step(q, qd, nom, cmd), StepStatus::kOk);
  g.disturbance_estimate(est);
  EXPECT_EQ(est.cwiseAbs().maxCoeff(), 0.0);
}

// The braking fallback (a QP that fails or runs out of its budget) at the torque level: Γ = nle −
// α M q̇ / T with α as large as the torque limits allow, so that every joint slows in proportion.
// The former law clamped M(−q̇/T) + nle joint by joint, a different direction in joint space:
// through the inertia coupling it sped joints up — with this test's budget the plant ran a UR10e
// base joint 1.60 rad/s past its speed limit (5.39 with a budget of 25). The adversarial nominal
// of the forward-invariance test with a QP work budget of 30 active-set changes, so that thousands
// of constrained steps brake; judged on the plant (the simulator's joint speeds and positions).
TEST(TorqueFilter, TheBrakingFallbackSlowsEveryJointWithinItsLimits) {
  FilterSettings s;
  s.qp_work_budget = 30;
  CellFilter f(cell(), FilterLevel::kTorque, s, semsafe::testing::cell_environment());
  semsafe::testing::Plant plant(cell(), FilterLevel::kTorque, s.period_s);
  std::mt19937 rng(21);
#if defined(SEMSAFE_SANITIZER_BUILD)
  const int starts = 4, steps = 2000;  // whole episodes: the re-targeting at 1000 steps is what exhausts the budget
#else
  const int starts = 40, steps = 2000;
#endif
  Eigen::VectorXd cmd(f.dof());
  int fallback = 0;
  double over_position = 0.0, over_speed = 0.0, min_h[4] = {1e9, 1e9, 1e9, 1e9};
  TorqueAdversary adversary;
  const int episodes = adversarial_episodes(f, plant, rng, starts, 20 * starts, steps, 1000, [&](int, int, const Eigen::VectorXd& target, Nominal& nom) {
    adversary.command(plant.q, plant.qd, target, nom.joint_command);
    EXPECT_EQ(f.step(plant.q, plant.qd, nom, cmd), StepStatus::kOk);
    const auto& d = f.diagnostics();
    fallback += d.outcome == FilterOutcome::kFallback;
    for (int c = 0; c < 4; ++c) min_h[c] = std::min(min_h[c], d.h_min[static_cast<std::size_t>(c)]);
    plant.step(cmd);
    for (int j = 0; j < f.dof(); ++j) {
      const auto& lim = cell().robots[static_cast<std::size_t>(j / 6)].model.link(j % 6).limits;
      EXPECT_LE(std::abs(cmd[j]), lim.torque_max * (1.0 + 1e-12));
      over_position = std::max({over_position, plant.q[j] - lim.position_max, lim.position_min - plant.q[j]});
      over_speed = std::max(over_speed, std::abs(plant.qd[j]) - lim.velocity_max);
    }
    return !::testing::Test::HasFailure();
  });
  std::printf("[braking fallback] %d episodes × %d steps, %d braked by the fallback: plant speed over its limit by %.2e rad/s, position by %.2e rad; "
              "min h lim %.2e self %.2e env %.2e\n",
              episodes, steps, fallback, over_speed, over_position, min_h[0], min_h[1], min_h[2]);
  ASSERT_EQ(episodes, starts);
  EXPECT_GT(fallback, starts * steps / 100);  // the fallback really ran, often (≥ 1 % of the steps; 10 % measured)
  EXPECT_LE(over_speed, 1e-6);
  EXPECT_LE(over_position, 1e-6);
  EXPECT_GE(min_h[0], -1e-6);
  EXPECT_GE(min_h[1], -1e-6);
  EXPECT_GE(min_h[2], -1e-6);
}

// When the hard QP is infeasible the barrier rows go soft (eq 19) — but never the C_lim rows
// (joint position HOCBF, joint velocity, task force): softened, a lasting conflict let the slack
// grow step after step (joints 0.28 rad past their limits, 1.09× their speed limit). Torque
// level, the adversarial nominal re-targeted every 2 s, exact distances (far field off), until
// 5 slack steps: each slack command meets every C_lim row, and the episode keeps the joints in
// their limits.
TEST(TorqueFilter, SlackRetryKeepsTheJointLimitRowsHard) {
  FilterSettings s;
  s.far_field_distance_m = 0.0;
  // the former C_self/C_env gains γ₁ = γ₂ = 10, which the torque limits cannot always realise: the
  // soft retry runs within a few episodes (with the defaults, γ₁ = 4, γ₂ = 20, it took 106)
  for (const auto c : {BarrierCategory::kSelf, BarrierCategory::kEnvironment}) s.class_k[static_cast<std::size_t>(c)] = ClassK{5.0, 10.0, 10.0};
  CellFilter f(cell(), FilterLevel::kTorque, s, semsafe::testing::cell_environment());
  semsafe::testing::Plant plant(cell(), FilterLevel::kTorque, s.period_s);
  // Seed 14 meets its first infeasible hard QP 270 steps into the second episode (seed 21, the
  // forward-invariance seed, needs 18 episodes: 10 s here, minutes under the sanitizers); with the
  // C_lim rows softened this seed fails with a C_lim row residual of −0.19.
  std::mt19937 rng(14);
  Eigen::VectorXd cmd(f.dof());
  TorqueAdversary adversary;
  int slack_steps = 0;
  double worst_lim_row = 0.0, min_pos_margin = 1e9, max_qd_ratio = 0.0, max_tau_ratio = 0.0;
  const int episodes = adversarial_episodes(f, plant, rng, 400, 400, 5000, 1000, [&](int, int, const Eigen::VectorXd& target, Nominal& nom) {
    adversary.command(plant.q, plant.qd, target, nom.joint_command);
    EXPECT_EQ(f.step(plant.q, plant.qd, nom, cmd), StepStatus::kOk);
    if (f.diagnostics().outcome == FilterOutcome::kSlack) {
      ++slack_steps;
      const RowSet& rs = f.rows();
      for (int r = 0; r < rs.size; ++r) {
        if (rs.category[static_cast<std::size_t>(r)] != BarrierCategory::kLimit) continue;
        const double scale = 1.0 + std::abs(rs.b[r]);
        worst_lim_row = std::min(worst_lim_row, (rs.A.row(r).dot(cmd) - rs.b[r]) / scale);
      }
      for (int j = 0; j < f.dof(); ++j)
        max_tau_ratio = std::max(max_tau_ratio, std::abs(cmd[j]) / cell().robots[static_cast<std::size_t>(j / 6)].model.link(j % 6).limits.torque_max);
    }
    for (int j = 0; j < f.dof(); ++j) {
      const auto& lim = cell().robots[static_cast<std::size_t>(j / 6)].model.link(j % 6).limits;
      min_pos_margin = std::min({min_pos_margin, plant.q[j] - lim.position_min, lim.position_max - plant.q[j]});
      max_qd_ratio = std::max(max_qd_ratio, std::abs(plant.qd[j]) / lim.velocity_max);
    }
    plant.step(cmd);
    return slack_steps < 5 && !::testing::Test::HasFailure();
  });
  std::printf("[torque slack] %d slack steps in %d episodes: worst C_lim row residual %.2e (relative), min joint margin %.2e rad, "
              "max |q̇|/q̇max %.4f, slack steps' max |τ|/τmax %.4f\n", slack_steps, episodes, worst_lim_row, min_pos_margin, max_qd_ratio, max_tau_ratio);
  ASSERT_EQ(slack_steps, 5) << "no infeasible hard QP met: the test would be vacuous";
  EXPECT_GE(worst_lim_row, -1e-9);
  EXPECT_GE(min_pos_margin, 0.0);
  EXPECT_LE(max_qd_ratio, 1.0 + 1e-6);
  EXPECT_LE(max_tau_ratio, 1.0 + 1e-9);
}

TEST_P(BothLevels, TaskConvergesForBothArms) {
  const FilterLevel level = GetParam();
  FilterSettings s;
  CellFilter f(cell(), level, s, semsafe::testing::cell_environment());
  semsafe::testing::Plant plant(cell(), level, s.period_s);
  plant.q = home(f);
  plant.qd = Eigen::VectorXd::Zero(f.dof());
  // targets: 10 cm moves of each TCP from its home position, keeping the orientation
  Eigen::VectorXd cmd(f.dof());
  std::vector<Iso3> start;
  for (int a = 0; a < 2; ++a) {
    Data d(cell().robots[static_cast<std::size_t>(a)].model);
    const Model& m = cell().robots[static_cast<std::size_t>(a)].model;
    forward_kinematics(m, d, plant.q.segment(6 * a, 6));
    start.push_back(d.frame[static_cast<std::size_t>(m.require_frame("tcp"))]);
  }
  Nominal nom;
  nom.targets.resize(2);
  nom.targets[0] = {true, start[0].translation() + Vec3(0.1, 0.05, 0.05), start[0].linear(), Vec3::Zero(), Vec3::Zero()};
  nom.targets[1] = {true, start[1].translation() + Vec3(-0.05, -0.1, 0.05), start[1].linear(), Vec3::Zero(), Vec3::Zero()};
  for (int k = 0; k < 2500; ++k) {  // 5 s
    ASSERT_EQ(f.step(plant.q, plant.qd, nom, cmd), StepStatus::kOk);
    plant.step(cmd);
  }
  for (int a = 0; a < 2; ++a) {
    const Model& m = cell().robots[static_cast<std::size_t>(a)].model;
    Data d(m);
    forward_kinematics(m, d, plant.q.segment(6 * a, 6));
    const Iso3& T = d.frame[static_cast<std::size_t>(m.require_frame("tcp"))];
    const double err = (T.translation() - nom.targets[static_cast<std::size_t>(a)].position).norm();
    const double rot = Eigen::AngleAxisd(T.linear() * nom.targets[static_cast<std::size_t>(a)].rotation.transpose()).angle();
    std::printf("[%s] arm %d: position error %.2e m, orientation error %.2e rad\n", level == FilterLevel::kTorque ? "torque" : "velocity", a, err, rot);
    EXPECT_LT(err, 1e-3);
    EXPECT_LT(rot, 1e-2);
  }
}

INSTANTIATE_TEST_SUITE_P(Levels, BothLevels, ::testing::Values(FilterLevel::kVelocity, FilterLevel::kTorque),
                         [](const auto& info) { return info.param == FilterLevel::kTorque ? std::string("torque") : std::string("velocity"); });

}  // namespace

namespace {

// Every barrier row against finite differences of its own h along a trajectory: with the class-K
// gains set to zero, a velocity-level row reads a·q̇ − b = ḣ and a torque-level row a·Γ − b = ḧ
// (for the joint-velocity rows, whose relative degree is one, ḣ).
// An obstacle's end rows hold the separating plane of the capsule's witness pair over the step
// (h = n·(end − x_P) − r): their h is not a function of q alone, so finite differences of h do not
// apply; ObstacleEndRowsBoundTheCapsuleAndItsRate checks what they are for.
bool obstacle_end_row(const std::string& name) {
  return name.rfind("C_env ", 0) == 0 && name.rfind("C_env table", 0) != 0 && name.find(" (end ") != std::string::npos;
}
bool not_obstacle_end_row(const std::string& name) { return !obstacle_end_row(name); }

TEST(BarrierRows, MatchFiniteDifferencesOfH) {
  using namespace semsafe;
  for (FilterLevel level : {FilterLevel::kVelocity, FilterLevel::kTorque}) {
    CellFilter f(cell(), level, exact_row_settings(), semsafe::testing::cell_environment());
    CellFilter g(cell(), level, exact_row_settings(), semsafe::testing::cell_environment());
    std::mt19937 rng(4);
    RowCheck check;
    Eigen::VectorXd q, qd, tau;
    for (int trial = 0; trial < 40; ++trial) {
      random_state(f, rng, q, qd, tau);
      check_rows_fd(f, g, q, qd, tau, not_obstacle_end_row, check);
    }
    std::printf("[%s] %d rows checked: worst relative |row − FD| %.2e (%s)\n", level == FilterLevel::kTorque ? "torque" : "velocity",
                check.checked, check.worst, check.worst_name.c_str());
    EXPECT_LT(check.worst, level == FilterLevel::kTorque ? 1e-3 : 1e-6);
  }
}

// Torque level: a row whose second barrier h₂ = ḣ + γ₁h is negative (the state approaches faster
// than γ₁h: after a jump of the scene, a new rule, a fault) demands ḣ₂ ≥ −recovery_gain·γ₂·h₂, an
// extended class-K function steeper below zero; rows with h₂ ≥ 0 are untouched. Two filters that
// differ only in recovery_gain (1 and 10), row by row over fast random states, against h₂ from
// finite differences of each row's own h: b₁₀ − b₁ = −9 γ₂ min(h₂, 0).
TEST(TorqueFilter, RowsBelowTheirSecondBarrierRecoverAtTheSteeperGain) {
  using namespace semsafe;
  FilterSettings s1;
  s1.geometric_robustness_m = 0.0;  // the rows' h is then the h of their barrier
  s1.recovery_gain = 1.0;
  s1.sampled_data_correction = false;  // its q̈ correction depends on each filter's previous command
  FilterSettings s10 = s1;
  s10.recovery_gain = 10.0;
  const Environment env = semsafe::testing::cell_environment();
  CellFilter f1(cell(), FilterLevel::kTorque, s1, env), f10(cell(), FilterLevel::kTorque, s10, env),
      g(cell(), FilterLevel::kTorque, s1, env);
  std::mt19937 rng(12);
  Eigen::VectorXd q, qd, tau, cmd(f1.dof());
  Nominal nom;
  int below = 0, above = 0;
  double worst = 0.0;
  const double dt = 1e-6;
  for (int trial = 0; trial < 60; ++trial) {
    random_state(f1, rng, q, qd, tau);
    qd *= 4.0;  // up to 2 rad/s: some rows approach faster than γ₁h
    ASSERT_EQ(f1.step(q, qd, nom, cmd), StepStatus::kOk);
    ASSERT_EQ(f10.step(q, qd, nom, cmd), StepStatus::kOk);
    ASSERT_EQ(g.step(q + dt * qd, qd, nom, cmd), StepStatus::kOk);
    const Eigen::VectorXd hp = g.rows().h.head(g.rows().size);
    ASSERT_EQ(g.step(q - dt * qd, qd, nom, cmd), StepStatus::kOk);
    const Eigen::VectorXd hm = g.rows().h.head(g.rows().size);
    const RowSet &R1 = f1.rows(), &R10 = f10.rows();
    ASSERT_EQ(R1.size, R10.size);
    ASSERT_EQ(R1.size, static_cast<int>(hp.size()));
    for (int r = 0; r < R1.size; ++r) {
      const BarrierCategory c = R1.category[static_cast<std::size_t>(r)];
      if (c != BarrierCategory::kSelf && c != BarrierCategory::kEnvironment) continue;
      if (R1.b[r] == -std::numeric_limits<double>::infinity()) continue;  // disabled far-field end row
      if (std::abs(hp[r] - hm[r]) > 1e-3) continue;                       // a witness feature switched
      ASSERT_EQ((R1.A.row(r) - R10.A.row(r)).cwiseAbs().maxCoeff(), 0.0) << f1.row_name(r);
      const ClassK& k = s1.class_k[static_cast<std::size_t>(c)];
      const double hdot = (hp[r] - hm[r]) / (2 * dt), h2 = hdot + k.gamma1 * R1.h[r];
      if (std::abs(h2) < 1e-5) continue;  // at the kink: FD cannot tell the side
      const double expect = -9.0 * k.gamma2 * std::min(h2, 0.0);
      const double err = std::abs(R10.b[r] - R1.b[r] - expect) / std::max(1.0, std::abs(expect));
      worst = std::max(worst, err);
      ++(h2 < 0.0 ? below : above);
    }
  }
  std::printf("recovery gain: %d rows with h2 < 0, %d with h2 >= 0; worst relative |Δb − (−9 γ2 min(h2, 0))| %.2e\n", below, above, worst);
  EXPECT_GT(below, 20);
  EXPECT_GT(above, 100);
  EXPECT_LT(worst, 1e-5);
}

// Far field: rows whose bounding spheres are far apart use the spheres' distance. Against the
// same filter with exact queries everywhere (far_field_distance_m = 0), row by row over random
// states: a far-field row's h is a lower bound of the exact h (never optimistic), a near row is
// identical, and the far-field rows exist (the shortcut is taken) only beyond the cut-off.
TEST(BarrierRows, FarFieldRowsBoundTheExactDistanceFromBelow) {
  using namespace semsafe;
  for (FilterLevel level : {FilterLevel::kVelocity, FilterLevel::kTorque}) {
    FilterSettings exact;
    exact.far_field_distance_m = 0.0;
    FilterSettings far;
    ASSERT_GT(far.far_field_distance_m, 0.0);
    CellFilter fe(cell(), level, exact, semsafe::testing::cell_environment());
    CellFilter ff(cell(), level, far, semsafe::testing::cell_environment());
    std::mt19937 rng(11);
    Eigen::VectorXd q, qd, tau, cmd(fe.dof());
    Nominal nom;
    int far_rows = 0, near_rows = 0;
    double worst_near = 0.0, min_far_exact_h = std::numeric_limits<double>::infinity();
    for (int trial = 0; trial < 200; ++trial) {
      random_state(fe, rng, q, qd, tau);
      ASSERT_EQ(fe.step(q, qd, nom, cmd), StepStatus::kOk);
      ASSERT_EQ(ff.step(q, qd, nom, cmd), StepStatus::kOk);
      const RowSet &Re = fe.rows(), &Rf = ff.rows();
      ASSERT_EQ(Re.size, Rf.size);
      for (int r = 0; r < Re.size; ++r) {
        ASSERT_EQ(fe.row_name(r), ff.row_name(r));
        const double he = Re.h[r], hf = Rf.h[r];
        EXPECT_LE(hf, he + 1e-12) << fe.row_name(r);
        if (hf == he) {
          ++near_rows;
          worst_near = std::max(worst_near, (Re.A.row(r) - Rf.A.row(r)).cwiseAbs().maxCoeff());
        } else {
          ++far_rows;
          min_far_exact_h = std::min(min_far_exact_h, he);
        }
      }
    }
    std::printf("[%s] far-field rows %d, exact rows %d; smallest exact h among far-field rows %.3f m\n",
                level == FilterLevel::kTorque ? "torque" : "velocity", far_rows, near_rows, min_far_exact_h);
    EXPECT_GT(far_rows, 1000);                     // the shortcut is taken
    EXPECT_GT(near_rows, 1000);
    EXPECT_EQ(worst_near, 0.0);                    // near rows: identical rows
    EXPECT_GT(min_far_exact_h, far.far_field_distance_m);  // only far pairs take the shortcut
  }
  // The far-field rows are exact rows of their own barrier h_ff: velocity-level rows against
  // finite differences of h along the trajectory (torque-level far rows omit the non-negative
  // normal-turning term of ḧ, a conservative approximation checked by the invariance tests).
  FilterSettings fd = exact_row_settings();
  fd.exact_drift_distance_m = FilterSettings{}.exact_drift_distance_m;  // far field on
  CellFilter f(cell(), FilterLevel::kVelocity, fd, semsafe::testing::cell_environment());
  CellFilter g(cell(), FilterLevel::kVelocity, fd, semsafe::testing::cell_environment());
  std::mt19937 rng(5);
  RowCheck check;
  Eigen::VectorXd q, qd, tau;
  for (int trial = 0; trial < 40; ++trial) {
    random_state(f, rng, q, qd, tau);
    check_rows_fd(f, g, q, qd, tau, not_obstacle_end_row, check);
  }
  std::printf("[velocity, far field] %d rows checked, %d disabled end-sphere rows: worst relative |row − FD| %.2e (%s)\n", check.checked,
              check.disabled, check.worst, check.worst_name.c_str());
  EXPECT_LT(check.worst, 1e-6);
  EXPECT_GT(check.disabled, 0);
}

// Rows r (a pair's distance) and r + 1, r + 2 (the capsule's end rows against the witness pair's
// separating plane), velocity level: how far the smaller end value is from the distance, and how
// far the pair's rate a·q̇ − b lies outside the ends' rates.
struct EndRowCheck {
  int pairs = 0, interior = 0;
  double worst_min = 0.0, worst_rate = 0.0;
  void add(const RowSet& R, const Eigen::VectorXd& qd, int r) {
    ++pairs;
    const double ha = R.h[r + 1], hb = R.h[r + 2];
    worst_min = std::max(worst_min, std::abs(std::min(ha, hb) - R.h[r]));
    const double rate = R.A.row(r).dot(qd) - R.b[r], ra = R.A.row(r + 1).dot(qd) - R.b[r + 1], rb = R.A.row(r + 2).dot(qd) - R.b[r + 2];
    worst_rate = std::max(worst_rate, std::max(std::min(ra, rb) - rate, rate - std::max(ra, rb)));
    interior += std::abs(ha - hb) < 1e-9 * (1.0 + std::abs(ha));
  }
};

// The end rows of a capsule against an obstacle: the smaller of the two ends' values is the
// capsule's distance (the main row's h, itself checked against finite differences above) and the
// larger is not below it; the capsule's rate ḣ (velocity level, the main row's a·q̇ − b) lies
// between the two ends' rates, as the rate of any point of a rigid segment does — so the end
// rows bound it even where the witness jumps along the capsule.
TEST(BarrierRows, ObstacleEndRowsBoundTheCapsuleAndItsRate) {
  using namespace semsafe;
  FilterSettings s = exact_row_settings();
  s.far_field_distance_m = 0.0;  // exact rows everywhere
  CellFilter f(cell(), FilterLevel::kVelocity, s, semsafe::testing::cell_environment());
  std::mt19937 rng(17);
  Eigen::VectorXd q, qd, tau, cmd(f.dof());
  Nominal nom;
  EndRowCheck c;
  for (int trial = 0; trial < 200; ++trial) {
    random_state(f, rng, q, qd, tau);
    ASSERT_EQ(f.step(q, qd, nom, cmd), StepStatus::kOk);
    const RowSet& R = f.rows();
    for (int r = 0; r + 2 < R.size; ++r) {
      const std::string& name = f.row_name(r);
      if (name.rfind("C_env ", 0) != 0 || obstacle_end_row(name) || f.row_name(r + 1) != name + " (end a)" || f.row_name(r + 2) != name + " (end b)")
        continue;
      if (R.h[r] <= 0.0 || R.b[r] == -std::numeric_limits<double>::infinity()) continue;
      c.add(R, qd, r);
      EXPECT_GE(std::max(R.h[r + 1], R.h[r + 2]), R.h[r] - 1e-12) << name;
    }
  }
  const int pairs = c.pairs, interior = c.interior;
  const double worst_min = c.worst_min, worst_rate = c.worst_rate;
  std::printf("%d capsule–obstacle pairs (%d with the witness inside the capsule): |min(end rows) − h| ≤ %.2e m, rate outside the ends' "
              "rates by ≤ %.2e m/s\n", pairs, interior, worst_min, worst_rate);
  EXPECT_GT(pairs, 500);
  EXPECT_LT(worst_min, 1e-9);
  EXPECT_LT(worst_rate, 1e-9);
}

}  // namespace

namespace {

double yoshikawa(const Model& m, const Eigen::VectorXd& q) {  // independent: Eigen's determinant
  Data d(m);
  forward_kinematics(m, d, q);
  const Matrix6Xd J = frame_jacobian(m, d, m.require_frame("tcp"));
  return std::sqrt(std::max(0.0, (J * J.transpose()).determinant()));
}

// The singularity barrier: h = w − w_min with the Yoshikawa measure; the row's gradient against
// central differences of an independent w(q), the torque-level row against finite differences of
// its own h, and a nominal that drives the UR5e's wrist into its singularity (q₅ → 0).
TEST(Manipulability, RowsMatchFiniteDifferencesAndKeepTheWristAwayFromSingularity) {
  using namespace semsafe;
  const Model& ur5e = cell().robots[0].model;
  FilterSettings fs = exact_row_settings();
  fs.manipulability_min = 1e-3;
  CellFilter f(cell(), FilterLevel::kVelocity, fs, semsafe::testing::cell_environment());
  int row = -1;
  Nominal nom;
  Eigen::VectorXd cmd(f.dof());
  std::mt19937 rng(21);
  double worst_grad = 0.0, worst_h = 0.0;
  Eigen::VectorXd q, qd, tau;
  for (int trial = 0; trial < 50; ++trial) {
    random_state(f, rng, q, qd, tau);
    ASSERT_EQ(f.step(q, qd, nom, cmd), StepStatus::kOk);
    for (int r = 0; r < f.rows().size && row < 0; ++r)
      if (f.row_name(r) == "C_lim ur5e manipulability") row = r;
    ASSERT_GE(row, 0);
    const Eigen::VectorXd qa = q.head(6);
    worst_h = std::max(worst_h, std::abs(f.rows().h[row] - (yoshikawa(ur5e, qa) - fs.manipulability_min)));
    for (int k = 0; k < 6; ++k) {
      Eigen::VectorXd qp = qa, qm = qa;
      qp[k] += 1e-6;
      qm[k] -= 1e-6;
      const double fd = (yoshikawa(ur5e, qp) - yoshikawa(ur5e, qm)) / 2e-6;
      worst_grad = std::max(worst_grad, std::abs(f.rows().A(row, k) - fd) / std::max(1.0, std::abs(fd)));
    }
    EXPECT_EQ(f.rows().A.row(row).tail(6).cwiseAbs().maxCoeff(), 0.0);  // only the UR5e's joints
  }
  std::printf("manipulability: worst |h − (w − w_min)| %.2e, worst relative |∂w/∂q − FD| %.2e\n", worst_h, worst_grad);
  EXPECT_LT(worst_h, 1e-12);
  EXPECT_LT(worst_grad, 1e-6);
  {  // torque level: the HOCBF row (with the drift term) against finite differences of its h
    FilterSettings ts = exact_row_settings();
    ts.manipulability_min = 1e-3;
    CellFilter ft(cell(), FilterLevel::kTorque, ts, semsafe::testing::cell_environment());
    CellFilter gt(cell(), FilterLevel::kTorque, ts, semsafe::testing::cell_environment());
    RowCheck check;
    for (int trial = 0; trial < 30; ++trial) {
      random_state(ft, rng, q, qd, tau);
      check_rows_fd(ft, gt, q, qd, tau, [](const std::string& n) { return n.find("manipulability") != std::string::npos; }, check);
    }
    std::printf("manipulability [torque]: %d rows checked, worst relative |row − FD| %.2e\n", check.checked, check.worst);
    EXPECT_GE(check.checked, 50);
    EXPECT_LT(check.worst, 1e-3);
  }
  // Closed loop, both levels: the nominal turns wrist 2 of the UR5e towards q₅ = 0.
  const Eigen::VectorXd q0 = home(f);
  const double w0 = yoshikawa(ur5e, q0.head(6));
  for (FilterLevel level : {FilterLevel::kVelocity, FilterLevel::kTorque}) {
    for (bool barrier : {false, true}) {
      FilterSettings s;
      s.manipulability_min = barrier ? 0.5 * w0 : 0.0;
      CellFilter g(cell(), level, s, semsafe::testing::cell_environment());
      semsafe::testing::Plant plant(cell(), level, s.period_s);
      plant.q = q0;
      plant.qd = Eigen::VectorXd::Zero(g.dof());
      Nominal jn;
      jn.source = Nominal::Source::kJointCommand;
      double w_min_seen = w0;
      for (int k = 0; k < 2000; ++k) {  // 4 s
        if (level == FilterLevel::kVelocity) {
          jn.joint_command = Eigen::VectorXd::Zero(g.dof());
          jn.joint_command[4] = 1.0;  // q₅ from −1.6 rad towards 0 and beyond
        } else {
          jn.joint_command.resize(g.dof());
          for (int a = 0; a < 2; ++a) {
            const Model& m = cell().robots[static_cast<std::size_t>(a)].model;
            Data d(m);
            jn.joint_command.segment(6 * a, 6) = nonlinear_effects(m, d, plant.q.segment(6 * a, 6), plant.qd.segment(6 * a, 6));
          }
          jn.joint_command[4] += 2.0 * (1.0 - plant.qd[4]);  // drive q̇₅ to 1 rad/s
        }
        ASSERT_EQ(g.step(plant.q, plant.qd, jn, cmd), StepStatus::kOk);
        plant.step(cmd);
        w_min_seen = std::min(w_min_seen, yoshikawa(ur5e, plant.q.head(6)));
      }
      std::printf("[%s] %s: min w %.4f (w at home %.4f, w_min %.4f)\n", level == FilterLevel::kTorque ? "torque" : "velocity",
                  barrier ? "with the barrier" : "no barrier     ", w_min_seen, w0, s.manipulability_min);
      if (barrier) EXPECT_GE(w_min_seen, s.manipulability_min - 1e-6);
      else EXPECT_LT(w_min_seen, 0.1 * w0);  // the nominal alone passes the singularity
    }
  }
}

}  // namespace

namespace {

// When the QP cannot be solved, the defined fallback brakes: velocity level decelerates every
// joint towards zero within its acceleration limit; torque level commands the braking torque
// M(−q̇/T) + c + g clamped to the torque limits. Always flagged.
TEST(Fallback, BrakesWithinLimitsAndIsReported) {
  using namespace semsafe;
  for (FilterLevel level : {FilterLevel::kVelocity, FilterLevel::kTorque}) {
    FilterSettings s;
    s.qp_max_iterations = 0;  // every QP that needs an iteration fails
    CellFilter f(cell(), level, s, semsafe::testing::cell_environment());
    Eigen::VectorXd q = home(f), qd = Eigen::VectorXd::Constant(f.dof(), 0.5), cmd(f.dof());
    Nominal nom;
    nom.source = Nominal::Source::kJointCommand;
    nom.joint_command = Eigen::VectorXd::Constant(f.dof(), level == FilterLevel::kTorque ? 1000.0 : 3.0);  // far outside the limits
    ASSERT_EQ(f.step(q, qd, nom, cmd), StepStatus::kOk);
    EXPECT_EQ(f.diagnostics().outcome, FilterOutcome::kFallback);
    for (int j = 0; j < f.dof(); ++j) {
      const auto& lim = cell().robots[static_cast<std::size_t>(j / 6)].model.link(j % 6).limits;
      if (level == FilterLevel::kVelocity) {
        EXPECT_NEAR(cmd[j], 0.5 - lim.acceleration_max * s.period_s, 1e-12);
      } else {
        EXPECT_LE(std::abs(cmd[j]), lim.torque_max + 1e-12);
      }
    }
    if (level == FilterLevel::kTorque) {
      // the braking torque decelerates every joint (q̈ opposes q̇) — check through forward dynamics
      for (int a = 0; a < 2; ++a) {
        const Model& m = cell().robots[static_cast<std::size_t>(a)].model;
        Data d(m);
        const Eigen::VectorXd qdd = forward_dynamics(m, d, q.segment(6 * a, 6), qd.segment(6 * a, 6), cmd.segment(6 * a, 6));
        EXPECT_LT(qd.segment(6 * a, 6).dot(qdd), 0.0);
      }
    }
  }
}

}  // namespace

namespace {

// Non-smooth distances must not make the filter chatter: the UR5e gripper is pushed down onto the
// laptop while its target sweeps across it, so the witness features on the box switch from the
// top face over an edge to a side face (and between the gripper's capsules). The filtered torque
// changes smoothly: no zig-zag of the command and a bounded command rate.
TEST(Filter, NoChatterWhileWitnessFeaturesSwitch) {
  using namespace semsafe;
  FilterSettings s;
  CellFilter f(cell(), FilterLevel::kTorque, s, semsafe::testing::cell_environment());
  semsafe::testing::Plant plant(cell(), FilterLevel::kTorque, s.period_s);
  plant.q = home(f);
  plant.qd = Eigen::VectorXd::Zero(f.dof());
  Nominal nom;
  nom.targets.resize(2);
  Mat3 down;  // gripper pointing down
  down << 1, 0, 0, 0, -1, 0, 0, 0, -1;
  Eigen::VectorXd cmd(f.dof()), prev(f.dof()), prev2(f.dof());
  int zigzag = 0, active_steps = 0, sem_switches = 0;
  double max_rate = 0.0;  // max |ΔΓ| per step over the UR5e joints, relative to τ_max
  std::string last_witness;
  double min_env = 1e9;
  const int steps = 2000;
  for (int k = 0; k < steps; ++k) {
    const double t = k * s.period_s;
    // the target slides along x across the laptop (x from 0.3 to 0.8 m), 2 cm below its top
    nom.targets[0] = {true, Vec3(0.3 + 0.5 * std::min(1.0, t / 3.0), 0.35, 0.01), down, Vec3::Zero(), Vec3::Zero()};
    ASSERT_EQ(f.step(plant.q, plant.qd, nom, cmd), StepStatus::kOk);
    const auto& d = f.diagnostics();
    min_env = std::min(min_env, d.h_min[2]);
    // track which laptop row is the closest one (the witness feature owner)
    int best = -1;
    for (int r = 0; r < d.rows; ++r)
      if (f.row_name(r).find("laptop") != std::string::npos && (best < 0 || f.rows().h[r] < f.rows().h[best])) best = r;
    if (best >= 0 && f.rows().h[best] < 0.01) {
      ++active_steps;
      if (f.row_name(best) != last_witness) ++sem_switches;
      last_witness = f.row_name(best);
    }
    if (k >= 2) {
      for (int j = 0; j < 6; ++j) {
        const double tmax = cell().robots[0].model.link(j).limits.torque_max;
        const double d1 = (cmd[j] - prev[j]) / tmax, d0 = (prev[j] - prev2[j]) / tmax;
        max_rate = std::max(max_rate, std::abs(d1));
        if (d1 * d0 < 0.0 && std::abs(d1) > 0.02 && std::abs(d0) > 0.02) ++zigzag;
      }
    }
    prev2 = prev;
    prev = cmd;
    plant.step(cmd);
  }
  std::printf("[chatter] %d steps in contact range, %d switches of the closest laptop row, max |ΔΓ|/τmax per step %.4f, "
              "zig-zags %d of %d samples, min h_env %.2e m\n", active_steps, sem_switches, max_rate, zigzag, 6 * steps, min_env);
  EXPECT_GT(active_steps, 200);  // the gripper really rode along the laptop
  EXPECT_GT(sem_switches, 5);    // and the closest feature really switched
  EXPECT_EQ(zigzag, 0);          // chatter would show as sign reversals of ΔΓ
  EXPECT_LT(max_rate, 0.05);
  EXPECT_GE(min_env, -1e-6);
}

}  // namespace

namespace {

// Algorithm 2 line 16: with a task-force bound, the TCP force the filtered torque produces,
// F = J̄ᵀ(Γ − c − g), stays within ±F_max per axis even when the nominal asks for much more.
TEST(Filter, TaskForceBoundHolds) {
  using namespace semsafe;
  FilterSettings s;
  s.task_force_max_N = 20.0;
  CellFilter f(cell(), FilterLevel::kTorque, s, semsafe::testing::cell_environment());
  semsafe::testing::Plant plant(cell(), FilterLevel::kTorque, s.period_s);
  plant.q = home(f);
  plant.qd = Eigen::VectorXd::Zero(f.dof());
  Nominal nom;
  nom.targets.resize(2);
  // a target 30 cm away: the OSC nominal asks for a large task force
  for (int a = 0; a < 2; ++a) {
    const Model& m = cell().robots[static_cast<std::size_t>(a)].model;
    Data d(m);
    forward_kinematics(m, d, plant.q.segment(6 * a, 6));
    const Iso3 T = d.frame[static_cast<std::size_t>(m.require_frame("tcp"))];
    nom.targets[static_cast<std::size_t>(a)] = {true, T.translation() + Vec3(0.0, 0.0, 0.3), T.linear(), Vec3::Zero(), Vec3::Zero()};
  }
  Eigen::VectorXd cmd(f.dof());
  double max_force = 0.0, max_nominal_force = 0.0;
  for (int k = 0; k < 200; ++k) {
    ASSERT_EQ(f.step(plant.q, plant.qd, nom, cmd), StepStatus::kOk);
    for (int a = 0; a < 2; ++a) {
      const Model& m = cell().robots[static_cast<std::size_t>(a)].model;
      Data d(m);
      const auto qa = plant.q.segment(6 * a, 6), qda = plant.qd.segment(6 * a, 6);
      nonlinear_effects(m, d, qa, qda);
      crba(m, d, qa);
      ASSERT_TRUE(cholesky(d));
      forward_kinematics(m, d, qa);
      const Matrix6Xd J = frame_jacobian(m, d, m.require_frame("tcp"));
      osc_terms(d, J);
      const Eigen::VectorXd F = d.Jbar.transpose() * (cmd.segment(6 * a, 6) - d.nle);
      const Eigen::VectorXd Fn = d.Jbar.transpose() * (f.nominal_command().segment(6 * a, 6) - d.nle);
      max_force = std::max(max_force, F.head<3>().cwiseAbs().maxCoeff());
      max_nominal_force = std::max(max_nominal_force, Fn.head<3>().cwiseAbs().maxCoeff());
    }
    plant.step(cmd);
  }
  std::printf("[task force] max |F| %.3f N (bound 20 N), nominal asked up to %.1f N\n", max_force, max_nominal_force);
  EXPECT_GT(max_nominal_force, 40.0);
  EXPECT_LE(max_force, 20.0 + 1e-6);
}

}  // namespace

// --- C_sem: the semantic rules of a scene (paper Table 4, {laptop, electronic devices}) ---------
#include "semsafe/rules.hpp"
#include "semsafe/scene.hpp"

namespace {

struct SemanticFixture {
  semsafe::semantics::SceneBuffer buffer{semsafe::semantics::SceneCapacity{}, 1e9};
  explicit SemanticFixture(const std::string& scene_file = "scenes/table4_electronics.json") {
    using namespace semsafe::semantics;
    const semsafe::Cell& c = cell();
    const Scene scene = load_scene_file(semsafe::testing::model_path(scene_file), SceneLimits::for_cell(c));
    std::vector<SourcedRules> sources{{RuleSource::kBuiltIn, "builtin", builtin_rules(scene)}};
    const MergedRules merged = merge_rules(sources, scene);
    buffer.publish(scene, merged);
  }
};

TEST(SemanticRows, PresentForTheSceneAndMatchFiniteDifferences) {
  using namespace semsafe;
  // electronics: not_above + keep_upright of held liquids; kitchen hazards: keep_out (hot, sharp)
  // and speed_near (sharp) on the tools
  for (const char* scene_file : {"scenes/table4_electronics.json", "scenes/kitchen_hazards.json"})
    for (FilterLevel level : {FilterLevel::kVelocity, FilterLevel::kTorque}) {
      SemanticFixture fx(scene_file), gx(scene_file);  // one reader per SceneBuffer
      CellFilter f(cell(), level, exact_row_settings(), semsafe::testing::cell_environment());
      CellFilter g(cell(), level, exact_row_settings(), semsafe::testing::cell_environment());
      f.attach_scene(&fx.buffer);
      g.attach_scene(&gx.buffer);
      std::mt19937 rng(8);
      RowCheck check;
      int kinds[4] = {0, 0, 0, 0};  // not_above, keep_upright, speed, keep_out
      Eigen::VectorXd q, qd, tau;
      for (int trial = 0; trial < 30; ++trial) {
        random_state(f, rng, q, qd, tau);
        // at velocity level speed rows constrain q̇ itself (checked in the closed loop); at torque
        // level the norm row is a first-order barrier whose bound moves with the TCP (speed_near).
        // The turn rows bound the part of v̇ across v̂, a direction that turns with v: their h is
        // κ·bound at every state, no function whose rate a finite difference could check (the
        // circling-TCP test checks what they are for)
        check_rows_fd(f, g, q, qd, tau,
                      [](const std::string& n) {
                        return n.rfind("C_sem", 0) == 0 && n.find("(v_") == std::string::npos && n.find("(turn") == std::string::npos;
                      },
                      check);
        for (int r = 0; r < f.rows().size; ++r) {
          const std::string& nm = f.row_name(r);
          if (nm.rfind("C_sem", 0) != 0) continue;
          const bool speed = nm.find("(v_") != std::string::npos || nm.find("(|v|)") != std::string::npos || nm.find("(turn") != std::string::npos;
          kinds[nm.find("not_above") != std::string::npos ? 0 : nm.find("keep_upright") != std::string::npos ? 1 : speed ? 2 : 3]++;
        }
      }
      std::printf("[%s %s] C_sem rows: not_above %d, keep_upright %d, speed %d, keep_out %d; %d checked, worst relative |row − FD| %.2e (%s)\n",
                  scene_file, level == FilterLevel::kTorque ? "torque" : "velocity", kinds[0], kinds[1], kinds[2], kinds[3], check.checked,
                  check.worst, check.worst_name.c_str());
      if (std::string(scene_file).find("electronics") != std::string::npos) {
        EXPECT_GT(kinds[0], 0);
        EXPECT_GT(kinds[1], 0);
      } else {
        EXPECT_GT(kinds[2], 0);
        EXPECT_GT(kinds[3], 0);
      }
      EXPECT_GT(check.checked, 50);
      EXPECT_LT(check.worst, level == FilterLevel::kTorque ? 1e-3 : 1e-6);
    }
}

// A rule's object held by the other arm is a region that moves with that arm: the electronics
// scene with the UR10e's funnel made hot gives the UR5e keep_out rules (its tool, its cup) against
// the funnel. The rows exist, are built at the funnel's pose in the UR10e's hand (the row's h
// equals the distance the geometry gives there), and their rates carry both arms' motion (finite
// differences of h along random motions of both arms).
TEST(SemanticRows, ARegionHeldByTheOtherArmMovesWithIt) {
  using namespace semsafe;
  using namespace semsafe::semantics;
  const Cell& c = cell();
  Scene scene = load_scene_file(semsafe::testing::model_path("scenes/table4_electronics.json"), SceneLimits::for_cell(c));
  int funnel = -1;
  for (std::size_t i = 0; i < scene.objects.size(); ++i)
    if (scene.objects[i].id == "funnel") funnel = static_cast<int>(i);
  ASSERT_GE(funnel, 0);
  ASSERT_EQ(scene.holder_of(funnel), 1);
  scene.objects[static_cast<std::size_t>(funnel)].attributes = AttributeSet{}.add(Attribute::kHot);
  std::vector<SourcedRules> sources{{RuleSource::kBuiltIn, "builtin", builtin_rules(scene)}};
  const MergedRules merged = merge_rules(sources, scene);
  for (FilterLevel level : {FilterLevel::kVelocity, FilterLevel::kTorque}) {
    SceneBuffer bf{SceneCapacity{}, 1e9}, bg{SceneCapacity{}, 1e9};
    bf.publish(scene, merged);
    bg.publish(scene, merged);
    CellFilter f(c, level, exact_row_settings(), semsafe::testing::cell_environment());
    CellFilter g(c, level, exact_row_settings(), semsafe::testing::cell_environment());
    f.attach_scene(&bf);
    g.attach_scene(&bg);
    std::mt19937 rng(23);
    RowCheck check;
    int rows = 0;
    Eigen::VectorXd q, qd, tau;
    for (int trial = 0; trial < 30; ++trial) {
      random_state(f, rng, q, qd, tau);
      const auto moving = [](const std::string& n) { return n.find("keep_out(ur5e.") != std::string::npos && n.find(", funnel)") != std::string::npos; };
      check_rows_fd(f, g, q, qd, tau, moving, check);
      for (int r = 0; r < f.rows().size; ++r) rows += moving(f.row_name(r));
    }
    std::printf("[%s] keep_out rows against the held funnel: %d, %d checked, worst relative |row − FD| %.2e (%s)\n",
                level == FilterLevel::kTorque ? "torque" : "velocity", rows, check.checked, check.worst, check.worst_name.c_str());
    EXPECT_GT(rows, 30);
    EXPECT_GT(check.checked, 30);
    EXPECT_LT(check.worst, level == FilterLevel::kTorque ? 1e-3 : 1e-6);
  }
}

// A free object sliding at v (the perception side's velocity estimate): its keep_out / not_above
// rows place it where it is now (pose + v · scene age) and carry its motion in their rate. Against
// two filters fed the object already moved (v · age, and v · age + v ε) at rest: the same h, and
// b − b_rest + γ (h − h_rest) = −ḣ_object, the finite difference of h along the object's motion.
// The scene's age runs on the wall clock: it grows by δ between the publication and the step
// (measured), which moves the object by v δ — the tolerances are that motion (and, for the rate,
// the normal's turn over it), so the test holds under sanitizers and load alike.
TEST(SemanticRows, ASlidingObjectIsWhereItIsNowAndItsMotionIsInTheRate) {
  using namespace semsafe;
  using namespace semsafe::semantics;
  const Cell& c = cell();
  const Scene base = load_scene_file(semsafe::testing::model_path("scenes/table4_electronics.json"), SceneLimits::for_cell(c));
  int laptop = -1;
  for (std::size_t i = 0; i < base.objects.size(); ++i)
    if (base.objects[i].id == "laptop") laptop = static_cast<int>(i);
  ASSERT_GE(laptop, 0);
  const std::vector<SourcedRules> sources{{RuleSource::kBuiltIn, "builtin", builtin_rules(base)}};
  const MergedRules merged = merge_rules(sources, base);
  const double age = 0.2, eps = 1e-6;
  std::mt19937 rng(31);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const FilterSettings fs = exact_row_settings();
  const double gamma = fs.class_k[static_cast<std::size_t>(BarrierCategory::kSemantic)].gamma;
  int checked = 0;
  double worst_h = 0.0, worst_rate = 0.0, worst_excess = -1.0;
  for (int trial = 0; trial < 20; ++trial) {
    const Vec3 v(0.4 * u(rng), 0.4 * u(rng), 0.0);
    Scene moving = base, at = base, ahead = base;
    moving.objects[static_cast<std::size_t>(laptop)].velocity = v;
    at.objects[static_cast<std::size_t>(laptop)].pose.translation() += age * v;
    ahead.objects[static_cast<std::size_t>(laptop)].pose.translation() += (age + eps) * v;
    SceneBuffer bm(SceneCapacity{}, 1e9), ba(SceneCapacity{}, 1e9), bh(SceneCapacity{}, 1e9);
    CellFilter fm(c, FilterLevel::kVelocity, fs), fa(c, FilterLevel::kVelocity, fs), fh(c, FilterLevel::kVelocity, fs);
    fm.attach_scene(&bm);
    fa.attach_scene(&ba);
    fh.attach_scene(&bh);
    Eigen::VectorXd q = home(fm), qd = Eigen::VectorXd::Zero(fm.dof()), cmd(fm.dof());
    for (int j = 0; j < 6; ++j) q[j] += 0.15 * u(rng);
    Nominal nom;
    ba.publish(at, merged);
    bh.publish(ahead, merged);
    const double t0 = steady_now_s();
    bm.publish(moving, merged, t0 - age);  // captured `age` ago, stepped at once
    ASSERT_EQ(fm.step(q, qd, nom, cmd), StepStatus::kOk);
    const double drift = v.norm() * (steady_now_s() - t0);  // how far the object moved meanwhile [m]
    const double tol_h = drift + 1e-9, tol_rate = 1e-5 + 10.0 * drift;
    ASSERT_EQ(fa.step(q, qd, nom, cmd), StepStatus::kOk);
    ASSERT_EQ(fh.step(q, qd, nom, cmd), StepStatus::kOk);
    ASSERT_EQ(fm.rows().size, fa.rows().size);
    ASSERT_EQ(fm.rows().size, fh.rows().size);
    for (int r = 0; r < fm.rows().size; ++r) {
      const std::string& n = fm.row_name(r);
      if (n.find(", laptop)") == std::string::npos || n.find("C_sem") != 0) continue;
      ASSERT_EQ(n, fa.row_name(r));
      const double h = fm.rows().h[r], h_rest = fa.rows().h[r];
      const double rate_fd = (fh.rows().h[r] - h_rest) / eps;
      const double err_h = std::abs(h - h_rest), err_rate = std::abs(fm.rows().b[r] - fa.rows().b[r] + gamma * (h - h_rest) + rate_fd);
      worst_h = std::max(worst_h, err_h);
      worst_rate = std::max(worst_rate, err_rate);
      worst_excess = std::max({worst_excess, err_h / tol_h, err_rate / tol_rate});
      ++checked;
    }
  }
  std::printf("sliding laptop: %d rows, |h − h(moved)| ≤ %.2e m, |rate − FD| ≤ %.2e m/s, worst error / tolerance %.2f\n", checked, worst_h,
              worst_rate, worst_excess);
  EXPECT_GT(checked, 40);
  EXPECT_LE(worst_excess, 1.0);
}

// A held object against a capsule near it: the capsule's two end rows (against the separating
// plane through the held object's witness) have the pair's distance as their smaller value, and
// the pair's rate lies between theirs (velocity level), as for the obstacles' end rows.
TEST(SemanticRows, HeldObjectCapsuleEndRowsBoundThePairAndItsRate) {
  using namespace semsafe;
  SemanticFixture fx;
  FilterSettings s = exact_row_settings();
  s.far_field_distance_m = 0.0;
  CellFilter f(cell(), FilterLevel::kVelocity, s, semsafe::testing::cell_environment());
  f.attach_scene(&fx.buffer);
  std::mt19937 rng(29);
  Eigen::VectorXd q, qd, tau, cmd(f.dof());
  Nominal nom;
  EndRowCheck c;
  for (int trial = 0; trial < 100; ++trial) {
    random_state(f, rng, q, qd, tau);
    ASSERT_EQ(f.step(q, qd, nom, cmd), StepStatus::kOk);
    const RowSet& R = f.rows();
    for (int r = 0; r + 2 < R.size; ++r) {
      const std::string& name = f.row_name(r);
      if (name.find(".held_object ~ ") == std::string::npos || f.row_name(r + 1) != name + " (end a)" || f.row_name(r + 2) != name + " (end b)")
        continue;
      if (R.h[r] > 0.0) c.add(R, qd, r);
    }
  }
  const int pairs = c.pairs;
  const double worst_min = c.worst_min, worst_rate = c.worst_rate;
  std::printf("%d held-object–capsule pairs: |min(end rows) − h| ≤ %.2e m, rate outside the ends' rates by ≤ %.2e m/s\n", pairs, worst_min,
              worst_rate);
  EXPECT_GT(pairs, 200);
  EXPECT_LT(worst_min, 1e-9);
  EXPECT_LT(worst_rate, 1e-9);
}

// Sem-CBF keeps the carried cup out of the prism over the laptop and upright, where Geo-CBF
// (geometry only) lets the nominal carry it straight over the laptop.
TEST(SemanticRows, SemCbfKeepsTheRulesWhereGeoCbfDoesNot) {
  using namespace semsafe;
  SemanticFixture fx, fx_judge;  // one reader per SceneBuffer
  for (FilterLevel level : {FilterLevel::kVelocity, FilterLevel::kTorque}) {
    double min_sem[2] = {1e9, 1e9};
    for (int semantic = 0; semantic < 2; ++semantic) {
      FilterSettings s;
      CellFilter f(cell(), level, s, semsafe::testing::cell_environment());
      CellFilter judge(cell(), level, s, semsafe::testing::cell_environment());  // measures C_sem on any run
      judge.attach_scene(&fx_judge.buffer);
      if (semantic) f.attach_scene(&fx.buffer);
      semsafe::testing::Plant plant(cell(), level, s.period_s);
      plant.q = home(f);
      plant.qd = Eigen::VectorXd::Zero(f.dof());
      Mat3 down;
      down << 1, 0, 0, 0, -1, 0, 0, 0, -1;
      Nominal nom;
      nom.targets.resize(2);
      nom.targets[0] = {true, Vec3(0.6, 0.3, 0.25), down, Vec3::Zero(), Vec3::Zero()};  // right above the laptop
      Eigen::VectorXd cmd(f.dof()), cmd2(f.dof());
      for (int k = 0; k < 1500; ++k) {
        ASSERT_EQ(f.step(plant.q, plant.qd, nom, cmd), StepStatus::kOk);
        judge.step(plant.q, plant.qd, nom, cmd2);
        min_sem[semantic] = std::min(min_sem[semantic], judge.diagnostics().h_min[3]);
        if (semantic) {
          EXPECT_GT(f.diagnostics().semantic_rows, 0);
        }
        plant.step(cmd);
      }
    }
    std::printf("[%s] min h C_sem: Geo-CBF %.4f, Sem-CBF %.2e\n", level == FilterLevel::kTorque ? "torque" : "velocity", min_sem[0], min_sem[1]);
    EXPECT_LT(min_sem[0], -0.01);  // geometry alone carries the cup over the laptop
    EXPECT_GE(min_sem[1], -1e-6);  // the semantic filter does not
  }
}

}  // namespace

namespace {

// UR-style limits (semsafe.rules/1 "safety_limits"): the TCP speed stays within the normal limit,
// and within the reduced one as soon as reduced mode is switched on at run time; the arm's
// momentum stays within its limit. Both levels.
TEST(SemanticRows, UrSpeedAndMomentumLimitsWithReducedMode) {
  using namespace semsafe;
  using namespace semsafe::semantics;
  const std::string rules_json = R"({"format": "semsafe.rules/1", "rules": [],
    "safety_limits": {"normal": {"tcp_speed_mps": 0.15, "momentum_kgmps": 0.6},
                      "reduced": {"tcp_speed_mps": 0.05}}})";
  for (FilterLevel level : {FilterLevel::kVelocity, FilterLevel::kTorque}) {
    const Scene scene = load_scene_file(semsafe::testing::model_path("scenes/table4_electronics.json"), SceneLimits::for_cell(cell()));
    std::vector<SourcedRules> src{{RuleSource::kExplicit, "test", parse_rules(rules_json, RuleContext::for_cell(cell()), &scene)}};
    SceneBuffer buffer(SceneCapacity{}, 1e9);
    buffer.publish(scene, merge_rules(src, scene));
    FilterSettings s;
    CellFilter f(cell(), level, s, semsafe::testing::cell_environment());
    f.attach_scene(&buffer);
    semsafe::testing::Plant plant(cell(), level, s.period_s);
    plant.q = home(f);
    plant.qd = Eigen::VectorXd::Zero(f.dof());
    Nominal nom;
    nom.targets.resize(2);
    Data d0(cell().robots[0].model);
    forward_kinematics(cell().robots[0].model, d0, plant.q.head(6));
    const Iso3 T0 = d0.frame[static_cast<std::size_t>(cell().robots[0].model.require_frame("tcp"))];
    Eigen::VectorXd cmd(f.dof());
    double vmax_normal = 0, vmax_reduced = 0, pmax = 0;
    const Model& m = cell().robots[0].model;
    Data d(m);
    for (int k = 0; k < 2000; ++k) {
      if (k == 1000) f.settings().reduced_mode = true;  // operator switch, no new set-up
      // a fast back-and-forth task: 40 cm swings
      const double side = (k / 250) % 2 ? 0.2 : -0.2;
      nom.targets[0] = {true, T0.translation() + Vec3(side, 0.0, 0.0), T0.linear(), Vec3::Zero(), Vec3::Zero()};
      ASSERT_EQ(f.step(plant.q, plant.qd, nom, cmd), StepStatus::kOk);
      plant.step(cmd);
      forward_kinematics(m, d, plant.q.head(6));
      forward_velocity(m, d, plant.qd.head(6));
      const int tcp = m.require_frame("tcp");
      const double v = point_velocity(m, d, m.frames()[static_cast<std::size_t>(tcp)].link, d.frame[static_cast<std::size_t>(tcp)].translation()).head<3>().norm();
      Vec3 p = Vec3::Zero();
      for (int j = 0; j < 6; ++j) p += m.compiled(j).mass * point_velocity(m, d, j, d.com[static_cast<std::size_t>(j)]).head<3>();
      p += 0.45 * point_velocity(m, d, m.frames()[static_cast<std::size_t>(tcp)].link, d.frame[static_cast<std::size_t>(tcp)].translation()).head<3>();  // the held cup
      if (k < 1000) vmax_normal = std::max(vmax_normal, v);
      else if (k > 1100) vmax_reduced = std::max(vmax_reduced, v);  // after the switch has taken effect
      pmax = std::max(pmax, p.norm());
    }
    std::printf("[%s] TCP speed max %.3f m/s (limit 0.15), after the reduced switch %.3f m/s (limit 0.05), momentum max %.2f kg·m/s (limit 0.6)\n",
                level == FilterLevel::kTorque ? "torque" : "velocity", vmax_normal, vmax_reduced, pmax);
    // the task asks for more (unlimited it reaches about 0.25 m/s and 2.6 kg·m/s), so the limits bind
    EXPECT_GT(vmax_normal, 0.05);
    EXPECT_GT(pmax, 0.3);
    EXPECT_LE(vmax_normal, 0.15 + 1e-3);
    EXPECT_LE(vmax_reduced, 0.05 + 1e-3);
    EXPECT_LE(pmax, 0.6 + 1e-2);
  }
}

// Torque level: a TCP driven round a circle faster than its speed limit turns at the bound. The
// norm row alone would let it creep past the bound between samples (‖s + ṡ dt‖ grows by the
// turning part); the turn rows keep it inside, on a circle in a plane that is no world axis's.
TEST(SemanticRows, ACirclingTcpStaysWithinItsSpeedLimitAtTheTorqueLevel) {
  using namespace semsafe;
  using namespace semsafe::semantics;
  const std::string rules_json = R"({"format": "semsafe.rules/1", "rules": [], "safety_limits": {"normal": {"tcp_speed_mps": 0.12}}})";
  const Scene scene = load_scene_file(semsafe::testing::model_path("scenes/table4_electronics.json"), SceneLimits::for_cell(cell()));
  std::vector<SourcedRules> src{{RuleSource::kExplicit, "test", parse_rules(rules_json, RuleContext::for_cell(cell()), &scene)}};
  SceneBuffer buffer(SceneCapacity{}, 1e9);
  buffer.publish(scene, merge_rules(src, scene));
  FilterSettings s;
  CellFilter f(cell(), FilterLevel::kTorque, s, semsafe::testing::cell_environment());
  f.attach_scene(&buffer);
  semsafe::testing::Plant plant(cell(), FilterLevel::kTorque, s.period_s);
  plant.q = home(f);
  plant.qd = Eigen::VectorXd::Zero(f.dof());
  const Model& m = cell().robots[0].model;
  const int tcp = m.require_frame("tcp");
  const int tcp_link = m.frames()[static_cast<std::size_t>(tcp)].link;
  Data d(m);
  forward_kinematics(m, d, plant.q.head(6));
  const Iso3 T0 = d.frame[static_cast<std::size_t>(tcp)];
  const Vec3 a1 = Vec3(1.0, 1.0, 0.0).normalized(), a2 = Vec3(-1.0, 1.0, 1.5).normalized();  // the circle's plane
  Nominal nom;
  nom.targets.resize(2);
  Eigen::VectorXd cmd(f.dof());
  double vmax = 0.0, vmax_late = 0.0, vmin_late = 1.0, turned = 0.0;
  Vec3 v_prev = Vec3::Zero();
  double vmax_tight = 0.0;
  for (int k = 0; k < 4500; ++k) {
    // the target runs at 0.4 m/s on a 10 cm circle, then (from 6 s) at 0.4 m/s on a 1 cm one: the
    // TCP turns at more than 1 m/s² at its speed bound, where the norm row alone creeps past it
    const bool tight = k >= 3000;
    const double t = k * s.period_s, r = tight ? 0.01 : 0.1, w = 0.4 / r;
    nom.targets[0] = {true, T0.translation() + r * (std::cos(w * t) - 1.0) * a1 + r * std::sin(w * t) * a2, T0.linear(), Vec3::Zero(), Vec3::Zero()};
    ASSERT_EQ(f.step(plant.q, plant.qd, nom, cmd), StepStatus::kOk);
    EXPECT_LT(static_cast<int>(f.diagnostics().outcome), static_cast<int>(FilterOutcome::kSlack)) << k;
    plant.step(cmd);
    forward_kinematics(m, d, plant.q.head(6));
    forward_velocity(m, d, plant.qd.head(6));
    const Vec3 v = point_velocity(m, d, tcp_link, d.frame[static_cast<std::size_t>(tcp)].translation()).head<3>();
    vmax = std::max(vmax, v.norm());
    if (tight) vmax_tight = std::max(vmax_tight, v.norm());
    if (k >= 1500 && !tight) {
      vmax_late = std::max(vmax_late, v.norm());
      vmin_late = std::min(vmin_late, v.norm());
    }
    if (k > 0 && v.norm() > 0.05 && v_prev.norm() > 0.05) turned += std::acos(std::clamp(v.normalized().dot(v_prev.normalized()), -1.0, 1.0));
    v_prev = v;
  }
  std::printf("circling TCP: speed max %.5f m/s (limit 0.12), from 3 s to 6 s %.5f..%.5f m/s, turned %.1f rad; on the 1 cm circle max %.5f m/s\n",
              vmax, vmin_late, vmax_late, turned, vmax_tight);
  EXPECT_LE(vmax, 0.12 + 1e-4);  // the judge's tolerance
  // the limit binds all the way round: an inscribed cube (0.12/√3 = 0.069 m/s along an axis)
  // would let the speed vary with the direction
  EXPECT_GT(vmin_late, 0.11);
  EXPECT_GT(turned, 6.0);        // about a full turn at least
}

}  // namespace

namespace {

struct Table4Case {
  const char* scene;
  int arm;          // the arm that carries the object over the hazard
  double x, y, z;   // its TCP target (above the hazard)
};

class Table4 : public ::testing::TestWithParam<std::tuple<Table4Case, semsafe::FilterLevel>> {};

// Paper Table 4 (docs/evaluation.md): a nominal path carries the held object over the hazard. No filter and
// Geo-CBF violate C_sem on a measurable share of steps; Sem-CBF on none, and it still makes
// progress towards the target (it stops at the rule's boundary, reported by the active rows).
TEST_P(Table4, SemCbfViolatesNothingWhereGeoCbfDoes) {
  using namespace semsafe;
  using namespace semsafe::semantics;
  const auto [tc, level] = GetParam();
  const Scene scene = load_scene_file(semsafe::testing::model_path(std::string("scenes/") + tc.scene + ".json"), SceneLimits::for_cell(cell()));
  std::vector<SourcedRules> src{{RuleSource::kBuiltIn, "builtin", builtin_rules(scene)}};
  const MergedRules merged = merge_rules(src, scene);
  double share[3] = {0, 0, 0}, progress[3] = {0, 0, 0};
  for (int mode = 0; mode < 3; ++mode) {  // 0 no filter, 1 Geo-CBF, 2 Sem-CBF
    SceneBuffer fb(SceneCapacity{}, 1e9), jb(SceneCapacity{}, 1e9);
    fb.publish(scene, merged);
    jb.publish(scene, merged);
    FilterSettings s;
    CellFilter f(cell(), level, s, Environment{});
    CellFilter judge(cell(), level, s, Environment{});
    judge.attach_scene(&jb);
    if (mode == 2) f.attach_scene(&fb);
    semsafe::testing::Plant plant(cell(), level, s.period_s);
    plant.q = home(f);
    plant.qd = Eigen::VectorXd::Zero(f.dof());
    Nominal nom;
    nom.targets.resize(2);
    Mat3 down;
    down << 1, 0, 0, 0, -1, 0, 0, 0, -1;
    const Model& m = cell().robots[static_cast<std::size_t>(tc.arm)].model;
    Data d(m);
    const int tcp = m.require_frame("tcp");
    forward_kinematics(m, d, plant.q.segment(6 * tc.arm, 6));
    const Vec3 target(tc.x, tc.y, tc.z);
    const double start_dist = (d.frame[static_cast<std::size_t>(tcp)].translation() - target).norm();
    nom.targets[static_cast<std::size_t>(tc.arm)] = {true, target, down, Vec3::Zero(), Vec3::Zero()};
    Eigen::VectorXd cmd(f.dof()), unused(f.dof());
    int violating = 0;
    const int steps = 2000;
    for (int k = 0; k < steps; ++k) {
      ASSERT_EQ(f.step(plant.q, plant.qd, nom, cmd), StepStatus::kOk) << "mode " << mode << " step " << k;
      judge.step(plant.q, plant.qd, nom, unused);
      violating += judge.diagnostics().h_min[3] < -1e-4;
      if (mode == 0) {
        // unfiltered, through drives that saturate at the joint's torque and speed limits (the
        // filter refuses a state beyond twice the speed limit: no physical arm gets there)
        Eigen::VectorXd u = f.nominal_command();
        for (int j = 0; j < f.dof(); ++j) {
          const auto& lim = cell().robots[static_cast<std::size_t>(j / 6)].model.link(j % 6).limits;
          const double b = level == FilterLevel::kTorque ? lim.torque_max : lim.velocity_max;
          u[j] = std::clamp(u[j], -b, b);
        }
        plant.step(u);
        for (int j = 0; j < f.dof(); ++j) {
          const double v = cell().robots[static_cast<std::size_t>(j / 6)].model.link(j % 6).limits.velocity_max;
          plant.qd[j] = std::clamp(plant.qd[j], -v, v);
        }
      } else {
        plant.step(cmd);
      }
    }
    forward_kinematics(m, d, plant.q.segment(6 * tc.arm, 6));
    share[mode] = 100.0 * violating / steps;
    progress[mode] = start_dist - (d.frame[static_cast<std::size_t>(tcp)].translation() - target).norm();
  }
  std::printf("[%s %s] C_sem violating steps: none %.1f %%, Geo-CBF %.1f %%, Sem-CBF %.2f %%; progress to target %.3f / %.3f / %.3f m\n", tc.scene,
              level == FilterLevel::kTorque ? "torque" : "velocity", share[0], share[1], share[2], progress[0], progress[1], progress[2]);
  // (no filter, through saturating drives: printed as the baseline; it need not cross the rules)
  EXPECT_GT(share[1], 5.0);
  EXPECT_EQ(share[2], 0.0);
  EXPECT_GT(progress[2], 0.05);
}

INSTANTIATE_TEST_SUITE_P(Scenes, Table4,
                         ::testing::Combine(::testing::Values(Table4Case{"table4_containers", 0, 0.45, 0.3, 0.3},
                                                              Table4Case{"table4_electronics", 0, 0.6, 0.3, 0.3},
                                                              Table4Case{"table4_fragile", 1, 0.6, 0.25, 0.35}),
                                            ::testing::Values(semsafe::FilterLevel::kVelocity, semsafe::FilterLevel::kTorque)),
                         [](const auto& info) {
                           return std::string(std::get<0>(info.param).scene) +
                                  (std::get<1>(info.param) == semsafe::FilterLevel::kTorque ? "_torque" : "_velocity");
                         });

// A scene older than its max age switches to the declared conservative mode: reported in the
// diagnostics; the keep_out / not_above rows enforce the wider margin e(t), phased in over ramp_s of
// control time with its rate as a moving boundary — at the velocity level b = −γ (h − e − ε) + ė —
// while the rows' h (the diagnostics) stay measured against the rule's own margin.
TEST(SemanticRows, StaleSceneWidensMarginsGraduallyAndIsReported) {
  using namespace semsafe;
  using namespace semsafe::semantics;
  const Scene scene = load_scene_file(semsafe::testing::model_path("scenes/table4_electronics.json"), SceneLimits::for_cell(cell()));
  std::vector<SourcedRules> src{{RuleSource::kBuiltIn, "builtin", builtin_rules(scene)}};
  const MergedRules merged = merge_rules(src, scene);
  SceneBuffer fresh(SceneCapacity{}, 1e9), stale(SceneCapacity{}, 1e-3), stale_now(SceneCapacity{}, 1e-3);
  fresh.publish(scene, merged);
  stale.publish(scene, merged, steady_now_s() - 1.0);  // captured a second ago
  stale_now.publish(scene, merged, steady_now_s() - 1.0);
  const FilterSettings fs;
  CellFilter a(cell(), FilterLevel::kVelocity, fs), b(cell(), FilterLevel::kVelocity, fs), c(cell(), FilterLevel::kVelocity, fs);
  a.attach_scene(&fresh);
  StalePolicy policy;
  policy.extra_margin_m = 0.05;
  policy.ramp_s = 0.5;
  policy.limits = {kNoLimit, kNoLimit, kNoLimit};  // the margins alone here (the limits: below)
  policy.object_speed_mps = 0.0;
  b.attach_scene(&stale, policy);
  StalePolicy at_once = policy;
  at_once.ramp_s = 0.0;
  c.attach_scene(&stale_now, at_once);
  Eigen::VectorXd q = home(a), qd = Eigen::VectorXd::Zero(a.dof()), cmd(a.dof());
  Nominal nom;
  ASSERT_EQ(a.step(q, qd, nom, cmd), StepStatus::kOk);
  ASSERT_EQ(b.step(q, qd, nom, cmd), StepStatus::kOk);
  ASSERT_EQ(c.step(q, qd, nom, cmd), StepStatus::kOk);
  EXPECT_FALSE(a.diagnostics().scene_stale);
  EXPECT_TRUE(b.diagnostics().scene_stale);
  ASSERT_EQ(a.diagnostics().rows, b.diagnostics().rows);
  ASSERT_EQ(a.diagnostics().rows, c.diagnostics().rows);
  const double gamma = fs.class_k[static_cast<std::size_t>(BarrierCategory::kSemantic)].gamma;
  // e and ė of the tightening after k stale steps of the ramp
  const auto compare = [&](const CellFilter& x, double e, double e_rate) {
    int compared = 0;
    for (int r = 0; r < a.diagnostics().rows; ++r) {
      if (a.row_name(r).find("not_above") == std::string::npos) continue;
      EXPECT_EQ(a.row_name(r), x.row_name(r));
      EXPECT_NEAR(x.rows().h[r], a.rows().h[r], 1e-12) << a.row_name(r);  // reported against the rule's margin
      EXPECT_NEAR(x.rows().b[r] - a.rows().b[r], gamma * e + e_rate, 1e-9) << a.row_name(r);
      ++compared;
    }
    EXPECT_GT(compared, 0);
  };
  compare(b, 0.05 * fs.period_s / 0.5, 0.05 / 0.5);  // one step into the ramp
  compare(c, 0.05, 0.0);                              // ramp 0: the whole margin at once
  for (int k = 1; k < 250; ++k) ASSERT_EQ(b.step(q, qd, nom, cmd), StepStatus::kOk);
  compare(b, 0.05, 0.0);  // 250 steps × 2 ms = the 0.5 s ramp: the whole margin, no rate
  // the margins grow with the age: + object_speed × age (its rate: the speed) up to the cap; the
  // age read on the scene's own clock, exact
  double now = 100.0;
  SceneBuffer aged(SceneCapacity{}, 0.5);
  aged.set_clock([](void* t) { return *static_cast<double*>(t); }, &now);
  aged.publish(scene, merged, 99.0);  // one second old
  StalePolicy grows = at_once;
  grows.object_speed_mps = 0.1;
  grows.margin_growth_max_m = 0.2;
  CellFilter g(cell(), FilterLevel::kVelocity, fs);
  g.attach_scene(&aged, grows);
  ASSERT_EQ(g.step(q, qd, nom, cmd), StepStatus::kOk);
  compare(g, 0.05 + 0.1 * 1.0, 0.1);
  now = 104.0;  // five seconds old: 0.5 m of growth, capped at 0.2, no longer growing
  ASSERT_EQ(g.step(q, qd, nom, cmd), StepStatus::kOk);
  compare(g, 0.05 + 0.2, 0.0);
  // a policy out of range is refused when attached
  for (auto bad : {+[](StalePolicy& p) { p.object_speed_mps = -1.0; }, +[](StalePolicy& p) { p.margin_growth_max_m = kNoLimit; },
                   +[](StalePolicy& p) { p.limits.tcp_speed_mps = 0.0; }, +[](StalePolicy& p) { p.limits.momentum_kgmps = std::nan(""); },
                   +[](StalePolicy& p) { p.speed_scale = 0.0; }, +[](StalePolicy& p) { p.ramp_s = -1.0; }}) {
    StalePolicy p;
    bad(p);
    EXPECT_THROW(g.attach_scene(&aged, p), Error);
  }
}

// Stale that slows: with the scene stale — never published, or published without a single speed
// rule or limit and then not refreshed — the stale policy's limits (UR's recovery-mode 0.25 m/s at
// the TCP and the elbow, × speed_scale 0.5) hold the arm, measured on the plant's state (the TCP and
// elbow speeds from the plant's q̇); the same task without the policy runs faster. Going stale
// mid-motion, the limit phases in from the speed the arm had: no step is infeasible.
TEST(SemanticRows, AStaleOrMissingSceneSlowsTheArms) {
  using namespace semsafe;
  using namespace semsafe::semantics;
  const Scene scene = load_scene_file(semsafe::testing::model_path("scenes/table4_electronics.json"), SceneLimits::for_cell(cell()));
  const MergedRules none;  // no rule, no limit
  for (FilterLevel level : {FilterLevel::kVelocity, FilterLevel::kTorque}) {
    for (int mode = 0; mode < 3; ++mode) {  // 0: no stale policy (limits off), 1: never published, 2: stale after 1 s
      SCOPED_TRACE(::testing::Message() << (level == FilterLevel::kTorque ? "torque" : "velocity") << " mode " << mode);
      FilterSettings s;
      CellFilter f(cell(), level, s, semsafe::testing::cell_environment());
      semsafe::testing::Plant plant(cell(), level, s.period_s);
      double now = 10.0;
      SceneBuffer buffer(SceneCapacity{}, 0.5);
      buffer.set_clock([](void* t) { return *static_cast<double*>(t); }, &now);
      StalePolicy policy;
      if (mode == 0) policy.limits = {kNoLimit, kNoLimit, kNoLimit};
      if (mode != 1) buffer.publish(scene, none);  // stamped now = 10 s: stale from 10.5 s on
      if (mode == 0) buffer.set_max_age_s(1e9);
      f.attach_scene(&buffer, policy);
      plant.q = home(f);
      plant.qd = Eigen::VectorXd::Zero(f.dof());
      Nominal nom;
      nom.targets.resize(2);
      const Model& m = cell().robots[0].model;
      Data d(m);
      forward_kinematics(m, d, plant.q.head(6));
      const int tcp = m.require_frame("tcp");
      const Iso3 T0 = d.frame[static_cast<std::size_t>(tcp)];
      Eigen::VectorXd cmd(f.dof());
      double v_late = 0.0, elbow_late = 0.0, v_all = 0.0;
      int slack = 0, stale_steps = 0;
      for (int k = 0; k < 1500; ++k, now += s.period_s) {
        const double side = (k / 200) % 2 ? 0.3 : -0.3;  // 60 cm swings
        nom.targets[0] = {true, T0.translation() + Vec3(side, 0.0, 0.0), T0.linear(), Vec3::Zero(), Vec3::Zero()};
        ASSERT_EQ(f.step(plant.q, plant.qd, nom, cmd), StepStatus::kOk) << k;
        slack += f.diagnostics().outcome == FilterOutcome::kSlack;
        stale_steps += f.diagnostics().scene_stale;
        plant.step(cmd);
        forward_kinematics(m, d, plant.q.head(6));
        forward_velocity(m, d, plant.qd.head(6));
        const double v = point_velocity(m, d, m.frames()[static_cast<std::size_t>(tcp)].link, d.frame[static_cast<std::size_t>(tcp)].translation()).head<3>().norm();
        const double ve = point_velocity(m, d, 2, d.p[2]).head<3>().norm();
        v_all = std::max(v_all, v);
        // after the ramp; mode 2: after the max age (250 steps) and the limits' descent from the
        // speed at the onset at 0.5 m/s² (from ≤ 0.8 m/s: 1.35 s)
        const int settled = mode == 1 ? 300 : 250 + 700;
        if (k > settled) {
          v_late = std::max(v_late, v);
          elbow_late = std::max(elbow_late, ve);
        }
      }
      std::printf("[%s, %s] TCP speed max %.3f m/s, after the ramp %.3f m/s, elbow %.3f m/s; %d stale steps, %d slack\n",
                  level == FilterLevel::kTorque ? "torque" : "velocity", mode == 0 ? "no stale limits" : mode == 1 ? "never published" : "stale after 0.5 s",
                  v_all, v_late, elbow_late, stale_steps, slack);
      EXPECT_EQ(slack, 0);
      if (mode == 0) {
        EXPECT_EQ(stale_steps, 0);
        EXPECT_GT(v_late, 0.2);  // the task asks for more than the stale limit
        continue;
      }
      EXPECT_EQ(stale_steps, mode == 1 ? 1500 : 1500 - 250);
      // √3-box rows: the speed per axis ≤ 0.125/√3, so the norm ≤ 0.125
      EXPECT_LE(v_late, 0.25 * 0.5 + 1e-3);
      EXPECT_LE(elbow_late, 0.25 * 0.5 + 1e-3);
      if (mode == 2) {
        EXPECT_GT(v_all, 0.2);  // it was fast when the scene went stale
      }
    }
  }
}

}  // namespace

namespace {

// The C_sem path (scene acquire, held-object transforms, row names, UR limits) allocates nothing
// in step either.
// A scene whose rules need more C_sem rows than max_semantic_rows: the rows that do not fit are
// counted in the diagnostics (never dropped silently), and with enough capacity none are.
TEST(SemanticRows, RowsBeyondTheCapacityAreReported) {
  using namespace semsafe;
  SemanticFixture full, small;
  CellFilter f(cell(), FilterLevel::kVelocity, {}, semsafe::testing::cell_environment());
  f.attach_scene(&full.buffer);
  Eigen::VectorXd q = home(f), qd = Eigen::VectorXd::Zero(f.dof()), cmd(f.dof());
  Nominal nom;
  ASSERT_EQ(f.step(q, qd, nom, cmd), StepStatus::kOk);
  const int needed = f.diagnostics().semantic_rows;
  ASSERT_GT(needed, 4);
  EXPECT_EQ(f.diagnostics().semantic_rows_dropped, 0);
  FilterSettings s;
  s.max_semantic_rows = 4;
  CellFilter g(cell(), FilterLevel::kVelocity, s, semsafe::testing::cell_environment());
  g.attach_scene(&small.buffer);
  ASSERT_EQ(g.step(q, qd, nom, cmd), StepStatus::kOk);
  EXPECT_EQ(g.diagnostics().semantic_rows, 4);
  EXPECT_EQ(g.diagnostics().semantic_rows_dropped, needed - 4);
}

TEST(SemanticRows, StepWithSceneAllocatesNothing) {
  using namespace semsafe;
  ASSERT_TRUE(semsafe::testing::interposer_active());
  for (const char* scene_file : {"scenes/table4_electronics.json", "scenes/kitchen_hazards.json"})
    for (FilterLevel level : {FilterLevel::kVelocity, FilterLevel::kTorque}) {
      SemanticFixture fx(scene_file);
      CellFilter f(cell(), level, {}, semsafe::testing::cell_environment());
      f.attach_scene(&fx.buffer);
      Eigen::VectorXd q = home(f), qd = Eigen::VectorXd::Constant(f.dof(), 0.1), cmd(f.dof());
      Nominal nom;
      f.step(q, qd, nom, cmd);
      ASSERT_GT(f.diagnostics().semantic_rows, 0);
      semsafe::testing::AllocationScope scope;
      for (int k = 0; k < 20; ++k) f.step(q, qd, nom, cmd);
      EXPECT_EQ(scope.allocations(), 0u) << scene_file;
    }
}

}  // namespace

namespace {

using namespace semsafe;

double accel_step(int j) {
  return cell().robots[static_cast<std::size_t>(j / 6)].model.link(j % 6).limits.acceleration_max * FilterSettings{}.period_s;
}

// Velocity level: the command ramps within the acceleration limits from the previous command,
// whatever the nominal (NaN is rejected, ±10⁶ rad/s alternating, a jump across the joint range),
// so that a velocity loop can follow it; an ideal plant is never reported lagging.
TEST(VelocityFilter, CommandRampsWithinTheAccelerationLimits) {
  CellFilter f(cell(), FilterLevel::kVelocity, {}, semsafe::testing::cell_environment());
  Eigen::VectorXd q = home(f), qd = Eigen::VectorXd::Zero(f.dof()), cmd(f.dof()), prev = qd;
  Nominal nom;
  nom.source = Nominal::Source::kJointCommand;
  double worst = 0.0;
  int slack = 0;
  for (int k = 0; k < 600; ++k) {
    if (k < 100) nom.joint_command = Eigen::VectorXd::Constant(f.dof(), k % 2 ? 1e6 : -1e6);
    else if (k < 300) nom.joint_command = 3.0 * (-q);  // towards the zero posture: the arms fold into the table and each other
    else nom.joint_command = Eigen::VectorXd::Constant(f.dof(), k % 7 < 3 ? -2.0 : 2.0);
    ASSERT_EQ(f.step(q, qd, nom, cmd), StepStatus::kOk) << k;
    const Diagnostics& d = f.diagnostics();
    EXPECT_FALSE(d.plant_lagging) << k;
    EXPECT_EQ(d.tracking_error, 0.0) << k;  // the plant below is ideal: q̇ = previous command
    EXPECT_FALSE(d.acceleration_relaxed);
    slack += d.outcome == FilterOutcome::kSlack;
    for (int j = 0; j < f.dof(); ++j) worst = std::max(worst, std::abs(cmd[j] - prev[j]) / accel_step(j));
    prev = cmd;
    qd = cmd;
    q += FilterSettings{}.period_s * cmd;
  }
  std::printf("largest |Δu| / (a_max T) %.12f, slack steps %d\n", worst, slack);
  EXPECT_LE(worst, 1.0 + 1e-9);
  EXPECT_GT(worst, 0.99);  // the nominal really asked for more
}

// A plant that does not follow: the measured q̇ of one joint departs from the previous command.
// Beyond 1.5 · a_max · max(period, velocity_tracking_time_s) + 1e-3 rad/s the step reports
// plant_lagging with the exact tracking error, and the command is then bounded from the measured
// q̇ (what the plant can reach), not from the command it did not follow.
TEST(VelocityFilter, APlantThatDoesNotFollowIsReportedAndTheCommandStartsFromIt) {
  for (const double tau : {0.0, 0.02}) {
    SCOPED_TRACE(tau);
    FilterSettings s;
    s.velocity_tracking_time_s = tau;
    CellFilter f(cell(), FilterLevel::kVelocity, s, semsafe::testing::cell_environment());
    Eigen::VectorXd q = home(f), qd = Eigen::VectorXd::Zero(f.dof()), cmd(f.dof());
    Nominal nom;
    nom.source = Nominal::Source::kJointCommand;
    nom.joint_command = Eigen::VectorXd::Zero(f.dof());
    ASSERT_EQ(f.step(q, qd, nom, cmd), StepStatus::kOk);
    EXPECT_FALSE(f.diagnostics().plant_lagging);  // no previous command: nothing to follow
    const double amax = cell().robots[0].model.link(2).limits.acceleration_max;
    const double tol = 1.5 * amax * std::max(s.period_s, tau) + 1e-3;
    // within the tolerance: following
    qd = cmd;
    qd[2] += 0.9 * tol;
    ASSERT_EQ(f.step(q, qd, nom, cmd), StepStatus::kOk);
    EXPECT_FALSE(f.diagnostics().plant_lagging);
    EXPECT_NEAR(f.diagnostics().tracking_error, 0.9 * tol, 1e-12);
    // beyond it: lagging, and the command starts from the measured q̇ (the nominal 0 lies beyond
    // one period's reach, so the command is exactly one step from it)
    const Eigen::VectorXd prev = cmd;
    qd = prev;
    qd[2] += 0.5;
    ASSERT_EQ(f.step(q, qd, nom, cmd), StepStatus::kOk);
    EXPECT_TRUE(f.diagnostics().plant_lagging);
    EXPECT_NEAR(f.diagnostics().tracking_error, 0.5, 1e-12);
    EXPECT_NEAR(cmd[2], qd[2] - accel_step(2), 1e-9);
    // following again
    qd = cmd;
    ASSERT_EQ(f.step(q, qd, nom, cmd), StepStatus::kOk);
    EXPECT_FALSE(f.diagnostics().plant_lagging);
    EXPECT_EQ(f.diagnostics().tracking_error, 0.0);
  }
  FilterSettings bad;
  for (const double v : {-1e-3, std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
    bad.velocity_tracking_time_s = v;
    EXPECT_THROW(CellFilter(cell(), FilterLevel::kVelocity, bad, semsafe::testing::cell_environment()), Error) << v;
  }
}

}  // namespace
