// Sparse ADMM QP solver (the OSQP iteration of Stellato et al. 2020, implemented for semsafe) on
// SuiteSparse LDL with an AMD ordering. See include/semsafe/qp_sparse.hpp for the contract.
//
// ADMM on  min ½xᵀPx + qᵀx  s.t.  z = Ãx, z ∈ [lo, hi],  Ã = [A; I]:
//   [P + σI  Ãᵀ; Ã  −diag(1/ρ)] [x̃; ν] = [σx − q; z − y/ρ]
//   z̃ = z + (ν − y)/ρ,  x ← αx̃ + (1−α)x,  ẑ = αz̃ + (1−α)z,
//   z ← Π(ẑ + y/ρ),     y ← y + ρ(ẑ − z).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <tuple>
#include <vector>

extern "C" {
#include <amd.h>
#include <ldl.h>
}

#include "qp/result_access.hpp"
#include "semsafe/error.hpp"
#include "semsafe/qp_sparse.hpp"

namespace semsafe::qp {

namespace {
using Clock = std::chrono::steady_clock;

enum class Src : std::uint8_t { kP, kPDiag, kSigma, kA, kOne, kRho };

constexpr double kRhoMin = 1e-6, kRhoMax = 1e6, kRhoEqScale = 1e3;
// Polish: inactive rows get −1/δ_in so that their multipliers stay ≈ 0 (then set to 0).
constexpr double kPolishInactive = 1e-10;

void check_csc(const CscView& M, const char* what, bool upper) {
  if (M.rows < 0 || M.cols < 0 || (M.cols > 0 && M.col_ptr == nullptr)) {
    throw Error(ErrorCode::kInvalidArgument, std::string("SparseQpSolver: bad CSC view for ") + what);
  }
  if (M.cols == 0) return;
  if (M.col_ptr[0] != 0) throw Error(ErrorCode::kInvalidArgument, std::string(what) + ": col_ptr[0] != 0");
  for (int c = 0; c < M.cols; ++c) {
    if (M.col_ptr[c + 1] < M.col_ptr[c]) throw Error(ErrorCode::kInvalidArgument, std::string(what) + ": col_ptr decreasing");
    int prev = -1;
    for (int p = M.col_ptr[c]; p < M.col_ptr[c + 1]; ++p) {
      const int r = M.row_ind[p];
      if (r <= prev || r >= M.rows) {
        throw Error(ErrorCode::kInvalidArgument, std::string(what) + ": row indices unsorted, duplicated or out of range");
      }
      if (upper && r > c) throw Error(ErrorCode::kInvalidArgument, std::string(what) + ": entry below the diagonal");
      prev = r;
    }
  }
}
}  // namespace

struct SparseQpSolver::Workspace {
  SparseSettings st;
  int n = 0, m = 0, M = 0, K = 0;
  // Patterns given at set-up (copied) and the values of the last numeric factorisation.
  std::vector<int> Pp, Pi, Ap, Ai;
  std::vector<double> P_fact, A_fact;
  // KKT matrix (full symmetric CSC) with the origin of each entry.
  std::vector<int> Kp, Ki;
  std::vector<double> Kx;
  std::vector<Src> ksrc;
  std::vector<int> kidx;
  // LDL.
  std::vector<int> Lp, Parent, Lnz, Flag, Pattern, Perm, Pinv, Li;
  std::vector<double> Lx, D, Y;
  enum class Factor { kNone, kAdmm, kPolish } factor = Factor::kNone;
  double rho = 0.1;                      // scalar step size (persists across solves)
  Eigen::VectorXd rho_vec, rho_inv, rho_fact;  // per row (M)
  // Iterates and scratch.
  Eigen::VectorXd x, z, y, xt, zt, dy, rhs, sol, lo, hi, Ax, Px, Aty, xp, yp;
  std::vector<std::uint8_t> pol_state;  // 0 inactive, 1 lower, 2 upper, 3 equality
  const SparseProblemView* prob = nullptr;

