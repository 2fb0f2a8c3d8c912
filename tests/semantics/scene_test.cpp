// Scene schema: the shipped scenes load, held objects move with the tool, and every class of bad
// input is rejected with an error that names the JSON path.
#include <gtest/gtest.h>

#include <cmath>

#include "semantics_test_util.hpp"
#include "semsafe/scene.hpp"

using namespace semsafe;
using namespace semsafe::semantics;
using semsafe::testing::cell_limits;
using semsafe::testing::expect_error;

namespace {

// A one-object scene whose object JSON is `object` (and optional extra top-level members).
std::string one_object(const std::string& object, const std::string& extra = "") {
  return R"({"format": "semsafe.scene/1", "arms": ["ur5e", "ur10e"], "objects": [)" + object + "]" + extra + "}";
}
const std::string kCube = R"({"vertices": [[-0.1,-0.1,-0.1],[0.1,-0.1,-0.1],[-0.1,0.1,-0.1],[0.1,0.1,-0.1],
                                          [-0.1,-0.1,0.1],[0.1,-0.1,0.1],[-0.1,0.1,0.1],[0.1,0.1,0.1]]})";
std::string cube_object(const std::string& id = "box", const std::string& more = "") {
  return R"({"id": ")" + id + R"(", "pose": {"xyz": [0.5, 0, 0.1]}, "polyhedron": )" + kCube + more + "}";
}

}  // namespace

TEST(Scene, AttributeVocabularyRoundTrips) {
  for (int i = 0; i < kNumAttributes; ++i) {
    const auto a = static_cast<Attribute>(i);
    ASSERT_EQ(attribute_from_name(attribute_name(a)), a);
  }
  EXPECT_FALSE(attribute_from_name("explosive").has_value());
  AttributeSet s;
  s.add(Attribute::kLiquid).add(Attribute::kElectronic);
  EXPECT_EQ(to_string(s), "electronic,liquid");
}

TEST(Scene, ShippedScenesLoad) {
  for (const char* name : {"table4_containers.json", "table4_electronics.json", "table4_fragile.json", "kitchen_hazards.json"}) {
    SCOPED_TRACE(name);
    const Scene s = semsafe::testing::shipped_scene(name);
    EXPECT_EQ(s.arms.size(), 2u);
    EXPECT_GE(s.objects.size(), 4u);
    EXPECT_GE(s.grasps.size(), 1u);
    for (const SceneObject& o : s.objects) EXPECT_GT(o.shape.num_vertices(), 3);
  }
  const Scene e = semsafe::testing::shipped_scene("table4_electronics.json");
  const int cup = e.object_index("starbucks_cup");
  ASSERT_GE(cup, 0);
  EXPECT_EQ(e.holder_of(cup), 0);
  EXPECT_EQ(e.held_by(1), e.object_index("funnel"));
  EXPECT_TRUE(e.objects[static_cast<std::size_t>(cup)].attributes.has(Attribute::kLiquid));
  // The laptop box is 0.33 × 0.23 × 0.02 centred at (0.6, 0.3, 0.01).
  const geometry::ConvexPolytope laptop = world_polytope(e, e.object_index("laptop"), {});
  EXPECT_NEAR(laptop.support(Vec3::UnitX()).x(), 0.6 + 0.165, 1e-12);
  EXPECT_NEAR(laptop.support(-Vec3::UnitZ()).z(), 0.0, 1e-12);
}

TEST(Scene, HeldObjectMovesWithTheTool) {
  const Scene s = semsafe::testing::shipped_scene("table4_containers.json");
  const int cup = s.object_index("starbucks_cup");
  Iso3 tcp_a = Iso3::Identity(), tcp_b = Iso3::Identity();
  tcp_a.translation() = Vec3(0.3, 0.2, 0.4);
  tcp_b.linear() = Eigen::AngleAxisd(0.7, Vec3::UnitY()).toRotationMatrix();
  tcp_b.translation() = Vec3(0.5, -0.1, 0.3);
  const std::array<Iso3, 2> pa = {tcp_a, Iso3::Identity()}, pb = {tcp_b, Iso3::Identity()};
  const geometry::ConvexPolytope wa = world_polytope(s, cup, pa), wb = world_polytope(s, cup, pb);
  ASSERT_EQ(wa.num_vertices(), wb.num_vertices());
  // The grasp is a pure rotation about the TCP, so the centroid sits at the TCP in both cases.
  EXPECT_NEAR((wa.centroid() - tcp_a.translation()).norm(), 0.0, 1e-12);
  EXPECT_NEAR((wb.centroid() - tcp_b.translation()).norm(), 0.0, 1e-12);
  // Rigidity: every vertex maps by the relative transform.
  const Iso3 rel = tcp_b * tcp_a.inverse();
  for (int v = 0; v < wa.num_vertices(); ++v) EXPECT_NEAR((rel * wa.vertex(v) - wb.vertex(v)).norm(), 0.0, 1e-12);
  // A free object ignores TCP poses.
  const int ball = s.object_index("yellow_ball");
  EXPECT_NEAR((world_polytope(s, ball, pb).centroid() - Vec3(0.55, 0, 0.03)).norm(), 0.0, 1e-12);
}

