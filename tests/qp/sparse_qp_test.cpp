// Sparse ADMM solver: agreement with the dense active-set solver on random and filter-shaped
// problems (after polish), warm start, infeasibility certificates, validation, zero allocations.
#include <gtest/gtest.h>

#include "alloc_counter.hpp"
#include "cbf_problem.hpp"
#include "qp_test_util.hpp"
#include "semsafe/error.hpp"
#include "semsafe/qp.hpp"
#include "semsafe/qp_sparse.hpp"

namespace semsafe::qp::test {
namespace {

using SpMat = Eigen::SparseMatrix<double, Eigen::ColMajor, int>;

struct SparseCopy {
  SpMat P, A;
  explicit SparseCopy(const OwnedProblem& p) {
    MatrixXd Pu = p.P.triangularView<Eigen::Upper>();
    // The dense solver reads the lower triangle; give the sparse one the same numbers.
    Pu = p.P.triangularView<Eigen::Lower>().transpose();
    P = Pu.sparseView();
    P.makeCompressed();
    A = p.A.sparseView();
    A.makeCompressed();
  }
  SparseProblemView view(const OwnedProblem& p) const {
    return SparseProblemView{CscView::of(P), p.q, CscView::of(A), p.l, p.u, p.lb, p.ub};
  }
};

TEST(SparseQp, AgreesWithDenseOnRandomProblems) {
  std::mt19937_64 g(101);
  DenseQpSolver dense(30, 80);
  Result rd(30, 80), rs(30, 80);
  int polished = 0, count = 0, unsolved = 0;
  double worst = 0.0;
  for (int k = 0; k < 300; ++k) {
    GenOptions o;
    o.n_max = 30;
    o.m_max = 80;
    o.cond = 1e2;
    const OwnedProblem p = random_feasible(g, o);
    ASSERT_EQ(dense.solve(p.view(), rd), Status::kSolved);
    SparseCopy sc(p);
    SparseQpSolver sparse(CscView::of(sc.P), CscView::of(sc.A));
    const Status st = sparse.solve(sc.view(p), rs);
    if (st != Status::kSolved) {
      ++unsolved;
      std::printf("problem %d n=%d m=%d status %s iters %d fact %d prim %g dual %g\n", k, p.n(), p.m(),
                  status_name(st), rs.iterations, rs.factorizations, rs.primal_residual, rs.dual_residual);
      continue;
    }
    const double scale = 1.0 + rd.x().cwiseAbs().maxCoeff();
    const double err = (rd.x() - rs.x()).cwiseAbs().maxCoeff() / scale;
    worst = std::max(worst, err);
    if (rs.polished) {
      ++polished;
      EXPECT_LE(err, 1e-7) << k;
      EXPECT_TRUE(check_kkt(p, rs, 1e-7).empty()) << k << ": " << check_kkt(p, rs, 1e-7);
    } else {
      EXPECT_LE(err, 1e-3) << k;
    }
    ++count;
  }
  // ADMM (without scaling) may stall on a few badly scaled random problems; no more than 2 %.
  EXPECT_LE(unsolved, 6);
  // Polishing must succeed on the large majority of problems.
  EXPECT_GE(polished, count * 9 / 10) << "polished " << polished << " of " << count << ", worst " << worst;
}

TEST(SparseQp, FilterShapedSequenceMatchesDenseWithWarmStart) {
  CbfProblem prob(4, 6, 200, 8, 5);
  DenseQpSolver dense(prob.n(), prob.m());
  Result rd(prob.n(), prob.m()), rs(prob.n(), prob.m()), rc(prob.n(), prob.m());
  SparseQpSolver warm(CscView::of(prob.P_upper_sparse()), CscView::of(prob.A_sparse()));
  SparseQpSolver cold(CscView::of(prob.P_upper_sparse()), CscView::of(prob.A_sparse()));
  long it_warm = 0, it_cold = 0;
  for (int step = 0; step < 60; ++step) {
    prob.step();
    const SparseProblemView v{CscView::of(prob.P_upper_sparse()), prob.q(), CscView::of(prob.A_sparse()),
                              prob.l(), prob.u(), prob.lb(), prob.ub()};
    ASSERT_EQ(dense.solve(prob.view(), rd), Status::kSolved);
    ASSERT_EQ(warm.solve(v, rs, step > 0), Status::kSolved);
    ASSERT_EQ(cold.solve(v, rc, false), Status::kSolved);
    EXPECT_TRUE(rs.polished) << step;
    EXPECT_LE((rd.x() - rs.x()).cwiseAbs().maxCoeff(), 1e-8) << step;
    EXPECT_NEAR(rd.objective, rs.objective, 1e-8 * (1 + std::abs(rd.objective)));
    if (step > 0) {
      it_warm += rs.iterations;
      it_cold += rc.iterations;
    }
  }
  EXPECT_LT(it_warm, it_cold);
}

TEST(SparseQp, InfeasibleDetectedWithCertificate) {
  std::mt19937_64 g(103);
  int checked = 0;
  for (int k = 0; k < 60; ++k) {
    GenOptions o;
    o.n_max = 12;
    o.m_min = 4;
    o.m_max = 30;
    OwnedProblem p = random_feasible(g, o);
    const int m0 = p.m();
    Eigen::RowVectorXd a = Eigen::RowVectorXd::Zero(p.n());
    double cap = 0.0;
    int used = 0;
    for (int i = 0; i < m0 && used < 3; ++i) {
      if (std::isfinite(p.u[i])) {
        a += p.A.row(i);
        cap += p.u[i];
        ++used;
      }
    }
    if (used == 0) continue;
    p.A.conservativeResize(m0 + 1, Eigen::NoChange);
    p.l.conservativeResize(m0 + 1);
    p.u.conservativeResize(m0 + 1);
    p.A.row(m0) = a;
    p.l[m0] = cap + 1.0;
    p.u[m0] = kInf;
    SparseCopy sc(p);
    SparseQpSolver sparse(CscView::of(sc.P), CscView::of(sc.A));
    Result r(p.n(), p.m());
    ASSERT_EQ(sparse.solve(sc.view(p), r), Status::kInfeasible) << k;
    const std::string err = check_certificate(p, r, 1e-5);
    EXPECT_TRUE(err.empty()) << k << ": " << err;
    ++checked;
  }
  EXPECT_GT(checked, 40);
}

TEST(SparseQp, RejectsBadInputAndPatterns) {
  OwnedProblem p;
  p.P = MatrixXd::Identity(2, 2);
  p.q = VectorXd::Ones(2);
  p.A = MatrixXd::Ones(1, 2);
  p.l = VectorXd::Constant(1, -1);
  p.u = VectorXd::Constant(1, 1);
  SparseCopy sc(p);
  SparseQpSolver s(CscView::of(sc.P), CscView::of(sc.A));
  Result r(2, 1);
  ASSERT_EQ(s.solve(sc.view(p), r), Status::kSolved);
  const VectorXd x0 = r.x();
  OwnedProblem bad = p;
  bad.q[0] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(s.solve(sc.view(bad), r), Status::kInvalidInput);
  bad = p;
  bad.l[0] = 2;
  EXPECT_EQ(s.solve(sc.view(bad), r), Status::kInvalidInput);
  SparseCopy sc2 = sc;
  sc2.A.coeffRef(0, 0) = kInf;
  EXPECT_EQ(s.solve(sc2.view(p), r), Status::kInvalidInput);
  EXPECT_EQ(r.x(), x0);
  // A different pattern is rejected.
  SpMat A2(1, 2);
  A2.insert(0, 1) = 1.0;
  A2.makeCompressed();
  EXPECT_EQ(s.solve(SparseProblemView{CscView::of(sc.P), p.q, CscView::of(A2), p.l, p.u, p.lb, p.ub}, r),
            Status::kInvalidInput);
  // Lower-triangular entries of P are rejected at set-up.
  SpMat Pfull = MatrixXd::Ones(2, 2).sparseView();
  EXPECT_THROW(SparseQpSolver(CscView::of(Pfull), CscView::of(sc.A)), semsafe::Error);
}

TEST(SparseQp, SolveAllocatesNothing) {
  ASSERT_TRUE(semsafe::testing::interposer_active());
  CbfProblem prob(8, 6, 400, 8, 9);
  SparseQpSolver solver(CscView::of(prob.P_upper_sparse()), CscView::of(prob.A_sparse()));
  Result r(prob.n(), prob.m());
  auto view = [&] {
    return SparseProblemView{CscView::of(prob.P_upper_sparse()), prob.q(), CscView::of(prob.A_sparse()),
                             prob.l(), prob.u(), prob.lb(), prob.ub()};
  };
  solver.solve(view(), r);
  std::uint64_t allocs = 0;
  for (int k = 0; k < 10; ++k) {
    prob.step();  // allocates (test-side); not counted
    const SparseProblemView v = view();
    semsafe::testing::AllocationScope scope;
    solver.solve(v, r, true);
    solver.solve(v, r, false);
    allocs += scope.allocations();
  }
  EXPECT_EQ(allocs, 0u);
  EXPECT_EQ(r.status, Status::kSolved);
}

}  // namespace
}  // namespace semsafe::qp::test
