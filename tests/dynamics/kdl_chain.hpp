#pragma once
// Builds an Orocos KDL chain straight from a semsafe robot JSON (and optional tool JSON), with its
// own parsing and its own inertia arithmetic, so that KDL serves as an independent reference for
// semsafe's loaders and algorithms alike.
#include <Eigen/Core>
#include <fstream>
#include <kdl/chain.hpp>
#include <kdl/frames.hpp>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

namespace semsafe::testing {

inline KDL::RotationalInertia kdl_inertia_from_json(double mass, const nlohmann::json& in) {
  if (in.is_array())
    return KDL::RotationalInertia(in[0], in[1], in[2], in[3], in[4], in[5]);
  const auto& c = in.at("solid_cylinder");
  const double r = c.at("radius"), L = c.at("length");
  const std::string ax = c.at("axis");
  const double axial = 0.5 * mass * r * r, tr = mass * (3 * r * r + L * L) / 12.0;
  return KDL::RotationalInertia(ax == "x" ? axial : tr, ax == "y" ? axial : tr, ax == "z" ? axial : tr, 0, 0, 0);
}

inline nlohmann::json read_json(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw std::runtime_error("cannot open " + path);
  return nlohmann::json::parse(f);
}

inline KDL::Chain kdl_chain_from_json(const std::string& robot_path, const std::string& tool_path = "") {
  const nlohmann::json robot = read_json(robot_path);
  KDL::Chain chain;
  for (const auto& j : robot.at("joints")) {
    const double m = j.at("mass");
    const auto& c = j.at("com");
    KDL::RigidBodyInertia I(m, KDL::Vector(c[0], c[1], c[2]), kdl_inertia_from_json(m, j.at("inertia")));
    chain.addSegment(KDL::Segment(j.at("link").get<std::string>(), KDL::Joint(KDL::Joint::RotZ),
                                  KDL::Frame::DH(j.at("a"), j.at("alpha"), j.at("d"), j.value("theta_offset", 0.0)), I));
  }
  if (!tool_path.empty()) {
    const nlohmann::json tool = read_json(tool_path);
    const auto& xyz = tool.at("tcp").at("xyz");
    const auto& rpy = tool.at("tcp").at("rpy");
    const KDL::Frame tcp(KDL::Rotation::RPY(rpy[0], rpy[1], rpy[2]), KDL::Vector(xyz[0], xyz[1], xyz[2]));
    const double m = tool.at("mass");
    const auto& c = tool.at("com");
    // KDL wants the segment inertia in its tip frame (the TCP); the tool file gives it in the mount frame.
    const KDL::RigidBodyInertia mount(m, KDL::Vector(c[0], c[1], c[2]), kdl_inertia_from_json(m, tool.at("inertia")));
    chain.addSegment(KDL::Segment("tool", KDL::Joint(KDL::Joint::None), tcp, tcp.Inverse() * mount));
  }
  return chain;
}

}  // namespace semsafe::testing
