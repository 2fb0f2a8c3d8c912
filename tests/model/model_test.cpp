// Model loading and validation: shipped models load, DH and URDF give identical kinematics and
// dynamics, tools merge as composite bodies, and every kind of bad input is rejected with a message
// that names the offending field.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <regex>

#include "semsafe/dynamics.hpp"
#include "semsafe/model.hpp"
#include "paths.hpp"

namespace {

using semsafe::Error;
using semsafe::Model;
using semsafe::testing::model_path;

std::string slurp(const std::string& path) {
  std::ifstream f(path);
  return std::string(std::istreambuf_iterator<char>(f), {});
}

// Expects `fn` to throw semsafe::Error whose message contains `needle`.
template <typename F>
void expect_error(F&& fn, const std::string& needle) {
  try {
    fn();
    ADD_FAILURE() << "no error thrown; expected one mentioning '" << needle << "'";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << "message: " << e.what();
  }
}

TEST(Model, ShippedModelsLoadWithExpectedStructure) {
  const Model ur5e = Model::from_json_file(model_path("robots/ur5e.json"));
  EXPECT_EQ(ur5e.dof(), 6);
  EXPECT_NEAR(ur5e.total_mass(), 3.7 + 8.393 + 2.33 + 1.219 + 1.219 + 0.1879, 1e-12);  // paper Table 1
  EXPECT_DOUBLE_EQ(ur5e.link(0).limits.torque_max, 150.0);
  EXPECT_DOUBLE_EQ(ur5e.link(5).limits.torque_max, 28.0);
  EXPECT_NEAR(ur5e.link(0).limits.velocity_max, M_PI, 1e-12);  // 180 °/s
  const Model ur10e = Model::from_json_file(model_path("robots/ur10e.json"));
  EXPECT_NEAR(ur10e.total_mass(), 7.369 + 13.051 + 3.989 + 2.1 + 1.98 + 0.615, 1e-12);  // paper Table 2
  EXPECT_NEAR(ur10e.link(1).limits.velocity_max, 2.0 * M_PI / 3.0, 1e-12);              // 120 °/s
  EXPECT_DOUBLE_EQ(ur10e.link(1).limits.torque_max, 330.0);
  const Model wam = Model::from_json_file(model_path("robots/wam.json"));
  EXPECT_EQ(wam.dof(), 7);
  EXPECT_DOUBLE_EQ(wam.link(3).limits.position_min, -0.9);
  for (const Model* m : {&ur5e, &ur10e, &wam}) {
    EXPECT_GE(m->frame_id("flange"), 0);
    EXPECT_GE(m->frame_id("base"), 0);
    for (const auto& l : m->links()) EXPECT_FALSE(l.collision.empty()) << m->name() << "/" << l.name;
  }
}

TEST(Model, DhForwardKinematicsMatchesClosedFormUr5e) {
  // UR5e fully stretched (q = 0): with standard DH, the flange is at x = a2 + a3, y = −(d4 + d6)
  // after the α rotations, z = d1 − d5.
  const Model m = Model::from_json_file(model_path("robots/ur5e.json"));
  semsafe::Data d(m);
  semsafe::forward_kinematics(m, d, Eigen::VectorXd::Zero(6));
  const semsafe::Vec3 p = d.frame[static_cast<std::size_t>(m.require_frame("flange"))].translation();
  EXPECT_NEAR(p.x(), -0.425 - 0.39225, 1e-15);
  EXPECT_NEAR(p.y(), -(0.10915 + 0.0823), 1e-15);
  EXPECT_NEAR(p.z(), 0.089159 - 0.09465, 1e-15);
}

class DhVsUrdf : public ::testing::TestWithParam<std::string> {};

TEST_P(DhVsUrdf, IdenticalKinematicsAndDynamics) {
  const Model dh = Model::from_json_file(model_path("robots/" + GetParam() + ".json"));
  const Model urdf = Model::from_urdf_file(model_path("robots/" + GetParam() + ".urdf"));
  ASSERT_EQ(dh.dof(), urdf.dof());
  for (int j = 0; j < dh.dof(); ++j) {
    EXPECT_EQ(dh.link(j).joint_name, urdf.link(j).joint_name);
    EXPECT_DOUBLE_EQ(dh.link(j).limits.position_max, urdf.link(j).limits.position_max);
    EXPECT_DOUBLE_EQ(dh.link(j).limits.torque_max, urdf.link(j).limits.torque_max);
    EXPECT_EQ(dh.link(j).collision.size(), urdf.link(j).collision.size());
  }
  semsafe::Data a(dh), b(urdf);
  const int fa = dh.require_frame("flange"), fb = urdf.require_frame("flange");
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> u(-M_PI, M_PI);
  double err_T = 0, err_M = 0, err_g = 0, err_cap = 0;
  for (int s = 0; s < 1000; ++s) {
    Eigen::VectorXd q(dh.dof()), qd(dh.dof());
    for (int j = 0; j < dh.dof(); ++j) {
      q[j] = u(rng);
      qd[j] = u(rng);
    }
    semsafe::forward_kinematics(dh, a, q);
    semsafe::forward_kinematics(urdf, b, q);
    err_T = std::max(err_T, (a.frame[static_cast<std::size_t>(fa)].matrix() - b.frame[static_cast<std::size_t>(fb)].matrix()).cwiseAbs().maxCoeff());
    // collision capsules end up at the same places in the world
    for (int j = 0; j < dh.dof(); ++j) {
      const auto J = static_cast<std::size_t>(j);
      for (std::size_t k = 0; k < dh.link(j).collision.size(); ++k) {
        const auto& ca = dh.link(j).collision[k];
        const auto& cb = urdf.link(j).collision[k];
        const semsafe::Vec3 a0 = a.p[J] + a.R[J] * ca.a, a1 = a.p[J] + a.R[J] * ca.b;
        const semsafe::Vec3 b0 = b.p[J] + b.R[J] * cb.a, b1 = b.p[J] + b.R[J] * cb.b;
        // a URDF cylinder has no orientation sign: compare the unordered pair of end points
        err_cap = std::max(err_cap, std::min(std::max((a0 - b0).norm(), (a1 - b1).norm()), std::max((a0 - b1).norm(), (a1 - b0).norm())));
        EXPECT_NEAR(ca.radius, cb.radius, 1e-15);
      }
    }
    // URDF carries no armature: compare the rigid-body part
    Eigen::MatrixXd arm = Eigen::MatrixXd::Zero(dh.dof(), dh.dof());
    for (int j = 0; j < dh.dof(); ++j) arm(j, j) = dh.link(j).armature;
    err_M = std::max(err_M, (semsafe::crba(dh, a, q) - arm - semsafe::crba(urdf, b, q)).cwiseAbs().maxCoeff());
    err_g = std::max(err_g, (semsafe::nonlinear_effects(dh, a, q, qd) - semsafe::nonlinear_effects(urdf, b, q, qd)).cwiseAbs().maxCoeff());
  }
  std::printf("[%s] DH vs URDF over 1000 states: flange pose %.2e, capsules %.2e m, M %.2e, c+g %.2e\n", GetParam().c_str(), err_T,
              err_cap, err_M, err_g);
  EXPECT_LT(err_T, 1e-12);
  EXPECT_LT(err_cap, 1e-12);
  EXPECT_LT(err_M, 1e-12);
  EXPECT_LT(err_g, 1e-10);
}

INSTANTIATE_TEST_SUITE_P(Arms, DhVsUrdf, ::testing::Values("ur5e", "ur10e", "wam"));

TEST(Model, ToolMergesAsCompositeBody) {
  const Model bare = Model::from_json_file(model_path("robots/ur5e.json"));
  const semsafe::ToolDescription tool = semsafe::load_tool_json_file(model_path("tools/robotiq_2f85.json"));
  const Model m = bare.with_tool(tool);
  EXPECT_NEAR(m.total_mass(), bare.total_mass() + 0.925, 1e-12);
  const int tcp = m.require_frame("tcp");
  EXPECT_GE(m.frame_id("robotiq_2f85_tcp"), 0);
  semsafe::Data d(m);
  semsafe::forward_kinematics(m, d, Eigen::VectorXd::Zero(6));
  const semsafe::Iso3 flange = d.frame[static_cast<std::size_t>(m.require_frame("flange"))];
  const semsafe::Iso3 t = d.frame[static_cast<std::size_t>(tcp)];
  EXPECT_LT((t.translation() - (flange * semsafe::Vec3(0, 0, 0.15))).norm(), 1e-15);
  EXPECT_EQ(m.link(5).collision.size(), bare.link(5).collision.size() + 2);
  // Gravity torque of the wrist-1 joint at q = 0 grows by exactly the tool's weight times its
  // horizontal lever arm about that joint's axis.
  semsafe::Data db(bare);
  const Eigen::VectorXd q = Eigen::VectorXd::Zero(6);
  const Eigen::VectorXd g_bare = semsafe::gravity(bare, db, q);
  const Eigen::VectorXd g_tool = semsafe::gravity(m, d, q);
  const semsafe::Vec3 com_world = flange * semsafe::Vec3(0, 0, 0.058);
  for (int j = 0; j < 6; ++j) {
    const semsafe::Vec3 z = d.axis[static_cast<std::size_t>(j)], o = d.p[static_cast<std::size_t>(j)];
    const double expected = z.dot((com_world - o).cross(semsafe::Vec3(0, 0, 0.925 * 9.81)));
    EXPECT_NEAR(g_tool[j] - g_bare[j], expected, 1e-12) << "joint " << j;
  }
}

TEST(Model, CellLoadsBothArmsWithBasesAndTools) {
  const semsafe::Cell cell = semsafe::Cell::from_json_file(model_path("cells/dual_ur.json"));
  ASSERT_EQ(cell.robots.size(), 2u);
  EXPECT_EQ(cell.total_dof(), 12);
  EXPECT_EQ(cell.robot_index("ur10e"), 1);
  EXPECT_EQ(cell.robot_index("left"), 0);
  const auto& ur10e = cell.robots[1].model;
  EXPECT_NEAR((ur10e.base().translation() - semsafe::Vec3(1.2, 0, 0)).norm(), 0.0, 1e-15);
  EXPECT_EQ(cell.robots[0].tool_name, "robotiq_2f85");
  EXPECT_EQ(cell.robots[1].tool_name, "barretthand");
  // The base pose moves everything rigidly: flange of the placed arm = base · flange of the bare arm.
  const Model bare = Model::from_json_file(model_path("robots/ur10e.json"));
  semsafe::Data a(ur10e), b(bare);
  Eigen::VectorXd q(6);
  q << 0.3, -1.1, 1.4, -0.2, 0.5, 0.9;
  semsafe::forward_kinematics(ur10e, a, q);
  semsafe::forward_kinematics(bare, b, q);
  const semsafe::Iso3 expect = ur10e.base() * b.frame[static_cast<std::size_t>(bare.require_frame("flange"))];
  EXPECT_LT((a.frame[static_cast<std::size_t>(ur10e.require_frame("flange"))].matrix() - expect.matrix()).cwiseAbs().maxCoeff(), 1e-14);
  // Gravity torques do not depend on a base translation or a yaw about world z.
  const Model placed_bare = bare.with_base(ur10e.base());
  semsafe::Data c(placed_bare);
  EXPECT_LT((semsafe::gravity(placed_bare, c, q) - semsafe::gravity(bare, b, q)).cwiseAbs().maxCoeff(), 1e-12);
}

// --- validation ---------------------------------------------------------------------------------

semsafe::ModelDescription one_link() {
  semsafe::ModelDescription d;
  d.name = "probe";
  semsafe::LinkSpec l;
  l.name = "l1";
  l.joint_name = "j1";
  l.limits = {-1.0, 1.0, 1.0, 1.0, 1.0};
  l.inertia = semsafe::Inertia::solid_cylinder(1.0, 0.05, 0.3, 2, semsafe::Vec3(0, 0, 0.15));
  d.links.push_back(l);
  return d;
}

TEST(ModelValidation, AcceptsAValidLink) { EXPECT_NO_THROW(Model m(one_link())); }

TEST(ModelValidation, RejectsNonPositiveMass) {
  auto d = one_link();
  d.links[0].inertia.mass = 0.0;
  expect_error([&] { Model m(d); }, "mass: must be > 0");
}

TEST(ModelValidation, RejectsAsymmetricInertia) {
  auto d = one_link();
  d.links[0].inertia.rotational(0, 1) = 0.01;
  expect_error([&] { Model m(d); }, "not symmetric");
}

TEST(ModelValidation, RejectsIndefiniteInertia) {
  auto d = one_link();
  d.links[0].inertia.rotational(2, 2) = -0.001;
  expect_error([&] { Model m(d); }, "not positive definite");
}

TEST(ModelValidation, RejectsTriangleInequalityViolation) {
  auto d = one_link();
  d.links[0].inertia.rotational = semsafe::Vec3(0.01, 0.01, 0.05).asDiagonal();
  expect_error([&] { Model m(d); }, "triangle inequality");
}

TEST(ModelValidation, RejectsUnorderedAndNonPositiveLimits) {
  auto d = one_link();
  d.links[0].limits.position_min = 2.0;
  expect_error([&] { Model m(d); }, "position_min (2) must be < position_max (1)");
  d = one_link();
  d.links[0].limits.torque_max = 0.0;
  expect_error([&] { Model m(d); }, "torque_max: must be > 0");
  d = one_link();
  d.links[0].limits.velocity_max = -1.0;
  expect_error([&] { Model m(d); }, "velocity_max: must be > 0");
}

TEST(ModelValidation, RejectsNonFiniteNumbers) {
  auto d = one_link();
  d.links[0].inertia.com.x() = NAN;
  expect_error([&] { Model m(d); }, "com: contains NaN or Inf");
  d = one_link();
  d.links[0].limits.acceleration_max = INFINITY;
  expect_error([&] { Model m(d); }, "acceleration_max: not a finite number");
  d = one_link();
  d.base.translation().x() = NAN;
  expect_error([&] { Model m(d); }, "base: contains NaN or Inf");
}

TEST(ModelValidation, RejectsNegativeArmature) {
  auto d = one_link();
  d.links[0].armature = -0.1;
  expect_error([&] { Model m(d); }, "armature: must be >= 0");
}

TEST(ModelValidation, RejectsBadStructure) {
  auto d = one_link();
  d.links.push_back(d.links[0]);
  expect_error([&] { Model m(d); }, "duplicate link name 'l1'");
  d = one_link();
  d.links[0].parent = 0;
  expect_error([&] { Model m(d); }, "parent index 0 must be in [-1, -1]");
  d = one_link();
  d.links[0].axis = semsafe::Vec3::Zero();
  expect_error([&] { Model m(d); }, "axis: is zero");
  d = one_link();
  d.links.clear();
  expect_error([&] { Model m(d); }, "has no movable joints");
}

TEST(ModelJson, RejectsUnknownFieldsWithJsonPath) {
  std::string text = slurp(model_path("robots/ur5e.json"));
  text.replace(text.find("\"mass\""), 6, "\"masss\"");
  expect_error([&] { Model::from_json_string(text, "ur5e-typo"); }, "ur5e-typo: $.joints[0].masss: unknown field");
}

TEST(ModelJson, RejectsMalformedAndWrongTypes) {
  expect_error([] { Model::from_json_string("{\"format\": ", "trunc"); }, "trunc: $: not valid JSON");
  expect_error([] { Model::from_json_string("{\"format\": \"semsafe.robot/2\", \"name\": \"x\", \"kinematics\": \"dh_standard\", \"joints\": []}"); },
               "$.format: expected \"semsafe.robot/1\"");
  std::string text = slurp(model_path("robots/ur5e.json"));
  text.replace(text.find("\"d\": 0.089159"), 13, "\"d\": \"0.089\"");
  expect_error([&] { Model::from_json_string(text); }, "$.joints[0].d: expected a number");
  expect_error([] { Model::from_json_file("/nonexistent/robot.json"); }, "/nonexistent/robot.json: cannot open file");
}

TEST(ModelUrdf, RejectsUnsupportedJointTypesAndMalformedXml) {
  const std::string prismatic = R"(<robot name="p"><link name="base"/><link name="l1"><inertial><mass value="1"/>
    <inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
    <joint name="slide" type="prismatic"><parent link="base"/><child link="l1"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="1" effort="10" velocity="1"/></joint></robot>)";
  expect_error([&] { Model::from_urdf_string(prismatic); }, "unsupported joint type 'prismatic'");
  expect_error([] { Model::from_urdf_string("<robot name=\"x\"><link name=\"a\"></robot>"); }, "could not parse");
  expect_error([] { Model::from_urdf_string("not xml at all"); }, "no <robot> element");
  const std::string massless = R"(<robot name="m"><link name="base"/><link name="l1"/>
    <joint name="j" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="10" velocity="1"/></joint></robot>)";
  expect_error([&] { Model::from_urdf_string(massless); }, "has no mass");
}

