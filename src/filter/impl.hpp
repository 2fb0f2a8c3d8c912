#pragma once
// CellFilter::Impl — the filter's state, shared by its source files (internal to src/filter):
//   filter.cpp    set-up (planning the rows), the step orchestration, accessors
//   validate.cpp  the step-input validator
//   nominal.cpp   the nominal command (built-in OSC or the caller's), the QP objective, the fallback
//   solve.cpp     the QP bounds and the solve ladder (hard → relaxed → soft → fallback) with its audit
#include <Eigen/Core>
#include <chrono>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "semsafe/barriers/builders.hpp"
#include "semsafe/barriers/context.hpp"
#include "semsafe/dynamics.hpp"
#include "semsafe/filter.hpp"
#include "semsafe/qp.hpp"

namespace semsafe {

// A field of the nominal (the state may still be good: the step then brakes through the filter).
constexpr bool nominal_field(InputField f) noexcept {
  return f == InputField::kPosture || f == InputField::kJointCommand || f == InputField::kTargets || f == InputField::kTargetPose ||
         f == InputField::kTargetVelocity || f == InputField::kTargetRotation;
}

// Per arm: the nominal controller's and the objective's working memory.
struct ArmNominal {
  Eigen::MatrixXd Pblock;  // objective block
  Eigen::MatrixXd Nv;      // velocity level: null-space projector I − J⁺J
  Eigen::MatrixXd Jpinv;   // dof×6 damped pseudo-inverse
  Eigen::MatrixXd S;       // dof×dof scratch
  Matrix6Xd WJ;            // W_o J scratch
  Eigen::VectorXd qdes;    // posture
  Eigen::VectorXd tmp, tmp2;
  bool posture_set = false;
};

// Torque level: the braking torque Γ = nle + α M (−rate · q̇) of one arm, α ∈ [0, 1] the largest
// the torque limits allow — the joint accelerations are −α · rate · q̇, every joint slowing in
// proportion and none sped up (a torque clamped joint by joint is another direction in joint space:
// through M's coupling it accelerated a UR10e base joint 0.42 rad/s past its speed limit in one
// step). When nle alone is beyond a joint's limit (no α holds) the torque is clamped joint by joint.
// Non-finite values give 0 for that joint. Allocation-free; `tmp` is a work vector of the arm's size.
void braking_torque(const Eigen::MatrixXd& M, const Eigen::VectorXd& nle, const Eigen::Ref<const Eigen::VectorXd>& qd, double rate,
                    const Eigen::Ref<const Eigen::VectorXd>& torque_max, Eigen::VectorXd& tmp, Eigen::Ref<Eigen::VectorXd> out) noexcept;

struct CellFilter::Impl {
  Impl(const Cell& c, FilterLevel lv, FilterSettings st, Environment e);

  // --- set-up (filter.cpp) ---
  void set_environment(Environment e);
  void plan_rows();

