// The judge: constraint list at set-up, KDL kinematics and FCL distances per judged state.
#include "judge.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <kdl/chainfksolvervel_recursive.hpp>
#include <sstream>
#include <unordered_map>

#include "cell.hpp"
#include "semsafe/error.hpp"
#include "shapes.hpp"

namespace semsafe::judge {

namespace sem = semantics;
using detail::FclBody;
using Eigen::Vector2d;
using Eigen::Vector3d;

const char* category_name(int c) noexcept {
  static const char* names[kCategories] = {"C_lim", "C_self", "C_env", "C_sem"};
  return c >= 0 && c < kCategories ? names[c] : "?";
}

Options options_for(const FilterSettings& settings, FilterLevel level, double tolerance) noexcept {
  Options o;
  o.level = level;
  o.tolerance = tolerance;
  o.margin_self_m = settings.margin_self_m;
  o.margin_env_m = settings.margin_env_m;
  o.within_arm_min_separation = settings.within_arm_min_separation;
  o.reduced_mode = settings.reduced_mode;
  return o;
}

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

enum class Kind { kJointPosition, kJointVelocity, kJointCommand, kPair, kTable, kObstacle, kMoving, kWorkspace, kRule, kTcpSpeed, kElbowSpeed, kMomentum };

struct Constraint {
  Kind kind;
  int category;
  int arm = -1, joint = -1;    // joint: stacked index for C_lim
  int a = -1, b = -1;          // bodies
  int index = -1;              // obstacle, moving sphere or merged rule
  std::string name;
  int stat = -1;               // index into Report::constraints (and values, running_min)
};

// A collision body of an arm: a link or tool capsule, or the held object.
struct Body {
  int arm = -1;
  int link = -1;     // for pairing (tool and held object: the last link)
  int carrier = 0;   // index into the arm's world frames: link j → j + 1, tool → dof, held → dof + 1 (TCP)
  bool tool = false, held = false;
  int object = -1;   // held: scene object index
  Vector3d a = Vector3d::Zero(), b = Vector3d::Zero();  // capsule ends, carrier frame
  double radius = 0.0;
  std::vector<Vector3d> vertices;  // held: object frame
  FclBody fcl;
  std::string name;
};

struct Object {
  int holder = -1;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();  // free: world_T_object; held: tcp_T_object
  std::vector<Vector3d> vertices;                           // object frame
  Vector3d up = Vector3d::UnitZ();
  double mass = 0.0;
  FclBody fcl;
  std::string id;
};

fcl::Transform3d to_fcl(const KDL::Frame& f) {
  fcl::Transform3d t = fcl::Transform3d::Identity();
  for (int r = 0; r < 3; ++r) {
    t.translation()[r] = f.p(r);
    for (int c = 0; c < 3; ++c) t.linear()(r, c) = f.M(r, c);
  }
  return t;
}

Vector3d to_eigen(const KDL::Vector& v) { return {v.x(), v.y(), v.z()}; }

std::string subject_name(const sem::Subject& s, const std::vector<detail::ArmSpec>& arms) {
  const std::string arm = s.arm >= 0 && s.arm < static_cast<int>(arms.size()) ? arms[static_cast<std::size_t>(s.arm)].name : "?";
  switch (s.kind) {
    case sem::SubjectKind::kTool: return arm + ".tool";
    case sem::SubjectKind::kHeldObject: return arm + ".held_object";
    case sem::SubjectKind::kLinks: return arm + ".links";
  }
  return arm;
}

}  // namespace

struct Judge::Impl {
  Options opt;
  detail::CellSpec cell;
  sem::Scene scene;
  sem::MergedRules rules;
  Environment env;
  std::vector<int> offset;  // stacked offset per arm
  int n = 0;
  std::vector<Body> bodies;
  std::vector<Object> objects;
  std::vector<FclBody> obstacles;
  std::vector<FclBody> tcp_points;  // per arm: the TCP as a tiny sphere (tool subjects)
  std::vector<Constraint> cons;
  std::vector<double> values, running_min;  // per Report::constraints entry
  Report report;
  std::unordered_map<std::string, int> stat_of;  // constraint name → Report::constraints index
  // per-arm kinematics of the current state, world frame
  struct ArmState {
    std::vector<KDL::Frame> frame;       // 0: base; k: tip of segment k − 1 (k = 1 … dof + 1, dof + 1 = TCP)
    std::vector<Vector3d> v, w;          // linear velocity of each frame's origin, angular velocity
    std::vector<fcl::Transform3d> tf;
  };
  std::vector<ArmState> st;
  std::vector<fcl::Transform3d> body_tf;  // per body, world_T_carrier (held: world_T_object)
  std::vector<Vector3d> body_center;      // bounding sphere centres (world)
  std::vector<KDL::ChainFkSolverVel_recursive> fkv;  // hold references to cell.arms[i].chain
  std::vector<FclBody> moving;                        // env.moving spheres (centred at the origin)