// TinyXML (under urdfdom) reads past the text at a truncated UTF-8 sequence (tests/capi/fuzz
// found it: "…xyz=\"0.0 0.0!\xE1\x12" at the end of the text, a heap overread under ASan).
// Such text, and any other ill-formed UTF-8 or a NUL, is rejected before the parser with the
// byte offset; well-formed multi-byte UTF-8 still loads.
TEST(ModelUrdf, RejectsIllFormedUtf8AndNulBeforeTheParser) {
  const std::string good = slurp(model_path("robots/ur5e.urdf"));
  const std::size_t at = good.find("<link");
  ASSERT_NE(at, std::string::npos);
  auto with = [&](const std::string& bytes) { return good.substr(0, at) + bytes + good.substr(at); };
  // accepted: 2-, 3- and 4-byte sequences in a comment, and the model is the same as without
  const Model ref = Model::from_urdf_string(good);
  const Model utf = Model::from_urdf_string(with("<!-- Gelenk f\xC3\xBCr den UR5e \xE2\x80\x94 \xF0\x9F\xA4\x96 -->"));
  EXPECT_EQ(utf.dof(), ref.dof());
  EXPECT_EQ(utf.link(2).joint_name, ref.link(2).joint_name);
  const std::string offset = std::to_string(at + 5);
  struct Bad { const char* bytes; const char* what; } bad[] = {
      {"<!-- \xE1\x12 -->", "not valid UTF-8"},      // the fuzzer's: 3-byte lead, no continuation
      {"<!-- \xC0\x80 -->", "not valid UTF-8"},      // overlong NUL
      {"<!-- \xED\xA0\x80 -->", "not valid UTF-8"},  // a UTF-16 surrogate
      {"<!-- \xF4\x90\x80\x80 -->", "not valid UTF-8"},  // above U+10FFFF
      {"<!-- \x80 -->", "not valid UTF-8"},          // a lone continuation byte
      {"<!-- \xFF -->", "not valid UTF-8"},
  };
  for (const Bad& b : bad) expect_error([&] { Model::from_urdf_string(with(b.bytes)); }, "urdf: byte " + offset + " is " + b.what);
  std::string nul = with("<!--   -->");
  nul[at + 5] = '\0';
  expect_error([&] { Model::from_urdf_string(nul); }, "urdf: byte " + offset + " is a NUL");
  // truncated at the very end of the text (the fuzzer's case): the lead byte is the last byte
  expect_error([&] { Model::from_urdf_string(good + "\xE1"); }, "urdf: byte " + std::to_string(good.size()) + " is not valid UTF-8");
}

