// CellFilter: velocity- and torque-level OSCBF safety filter for N arms in one QP.
//
// Per step: dynamics of every arm → nominal command (built-in OSC or the caller's) → barrier rows
// in a fixed order (so that row indices, and with them the QP warm start, are stable) → QP for the
// correction δ = u − u_nom → command + diagnostics. See include/semsafe/filter.hpp.
#include "semsafe/filter.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <chrono>
#include <cstring>
#include <cmath>
#include <limits>

#include "semsafe/dynamics.hpp"
#include "semsafe/qp.hpp"

namespace semsafe {

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();

struct ArmWork {
  const Model* model = nullptr;
  int offset = 0, dof = 0, tcp = -1;
  std::unique_ptr<Data> data;
  Matrix6Xd J;                 // TCP Jacobian
  Eigen::MatrixXd Minv;        // torque level: M⁻¹
  Eigen::MatrixXd Pblock;      // objective block
  Eigen::MatrixXd Nv;          // velocity-level null-space projector I − J⁺J
  Eigen::MatrixXd Jpinv;       // n×6 damped pseudo-inverse
  Eigen::VectorXd qdes;        // posture
  Eigen::VectorXd tmp, tmp2;
  std::unique_ptr<Data> ahead;  // torque level: dynamics one period ahead (sampled-data correction)
  Eigen::VectorXd qdd_corr;    // ½(q̈(t+T) − q̈(t)) under the previous command
  Eigen::VectorXd q1, qd1, uprev;
  Matrix6Xd WJ;                // W_o J scratch
  Eigen::MatrixXd zwT;         // dof×6, row k: (z_k, o_k × z_k), joint k's unit twist in the world (Plücker);
                               // column-major, so each Plücker component is contiguous over the joints
  Eigen::MatrixXd link_mask;   // dof×dof, column i: 1 for the joints that move link i, else 0
  Eigen::MatrixXd Jplus;       // manipulability: J⁺ = Jᵀ (J Jᵀ)⁻¹ (dof×6)
  Eigen::VectorXd wgrad;       // manipulability: ∂w/∂q (dof), scratch
  std::vector<std::uint64_t> ancestors;  // bit k of ancestors[i]: joint k moves joint i (k = i included)
  Eigen::MatrixXd S;           // n×n scratch
  bool posture_set = false;
};

enum class RowKind : std::uint8_t { kJointPosMin, kJointPosMax, kJointVelMin, kJointVelMax, kTaskForce, kManipulability, kPair, kTable, kWorkspace, kObstacle, kMoving };

// One row generator, fixed at set-up.
struct RowSpec {
  RowKind kind;
  BarrierCategory category;
  int arm = -1, joint = -1;   // joint rows; workspace: arm + face in `joint`
  int body_a = -1, body_b = -1;  // pair rows; env rows use body_b and the obstacle index in body_a
  std::uint32_t name = 0;
};

Vec3 to_world(const Data& d, int link, const Vec3& x) {
  const auto l = static_cast<std::size_t>(link);
  return d.p[l] + d.R[l] * x;
}

}  // namespace

struct CellFilter::Impl {
  Cell cell;
  FilterLevel level;
  FilterSettings s;
  Environment env;
  int n = 0;
  std::vector<ArmWork> arms;
  std::vector<CollisionBody> bodies;
  std::vector<geometry::Capsule> world;  // bodies in world coordinates, updated per step
  std::vector<geometry::Capsule> world_eps;  // the same at q + ε q̇ (torque level)
  std::vector<Vec3> world_center;            // per body: its bounding sphere (axis midpoint, half length + radius)
  std::vector<double> world_bound;
  static constexpr double kDriftEps = 1e-5;  // [s]
  std::vector<double> obstacle_radius;   // bounding sphere of each static obstacle about its centroid
  std::vector<std::pair<int, int>> self_pairs;
  std::vector<RowSpec> specs;
  std::vector<std::string> names;
  RowSet rows;
  std::vector<std::uint8_t> to_map;  // torque level: row r still holds ∂h/∂q (see map_torque_rows)
  Eigen::VectorXd grad;      // n, scratch row ∂h/∂q
  Eigen::MatrixXd P;         // n×n
  Eigen::VectorXd qvec, lb, ub, l, u, u_nom, last_safe;
  Eigen::VectorXd lb_vel, ub_vel;  // velocity level: bounds without the acceleration limits
  qp::DenseQpSolver hard, soft;
  qp::Result result;
  Eigen::VectorXd soft_rho;
  std::vector<qp::ActiveSide> warm_rows, warm_bounds;
  bool have_warm = false;
  bool have_command = false;  // last_safe holds a command computed by a step
  Diagnostics diag;
  std::string empty_name;
  // --- C_sem ---
  semantics::SceneBuffer* scene_buffer = nullptr;
  semantics::StalePolicy stale_policy;
  int first_semantic_name = 0;           // names[first_semantic_name + k] are the C_sem row names
  geometry::ConvexPolytope held_world;      // scratch: a held object in the world
  geometry::ConvexPolytope held_world_eps;  // the same at q + ε q̇
  std::vector<std::string> held_table_names;  // per arm: "held_above_table(<arm>.held_object)"
  std::array<Iso3, semantics::kMaxArms> tcp_pose{};

  Impl(const Cell& c, FilterLevel lv, FilterSettings st, Environment e)
      : cell(c), level(lv), s(st), hard(1, 0), soft(1, 0) {
    if (cell.robots.empty()) throw Error(ErrorCode::kInvalidArgument, "filter: the cell has no robots");
    if (!(s.period_s > 0.0) || !std::isfinite(s.period_s)) throw Error(ErrorCode::kInvalidArgument, "filter: period_s must be > 0");
    if (s.max_rows < 1) throw Error(ErrorCode::kInvalidArgument, "filter: max_rows must be >= 1");
    if (!(s.geometric_robustness_m >= 0.0) || !std::isfinite(s.geometric_robustness_m))
      throw Error(ErrorCode::kInvalidArgument, "filter: geometric_robustness_m must be finite and >= 0");
    for (std::size_t i = 0; i < cell.robots.size(); ++i) {
      ArmWork a;
      a.model = &cell.robots[i].model;
      a.offset = n;
      a.dof = a.model->dof();
      a.tcp = a.model->frame_id("tcp") >= 0 ? a.model->frame_id("tcp") : a.model->require_frame("flange");
      a.data = std::make_unique<Data>(*a.model);
      a.J = Matrix6Xd::Zero(6, a.dof);
      a.Minv = Eigen::MatrixXd::Zero(a.dof, a.dof);
      a.Pblock = Eigen::MatrixXd::Zero(a.dof, a.dof);
      a.Nv = Eigen::MatrixXd::Zero(a.dof, a.dof);
      a.Jpinv = Eigen::MatrixXd::Zero(a.dof, 6);
      a.qdes = Eigen::VectorXd::Zero(a.dof);
      a.tmp = Eigen::VectorXd::Zero(a.dof);
      a.tmp2 = Eigen::VectorXd::Zero(a.dof);
      a.WJ = Matrix6Xd::Zero(6, a.dof);
      a.zwT = Eigen::MatrixXd::Zero(a.dof, 6);
      a.link_mask = Eigen::MatrixXd::Zero(a.dof, a.dof);
      a.ahead = std::make_unique<Data>(*a.model);
      a.qdd_corr = a.q1 = a.qd1 = a.uprev = Eigen::VectorXd::Zero(a.dof);
      a.S = Eigen::MatrixXd::Zero(a.dof, a.dof);
      a.Jplus = Eigen::MatrixXd::Zero(a.dof, 6);
      a.wgrad = Eigen::VectorXd::Zero(a.dof);
      if (a.dof > 64) throw Error(ErrorCode::kCapacity, "filter: an arm has more than 64 joints");
      a.ancestors.assign(static_cast<std::size_t>(a.dof), 0);
      for (int j = 0; j < a.dof; ++j)
        for (int k = j; k >= 0; k = a.model->compiled(k).parent) {
          a.ancestors[static_cast<std::size_t>(j)] |= std::uint64_t{1} << k;
          a.link_mask(k, j) = 1.0;
        }
      n += a.dof;
      arms.push_back(std::move(a));
    }
    for (std::size_t i = 0; i < cell.robots.size(); ++i) {
      const Model& m = cell.robots[i].model;
      for (int j = 0; j < m.dof(); ++j)
        for (const CollisionShape& cs : m.link(j).collision)
          bodies.push_back(CollisionBody{static_cast<int>(i), j, cs, cell.robots[i].name + "/" + (cs.name.empty() ? m.link(j).name : cs.name)});
    }
    world.resize(bodies.size());
    world_eps.resize(bodies.size());
    world_center.resize(bodies.size());
    world_bound.resize(bodies.size());
    grad = Eigen::VectorXd::Zero(n);
    P = Eigen::MatrixXd::Zero(n, n);
    qvec = Eigen::VectorXd::Zero(n);
    lb = ub = u_nom = last_safe = Eigen::VectorXd::Zero(n);
    lb_vel = ub_vel = Eigen::VectorXd::Zero(n);
    qbuf = qdbuf = Eigen::VectorXd::Zero(n);
    build_self_pairs();
    set_environment(std::move(e));
  }

  void build_self_pairs() {
    self_pairs.clear();
    for (std::size_t i = 0; i < bodies.size(); ++i)
      for (std::size_t j = i + 1; j < bodies.size(); ++j) {
        const CollisionBody &a = bodies[i], &b = bodies[j];
        if (a.arm == b.arm) {
          // Within an arm: only links far enough apart along the chain (adjacent links touch by
          // design at their joints).
          if (std::abs(a.link - b.link) < s.within_arm_min_separation) continue;
        }
        self_pairs.emplace_back(static_cast<int>(i), static_cast<int>(j));
      }
  }

  void set_environment(Environment e) {
    if (e.obstacle_names.size() < e.obstacles.size()) e.obstacle_names.resize(e.obstacles.size());
    for (std::size_t k = 0; k < e.obstacles.size(); ++k) {
      if (e.obstacles[k].num_vertices() == 0) throw Error(ErrorCode::kInvalidArgument, "filter: obstacle " + std::to_string(k) + " is empty");
      if (e.obstacle_names[k].empty()) e.obstacle_names[k] = "obstacle" + std::to_string(k);
    }
    for (std::size_t k = 0; k < e.moving.size(); ++k) {
      if (!e.moving[k].sphere.center.allFinite() || !e.moving[k].velocity.allFinite() || !(e.moving[k].sphere.radius >= 0.0))
        throw Error(ErrorCode::kNotFinite, "filter: moving obstacle " + std::to_string(k) + " has non-finite or negative data");
      if (e.moving[k].name.empty()) e.moving[k].name = "moving" + std::to_string(k);
    }
    if (e.workspace_enabled && !(e.workspace_min.array() < e.workspace_max.array()).all())
      throw Error(ErrorCode::kInvalidArgument, "filter: workspace_min must be < workspace_max");
    env = std::move(e);
    obstacle_radius.assign(env.obstacles.size(), 0.0);
    for (std::size_t k = 0; k < env.obstacles.size(); ++k) {
      const geometry::ConvexPolytope& o = env.obstacles[k];
      for (int v = 0; v < o.num_vertices(); ++v) obstacle_radius[k] = std::max(obstacle_radius[k], (o.vertex(v) - o.centroid()).norm());
    }
    build_specs();
  }

