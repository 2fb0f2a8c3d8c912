// The step-input validator: one place for the sizes, finiteness and range checks of a step.
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>

#include "semsafe/error.hpp"

#include "semsafe/filter.hpp"

namespace semsafe {

const char* input_field_name(InputField f) noexcept {
  switch (f) {
    case InputField::kNone: return "";
    case InputField::kQ: return "q";
    case InputField::kQd: return "qd";
    case InputField::kCommand: return "command";
    case InputField::kPosture: return "nominal.posture";
    case InputField::kJointCommand: return "nominal.joint_command";
    case InputField::kTargets: return "nominal.targets";
    case InputField::kTargetPose: return "nominal.targets.position";
    case InputField::kTargetVelocity: return "nominal.targets.velocity";
    case InputField::kTargetRotation: return "nominal.targets.rotation";
  }
  return "?";
}

namespace {

InputCheck problem(InputField f, InputProblem p, int index, double value = 0.0, double lo = 0.0, double hi = 0.0) noexcept {
  return InputCheck{StepStatus::kInvalidInput, f, p, index, value, lo, hi};
}

InputCheck size_problem(InputField f, Eigen::Index given, int expected) noexcept {
  return problem(f, InputProblem::kSize, -1, static_cast<double>(given), static_cast<double>(expected), static_cast<double>(expected));
}

bool is_rotation(const Mat3& R) noexcept {
  return (R.transpose() * R - Mat3::Identity()).cwiseAbs().maxCoeff() <= InputCheck::kRotationTolerance &&
         std::abs(R.determinant() - 1.0) <= InputCheck::kRotationTolerance;
}

InputCheck check_targets(const JointLayout& layout, const Nominal& nom) noexcept {
  if (static_cast<int>(nom.targets.size()) > layout.arms())
    return problem(InputField::kTargets, InputProblem::kSize, -1, static_cast<double>(nom.targets.size()), 0.0, layout.arms());
  for (std::size_t a = 0; a < nom.targets.size(); ++a) {
    const TaskTarget& t = nom.targets[a];
    if (!t.active) continue;
    const int i = static_cast<int>(a);
    if (!t.position.allFinite()) return problem(InputField::kTargetPose, InputProblem::kNotFinite, i);
    if (!t.linear_velocity.allFinite() || !t.angular_velocity.allFinite()) return problem(InputField::kTargetVelocity, InputProblem::kNotFinite, i);
    if (!t.rotation.allFinite()) return problem(InputField::kTargetRotation, InputProblem::kNotFinite, i);
    if (!is_rotation(t.rotation)) return problem(InputField::kTargetRotation, InputProblem::kNotRotation, i);
  }
  return InputCheck{};
}

}  // namespace

InputCheck validate_step_input(const JointLayout& layout, const Eigen::Ref<const Eigen::VectorXd>& q,
                               const Eigen::Ref<const Eigen::VectorXd>& qd, const Nominal& nom, Eigen::Index command_size) noexcept {
  const int n = layout.dof();
  if (q.size() != n) return size_problem(InputField::kQ, q.size(), n);
  if (qd.size() != n) return size_problem(InputField::kQd, qd.size(), n);
  if (command_size != n) return size_problem(InputField::kCommand, command_size, n);
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(q[i])) return problem(InputField::kQ, InputProblem::kNotFinite, i, q[i]);
    if (!std::isfinite(qd[i])) return problem(InputField::kQd, InputProblem::kNotFinite, i, qd[i]);
    if (!layout.position_in_range(i, q[i]))
      return problem(InputField::kQ, InputProblem::kOutOfRange, i, q[i], layout.position_min()[i], layout.position_max()[i]);
    // a joint moving at more than twice its velocity limit is no physical state: a sensor fault
    const double qd_bound = InputCheck::kImpossibleVelocityFactor * layout.velocity_max()[i];
    if (std::abs(qd[i]) > qd_bound) return problem(InputField::kQd, InputProblem::kOutOfRange, i, qd[i], -qd_bound, qd_bound);
  }
  if (nom.posture.size() != 0) {
    if (nom.posture.size() != n) return size_problem(InputField::kPosture, nom.posture.size(), n);
    for (int i = 0; i < n; ++i)
      if (!std::isfinite(nom.posture[i])) return problem(InputField::kPosture, InputProblem::kNotFinite, i, nom.posture[i]);
  }
  if (nom.source == Nominal::Source::kJointCommand) {
    if (nom.joint_command.size() != n) return size_problem(InputField::kJointCommand, nom.joint_command.size(), n);
    for (int i = 0; i < n; ++i)
      if (!std::isfinite(nom.joint_command[i])) return problem(InputField::kJointCommand, InputProblem::kNotFinite, i, nom.joint_command[i]);
    return InputCheck{};
  }
  return check_targets(layout, nom);
}

namespace {

std::string fmt(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.9g", v);
  return b;
}

}  // namespace

