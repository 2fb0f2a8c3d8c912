// Dense dual active-set QP solver (Goldfarb & Idnani, Math. Programming 27, 1983).
//
// Notation (see include/semsafe/qp.hpp for the problem):
//   every side of every row or bound is a constraint  nᵀx ≥ b  with
//     row lower  n = ( a_i, +e_slack),  b =  l_i        row upper  n = (−a_i, +e_slack),  b = −u_i
//     bound lower n = e_j,             b = lb_j        bound upper n = −e_j,             b = −ub_j
//   (the slack entry only for soft rows). The augmented variable is (x, t), N = n + #soft.
//   P_aug = L Lᵀ, J = L⁻ᵀ Q, L⁻¹ N_act = Q [R; 0]; then Jᵀ N_act = [R; 0] and P_aug⁻¹ = J Jᵀ.
//   Adding constraint p with d = Jᵀ n_p:   primal direction z = J₂ d₂, dual direction r = R⁻¹ d₁.
// Iterates are always dual feasible (multipliers u ≥ 0 on active inequalities) and minimise the
// objective on their active set; the method ends when no constraint is violated.
#include <algorithm>
#include <chrono>
#include <cmath>

#include "qp/result_access.hpp"
#include "semsafe/error.hpp"
#include "semsafe/qp.hpp"

namespace semsafe::qp {

namespace {
using Clock = std::chrono::steady_clock;
constexpr int kNone = -1;
}  // namespace

struct DenseQpSolver::Workspace {
  int n_max, m_max, soft_max, N_max;
  Settings settings;

  // Per-solve sizes and the problem being solved.
  int n = 0, m = 0, s = 0, N = 0;
  const ProblemView* prob = nullptr;

  Eigen::MatrixXd L, J, R;  // N_max × N_max
  Eigen::VectorXd x, qa, lbv, ubv, d, zdir, r, u, w, v, np, b_act;
  Eigen::VectorXd Ax, work_m;
  mutable Eigen::VectorXd row_norm;  // per solve: ‖n_i‖ once computed, −1 until then (see norm_of_row)
  bool updated_since_solve = false;  // x, u or the active set changed by steps since solve_on_active_set
  double setup_peak_s = 0.0;         // the recent peak of a solve's set-up time (see max_setup_time_s)
  std::vector<int> iact;          // active constraint ids, in R's column order
  std::vector<int> slack_of_row;  // −1 for hard rows
  std::vector<int> row_of_slack;
  std::vector<std::uint8_t> row_state, bound_state;  // 0 inactive, 1 lower, 2 upper
  std::vector<ActiveSide> guess_rows, guess_bounds;
  int nact = 0;
  int iterations = 0;

  Workspace(int n_max_, int m_max_, int soft_max_, const Settings& st)
      : n_max(n_max_), m_max(m_max_), soft_max(soft_max_), N_max(n_max_ + soft_max_), settings(st) {
    L.setZero(N_max, N_max);
    J.setZero(N_max, N_max);
    R.setZero(N_max, N_max);
    for (Eigen::VectorXd* vec : {&x, &qa, &lbv, &ubv, &d, &zdir, &r, &u, &w, &v, &np, &b_act}) {
      vec->setZero(N_max);
    }
    Ax.setZero(m_max);
    row_norm.setZero(m_max);
    work_m.setZero(m_max);
    iact.assign(size_t(N_max), kNone);
    slack_of_row.assign(size_t(m_max), kNone);
    row_of_slack.assign(size_t(soft_max), kNone);
    row_state.assign(size_t(m_max), 0);
    bound_state.assign(size_t(N_max), 0);
    guess_rows.assign(size_t(m_max), ActiveSide::kInactive);
    guess_bounds.assign(size_t(N_max), ActiveSide::kInactive);
  }

  // ---- constraint helpers (id = 2·k + side, k < m rows, k ≥ m bounds of variable k − m) ------
  static int side_of(int id) noexcept { return id & 1; }
  static int index_of(int id) noexcept { return id >> 1; }
  bool is_row(int id) const noexcept { return index_of(id) < m; }

  double row_lower(int i) const noexcept { return prob->l[i]; }
  double row_upper(int i) const noexcept { return prob->u[i]; }

  bool is_equality(int id) const noexcept {
    const int k = index_of(id);
    if (k < m) return slack_of_row[size_t(k)] == kNone && row_lower(k) == row_upper(k);
    const int j = k - m;
    return lbv[j] == ubv[j];
  }

