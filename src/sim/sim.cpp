// Closed-loop cell simulator (include/semsafe/sim.hpp). Design notes are in README.md.
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "semsafe/error.hpp"
#include "semsafe/sim.hpp"

namespace semsafe::sim {

Model mismatched_model(const Model& m, const std::vector<double>& sc, double payload_kg, const std::string& payload_frame) {
  ModelDescription d = m.description();
  if (!sc.empty() && sc.size() != d.links.size())
    throw Error(ErrorCode::kSizeMismatch, "mismatched_model: " + std::to_string(sc.size()) + " link scales for " + std::to_string(d.links.size()) + " links");
  for (std::size_t j = 0; j < sc.size(); ++j) {
    if (!(sc[j] > 0.0) || !std::isfinite(sc[j])) throw Error(ErrorCode::kInvalidArgument, "mismatched_model: a link scale must be finite and > 0");
    d.links[j].inertia.mass *= sc[j];
    d.links[j].inertia.rotational *= sc[j];
  }
  if (!(payload_kg >= 0.0) || !std::isfinite(payload_kg)) throw Error(ErrorCode::kInvalidArgument, "mismatched_model: the payload must be finite and >= 0");
  if (payload_kg > 0.0) {
    const FrameSpec& f = m.frames()[static_cast<std::size_t>(m.require_frame(payload_frame))];
    Inertia point;
    point.mass = payload_kg;
    point.com = f.placement.translation();
    Inertia& link = d.links[static_cast<std::size_t>(f.link)].inertia;
    link = link.combined(point);
  }
  return Model(std::move(d));
}

namespace {

bool finite_positive(double x) noexcept { return std::isfinite(x) && x > 0.0; }

// Every set-up check of an ArmSettings; throws naming the arm and the field.
void validate_arm_settings(const ArmSettings& s, int dof, std::size_t arm) {
  const std::string where = "sim: arm " + std::to_string(arm) + ": ";
  if (s.viscous_friction.size() != 0 && s.viscous_friction.size() != dof)
    throw Error(ErrorCode::kSizeMismatch, where + "viscous_friction has size " +
                                              std::to_string(s.viscous_friction.size()) + ", expected 0 or " +
                                              std::to_string(dof));
  if (!s.viscous_friction.allFinite())
    throw Error(ErrorCode::kNotFinite, where + "viscous_friction is not finite");
  if (s.viscous_friction.size() != 0 && s.viscous_friction.minCoeff() < 0.0)
    throw Error(ErrorCode::kInvalidArgument, where + "viscous_friction must be >= 0");
  if (!finite_positive(s.velocity_bandwidth_rad_s))
    throw Error(ErrorCode::kInvalidArgument, where + "velocity_bandwidth_rad_s must be finite and > 0");
  if (!finite_positive(s.position_bandwidth_rad_s))
    throw Error(ErrorCode::kInvalidArgument, where + "position_bandwidth_rad_s must be finite and > 0");
  if (!finite_positive(s.position_damping_ratio))
    throw Error(ErrorCode::kInvalidArgument, where + "position_damping_ratio must be finite and > 0");
}

std::vector<Model> cell_models(const Cell& cell) {
  std::vector<Model> models;
  models.reserve(cell.robots.size());
  for (const CellRobot& r : cell.robots) models.push_back(r.model);
  return models;
}

}  // namespace

const char* status_string(Status status) noexcept {
  switch (status) {
    case Status::kOk: return "ok";
    case Status::kInvalidArm: return "invalid arm index";
    case Status::kSizeMismatch: return "size mismatch";
    case Status::kNotFinite: return "non-finite input";
    case Status::kOutOfRange: return "value out of range";
    case Status::kInvalidArgument: return "invalid argument";
    case Status::kNumericalFailure: return "numerical failure (step undone)";
    case Status::kWrongMode: return "command does not match the actuation mode";
  }
  return "unknown status";
}

CellSimulator::Arm::Arm(const Model& m) : model(m), dyn(model), ctl(model), obs(model) {
  const int n = model.dof();
  qmin = model.position_min();
  qmax = model.position_max();
  vmax = model.velocity_max();
  amax = model.acceleration_max();
  tmax = model.torque_max();
  q = Eigen::VectorXd::Zero(n).cwiseMax(qmin).cwiseMin(qmax);
  qd = Eigen::VectorXd::Zero(n);
  tau_cmd = Eigen::VectorXd::Zero(n);
  qd_cmd = Eigen::VectorXd::Zero(n);
  q_cmd = q;
  qd_ff = Eigen::VectorXd::Zero(n);
  tau_act = Eigen::VectorXd::Zero(n);
  tau_net = Eigen::VectorXd::Zero(n);
  q0 = q;
  qd0 = qd;
  for (auto& k : kq) k = Eigen::VectorXd::Zero(n);
  for (auto& k : kv) k = Eigen::VectorXd::Zero(n);
  qs = Eigen::VectorXd::Zero(n);
  vs = Eigen::VectorXd::Zero(n);
  ext = Eigen::VectorXd::Zero(n);
  qdd_des = Eigen::VectorXd::Zero(n);
  Jw = Matrix6Xd::Zero(6, n);
  cfg.viscous_friction = Eigen::VectorXd::Zero(n);
  tcp_frame = model.frame_id("tcp");
  if (tcp_frame < 0) tcp_frame = model.frame_id("flange");
  if (tcp_frame < 0 && !model.frames().empty()) tcp_frame = static_cast<int>(model.frames().size()) - 1;
}

CellSimulator::CellSimulator(const Cell& cell, const SimSettings& settings, const std::vector<ArmSettings>& arm_settings)
    : CellSimulator(cell_models(cell), settings, arm_settings) {}

CellSimulator::CellSimulator(const std::vector<Model>& models, const SimSettings& settings,
                             const std::vector<ArmSettings>& arm_settings)
    : settings_(settings) {
  validate_settings();
  if (models.empty()) throw Error(ErrorCode::kInvalidArgument, "sim: a simulator needs at least one arm");
  if (arm_settings.size() > models.size())
    throw Error(ErrorCode::kSizeMismatch, "sim: " + std::to_string(arm_settings.size()) + " arm settings for " +
                                              std::to_string(models.size()) + " arms");
  arms_.reserve(models.size());
  for (std::size_t i = 0; i < models.size(); ++i) {
    arms_.emplace_back(models[i]);
    Arm& a = arms_.back();
    if (i < arm_settings.size()) {
      validate_arm_settings(arm_settings[i], a.model.dof(), i);
      const Eigen::VectorXd b = a.cfg.viscous_friction;
      a.cfg = arm_settings[i];
      if (a.cfg.viscous_friction.size() == 0) a.cfg.viscous_friction = b;  // keep the zero vector of size dof
    }
    a.has_friction = a.cfg.viscous_friction.size() != 0 && a.cfg.viscous_friction.maxCoeff() > 0.0;
    update_observables(a);
    a.ev = ArmEvents{};
    a.pending = 0;
  }
  std::vector<const Model*> ms;
  for (const Arm& a : arms_) ms.push_back(&a.model);
  layout_ = JointLayout(ms);
}

void CellSimulator::validate_settings() const {
  if (!finite_positive(settings_.control_period_s))
    throw Error(ErrorCode::kInvalidArgument, "sim: control_period_s must be finite and > 0");
  if (!finite_positive(settings_.max_substep_s) || settings_.max_substep_s > 1e-3)
    throw Error(ErrorCode::kInvalidArgument, "sim: max_substep_s must be in (0, 1e-3] (integration at >= 1 kHz)");
}

Status CellSimulator::check_arm(int arm) const noexcept {
  return arm >= 0 && arm < arm_count() ? Status::kOk : Status::kInvalidArm;
}

void CellSimulator::raise(Arm& a, std::uint32_t flags) noexcept {
  a.pending |= flags;
  a.ev.accumulated |= flags;
}

// --- state and configuration ---------------------------------------------------------------------

Status CellSimulator::set_state(const Eigen::Ref<const Eigen::VectorXd>& q, const Eigen::Ref<const Eigen::VectorXd>& qd) noexcept {
  if (q.size() != layout_.dof() || qd.size() != layout_.dof()) return Status::kSizeMismatch;
  if (!q.allFinite() || !qd.allFinite()) return Status::kNotFinite;
  for (int j = 0; j < layout_.dof(); ++j)
    if (q[j] < layout_.position_min()[j] || q[j] > layout_.position_max()[j]) return Status::kOutOfRange;
  for (int a = 0; a < arm_count(); ++a)
    if (const Status st = set_state(a, layout_.arm(q, a), layout_.arm(qd, a)); st != Status::kOk) return st;
  return Status::kOk;
}

void CellSimulator::get_state(Eigen::Ref<Eigen::VectorXd> q, Eigen::Ref<Eigen::VectorXd> qd) const noexcept {
  for (int a = 0; a < arm_count(); ++a) {
    if (q.size() == layout_.dof()) layout_.arm(q, a) = arms_[static_cast<std::size_t>(a)].q;
    if (qd.size() == layout_.dof()) layout_.arm(qd, a) = arms_[static_cast<std::size_t>(a)].qd;
  }
}

Status CellSimulator::set_command(const Eigen::Ref<const Eigen::VectorXd>& u) noexcept {
  if (u.size() != layout_.dof()) return Status::kSizeMismatch;
  Status first = Status::kOk;
  for (int a = 0; a < arm_count(); ++a) {
    const auto ua = layout_.arm(u, a);
    Status st = Status::kOk;
    switch (arms_[static_cast<std::size_t>(a)].cfg.mode) {
      case ActuationMode::kTorque: st = set_torque(a, ua); break;
      case ActuationMode::kVelocity: st = set_velocity_command(a, ua); break;
      case ActuationMode::kPosition: st = set_position_command(a, ua); break;
    }
    if (first == Status::kOk) first = st;
  }
  return first;
}

Status CellSimulator::set_state(int arm, const Eigen::Ref<const Eigen::VectorXd>& q,
                                const Eigen::Ref<const Eigen::VectorXd>& qd) noexcept {
  if (check_arm(arm) != Status::kOk) return Status::kInvalidArm;
  Arm& a = arms_[static_cast<std::size_t>(arm)];
  const int n = a.model.dof();
  if (q.size() != n || qd.size() != n) return Status::kSizeMismatch;
  if (!q.allFinite() || !qd.allFinite()) return Status::kNotFinite;
  for (int j = 0; j < n; ++j)
    if (q[j] < a.qmin[j] || q[j] > a.qmax[j]) return Status::kOutOfRange;
  a.q = q;
  a.qd = qd;
  a.q_cmd = q;
  a.qd_ff.setZero();
  a.qd_cmd.setZero();
  a.work = 0.0;
  update_observables(a);
  return Status::kOk;
}

Status CellSimulator::set_time(double t) noexcept {
  if (!std::isfinite(t)) return Status::kNotFinite;
  time_ = t;
  return Status::kOk;
}

Status CellSimulator::set_mode(int arm, ActuationMode mode) noexcept {
  if (check_arm(arm) != Status::kOk) return Status::kInvalidArm;
  Arm& a = arms_[static_cast<std::size_t>(arm)];
  a.cfg.mode = mode;
  a.tau_cmd.setZero();
  a.qd_cmd.setZero();
  a.q_cmd = a.q;
  a.qd_ff.setZero();
  return Status::kOk;
}

Status CellSimulator::set_viscous_friction(int arm, const Eigen::Ref<const Eigen::VectorXd>& b) noexcept {
  if (check_arm(arm) != Status::kOk) return Status::kInvalidArm;
  Arm& a = arms_[static_cast<std::size_t>(arm)];
  if (b.size() != a.model.dof()) return Status::kSizeMismatch;
  if (!b.allFinite()) return Status::kNotFinite;
  if (b.size() > 0 && b.minCoeff() < 0.0) return Status::kInvalidArgument;
  a.cfg.viscous_friction = b;
  a.has_friction = b.size() > 0 && b.maxCoeff() > 0.0;
  return Status::kOk;
}

Status CellSimulator::set_velocity_bandwidth(int arm, double omega_rad_s) noexcept {
  if (check_arm(arm) != Status::kOk) return Status::kInvalidArm;
  if (!std::isfinite(omega_rad_s)) return Status::kNotFinite;
  if (omega_rad_s <= 0.0) return Status::kInvalidArgument;
  arms_[static_cast<std::size_t>(arm)].cfg.velocity_bandwidth_rad_s = omega_rad_s;
  return Status::kOk;
}

Status CellSimulator::set_position_gains(int arm, double omega_rad_s, double damping_ratio) noexcept {
  if (check_arm(arm) != Status::kOk) return Status::kInvalidArm;
  if (!std::isfinite(omega_rad_s) || !std::isfinite(damping_ratio)) return Status::kNotFinite;
  if (omega_rad_s <= 0.0 || damping_ratio <= 0.0) return Status::kInvalidArgument;
  ArmSettings& c = arms_[static_cast<std::size_t>(arm)].cfg;
  c.position_bandwidth_rad_s = omega_rad_s;
  c.position_damping_ratio = damping_ratio;
  return Status::kOk;
}

Status CellSimulator::set_external_wrench(int arm, int frame_id, const Vector6d& wrench) noexcept {
  if (check_arm(arm) != Status::kOk) return Status::kInvalidArm;
  Arm& a = arms_[static_cast<std::size_t>(arm)];
  if (frame_id < 0 || frame_id >= static_cast<int>(a.model.frames().size())) return Status::kOutOfRange;
  if (!wrench.allFinite()) return Status::kNotFinite;
  a.wrench_frame = frame_id;
  a.wrench = wrench;
  a.has_wrench = a.model.frames()[static_cast<std::size_t>(frame_id)].link >= 0;  // base frames do not move the arm
  return Status::kOk;
}

Status CellSimulator::clear_external_wrench(int arm) noexcept {
  if (check_arm(arm) != Status::kOk) return Status::kInvalidArm;
  Arm& a = arms_[static_cast<std::size_t>(arm)];
  a.has_wrench = false;
  a.wrench_frame = -1;
  a.wrench.setZero();
  return Status::kOk;
}

// --- commands ------------------------------------------------------------------------------------

namespace {

// The shared checks of every command; kOk or the reason to reject it.
Status check_command(const Eigen::Ref<const Eigen::VectorXd>& v, int dof) noexcept {
  if (v.size() != dof) return Status::kSizeMismatch;
  if (!v.allFinite()) return Status::kNotFinite;
  return Status::kOk;
}

// x ← clamp(x, lo, hi) elementwise; returns how many entries moved.
int clamp_into(Eigen::VectorXd& x, const Eigen::VectorXd& lo, const Eigen::VectorXd& hi) noexcept {
  int moved = 0;
  for (Eigen::Index j = 0; j < x.size(); ++j) {
    if (x[j] > hi[j]) {
      x[j] = hi[j];
      ++moved;
    } else if (x[j] < lo[j]) {
      x[j] = lo[j];
      ++moved;
    }
  }
  return moved;
}

// x ← clamp(x, −bound, bound) elementwise; returns how many entries moved.
int clamp_symmetric(Eigen::VectorXd& x, const Eigen::VectorXd& bound) noexcept {
  int moved = 0;
  for (Eigen::Index j = 0; j < x.size(); ++j) {
    if (x[j] > bound[j]) {
      x[j] = bound[j];
      ++moved;
    } else if (x[j] < -bound[j]) {
      x[j] = -bound[j];
      ++moved;
    }
  }
  return moved;
}

}  // namespace

Status CellSimulator::set_torque(int arm, const Eigen::Ref<const Eigen::VectorXd>& tau) noexcept {
  if (check_arm(arm) != Status::kOk) return Status::kInvalidArm;
  Arm& a = arms_[static_cast<std::size_t>(arm)];
  Status s = a.cfg.mode != ActuationMode::kTorque ? Status::kWrongMode : check_command(tau, a.model.dof());
  if (s != Status::kOk) {
    raise(a, kCommandRejected);
    ++a.ev.rejected_commands;
    return s;
  }
  a.tau_cmd = tau;
  if (const int moved = clamp_symmetric(a.tau_cmd, a.tmax); moved > 0) {
    raise(a, kTorqueClamped);
    a.ev.torque_clamps += static_cast<std::uint64_t>(moved);
  }
  return Status::kOk;
}

Status CellSimulator::set_velocity_command(int arm, const Eigen::Ref<const Eigen::VectorXd>& qd_cmd) noexcept {
  if (check_arm(arm) != Status::kOk) return Status::kInvalidArm;
  Arm& a = arms_[static_cast<std::size_t>(arm)];
  Status s = a.cfg.mode != ActuationMode::kVelocity ? Status::kWrongMode : check_command(qd_cmd, a.model.dof());
  if (s != Status::kOk) {
    raise(a, kCommandRejected);
    ++a.ev.rejected_commands;
    return s;
  }
  a.qd_cmd = qd_cmd;
  if (clamp_symmetric(a.qd_cmd, a.vmax) > 0) raise(a, kVelocityCommandClamped);
  return Status::kOk;
}

Status CellSimulator::set_position_command(int arm, const Eigen::Ref<const Eigen::VectorXd>& q_cmd) noexcept {
  if (check_arm(arm) != Status::kOk) return Status::kInvalidArm;
  Arm& a = arms_[static_cast<std::size_t>(arm)];
  Status s = a.cfg.mode != ActuationMode::kPosition ? Status::kWrongMode : check_command(q_cmd, a.model.dof());
  if (s != Status::kOk) {
    raise(a, kCommandRejected);
    ++a.ev.rejected_commands;
    return s;
  }
  a.q_cmd = q_cmd;
  a.qd_ff.setZero();
  if (clamp_into(a.q_cmd, a.qmin, a.qmax) > 0) raise(a, kPositionCommandClamped);
  return Status::kOk;
}

Status CellSimulator::set_position_command(int arm, const Eigen::Ref<const Eigen::VectorXd>& q_cmd,
                                           const Eigen::Ref<const Eigen::VectorXd>& qd_ff) noexcept {
  if (check_arm(arm) != Status::kOk) return Status::kInvalidArm;
  Arm& a = arms_[static_cast<std::size_t>(arm)];
  Status s = a.cfg.mode != ActuationMode::kPosition ? Status::kWrongMode : check_command(q_cmd, a.model.dof());
  if (s == Status::kOk) s = check_command(qd_ff, a.model.dof());
  if (s != Status::kOk) {
    raise(a, kCommandRejected);
    ++a.ev.rejected_commands;
    return s;
  }
  a.q_cmd = q_cmd;
  a.qd_ff = qd_ff;
  if (clamp_into(a.q_cmd, a.qmin, a.qmax) > 0) raise(a, kPositionCommandClamped);
  if (clamp_symmetric(a.qd_ff, a.vmax) > 0) raise(a, kVelocityCommandClamped);
  return Status::kOk;
}

// --- dynamics ------------------------------------------------------------------------------------

// The actuator torque at state (q, q̇): the held command in torque mode; in velocity and position
// mode the inner computed-torque loop evaluated at (q, q̇). The inner loop is modelled as a
// continuous-time controller (evaluated at every integrator stage, like the joint servo loops of
// a UR, which run far faster than the 500 Hz command stream), so that without saturation the closed
// loop is exactly the documented linear system and the acceleration clamp holds exactly.
// `record` counts the torque clamps (once per substep, at its first stage); flags are always raised.
void CellSimulator::actuation(Arm& a, const Eigen::VectorXd& q, const Eigen::VectorXd& qd, bool record) noexcept {
  if (a.cfg.mode == ActuationMode::kTorque) {
    a.tau_act = a.tau_cmd;  // clamped when it was set
    return;
  }
  Data& c = a.ctl;
  Eigen::VectorXd& qdd_des = a.qdd_des;
  if (a.cfg.mode == ActuationMode::kVelocity) {
    qdd_des = a.cfg.velocity_bandwidth_rad_s * (a.qd_cmd - qd);
  } else {
    const double w = a.cfg.position_bandwidth_rad_s;
    qdd_des = (w * w) * (a.q_cmd - q) + (2.0 * a.cfg.position_damping_ratio * w) * (a.qd_ff - qd);
  }
  if (clamp_symmetric(qdd_des, a.amax) > 0) raise(a, kAccelerationLimited);
  crba(a.model, c, q);
  nonlinear_effects(a.model, c, q, qd);
  a.tau_act.noalias() = c.M * qdd_des;
  a.tau_act += c.nle;
  if (a.has_friction) a.tau_act += a.cfg.viscous_friction.cwiseProduct(qd);  // the loop knows its friction
  if (const int moved = clamp_symmetric(a.tau_act, a.tmax); moved > 0) {
    raise(a, kTorqueClamped);
    if (record) a.ev.torque_clamps += static_cast<std::uint64_t>(moved);
  }
}

const Eigen::VectorXd& CellSimulator::accel(Arm& a, const Eigen::VectorXd& q, const Eigen::VectorXd& qd,
                                            double* power, bool first_stage) noexcept {
  Data& d = a.dyn;
  actuation(a, q, qd, first_stage);
  a.tau_net = a.tau_act;
  if (a.has_friction) a.tau_net -= a.cfg.viscous_friction.cwiseProduct(qd);
  if (a.has_wrench) {
    // The wrench acts at the frame origin; its generalised force is Jᵀ w (frame Jacobian at q).
    forward_kinematics(a.model, d, q);
    const FrameSpec& fr = a.model.frames()[static_cast<std::size_t>(a.wrench_frame)];
    point_jacobian(a.model, d, fr.link, d.frame[static_cast<std::size_t>(a.wrench_frame)].translation(), a.Jw);
    a.ext.noalias() = a.Jw.transpose() * a.wrench;
    a.tau_net += a.ext;
  }
  *power = a.tau_net.dot(qd);
  return forward_dynamics(a.model, d, q, qd, a.tau_net);
}

bool CellSimulator::substep(Arm& a, double h) noexcept {
  if (settings_.integrator == Integrator::kSemiImplicitEuler) {
    double p = 0.0;
    const Eigen::VectorXd& qdd = accel(a, a.q, a.qd, &p, true);
    a.qd += h * qdd;
    a.q += h * a.qd;
    a.work += h * p;
  } else {
    // Classical RK4 on x = (q, q̇), ẋ = (q̇, q̈(q, q̇)); the work W is integrated as a third state
    // with Ẇ = τ_net · q̇ so that energy bookkeeping carries the integrator's own accuracy.
    a.kq[0] = a.qd;
    a.kv[0] = accel(a, a.q, a.qd, &a.kw[0], true);
    a.qs = a.q + (0.5 * h) * a.kq[0];
    a.vs = a.qd + (0.5 * h) * a.kv[0];
    a.kq[1] = a.vs;
    a.kv[1] = accel(a, a.qs, a.vs, &a.kw[1], false);
    a.qs = a.q + (0.5 * h) * a.kq[1];
    a.vs = a.qd + (0.5 * h) * a.kv[1];
    a.kq[2] = a.vs;
    a.kv[2] = accel(a, a.qs, a.vs, &a.kw[2], false);
    a.qs = a.q + h * a.kq[2];
    a.vs = a.qd + h * a.kv[2];
    a.kq[3] = a.vs;
    a.kv[3] = accel(a, a.qs, a.vs, &a.kw[3], false);
    const double h6 = h / 6.0;
    a.q += h6 * (a.kq[0] + 2.0 * a.kq[1] + 2.0 * a.kq[2] + a.kq[3]);
    a.qd += h6 * (a.kv[0] + 2.0 * a.kv[1] + 2.0 * a.kv[2] + a.kv[3]);
    a.work += h6 * (a.kw[0] + 2.0 * a.kw[1] + 2.0 * a.kw[2] + a.kw[3]);
  }
  if (!a.q.allFinite() || !a.qd.allFinite() || !std::isfinite(a.work)) return false;
  hard_stops(a);
  return true;
}

void CellSimulator::hard_stops(Arm& a) noexcept {
  const int n = a.model.dof();
  for (int j = 0; j < n; ++j) {
    if (settings_.hard_stops) {
      double pen = 0.0;
      if (a.q[j] > a.qmax[j]) {
        pen = a.q[j] - a.qmax[j];
        a.q[j] = a.qmax[j];
        if (a.qd[j] > 0.0) a.qd[j] = 0.0;  // perfectly inelastic stop: only the velocity into the stop
      } else if (a.q[j] < a.qmin[j]) {
        pen = a.qmin[j] - a.q[j];
        a.q[j] = a.qmin[j];
        if (a.qd[j] < 0.0) a.qd[j] = 0.0;
      }
      if (pen > 0.0) {
        raise(a, kPositionLimitHit);
        ++a.ev.position_limit_hits;
        a.ev.max_limit_penetration = std::max(a.ev.max_limit_penetration, pen);
      }
    }
    const double ratio = std::abs(a.qd[j]) / a.vmax[j];
    a.ev.max_velocity_ratio = std::max(a.ev.max_velocity_ratio, ratio);
    if (ratio > 1.0 + 1e-12) raise(a, kVelocityLimitExceeded);
  }
}

void CellSimulator::update_observables(Arm& a) noexcept {
  Data& o = a.obs;
  actuation(a, a.q, a.qd, false);  // the actuator torque at the current state
  a.tau_net = a.tau_act;
  if (a.has_friction) a.tau_net -= a.cfg.viscous_friction.cwiseProduct(a.qd);
  forward_kinematics(a.model, o, a.q);
  if (a.has_wrench) {
    const FrameSpec& fr = a.model.frames()[static_cast<std::size_t>(a.wrench_frame)];
    point_jacobian(a.model, o, fr.link, o.frame[static_cast<std::size_t>(a.wrench_frame)].translation(), a.Jw);
    a.ext.noalias() = a.Jw.transpose() * a.wrench;
    a.tau_net += a.ext;
  }
  forward_dynamics(a.model, o, a.q, a.qd, a.tau_net);  // M, c + g, q̈ at the current state
  a.kinetic = semsafe::kinetic_energy(o, a.qd);
  a.potential = semsafe::potential_energy(a.model, o);
}

// --- stepping ------------------------------------------------------------------------------------

double CellSimulator::substep_for(double period_s) const noexcept {
  if (!finite_positive(period_s)) return 0.0;
  // The 1e-9 slack keeps an exact multiple (2 ms / 0.25 ms) from rounding up to one more substep.
  const double n = std::max(1.0, std::ceil(period_s / settings_.max_substep_s - 1e-9));
  return period_s / n;
}

Status CellSimulator::step(double period_s) noexcept {
  if (!std::isfinite(period_s)) return Status::kNotFinite;
  if (period_s <= 0.0) return Status::kInvalidArgument;
  const double h = substep_for(period_s);
  const auto n = static_cast<std::uint64_t>(std::llround(period_s / h));
  Status result = Status::kOk;
  for (Arm& a : arms_) {
    a.q0 = a.q;
    a.qd0 = a.qd;
    const double work0 = a.work;
    bool ok = true;
    // Arms are dynamically independent (no contacts), so each is integrated over the whole period
    // in turn; the order does not change the result.
    for (std::uint64_t k = 0; k < n && ok; ++k) ok = substep(a, h);
    if (!ok) {
      a.q = a.q0;
      a.qd = a.qd0;
      a.work = work0;
      raise(a, kNumericalFailure);
      result = Status::kNumericalFailure;
    }
    update_observables(a);
    a.ev.last_step = a.pending;
    a.pending = 0;
  }
  time_ += period_s;
  substeps_ += n;
  return result;
}

// --- observables ---------------------------------------------------------------------------------

Iso3 CellSimulator::tcp_pose(int arm) const noexcept {
  const Arm& a = arms_[static_cast<std::size_t>(arm)];
  if (a.tcp_frame >= 0) return a.obs.frame[static_cast<std::size_t>(a.tcp_frame)];
  Iso3 T = Iso3::Identity();
  const auto last = static_cast<std::size_t>(a.model.dof() - 1);
  T.linear() = a.obs.R[last];
  T.translation() = a.obs.p[last];
  return T;
}

double CellSimulator::total_energy() const noexcept {
  double e = 0.0;
  for (const Arm& a : arms_) e += a.kinetic + a.potential;
  return e;
}

void CellSimulator::clear_events() noexcept {
  for (Arm& a : arms_) {
    a.ev = ArmEvents{};
    a.pending = 0;
  }
}

}  // namespace semsafe::sim