void validate_settings(const FilterSettings& s) {
  constexpr double inf = std::numeric_limits<double>::infinity();
  struct Real {
    const char* name;
    double value, lo, hi;
    bool lo_open;  // (lo, hi] instead of [lo, hi]
  };
  const Real reals[] = {
      {"period_s", s.period_s, 0.0, 0.1, true},
      {"margin_self_m", s.margin_self_m, 0.0, 1.0, false},
      {"margin_env_m", s.margin_env_m, 0.0, 1.0, false},
      {"soft_rho", s.soft_rho, 1e-3, 1e12, false},
      {"soft_activation", s.soft_activation, 0.0, 10.0, false},
      {"w_translation", s.w_translation, 0.0, 1e6, false},
      {"w_rotation", s.w_rotation, 0.0, 1e6, false},
      {"w_joint", s.w_joint, 0.0, 1e6, false},
      {"regularization", s.regularization, 0.0, 1.0, false},
      {"kp_task", s.kp_task, 0.0, 1e5, false},
      {"kd_task", s.kd_task, 0.0, 1e5, false},
      {"kp_vel_task", s.kp_vel_task, 0.0, 1e3, false},
      {"kp_joint", s.kp_joint, 0.0, 1e5, false},
      {"kd_joint", s.kd_joint, 0.0, 1e5, false},
      {"max_task_speed", s.max_task_speed, 0.0, 10.0, true},
      {"velocity_tracking_time_s", s.velocity_tracking_time_s, 0.0, 1.0, false},
      {"exact_drift_distance_m", s.exact_drift_distance_m, 0.0, inf, false},
      {"far_field_distance_m", s.far_field_distance_m, 0.0, 10.0, false},
      {"task_force_max_N", s.task_force_max_N, 0.0, inf, true},
      {"manipulability_min", s.manipulability_min, 0.0, 1.0, false},
      {"speed_blend_per_m", s.speed_blend_per_m, 0.0, 1e3, false},
      {"semantic_robustness_m", s.semantic_robustness_m, 0.0, 0.1, false},
      {"geometric_robustness_m", s.geometric_robustness_m, 0.0, 0.1, false},
      {"semantic_speed_robustness", s.semantic_speed_robustness, 0.0, 0.5, false},
      {"semantic_tilt_robustness_rad", s.semantic_tilt_robustness_rad, 0.0, 0.5, false},
      {"recovery_gain", s.recovery_gain, 1.0, 100.0, false},
      {"brake_damping", s.brake_damping, 0.0, 1e3, false},
      {"step_budget_s", s.step_budget_s, 0.0, 1.0, false},
      {"model_mass_error", s.model_mass_error, 0.0, 0.5, false},
      {"model_payload_kg", s.model_payload_kg, 0.0, 100.0, false},
      {"model_viscous_friction", s.model_viscous_friction, 0.0, 100.0, false},
      {"model_observer_time_s", s.model_observer_time_s, 0.0, 1.0, false},
      {"model_observer_residual", s.model_observer_residual, 0.0, 1.0, false},
  };
  auto check = [](const std::string& name, double v, double lo, double hi, bool lo_open) {
    if (std::isnan(v) || (std::isinf(v) && v != hi)) throw Error(ErrorCode::kNotFinite, "settings." + name + " is not finite");
    if ((lo_open ? !(v > lo) : !(v >= lo)) || !(v <= hi))
      throw Error(ErrorCode::kInvalidArgument, "settings." + name + " = " + fmt(v) + " is outside its range " + (lo_open ? "(" : "[") + fmt(lo) +
                                                   ", " + fmt(hi) + "]");
  };
  for (const Real& r : reals) check(r.name, r.value, r.lo, r.hi, r.lo_open);
  for (std::size_t c = 0; c < s.class_k.size(); ++c) {
    const std::string k = "class_k[" + std::to_string(c) + "].";
    check(k + "gamma", s.class_k[c].gamma, 0.0, 1e4, false);
    check(k + "gamma1", s.class_k[c].gamma1, 0.0, 1e4, false);
    check(k + "gamma2", s.class_k[c].gamma2, 0.0, 1e4, false);
  }
  struct Int {
    const char* name;
    int value, lo, hi;
  };
  const Int ints[] = {{"max_rows", s.max_rows, 1, 100000},
                      {"max_semantic_rows", s.max_semantic_rows, 0, 100000},
                      // 0: every QP that needs an iteration fails (exercises the braking fallback; the C ABI wants ≥ 1)
                      {"qp_max_iterations", s.qp_max_iterations, 0, 1000000},
                      {"within_arm_min_separation", s.within_arm_min_separation, 1, 16},
                      {"protective_stop_after", s.protective_stop_after, 0, 1000000},
                      {"qp_work_budget", s.qp_work_budget, 1, 10000000}};
  for (const Int& i : ints)
    if (i.value < i.lo || i.value > i.hi)
      throw Error(ErrorCode::kInvalidArgument, std::string("settings.") + i.name + " = " + std::to_string(i.value) + " is outside its range [" +
                                                   std::to_string(i.lo) + ", " + std::to_string(i.hi) + "]");
}

}  // namespace semsafe
