// Dynamics against independent references: Orocos KDL (FK, Jacobian, RNEA with external wrench,
// gravity, Coriolis, M), finite differences (J, J̇q̇, Christoffel-consistent C, Ṁ − 2C skew),
// closed-form identities of the operational-space terms, energy conservation of a free swing, and
// an allocation counter on every algorithm.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <kdl/chaindynparam.hpp>
#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainidsolver_recursive_newton_euler.hpp>
#include <kdl/chainjnttojacsolver.hpp>
#include <random>

#include "alloc_counter.hpp"
#include "kdl_chain.hpp"
#include "semsafe/dynamics.hpp"
#include "paths.hpp"

namespace {

using semsafe::Data;
using semsafe::Model;
using semsafe::testing::model_path;

constexpr int kStates = 1000;

struct ArmCase {
  std::string robot;
  std::string tool;  // empty = bare arm
};

std::ostream& operator<<(std::ostream& os, const ArmCase& c) { return os << c.robot << (c.tool.empty() ? "" : "+" + c.tool); }

Model load(const ArmCase& c) {
  Model m = Model::from_json_file(model_path("robots/" + c.robot + ".json"));
  if (!c.tool.empty()) m = m.with_tool(semsafe::load_tool_json_file(model_path("tools/" + c.tool + ".json")));
  return m;
}

KDL::JntArray to_kdl(const Eigen::VectorXd& v) {
  KDL::JntArray a(static_cast<unsigned>(v.size()));
  a.data = v;
  return a;
}

Eigen::VectorXd random_q(const Model& m, std::mt19937& rng) {
  Eigen::VectorXd q(m.dof());
  for (int j = 0; j < m.dof(); ++j) {
    const auto& l = m.link(j).limits;
    const double lo = std::max(l.position_min, -M_PI), hi = std::min(l.position_max, M_PI);
    q[j] = std::uniform_real_distribution<double>(lo, hi)(rng);
  }
  return q;
}

Eigen::VectorXd random_vec(int n, double scale, std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-scale, scale);
  Eigen::VectorXd v(n);
  for (int j = 0; j < n; ++j) v[j] = u(rng);
  return v;
}

class DynamicsVsKdl : public ::testing::TestWithParam<ArmCase> {};

