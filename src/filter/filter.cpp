// CellFilter: velocity- and torque-level OSCBF safety filter for N arms in one QP.
//
// Per step: validate → barrier context (kinematics, dynamics) → nominal command (built-in OSC or
// the caller's) and objective → barrier rows in a fixed order (so that row indices, and with them
// the QP warm start, are stable) → solve ladder for the correction δ = u − u_nom → command and
// diagnostics. See include/semsafe/filter.hpp.
#include <algorithm>
#include <cmath>
#include <limits>

#include "impl.hpp"
#include "semsafe/error.hpp"

namespace semsafe {

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();
}  // namespace

CellFilter::Impl::Impl(const Cell& c, FilterLevel lv, FilterSettings st, Environment e)
    : cell(c), s(st), layout(cell), n(layout.dof()), ctx(cell, lv), hard(1, 0), soft(1, 0) {
  validate_settings(s);
  ctx.params = &s;  // the declared model error, read at every step (settings() may change it)
  for (const barriers::ArmContext& a : ctx.arms) {
    ArmNominal w;
    w.Pblock = w.Nv = w.S = Eigen::MatrixXd::Zero(a.dof, a.dof);
    w.Jpinv = Eigen::MatrixXd::Zero(a.dof, 6);
    w.WJ = Matrix6Xd::Zero(6, a.dof);
    w.qdes = w.tmp = w.tmp2 = Eigen::VectorXd::Zero(a.dof);
    arm_nominal.push_back(std::move(w));
  }
  P = Eigen::MatrixXd::Zero(n, n);
  qvec = lb = ub = u_nom = last_safe = qbuf = qdbuf = u_lo = u_hi = Eigen::VectorXd::Zero(n);
  brake_q = brake_qd = last_out = saved.u_nom = rk_q = Eigen::VectorXd::Zero(n);
  for (Eigen::VectorXd& v : rk_v) v = Eigen::VectorXd::Zero(n);
  for (Eigen::VectorXd& v : rk_a) v = Eigen::VectorXd::Zero(n);
  for (const barriers::ArmContext& a : ctx.arms) brake_data.push_back(std::make_unique<Data>(*a.model));
  saved.posture_set.assign(arm_nominal.size(), 0);
  self_pairs = barriers::self_pairs(ctx, s.within_arm_min_separation);
  semantic = barriers::SemanticRowBuilder(ctx, s.within_arm_min_separation);
  set_environment(std::move(e));
}

void CellFilter::Impl::set_environment(Environment e) {
  ctx.set_environment(std::move(e));
  plan_rows();
}

// The fixed rows in their fixed order: per arm its C_lim rows, then C_self, then C_env; the C_sem
// rows follow them at every step.
void CellFilter::Impl::plan_rows() {
  barriers::RowPlan rp;
  for (int a = 0; a < static_cast<int>(ctx.arms.size()); ++a) barriers::plan_limit_rows(ctx, s, a, rp);
  barriers::plan_self_rows(ctx, self_pairs, rp);
  barriers::plan_environment_rows(ctx, s, rp);
  if (static_cast<int>(rp.specs.size()) > s.max_rows)
    throw Error(ErrorCode::kCapacity, "filter: " + std::to_string(rp.specs.size()) + " barrier rows exceed max_rows = " + std::to_string(s.max_rows));
  if (s.max_semantic_rows < 0) throw Error(ErrorCode::kInvalidArgument, "filter: max_semantic_rows must be >= 0");
  out.configure(rp, s.max_semantic_rows, n, level(), &s);
  plan = std::move(rp.specs);
  plan_notes = std::move(rp.notes);
  const int m = static_cast<int>(plan.size()) + s.max_semantic_rows;
  l = Eigen::VectorXd::Zero(m);
  u = Eigen::VectorXd::Constant(m, kInf);
  soft_rho = Eigen::VectorXd::Constant(m, s.soft_rho);
  qp::Settings qs;
  qs.max_iterations = s.qp_max_iterations;
  hard = qp::DenseQpSolver(n, m, 0, qs);
  soft = qp::DenseQpSolver(n, m, m, qs);
  result = qp::Result(n, m);
  warm_rows.assign(static_cast<std::size_t>(m), qp::ActiveSide::kInactive);
  warm_bounds.assign(static_cast<std::size_t>(n), qp::ActiveSide::kInactive);
  have_warm = false;
  diag.active.clear();
  diag.active.reserve(static_cast<std::size_t>(m));
  saved.warm_rows = warm_rows;
  saved.warm_bounds = warm_bounds;
  saved.diag.active.clear();
  saved.diag.active.reserve(static_cast<std::size_t>(m));
}