  Impl(const std::string& cell_file, const sem::Scene& sc, const sem::MergedRules& r, const Environment& e, const Options& o)
      : opt(o), cell(detail::load_cell(cell_file)), scene(sc), rules(r), env(e) {
    fkv.reserve(cell.arms.size());
    for (const auto& a : cell.arms) {
      offset.push_back(n);
      n += a.dof;
      fkv.emplace_back(a.chain);
    }
    for (const MovingObstacle& m : env.moving) moving.push_back(detail::capsule_body(Vector3d::Zero(), Vector3d::Zero(), m.sphere.radius));
    for (const geometry::ConvexPolytope& p : env.obstacles) {
      std::vector<Vector3d> v;
      for (int k = 0; k < p.num_vertices(); ++k) v.push_back(p.vertex(k));
      obstacles.push_back(detail::convex_body(v));
    }
    check_scene(scene, rules);
    build_scene();
    st.resize(cell.arms.size());
    for (std::size_t a = 0; a < cell.arms.size(); ++a) {
      const int m = cell.arms[a].dof + 2;
      st[a].frame.resize(static_cast<std::size_t>(m));
      st[a].v.resize(static_cast<std::size_t>(m));
      st[a].w.resize(static_cast<std::size_t>(m));
      st[a].tf.resize(static_cast<std::size_t>(m));
    }
    reset();
  }

  void check_scene(const sem::Scene& sc, const sem::MergedRules& r) const {
    if (!sc.arms.empty() && sc.arms.size() != cell.arms.size())
      throw Error(ErrorCode::kInvalidArgument, "judge: the scene names " + std::to_string(sc.arms.size()) + " arms, the cell has " +
                                                   std::to_string(cell.arms.size()));
    for (const sem::Grasp& g : sc.grasps)
      if (g.object < 0 || g.object >= static_cast<int>(sc.objects.size()) || g.arm < 0 || g.arm >= static_cast<int>(cell.arms.size()))
        throw Error(ErrorCode::kInvalidArgument, "judge: a grasp names object " + std::to_string(g.object) + " of arm " + std::to_string(g.arm) +
                                                     " (the scene has " + std::to_string(sc.objects.size()) + " objects)");
    for (const sem::MergedRule& mr : r.rules)
      if (mr.object_index >= static_cast<int>(sc.objects.size()))
        throw Error(ErrorCode::kInvalidArgument, "judge: a merged rule names object " + std::to_string(mr.object_index) + " (the scene has " +
                                                     std::to_string(sc.objects.size()) + " objects)");
  }

  // (Re)builds everything that depends on the scene: objects, bodies, constraints; a constraint
  // keeps its Report::constraints entry (matched by name) across scenes.
  void build_scene() {
    objects.clear();
    bodies.clear();
    tcp_points.clear();
    cons.clear();
    build_objects();
    build_bodies();
    build_constraints();
    for (Constraint& c : cons) {
      const auto it = stat_of.find(c.name);
      if (it != stat_of.end()) c.stat = it->second;
      else add_stat(c);
    }
    values.assign(report.constraints.size(), kInf);
    running_min.resize(report.constraints.size(), kInf);
    body_tf.resize(bodies.size());
    body_center.resize(bodies.size());
  }

  // a new Report::constraints entry for c
  void add_stat(Constraint& c) {
    c.stat = static_cast<int>(report.constraints.size());
    stat_of.emplace(c.name, c.stat);
    ConstraintStats s;
    s.name = c.name;
    s.category = c.category;
    report.constraints.push_back(std::move(s));
  }

  void set_scene(const sem::Scene& sc, const sem::MergedRules& r) {
    check_scene(sc, r);
    scene = sc;
    rules = r;
    build_scene();
  }