  // ---- products ---------------------------------------------------------------------------
  // out(M) = Ã v
  void mul_A(const Eigen::VectorXd& v, Eigen::VectorXd& out) const noexcept {
    const double* Av = prob->A.values;
    for (int i = 0; i < m; ++i) out[i] = 0.0;
    for (int c = 0; c < n; ++c) {
      const double vc = v[c];
      for (int p = Ap[size_t(c)]; p < Ap[size_t(c) + 1]; ++p) out[Ai[size_t(p)]] += Av[p] * vc;
    }
    for (int j = 0; j < n; ++j) out[m + j] = v[j];
  }
  // out(n) = Ãᵀ w
  void mul_At(const Eigen::VectorXd& w, Eigen::VectorXd& out) const noexcept {
    const double* Av = prob->A.values;
    for (int c = 0; c < n; ++c) {
      double acc = w[m + c];
      for (int p = Ap[size_t(c)]; p < Ap[size_t(c) + 1]; ++p) acc += Av[p] * w[Ai[size_t(p)]];
      out[c] = acc;
    }
  }
  // out(n) = P v from the upper triangle.
  void mul_P(const Eigen::VectorXd& v, Eigen::VectorXd& out) const noexcept {
    const double* Pv = prob->P_upper.values;
    for (int i = 0; i < n; ++i) out[i] = 0.0;
    for (int c = 0; c < n; ++c) {
      for (int p = Pp[size_t(c)]; p < Pp[size_t(c) + 1]; ++p) {
        const int r = Pi[size_t(p)];
        out[r] += Pv[p] * v[c];
        if (r != c) out[c] += Pv[p] * v[r];
      }
    }
  }

  // ---- factorisation ------------------------------------------------------------------------
  void fill_kkt(bool polish) noexcept {
    const double* Pv = prob->P_upper.values;
    const double* Av = prob->A.values;
    const double reg = polish ? st.polish_delta : st.sigma;
    for (size_t k = 0; k < Kx.size(); ++k) {
      const int i = kidx[k];
      switch (ksrc[k]) {
        case Src::kP: Kx[k] = Pv[i]; break;
        case Src::kPDiag: Kx[k] = Pv[i] + reg; break;
        case Src::kSigma: Kx[k] = reg; break;
        case Src::kA: Kx[k] = Av[i]; break;
        case Src::kOne: Kx[k] = 1.0; break;
        case Src::kRho:
          if (!polish) {
            Kx[k] = -rho_inv[i];
          } else {
            Kx[k] = pol_state[size_t(i)] != 0 ? -st.polish_delta : -1.0 / kPolishInactive;
          }
          break;
      }
    }
  }

  bool factorize(bool polish) noexcept {
    fill_kkt(polish);
    const int d = ldl_numeric(K, Kp.data(), Ki.data(), Kx.data(), Lp.data(), Parent.data(), Lnz.data(), Li.data(),
                              Lx.data(), D.data(), Y.data(), Pattern.data(), Flag.data(), Perm.data(), Pinv.data());
    if (d != K) {
      factor = Factor::kNone;
      return false;
    }
    factor = polish ? Factor::kPolish : Factor::kAdmm;
    if (!polish) {
      // (an empty P or A may come with null value arrays: memcpy needs valid pointers even for 0 bytes)
      if (P_fact.size() > 0) std::memcpy(P_fact.data(), prob->P_upper.values, sizeof(double) * P_fact.size());
      if (A_fact.size() > 0) std::memcpy(A_fact.data(), prob->A.values, sizeof(double) * A_fact.size());
      rho_fact = rho_inv;
    }
    return true;
  }

  // sol = K⁻¹ rhs (both K-vectors).
  void kkt_solve() noexcept {
    ldl_perm(K, Y.data(), rhs.data(), Perm.data());
    ldl_lsolve(K, Y.data(), Lp.data(), Li.data(), Lx.data());
    ldl_dsolve(K, Y.data(), D.data());
    ldl_ltsolve(K, Y.data(), Lp.data(), Li.data(), Lx.data());
    ldl_permt(K, sol.data(), Y.data(), Perm.data());
  }

  void set_rho_vector() noexcept {
    for (int i = 0; i < M; ++i) {
      double r = rho;
      if (lo[i] == -kInf && hi[i] == kInf) {
        r = kRhoMin;
      } else if (lo[i] == hi[i]) {
        r = kRhoEqScale * rho;
      }
      rho_vec[i] = r;
      rho_inv[i] = 1.0 / r;
    }
  }