  // Right-hand side b of nᵀx ≥ b.
  double rhs(int id) const noexcept {
    const int k = index_of(id);
    if (k < m) return side_of(id) == 0 ? row_lower(k) : -row_upper(k);
    const int j = k - m;
    return side_of(id) == 0 ? lbv[j] : -ubv[j];
  }

  // nᵀx − b at the current x, computed directly (O(n)).
  double value(int id) const noexcept {
    const int k = index_of(id);
    if (k < m) {
      double ax = prob->A.row(k).dot(x.head(n));
      const double t = slack_of_row[size_t(k)] == kNone ? 0.0 : x[n + slack_of_row[size_t(k)]];
      return side_of(id) == 0 ? ax + t - row_lower(k) : -ax + t + row_upper(k);
    }
    const int j = k - m;
    return side_of(id) == 0 ? x[j] - lbv[j] : ubv[j] - x[j];
  }

  // d = Jᵀ n for constraint id (O(N·n)).
  void compute_d(int id) noexcept {
    const int k = index_of(id);
    const double sign = side_of(id) == 0 ? 1.0 : -1.0;
    if (k < m) {
      np.head(n) = sign * prob->A.row(k).transpose();
      d.head(N).noalias() = J.topLeftCorner(n, N).transpose() * np.head(n);
      const int sl = slack_of_row[size_t(k)];
      if (sl != kNone) d.head(N) += J.row(n + sl).head(N).transpose();
    } else {
      d.head(N) = sign * J.row(k - m).head(N).transpose();
    }
  }

  // Givens rotation (c, s) with c·a + s·b = h ≥ 0, −s·a + c·b = 0.
  static void givens(double a, double b, double& c, double& s, double& h) noexcept {
    h = std::sqrt(a * a + b * b);
    if (h == 0.0) {
      c = 1.0;
      s = 0.0;
      return;
    }
    c = a / h;
    s = b / h;
  }

  void rotate_J_columns(int j0, int j1, double c, double s) noexcept {
    double* a = J.col(j0).data();
    double* b = J.col(j1).data();
    for (int i = 0; i < N; ++i) {
      const double ai = a[i], bi = b[i];
      a[i] = c * ai + s * bi;
      b[i] = -s * ai + c * bi;
    }
  }

  // Append constraint id (with d = Jᵀn already computed) to the active set.
  void add_active(int id, double multiplier) noexcept {
    for (int j = N - 1; j > nact; --j) {
      if (d[j] == 0.0) continue;
      double c, s, h;
      givens(d[j - 1], d[j], c, s, h);
      d[j - 1] = h;
      d[j] = 0.0;
      rotate_J_columns(j - 1, j, c, s);
    }
    for (int i = 0; i <= nact; ++i) R(i, nact) = d[i];
    iact[size_t(nact)] = id;
    u[nact] = multiplier;
    ++nact;
    set_state(id, true);
  }

  void set_state(int id, bool active) noexcept {
    const int k = index_of(id);
    const std::uint8_t st = active ? std::uint8_t(1 + side_of(id)) : 0;
    if (k < m) {
      row_state[size_t(k)] = st;
    } else {
      bound_state[size_t(k - m)] = st;
    }
  }

  bool is_active(int id) const noexcept {
    const int k = index_of(id);
    return k < m ? row_state[size_t(k)] != 0 : bound_state[size_t(k - m)] != 0;
  }

  // Remove the active constraint at position pos, restoring R to triangular form.
  void drop_active(int pos) noexcept {
    set_state(iact[size_t(pos)], false);
    for (int c = pos; c < nact - 1; ++c) {
      for (int i = 0; i <= c + 1; ++i) R(i, c) = R(i, c + 1);
      iact[size_t(c)] = iact[size_t(c + 1)];
      u[c] = u[c + 1];
    }
    --nact;
    for (int j = pos; j < nact; ++j) {
      double c, s, h;
      givens(R(j, j), R(j + 1, j), c, s, h);
      R(j, j) = h;
      R(j + 1, j) = 0.0;
      for (int col = j + 1; col < nact; ++col) {
        const double a = R(j, col), b = R(j + 1, col);
        R(j, col) = c * a + s * b;
        R(j + 1, col) = -s * a + c * b;
      }
      rotate_J_columns(j, j + 1, c, s);
    }
    for (int i = 0; i <= nact; ++i) R(i, nact) = 0.0;
  }

