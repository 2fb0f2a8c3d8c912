#pragma once
// semsafe::Model — an immutable kinematic tree of revolute joints with inertias, limits, named
// frames and collision geometry.
//
// Conventions (used by every algorithm in dynamics.hpp):
// - Each movable joint j owns exactly one rigid body ("link j"); links are numbered 0..dof-1 in
//   topological order (parent(j) < j, parent −1 = the robot's fixed base).
// - Pose of link j in the world:  T_j = T_parent(j) · X_j · Rot(axis_j, q_j), with T_{−1} = base.
//   X_j (joint_placement) is fixed; axis_j is a unit vector in the joint frame. The link frame's
//   origin therefore lies on the joint axis.
// - Inertia of link j is given in the link frame: mass [kg], centre of mass [m], rotational inertia
//   about the centre of mass [kg·m²].
// - Named frames are fixed placements on a link (e.g. "flange", "tcp", the DH frames "link3").
// - Collision shapes (spheres and capsules) are given in link coordinates, radius in metres.
// - Units: SI throughout (m, rad, s, kg, N, N·m).
//
// A Model is built once (from a DH table, a URDF, or a semsafe robot JSON) and validated: masses
// > 0, inertia tensors symmetric positive definite and physically valid (triangle inequality on the
// principal moments), limits ordered and finite, axes unit-length, names unique. Construction
// throws semsafe::Error with a precise message; a constructed Model is never invalid. Models are
// immutable and may be shared between threads.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <optional>
#include <string>
#include <vector>

#include "semsafe/error.hpp"

namespace semsafe {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using Iso3 = Eigen::Isometry3d;

struct Inertia {
  double mass = 0.0;             // [kg]
  Vec3 com = Vec3::Zero();       // centre of mass in the link frame [m]
  Mat3 rotational = Mat3::Zero();  // about the centre of mass, link-frame axes [kg·m²]

  // A solid cylinder of the given mass, radius and length whose axis is the link-frame axis
  // `axis` (0 = x, 1 = y, 2 = z), centred at `com`.
  static Inertia solid_cylinder(double mass, double radius, double length, int axis, const Vec3& com);
  // Rigid transformation of this inertia into another frame: `pose` maps this frame's
  // coordinates into the target frame's.
  Inertia transformed(const Iso3& pose) const;
  // The composite of two bodies expressed in the same frame (parallel-axis theorem).
  Inertia combined(const Inertia& other) const;
};

struct JointLimits {
  double position_min = 0.0;      // [rad]; −inf allowed only for continuous joints
  double position_max = 0.0;      // [rad]; +inf allowed only for continuous joints
  double velocity_max = 0.0;      // [rad/s], symmetric
  double acceleration_max = 0.0;  // [rad/s²], symmetric
  double torque_max = 0.0;        // [N·m], symmetric
};

struct CollisionShape {
  enum class Type { kSphere, kCapsule };
  Type type = Type::kSphere;
  Vec3 a = Vec3::Zero();  // sphere centre or capsule segment start, link frame [m]
  Vec3 b = Vec3::Zero();  // capsule segment end (== a for spheres)
  double radius = 0.0;    // [m]
  std::string name;
};

struct FrameSpec {
  std::string name;
  int link = -1;  // −1: fixed to the robot base
  Iso3 placement = Iso3::Identity();  // frame pose in link coordinates
};

struct LinkSpec {
  std::string name;        // body name
  std::string joint_name;  // name of the joint that moves it
  int parent = -1;         // parent link index, −1 = base
  Iso3 joint_placement = Iso3::Identity();  // X_j: parent link frame → joint frame at q = 0
  Vec3 axis = Vec3::UnitZ();                // unit rotation axis in the joint frame
  bool continuous = false;                  // no position limits (URDF "continuous")
  // Reflected rotor inertia of the drive [kg·m²], added to M's diagonal and to τ as armature·q̈
  // (as MuJoCo's joint armature). The paper gives none; see the robot files for the values used.
  double armature = 0.0;
  JointLimits limits;
  Inertia inertia;
  std::vector<CollisionShape> collision;
};

// Plain description a Model is built from; every loader produces one.
struct ModelDescription {
  std::string name;
  Iso3 base = Iso3::Identity();        // robot base in the world (cell) frame
  Vec3 gravity = Vec3(0.0, 0.0, -9.81);  // world frame [m/s²]
  std::vector<LinkSpec> links;
  std::vector<FrameSpec> frames;
  std::vector<CollisionShape> base_collision;  // shapes fixed to the base (base coordinates)
  std::vector<std::string> notes;              // provenance, warnings from loaders
};

// A standard Denavit–Hartenberg row: frame_i = frame_{i−1} · Rz(θ_i + theta_offset) · Tz(d) ·
// Tx(a) · Rx(alpha). Inertia, CoM and collision shapes are given in DH frame i.
struct DhJoint {
  std::string joint_name;
  std::string link_name;
  double d = 0.0, a = 0.0, alpha = 0.0, theta_offset = 0.0;
  JointLimits limits;
  double armature = 0.0;                       // [kg·m²], see LinkSpec::armature
  Inertia inertia_dh;                          // in DH frame i
  std::vector<CollisionShape> collision_dh;    // in DH frame i
};

struct UrdfOptions {
  // URDF has no acceleration limit; this value [rad/s²] is used for every joint.
  double acceleration_limit = 10.0;
  // URDF has no armature (reflected rotor inertia); this value [kg·m²] is used for every joint.
  double armature = 0.0;
  // A <link> whose name matches is taken as the robot base; empty = the URDF root.
  std::string base_link;
};

// A tool (end effector) attached rigidly to a robot frame.
struct ToolDescription {
  std::string name;
  Inertia inertia;                          // in the tool's mounting frame (= the flange)
  Iso3 tcp = Iso3::Identity();              // tool centre point in the mounting frame
  std::vector<CollisionShape> collision;    // in the mounting frame
  std::vector<FrameSpec> frames;            // extra frames (link ignored; placement in the mounting frame)
  std::vector<std::string> notes;
};

// Per-link numbers the algorithms read every cycle, packed contiguously (derived from LinkSpec).
struct CompiledLink {
  Mat3 X_R;            // joint placement rotation
  Vec3 X_t;            // joint placement translation [m]
  Vec3 axis;           // joint axis in the joint frame (unit)
  bool axis_is_z;      // fast path for DH-built models
  bool X_R_identity;   // fast path: joint placement without rotation (DH α = 0)
  int parent;          // −1 = base
  double mass;         // [kg]
  Vec3 com;            // link frame [m]
  Mat3 I_com;          // link frame [kg·m²]
  double armature;     // [kg·m²]
};

class Model {
 public:
  // Validates and builds. Throws semsafe::Error (kInvalidArgument / kNotFinite) naming the field.
  explicit Model(ModelDescription description);

