#pragma once
// Quadratic programs for the safety filter (docs/formulation.md; targets: docs/realtime.md).
//
//   minimise    ½ xᵀ P x + qᵀ x                      x ∈ Rⁿ
//   subject to  l ≤ A x ≤ u                          A ∈ R^{m×n}, two-sided rows
//               lb ≤ x ≤ ub                          simple bounds
//
// l_i = −∞ or u_i = +∞ make a row one-sided, l_i = u_i makes it an equality, and the same holds
// for the bounds. P must be symmetric positive definite for the dense solver (it reports
// Status::kNotConvex otherwise) and positive semidefinite for the sparse solver.
//
// Sign convention for multipliers (the same for both solvers and for the infeasibility
// certificate), as in OSQP:
//
//   stationarity        P x + q + Aᵀ y + z = 0
//   dual feasibility    y_i ≥ 0 when the row is at its upper limit u_i,
//                       y_i ≤ 0 when it is at its lower limit l_i, y_i = 0 when inactive;
//                       z_j likewise for the bounds ub_j / lb_j.
//   complementarity     y_i (A x − u)_i = 0 for y_i > 0, y_i (A x − l)_i = 0 for y_i < 0.
//
// Infeasibility certificate (Farkas): when a solve returns Status::kInfeasible the result holds
// (y, z) ≠ 0 with  Aᵀ y + z = 0  and  σ(y, z) = Σ_i (u_i y_i⁺ − l_i y_i⁻) + Σ_j (ub_j z_j⁺ − lb_j
// z_j⁻) < 0  (y⁺ = max(y, 0), y⁻ = max(−y, 0)); entries whose limit on the needed side is infinite
// are zero. No x can satisfy the constraints, since 0 = (Aᵀy + z)ᵀx ≥ −σ(y, z) > 0 otherwise.
//
// Real-time contract: constructors allocate (and throw semsafe::Error on bad capacities); every
// `solve` is noexcept, allocates nothing, takes no locks and does no I/O. One solver object must
// not be used by two threads at once; distinct objects are independent.
#include <Eigen/Core>

#include <cstdint>
#include <limits>
#include <memory>
#include <span>
#include <vector>

namespace semsafe::qp {

inline constexpr double kInf = std::numeric_limits<double>::infinity();

// Outcome of a solve. Stable numeric values (the C ABI may expose them).
enum class Status : int {
  kSolved = 0,          // KKT conditions hold to the solver's tolerances
  kInfeasible = 1,      // no x satisfies the hard constraints; a certificate is in the result
  kIterationLimit = 2,  // Settings::max_iterations reached; x is the last iterate (see solvers)
  kTimeLimit = 3,       // Settings::time_limit_s exceeded; x is the last iterate
  kNotConvex = 4,       // P (plus slack weights) is not positive definite (dense solver)
  kInvalidInput = 5,    // NaN/Inf, wrong sizes, l > u, capacity exceeded; x is not written
};

// Human-readable name ("solved", "infeasible", ...). Static storage, never null.
const char* status_name(Status s) noexcept;

// Which side of a row or bound is active (held with equality) at the solution.
enum class ActiveSide : std::uint8_t {
  kInactive = 0,
  kLower = 1,     // (A x)_i = l_i (or x_j = lb_j); multiplier ≤ 0
  kUpper = 2,     // (A x)_i = u_i (or x_j = ub_j); multiplier ≥ 0
  kEquality = 3,  // l_i = u_i; multiplier of either sign
};

// Read-only view of one dense problem instance. Nothing is copied: the referenced storage must
// outlive the solve call. Matrices are column-major Eigen objects (Eigen::MatrixXd, a block of
// one, or a Map with an outer stride). Binding a row-major matrix makes Eigen build a temporary
// copy (an allocation, outside the solver) — pass column-major storage in real-time code.
//
//   P   n×n, symmetric; only the LOWER triangle (including the diagonal) is read.
//   q   n.
//   A   m×n (m may be 0).   l, u   m each (±kInf allowed, l ≤ u).
//   lb, ub   n each, or size 0 meaning "no bounds" (−∞ / +∞).
//   soft_linear     size 0 (all rows hard) or m: ρ_i > 0 marks row i soft (eq 19). Row i then
//                   reads l_i − t_i ≤ (A x)_i ≤ u_i + t_i with a slack t_i ≥ 0 that costs
//                   ρ_i t_i + ½ γ_i t_i². ρ_i = 0 keeps the row hard.
//   soft_quadratic  size 0 or m: γ_i ≥ 0 for the soft rows. The dense solver needs a strictly
//                   convex problem, so it uses max(γ_i, Settings::soft_min_quadratic). A row whose
//                   multiplier stays below ρ_i keeps t_i = 0 exactly (exact-penalty regime, as in
//                   eq 19); a saturated row has |y_i| = ρ_i + γ_i t_i instead of ρ_i, i.e. the
//                   default γ = 1e-8 perturbs the pure-linear eq-19 optimum by O(1e-8·t_i).
struct ProblemView {
  ProblemView(Eigen::Ref<const Eigen::MatrixXd> P_, Eigen::Ref<const Eigen::VectorXd> q_,
              Eigen::Ref<const Eigen::MatrixXd> A_, Eigen::Ref<const Eigen::VectorXd> l_,
              Eigen::Ref<const Eigen::VectorXd> u_, Eigen::Ref<const Eigen::VectorXd> lb_,
              Eigen::Ref<const Eigen::VectorXd> ub_,
              Eigen::Ref<const Eigen::VectorXd> soft_linear_ = empty(),
              Eigen::Ref<const Eigen::VectorXd> soft_quadratic_ = empty())
      : P(P_), q(q_), A(A_), l(l_), u(u_), lb(lb_), ub(ub_), soft_linear(soft_linear_),
        soft_quadratic(soft_quadratic_) {}