  bool validate(const SparseProblemView& p, const Result& res) const noexcept {
    const CscView& P = p.P_upper;
    const CscView& A = p.A;
    if (P.rows != n || P.cols != n || A.rows != m || A.cols != n) return false;
    if (P.values == nullptr && !Pi.empty()) return false;
    if (A.values == nullptr && !Ai.empty()) return false;
    if (std::memcmp(P.col_ptr, Pp.data(), sizeof(int) * Pp.size()) != 0) return false;
    if (!Pi.empty() && std::memcmp(P.row_ind, Pi.data(), sizeof(int) * Pi.size()) != 0) return false;
    if (std::memcmp(A.col_ptr, Ap.data(), sizeof(int) * Ap.size()) != 0) return false;
    if (!Ai.empty() && std::memcmp(A.row_ind, Ai.data(), sizeof(int) * Ai.size()) != 0) return false;
    if (p.q.size() != n || p.l.size() != m || p.u.size() != m) return false;
    if (!((p.lb.size() == 0 && p.ub.size() == 0) || (p.lb.size() == n && p.ub.size() == n))) return false;
    if (res.n_capacity() < n || res.m_capacity() < m) return false;
    for (size_t k = 0; k < Pi.size(); ++k)
      if (!std::isfinite(P.values[k])) return false;
    for (size_t k = 0; k < Ai.size(); ++k)
      if (!std::isfinite(A.values[k])) return false;
    if (!all_finite(p.q)) return false;
    for (int i = 0; i < m; ++i)
      if (!valid_limits(p.l[i], p.u[i])) return false;
    for (int j = 0; j < p.lb.size(); ++j)
      if (!valid_limits(p.lb[j], p.ub[j])) return false;
    return true;
  }

