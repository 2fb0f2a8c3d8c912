// semsafe-info: load a cell (or one robot) and print a model and dynamics summary.
//
//   semsafe-info [cell.json | robot.json | robot.urdf] [--q q1,q2,...]
//
// For every robot: joints and limits, mass, frames, collision shapes, and at the home posture
// (or --q) the TCP pose, gravity torques, the inertia matrix's diagonal and condition number, and
// the operational-space inertia's translational block.
#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <sstream>
#include <string>

#include "semsafe/dynamics.hpp"
#include "semsafe/model.hpp"
#include "semsafe/version.hpp"

namespace {

void summarize(const semsafe::Model& model, const std::string& label, const std::string& tool, const Eigen::VectorXd& q) {
  using namespace semsafe;
  std::printf("\n== %s: %s (%d DoF, %.3f kg moving mass%s%s)\n", label.c_str(), model.name().c_str(), model.dof(),
              model.total_mass(), tool.empty() ? "" : ", tool ", tool.c_str());
  const Vec3 b = model.base().translation();
  std::printf("   base at (%.3f, %.3f, %.3f) m\n", b.x(), b.y(), b.z());
  std::printf("   %-22s %9s %9s %8s %8s %8s\n", "joint", "q_min", "q_max", "qd_max", "qdd_max", "tau_max");
  for (const LinkSpec& l : model.links())
    std::printf("   %-22s %9.3f %9.3f %8.3f %8.2f %8.1f\n", l.joint_name.c_str(), l.limits.position_min, l.limits.position_max,
                l.limits.velocity_max, l.limits.acceleration_max, l.limits.torque_max);
  int shapes = static_cast<int>(model.base_collision().size());
  for (const LinkSpec& l : model.links()) shapes += static_cast<int>(l.collision.size());
  std::printf("   %zu frames, %d collision shapes\n", model.frames().size(), shapes);

  Data data(model);
  forward_kinematics(model, data, q);
  const int tcp = model.frame_id("tcp") >= 0 ? model.frame_id("tcp") : model.require_frame("flange");
  const Iso3& T = data.frame[static_cast<std::size_t>(tcp)];
  const Eigen::AngleAxisd aa(T.linear());
  std::printf("   q = [");
  for (int j = 0; j < model.dof(); ++j) std::printf("%s%.3f", j ? ", " : "", q[j]);
  std::printf("] rad\n");
  std::printf("   %s at (%.4f, %.4f, %.4f) m, rotation %.4f rad about (%.3f, %.3f, %.3f)\n",
              model.frames()[static_cast<std::size_t>(tcp)].name.c_str(), T.translation().x(), T.translation().y(),
              T.translation().z(), aa.angle(), aa.axis().x(), aa.axis().y(), aa.axis().z());
  const Eigen::VectorXd g = gravity(model, data, q);
  std::printf("   gravity torque g(q) = [");
  for (int j = 0; j < model.dof(); ++j) std::printf("%s%.3f", j ? ", " : "", g[j]);
  std::printf("] N·m\n");
  crba(model, data, q);
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(data.M);
  std::printf("   M(q) diagonal = [");
  for (int j = 0; j < model.dof(); ++j) std::printf("%s%.4f", j ? ", " : "", data.M(j, j));
  std::printf("] kg·m², cond(M) = %.1f\n", es.eigenvalues().maxCoeff() / es.eigenvalues().minCoeff());
  cholesky(data);
  frame_jacobian(model, data, tcp);
  const Matrix6Xd J = data.J;
  osc_terms(data, J);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> el(data.Lambda.topLeftCorner<3, 3>());
  std::printf("   task-space inertia Λ (translation) eigenvalues = [%.3f, %.3f, %.3f] kg, damping λ² = %.2g\n",
              el.eigenvalues()[0], el.eigenvalues()[1], el.eigenvalues()[2], data.lambda_damping);
}

}  // namespace

int main(int argc, char** argv) {
  std::string path = semsafe::shipped_models_dir() + "/cells/dual_ur.json";
  std::string qarg;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--q") && i + 1 < argc) qarg = argv[++i];
    else if (!std::strcmp(argv[i], "--help") || !std::strcmp(argv[i], "-h")) {
      std::printf("usage: semsafe-info [cell.json | robot.json | robot.urdf] [--q q1,q2,...]\n");
      return 0;
    } else path = argv[i];
  }
  std::printf("semsafe %s — model and dynamics summary of %s\n", SEMSAFE_VERSION_STRING, path.c_str());
  try {
    auto parse_q = [&](const semsafe::Model& m) {
      Eigen::VectorXd q = Eigen::VectorXd::Zero(m.dof());
      if (m.dof() == 6) q << 0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0;  // UR "home"-like posture
      else if (m.dof() == 7) q << 0.0, 0.5, 0.0, 1.5, 0.0, 0.5, 0.0;
      if (!qarg.empty()) {
        std::stringstream ss(qarg);
        std::string tok;
        int k = 0;
        while (std::getline(ss, tok, ',')) {
          if (k >= m.dof()) throw semsafe::Error(semsafe::ErrorCode::kSizeMismatch, "--q has more than dof values");
          q[k++] = std::stod(tok);
        }
        if (k != m.dof()) throw semsafe::Error(semsafe::ErrorCode::kSizeMismatch, "--q needs " + std::to_string(m.dof()) + " values");
      }
      return q;
    };
    const bool is_urdf = path.size() > 5 && path.substr(path.size() - 5) == ".urdf";
    if (!is_urdf && path.find("cell") != std::string::npos) {
      const semsafe::Cell cell = semsafe::Cell::from_json_file(path);
      std::printf("cell '%s': %zu robots, %d joints in all, table at z = %.3f m\n", cell.name.c_str(), cell.robots.size(),
                  cell.total_dof(), cell.table_height);
      for (const std::string& n : cell.notes) std::printf("   note: %s\n", n.c_str());
      for (const semsafe::CellRobot& r : cell.robots) summarize(r.model, r.name + " (" + r.role + ")", r.tool_name, parse_q(r.model));
    } else {
      const semsafe::Model m = is_urdf ? semsafe::Model::from_urdf_file(path) : semsafe::Model::from_json_file(path);
      summarize(m, "robot", "", parse_q(m));
      for (const std::string& n : m.notes()) std::printf("   note: %s\n", n.c_str());
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "semsafe-info: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