TEST(Scene, PolyhedronForms) {
  // half-spaces: the same cube
  const std::string hs = R"({"half_spaces": [{"normal":[1,0,0],"offset":0.1},{"normal":[-1,0,0],"offset":0.1},
      {"normal":[0,1,0],"offset":0.1},{"normal":[0,-1,0],"offset":0.1},{"normal":[0,0,2],"offset":0.2},{"normal":[0,0,-1],"offset":0.1}]})";
  const Scene a = parse_scene(one_object(R"({"id": "h", "pose": {}, "polyhedron": )" + hs + "}"), cell_limits());
  EXPECT_EQ(a.objects[0].shape.num_vertices(), 8);
  EXPECT_NEAR(a.objects[0].shape.diameter(), std::sqrt(3.0) * 0.2, 1e-12);
  // vertices + explicit faces of a tetrahedron
  const Scene t = parse_scene(one_object(R"({"id": "t", "pose": {}, "polyhedron": {"vertices": [[0,0,0],[1,0,0],[0,1,0],[0,0,1]],
      "faces": [[0,2,1],[0,1,3],[0,3,2],[1,2,3]]}})"), cell_limits());
  EXPECT_EQ(t.objects[0].shape.num_faces(), 4);
  // a cylinder is circumscribed: it contains the true cylinder's rim points
  const Scene c = parse_scene(one_object(R"({"id": "c", "pose": {}, "polyhedron": {"cylinder": {"radius": 0.05, "height": 0.1, "segments": 7}}})"),
                              cell_limits());
  for (int k = 0; k < 36; ++k) {
    const double ang = k * 0.17453292519943295;
    EXPECT_LE(c.objects[0].shape.max_face_violation(Vec3(0.05 * std::cos(ang), 0.05 * std::sin(ang), 0.05)), 1e-12);
  }
  // quaternion pose
  const Scene q = parse_scene(one_object(R"({"id": "q", "pose": {"quat_wxyz": [0.7071067811865476, 0, 0, 0.7071067811865476]}, "polyhedron": )" + kCube + "}"),
                              cell_limits());
  EXPECT_NEAR((q.objects[0].pose.linear() * Vec3::UnitX() - Vec3::UnitY()).norm(), 0.0, 1e-12);
}