  Status run(const SparseProblemView& p, Result& res, bool warm) noexcept;
  bool polish_solution(Eigen::VectorXd& xpol, Eigen::VectorXd& ypol) noexcept;
  void guess_active_set() noexcept;
  bool correct_active_set(const Eigen::VectorXd& xpol, const Eigen::VectorXd& ypol) noexcept;
  void residuals(const Eigen::VectorXd& xv, const Eigen::VectorXd& yv, double& prim, double& dual) noexcept;
};

// Primal residual max(lo − Ãx, Ãx − hi, 0) and dual residual ‖Px + q + Ãᵀy‖∞ of (xv, yv).
void SparseQpSolver::Workspace::residuals(const Eigen::VectorXd& xv, const Eigen::VectorXd& yv, double& prim,
                                          double& dual) noexcept {
  mul_A(xv, Ax);
  prim = 0.0;
  for (int i = 0; i < M; ++i) prim = std::max(prim, std::max(lo[i] - Ax[i], Ax[i] - hi[i]));
  mul_P(xv, Px);
  mul_At(yv, Aty);
  dual = 0.0;
  for (int j = 0; j < n; ++j) dual = std::max(dual, std::abs(Px[j] + prob->q[j] + Aty[j]));
}

// Equality-constrained solve on the guessed active set with iterative refinement. Writes the
// candidate into (xpol, ypol); returns false when it is not primal/dual feasible.
void SparseQpSolver::Workspace::guess_active_set() noexcept {
  for (int i = 0; i < M; ++i) {
    std::uint8_t s = 0;
    if (lo[i] == hi[i]) {
      s = 3;
    } else if (lo[i] != -kInf && z[i] - lo[i] < -y[i] - st.polish_active_tolerance) {
      s = 1;
    } else if (hi[i] != kInf && hi[i] - z[i] < y[i] - st.polish_active_tolerance) {
      s = 2;
    }
    pol_state[size_t(i)] = s;
  }
}

// Primal-dual active-set correction from a rejected polish candidate: release active rows whose
// multiplier has the wrong sign, activate violated inactive rows. Returns false if nothing changed.
bool SparseQpSolver::Workspace::correct_active_set(const Eigen::VectorXd& xpol, const Eigen::VectorXd& ypol) noexcept {
  mul_A(xpol, Ax);
  const double scale = 1.0 + xpol.head(n).cwiseAbs().maxCoeff();
  bool changed = false;
  for (int i = 0; i < M; ++i) {
    std::uint8_t& s = pol_state[size_t(i)];
    std::uint8_t t = s;
    if (s == 1 && ypol[i] > 0.0) t = 0;
    if (s == 2 && ypol[i] < 0.0) t = 0;
    if (s == 0) {
      if (lo[i] != -kInf && Ax[i] < lo[i] - 1e-9 * scale) t = 1;
      if (hi[i] != kInf && Ax[i] > hi[i] + 1e-9 * scale) t = 2;
    }
    changed = changed || t != s;
    s = t;
  }
  return changed;
}

bool SparseQpSolver::Workspace::polish_solution(Eigen::VectorXd& xpol, Eigen::VectorXd& ypol) noexcept {
  if (!factorize(true)) return false;
  xpol.head(n).setZero();
  ypol.head(M).setZero();
  for (int it = 0; it <= st.polish_refine_iterations; ++it) {
    // Residual of the exact reduced system.
    mul_P(xpol, Px);
    mul_At(ypol, Aty);
    mul_A(xpol, Ax);
    for (int j = 0; j < n; ++j) rhs[j] = -prob->q[j] - Px[j] - Aty[j];
    double rmax = 0.0, bmax = 0.0;
    for (int j = 0; j < n; ++j) {
      rmax = std::max(rmax, std::abs(rhs[j]));
      bmax = std::max(bmax, std::abs(prob->q[j]));
    }
    for (int i = 0; i < M; ++i) {
      const std::uint8_t s = pol_state[size_t(i)];
      rhs[n + i] = s == 0 ? 0.0 : ((s == 2 ? hi[i] : lo[i]) - Ax[i]);
      rmax = std::max(rmax, std::abs(rhs[n + i]));
      if (s != 0) bmax = std::max(bmax, std::abs(s == 2 ? hi[i] : lo[i]));
    }
    if (it > 0 && rmax <= 1e-14 * (1.0 + bmax)) break;  // refinement converged
    kkt_solve();
    for (int j = 0; j < n; ++j) xpol[j] += sol[j];
    for (int i = 0; i < M; ++i) {
      if (pol_state[size_t(i)] != 0) ypol[i] += sol[n + i];
    }
  }
  // Accept only a primal and dual feasible point.
  const double yscale = 1.0 + ypol.head(M).cwiseAbs().maxCoeff();
  for (int i = 0; i < M; ++i) {
    const std::uint8_t s = pol_state[size_t(i)];
    if (s == 1 && ypol[i] > 1e-9 * yscale) return false;
    if (s == 2 && ypol[i] < -1e-9 * yscale) return false;
  }
  return true;
}

Status SparseQpSolver::Workspace::run(const SparseProblemView& p, Result& res, bool warm) noexcept {
  const auto t0 = Clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(Clock::now() - t0).count(); };
  res.factorizations = 0;
  res.polished = false;
  if (!validate(p, res)) {
    res.status = Status::kInvalidInput;
    res.iterations = 0;
    res.solve_time_s = elapsed();
    return res.status;
  }
  prob = &p;
  for (int i = 0; i < m; ++i) {
    lo[i] = p.l[i];
    hi[i] = p.u[i];
  }
  for (int j = 0; j < n; ++j) {
    lo[m + j] = p.lb.size() ? p.lb[j] : -kInf;
    hi[m + j] = p.ub.size() ? p.ub[j] : kInf;
  }
  set_rho_vector();
  const bool values_changed =
      std::memcmp(P_fact.data(), p.P_upper.values, sizeof(double) * P_fact.size()) != 0 ||
      std::memcmp(A_fact.data(), p.A.values, sizeof(double) * A_fact.size()) != 0;
  const bool warm_ok = warm && res.n() == n && res.m() == m;
  const bool warm_polish = warm_ok && st.polish;
  if (values_changed || rho_inv != rho_fact) factor = Factor::kNone;
  if (!warm_polish && factor != Factor::kAdmm) {
    if (!factorize(false)) {
      res.status = Status::kNotConvex;
      res.iterations = 0;
      res.solve_time_s = elapsed();
      return res.status;
    }
    ++res.factorizations;
  }
  // Initial iterates.
  if (warm_ok) {
    x.head(n) = ResultAccess::x(res).head(n);
    y.head(m) = ResultAccess::y(res).head(m);
    y.segment(m, n) = ResultAccess::z(res).head(n);
    mul_A(x, Ax);
    for (int i = 0; i < M; ++i) z[i] = std::clamp(Ax[i], lo[i], hi[i]);
  } else {
    x.setZero();
    y.setZero();
    z.setZero();
    for (int i = 0; i < M; ++i) z[i] = std::clamp(0.0, lo[i], hi[i]);
  }

