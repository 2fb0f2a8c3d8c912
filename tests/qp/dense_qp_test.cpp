// Dense dual active-set solver: KKT on random problems, warm start, degenerate and hard cases,
// infeasibility certificates, soft rows (eq 19), input validation and zero allocations.
#include <gtest/gtest.h>

#include <fstream>

#include "paths.hpp"
#include "alloc_counter.hpp"
#include "qp_test_util.hpp"
#include "semsafe/error.hpp"
#include "semsafe/qp.hpp"

namespace semsafe::qp::test {
namespace {

constexpr double kKktTol = 1e-9;

TEST(DenseQp, RandomFeasibleProblemsSatisfyKkt) {
  std::mt19937_64 g(20240601);
  DenseQpSolver solver(48, 200);
  Result r(48, 200);
  int solved = 0;
  const int count = 3000;
  for (int k = 0; k < count; ++k) {
    GenOptions o;
    o.cond = k % 3 == 0 ? 1e4 : 1e2;
    const OwnedProblem p = random_feasible(g, o);
    ASSERT_EQ(solver.solve(p.view(), r), Status::kSolved) << "problem " << k << " n=" << p.n() << " m=" << p.m();
    const std::string err = check_kkt(p, r, kKktTol);
    ASSERT_TRUE(err.empty()) << "problem " << k << " n=" << p.n() << " m=" << p.m() << ": " << err;
    EXPECT_LE(r.primal_residual, 1e-9 * (1 + r.x().cwiseAbs().maxCoeff()) * 10);
    ++solved;
  }
  EXPECT_EQ(solved, count);
}

TEST(DenseQp, WarmStartSameSolutionFewerIterations) {
  std::mt19937_64 g(7);
  DenseQpSolver cold_solver(24, 120), warm_solver(24, 120);
  Result cold(24, 120), warm(24, 120);
  long cold_it = 0, warm_it = 0;
  for (int seq = 0; seq < 40; ++seq) {
    GenOptions o;
    o.n_min = 6;
    o.n_max = 24;
    o.m_min = 20;
    o.m_max = 120;
    OwnedProblem p = random_feasible(g, o);
    bool first = true;
    for (int step = 0; step < 25; ++step) {
      perturb(p, g, 1e-3);
      const OwnedProblem& s = p;
      ASSERT_EQ(cold_solver.solve(s.view(), cold), Status::kSolved);
      const Status ws = first ? warm_solver.solve(s.view(), warm)
                              : warm_solver.solve(s.view(), warm, WarmStart{warm.row_active(), warm.bound_active()});
      ASSERT_EQ(ws, Status::kSolved);
      ASSERT_TRUE(check_kkt(s, warm, kKktTol).empty()) << check_kkt(s, warm, kKktTol);
      EXPECT_LE((cold.x() - warm.x()).cwiseAbs().maxCoeff(), 1e-8 * (1 + cold.x().cwiseAbs().maxCoeff()));
      if (!first) {
        cold_it += cold.iterations;
        warm_it += warm.iterations;
      }
      first = false;
    }
  }
  EXPECT_LT(warm_it * 3, cold_it) << "warm " << warm_it << " cold " << cold_it;
}

TEST(DenseQp, WarmStartWithWrongGuessStillExact) {
  std::mt19937_64 g(11);
  DenseQpSolver solver(30, 100);
  Result r(30, 100);
  std::vector<ActiveSide> rows(100), bounds(30);
  for (int k = 0; k < 300; ++k) {
    GenOptions o;
    o.n_max = 30;
    o.m_max = 100;
    const OwnedProblem p = random_feasible(g, o);
    for (int i = 0; i < p.m(); ++i) rows[size_t(i)] = ActiveSide(uniform_int(g, 0, 3));
    for (int j = 0; j < p.n(); ++j) bounds[size_t(j)] = ActiveSide(uniform_int(g, 0, 3));
    WarmStart ws{std::span<const ActiveSide>(rows.data(), size_t(p.m())),
                 p.lb.size() ? std::span<const ActiveSide>(bounds.data(), size_t(p.n())) : std::span<const ActiveSide>()};
    ASSERT_EQ(solver.solve(p.view(), r, ws), Status::kSolved) << k;
    ASSERT_TRUE(check_kkt(p, r, kKktTol).empty()) << k << ": " << check_kkt(p, r, kKktTol);
  }
}

TEST(DenseQp, NoConstraints) {
  DenseQpSolver solver(3, 0);
  Result r(3, 0);
  OwnedProblem p;
  p.P = MatrixXd::Identity(3, 3) * 2.0;
  p.q = VectorXd::Constant(3, -2.0);
  p.A.resize(0, 3);
  ASSERT_EQ(solver.solve(p.view(), r), Status::kSolved);
  EXPECT_NEAR((r.x() - VectorXd::Ones(3)).norm(), 0.0, 1e-15);
  EXPECT_EQ(r.iterations, 0);
  EXPECT_NEAR(r.objective, -3.0, 1e-14);
}

TEST(DenseQp, ClosedFormProjection) {
  // min ½‖x − c‖² s.t. x₀ + x₁ ≥ 2, x ≤ 0.5 on x₁: solution by hand.
  DenseQpSolver solver(2, 1);
  Result r(2, 1);
  OwnedProblem p;
  p.P = MatrixXd::Identity(2, 2);
  p.q = VectorXd::Zero(2);  // c = 0
  p.A = MatrixXd::Ones(1, 2);
  p.l = VectorXd::Constant(1, 2.0);
  p.u = VectorXd::Constant(1, kInf);
  p.lb = VectorXd::Constant(2, -kInf);
  p.ub = VectorXd(2);
  p.ub << kInf, 0.5;
  ASSERT_EQ(solver.solve(p.view(), r), Status::kSolved);
  // x₁ = 0.5, x₀ = 1.5; stationarity x + A^T y + z = 0: y = −1.5, z₁ = 1.
  EXPECT_NEAR(r.x()[0], 1.5, 1e-15);
  EXPECT_NEAR(r.x()[1], 0.5, 1e-15);
  EXPECT_NEAR(r.y()[0], -1.5, 1e-14);
  EXPECT_NEAR(r.z()[1], 1.0, 1e-14);
  EXPECT_EQ(r.row_active()[0], ActiveSide::kLower);
  EXPECT_EQ(r.bound_active()[1], ActiveSide::kUpper);
  EXPECT_EQ(r.bound_active()[0], ActiveSide::kInactive);
}

OwnedProblem base_problem(std::mt19937_64& g, int n, int m) {
  GenOptions o;
  o.n_min = o.n_max = n;
  o.m_min = o.m_max = m;
  return random_feasible(g, o);
}

TEST(DenseQp, RedundantAndParallelRows) {
  std::mt19937_64 g(3);
  DenseQpSolver solver(12, 200);
  Result r(12, 200);
  for (int k = 0; k < 200; ++k) {
    OwnedProblem p = base_problem(g, 12, 40);
    // Duplicate rows, scaled parallel rows, opposite rows and a combination of two rows.
    const int m0 = p.m();
    OwnedProblem q = p;
    q.A.conservativeResize(m0 + 40, Eigen::NoChange);
    q.l.conservativeResize(m0 + 40);
    q.u.conservativeResize(m0 + 40);
    for (int i = 0; i < 40; ++i) {
      const int src = uniform_int(g, 0, m0 - 1);
      const int kind = i % 4;
      const double s = kind == 1 ? uniform(g, 0.1, 10.0) : (kind == 2 ? -uniform(g, 0.1, 10.0) : 1.0);
      q.A.row(m0 + i) = s * p.A.row(src);
      double lo = p.l[src], hi = p.u[src];
      if (s < 0) std::swap(lo, hi);
      q.l[m0 + i] = s * lo;
      q.u[m0 + i] = s * hi;
      if (kind == 3) {
        const int src2 = uniform_int(g, 0, m0 - 1);
        q.A.row(m0 + i) = p.A.row(src) + p.A.row(src2);
        q.l[m0 + i] = p.l[src] + p.l[src2];
        q.u[m0 + i] = p.u[src] + p.u[src2];
      }
      if (std::isnan(q.l[m0 + i])) q.l[m0 + i] = -kInf;
      if (std::isnan(q.u[m0 + i])) q.u[m0 + i] = kInf;
    }
    ASSERT_EQ(solver.solve(q.view(), r), Status::kSolved) << k;
    ASSERT_TRUE(check_kkt(q, r, kKktTol).empty()) << k << ": " << check_kkt(q, r, kKktTol);
  }
}

TEST(DenseQp, RowsEqualToBoundsAndAllActive) {
  std::mt19937_64 g(5);
  DenseQpSolver solver(10, 40);
  Result r(10, 40);
  for (int k = 0; k < 200; ++k) {
    const int n = 10;
    OwnedProblem p;
    p.P = random_spd(g, n, 10.0);
    p.q = VectorXd::Random(n) * 5;
    // Rows that repeat the bounds exactly, plus n independent rows that are all active.
    p.lb = VectorXd::Constant(n, -0.1);
    p.ub = VectorXd::Constant(n, 0.1);
    p.A.resize(2 * n, n);
    p.A.topRows(n) = MatrixXd::Identity(n, n);
    p.A.bottomRows(n) = MatrixXd::Random(n, n);
    p.l.resize(2 * n);
    p.u.resize(2 * n);
    p.l.head(n) = p.lb;
    p.u.head(n) = p.ub;
    const VectorXd xs = VectorXd::Random(n) * 0.05;
    p.l.tail(n) = p.A.bottomRows(n) * xs;  // equalities: the solution is xs
    p.u.tail(n) = p.l.tail(n);
    ASSERT_EQ(solver.solve(p.view(), r), Status::kSolved) << k;
    ASSERT_TRUE(check_kkt(p, r, kKktTol).empty()) << check_kkt(p, r, kKktTol);
    EXPECT_LE((r.x() - xs).cwiseAbs().maxCoeff(), 1e-10);
    int act = 0;
    for (ActiveSide a : r.row_active()) act += a != ActiveSide::kInactive;
    EXPECT_EQ(act, n);
    // All n bounds active at once: pull hard towards a corner.
    OwnedProblem c;
    c.P = random_spd(g, n, 10.0);
    c.q = VectorXd::Constant(n, 1e3);
    c.A.resize(0, n);
    c.lb = VectorXd::Constant(n, -1);
    c.ub = VectorXd::Constant(n, 1);
    ASSERT_EQ(solver.solve(c.view(), r), Status::kSolved);
    ASSERT_TRUE(check_kkt(c, r, kKktTol).empty()) << check_kkt(c, r, kKktTol);
  }
}

TEST(DenseQp, IllConditionedUpTo1e8) {
  std::mt19937_64 g(9);
  DenseQpSolver solver(20, 60);
  Result r(20, 60);
  for (double cond : {1e6, 1e7, 1e8}) {
    for (int k = 0; k < 300; ++k) {
      GenOptions o;
      o.n_max = 20;
      o.m_max = 60;
      o.cond = cond;
      const OwnedProblem p = random_feasible(g, o);
      ASSERT_EQ(solver.solve(p.view(), r), Status::kSolved);
      // Stationarity is relative to ‖Px‖ so the 1e-9 bound holds at 1e8 conditioning too.
      ASSERT_TRUE(check_kkt(p, r, kKktTol).empty()) << cond << " " << k << ": " << check_kkt(p, r, kKktTol);
    }
  }
}

TEST(DenseQp, TinyAndHugeScalings) {
  std::mt19937_64 g(13);
  DenseQpSolver solver(16, 50);
  Result r(16, 50), ref(16, 50);
  for (int k = 0; k < 100; ++k) {
    GenOptions o;
    o.n_max = 16;
    o.m_max = 50;
    const OwnedProblem p = random_feasible(g, o);
    ASSERT_EQ(solver.solve(p.view(), ref), Status::kSolved);
    const VectorXd x_ref = ref.x();
    for (double s : {1e-6, 1e6}) {
      // Objective scale, row scale and variable scale (x → s·x) at once.
      OwnedProblem q = p;
      // x' = s·x turns ½xᵀPx + qᵀx into ½x'ᵀ(P/s²)x' + (q/s)ᵀx'; scaling the objective by s
      // gives (P/s, q). Rows A x' ∈ [s·l, s·u] are the original rows scaled by s.
      q.P = p.P / s;
      q.q = p.q;
      q.A = p.A;
      q.l = p.l * s;
      q.u = p.u * s;
      if (p.lb.size()) {
        q.lb = p.lb * s;
        q.ub = p.ub * s;
      }
      ASSERT_EQ(solver.solve(q.view(), r), Status::kSolved) << s;
      ASSERT_TRUE(check_kkt(q, r, kKktTol).empty()) << s << ": " << check_kkt(q, r, kKktTol);
      EXPECT_LE((r.x() / s - x_ref).cwiseAbs().maxCoeff(), 1e-8 * (1 + x_ref.cwiseAbs().maxCoeff()));
    }
  }
}

TEST(DenseQp, InfeasibleProblemsGiveCertificates) {
  std::mt19937_64 g(17);
  DenseQpSolver solver(20, 80);
  Result r(20, 80);
  int checked = 0;
  for (int k = 0; k < 500; ++k) {
    GenOptions o;
    o.n_max = 20;
    o.m_min = 2;
    o.m_max = 60;
    OwnedProblem p = random_feasible(g, o);
    // Append a row that is a nonnegative combination of some lower-bounded rows, with a lower
    // limit strictly above what they allow from above: yᵀA x ≥ … contradiction.
    const int m0 = p.m();
    Eigen::RowVectorXd a = Eigen::RowVectorXd::Zero(p.n());
    double cap = 0.0;
    int used = 0;
    for (int i = 0; i < m0 && used < 4; ++i) {
      if (std::isfinite(p.u[i])) {
        const double wgt = uniform(g, 0.5, 2.0);
        a += wgt * p.A.row(i);
        cap += wgt * p.u[i];
        ++used;
      }
    }
    if (used == 0) continue;
    p.A.conservativeResize(m0 + 1, Eigen::NoChange);
    p.l.conservativeResize(m0 + 1);
    p.u.conservativeResize(m0 + 1);
    p.A.row(m0) = a;
    p.l[m0] = cap + uniform(g, 0.1, 1.0);
    p.u[m0] = kInf;
    ASSERT_EQ(solver.solve(p.view(), r), Status::kInfeasible) << k;
    const std::string err = check_certificate(p, r, 1e-9);
    ASSERT_TRUE(err.empty()) << k << ": " << err;
    ++checked;
  }
  EXPECT_GT(checked, 400);
  // Conflicting bounds and rows, and a fixed variable outside a row's range.
  OwnedProblem b;
  b.P = MatrixXd::Identity(2, 2);
  b.q = VectorXd::Zero(2);
  b.A = MatrixXd(1, 2);
  b.A << 1, 1;
  b.l = VectorXd::Constant(1, 3.0);
  b.u = VectorXd::Constant(1, kInf);
  b.lb = VectorXd::Constant(2, -1.0);
  b.ub = VectorXd::Constant(2, 1.0);
  ASSERT_EQ(solver.solve(b.view(), r), Status::kInfeasible);
  EXPECT_TRUE(check_certificate(b, r, 1e-12).empty()) << check_certificate(b, r, 1e-12);
}

// A soft problem (eq 19) whose hard part — joint-velocity rows and torque bounds of the torque
// filter, captured from a re-targeted adversarial episode at γ₁ = γ₂ = 4 — is infeasible. The
// solver used to start from the unconstrained slack minimum t = −ρ/γ ≈ −1e14 and to scale its
// violation test by ‖(x, t)‖∞, so a slack of 2e23 hid a 21 N·m bound violation and the problem was
// reported solved. It must be infeasible with a valid Farkas certificate over the hard rows.
TEST(DenseQp, SoftProblemWithConflictingHardPartIsInfeasible) {
  std::ifstream in(semsafe::testing::data_path("qp/soft_torque_hard_rows_conflict.txt"));
  ASSERT_TRUE(in.good());
  int n = 0, m = 0, soft = 0;
  in >> n >> m >> soft;
  ASSERT_EQ(soft, 1);
  OwnedProblem p;
  p.P.resize(n, n);
  p.A.resize(m, n);
  p.q.resize(n);
  p.l.resize(m);
  p.u.resize(m);
  p.lb.resize(n);
  p.ub.resize(n);
  p.soft_linear.resize(m);
  auto read = [&](double& v) {
    std::string t;
    in >> t;
    v = std::stod(t);  // reads "inf" and "-inf" too
  };
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) read(p.P(i, j));
  for (int i = 0; i < n; ++i) read(p.q[i]);
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < n; ++j) read(p.A(i, j));
  for (auto* v : {&p.l, &p.u}) for (int i = 0; i < m; ++i) read((*v)[i]);
  for (auto* v : {&p.lb, &p.ub}) for (int j = 0; j < n; ++j) read((*v)[j]);
  for (int i = 0; i < m; ++i) read(p.soft_linear[i]);
  ASSERT_TRUE(in.good());
  DenseQpSolver solver(n, m, m);
  Result r(n, m);
  const Status st = solver.solve(p.view(), r);
  if (st == Status::kSolved) {  // would have to be a true solution — it is not one (the old bug)
    double viol = 0.0;
    for (int j = 0; j < n; ++j) viol = std::max({viol, p.lb[j] - r.x()[j], r.x()[j] - p.ub[j]});
    FAIL() << "reported solved: bound violation " << viol << ", slack max " << r.slack().maxCoeff();
  }
  ASSERT_EQ(st, Status::kInfeasible);
  // the certificate: only hard rows may carry weight (a soft row can always be met by its slack)
  const VectorXd y = r.certificate_y();
  double soft_weight = 0.0;
  for (int i = 0; i < m; ++i)
    if (p.soft_linear[i] > 0.0) soft_weight = std::max(soft_weight, std::abs(y[i]));
  EXPECT_EQ(soft_weight, 0.0);
  OwnedProblem hard = p;
  hard.soft_linear.resize(0);
  const std::string err = check_certificate(hard, r, 1e-9);
  EXPECT_TRUE(err.empty()) << err;
}