TEST(Scene, RejectsBadInputWithJsonPaths) {
  const SceneLimits lim = cell_limits();
  auto parse = [&](const std::string& text) { return [text, lim] { (void)parse_scene(text, lim, "t.json"); }; };
  expect_error(parse("{nope"), {"t.json: $: not valid JSON"});
  expect_error(parse(R"({"format": "semsafe.scene/2", "objects": []})"), {"$.format", "semsafe.scene/1"});
  expect_error(parse(one_object(cube_object("box", R"(, "colour": "red")"))), {"$.objects[0].colour", "unknown field"});
  expect_error(parse(one_object(cube_object("box", R"(, "attributes": ["fragile", "explosive"])"))),
               {"$.objects[0].attributes[1]", "unknown attribute \"explosive\"", "vocabulary"});
  expect_error(parse(one_object(cube_object("a") + "," + cube_object("b") + "," + cube_object("a"))), {"$.objects[2].id", "duplicate object id"});
  expect_error(parse(one_object(cube_object("bad id!"))), {"$.objects[0].id", "invalid id"});
  // a key twice in one object is an error naming it (the reader would keep the last one silently);
  // the same key in sibling objects is not
  expect_error(parse(one_object(cube_object("box", R"(, "mass_kg": 0.2, "mass_kg": 0)"))), {"t.json: $.objects[0].mass_kg", "duplicate key"});
  expect_error(parse(R"({"format": "semsafe.scene/1", "objects": [], "objects": []})"), {"$.objects", "duplicate key"});
  EXPECT_NO_THROW(parse(one_object(cube_object("a") + "," + cube_object("b")))());
  // nesting beyond 64 levels is refused before it is built (and before any recursion could overflow)
  expect_error(parse(std::string(50000, '[') + std::string(50000, ']')), {"t.json: $[0][0]", "nested deeper than 64"});
  // a sliding object's velocity: at most 5 m/s; it round-trips through to_json
  expect_error(parse(one_object(cube_object("box", R"(, "velocity_mps": [4, 4, 0])"))), {"$.objects[0].velocity_mps", "speed above"});
  expect_error(parse(one_object(cube_object("box", R"(, "velocity_mps": [1, 0])"))), {"$.objects[0].velocity_mps"});
  {
    const Scene sc = parse_scene(one_object(cube_object("box", R"(, "velocity_mps": [0.25, -0.5, 0])")), lim, "t.json");
    EXPECT_EQ(sc.objects[0].velocity, Vec3(0.25, -0.5, 0.0));
    EXPECT_EQ(parse_scene(to_json(sc), lim, "again.json").objects[0].velocity, Vec3(0.25, -0.5, 0.0));
  }
  expect_error(parse(one_object(R"({"id": "x", "polyhedron": )" + kCube + "}")), {"$.objects[0].pose", "only held objects"});
  // Non-finite numbers: JSON cannot spell NaN or Inf; a literal that overflows a double is
  // reported by the JSON reader itself (before a path exists), with the literal.
  expect_error(parse(one_object(R"({"id": "x", "pose": {"xyz": [1e999, 0, 0]}, "polyhedron": )" + kCube + "}")),
               {"t.json: $", "not finite", "1e999"}, ErrorCode::kNotFinite);
  expect_error(parse(one_object(R"({"id": "x", "pose": {"xyz": [0, 0, 0]}, "polyhedron": {"vertices": [[0,0,0],[1,0,0],[0,1,0],[0,0,-1e999]]}})")),
               {"not finite", "-1e999"}, ErrorCode::kNotFinite);
  expect_error(parse(one_object(R"({"id": "x", "pose": {"xyz": [NaN, 0, 0]}, "polyhedron": )" + kCube + "}")), {"t.json: $", "not valid JSON"});
  // A cube plus its centre: the centre is strictly inside the hull → non-convex input.
  expect_error(parse(one_object(R"({"id": "x", "pose": {}, "polyhedron": {"vertices": [[-0.1,-0.1,-0.1],[0.1,-0.1,-0.1],[-0.1,0.1,-0.1],
      [0.1,0.1,-0.1],[-0.1,-0.1,0.1],[0.1,-0.1,0.1],[-0.1,0.1,0.1],[0.1,0.1,0.1],[0,0,0]]}})")),
               {"$.objects[0].polyhedron.vertices[8]", "non-convex input", "strictly inside"});
  // Points on a facet are allowed (dropped), not reported.
  EXPECT_NO_THROW(parse(one_object(R"({"id": "x", "pose": {}, "polyhedron": {"vertices": [[-0.1,-0.1,-0.1],[0.1,-0.1,-0.1],[-0.1,0.1,-0.1],
      [0.1,0.1,-0.1],[-0.1,-0.1,0.1],[0.1,-0.1,0.1],[-0.1,0.1,0.1],[0.1,0.1,0.1],[0,0,0.1]]}})"))());
  // Flat (degenerate) vertex set.
  expect_error(parse(one_object(R"({"id": "x", "pose": {}, "polyhedron": {"vertices": [[0,0,0],[1,0,0],[0,1,0],[1,1,0]]}})")),
               {"$.objects[0].polyhedron.vertices", "invalid polyhedron"});
  // Open surface: a cube with its top face missing.
  const std::string cube_faces_open = R"("faces": [[0,2,3,1],[0,1,5,4],[1,3,7,5],[3,2,6,7],[2,0,4,6]])";
  expect_error(parse(one_object(R"({"id": "x", "pose": {}, "polyhedron": {"vertices": [[-0.1,-0.1,-0.1],[0.1,-0.1,-0.1],[-0.1,0.1,-0.1],
      [0.1,0.1,-0.1],[-0.1,-0.1,0.1],[0.1,-0.1,0.1],[-0.1,0.1,0.1],[0.1,0.1,0.1]], )" + cube_faces_open + "}}")),
               {"$.objects[0].polyhedron.faces", "open or non-manifold"});
  // Degenerate face (two vertices) and non-planar face.
  expect_error(parse(one_object(R"({"id": "x", "pose": {}, "polyhedron": {"vertices": [[0,0,0],[1,0,0],[0,1,0],[0,0,1]],
      "faces": [[0,2,1],[0,1,3],[0,3],[1,2,3]]}})")), {"$.objects[0].polyhedron.faces[2]", "degenerate face"});
  expect_error(parse(one_object(R"({"id": "x", "pose": {}, "polyhedron": {"vertices": [[0,0,0],[1,0,0],[0,1,0],[0,0,1]],
      "faces": [[0,2,1,3],[0,1,3],[0,3,2],[1,2,3]]}})")), {"$.objects[0].polyhedron.faces[0]", "not planar"});
  // Unbounded half-space set.
  expect_error(parse(one_object(R"({"id": "x", "pose": {}, "polyhedron": {"half_spaces": [{"normal":[1,0,0],"offset":1},
      {"normal":[0,1,0],"offset":1},{"normal":[0,0,1],"offset":1},{"normal":[0,0,-1],"offset":1}]}})")),
               {"$.objects[0].polyhedron.half_spaces", "invalid polyhedron"});
  // Two shape forms at once.
  expect_error(parse(one_object(R"({"id": "x", "pose": {}, "polyhedron": {"box": {"size": [1,1,1]}, "cylinder": {"radius": 1, "height": 1}}})")),
               {"$.objects[0].polyhedron", "exactly one"});
  // Grasps.
  expect_error(parse(one_object(cube_object(), R"(, "grasps": [{"arm": "ur5e", "object": "mug"}])")),
               {"$.grasps[0].object", "grasp of unknown object \"mug\""});
  expect_error(parse(one_object(cube_object(), R"(, "grasps": [{"arm": "ur3", "object": "box"}])")), {"$.grasps[0].arm", "unknown arm"});
  expect_error(parse(one_object(cube_object(), R"(, "grasps": [{"arm": "ur5e", "object": "box"}, {"arm": "ur10e", "object": "box"}])")),
               {"$.grasps[1].object", "already held"});
  // Arms that do not match the cell.
  expect_error(parse(R"({"format": "semsafe.scene/1", "arms": ["ur10e", "ur5e"], "objects": []})"), {"$.arms", "does not match"});
  // Capacity.
  SceneLimits small = lim;
  small.max_objects = 2;
  expect_error([&] { (void)parse_scene(one_object(cube_object("a") + "," + cube_object("b") + "," + cube_object("c")), small); },
               {"$.objects", "exceed the declared capacity of 2"}, ErrorCode::kCapacity);
}

