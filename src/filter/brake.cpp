// The braking command of a rejected step and the protective stop (see CellFilter::step in
// include/semsafe/filter.hpp for the state machine), and the snapshot that lets a step rejected
// after the core ran leave the filter as it was.
#include <algorithm>
#include <cmath>

#include "impl.hpp"

namespace semsafe {

void braking_torque(const Eigen::MatrixXd& M, const Eigen::VectorXd& nle, const Eigen::Ref<const Eigen::VectorXd>& qd, double rate,
                    const Eigen::Ref<const Eigen::VectorXd>& torque_max, Eigen::VectorXd& tmp, Eigen::Ref<Eigen::VectorXd> out) noexcept {
  const Eigen::Index dof = qd.size();
  tmp = -rate * qd;
  out.noalias() = M * tmp;  // the full brake's share beyond nle
  double alpha = 1.0;
  bool holds = true;  // nle itself within the limits
  for (Eigen::Index j = 0; j < dof; ++j) {
    const double t = torque_max[j], g = nle[j], b = out[j];
    if (!(std::abs(g) <= t)) holds = false;
    else if (b > 0.0) alpha = std::min(alpha, (t - g) / b);
    else if (b < 0.0) alpha = std::min(alpha, (-t - g) / b);
  }
  if (!(alpha >= 0.0)) alpha = 0.0;
  for (Eigen::Index j = 0; j < dof; ++j) {
    const double t = torque_max[j];
    const double v = nle[j] + alpha * out[j];
    out[j] = std::isfinite(v) ? (holds ? std::clamp(v, -t, t) : std::clamp(nle[j] + out[j], -t, t)) : 0.0;
  }
}

bool CellFilter::Impl::usable_q(const double* q) const noexcept {
  if (q == nullptr) return false;
  for (int c = 0; c < n; ++c)
    if (!std::isfinite(q[c]) || !layout.position_in_range(c, q[c])) return false;
  return true;
}

bool CellFilter::Impl::usable_qd(const double* qd) const noexcept {
  if (qd == nullptr) return false;
  for (int c = 0; c < n; ++c)
    if (!std::isfinite(qd[c]) || std::abs(qd[c]) > InputCheck::kImpossibleVelocityFactor * layout.velocity_max()[c]) return false;
  return true;
}

// Torque level: (brake_q, brake_qd) one period ahead under the command last sent (last_out), by
// the model's forward dynamics (RK4, kBrakeSubsteps substeps), position limits respected.
void CellFilter::Impl::predict(double dt) noexcept {
  constexpr int kBrakeSubsteps = 4;
  const double h = dt / kBrakeSubsteps;
  const auto accel = [&](const Eigen::VectorXd& q, const Eigen::VectorXd& qd, Eigen::VectorXd& out) {
    for (std::size_t ai = 0; ai < ctx.arms.size(); ++ai) {
      const barriers::ArmContext& a = ctx.arms[ai];
      out.segment(a.offset, a.dof) = forward_dynamics(*a.model, *brake_data[ai], q.segment(a.offset, a.dof), qd.segment(a.offset, a.dof),
                                                      last_out.segment(a.offset, a.dof));
    }
  };
  for (int k = 0; k < kBrakeSubsteps; ++k) {
    accel(brake_q, brake_qd, rk_a[0]);
    rk_q = brake_q + 0.5 * h * brake_qd;
    rk_v[0] = brake_qd + 0.5 * h * rk_a[0];
    accel(rk_q, rk_v[0], rk_a[1]);
    rk_q = brake_q + 0.5 * h * rk_v[0];
    rk_v[1] = brake_qd + 0.5 * h * rk_a[1];
    accel(rk_q, rk_v[1], rk_a[2]);
    rk_q = brake_q + h * rk_v[1];
    rk_v[2] = brake_qd + h * rk_a[2];
    accel(rk_q, rk_v[2], rk_a[3]);
    brake_q += (h / 6.0) * (brake_qd + 2.0 * rk_v[0] + 2.0 * rk_v[1] + rk_v[2]);
    brake_qd += (h / 6.0) * (rk_a[0] + 2.0 * rk_a[1] + 2.0 * rk_a[2] + rk_a[3]);
  }
  for (int c = 0; c < n; ++c) {
    if (!std::isfinite(brake_q[c]) || !std::isfinite(brake_qd[c])) {  // a model that blew up: stop the prediction
      brake_qd.setZero();
      break;
    }
    if (!layout.continuous(c)) brake_q[c] = std::clamp(brake_q[c], layout.position_min()[c], layout.position_max()[c]);
  }
  if (!brake_q.allFinite()) have_brake_q = false;
}

// Velocity level: towards zero by at most a_max · period from the measured q̇ (or, with none, from
// the last command returned: the drive follows it), never beyond the velocity limits. Torque
// level: g + c − α D M q̇ (braking_torque: α ≤ 1 as the torque limits allow) at the measured state,
// or at the model's prediction of it from the last usable state under the commands sent since
// (predict()).
void CellFilter::Impl::brake(const double* q, const double* qd, Eigen::Ref<Eigen::VectorXd> cmd) noexcept {
  const bool qd_ok = usable_qd(qd);
  if (level() == FilterLevel::kVelocity) {
    for (int c = 0; c < n; ++c) {
      const double v0 = qd_ok ? qd[c] : last_out[c];
      const double vmax = layout.velocity_max()[c];
      cmd[c] = std::clamp(v0 - std::clamp(v0, -velocity_step(c), velocity_step(c)), -vmax, vmax);
    }
    last_out = cmd;  // (the velocity level needs no braking state beyond it)
    return;
  }
  // torque level: the state to brake at — measured where usable, else the last usable state
  // carried forward by the model under the command that was sent (dead reckoning)
  const bool q_ok = usable_q(q);
  if (have_brake_q && !(q_ok && qd_ok)) predict(s.period_s);
  if (q_ok) {
    brake_q = Eigen::Map<const Eigen::VectorXd>(q, n);
    have_brake_q = true;
  }
  if (qd_ok) brake_qd = Eigen::Map<const Eigen::VectorXd>(qd, n);
  if (!have_brake_q) {
    cmd.setZero();  // no usable q was ever given: nothing is known about what holds the arm up
    last_out = cmd;
    return;
  }
  for (std::size_t ai = 0; ai < ctx.arms.size(); ++ai) {
    const barriers::ArmContext& a = ctx.arms[ai];
    Data& d = *brake_data[ai];
    ArmNominal& w = arm_nominal[ai];
    const auto qa = brake_q.segment(a.offset, a.dof);
    const auto qda = brake_qd.segment(a.offset, a.dof);
    nonlinear_effects(*a.model, d, qa, qda);  // runs the forward kinematics at qa
    crba_from_kinematics(*a.model, d);
    braking_torque(d.M, d.nle, qda, s.brake_damping, layout.torque_max().segment(a.offset, a.dof), w.tmp, cmd.segment(a.offset, a.dof));
  }
  last_out = cmd;
}

void CellFilter::Impl::count_rejection() noexcept {
  ++diag.consecutive_rejections;
  if (s.protective_stop_after > 0 && diag.consecutive_rejections >= s.protective_stop_after) diag.protective_stop = true;
}

StepStatus CellFilter::Impl::reject(const double* q, const double* qd, Eigen::Ref<Eigen::VectorXd> cmd) noexcept {
  if (cmd.size() == n) brake(q, qd, cmd);
  ctx.forget_observer();  // the next step's q̇ difference spans a period this step did not command
  count_rejection();
  diag.braking = true;
  diag.status = StepStatus::kInvalidInput;
  diag.outcome = FilterOutcome::kFallback;
  return diag.status;
}

void CellFilter::Impl::accepted(const Eigen::VectorXd& q, const Eigen::VectorXd& qd, const Eigen::Ref<Eigen::VectorXd>& cmd) noexcept {
  brake_q = q;
  brake_qd = qd;
  have_brake_q = true;
  last_out = cmd;
  diag.consecutive_rejections = 0;
  diag.braking = false;
}

void CellFilter::Impl::braked(const Eigen::VectorXd& q, const Eigen::VectorXd& qd, const Eigen::Ref<Eigen::VectorXd>& cmd) noexcept {
  brake_q = q;
  brake_qd = qd;
  have_brake_q = true;
  last_out = cmd;
  if (!diag.protective_stop) {
    count_rejection();
    diag.status = StepStatus::kInvalidInput;
  } else {
    diag.status = check.ok() ? StepStatus::kProtectiveStop : StepStatus::kInvalidInput;
  }
  diag.braking = true;
  diag.outcome = FilterOutcome::kFallback;
}

void CellFilter::Impl::save_state() noexcept {
  std::copy(warm_rows.begin(), warm_rows.end(), saved.warm_rows.begin());
  std::copy(warm_bounds.begin(), warm_bounds.end(), saved.warm_bounds.begin());
  saved.have_warm = have_warm;
  saved.diag = diag;  // capacities reserved at set-up: no allocation
  saved.u_nom = u_nom;
  saved.stale_steps = stale_steps;
  for (std::size_t a = 0; a < arm_nominal.size(); ++a) saved.posture_set[a] = arm_nominal[a].posture_set;
}

void CellFilter::Impl::restore_state() noexcept {
  std::copy(saved.warm_rows.begin(), saved.warm_rows.end(), warm_rows.begin());
  std::copy(saved.warm_bounds.begin(), saved.warm_bounds.end(), warm_bounds.begin());
  have_warm = saved.have_warm;
  diag = saved.diag;
  u_nom = saved.u_nom;
  stale_steps = saved.stale_steps;
  for (std::size_t a = 0; a < arm_nominal.size(); ++a) arm_nominal[a].posture_set = saved.posture_set[a] != 0;
}

// --- the public part --------------------------------------------------------------------------------

void CellFilter::reject_step(const double* q, const double* qd, Eigen::Ref<Eigen::VectorXd> command) noexcept {
  impl_->reject(q, qd, command);
}
bool CellFilter::protective_stop() const noexcept { return impl_->diag.protective_stop; }
void CellFilter::reset_protective_stop() noexcept {
  impl_->diag.protective_stop = false;
  impl_->diag.consecutive_rejections = 0;
}

}  // namespace semsafe