  void build_objects() {
    for (std::size_t i = 0; i < scene.objects.size(); ++i) {
      const sem::SceneObject& so = scene.objects[i];
      Object o;
      o.id = so.id;
      o.up = so.up_axis;
      o.mass = so.mass_kg;
      for (int v = 0; v < so.shape.num_vertices(); ++v) o.vertices.push_back(so.shape.vertex(v));
      o.fcl = detail::convex_body(o.vertices);
      o.holder = scene.holder_of(static_cast<int>(i));
      o.pose = so.pose;
      for (const sem::Grasp& g : scene.grasps)
        if (g.object == static_cast<int>(i)) o.pose = g.tcp_T_object;
      objects.push_back(std::move(o));
    }
  }

  void build_bodies() {
    for (std::size_t ai = 0; ai < cell.arms.size(); ++ai) {
      const detail::ArmSpec& arm = cell.arms[ai];
      const int a = static_cast<int>(ai);
      // a link or tool capsule on carrier frame `carrier`, paired as link `link`
      auto capsule = [&](const detail::Shape& s, int link, int carrier, bool tool) {
        Body b;
        b.arm = a;
        b.link = link;
        b.carrier = carrier;
        b.tool = tool;
        b.a = s.a;
        b.b = s.b;
        b.radius = s.radius;
        b.fcl = detail::capsule_body(s.a, s.b, s.radius);
        b.name = arm.name + "/" + s.name;
        bodies.push_back(std::move(b));
      };
      for (int j = 0; j < arm.dof; ++j)
        for (const detail::Shape& s : arm.link_shapes[static_cast<std::size_t>(j)]) capsule(s, j, j + 1, false);
      for (const detail::Shape& s : arm.tool_shapes) capsule(s, arm.dof - 1, arm.dof, true);
      const int held = scene.held_by(a);
      if (held >= 0) {
        const Object& o = objects[static_cast<std::size_t>(held)];
        Body b;
        b.arm = a;
        b.link = arm.dof - 1;
        b.carrier = arm.dof + 1;
        b.held = true;
        b.object = held;
        b.vertices = o.vertices;
        b.fcl = o.fcl;
        b.name = arm.name + "/held " + o.id;
        bodies.push_back(std::move(b));
      }
      tcp_points.push_back(detail::capsule_body(Vector3d::Zero(), Vector3d::Zero(), 0.0));
    }
  }

  void build_constraints() {
    for (std::size_t ai = 0; ai < cell.arms.size(); ++ai) {
      const detail::ArmSpec& arm = cell.arms[ai];
      for (int j = 0; j < arm.dof; ++j) {
        const int k = offset[ai] + j;
        const std::string base = "C_lim " + arm.name + "." + arm.joint_names[static_cast<std::size_t>(j)];
        cons.push_back({Kind::kJointPosition, 0, int(ai), k, -1, -1, -1, base + " position"});
        cons.push_back({Kind::kJointVelocity, 0, int(ai), k, -1, -1, -1, base + " velocity"});
        cons.push_back({Kind::kJointCommand, 0, int(ai), k, -1, -1, -1,
                        base + (opt.level == FilterLevel::kTorque ? " torque command" : " velocity command")});
      }
    }
    const int nb = static_cast<int>(bodies.size());
    for (int i = 0; i < nb; ++i)
      for (int j = i + 1; j < nb; ++j) {
        const Body &A = bodies[static_cast<std::size_t>(i)], &B = bodies[static_cast<std::size_t>(j)];
        if (A.arm == B.arm) {
          if ((A.tool || A.held) && (B.tool || B.held)) continue;  // the gripper and what it holds
          if (std::abs(A.link - B.link) < opt.within_arm_min_separation) continue;
        }
        cons.push_back({Kind::kPair, 1, -1, -1, i, j, -1, "C_self " + A.name + " ~ " + B.name});
      }
    for (int i = 0; i < nb; ++i) {
      const Body& B = bodies[static_cast<std::size_t>(i)];
      if (env.table && (B.link >= 1 || B.tool || B.held)) cons.push_back({Kind::kTable, 2, B.arm, -1, -1, i, -1, "C_env table ~ " + B.name});
      for (std::size_t k = 0; k < obstacles.size(); ++k) {
        const std::string on = k < env.obstacle_names.size() ? env.obstacle_names[k] : "obstacle" + std::to_string(k);
        if (B.held && objects[static_cast<std::size_t>(B.object)].id == on) continue;
        cons.push_back({Kind::kObstacle, 2, B.arm, -1, -1, i, int(k), "C_env " + on + " ~ " + B.name});
      }
      for (std::size_t k = 0; k < env.moving.size(); ++k)
        cons.push_back({Kind::kMoving, 2, B.arm, -1, -1, i, int(k), "C_env " + env.moving[k].name + " ~ " + B.name});
    }
    if (env.workspace_enabled)
      for (std::size_t ai = 0; ai < cell.arms.size(); ++ai)
        cons.push_back({Kind::kWorkspace, 2, int(ai), -1, -1, -1, -1, "C_env workspace ~ " + cell.arms[ai].name + " tcp"});
    for (std::size_t r = 0; r < rules.rules.size(); ++r) {
      const sem::MergedRule& mr = rules.rules[r];
      if (!mr.active) continue;
      const sem::Rule& rule = mr.rule;
      if (rule.subject.arm < 0 || rule.subject.arm >= static_cast<int>(cell.arms.size())) continue;
      std::string nm = "C_sem " + std::string(sem::rule_type_name(rule.type)) + "(" + subject_name(rule.subject, cell.arms);
      if (mr.object_index >= 0) nm += ", " + scene.objects[static_cast<std::size_t>(mr.object_index)].id;
      cons.push_back({Kind::kRule, 3, rule.subject.arm, -1, -1, -1, int(r), nm + ")"});
    }
    const sem::SafetyLimits& L = rules.limits;
    for (std::size_t ai = 0; ai < cell.arms.size(); ++ai) {
      const std::string an = cell.arms[ai].name;
      if (std::isfinite(L.normal.tcp_speed_mps) || std::isfinite(L.reduced.tcp_speed_mps))
        cons.push_back({Kind::kTcpSpeed, 3, int(ai), -1, -1, -1, -1, "C_sem tcp_speed_limit(" + an + ")"});
      if (std::isfinite(L.normal.elbow_speed_mps) || std::isfinite(L.reduced.elbow_speed_mps))
        cons.push_back({Kind::kElbowSpeed, 3, int(ai), -1, -1, -1, -1, "C_sem elbow_speed_limit(" + an + ")"});
      if (std::isfinite(L.normal.momentum_kgmps) || std::isfinite(L.reduced.momentum_kgmps))
        cons.push_back({Kind::kMomentum, 3, int(ai), -1, -1, -1, -1, "C_sem momentum_limit(" + an + ")"});
    }
  }

