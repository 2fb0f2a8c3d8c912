#pragma once
// JointLayout: how the arms of a cell are stacked into one joint vector — arm a owns the entries
// [offset(a), offset(a) + dof(a)) — with the stacked joint limits. Every stacked vector of the SDK
// (q, q̇, commands of the filter, the simulator, the C ABI and the clients) uses this layout.
//
// Built at set-up (allocates); every accessor is noexcept and allocation-free.
#include <Eigen/Core>
#include <span>
#include <vector>

#include "semsafe/model.hpp"

namespace semsafe {

class JointLayout {
 public:
  JointLayout() = default;
  explicit JointLayout(const Cell& cell);
  explicit JointLayout(std::span<const Model* const> models);

  int dof() const noexcept { return n_; }                  // Σ dof(a)
  int arms() const noexcept { return static_cast<int>(offset_.size()); }
  int offset(int arm) const noexcept { return offset_[static_cast<std::size_t>(arm)]; }
  int dof(int arm) const noexcept { return dof_[static_cast<std::size_t>(arm)]; }
  int arm_of(int joint) const noexcept { return arm_of_[static_cast<std::size_t>(joint)]; }

  // Arm `arm`'s part of a stacked vector (a segment view, no copy).
  template <class V>
  auto arm(V&& v, int arm) const noexcept {
    return v.segment(offset(arm), dof(arm));
  }

  // Stacked limits of every joint (from each link's JointLimits).
  const Eigen::VectorXd& position_min() const noexcept { return q_min_; }      // [rad]
  const Eigen::VectorXd& position_max() const noexcept { return q_max_; }      // [rad]
  const Eigen::VectorXd& velocity_max() const noexcept { return qd_max_; }     // [rad/s]
  const Eigen::VectorXd& acceleration_max() const noexcept { return qdd_max_; }  // [rad/s²]
  const Eigen::VectorXd& torque_max() const noexcept { return tau_max_; }      // [N·m]
  bool continuous(int joint) const noexcept { return continuous_[static_cast<std::size_t>(joint)] != 0; }

  // Position tolerance of the range check on measured joint positions [rad]: a measured q may
  // lie this far outside [position_min, position_max] (encoder rounding at the hard stops).
  static constexpr double kPositionTolerance = 1e-6;
  // True when q_j is inside its range within kPositionTolerance (false for NaN).
  bool position_in_range(int joint, double q) const noexcept {
    const auto j = static_cast<Eigen::Index>(joint);
    return q >= q_min_[j] - kPositionTolerance && q <= q_max_[j] + kPositionTolerance;
  }

 private:
  void add(const Model& m);

  int n_ = 0;
  std::vector<int> offset_, dof_, arm_of_;
  std::vector<unsigned char> continuous_;
  Eigen::VectorXd q_min_, q_max_, qd_max_, qdd_max_, tau_max_;
};

}  // namespace semsafe
