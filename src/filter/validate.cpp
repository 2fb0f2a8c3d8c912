// The step-input validator: one place for the sizes, finiteness and range checks of a step.
#include <cmath>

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

}  // namespace semsafe