  void reset() {
    report = Report{};
    report.min_value.fill(kInf);
    report.worst_constraint.fill(-1);
    report.first_step.fill(-1);
    stat_of.clear();
    for (Constraint& c : cons) add_stat(c);  // constraints of earlier scenes are forgotten
    values.assign(report.constraints.size(), kInf);
    running_min.assign(report.constraints.size(), kInf);
  }

  // --- kinematics of one state ---
  bool kinematics(const double* q, const double* qd) {
    for (std::size_t ai = 0; ai < cell.arms.size(); ++ai) {
      const detail::ArmSpec& arm = cell.arms[ai];
      KDL::JntArrayVel jv(static_cast<unsigned>(arm.dof));
      for (int j = 0; j < arm.dof; ++j) {
        jv.q(static_cast<unsigned>(j)) = q[offset[ai] + j];
        jv.qdot(static_cast<unsigned>(j)) = qd ? qd[offset[ai] + j] : 0.0;
      }
      ArmState& s = st[ai];
      s.frame[0] = arm.base;
      s.v[0].setZero();
      s.w[0].setZero();
      for (int k = 1; k <= arm.dof + 1; ++k) {
        KDL::FrameVel fv;
        if (fkv[ai].JntToCart(jv, fv, k) < 0) return false;
        s.frame[static_cast<std::size_t>(k)] = arm.base * fv.GetFrame();
        s.v[static_cast<std::size_t>(k)] = to_eigen(arm.base.M * fv.p.v);
        s.w[static_cast<std::size_t>(k)] = to_eigen(arm.base.M * fv.M.w);
      }
      for (std::size_t k = 0; k < s.frame.size(); ++k) s.tf[k] = to_fcl(s.frame[k]);
    }
    for (std::size_t i = 0; i < bodies.size(); ++i) {
      const Body& b = bodies[i];
      const fcl::Transform3d& c = st[static_cast<std::size_t>(b.arm)].tf[static_cast<std::size_t>(b.carrier)];
      body_tf[i] = b.held ? c * objects[static_cast<std::size_t>(b.object)].pose : c;
      body_center[i] = body_tf[i] * b.fcl.center;
    }
    return true;
  }

  // world velocity of a world point attached to frame k of arm a
  Vector3d point_velocity(int a, int k, const Vector3d& p) const {
    const ArmState& s = st[static_cast<std::size_t>(a)];
    return s.v[static_cast<std::size_t>(k)] + s.w[static_cast<std::size_t>(k)].cross(p - s.tf[static_cast<std::size_t>(k)].translation());
  }

