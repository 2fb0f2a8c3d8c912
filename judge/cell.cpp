// The judge's cell loader: its own reading of the cell, robot and tool JSON (standard DH robots).
#include "cell.hpp"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "semsafe/error.hpp"

namespace semsafe::judge::detail {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

[[noreturn]] void fail(const std::string& where, const std::string& what) { throw Error(ErrorCode::kParse, "judge: " + where + ": " + what); }

json read(const fs::path& path) {
  std::ifstream f(path);
  if (!f) throw Error(ErrorCode::kIo, "judge: cannot read " + path.string());
  try {
    return json::parse(f);
  } catch (const std::exception& e) {
    fail(path.string(), e.what());
  }
}

double number(const json& j, const std::string& where) {
  if (!j.is_number()) fail(where, "expected a number");
  return j.get<double>();
}

Eigen::Vector3d vec3(const json& j, const std::string& where) {
  if (!j.is_array() || j.size() != 3) fail(where, "expected 3 numbers");
  return {number(j[0], where), number(j[1], where), number(j[2], where)};
}

KDL::Frame pose(const json& j, const std::string& where) {
  KDL::Frame f = KDL::Frame::Identity();
  if (j.contains("xyz")) {
    const Eigen::Vector3d p = vec3(j["xyz"], where + ".xyz");
    f.p = KDL::Vector(p.x(), p.y(), p.z());
  }
  if (j.contains("rpy")) {
    const Eigen::Vector3d r = vec3(j["rpy"], where + ".rpy");
    f.M = KDL::Rotation::RPY(r.x(), r.y(), r.z());
  } else if (j.contains("quat_wxyz")) {
    const json& q = j["quat_wxyz"];
    if (!q.is_array() || q.size() != 4) fail(where + ".quat_wxyz", "expected 4 numbers");
    const double w = number(q[0], where), x = number(q[1], where), y = number(q[2], where), z = number(q[3], where);
    const double n = std::sqrt(w * w + x * x + y * y + z * z);
    if (!(n > 0.0)) fail(where + ".quat_wxyz", "zero quaternion");
    f.M = KDL::Rotation::Quaternion(x / n, y / n, z / n, w / n);
  }
  return f;
}

std::vector<Shape> shapes(const json& list, const std::string& where) {
  std::vector<Shape> out;
  if (!list.is_array()) return out;
  for (std::size_t i = 0; i < list.size(); ++i) {
    const json& s = list[i];
    const std::string w = where + "[" + std::to_string(i) + "]";
    Shape sh;
    sh.name = s.value("name", "shape" + std::to_string(i));
    if (s.contains("capsule")) {
      sh.a = vec3(s["capsule"].at("a"), w + ".capsule.a");
      sh.b = vec3(s["capsule"].at("b"), w + ".capsule.b");
      sh.radius = number(s["capsule"].at("radius"), w + ".capsule.radius");
    } else if (s.contains("sphere")) {
      sh.a = sh.b = vec3(s["sphere"].at("center"), w + ".sphere.center");
      sh.radius = number(s["sphere"].at("radius"), w + ".sphere.radius");
    } else {
      fail(w, "expected a capsule or a sphere");
    }
    out.push_back(sh);
  }
  return out;
}

ArmSpec load_arm(const json& r, const fs::path& dir, const std::string& where) {
  ArmSpec arm;
  arm.name = r.at("name").get<std::string>();
  arm.base = r.contains("base") ? pose(r["base"], where + ".base") : KDL::Frame::Identity();
  if (r.contains("mount_frame") && r["mount_frame"] != "flange") fail(where + ".mount_frame", "the judge supports tools on the flange only");
  const fs::path robot_path = dir / r.at("model").get<std::string>();
  const json robot = read(robot_path);
  const std::string rp = robot_path.filename().string();
  if (robot.value("kinematics", "") != "dh_standard") fail(rp, "the judge reads robots of kinematics \"dh_standard\" only");
  const json& joints = robot.at("joints");
  for (std::size_t i = 0; i < joints.size(); ++i) {
    const json& j = joints[i];
    const std::string w = rp + ": joints[" + std::to_string(i) + "]";
    const double d = number(j.at("d"), w + ".d"), a = number(j.at("a"), w + ".a"), alpha = number(j.at("alpha"), w + ".alpha");
    const double theta = j.contains("theta_offset") ? number(j["theta_offset"], w + ".theta_offset") : 0.0;
    arm.chain.addSegment(KDL::Segment(j.at("link").get<std::string>(), KDL::Joint(KDL::Joint::RotZ), KDL::Frame::DH(a, alpha, d, theta)));
    arm.joint_names.push_back(j.at("joint").get<std::string>());
    arm.link_names.push_back(j.at("link").get<std::string>());
    const json& lim = j.at("limits");
    arm.q_min.push_back(number(lim.at("position")[0], w + ".limits.position[0]"));
    arm.q_max.push_back(number(lim.at("position")[1], w + ".limits.position[1]"));
    arm.v_max.push_back(number(lim.at("velocity"), w + ".limits.velocity"));
    arm.tau_max.push_back(number(lim.at("torque"), w + ".limits.torque"));
    arm.mass.push_back(number(j.at("mass"), w + ".mass"));
    arm.com.push_back(j.contains("com") ? vec3(j["com"], w + ".com") : Eigen::Vector3d::Zero());
    arm.link_shapes.push_back(j.contains("collision") ? shapes(j["collision"], w + ".collision") : std::vector<Shape>{});
  }
  arm.dof = static_cast<int>(joints.size());
  KDL::Frame tcp = KDL::Frame::Identity();
  if (r.contains("tool")) {
    const fs::path tool_path = dir / r["tool"].get<std::string>();
    const json tool = read(tool_path);
    const std::string tp = tool_path.filename().string();
    if (tool.contains("tcp")) tcp = pose(tool["tcp"], tp + ": tcp");
    arm.tool_mass = tool.contains("mass") ? number(tool["mass"], tp + ": mass") : 0.0;
    arm.tool_com = tool.contains("com") ? vec3(tool["com"], tp + ": com") : Eigen::Vector3d::Zero();
    arm.tool_shapes = tool.contains("collision") ? shapes(tool["collision"], tp + ": collision") : std::vector<Shape>{};
  }
  arm.chain.addSegment(KDL::Segment("tcp", KDL::Joint(KDL::Joint::None), tcp));
  return arm;
}

}  // namespace

CellSpec load_cell(const std::string& cell_file) try {
  const fs::path path(cell_file);
  const json cell = read(path);
  CellSpec c;
  c.name = cell.value("name", "");
  c.table_height = cell.contains("table_height") ? number(cell["table_height"], "table_height") : 0.0;
  const json& robots = cell.at("robots");
  for (std::size_t i = 0; i < robots.size(); ++i)
    c.arms.push_back(load_arm(robots[i], path.parent_path(), path.filename().string() + ": robots[" + std::to_string(i) + "]"));
  if (c.arms.empty()) fail(cell_file, "no robots");
  return c;
} catch (const nlohmann::json::exception& e) {
  fail(cell_file, e.what());  // a missing or mistyped field
}

}  // namespace semsafe::judge::detail