  // r = R⁻¹ d₁.
  void solve_r() noexcept {
    for (int i = nact - 1; i >= 0; --i) {
      double acc = d[i];
      for (int j = i + 1; j < nact; ++j) acc -= R(i, j) * r[j];
      r[i] = acc / R(i, i);
    }
  }

  // Minimum of the objective on the active set (as equalities) and its multipliers:
  //   x = J₁ R⁻ᵀ b − J₂ J₂ᵀ q,   u = R⁻¹ (R⁻ᵀ b + J₁ᵀ q).
  void solve_on_active_set() noexcept {
    updated_since_solve = false;
    w.head(N).noalias() = J.topLeftCorner(N, N).transpose() * qa.head(N);
    for (int i = 0; i < nact; ++i) {
      double acc = rhs(iact[size_t(i)]);
      for (int j = 0; j < i; ++j) acc -= R(j, i) * v[j];
      v[i] = acc / R(i, i);
    }
    for (int i = nact - 1; i >= 0; --i) {
      double acc = v[i] + w[i];
      for (int j = i + 1; j < nact; ++j) acc -= R(i, j) * u[j];
      u[i] = acc / R(i, i);
    }
    x.head(N).noalias() = J.block(0, nact, N, N - nact) * w.segment(nact, N - nact);
    x.head(N) = -x.head(N);
    if (nact > 0) x.head(N).noalias() += J.topLeftCorner(N, nact) * v.head(nact);
  }

  // Cholesky of P_aug into L and J = L⁻ᵀ. Returns false when P_aug is not positive definite.
  // Both loops run down contiguous columns (column-major storage); the sums are taken in the same
  // order as the textbook dot-product forms, so the factors do not depend on the loop order.
  bool factorize() noexcept {
    const auto& P = prob->P;
    for (int j = 0; j < N; ++j) {
      double* lj = &L(0, j);
      for (int i = j; i < N; ++i) lj[i] = (i < n) ? P(i, j) : (i == j ? qa_quadratic(i - n) : 0.0);
    }
    // Left-looking: column k of L from the columns before it.
    // A pivot below 1e-12 of its diagonal entry means P is singular or indefinite to working
    // precision (condition numbers up to ~1e12 pass).
    for (int k = 0; k < N; ++k) {
      double* lk = &L(0, k);
      const double diag = lk[k];
      for (int j = 0; j < k; ++j) {
        const double* lj = &L(0, j);
        const double lkj = lj[k];
        if (lkj == 0.0) continue;  // block-diagonal P (one block per arm): half the columns are zero
        for (int i = k; i < N; ++i) lk[i] -= lj[i] * lkj;
      }
      const double dk = lk[k];
      if (!(diag > 0.0) || !(dk > 1e-12 * diag)) return false;
      const double lkk = std::sqrt(dk);
      lk[k] = lkk;
      for (int i = k + 1; i < N; ++i) lk[i] /= lkk;
    }
    // J = L⁻ᵀ (upper triangular): column c of L⁻¹ by forward substitution into column c of J,
    // then the block is transposed in place.
    J.topLeftCorner(N, N).setZero();
    for (int c = 0; c < N; ++c) {
      double* xc = &J(0, c);
      xc[c] = 1.0;
      for (int k = c; k < N; ++k) {
        const double xk = xc[k] / L(k, k);
        xc[k] = xk;
        if (xk == 0.0) continue;
        const double* lk = &L(0, k);
        for (int i = k + 1; i < N; ++i) xc[i] -= lk[i] * xk;
      }
    }
    for (int i = 0; i < N; ++i)
      for (int j = i + 1; j < N; ++j) std::swap(J(i, j), J(j, i));
    return true;
  }

  // γ of slack sl (the quadratic weight), with the floor from the settings.
  double qa_quadratic(int sl) const noexcept {
    const int i = row_of_slack[size_t(sl)];
    const double g = prob->soft_quadratic.size() > 0 ? prob->soft_quadratic[i] : 0.0;
    return std::max(g, settings.soft_min_quadratic);
  }

  void compute_Ax() noexcept {
    if (m > 0) Ax.head(m).noalias() = prob->A * x.head(n);
  }