  std::uint32_t name(const std::string& text) {
    names.push_back(text);
    return static_cast<std::uint32_t>(names.size() - 1);
  }

  void build_specs() {
    specs.clear();
    names.clear();
    for (std::size_t ai = 0; ai < arms.size(); ++ai) {
      const Model& m = *arms[ai].model;
      const std::string& robot = cell.robots[ai].name;
      for (int j = 0; j < m.dof(); ++j) {
        const LinkSpec& l = m.link(j);
        if (level == FilterLevel::kTorque) {
          if (!l.continuous) {
            specs.push_back({RowKind::kJointPosMin, BarrierCategory::kLimit, int(ai), j, -1, -1, name("C_lim " + robot + "/" + l.joint_name + " q_min")});
            specs.push_back({RowKind::kJointPosMax, BarrierCategory::kLimit, int(ai), j, -1, -1, name("C_lim " + robot + "/" + l.joint_name + " q_max")});
          }
          specs.push_back({RowKind::kJointVelMin, BarrierCategory::kLimit, int(ai), j, -1, -1, name("C_lim " + robot + "/" + l.joint_name + " -qd_max")});
          specs.push_back({RowKind::kJointVelMax, BarrierCategory::kLimit, int(ai), j, -1, -1, name("C_lim " + robot + "/" + l.joint_name + " +qd_max")});
        }
      }
      if (s.manipulability_min > 0.0)
        specs.push_back({RowKind::kManipulability, BarrierCategory::kLimit, int(ai), -1, -1, -1, name("C_lim " + robot + " manipulability")});
      if (level == FilterLevel::kTorque && std::isfinite(s.task_force_max_N))
        for (int k = 0; k < 6; ++k)  // joint = 2·axis + side
          specs.push_back({RowKind::kTaskForce, BarrierCategory::kLimit, int(ai), k, -1, -1,
                           name("C_lim " + robot + " task force " + std::string("xyz").substr(static_cast<std::size_t>(k / 2), 1) + (k % 2 ? " max" : " min"))});
    }
    for (const auto& [i, j] : self_pairs)
      specs.push_back({RowKind::kPair, BarrierCategory::kSelf, -1, -1, i, j, name("C_self " + bodies[static_cast<std::size_t>(i)].name + " ~ " + bodies[static_cast<std::size_t>(j)].name)});
    for (std::size_t bi = 0; bi < bodies.size(); ++bi) {
      const CollisionBody& b = bodies[bi];
      // Table rows per capsule end point: min over the ends is not smooth when the capsule turns
      // through parallel to the table (the deepest end switches), two smooth rows are equivalent.
      if (env.table && b.link >= 1) {
        const bool two = (b.shape.b - b.shape.a).norm() > 0.0;
        specs.push_back({RowKind::kTable, BarrierCategory::kEnvironment, -1, 0, -1, int(bi), name("C_env table ~ " + b.name + (two ? " (end a)" : ""))});
        if (two) specs.push_back({RowKind::kTable, BarrierCategory::kEnvironment, -1, 1, -1, int(bi), name("C_env table ~ " + b.name + " (end b)")});
      }
      // Obstacle rows: the capsule, plus its two end spheres. When the capsule lies parallel to a
      // facet the capsule's witness is the middle of the overlap, whose rate is the mean of the
      // ends'; the end rows keep each end from dipping while the other rises.
      if (b.link >= 2)
        for (std::size_t k = 0; k < env.obstacles.size(); ++k) {
          specs.push_back({RowKind::kObstacle, BarrierCategory::kEnvironment, -1, -1, int(k), int(bi), name("C_env " + env.obstacle_names[k] + " ~ " + b.name)});
          if ((b.shape.b - b.shape.a).norm() > 0.0) {
            specs.push_back({RowKind::kObstacle, BarrierCategory::kEnvironment, -1, 0, int(k), int(bi), name("C_env " + env.obstacle_names[k] + " ~ " + b.name + " (end a)")});
            specs.push_back({RowKind::kObstacle, BarrierCategory::kEnvironment, -1, 1, int(k), int(bi), name("C_env " + env.obstacle_names[k] + " ~ " + b.name + " (end b)")});
          }
        }
      if (b.link >= 1)
        for (std::size_t k = 0; k < env.moving.size(); ++k)
          specs.push_back({RowKind::kMoving, BarrierCategory::kEnvironment, -1, -1, int(k), int(bi), name("C_env " + env.moving[k].name + " ~ " + b.name)});
    }
    if (env.workspace_enabled)
      for (std::size_t ai = 0; ai < arms.size(); ++ai)
        for (int f = 0; f < 6; ++f)
          specs.push_back({RowKind::kWorkspace, BarrierCategory::kEnvironment, int(ai), f, -1, -1,
                           name("C_env workspace " + std::string("xyz").substr(static_cast<std::size_t>(f % 3), 1) + (f < 3 ? "_min ~ " : "_max ~ ") + cell.robots[ai].name + " tcp")});
    if (static_cast<int>(specs.size()) > s.max_rows)
      throw Error(ErrorCode::kCapacity, "filter: " + std::to_string(specs.size()) + " barrier rows exceed max_rows = " + std::to_string(s.max_rows));
    if (s.max_semantic_rows < 0) throw Error(ErrorCode::kInvalidArgument, "filter: max_semantic_rows must be >= 0");
    first_semantic_name = static_cast<int>(names.size());
    for (std::size_t ai = 0; ai < cell.robots.size(); ++ai) held_table_names.push_back("held_above_table(" + cell.robots[ai].name + ".held_object)");
    for (int k = 0; k < s.max_semantic_rows; ++k) {
      names.emplace_back();
      names.back().reserve(96);  // filled per step by assign() within this capacity
    }
    const int m = static_cast<int>(specs.size()) + s.max_semantic_rows;
    rows = RowSet(m, n);
    to_map.assign(static_cast<std::size_t>(m), 0);
    l = Eigen::VectorXd::Zero(m);
    u = Eigen::VectorXd::Constant(m, kInf);
    soft_rho = Eigen::VectorXd::Constant(m, s.soft_rho);
    qp::Settings qs;
    qs.max_iterations = s.qp_max_iterations;
    hard = qp::DenseQpSolver(n, m, 0, qs);
    soft = qp::DenseQpSolver(n, m, m, qs);
    result = qp::Result(n, m);
    warm_rows.assign(static_cast<std::size_t>(m), qp::ActiveSide::kInactive);
    warm_bounds.assign(static_cast<std::size_t>(n), qp::ActiveSide::kInactive);
    have_warm = false;
    diag.active.clear();
    diag.active.reserve(static_cast<std::size_t>(m));
  }

  // --- per-step pieces ---------------------------------------------------------------------------

  // row[off_arm + k] += sign · n · (z_k × (p − o_k)) over the joints moving `link`, evaluated as
  // the pairing of the joint twist (z_k, o_k × z_k) with the wrench (p × n, n):
  //   n · (z_k × (p − o_k)) = z_k · (p × n) + (o_k × z_k) · n.
  void add_point_gradient(const ArmWork& a, int link, const Vec3& p, const Vec3& nrm, double sign, Eigen::VectorXd& row) const noexcept {
    const Vec3 mom = sign * p.cross(nrm), force = sign * nrm;
    const double w[6] = {mom[0], mom[1], mom[2], force[0], force[1], force[2]};
    double* out = row.data() + a.offset;
    const double* mask = a.link_mask.data() + static_cast<Eigen::Index>(link) * a.dof;
    switch (a.dof) {  // the joint loop vectorises with the dof known at compile time
      case 6: twist_pairing<6>(a.zwT.data(), mask, w, out, 6); break;
      case 7: twist_pairing<7>(a.zwT.data(), mask, w, out, 7); break;
      default: twist_pairing<0>(a.zwT.data(), mask, w, out, a.dof); break;
    }
  }
  // out[k] += mask[k] · Σ_i zwT(k, i) w_i over the joints k (D = dof at compile time, 0: run time):
  // a fixed-size D×6 matrix-vector product, which Eigen vectorises down zwT's contiguous columns.
  template <int D>
  static void twist_pairing(const double* zwT, const double* mask, const double (&w)[6], double* out, int dof_rt) noexcept {
    if constexpr (D > 0) {
      (void)dof_rt;
      using VecD = Eigen::Matrix<double, D, 1>;
      const VecD acc = Eigen::Map<const Eigen::Matrix<double, D, 6>>(zwT).lazyProduct(Eigen::Map<const Vector6d>(w));
      Eigen::Map<VecD>(out) += Eigen::Map<const VecD>(mask).cwiseProduct(acc);
    } else {
      for (int k = 0; k < dof_rt; ++k) {
        double acc = zwT[k] * w[0];
        for (int i = 1; i < 6; ++i) acc += zwT[i * dof_rt + k] * w[i];
        out[k] += mask[k] * acc;
      }
    }
  }

  // The joint twists of arm `a` from its current kinematics (after forward_kinematics).
  static void update_twists(ArmWork& a) noexcept {
    const Data& d = *a.data;
    for (int k = 0; k < a.dof; ++k) {
      const auto K = static_cast<std::size_t>(k);
      const Vec3 m = d.p[K].cross(d.axis[K]);
      for (int i = 0; i < 3; ++i) {
        a.zwT(k, i) = d.axis[K][i];
        a.zwT(k, 3 + i) = m[i];
      }
    }
  }