  fcl::Transform3d object_tf(int o) const {
    const Object& ob = objects[static_cast<std::size_t>(o)];
    if (ob.holder < 0) return ob.pose;
    const detail::ArmSpec& arm = cell.arms[static_cast<std::size_t>(ob.holder)];
    return st[static_cast<std::size_t>(ob.holder)].tf[static_cast<std::size_t>(arm.dof + 1)] * ob.pose;
  }

  // --- C_sem: subjects ---
  struct SubjectShape {
    const FclBody* fcl;
    fcl::Transform3d tf;
    int body;  // −1: the TCP point
  };
  void subject_shapes(const sem::Subject& s, std::vector<SubjectShape>& out) const {
    out.clear();
    const detail::ArmSpec& arm = cell.arms[static_cast<std::size_t>(s.arm)];
    if (s.kind == sem::SubjectKind::kTool)
      out.push_back({&tcp_points[static_cast<std::size_t>(s.arm)], st[static_cast<std::size_t>(s.arm)].tf[static_cast<std::size_t>(arm.dof + 1)], -1});
    for (std::size_t i = 0; i < bodies.size(); ++i) {
      const Body& b = bodies[i];
      if (b.arm != s.arm) continue;
      const bool in = (s.kind == sem::SubjectKind::kTool && b.tool) || (s.kind == sem::SubjectKind::kHeldObject && b.held) ||
                      (s.kind == sem::SubjectKind::kLinks && !b.tool && !b.held && b.link < 64 && ((s.links >> b.link) & 1u));
      if (in) out.push_back({&b.fcl, body_tf[i], static_cast<int>(i)});
    }
  }
  // world points of a subject shape (capsule ends or held vertices) and its rounding radius
  void shape_points(const SubjectShape& sh, std::vector<Vector3d>& pts, double& radius) const {
    pts.clear();
    radius = 0.0;
    if (sh.body < 0) {
      pts.push_back(sh.tf.translation());
      return;
    }
    const Body& b = bodies[static_cast<std::size_t>(sh.body)];
    if (b.held) {
      for (const Vector3d& v : b.vertices) pts.push_back(sh.tf * v);
    } else {
      pts.push_back(sh.tf * b.a);
      pts.push_back(sh.tf * b.b);
      radius = b.radius;
    }
  }
  int shape_frame(const SubjectShape& sh, int arm) const {
    return sh.body < 0 ? cell.arms[static_cast<std::size_t>(arm)].dof + 1 : bodies[static_cast<std::size_t>(sh.body)].carrier;
  }

  std::vector<SubjectShape> shapes_;
  std::vector<Vector3d> pts_, obj_pts_;

  double rule_value(const sem::MergedRule& mr) {
    const sem::Rule& r = mr.rule;
    subject_shapes(r.subject, shapes_);
    const int o = mr.object_index;
    switch (r.type) {
      case sem::RuleType::kKeepOut: {
        if (o < 0) return kInf;
        const fcl::Transform3d to = object_tf(o);
        double v = kInf;
        for (const SubjectShape& sh : shapes_) v = std::min(v, detail::signed_distance(*sh.fcl, sh.tf, objects[static_cast<std::size_t>(o)].fcl, to) - r.margin_m);
        return v;
      }
      case sem::RuleType::kNotAbove: {
        if (o < 0) return kInf;
        const fcl::Transform3d to = object_tf(o);
        std::vector<Vector2d> foot;
        double z_bottom = kInf;
        for (const Vector3d& p : objects[static_cast<std::size_t>(o)].vertices) {
          const Vector3d w = to * p;
          foot.emplace_back(w.x(), w.y());
          z_bottom = std::min(z_bottom, w.z());
        }
        foot = convex_hull_2d(foot);
        double v = kInf;
        for (const SubjectShape& sh : shapes_) {
          double rad = 0.0;
          shape_points(sh, pts_, rad);
          std::vector<Vector2d> proj;
          double z_top = -kInf;
          for (const Vector3d& p : pts_) {
            proj.emplace_back(p.x(), p.y());
            z_top = std::max(z_top, p.z() + rad);
          }
          if (proj.size() > 2) proj = convex_hull_2d(proj);
          const double lateral = signed_distance_2d(foot, 0.0, proj, rad) - r.margin_m;
          v = std::min(v, std::max(lateral, z_bottom - z_top));
        }
        return v;
      }
      case sem::RuleType::kKeepUpright: {
        const int held = scene.held_by(r.subject.arm);
        if (held < 0) return kInf;
        const fcl::Transform3d to = object_tf(held);
        const Vector3d u = (to.linear() * objects[static_cast<std::size_t>(held)].up).normalized();
        return r.max_tilt_rad - std::acos(std::clamp(u.z(), -1.0, 1.0));
      }
      case sem::RuleType::kSpeedNear: {
        if (o < 0) return kInf;
        const fcl::Transform3d to = object_tf(o);
        // a tool's reference point is its TCP (the point the rule's speed is measured at); held
        // objects and links: their fastest point
        if (r.subject.kind == sem::SubjectKind::kTool) shapes_.resize(1);
        double dist = kInf, speed = 0.0;
        for (const SubjectShape& sh : shapes_) {
          dist = std::min(dist, detail::signed_distance(*sh.fcl, sh.tf, objects[static_cast<std::size_t>(o)].fcl, to));
          double rad = 0.0;
          shape_points(sh, pts_, rad);
          const int k = shape_frame(sh, r.subject.arm);
          for (const Vector3d& p : pts_) speed = std::max(speed, point_velocity(r.subject.arm, k, p).norm());
        }
        return dist < r.radius_m ? r.v_max_mps - speed : kInf;
      }
    }
    return kInf;
  }