  Eigen::Ref<const Eigen::MatrixXd> P;
  Eigen::Ref<const Eigen::VectorXd> q;
  Eigen::Ref<const Eigen::MatrixXd> A;
  Eigen::Ref<const Eigen::VectorXd> l, u;
  Eigen::Ref<const Eigen::VectorXd> lb, ub;
  Eigen::Ref<const Eigen::VectorXd> soft_linear, soft_quadratic;

  // A size-0 vector view (no storage) for the optional arguments.
  static Eigen::Map<const Eigen::VectorXd> empty() noexcept {
    return Eigen::Map<const Eigen::VectorXd>(nullptr, 0);
  }
};

// Solver settings. Plain data; change them between solves (not during one).
struct Settings {
  // Hard cap on active-set changes (dense: every add or drop; sparse: ADMM iterations).
  int max_iterations = 1000;
  // Wall-clock bound for one solve in seconds (steady clock, checked once per iteration);
  // 0 disables it. When hit, the solve returns Status::kTimeLimit.
  double time_limit_s = 0.0;
  // Dense: a constraint counts as violated when its value is below −primal_tolerance·scale,
  // scale = |limit|/‖row‖ + ‖x‖∞ (scale-invariant in rows, objective and variables).
  double primal_tolerance = 1e-12;
  // Dense: a new constraint is treated as linearly dependent on the active set when the part of
  // its normal outside the active span, measured in the P-metric, is below this fraction.
  double dependency_tolerance = 1e-11;
  // Dense: lower limit on γ_i for soft rows (see ProblemView::soft_quadratic).
  double soft_min_quadratic = 1e-8;
};

// Output of a solve, owned by the caller and sized once for (n_max, m_max) so that solving into
// it allocates nothing. Construct it with the same capacities as the solver (or larger). All
// accessors return views of the first n / m entries of the last solve; they are invalidated by
// the next solve into the same object.
class Result {
 public:
  Result() = default;
  Result(int n_max, int m_max);  // allocates; throws semsafe::Error for negative sizes

  Status status = Status::kInvalidInput;
  int iterations = 0;            // dense: active-set changes (adds + drops); sparse: ADMM iterations
  int factorizations = 0;        // sparse: numeric LDLᵀ factorisations in this solve (dense: 0)
  bool polished = false;         // sparse: the returned x comes from the active-set polish step
  double objective = 0.0;        // ½xᵀPx + qᵀx (+ slack cost Σ ρ_i t_i + ½γ_i t_i² when soft)
  double primal_residual = 0.0;  // max violation of rows (relaxed by the slacks) and bounds, ∞-norm
  double dual_residual = 0.0;    // ‖P x + q + Aᵀ y + z‖∞
  double solve_time_s = 0.0;     // wall-clock time of the solve (steady clock)

  int n() const noexcept { return n_; }
  int m() const noexcept { return m_; }
  int n_capacity() const noexcept { return static_cast<int>(x_.size()); }
  int m_capacity() const noexcept { return static_cast<int>(y_.size()); }

