#pragma once
// Sparse QP path for many arms and thousands of rows (docs/realtime.md: where the dense path
// stops paying): an operator-splitting (ADMM) solver following the published OSQP algorithm
// (Stellato et al., Math. Prog. Comp. 2020), written for semsafe, over SuiteSparse LDL + AMD.
//
// Same problem, sign conventions, Result and Status as include/semsafe/qp.hpp:
//   minimise ½xᵀPx + qᵀx  s.t.  l ≤ Ax ≤ u,  lb ≤ x ≤ ub,   P ⪰ 0.
// Internally the bounds are rows of an identity block, so the solver works with
// Ã = [A; I] (m + n rows) and the quasi-definite KKT matrix
//     K(σ, ρ) = [ P + σI    Ãᵀ        ]
//               [ Ã        −diag(1/ρ) ]
// whose AMD ordering and LDLᵀ symbolic analysis are computed once in the constructor. A solve
// refactorises numerically only when P's or A's values differ from the last factorisation or ρ is
// adapted (at most Settings-bounded times per solve), runs ADMM to the tolerances, and then
// polishes: it guesses the active set from the ADMM multipliers and solves the equality-constrained
// KKT system on it (same sparsity pattern, regularised, with iterative refinement), which gives
// active-set accuracy (KKT residuals ~1e-9 or better) when the guess is right; the polished point is
// accepted only if it is primal and dual feasible and has smaller residuals.
#include <Eigen/SparseCore>

#include <memory>

#include "semsafe/qp.hpp"

namespace semsafe::qp {

// Non-owning compressed-sparse-column view (0-based, int indices, columns sorted, no duplicates).
// `col_ptr` has cols + 1 entries; `row_ind` and `values` have col_ptr[cols] entries.
struct CscView {
  int rows = 0;
  int cols = 0;
  const int* col_ptr = nullptr;
  const int* row_ind = nullptr;
  const double* values = nullptr;
  int nnz() const noexcept { return cols > 0 ? col_ptr[cols] : 0; }
  // View of a compressed column-major Eigen sparse matrix (call makeCompressed() first). The
  // matrix must outlive the view.
  static CscView of(const Eigen::SparseMatrix<double, Eigen::ColMajor, int>& M) noexcept {
    return CscView{int(M.rows()), int(M.cols()), M.outerIndexPtr(), M.innerIndexPtr(), M.valuePtr()};
  }
};

// One sparse problem instance. P_upper: n×n, upper triangle only (entries below the diagonal are
// rejected), same pattern as at construction; A: m×n, same pattern as at construction. Vectors as
// in ProblemView (lb/ub may have size 0). Nothing is copied; storage must outlive the solve.
struct SparseProblemView {
  CscView P_upper;
  Eigen::Ref<const Eigen::VectorXd> q;
  CscView A;
  Eigen::Ref<const Eigen::VectorXd> l, u;
  Eigen::Ref<const Eigen::VectorXd> lb, ub;
};

struct SparseSettings {
  int max_iterations = 4000;        // ADMM iterations per solve (hard cap)
  double time_limit_s = 0.0;        // 0: none; checked at every termination check
  double eps_abs = 1e-5;            // ADMM termination (OSQP's absolute/relative criteria)
  double eps_rel = 1e-5;
  double eps_primal_infeasible = 1e-6;  // Farkas test on successive multiplier differences
  double rho = 0.1;                 // initial step size (equality rows use 1e3·rho)
  double sigma = 1e-6;              // primal regularisation
  double alpha = 1.6;               // over-relaxation
  bool adaptive_rho = true;
  int check_interval = 10;          // iterations between residual checks (and ρ updates)
  double adaptive_rho_tolerance = 5.0;  // refactorise when ρ would change by more than this factor
  int max_rho_updates = 4;          // refactorisations for ρ per solve
  bool polish = true;
  double polish_delta = 1e-9;       // regularisation of the polish KKT system
  int polish_refine_iterations = 6;
  // Stage-1 ADMM tolerance before the first polish attempt; if that polish is rejected, ADMM
  // continues to eps_abs/eps_rel and polishes again.
  double polish_first_eps = 1e-3;
  // Warm solves first polish on the previous active set; a rejected candidate is corrected
  // (primal-dual active-set rule: release wrong-sign multipliers, add violated rows) up to this
  // many times before falling back to ADMM. Each attempt costs one numeric factorisation.
  int warm_active_set_corrections = 3;
  double polish_active_tolerance = 0.0;  // extra margin when guessing the active set
};

class SparseQpSolver {
 public:
  // Set-up (allocates; AMD ordering and LDL symbolic factorisation of K). The patterns of P_upper
  // (n×n) and A (m×n) are fixed from here on; their values are read at each solve. Throws
  // semsafe::Error for inconsistent shapes, unsorted/duplicate/out-of-range indices, entries of
  // P below the diagonal, or an AMD failure.
  SparseQpSolver(const CscView& P_upper, const CscView& A, SparseSettings settings = {});
  ~SparseQpSolver();
  SparseQpSolver(SparseQpSolver&&) noexcept;
  SparseQpSolver& operator=(SparseQpSolver&&) noexcept;
  SparseQpSolver(const SparseQpSolver&) = delete;
  SparseQpSolver& operator=(const SparseQpSolver&) = delete;

  // Solves one instance into `result` (capacity ≥ (n, m)); returns result.status. With
  // warm_start the ADMM iterates start from result.x(), result.y(), result.z() of the previous
  // solve into the same Result (they are copied first). noexcept, allocation-free, lock-free.
  // kInvalidInput: wrong sizes/pattern, NaN/Inf, l > u; x not written. kNotConvex: the KKT matrix
  // could not be factorised (P not positive semidefinite). kInfeasible: certificate in result.
  // kIterationLimit / kTimeLimit: the last ADMM iterate is returned.
  Status solve(const SparseProblemView& problem, Result& result, bool warm_start = false) noexcept;

  SparseSettings& settings() noexcept;
  const SparseSettings& settings() const noexcept;
  int n() const noexcept;
  int m() const noexcept;
  int kkt_nnz() const noexcept;     // nonzeros of K (both triangles)
  int factor_nnz() const noexcept;  // nonzeros of L

 private:
  struct Workspace;
  std::unique_ptr<Workspace> w_;
};

}  // namespace semsafe::qp
