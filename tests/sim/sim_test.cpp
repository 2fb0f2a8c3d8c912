// CellSimulator: energy conservation, convergence order, closed forms (a physical pendulum), gravity
// compensation, actuation models (torque clamping, velocity and position loops), hard stops,
// friction and wrench bookkeeping, bad input, and zero allocations in the step.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>

#include "alloc_counter.hpp"
#include "semsafe/dynamics.hpp"
#include "semsafe/model.hpp"
#include "semsafe/sim.hpp"
#include "paths.hpp"

namespace {

using semsafe::Cell;
using semsafe::Model;
using semsafe::Vec3;
using semsafe::Vector6d;
using semsafe::sim::ActuationMode;
using semsafe::sim::ArmSettings;
using semsafe::sim::CellSimulator;
using semsafe::sim::Integrator;
using semsafe::sim::SimSettings;
using semsafe::sim::Status;
using Eigen::VectorXd;

const Cell& cell() {
  static const Cell c = Cell::from_json_file(semsafe::testing::model_path("cells/dual_ur.json"));
  return c;
}

// A generic posture away from singularities and limits for both arms.
VectorXd posture(int arm) {
  VectorXd q(6);
  if (arm == 0) q << 0.3, -1.2, 1.0, -0.5, 0.8, 0.2;
  else q << -0.4, -1.9, 1.3, -1.0, -0.7, 0.5;
  return q;
}

SimSettings settings(Integrator integ, double substep = 2.5e-4) {
  SimSettings s;
  s.integrator = integ;
  s.max_substep_s = substep;
  return s;
}

// A physical pendulum: one link on a horizontal (y) axis through the origin, a solid cylinder of
// mass m, radius r and length L hanging along −z (CoM at depth L/2).
struct Pendulum {
  double m = 2.0, r = 0.02, L = 1.0, g = 9.81;
  double l() const { return 0.5 * L; }
  double I_pivot() const { return m * (3 * r * r + L * L) / 12.0 + m * l() * l(); }
  double omega0() const { return std::sqrt(m * g * l() / I_pivot()); }
  Model model(bool continuous = true, double range = 0.0) const {
    semsafe::ModelDescription d;
    d.name = "pendulum";
    d.gravity = Vec3(0, 0, -g);
    semsafe::LinkSpec link;
    link.name = "rod";
    link.joint_name = "pivot";
    link.axis = Vec3::UnitY();
    link.continuous = continuous;
    const double inf = std::numeric_limits<double>::infinity();
    link.limits = {continuous ? -inf : -range, continuous ? inf : range, 100.0, 1000.0, 100.0};
    link.inertia = semsafe::Inertia::solid_cylinder(m, r, L, 2, Vec3(0, 0, -l()));
    d.links.push_back(link);
    d.frames.push_back({"tip", 0, semsafe::Iso3(Eigen::Translation3d(0, 0, -L))});
    return Model(d);
  }
};

// Complete elliptic integral of the first kind K(k) by the arithmetic–geometric mean.
double ellint_K(double k) {
  double a = 1.0, b = std::sqrt(1.0 - k * k);
  for (int i = 0; i < 40; ++i) {
    const double an = 0.5 * (a + b);
    b = std::sqrt(a * b);
    a = an;
  }
  return M_PI / (2.0 * a);
}

// Times of the turning points (q̇ = 0 from + to −, i.e. the maxima of q) over `duration`, located by
// a Newton step from the last sample before the sign change using the observed q̈.
std::vector<double> maxima_times(CellSimulator& sim, double period, double duration) {
  std::vector<double> t;
  double prev_qd = sim.qd(0)[0];
  const int steps = static_cast<int>(std::lround(duration / period));
  for (int k = 0; k < steps; ++k) {
    const double t0 = sim.time(), qd0 = sim.qd(0)[0], qdd0 = sim.qdd(0)[0];
    EXPECT_EQ(sim.step(period), Status::kOk);
    const double qd1 = sim.qd(0)[0];
    if (qd0 > 0.0 && qd1 <= 0.0) t.push_back(t0 - qd0 / qdd0);
    prev_qd = qd1;
  }
  (void)prev_qd;
  return t;
}

// --- construction and sizes --------------------------------------------------------------------

TEST(CellSimulator, BuildsFromTheCellWithOneArmPerRobot) {
  CellSimulator sim(cell());
  ASSERT_EQ(sim.arm_count(), 2);
  for (int a = 0; a < 2; ++a) {
    EXPECT_EQ(sim.dof(a), 6);
    EXPECT_GE(sim.tcp_frame(a), 0);
    EXPECT_EQ(sim.model(a).frames()[static_cast<std::size_t>(sim.tcp_frame(a))].name, "tcp");
    ASSERT_EQ(sim.set_state(a, posture(a), VectorXd::Zero(6)), Status::kOk);
    // The TCP pose is the dynamics FK of the model's "tcp" frame.
    semsafe::Data d(sim.model(a));
    semsafe::forward_kinematics(sim.model(a), d, posture(a));
    EXPECT_LT((sim.tcp_pose(a).matrix() - d.frame[static_cast<std::size_t>(sim.tcp_frame(a))].matrix()).norm(), 1e-15);
  }
  // The UR10e stands at x = 1.2 m: its base frame is there.
  EXPECT_NEAR(sim.model(1).base().translation().x(), 1.2, 1e-15);
  EXPECT_EQ(sim.time(), 0.0);
  EXPECT_DOUBLE_EQ(sim.substep_for(0.002), 0.00025);
  EXPECT_DOUBLE_EQ(sim.substep_for(0.001), 0.00025);
  EXPECT_NEAR(sim.substep_for(0.0021), 0.0021 / 9.0, 1e-18);
  ASSERT_EQ(sim.step(), Status::kOk);
  EXPECT_EQ(sim.substeps_taken(), 8u);
  EXPECT_DOUBLE_EQ(sim.time(), 0.002);
}

TEST(CellSimulator, RejectsInvalidSettingsAtConstruction) {
  SimSettings s;
  s.max_substep_s = 2e-3;  // < 1 kHz
  EXPECT_THROW(CellSimulator(cell(), s), semsafe::Error);
  s = SimSettings{};
  s.control_period_s = 0.0;
  EXPECT_THROW(CellSimulator(cell(), s), semsafe::Error);
  ArmSettings a;
  a.viscous_friction = VectorXd::Ones(5);
  EXPECT_THROW(CellSimulator(cell(), SimSettings{}, {a}), semsafe::Error);
  a.viscous_friction = -VectorXd::Ones(6);
  EXPECT_THROW(CellSimulator(cell(), SimSettings{}, {a}), semsafe::Error);
  a = ArmSettings{};
  a.velocity_bandwidth_rad_s = 0.0;
  EXPECT_THROW(CellSimulator(cell(), SimSettings{}, {a}), semsafe::Error);
  EXPECT_THROW(CellSimulator(cell(), SimSettings{}, {ArmSettings{}, ArmSettings{}, ArmSettings{}}), semsafe::Error);
  EXPECT_THROW(CellSimulator(std::vector<Model>{}), semsafe::Error);
}

// --- conservation and convergence --------------------------------------------------------------

// Free swing of both arms (τ = 0, no friction) from a posture with some velocity, for 2 s.
// The arms fall freely and the wrists whip through more than ±2π, so the hard stops are switched off
// (an inelastic stop would remove energy; the stops are tested separately).
double max_energy_drift(Integrator integ, double substep, double* swing = nullptr, double* vmax = nullptr) {
  SimSettings s = settings(integ, substep);
  s.hard_stops = false;
  CellSimulator sim(cell(), s);
  VectorXd qd(6);
  qd << 0.5, -0.3, 0.4, 0.8, -0.6, 1.0;
  for (int a = 0; a < 2; ++a) EXPECT_EQ(sim.set_state(a, posture(a), qd), Status::kOk);
  const double e0 = sim.total_energy();
  double drift = 0.0, emin = 1e300, emax = -1e300;
  for (int k = 0; k < 1000; ++k) {
    EXPECT_EQ(sim.step(0.002), Status::kOk);
    drift = std::max(drift, std::abs(sim.total_energy() - e0));
    for (int a = 0; a < 2; ++a) {
      emin = std::min(emin, sim.kinetic_energy(a));
      emax = std::max(emax, sim.kinetic_energy(a));
    }
  }
  if (swing) *swing = emax - emin;
  if (vmax) *vmax = std::max(sim.events(0).max_velocity_ratio, sim.events(1).max_velocity_ratio);
  return drift;
}

TEST(CellSimulator, Rk4ConservesEnergyInAFreeSwing) {
  double swing = 0.0, vratio = 0.0;
  const double drift = max_energy_drift(Integrator::kRk4, 2.5e-4, &swing, &vratio);
  std::printf("[ sim ] RK4 h=0.25 ms, 2 s free swing of both arms: max |E - E0| = %.3e J (kinetic swing %.1f J, "
              "peak |q̇| %.1f × the velocity limit)\n", drift, swing, vratio);
  EXPECT_GT(swing, 10.0);  // the test is not vacuous: the arms really fall
  EXPECT_LT(drift, 1e-6);
}

TEST(CellSimulator, SemiImplicitEulerEnergyErrorIsBoundedAndFirstOrder) {
  double swing = 0.0;
  const double d1 = max_energy_drift(Integrator::kSemiImplicitEuler, 2.5e-4, &swing);
  const double d2 = max_energy_drift(Integrator::kSemiImplicitEuler, 1.25e-4);
  std::printf("[ sim ] semi-implicit Euler, 2 s free swing: max |E - E0| = %.3e J (h=0.25 ms), %.3e J (h=0.125 ms), "
              "kinetic swing %.1f J\n", d1, d2, swing);
  EXPECT_LT(d1, 0.01 * swing);  // bounded: under 1 % of the energy exchanged
  EXPECT_GT(d1 / d2, 1.6);  // first order: halving h roughly halves the error
  EXPECT_LT(d1 / d2, 2.6);
}

// Final state after 1 s of a torque profile (gravity compensation from the sampled state plus a
// sinusoid), as a function of the substep.
VectorXd final_state(Integrator integ, double substep) {
  SimSettings s = settings(integ, substep);
  s.hard_stops = false;
  CellSimulator sim(cell(), s);
  semsafe::Data d(sim.model(0));
  EXPECT_EQ(sim.set_state(0, posture(0), VectorXd::Constant(6, 0.5)), Status::kOk);
  VectorXd tau(6);
  for (int k = 0; k < 500; ++k) {
    const double t = sim.time();
    tau = semsafe::gravity(sim.model(0), d, sim.q(0));
    for (int j = 0; j < 6; ++j) tau[j] += 5.0 * std::sin(3.0 * t + j);
    EXPECT_EQ(sim.set_torque(0, tau), Status::kOk);
    EXPECT_EQ(sim.step(0.002), Status::kOk);
  }
  VectorXd x(12);
  x << sim.q(0), sim.qd(0);
  return x;
}

TEST(CellSimulator, IntegratorsConvergeAtTheirOrder) {
  // The torque is held per control period (2 ms) whatever the substep, so every run integrates the
  // same piecewise-smooth ODE and the reference is that ODE's solution.
  const VectorXd ref = final_state(Integrator::kRk4, 2.5e-5);
  const double e_rk_a = (final_state(Integrator::kRk4, 1e-3) - ref).cwiseAbs().maxCoeff();
  const double e_rk_b = (final_state(Integrator::kRk4, 5e-4) - ref).cwiseAbs().maxCoeff();
  const double e_eu_a = (final_state(Integrator::kSemiImplicitEuler, 2.5e-4) - ref).cwiseAbs().maxCoeff();
  const double e_eu_b = (final_state(Integrator::kSemiImplicitEuler, 1.25e-4) - ref).cwiseAbs().maxCoeff();
  std::printf("[ sim ] 1 s, |x - x_ref|_max: RK4 %.2e (1 ms) %.2e (0.5 ms) ratio %.1f; Euler %.2e (0.25 ms) %.2e "
              "(0.125 ms) ratio %.2f\n", e_rk_a, e_rk_b, e_rk_a / e_rk_b, e_eu_a, e_eu_b, e_eu_a / e_eu_b);
  EXPECT_GT(e_rk_a / e_rk_b, 12.0);  // 2⁴ = 16
  EXPECT_LT(e_rk_a / e_rk_b, 20.0);
  EXPECT_GT(e_eu_a / e_eu_b, 1.7);  // 2¹
  EXPECT_LT(e_eu_a / e_eu_b, 2.3);
  EXPECT_LT(e_rk_b, 1e-7);
}

TEST(CellSimulator, WorkBookkeepingMatchesEnergyChangeUnderTorqueAndFriction) {
  ArmSettings with_friction;
  with_friction.viscous_friction = VectorXd::Constant(6, 0.8);
  CellSimulator sim(cell(), settings(Integrator::kRk4), {with_friction});
  VectorXd qd = VectorXd::Constant(6, 0.5);
  ASSERT_EQ(sim.set_state(0, posture(0), qd), Status::kOk);
  const double e0 = sim.kinetic_energy(0) + sim.potential_energy(0);
  VectorXd tau(6);
  double worst = 0.0;
  for (int k = 0; k < 500; ++k) {
    for (int j = 0; j < 6; ++j) tau[j] = 8.0 * std::sin(2.0 * sim.time() + j);
    ASSERT_EQ(sim.set_torque(0, tau), Status::kOk);
    ASSERT_EQ(sim.step(0.002), Status::kOk);
    const double e = sim.kinetic_energy(0) + sim.potential_energy(0);
    worst = std::max(worst, std::abs(e - e0 - sim.nonconservative_work(0)));
  }
  std::printf("[ sim ] RK4 with torque + friction, 1 s: max |E - E0 - W| = %.3e J (W = %.2f J)\n", worst,
              sim.nonconservative_work(0));
  EXPECT_LT(worst, 1e-7);
  EXPECT_GT(std::abs(sim.nonconservative_work(0)), 1.0);
}

TEST(CellSimulator, FrictionOnlyDissipates) {
  ArmSettings with_friction;
  with_friction.viscous_friction = VectorXd::Constant(6, 2.0);
  CellSimulator sim(cell(), settings(Integrator::kRk4), {with_friction, with_friction});
  for (int a = 0; a < 2; ++a) ASSERT_EQ(sim.set_state(a, posture(a), VectorXd::Constant(6, 0.7)), Status::kOk);
  double prev = sim.total_energy();
  for (int k = 0; k < 500; ++k) {
    ASSERT_EQ(sim.step(), Status::kOk);
    EXPECT_LE(sim.total_energy(), prev + 1e-9);
    prev = sim.total_energy();
  }
}

// --- closed forms: the physical pendulum --------------------------------------------------------

TEST(CellSimulator, PendulumSmallAnglePeriodAndTrajectory) {
  const Pendulum p;
  CellSimulator sim(std::vector<Model>{p.model()}, settings(Integrator::kRk4));
  const double theta0 = 1e-3;
  ASSERT_EQ(sim.set_state(0, VectorXd::Constant(1, theta0), VectorXd::Zero(1)), Status::kOk);
  const double w = p.omega0();
  double worst = 0.0;
  for (int k = 0; k < 1000; ++k) {
    ASSERT_EQ(sim.step(0.002), Status::kOk);
    worst = std::max(worst, std::abs(sim.q(0)[0] - theta0 * std::cos(w * sim.time())));
  }
  // The linearisation error of sin θ ≈ θ makes the phase drift by ~θ0²/16 ω t: a few 1e-8 rad here.
  std::printf("[ sim ] pendulum θ0 = 1e-3 rad, 2 s: max |θ - θ0 cos ω0 t| = %.2e rad\n", worst);
  EXPECT_LT(worst, 1e-7);
}

TEST(CellSimulator, PendulumLargeAmplitudePeriodMatchesTheEllipticIntegral) {
  const Pendulum p;
  for (double theta0 : {0.5, 2.0, 3.0}) {
    CellSimulator sim(std::vector<Model>{p.model()}, settings(Integrator::kRk4));
    ASSERT_EQ(sim.set_state(0, VectorXd::Constant(1, theta0), VectorXd::Zero(1)), Status::kOk);
    const double T = 4.0 / p.omega0() * ellint_K(std::sin(0.5 * theta0));
    const std::vector<double> tm = maxima_times(sim, 0.001, 3.5 * T);
    ASSERT_GE(tm.size(), 3u);
    const double measured = (tm.back() - tm.front()) / static_cast<double>(tm.size() - 1);
    // Exact energy: at every sample ½ I θ̇² + m g l (1 − cos θ) equals m g l (1 − cos θ0).
    const double e_exact = p.m * p.g * p.l() * (1.0 - std::cos(theta0));
    const double e = 0.5 * p.I_pivot() * sim.qd(0)[0] * sim.qd(0)[0] + p.m * p.g * p.l() * (1.0 - std::cos(sim.q(0)[0]));
    std::printf("[ sim ] pendulum θ0 = %.1f rad: period %.12f s vs elliptic %.12f s (rel %.1e), energy error %.1e J\n",
                theta0, measured, T, std::abs(measured - T) / T, std::abs(e - e_exact));
    EXPECT_LT(std::abs(measured - T) / T, 1e-8);
    EXPECT_LT(std::abs(e - e_exact), 1e-9);
    // Our energy observable uses the model's own potential (zero at the world origin height).
    EXPECT_NEAR(sim.kinetic_energy(0), 0.5 * p.I_pivot() * sim.qd(0)[0] * sim.qd(0)[0], 1e-12);
  }
}

// --- gravity compensation and the external wrench ----------------------------------------------

TEST(CellSimulator, GravityCompensationHoldsStill) {
  CellSimulator sim(cell());
  std::vector<semsafe::Data> data;
  for (int a = 0; a < 2; ++a) {
    ASSERT_EQ(sim.set_state(a, posture(a), VectorXd::Zero(6)), Status::kOk);
    data.emplace_back(sim.model(a));
  }
  const semsafe::Iso3 tcp0 = sim.tcp_pose(0);
  double worst = 0.0;
  for (int k = 0; k < 500; ++k) {  // 1 s; τ = g(q) from the measured q every control period
    for (int a = 0; a < 2; ++a)
      ASSERT_EQ(sim.set_torque(a, semsafe::gravity(sim.model(a), data[static_cast<std::size_t>(a)], sim.q(a))), Status::kOk);
    ASSERT_EQ(sim.step(), Status::kOk);
    for (int a = 0; a < 2; ++a) worst = std::max(worst, (sim.q(a) - posture(a)).cwiseAbs().maxCoeff());
  }
  std::printf("[ sim ] gravity compensation, 1 s: max |q - q0| = %.2e rad\n", worst);
  EXPECT_LT(worst, 1e-9);
  EXPECT_LT((sim.tcp_pose(0).translation() - tcp0.translation()).norm(), 1e-9);
  for (int a = 0; a < 2; ++a) EXPECT_EQ(sim.events(a).accumulated, 0u);
}

TEST(CellSimulator, ExternalWrenchIsBalancedByTheStaticTorque) {
  // The environment pushes on the TCP with w; rnea's wrench argument is the wrench the robot exerts
  // (−w), so τ = rnea(q, 0, 0, tcp, −w) = g − Jᵀw holds the arm still: an independent path (force
  // propagation) against the simulator's Jᵀw.
  CellSimulator sim(cell());
  const Model& m = sim.model(0);
  const int tcp = m.require_frame("tcp");
  Vector6d w;
  w << 10.0, -5.0, 20.0, 1.0, 0.5, -0.3;
  ASSERT_EQ(sim.set_state(0, posture(0), VectorXd::Zero(6)), Status::kOk);
  ASSERT_EQ(sim.set_external_wrench(0, tcp, w), Status::kOk);
  semsafe::Data d(m);
  const VectorXd z = VectorXd::Zero(6);
  const VectorXd tau = semsafe::rnea(m, d, posture(0), z, z, tcp, -w);
  ASSERT_EQ(sim.set_torque(0, tau), Status::kOk);
  for (int k = 0; k < 250; ++k) ASSERT_EQ(sim.step(), Status::kOk);
  const double held = (sim.q(0) - posture(0)).cwiseAbs().maxCoeff();
  EXPECT_LT(held, 1e-9);
  // Without the balancing term the wrench moves the arm.
  ASSERT_EQ(sim.set_torque(0, semsafe::gravity(m, d, sim.q(0))), Status::kOk);
  for (int k = 0; k < 50; ++k) ASSERT_EQ(sim.step(), Status::kOk);
  EXPECT_GT((sim.q(0) - posture(0)).cwiseAbs().maxCoeff(), 1e-4);
  ASSERT_EQ(sim.clear_external_wrench(0), Status::kOk);
  EXPECT_EQ(sim.set_external_wrench(0, 10000, w), Status::kOutOfRange);
}

// --- actuation models --------------------------------------------------------------------------

TEST(CellSimulator, TorqueCommandsAreClampedAndFlagged) {
  CellSimulator sim(cell());
  VectorXd tau(6);
  tau << 1000.0, -1000.0, 10.0, 29.0, -28.5, 0.0;
  ASSERT_EQ(sim.set_torque(0, tau), Status::kOk);
  VectorXd expect(6);
  expect << 150.0, -150.0, 10.0, 28.0, -28.0, 0.0;  // UR5e: 150, 150, 150, 28, 28, 28 N·m
  EXPECT_EQ(sim.torque_command(0), expect);
  ASSERT_EQ(sim.step(), Status::kOk);
  EXPECT_EQ(sim.applied_torque(0), expect);
  EXPECT_TRUE(sim.events(0).last_step & semsafe::sim::kTorqueClamped);
  EXPECT_EQ(sim.events(0).torque_clamps, 4u);
  ASSERT_EQ(sim.set_torque(1, VectorXd::Constant(6, -400.0)), Status::kOk);
  VectorXd expect10(6);
  expect10 << -330.0, -330.0, -150.0, -56.0, -56.0, -56.0;  // UR10e
  EXPECT_EQ(sim.torque_command(1), expect10);
  // Within limits: applied as is, no flag in the next step.
  ASSERT_EQ(sim.set_torque(0, VectorXd::Constant(6, 1.0)), Status::kOk);
  ASSERT_EQ(sim.step(), Status::kOk);
  EXPECT_EQ(sim.applied_torque(0), VectorXd::Constant(6, 1.0));
  EXPECT_FALSE(sim.events(0).last_step & semsafe::sim::kTorqueClamped);
  EXPECT_TRUE(sim.events(0).accumulated & semsafe::sim::kTorqueClamped);
}

TEST(CellSimulator, VelocityLoopReachesTheCommandWithItsTimeConstant) {
  ArmSettings vel;
  vel.mode = ActuationMode::kVelocity;
  CellSimulator sim(cell(), SimSettings{}, {vel});
  ASSERT_EQ(sim.set_state(0, posture(0), VectorXd::Zero(6)), Status::kOk);
  const double tc = 1.0 / vel.velocity_bandwidth_rad_s;  // 20 ms, documented in sim.hpp
  VectorXd cmd(6);
  cmd << 0.1, -0.1, 0.08, 0.1, -0.05, 0.1;  // ω_v · |cmd| ≤ 5 rad/s² < 10: not acceleration-limited
  ASSERT_EQ(sim.set_velocity_command(0, cmd), Status::kOk);
  const double period = 0.001;
  double err_at_tc = -1.0;
  VectorXd prev = sim.qd(0);
  double max_acc = 0.0;
  for (int k = 1; k <= 200; ++k) {
    ASSERT_EQ(sim.step(period), Status::kOk);
    max_acc = std::max(max_acc, ((sim.qd(0) - prev) / period).cwiseAbs().maxCoeff());
    prev = sim.qd(0);
    if (k == static_cast<int>(std::lround(tc / period))) {
      // First order: q̇(τ) = (1 − e⁻¹) q̇_cmd.
      err_at_tc = ((sim.qd(0) - (1.0 - std::exp(-1.0)) * cmd).cwiseAbs().array() / cmd.cwiseAbs().array()).maxCoeff();
    }
  }
  std::printf("[ sim ] velocity loop (ω_v = 50 rad/s): at t = τ relative error vs 1 - e^-1: %.2e; max |q̈| %.2f rad/s²\n",
              err_at_tc, max_acc);
  EXPECT_LT(err_at_tc, 1e-6);  // the inner loop is continuous-time: exact up to RK4's error
  EXPECT_LT(((sim.qd(0) - cmd).cwiseAbs().array() / cmd.cwiseAbs().array()).maxCoeff(), 1e-3);  // 10 τ
  EXPECT_LE(max_acc, 5.0 + 1e-6);
  EXPECT_EQ(sim.events(0).accumulated & semsafe::sim::kAccelerationLimited, 0u);
}

TEST(CellSimulator, VelocityLoopRespectsAccelerationAndVelocityLimits) {
  ArmSettings vel;
  vel.mode = ActuationMode::kVelocity;
  CellSimulator sim(cell(), SimSettings{}, {vel});
  ASSERT_EQ(sim.set_state(0, posture(0), VectorXd::Zero(6)), Status::kOk);
  VectorXd cmd = VectorXd::Constant(6, 5.0);  // above the 3.14 rad/s limit
  ASSERT_EQ(sim.set_velocity_command(0, cmd), Status::kOk);
  EXPECT_TRUE(sim.events(0).accumulated & semsafe::sim::kVelocityCommandClamped);
  EXPECT_NEAR(sim.velocity_command(0).maxCoeff(), M_PI, 1e-12);
  const double amax = sim.model(0).link(0).limits.acceleration_max;
  double max_acc = 0.0;
  VectorXd prev = sim.qd(0);
  for (int k = 0; k < 250; ++k) {  // 0.5 s: π / 10 rad/s² = 0.31 s of ramp, then the exponential tail
    ASSERT_EQ(sim.step(), Status::kOk);
    max_acc = std::max(max_acc, ((sim.qd(0) - prev) / 0.002).cwiseAbs().maxCoeff());
    prev = sim.qd(0);
    EXPECT_LE(sim.qd(0).cwiseAbs().maxCoeff(), M_PI * (1 + 1e-12));
  }
  EXPECT_LE(max_acc, amax * (1 + 1e-6));
  EXPECT_GT(max_acc, 0.99 * amax);
  EXPECT_TRUE(sim.events(0).accumulated & semsafe::sim::kAccelerationLimited);
  EXPECT_LT((sim.qd(0) - sim.velocity_command(0)).cwiseAbs().maxCoeff(), 0.05);
  EXPECT_EQ(sim.events(0).position_limit_hits, 0u);
}

TEST(CellSimulator, PositionStreamingTracksWithoutOvershoot) {
  ArmSettings pos;
  pos.mode = ActuationMode::kPosition;
  CellSimulator sim(cell(), SimSettings{}, {pos});
  ASSERT_EQ(sim.set_state(0, posture(0), VectorXd::Zero(6)), Status::kOk);
  VectorXd target = posture(0);
  target.array() += 0.02;
  ASSERT_EQ(sim.set_position_command(0, target), Status::kOk);
  double overshoot = 0.0;
  for (int k = 0; k < 250; ++k) {
    ASSERT_EQ(sim.step(), Status::kOk);
    overshoot = std::max(overshoot, (sim.q(0) - target).maxCoeff());
  }
  EXPECT_LT((sim.q(0) - target).cwiseAbs().maxCoeff(), 1e-6);  // critically damped, ω_p = 40 rad/s
  EXPECT_LT(overshoot, 1e-9);
  // A command outside the range is clamped into it.
  VectorXd far = VectorXd::Constant(6, 100.0);
  ASSERT_EQ(sim.set_position_command(0, far), Status::kOk);
  EXPECT_EQ(sim.position_command(0), sim.model(0).position_max());
  EXPECT_TRUE(sim.events(0).accumulated & semsafe::sim::kPositionCommandClamped);
}

TEST(CellSimulator, PositionStreamingFollowsAMovingTargetWithFeedForward) {
  ArmSettings pos;
  pos.mode = ActuationMode::kPosition;
  CellSimulator sim(cell(), SimSettings{}, {pos});
  const VectorXd q0 = posture(0);
  ASSERT_EQ(sim.set_state(0, q0, VectorXd::Constant(6, 0.2)), Status::kOk);  // q̇(0) = q̇_ff(0)
  VectorXd q_cmd(6), qd_ff(6);
  double worst = 0.0;
  for (int k = 0; k < 1000; ++k) {  // 500 Hz streaming, 2 s
    const double t = sim.time() + 0.002;  // the target at the end of the coming period
    q_cmd = q0.array() + 0.2 * std::sin(t);
    qd_ff = VectorXd::Constant(6, 0.2 * std::cos(t));
    ASSERT_EQ(sim.set_position_command(0, q_cmd, qd_ff), Status::kOk);
    ASSERT_EQ(sim.step(), Status::kOk);
    if (sim.time() > 0.2) worst = std::max(worst, (sim.q(0) - q_cmd).cwiseAbs().maxCoeff());
  }
  // Without acceleration feed-forward the lag is about |q̈_ref| / ω_p² = 0.2 / 1600 rad, plus the
  // 2 ms sample-and-hold of the target.
  std::printf("[ sim ] position streaming of a 0.2 rad sinusoid: max tracking error %.2e rad\n", worst);
  EXPECT_LT(worst, 1e-3);
}

TEST(CellSimulator, WrongModeCommandsAreRejected) {
  CellSimulator sim(cell());
  EXPECT_EQ(sim.set_velocity_command(0, VectorXd::Zero(6)), Status::kWrongMode);
  EXPECT_EQ(sim.set_position_command(0, VectorXd::Zero(6)), Status::kWrongMode);
  EXPECT_EQ(sim.events(0).rejected_commands, 2u);
  ASSERT_EQ(sim.set_mode(0, ActuationMode::kVelocity), Status::kOk);
  EXPECT_EQ(sim.set_torque(0, VectorXd::Zero(6)), Status::kWrongMode);
  EXPECT_EQ(sim.set_velocity_command(0, VectorXd::Zero(6)), Status::kOk);
  EXPECT_EQ(sim.set_mode(7, ActuationMode::kVelocity), Status::kInvalidArm);
}

// --- hard stops --------------------------------------------------------------------------------

TEST(CellSimulator, HardStopsClampPositionZeroVelocityAndAreDetected) {
  const Pendulum p;
  const double range = 0.3;
  CellSimulator sim(std::vector<Model>{p.model(false, range)}, settings(Integrator::kRk4));
  ASSERT_EQ(sim.set_state(0, VectorXd::Zero(1), VectorXd::Constant(1, 3.0)), Status::kOk);  // would swing to ~0.9 rad
  bool hit_seen = false;
  for (int k = 0; k < 1000; ++k) {
    ASSERT_EQ(sim.step(), Status::kOk);
    EXPECT_LE(std::abs(sim.q(0)[0]), range);
    if (sim.events(0).last_step & semsafe::sim::kPositionLimitHit) {
      hit_seen = true;
      EXPECT_LE(sim.qd(0)[0] * sim.q(0)[0], 0.0);  // no velocity into the stop after it engaged
    }
  }
  EXPECT_TRUE(hit_seen);
  EXPECT_GT(sim.events(0).position_limit_hits, 0u);
  EXPECT_GT(sim.events(0).max_limit_penetration, 0.0);
  // Energy left after the inelastic stops: the pendulum now swings within the range.
  EXPECT_LT(sim.total_energy(), p.m * p.g * p.l() * (1.0 - std::cos(range)) - p.m * p.g * p.l() + 1e-9);
  // With hard stops off the same motion leaves the range, and is still reported as a ratio.
  SimSettings off = settings(Integrator::kRk4);
  off.hard_stops = false;
  CellSimulator free_sim(std::vector<Model>{p.model(false, range)}, off);
  ASSERT_EQ(free_sim.set_state(0, VectorXd::Zero(1), VectorXd::Constant(1, 3.0)), Status::kOk);
  double qmax = 0.0;
  for (int k = 0; k < 200; ++k) {
    ASSERT_EQ(free_sim.step(), Status::kOk);
    qmax = std::max(qmax, std::abs(free_sim.q(0)[0]));
  }
  EXPECT_GT(qmax, 0.7);
  EXPECT_EQ(free_sim.events(0).position_limit_hits, 0u);
}

TEST(CellSimulator, VelocityAboveTheLimitIsFlagged) {
  CellSimulator sim(cell());
  ASSERT_EQ(sim.set_state(0, posture(0), VectorXd::Constant(6, 3.2)), Status::kOk);  // > 3.1416 rad/s
  ASSERT_EQ(sim.step(), Status::kOk);
  EXPECT_TRUE(sim.events(0).last_step & semsafe::sim::kVelocityLimitExceeded);
  EXPECT_GT(sim.events(0).max_velocity_ratio, 1.0);
  sim.clear_events();
  EXPECT_EQ(sim.events(0).accumulated, 0u);
}

// --- bad input ---------------------------------------------------------------------------------

TEST(CellSimulator, NonFiniteAndMissizedInputIsRejectedAndThePreviousCommandKept) {
  CellSimulator sim(cell());
  ASSERT_EQ(sim.set_state(0, posture(0), VectorXd::Zero(6)), Status::kOk);
  const VectorXd good = VectorXd::Constant(6, 2.0);
  ASSERT_EQ(sim.set_torque(0, good), Status::kOk);
  VectorXd bad = good;
  bad[3] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(sim.set_torque(0, bad), Status::kNotFinite);
  bad[3] = std::numeric_limits<double>::infinity();
  EXPECT_EQ(sim.set_torque(0, bad), Status::kNotFinite);
  EXPECT_EQ(sim.set_torque(0, VectorXd::Zero(5)), Status::kSizeMismatch);
  EXPECT_EQ(sim.set_torque(2, good), Status::kInvalidArm);
  EXPECT_EQ(sim.set_torque(-1, good), Status::kInvalidArm);
  EXPECT_EQ(sim.torque_command(0), good);
  EXPECT_EQ(sim.events(0).rejected_commands, 3u);
  EXPECT_TRUE(sim.events(0).accumulated & semsafe::sim::kCommandRejected);
  for (int k = 0; k < 10; ++k) ASSERT_EQ(sim.step(), Status::kOk);
  EXPECT_TRUE(sim.q(0).allFinite() && sim.qd(0).allFinite() && sim.qdd(0).allFinite());
  EXPECT_EQ(sim.applied_torque(0), good);

  // Velocity mode: NaN command rejected, previous command kept.
  ASSERT_EQ(sim.set_mode(1, ActuationMode::kVelocity), Status::kOk);
  const VectorXd vgood = VectorXd::Constant(6, 0.1);
  ASSERT_EQ(sim.set_velocity_command(1, vgood), Status::kOk);
  VectorXd vbad = vgood;
  vbad[0] = -std::numeric_limits<double>::infinity();
  EXPECT_EQ(sim.set_velocity_command(1, vbad), Status::kNotFinite);
  EXPECT_EQ(sim.velocity_command(1), vgood);
  ASSERT_EQ(sim.set_mode(1, ActuationMode::kPosition), Status::kOk);
  VectorXd ff = VectorXd::Zero(6);
  ff[2] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(sim.set_position_command(1, sim.q(1), ff), Status::kNotFinite);

  // State, time, period, gains, friction, wrench.
  VectorXd qbad = posture(0);
  qbad[1] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(sim.set_state(0, qbad, VectorXd::Zero(6)), Status::kNotFinite);
  EXPECT_EQ(sim.set_state(0, VectorXd::Constant(6, 7.0), VectorXd::Zero(6)), Status::kOutOfRange);
  EXPECT_EQ(sim.set_state(0, posture(0), VectorXd::Zero(3)), Status::kSizeMismatch);
  const VectorXd q_before = sim.q(0);
  EXPECT_EQ(sim.step(std::numeric_limits<double>::quiet_NaN()), Status::kNotFinite);
  EXPECT_EQ(sim.step(-0.002), Status::kInvalidArgument);
  EXPECT_EQ(sim.step(0.0), Status::kInvalidArgument);
  EXPECT_EQ(sim.q(0), q_before);
  EXPECT_EQ(sim.set_time(std::numeric_limits<double>::infinity()), Status::kNotFinite);
  EXPECT_EQ(sim.set_velocity_bandwidth(0, -1.0), Status::kInvalidArgument);
  EXPECT_EQ(sim.set_position_gains(0, 10.0, std::numeric_limits<double>::quiet_NaN()), Status::kNotFinite);
  EXPECT_EQ(sim.set_viscous_friction(0, VectorXd::Constant(6, -1.0)), Status::kInvalidArgument);
  Vector6d wbad = Vector6d::Zero();
  wbad[4] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(sim.set_external_wrench(0, sim.tcp_frame(0), wbad), Status::kNotFinite);
  EXPECT_STREQ(semsafe::sim::status_string(Status::kNotFinite), "non-finite input");
}

TEST(CellSimulator, ANonFiniteStateIsNeverWrittenTheStepIsUndone) {
  // A finite but absurd wrench (1e308 N) overflows q̈ · h: the guard must undo the step.
  CellSimulator sim(cell());
  ASSERT_EQ(sim.set_state(0, posture(0), VectorXd::Zero(6)), Status::kOk);
  Vector6d w = Vector6d::Zero();
  w[2] = 1e308;
  ASSERT_EQ(sim.set_external_wrench(0, sim.tcp_frame(0), w), Status::kOk);
  EXPECT_EQ(sim.step(), Status::kNumericalFailure);
  EXPECT_EQ(sim.q(0), posture(0));
  EXPECT_EQ(sim.qd(0), VectorXd::Zero(6));
  EXPECT_TRUE(sim.events(0).last_step & semsafe::sim::kNumericalFailure);
  EXPECT_EQ(sim.events(1).last_step & semsafe::sim::kNumericalFailure, 0u);  // the other arm stepped normally
  ASSERT_EQ(sim.clear_external_wrench(0), Status::kOk);
  EXPECT_EQ(sim.step(), Status::kOk);
  EXPECT_TRUE(sim.q(0).allFinite());
}

// --- real-time properties ----------------------------------------------------------------------

TEST(CellSimulator, StepAndCommandsAllocateNothing) {
  ASSERT_TRUE(semsafe::testing::interposer_active());
  for (Integrator integ : {Integrator::kRk4, Integrator::kSemiImplicitEuler}) {
    ArmSettings vel, pos;
    vel.mode = ActuationMode::kVelocity;
    vel.viscous_friction = VectorXd::Constant(6, 0.5);
    pos.mode = ActuationMode::kPosition;
    CellSimulator sim(cell(), settings(integ), {vel, pos});
    CellSimulator torque_sim(cell(), settings(integ));
    for (int a = 0; a < 2; ++a) {
      ASSERT_EQ(sim.set_state(a, posture(a), VectorXd::Zero(6)), Status::kOk);
      ASSERT_EQ(torque_sim.set_state(a, posture(a), VectorXd::Zero(6)), Status::kOk);
    }
    const VectorXd vcmd = VectorXd::Constant(6, 0.3), qcmd = posture(1), tau = VectorXd::Constant(6, 200.0);
    const VectorXd zero = VectorXd::Zero(6);
    VectorXd nan = tau;
    nan[0] = std::numeric_limits<double>::quiet_NaN();
    Vector6d w;
    w << 1, 2, 3, 0.1, 0.2, 0.3;
    ASSERT_EQ(sim.step(), Status::kOk);  // warm-up
    std::uint64_t allocs = 0;
    {
      semsafe::testing::AllocationScope scope;
      for (int k = 0; k < 50; ++k) {
        (void)sim.set_velocity_command(0, vcmd);
        (void)sim.set_position_command(1, qcmd, vcmd);
        (void)sim.set_external_wrench(0, sim.tcp_frame(0), w);
        (void)sim.step();
        (void)torque_sim.set_torque(0, tau);
        (void)torque_sim.set_torque(1, nan);
        (void)torque_sim.step();
        (void)sim.tcp_pose(0);
        (void)sim.total_energy();
      }
      (void)sim.set_mode(0, ActuationMode::kTorque);
      (void)sim.set_state(1, qcmd, zero);
      (void)sim.step(0.0021);
      allocs = scope.allocations();
    }
    EXPECT_EQ(allocs, 0u) << (integ == Integrator::kRk4 ? "RK4" : "semi-implicit Euler");
    EXPECT_TRUE(sim.q(0).allFinite() && torque_sim.q(1).allFinite());
  }
}

}  // namespace