  // Primal solution (n). Written on kSolved, kIterationLimit, kTimeLimit and kInfeasible (the last
  // iterate); never written on kInvalidInput or kNotConvex.
  auto x() const noexcept { return x_.head(n_); }
  // Row multipliers (m) and bound multipliers (n), signs as in the header comment.
  auto y() const noexcept { return y_.head(m_); }
  auto z() const noexcept { return z_.head(n_); }
  // Slack t_i ≥ 0 of every row (m); zero for hard rows.
  auto slack() const noexcept { return slack_.head(m_); }
  // Active sides (m rows, n bounds). Pass them back as a warm start.
  std::span<const ActiveSide> row_active() const noexcept { return {row_active_.data(), size_t(m_)}; }
  std::span<const ActiveSide> bound_active() const noexcept { return {bound_active_.data(), size_t(n_)}; }
  // Farkas certificate, valid when status == kInfeasible (see the header comment):
  // Aᵀ y_cert + z_cert = 0 and certificate_support() = σ(y_cert, z_cert) < 0.
  auto certificate_y() const noexcept { return cert_y_.head(m_); }
  auto certificate_z() const noexcept { return cert_z_.head(n_); }
  double certificate_support() const noexcept { return cert_support_; }

 private:
  friend class DenseQpSolver;
  friend class SparseQpSolver;
  friend struct ResultAccess;  // internal to src/qp
  int n_ = 0, m_ = 0;
  Eigen::VectorXd x_, y_, z_, slack_, cert_y_, cert_z_;
  std::vector<ActiveSide> row_active_, bound_active_;
  double cert_support_ = 0.0;
};

// An initial guess of the active set for a warm start: one entry per row (size m) and per bound
// (size n, or 0 for none). Entries that no longer make sense (a side whose limit is now infinite,
// a row that became dependent on the others, a multiplier of the wrong sign) are dropped; the
// result is always the exact optimum, the guess only changes how fast it is reached.
struct WarmStart {
  std::span<const ActiveSide> rows;
  std::span<const ActiveSide> bounds;
};

// Dual active-set solver (Goldfarb–Idnani 1983) for small dense strictly convex QPs.
//
// Starts from the unconstrained minimum (cold) or from the minimum on a guessed active set
// (warm) and adds the most violated constraint (row-norm scaled) one at a time, dropping
// constraints whose multiplier would change sign, so that every iterate is dual feasible and the
// active set is the exact one at the end: KKT residuals are at round-off level. The factors are
// J = L⁻ᵀQ and the upper-triangular R with L⁻¹N = Q[R; 0] (N: active normals), updated with
// Givens rotations on every add and drop (O(n²) each); each iteration evaluates all rows with one
// matrix–vector product (O(mn)).
//
// Soft rows (eq 19) are handled by augmenting the variable with one slack per soft row inside the
// workspace; the caller passes the plain problem and reads Result::slack().
class DenseQpSolver {
 public:
  // Allocates all workspace for problems with n ≤ n_max variables, m ≤ m_max rows and at most
  // soft_max soft rows. Throws semsafe::Error(kInvalidArgument) for n_max < 1, m_max < 0,
  // soft_max < 0 or soft_max > m_max.
  DenseQpSolver(int n_max, int m_max, int soft_max = 0, Settings settings = {});
  ~DenseQpSolver();
  DenseQpSolver(DenseQpSolver&&) noexcept;
  DenseQpSolver& operator=(DenseQpSolver&&) noexcept;
  DenseQpSolver(const DenseQpSolver&) = delete;
  DenseQpSolver& operator=(const DenseQpSolver&) = delete;

  // Cold solve. Writes `result` (which must have capacity ≥ (n, m)) and returns result.status.
  // Never throws, never allocates. On kInvalidInput / kNotConvex x is not written.
  Status solve(const ProblemView& problem, Result& result) noexcept;
  // Warm solve from a guessed active set (typically the previous result's row_active() and
  // bound_active(); the guess may alias `result`, it is copied first).
  Status solve(const ProblemView& problem, Result& result, WarmStart guess) noexcept;

  Settings& settings() noexcept;
  const Settings& settings() const noexcept;
  int n_max() const noexcept;
  int m_max() const noexcept;
  int soft_max() const noexcept;
  // The recent peak of a solve's set-up time [s] (factorisation and warm-start seeding, which the
  // time limit cannot interrupt; the peak decays by 0.1 % per solve; 0 before the first): what a
  // caller with a time budget must have left before it starts a solve.
  double max_setup_time_s() const noexcept;

 private:
  struct Workspace;
  std::unique_ptr<Workspace> w_;
};

}  // namespace semsafe::qp
