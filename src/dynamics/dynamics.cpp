// Rigid-body algorithms in world coordinates with 3-vectors (no 6-D spatial algebra): for the
// short serial chains semsafe targets (6–7 joints), world-frame recursions with one rotation per
// link and cross products are the cheapest formulation, and every intermediate quantity is directly
// usable by the filter (world-aligned Jacobians, CoMs, axes).
#include "semsafe/dynamics.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <cmath>

namespace semsafe {

Data::Data(const Model& model) : dof(model.dof()) {
  const auto n = static_cast<std::size_t>(dof);
  R.assign(n, Mat3::Identity());
  p.assign(n, Vec3::Zero());
  axis.assign(n, Vec3::UnitZ());
  com.assign(n, Vec3::Zero());
  frame.assign(model.frames().size(), Iso3::Identity());
  omega.assign(n, Vec3::Zero());
  v.assign(n, Vec3::Zero());
  alpha_bias.assign(n, Vec3::Zero());
  a_bias.assign(n, Vec3::Zero());
  M = Eigen::MatrixXd::Zero(dof, dof);
  L = Eigen::MatrixXd::Zero(dof, dof);
  tau = Eigen::VectorXd::Zero(dof);
  nle = Eigen::VectorXd::Zero(dof);
  g = Eigen::VectorXd::Zero(dof);
  qdd = Eigen::VectorXd::Zero(dof);
  J = Matrix6Xd::Zero(6, dof);
  Lambda.setZero();
  Jbar = Eigen::MatrixXd::Zero(dof, 6);
  N = Eigen::MatrixXd::Identity(dof, dof);
  MinvJt = Eigen::MatrixXd::Zero(dof, 6);
  w.assign(n, Vec3::Zero());
  wd.assign(n, Vec3::Zero());
  a.assign(n, Vec3::Zero());
  f.assign(n, Vec3::Zero());
  this->n.assign(n, Vec3::Zero());
  cm.assign(n, 0.0);
  cc.assign(n, Vec3::Zero());
  cI.assign(n, Mat3::Zero());
  tmp = Eigen::VectorXd::Zero(dof);
}

namespace {

inline Mat3 rotate_about(const Mat3& R0, const CompiledLink& c, double q) noexcept {
  const double s = std::sin(q), co = std::cos(q);
  if (c.axis_is_z) {  // R0 · Rz(q): only the first two columns mix
    Mat3 out;
    out.col(0) = co * R0.col(0) + s * R0.col(1);
    out.col(1) = co * R0.col(1) - s * R0.col(0);
    out.col(2) = R0.col(2);
    return out;
  }
  const Vec3& k = c.axis;  // Rodrigues: I + s K + (1 − c) K²
  Mat3 K;
  K << 0, -k.z(), k.y(), k.z(), 0, -k.x(), -k.y(), k.x(), 0;
  return R0 * (Mat3::Identity() + s * K + (1.0 - co) * (K * K));
}

}  // namespace

namespace {

// Link poses, axes and CoMs only (what RNEA and CRBA need; named frames are skipped).
void link_kinematics(const Model& model, Data& d, const double* q) noexcept {
  const Mat3 base_R = model.base().linear();
  const Vec3 base_p = model.base().translation();
  for (int j = 0; j < d.dof; ++j) {
    const CompiledLink& c = model.compiled(j);
    const auto J = static_cast<std::size_t>(j);
    const Mat3& Rp = c.parent < 0 ? base_R : d.R[static_cast<std::size_t>(c.parent)];
    const Vec3& pp = c.parent < 0 ? base_p : d.p[static_cast<std::size_t>(c.parent)];
    const Mat3 RX = c.X_R_identity ? Rp : Mat3(Rp * c.X_R);
    d.p[J] = pp + Rp * c.X_t;
    d.axis[J] = c.axis_is_z ? Vec3(RX.col(2)) : Vec3(RX * c.axis);
    d.R[J] = rotate_about(RX, c, q[j]);
    d.com[J] = d.p[J] + d.R[J] * c.com;
  }
}

}  // namespace

void forward_kinematics(const Model& model, Data& d, const Eigen::Ref<const Eigen::VectorXd>& q) noexcept {
  link_kinematics(model, d, q.data());
  const auto& frames = model.frames();
  for (std::size_t f = 0; f < frames.size(); ++f) {
    const FrameSpec& fr = frames[f];
    Iso3& T = d.frame[f];
    if (fr.link < 0) {
      T = model.base() * fr.placement;
    } else {
      const auto l = static_cast<std::size_t>(fr.link);
      T.linear() = d.R[l] * fr.placement.linear();
      T.translation() = d.p[l] + d.R[l] * fr.placement.translation();
    }
  }
}

void point_jacobian(const Model& model, const Data& d, int link, const Vec3& x, Eigen::Ref<Matrix6Xd> J) noexcept {
  J.setZero();
  for (int j = link; j >= 0; j = model.compiled(j).parent) {
    const auto J_ = static_cast<std::size_t>(j);
    J.col(j).head<3>() = d.axis[J_].cross(x - d.p[J_]);
    J.col(j).tail<3>() = d.axis[J_];
  }
}

const Matrix6Xd& frame_jacobian(const Model& model, Data& d, int frame_id) noexcept {
  const FrameSpec& fr = model.frames()[static_cast<std::size_t>(frame_id)];
  if (fr.link < 0) {
    d.J.setZero();
    return d.J;
  }
  point_jacobian(model, d, fr.link, d.frame[static_cast<std::size_t>(frame_id)].translation(), d.J);
  return d.J;
}

void forward_velocity(const Model& model, Data& d, const Eigen::Ref<const Eigen::VectorXd>& qd) noexcept {
  for (int j = 0; j < d.dof; ++j) {
    const auto J = static_cast<std::size_t>(j);
    const int par = model.compiled(j).parent;
    const Vec3 zq = d.axis[J] * qd[j];
    if (par < 0) {
      d.omega[J] = zq;
      d.v[J].setZero();
      d.alpha_bias[J].setZero();
      d.a_bias[J].setZero();
      continue;
    }
    const auto P = static_cast<std::size_t>(par);
    const Vec3 r = d.p[J] - d.p[P];
    d.omega[J] = d.omega[P] + zq;
    d.v[J] = d.v[P] + d.omega[P].cross(r);
    d.alpha_bias[J] = d.alpha_bias[P] + d.omega[P].cross(zq);
    d.a_bias[J] = d.a_bias[P] + d.alpha_bias[P].cross(r) + d.omega[P].cross(d.omega[P].cross(r));
  }
}

Vector6d point_bias_acceleration(const Model&, const Data& d, int link, const Vec3& x) noexcept {
  const auto l = static_cast<std::size_t>(link);
  const Vec3 r = x - d.p[l];
  Vector6d out;
  out.head<3>() = d.a_bias[l] + d.alpha_bias[l].cross(r) + d.omega[l].cross(d.omega[l].cross(r));
  out.tail<3>() = d.alpha_bias[l];
  return out;
}

Vector6d point_velocity(const Model&, const Data& d, int link, const Vec3& x) noexcept {
  const auto l = static_cast<std::size_t>(link);
  Vector6d out;
  out.head<3>() = d.v[l] + d.omega[l].cross(x - d.p[l]);
  out.tail<3>() = d.omega[l];
  return out;
}

namespace {

// RNEA on kinematics already computed; qd / qdd may be null (= zero); gravity on or off.
void rnea_pass(const Model& model, Data& d, const double* qd, const double* qdd, bool with_gravity, int wrench_frame,
               const Vector6d& wrench, Eigen::VectorXd& out) noexcept {
  const Vec3 a_base = with_gravity ? Vec3(-model.gravity()) : Vec3::Zero();
  for (int j = 0; j < d.dof; ++j) {
    const auto J = static_cast<std::size_t>(j);
    const CompiledLink& c = model.compiled(j);
    const Vec3& z = d.axis[J];
    const double qdj = qd ? qd[j] : 0.0;
    const double qddj = qdd ? qdd[j] : 0.0;
    if (c.parent < 0) {
      d.w[J] = z * qdj;
      d.wd[J] = z * qddj;
      d.a[J] = a_base;
    } else {
      const auto P = static_cast<std::size_t>(c.parent);
      const Vec3 r = d.p[J] - d.p[P];
      d.w[J] = d.w[P] + z * qdj;
      d.wd[J] = d.wd[P] + z * qddj + d.w[P].cross(z * qdj);
      d.a[J] = d.a[P] + d.wd[P].cross(r) + d.w[P].cross(d.w[P].cross(r));
    }
    const Vec3 rc = d.com[J] - d.p[J];
    const Vec3 ac = d.a[J] + d.wd[J].cross(rc) + d.w[J].cross(d.w[J].cross(rc));
    d.f[J] = c.mass * ac;
    // Moment about the link origin: I ω̇ + ω × I ω about the CoM (evaluated in link axes, which
    // is cheaper than rotating the inertia), moved to the origin.
    const Vec3 wl = d.R[J].transpose() * d.w[J];
    const Vec3 wdl = d.R[J].transpose() * d.wd[J];
    d.n[J] = d.R[J] * (c.I_com * wdl + wl.cross(c.I_com * wl)) + rc.cross(d.f[J]);
  }
  if (wrench_frame >= 0) {
    const FrameSpec& fr = model.frames()[static_cast<std::size_t>(wrench_frame)];
    if (fr.link >= 0) {
      const auto l = static_cast<std::size_t>(fr.link);
      const Vec3 x = d.frame[static_cast<std::size_t>(wrench_frame)].translation();
      d.f[l] += wrench.head<3>();
      d.n[l] += wrench.tail<3>() + (x - d.p[l]).cross(wrench.head<3>());
    }
  }
  for (int j = d.dof - 1; j >= 0; --j) {
    const auto J = static_cast<std::size_t>(j);
    out[j] = d.axis[J].dot(d.n[J]) + (qdd ? model.compiled(j).armature * qdd[j] : 0.0);
    const int par = model.compiled(j).parent;
    if (par >= 0) {
      const auto P = static_cast<std::size_t>(par);
      d.f[P] += d.f[J];
      d.n[P] += d.n[J] + (d.p[J] - d.p[P]).cross(d.f[J]);
    }
  }
}

}  // namespace

const Eigen::VectorXd& rnea(const Model& model, Data& d, const Eigen::Ref<const Eigen::VectorXd>& q,
                            const Eigen::Ref<const Eigen::VectorXd>& qd, const Eigen::Ref<const Eigen::VectorXd>& qdd,
                            int wrench_frame, const Vector6d& wrench) noexcept {
  if (wrench_frame >= 0) forward_kinematics(model, d, q);
  else link_kinematics(model, d, q.data());
  rnea_pass(model, d, qd.data(), qdd.data(), true, wrench_frame, wrench, d.tau);
  return d.tau;
}

const Eigen::VectorXd& gravity(const Model& model, Data& d, const Eigen::Ref<const Eigen::VectorXd>& q) noexcept {
  link_kinematics(model, d, q.data());
  rnea_pass(model, d, nullptr, nullptr, true, -1, Vector6d::Zero(), d.g);
  return d.g;
}

const Eigen::VectorXd& nonlinear_effects(const Model& model, Data& d, const Eigen::Ref<const Eigen::VectorXd>& q,
                                         const Eigen::Ref<const Eigen::VectorXd>& qd) noexcept {
  link_kinematics(model, d, q.data());
  rnea_pass(model, d, qd.data(), nullptr, true, -1, Vector6d::Zero(), d.nle);
  return d.nle;
}

const Eigen::MatrixXd& crba_from_kinematics(const Model& model, Data& d) noexcept {
  // Composite bodies as (mass m, first moment h = m·c, rotational inertia about the world origin
  // I₀), so that folding a child into its parent is a plain sum.
  const int n = d.dof;
  for (int j = 0; j < n; ++j) {
    const auto J = static_cast<std::size_t>(j);
    const CompiledLink& c = model.compiled(j);
    const Vec3& x = d.com[J];
    d.cm[J] = c.mass;
    d.cc[J] = c.mass * x;
    d.cI[J].noalias() = d.R[J] * c.I_com * d.R[J].transpose();
    d.cI[J] += c.mass * (x.squaredNorm() * Mat3::Identity() - x * x.transpose());
  }
  for (int j = n - 1; j >= 0; --j) {
    const int par = model.compiled(j).parent;
    if (par < 0) continue;
    const auto J = static_cast<std::size_t>(j), P = static_cast<std::size_t>(par);
    d.cm[P] += d.cm[J];
    d.cc[P] += d.cc[J];
    d.cI[P] += d.cI[J];
  }
  d.M.setZero();  // pairs of joints on different branches of a tree stay zero
  for (int i = 0; i < n; ++i) {
    const auto I = static_cast<std::size_t>(i);
    const Vec3& z = d.axis[I];
    // Unit q̈_i rotates composite body i about the axis (z, p_i) from rest: its linear momentum
    // rate P and its angular momentum rate about the world origin L₀; M_ji = z_j · (L₀ − p_j × P).
    const Vec3 P = z.cross(d.cc[I] - d.cm[I] * d.p[I]);
    const Vec3 L0 = d.cI[I] * z - d.cc[I].cross(z.cross(d.p[I]));
    for (int j = i; j >= 0; j = model.compiled(j).parent) {
      const auto J = static_cast<std::size_t>(j);
      const double mji = d.axis[J].dot(L0 - d.p[J].cross(P));
      d.M(j, i) = mji;
      d.M(i, j) = mji;
    }
  }
  for (int i = 0; i < n; ++i) d.M(i, i) += model.compiled(i).armature;
  return d.M;
}

const Eigen::MatrixXd& crba(const Model& model, Data& d, const Eigen::Ref<const Eigen::VectorXd>& q) noexcept {
  link_kinematics(model, d, q.data());
  return crba_from_kinematics(model, d);
}

bool cholesky(Data& d) noexcept {
  const int n = d.dof;
  Eigen::MatrixXd& L = d.L;
  for (int j = 0; j < n; ++j) {
    double s = d.M(j, j);
    for (int k = 0; k < j; ++k) s -= L(j, k) * L(j, k);
    if (!(s > 0.0)) return false;
    const double ljj = std::sqrt(s);
    L(j, j) = ljj;
    for (int i = j + 1; i < n; ++i) {
      double t = d.M(i, j);
      for (int k = 0; k < j; ++k) t -= L(i, k) * L(j, k);
      L(i, j) = t / ljj;
    }
    for (int i = 0; i < j; ++i) L(i, j) = 0.0;
  }
  return true;
}

void mass_solve(const Data& d, Eigen::Ref<Eigen::MatrixXd> x) noexcept {
  const int n = d.dof;
  const Eigen::MatrixXd& L = d.L;
  for (Eigen::Index c = 0; c < x.cols(); ++c) {
    for (int i = 0; i < n; ++i) {  // L y = x
      double s = x(i, c);
      for (int k = 0; k < i; ++k) s -= L(i, k) * x(k, c);
      x(i, c) = s / L(i, i);
    }
    for (int i = n - 1; i >= 0; --i) {  // Lᵀ z = y
      double s = x(i, c);
      for (int k = i + 1; k < n; ++k) s -= L(k, i) * x(k, c);
      x(i, c) = s / L(i, i);
    }
  }
}

namespace {
// Undamped Λ = A⁻¹ from A = L Lᵀ. Every eigenvalue of A is ≥ 1/λ_max(Λ) ≥ 1/‖Λ‖_F, so ‖Λ‖_F <
// 1/eps proves μ_min > eps (no damping) without the eigendecomposition. False (d.Lambda then
// unspecified) when A is not positive definite or the bound does not prove it: at most μ_min <
// √6·eps, near a singularity.
bool undamped_lambda(Data& d, const Matrix6d& A, double eps) noexcept {
  const Eigen::LLT<Matrix6d> llt(A);
  if (llt.info() != Eigen::Success) return false;
  d.Lambda = llt.solve(Matrix6d::Identity());
  const double fro = d.Lambda.norm();
  if (!(std::isfinite(fro) && fro * eps < 1.0)) return false;
  d.Lambda = 0.5 * (d.Lambda + d.Lambda.transpose().eval());
  d.lambda_min_eig = 1.0 / fro;
  d.lambda_damping = 0.0;
  return true;
}

// Λ from the eigendecomposition of A, with the variable damping below μ_min = eps.
void damped_lambda(Data& d, const Matrix6d& A, double eps, double lambda2_max) noexcept {
  const Eigen::SelfAdjointEigenSolver<Matrix6d> es(A);
  const auto& mu = es.eigenvalues();
  d.lambda_min_eig = mu[0];
  const double ratio = mu[0] / eps;
  d.lambda_damping = mu[0] >= eps ? 0.0 : lambda2_max * (1.0 - (mu[0] > 0.0 ? ratio * ratio : 0.0));
  Vector6d inv;
  for (int k = 0; k < 6; ++k) inv[k] = 1.0 / (std::max(mu[k], 0.0) + d.lambda_damping);
  d.Lambda.noalias() = es.eigenvectors() * inv.asDiagonal() * es.eigenvectors().transpose();
}
}  // namespace

void osc_terms(Data& d, const Eigen::Ref<const Matrix6Xd>& J, double eps, double lambda2_max) noexcept {
  d.MinvJt = J.transpose();
  mass_solve(d, d.MinvJt);
  Matrix6d A;
  A.noalias() = J * d.MinvJt;
  A = 0.5 * (A + A.transpose().eval());
  if (!undamped_lambda(d, A, eps)) damped_lambda(d, A, eps, lambda2_max);
  d.Jbar.noalias() = d.MinvJt * d.Lambda;
  d.N.setIdentity();
  d.N.noalias() -= d.Jbar * J;
}

const Eigen::VectorXd& forward_dynamics(const Model& model, Data& d, const Eigen::Ref<const Eigen::VectorXd>& q,
                                        const Eigen::Ref<const Eigen::VectorXd>& qd,
                                        const Eigen::Ref<const Eigen::VectorXd>& tau) noexcept {
  link_kinematics(model, d, q.data());
  crba_from_kinematics(model, d);
  rnea_pass(model, d, qd.data(), nullptr, true, -1, Vector6d::Zero(), d.nle);
  cholesky(d);
  d.qdd = tau - d.nle;
  mass_solve(d, d.qdd);
  return d.qdd;
}

double kinetic_energy(const Data& d, const Eigen::Ref<const Eigen::VectorXd>& qd) noexcept {
  double e = 0.0;
  for (int i = 0; i < d.dof; ++i)
    for (int j = 0; j < d.dof; ++j) e += qd[i] * d.M(i, j) * qd[j];
  return 0.5 * e;
}

double potential_energy(const Model& model, const Data& d) noexcept {
  double u = 0.0;
  for (int j = 0; j < d.dof; ++j) u -= model.compiled(j).mass * model.gravity().dot(d.com[static_cast<std::size_t>(j)]);
  return u;
}

}  // namespace semsafe