  // Most violated inactive constraint (equalities first), or kNone. `value_out` gets nᵀx − b.
  int most_violated(double& value_out) const noexcept {
    // the scale of x: its first n entries only. A slack can be far larger than x (an ill-posed soft
    // row), and rounding in a bound or a hard row does not grow with it; a soft row's own slack
    // enters that row's scale below.
    const double xinf = n > 0 ? x.head(n).cwiseAbs().maxCoeff() : 0.0;
    const double tol = settings.primal_tolerance;
    int best = kNone, best_eq = kNone;
    double best_v = 0.0, best_eq_v = 0.0, best_val = 0.0, best_eq_val = 0.0;
    auto consider = [&](int id, double val, double lim, double nrm, bool eq) {
      // violated: val/nrm < −tol (|lim|/nrm + xinf), i.e. val < −tol (|lim| + xinf nrm), nrm > 0
      if (!(val < -tol * (std::abs(lim) + xinf * nrm))) return;
      const double vn = val / nrm;
      if (eq) {
        if (vn < best_eq_v) {
          best_eq_v = vn;
          best_eq = id;
          best_eq_val = val;
        }
      } else if (vn < best_v) {
        best_v = vn;
        best = id;
        best_val = val;
      }
    };
    const double* lo_v = prob->l.data();
    const double* hi_v = prob->u.data();
    for (int i = 0; i < m; ++i) {
      if (row_state[size_t(i)] != 0) continue;
      const int sl = slack_of_row[size_t(i)];
      const double t = sl == kNone ? 0.0 : x[n + sl];
      const double lo = lo_v[i], hi = hi_v[i];
      // an infinite limit gives +∞ here, never a violation
      const double v_lo = Ax[i] + t - lo, v_hi = hi - Ax[i] + t;
      if (!(v_lo < 0.0) && !(v_hi < 0.0)) continue;  // the common case: both sides satisfied
      const bool eq = sl == kNone && lo == hi;
      const double nrm = norm_of_row(i);
      const double at = std::abs(t);  // the slack's own rounding (0 for a hard row)
      if (lo != -kInf) consider(2 * i, v_lo, std::abs(lo) + at, nrm, eq);
      if (hi != kInf) consider(2 * i + 1, v_hi, std::abs(hi) + at, nrm, eq);
    }
    for (int j = 0; j < N; ++j) {
      if (bound_state[size_t(j)] != 0) continue;
      const double lo = lbv[j], hi = ubv[j];
      const bool eq = lo == hi;
      const int k = m + j;
      const double ax = j < n ? 0.0 : std::abs(x[j]);  // a slack's bound: scaled by the slack
      if (lo != -kInf) consider(2 * k, x[j] - lo, std::abs(lo) + ax, 1.0, eq);
      if (hi != kInf) consider(2 * k + 1, hi - x[j], std::abs(hi) + ax, 1.0, eq);
    }
    if (best_eq != kNone) {
      value_out = best_eq_val;
      return best_eq;
    }
    value_out = best_val;
    return best;
  }

  // Row norm ‖n‖ including the slack coefficient (1 for a zero row), computed when first asked
  // for in a solve: only rows that some iterate violates need it, typically a handful.
  double norm_of_row(int i) const noexcept {
    double& nrm = row_norm[i];
    if (nrm < 0.0) {
      double s2 = prob->A.row(i).squaredNorm();
      if (slack_of_row[size_t(i)] != kNone) s2 += 1.0;
      nrm = s2 > 0.0 ? std::sqrt(s2) : 1.0;
    }
    return nrm;
  }

  // True when every entry of A is finite: A − A is 0 there and NaN at a NaN or ±∞ entry, and the
  // (vectorised) sum keeps the NaN.
  bool a_finite() const noexcept {
    if (m == 0) return true;
    const double z = (prob->A.array() - prob->A.array()).sum();
    return z == 0.0;
  }

