#pragma once
// BarrierContext: everything the barrier rows of one step are built from — per arm its
// kinematics, Jacobian, M⁻¹ and joint twists at the measured state (and, at torque level, one
// drift-shifted copy for the exact second-order terms), the cell's collision bodies in the world,
// and the static environment. The row builders (builders.hpp) read it; the filter fills it once per
// step with update().
//
// Set-up (constructor, set_environment) allocates and may throw semsafe::Error; update() is
// noexcept and allocation-free.
#include <Eigen/Core>
#include <cmath>
#include <memory>
#include <vector>

#include "semsafe/barriers/environment.hpp"
#include "semsafe/dynamics.hpp"
#include "semsafe/geometry.hpp"
#include "semsafe/model.hpp"

namespace semsafe::barriers {

// One arm's part of the context. Structure (ancestors, limits) is read from the Model; this holds
// only per-step quantities and the arm's place in the stacked vector.
struct ArmContext {
  const Model* model = nullptr;
  int offset = 0, dof = 0;     // columns [offset, offset + dof) of the stacked control
  int tcp = -1, tcp_link = -1;  // TCP frame id ("tcp", else "flange") and the link it is fixed to
  std::unique_ptr<Data> data;   // kinematics, velocities (and dynamics at torque level) at (q, q̇)
  std::unique_ptr<Data> ahead;  // torque level: kinematics at q + ε q̇ (drift terms)
  Matrix6Xd J;                  // TCP Jacobian at q
  Eigen::MatrixXd Minv;         // torque level: M⁻¹
  Eigen::MatrixXd zwT;          // dof×6, row k: (z_k, o_k × z_k), joint k's unit twist in the world (Plücker);
                                // column-major, so each Plücker component is contiguous over the joints
  Eigen::MatrixXd link_mask;    // dof×dof, column i: 1 for the joints that move link i, else 0
  Eigen::VectorXd qdd_corr;     // torque level: ½(q̈(t+T) − q̈(t)) under the previous command
  // torque level: per joint, a bound on the plant's torque error from the declared model error
  // (BarrierParams::model_*; all zero when none is declared). Every torque row A Γ ≥ b adds
  // Σ_c |A_c| w_c to its bound (ArmContext::robust_term).
  Eigen::VectorXd err_w;
  bool model_error = false;     // err_w is not all zero
  // torque level, a declared model error and an observer time: the disturbance torque estimate
  // d̂ (added to nle in every row), the last committed one and the q̇ it was committed with
  Eigen::VectorXd dist, dist_kept, obs_qd;
  // its lag: |d̂ − d̂_kept| / T × (observer time + T/2), low-passed like d̂ and clamped to err_w —
  // what a disturbance changing at the rate the estimate changes has moved on since it was
  // measured; the relative-degree-one speed rows keep it as margin (lag_term)
  Eigen::VectorXd obs_lag, obs_lag_kept;
  bool observing = false;
  bool obs_valid = false;
  // Σ_c |A_c| w_c for a row's torque coefficients A on this arm (dof of them, stride apart)
  double robust_term(const double* A, std::ptrdiff_t stride = 1) const noexcept { return model_error ? abs_dot(A, stride, err_w) : 0.0; }
  // Σ_c |A_c| lag_c (zero without an observer)
  double lag_term(const double* A, std::ptrdiff_t stride = 1) const noexcept { return observing ? abs_dot(A, stride, obs_lag) : 0.0; }
  double abs_dot(const double* A, std::ptrdiff_t stride, const Eigen::VectorXd& w) const noexcept {
    double t = 0.0;
    for (int c = 0; c < dof; ++c) t += std::abs(A[c * stride]) * w[c];
    return t;
  }
  // scratch of update() and of the manipulability row
  Eigen::VectorXd q1, qd1, u0, qdd0, tmp;
  Eigen::MatrixXd Jplus;        // J⁺ = Jᵀ (J Jᵀ)⁻¹ (dof×6)
  Eigen::VectorXd wgrad;        // ∂w/∂q (dof)
};

class BarrierContext {
 public:
  // Drift step of the directional differences that give the exact second-order terms [s].
  static constexpr double kDriftEps = 1e-5;

  // `cell` must outlive the context. Throws semsafe::Error (no robots, an arm over 64 joints).
  BarrierContext(const Cell& cell, FilterLevel level);
  BarrierContext(BarrierContext&&) noexcept = default;
  BarrierContext& operator=(BarrierContext&&) noexcept = default;

  // Replaces the static environment (validated; names filled in). Throws semsafe::Error.
  void set_environment(Environment env);

  // Per step, after the state has been validated: kinematics, Jacobians, twists and (torque
  // level) dynamics, M⁻¹ and the sampled-data correction of every arm, then the collision bodies
  // in the world at q (and at q + ε q̇). `previous_command` is the command held over the last
  // period (nullptr before the first: gravity and bias compensation is assumed); it is read only
  // at torque level when `sampled_data_correction` is set.
  void update(const Eigen::VectorXd& q, const Eigen::VectorXd& qd, const Eigen::VectorXd* previous_command, double period_s,
              bool sampled_data_correction) noexcept;

  // The disturbance observer (torque level, BarrierParams::model_observer_time_s > 0): commit()
  // keeps this step's estimate and q̇ once its command has been sent; forget() after a step whose
  // command did not come from update() (the next finite difference would span a wrong period).
  void commit_observer() noexcept;
  void forget_observer() noexcept;

  FilterLevel level() const noexcept { return level_; }
  const Cell& cell() const noexcept { return *cell_; }
  int dof() const noexcept { return n_; }
  const Environment& environment() const noexcept { return env_; }

  std::vector<ArmContext> arms;
  std::vector<CollisionBody> bodies;     // every collision shape of every arm (set-up)
  std::vector<geometry::Capsule> world;  // bodies in world coordinates at q
  std::vector<geometry::Capsule> world_eps;  // the same at q + ε q̇ (torque level)
  std::vector<Vec3> world_center;        // per body: its bounding sphere (axis midpoint, half length + radius)
  std::vector<double> world_bound;
  std::vector<double> obstacle_radius;   // bounding sphere of each static obstacle about its centroid
  const Eigen::VectorXd* q = nullptr;    // the state of the last update()
  const Eigen::VectorXd* qd = nullptr;
  double period_s = 0.0;                 // the control period of the last update() [s]
  // The filter's parameters (read by update() for the declared model error; nullptr: none).
  const BarrierParams* params = nullptr;

 private:
  void update_bodies(std::vector<geometry::Capsule>& out, bool ahead) noexcept;

  const Cell* cell_ = nullptr;
  FilterLevel level_ = FilterLevel::kVelocity;
  int n_ = 0;
  Environment env_;
};

}  // namespace semsafe::barriers
