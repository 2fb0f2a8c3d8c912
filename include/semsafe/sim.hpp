#pragma once
// semsafe::sim — a closed-loop simulator of a robot cell on the project's own forward dynamics.
//
// What it models
// - N independent arms (one semsafe::Model each, base pose and tool already applied), each a rigid
//   serial chain driven by joint torques: q̈ = M(q)⁻¹ (τ_act − b ⊙ q̇ + Jᵀ w_ext − c(q, q̇) − g(q))
//   (forward_dynamics in dynamics.hpp). There are no contacts between arms, with the table or with
//   objects: the simulator is the plant the safety filter must keep safe, and the tests detect
//   violations geometrically from the observables; it does not resolve them.
// - Fixed-step integration with a selectable integrator (semi-implicit Euler or classical RK4).
//   `step(period)` advances by one control period in n = ceil(period / max_substep_s) equal
//   substeps (so the substep rate is ≥ 1 / max_substep_s, default 4 kHz: 8 substeps per 2 ms).
// - Actuation per arm (ActuationMode):
//   * kTorque: the commanded τ is applied as is after clamping to ±torque_max (flagged), held
//     constant over the control period (zero-order hold, as a 500 Hz torque interface does).
//   * kVelocity (UR speedj-like): a commanded q̇_cmd (clamped to ±velocity_max, flagged) is tracked
//     by an inner computed-torque velocity loop, modelled as continuous-time (evaluated at every
//     integrator stage: a UR's joint servo loops run far faster than the 500 Hz command stream):
//       q̈_des = clamp(ω_v (q̇_cmd − q̇), ±acceleration_max),  τ = M(q) q̈_des + c(q,q̇) + g(q) + b ⊙ q̇,
//     clamped to ±torque_max. Without torque saturation the closed loop is exactly first order per
//     joint with bandwidth ω_v [rad/s] (time constant 1/ω_v, default 50 rad/s → 20 ms), |q̈| ≤
//     acceleration_max holds exactly, and q̇ approaches q̇_cmd without overshoot.
//     The loop does not know the external wrench: an unmodelled wrench causes a steady-state
//     velocity error w / (M ω_v), as in any proportional velocity loop.
//   * kPosition (UR servoj-like streaming): a commanded q_cmd (clamped into the position range,
//     flagged) with optional feed-forward velocity q̇_ff is tracked by
//       q̈_des = clamp(ω_p² (q_cmd − q) + 2 ζ ω_p (q̇_ff − q̇), ±acceleration_max)
//     through the same computed-torque inner loop (default ω_p = 40 rad/s, ζ = 1).
// - Optional viscous joint friction b [N·m·s/rad] per joint (off by default) and an optional
//   constant external wrench at a named frame (off by default).
// - Joint-limit hard stops (on by default): after every substep a joint found beyond its position
//   range is put back on the limit and its velocity component into the stop is zeroed (a perfectly
//   inelastic stop); the event is flagged and counted, and the penetration before the clamp is
//   recorded, so that a test can detect every limit violation. Velocities above velocity_max are
//   not prevented in torque mode (a real arm would fault) but flagged (kVelocityLimitExceeded).
//
// Frames and units: SI throughout (rad, rad/s, rad/s², N·m, N, m, s, J). Poses and wrenches are in
// the world (cell) frame, as in dynamics.hpp. Time starts at 0 and advances only in step().
//
// Errors: construction and configuration that needs memory (the constructors) throw
// semsafe::Error. Everything else is noexcept and returns a Status; a rejected call changes
// nothing (the previous command stays in force). Non-finite commands and states are rejected, and
// the integrator never writes a non-finite state: if a substep produced one (it cannot with finite
// bounded torques, but the guard is cheap) the state of the start of that step is restored, the
// arm is flagged kNumericalFailure and step() returns Status::kNumericalFailure.
//
// Allocation and real-time use: the constructors allocate everything. After construction every
// member function is allocation-free, lock-free and noexcept (proven by tests/sim with the
// allocation counter), so step() may run inside a 500 Hz loop.
//
// Thread safety: a CellSimulator is not synchronised. One thread may call mutating functions
// (set_*, step, clear_events); const accessors may be called concurrently with each other but not
// with a mutating call. Distinct simulators are independent.
#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "semsafe/joint_layout.hpp"
#include "semsafe/dynamics.hpp"
#include "semsafe/model.hpp"