StepStatus CellFilter::Impl::step(const Eigen::Ref<const Eigen::VectorXd>& q_in, const Eigen::Ref<const Eigen::VectorXd>& qd_in,
                                  const Nominal& nom, Eigen::Ref<Eigen::VectorXd> cmd) noexcept {
  const auto t0 = step_t0 = std::chrono::steady_clock::now();
  check = validate_step_input(layout, q_in, qd_in, nom, cmd.size());
  // a bad state: the braking command open loop (no rows can be built without the state); the
  // diagnostics keep describing the last accepted step
  if (!check.ok() && !nominal_field(check.field))
    return reject(q_in.size() == n ? q_in.data() : nullptr, qd_in.size() == n ? qd_in.data() : nullptr, cmd);
  // a good state with a bad nominal, or a latched protective stop: the braking command is the
  // nominal of a full filter step (the rows hold while the arm brakes)
  const bool braking = !check.ok() || diag.protective_stop;
  save_state();
  diag.active.clear();
  diag.slack_max = diag.slack_sum = 0.0;
  // Bind to stored vectors without copying when they are plain vectors (Ref of VectorXd).
  const Eigen::VectorXd& q = qbuf = q_in;
  const Eigen::VectorXd& qd = qdbuf = qd_in;
  check_tracking(qd);
  ctx.update(q, qd, have_command ? &last_safe : nullptr, s.period_s, s.sampled_data_correction);
  nominal(q, qd, braking ? nullptr : &nom);
  objective();
  diag.status = StepStatus::kOk;
  const bool rows_ok = build_rows();
  if (rows_ok) {
    bounds(q, qd);
    solve(qd, cmd);
  } else {
    fallback(qd, cmd);
    diag.outcome = FilterOutcome::kFallback;
  }
  if (!cmd.allFinite()) {  // never send, never keep a non-finite command: the core's writes undone
    restore_state();
    if (check.ok()) check = InputCheck{StepStatus::kInvalidInput, InputField::kCommand, InputProblem::kResult, -1, 0.0, 0.0, 0.0};
    return reject(q.data(), qd.data(), cmd);
  }
  last_safe = cmd;
  ctx.commit_observer();
  have_command = have_command || rows_ok;
  if (braking) braked(q, qd, cmd);
  else accepted(q, qd, cmd);
  finish(t0, cmd);
  return diag.status;
}

bool CellFilter::Impl::build_rows() noexcept {
  out.begin(s.period_s);
  if (!barriers::build_planned_rows(ctx, plan, last_safe, out)) return false;
  diag.scene_stale = false;
  diag.scene_sequence = 0;
  if (scene_buffer) {
    const semantics::CompiledScene* scene = scene_buffer->acquire();
    const double now = scene_buffer->now_s();  // one clock reading (the scene's clock) for staleness and age
    diag.scene_stale = scene_buffer->is_stale(now);
    diag.scene_sequence = scene ? scene->sequence : 0;
    // the stale policy phases in over ramp_s of control time (counted in steps: deterministic,
    // whatever the wall clock does), its rate entering the rows
    stale_steps = diag.scene_stale ? stale_steps + 1 : 0;
    double fraction = 0.0, rate = 0.0;
    if (diag.scene_stale) {
      const double ramp = stale_policy.ramp_s;
      fraction = ramp > 0.0 ? std::min(1.0, static_cast<double>(stale_steps) * s.period_s / ramp) : 1.0;
      rate = ramp > 0.0 && fraction < 1.0 ? 1.0 / ramp : 0.0;
    }
    // never published: the stale policy's limits over an empty scene (no rule, nothing held)
    diag.reduced_mode = semantic.build(ctx, scene ? *scene : no_scene, fraction, rate, stale_policy, out, scene_buffer->age_s(now), stale_steps);
  }
  diag.semantic_rows = out.semantic_rows();
  diag.semantic_rows_dropped = out.semantic_rows_dropped();
  if (level() == FilterLevel::kTorque) out.map_torque_rows(ctx);
  return true;
}