  // Yoshikawa manipulability of the TCP Jacobian J (6×dof, from kinematics d), w = √det(J Jᵀ),
  // and its gradient into a.wgrad:  ∂w/∂q_k = w · tr(J⁺ ∂J/∂q_k),  J⁺ = Jᵀ(J Jᵀ)⁻¹, with the
  // closed-form derivative of the geometric Jacobian's column i (revolute joints, TCP point p):
  //   joint k moves joint i:   ∂z_i = z_k × z_i,  ∂(z_i × (p − o_i)) = ∂z_i × (p − o_i) + z_i × (z_k × (p − o_i))
  //   otherwise (k after i):   ∂z_i = 0,          ∂(z_i × (p − o_i)) = z_i × (z_k × (p − o_k)).
  // Returns 0 with a zero gradient at (numerical) singularity.
  double manipulability(ArmWork& a, const Data& d, const Matrix6Xd& J, const Vec3& p) const noexcept {
    a.wgrad.setZero();
    Matrix6d JJt;
    JJt.noalias() = J * J.transpose();
    const Eigen::LDLT<Matrix6d> ldlt(JJt);
    const double det = ldlt.vectorD().prod();
    if (!(det > 0.0) || !std::isfinite(det)) return 0.0;
    const double w = std::sqrt(det);
    a.Jplus.noalias() = J.transpose() * ldlt.solve(Matrix6d::Identity());
    const std::uint64_t on_path = a.ancestors[static_cast<std::size_t>(a.model->frames()[static_cast<std::size_t>(a.tcp)].link)];
    for (int k = 0; k < a.dof; ++k) {
      if (!((on_path >> k) & 1u)) continue;
      const auto K = static_cast<std::size_t>(k);
      const Vec3& zk = d.axis[K];
      double tr = 0.0;
      for (int i = 0; i < a.dof; ++i) {
        if (!((on_path >> i) & 1u)) continue;
        const auto I = static_cast<std::size_t>(i);
        const Vec3& zi = d.axis[I];
        Vec3 dv, dw;
        if ((a.ancestors[I] >> k) & 1u) {
          dw = zk.cross(zi);
          const Vec3 r = p - d.p[I];
          dv = dw.cross(r) + zi.cross(zk.cross(r));
        } else {
          dw.setZero();
          dv = zi.cross(zk.cross(p - d.p[K]));
        }
        tr += a.Jplus.row(i).head<3>().dot(dv) + a.Jplus.row(i).tail<3>().dot(dw);
      }
      a.wgrad[k] = w * tr;
    }
    return w;
  }

  double point_bias(const ArmWork& a, int link, const Vec3& p, const Vec3& nrm) const noexcept {
    return nrm.dot(point_bias_acceleration(*a.model, *a.data, link, p).head<3>());
  }

  // An audit of a solve reported as solved: its bounds (the torque or velocity limits) and rows
  // (relaxed by non-negative slacks) hold to a tolerance relative to their scale. Defence in
  // depth: the dense solver once reported infeasible soft problems as solved (fixed in
  // src/qp/dense_qp.cpp); whatever a solver reports, a command outside its limits is never sent.
  bool solution_holds(int m, bool velocity_relaxed_bounds) const noexcept {
    const auto x = result.x();
    if (!x.allFinite()) return false;
    const Eigen::VectorXd& lo = velocity_relaxed_bounds ? lb_vel : lb;
    const Eigen::VectorXd& hi = velocity_relaxed_bounds ? ub_vel : ub;
    for (int j = 0; j < n; ++j) {
      const double tol = 1e-9 * (1.0 + std::abs(lo[j]) + std::abs(hi[j]));
      if (x[j] < lo[j] - tol || x[j] > hi[j] + tol) return false;
    }
    double scale = 1.0;
    for (int r = 0; r < m; ++r)
      if (std::isfinite(l[r])) scale = std::max(scale, std::abs(l[r]));
    const auto sl = result.slack();
    for (Eigen::Index r = 0; r < sl.size(); ++r)
      if (sl[r] < -1e-9 * scale) return false;
    return result.primal_residual <= 1e-7 * scale;
  }

  // Writes a row from ∂h/∂q (in grad), h, ḣ offset terms and the second-order bias.
  //   velocity: grad·u ≥ −γ h − hdot_extra
  //   torque:   grad M⁻¹ Γ ≥ −γ₂(ḣ + γ₁h) − γ₁ḣ − bias + grad M⁻¹ nle (− grad·q̈_corr)
  // At torque level the row is written as grad with the velocity terms of b, and marked: the
  // M⁻¹ parts are applied to all marked rows afterwards, run by run, in map_torque_rows().
  void emit(int r, BarrierCategory c, double h, double hdot_extra, double bias, const Eigen::VectorXd& qd) noexcept {
    const ClassK& k = s.class_k[static_cast<std::size_t>(c)];
    double* dst = rows.A.data() + r;
    const Eigen::Index ld = rows.A.outerStride();
    if (level == FilterLevel::kVelocity) {
      rows.b[r] = -k.gamma * h - hdot_extra;
    } else {
      const double hdot = grad.dot(qd) + hdot_extra;
      rows.b[r] = -k.gamma2 * (hdot + k.gamma1 * h) - k.gamma1 * hdot - bias;
      to_map[static_cast<std::size_t>(r)] = 1;
    }
    // copy, and leave grad zero for the next row (build_rows' invariant)
    double* g = grad.data();
    for (int j = 0; j < n; ++j, dst += ld) {
      *dst = g[j];
      g[j] = 0.0;
    }
  }

  // Rows [r, r + len) of arm a's columns: A ← G M⁻¹ in place, b += (G M⁻¹) nle − G q̈_corr.
  // Row by row with every operand in registers; the loop over rows vectorises (each column of A is
  // contiguous). D = dof at compile time (0: run-time dof).
  template <int D>
  void map_block(const ArmWork& a, int r, int len) noexcept {
    const int dof = D > 0 ? D : a.dof;
    constexpr int kCap = D > 0 ? D : 64;
    double Mi[kCap][kCap], nle[kCap], qc[kCap];
    double* col[kCap];
    for (int k = 0; k < dof; ++k) {
      for (int c = 0; c < dof; ++c) Mi[k][c] = a.Minv(k, c);
      nle[k] = a.data->nle[k];
      qc[k] = a.qdd_corr[k];
      col[k] = rows.A.data() + (a.offset + k) * rows.A.outerStride() + r;
    }
    double* bb = rows.b.data() + r;
    for (int i = 0; i < len; ++i) {
      double g[kCap];
      double rhs = 0.0;
      for (int k = 0; k < dof; ++k) {
        g[k] = col[k][i];
        rhs -= g[k] * qc[k];
      }
      for (int c = 0; c < dof; ++c) {
        double acc = 0.0;
        for (int k = 0; k < dof; ++k) acc += g[k] * Mi[k][c];
        col[c][i] = acc;
        rhs += acc * nle[c];
      }
      bb[i] += rhs;
    }
  }

  // Torque level, after every row is built: for each maximal run of rows marked by emit and each
  // arm, with G the run's gradient block,  b += G M⁻¹ nle − G q̈_corr  and  A ← G M⁻¹.
  void map_torque_rows() noexcept {
    const int m = rows.size;
    for (int r = 0; r < m;) {
      if (!to_map[static_cast<std::size_t>(r)]) {
        ++r;
        continue;
      }
      int e = r;
      while (e < m && to_map[static_cast<std::size_t>(e)]) to_map[static_cast<std::size_t>(e++)] = 0;
      const int len = e - r;
      for (ArmWork& a : arms) {
        switch (a.dof) {
          case 6: map_block<6>(a, r, len); break;
          case 7: map_block<7>(a, r, len); break;
          default: map_block<0>(a, r, len); break;
        }
      }
      r = e;
    }
  }

  double body_radius(int body) const noexcept { return bodies[static_cast<std::size_t>(body)].shape.radius; }

  // Far field: when the bounding spheres of two shapes are farther apart than
  // s.far_field_distance_m, the row is written for the bounding spheres instead of the shapes.
  // Each sphere is centred on a material point of its body (a capsule's axis midpoint, an
  // obstacle's centroid), so h_ff = ‖c_b − c_a‖ − R_a − R_b is a smooth barrier with h_ff ≤ h:
  // keeping h_ff ≥ 0 keeps the shapes apart, and the switch to the exact row at the cut-off raises
  // h (the constraint only loosens). Saves the exact query (GJK for polytopes) on far pairs.
  // Returns true and fills `r` (witnesses on the axis-offset surfaces, normal from a to b) when
  // the pair is in the far field.
  bool far_field(const Vec3& ca, double Ra, double radius_a, const Vec3& cb, double Rb, double radius_b,
                 geometry::DistanceResult& r) const noexcept {
    const Vec3 dv = cb - ca;
    const double dist = dv.norm();
    const double gap = dist - Ra - Rb;
    if (!(gap > far_cutoff()) || !(dist > 0.0)) return false;
    r.normal = dv / dist;
    r.distance = gap;
    r.point_a = ca + radius_a * r.normal;
    r.point_b = cb - radius_b * r.normal;
    r.status = geometry::QueryStatus::kOk;
    return true;
  }
  double far_cutoff() const noexcept {
    // beyond the exact-drift range, so far rows never need the witness-sliding term
    if (!(s.far_field_distance_m > 0.0)) return kInf;
    return std::max(s.far_field_distance_m, s.exact_drift_distance_m) + std::max(s.margin_self_m, s.margin_env_m);
  }
  static Vec3 capsule_center(const geometry::Capsule& c) noexcept { return 0.5 * (c.a + c.b); }
  static double capsule_bound(const geometry::Capsule& c) noexcept { return 0.5 * (c.b - c.a).norm() + c.radius; }

  // Collision bodies in world coordinates from each arm's current (ahead = false) or
  // drift-shifted (ahead = true) kinematics.
  void update_bodies(std::vector<geometry::Capsule>& out, bool ahead) noexcept {
    for (std::size_t i = 0; i < bodies.size(); ++i) {
      const CollisionBody& b = bodies[i];
      const ArmWork& a = arms[static_cast<std::size_t>(b.arm)];
      const Data& d = ahead ? *a.ahead : *a.data;
      out[i].a = to_world(d, b.link, b.shape.a);
      out[i].b = to_world(d, b.link, b.shape.b);
      out[i].radius = b.shape.radius;
      if (!ahead) {
        world_center[i] = capsule_center(out[i]);
        world_bound[i] = capsule_bound(out[i]);
      }
    }
  }