  const double alpha = st.alpha;
  const double sigma = st.sigma;
  int rho_updates = 0;
  int iter = 0;
  double prim = 0.0, dual = 0.0;
  bool have_cert = false;
  // Runs ADMM iterations until the (eps_abs, eps_rel) criteria hold or a limit is hit.
  auto admm = [&](double eps_abs, double eps_rel) -> Status {
  Status status = Status::kIterationLimit;
  while (iter < st.max_iterations) {
    ++iter;
    for (int j = 0; j < n; ++j) rhs[j] = sigma * x[j] - p.q[j];
    for (int i = 0; i < M; ++i) rhs[n + i] = z[i] - y[i] * rho_inv[i];
    kkt_solve();
    for (int j = 0; j < n; ++j) x[j] = alpha * sol[j] + (1.0 - alpha) * x[j];
    for (int i = 0; i < M; ++i) {
      const double ztil = z[i] + rho_inv[i] * (sol[n + i] - y[i]);
      const double zh = alpha * ztil + (1.0 - alpha) * z[i];
      const double zn = std::clamp(zh + rho_inv[i] * y[i], lo[i], hi[i]);
      const double yn = y[i] + rho_vec[i] * (zh - zn);
      dy[i] = yn - y[i];
      z[i] = zn;
      y[i] = yn;
    }
    if (iter % st.check_interval != 0 && iter != st.max_iterations) continue;
    residuals(x, y, prim, dual);
    double ax_norm = 0.0, z_norm = 0.0;
    for (int i = 0; i < M; ++i) {
      ax_norm = std::max(ax_norm, std::abs(Ax[i]));
      z_norm = std::max(z_norm, std::abs(z[i]));
    }
    // Primal residual of ADMM is ‖Ãx − z‖ (z is always inside the limits).
    double r_prim = 0.0;
    for (int i = 0; i < M; ++i) r_prim = std::max(r_prim, std::abs(Ax[i] - z[i]));
    const double px_norm = Px.head(n).cwiseAbs().maxCoeff();
    const double aty_norm = Aty.head(n).cwiseAbs().maxCoeff();
    const double q_norm = p.q.cwiseAbs().maxCoeff();
    const double eps_p = eps_abs + eps_rel * std::max(ax_norm, z_norm);
    const double eps_d = eps_abs + eps_rel * std::max({px_norm, aty_norm, q_norm});
    if (r_prim <= eps_p && dual <= eps_d) {
      status = Status::kSolved;
      break;
    }
    // Primal infeasibility: δy with Ãᵀδy ≈ 0 and negative support.
    {
      double dy_norm = 0.0;
      for (int i = 0; i < M; ++i) {
        if (hi[i] == kInf) dy[i] = std::min(dy[i], 0.0);
        if (lo[i] == -kInf) dy[i] = std::max(dy[i], 0.0);
        dy_norm = std::max(dy_norm, std::abs(dy[i]));
      }
      if (dy_norm > 1e-30) {
        mul_At(dy, Aty);
        const double at = Aty.head(n).cwiseAbs().maxCoeff();
        double support = 0.0;
        for (int i = 0; i < M; ++i) {
          if (dy[i] > 0) support += hi[i] * dy[i];
          if (dy[i] < 0) support += lo[i] * dy[i];
        }
        if (at <= st.eps_primal_infeasible * dy_norm && support < -st.eps_primal_infeasible * dy_norm) {
          status = Status::kInfeasible;
          have_cert = true;
          break;
        }
      }
    }
    if (st.time_limit_s > 0.0 && elapsed() > st.time_limit_s) {
      status = Status::kTimeLimit;
      break;
    }
    if (st.adaptive_rho && rho_updates < st.max_rho_updates) {
      const double pn = r_prim / (std::max(ax_norm, z_norm) + 1e-30);
      const double dn = dual / (std::max({px_norm, aty_norm, q_norm}) + 1e-30);
      double rho_new = std::clamp(rho * std::sqrt(pn / (dn + 1e-30)), kRhoMin, kRhoMax);
      if (rho_new > rho * st.adaptive_rho_tolerance || rho_new < rho / st.adaptive_rho_tolerance) {
        rho = rho_new;
        set_rho_vector();
        if (!factorize(false)) {
          status = Status::kNotConvex;
          break;
        }
        ++res.factorizations;
        ++rho_updates;
      }
    }
  }
  return status;
  };