TEST(Scene, JsonRoundTrip) {
  const Scene s = semsafe::testing::shipped_scene("table4_fragile.json");
  const Scene r = parse_scene(to_json(s), cell_limits(), "roundtrip");
  ASSERT_EQ(r.objects.size(), s.objects.size());
  ASSERT_EQ(r.grasps.size(), s.grasps.size());
  for (std::size_t i = 0; i < s.objects.size(); ++i) {
    EXPECT_EQ(r.objects[i].id, s.objects[i].id);
    EXPECT_EQ(r.objects[i].attributes, s.objects[i].attributes);
    EXPECT_EQ(r.objects[i].shape.num_vertices(), s.objects[i].shape.num_vertices());
    EXPECT_NEAR((r.objects[i].pose.matrix() - s.objects[i].pose.matrix()).norm(), 0.0, 1e-12);
  }
  EXPECT_NEAR((r.grasps[1].tcp_T_object.matrix() - s.grasps[1].tcp_T_object.matrix()).norm(), 0.0, 1e-12);
}

TEST(Scene, ValidateSceneBuiltInCode) {
  Scene s = semsafe::testing::shipped_scene("table4_containers.json");
  EXPECT_NO_THROW(validate_scene(s, cell_limits()));
  Scene bad = s;
  bad.objects[1].pose.translation().x() = std::nan("");
  expect_error([&] { validate_scene(bad, cell_limits()); }, {"objects[1].pose", "not finite"}, ErrorCode::kNotFinite);
  bad = s;
  bad.grasps.push_back(Grasp{1, 0, Iso3::Identity()});
  bad.grasps.back().object = 99;
  expect_error([&] { validate_scene(bad, cell_limits()); }, {"grasps[1].object"}, ErrorCode::kInvalidArgument);
}