  // Fills the rows; returns false if a geometry query failed (non-finite).
  bool build_rows(const Eigen::VectorXd& q, const Eigen::VectorXd& qd) noexcept {
    rows.clear();
    std::fill(to_map.begin(), to_map.end(), std::uint8_t{0});
    bool ok = true;
    grad.setZero();  // and zero again after each row's emit(): the rows below only add into it
    for (const RowSpec& sp : specs) {
      double h = 0.0, extra = 0.0, bias = 0.0;
      bool disabled = false;  // a row that cannot bind (b = −∞), kept so the row layout is fixed
      switch (sp.kind) {
        case RowKind::kJointPosMin:
        case RowKind::kJointPosMax:
        case RowKind::kJointVelMin:
        case RowKind::kJointVelMax: {
          const ArmWork& a = arms[static_cast<std::size_t>(sp.arm)];
          const JointLimits& lim = a.model->link(sp.joint).limits;
          const int col = a.offset + sp.joint;
          if (sp.kind == RowKind::kJointPosMin) {
            h = q[col] - lim.position_min;
            grad[col] = 1.0;
          } else if (sp.kind == RowKind::kJointPosMax) {
            h = lim.position_max - q[col];
            grad[col] = -1.0;
          } else {
            // First-order barrier on the velocity: h = q̇_max ∓ q̇, ḣ = ∓q̈ — written as a
            // relative-degree-one row directly (not through the HOCBF helper).
            const double sign = sp.kind == RowKind::kJointVelMin ? 1.0 : -1.0;
            h = lim.velocity_max + sign * qd[col];
            const ClassK& k = s.class_k[static_cast<std::size_t>(BarrierCategory::kLimit)];
            const int r = rows.push(sp.category, sp.name, h);
            // sign · (M⁻¹(Γ − nle))_j ≥ −γ h
            rows.A.row(r).segment(a.offset, a.dof).noalias() = sign * a.Minv.row(sp.joint);
            rows.b[r] = -k.gamma * h + sign * (a.Minv.row(sp.joint).dot(a.data->nle) - a.qdd_corr[sp.joint]);
            continue;
          }
          break;
        }
        case RowKind::kTaskForce: {
          // F = J̄ᵀ(Γ − nle): ±F_axis ≤ F_max as rows ±J̄ᵀ_axis Γ ≥ −F_max ± J̄ᵀ_axis nle
          const ArmWork& a = arms[static_cast<std::size_t>(sp.arm)];
          const int axis = sp.joint / 2;
          const double sign = sp.joint % 2 ? -1.0 : 1.0;
          const auto jb = a.data->Jbar.col(axis);  // n×1: column of J̄ = row of J̄ᵀ
          const double f_now = jb.dot(last_safe.segment(a.offset, a.dof) - a.data->nle);
          const int r = rows.push(sp.category, sp.name, s.task_force_max_N + sign * f_now);
          for (int c = 0; c < a.dof; ++c) rows.A(r, a.offset + c) = sign * jb[c];
          rows.b[r] = -s.task_force_max_N + sign * jb.dot(a.data->nle);
          continue;
        }
        case RowKind::kPair: {
          const CollisionBody &A = bodies[static_cast<std::size_t>(sp.body_a)], &B = bodies[static_cast<std::size_t>(sp.body_b)];
          const geometry::Capsule &wa = world[static_cast<std::size_t>(sp.body_a)], &wb = world[static_cast<std::size_t>(sp.body_b)];
          geometry::DistanceResult r;
          const auto ia = static_cast<std::size_t>(sp.body_a), ib = static_cast<std::size_t>(sp.body_b);
          if (!far_field(world_center[ia], world_bound[ia], wa.radius, world_center[ib], world_bound[ib], wb.radius, r))
            r = geometry::distance(wa, wb);
          if (!r.ok()) {
            ok = false;
            break;
          }
          h = r.distance - s.margin_self_m;
          const ArmWork &aa = arms[static_cast<std::size_t>(A.arm)], &ab = arms[static_cast<std::size_t>(B.arm)];
          // Witnesses on the capsule axes (material points of the links): the same first-order
          // rate as the surface witnesses, and an exact second-order term for spheres/planes.
          const Vec3 pb = r.point_b + body_radius(sp.body_b) * r.normal, pa = r.point_a - body_radius(sp.body_a) * r.normal;
          add_point_gradient(ab, B.link, pb, r.normal, 1.0, grad);
          add_point_gradient(aa, A.link, pa, r.normal, -1.0, grad);
          if (level == FilterLevel::kTorque) {
            bias = point_bias(ab, B.link, pb, r.normal) - point_bias(aa, A.link, pa, r.normal);
            // The full drift term q̇ᵀ∇²h q̇ includes the motion of the witness points along the
            // capsules and the turning of the normal, which the point term above leaves out:
            // take it as a directional difference of ḣ along the drift, q → q + ε q̇, unless a
            // witness feature switches inside ε (then the point term stands).
            const geometry::DistanceResult re = h < s.exact_drift_distance_m
                ? geometry::distance(world_eps[static_cast<std::size_t>(sp.body_a)], world_eps[static_cast<std::size_t>(sp.body_b)])
                : geometry::DistanceResult{0.0, {}, {}, Vec3::UnitZ(), geometry::QueryStatus::kInvalidShape, 0};
            if (re.ok() && (re.point_a - r.point_a).norm() < 1e-4 && (re.point_b - r.point_b).norm() < 1e-4) {
              const Vec3 pbe = re.point_b + body_radius(sp.body_b) * re.normal, pae = re.point_a - body_radius(sp.body_a) * re.normal;
              const double hdot_eps = re.normal.dot(point_velocity(*ab.model, *ab.ahead, B.link, pbe).head<3>() -
                                                    point_velocity(*aa.model, *aa.ahead, A.link, pae).head<3>());
              bias = (hdot_eps - grad.dot(qd)) / kDriftEps;
            }
          }
          break;
        }
        case RowKind::kTable:
        case RowKind::kObstacle:
        case RowKind::kMoving: {
          const CollisionBody& B = bodies[static_cast<std::size_t>(sp.body_b)];
          geometry::Capsule cap = world[static_cast<std::size_t>(sp.body_b)];
          geometry::Capsule cap_eps = world_eps[static_cast<std::size_t>(sp.body_b)];
          if (sp.kind == RowKind::kObstacle && sp.joint >= 0) {
            // An end-sphere row guards the capsule's ends while its closest feature switches;
            // when the whole capsule is in the far field its segment row (the capsule's bounding
            // sphere, which contains both end spheres) already covers them: the row is disabled.
            const geometry::ConvexPolytope& ob = env.obstacles[static_cast<std::size_t>(sp.body_a)];
            geometry::DistanceResult rf;
            const auto ib = static_cast<std::size_t>(sp.body_b);
            if (far_field(ob.centroid(), obstacle_radius[static_cast<std::size_t>(sp.body_a)], 0.0, world_center[ib], world_bound[ib], cap.radius, rf)) {
              h = rf.distance - s.margin_env_m;
              disabled = true;
              break;
            }
          }
          if (sp.kind == RowKind::kObstacle && sp.joint >= 0) {  // one end sphere of the capsule
            cap.a = cap.b = sp.joint == 0 ? cap.a : cap.b;
            cap_eps.a = cap_eps.b = sp.joint == 0 ? cap_eps.a : cap_eps.b;
          }
          geometry::DistanceResult r;
          Vec3 v_obs = Vec3::Zero();
          if (sp.kind == RowKind::kTable) {
            const Vec3& end = sp.joint == 0 ? cap.a : cap.b;
            r.distance = end.z() - cell.table_height - cap.radius;
            r.normal = Vec3::UnitZ();
            r.point_b = end - cap.radius * r.normal;
            r.point_a = r.point_b - r.distance * r.normal;
            r.status = geometry::QueryStatus::kOk;
          } else if (sp.kind == RowKind::kObstacle) {
            const geometry::ConvexPolytope& ob = env.obstacles[static_cast<std::size_t>(sp.body_a)];
            if (!far_field(ob.centroid(), obstacle_radius[static_cast<std::size_t>(sp.body_a)], 0.0, capsule_center(cap), capsule_bound(cap),
                           cap.radius, r))
              r = geometry::distance(ob, cap);
          } else {
            const MovingObstacle& mo = env.moving[static_cast<std::size_t>(sp.body_a)];
            r = geometry::distance(mo.sphere, cap);
            v_obs = mo.velocity;
          }
          if (!r.ok()) {
            ok = false;
            break;
          }
          h = r.distance - s.margin_env_m;
          const ArmWork& ab = arms[static_cast<std::size_t>(B.arm)];
          const Vec3 pb = r.point_b + body_radius(sp.body_b) * r.normal;
          add_point_gradient(ab, B.link, pb, r.normal, 1.0, grad);
          extra = -r.normal.dot(v_obs);  // the obstacle's own motion: ḣ gains −nᵀ v_obs
          if (level == FilterLevel::kTorque) {
            bias = point_bias(ab, B.link, pb, r.normal);
            // table rows are exact (constant normal, axis point); far rows keep the point term
            if (sp.kind != RowKind::kTable && h < s.exact_drift_distance_m) {
              // full drift term by a directional difference of ḣ, as for the pair rows
              const geometry::Capsule& ce = cap_eps;
              geometry::DistanceResult re;
              if (sp.kind == RowKind::kObstacle) {
                re = geometry::distance(env.obstacles[static_cast<std::size_t>(sp.body_a)], ce);
              } else {
                geometry::Sphere moved = env.moving[static_cast<std::size_t>(sp.body_a)].sphere;
                moved.center += kDriftEps * v_obs;
                re = geometry::distance(moved, ce);
              }
              if (re.ok() && (re.point_a - r.point_a).norm() < 1e-4 && (re.point_b - r.point_b).norm() < 1e-4) {
                const Vec3 pbe = re.point_b + body_radius(sp.body_b) * re.normal;
                const double hdot_eps = re.normal.dot(point_velocity(*ab.model, *ab.ahead, B.link, pbe).head<3>() - v_obs);
                bias = (hdot_eps - (grad.dot(qd) + extra)) / kDriftEps;
              }
            }
          }
          break;
        }
        case RowKind::kManipulability: {
          ArmWork& a = arms[static_cast<std::size_t>(sp.arm)];
          const Vec3 p = a.data->frame[static_cast<std::size_t>(a.tcp)].translation();
          const double w = manipulability(a, *a.data, a.J, p);
          h = w - s.manipulability_min;
          grad.segment(a.offset, a.dof) = a.wgrad;
          if (level == FilterLevel::kTorque && w > 0.0) {
            // drift q̇ᵀ∇²w q̇ by a directional difference of ∇w along q → q + ε q̇
            const double dot0 = a.wgrad.dot(qd.segment(a.offset, a.dof));
            const Matrix6Xd& Je = frame_jacobian(*a.model, *a.ahead, a.tcp);
            const double we = manipulability(a, *a.ahead, Je, a.ahead->frame[static_cast<std::size_t>(a.tcp)].translation());
            if (we > 0.0) bias = (a.wgrad.dot(qd.segment(a.offset, a.dof)) - dot0) / kDriftEps;
          }
          break;
        }
        case RowKind::kWorkspace: {
          const ArmWork& a = arms[static_cast<std::size_t>(sp.arm)];
          const Vec3 p = a.data->frame[static_cast<std::size_t>(a.tcp)].translation();
          const int axis = sp.joint % 3;
          const bool lower = sp.joint < 3;
          Vec3 nrm = Vec3::Zero();
          nrm[axis] = lower ? 1.0 : -1.0;
          h = lower ? p[axis] - env.workspace_min[axis] : env.workspace_max[axis] - p[axis];
          const int link = a.model->frames()[static_cast<std::size_t>(a.tcp)].link;
          add_point_gradient(a, link, p, nrm, 1.0, grad);
          if (level == FilterLevel::kTorque) bias = point_bias(a, link, p, nrm);
          break;
        }
      }
      if (!ok) return false;
      if (disabled) {
        const int r = rows.push(sp.category, sp.name, h);  // zero row
        if (r < 0) return false;
        rows.b[r] = -kInf;
        continue;
      }
      const int r = rows.push(sp.category, sp.name, h, /*zero_row=*/false);  // emit writes all of it
      if (r < 0) return false;
      // w(q) is strongly curved near a singularity: its row acts 1 % of w_min inside the boundary
      // so that the discrete-time (sampled) error stays on the safe side; h reports w − w_min.
      double h_row = h;
      if (sp.kind == RowKind::kManipulability) h_row = h - 0.01 * s.manipulability_min;
      else if (sp.category == BarrierCategory::kSelf || sp.category == BarrierCategory::kEnvironment) h_row = h - s.geometric_robustness_m;
      emit(r, sp.category, h_row, extra, bias, qd);
    }
    build_semantic_rows(qd);
    if (level == FilterLevel::kTorque) map_torque_rows();
    return true;
  }