  // Checks sizes, capacities and finiteness; fills the augmented bounds and slack maps.
  bool prepare(const ProblemView& p, const Result& res) noexcept {
    const Eigen::Index n_ = p.q.size();
    const Eigen::Index m_ = p.A.rows();
    if (n_ < 1 || n_ > n_max || m_ > m_max) return false;
    if (p.P.rows() != n_ || p.P.cols() != n_) return false;
    if (m_ > 0 && p.A.cols() != n_) return false;
    if (p.l.size() != m_ || p.u.size() != m_) return false;
    if (!((p.lb.size() == 0 && p.ub.size() == 0) || (p.lb.size() == n_ && p.ub.size() == n_))) return false;
    if (p.soft_linear.size() != 0 && p.soft_linear.size() != m_) return false;
    if (p.soft_quadratic.size() != 0 && p.soft_quadratic.size() != m_) return false;
    if (res.n_capacity() < n_ || res.m_capacity() < m_) return false;
    n = int(n_);
    m = int(m_);
    for (int j = 0; j < n; ++j) {
      for (int i = j; i < n; ++i) {
        if (!std::isfinite(p.P(i, j))) return false;
      }
    }
    if (!all_finite(p.q)) return false;
    // A's finiteness is checked at the end, once the sizes are known to be right.
    for (int i = 0; i < m; ++i) {
      if (!valid_limits(p.l[i], p.u[i])) return false;
    }
    for (int j = 0; j < p.lb.size(); ++j) {
      if (!valid_limits(p.lb[j], p.ub[j])) return false;
    }
    s = 0;
    std::fill(slack_of_row.begin(), slack_of_row.begin() + m, kNone);
    for (int i = 0; i < m && p.soft_linear.size() != 0; ++i) {
      const double rho = p.soft_linear[i];
      const double gam = p.soft_quadratic.size() ? p.soft_quadratic[i] : 0.0;
      if (!std::isfinite(rho) || rho < 0.0 || !std::isfinite(gam) || gam < 0.0) return false;
      if (rho > 0.0 || gam > 0.0) {
        if (s >= soft_max) return false;
        slack_of_row[size_t(i)] = s;
        row_of_slack[size_t(s)] = i;
        ++s;
      }
    }
    N = n + s;
    prob = &p;
    if (!a_finite()) return false;
    row_norm.head(m).setConstant(-1.0);
    for (int j = 0; j < n; ++j) {
      lbv[j] = p.lb.size() ? p.lb[j] : -kInf;
      ubv[j] = p.ub.size() ? p.ub[j] : kInf;
      qa[j] = p.q[j];
    }
    for (int k = 0; k < s; ++k) {
      lbv[n + k] = 0.0;
      ubv[n + k] = kInf;
      qa[n + k] = p.soft_linear[row_of_slack[size_t(k)]];
    }
    return true;
  }

  // Starts every slack at its bound t = 0 (active, multiplier ρ ≥ 0: dual feasible) instead of
  // at the unconstrained minimum t = −ρ/γ, which is −1e14 for ρ = 1e6 and the default γ floor
  // 1e-8: the steps back from there cost x all its digits.
  void seed_slack_bounds() noexcept {
    for (int j = n; j < N; ++j) {
      const int id = 2 * (m + j);
      if (nact >= N || is_active(id)) continue;
      compute_d(id);
      const double dn = d.head(N).norm();
      const double d2 = d.segment(nact, N - nact).norm();
      if (d2 > settings.dependency_tolerance * dn) add_active(id, 0.0);
    }
  }

  // Adds the guessed constraints that are still meaningful (equalities first).
  void apply_guess(int m_guess, int n_guess) noexcept {
    auto try_add = [&](int id) {
      if (nact >= N || is_active(id)) return;
      compute_d(id);
      const double dn = d.head(N).norm();
      const double d2 = d.segment(nact, N - nact).norm();
      if (!(d2 > settings.dependency_tolerance * dn)) return;
      add_active(id, 0.0);
    };
    auto row_id = [&](int i, ActiveSide g) -> int {
      const double lo = row_lower(i), hi = row_upper(i);
      if (g == ActiveSide::kEquality || lo == hi) {
        if (slack_of_row[size_t(i)] != kNone) return g == ActiveSide::kUpper ? 2 * i + 1 : (g == ActiveSide::kLower ? 2 * i : kNone);
        return lo == hi ? 2 * i : kNone;
      }
      if (g == ActiveSide::kLower && lo != -kInf) return 2 * i;
      if (g == ActiveSide::kUpper && hi != kInf) return 2 * i + 1;
      return kNone;
    };
    auto bound_id = [&](int j, ActiveSide g) -> int {
      const int k = m + j;
      if (g == ActiveSide::kEquality || lbv[j] == ubv[j]) return lbv[j] == ubv[j] ? 2 * k : kNone;
      if (g == ActiveSide::kLower && lbv[j] != -kInf) return 2 * k;
      if (g == ActiveSide::kUpper && ubv[j] != kInf) return 2 * k + 1;
      return kNone;
    };
    for (int pass = 0; pass < 2; ++pass) {
      for (int i = 0; i < m_guess; ++i) {
        const ActiveSide g = guess_rows[size_t(i)];
        if (g == ActiveSide::kInactive) continue;
        const int id = row_id(i, g);
        if (id == kNone || is_equality(id) != (pass == 0)) continue;
        try_add(id);
      }
      for (int j = 0; j < n_guess; ++j) {
        const ActiveSide g = guess_bounds[size_t(j)];
        if (g == ActiveSide::kInactive) continue;
        const int id = bound_id(j, g);
        if (id == kNone || is_equality(id) != (pass == 0)) continue;
        try_add(id);
      }
    }
  }

