// The QP bounds and the solve ladder: hard rows → (velocity level) hard rows without the
// acceleration bounds → soft rows (eq 19) → the braking fallback, with an audit of every solution
// reported as solved before it is sent.
#include <algorithm>
#include <cmath>

#include "impl.hpp"

namespace semsafe {

// Bounds on u, then on δ = u − u_nom.
void CellFilter::Impl::bounds(const Eigen::VectorXd& q, const Eigen::VectorXd& qd) noexcept {
  for (int c = 0; c < n; ++c) {
    if (level() == FilterLevel::kTorque) {
      lb[c] = -layout.torque_max()[c];
      ub[c] = layout.torque_max()[c];
      continue;
    }
    const double gamma = s.class_k[0].gamma;
    double lo = -layout.velocity_max()[c], hi = layout.velocity_max()[c];
    if (!layout.continuous(c)) {
      lo = std::max(lo, -gamma * (q[c] - layout.position_min()[c]));  // eq 15 on q − q_min, as a bound
      hi = std::min(hi, gamma * (layout.position_max()[c] - q[c]));
    }
    if (lo > hi) lo = hi = 0.5 * (lo + hi);
    lb_vel[c] = lo;  // eq 29 and the position limits only: the fallback bounds below
    ub_vel[c] = hi;
    const double dv = layout.acceleration_max()[c] * s.period_s;
    const double alo = std::max(lo, qd[c] - dv), ahi = std::min(hi, qd[c] + dv);
    if (alo <= ahi) {
      lo = alo;
      hi = ahi;
    }
    if (lo > hi) lo = hi = 0.5 * (lo + hi);
    lb[c] = lo;
    ub[c] = hi;
  }
  lb -= u_nom;
  ub -= u_nom;
  if (level() == FilterLevel::kVelocity) {
    lb_vel -= u_nom;
    ub_vel -= u_nom;
  }
}

// The hard QP; at velocity level, when it is infeasible, again without the per-period
// acceleration bounds (an actuator capability, not a safety constraint; eq 29 has only the
// velocity bounds) before any barrier row is relaxed.
qp::Status CellFilter::Impl::solve_hard(int m) noexcept {
  const RowSet& rows = out.rows();
  const qp::ProblemView hard_problem(P, qvec, rows.A.topRows(m), l.head(m), u.head(m), lb, ub);
  // the warm-start guess covers exactly the live rows (the C_sem block changes size)
  const std::span<const qp::ActiveSide> warm(warm_rows.data(), static_cast<std::size_t>(m));
  qp::Status st = have_warm ? hard.solve(hard_problem, result, qp::WarmStart{warm, warm_bounds}) : hard.solve(hard_problem, result);
  diag.qp_iterations = result.iterations;
  if (st == qp::Status::kInfeasible && level() == FilterLevel::kVelocity) {
    const qp::ProblemView relaxed(P, qvec, rows.A.topRows(m), l.head(m), u.head(m), lb_vel, ub_vel);
    // warm from the same row guess (the bound guess belongs to the acceleration bounds)
    st = have_warm ? hard.solve(relaxed, result, qp::WarmStart{warm, {}}) : hard.solve(relaxed, result);
    diag.qp_iterations += result.iterations;
    diag.acceleration_relaxed = st == qp::Status::kSolved;
  }
  return st;
}

// eq 19 on the rows that can be in conflict: those the nominal violates or that are close to
// their boundary. Far rows stay hard, which keeps the augmented QP small. C_lim rows (joint
// position and velocity limits, task-force bounds, manipulability) are never soft: softened, a
// conflict that lasts lets the slack grow step after step (src/filter/README.md); if they cannot
// be met with the others soft, the braking fallback runs.
qp::Status CellFilter::Impl::solve_soft(int m) noexcept {
  const RowSet& rows = out.rows();
  const auto softenable = [&](int r) { return rows.category[static_cast<std::size_t>(r)] != BarrierCategory::kLimit; };
  for (int r = 0; r < m; ++r) soft_rho[r] = softenable(r) && (l[r] > -1e-9 || rows.h[r] < s.soft_activation) ? s.soft_rho : 0.0;
  const bool vel = level() == FilterLevel::kVelocity;
  const qp::ProblemView soft_problem(P, qvec, rows.A.topRows(m), l.head(m), u.head(m), vel ? lb_vel : lb, vel ? ub_vel : ub, soft_rho.head(m));
  qp::Status st = soft.solve(soft_problem, result);
  diag.qp_iterations += result.iterations;
  if (st == qp::Status::kInfeasible) {  // the conflict involves far rows too: all rows soft
    for (int r = 0; r < m; ++r) soft_rho[r] = softenable(r) ? s.soft_rho : 0.0;
    st = soft.solve(soft_problem, result);
    diag.qp_iterations += result.iterations;
  }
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
  if (st == qp::Status::kSolved &&
      !solution_holds(m, level() == FilterLevel::kVelocity && (diag.acceleration_relaxed || diag.outcome == FilterOutcome::kSlack))) {
    diag.qp_solution_rejected = true;  // reported solved, but outside its own rows or bounds: not used
    st = qp::Status::kIterationLimit;
  }
  if (st != qp::Status::kSolved || !result.x().allFinite()) {
    fallback(qd, cmd);
    diag.outcome = FilterOutcome::kFallback;
    have_warm = false;
  } else {
    take_solution(m, cmd);
  }
}

// u = u_nom + δ; the active set becomes the next warm start; exactly the nominal when nothing is active.
void CellFilter::Impl::take_solution(int m, Eigen::Ref<Eigen::VectorXd> cmd) noexcept {
  cmd = u_nom + result.x();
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
bool CellFilter::Impl::solution_holds(int m, bool velocity_relaxed_bounds) const noexcept {
  const auto x = result.x();
  if (!x.allFinite()) return false;
  const Eigen::VectorXd& lo = velocity_relaxed_bounds ? lb_vel : lb;
  const Eigen::VectorXd& hi = velocity_relaxed_bounds ? ub_vel : ub;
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