TEST(DenseQp, NotConvexDetected) {
  DenseQpSolver solver(3, 1);
  Result r(3, 1);
  OwnedProblem p;
  p.P = MatrixXd::Identity(3, 3);
  p.P(2, 2) = -1;
  p.q = VectorXd::Ones(3);
  p.A = MatrixXd::Ones(1, 3);
  p.l = VectorXd::Constant(1, -1);
  p.u = VectorXd::Constant(1, 1);
  ASSERT_EQ(solver.solve(p.view(), r), Status::kNotConvex);
  p.P(2, 2) = 0;  // singular
  ASSERT_EQ(solver.solve(p.view(), r), Status::kNotConvex);
  p.P = MatrixXd::Ones(3, 3);  // rank one
  ASSERT_EQ(solver.solve(p.view(), r), Status::kNotConvex);
}

TEST(DenseQp, NanAndInfInEveryInputRejected) {
  std::mt19937_64 g(19);
  DenseQpSolver solver(6, 8, 8);
  Result r(6, 8);
  GenOptions o;
  o.n_min = o.n_max = 6;
  o.m_min = o.m_max = 8;
  o.with_bounds = false;
  OwnedProblem base = random_feasible(g, o);
  base.lb = VectorXd::Constant(6, -10);
  base.ub = VectorXd::Constant(6, 10);
  base.soft_linear = VectorXd::Zero(8);
  base.soft_quadratic = VectorXd::Zero(8);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  ASSERT_EQ(solver.solve(base.view(), r), Status::kSolved);
  const VectorXd x_before = r.x();
  int cases = 0;
  auto expect_invalid = [&](const OwnedProblem& p, const char* what) {
    ASSERT_EQ(solver.solve(p.view(), r), Status::kInvalidInput) << what;
    EXPECT_EQ(r.x(), x_before) << what << ": x must not be written";
    ++cases;
  };
  for (double bad : {nan, kInf, -kInf}) {
    for (int which = 0; which < 9; ++which) {
      OwnedProblem p = base;
      switch (which) {
        case 0: p.P(3, 1) = bad; break;  // lower triangle (the part that is read)
        case 1: p.P(2, 2) = bad; break;
        case 2: p.q[4] = bad; break;
        case 3: p.A(5, 2) = bad; break;
        case 4: if (std::isnan(bad)) { p.l[1] = bad; } else { p.l[1] = kInf; } break;
        case 5: if (std::isnan(bad)) { p.u[1] = bad; } else { p.u[1] = -kInf; } break;
        case 6: if (std::isnan(bad)) { p.lb[0] = bad; } else { p.lb[0] = kInf; } break;
        case 7: if (std::isnan(bad)) { p.ub[0] = bad; } else { p.ub[0] = -kInf; } break;
        case 8: p.soft_linear[2] = bad; break;
      }
      expect_invalid(p, "non-finite input");
    }
  }
  OwnedProblem p = base;
  p.soft_quadratic[3] = nan;
  expect_invalid(p, "soft_quadratic NaN");
  p = base;
  p.l[0] = p.u[0] + 1;
  expect_invalid(p, "l > u");
  p = base;
  p.lb[0] = p.ub[0] + 1;
  expect_invalid(p, "lb > ub");
  p = base;
  p.l.resize(7);
  expect_invalid(p, "size mismatch");
  DenseQpSolver small(4, 8);
  ASSERT_EQ(small.solve(base.view(), r), Status::kInvalidInput);  // capacity
  EXPECT_GE(cases, 30);
}