  Status run(const ProblemView& p, Result& res, const WarmStart* guess) noexcept;
  // ax_current: Ax already holds A x for the final x (skips one product).
  void write_result(Result& res, Status st, bool ax_current = false) noexcept;
  void write_certificate(Result& res, int p_id) noexcept;
};

void DenseQpSolver::Workspace::write_certificate(Result& res, int p_id) noexcept {
  auto& cy = ResultAccess::cert_y(res);
  auto& cz = ResultAccess::cert_z(res);
  cy.head(m).setZero();
  cz.head(n).setZero();
  // Σ w_j n_j = 0 with w_p = 1, w_j = −r_j: n_p = N_act r because z = 0 (see run()).
  auto accumulate = [&](int id, double wgt) {
    const int k = index_of(id);
    const double signed_w = side_of(id) == 0 ? -wgt : wgt;
    if (k < m) {
      cy[k] += signed_w;
    } else if (k - m < n) {
      cz[k - m] += signed_w;
    }
  };
  accumulate(p_id, 1.0);
  for (int j = 0; j < nact; ++j) accumulate(iact[size_t(j)], -r[j]);
  double scale = 0.0;
  if (m > 0) scale = cy.head(m).cwiseAbs().maxCoeff();
  scale = std::max(scale, cz.head(n).cwiseAbs().maxCoeff());
  if (scale > 0.0) {
    cy.head(m) /= scale;
    cz.head(n) /= scale;
  }
  double sigma = 0.0;
  auto support = [](double yv, double lo, double hi) {
    if (yv > 0.0) return hi == kInf ? kInf : hi * yv;
    if (yv < 0.0) return lo == -kInf ? kInf : lo * yv;
    return 0.0;
  };
  for (int i = 0; i < m; ++i) sigma += support(cy[i], row_lower(i), row_upper(i));
  for (int j = 0; j < n; ++j) sigma += support(cz[j], lbv[j], ubv[j]);
  ResultAccess::cert_support(res) = sigma;
}

void DenseQpSolver::Workspace::write_result(Result& res, Status st, bool ax_current) noexcept {
  const ProblemView& p = *prob;
  ResultAccess::set_dims(res, n, m);
  auto& rx = ResultAccess::x(res);
  auto& ry = ResultAccess::y(res);
  auto& rz = ResultAccess::z(res);
  auto& rs = ResultAccess::slack(res);
  auto& ra = ResultAccess::row_active(res);
  auto& ba = ResultAccess::bound_active(res);
  rx.head(n) = x.head(n);
  ry.head(m).setZero();
  rz.head(n).setZero();
  for (int i = 0; i < m; ++i) {
    const int sl = slack_of_row[size_t(i)];
    rs[i] = sl == kNone ? 0.0 : x[n + sl];
    ra[size_t(i)] = ActiveSide::kInactive;
  }
  for (int j = 0; j < n; ++j) ba[size_t(j)] = ActiveSide::kInactive;
  for (int a = 0; a < nact; ++a) {
    const int id = iact[size_t(a)];
    const int k = index_of(id);
    const double yv = side_of(id) == 0 ? -u[a] : u[a];
    const bool eq = is_equality(id);
    const ActiveSide side = eq ? ActiveSide::kEquality : (side_of(id) == 0 ? ActiveSide::kLower : ActiveSide::kUpper);
    if (k < m) {
      ry[k] += yv;
      ra[size_t(k)] = side;
    } else if (k - m < n) {
      rz[k - m] += yv;
      ba[size_t(k - m)] = side;
    }
  }
  // Residuals and objective (O(n² + mn)).
  double obj = 0.0, dual = 0.0, primal = 0.0;
  // w ← P x (lower triangle only), then stationarity.
  for (int i = 0; i < n; ++i) w[i] = 0.0;
  for (int j = 0; j < n; ++j) {
    w[j] += p.P(j, j) * x[j];
    for (int i = j + 1; i < n; ++i) {
      w[i] += p.P(i, j) * x[j];
      w[j] += p.P(i, j) * x[i];
    }
  }
  obj = 0.5 * x.head(n).dot(w.head(n)) + p.q.dot(x.head(n));
  for (int k = 0; k < s; ++k) {
    const double t = x[n + k];
    obj += qa[n + k] * t + 0.5 * qa_quadratic(k) * t * t;
  }
  w.head(n) += p.q;
  // Aᵀy: y is zero off the active set, so sum the active rows only (O(nact·n), not O(mn))
  for (int a = 0; a < nact; ++a) {
    const int k = index_of(iact[size_t(a)]);
    if (k < m) {
      const double yv = side_of(iact[size_t(a)]) == 0 ? -u[a] : u[a];
      w.head(n) += yv * p.A.row(k).transpose();
    }
  }
  w.head(n) += rz.head(n);
  dual = w.head(n).cwiseAbs().maxCoeff();
  if (!ax_current) compute_Ax();
  for (int i = 0; i < m; ++i) {
    const double t = rs[i];
    primal = std::max(primal, std::max(row_lower(i) - (Ax[i] + t), (Ax[i] - t) - row_upper(i)));
  }
  for (int j = 0; j < n; ++j) primal = std::max(primal, std::max(lbv[j] - x[j], x[j] - ubv[j]));
  res.objective = obj;
  res.primal_residual = std::max(primal, 0.0);
  res.dual_residual = dual;
  res.iterations = iterations;
  res.factorizations = 0;
  res.polished = false;
  res.status = st;
}

Status DenseQpSolver::Workspace::run(const ProblemView& p, Result& res, const WarmStart* guess) noexcept {
  const auto t0 = Clock::now();
  auto finish = [&](Status st) {
    res.status = st;
    res.solve_time_s = std::chrono::duration<double>(Clock::now() - t0).count();
    return st;
  };
  if (!prepare(p, res)) {
    res.iterations = 0;
    return finish(Status::kInvalidInput);
  }
  // Copy the guess first: it may alias `res`.
  int m_guess = 0, n_guess = 0;
  if (guess != nullptr) {
    if ((guess->rows.size() != 0 && guess->rows.size() != size_t(m)) ||
        (guess->bounds.size() != 0 && guess->bounds.size() != size_t(n))) {
      res.iterations = 0;
      return finish(Status::kInvalidInput);
    }
    m_guess = int(guess->rows.size());
    n_guess = int(guess->bounds.size());
    std::copy(guess->rows.begin(), guess->rows.end(), guess_rows.begin());
    std::copy(guess->bounds.begin(), guess->bounds.end(), guess_bounds.begin());
  }
  iterations = 0;
  nact = 0;
  std::fill(row_state.begin(), row_state.begin() + m, std::uint8_t(0));
  std::fill(bound_state.begin(), bound_state.begin() + N, std::uint8_t(0));
  if (!factorize()) {
    res.iterations = 0;
    return finish(Status::kNotConvex);
  }
  R.topLeftCorner(N, N).setZero();

  const bool timed = settings.time_limit_s > 0.0;
  const auto elapsed = [&] { return std::chrono::duration<double>(Clock::now() - t0).count(); };
  if (m_guess + n_guess > 0 || s > 0) {
    seed_slack_bounds();
    if (m_guess + n_guess > 0) apply_guess(m_guess, n_guess);
    // Restore dual feasibility: drop guessed inequalities with negative multipliers.
    for (;;) {
      solve_on_active_set();
      if (timed && elapsed() > settings.time_limit_s) break;  // checked below
      int worst = kNone;
      double worst_u = 0.0;
      for (int a = 0; a < nact; ++a) {
        if (!is_equality(iact[size_t(a)]) && u[a] < worst_u) {
          worst_u = u[a];
          worst = a;
        }
      }
      if (worst == kNone) break;
      drop_active(worst);
      ++iterations;
    }
  } else {
    solve_on_active_set();  // unconstrained minimum x = −P⁻¹q
  }
  // The set-up (factorisation, warm-start seeding) is not interruptible: its time is checked once
  // it is done, and its recent peak (decaying 0.1 % per solve) is what a caller with a time budget
  // must have left before it starts a solve (max_setup_time_s).
  const double setup_s = elapsed();
  setup_peak_s = std::max(setup_s, 0.999 * setup_peak_s);
  if (timed && setup_s > settings.time_limit_s) {
    write_result(res, Status::kTimeLimit);
    return finish(Status::kTimeLimit);
  }

  const int max_it = settings.max_iterations;
  int refinements = 0;
  for (;;) {
    compute_Ax();
    double sp = 0.0;
    const int pid = most_violated(sp);
    if (pid == kNone) {
      if (refinements == 0 && nact > 0 && updated_since_solve) {
        // Recompute x and u from the final factors: removes the drift that many rank-one steps
        // accumulate on ill-conditioned problems, then re-check feasibility once.
        ++refinements;
        solve_on_active_set();
        for (int a = 0; a < nact; ++a) {
          if (u[a] < 0.0 && !is_equality(iact[size_t(a)])) u[a] = 0.0;
        }
        continue;
      }
      write_result(res, Status::kSolved, /*ax_current=*/true);  // Ax was computed for this x above
      return finish(Status::kSolved);
    }
    double uplus = 0.0;
    for (;;) {
      if (iterations >= max_it) {
        write_result(res, Status::kIterationLimit);
        return finish(Status::kIterationLimit);
      }
      if (timed && elapsed() > settings.time_limit_s) {
        write_result(res, Status::kTimeLimit);
        return finish(Status::kTimeLimit);
      }
      compute_d(pid);
      const double dn = d.head(N).norm();
      double zz = 0.0;
      if (nact < N) zz = d.segment(nact, N - nact).squaredNorm();
      const double dtol = settings.dependency_tolerance * dn;
      const bool dependent = !(zz > dtol * dtol);
      solve_r();
      double t1 = kInf;
      int kdrop = kNone;
      for (int a = 0; a < nact; ++a) {
        if (r[a] > 0.0 && !is_equality(iact[size_t(a)])) {
          const double ratio = u[a] / r[a];
          if (ratio < t1) {
            t1 = ratio;
            kdrop = a;
          }
        }
      }
      const double t2 = dependent ? kInf : -sp / zz;
      if (t1 == kInf && t2 == kInf) {
        // n_p lies in the span of the active normals with all inequality weights r ≤ 0: a Farkas
        // certificate of infeasibility.
        write_result(res, Status::kInfeasible);
        write_certificate(res, pid);
        return finish(Status::kInfeasible);
      }
      ++iterations;
      updated_since_solve = true;
      if (t2 == kInf) {
        // Dual step only: the violated constraint depends on the active set.
        for (int a = 0; a < nact; ++a) u[a] -= t1 * r[a];
        uplus += t1;
        drop_active(kdrop);
        continue;
      }
      const double t = std::min(t1, t2);
      zdir.head(N).noalias() = J.block(0, nact, N, N - nact) * d.segment(nact, N - nact);
      x.head(N) += t * zdir.head(N);
      for (int a = 0; a < nact; ++a) u[a] -= t * r[a];
      uplus += t;
      if (t2 <= t1) {
        add_active(pid, uplus);
        break;
      }
      drop_active(kdrop);
      sp = value(pid);
      if (!(sp < 0.0)) break;  // round-off made the partial step complete
    }
  }
}

DenseQpSolver::DenseQpSolver(int n_max, int m_max, int soft_max, Settings settings) {
  if (n_max < 1 || m_max < 0 || soft_max < 0 || soft_max > m_max) {
    throw Error(ErrorCode::kInvalidArgument,
                "DenseQpSolver: need n_max >= 1, m_max >= 0 and 0 <= soft_max <= m_max");
  }
  w_ = std::make_unique<Workspace>(n_max, m_max, soft_max, settings);
}

DenseQpSolver::~DenseQpSolver() = default;
DenseQpSolver::DenseQpSolver(DenseQpSolver&&) noexcept = default;
DenseQpSolver& DenseQpSolver::operator=(DenseQpSolver&&) noexcept = default;

Status DenseQpSolver::solve(const ProblemView& problem, Result& result) noexcept {
  return w_->run(problem, result, nullptr);
}

Status DenseQpSolver::solve(const ProblemView& problem, Result& result, WarmStart guess) noexcept {
  return w_->run(problem, result, &guess);
}

Settings& DenseQpSolver::settings() noexcept { return w_->settings; }
const Settings& DenseQpSolver::settings() const noexcept { return w_->settings; }
int DenseQpSolver::n_max() const noexcept { return w_->n_max; }
double DenseQpSolver::max_setup_time_s() const noexcept { return w_->setup_peak_s; }
int DenseQpSolver::m_max() const noexcept { return w_->m_max; }
int DenseQpSolver::soft_max() const noexcept { return w_->soft_max; }

}  // namespace semsafe::qp