namespace semsafe::sim {

enum class Integrator {
  kSemiImplicitEuler,  // q̇ ← q̇ + h q̈(q, q̇);  q ← q + h q̇ (the new q̇). First order, cheap, robust.
  kRk4,                // classical 4th-order Runge–Kutta on (q, q̇); actuation held over the substep.
};

enum class ActuationMode { kTorque, kVelocity, kPosition };

// Result of a call: did it work. Stable values.
enum class Status : int {
  kOk = 0,
  kInvalidArm = 1,        // arm index out of range
  kSizeMismatch = 2,      // a vector whose size is not the arm's dof (or 6 for a wrench)
  kNotFinite = 3,         // NaN or Inf in an input
  kOutOfRange = 4,        // a state outside the joint position range, an unknown frame id
  kInvalidArgument = 5,   // a non-positive period or gain, a negative friction coefficient
  kNumericalFailure = 6,  // a substep produced a non-finite state; the step was undone
  kWrongMode = 7,         // a command that does not belong to the arm's actuation mode
};
const char* status_string(Status status) noexcept;

// Events per arm, a bit set (see ArmEvents).
enum EventFlag : std::uint32_t {
  kTorqueClamped = 1u << 0,            // an actuator torque (commanded or inner-loop) hit ±torque_max
  kPositionLimitHit = 1u << 1,         // a hard stop engaged (q was beyond its range after a substep)
  kVelocityLimitExceeded = 1u << 2,    // |q̇_j| > velocity_max_j after a substep
  kVelocityCommandClamped = 1u << 3,   // a velocity command was clamped to ±velocity_max
  kPositionCommandClamped = 1u << 4,   // a position command was clamped into the position range
  kAccelerationLimited = 1u << 5,      // the inner loop's desired q̈ was clamped to ±acceleration_max
  kCommandRejected = 1u << 6,          // a command call was rejected (non-finite, wrong size, wrong mode)
  kNumericalFailure = 1u << 7,         // a substep produced a non-finite state and was undone
};

struct ArmEvents {
  std::uint32_t last_step = 0;   // flags raised since the end of the previous step() up to the end of the last one
  std::uint32_t accumulated = 0;  // flags raised since construction or clear_events()
  std::uint64_t position_limit_hits = 0;   // number of (substep, joint) hard-stop engagements
  std::uint64_t torque_clamps = 0;         // number of (command or substep, joint) torque clamps
  std::uint64_t rejected_commands = 0;
  double max_limit_penetration = 0.0;  // [rad] largest distance beyond a position limit before a clamp
  double max_velocity_ratio = 0.0;     // max over substeps and joints of |q̇_j| / velocity_max_j
};

struct ArmSettings {
  ActuationMode mode = ActuationMode::kTorque;
  // Viscous friction per joint [N·m·s/rad], τ_f = −b ⊙ q̇; empty = none (the default). Size dof.
  Eigen::VectorXd viscous_friction;
  double velocity_bandwidth_rad_s = 50.0;  // ω_v of the velocity loop (time constant 1/ω_v)
  double position_bandwidth_rad_s = 40.0;  // ω_p of the position loop
  double position_damping_ratio = 1.0;     // ζ of the position loop
};

// A plant that is not the model: `model` with every link's mass and rotational inertia scaled by
// link_scale[j] (one factor per link, each > 0; empty = 1, CoMs kept) and a point payload of
// payload_kg (≥ 0) at the frame `payload_frame` merged into that frame's link. Set-up: allocates,
// throws semsafe::Error (wrong count, a factor ≤ 0 or non-finite, a negative payload, no such frame).
Model mismatched_model(const Model& model, const std::vector<double>& link_scale, double payload_kg,
                       const std::string& payload_frame = "tcp");

struct SimSettings {
  double control_period_s = 0.002;  // the period step() uses when called without an argument (500 Hz)
  double max_substep_s = 0.00025;   // largest integration step (≤ 1e-3: at least 1 kHz); default 4 kHz
  Integrator integrator = Integrator::kRk4;
  bool hard_stops = true;           // model joint-limit hard stops
};

class CellSimulator {
 public:
  // One arm per robot of the cell, in the cell's order; every arm starts at q = 0 clamped into its
  // position range, q̇ = 0, in `arm_settings` (or defaults when the list is shorter; torque mode,
  // zero torque). Throws semsafe::Error on invalid settings (sizes, signs, substep > 1 ms).
  explicit CellSimulator(const Cell& cell, const SimSettings& settings = {},
                         const std::vector<ArmSettings>& arm_settings = {});
  explicit CellSimulator(const std::vector<Model>& models, const SimSettings& settings = {},
                         const std::vector<ArmSettings>& arm_settings = {});

