#include "semsafe/joint_layout.hpp"

namespace semsafe {

JointLayout::JointLayout(const Cell& cell) {
  for (const auto& robot : cell.robots) add(robot.model);
}

JointLayout::JointLayout(std::span<const Model* const> models) {
  for (const Model* m : models) add(*m);
}

void JointLayout::add(const Model& m) {
  const int d = m.dof();
  const auto grow = [&](Eigen::VectorXd& v) { v.conservativeResize(n_ + d); };
  for (Eigen::VectorXd* v : {&q_min_, &q_max_, &qd_max_, &qdd_max_, &tau_max_}) grow(*v);
  for (int j = 0; j < d; ++j) {
    const JointLimits& lim = m.link(j).limits;
    const Eigen::Index c = n_ + j;
    q_min_[c] = lim.position_min;
    q_max_[c] = lim.position_max;
    qd_max_[c] = lim.velocity_max;
    qdd_max_[c] = lim.acceleration_max;
    tau_max_[c] = lim.torque_max;
    continuous_.push_back(m.link(j).continuous ? 1 : 0);
    arm_of_.push_back(static_cast<int>(offset_.size()));
  }
  offset_.push_back(n_);
  dof_.push_back(d);
  n_ += d;
}

}  // namespace semsafe
