// C ABI: the simulator (semsafe::sim::CellSimulator behind semsafe_sim_t).
#include "semsafe.h"

#include <Eigen/Core>
#include <cmath>
#include <cstddef>
#include <vector>

#include "internal.hpp"
#include "semsafe/geometry.hpp"
#include "semsafe/sim.hpp"

using namespace semsafe::capi;

extern "C" {

// --- simulator -----------------------------------------------------------------------------------

void semsafe_sim_settings_default(semsafe_sim_settings_t* out) {
  if (out == nullptr) return;
  const semsafe::sim::SimSettings s;
  const semsafe::sim::ArmSettings a;
  *out = semsafe_sim_settings_t{};
  out->struct_size = sizeof(semsafe_sim_settings_t);
  out->control_period_s = s.control_period_s;
  out->max_substep_s = s.max_substep_s;
  out->integrator = s.integrator == semsafe::sim::Integrator::kRk4 ? SEMSAFE_INTEGRATOR_RK4 : SEMSAFE_INTEGRATOR_SEMI_IMPLICIT_EULER;
  out->hard_stops = s.hard_stops ? 1 : 0;
  out->actuation = SEMSAFE_ACTUATION_TORQUE;
  out->velocity_bandwidth_rad_s = a.velocity_bandwidth_rad_s;
}

semsafe_status_t semsafe_sim_create(const semsafe_cell_t* cell_, const semsafe_sim_settings_t* settings, semsafe_sim_t** out,
                                    char* err, size_t err_len) {
  auto* cell = H(cell_);
  if (out != nullptr) *out = nullptr;
  return guarded(err, err_len, nullptr, 0, [&] {
    if (cell == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "cell is NULL");
    if (out == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "out is NULL");
    semsafe_sim_settings_t d;
    semsafe_sim_settings_default(&d);
    const semsafe_sim_settings_t& in = settings != nullptr ? *settings : d;
    if (in.struct_size < kSimSettingsV1)
      fail(SEMSAFE_ERR_INVALID_ARGUMENT, "sim settings.struct_size " + num(in.struct_size) +
                                             " is smaller than the oldest layout (" + num(kSimSettingsV1) + ")");
    check_struct_tail(in, "sim settings");
    if (!std::isfinite(in.control_period_s) || !std::isfinite(in.max_substep_s) || !std::isfinite(in.velocity_bandwidth_rad_s))
      fail(SEMSAFE_ERR_NOT_FINITE, "sim settings: a period or bandwidth is not finite");
    if (in.control_period_s <= 0 || in.max_substep_s <= 0 || in.velocity_bandwidth_rad_s <= 0)
      fail(SEMSAFE_ERR_INVALID_ARGUMENT, "sim settings: periods and bandwidth must be > 0");
    if (in.integrator != SEMSAFE_INTEGRATOR_RK4 && in.integrator != SEMSAFE_INTEGRATOR_SEMI_IMPLICIT_EULER)
      fail(SEMSAFE_ERR_INVALID_ARGUMENT, "sim settings: unknown integrator " + num(in.integrator));
    if (in.actuation < SEMSAFE_ACTUATION_TORQUE || in.actuation > SEMSAFE_ACTUATION_POSITION)
      fail(SEMSAFE_ERR_INVALID_ARGUMENT, "sim settings: unknown actuation " + num(in.actuation));
    semsafe::sim::SimSettings s;
    s.control_period_s = in.control_period_s;
    s.max_substep_s = in.max_substep_s;
    s.integrator = in.integrator == SEMSAFE_INTEGRATOR_RK4 ? semsafe::sim::Integrator::kRk4
                                                           : semsafe::sim::Integrator::kSemiImplicitEuler;
    s.hard_stops = in.hard_stops != 0;
    semsafe::sim::ArmSettings a;
    a.mode = in.actuation == SEMSAFE_ACTUATION_TORQUE     ? semsafe::sim::ActuationMode::kTorque
             : in.actuation == SEMSAFE_ACTUATION_VELOCITY ? semsafe::sim::ActuationMode::kVelocity
                                                          : semsafe::sim::ActuationMode::kPosition;
    a.velocity_bandwidth_rad_s = in.velocity_bandwidth_rad_s;
    std::vector<semsafe::sim::ArmSettings> arms(cell->cell.robots.size(), a);
    *out = C(new SimHandle(semsafe::sim::CellSimulator(cell->cell, s, arms)));
  });
}

void semsafe_sim_destroy(semsafe_sim_t* sim) { delete H(sim); }

const char* semsafe_sim_last_error(const semsafe_sim_t* sim_) {
  auto* sim = H(sim_);
  return sim == nullptr ? "semsafe_sim_last_error: sim is NULL" : sim->last_error;
}

semsafe_status_t semsafe_sim_set_state(semsafe_sim_t* s_, const double* q, const double* qd, size_t n) {
  auto* s = H(s_);
  if (s == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  if (q == nullptr || qd == nullptr) return s->error(SEMSAFE_ERR_NULL_ARGUMENT, "semsafe_sim_set_state: q or qd is NULL");
  if (n != s->n()) return s->error(SEMSAFE_ERR_SIZE_MISMATCH, "semsafe_sim_set_state: n = %zu, the cell has %zu joints", n, s->n());
  for (size_t i = 0; i < n; ++i) {
    if (!std::isfinite(q[i]) || !std::isfinite(qd[i]))
      return s->error(SEMSAFE_ERR_NOT_FINITE, "semsafe_sim_set_state: q[%zu] or qd[%zu] is not finite", i, i);
    const double lo = s->layout().position_min()[static_cast<Eigen::Index>(i)], hi = s->layout().position_max()[static_cast<Eigen::Index>(i)];
    if (q[i] < lo || q[i] > hi)
      return s->error(SEMSAFE_ERR_INVALID_ARGUMENT, "semsafe_sim_set_state: q[%zu] = %g is outside [%g, %g]", i, q[i], lo, hi);
  }
  const semsafe::JointLayout& L = s->layout();
  const Eigen::Map<const Eigen::VectorXd> qm(q, L.dof()), qdm(qd, L.dof());
  for (int a = 0; a < L.arms(); ++a) {
    const auto st = s->sim.set_state(a, L.arm(qm, a), L.arm(qdm, a));
    if (st != semsafe::sim::Status::kOk)
      return s->error(SEMSAFE_ERR_INVALID_ARGUMENT, "semsafe_sim_set_state: arm %d: %s", a, semsafe::sim::status_string(st));
  }
  return s->ok();
}

semsafe_status_t semsafe_sim_get_state(const semsafe_sim_t* s_, double* q, double* qd, size_t n) {
  auto* s = H(s_);
  if (s == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  if (n != s->n()) return report(s->last_error, sizeof s->last_error, SEMSAFE_ERR_SIZE_MISMATCH, "semsafe_sim_get_state: n = %zu, the cell has %zu joints", n, s->n());
  const semsafe::JointLayout& L = s->layout();
  for (int a = 0; a < L.arms(); ++a) {
    if (q != nullptr) L.arm(Eigen::Map<Eigen::VectorXd>(q, L.dof()), a) = s->sim.q(a);
    if (qd != nullptr) L.arm(Eigen::Map<Eigen::VectorXd>(qd, L.dof()), a) = s->sim.qd(a);
  }
  return SEMSAFE_OK;
}

semsafe_status_t semsafe_sim_set_command(semsafe_sim_t* s_, const double* u, size_t n) {
  auto* s = H(s_);
  if (s == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  if (u == nullptr) return s->error(SEMSAFE_ERR_NULL_ARGUMENT, "semsafe_sim_set_command: command is NULL");
  if (n != s->n()) return s->error(SEMSAFE_ERR_SIZE_MISMATCH, "semsafe_sim_set_command: n = %zu, the cell has %zu joints", n, s->n());
  for (size_t i = 0; i < n; ++i)
    if (!std::isfinite(u[i])) return s->error(SEMSAFE_ERR_NOT_FINITE, "semsafe_sim_set_command: command[%zu] is not finite", i);
  const semsafe::JointLayout& L = s->layout();
  const Eigen::Map<const Eigen::VectorXd> um(u, L.dof());
  for (int arm = 0; arm < L.arms(); ++arm) {
    const auto ua = L.arm(um, arm);
    const auto a = static_cast<size_t>(arm);
    semsafe::sim::Status st = semsafe::sim::Status::kOk;
    switch (s->sim.arm_settings(arm).mode) {
      case semsafe::sim::ActuationMode::kTorque: st = s->sim.set_torque(arm, ua); break;
      case semsafe::sim::ActuationMode::kVelocity: st = s->sim.set_velocity_command(arm, ua); break;
      case semsafe::sim::ActuationMode::kPosition: st = s->sim.set_position_command(arm, ua); break;
    }
    if (st != semsafe::sim::Status::kOk)
      return s->error(SEMSAFE_ERR_INVALID_ARGUMENT, "semsafe_sim_set_command: arm %zu: %s", a, semsafe::sim::status_string(st));
  }
  return s->ok();
}

semsafe_status_t semsafe_sim_step(semsafe_sim_t* s_, double period_s) {
  auto* s = H(s_);
  if (s == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  if (!std::isfinite(period_s)) return s->error(SEMSAFE_ERR_NOT_FINITE, "semsafe_sim_step: period_s is not finite");
  if (period_s < 0.0) return s->error(SEMSAFE_ERR_INVALID_ARGUMENT, "semsafe_sim_step: period_s = %g must be >= 0", period_s);
  const auto st = period_s == 0.0 ? s->sim.step() : s->sim.step(period_s);
  if (st != semsafe::sim::Status::kOk)
    return s->error(st == semsafe::sim::Status::kNumericalFailure ? SEMSAFE_ERR_INTERNAL : SEMSAFE_ERR_INVALID_ARGUMENT,
                    "semsafe_sim_step: %s", semsafe::sim::status_string(st));
  return s->ok();
}

semsafe_status_t semsafe_sim_time(const semsafe_sim_t* s_, double* t) {
  auto* s = H(s_);
  if (s == nullptr || t == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  *t = s->sim.time();
  return SEMSAFE_OK;
}

semsafe_status_t semsafe_sim_tcp_pose(const semsafe_sim_t* s_, size_t arm, double* position, double* rotation) {
  auto* s = H(s_);
  if (s == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  if (arm >= static_cast<size_t>(s->layout().arms()))
    return report(s->last_error, sizeof s->last_error, SEMSAFE_ERR_INVALID_ARGUMENT, "semsafe_sim_tcp_pose: arm %zu, the cell has %d arms", arm, s->layout().arms());
  const semsafe::Iso3 T = s->sim.tcp_pose(static_cast<int>(arm));
  if (position != nullptr)
    for (int i = 0; i < 3; ++i) position[i] = T.translation()[i];
  if (rotation != nullptr)
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) rotation[3 * r + c] = T.linear()(r, c);
  return SEMSAFE_OK;
}

semsafe_status_t semsafe_sim_events(const semsafe_sim_t* s_, size_t arm, uint32_t* accumulated) {
  auto* s = H(s_);
  if (s == nullptr || accumulated == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  if (arm >= static_cast<size_t>(s->layout().arms()))
    return report(s->last_error, sizeof s->last_error, SEMSAFE_ERR_INVALID_ARGUMENT, "semsafe_sim_events: arm %zu, the cell has %d arms", arm, s->layout().arms());
  *accumulated = s->sim.events(static_cast<int>(arm)).accumulated;
  return SEMSAFE_OK;
}

}  // extern "C"