  // --- sizes and models ---
  int arm_count() const noexcept { return static_cast<int>(arms_.size()); }
  // The stacked joint vector of all arms (offsets, dofs, limits), as the filter and the C ABI use it.
  const JointLayout& layout() const noexcept { return layout_; }
  // Precondition for the following accessors: 0 ≤ arm < arm_count() (unchecked, like operator[]).
  int dof(int arm) const noexcept { return arms_[static_cast<std::size_t>(arm)].model.dof(); }
  const Model& model(int arm) const noexcept { return arms_[static_cast<std::size_t>(arm)].model; }
  const SimSettings& settings() const noexcept { return settings_; }
  const ArmSettings& arm_settings(int arm) const noexcept { return arms_[static_cast<std::size_t>(arm)].cfg; }

  // --- state ---
  // Sets (q, q̇) of one arm [rad, rad/s]; q must lie in the position range (limits inclusive). The
  // observables are recomputed, the position command becomes q, the velocity command 0.
  Status set_state(int arm, const Eigen::Ref<const Eigen::VectorXd>& q,
                   const Eigen::Ref<const Eigen::VectorXd>& qd) noexcept;
  // Sets the simulated time [s] (e.g. back to 0 for a new episode); must be finite.
  // The stacked state of every arm (layout() order): all arms are checked before any is changed.
  Status set_state(const Eigen::Ref<const Eigen::VectorXd>& q, const Eigen::Ref<const Eigen::VectorXd>& qd) noexcept;
  // Writes the stacked state (sizes layout().dof(); either may be empty to skip it).
  void get_state(Eigen::Ref<Eigen::VectorXd> q, Eigen::Ref<Eigen::VectorXd> qd) const noexcept;
  // Each arm's part of the stacked `u` as the command of the arm's actuation mode (torque [N·m],
  // velocity [rad/s] or position [rad]). Returns the first arm's failure (the others still applied).
  Status set_command(const Eigen::Ref<const Eigen::VectorXd>& u) noexcept;
  Status set_time(double t) noexcept;

  // --- configuration (noexcept, allocation-free) ---
  // Switching mode keeps the arm still-commanded: torque mode → τ_cmd = 0, velocity mode →
  // q̇_cmd = 0, position mode → q_cmd = current q, q̇_ff = 0.
  Status set_mode(int arm, ActuationMode mode) noexcept;
  Status set_viscous_friction(int arm, const Eigen::Ref<const Eigen::VectorXd>& b) noexcept;  // b ≥ 0, size dof
  Status set_velocity_bandwidth(int arm, double omega_rad_s) noexcept;                       // > 0
  Status set_position_gains(int arm, double omega_rad_s, double damping_ratio) noexcept;     // > 0, > 0
  // A constant wrench (force [N]; moment [N·m]), world coordinates, that the environment applies to
  // the arm at the origin of frame `frame_id` (Model::frame_id) until cleared. Enters as Jᵀ w.
  Status set_external_wrench(int arm, int frame_id, const Vector6d& wrench) noexcept;
  Status clear_external_wrench(int arm) noexcept;