namespace {

// The stacked state and command API against the per-arm API on a twin simulator: the same state
// in, the same trajectory out, bit for bit; the layout matches the cell's models.
TEST(Stacked, MatchesThePerArmApi) {
  CellSimulator a(cell()), b(cell());
  const semsafe::JointLayout& L = a.layout();
  ASSERT_EQ(L.arms(), 2);
  ASSERT_EQ(L.dof(), 12);
  for (int arm = 0; arm < 2; ++arm) {
    EXPECT_EQ(L.offset(arm), 6 * arm);
    EXPECT_EQ(L.dof(arm), cell().robots[static_cast<std::size_t>(arm)].model.dof());
    for (int j = 0; j < 6; ++j) {
      const auto& lim = cell().robots[static_cast<std::size_t>(arm)].model.link(j).limits;
      EXPECT_EQ(L.position_max()[6 * arm + j], lim.position_max);
      EXPECT_EQ(L.torque_max()[6 * arm + j], lim.torque_max);
      EXPECT_EQ(L.arm_of(6 * arm + j), arm);
    }
  }
  VectorXd q(12), qd(12);
  q << posture(0), posture(1);
  qd = VectorXd::LinSpaced(12, -0.3, 0.4);
  ASSERT_EQ(a.set_state(q, qd), Status::kOk);
  for (int arm = 0; arm < 2; ++arm) ASSERT_EQ(b.set_state(arm, q.segment(6 * arm, 6), qd.segment(6 * arm, 6)), Status::kOk);
  VectorXd u = VectorXd::LinSpaced(12, -5.0, 5.0);
  for (int k = 0; k < 20; ++k) {
    ASSERT_EQ(a.set_command(u), Status::kOk);
    for (int arm = 0; arm < 2; ++arm) ASSERT_EQ(b.set_torque(arm, u.segment(6 * arm, 6)), Status::kOk);
    a.step(0.002);
    b.step(0.002);
  }
  VectorXd qa(12), qda(12);
  a.get_state(qa, qda);
  for (int arm = 0; arm < 2; ++arm) {
    EXPECT_EQ(qa.segment(6 * arm, 6), b.q(arm));
    EXPECT_EQ(qda.segment(6 * arm, 6), b.qd(arm));
  }
  // bad stacked input changes nothing
  VectorXd bad = q;
  bad[7] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(a.set_state(bad, qd), Status::kNotFinite);
  bad[7] = L.position_max()[7] + 0.1;
  EXPECT_EQ(a.set_state(bad, qd), Status::kOutOfRange);
  EXPECT_EQ(a.set_state(q.head(6), qd.head(6)), Status::kSizeMismatch);
  EXPECT_EQ(a.set_command(u.head(6)), Status::kSizeMismatch);
  VectorXd qa2(12), qda2(12);
  a.get_state(qa2, qda2);
  EXPECT_EQ(qa2, qa);
}

}  // namespace