  // --- C_sem rows ------------------------------------------------------------------------------

  int push_semantic(double h, const char* rule_name, const char* detail) noexcept {
    const int k = diag.semantic_rows;
    if (k >= s.max_semantic_rows) {  // capacity exhausted: the rule is not enforced — say so
      ++diag.semantic_rows_dropped;
      return -1;
    }
    const int r = rows.push(BarrierCategory::kSemantic, static_cast<std::uint32_t>(first_semantic_name + k), h);
    if (r < 0) return -1;
    ++diag.semantic_rows;
    std::string& nm = names[static_cast<std::size_t>(first_semantic_name + k)];
    nm.assign("C_sem ");
    const std::size_t room = nm.capacity() > nm.size() ? nm.capacity() - nm.size() : 0;
    const std::size_t len = std::min(std::strlen(rule_name), room);
    nm.append(rule_name, len);
    const std::size_t room2 = nm.capacity() > nm.size() ? nm.capacity() - nm.size() : 0;
    nm.append(detail, std::min(std::strlen(detail), room2));
    return r;
  }

  bool subject_has_body(const semantics::Subject& sub, const CollisionBody& b) const noexcept {
    if (b.arm != sub.arm) return false;
    if (sub.kind == semantics::SubjectKind::kTool) return b.link == arms[static_cast<std::size_t>(b.arm)].dof - 1;
    if (sub.kind == semantics::SubjectKind::kLinks) return b.link < 64 && ((sub.links >> b.link) & 1u);
    return false;
  }

  // A distance row between a static region (shape A, world) and a point-attached body of arm
  // `arm_index`/`link` (the witness on B), with h = distance − margin. `radius_b` moves the
  // witness from B's surface onto its core (capsule axis); 0 for polytopes.
  // `r_eps` (torque level, may be null): the same query at q + ε q̇, for the exact drift term.
  void distance_row(const geometry::DistanceResult& r, const geometry::DistanceResult* r_eps, int arm_index, int link, double radius_b,
                    double margin, const Eigen::VectorXd& qd, const char* rule_name, const char* detail) noexcept {
    if (!r.ok()) return;
    const double h = r.distance - margin;
    const int row = push_semantic(h, rule_name, detail);
    if (row < 0) return;
    grad.setZero();
    const ArmWork& ab = arms[static_cast<std::size_t>(arm_index)];
    const Vec3 pb = r.point_b + radius_b * r.normal;
    add_point_gradient(ab, link, pb, r.normal, 1.0, grad);
    double bias = 0.0;
    if (level == FilterLevel::kTorque) {
      bias = point_bias(ab, link, pb, r.normal);
      if (r_eps && r_eps->ok() && h < s.exact_drift_distance_m && (r_eps->point_a - r.point_a).norm() < 1e-4 &&
          (r_eps->point_b - r.point_b).norm() < 1e-4) {
        const Vec3 pbe = r_eps->point_b + radius_b * r_eps->normal;
        const double hdot_eps = r_eps->normal.dot(point_velocity(*ab.model, *ab.ahead, link, pbe).head<3>());
        bias = (hdot_eps - grad.dot(qd)) / kDriftEps;
      }
    }
    // the row keeps a small robustness margin inside the rule's boundary; diagnostics report h
    emit(row, BarrierCategory::kSemantic, h - s.semantic_robustness_m, 0.0, bias, qd);
  }

  struct WeightedPoint {
    int link;
    Vec3 p;
    double w;
  };

  // A weighted sum of point velocities s = Σ wᵢ v(pᵢ) (a TCP or elbow speed: one point, w = 1; an
  // arm's momentum: the link CoMs weighted by their masses) bounded per world axis,
  // sign·s_axis ≤ v_allow: rows ∓(∂s/∂q̇) q̇ ≥ −v_allow (velocity level), or the relative-degree-one
  // barrier on h = v_allow ∓ s_axis (torque level).
  // v_allow_rate: d v_allow/dt when the bound itself changes with the motion (speed_near outside
  // its radius), entering the torque-level barrier as ḣ = v̇_allow − sign·ṡ_axis.
  void speed_rows(int arm_index, std::span<const WeightedPoint> pts, double v_allow, const char* rule_name,
                  double v_allow_rate = 0.0) noexcept {
    const ArmWork& a = arms[static_cast<std::size_t>(arm_index)];
    Vec3 vel = Vec3::Zero(), acc_bias = Vec3::Zero();
    for (const WeightedPoint& wp : pts) {
      vel += wp.w * point_velocity(*a.model, *a.data, wp.link, wp.p).head<3>();
      if (level == FilterLevel::kTorque) acc_bias += wp.w * point_bias_acceleration(*a.model, *a.data, wp.link, wp.p).head<3>();
    }
    static const char* detail[6] = {" (v_x+)", " (v_x-)", " (v_y+)", " (v_y-)", " (v_z+)", " (v_z-)"};
    for (int k = 0; k < 6; ++k) {
      const int axis = k / 2;
      const double sign = k % 2 ? -1.0 : 1.0;  // constrain sign·s_axis ≤ v_allow
      Vec3 e = Vec3::Zero();
      e[axis] = sign;
      const double h = v_allow - sign * vel[axis];
      const int row = push_semantic(h, rule_name, detail[k]);
      if (row < 0) return;
      grad.setZero();
      for (const WeightedPoint& wp : pts) add_point_gradient(a, wp.link, wp.p, e, wp.w, grad);  // grad·q̇ = sign·s_axis
      const ClassK& ck = s.class_k[static_cast<std::size_t>(BarrierCategory::kSemantic)];
      if (level == FilterLevel::kVelocity) {
        rows.A.row(row) = -grad.transpose();
        rows.b[row] = -v_allow;
      } else {
        // ḣ = −sign·ṡ_axis = −grad M⁻¹(Γ − nle) − sign·(Σ wᵢ J̇q̇ᵢ)_axis ≥ −γ (h − ε v_allow): the row
        // acts the fraction ε = semantic_speed_robustness of the bound inside it
        double rhs = -ck.gamma * (h - s.semantic_speed_robustness * v_allow) + sign * acc_bias[axis] - v_allow_rate;
        const double* g = grad.data() + a.offset;
        for (int c = 0; c < a.dof; ++c) {
          double acc = 0.0;
          for (int kk = 0; kk < a.dof; ++kk) acc += g[kk] * a.Minv(kk, c);
          rows.A(row, a.offset + c) = -acc;
          rhs -= acc * a.data->nle[c];
          rhs += g[c] * a.qdd_corr[c];
        }
        rows.b[row] = rhs;
      }
    }
  }

  // UR-style limits of the scene's SafetyLimits (normal or reduced set, by flag or trigger plane):
  // TCP speed, elbow speed (origin of the forearm link, link 2) and momentum (link CoMs with their
  // masses, tool included, plus a held object's mass at the TCP).
  void ur_limit_rows(const semantics::CompiledScene& scene, double speed_scale) noexcept {
    const int narms = static_cast<int>(std::min<std::size_t>(arms.size(), semantics::kMaxArms));
    std::array<Vec3, semantics::kMaxArms> tcp_p{};
    for (int a = 0; a < narms; ++a) tcp_p[static_cast<std::size_t>(a)] = tcp_pose[static_cast<std::size_t>(a)].translation();
    const semantics::ActiveLimits lim = semantics::active_limits(scene.limits, s.reduced_mode || (diag.scene_stale && stale_policy.force_reduced_limits),
                                                                 std::span<const Vec3>(tcp_p.data(), static_cast<std::size_t>(narms)));
    diag.reduced_mode = false;
    for (int a = 0; a < narms; ++a) {
      const semantics::LimitSet& L = lim.arm[static_cast<std::size_t>(a)];
      diag.reduced_mode = diag.reduced_mode || lim.reduced[static_cast<std::size_t>(a)];
      const ArmWork& aw = arms[static_cast<std::size_t>(a)];
      const int tcp_link = aw.model->frames()[static_cast<std::size_t>(aw.tcp)].link;
      const double inv_sqrt3 = 1.0 / std::sqrt(3.0);
      if (std::isfinite(L.tcp_speed_mps)) {
        const WeightedPoint wp{tcp_link, tcp_p[static_cast<std::size_t>(a)], 1.0};
        speed_rows(a, std::span<const WeightedPoint>(&wp, 1), L.tcp_speed_mps * speed_scale * inv_sqrt3, "tcp_speed_limit");
      }
      if (std::isfinite(L.elbow_speed_mps) && aw.dof > 2) {
        const WeightedPoint wp{2, aw.data->p[2], 1.0};
        speed_rows(a, std::span<const WeightedPoint>(&wp, 1), L.elbow_speed_mps * speed_scale * inv_sqrt3, "elbow_speed_limit");
      }
      if (std::isfinite(L.momentum_kgmps)) {
        std::array<WeightedPoint, 16> pts{};
        int np = 0;
        for (int j = 0; j < aw.dof && np < 15; ++j) pts[static_cast<std::size_t>(np++)] = {j, aw.data->com[static_cast<std::size_t>(j)], aw.model->compiled(j).mass};
        const int held = scene.held_object[static_cast<std::size_t>(a)];
        if (held >= 0 && held < scene.num_objects() && scene.objects()[static_cast<std::size_t>(held)].mass_kg > 0.0)
          pts[static_cast<std::size_t>(np++)] = {tcp_link, tcp_p[static_cast<std::size_t>(a)], scene.objects()[static_cast<std::size_t>(held)].mass_kg};
        speed_rows(a, std::span<const WeightedPoint>(pts.data(), static_cast<std::size_t>(np)), L.momentum_kgmps * speed_scale * inv_sqrt3,
                   "momentum_limit");
      }
    }
  }

  // Indices of the K vertices of `poly` with the smallest key(vertex), ascending; −1 where fewer
  // than K vertices have a finite key. Insertion into a fixed array: no allocation.
  template <int K, class Key>
  static std::array<int, K> smallest_vertices(const geometry::ConvexPolytope& poly, Key key) noexcept {
    std::array<double, K> best_d;
    std::array<int, K> best_v;
    best_d.fill(std::numeric_limits<double>::infinity());
    best_v.fill(-1);
    for (int v = 0; v < poly.num_vertices(); ++v) {
      const double d = key(poly.vertex(v));
      int slot = K - 1;
      if (!(d < best_d[static_cast<std::size_t>(slot)])) continue;
      while (slot > 0 && best_d[static_cast<std::size_t>(slot - 1)] > d) {
        best_d[static_cast<std::size_t>(slot)] = best_d[static_cast<std::size_t>(slot - 1)];
        best_v[static_cast<std::size_t>(slot)] = best_v[static_cast<std::size_t>(slot - 1)];
        --slot;
      }
      best_d[static_cast<std::size_t>(slot)] = d;
      best_v[static_cast<std::size_t>(slot)] = v;
    }
    return best_v;
  }