TEST(DenseQp, IterationLimitAndTimeLimit) {
  std::mt19937_64 g(23);
  Settings st;
  st.max_iterations = 1;
  DenseQpSolver solver(30, 100, 0, st);
  Result r(30, 100);
  GenOptions o;
  o.n_min = 30;
  o.n_max = 30;
  o.m_min = o.m_max = 100;
  OwnedProblem p = random_feasible(g, o);
  p.q *= 100;  // many active constraints
  EXPECT_EQ(solver.solve(p.view(), r), Status::kIterationLimit);
  EXPECT_EQ(r.iterations, 1);
  solver.settings().max_iterations = 1000;
  solver.settings().time_limit_s = 1e-9;
  EXPECT_EQ(solver.solve(p.view(), r), Status::kTimeLimit);
  solver.settings().time_limit_s = 0;
  EXPECT_EQ(solver.solve(p.view(), r), Status::kSolved);
}

// The set-up (factorisation, warm-start seeding) cannot be interrupted: its time counts against the
// limit once it is done, even when no iteration follows, and its recent peak is reported so that a
// caller with a budget knows what it must have left before it starts a solve.
TEST(DenseQp, TheSetUpCountsAgainstTheTimeLimit) {
  DenseQpSolver solver(3, 2);
  Result r(3, 2);
  OwnedProblem p;
  p.P = MatrixXd::Identity(3, 3);
  p.q = VectorXd::Constant(3, -1.0);  // unconstrained minimum x = (1, 1, 1): inside every row
  p.A = MatrixXd::Identity(2, 3);
  p.l = VectorXd::Constant(2, -10.0);
  p.u = VectorXd::Constant(2, 10.0);
  EXPECT_EQ(solver.max_setup_time_s(), 0.0);
  ASSERT_EQ(solver.solve(p.view(), r), Status::kSolved);
  EXPECT_EQ(r.iterations, 0);  // no iteration: the old per-iteration check never ran
  EXPECT_NEAR(r.x()[0], 1.0, 1e-12);
  const double peak = solver.max_setup_time_s();
  EXPECT_GT(peak, 0.0);
  EXPECT_LE(peak, r.solve_time_s);
  solver.settings().time_limit_s = 1e-12;  // shorter than any set-up
  EXPECT_EQ(solver.solve(p.view(), r), Status::kTimeLimit);
  EXPECT_EQ(r.iterations, 0);
  EXPECT_GE(solver.max_setup_time_s(), 0.999 * peak);  // the peak decays by 0.1 % per solve at most
}

