// The nominal command (the built-in operational-space controller, eqs 20–23 at velocity level and
// 30–33 at torque level, or the caller's joint command), the QP objective (eqs 25–27) and the
// braking fallback.
#include <Eigen/Cholesky>
#include <algorithm>

#include "impl.hpp"

namespace semsafe {

void CellFilter::Impl::nominal(const Eigen::VectorXd& q, const Eigen::VectorXd& qd, const Nominal* nom) noexcept {
  for (std::size_t ai = 0; ai < ctx.arms.size(); ++ai) {
    const barriers::ArmContext& a = ctx.arms[ai];
    ArmNominal& w = arm_nominal[ai];
    if (!w.posture_set) {  // the posture defaults to the first state seen
      w.qdes = q.segment(a.offset, a.dof);
      w.posture_set = true;
    }
    if (level() == FilterLevel::kVelocity) {
      // damped pseudo-inverse J⁺ = Jᵀ (J Jᵀ + λ² I)⁻¹ and N = I − J⁺ J (eqs 21, 23)
      Matrix6d JJt;
      JJt.noalias() = a.J * a.J.transpose();
      JJt.diagonal().array() += 1e-6;
      const Eigen::LDLT<Matrix6d> ldlt(JJt);
      Matrix6d inv = ldlt.solve(Matrix6d::Identity());
      w.Jpinv.noalias() = a.J.transpose() * inv;
      w.Nv.setIdentity();
      w.Nv.noalias() -= w.Jpinv * a.J;
    }
  }
  if (nom == nullptr) brake(q.data(), qd.data(), u_nom);
  else if (nom->source == Nominal::Source::kJointCommand) u_nom = nom->joint_command;
  else nominal_from_targets(q, qd, *nom);
}

// Nominal command per arm (eqs 20–23 velocity, 30–33 torque) into u_nom.
void CellFilter::Impl::nominal_from_targets(const Eigen::VectorXd& q, const Eigen::VectorXd& qd, const Nominal& nom) noexcept {
  for (std::size_t ai = 0; ai < ctx.arms.size(); ++ai) {
    const barriers::ArmContext& a = ctx.arms[ai];
    ArmNominal& w = arm_nominal[ai];
    const Data& d = *a.data;
    const auto qa = q.segment(a.offset, a.dof);
    const auto qda = qd.segment(a.offset, a.dof);
    if (nom.posture.size() == n) w.qdes = nom.posture.segment(a.offset, a.dof);
    const bool active = ai < nom.targets.size() && nom.targets[ai].active;
    auto out_u = u_nom.segment(a.offset, a.dof);
    Vector6d err = Vector6d::Zero();
    Vector6d vdes = Vector6d::Zero();
    if (active) {
      const TaskTarget& t = nom.targets[ai];
      const Iso3& T = d.frame[static_cast<std::size_t>(a.tcp)];
      err.head<3>() = T.translation() - t.position;
      Vec3 dphi = Vec3::Zero();  // eq 22
      for (int c = 0; c < 3; ++c) dphi -= 0.5 * Vec3(T.linear().col(c)).cross(Vec3(t.rotation.col(c)));
      err.tail<3>() = dphi;
      vdes << t.linear_velocity, t.angular_velocity;
    }
    if (level() == FilterLevel::kVelocity) {
      if (!active) {
        out_u = -s.kp_joint * (qa - w.qdes);
        continue;
      }
      Vector6d v = vdes - s.kp_vel_task * err;  // eq 20
      const double speed = v.head<3>().norm();
      if (speed > s.max_task_speed) v.head<3>() *= s.max_task_speed / speed;
      w.tmp = -s.kp_joint * (qa - w.qdes);      // eq 21 (q̇_des = 0)
      out_u.noalias() = w.Jpinv * v;            // eq 23
      out_u.noalias() += w.Nv * w.tmp;
    } else {
      // q̈ posture PD (eq 31), then Γ₀ = M q̈ (eq 30)
      w.tmp = -s.kp_joint * (qa - w.qdes) - s.kd_joint * qda;
      w.tmp2.noalias() = d.M * w.tmp;
      if (!active) {
        out_u = w.tmp2 + d.nle;
        continue;
      }
      Vector6d vel = a.J * qda;
      const Vector6d vdot = -s.kp_task * err - s.kd_task * (vel - vdes);  // eq 31 (v̇_des = 0)
      // F = Λ(v̇ − J̇q̇): the J̇q̇ term makes the task acceleration exact (eq 30 omits it).
      Vector6d jdqd = point_bias_acceleration(*a.model, d, a.tcp_link, d.frame[static_cast<std::size_t>(a.tcp)].translation());
      const Vector6d F = d.Lambda * (vdot - jdqd);
      out_u.noalias() = a.J.transpose() * F;        // eq 33
      out_u.noalias() += d.N.transpose() * w.tmp2;  // eq 32, Γ_N = Nᵀ Γ₀ (errata)
      out_u += d.nle;
    }
  }
}

void CellFilter::Impl::objective() noexcept {
  P.setZero();
  for (std::size_t ai = 0; ai < ctx.arms.size(); ++ai) {
    const barriers::ArmContext& a = ctx.arms[ai];
    ArmNominal& w = arm_nominal[ai];
    const Data& d = *a.data;
    // eq 27: P = Jᵀ W_oᵀ W_o J + Nᵀ W_jᵀ W_j N (velocity: N = I − J⁺J; torque: dynamically
    // consistent N, mapped to torques through the acceleration metric, P_Γ = M⁻¹ P M⁻¹).
    w.WJ.topRows<3>() = s.w_translation * a.J.topRows<3>();
    w.WJ.bottomRows<3>() = s.w_rotation * a.J.bottomRows<3>();
    w.Pblock.noalias() = a.J.transpose() * w.WJ;
    const Eigen::MatrixXd& Nproj = level() == FilterLevel::kVelocity ? w.Nv : d.N;
    w.Pblock.noalias() += s.w_joint * (Nproj.transpose() * Nproj);
    if (level() == FilterLevel::kTorque) {
      w.S.noalias() = w.Pblock * a.Minv;
      w.Pblock.noalias() = a.Minv * w.S;
    }
    const double scale = w.Pblock.diagonal().maxCoeff();
    w.Pblock /= scale > 0.0 ? scale : 1.0;
    w.Pblock.diagonal().array() += s.regularization;
    P.block(a.offset, a.offset, a.dof, a.dof) = w.Pblock;
  }
}

// Braking: torque level, the largest deceleration the torque limits allow along −q̇ (aim to stop in
// one period, scaled down as one whole: braking_torque); velocity level, decelerate to zero as fast
// as the plant can follow (velocity_step).
void CellFilter::Impl::fallback(const Eigen::VectorXd& qd, Eigen::Ref<Eigen::VectorXd> cmd) noexcept {
  for (std::size_t ai = 0; ai < ctx.arms.size(); ++ai) {
    const barriers::ArmContext& a = ctx.arms[ai];
    ArmNominal& w = arm_nominal[ai];
    const auto qda = qd.segment(a.offset, a.dof);
    auto out_u = cmd.segment(a.offset, a.dof);
    if (level() == FilterLevel::kTorque) {
      braking_torque(a.data->M, a.data->nle, qda, 1.0 / s.period_s, layout.torque_max().segment(a.offset, a.dof), w.tmp, out_u);
    } else {
      for (int j = 0; j < a.dof; ++j) {
        const double dv = velocity_step(a.offset + j);
        out_u[j] = qda[j] - std::clamp(qda[j], -dv, dv);
      }
    }
  }
}

}  // namespace semsafe