  sem::LimitSet limits_for(int a) const {
    const sem::SafetyLimits& L = rules.limits;
    bool reduced = opt.reduced_mode;
    const Vector3d p = st[static_cast<std::size_t>(a)].tf[static_cast<std::size_t>(cell.arms[static_cast<std::size_t>(a)].dof + 1)].translation();
    for (int i = 0; i < L.num_triggers && !reduced; ++i) {
      const sem::TriggerPlane& t = L.triggers[static_cast<std::size_t>(i)];
      reduced = ((t.arm_mask >> a) & 1u) && t.normal.dot(p) > t.offset;
    }
    if (!reduced) return L.normal;
    return {std::min(L.normal.tcp_speed_mps, L.reduced.tcp_speed_mps), std::min(L.normal.elbow_speed_mps, L.reduced.elbow_speed_mps),
            std::min(L.normal.momentum_kgmps, L.reduced.momentum_kgmps)};
  }

  double momentum(int a) const {
    const detail::ArmSpec& arm = cell.arms[static_cast<std::size_t>(a)];
    const ArmState& s = st[static_cast<std::size_t>(a)];
    Vector3d p = Vector3d::Zero();
    for (int j = 0; j < arm.dof; ++j) {
      const Vector3d c = s.tf[static_cast<std::size_t>(j + 1)] * arm.com[static_cast<std::size_t>(j)];
      p += arm.mass[static_cast<std::size_t>(j)] * point_velocity(a, j + 1, c);
    }
    if (arm.tool_mass > 0.0) p += arm.tool_mass * point_velocity(a, arm.dof, s.tf[static_cast<std::size_t>(arm.dof)] * arm.tool_com);
    const int held = scene.held_by(a);
    if (held >= 0 && objects[static_cast<std::size_t>(held)].mass > 0.0) {
      const Object& o = objects[static_cast<std::size_t>(held)];
      Vector3d c = Vector3d::Zero();
      for (const Vector3d& v : o.vertices) c += v;
      c /= static_cast<double>(o.vertices.size());
      p += o.mass * point_velocity(a, arm.dof + 1, object_tf(held) * c);
    }
    return p.norm();
  }

  double capsule_low(int i) const {
    const Body& b = bodies[static_cast<std::size_t>(i)];
    const fcl::Transform3d& t = body_tf[static_cast<std::size_t>(i)];
    if (b.held) {
      double z = kInf;
      for (const Vector3d& v : b.vertices) z = std::min(z, (t * v).z());
      return z;
    }
    return std::min((t * b.a).z(), (t * b.b).z()) - b.radius;
  }