  // --- the step (filter.cpp) and its stages ---
  StepStatus step(const Eigen::Ref<const Eigen::VectorXd>& q, const Eigen::Ref<const Eigen::VectorXd>& qd, const Nominal& nom,
                  Eigen::Ref<Eigen::VectorXd> cmd) noexcept;
  // brake.cpp: a rejected (or stopped) step — the braking command from the usable part of the
  // state (q, qd: n values each, or nullptr), the rejection counted (the latch at its threshold)
  StepStatus reject(const double* q, const double* qd, Eigen::Ref<Eigen::VectorXd> cmd) noexcept;
  void count_rejection() noexcept;  // the consecutive count, and the latch at its threshold
  void brake(const double* q, const double* qd, Eigen::Ref<Eigen::VectorXd> cmd) noexcept;
  void predict(double dt) noexcept;  // torque level: the braking state one period ahead by the model
  void accepted(const Eigen::VectorXd& q, const Eigen::VectorXd& qd, const Eigen::Ref<Eigen::VectorXd>& cmd) noexcept;
  // a filtered braking step (a bad nominal or a latched stop): counted like a rejection
  void braked(const Eigen::VectorXd& q, const Eigen::VectorXd& qd, const Eigen::Ref<Eigen::VectorXd>& cmd) noexcept;
  bool usable_q(const double* q) const noexcept;
  bool usable_qd(const double* qd) const noexcept;
  void save_state() noexcept;     // before the core runs
  void restore_state() noexcept;  // a late rejection: the core's writes undone
  bool build_rows() noexcept;                                   // planned rows, then C_sem, then the torque map
  void finish(std::chrono::steady_clock::time_point t0, const Eigen::Ref<Eigen::VectorXd>& cmd) noexcept;  // diagnostics
  // nominal.cpp
  // u_nom from `nom`, or (nom == nullptr) the braking command at the measured state
  void nominal(const Eigen::VectorXd& q, const Eigen::VectorXd& qd, const Nominal* nom) noexcept;
  void nominal_from_targets(const Eigen::VectorXd& q, const Eigen::VectorXd& qd, const Nominal& nom) noexcept;
  void objective() noexcept;
  void fallback(const Eigen::VectorXd& qd, Eigen::Ref<Eigen::VectorXd> cmd) noexcept;
  // solve.cpp
  void bounds(const Eigen::VectorXd& q, const Eigen::VectorXd& qd) noexcept;
  void solve(const Eigen::VectorXd& qd, Eigen::Ref<Eigen::VectorXd> cmd) noexcept;
  qp::Status solve_hard(int m) noexcept;
  qp::Status solve_soft(int m) noexcept;
  // The budget left for the next rung: false (and budget_exhausted set) when time or QP work ran
  // out; else the solver's caps set to what is left.
  bool budget_left(qp::DenseQpSolver& solver) noexcept;
  void account(qp::Status st) noexcept;  // after a solve: its work, and whether it ran out
  void take_solution(int m, Eigen::Ref<Eigen::VectorXd> cmd) noexcept;
  bool solution_holds(int m) const noexcept;
  void check_tracking(const Eigen::VectorXd& qd) noexcept;  // velocity level: Diagnostics::plant_lagging
  // velocity level: the largest change of joint c's command in one period (a_max · period)
  double velocity_step(int c) const noexcept { return layout.acceleration_max()[c] * s.period_s; }
  // velocity level: how far the measured q̇ of joint c may trail the previous command before the
  // plant is reported lagging (1.5 · a_max · max(period, velocity_tracking_time_s) + 1e-3 rad/s)
  double lag_tolerance(int c) const noexcept {
    return 1.5 * layout.acceleration_max()[c] * std::max(s.period_s, s.velocity_tracking_time_s) + 1e-3;
  }

  FilterLevel level() const noexcept { return ctx.level(); }

  Cell cell;
  FilterSettings s;
  JointLayout layout;
  int n = 0;
  barriers::BarrierContext ctx;
  std::vector<ArmNominal> arm_nominal;
  std::vector<std::pair<int, int>> self_pairs;
  std::vector<barriers::RowSpec> plan;
  std::vector<std::string> plan_notes;  // rows the planner left out, with the proof
  barriers::RowEmitter out;
  barriers::SemanticRowBuilder semantic;
  Eigen::MatrixXd P;  // n×n
  Eigen::VectorXd qvec, lb, ub, l, u, u_nom, last_safe;
  Eigen::VectorXd qbuf, qdbuf;
  Eigen::VectorXd u_lo, u_hi;  // the bounds of bounds() on u itself (the command is clamped into them exactly)
  qp::DenseQpSolver hard, soft;
  qp::Result result;
  Eigen::VectorXd soft_rho;
  std::vector<qp::ActiveSide> warm_rows, warm_bounds;
  bool have_warm = false;
  bool bounds_conflict = false;  // velocity level: the limits lie beyond what the plant can reach this period
  bool have_command = false;  // last_safe holds a command computed by a step
  Diagnostics diag;
  InputCheck check;
  std::string empty_name;
  semantics::SceneBuffer* scene_buffer = nullptr;
  semantics::StalePolicy stale_policy;
  const semantics::CompiledScene no_scene;  // what a scene that was never published offers (capacity 0)
  long stale_steps = 0;  // consecutive steps on a stale scene (the stale policy's ramp)
  std::chrono::steady_clock::time_point step_t0;  // entry of the step in progress (its budget)
  int qp_work_used = 0;                           // active-set changes this step

  // The braking command's state (brake.cpp): the last usable state (torque level: carried forward
  // by the model while none arrives), the last command returned (velocity level: what the drive
  // follows when q̇ is not usable), per-arm dynamics workspace apart from the context's.
  Eigen::VectorXd brake_q, brake_qd, last_out;
  Eigen::VectorXd rk_q, rk_v[3], rk_a[4];  // predict()'s RK4 stages
  bool have_brake_q = false;
  std::vector<std::unique_ptr<Data>> brake_data;
  // what a late rejection restores (save_state / restore_state)
  struct Saved {
    std::vector<qp::ActiveSide> warm_rows, warm_bounds;
    bool have_warm = false;
    Diagnostics diag;
    Eigen::VectorXd u_nom;
    long stale_steps = 0;
    std::vector<char> posture_set;
  } saved;
};

}  // namespace semsafe
