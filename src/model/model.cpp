#include "semsafe/model.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <sstream>
#include <unordered_set>

namespace semsafe {
namespace {

std::string fmt(double v) {
  std::ostringstream s;
  s.precision(10);
  s << v;
  return s.str();
}

[[noreturn]] void fail(ErrorCode code, const std::string& where, const std::string& what) {
  throw Error(code, "model: " + where + ": " + what);
}

void check_finite(const std::string& where, double v) {
  if (!std::isfinite(v)) fail(ErrorCode::kNotFinite, where, "not a finite number (" + fmt(v) + ")");
}

template <typename Derived>
void check_finite(const std::string& where, const Eigen::MatrixBase<Derived>& m) {
  if (!m.allFinite()) fail(ErrorCode::kNotFinite, where, "contains NaN or Inf");
}

void check_pose(const std::string& where, const Iso3& pose) {
  check_finite(where, pose.matrix());
  const Mat3 r = pose.linear();
  if ((r.transpose() * r - Mat3::Identity()).cwiseAbs().maxCoeff() > 1e-9 || r.determinant() < 0.0)
    fail(ErrorCode::kInvalidArgument, where, "rotation is not orthonormal and right-handed");
}

void check_inertia(const std::string& where, const Inertia& in) {
  check_finite(where + ".mass", in.mass);
  check_finite(where + ".com", in.com);
  check_finite(where + ".inertia", in.rotational);
  if (!(in.mass > 0.0)) fail(ErrorCode::kInvalidArgument, where + ".mass", "must be > 0 kg (got " + fmt(in.mass) + ")");
  const Mat3& I = in.rotational;
  const double scale = std::max(1e-12, I.cwiseAbs().maxCoeff());
  if ((I - I.transpose()).cwiseAbs().maxCoeff() > 1e-9 * scale)
    fail(ErrorCode::kInvalidArgument, where + ".inertia", "tensor is not symmetric");
  Eigen::SelfAdjointEigenSolver<Mat3> es(I);
  const Vec3 p = es.eigenvalues();
  if (!(p.minCoeff() > 0.0))
    fail(ErrorCode::kInvalidArgument, where + ".inertia",
         "tensor is not positive definite (smallest principal moment " + fmt(p.minCoeff()) + ")");
  // Physical validity: each principal moment is at most the sum of the other two.
  const double tol = 1e-9 * p.sum();
  for (int k = 0; k < 3; ++k) {
    if (p[k] > p[(k + 1) % 3] + p[(k + 2) % 3] + tol)
      fail(ErrorCode::kInvalidArgument, where + ".inertia",
           "principal moments violate the triangle inequality (" + fmt(p[0]) + ", " + fmt(p[1]) + ", " +
               fmt(p[2]) + ")");
  }
}

void check_shape(const std::string& where, const CollisionShape& s) {
  check_finite(where + ".a", s.a);
  check_finite(where + ".b", s.b);
  check_finite(where + ".radius", s.radius);
  if (!(s.radius > 0.0)) fail(ErrorCode::kInvalidArgument, where + ".radius", "must be > 0 m");
  if (s.type == CollisionShape::Type::kSphere && (s.a - s.b).norm() > 0.0)
    fail(ErrorCode::kInvalidArgument, where, "a sphere must have a == b");
}

}  // namespace

Inertia Inertia::solid_cylinder(double mass, double radius, double length, int axis, const Vec3& com) {
  if (axis < 0 || axis > 2) throw Error(ErrorCode::kInvalidArgument, "solid_cylinder: axis must be 0, 1 or 2");
  if (!(mass > 0.0) || !(radius > 0.0) || !(length >= 0.0))
    throw Error(ErrorCode::kInvalidArgument, "solid_cylinder: mass and radius must be > 0, length >= 0");
  Inertia in;
  in.mass = mass;
  in.com = com;
  const double axial = 0.5 * mass * radius * radius;
  const double transverse = mass * (3.0 * radius * radius + length * length) / 12.0;
  in.rotational = Mat3::Identity() * transverse;
  in.rotational(axis, axis) = axial;
  return in;
}

Inertia Inertia::transformed(const Iso3& pose) const {
  Inertia out;
  out.mass = mass;
  out.com = pose * com;
  out.rotational = pose.linear() * rotational * pose.linear().transpose();
  return out;
}

Inertia Inertia::combined(const Inertia& o) const {
  Inertia out;
  out.mass = mass + o.mass;
  out.com = (mass * com + o.mass * o.com) / out.mass;
  auto shift = [](double m, const Vec3& d) {  // parallel-axis term m(|d|²I − ddᵀ)
    return Mat3(m * (d.squaredNorm() * Mat3::Identity() - d * d.transpose()));
  };
  out.rotational = rotational + shift(mass, com - out.com) + o.rotational + shift(o.mass, o.com - out.com);
  return out;
}

Model::Model(ModelDescription description) : desc_(std::move(description)) { validate(); }

void Model::validate() {
  const std::string robot = desc_.name.empty() ? std::string("<unnamed>") : desc_.name;
  if (desc_.links.empty()) fail(ErrorCode::kInvalidArgument, robot, "has no movable joints");
  check_pose(robot + ".base", desc_.base);
  check_finite(robot + ".gravity", desc_.gravity);
  std::unordered_set<std::string> link_names, joint_names, frame_names;
  const int n = dof();
  parents_.assign(static_cast<std::size_t>(n), -1);
  for (int j = 0; j < n; ++j) {
    LinkSpec& l = desc_.links[static_cast<std::size_t>(j)];
    const std::string where = robot + ".links[" + std::to_string(j) + "] (" + l.name + ")";
    if (l.name.empty()) fail(ErrorCode::kInvalidArgument, where, "link name is empty");
    if (l.joint_name.empty()) fail(ErrorCode::kInvalidArgument, where, "joint name is empty");
    if (!link_names.insert(l.name).second) fail(ErrorCode::kInvalidArgument, where, "duplicate link name '" + l.name + "'");
    if (!joint_names.insert(l.joint_name).second)
      fail(ErrorCode::kInvalidArgument, where, "duplicate joint name '" + l.joint_name + "'");
    if (l.parent < -1 || l.parent >= j)
      fail(ErrorCode::kInvalidArgument, where, "parent index " + std::to_string(l.parent) + " must be in [-1, " +
                                                   std::to_string(j - 1) + "] (links in topological order)");
    parents_[static_cast<std::size_t>(j)] = l.parent;
    check_pose(where + ".joint_placement", l.joint_placement);
    check_finite(where + ".axis", l.axis);
    if (std::abs(l.axis.norm() - 1.0) > 1e-9) {
      if (l.axis.norm() < 1e-12) fail(ErrorCode::kInvalidArgument, where + ".axis", "is zero");
      l.axis.normalize();
      desc_.notes.push_back(where + ": joint axis normalised");
    }
    const JointLimits& lim = l.limits;
    if (l.continuous) {
      if (!(lim.position_min == -INFINITY && lim.position_max == INFINITY)) {
        l.limits.position_min = -INFINITY;
        l.limits.position_max = INFINITY;
      }
    } else {
      check_finite(where + ".limits.position_min", lim.position_min);
      check_finite(where + ".limits.position_max", lim.position_max);
      if (!(lim.position_min < lim.position_max))
        fail(ErrorCode::kInvalidArgument, where + ".limits",
             "position_min (" + fmt(lim.position_min) + ") must be < position_max (" + fmt(lim.position_max) + ")");
    }
    for (auto [label, v] : {std::pair{"velocity_max", lim.velocity_max}, std::pair{"acceleration_max", lim.acceleration_max},
                            std::pair{"torque_max", lim.torque_max}}) {
      check_finite(where + ".limits." + label, v);
      if (!(v > 0.0)) fail(ErrorCode::kInvalidArgument, where + ".limits." + label, "must be > 0 (got " + fmt(v) + ")");
    }
    check_inertia(where, l.inertia);
    check_finite(where + ".armature", l.armature);
    if (l.armature < 0.0) fail(ErrorCode::kInvalidArgument, where + ".armature", "must be >= 0 kg·m²");
    for (std::size_t k = 0; k < l.collision.size(); ++k) check_shape(where + ".collision[" + std::to_string(k) + "]", l.collision[k]);
  }
  for (std::size_t k = 0; k < desc_.base_collision.size(); ++k)
    check_shape(robot + ".base_collision[" + std::to_string(k) + "]", desc_.base_collision[k]);
  for (std::size_t f = 0; f < desc_.frames.size(); ++f) {
    const FrameSpec& fr = desc_.frames[f];
    const std::string where = robot + ".frames[" + std::to_string(f) + "] (" + fr.name + ")";
    if (fr.name.empty()) fail(ErrorCode::kInvalidArgument, where, "frame name is empty");
    if (!frame_names.insert(fr.name).second) fail(ErrorCode::kInvalidArgument, where, "duplicate frame name '" + fr.name + "'");
    if (fr.link < -1 || fr.link >= n) fail(ErrorCode::kInvalidArgument, where, "link index out of range");
    check_pose(where + ".placement", fr.placement);
  }
  compiled_.clear();
  for (const LinkSpec& l : desc_.links) {
    CompiledLink c;
    c.X_R = l.joint_placement.linear();
    c.X_t = l.joint_placement.translation();
    c.axis = l.axis;
    c.axis_is_z = (l.axis - Vec3::UnitZ()).norm() == 0.0;
    c.X_R_identity = (c.X_R - Mat3::Identity()).cwiseAbs().maxCoeff() == 0.0;
    c.parent = l.parent;
    c.mass = l.inertia.mass;
    c.com = l.inertia.com;
    c.I_com = l.inertia.rotational;
    c.armature = l.armature;
    compiled_.push_back(c);
  }
  ancestor_.assign(static_cast<std::size_t>(n * n), 0);
  for (int j = 0; j < n; ++j)
    for (int a = j; a >= 0; a = parents_[static_cast<std::size_t>(a)]) ancestor_[static_cast<std::size_t>(a * n + j)] = 1;
}

Model Model::with_base(const Iso3& base) const {
  ModelDescription d = desc_;
  d.base = base;
  return Model(std::move(d));
}

Model Model::with_tool(const ToolDescription& tool, const std::string& mount_frame) const {
  const int f = require_frame(mount_frame);
  const FrameSpec& mount = desc_.frames[static_cast<std::size_t>(f)];
  if (mount.link < 0) throw Error(ErrorCode::kInvalidArgument, "with_tool: frame '" + mount_frame + "' is fixed to the base");
  ModelDescription d = desc_;
  LinkSpec& link = d.links[static_cast<std::size_t>(mount.link)];
  const std::string where = "tool " + tool.name;
  check_inertia(where, tool.inertia);
  link.inertia = link.inertia.combined(tool.inertia.transformed(mount.placement));
  for (std::size_t k = 0; k < tool.collision.size(); ++k) {
    CollisionShape s = tool.collision[k];
    check_shape(where + ".collision[" + std::to_string(k) + "]", s);
    s.a = mount.placement * s.a;
    s.b = mount.placement * s.b;
    if (s.name.empty()) s.name = tool.name + "_" + std::to_string(k);
    link.collision.push_back(s);
  }
  d.frames.push_back(FrameSpec{tool.name + "_tcp", mount.link, mount.placement * tool.tcp});
  if (frame_id("tcp") < 0) d.frames.push_back(FrameSpec{"tcp", mount.link, mount.placement * tool.tcp});
  for (const FrameSpec& fr : tool.frames) d.frames.push_back(FrameSpec{fr.name, mount.link, mount.placement * fr.placement});
  d.notes.push_back("tool '" + tool.name + "' mounted on frame '" + mount_frame + "'");
  for (const std::string& note : tool.notes) d.notes.push_back("tool " + tool.name + ": " + note);
  return Model(std::move(d));
}

int Model::frame_id(const std::string& name) const noexcept {
  for (std::size_t f = 0; f < desc_.frames.size(); ++f)
    if (desc_.frames[f].name == name) return static_cast<int>(f);
  return -1;
}

int Model::require_frame(const std::string& name) const {
  const int f = frame_id(name);
  if (f < 0) {
    std::string known;
    for (const FrameSpec& fr : desc_.frames) known += (known.empty() ? "" : ", ") + fr.name;
    throw Error(ErrorCode::kInvalidArgument, "model " + desc_.name + ": no frame named '" + name + "' (known: " + known + ")");
  }
  return f;
}

int Model::link_id(const std::string& name) const noexcept {
  for (std::size_t j = 0; j < desc_.links.size(); ++j)
    if (desc_.links[j].name == name) return static_cast<int>(j);
  return -1;
}

bool Model::is_ancestor(int ancestor, int j) const noexcept {
  const int n = dof();
  if (ancestor < 0 || j < 0 || ancestor >= n || j >= n) return false;
  return ancestor_[static_cast<std::size_t>(ancestor * n + j)] != 0;
}

#define SEMSAFE_LIMIT_VECTOR(fn, field)                                               \
  Eigen::VectorXd Model::fn() const {                                                 \
    Eigen::VectorXd v(dof());                                                         \
    for (int j = 0; j < dof(); ++j) v[j] = desc_.links[static_cast<std::size_t>(j)].limits.field; \
    return v;                                                                         \
  }
SEMSAFE_LIMIT_VECTOR(position_min, position_min)
SEMSAFE_LIMIT_VECTOR(position_max, position_max)
SEMSAFE_LIMIT_VECTOR(velocity_max, velocity_max)
SEMSAFE_LIMIT_VECTOR(acceleration_max, acceleration_max)
SEMSAFE_LIMIT_VECTOR(torque_max, torque_max)
#undef SEMSAFE_LIMIT_VECTOR

double Model::total_mass() const noexcept {
  double m = 0.0;
  for (const LinkSpec& l : desc_.links) m += l.inertia.mass;
  return m;
}

Model Model::from_dh(const std::string& name, const std::vector<DhJoint>& joints, const Iso3& base, const Vec3& gravity) {
  // Link j's body frame B_j = F_{j−1} · Rz(q_j + offset_j); DH frame F_j = B_j · D_j with
  // D_j = Tz(d_j) · Tx(a_j) · Rx(alpha_j). Hence X_1 = Rz(offset_1), X_{j+1} = D_j · Rz(offset_{j+1}),
  // and quantities given in F_j are mapped into B_j by D_j.
  ModelDescription d;
  d.name = name;
  d.base = base;
  d.gravity = gravity;
  Iso3 prev_D = Iso3::Identity();
  for (std::size_t j = 0; j < joints.size(); ++j) {
    const DhJoint& dh = joints[j];
    const std::string where = name + ".joints[" + std::to_string(j) + "]";
    for (double v : {dh.d, dh.a, dh.alpha, dh.theta_offset}) check_finite(where + ".dh", v);
    Iso3 D = Iso3::Identity();
    D.translate(Vec3(0, 0, dh.d)).translate(Vec3(dh.a, 0, 0)).rotate(Eigen::AngleAxisd(dh.alpha, Vec3::UnitX()));
    LinkSpec l;
    l.name = dh.link_name.empty() ? "link" + std::to_string(j + 1) : dh.link_name;
    l.joint_name = dh.joint_name.empty() ? "joint" + std::to_string(j + 1) : dh.joint_name;
    l.parent = static_cast<int>(j) - 1;
    l.joint_placement = prev_D * Eigen::AngleAxisd(dh.theta_offset, Vec3::UnitZ());
    l.axis = Vec3::UnitZ();
    l.limits = dh.limits;
    l.armature = dh.armature;
    l.inertia = dh.inertia_dh.transformed(D);
    for (CollisionShape s : dh.collision_dh) {
      s.a = D * s.a;
      s.b = D * s.b;
      l.collision.push_back(s);
    }
    d.links.push_back(l);
    d.frames.push_back(FrameSpec{"dh" + std::to_string(j + 1), static_cast<int>(j), D});
    prev_D = D;
  }
  if (!joints.empty()) d.frames.push_back(FrameSpec{"flange", static_cast<int>(joints.size()) - 1, prev_D});
  d.frames.push_back(FrameSpec{"base", -1, Iso3::Identity()});
  return Model(std::move(d));
}

int Cell::total_dof() const noexcept {
  int n = 0;
  for (const CellRobot& r : robots) n += r.model.dof();
  return n;
}

int Cell::robot_index(const std::string& name) const noexcept {
  for (std::size_t i = 0; i < robots.size(); ++i)
    if (robots[i].name == name || robots[i].role == name) return static_cast<int>(i);
  return -1;
}

std::string shipped_models_dir() {
  if (const char* env = std::getenv("SEMSAFE_MODELS_DIR"); env && *env) return env;
  if (std::filesystem::exists(SEMSAFE_SOURCE_MODELS_DIR)) return SEMSAFE_SOURCE_MODELS_DIR;
  return SEMSAFE_INSTALL_MODELS_DIR;
}

}  // namespace semsafe
