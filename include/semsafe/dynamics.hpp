#pragma once
// Rigid-body algorithms over (const Model&, Data&), in the style of Pinocchio: Data holds all
// working memory, sized once from the Model; every algorithm is a free function that writes into
// Data and allocates nothing, throws nothing and takes no lock (verified by tests with an
// allocation counter). Different Data objects may be used concurrently from different threads.
//
// Frames and conventions:
// - All results are in the world (cell) frame. Jacobians are "world-aligned" 6×n matrices whose
//   rows 0–2 map q̇ to the linear velocity of a point [m/s] and rows 3–5 to the angular velocity of
//   its link [rad/s], both in world coordinates.
// - Wrenches are (force [N], moment [N·m]) in world coordinates, moment about the point they act at.
// - Equation numbers refer to the source paper (see docs/formulation.md).
#include <Eigen/Core>

#include "semsafe/model.hpp"

namespace semsafe {

using Matrix6Xd = Eigen::Matrix<double, 6, Eigen::Dynamic>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;
using Vector6d = Eigen::Matrix<double, 6, 1>;

// Working memory for one Model. Construct once at set-up (this allocates); reuse every cycle.
struct Data {
  explicit Data(const Model& model);

  int dof;
  // --- kinematics (forward_kinematics) ---
  std::vector<Mat3> R;       // link rotation in the world
  std::vector<Vec3> p;       // link origin in the world [m]
  std::vector<Vec3> axis;    // joint axis in the world (unit)
  std::vector<Vec3> com;     // link centre of mass in the world [m]
  std::vector<Iso3> frame;   // pose of every named frame in the world (index = Model frame id)
  // --- velocities (forward_velocity): link angular velocity, origin linear velocity, and the
  // link accelerations at q̈ = 0 without gravity (bias terms, used for J̇q̇) ---
  std::vector<Vec3> omega, v, alpha_bias, a_bias;
  // --- dynamics ---
  Eigen::MatrixXd M;        // joint-space inertia M(q) (crba), n×n, symmetric
  Eigen::MatrixXd L;        // lower Cholesky factor of M (cholesky), n×n
  Eigen::VectorXd tau;      // output of rnea [N·m]
  Eigen::VectorXd nle;      // c(q, q̇) + g(q) (nonlinear_effects)
  Eigen::VectorXd g;        // g(q) (gravity)
  Eigen::VectorXd qdd;      // output of forward_dynamics [rad/s²]
  Matrix6Xd J;              // Jacobian scratch / output of frame_jacobian
  // --- operational-space terms (osc_terms) ---
  Matrix6d Lambda;            // Λ = (J M⁻¹ Jᵀ + damping)⁻¹
  Eigen::MatrixXd Jbar;       // J̄ = M⁻¹ Jᵀ Λ, n×6 (dynamically consistent inverse)
  Eigen::MatrixXd N;          // N = I − J̄ J, n×n (null-space projector; Γ_N = Nᵀ Γ₀, eq 32)
  Eigen::MatrixXd MinvJt;     // M⁻¹ Jᵀ, n×6
  double lambda_min_eig = 0;  // smallest eigenvalue μ_min of J M⁻¹ Jᵀ (osc_terms); undamped: a lower bound > eps
  double lambda_damping = 0;  // damping λ² that osc_terms applied
  // --- internal RNEA / CRBA scratch ---
  std::vector<Vec3> w, wd, a, f, n;
  std::vector<double> cm;     // composite mass
  std::vector<Vec3> cc;       // composite first moment m·c (world)
  std::vector<Mat3> cI;       // composite rotational inertia about the world origin
  Eigen::VectorXd tmp;
};

// Forward kinematics: link poses, joint axes, CoMs and all named-frame poses. q: n [rad].
void forward_kinematics(const Model& model, Data& data, const Eigen::Ref<const Eigen::VectorXd>& q) noexcept;

// 6×n world-aligned Jacobian of a point attached to link `link` (point in world coordinates,
// after forward_kinematics). Columns of joints that do not move the link are zero. J must be 6×n.
void point_jacobian(const Model& model, const Data& data, int link, const Vec3& point_world,
                    Eigen::Ref<Matrix6Xd> J) noexcept;
// Jacobian of a named frame's origin (after forward_kinematics); writes data.J and returns it.
const Matrix6Xd& frame_jacobian(const Model& model, Data& data, int frame_id) noexcept;

// Link velocities and the bias accelerations at q̈ = 0 (after forward_kinematics). qd: n [rad/s].
void forward_velocity(const Model& model, Data& data, const Eigen::Ref<const Eigen::VectorXd>& qd) noexcept;
// J̇q̇ of a point attached to `link` (after forward_velocity): (linear [m/s²]; angular [rad/s²]),
// the point's classical acceleration when q̈ = 0.
Vector6d point_bias_acceleration(const Model& model, const Data& data, int link, const Vec3& point_world) noexcept;
// Velocity (linear; angular) of a point attached to `link` (after forward_velocity).
Vector6d point_velocity(const Model& model, const Data& data, int link, const Vec3& point_world) noexcept;

// Recursive Newton–Euler inverse dynamics, eq 2: τ = M q̈ + C q̇ + g + Σ Jᵀ F. Runs forward
// kinematics itself. `wrench` (optional, world frame) is the wrench the robot exerts on its
// environment at the origin of frame `wrench_frame`. Writes data.tau and returns it.
const Eigen::VectorXd& rnea(const Model& model, Data& data, const Eigen::Ref<const Eigen::VectorXd>& q,
                            const Eigen::Ref<const Eigen::VectorXd>& qd, const Eigen::Ref<const Eigen::VectorXd>& qdd,
                            int wrench_frame = -1, const Vector6d& wrench = Vector6d::Zero()) noexcept;
// g(q), eq 3 (inverse statics: q̇ = q̈ = 0). Writes data.g.
const Eigen::VectorXd& gravity(const Model& model, Data& data, const Eigen::Ref<const Eigen::VectorXd>& q) noexcept;
// c(q, q̇) + g(q). Writes data.nle.
const Eigen::VectorXd& nonlinear_effects(const Model& model, Data& data, const Eigen::Ref<const Eigen::VectorXd>& q,
                                         const Eigen::Ref<const Eigen::VectorXd>& qd) noexcept;
// Composite-rigid-body algorithm: M(q), full symmetric matrix. Runs forward kinematics itself.
const Eigen::MatrixXd& crba(const Model& model, Data& data, const Eigen::Ref<const Eigen::VectorXd>& q) noexcept;
// The same on kinematics already computed by forward_kinematics (no second FK pass).
const Eigen::MatrixXd& crba_from_kinematics(const Model& model, Data& data) noexcept;

// In-place Cholesky M = L Lᵀ of data.M into data.L. Returns false (L unspecified) when M is not
// positive definite, which cannot happen for a valid Model.
bool cholesky(Data& data) noexcept;
// x ← M⁻¹ x using data.L. x: n or n×k.
void mass_solve(const Data& data, Eigen::Ref<Eigen::MatrixXd> x) noexcept;

// Operational-space terms of a 6×n task Jacobian J (usually data.J), after crba + cholesky:
// Λ = (J M⁻¹ Jᵀ + λ² I)⁻¹, J̄ = M⁻¹ Jᵀ Λ, N = I − J̄ J (docs/formulation.md, errata). Damping:
// λ² = 0 while the smallest eigenvalue μ_min of J M⁻¹ Jᵀ is ≥ eps, and λ² = (1 − (μ_min/eps)²) ·
// lambda2_max below it (a variable damped inverse that is continuous in q), so Λ stays bounded near
// singularities. Units of eps and lambda2_max are those of J M⁻¹ Jᵀ (1/kg for the linear block).
// Away from singularities (‖(J M⁻¹ Jᵀ)⁻¹‖_F < 1/eps, which proves μ_min > eps) Λ comes from a
// Cholesky factorisation and lambda_min_eig holds the lower bound 1/‖Λ‖_F; otherwise from the
// eigendecomposition, and lambda_min_eig is μ_min itself.
void osc_terms(Data& data, const Eigen::Ref<const Matrix6Xd>& J, double eps = 1e-3, double lambda2_max = 1e-2) noexcept;

// Forward dynamics q̈ = M⁻¹(τ − c − g) via CRBA + Cholesky. Writes data.qdd and returns it.
const Eigen::VectorXd& forward_dynamics(const Model& model, Data& data, const Eigen::Ref<const Eigen::VectorXd>& q,
                                        const Eigen::Ref<const Eigen::VectorXd>& qd,
                                        const Eigen::Ref<const Eigen::VectorXd>& tau) noexcept;

// Kinetic energy ½ q̇ᵀ M q̇ (uses data.M) and potential energy −Σ m gᵀ c (after forward_kinematics).
double kinetic_energy(const Data& data, const Eigen::Ref<const Eigen::VectorXd>& qd) noexcept;
double potential_energy(const Model& model, const Data& data) noexcept;

}  // namespace semsafe