TEST_P(DynamicsVsKdl, MatchesKdlAtRandomStates) {
  const ArmCase c = GetParam();
  const Model model = load(c);
  Data data(model);
  const KDL::Chain chain = semsafe::testing::kdl_chain_from_json(model_path("robots/" + c.robot + ".json"),
                                                                 c.tool.empty() ? "" : model_path("tools/" + c.tool + ".json"));
  ASSERT_EQ(static_cast<int>(chain.getNrOfJoints()), model.dof());
  KDL::ChainFkSolverPos_recursive fk(chain);
  KDL::ChainJntToJacSolver jac(chain);
  KDL::ChainIdSolver_RNE id(chain, KDL::Vector(0, 0, -9.81));
  KDL::ChainDynParam dyn(chain, KDL::Vector(0, 0, -9.81));
  const int tip = model.require_frame(c.tool.empty() ? "flange" : "tcp");
  const int n = model.dof();
  std::mt19937 rng(1234);
  double err_fk = 0, err_J = 0, err_tau = 0, err_g = 0, err_c = 0, err_M = 0;
  for (int s = 0; s < kStates; ++s) {
    const Eigen::VectorXd q = random_q(model, rng), qd = random_vec(n, 2.0, rng), qdd = random_vec(n, 5.0, rng);
    // The wrench the robot exerts at the tip (world frame): force [N], moment [N·m].
    semsafe::Vector6d wrench;
    wrench << random_vec(3, 20.0, rng), random_vec(3, 2.0, rng);

    KDL::Frame T;
    ASSERT_GE(fk.JntToCart(to_kdl(q), T), 0);
    semsafe::forward_kinematics(model, data, q);
    const semsafe::Iso3& P = data.frame[static_cast<std::size_t>(tip)];
    for (int r = 0; r < 3; ++r) {
      err_fk = std::max(err_fk, std::abs(P.translation()[r] - T.p(r)));
      for (int k = 0; k < 3; ++k) err_fk = std::max(err_fk, std::abs(P.linear()(r, k) - T.M(r, k)));
    }
    KDL::Jacobian Jk(static_cast<unsigned>(n));
    ASSERT_GE(jac.JntToJac(to_kdl(q), Jk), 0);
    const semsafe::Matrix6Xd& J = semsafe::frame_jacobian(model, data, tip);
    err_J = std::max(err_J, (J - Jk.data).cwiseAbs().maxCoeff());

    // KDL's f_ext is the wrench the environment applies to the segment, in the segment's tip frame.
    KDL::Wrenches fext(chain.getNrOfSegments(), KDL::Wrench::Zero());
    const KDL::Wrench w_world(KDL::Vector(-wrench[0], -wrench[1], -wrench[2]), KDL::Vector(-wrench[3], -wrench[4], -wrench[5]));
    fext.back() = T.M.Inverse() * w_world;
    KDL::JntArray tau_k(static_cast<unsigned>(n));
    ASSERT_GE(id.CartToJnt(to_kdl(q), to_kdl(qd), to_kdl(qdd), fext, tau_k), 0);
    // KDL has no joint armature: add its closed-form contribution (τ += armature·q̈, M += diag).
    Eigen::VectorXd armature(n);
    for (int j = 0; j < n; ++j) armature[j] = model.link(j).armature;
    tau_k.data += armature.cwiseProduct(qdd);
    const Eigen::VectorXd& tau = semsafe::rnea(model, data, q, qd, qdd, tip, wrench);
    err_tau = std::max(err_tau, (tau - tau_k.data).cwiseAbs().maxCoeff() / std::max(1.0, tau_k.data.cwiseAbs().maxCoeff()));

    KDL::JntArray g_k(static_cast<unsigned>(n)), c_k(static_cast<unsigned>(n));
    KDL::JntSpaceInertiaMatrix M_k(static_cast<unsigned>(n));
    ASSERT_GE(dyn.JntToGravity(to_kdl(q), g_k), 0);
    ASSERT_GE(dyn.JntToCoriolis(to_kdl(q), to_kdl(qd), c_k), 0);
    ASSERT_GE(dyn.JntToMass(to_kdl(q), M_k), 0);
    const Eigen::VectorXd g = semsafe::gravity(model, data, q);
    const Eigen::VectorXd nle = semsafe::nonlinear_effects(model, data, q, qd);
    err_g = std::max(err_g, (g - g_k.data).cwiseAbs().maxCoeff());
    err_c = std::max(err_c, (nle - g - c_k.data).cwiseAbs().maxCoeff());
    const Eigen::MatrixXd& M = semsafe::crba(model, data, q);
    err_M = std::max(err_M, (M - M_k.data - Eigen::MatrixXd(armature.asDiagonal())).cwiseAbs().maxCoeff());
  }
  RecordProperty("max_err_fk", std::to_string(err_fk));
  std::printf("[%s] max |Δ| vs KDL over %d states: FK %.2e, J %.2e, RNEA(rel) %.2e, g %.2e, C·q̇ %.2e, M %.2e\n",
              ::testing::PrintToString(c).c_str(), kStates, err_fk, err_J, err_tau, err_g, err_c, err_M);
  EXPECT_LT(err_fk, 1e-12);
  EXPECT_LT(err_J, 1e-12);
  EXPECT_LT(err_tau, 1e-9);
  EXPECT_LT(err_g, 1e-9);
  EXPECT_LT(err_c, 1e-9);
  EXPECT_LT(err_M, 1e-9);
}

INSTANTIATE_TEST_SUITE_P(Arms, DynamicsVsKdl,
                         ::testing::Values(ArmCase{"ur5e", ""}, ArmCase{"ur10e", ""}, ArmCase{"wam", ""},
                                           ArmCase{"ur5e", "robotiq_2f85"}, ArmCase{"ur10e", "barretthand"}),
                         [](const auto& info) { return info.param.robot + (info.param.tool.empty() ? "" : "_" + info.param.tool); });

class DynamicsProperties : public ::testing::TestWithParam<std::string> {
 protected:
  Model model = Model::from_json_file(model_path("robots/" + GetParam() + ".json"));
};