  bool polished = false;
  auto try_polish = [&](bool strict) {
    // xp/yp hold the candidate; it replaces ADMM's iterate only if it is feasible and at least as
    // accurate. The polish factorisation replaces the ADMM one (refactorised when needed).
    ++res.factorizations;
    if (!polish_solution(xp, yp)) return false;
    double pp = 0.0, pd = 0.0;
    residuals(xp, yp, pp, pd);
    residuals(x, y, prim, dual);
    const double scale = 1.0 + xp.head(n).cwiseAbs().maxCoeff();
    const double qscale = 1.0 + p.q.cwiseAbs().maxCoeff() + Px.head(n).cwiseAbs().maxCoeff();
    const double p_ok = strict ? 1e-9 * scale : std::max(std::min(prim, 1e-6 * scale), 1e-9 * scale);
    const double d_ok = strict ? 1e-9 * qscale : std::max(std::min(dual, 1e-6 * qscale), 1e-9 * qscale);
    if (pp <= p_ok && pd <= d_ok) {
      x.head(n) = xp.head(n);
      y.head(M) = yp.head(M);
      return true;
    }
    return false;
  };

  Status status = Status::kIterationLimit;
  if (warm_polish) {
    // The warm start's active set is usually still optimal from one tick to the next: polish on it
    // first. Strict acceptance (primal feasible, multiplier signs right, stationarity to 1e-9)
    // makes the result a KKT point, so no ADMM iteration is needed.
    guess_active_set();
    for (int attempt = 0; attempt <= st.warm_active_set_corrections; ++attempt) {
      polished = try_polish(true);
      if (polished || !correct_active_set(xp, yp)) break;
    }
    if (polished) status = Status::kSolved;
  }
  if (polished) {
    // done
  } else if (st.polish) {
    if (factor != Factor::kAdmm) {
      if (!factorize(false)) {
        status = Status::kNotConvex;
      } else {
        ++res.factorizations;
      }
    }
    // Stage 1: a loose ADMM solution is usually enough to identify the active set.
    if (status != Status::kNotConvex) {
      status = admm(std::max(st.eps_abs, st.polish_first_eps), std::max(st.eps_rel, st.polish_first_eps));
    }
    if (status == Status::kSolved) {
      guess_active_set();
      polished = try_polish(false);
      if (!polished) {
        if (!factorize(false)) {
          status = Status::kNotConvex;
        } else {
          ++res.factorizations;
          status = admm(st.eps_abs, st.eps_rel);
          if (status == Status::kSolved) {
            guess_active_set();
            polished = try_polish(false);
          }
        }
      }
    }
  } else {
    status = admm(st.eps_abs, st.eps_rel);
  }