  // A held object is part of the arm for the table: its lowest vertices may touch the table but
  // not be pushed into it (the arm's own capsules have C_env table rows; the object it carries
  // would otherwise be driven into the table by a low target). h = z − table + kHeldTableContact:
  // an object is grasped from and placed onto the table, so contact (and the 2 mm by which a
  // modelled object may sit in it) is allowed, not the clearance the arm keeps. From the grasps.
  void held_table_rows(const semantics::CompiledScene& scene, const Eigen::VectorXd& qd) noexcept {
    const auto objects = scene.objects();
    const int narms = static_cast<int>(std::min<std::size_t>(arms.size(), semantics::kMaxArms));
    for (int a = 0; a < narms; ++a) {
      const int held = scene.held_object[static_cast<std::size_t>(a)];
      if (held < 0 || held >= static_cast<int>(objects.size())) continue;
      const ArmWork& aw = arms[static_cast<std::size_t>(a)];
      const int tcp_link = aw.model->frames()[static_cast<std::size_t>(aw.tcp)].link;
      const Iso3& T = tcp_pose[static_cast<std::size_t>(a)];
      const Iso3& Te = aw.ahead->frame[static_cast<std::size_t>(aw.tcp)];
      const geometry::ConvexPolytope& shape = objects[static_cast<std::size_t>(held)].shape;
      held_world = shape.transformed(T.linear(), T.translation());
      const bool torque = level == FilterLevel::kTorque;
      if (torque) held_world_eps = shape.transformed(Te.linear(), Te.translation());
      constexpr int kLowest = 4;
      const std::array<int, kLowest> low = smallest_vertices<kLowest>(held_world, [](const Vec3& p) { return p.z(); });
      static const char* detail[kLowest] = {" [lowest vertex 1]", " [lowest vertex 2]", " [lowest vertex 3]", " [lowest vertex 4]"};
      auto table_query = [&](const Vec3& p) {
        geometry::DistanceResult r;
        r.distance = p.z() - cell.table_height;
        r.normal = Vec3::UnitZ();
        r.point_b = p;
        r.point_a = Vec3(p.x(), p.y(), cell.table_height);
        r.status = geometry::QueryStatus::kOk;
        return r;
      };
      for (int c = 0; c < kLowest; ++c) {
        const int v = low[static_cast<std::size_t>(c)];
        if (v < 0) continue;
        const geometry::DistanceResult re = torque ? table_query(held_world_eps.vertex(v)) : geometry::DistanceResult{};
        constexpr double kHeldTableContact = 0.002;  // [m]
        distance_row(table_query(held_world.vertex(v)), torque ? &re : nullptr, a, tcp_link, 0.0, -kHeldTableContact, qd,
                     held_table_names[static_cast<std::size_t>(a)].c_str(), detail[c]);
      }
    }
  }

  void build_semantic_rows(const Eigen::VectorXd& qd) noexcept {
    diag.semantic_rows = 0;
    diag.semantic_rows_dropped = 0;
    diag.scene_stale = false;
    diag.scene_sequence = 0;
    if (!scene_buffer) return;
    const semantics::CompiledScene* scene = scene_buffer->acquire();
    diag.scene_stale = scene_buffer->is_stale();
    diag.scene_sequence = scene ? scene->sequence : 0;
    if (!scene) return;
    const double extra_margin = diag.scene_stale ? stale_policy.extra_margin_m : 0.0;
    const double speed_scale = diag.scene_stale ? stale_policy.speed_scale : 1.0;
    const int narms = static_cast<int>(std::min<std::size_t>(arms.size(), semantics::kMaxArms));
    for (int a = 0; a < narms; ++a) tcp_pose[static_cast<std::size_t>(a)] = arms[static_cast<std::size_t>(a)].data->frame[static_cast<std::size_t>(arms[static_cast<std::size_t>(a)].tcp)];
    ur_limit_rows(*scene, speed_scale);
    const auto objects = scene->objects();
    if (env.table) held_table_rows(*scene, qd);
    for (const semantics::CompiledRule& rule : scene->rules()) {
      const int arm = rule.subject.arm;
      if (arm < 0 || arm >= narms) continue;
      const ArmWork& aw = arms[static_cast<std::size_t>(arm)];
      const int tcp_link = aw.model->frames()[static_cast<std::size_t>(aw.tcp)].link;
      const char* rname = rule.name.data();
      const bool object_ok = rule.object >= 0 && rule.object < static_cast<int>(objects.size());
      const semantics::CompiledObject* obj = object_ok ? &objects[static_cast<std::size_t>(rule.object)] : nullptr;
      // the held object (subject of kHeldObject rules) in the world
      const bool held_subject = rule.subject.kind == semantics::SubjectKind::kHeldObject && rule.subject_object >= 0 &&
                                rule.subject_object < static_cast<int>(objects.size());
      const bool torque = level == FilterLevel::kTorque;
      const Iso3& T_eps = aw.ahead->frame[static_cast<std::size_t>(aw.tcp)];  // TCP at q + ε q̇ (torque level)
      if (held_subject) {
        const semantics::CompiledObject& ho = objects[static_cast<std::size_t>(rule.subject_object)];
        const Iso3& T = tcp_pose[static_cast<std::size_t>(arm)];
        held_world = ho.shape.transformed(T.linear(), T.translation());
        if (torque) held_world_eps = ho.shape.transformed(T_eps.linear(), T_eps.translation());
      }
      switch (rule.type) {
        case semantics::RuleType::kKeepOut:
        case semantics::RuleType::kNotAbove: {
          if (!obj || obj->held_by >= 0) break;
          const double margin = (rule.type == semantics::RuleType::kKeepOut ? rule.margin_m : 0.0) + extra_margin;
          geometry::Box prism;
          if (rule.type == semantics::RuleType::kNotAbove) {
            // the vertical prism over the footprint (its AABB, inflated by the margin), from the
            // object's bottom to 3 m above its top
            const Vec3 lo(obj->aabb_min.x() - rule.margin_m, obj->aabb_min.y() - rule.margin_m, obj->aabb_min.z());
            const Vec3 hi(obj->aabb_max.x() + rule.margin_m, obj->aabb_max.y() + rule.margin_m, obj->aabb_max.z() + 3.0);
            prism.center = 0.5 * (lo + hi);
            prism.half_extents = 0.5 * (hi - lo);
          }
          if (held_subject) {
            const bool keep_out = rule.type == semantics::RuleType::kKeepOut;
            const geometry::DistanceResult r = keep_out ? geometry::distance(obj->shape, held_world) : geometry::distance(prism, held_world);
            geometry::DistanceResult re;
            if (torque) re = keep_out ? geometry::distance(obj->shape, held_world_eps) : geometry::distance(prism, held_world_eps);
            distance_row(r, torque ? &re : nullptr, arm, tcp_link, 0.0, margin, qd, rname, " [held]");
            // Plus the held object's nearest vertices as point rows: when a face of the held object
            // lies parallel to the region's face, the hull witness is the middle of the contact
            // and moves with the mean of its corners; the vertex rows keep each corner out.
            constexpr int kNearest = 4;
            const std::array<int, kNearest> best_v = smallest_vertices<kNearest>(held_world, [&](const Vec3& p) {
              const geometry::Sphere pt{p, 0.0};
              const geometry::DistanceResult rv = keep_out ? geometry::distance(obj->shape, pt) : geometry::distance(prism, pt);
              return rv.ok() ? rv.distance : std::numeric_limits<double>::infinity();
            });
            static const char* corner[kNearest] = {" [held corner 1]", " [held corner 2]", " [held corner 3]", " [held corner 4]"};
            for (int c = 0; c < kNearest; ++c) {
              if (best_v[static_cast<std::size_t>(c)] < 0) continue;
              const geometry::Sphere pt{held_world.vertex(best_v[static_cast<std::size_t>(c)]), 0.0};
              geometry::DistanceResult re;
              if (torque) {
                const geometry::Sphere pe{held_world_eps.vertex(best_v[static_cast<std::size_t>(c)]), 0.0};
                re = keep_out ? geometry::distance(obj->shape, pe) : geometry::distance(prism, pe);
              }
              distance_row(keep_out ? geometry::distance(obj->shape, pt) : geometry::distance(prism, pt), torque ? &re : nullptr, arm, tcp_link,
                           0.0, margin, qd, rname, corner[c]);
            }
          } else {
            for (std::size_t bi = 0; bi < bodies.size(); ++bi) {
              const CollisionBody& b = bodies[bi];
              if (!subject_has_body(rule.subject, b)) continue;
              const bool keep_out = rule.type == semantics::RuleType::kKeepOut;
              const geometry::DistanceResult r = keep_out ? geometry::distance(obj->shape, world[bi]) : geometry::distance(prism, world[bi]);
              geometry::DistanceResult re;
              if (torque) re = keep_out ? geometry::distance(obj->shape, world_eps[bi]) : geometry::distance(prism, world_eps[bi]);
              distance_row(r, torque ? &re : nullptr, arm, b.link, b.shape.radius, margin, qd, rname, b.name.c_str() + b.name.find('/'));
            }
          }
          break;
        }
        case semantics::RuleType::kKeepUpright: {
          if (!held_subject) break;
          const semantics::CompiledObject& ho = objects[static_cast<std::size_t>(rule.subject_object)];
          const Vec3 u = tcp_pose[static_cast<std::size_t>(arm)].linear() * ho.up_axis;  // world up axis of the object
          const Vec3 z = Vec3::UnitZ();
          const double h = u.dot(z) - std::cos(rule.max_tilt_rad);
          const int row = push_semantic(h, rname, " [tilt]");
          if (row < 0) break;
          // ḣ = (ω × u)·z = ω·(u × z), ω = Σ z_k q̇_k over the TCP link's joints
          const Vec3 w = u.cross(z);
          grad.setZero();
          const Data& d = *aw.data;
          for (int k = tcp_link; k >= 0; k = aw.model->compiled(k).parent) grad[aw.offset + k] = d.axis[static_cast<std::size_t>(k)].dot(w);
          double bias = 0.0;
          if (level == FilterLevel::kTorque) {
            const Vec3& om = d.omega[static_cast<std::size_t>(tcp_link)];
            const Vec3 alpha_b = point_bias_acceleration(*aw.model, d, tcp_link, tcp_pose[static_cast<std::size_t>(arm)].translation()).tail<3>();
            bias = z.dot(om.cross(om.cross(u))) + alpha_b.dot(w);  // ḧ at q̈ = 0
          }
          emit(row, BarrierCategory::kSemantic, h, 0.0, bias, qd);
          break;
        }
        case semantics::RuleType::kSpeedNear: {
          if (!obj) break;
          const Vec3 p = tcp_pose[static_cast<std::size_t>(arm)].translation();
          const geometry::DistanceResult r = geometry::distance(obj->shape, geometry::Sphere{p, 0.0});
          if (!r.ok()) break;
          const double v = rule.v_max_mps * speed_scale + s.speed_blend_per_m * std::max(0.0, r.distance - rule.radius_m);
          // outside the radius the bound shrinks as the TCP approaches: v̇ = blend · ṙ, ṙ = n·v_tcp
          const double v_rate = r.distance > rule.radius_m
              ? s.speed_blend_per_m * r.normal.dot(point_velocity(*aw.model, *aw.data, tcp_link, p).head<3>())
              : 0.0;
          const WeightedPoint wp{tcp_link, p, 1.0};
          speed_rows(arm, std::span<const WeightedPoint>(&wp, 1), v / std::sqrt(3.0), rname, v_rate / std::sqrt(3.0));
          break;
        }
      }
    }
  }