// Orientation error vector: R_a ≈ exp([δ]×) R_b for small δ.
Eigen::Vector3d rotation_delta(const Eigen::Matrix3d& Ra, const Eigen::Matrix3d& Rb) {
  const Eigen::AngleAxisd aa(Ra * Rb.transpose());
  return aa.angle() * aa.axis();
}

TEST_P(DynamicsProperties, JacobianAndBiasAccelerationMatchFiniteDifferences) {
  Data d(model), d2(model);
  const int n = model.dof();
  std::mt19937 rng(99);
  const double h = 1e-6;
  double err_J = 0, err_b = 0;
  for (int s = 0; s < kStates; ++s) {
    const Eigen::VectorXd q = random_q(model, rng), qd = random_vec(n, 2.0, rng);
    // a point fixed on the last link, off its origin
    const int link = n - 1;
    const semsafe::Vec3 local(0.03, -0.02, 0.05);
    semsafe::forward_kinematics(model, d, q);
    const semsafe::Vec3 x = d.p[static_cast<std::size_t>(link)] + d.R[static_cast<std::size_t>(link)] * local;
    semsafe::Matrix6Xd J(6, n);
    semsafe::point_jacobian(model, d, link, x, J);
    for (int j = 0; j < n; ++j) {
      Eigen::VectorXd qp = q, qm = q;
      qp[j] += h;
      qm[j] -= h;
      semsafe::forward_kinematics(model, d2, qp);
      const semsafe::Vec3 xp = d2.p[static_cast<std::size_t>(link)] + d2.R[static_cast<std::size_t>(link)] * local;
      const semsafe::Mat3 Rp = d2.R[static_cast<std::size_t>(link)];
      semsafe::forward_kinematics(model, d2, qm);
      const semsafe::Vec3 xm = d2.p[static_cast<std::size_t>(link)] + d2.R[static_cast<std::size_t>(link)] * local;
      const semsafe::Mat3 Rm = d2.R[static_cast<std::size_t>(link)];
      err_J = std::max(err_J, ((xp - xm) / (2 * h) - J.col(j).head<3>()).cwiseAbs().maxCoeff());
      err_J = std::max(err_J, (rotation_delta(Rp, Rm) / (2 * h) - J.col(j).tail<3>()).cwiseAbs().maxCoeff());
    }
    // J̇q̇ = d/dt (J(q(t)) q̇) along q(t) = q + t q̇ (q̈ = 0): central difference in t.
    semsafe::forward_velocity(model, d, qd);
    const semsafe::Vector6d bias = semsafe::point_bias_acceleration(model, d, link, x);
    auto Jqd_at = [&](double t) {
      const Eigen::VectorXd qt = q + t * qd;
      semsafe::forward_kinematics(model, d2, qt);
      const semsafe::Vec3 xt = d2.p[static_cast<std::size_t>(link)] + d2.R[static_cast<std::size_t>(link)] * local;
      semsafe::Matrix6Xd Jt(6, n);
      semsafe::point_jacobian(model, d2, link, xt, Jt);
      return semsafe::Vector6d(Jt * qd);
    };
    const semsafe::Vector6d fd = (Jqd_at(h) - Jqd_at(-h)) / (2 * h);
    err_b = std::max(err_b, (fd - bias).cwiseAbs().maxCoeff() / std::max(1.0, fd.cwiseAbs().maxCoeff()));
    // point_velocity agrees with J q̇
    EXPECT_LT((semsafe::point_velocity(model, d, link, x) - J * qd).cwiseAbs().maxCoeff(), 1e-12);
  }
  std::printf("[%s] finite differences over %d states: J %.2e, J̇q̇ (rel) %.2e\n", GetParam().c_str(), kStates, err_J, err_b);
  EXPECT_LT(err_J, 1e-7);
  EXPECT_LT(err_b, 1e-6);
}