  // --- loaders (all throw semsafe::Error with file/field context) ---
  static Model from_dh(const std::string& name, const std::vector<DhJoint>& joints,
                       const Iso3& base = Iso3::Identity(), const Vec3& gravity = Vec3(0, 0, -9.81));
  // A semsafe robot JSON file (format "semsafe.robot/1", see models/README.md).
  static Model from_json_file(const std::string& path);
  static Model from_json_string(const std::string& json, const std::string& origin = "<string>");
  static Model from_urdf_file(const std::string& path, const UrdfOptions& options = {});
  static Model from_urdf_string(const std::string& xml, const UrdfOptions& options = {});

  // A copy with another base pose (the base placement is part of the model so that every
  // algorithm produces world-frame results for a robot in a cell).
  Model with_base(const Iso3& base) const;
  // A copy with `tool` mounted on frame `mount_frame`: the tool's mass is merged into the mount
  // link, its collision shapes and frames (the TCP is named "<tool>_tcp" and also "tcp") added.
  Model with_tool(const ToolDescription& tool, const std::string& mount_frame = "flange") const;

  const std::string& name() const noexcept { return desc_.name; }
  int dof() const noexcept { return static_cast<int>(desc_.links.size()); }
  const Iso3& base() const noexcept { return desc_.base; }
  const Vec3& gravity() const noexcept { return desc_.gravity; }
  const LinkSpec& link(int j) const { return desc_.links.at(static_cast<std::size_t>(j)); }
  const std::vector<LinkSpec>& links() const noexcept { return desc_.links; }
  int parent(int j) const noexcept { return parents_[static_cast<std::size_t>(j)]; }
  const std::vector<FrameSpec>& frames() const noexcept { return desc_.frames; }
  const std::vector<CollisionShape>& base_collision() const noexcept { return desc_.base_collision; }
  const std::vector<std::string>& notes() const noexcept { return desc_.notes; }
  const ModelDescription& description() const noexcept { return desc_; }
  const CompiledLink& compiled(int j) const noexcept { return compiled_[static_cast<std::size_t>(j)]; }

  // Frame lookup; −1 when absent.
  int frame_id(const std::string& name) const noexcept;
  // Frame lookup that throws semsafe::Error (kInvalidArgument) naming the missing frame.
  int require_frame(const std::string& name) const;
  int link_id(const std::string& name) const noexcept;
  // True when link `ancestor` is `j` or lies on the path from `j` to the base.
  bool is_ancestor(int ancestor, int j) const noexcept;

  // Limits as vectors (size dof).
  Eigen::VectorXd position_min() const;
  Eigen::VectorXd position_max() const;
  Eigen::VectorXd velocity_max() const;
  Eigen::VectorXd acceleration_max() const;
  Eigen::VectorXd torque_max() const;
  double total_mass() const noexcept;

 private:
  void validate();
  ModelDescription desc_;
  std::vector<int> parents_;
  std::vector<CompiledLink> compiled_;
  std::vector<unsigned char> ancestor_;  // dof × dof, ancestor_[a*dof + j]
};

// A robot placed in a cell, with its tool.
struct CellRobot {
  std::string name;     // e.g. "ur5e"
  std::string role;     // e.g. "left" / "right"
  Model model;          // base pose and tool already applied
  std::string tool_name;
};

// The work cell: robots, their base poses and tools, and the table (a plane z = table_height
// whose upper half-space is free).
struct Cell {
  std::string name;
  std::vector<CellRobot> robots;
  double table_height = 0.0;  // [m], world z of the table surface
  std::vector<std::string> notes;

  // A cell JSON file (format "semsafe.cell/1"); robot and tool files are resolved relative to it.
  static Cell from_json_file(const std::string& path);
  int total_dof() const noexcept;
  int robot_index(const std::string& name) const noexcept;
};

// Loads a tool JSON (format "semsafe.tool/1").
ToolDescription load_tool_json_file(const std::string& path);

// The directory holding the shipped models (models/ in the source tree, or the installed share
// directory); overridable with the SEMSAFE_MODELS_DIR environment variable.
std::string shipped_models_dir();

}  // namespace semsafe
