// C_lim rows: joint position limits (torque level, HOCBF; at velocity level they are bounds of the
// QP), joint velocity limits (torque level), task-force bounds and the manipulability barrier.
#include <Eigen/Cholesky>
#include <cmath>
#include <string>

#include "terms.hpp"

namespace semsafe::barriers {

void plan_limit_rows(const BarrierContext& ctx, const BarrierParams& p, int ai, RowPlan& plan) {
  const Model& m = *ctx.arms[static_cast<std::size_t>(ai)].model;
  const std::string& robot = ctx.cell().robots[static_cast<std::size_t>(ai)].name;
  const bool torque = ctx.level() == FilterLevel::kTorque;
  for (int j = 0; j < m.dof(); ++j) {
    const LinkSpec& l = m.link(j);
    if (!torque) continue;
    if (!l.continuous) {
      plan.specs.push_back({RowKind::kJointPosMin, BarrierCategory::kLimit, ai, j, -1, -1, plan.name("C_lim " + robot + "/" + l.joint_name + " q_min")});
      plan.specs.push_back({RowKind::kJointPosMax, BarrierCategory::kLimit, ai, j, -1, -1, plan.name("C_lim " + robot + "/" + l.joint_name + " q_max")});
    }
    plan.specs.push_back({RowKind::kJointVelMin, BarrierCategory::kLimit, ai, j, -1, -1, plan.name("C_lim " + robot + "/" + l.joint_name + " -qd_max")});
    plan.specs.push_back({RowKind::kJointVelMax, BarrierCategory::kLimit, ai, j, -1, -1, plan.name("C_lim " + robot + "/" + l.joint_name + " +qd_max")});
  }
  if (p.manipulability_min > 0.0)
    plan.specs.push_back({RowKind::kManipulability, BarrierCategory::kLimit, ai, -1, -1, -1, plan.name("C_lim " + robot + " manipulability")});
  if (torque && std::isfinite(p.task_force_max_N))
    for (int k = 0; k < 6; ++k)  // joint = 2·axis + side
      plan.specs.push_back({RowKind::kTaskForce, BarrierCategory::kLimit, ai, k, -1, -1,
                            plan.name("C_lim " + robot + " task force " + std::string("xyz").substr(static_cast<std::size_t>(k / 2), 1) +
                                      (k % 2 ? " max" : " min"))});
}

namespace detail {
namespace {

// Yoshikawa manipulability of the TCP Jacobian J (6×dof, from kinematics d), w = √det(J Jᵀ),
// and its gradient into a.wgrad:  ∂w/∂q_k = w · tr(J⁺ ∂J/∂q_k),  J⁺ = Jᵀ(J Jᵀ)⁻¹, with the
// closed-form derivative of the geometric Jacobian's column i (revolute joints, TCP point p):
//   joint k moves joint i:   ∂z_i = z_k × z_i,  ∂(z_i × (p − o_i)) = ∂z_i × (p − o_i) + z_i × (z_k × (p − o_i))
//   otherwise (k after i):   ∂z_i = 0,          ∂(z_i × (p − o_i)) = z_i × (z_k × (p − o_k)).
// Returns 0 with a zero gradient at (numerical) singularity.
double manipulability(ArmContext& a, const Data& d, const Matrix6Xd& J, const Vec3& p) noexcept {
  a.wgrad.setZero();
  Matrix6d JJt;
  JJt.noalias() = J * J.transpose();
  const Eigen::LDLT<Matrix6d> ldlt(JJt);
  const double det = ldlt.vectorD().prod();
  if (!(det > 0.0) || !std::isfinite(det)) return 0.0;
  const double w = std::sqrt(det);
  a.Jplus.noalias() = J.transpose() * ldlt.solve(Matrix6d::Identity());
  const Model& m = *a.model;
  for (int k = 0; k < a.dof; ++k) {
    if (!m.is_ancestor(k, a.tcp_link)) continue;
    const auto K = static_cast<std::size_t>(k);
    const Vec3& zk = d.axis[K];
    double tr = 0.0;
    for (int i = 0; i < a.dof; ++i) {
      if (!m.is_ancestor(i, a.tcp_link)) continue;
      const auto I = static_cast<std::size_t>(i);
      const Vec3& zi = d.axis[I];
      Vec3 dv, dw;
      if (m.is_ancestor(k, i)) {
        dw = zk.cross(zi);
        const Vec3 r = p - d.p[I];
        dv = dw.cross(r) + zi.cross(zk.cross(r));
      } else {
        dw.setZero();
        dv = zi.cross(zk.cross(p - d.p[K]));
      }
      tr += a.Jplus.row(i).head<3>().dot(dv) + a.Jplus.row(i).tail<3>().dot(dw);
    }
    a.wgrad[k] = w * tr;
  }
  return w;
}

[[gnu::always_inline]] inline RowTerms limit_row(BarrierContext& ctx, const RowSpec& sp, const Eigen::VectorXd& last_command, RowEmitter& out) noexcept {
  const BarrierParams& s = out.params();
  const Eigen::VectorXd& q = *ctx.q;
  const Eigen::VectorXd& qd = *ctx.qd;
  Eigen::VectorXd& grad = out.grad();
  RowSet& rows = out.rows();
  RowTerms t;
  ArmContext& a = ctx.arms[static_cast<std::size_t>(sp.arm)];
  switch (sp.kind) {
    case RowKind::kJointPosMin:
    case RowKind::kJointPosMax: {
      const JointLimits& lim = a.model->link(sp.joint).limits;
      const int col = a.offset + sp.joint;
      if (sp.kind == RowKind::kJointPosMin) {
        t.h = q[col] - lim.position_min;
        grad[col] = 1.0;
      } else {
        t.h = lim.position_max - q[col];
        grad[col] = -1.0;
      }
      return t;
    }
    case RowKind::kJointVelMin:
    case RowKind::kJointVelMax: {
      // First-order barrier on the velocity: h = q̇_max ∓ q̇, ḣ = ∓q̈ — written as a
      // relative-degree-one row directly (not through the HOCBF terms).
      const JointLimits& lim = a.model->link(sp.joint).limits;
      const int col = a.offset + sp.joint;
      const double sign = sp.kind == RowKind::kJointVelMin ? 1.0 : -1.0;
      const double h = lim.velocity_max + sign * qd[col];
      const ClassK& k = s.class_k[static_cast<std::size_t>(BarrierCategory::kLimit)];
      const int r = out.push(sp.category, sp.name, h);
      if (r < 0) return {RowTerms::State::kFailed};
      // sign · (M⁻¹(Γ − nle))_j ≥ −γ h
      rows.A.row(r).segment(a.offset, a.dof).noalias() = sign * a.Minv.row(sp.joint);
      rows.b[r] = -k.gamma * h + sign * (a.Minv.row(sp.joint).dot(a.data->nle) - a.qdd_corr[sp.joint]) +
                  a.robust_term(a.Minv.data() + sp.joint, a.Minv.outerStride());
      return {RowTerms::State::kWritten};
    }
    case RowKind::kTaskForce: {
      // F = J̄ᵀ(Γ − nle): ±F_axis ≤ F_max as rows ±J̄ᵀ_axis Γ ≥ −F_max ± J̄ᵀ_axis nle
      const int axis = sp.joint / 2;
      const double sign = sp.joint % 2 ? -1.0 : 1.0;
      const auto jb = a.data->Jbar.col(axis);  // n×1: column of J̄ = row of J̄ᵀ
      const double f_now = jb.dot(last_command.segment(a.offset, a.dof) - a.data->nle);
      const int r = out.push(sp.category, sp.name, s.task_force_max_N + sign * f_now);
      if (r < 0) return {RowTerms::State::kFailed};
      for (int c = 0; c < a.dof; ++c) rows.A(r, a.offset + c) = sign * jb[c];
      rows.b[r] = -s.task_force_max_N + sign * jb.dot(a.data->nle);
      return {RowTerms::State::kWritten};
    }
    case RowKind::kManipulability: {
      const Vec3 p = a.data->frame[static_cast<std::size_t>(a.tcp)].translation();
      const double w = manipulability(a, *a.data, a.J, p);
      t.h = w - s.manipulability_min;
      grad.segment(a.offset, a.dof) = a.wgrad;
      if (ctx.level() == FilterLevel::kTorque && w > 0.0) {
        // drift q̇ᵀ∇²w q̇ by a directional difference of ∇w along q → q + ε q̇
        const double dot0 = a.wgrad.dot(qd.segment(a.offset, a.dof));
        const Matrix6Xd& Je = frame_jacobian(*a.model, *a.ahead, a.tcp);
        const double we = manipulability(a, *a.ahead, Je, a.ahead->frame[static_cast<std::size_t>(a.tcp)].translation());
        if (we > 0.0) t.bias = (a.wgrad.dot(qd.segment(a.offset, a.dof)) - dot0) / BarrierContext::kDriftEps;
      }
      return t;
    }
    default: return {RowTerms::State::kFailed};
  }
}

}  // namespace

bool build_limit_rows(BarrierContext& ctx, std::span<const RowSpec> run, const Eigen::VectorXd& last_command, RowEmitter& out) noexcept {
  for (const RowSpec& sp : run)
    if (!finish_row(sp, limit_row(ctx, sp, last_command, out), ctx, out)) return false;
  return true;
}

}  // namespace detail
}  // namespace semsafe::barriers
