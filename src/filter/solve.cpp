// The QP bounds and the solve ladder: hard rows → soft rows (eq 19) → the braking fallback, with an
// audit of every solution reported as solved before it is sent. At the velocity level every rung
// keeps the acceleration bounds (the plant must be able to follow the command).
#include <algorithm>
#include <cmath>

#include "impl.hpp"

namespace semsafe {

// Bounds on u, then on δ = u − u_nom. Velocity level: the limits (eq 29, eq 15 on the position
// range as a bound) intersected with a rate limit, |u − anchor| ≤ a_max · period, the anchor being
// the previous command while the plant follows it (the command then ramps within the acceleration
// limits and a velocity loop tracks it unsaturated, whatever the measurement delay) and the
// measured q̇ before the first command or when the plant lags (check_tracking). These bounds are
// never dropped. When they and the limits do not meet (the plant already moves toward a limit
// faster than it can brake this period), the reachable value nearest the limits is taken and the
// step is reported as kSlack (a constraint relaxed).
void CellFilter::Impl::bounds(const Eigen::VectorXd& q, const Eigen::VectorXd& qd) noexcept {
  bounds_conflict = false;
  const bool from_command = have_command && !diag.plant_lagging;
  for (int c = 0; c < n; ++c) {
    if (level() == FilterLevel::kTorque) {
      u_lo[c] = lb[c] = -layout.torque_max()[c];
      u_hi[c] = ub[c] = layout.torque_max()[c];
      continue;
    }
    const double gamma = s.class_k[0].gamma;
    double lo = -layout.velocity_max()[c], hi = layout.velocity_max()[c];
    if (!layout.continuous(c)) {
      lo = std::max(lo, -gamma * (q[c] - layout.position_min()[c]));  // eq 15 on q − q_min, as a bound
      hi = std::min(hi, gamma * (layout.position_max()[c] - q[c]));
    }
    if (lo > hi) lo = hi = 0.5 * (lo + hi);
    const double anchor = from_command ? last_safe[c] : qd[c], dv = velocity_step(c);
    const double rlo = anchor - dv, rhi = anchor + dv;  // reachable this period
    if (rhi < lo) {
      lo = hi = rhi;
      bounds_conflict = true;
    } else if (rlo > hi) {
      lo = hi = rlo;
      bounds_conflict = true;
    } else {
      lo = std::max(lo, rlo);
      hi = std::min(hi, rhi);
    }
    u_lo[c] = lb[c] = lo;
    u_hi[c] = ub[c] = hi;
  }
  lb -= u_nom;
  ub -= u_nom;
}

// Velocity level: the plant follows the previous command (see velocity_tracking_time_s).
void CellFilter::Impl::check_tracking(const Eigen::VectorXd& qd) noexcept {
  diag.plant_lagging = false;
  diag.tracking_error = 0.0;
  if (level() != FilterLevel::kVelocity || !have_command) return;
  for (int c = 0; c < n; ++c) {
    const double e = std::abs(qd[c] - last_safe[c]);
    diag.tracking_error = std::max(diag.tracking_error, e);
    if (e > lag_tolerance(c)) diag.plant_lagging = true;
  }
}

bool CellFilter::Impl::budget_left(qp::DenseQpSolver& solver) noexcept {
  const int work = s.qp_work_budget - qp_work_used;
  double time = 0.0;  // 0: no wall-time bound
  if (s.step_budget_s > 0.0) {
    time = s.step_budget_s - std::chrono::duration<double>(std::chrono::steady_clock::now() - step_t0).count();
    // a solve whose set-up (not interruptible) would not fit in what is left is not started
    if (!(time > solver.max_setup_time_s())) diag.budget_exhausted = true;
  }
  if (work <= 0) diag.budget_exhausted = true;
  if (diag.budget_exhausted) return false;
  solver.settings().max_iterations = std::min(s.qp_max_iterations, work);
  solver.settings().time_limit_s = time;
  return true;
}

// A solve's work counts against the step's budget; a solve stopped by the time left, or by the
// work left (below its own per-solve cap), exhausted it.
void CellFilter::Impl::account(qp::Status st) noexcept {
  qp_work_used += result.iterations;
  if (st == qp::Status::kTimeLimit || (st == qp::Status::kIterationLimit && qp_work_used >= s.qp_work_budget)) diag.budget_exhausted = true;
}

// The hard QP (every barrier row hard, the bounds of bounds()).
qp::Status CellFilter::Impl::solve_hard(int m) noexcept {
  const RowSet& rows = out.rows();
  const qp::ProblemView hard_problem(P, qvec, rows.A.topRows(m), l.head(m), u.head(m), lb, ub);
  // the warm-start guess covers exactly the live rows (the C_sem block changes size)
  const std::span<const qp::ActiveSide> warm(warm_rows.data(), static_cast<std::size_t>(m));
  if (!budget_left(hard)) return qp::Status::kTimeLimit;
  const qp::Status st = have_warm ? hard.solve(hard_problem, result, qp::WarmStart{warm, warm_bounds}) : hard.solve(hard_problem, result);
  diag.qp_iterations = result.iterations;
  account(st);
  return st;
}

// eq 19 on the rows that can be in conflict: those the nominal violates or that are close to
// their boundary. Far rows stay hard, which keeps the augmented QP small. C_lim rows (joint
// position and velocity limits, task-force bounds, manipulability) are never soft: softened, a
// conflict that lasts lets the slack grow step after step (src/filter/README.md); if they cannot
// be met with the others soft, the braking fallback runs. The geometric rows (C_self, C_env) are
// relaxed only when relaxing the semantic ones is not enough. Before any rule, the rows that
// enforce a conservative tightening beyond their rule (a stale scene's extra margin, its speed
// limits: RowSet::tightened) are softened alone. Then the retry softens the C_sem
// rows alone (when one of them is in conflict), so that a semantic rule that tightens at once (a
// scene gone stale adds its extra margin) is what gives, never the arm's clearance to itself,
// the other arm or the table — with every soft row weighted alike, the slack of such a conflict
// spread over the C_self rows and a held object went 0.6 mm into its own arm (soak, stale scene).
qp::Status CellFilter::Impl::solve_soft(int m) noexcept {
  const RowSet& rows = out.rows();
  const auto category = [&](int r) { return rows.category[static_cast<std::size_t>(r)]; };
  const auto near = [&](int r) { return l[r] > -1e-9 || rows.h[r] < s.soft_activation; };
  const qp::ProblemView soft_problem(P, qvec, rows.A.topRows(m), l.head(m), u.head(m), lb, ub, soft_rho.head(m));
  // one rung: the rows `soft(r)` selects soft, the others hard
  const auto attempt = [&](const auto& soft_row) {
    for (int r = 0; r < m; ++r) soft_rho[r] = soft_row(r) ? s.soft_rho : 0.0;
    if (!budget_left(soft)) return qp::Status::kTimeLimit;
    const qp::Status status = soft.solve(soft_problem, result);
    diag.qp_iterations += result.iterations;
    account(status);
    return status;
  };
  const auto semantic = [&](int r) { return category(r) == BarrierCategory::kSemantic; };
  const auto softenable = [&](int r) { return category(r) != BarrierCategory::kLimit; };
  const auto tightened = [&](int r) { return rows.tightened[static_cast<std::size_t>(r)] != 0; };
  qp::Status st = qp::Status::kInfeasible;
  bool tightened_near = false, semantic_near = false;
  for (int r = 0; r < m; ++r) {
    tightened_near = tightened_near || (tightened(r) && near(r));
    semantic_near = semantic_near || (semantic(r) && near(r));
  }
  if (tightened_near) st = attempt(tightened);  // a stale scene's tightening gives first, every rule kept
  if (st == qp::Status::kInfeasible && semantic_near) st = attempt(semantic);
  if (st == qp::Status::kInfeasible) st = attempt([&](int r) { return softenable(r) && near(r); });
  if (st == qp::Status::kInfeasible) st = attempt(softenable);  // the conflict involves far rows too: all rows soft
  if (st == qp::Status::kSolved) {
    diag.slack_max = result.slack().maxCoeff();
    diag.slack_sum = result.slack().sum();
  }
  return st;
}

void CellFilter::Impl::solve(const Eigen::VectorXd& qd, Eigen::Ref<Eigen::VectorXd> cmd) noexcept {
  const RowSet& rows = out.rows();
  diag.acceleration_relaxed = false;
  diag.qp_solution_rejected = false;
  diag.budget_exhausted = false;
  qp_work_used = 0;
  diag.qp_iterations = 0;
  const int m = rows.size;
  l.head(m).noalias() = rows.A.topRows(m) * u_nom;
  l.head(m) = rows.b.head(m) - l.head(m);
  qp::Status st = solve_hard(m);
  diag.outcome = FilterOutcome::kModified;
  if (st == qp::Status::kInfeasible) {
    st = solve_soft(m);
    diag.outcome = FilterOutcome::kSlack;
  }
  diag.qp_status = static_cast<int>(st);
  if (st == qp::Status::kSolved && !solution_holds(m)) {
    diag.qp_solution_rejected = true;  // reported solved, but outside its own rows or bounds: not used
    st = qp::Status::kIterationLimit;
  }
  if (diag.budget_exhausted) ++diag.budget_exhaustions;
  if (st != qp::Status::kSolved || !result.x().allFinite()) {
    fallback(qd, cmd);
    diag.outcome = FilterOutcome::kFallback;
    have_warm = false;
  } else {
    take_solution(m, cmd);
    if (bounds_conflict) diag.outcome = FilterOutcome::kSlack;
  }
}

// u = u_nom + δ, in the bounds; the active set becomes the next warm start; exactly the nominal when nothing is active.
void CellFilter::Impl::take_solution(int m, Eigen::Ref<Eigen::VectorXd> cmd) noexcept {
  // u_nom + δ rounds (|u_nom| may be 10⁶ while the bounds are 10⁻²): the bounds hold exactly
  cmd = (u_nom + result.x()).cwiseMax(u_lo).cwiseMin(u_hi);
  bool any_active = false;
  const auto ra = result.row_active();
  for (int r = 0; r < m; ++r) {
    warm_rows[static_cast<std::size_t>(r)] = ra[static_cast<std::size_t>(r)];
    if (ra[static_cast<std::size_t>(r)] != qp::ActiveSide::kInactive) {
      any_active = true;
      diag.active.push_back(r);
    }
  }
  const auto ba = result.bound_active();
  for (int j = 0; j < n; ++j) {
    warm_bounds[static_cast<std::size_t>(j)] = ba[static_cast<std::size_t>(j)];
    any_active = any_active || ba[static_cast<std::size_t>(j)] != qp::ActiveSide::kInactive;
  }
  have_warm = diag.outcome == FilterOutcome::kModified;
  if (!any_active && diag.outcome == FilterOutcome::kModified) {
    cmd = u_nom;  // exactly the nominal command (δ = 0 when no constraint is active)
    diag.outcome = FilterOutcome::kNominal;
  }
}

// An audit of a solve reported as solved: its bounds (the torque or velocity limits) and rows
// (relaxed by non-negative slacks) hold to a tolerance relative to their scale. Defence in depth:
// whatever a solver reports, a command outside its limits is never sent.
bool CellFilter::Impl::solution_holds(int m) const noexcept {
  const auto x = result.x();
  if (!x.allFinite()) return false;
  const Eigen::VectorXd& lo = lb;
  const Eigen::VectorXd& hi = ub;
  for (int j = 0; j < n; ++j) {
    const double tol = 1e-9 * (1.0 + std::abs(lo[j]) + std::abs(hi[j]));
    if (x[j] < lo[j] - tol || x[j] > hi[j] + tol) return false;
  }
  double scale = 1.0;
  for (int r = 0; r < m; ++r)
    if (std::isfinite(l[r])) scale = std::max(scale, std::abs(l[r]));
  const auto sl = result.slack();
  for (Eigen::Index r = 0; r < sl.size(); ++r)
    if (sl[r] < -1e-9 * scale) return false;
  return result.primal_residual <= 1e-7 * scale;
}

}  // namespace semsafe