// eq 19: soft CBF rows with linear (and quadratic) slack penalties.
TEST(DenseQp, SoftRowsRelaxConflictingBarriers) {
  const int n = 3;
  OwnedProblem p;
  p.P = MatrixXd::Identity(n, n);
  p.q = VectorXd::Zero(n);
  p.A = MatrixXd(3, n);
  p.A << 1, 0, 0,  //
      -1, 0, 0,    //
      0, 1, 0;
  p.l = VectorXd(3);
  p.l << 1.0, 1.0, -kInf;  // x0 ≥ 1 and −x0 ≥ 1 conflict
  p.u = VectorXd(3);
  p.u << kInf, kInf, 2.0;
  DenseQpSolver solver(n, 3, 3);
  Result r(n, 3);
  ASSERT_EQ(solver.solve(p.view(), r), Status::kInfeasible);
  ASSERT_TRUE(check_certificate(p, r, 1e-12).empty());
  // Soften the second row with a large linear weight: x0 ≥ 1 holds, the second row is relaxed.
  p.soft_linear = VectorXd::Zero(3);
  p.soft_linear[1] = 1e3;
  ASSERT_EQ(solver.solve(p.view(), r), Status::kSolved);
  EXPECT_NEAR(r.x()[0], 1.0, 1e-9);
  EXPECT_NEAR(r.slack()[1], 2.0, 1e-6);
  EXPECT_EQ(r.slack()[0], 0.0);
  EXPECT_TRUE(check_kkt(p, r, kKktTol).empty()) << check_kkt(p, r, kKktTol);
  // A soft row whose multiplier would stay below ρ keeps zero slack (exact penalty).
  p.soft_linear << 10.0, 0.0, 10.0;
  p.l[1] = -kInf;
  p.q << 0, -5, 0;  // pulls x1 to 5 against x1 ≤ 2 (multiplier 3 < ρ = 10)
  ASSERT_EQ(solver.solve(p.view(), r), Status::kSolved);
  EXPECT_NEAR(r.x()[1], 2.0, 1e-12);
  EXPECT_NEAR(r.slack()[2], 0.0, 1e-12);
  EXPECT_NEAR(r.y()[2], 3.0, 1e-9);
  // …and one whose multiplier would exceed ρ gets relaxed, with |y| = ρ + γ t.
  p.q << 0, -50, 0;
  ASSERT_EQ(solver.solve(p.view(), r), Status::kSolved);
  EXPECT_NEAR(r.y()[2], 10.0, 1e-6);
  EXPECT_NEAR(r.x()[1], 40.0, 1e-5);
  EXPECT_NEAR(r.slack()[2], 38.0, 1e-5);
  // Quadratic penalty: min ½x1² − 50x1 + 10t + ½·2t² with x1 ≤ 2 + t → x1 − 50 + y = 0, y = 10 + 2t.
  p.soft_quadratic = VectorXd::Zero(3);
  p.soft_quadratic[2] = 2.0;
  ASSERT_EQ(solver.solve(p.view(), r), Status::kSolved);
  // x1 = 2 + t, 2 + t − 50 + 10 + 2t = 0 → t = 38/3.
  EXPECT_NEAR(r.slack()[2], 38.0 / 3.0, 1e-10);
  EXPECT_NEAR(r.x()[1], 2.0 + 38.0 / 3.0, 1e-10);
  // Too many soft rows for the capacity → invalid input.
  DenseQpSolver no_soft(n, 3, 0);
  EXPECT_EQ(no_soft.solve(p.view(), r), Status::kInvalidInput);
}

