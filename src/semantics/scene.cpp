// Scene model, the "semsafe.scene/1" reader/writer and scene validation (see scene.hpp and
// README.md in this folder for the format).
#include "semsafe/scene.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <numbers>
#include <sstream>

#include "json_util.hpp"
#include "semsafe/error.hpp"
#include "semsafe/model.hpp"

namespace semsafe::semantics {

namespace {
constexpr std::array<std::string_view, kNumAttributes> kAttributeNames = {
    "electronic", "fragile", "liquid", "hot", "sharp", "dense", "human", "container", "target", "food", "flammable", "soft"};
}

std::string_view attribute_name(Attribute a) noexcept {
  const auto i = static_cast<std::size_t>(a);
  return i < kAttributeNames.size() ? kAttributeNames[i] : std::string_view("?");
}

std::optional<Attribute> attribute_from_name(std::string_view name) noexcept {
  for (std::size_t i = 0; i < kAttributeNames.size(); ++i)
    if (kAttributeNames[i] == name) return static_cast<Attribute>(i);
  return std::nullopt;
}

std::string to_string(AttributeSet s) {
  std::string out;
  for (int i = 0; i < kNumAttributes; ++i)
    if (s.has(static_cast<Attribute>(i))) {
      if (!out.empty()) out.push_back(',');
      out.append(kAttributeNames[static_cast<std::size_t>(i)]);
    }
  return out;
}

int Scene::object_index(std::string_view id) const noexcept {
  for (std::size_t i = 0; i < objects.size(); ++i)
    if (objects[i].id == id) return static_cast<int>(i);
  return -1;
}
int Scene::arm_index(std::string_view name) const noexcept {
  for (std::size_t i = 0; i < arms.size(); ++i)
    if (arms[i] == name) return static_cast<int>(i);
  return -1;
}
int Scene::held_by(int arm) const noexcept {
  for (const Grasp& g : grasps)
    if (g.arm == arm) return g.object;
  return -1;
}
int Scene::holder_of(int object) const noexcept {
  for (const Grasp& g : grasps)
    if (g.object == object) return g.arm;
  return -1;
}

SceneLimits SceneLimits::for_cell(const Cell& cell, int max_objects) {
  SceneLimits l;
  l.max_objects = max_objects;
  for (const CellRobot& r : cell.robots) l.arms.push_back(r.name);
  return l;
}

namespace {

using detail::idx;
using detail::json;
using detail::JsonCtx;

bool rotation_ok(const Mat3& r) {
  return r.allFinite() && (r.transpose() * r - Mat3::Identity()).cwiseAbs().maxCoeff() < 1e-6 && r.determinant() > 0.0;
}

// Rejects a vertex list with a point strictly inside the hull of the others (the input is then not
// the vertex set of a convex polyhedron: it describes a non-convex or self-overlapping shape).
void check_no_interior_vertices(const JsonCtx& c, const geometry::ConvexPolytope& hull, const std::vector<Vec3>& pts,
                                const std::string& path, double tol) {
  const double scale = std::max(hull.diameter(), 1e-12);
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const double v = hull.max_face_violation(pts[i]);
    if (v < -tol * scale) {
      std::ostringstream ss;
      ss << "non-convex input: vertex lies strictly inside the hull of the others (" << -v
         << " m from its boundary); give only the vertices of a convex polyhedron";
      c.fail(idx(path, i), ss.str());
    }
  }
}

// Checks an explicit face list: indices valid, faces planar and non-degenerate, the surface
// closed (every edge shared by exactly two faces), convex (every vertex on the inner side of every
// face plane) and matching the hull.
void check_faces(const JsonCtx& c, const json& fj, const std::vector<Vec3>& pts, const std::string& path, double tol) {
  c.arr(fj, path);
  double diam = 0.0;
  for (const Vec3& a : pts)
    for (const Vec3& b : pts) diam = std::max(diam, (a - b).norm());
  const double eps = std::max(tol * diam, 1e-12);
  Vec3 centroid = Vec3::Zero();
  for (const Vec3& p : pts) centroid += p;
  centroid /= static_cast<double>(pts.size());
  std::map<std::pair<int, int>, int> edge_count;
  std::vector<char> used(pts.size(), 0);
  if (fj.size() < 4) c.fail(path, "a closed polyhedron needs at least 4 faces");
  for (std::size_t f = 0; f < fj.size(); ++f) {
    const std::string fp = idx(path, f);
    const json& face = c.arr(fj[f], fp);
    if (face.size() < 3) c.fail(fp, "degenerate face: fewer than 3 vertices");
    std::vector<int> ids;
    for (std::size_t k = 0; k < face.size(); ++k) {
      if (!face[k].is_number_integer()) c.fail(idx(fp, k), "expected a vertex index");
      const long long v = face[k].get<long long>();
      if (v < 0 || v >= static_cast<long long>(pts.size()))
        c.fail(idx(fp, k), "vertex index " + std::to_string(v) + " out of range");
      if (std::find(ids.begin(), ids.end(), static_cast<int>(v)) != ids.end()) c.fail(idx(fp, k), "vertex repeated in a face");
      ids.push_back(static_cast<int>(v));
      used[static_cast<std::size_t>(v)] = 1;
    }
    // Newell normal: robust for planar polygons of any size.
    Vec3 n = Vec3::Zero();
    for (std::size_t k = 0; k < ids.size(); ++k) {
      const Vec3& a = pts[static_cast<std::size_t>(ids[k])];
      const Vec3& b = pts[static_cast<std::size_t>(ids[(k + 1) % ids.size()])];
      n += Vec3((a.y() - b.y()) * (a.z() + b.z()), (a.z() - b.z()) * (a.x() + b.x()), (a.x() - b.x()) * (a.y() + b.y()));
    }
    if (n.norm() < eps * eps) c.fail(fp, "degenerate face: zero area");
    n.normalize();
    const double d = n.dot(pts[static_cast<std::size_t>(ids[0])]);
    for (int v : ids)
      if (std::abs(n.dot(pts[static_cast<std::size_t>(v)]) - d) > eps) c.fail(fp, "face is not planar");
    const double side = n.dot(centroid) - d;  // < 0 for an outward normal
    if (std::abs(side) <= eps) c.fail(fp, "degenerate face: passes through the centroid");
    const double sgn = side < 0 ? 1.0 : -1.0;
    for (std::size_t v = 0; v < pts.size(); ++v)
      if (sgn * (n.dot(pts[v]) - d) > eps)
        c.fail(fp, "non-convex polyhedron: vertex " + std::to_string(v) + " lies outside this face's plane");
    for (std::size_t k = 0; k < ids.size(); ++k) {
      int a = ids[k], b = ids[(k + 1) % ids.size()];
      if (a > b) std::swap(a, b);
      ++edge_count[{a, b}];
    }
  }
  for (const auto& [e, count] : edge_count)
    if (count != 2)
      c.fail(path, "open or non-manifold polyhedron: edge (" + std::to_string(e.first) + ", " + std::to_string(e.second) +
                       ") belongs to " + std::to_string(count) + " face(s), expected 2");
  for (std::size_t v = 0; v < used.size(); ++v)
    if (!used[v]) c.fail(idx(path.substr(0, path.size() - 5) + "vertices", v), "vertex belongs to no face");
}

geometry::ConvexPolytope build_hull(const JsonCtx& c, const std::vector<Vec3>& pts, const std::string& path) {
  try {
    return geometry::ConvexPolytope::from_vertices(pts);
  } catch (const Error& e) {
    c.fail(path, std::string("invalid polyhedron: ") + e.what(),
           e.code() == ErrorCode::kCapacity ? ErrorCode::kCapacity : (e.code() == ErrorCode::kNotFinite ? ErrorCode::kNotFinite : ErrorCode::kParse));
  }
}

geometry::ConvexPolytope parse_polyhedron(const JsonCtx& c, const json& j, const std::string& path, double tol) {
  c.only(j, path, {"vertices", "faces", "half_spaces", "box", "cylinder"});
  const int kinds = static_cast<int>(j.contains("vertices")) + static_cast<int>(j.contains("half_spaces")) +
                    static_cast<int>(j.contains("box")) + static_cast<int>(j.contains("cylinder"));
  if (kinds != 1) c.fail(path, "give exactly one of vertices, half_spaces, box, cylinder");
  if (j.contains("faces") && !j.contains("vertices")) c.fail(path + ".faces", "faces are only allowed with vertices");
  if (j.contains("vertices")) {
    const std::string vp = path + ".vertices";
    const json& vj = c.arr(j["vertices"], vp);
    if (vj.size() < 4) c.fail(vp, "a polyhedron needs at least 4 vertices");
    if (vj.size() > 256) c.fail(vp, "more than 256 input vertices (decimate first)", ErrorCode::kCapacity);
    std::vector<Vec3> pts;
    for (std::size_t i = 0; i < vj.size(); ++i) pts.push_back(c.vec3(vj[i], idx(vp, i)));
    if (j.contains("faces")) check_faces(c, j["faces"], pts, path + ".faces", tol);
    geometry::ConvexPolytope hull = build_hull(c, pts, vp);
    check_no_interior_vertices(c, hull, pts, vp, tol);
    return hull;
  }
  if (j.contains("half_spaces")) {
    const std::string hp = path + ".half_spaces";
    const json& hj = c.arr(j["half_spaces"], hp);
    std::vector<geometry::HalfSpace> hs;
    for (std::size_t i = 0; i < hj.size(); ++i) {
      const std::string p = idx(hp, i);
      c.only(hj[i], p, {"normal", "offset"});
      geometry::HalfSpace h;
      h.normal = c.vec3(c.req(hj[i], p, "normal"), p + ".normal");
      if (h.normal.norm() < 1e-12) c.fail(p + ".normal", "zero normal");
      h.offset = c.num(c.req(hj[i], p, "offset"), p + ".offset");
      hs.push_back(h);
    }
    if (hs.size() < 4) c.fail(hp, "a bounded polyhedron needs at least 4 half-spaces");
    try {
      return geometry::ConvexPolytope::from_half_spaces(hs);
    } catch (const Error& e) {
      c.fail(hp, std::string("invalid polyhedron: ") + e.what(), e.code() == ErrorCode::kCapacity ? ErrorCode::kCapacity : ErrorCode::kParse);
    }
  }
  if (j.contains("box")) {
    const std::string bp = path + ".box";
    c.only(j["box"], bp, {"size"});
    const Vec3 s = c.vec3(c.req(j["box"], bp, "size"), bp + ".size");
    if ((s.array() <= 0.0).any()) c.fail(bp + ".size", "box sizes must be > 0");
    std::vector<Vec3> pts;
    for (int k = 0; k < 8; ++k)
      pts.emplace_back((k & 1 ? 0.5 : -0.5) * s.x(), (k & 2 ? 0.5 : -0.5) * s.y(), (k & 4 ? 0.5 : -0.5) * s.z());
    return build_hull(c, pts, bp);
  }
  const std::string cp = path + ".cylinder";
  c.only(j["cylinder"], cp, {"radius", "height", "segments"});
  const double r = c.num_in(c.req(j["cylinder"], cp, "radius"), cp + ".radius", 0.0, 10.0, true);
  const double h = c.num_in(c.req(j["cylinder"], cp, "height"), cp + ".height", 0.0, 10.0, true);
  int n = 12;
  if (j["cylinder"].contains("segments")) {
    const json& sj = j["cylinder"]["segments"];
    if (!sj.is_number_integer() || sj.get<long long>() < 3 || sj.get<long long>() > 31)
      c.fail(cp + ".segments", "expected an integer in [3, 31]");
    n = static_cast<int>(sj.get<long long>());
  }
  // Circumscribed prism (vertices at r / cos(π/n)) so the polytope contains the true cylinder.
  const double rr = r / std::cos(std::numbers::pi / n);
  std::vector<Vec3> pts;
  for (int k = 0; k < n; ++k) {
    const double a = 2.0 * std::numbers::pi * k / n;
    pts.emplace_back(rr * std::cos(a), rr * std::sin(a), -0.5 * h);
    pts.emplace_back(rr * std::cos(a), rr * std::sin(a), 0.5 * h);
  }
  return build_hull(c, pts, cp);
}

Scene parse_scene_json(const json& root, const SceneLimits& limits, const JsonCtx& c) {
  c.format(root, "semsafe.scene/1");
  c.only(root, "$", {"format", "name", "notes", "arms", "objects", "grasps"});
  c.notes(root, "$");
  Scene s;
  if (root.contains("name")) s.name = c.str(root["name"], "$.name");
  if (root.contains("arms")) {
    const json& aj = c.arr(root["arms"], "$.arms");
    for (std::size_t i = 0; i < aj.size(); ++i) {
      std::string a = c.str(aj[i], idx("$.arms", i));
      if (std::find(s.arms.begin(), s.arms.end(), a) != s.arms.end()) c.fail(idx("$.arms", i), "duplicate arm \"" + a + "\"");
      s.arms.push_back(std::move(a));
    }
    if (!limits.arms.empty() && s.arms != limits.arms) {
      std::string expected;
      for (const auto& a : limits.arms) expected += (expected.empty() ? "" : ", ") + a;
      c.fail("$.arms", "does not match the cell's arms (" + expected + ")");
    }
  } else {
    if (limits.arms.empty()) c.fail("$.arms", "required field is missing (no cell arms given)");
    s.arms = limits.arms;
  }
  if (static_cast<int>(s.arms.size()) > kMaxArms) c.fail("$.arms", "more than " + std::to_string(kMaxArms) + " arms", ErrorCode::kCapacity);

  const json& oj = c.arr(c.req(root, "$", "objects"), "$.objects");
  if (static_cast<int>(oj.size()) > limits.max_objects)
    c.fail("$.objects", std::to_string(oj.size()) + " objects exceed the declared capacity of " + std::to_string(limits.max_objects),
           ErrorCode::kCapacity);
  // Grasps first decide which objects may omit their pose.
  std::vector<std::string> held_ids;
  if (root.contains("grasps") && root["grasps"].is_array())
    for (const json& g : root["grasps"])
      if (g.is_object() && g.contains("object") && g["object"].is_string()) held_ids.push_back(g["object"].get<std::string>());

  for (std::size_t i = 0; i < oj.size(); ++i) {
    const std::string p = idx("$.objects", i);
    c.only(oj[i], p, {"id", "label", "attributes", "pose", "polyhedron", "up_axis", "mass_kg", "velocity_mps", "notes"});
    c.notes(oj[i], p);
    SceneObject o;
    o.id = c.str(c.req(oj[i], p, "id"), p + ".id");
    if (!detail::valid_id(o.id)) c.fail(p + ".id", "invalid id \"" + o.id + "\" (1–47 characters of A-Z a-z 0-9 _ . -)");
    if (s.object_index(o.id) >= 0) c.fail(p + ".id", "duplicate object id \"" + o.id + "\"");
    o.label = oj[i].contains("label") ? c.str(oj[i]["label"], p + ".label") : o.id;
    if (oj[i].contains("attributes")) {
      const std::string ap = p + ".attributes";
      const json& aj = c.arr(oj[i]["attributes"], ap);
      for (std::size_t k = 0; k < aj.size(); ++k) {
        const std::string name = c.str(aj[k], idx(ap, k));
        const auto a = attribute_from_name(name);
        if (!a) {
          std::string list;
          for (auto n : kAttributeNames) list += (list.empty() ? "" : ", ") + std::string(n);
          c.fail(idx(ap, k), "unknown attribute \"" + name + "\" (vocabulary: " + list + ")");
        }
        o.attributes.add(*a);
      }
    }
    const bool held = std::find(held_ids.begin(), held_ids.end(), o.id) != held_ids.end();
    if (oj[i].contains("pose"))
      o.pose = c.pose(oj[i]["pose"], p + ".pose");
    else if (!held)
      c.fail(p + ".pose", "required field is missing (only held objects may omit their pose)");
    o.shape = parse_polyhedron(c, c.req(oj[i], p, "polyhedron"), p + ".polyhedron", limits.interior_tolerance);
    if (oj[i].contains("up_axis")) {
      const Vec3 u = c.vec3(oj[i]["up_axis"], p + ".up_axis");
      if (u.norm() < 1e-9) c.fail(p + ".up_axis", "zero vector");
      o.up_axis = u.normalized();
    }
    if (oj[i].contains("mass_kg")) o.mass_kg = c.num_in(oj[i]["mass_kg"], p + ".mass_kg", 0.0, 1000.0);
    if (oj[i].contains("velocity_mps")) {
      o.velocity = c.vec3(oj[i]["velocity_mps"], p + ".velocity_mps");
      if (!(o.velocity.norm() <= kMaxObjectSpeed)) c.fail(p + ".velocity_mps", "speed above " + std::to_string(kMaxObjectSpeed) + " m/s");
    }
    s.objects.push_back(std::move(o));
  }

  if (root.contains("grasps")) {
    const json& gj = c.arr(root["grasps"], "$.grasps");
    for (std::size_t i = 0; i < gj.size(); ++i) {
      const std::string p = idx("$.grasps", i);
      c.only(gj[i], p, {"arm", "object", "tcp_T_object"});
      Grasp g;
      const std::string arm = c.str(c.req(gj[i], p, "arm"), p + ".arm");
      g.arm = s.arm_index(arm);
      if (g.arm < 0) c.fail(p + ".arm", "unknown arm \"" + arm + "\"");
      const std::string obj = c.str(c.req(gj[i], p, "object"), p + ".object");
      g.object = s.object_index(obj);
      if (g.object < 0) c.fail(p + ".object", "grasp of unknown object \"" + obj + "\"");
      if (s.held_by(g.arm) >= 0) c.fail(p + ".arm", "arm \"" + arm + "\" already holds an object");
      if (s.holder_of(g.object) >= 0) c.fail(p + ".object", "object \"" + obj + "\" is already held by another arm");
      if (gj[i].contains("tcp_T_object")) g.tcp_T_object = c.pose(gj[i]["tcp_T_object"], p + ".tcp_T_object");
      s.grasps.push_back(g);
    }
  }
  return s;
}

}  // namespace

