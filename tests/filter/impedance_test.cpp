// The eq 5 impedance setpoint shaper: against closed-form responses of the continuous model, an
// independent RK4 integration, bad input, allocation, and in closed loop with the filter.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "alloc_counter.hpp"
#include "filter_test_util.hpp"
#include "semsafe/dynamics.hpp"
#include "semsafe/error.hpp"
#include "semsafe/impedance.hpp"

namespace {

using namespace semsafe;

ImpedanceParams params(double m, double c, double k) {
  ImpedanceParams p;
  p.mass = Vec3::Constant(m);
  p.damping = Vec3::Constant(c);
  p.stiffness = Vec3::Constant(k);
  return p;
}

// Step response from rest at x = 0 to a constant force difference f = F_d − F with x_d = 0:
// m ẍ + c ẋ + k x = f. Closed forms for the under-, critically and over-damped cases.
double step_response(double m, double c, double k, double f, double t) {
  const double wn = std::sqrt(k / m), zeta = c / (2.0 * std::sqrt(k * m)), xs = f / k;
  if (zeta < 1.0) {
    const double wd = wn * std::sqrt(1.0 - zeta * zeta);
    return xs * (1.0 - std::exp(-zeta * wn * t) * (std::cos(wd * t) + zeta / std::sqrt(1.0 - zeta * zeta) * std::sin(wd * t)));
  }
  if (zeta == 1.0) return xs * (1.0 - std::exp(-wn * t) * (1.0 + wn * t));
  const double r1 = -wn * (zeta - std::sqrt(zeta * zeta - 1.0)), r2 = -wn * (zeta + std::sqrt(zeta * zeta - 1.0));
  return xs * (1.0 + (r2 * std::exp(r1 * t) - r1 * std::exp(r2 * t)) / (r1 - r2));
}

TEST(Impedance, StepResponseMatchesTheClosedForm) {
  struct Case { double m, c, k; };
  for (const Case cs : {Case{2.0, 4.0, 50.0}, Case{2.0, 20.0, 50.0}, Case{2.0, 60.0, 50.0}}) {  // ζ = 0.2, 1, 3
    ImpedanceShaper sh(params(cs.m, cs.c, cs.k), 0.002);
    const Vec3 f(10.0, -5.0, 2.0);
    double worst = 0.0;
    for (int n = 1; n <= 1500; ++n) {  // 3 s
      ASSERT_TRUE(sh.step(Vec3::Zero(), Vec3::Zero(), Vec3::Zero(), f));
      for (int i = 0; i < 3; ++i) worst = std::max(worst, std::abs(sh.position()[i] - step_response(cs.m, cs.c, cs.k, f[i], 0.002 * n)));
    }
    std::printf("m %.0f c %.0f k %.0f: worst |x_s − closed form| over 3 s %.2e m\n", cs.m, cs.c, cs.k, worst);
    EXPECT_LT(worst, 1e-12);
  }
}

TEST(Impedance, MassDamperReachesTheForceOverDampingVelocity) {
  // k = 0: m v̇ + c (v − ẋ_d) = f  →  v(t) = f/c (1 − e^{−ct/m}) with ẋ_d = 0
  const double m = 3.0, c = 30.0, f = 6.0;
  ImpedanceShaper sh(params(m, c, 0.0), 0.002);
  double worst = 0.0;
  for (int n = 1; n <= 1000; ++n) {
    ASSERT_TRUE(sh.step(Vec3::Zero(), Vec3::Zero(), Vec3(-f, 0, 0), Vec3::Zero()));  // F = −f: F_d − F = f
    worst = std::max(worst, std::abs(sh.velocity().x() - f / c * (1.0 - std::exp(-c * 0.002 * n / m))));
  }
  EXPECT_LT(worst, 1e-13);
}

// Time-varying nominal trajectory and force: against RK4 of the continuous model with the same
// held inputs (100 substeps per period), an independent integrator.
TEST(Impedance, TracksAMovingSetpointLikeAnIndependentIntegrator) {
  const ImpedanceParams p = params(1.5, 25.0, 300.0);
  const double T = 0.002;
  ImpedanceShaper sh(p, T);
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0.0, 2.0);
  Vec3 x = Vec3::Zero(), v = Vec3::Zero();
  double worst = 0.0;
  for (int n = 0; n < 2000; ++n) {
    const double t = T * n;
    const Vec3 xd(0.3 * std::sin(2.0 * t), 0.1 * t, 0.05 * std::cos(5.0 * t));
    const Vec3 vd(0.6 * std::cos(2.0 * t), 0.1, -0.25 * std::sin(5.0 * t));
    const Vec3 F(noise(rng), noise(rng), 5.0 + noise(rng)), Fd(0.0, 0.0, 5.0);
    ASSERT_TRUE(sh.step(xd, vd, F, Fd));
    const int sub = 100;
    const double h = T / sub;
    for (int s = 0; s < sub; ++s) {
      auto acc = [&](const Vec3& xx, const Vec3& vv) {
        return Vec3(((p.damping.array() * (vd - vv).array()) + p.stiffness.array() * (xd - xx).array() + (Fd - F).array()) / p.mass.array());
      };
      const Vec3 k1x = v, k1v = acc(x, v);
      const Vec3 k2x = v + 0.5 * h * k1v, k2v = acc(x + 0.5 * h * k1x, v + 0.5 * h * k1v);
      const Vec3 k3x = v + 0.5 * h * k2v, k3v = acc(x + 0.5 * h * k2x, v + 0.5 * h * k2v);
      const Vec3 k4x = v + h * k3v, k4v = acc(x + h * k3x, v + h * k3v);
      x += h / 6.0 * (k1x + 2 * k2x + 2 * k3x + k4x);
      v += h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v);
    }
    worst = std::max(worst, (sh.position() - x).cwiseAbs().maxCoeff());
  }
  EXPECT_LT(worst, 1e-10);
  // with F = F_d the setpoint follows a ramp with no steady-state error beyond the hold lag (ẋ_d
  // enters through the damper): e = x_s − x_d → within v·T
  ImpedanceShaper ramp(p, T);
  for (int n = 0; n < 3000; ++n) ASSERT_TRUE(ramp.step(Vec3(0.1 * T * n, 0, 0), Vec3(0.1, 0, 0), Vec3::Zero(), Vec3::Zero()));
  EXPECT_LT(std::abs(ramp.position().x() - 0.1 * T * 3000), 0.1 * T);
}