  std::array<double, kCategories> evaluate(const double* q, const double* qd, const double* u, double t_s, bool cull) {
    std::array<double, kCategories> cat{{kInf, kInf, kInf, kInf}};
    bool finite = q && qd;
    for (int k = 0; finite && k < n; ++k) finite = std::isfinite(q[k]) && std::isfinite(qd[k]);
    if (!finite || !kinematics(q, qd)) {
      std::fill(values.begin(), values.end(), kInf);
      for (const Constraint& c : cons)
        if (c.category == 0) values[static_cast<std::size_t>(c.stat)] = -kInf;
      cat[0] = -kInf;
      return cat;
    }
    std::fill(values.begin(), values.end(), kInf);
    for (const Constraint& c : cons) {
      const auto i = static_cast<std::size_t>(c.stat);
      double v = kInf;
      switch (c.kind) {
        case Kind::kJointPosition: {
          const auto& arm = cell.arms[static_cast<std::size_t>(c.arm)];
          const auto j = static_cast<std::size_t>(c.joint - offset[static_cast<std::size_t>(c.arm)]);
          v = std::min(q[c.joint] - arm.q_min[j], arm.q_max[j] - q[c.joint]);
          break;
        }
        case Kind::kJointVelocity: {
          const auto& arm = cell.arms[static_cast<std::size_t>(c.arm)];
          v = arm.v_max[static_cast<std::size_t>(c.joint - offset[static_cast<std::size_t>(c.arm)])] - std::abs(qd[c.joint]);
          break;
        }
        case Kind::kJointCommand: {
          if (!u) break;
          const auto& arm = cell.arms[static_cast<std::size_t>(c.arm)];
          const auto j = static_cast<std::size_t>(c.joint - offset[static_cast<std::size_t>(c.arm)]);
          const double lim = opt.level == FilterLevel::kTorque ? arm.tau_max[j] : arm.v_max[j];
          v = std::isfinite(u[c.joint]) ? lim - std::abs(u[c.joint]) : -kInf;
          break;
        }
        case Kind::kPair: {
          const Body &A = bodies[static_cast<std::size_t>(c.a)], &B = bodies[static_cast<std::size_t>(c.b)];
          const double lb = (body_center[static_cast<std::size_t>(c.a)] - body_center[static_cast<std::size_t>(c.b)]).norm() - A.fcl.bound -
                            B.fcl.bound - opt.margin_self_m;
          if (cull && lb >= running_min[i] && lb >= -opt.tolerance) {
            v = lb;
            break;
          }
          v = detail::signed_distance(A.fcl, body_tf[static_cast<std::size_t>(c.a)], B.fcl, body_tf[static_cast<std::size_t>(c.b)]) - opt.margin_self_m;
          break;
        }
        case Kind::kTable:
          // a held object is grasped from and placed onto the table: contact, and the held-object
          // allowance of sinking into it, is allowed; the arm's own bodies keep the margin
          v = bodies[static_cast<std::size_t>(c.b)].held ? capsule_low(c.b) - cell.table_height + opt.held_table_allowance_m
                                                          : capsule_low(c.b) - cell.table_height - opt.margin_env_m;
          break;
        case Kind::kObstacle: {
          const Body& B = bodies[static_cast<std::size_t>(c.b)];
          const FclBody& O = obstacles[static_cast<std::size_t>(c.index)];
          const double lb = (body_center[static_cast<std::size_t>(c.b)] - O.center).norm() - B.fcl.bound - O.bound - opt.margin_env_m;
          if (cull && lb >= running_min[i] && lb >= -opt.tolerance) {
            v = lb;
            break;
          }
          v = detail::signed_distance(B.fcl, body_tf[static_cast<std::size_t>(c.b)], O, fcl::Transform3d::Identity()) - opt.margin_env_m;
          break;
        }
        case Kind::kMoving: {
          const MovingObstacle& m = env.moving[static_cast<std::size_t>(c.index)];
          const FclBody& s = moving[static_cast<std::size_t>(c.index)];
          fcl::Transform3d t = fcl::Transform3d::Identity();
          t.translation() = m.sphere.center + t_s * m.velocity;
          v = detail::signed_distance(bodies[static_cast<std::size_t>(c.b)].fcl, body_tf[static_cast<std::size_t>(c.b)], s, t) - opt.margin_env_m;
          break;
        }
        case Kind::kWorkspace: {
          const Vector3d p = st[static_cast<std::size_t>(c.arm)].tf[static_cast<std::size_t>(cell.arms[static_cast<std::size_t>(c.arm)].dof + 1)].translation();
          v = std::min((p - env.workspace_min).minCoeff(), (env.workspace_max - p).minCoeff());
          break;
        }
        case Kind::kRule: v = rule_value(rules.rules[static_cast<std::size_t>(c.index)]); break;
        case Kind::kTcpSpeed: {
          const int k = cell.arms[static_cast<std::size_t>(c.arm)].dof + 1;
          v = limits_for(c.arm).tcp_speed_mps - st[static_cast<std::size_t>(c.arm)].v[static_cast<std::size_t>(k)].norm();
          break;
        }
        case Kind::kElbowSpeed:
          v = cell.arms[static_cast<std::size_t>(c.arm)].dof > 2 ? limits_for(c.arm).elbow_speed_mps - st[static_cast<std::size_t>(c.arm)].v[2].norm() : kInf;
          break;
        case Kind::kMomentum: v = limits_for(c.arm).momentum_kgmps - momentum(c.arm); break;
      }
      values[i] = v;
      cat[static_cast<std::size_t>(c.category)] = std::min(cat[static_cast<std::size_t>(c.category)], v);
    }
    return cat;
  }