TEST_P(DynamicsProperties, MassMatrixSpdAndCoriolisFromChristoffelSymbols) {
  Data d(model), d2(model);
  const int n = model.dof();
  std::mt19937 rng(7);
  const double h = 1e-6;
  double err_c = 0, err_skew = 0, min_eig = 1e9;
  for (int s = 0; s < 100; ++s) {
    const Eigen::VectorXd q = random_q(model, rng), qd = random_vec(n, 2.0, rng);
    const Eigen::MatrixXd M = semsafe::crba(model, d, q);
    EXPECT_LT((M - M.transpose()).cwiseAbs().maxCoeff(), 1e-15);
    min_eig = std::min(min_eig, Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(M).eigenvalues().minCoeff());
    // dM/dq_k by central differences
    std::vector<Eigen::MatrixXd> dM(static_cast<std::size_t>(n));
    for (int k = 0; k < n; ++k) {
      Eigen::VectorXd qp = q, qm = q;
      qp[k] += h;
      qm[k] -= h;
      const Eigen::MatrixXd Mp = semsafe::crba(model, d2, qp);
      const Eigen::MatrixXd Mm = semsafe::crba(model, d2, qm);
      dM[static_cast<std::size_t>(k)] = (Mp - Mm) / (2 * h);
    }
    Eigen::MatrixXd C = Eigen::MatrixXd::Zero(n, n), Mdot = Eigen::MatrixXd::Zero(n, n);
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j)
        for (int k = 0; k < n; ++k) {
          const auto K = static_cast<std::size_t>(k);
          C(i, j) += 0.5 * (dM[K](i, j) + dM[static_cast<std::size_t>(j)](i, k) - dM[static_cast<std::size_t>(i)](j, k)) * qd[k];
          Mdot(i, j) += dM[K](i, j) * qd[k];
        }
    const Eigen::VectorXd c = semsafe::nonlinear_effects(model, d, q, qd) - semsafe::gravity(model, d, q);
    err_c = std::max(err_c, (C * qd - c).cwiseAbs().maxCoeff() / std::max(1.0, c.cwiseAbs().maxCoeff()));
    // Passivity with OUR c: q̇ᵀ(Ṁ − 2C)q̇ = q̇ᵀṀq̇ − 2q̇ᵀc = 0 (the quadratic form of the skew-symmetric
    // Ṁ − 2C; with the Christoffel C the full matrix is skew by construction, so the information
    // lies in c agreeing with C q̇, checked above, and in this form).
    err_skew = std::max(err_skew, std::abs(qd.dot(Mdot * qd) - 2.0 * qd.dot(c)) / std::max(1.0, std::abs(qd.dot(Mdot * qd))));
  }
  std::printf("[%s] min eig(M) %.3e, |C(q,q̇)q̇ − c| (rel) %.2e, |q̇ᵀ(Ṁ−2C)q̇| (rel) %.2e\n", GetParam().c_str(), min_eig, err_c,
              err_skew);
  EXPECT_GT(min_eig, 0.0);
  EXPECT_LT(err_c, 1e-6);
  EXPECT_LT(err_skew, 1e-6);
}

TEST_P(DynamicsProperties, OperationalSpaceIdentities) {
  Data d(model);
  const int n = model.dof();
  std::mt19937 rng(5);
  const int tip = model.require_frame("flange");
  int checked = 0;
  for (int s = 0; s < kStates; ++s) {
    const Eigen::VectorXd q = random_q(model, rng);
    semsafe::crba(model, d, q);
    ASSERT_TRUE(semsafe::cholesky(d));
    const semsafe::Matrix6Xd J = semsafe::frame_jacobian(model, d, tip);
    semsafe::osc_terms(d, J);
    const Eigen::MatrixXd Minv = d.M.inverse();
    const Eigen::MatrixXd A = J * Minv * J.transpose();
    EXPECT_LT((d.L * d.L.transpose() - d.M).cwiseAbs().maxCoeff(), 1e-12);
    if (d.lambda_damping == 0.0) {
      ++checked;
      // Λ is the inverse of J M⁻¹ Jᵀ; J̄ is a generalised inverse (J J̄ = I) that is dynamically
      // consistent (J M⁻¹ Nᵀ = 0); N is a projector annihilated by J.
      EXPECT_LT((d.Lambda * A - semsafe::Matrix6d::Identity()).cwiseAbs().maxCoeff(), 1e-6);
      EXPECT_LT((J * d.Jbar - semsafe::Matrix6d::Identity()).cwiseAbs().maxCoeff(), 1e-6);
      EXPECT_LT((J * d.N).cwiseAbs().maxCoeff(), 1e-6);
      // = (I − AΛ) J M⁻¹, so its size is relative to J M⁻¹ (entries up to 1e4 for light wrists)
      EXPECT_LT((J * Minv * d.N.transpose()).cwiseAbs().maxCoeff() / (J * Minv).cwiseAbs().maxCoeff(), 1e-9);
      EXPECT_LT((d.N * d.N - d.N).cwiseAbs().maxCoeff(), 1e-6);
    } else {
      EXPECT_TRUE(d.Lambda.allFinite());
      EXPECT_LE(d.Lambda.norm(), 6.0 / d.lambda_damping + 1e-6);
    }
  }
  if (n < 7) {
    EXPECT_GT(checked, kStates / 2);
  }
}