  // --- commands (held until replaced). A command for another mode than the arm's returns
  // kWrongMode; every rejected command raises kCommandRejected and leaves the held command as is. ---
  // τ_cmd [N·m], clamped to ±torque_max (flagged kTorqueClamped).
  Status set_torque(int arm, const Eigen::Ref<const Eigen::VectorXd>& tau) noexcept;
  // q̇_cmd [rad/s], clamped to ±velocity_max (flagged kVelocityCommandClamped).
  Status set_velocity_command(int arm, const Eigen::Ref<const Eigen::VectorXd>& qd_cmd) noexcept;
  // q_cmd [rad] (clamped into the position range, flagged) and feed-forward q̇_ff [rad/s] (clamped
  // to ±velocity_max); the overload without q̇_ff uses 0.
  Status set_position_command(int arm, const Eigen::Ref<const Eigen::VectorXd>& q_cmd) noexcept;
  Status set_position_command(int arm, const Eigen::Ref<const Eigen::VectorXd>& q_cmd,
                              const Eigen::Ref<const Eigen::VectorXd>& qd_ff) noexcept;

  // --- stepping ---
  // Advances every arm by `period_s` (> 0, finite) in ceil(period_s / max_substep_s) equal substeps.
  Status step(double period_s) noexcept;
  Status step() noexcept { return step(settings_.control_period_s); }
  // The substep step(period_s) would use [s].
  double substep_for(double period_s) const noexcept;

  // --- observables (valid after construction, set_state and every step) ---
  double time() const noexcept { return time_; }
  std::uint64_t substeps_taken() const noexcept { return substeps_; }
  const Eigen::VectorXd& q(int arm) const noexcept { return arms_[static_cast<std::size_t>(arm)].q; }
  const Eigen::VectorXd& qd(int arm) const noexcept { return arms_[static_cast<std::size_t>(arm)].qd; }
  // q̈ at the current state under the current actuator torque [rad/s²].
  const Eigen::VectorXd& qdd(int arm) const noexcept { return arms_[static_cast<std::size_t>(arm)].obs.qdd; }
  // Actuator torque at the current state, after clamping [N·m] (excludes friction and the external
  // wrench): the held command in torque mode, the inner loop's output in velocity/position mode.
  const Eigen::VectorXd& applied_torque(int arm) const noexcept { return arms_[static_cast<std::size_t>(arm)].tau_act; }
  // The held command (after clamping) of the arm's mode.
  const Eigen::VectorXd& torque_command(int arm) const noexcept { return arms_[static_cast<std::size_t>(arm)].tau_cmd; }
  const Eigen::VectorXd& velocity_command(int arm) const noexcept { return arms_[static_cast<std::size_t>(arm)].qd_cmd; }
  const Eigen::VectorXd& position_command(int arm) const noexcept { return arms_[static_cast<std::size_t>(arm)].q_cmd; }
  // Kinematics and dynamics at the current state: poses of links and named frames (world), M(q),
  // c + g, g is not filled. Read-only; valid until the next mutating call.
  const Data& data(int arm) const noexcept { return arms_[static_cast<std::size_t>(arm)].obs; }
  // World pose of a named frame (Model::frame_id; precondition: valid id).
  const Iso3& frame_pose(int arm, int frame_id) const noexcept {
    return arms_[static_cast<std::size_t>(arm)].obs.frame[static_cast<std::size_t>(frame_id)];
  }
  // The TCP frame id: "tcp" when the model has one (a mounted tool), else "flange", else the last
  // named frame; −1 only when the model has no named frame at all (tcp_pose is then the last link).
  int tcp_frame(int arm) const noexcept { return arms_[static_cast<std::size_t>(arm)].tcp_frame; }
  Iso3 tcp_pose(int arm) const noexcept;
  // ½ q̇ᵀ M q̇ [J], −Σ m gᵀ c [J] (zero at the world origin height), and their sum over all arms.
  double kinetic_energy(int arm) const noexcept { return arms_[static_cast<std::size_t>(arm)].kinetic; }
  double potential_energy(int arm) const noexcept { return arms_[static_cast<std::size_t>(arm)].potential; }
  double total_energy() const noexcept;
  // Work done on the arm by every non-conservative generalised force (actuators, friction, the
  // external wrench) since construction or set_state [J]: ∫ (τ_act − b ⊙ q̇ + Jᵀw) · q̇ dt, integrated
  // alongside the state by the same integrator, so that E(t) − E(0) − W(t) is the integration error
  // (a conservation check that holds with any actuation, not only with τ = 0).
  double nonconservative_work(int arm) const noexcept { return arms_[static_cast<std::size_t>(arm)].work; }

