// BarrierContext: per-step kinematics and dynamics of every arm, collision bodies in the world.
#include "semsafe/barriers/context.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "semsafe/error.hpp"

namespace semsafe::barriers {

namespace {

Vec3 to_world(const Data& d, int link, const Vec3& x) {
  const auto l = static_cast<std::size_t>(link);
  return d.p[l] + d.R[l] * x;
}

// The joint twists of arm `a` from its current kinematics (after forward_kinematics).
void update_twists(ArmContext& a) noexcept {
  const Data& d = *a.data;
  for (int k = 0; k < a.dof; ++k) {
    const auto K = static_cast<std::size_t>(k);
    const Vec3 m = d.p[K].cross(d.axis[K]);
    for (int i = 0; i < 3; ++i) {
      a.zwT(k, i) = d.axis[K][i];
      a.zwT(k, 3 + i) = m[i];
    }
  }
}

// The declared model error as a bound on the plant's torque error, per joint, into a.err_w
// (BarrierParams::model_*). From M'q̈' + n' + f = Γ and M q̈ + n = Γ (q̈ the model's acceleration):
//   M' (q̈' − q̈) = −(ΔM q̈ + Δn + f) =: −v,
// so the plant moves as the model would under the torque Γ − v (with M' in place of M). w bounds
// |v| joint by joint at the state:
//   every link's mass and inertia scaled by 1 ± ε: ε (Σ_i |g_i| + |c| + |M| |q̈|), g_i the gravity
//     torque of link i alone (links that pull in opposite directions do not cancel), c the
//     Coriolis and centrifugal part of n, q̈ the model's acceleration under the previous command;
//   a point payload m_p at the TCP: m_p |J_vᵀ (J_v q̈ + J̇_v q̇ − g⃗)| (its weight and its inertia);
//   viscous friction b: b |q̇|.
// A torque row A Γ ≥ b then holds on every such plant when A Γ ≥ b + Σ_c |A_c| w_c (the worst
// torque error in the box, first order in M' − M: the rows' M⁻¹ stands for M'⁻¹).
void model_error_bound(ArmContext& a, const BarrierParams& p, const Eigen::Ref<const Eigen::VectorXd>& qd) noexcept {
  const double eps = p.model_mass_error, mp = p.model_payload_kg, b = p.model_viscous_friction;
  a.model_error = eps > 0.0 || mp > 0.0 || b > 0.0;
  a.err_w.setZero();
  if (!a.model_error) return;
  const Data& d = *a.data;
  const Vec3& gv = a.model->gravity();
  const Vec3 a_tcp = a.J.topRows<3>() * a.qdd0 +
                     point_bias_acceleration(*a.model, d, a.tcp_link, d.frame[static_cast<std::size_t>(a.tcp)].translation()).head<3>() - gv;
  for (int k = 0; k < a.dof; ++k) {
    const auto K = static_cast<std::size_t>(k);
    double g_abs = 0.0, g_signed = 0.0;
    for (int i = k; i < a.dof; ++i) {
      if (a.link_mask(k, i) == 0.0) continue;
      const double t = a.model->compiled(i).mass * d.axis[K].cross(d.com[static_cast<std::size_t>(i)] - d.p[K]).dot(gv);
      g_abs += std::abs(t);
      g_signed -= t;  // the torque that holds link i against gravity
    }
    double inertial = 0.0;
    for (int c = 0; c < a.dof; ++c) inertial += std::abs(d.M(k, c)) * std::abs(a.qdd0[c]);
    const double w = eps * (g_abs + std::abs(d.nle[k] - g_signed) + inertial) + mp * std::abs(a.J.col(k).head<3>().dot(a_tcp)) + b * std::abs(qd[k]);
    a.err_w[k] = std::isfinite(w) ? w : 0.0;
  }
}

// One observer step: the torque that explains the measured change of q̇ over the last period
// under the command held over it, low-passed and clamped to the declared bound a.err_w.
//
// The estimate is of the last period's disturbance, low-passed; the rows use it for the next
// period. A disturbance that changes (viscous friction as q̇ changes, a payload's weight as the
// arm turns) is then behind by about its rate × (observer time + T/2) — for a ramp, a first-order
// filter's lag plus the half period between the measurement and the period it is used for. The
// estimate's own rate stands for the disturbance's; that lag, low-passed like d̂ and clamped to
// the declared bound (a.obs_lag), is the margin of the relative-degree-one speed rows, which feel
// an acceleration error at once (ArmContext::lag_term).
void observe_disturbance(ArmContext& a, const BarrierParams& p, const Eigen::Ref<const Eigen::VectorXd>& qd, bool have_command,
                         double period_s) noexcept {
  a.dist = a.dist_kept;
  a.obs_lag = a.obs_lag_kept;
  if (!have_command || !a.obs_valid || !(period_s > 0.0)) return;
  const double lead = (p.model_observer_time_s + 0.5 * period_s) / period_s;
  const Data& d = *a.data;
  const double beta = -std::expm1(-period_s / p.model_observer_time_s);
  a.tmp = (qd - a.obs_qd) / period_s;  // measured q̈
  for (int k = 0; k < a.dof; ++k) {
    const double raw = a.u0[k] - d.nle[k] - d.M.row(k).dot(a.tmp);
    const double est = a.dist_kept[k] + beta * (raw - a.dist_kept[k]);
    a.dist[k] = std::isfinite(est) ? std::clamp(est, -a.err_w[k], a.err_w[k]) : a.dist_kept[k];
    const double lag = a.obs_lag_kept[k] + beta * (std::abs(a.dist[k] - a.dist_kept[k]) * lead - a.obs_lag_kept[k]);
    a.obs_lag[k] = std::isfinite(lag) ? std::min(a.err_w[k], lag) : a.err_w[k];
  }
}

Vec3 capsule_center(const geometry::Capsule& c) noexcept { return 0.5 * (c.a + c.b); }
double capsule_bound(const geometry::Capsule& c) noexcept { return 0.5 * (c.b - c.a).norm() + c.radius; }

}  // namespace

BarrierContext::BarrierContext(const Cell& cell, FilterLevel level) : cell_(&cell), level_(level) {
  if (cell.robots.empty()) throw Error(ErrorCode::kInvalidArgument, "filter: the cell has no robots");
  for (std::size_t i = 0; i < cell.robots.size(); ++i) {
    ArmContext a;
    a.model = &cell.robots[i].model;
    a.offset = n_;
    a.dof = a.model->dof();
    a.tcp = a.model->frame_id("tcp") >= 0 ? a.model->frame_id("tcp") : a.model->require_frame("flange");
    a.tcp_link = a.model->frames()[static_cast<std::size_t>(a.tcp)].link;
    a.data = std::make_unique<Data>(*a.model);
    a.ahead = std::make_unique<Data>(*a.model);
    a.J = Matrix6Xd::Zero(6, a.dof);
    a.Minv = Eigen::MatrixXd::Zero(a.dof, a.dof);
    a.zwT = Eigen::MatrixXd::Zero(a.dof, 6);
    a.link_mask = Eigen::MatrixXd::Zero(a.dof, a.dof);
    a.qdd_corr = a.q1 = a.qd1 = a.u0 = a.qdd0 = a.err_w = a.dist = a.dist_kept = a.obs_qd = a.obs_lag = a.obs_lag_kept = a.tmp = Eigen::VectorXd::Zero(a.dof);
    a.Jplus = Eigen::MatrixXd::Zero(a.dof, 6);
    a.wgrad = Eigen::VectorXd::Zero(a.dof);
    if (a.dof > 64) throw Error(ErrorCode::kCapacity, "filter: an arm has more than 64 joints");
    for (int i = 0; i < a.dof; ++i)
      for (int k = 0; k < a.dof; ++k)
        if (a.model->is_ancestor(k, i)) a.link_mask(k, i) = 1.0;
    n_ += a.dof;
    arms.push_back(std::move(a));
  }
  for (std::size_t i = 0; i < cell.robots.size(); ++i) {
    const Model& m = cell.robots[i].model;
    for (int j = 0; j < m.dof(); ++j)
      for (const CollisionShape& cs : m.link(j).collision)
        bodies.push_back(CollisionBody{static_cast<int>(i), j, cs, cell.robots[i].name + "/" + (cs.name.empty() ? m.link(j).name : cs.name)});
  }
  world.resize(bodies.size());
  world_eps.resize(bodies.size());
  world_center.resize(bodies.size());
  world_bound.resize(bodies.size());
}

void BarrierContext::set_environment(Environment e) {
  if (e.obstacle_names.size() < e.obstacles.size()) e.obstacle_names.resize(e.obstacles.size());
  for (std::size_t k = 0; k < e.obstacles.size(); ++k) {
    if (e.obstacles[k].num_vertices() == 0) throw Error(ErrorCode::kInvalidArgument, "filter: obstacle " + std::to_string(k) + " is empty");
    if (e.obstacle_names[k].empty()) e.obstacle_names[k] = "obstacle" + std::to_string(k);
  }
  for (std::size_t k = 0; k < e.moving.size(); ++k) {
    if (!e.moving[k].sphere.center.allFinite() || !e.moving[k].velocity.allFinite() || !(e.moving[k].sphere.radius >= 0.0))
      throw Error(ErrorCode::kNotFinite, "filter: moving obstacle " + std::to_string(k) + " has non-finite or negative data");
    if (e.moving[k].name.empty()) e.moving[k].name = "moving" + std::to_string(k);
  }
  if (e.workspace_enabled && !(e.workspace_min.array() < e.workspace_max.array()).all())
    throw Error(ErrorCode::kInvalidArgument, "filter: workspace_min must be < workspace_max");
  env_ = std::move(e);
  obstacle_radius.assign(env_.obstacles.size(), 0.0);
  for (std::size_t k = 0; k < env_.obstacles.size(); ++k) {
    const geometry::ConvexPolytope& o = env_.obstacles[k];
    for (int v = 0; v < o.num_vertices(); ++v) obstacle_radius[k] = std::max(obstacle_radius[k], (o.vertex(v) - o.centroid()).norm());
  }
}

void BarrierContext::commit_observer() noexcept {
  if (!q || !qd) return;
  for (ArmContext& a : arms) {
    a.dist_kept = a.dist;
    a.obs_lag_kept = a.obs_lag;
    a.obs_qd = qd->segment(a.offset, a.dof);
    a.obs_valid = true;
  }
}

void BarrierContext::forget_observer() noexcept {
  for (ArmContext& a : arms) a.obs_valid = false;
}

void BarrierContext::update(const Eigen::VectorXd& q_in, const Eigen::VectorXd& qd_in, const Eigen::VectorXd* previous_command,
                            double period_s_in, bool sampled_data_correction) noexcept {
  q = &q_in;
  qd = &qd_in;
  period_s = period_s_in;
  for (ArmContext& a : arms) {
    Data& d = *a.data;
    const auto qa = q_in.segment(a.offset, a.dof);
    const auto qda = qd_in.segment(a.offset, a.dof);
    forward_kinematics(*a.model, d, qa);
    update_twists(a);
    forward_velocity(*a.model, d, qda);
    a.J = frame_jacobian(*a.model, d, a.tcp);
    if (level_ != FilterLevel::kTorque) continue;
    nonlinear_effects(*a.model, d, qa, qda);
    crba_from_kinematics(*a.model, d);
    cholesky(d);
    a.Minv.setIdentity();
    mass_solve(d, a.Minv);
    osc_terms(d, a.J);
    // Sampled-data correction: the command is held for one period while M(q) and c + g change.
    // Predict q̈ at the end of the period under the previous command and use the period's mean
    // acceleration, q̈ + ½(q̈(t+T) − q̈(t)), in every row (O(T²) exact).
    if (previous_command) a.u0 = previous_command->segment(a.offset, a.dof);
    else a.u0 = d.nle;  // first step: assume gravity/bias compensation
    a.qd1 = a.u0 - d.nle;
    a.qdd0.noalias() = a.Minv * a.qd1;  // q̈(t)
    a.dist.setZero();
    a.observing = false;
    if (params) {
      model_error_bound(a, *params, qda);
      a.observing = a.model_error && params->model_observer_time_s > 0.0;
      if (a.observing) observe_disturbance(a, *params, qda, previous_command != nullptr, period_s);
      if (a.model_error) {  // the estimate enters n (every row, the prediction below) and the margin shrinks to the residual
        d.nle += a.dist;
        a.qd1 = a.u0 - d.nle;
        a.qdd0.noalias() = a.Minv * a.qd1;
        if (params->model_observer_time_s > 0.0) a.err_w *= params->model_observer_residual;
      }
    }
    a.q1 = qa + period_s * qda + 0.5 * period_s * period_s * a.qdd0;
    a.qd1 = qda + period_s * a.qdd0;
    a.tmp = a.u0 - a.dist;
    const Eigen::VectorXd& qdd1 = forward_dynamics(*a.model, *a.ahead, a.q1, a.qd1, a.tmp);
    a.qdd_corr = 0.5 * (qdd1 - a.qdd0);
    if (!a.qdd_corr.allFinite() || !sampled_data_correction) a.qdd_corr.setZero();
  }
  update_bodies(world, false);
  if (level_ == FilterLevel::kTorque) {
    for (ArmContext& a : arms) {
      a.q1 = q_in.segment(a.offset, a.dof) + kDriftEps * qd_in.segment(a.offset, a.dof);
      forward_kinematics(*a.model, *a.ahead, a.q1);
      forward_velocity(*a.model, *a.ahead, qd_in.segment(a.offset, a.dof));
    }
    update_bodies(world_eps, true);
  }
}

// Collision bodies in world coordinates from each arm's current (ahead = false) or drift-shifted
// (ahead = true) kinematics.
void BarrierContext::update_bodies(std::vector<geometry::Capsule>& out, bool ahead) noexcept {
  for (std::size_t i = 0; i < bodies.size(); ++i) {
    const CollisionBody& b = bodies[i];
    const ArmContext& a = arms[static_cast<std::size_t>(b.arm)];
    const Data& d = ahead ? *a.ahead : *a.data;
    out[i].a = to_world(d, b.link, b.shape.a);
    out[i].b = to_world(d, b.link, b.shape.b);
    out[i].radius = b.shape.radius;
    if (!ahead) {
      world_center[i] = capsule_center(out[i]);
      world_bound[i] = capsule_bound(out[i]);
    }
  }
}

}  // namespace semsafe::barriers
