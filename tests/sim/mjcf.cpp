#include "mjcf.hpp"

#include <unistd.h>

#include <Eigen/Geometry>
#include <atomic>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace semsafe::testing {

namespace {

std::string num(double x) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", x);
  return buf;
}

std::string vec(const Vec3& v) { return num(v.x()) + " " + num(v.y()) + " " + num(v.z()); }

std::string quat(const Mat3& R) {
  const Eigen::Quaterniond q(R);
  return num(q.w()) + " " + num(q.x()) + " " + num(q.y()) + " " + num(q.z());
}

// LinkSpec::armature (reflected rotor inertia, MuJoCo's joint armature) when the Model has it, else 0:
// resolved at compile time so that the generator follows the Model's fields.
template <typename L>
auto armature_of(const L& l, int) -> decltype(static_cast<double>(l.armature)) {
  return l.armature;
}
template <typename L>
double armature_of(const L&, long) {
  return 0.0;
}

void emit_link(std::ostringstream& out, const Model& m, int arm, int j, int depth, double damping) {
  const LinkSpec& l = m.link(j);
  const std::string ind(static_cast<std::size_t>(2 * depth), ' ');
  // (built by appending: GCC 12 warns falsely (-Wrestrict) on "a" + std::string + "_")
  std::string prefix("a");
  prefix.append(std::to_string(arm)).append("_");
  out << ind << "<body name=\"" << prefix << l.name << "\" pos=\"" << vec(l.joint_placement.translation())
      << "\" quat=\"" << quat(l.joint_placement.linear()) << "\">\n";
  const Mat3& I = l.inertia.rotational;
  out << ind << "  <inertial pos=\"" << vec(l.inertia.com) << "\" mass=\"" << num(l.inertia.mass)
      << "\" fullinertia=\"" << num(I(0, 0)) << " " << num(I(1, 1)) << " " << num(I(2, 2)) << " " << num(I(0, 1))
      << " " << num(I(0, 2)) << " " << num(I(1, 2)) << "\"/>\n";
  out << ind << "  <joint name=\"" << prefix << l.joint_name << "\" type=\"hinge\" pos=\"0 0 0\" axis=\""
      << vec(l.axis) << "\" limited=\"false\" damping=\"" << num(damping) << "\" armature=\"" << num(armature_of(l, 0))
      << "\" frictionloss=\"0\" stiffness=\"0\"/>\n";
  for (int c = j + 1; c < m.dof(); ++c)
    if (m.parent(c) == j) emit_link(out, m, arm, c, depth + 1, damping);
  out << ind << "</body>\n";
}

}  // namespace

std::string mjcf_from_models(const std::vector<Model>& models, const MjcfOptions& o) {
  std::ostringstream out;
  const Vec3 g = models.empty() ? Vec3(0, 0, -9.81) : models.front().gravity();
  out << "<mujoco model=\"semsafe_crosscheck\">\n"
      << "  <compiler angle=\"radian\" inertiafromgeom=\"false\" boundmass=\"0\" boundinertia=\"0\" "
         "balanceinertia=\"false\"/>\n"
      << "  <option timestep=\"" << num(o.timestep) << "\" integrator=\"" << o.integrator << "\" gravity=\""
      << vec(g) << "\">\n"
      << "    <flag contact=\"disable\" energy=\"enable\"/>\n"
      << "  </option>\n"
      << "  <worldbody>\n";
  for (std::size_t a = 0; a < models.size(); ++a) {
    const Model& m = models[a];
    out << "    <body name=\"a" << a << "_base\" pos=\"" << vec(m.base().translation()) << "\" quat=\""
        << quat(m.base().linear()) << "\">\n";
    for (int j = 0; j < m.dof(); ++j)
      if (m.parent(j) < 0) emit_link(out, m, static_cast<int>(a), j, 3, o.damping);
    out << "    </body>\n";
  }
  out << "  </worldbody>\n</mujoco>\n";
  return out.str();
}

std::string write_temp_file(const std::string& stem, const std::string& text) {
  static std::atomic<int> counter{0};
  const auto path = std::filesystem::temp_directory_path() /
                    (stem + "_" + std::to_string(::getpid()) + "_" + std::to_string(counter++) + ".xml");
  std::ofstream f(path);
  f << text;
  f.close();
  return path.string();
}

}  // namespace semsafe::testing
