#pragma once
// Random QP generators and a KKT checker shared by the QP tests.
#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <random>
#include <string>

#include "semsafe/qp.hpp"

namespace semsafe::qp::test {

using Eigen::MatrixXd;
using Eigen::VectorXd;

// An owning problem; view() gives the solver's ProblemView.
struct OwnedProblem {
  MatrixXd P, A;
  VectorXd q, l, u, lb, ub, soft_linear, soft_quadratic;
  VectorXd x_feasible;  // a point satisfying every row and bound (when known)
  int n() const { return int(q.size()); }
  int m() const { return int(A.rows()); }
  ProblemView view() const {
    return ProblemView(P, q, A, l, u, lb, ub, soft_linear, soft_quadratic);
  }
};

struct GenOptions {
  int n_min = 1, n_max = 48, m_min = 0, m_max = 200;
  double cond = 1e2;         // rough condition number of P
  bool with_bounds = true;
  double equality_fraction = 0.05;
};

inline double uniform(std::mt19937_64& g, double a, double b) {
  return std::uniform_real_distribution<double>(a, b)(g);
}
inline int uniform_int(std::mt19937_64& g, int a, int b) {
  return std::uniform_int_distribution<int>(a, b)(g);
}

// SPD matrix with eigenvalues log-spaced in [1/cond, 1] (times a random orthogonal basis).
inline MatrixXd random_spd(std::mt19937_64& g, int n, double cond) {
  std::normal_distribution<double> N01;
  MatrixXd M(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) M(i, j) = N01(g);
  Eigen::HouseholderQR<MatrixXd> qr(M);
  MatrixXd Q = qr.householderQ();
  VectorXd ev(n);
  for (int i = 0; i < n; ++i) ev[i] = n == 1 ? 1.0 : std::pow(cond, -double(i) / double(n - 1));
  MatrixXd P = Q * ev.asDiagonal() * Q.transpose();
  return 0.5 * (P + P.transpose());
}

// A feasible strictly convex QP: a feasible point x_f is drawn first and every row and bound
// contains it; row kinds (equality, two-sided, lower, upper, free) and bound kinds are mixed.
inline OwnedProblem random_feasible(std::mt19937_64& g, const GenOptions& o) {
  std::normal_distribution<double> N01;
  OwnedProblem p;
  const int n = uniform_int(g, o.n_min, o.n_max);
  const int m = uniform_int(g, o.m_min, o.m_max);
  p.P = random_spd(g, n, o.cond);
  p.q.resize(n);
  for (int i = 0; i < n; ++i) p.q[i] = 3.0 * N01(g);
  VectorXd xf(n);
  for (int i = 0; i < n; ++i) xf[i] = N01(g);
  p.x_feasible = xf;
  p.A.resize(m, n);
  p.l.resize(m);
  p.u.resize(m);
  int n_eq = 0;
  for (int i = 0; i < m; ++i) {
    for (int j = 0; j < n; ++j) p.A(i, j) = N01(g);
    const double ax = p.A.row(i).dot(xf);
    const double kind = uniform(g, 0, 1);
    if (kind < o.equality_fraction && n_eq < n - 1) {
      p.l[i] = p.u[i] = ax;
      ++n_eq;
    } else if (kind < 0.35) {
      p.l[i] = ax - uniform(g, 0.0, 1.0);
      p.u[i] = ax + uniform(g, 0.0, 1.0);
    } else if (kind < 0.65) {
      p.l[i] = ax - uniform(g, 0.0, 1.0);
      p.u[i] = kInf;
    } else if (kind < 0.95) {
      p.l[i] = -kInf;
      p.u[i] = ax + uniform(g, 0.0, 1.0);
    } else {
      p.l[i] = -kInf;
      p.u[i] = kInf;
    }
  }
  if (o.with_bounds && uniform(g, 0, 1) < 0.8) {
    p.lb.resize(n);
    p.ub.resize(n);
    for (int j = 0; j < n; ++j) {
      const double kind = uniform(g, 0, 1);
      p.lb[j] = kind < 0.7 ? xf[j] - uniform(g, 0.0, 1.0) : -kInf;
      p.ub[j] = (kind < 0.4 || kind > 0.85) ? xf[j] + uniform(g, 0.0, 1.0) : kInf;
      if (kind > 0.97 && n_eq < n - 1) {
        p.lb[j] = p.ub[j] = xf[j];
        ++n_eq;
      }
    }
  }
  return p;
}

// A small random change of every input (P, q, A, limits) that keeps x_feasible feasible, like
// two consecutive control ticks.
inline void perturb(OwnedProblem& p, std::mt19937_64& g, double e) {
  std::normal_distribution<double> N01;
  const VectorXd ax_old = p.A * p.x_feasible;
  for (int i = 0; i < p.A.size(); ++i) p.A.data()[i] += e * N01(g);
  for (int i = 0; i < p.q.size(); ++i) p.q[i] += e * N01(g);
  MatrixXd E(p.n(), p.n());
  for (int i = 0; i < E.size(); ++i) E.data()[i] = N01(g);
  p.P += e * (E * E.transpose()) / double(p.n());
  const VectorXd ax = p.A * p.x_feasible;
  for (int i = 0; i < p.m(); ++i) {
    const double shift = ax[i] - ax_old[i];
    const double dl = e * N01(g);
    if (p.l[i] == p.u[i]) {
      p.l[i] = p.u[i] = ax[i];
      continue;
    }
    if (std::isfinite(p.l[i])) p.l[i] = std::min(p.l[i] + shift + dl, ax[i]);
    if (std::isfinite(p.u[i])) p.u[i] = std::max(p.u[i] + shift + dl, ax[i]);
  }
}

// KKT check with relative tolerance tol; returns an empty string when all conditions hold.
inline std::string check_kkt(const OwnedProblem& p, const Result& r, double tol) {
  const int n = p.n(), m = p.m();
  VectorXd x = r.x(), y = r.y(), z = r.z(), t = r.slack();
  const VectorXd Ax = p.A * x;
  const double xs = 1.0 + x.cwiseAbs().maxCoeff();
  // Stationarity.
  MatrixXd Pl = p.P.triangularView<Eigen::Lower>();
  MatrixXd Ps = Pl + Pl.transpose();
  Ps.diagonal() = p.P.diagonal();
  VectorXd g = Ps * x + p.q + p.A.transpose() * y;
  if (p.lb.size()) g += z;
  const double gscale = 1.0 + p.q.cwiseAbs().maxCoeff() + (Ps * x).cwiseAbs().maxCoeff() +
                        (m ? (p.A.transpose() * y).cwiseAbs().maxCoeff() : 0.0);
  if (g.cwiseAbs().maxCoeff() > tol * gscale) return "stationarity " + std::to_string(g.cwiseAbs().maxCoeff());
  for (int i = 0; i < m; ++i) {
    const double rs = p.A.row(i).norm() * xs + std::max(std::isfinite(p.l[i]) ? std::abs(p.l[i]) : 0.0,
                                                         std::isfinite(p.u[i]) ? std::abs(p.u[i]) : 0.0);
    const double ti = t[i];
    if (Ax[i] + ti < p.l[i] - tol * rs || Ax[i] - ti > p.u[i] + tol * rs) return "row " + std::to_string(i) + " infeasible";
    const double ys = tol * (1.0 + y.cwiseAbs().maxCoeff());
    if (y[i] > ys && std::abs(Ax[i] - ti - p.u[i]) > tol * rs) return "row " + std::to_string(i) + " complementarity (upper)";
    if (y[i] < -ys && std::abs(Ax[i] + ti - p.l[i]) > tol * rs) return "row " + std::to_string(i) + " complementarity (lower)";
  }
  if (p.lb.size()) {
    for (int j = 0; j < n; ++j) {
      const double rs = xs + std::max(std::isfinite(p.lb[j]) ? std::abs(p.lb[j]) : 0.0,
                                      std::isfinite(p.ub[j]) ? std::abs(p.ub[j]) : 0.0);
      if (x[j] < p.lb[j] - tol * rs || x[j] > p.ub[j] + tol * rs) return "bound " + std::to_string(j) + " infeasible";
      const double zs = tol * (1.0 + z.cwiseAbs().maxCoeff());
      if (z[j] > zs && std::abs(x[j] - p.ub[j]) > tol * rs) return "bound complementarity (upper)";
      if (z[j] < -zs && std::abs(x[j] - p.lb[j]) > tol * rs) return "bound complementarity (lower)";
    }
  }
  return {};
}

// Checks the Farkas certificate of an infeasible result: Aᵀy + z ≈ 0 and σ(y, z) < 0.
inline std::string check_certificate(const OwnedProblem& p, const Result& r, double tol) {
  VectorXd y = r.certificate_y(), z = r.certificate_z();
  const double scale = std::max(y.size() ? y.cwiseAbs().maxCoeff() : 0.0, z.size() ? z.cwiseAbs().maxCoeff() : 0.0);
  if (!(scale > 0)) return "zero certificate";
  VectorXd g = p.A.transpose() * y;
  if (p.lb.size()) g += z;
  const double anorm = 1.0 + (p.m() ? p.A.cwiseAbs().maxCoeff() : 0.0);
  if (g.cwiseAbs().maxCoeff() > tol * anorm * scale) return "A^T y + z = " + std::to_string(g.cwiseAbs().maxCoeff());
  double sigma = 0.0;
  for (int i = 0; i < p.m(); ++i) {
    if (y[i] > 0) sigma += p.u[i] * y[i];
    if (y[i] < 0) sigma += p.l[i] * y[i];
  }
  for (int j = 0; j < z.size() && p.lb.size(); ++j) {
    if (z[j] > 0) sigma += p.ub[j] * z[j];
    if (z[j] < 0) sigma += p.lb[j] * z[j];
  }
  if (!(sigma < 0)) return "support " + std::to_string(sigma) + " not negative";
  if (std::abs(sigma - r.certificate_support()) > 1e-9 * (1 + std::abs(sigma))) return "reported support differs";
  return {};
}

}  // namespace semsafe::qp::test