  // Nominal command per arm (eqs 20–23 velocity, 30–33 torque) into u_nom.
  void nominal_from_targets(const Eigen::VectorXd& q, const Eigen::VectorXd& qd, const Nominal& nom) noexcept {
    for (std::size_t ai = 0; ai < arms.size(); ++ai) {
      ArmWork& a = arms[ai];
      Data& d = *a.data;
      const auto qa = q.segment(a.offset, a.dof);
      const auto qda = qd.segment(a.offset, a.dof);
      if (nom.posture.size() == n) a.qdes = nom.posture.segment(a.offset, a.dof);
      const bool active = ai < nom.targets.size() && nom.targets[ai].active;
      auto out = u_nom.segment(a.offset, a.dof);
      Vector6d err = Vector6d::Zero();
      Vector6d vdes = Vector6d::Zero();
      if (active) {
        const TaskTarget& t = nom.targets[ai];
        const Iso3& T = d.frame[static_cast<std::size_t>(a.tcp)];
        err.head<3>() = T.translation() - t.position;
        Vec3 dphi = Vec3::Zero();  // eq 22
        for (int c = 0; c < 3; ++c) dphi -= 0.5 * Vec3(T.linear().col(c)).cross(Vec3(t.rotation.col(c)));
        err.tail<3>() = dphi;
        vdes << t.linear_velocity, t.angular_velocity;
      }
      if (level == FilterLevel::kVelocity) {
        if (!active) {
          out = -s.kp_joint * (qa - a.qdes);
          continue;
        }
        Vector6d v = vdes - s.kp_vel_task * err;  // eq 20
        const double speed = v.head<3>().norm();
        if (speed > s.max_task_speed) v.head<3>() *= s.max_task_speed / speed;
        a.tmp = -s.kp_joint * (qa - a.qdes);      // eq 21 (q̇_des = 0)
        out.noalias() = a.Jpinv * v;              // eq 23
        out.noalias() += a.Nv * a.tmp;
      } else {
        // q̈ posture PD (eq 31), then Γ₀ = M q̈ (eq 30)
        a.tmp = -s.kp_joint * (qa - a.qdes) - s.kd_joint * qda;
        a.tmp2.noalias() = d.M * a.tmp;
        if (!active) {
          out = a.tmp2 + d.nle;
          continue;
        }
        Vector6d vel = a.J * qda;
        const Vector6d vdot = -s.kp_task * err - s.kd_task * (vel - vdes);  // eq 31 (v̇_des = 0)
        // F = Λ(v̇ − J̇q̇): the J̇q̇ term makes the task acceleration exact (eq 30 omits it).
        Vector6d jdqd = point_bias_acceleration(*a.model, d, a.model->frames()[static_cast<std::size_t>(a.tcp)].link,
                                                d.frame[static_cast<std::size_t>(a.tcp)].translation());
        const Vector6d F = d.Lambda * (vdot - jdqd);
        out.noalias() = a.J.transpose() * F;        // eq 33
        out.noalias() += d.N.transpose() * a.tmp2;  // eq 32, Γ_N = Nᵀ Γ₀ (errata)
        out += d.nle;
      }
    }
  }

  void objective() noexcept {
    P.setZero();
    for (ArmWork& a : arms) {
      Data& d = *a.data;
      // eq 27: P = Jᵀ W_oᵀ W_o J + Nᵀ W_jᵀ W_j N (velocity: N = I − J⁺J; torque: dynamically
      // consistent N, mapped to torques through the acceleration metric, P_Γ = M⁻¹ P M⁻¹).
      a.WJ.topRows<3>() = s.w_translation * a.J.topRows<3>();
      a.WJ.bottomRows<3>() = s.w_rotation * a.J.bottomRows<3>();
      a.Pblock.noalias() = a.J.transpose() * a.WJ;
      const Eigen::MatrixXd& Nproj = level == FilterLevel::kVelocity ? a.Nv : d.N;
      a.Pblock.noalias() += s.w_joint * (Nproj.transpose() * Nproj);
      if (level == FilterLevel::kTorque) {
        a.S.noalias() = a.Pblock * a.Minv;
        a.Pblock.noalias() = a.Minv * a.S;
      }
      const double scale = a.Pblock.diagonal().maxCoeff();
      a.Pblock /= scale > 0.0 ? scale : 1.0;
      a.Pblock.diagonal().array() += s.regularization;
      P.block(a.offset, a.offset, a.dof, a.dof) = a.Pblock;
    }
  }

  void fallback(const Eigen::VectorXd& qd, Eigen::Ref<Eigen::VectorXd> cmd) noexcept {
    for (ArmWork& a : arms) {
      const auto qda = qd.segment(a.offset, a.dof);
      auto out = cmd.segment(a.offset, a.dof);
      if (level == FilterLevel::kTorque) {
        // Maximal braking within the torque limits: aim to stop in one period, then clamp.
        a.tmp = -qda / s.period_s;
        out.noalias() = a.data->M * a.tmp;
        out += a.data->nle;
        for (int j = 0; j < a.dof; ++j) {
          const double t = a.model->link(j).limits.torque_max;
          out[j] = std::clamp(out[j], -t, t);
        }
      } else {
        for (int j = 0; j < a.dof; ++j) {
          const double dv = a.model->link(j).limits.acceleration_max * s.period_s;
          out[j] = qda[j] - std::clamp(qda[j], -dv, dv);
        }
      }
    }
  }

  bool inputs_valid(const Eigen::Ref<const Eigen::VectorXd>& q, const Eigen::Ref<const Eigen::VectorXd>& qd,
                    const Nominal& nom, const Eigen::Ref<Eigen::VectorXd>& cmd) const noexcept {
    if (q.size() != n || qd.size() != n || cmd.size() != n) return false;
    if (!q.allFinite() || !qd.allFinite()) return false;
    for (const ArmWork& a : arms)
      for (int j = 0; j < a.dof; ++j) {
        const JointLimits& lim = a.model->link(j).limits;
        const double v = q[a.offset + j];
        if (v < lim.position_min - 1e-6 || v > lim.position_max + 1e-6) return false;
      }
    if (nom.posture.size() != 0 && (nom.posture.size() != n || !nom.posture.allFinite())) return false;
    if (nom.source == Nominal::Source::kJointCommand)
      return nom.joint_command.size() == n && nom.joint_command.allFinite();
    if (nom.targets.size() > arms.size()) return false;
    for (const TaskTarget& t : nom.targets)
      if (t.active && (!t.position.allFinite() || !t.rotation.allFinite() || !t.linear_velocity.allFinite() ||
                       !t.angular_velocity.allFinite()))
        return false;
    return true;
  }