// Λ against an independent inverse and eigendecomposition of J M⁻¹ Jᵀ (Eigen's FullPivLU and
// SelfAdjointEigenSolver on the test's own M⁻¹): osc_terms' undamped Cholesky path must give the
// same Λ, and its lambda_min_eig must be a true lower bound of μ_min above eps; a damped state must
// have μ_min < eps, and there lambda_min_eig is μ_min itself.
TEST_P(DynamicsProperties, LambdaMatchesAnIndependentInverseOnBothPaths) {
  Data d(model);
  std::mt19937 rng(17);
  const int tip = model.require_frame("flange");
  const double eps = 1e-3;
  int undamped = 0, damped = 0;
  for (int s = 0; s < kStates; ++s) {
    Eigen::VectorXd q = random_q(model, rng);
    if (s % 4 == 0) q.tail(model.dof() - 1) *= 0.02;  // near the stretched-out singularity
    semsafe::crba(model, d, q);
    ASSERT_TRUE(semsafe::cholesky(d));
    const semsafe::Matrix6Xd J = semsafe::frame_jacobian(model, d, tip);
    semsafe::osc_terms(d, J, eps);
    const Eigen::MatrixXd A = J * d.M.inverse() * J.transpose();
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(0.5 * (A + A.transpose()));
    const double mu_min = es.eigenvalues()[0];
    if (d.lambda_damping == 0.0) {
      ++undamped;
      const Eigen::MatrixXd inv = A.fullPivLu().inverse();
      EXPECT_LT((d.Lambda - inv).norm(), 1e-9 * inv.norm()) << "state " << s;
      EXPECT_GT(d.lambda_min_eig, eps);
      EXPECT_LE(d.lambda_min_eig, mu_min * (1.0 + 1e-9));
    } else {
      ++damped;
      EXPECT_LT(mu_min, eps * (1.0 + 1e-9)) << "damped although μ_min = " << mu_min;
      EXPECT_NEAR(d.lambda_min_eig, mu_min, 1e-9 * std::max(1.0, es.eigenvalues().maxCoeff()));
    }
  }
  std::printf("[%s] osc_terms: %d undamped, %d damped\n", GetParam().c_str(), undamped, damped);
  EXPECT_GT(undamped, kStates / 2);
}

TEST_P(DynamicsProperties, DampingBoundsLambdaAtASingularity) {
  Data d(model);
  Eigen::VectorXd q = Eigen::VectorXd::Zero(model.dof());  // fully stretched UR / WAM: singular
  semsafe::crba(model, d, q);
  ASSERT_TRUE(semsafe::cholesky(d));
  const semsafe::Matrix6Xd J = semsafe::frame_jacobian(model, d, model.require_frame("flange"));
  semsafe::osc_terms(d, J);
  EXPECT_LT(d.lambda_min_eig, 1e-3);
  EXPECT_GT(d.lambda_damping, 0.0);
  EXPECT_TRUE(d.Lambda.allFinite());
  EXPECT_LE(d.Lambda.norm(), 6.0 / d.lambda_damping + 1e-6);
}