  // --- events ---
  const ArmEvents& events(int arm) const noexcept { return arms_[static_cast<std::size_t>(arm)].ev; }
  void clear_events() noexcept;

 private:
  struct Arm {
    explicit Arm(const Model& m);
    Model model;
    ArmSettings cfg;
    Data dyn;   // integrator stages
    Data ctl;   // inner control loop
    Data obs;   // observables at the current state
    Eigen::VectorXd qmin, qmax, vmax, amax, tmax;
    Eigen::VectorXd q, qd;
    Eigen::VectorXd tau_cmd, qd_cmd, q_cmd, qd_ff;
    Eigen::VectorXd tau_act;  // actuator torque of the current substep
    Eigen::VectorXd tau_net;  // scratch: τ_act − friction + Jᵀw
    Eigen::VectorXd q0, qd0;  // state at the start of step() (restored on numerical failure)
    Eigen::VectorXd kq[4], kv[4], qs, vs;  // RK4 stages
    double kw[4] = {0, 0, 0, 0};
    Eigen::VectorXd ext;      // Jᵀ w scratch
    Eigen::VectorXd qdd_des;  // inner-loop desired acceleration
    Matrix6Xd Jw;             // wrench Jacobian scratch
    bool has_friction = false;
    bool has_wrench = false;
    int wrench_frame = -1;
    Vector6d wrench = Vector6d::Zero();
    int tcp_frame = -1;
    double kinetic = 0.0, potential = 0.0, work = 0.0;
    ArmEvents ev;
    std::uint32_t pending = 0;  // flags raised since the end of the last step
  };

  Status check_arm(int arm) const noexcept;
  void raise(Arm& a, std::uint32_t flags) noexcept;
  // Fills a.tau_act at (q, q̇); `record` counts torque clamps (first stage of a substep only).
  void actuation(Arm& a, const Eigen::VectorXd& q, const Eigen::VectorXd& qd, bool record) noexcept;
  // q̈ into a.dyn.qdd (returned) and the non-conservative power into *power.
  const Eigen::VectorXd& accel(Arm& a, const Eigen::VectorXd& q, const Eigen::VectorXd& qd, double* power,
                               bool first_stage) noexcept;
  bool substep(Arm& a, double h) noexcept;                    // false on a non-finite state
  void hard_stops(Arm& a) noexcept;
  void update_observables(Arm& a) noexcept;
  void validate_settings() const;

  SimSettings settings_;
  std::vector<Arm> arms_;
  JointLayout layout_;
  double time_ = 0.0;
  std::uint64_t substeps_ = 0;
};

}  // namespace semsafe::sim