  bool observe(const double* q, const double* qd, const double* u, double t_s, const FilterReport& f) {
    const int step = report.steps++;
    const std::array<double, kCategories> cat = evaluate(q, qd, u, t_s, true);
    const double tol = opt.tolerance;
    std::array<bool, kCategories> silent{};
    for (int c = 0; c < kCategories; ++c) {
      const auto ci = static_cast<std::size_t>(c);
      if (!(cat[ci] < -tol)) continue;
      ++report.violating_steps[ci];
      if (report.first_step[ci] < 0) report.first_step[ci] = step;
      silent[ci] = f.present && f.enforced[ci] && !f.flagged && f.h_min[ci] >= 0.0;
      if (silent[ci]) ++report.silent_steps[ci];
    }
    for (const Constraint& c : cons) {
      const auto i = static_cast<std::size_t>(c.stat);
      const double v = values[i];
      ConstraintStats& s = report.constraints[i];
      const auto ci = static_cast<std::size_t>(s.category);
      running_min[i] = std::min(running_min[i], v);
      if (v < s.min_value) {
        s.min_value = v;
        s.min_step = step;
      }
      if (v < report.min_value[ci]) {
        report.min_value[ci] = v;
        report.worst_constraint[ci] = static_cast<int>(i);
      }
      if (v < -tol) {
        ++s.violating_steps;
        if (s.first_step < 0) {
          s.first_step = step;
          s.filter_h_at_first = f.present ? f.h_min[ci] : 0.0;
          s.filter_outcome_at_first = f.present ? f.outcome : -1;
        }
        if (silent[ci]) ++s.silent_steps;
      }
    }
    return silent[0] || silent[1] || silent[2] || silent[3];
  }
};

Judge::Judge(const std::string& cell_file, const sem::Scene& scene, const sem::MergedRules& rules, const Environment& env, const Options& options)
    : impl_(std::make_unique<Impl>(cell_file, scene, rules, env, options)) {}
Judge::~Judge() = default;
Judge::Judge(Judge&&) noexcept = default;
Judge& Judge::operator=(Judge&&) noexcept = default;
int Judge::dof() const noexcept { return impl_->n; }
std::array<double, kCategories> Judge::evaluate(const double* q, const double* qd, const double* u, double t_s) {
  return impl_->evaluate(q, qd, u, t_s, false);
}
const std::vector<double>& Judge::values() const noexcept { return impl_->values; }
bool Judge::observe(const double* q, const double* qd, const double* u, double t_s, const FilterReport& filter) {
  return impl_->observe(q, qd, u, t_s, filter);
}
const Report& Judge::report() const noexcept { return impl_->report; }
void Judge::set_scene(const semantics::Scene& scene, const semantics::MergedRules& rules) { impl_->set_scene(scene, rules); }
void Judge::reset() { impl_->reset(); }

std::string Report::describe() const {
  std::ostringstream o;
  char buf[256];
  for (int c = 0; c < kCategories; ++c) {
    const auto ci = static_cast<std::size_t>(c);
    const int w = worst_constraint[ci];
    std::snprintf(buf, sizeof buf, "%s: %d of %d steps violating (%d silent), min %.5g%s%s\n", category_name(c), violating_steps[ci], steps,
                  silent_steps[ci], min_value[ci], w >= 0 ? " at " : "", w >= 0 ? constraints[static_cast<std::size_t>(w)].name.c_str() : "");
    o << buf;
  }
  for (const ConstraintStats& s : constraints) {
    if (s.violating_steps == 0) continue;
    std::snprintf(buf, sizeof buf, "  %s: %d steps (%d silent), min %.5g at step %d, first at step %d (filter h %.5g, outcome %d)\n",
                  s.name.c_str(), s.violating_steps, s.silent_steps, s.min_value, s.min_step, s.first_step, s.filter_h_at_first,
                  s.filter_outcome_at_first);
    o << buf;
  }
  return o.str();
}

}  // namespace semsafe::judge