TEST_P(DynamicsProperties, ForwardDynamicsInvertsRneaAndConservesEnergy) {
  Data d(model);
  const int n = model.dof();
  std::mt19937 rng(3);
  for (int s = 0; s < 200; ++s) {
    const Eigen::VectorXd q = random_q(model, rng), qd = random_vec(n, 1.0, rng), tau = random_vec(n, 5.0, rng);
    const Eigen::VectorXd qdd = semsafe::forward_dynamics(model, d, q, qd, tau);
    const Eigen::VectorXd back = semsafe::rnea(model, d, q, qd, qdd);
    EXPECT_LT((back - tau).cwiseAbs().maxCoeff(), 1e-9);
  }
  // Free swing (τ = 0) under gravity with RK4 for 2 s: total energy is conserved.
  Eigen::VectorXd q = random_q(model, rng), qd = Eigen::VectorXd::Zero(n);
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(n);
  auto energy = [&](const Eigen::VectorXd& qq, const Eigen::VectorXd& vv) {
    semsafe::crba(model, d, qq);
    return semsafe::kinetic_energy(d, vv) + semsafe::potential_energy(model, d);
  };
  const double e0 = energy(q, qd);
  const double dt = 2e-4;
  double max_drift = 0.0, max_ke = 0.0;
  for (int k = 0; k < 10000; ++k) {
    const Eigen::VectorXd a1 = semsafe::forward_dynamics(model, d, q, qd, zero);
    const Eigen::VectorXd a2 = semsafe::forward_dynamics(model, d, q + 0.5 * dt * qd, qd + 0.5 * dt * a1, zero);
    const Eigen::VectorXd a3 = semsafe::forward_dynamics(model, d, q + 0.5 * dt * (qd + 0.5 * dt * a1), qd + 0.5 * dt * a2, zero);
    const Eigen::VectorXd a4 = semsafe::forward_dynamics(model, d, q + dt * (qd + 0.5 * dt * a2), qd + dt * a3, zero);
    q += dt * qd + dt * dt / 6.0 * (a1 + a2 + a3);
    qd += dt / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4);
    const double e = energy(q, qd);
    max_drift = std::max(max_drift, std::abs(e - e0));
    max_ke = std::max(max_ke, semsafe::kinetic_energy(d, qd));
  }
  std::printf("[%s] free swing 2 s: peak kinetic energy %.3f J, max |ΔE| %.2e J\n", GetParam().c_str(), max_ke, max_drift);
  EXPECT_GT(max_ke, 1.0);  // it really swung
  EXPECT_LT(max_drift, 1e-6 * std::max(1.0, max_ke));
}

TEST_P(DynamicsProperties, NoAllocationAfterSetup) {
  ASSERT_TRUE(semsafe::testing::interposer_active());
  Data d(model);
  const int n = model.dof();
  std::mt19937 rng(11);
  const Eigen::VectorXd q = random_q(model, rng), qd = random_vec(n, 1.0, rng), qdd = random_vec(n, 1.0, rng);
  const int tip = model.require_frame("flange");
  semsafe::Matrix6Xd J(6, n);
  semsafe::Vector6d w = semsafe::Vector6d::Ones();
  double sink = 0.0;
  {
    semsafe::testing::AllocationScope scope;
    semsafe::forward_kinematics(model, d, q);
    semsafe::point_jacobian(model, d, n - 1, d.p.back(), J);
    semsafe::frame_jacobian(model, d, tip);
    semsafe::forward_velocity(model, d, qd);
    sink += semsafe::point_bias_acceleration(model, d, n - 1, d.p.back()).sum();
    sink += semsafe::point_velocity(model, d, n - 1, d.p.back()).sum();
    semsafe::rnea(model, d, q, qd, qdd, tip, w);
    semsafe::gravity(model, d, q);
    semsafe::nonlinear_effects(model, d, q, qd);
    semsafe::crba(model, d, q);
    semsafe::cholesky(d);
    semsafe::mass_solve(d, d.tmp);
    semsafe::osc_terms(d, d.J);
    semsafe::forward_dynamics(model, d, q, qd, qdd);
    sink += semsafe::kinetic_energy(d, qd) + semsafe::potential_energy(model, d);
    EXPECT_EQ(scope.allocations(), 0u);
  }
  EXPECT_TRUE(std::isfinite(sink));
}

INSTANTIATE_TEST_SUITE_P(Arms, DynamicsProperties, ::testing::Values("ur5e", "ur10e", "wam"));

}  // namespace
