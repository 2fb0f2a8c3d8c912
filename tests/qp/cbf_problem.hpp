#pragma once
// QPs shaped like the safety filter's (docs/formulation.md, docs/constraints.md): several arms of
// `dof` joints, P = JᵀWJ + λI per arm (block diagonal), barrier rows a·x ≥ b that touch one or two
// arms, a handful of them active at the solution, and joint-velocity bounds. `step()` changes P, A
// and the vectors a little, like consecutive 500 Hz ticks; the sparsity pattern never changes.
#include <Eigen/Dense>
#include <Eigen/SparseCore>

#include <cmath>
#include <random>
#include <vector>

#include "semsafe/qp.hpp"

namespace semsafe::qp::test {

class CbfProblem {
 public:
  CbfProblem(int arms, int dof, int rows, int active_rows, std::uint64_t seed)
      : arms_(arms), dof_(dof), n_(arms * dof), m_(rows), g_(seed) {
    std::normal_distribution<double> N01;
    J_.resize(arms_);
    J0_.resize(arms_);
    for (int a = 0; a < arms_; ++a) {
      J0_[size_t(a)] = Eigen::MatrixXd(6, dof_);
      for (int i = 0; i < J0_[size_t(a)].size(); ++i) J0_[size_t(a)].data()[i] = N01(g_) / std::sqrt(double(dof_));
      J_[size_t(a)] = J0_[size_t(a)];
    }
    x_nom0_.resize(n_);
    for (int j = 0; j < n_; ++j) x_nom0_[j] = std::uniform_real_distribution<double>(-1.2, 1.2)(g_);
    for (int a = 0; a < arms_; ++a) x_nom0_[a * dof_] = 2.6;  // a few velocity bounds active
    x_nom_ = x_nom0_;
    P_.setZero(n_, n_);
    A0_.setZero(m_, n_);
    margin0_.resize(m_);
    for (int r = 0; r < m_; ++r) {
      const int a = r % arms_;
      const int b = (a + 1 + int(g_() % std::uint64_t(std::max(arms_ - 1, 1)))) % arms_;
      for (int j = 0; j < dof_; ++j) A0_(r, a * dof_ + j) = N01(g_);
      if (arms_ > 1 && r % 2 == 1) {
        for (int j = 0; j < dof_; ++j) A0_(r, b * dof_ + j) = N01(g_);
      }
      // Barrier rows a·x ≥ −α(h) < 0: zero velocity (braking) is always feasible, as in the
      // filter. Rows r < active_rows are violated by the nominal command: l = (1 − κ)·a·x_nom
      // with a·x_nom < 0 (the row is negated if needed); the others keep a margin.
      if (r < active_rows && A0_.row(r).dot(x_nom0_) > 0.0) A0_.row(r) *= -1.0;
      margin0_[r] = r < active_rows ? std::uniform_real_distribution<double>(0.2, 0.5)(g_)
                                    : std::uniform_real_distribution<double>(0.3, 3.0)(g_);
    }
    active_rows_ = active_rows;
    A_ = A0_;
    margin_ = margin0_;
    q_.resize(n_);
    l_.resize(m_);
    u_ = Eigen::VectorXd::Constant(m_, kInf);
    lb_ = Eigen::VectorXd::Constant(n_, -2.0);
    ub_ = Eigen::VectorXd::Constant(n_, 2.0);
    // Sparse pattern (fixed).
    std::vector<Eigen::Triplet<double>> tA, tP;
    for (int c = 0; c < n_; ++c)
      for (int r = 0; r < m_; ++r)
        if (A0_(r, c) != 0.0) tA.emplace_back(r, c, 1.0);
    for (int a = 0; a < arms_; ++a)
      for (int j = 0; j < dof_; ++j)
        for (int i = 0; i <= j; ++i) tP.emplace_back(a * dof_ + i, a * dof_ + j, 1.0);
    As_.resize(m_, n_);
    As_.setFromTriplets(tA.begin(), tA.end());
    As_.makeCompressed();
    Ps_.resize(n_, n_);
    Ps_.setFromTriplets(tP.begin(), tP.end());
    Ps_.makeCompressed();
    assemble();
  }

  // One control tick: every input moves a little (mean-reverting random walk).
  void step(double e = 2e-3) {
    std::normal_distribution<double> N01;
    for (int a = 0; a < arms_; ++a) {
      auto& J = J_[size_t(a)];
      const auto& J0 = J0_[size_t(a)];
      for (int i = 0; i < J.size(); ++i) J.data()[i] = J0.data()[i] + 0.98 * (J.data()[i] - J0.data()[i]) + e * N01(g_);
    }
    for (int j = 0; j < n_; ++j) x_nom_[j] = x_nom0_[j] + 0.98 * (x_nom_[j] - x_nom0_[j]) + 5 * e * N01(g_);
    for (int k = 0; k < As_.outerSize(); ++k) {
      for (Eigen::SparseMatrix<double>::InnerIterator it(As_, k); it; ++it) {
        double& v = A_(it.row(), it.col());
        const double v0 = A0_(it.row(), it.col());
        v = v0 + 0.98 * (v - v0) + e * N01(g_);
      }
    }
    for (int r = 0; r < m_; ++r) margin_[r] = margin0_[r] + 0.98 * (margin_[r] - margin0_[r]) + e * N01(g_);
    assemble();
  }

  int n() const { return n_; }
  int m() const { return m_; }
  ProblemView view() const { return ProblemView(P_, q_, A_, l_, u_, lb_, ub_); }
  const Eigen::MatrixXd& P() const { return P_; }
  const Eigen::MatrixXd& A() const { return A_; }
  const Eigen::VectorXd& q() const { return q_; }
  const Eigen::VectorXd& l() const { return l_; }
  const Eigen::VectorXd& u() const { return u_; }
  const Eigen::VectorXd& lb() const { return lb_; }
  const Eigen::VectorXd& ub() const { return ub_; }
  const Eigen::SparseMatrix<double>& P_upper_sparse() const { return Ps_; }
  const Eigen::SparseMatrix<double>& A_sparse() const { return As_; }

 private:
  void assemble() {
    P_.setZero();
    for (int a = 0; a < arms_; ++a) {
      const auto& J = J_[size_t(a)];
      P_.block(a * dof_, a * dof_, dof_, dof_) = J.transpose() * J + 0.05 * Eigen::MatrixXd::Identity(dof_, dof_);
    }
    q_ = -(P_ * x_nom_);
    const Eigen::VectorXd ax = A_ * x_nom_;
    for (int r = 0; r < m_; ++r) {
      const double neg = std::min(ax[r], 0.0);
      l_[r] = r < active_rows_ ? (1.0 - margin_[r]) * neg : neg - margin_[r];
    }
    for (int k = 0; k < Ps_.outerSize(); ++k)
      for (Eigen::SparseMatrix<double>::InnerIterator it(Ps_, k); it; ++it) it.valueRef() = P_(it.row(), it.col());
    for (int k = 0; k < As_.outerSize(); ++k)
      for (Eigen::SparseMatrix<double>::InnerIterator it(As_, k); it; ++it) it.valueRef() = A_(it.row(), it.col());
  }

  int arms_, dof_, n_, m_, active_rows_ = 0;
  std::mt19937_64 g_;
  std::vector<Eigen::MatrixXd> J_, J0_;
  Eigen::VectorXd x_nom_, x_nom0_, margin_, margin0_;
  Eigen::MatrixXd P_, A_, A0_;
  Eigen::VectorXd q_, l_, u_, lb_, ub_;
  Eigen::SparseMatrix<double> Ps_, As_;
};

}  // namespace semsafe::qp::test
