// Cross-check against an independent solver: problems and cvxopt.solvers.qp solutions saved by
// tests/qp/cvxopt_crosscheck.py in tests/data/qp/cvxopt_problems.txt. cvxopt is an interior-point
// method, so x and the objective are compared to 1e-6; our own KKT conditions are checked to 1e-9.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "paths.hpp"
#include "qp_test_util.hpp"
#include "semsafe/qp_sparse.hpp"

namespace semsafe::qp::test {
namespace {

struct Saved {
  OwnedProblem p;
  VectorXd x;
  double objective = 0;
};

VectorXd read_line(std::istream& in) {
  std::string line;
  std::getline(in, line);
  std::istringstream ss(line);
  std::vector<double> v;
  std::string tok;
  while (ss >> tok) v.push_back(std::strtod(tok.c_str(), nullptr));
  return Eigen::Map<VectorXd>(v.data(), Eigen::Index(v.size()));
}

std::vector<Saved> load() {
  std::ifstream in(semsafe::testing::data_path("qp/cvxopt_problems.txt"));
  EXPECT_TRUE(in.good());
  std::string word;
  int count = 0;
  in >> word >> count;
  std::string rest;
  std::getline(in, rest);
  std::vector<Saved> out;
  for (int k = 0; k < count; ++k) {
    int id = 0, n = 0, m = 0;
    in >> word >> id >> n >> m;
    std::getline(in, rest);
    Saved s;
    VectorXd P = read_line(in);
    s.p.P = Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(P.data(), n, n);
    s.p.q = read_line(in);
    VectorXd A = read_line(in);
    s.p.A = m ? MatrixXd(Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(A.data(), m, n))
              : MatrixXd(0, n);
    s.p.l = read_line(in);
    s.p.u = read_line(in);
    s.p.lb = read_line(in);
    s.p.ub = read_line(in);
    s.x = read_line(in);
    s.objective = read_line(in)[0];
    out.push_back(std::move(s));
  }
  return out;
}

TEST(QpCvxopt, DenseAndSparseMatchSavedCvxoptSolutions) {
  const std::vector<Saved> all = load();
  ASSERT_EQ(all.size(), 50u);
  DenseQpSolver dense(8, 12);
  Result rd(8, 12), rs(8, 12);
  int sparse_checked = 0;
  for (size_t k = 0; k < all.size(); ++k) {
    const Saved& s = all[k];
    ASSERT_EQ(dense.solve(s.p.view(), rd), Status::kSolved) << k;
    EXPECT_TRUE(check_kkt(s.p, rd, 1e-9).empty()) << k << ": " << check_kkt(s.p, rd, 1e-9);
    EXPECT_LE((rd.x() - s.x).cwiseAbs().maxCoeff(), 1e-6) << k;
    EXPECT_NEAR(rd.objective, s.objective, 1e-6 * (1 + std::abs(s.objective))) << k;

    Eigen::SparseMatrix<double> Pu = MatrixXd(s.p.P.triangularView<Eigen::Upper>()).sparseView();
    Eigen::SparseMatrix<double> As = s.p.A.sparseView();
    Pu.makeCompressed();
    As.makeCompressed();
    SparseQpSolver sparse(CscView::of(Pu), CscView::of(As));
    const Status st = sparse.solve(SparseProblemView{CscView::of(Pu), s.p.q, CscView::of(As), s.p.l, s.p.u, s.p.lb, s.p.ub}, rs);
    ASSERT_EQ(st, Status::kSolved) << k;
    EXPECT_LE((rs.x() - s.x).cwiseAbs().maxCoeff(), rs.polished ? 1e-6 : 1e-3) << k;
    ++sparse_checked;
  }
  EXPECT_EQ(sparse_checked, 50);
}

}  // namespace
}  // namespace semsafe::qp::test
