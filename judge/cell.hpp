#pragma once
// The judge's own view of the cell: KDL chains and collision shapes read from the cell, robot and
// tool JSON files by the judge's own parser. Internal to semsafe_judge.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <kdl/chain.hpp>
#include <kdl/frames.hpp>
#include <string>
#include <vector>

namespace semsafe::judge::detail {

// A capsule (a == b: a sphere) fixed to a frame of the arm.
struct Shape {
  Eigen::Vector3d a = Eigen::Vector3d::Zero(), b = Eigen::Vector3d::Zero();
  double radius = 0.0;
  std::string name;
};

struct ArmSpec {
  std::string name;
  KDL::Frame base;           // world_T_base
  KDL::Chain chain;          // the DH joints (segment i's tip = DH frame i+1), then a fixed "tcp" segment
  int dof = 0;
  std::vector<std::string> joint_names, link_names;
  std::vector<double> q_min, q_max, v_max, tau_max;
  std::vector<double> mass;              // per link [kg]
  std::vector<Eigen::Vector3d> com;      // per link, in its DH frame [m]
  std::vector<std::vector<Shape>> link_shapes;  // per link, in its DH frame
  std::vector<Shape> tool_shapes;        // in the flange frame (DH frame dof)
  double tool_mass = 0.0;
  Eigen::Vector3d tool_com = Eigen::Vector3d::Zero();  // flange frame
};

struct CellSpec {
  std::string name;
  double table_height = 0.0;
  std::vector<ArmSpec> arms;
};

// Reads a "semsafe.cell/1" file and the files it names. Throws semsafe::Error (kIo, kParse).
CellSpec load_cell(const std::string& cell_file);

}  // namespace semsafe::judge::detail