// The XML reader recurses per element level: 50 000 levels overflowed the stack (the process
// died). Depth beyond 64 is refused before the reader runs, at the byte where it happens; what is
// not an element is not counted (comments, self-closing tags, '>' and '/' in quoted attribute
// values), and the real model with those still loads unchanged.
TEST(ModelUrdf, RefusesDeepNestingBeforeTheParser) {
  const std::string good = slurp(model_path("robots/ur5e.urdf"));
  const std::size_t at = good.find("<link");
  ASSERT_NE(at, std::string::npos);
  auto with = [&](const std::string& text) { return good.substr(0, at) + text + good.substr(at); };
  std::string deep;
  for (int k = 0; k < 50000; ++k) deep += "<a>";
  for (int k = 0; k < 50000; ++k) deep += "</a>";
  // <robot> is level 1, so the 64th <a> is level 65
  expect_error([&] { Model::from_urdf_string(with(deep)); }, "urdf: byte " + std::to_string(at + 63 * 3) + ": elements nested deeper than 64");
  std::string ok_deep;  // 63 levels inside <robot>: accepted by the scan (urdfdom ignores unknown elements)
  for (int k = 0; k < 63; ++k) ok_deep += "<a>";
  for (int k = 0; k < 63; ++k) ok_deep += "</a>";
  const std::string not_elements = "<!-- " + deep + " --><b x=\"/>\" y='<a>'/><c z=\">\"></c>";
  const Model ref = Model::from_urdf_string(good);
  for (const std::string& extra : {ok_deep, not_elements}) {
    const Model m = Model::from_urdf_string(with(extra));
    EXPECT_EQ(m.dof(), ref.dof());
    EXPECT_EQ(m.link(5).joint_name, ref.link(5).joint_name);
  }
  // TinyXML ends a processing instruction (or CDATA, DOCTYPE) at its first '>': what follows is
  // elements to it, so the scan counts them (skipping to "?>" let this document crash the process)
  expect_error([&] { Model::from_urdf_string(with("<?pi >" + deep + " ?>")); }, "elements nested deeper than 64");
  expect_error([&] { Model::from_urdf_string(with("<![CDATA[>" + deep + "]]>")); }, "elements nested deeper than 64");
  expect_error([&] { Model::from_urdf_string(std::string((std::size_t{32} << 20) + 1, ' ') + good); }, "more than the 33554432");
}