  StepStatus step(const Eigen::Ref<const Eigen::VectorXd>& q_in, const Eigen::Ref<const Eigen::VectorXd>& qd_in,
                  const Nominal& nom, Eigen::Ref<Eigen::VectorXd> cmd) noexcept {
    const auto t0 = std::chrono::steady_clock::now();
    diag.active.clear();
    diag.slack_max = diag.slack_sum = 0.0;
    if (!inputs_valid(q_in, qd_in, nom, cmd)) {
      diag.status = StepStatus::kInvalidInput;
      diag.outcome = FilterOutcome::kFallback;
      if (cmd.size() == n) cmd = last_safe;
      return diag.status;
    }
    // Bind to stored vectors without copying when they are plain vectors (Ref of VectorXd).
    const Eigen::VectorXd& q = qbuf = q_in;
    const Eigen::VectorXd& qd = qdbuf = qd_in;
    for (ArmWork& a : arms) {
      Data& d = *a.data;
      const auto qa = q.segment(a.offset, a.dof);
      const auto qda = qd.segment(a.offset, a.dof);
      if (!a.posture_set) {
        a.qdes = qa;
        a.posture_set = true;
      }
      forward_kinematics(*a.model, d, qa);
      update_twists(a);
      forward_velocity(*a.model, d, qda);
      a.J = frame_jacobian(*a.model, d, a.tcp);
      if (level == FilterLevel::kTorque) {
        nonlinear_effects(*a.model, d, qa, qda);
        crba_from_kinematics(*a.model, d);
        cholesky(d);
        a.Minv.setIdentity();
        mass_solve(d, a.Minv);
        osc_terms(d, a.J);
        // Sampled-data correction: the command is held for one period while M(q) and c + g
        // change. Predict q̈ at the end of the period under the previous command and use the
        // period's mean acceleration, q̈ + ½(q̈(t+T) − q̈(t)), in every row (O(T²) exact).
        if (have_command) a.uprev = last_safe.segment(a.offset, a.dof);
        else a.uprev = d.nle;  // first step: assume gravity/bias compensation
        a.tmp = a.uprev - d.nle;
        a.tmp2.noalias() = a.Minv * a.tmp;  // q̈(t)
        a.q1 = qa + s.period_s * qda + 0.5 * s.period_s * s.period_s * a.tmp2;
        a.qd1 = qda + s.period_s * a.tmp2;
        const Eigen::VectorXd& qdd1 = forward_dynamics(*a.model, *a.ahead, a.q1, a.qd1, a.uprev);
        a.qdd_corr = 0.5 * (qdd1 - a.tmp2);
        if (!a.qdd_corr.allFinite() || !s.sampled_data_correction) a.qdd_corr.setZero();
      } else {
        // damped pseudo-inverse J⁺ = Jᵀ (J Jᵀ + λ² I)⁻¹ and N = I − J⁺ J (eqs 21, 23)
        Matrix6d JJt;
        JJt.noalias() = a.J * a.J.transpose();
        JJt.diagonal().array() += 1e-6;
        const Eigen::LDLT<Matrix6d> ldlt(JJt);
        Matrix6d inv = ldlt.solve(Matrix6d::Identity());
        a.Jpinv.noalias() = a.J.transpose() * inv;
        a.Nv.setIdentity();
        a.Nv.noalias() -= a.Jpinv * a.J;
      }
    }
    if (nom.source == Nominal::Source::kJointCommand) u_nom = nom.joint_command;
    else nominal_from_targets(q, qd, nom);
    objective();
    update_bodies(world, false);
    if (level == FilterLevel::kTorque) {
      for (ArmWork& a : arms) {
        a.q1 = q.segment(a.offset, a.dof) + kDriftEps * qd.segment(a.offset, a.dof);
        forward_kinematics(*a.model, *a.ahead, a.q1);
        forward_velocity(*a.model, *a.ahead, qd.segment(a.offset, a.dof));
      }
      update_bodies(world_eps, true);
    }
    diag.status = StepStatus::kOk;
    if (!build_rows(q, qd)) {
      fallback(qd, cmd);
      last_safe = cmd;
      diag.outcome = FilterOutcome::kFallback;
      finish(t0, cmd);
      return diag.status;
    }
    // bounds on u, then on δ = u − u_nom
    for (const ArmWork& a : arms)
      for (int j = 0; j < a.dof; ++j) {
        const JointLimits& lim = a.model->link(j).limits;
        const int c = a.offset + j;
        if (level == FilterLevel::kTorque) {
          lb[c] = -lim.torque_max;
          ub[c] = lim.torque_max;
        } else {
          const double gamma = s.class_k[0].gamma;
          double lo = -lim.velocity_max, hi = lim.velocity_max;
          if (!a.model->link(j).continuous) {
            lo = std::max(lo, -gamma * (q[c] - lim.position_min));  // eq 15 on q − q_min, as a bound
            hi = std::min(hi, gamma * (lim.position_max - q[c]));
          }
          if (lo > hi) lo = hi = 0.5 * (lo + hi);
          lb_vel[c] = lo;  // eq 29 and the position limits only: the fallback bounds below
          ub_vel[c] = hi;
          const double dv = lim.acceleration_max * s.period_s;
          const double alo = std::max(lo, qd[c] - dv), ahi = std::min(hi, qd[c] + dv);
          if (alo <= ahi) {
            lo = alo;
            hi = ahi;
          }
          if (lo > hi) lo = hi = 0.5 * (lo + hi);
          lb[c] = lo;
          ub[c] = hi;
        }
      }
    lb -= u_nom;
    ub -= u_nom;
    if (level == FilterLevel::kVelocity) {
      lb_vel -= u_nom;
      ub_vel -= u_nom;
    }
    diag.acceleration_relaxed = false;
    diag.qp_solution_rejected = false;
    const int m = rows.size;
    l.head(m).noalias() = rows.A.topRows(m) * u_nom;
    l.head(m) = rows.b.head(m) - l.head(m);
    const qp::ProblemView hard_problem(P, qvec, rows.A.topRows(m), l.head(m), u.head(m), lb, ub);
    // the warm-start guess covers exactly the live rows (the C_sem block changes size)
    qp::Status st = have_warm ? hard.solve(hard_problem, result,
                                           qp::WarmStart{std::span<const qp::ActiveSide>(warm_rows.data(), static_cast<std::size_t>(m)), warm_bounds})
                              : hard.solve(hard_problem, result);
    diag.qp_iterations = result.iterations;
    diag.outcome = FilterOutcome::kModified;
    if (st == qp::Status::kInfeasible && level == FilterLevel::kVelocity) {
      // The barrier rows cannot be met within one period's acceleration bounds: drop those
      // (an actuator capability, not a safety constraint; eq 29 has only the velocity bounds)
      // before relaxing any barrier row.
      const qp::ProblemView relaxed(P, qvec, rows.A.topRows(m), l.head(m), u.head(m), lb_vel, ub_vel);
      // warm from the same row guess (the bound guess belongs to the acceleration bounds)
      st = have_warm ? hard.solve(relaxed, result, qp::WarmStart{std::span<const qp::ActiveSide>(warm_rows.data(), static_cast<std::size_t>(m)), {}})
                     : hard.solve(relaxed, result);
      diag.qp_iterations += result.iterations;
      diag.acceleration_relaxed = st == qp::Status::kSolved;
    }
    if (st == qp::Status::kInfeasible) {
      // eq 19 on the rows that can be in conflict: those the nominal violates or that are close
      // to their boundary. Far rows stay hard, which keeps the augmented QP small. C_lim rows
      // (joint position and velocity limits, task-force bounds, manipulability) are never soft:
      // softened, a conflict that lasts lets the slack grow step after step (measured: joints
      // 0.28 rad past their limits and at 1.09× their speed limit in 60 re-targeted 10 s torque
      // episodes); if they cannot be met with the others soft, the braking fallback runs.
      const auto softenable = [&](int r) { return rows.category[static_cast<std::size_t>(r)] != BarrierCategory::kLimit; };
      for (int r = 0; r < m; ++r) soft_rho[r] = softenable(r) && (l[r] > -1e-9 || rows.h[r] < s.soft_activation) ? s.soft_rho : 0.0;
      const bool vel = level == FilterLevel::kVelocity;
      const qp::ProblemView soft_problem(P, qvec, rows.A.topRows(m), l.head(m), u.head(m), vel ? lb_vel : lb, vel ? ub_vel : ub,
                                         soft_rho.head(m));
      st = soft.solve(soft_problem, result);
      diag.qp_iterations += result.iterations;
      if (st == qp::Status::kInfeasible) {  // the conflict involves far rows too: all rows soft
        for (int r = 0; r < m; ++r) soft_rho[r] = softenable(r) ? s.soft_rho : 0.0;
        st = soft.solve(soft_problem, result);
        diag.qp_iterations += result.iterations;
      }
      diag.outcome = FilterOutcome::kSlack;
      if (st == qp::Status::kSolved) {
        diag.slack_max = result.slack().maxCoeff();
        diag.slack_sum = result.slack().sum();
      }
    }
    diag.qp_status = static_cast<int>(st);
    if (st == qp::Status::kSolved &&
        !solution_holds(m, level == FilterLevel::kVelocity && (diag.acceleration_relaxed || diag.outcome == FilterOutcome::kSlack))) {
      diag.qp_solution_rejected = true;  // reported solved, but outside its own rows or bounds: not used
      st = qp::Status::kIterationLimit;
    }
    if (st != qp::Status::kSolved || !result.x().allFinite()) {
      fallback(qd, cmd);
      diag.outcome = FilterOutcome::kFallback;
      have_warm = false;
    } else {
      cmd = u_nom + result.x();
      bool any_active = false;
      const auto ra = result.row_active();
      for (int r = 0; r < m; ++r) {
        warm_rows[static_cast<std::size_t>(r)] = ra[static_cast<std::size_t>(r)];
        if (ra[static_cast<std::size_t>(r)] != qp::ActiveSide::kInactive) {
          any_active = true;
          diag.active.push_back(r);
        }
      }
      const auto ba = result.bound_active();
      for (int j = 0; j < n; ++j) {
        warm_bounds[static_cast<std::size_t>(j)] = ba[static_cast<std::size_t>(j)];
        any_active = any_active || ba[static_cast<std::size_t>(j)] != qp::ActiveSide::kInactive;
      }
      have_warm = diag.outcome == FilterOutcome::kModified;
      if (!any_active && diag.outcome == FilterOutcome::kModified) {
        cmd = u_nom;  // exactly the nominal command (δ = 0 when no constraint is active)
        diag.outcome = FilterOutcome::kNominal;
      }
    }
    last_safe = cmd;
    have_command = true;
    finish(t0, cmd);
    return diag.status;
  }

  void finish(std::chrono::steady_clock::time_point t0, const Eigen::Ref<Eigen::VectorXd>& cmd) noexcept {
    diag.h_min.fill(kInf);
    for (int r = 0; r < rows.size; ++r) {
      auto& hm = diag.h_min[static_cast<std::size_t>(rows.category[static_cast<std::size_t>(r)])];
      hm = std::min(hm, rows.h[r]);
    }
    if (level == FilterLevel::kVelocity) {  // C_lim lives in the bounds at velocity level
      auto& hm = diag.h_min[0];
      for (const ArmWork& a : arms)
        for (int j = 0; j < a.dof; ++j) {
          const JointLimits& lim = a.model->link(j).limits;
          const int c = a.offset + j;
          if (!a.model->link(j).continuous) hm = std::min({hm, qbuf[c] - lim.position_min, lim.position_max - qbuf[c]});
          hm = std::min(hm, lim.velocity_max - std::abs(qdbuf[c]));
        }
    }
    diag.rows = rows.size;
    diag.active_rows = static_cast<int>(diag.active.size());
    diag.correction_norm = (cmd - u_nom).norm();
    diag.compute_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }

  Eigen::VectorXd qbuf, qdbuf;
};

CellFilter::CellFilter(const Cell& cell, FilterLevel level, FilterSettings settings, Environment env)
    : impl_(std::make_unique<Impl>(cell, level, settings, std::move(env))) {}
CellFilter::~CellFilter() = default;
CellFilter::CellFilter(CellFilter&&) noexcept = default;
CellFilter& CellFilter::operator=(CellFilter&&) noexcept = default;

void CellFilter::set_environment(Environment env) { impl_->set_environment(std::move(env)); }

void CellFilter::attach_scene(semantics::SceneBuffer* buffer, semantics::StalePolicy policy) {
  impl_->scene_buffer = buffer;
  impl_->stale_policy = policy;
  impl_->have_warm = false;
}

StepStatus CellFilter::step(const Eigen::Ref<const Eigen::VectorXd>& q, const Eigen::Ref<const Eigen::VectorXd>& qd,
                            const Nominal& nominal, Eigen::Ref<Eigen::VectorXd> command) noexcept {
  return impl_->step(q, qd, nominal, command);
}

const Diagnostics& CellFilter::diagnostics() const noexcept { return impl_->diag; }
const RowSet& CellFilter::rows() const noexcept { return impl_->rows; }
const std::string& CellFilter::row_name(int row) const noexcept {
  if (row < 0 || row >= impl_->rows.size) return impl_->empty_name;
  return impl_->names[impl_->rows.name_id[static_cast<std::size_t>(row)]];
}
const Eigen::VectorXd& CellFilter::nominal_command() const noexcept { return impl_->u_nom; }
FilterLevel CellFilter::level() const noexcept { return impl_->level; }
int CellFilter::dof() const noexcept { return impl_->n; }
int CellFilter::arms() const noexcept { return static_cast<int>(impl_->arms.size()); }
int CellFilter::arm_offset(int arm) const noexcept { return impl_->arms[static_cast<std::size_t>(arm)].offset; }
const Cell& CellFilter::cell() const noexcept { return impl_->cell; }
const std::vector<CollisionBody>& CellFilter::bodies() const noexcept { return impl_->bodies; }
const std::vector<std::pair<int, int>>& CellFilter::self_pairs() const noexcept { return impl_->self_pairs; }
FilterSettings& CellFilter::settings() noexcept { return impl_->s; }

}  // namespace semsafe