TEST(Impedance, RejectsBadParametersAndInput) {
  EXPECT_THROW(ImpedanceShaper(params(0.0, 1.0, 1.0), 0.002), Error);
  EXPECT_THROW(ImpedanceShaper(params(1.0, -1.0, 1.0), 0.002), Error);
  EXPECT_THROW(ImpedanceShaper(params(1.0, 1.0, -1.0), 0.002), Error);
  EXPECT_THROW(ImpedanceShaper(params(1.0, std::nan(""), 1.0), 0.002), Error);
  EXPECT_THROW(ImpedanceShaper(params(1.0, 1.0, 1.0), 0.0), Error);
  try {
    ImpedanceShaper(params(1.0, 1.0, -2.0), 0.002);
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::kInvalidArgument);
    EXPECT_NE(std::string(e.what()).find("stiffness.x"), std::string::npos) << e.what();
  }
  ImpedanceShaper sh(params(1.0, 10.0, 100.0), 0.002);
  ASSERT_TRUE(sh.reset(Vec3(0.1, 0.2, 0.3)));
  const double nan = std::nan("");
  EXPECT_FALSE(sh.step(Vec3(nan, 0, 0), Vec3::Zero(), Vec3::Zero(), Vec3::Zero()));
  EXPECT_FALSE(sh.step(Vec3::Zero(), Vec3::Zero(), Vec3(0, INFINITY, 0), Vec3::Zero()));
  EXPECT_FALSE(sh.reset(Vec3(nan, 0, 0)));
  EXPECT_EQ(sh.position(), Vec3(0.1, 0.2, 0.3));  // state kept
  EXPECT_EQ(sh.velocity(), Vec3::Zero());
}

TEST(Impedance, StepAllocatesNothing) {
  ASSERT_TRUE(semsafe::testing::interposer_active());
  ImpedanceShaper sh(params(1.0, 10.0, 100.0), 0.002);
  semsafe::testing::AllocationScope scope;
  for (int n = 0; n < 1000; ++n) sh.step(Vec3(0.01 * n, 0, 0), Vec3::Zero(), Vec3(1, 2, 3), Vec3::Zero());
  const TaskTarget t = sh.target(Mat3::Identity());
  EXPECT_EQ(scope.allocations(), 0u);
  EXPECT_TRUE(t.active);
}

// In closed loop: the shaper's setpoint drives the velocity-level filter; under a constant
// measured contact force the UR5e's TCP settles at x_d + (F_d − F)/k, the compliant offset.
TEST(Impedance, FilteredArmSettlesAtTheCompliantOffset) {
  const Cell cell = semsafe::testing::dual_cell();
  FilterSettings s;
  CellFilter f(cell, FilterLevel::kVelocity, s, semsafe::testing::cell_environment());
  semsafe::testing::Plant plant(cell, FilterLevel::kVelocity, s.period_s);
  plant.q.resize(12);
  for (int a = 0; a < 2; ++a) plant.q.segment(6 * a, 6) << 0.0, -1.6, 1.6, -1.6, -1.6, 0.0;
  plant.qd = Eigen::VectorXd::Zero(12);
  const Model& m = cell.robots[0].model;
  Data d(m);
  forward_kinematics(m, d, plant.q.segment(0, 6));
  const Iso3 tcp0 = d.frame[static_cast<std::size_t>(m.require_frame("tcp"))];
  const ImpedanceParams p = params(2.0, 80.0, 800.0);
  ImpedanceShaper sh(p, s.period_s);
  ASSERT_TRUE(sh.reset(tcp0.translation()));
  const Vec3 xd = tcp0.translation() + Vec3(0.05, 0.0, 0.0), F(0.0, 0.0, 24.0);  // pushes down 24 N harder than desired
  Nominal nom;
  nom.targets.resize(2);
  Eigen::VectorXd cmd(12);
  for (int k = 0; k < 3000; ++k) {  // 6 s
    ASSERT_TRUE(sh.step(xd, Vec3::Zero(), F, Vec3::Zero()));
    nom.targets[0] = sh.target(tcp0.linear());
    ASSERT_EQ(f.step(plant.q, plant.qd, nom, cmd), StepStatus::kOk);
    plant.step(cmd);
  }
  forward_kinematics(m, d, plant.q.segment(0, 6));
  const Vec3 expected = xd - F.cwiseQuotient(p.stiffness);  // 3 cm up from x_d
  const double err = (d.frame[static_cast<std::size_t>(m.require_frame("tcp"))].translation() - expected).norm();
  std::printf("TCP vs x_d + (F_d − F)/k: %.2e m (offset %.3f m)\n", err, (expected - xd).norm());
  EXPECT_LT(err, 1e-3);
}

}  // namespace