void CellFilter::Impl::finish(std::chrono::steady_clock::time_point t0, const Eigen::Ref<Eigen::VectorXd>& cmd) noexcept {
  const RowSet& rows = out.rows();
  diag.h_min.fill(kInf);
  for (int r = 0; r < rows.size; ++r) {
    auto& hm = diag.h_min[static_cast<std::size_t>(rows.category[static_cast<std::size_t>(r)])];
    hm = std::min(hm, rows.h[r]);
  }
  if (level() == FilterLevel::kVelocity) {  // C_lim lives in the bounds at velocity level
    auto& hm = diag.h_min[0];
    for (int c = 0; c < n; ++c) {
      if (!layout.continuous(c)) hm = std::min({hm, qbuf[c] - layout.position_min()[c], layout.position_max()[c] - qbuf[c]});
      hm = std::min(hm, layout.velocity_max()[c] - std::abs(qdbuf[c]));
    }
  }
  diag.rows = rows.size;
  diag.active_rows = static_cast<int>(diag.active.size());
  diag.correction_norm = (cmd - u_nom).norm();
  diag.compute_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// --- the public class ------------------------------------------------------------------------------

CellFilter::CellFilter(const Cell& cell, FilterLevel level, FilterSettings settings, Environment env)
    : impl_(std::make_unique<Impl>(cell, level, settings, std::move(env))) {}
CellFilter::~CellFilter() = default;
CellFilter::CellFilter(CellFilter&&) noexcept = default;
CellFilter& CellFilter::operator=(CellFilter&&) noexcept = default;

void CellFilter::set_environment(Environment env) { impl_->set_environment(std::move(env)); }

void CellFilter::attach_scene(semantics::SceneBuffer* buffer, semantics::StalePolicy policy) {
  semantics::validate(policy);
  impl_->scene_buffer = buffer;
  impl_->stale_policy = policy;
  impl_->stale_steps = 0;
  impl_->have_warm = false;
}

StepStatus CellFilter::step(const Eigen::Ref<const Eigen::VectorXd>& q, const Eigen::Ref<const Eigen::VectorXd>& qd,
                            const Nominal& nominal, Eigen::Ref<Eigen::VectorXd> command) noexcept {
  return impl_->step(q, qd, nominal, command);
}

const Diagnostics& CellFilter::diagnostics() const noexcept { return impl_->diag; }
const InputCheck& CellFilter::input_check() const noexcept { return impl_->check; }
const Eigen::VectorXd& CellFilter::last_safe_command() const noexcept { return impl_->last_safe; }
const RowSet& CellFilter::rows() const noexcept { return impl_->out.rows(); }
void CellFilter::disturbance_estimate(Eigen::Ref<Eigen::VectorXd> out) const noexcept {
  if (out.size() != impl_->n) return;
  for (const barriers::ArmContext& a : impl_->ctx.arms) out.segment(a.offset, a.dof) = a.dist_kept;
}
const std::string& CellFilter::row_name(int row) const noexcept {
  if (row < 0 || row >= impl_->out.rows().size) return impl_->empty_name;
  return impl_->out.name(row);
}
const Eigen::VectorXd& CellFilter::nominal_command() const noexcept { return impl_->u_nom; }
FilterLevel CellFilter::level() const noexcept { return impl_->level(); }
int CellFilter::dof() const noexcept { return impl_->n; }
int CellFilter::arms() const noexcept { return impl_->layout.arms(); }
int CellFilter::arm_offset(int arm) const noexcept { return impl_->layout.offset(arm); }
const JointLayout& CellFilter::layout() const noexcept { return impl_->layout; }
const Cell& CellFilter::cell() const noexcept { return impl_->cell; }
const std::vector<CollisionBody>& CellFilter::bodies() const noexcept { return impl_->ctx.bodies; }
const std::vector<std::string>& CellFilter::plan_notes() const noexcept { return impl_->plan_notes; }
const std::vector<std::pair<int, int>>& CellFilter::self_pairs() const noexcept { return impl_->self_pairs; }
FilterGains& CellFilter::settings() noexcept { return impl_->s; }
const FilterGains& CellFilter::settings() const noexcept { return impl_->s; }
const FilterCapacity& CellFilter::capacity() const noexcept { return impl_->s; }
FilterSettings CellFilter::current_settings() const { return impl_->s; }

}  // namespace semsafe