TEST(DenseQp, SolveAllocatesNothing) {
  ASSERT_TRUE(semsafe::testing::interposer_active());
  std::mt19937_64 g(29);
  GenOptions o;
  o.n_min = o.n_max = 12;
  o.m_min = o.m_max = 100;
  OwnedProblem p = random_feasible(g, o);
  p.soft_linear = VectorXd::Zero(100);
  p.soft_linear.head(10).setConstant(1e3);
  DenseQpSolver solver(12, 100, 10);
  Result r(12, 100);
  const ProblemView view = p.view();
  std::uint64_t allocs = 0;
  {
    semsafe::testing::AllocationScope scope;
    for (int k = 0; k < 20; ++k) {
      solver.solve(view, r);
      solver.solve(view, r, WarmStart{r.row_active(), r.bound_active()});
    }
    allocs = scope.allocations();
  }
  EXPECT_EQ(allocs, 0u);
  EXPECT_EQ(r.status, Status::kSolved);
}

TEST(DenseQp, ConstructorRejectsBadCapacities) {
  EXPECT_THROW(DenseQpSolver(0, 1), semsafe::Error);
  EXPECT_THROW(DenseQpSolver(2, -1), semsafe::Error);
  EXPECT_THROW(DenseQpSolver(2, 1, 2), semsafe::Error);
  EXPECT_THROW(Result(-1, 0), semsafe::Error);
  EXPECT_STREQ(status_name(Status::kNotConvex), "not_convex");
}

}  // namespace
}  // namespace semsafe::qp::test