Scene parse_scene(std::string_view json_text, const SceneLimits& limits, const std::string& origin) {
  const JsonCtx c{origin};
  const json root = detail::parse_text(json_text, origin);
  Scene s = parse_scene_json(root, limits, c);
  validate_scene(s, limits);
  return s;
}

Scene load_scene_file(const std::string& path, const SceneLimits& limits) {
  return parse_scene(detail::read_text_file(path), limits, path);
}

void validate_scene(const Scene& s, const SceneLimits& limits) {
  auto fail = [](ErrorCode code, const std::string& where, const std::string& what) {
    throw Error(code, "scene: " + where + ": " + what);
  };
  if (static_cast<int>(s.objects.size()) > limits.max_objects)
    fail(ErrorCode::kCapacity, "objects", std::to_string(s.objects.size()) + " objects exceed the declared capacity of " +
                                              std::to_string(limits.max_objects));
  if (static_cast<int>(s.arms.size()) > kMaxArms) fail(ErrorCode::kCapacity, "arms", "more than kMaxArms arms");
  if (!limits.arms.empty() && s.arms != limits.arms) fail(ErrorCode::kInvalidArgument, "arms", "do not match the cell's arms");
  for (std::size_t i = 0; i < s.objects.size(); ++i) {
    const SceneObject& o = s.objects[i];
    const std::string p = idx("objects", i);
    if (!detail::valid_id(o.id)) fail(ErrorCode::kInvalidArgument, p + ".id", "invalid id \"" + o.id + "\"");
    for (std::size_t k = 0; k < i; ++k)
      if (s.objects[k].id == o.id) fail(ErrorCode::kInvalidArgument, p + ".id", "duplicate object id \"" + o.id + "\"");
    if (!o.pose.translation().allFinite() || !o.pose.linear().allFinite())
      fail(ErrorCode::kNotFinite, p + ".pose", "not finite");
    if (!rotation_ok(o.pose.linear())) fail(ErrorCode::kInvalidArgument, p + ".pose", "rotation is not orthonormal");
    if (o.shape.num_vertices() == 0) fail(ErrorCode::kInvalidArgument, p + ".shape", "empty polytope");
    if (!o.up_axis.allFinite() || std::abs(o.up_axis.norm() - 1.0) > 1e-9)
      fail(ErrorCode::kInvalidArgument, p + ".up_axis", "must be a unit vector");
    if (!std::isfinite(o.mass_kg) || o.mass_kg < 0) fail(ErrorCode::kInvalidArgument, p + ".mass_kg", "must be finite and ≥ 0");
    if (!o.velocity.allFinite()) fail(ErrorCode::kNotFinite, p + ".velocity", "not finite");
    if (o.velocity.norm() > kMaxObjectSpeed) fail(ErrorCode::kInvalidArgument, p + ".velocity", "speed above 5 m/s");
    if (o.attributes.bits >> kNumAttributes) fail(ErrorCode::kInvalidArgument, p + ".attributes", "unknown attribute bit");
  }
  for (std::size_t i = 0; i < s.grasps.size(); ++i) {
    const Grasp& g = s.grasps[i];
    const std::string p = idx("grasps", i);
    if (g.arm < 0 || g.arm >= static_cast<int>(s.arms.size())) fail(ErrorCode::kInvalidArgument, p + ".arm", "arm index out of range");
    if (g.object < 0 || g.object >= static_cast<int>(s.objects.size()))
      fail(ErrorCode::kInvalidArgument, p + ".object", "grasp of an unknown object");
    for (std::size_t k = 0; k < i; ++k) {
      if (s.grasps[k].arm == g.arm) fail(ErrorCode::kInvalidArgument, p + ".arm", "arm already holds an object");
      if (s.grasps[k].object == g.object) fail(ErrorCode::kInvalidArgument, p + ".object", "object already held");
    }
    if (!g.tcp_T_object.matrix().allFinite()) fail(ErrorCode::kNotFinite, p + ".tcp_T_object", "not finite");
    if (!rotation_ok(g.tcp_T_object.linear())) fail(ErrorCode::kInvalidArgument, p + ".tcp_T_object", "rotation is not orthonormal");
  }
}