  ResultAccess::set_dims(res, n, m);
  auto& rx = ResultAccess::x(res);
  auto& ry = ResultAccess::y(res);
  auto& rz = ResultAccess::z(res);
  auto& ra = ResultAccess::row_active(res);
  auto& ba = ResultAccess::bound_active(res);
  ResultAccess::slack(res).head(m).setZero();
  if (status == Status::kInfeasible && have_cert) {
    const double s = dy.head(M).cwiseAbs().maxCoeff();
    double support = 0.0;
    for (int i = 0; i < M; ++i) {
      const double v = dy[i] / s;
      if (i < m) {
        ResultAccess::cert_y(res)[i] = v;
      } else {
        ResultAccess::cert_z(res)[i - m] = v;
      }
      if (v > 0) support += hi[i] * v;
      if (v < 0) support += lo[i] * v;
    }
    ResultAccess::cert_support(res) = support;
  }
  residuals(x, y, prim, dual);
  rx.head(n) = x.head(n);
  ry.head(m) = y.head(m);
  rz.head(n) = y.segment(m, n);
  for (int i = 0; i < M; ++i) {
    ActiveSide a = ActiveSide::kInactive;
    if (polished) {
      const std::uint8_t s = pol_state[size_t(i)];
      a = s == 0 ? ActiveSide::kInactive : (s == 1 ? ActiveSide::kLower : (s == 2 ? ActiveSide::kUpper : ActiveSide::kEquality));
    } else if (y[i] != 0.0) {
      a = lo[i] == hi[i] ? ActiveSide::kEquality : (y[i] > 0 ? ActiveSide::kUpper : ActiveSide::kLower);
    }
    if (i < m) {
      ra[size_t(i)] = a;
    } else {
      ba[size_t(i - m)] = a;
    }
  }
  mul_P(x, Px);
  double obj = 0.0;
  for (int j = 0; j < n; ++j) obj += x[j] * (0.5 * Px[j] + p.q[j]);
  res.objective = obj;
  res.primal_residual = prim;
  res.dual_residual = dual;
  res.iterations = iter;
  res.polished = polished;
  res.status = status;
  res.solve_time_s = elapsed();
  return status;
}