TEST(ModelUrdf, ContinuousJointHasNoPositionLimits) {
  const std::string cont = R"(<robot name="c"><link name="base"/><link name="l1"><inertial><mass value="1"/>
    <inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><geometry><box size="0.1 0.2 0.4"/></geometry></collision></link>
    <joint name="spin" type="continuous"><parent link="base"/><child link="l1"/><axis xyz="0 1 0"/>
    <limit effort="10" velocity="2"/></joint></robot>)";
  const Model m = Model::from_urdf_string(cont);
  EXPECT_TRUE(std::isinf(m.link(0).limits.position_max));
  EXPECT_DOUBLE_EQ(m.link(0).limits.velocity_max, 2.0);
  // the box became the capsule along its longest (z) axis that contains it
  ASSERT_EQ(m.link(0).collision.size(), 1u);
  const auto& c = m.link(0).collision[0];
  EXPECT_NEAR((c.b - c.a).norm(), 0.4, 1e-15);
  EXPECT_NEAR(c.radius, std::hypot(0.05, 0.1), 1e-15);
}

TEST(ModelCell, ReportsTheFailingRobotFile) {
  const std::string dir = ::testing::TempDir();
  std::ofstream(dir + "/bad_cell.json") << R"({"format": "semsafe.cell/1", "name": "x",
    "robots": [{"name": "a", "model": "missing.json"}]})";
  expect_error([&] { semsafe::Cell::from_json_file(dir + "/bad_cell.json"); }, "$.robots[0].model: " + std::string(std::filesystem::path(dir + "/missing.json").lexically_normal()) + ": cannot open file");
}

}  // namespace