std::string to_json(const Scene& s) {
  json root;
  root["format"] = "semsafe.scene/1";
  if (!s.name.empty()) root["name"] = s.name;
  root["arms"] = s.arms;
  auto pose_json = [](const Iso3& t) {
    const Eigen::Quaterniond q(t.linear());
    return json{{"xyz", {t.translation().x(), t.translation().y(), t.translation().z()}}, {"quat_wxyz", {q.w(), q.x(), q.y(), q.z()}}};
  };
  root["objects"] = json::array();
  for (const SceneObject& o : s.objects) {
    json oj;
    oj["id"] = o.id;
    oj["label"] = o.label;
    json attrs = json::array();
    for (int a = 0; a < kNumAttributes; ++a)
      if (o.attributes.has(static_cast<Attribute>(a))) attrs.push_back(std::string(attribute_name(static_cast<Attribute>(a))));
    oj["attributes"] = attrs;
    oj["pose"] = pose_json(o.pose);
    json verts = json::array();
    for (int v = 0; v < o.shape.num_vertices(); ++v) verts.push_back({o.shape.vertex(v).x(), o.shape.vertex(v).y(), o.shape.vertex(v).z()});
    oj["polyhedron"] = {{"vertices", verts}};
    oj["up_axis"] = {o.up_axis.x(), o.up_axis.y(), o.up_axis.z()};
    if (o.mass_kg > 0) oj["mass_kg"] = o.mass_kg;
    if (o.velocity != Vec3::Zero()) oj["velocity_mps"] = {o.velocity.x(), o.velocity.y(), o.velocity.z()};
    root["objects"].push_back(oj);
  }
  if (!s.grasps.empty()) {
    root["grasps"] = json::array();
    for (const Grasp& g : s.grasps)
      root["grasps"].push_back({{"arm", s.arms.at(static_cast<std::size_t>(g.arm))},
                                {"object", s.objects.at(static_cast<std::size_t>(g.object)).id},
                                {"tcp_T_object", pose_json(g.tcp_T_object)}});
  }
  return root.dump(2);
}

geometry::ConvexPolytope world_polytope(const Scene& scene, int object, std::span<const Iso3> tcp_poses) noexcept {
  if (object < 0 || object >= static_cast<int>(scene.objects.size())) return {};
  const SceneObject& o = scene.objects[static_cast<std::size_t>(object)];
  const int arm = scene.holder_of(object);
  if (arm >= 0 && arm < static_cast<int>(tcp_poses.size())) {
    for (const Grasp& g : scene.grasps)
      if (g.object == object) {
        const Iso3 w = tcp_poses[static_cast<std::size_t>(arm)] * g.tcp_T_object;
        return o.shape.transformed(w.linear(), w.translation());
      }
  }
  return o.shape.transformed(o.pose.linear(), o.pose.translation());
}

}  // namespace semsafe::semantics