SparseQpSolver::SparseQpSolver(const CscView& P_upper, const CscView& A, SparseSettings settings)
    : w_(std::make_unique<Workspace>()) {
  Workspace& w = *w_;
  w.st = settings;
  check_csc(P_upper, "P_upper", true);
  check_csc(A, "A", false);
  if (P_upper.rows != P_upper.cols || A.cols != P_upper.cols || P_upper.cols < 1) {
    throw Error(ErrorCode::kSizeMismatch, "SparseQpSolver: P must be n×n and A m×n with n >= 1");
  }
  if (!(settings.rho > 0) || !(settings.sigma > 0) || !(settings.alpha > 0 && settings.alpha < 2) ||
      settings.check_interval < 1 || settings.max_iterations < 1) {
    throw Error(ErrorCode::kInvalidArgument, "SparseQpSolver: invalid settings");
  }
  const int n = P_upper.cols, m = A.rows, M = m + n, K = n + M;
  w.n = n;
  w.m = m;
  w.M = M;
  w.K = K;
  w.rho = settings.rho;
  w.Pp.assign(P_upper.col_ptr, P_upper.col_ptr + n + 1);
  w.Pi.assign(P_upper.row_ind, P_upper.row_ind + P_upper.nnz());
  w.Ap.assign(A.col_ptr, A.col_ptr + n + 1);
  w.Ai.assign(A.row_ind, A.row_ind + A.nnz());
  w.P_fact.assign(w.Pi.size(), std::numeric_limits<double>::quiet_NaN());
  w.A_fact.assign(w.Ai.size(), std::numeric_limits<double>::quiet_NaN());

  // KKT pattern, column by column: (row, source, index).
  std::vector<std::vector<std::tuple<int, Src, int>>> cols(static_cast<size_t>(K));
  std::vector<bool> has_diag(size_t(n), false);
  for (int c = 0; c < n; ++c) {
    for (int p = w.Pp[size_t(c)]; p < w.Pp[size_t(c) + 1]; ++p) {
      const int r = w.Pi[size_t(p)];
      if (r == c) {
        cols[size_t(c)].emplace_back(c, Src::kPDiag, p);
        has_diag[size_t(c)] = true;
      } else {
        cols[size_t(c)].emplace_back(r, Src::kP, p);
        cols[size_t(r)].emplace_back(c, Src::kP, p);
      }
    }
  }
  for (int c = 0; c < n; ++c) {
    if (!has_diag[size_t(c)]) cols[size_t(c)].emplace_back(c, Src::kSigma, 0);
    for (int p = w.Ap[size_t(c)]; p < w.Ap[size_t(c) + 1]; ++p) {
      const int r = w.Ai[size_t(p)];
      cols[size_t(c)].emplace_back(n + r, Src::kA, p);
      cols[size_t(n + r)].emplace_back(c, Src::kA, p);
    }
    cols[size_t(c)].emplace_back(n + m + c, Src::kOne, 0);
    cols[size_t(n + m + c)].emplace_back(c, Src::kOne, 0);
  }
  for (int i = 0; i < M; ++i) cols[size_t(n + i)].emplace_back(n + i, Src::kRho, i);
  w.Kp.assign(size_t(K) + 1, 0);
  for (int c = 0; c < K; ++c) {
    auto& col = cols[size_t(c)];
    std::sort(col.begin(), col.end(), [](const auto& a, const auto& b) { return std::get<0>(a) < std::get<0>(b); });
    w.Kp[size_t(c) + 1] = w.Kp[size_t(c)] + int(col.size());
    for (const auto& e : col) {
      w.Ki.push_back(std::get<0>(e));
      w.ksrc.push_back(std::get<1>(e));
      w.kidx.push_back(std::get<2>(e));
    }
  }
  w.Kx.assign(w.Ki.size(), 0.0);

  // AMD ordering and LDL symbolic analysis (the only allocating numerical steps).
  w.Perm.assign(size_t(K), 0);
  w.Pinv.assign(size_t(K), 0);
  const int amd_status = amd_order(K, w.Kp.data(), w.Ki.data(), w.Perm.data(), nullptr, nullptr);
  if (amd_status != AMD_OK) throw Error(ErrorCode::kInvalidArgument, "SparseQpSolver: AMD ordering failed");
  w.Lp.assign(size_t(K) + 1, 0);
  w.Parent.assign(size_t(K), 0);
  w.Lnz.assign(size_t(K), 0);
  w.Flag.assign(size_t(K), 0);
  w.Pattern.assign(size_t(K), 0);
  ldl_symbolic(K, w.Kp.data(), w.Ki.data(), w.Lp.data(), w.Parent.data(), w.Lnz.data(), w.Flag.data(),
               w.Perm.data(), w.Pinv.data());
  const int lnz = w.Lp[size_t(K)];
  w.Li.assign(size_t(std::max(lnz, 1)), 0);
  w.Lx.assign(size_t(std::max(lnz, 1)), 0.0);
  w.D.assign(size_t(K), 0.0);
  w.Y.assign(size_t(K), 0.0);

  for (Eigen::VectorXd* v : {&w.x, &w.Px, &w.Aty, &w.xt, &w.xp}) v->setZero(n);
  for (Eigen::VectorXd* v : {&w.z, &w.y, &w.zt, &w.dy, &w.lo, &w.hi, &w.Ax, &w.rho_vec, &w.rho_inv, &w.rho_fact, &w.yp}) {
    v->setZero(M);
  }
  w.rhs.setZero(K);
  w.sol.setZero(K);
  w.pol_state.assign(size_t(M), 0);
}

SparseQpSolver::~SparseQpSolver() = default;
SparseQpSolver::SparseQpSolver(SparseQpSolver&&) noexcept = default;
SparseQpSolver& SparseQpSolver::operator=(SparseQpSolver&&) noexcept = default;

Status SparseQpSolver::solve(const SparseProblemView& problem, Result& result, bool warm_start) noexcept {
  return w_->run(problem, result, warm_start);
}

SparseSettings& SparseQpSolver::settings() noexcept { return w_->st; }
const SparseSettings& SparseQpSolver::settings() const noexcept { return w_->st; }
int SparseQpSolver::n() const noexcept { return w_->n; }
int SparseQpSolver::m() const noexcept { return w_->m; }
int SparseQpSolver::kkt_nnz() const noexcept { return int(w_->Ki.size()); }
int SparseQpSolver::factor_nnz() const noexcept { return w_->Lp[size_t(w_->K)]; }

}  // namespace semsafe::qp
