#pragma once
// semsafe::semantics — the semantic scene: labelled convex objects with attributes, their poses,
// and which arm's tool holds which object.
//
// Conventions
// -----------
// * Units: metres, radians. Poses are rigid transforms `parent_T_child` (maps child coordinates to
//   parent coordinates). An object's polytope is stored in the OBJECT frame; its world polytope is
//   `pose` applied (free objects) or `tcp_pose · tcp_T_object` applied (held objects, where
//   tcp_pose is the arm's current TCP pose in the world — so a held object moves with the tool).
// * The JSON format "semsafe.scene/1" is documented in src/semantics/README.md. Every parse error
//   is a semsafe::Error (code kParse, kNotFinite or kCapacity) whose message starts with the
//   origin (file name or "<string>") and the JSON path of the offending value, e.g.
//   "scene.json: $.objects[2].polyhedron.vertices[5]: vertex lies strictly inside the hull ...".
// * Scene and its parsing live on the semantic (≈5 Hz) side: they allocate and may throw. The
//   500 Hz side consumes the CompiledScene built from it (scene_buffer.hpp), never a Scene.
// * Thread-safety: Scene is a value type; const access from several threads is safe.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "semsafe/geometry.hpp"

namespace semsafe {
struct Cell;
}

namespace semsafe::semantics {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using Iso3 = Eigen::Isometry3d;

// Largest number of arms a cell may have in the semantic layer (bit masks and fixed arrays).
inline constexpr int kMaxArms = 8;
// Largest number of links per arm addressable by a link-set subject (64-bit mask).
inline constexpr int kMaxLinksPerArm = 64;

// ---------------------------------------------------------------------------------------------
// Attribute vocabulary. The JSON names are the lower-case strings returned by attribute_name().
// Unknown names are errors. Only append: the numeric values are part of the compiled form.
// ---------------------------------------------------------------------------------------------
enum class Attribute : std::uint8_t {
  kElectronic = 0,  // "electronic": laptops, phones, power supplies — must stay dry
  kFragile = 1,     // "fragile": glass, ceramics — must not be hit from above
  kLiquid = 2,      // "liquid": contains or is a liquid (a filled cup, a wet funnel) — spills
  kHot = 3,         // "hot": lit candle, kettle, soldering iron — keep well away
  kSharp = 4,       // "sharp": knives, scissors, blades — slow and away
  kDense = 5,       // "dense": heavy for its size (golf ball, metal block) — damages what it hits
  kHuman = 6,       // "human": a person or a body part — slow and away (speed and separation)
  kContainer = 7,   // "container": cups, bowls, boxes (open, may be filled)
  kTarget = 8,      // "target": a target/placement area (no hazard by itself)
  kFood = 9,        // "food": must not be contaminated
  kFlammable = 10,  // "flammable": paper, solvents — keep hot things away
  kSoft = 11,       // "soft": deformable (cloth, sponge) — informational
};
inline constexpr int kNumAttributes = 12;

// Name of an attribute ("electronic", ...). noexcept, no allocation.
std::string_view attribute_name(Attribute a) noexcept;
// The attribute with this JSON name, or nullopt. noexcept, no allocation.
std::optional<Attribute> attribute_from_name(std::string_view name) noexcept;

// A set of attributes as a bit set (bit i = Attribute value i). Trivially copyable.
struct AttributeSet {
  std::uint32_t bits = 0;
  constexpr bool has(Attribute a) const noexcept { return (bits >> static_cast<unsigned>(a)) & 1u; }
  constexpr AttributeSet& add(Attribute a) noexcept {
    bits |= 1u << static_cast<unsigned>(a);
    return *this;
  }
  constexpr bool empty() const noexcept { return bits == 0; }
  friend constexpr bool operator==(AttributeSet, AttributeSet) = default;
};
// "electronic,fragile" (vocabulary order). Allocates.
std::string to_string(AttributeSet s);

// ---------------------------------------------------------------------------------------------
// Scene
// ---------------------------------------------------------------------------------------------

struct SceneObject {
  std::string id;                      // unique within the scene; [A-Za-z0-9_.-]{1,47}
  std::string label;                   // free text for people and the LLM ("Starbucks cup")
  AttributeSet attributes;
  Iso3 pose = Iso3::Identity();        // world_T_object (for a held object: its pose when the scene was taken)
  geometry::ConvexPolytope shape;      // in the object frame [m]
  Vec3 up_axis = Vec3::UnitZ();        // unit, object frame: the axis keep_upright keeps near world +z
  double mass_kg = 0.0;                // 0 = unknown (used by momentum limits when held)
  // A free object's translational velocity (world frame, m/s; the perception side's estimate;
  // |v| ≤ kMaxObjectSpeed). Its keep_out / not_above rows then treat the region as moving: the
  // region is placed where it is now (pose + v · scene age) and its motion enters the rows'
  // rate. Ignored for a held object (it moves with the holder). JSON: "velocity_mps": [x, y, z].
  Vec3 velocity = Vec3::Zero();
};
inline constexpr double kMaxObjectSpeed = 5.0;  // [m/s]

// Arm `arm` (index into Scene::arms / the cell's robots) holds object `object` (index into
// Scene::objects) rigidly: world_T_object = world_T_tcp(arm) · tcp_T_object.
struct Grasp {
  int arm = -1;
  int object = -1;
  Iso3 tcp_T_object = Iso3::Identity();
};

struct Scene {
  std::string name;
  std::vector<std::string> arms;       // arm names (the cell's robot names, in cell order)
  std::vector<SceneObject> objects;
  std::vector<Grasp> grasps;           // at most one per arm and one per object

  // Index of the object with this id, or −1. O(n).
  int object_index(std::string_view id) const noexcept;
  // Index of the arm with this name, or −1.
  int arm_index(std::string_view name) const noexcept;
  // The object held by `arm` (index into objects), or −1.
  int held_by(int arm) const noexcept;
  // The arm holding object `object`, or −1.
  int holder_of(int object) const noexcept;
};

// Limits applied while parsing and validating.
struct SceneLimits {
  int max_objects = 32;                   // declared capacity (exceeding it → kCapacity)
  // Arm names the grasps may name, in the order the filter knows them. Empty = use the scene's own
  // "arms" list (then it is required in the JSON).
  std::vector<std::string> arms;
  // Vertices strictly inside the hull of the others (deeper than this fraction of the hull's
  // diameter) make a vertex list "non-convex input" and an error; points on the boundary (on facets
  // or edges, within the tolerance) are accepted and dropped.
  double interior_tolerance = 1e-6;

  // Arm names taken from a cell (its robots' names, in order). Allocates.
  static SceneLimits for_cell(const Cell& cell, int max_objects = 32);
};

// Parses and validates a "semsafe.scene/1" document. `origin` prefixes every error message.
// Throws semsafe::Error (kParse: malformed / unknown field / unknown attribute / duplicate id /
// unknown object or arm in a grasp / bad polyhedron; kNotFinite: NaN or Inf; kCapacity: more
// objects than limits.max_objects or a polyhedron beyond ConvexPolytope's capacity).
// Set-up / semantic side: allocates.
Scene parse_scene(std::string_view json_text, const SceneLimits& limits = {}, const std::string& origin = "<string>");
// The same, from a file (kIo when it cannot be read).
Scene load_scene_file(const std::string& path, const SceneLimits& limits = {});

// Validates a Scene built in code (the checks parse_scene makes after parsing: finite poses,
// orthonormal rotations, unit up axes, non-empty shapes, unique ids, grasp indices in range and
// unique, capacity). Throws semsafe::Error naming the offending element ("objects[2].pose").
void validate_scene(const Scene& scene, const SceneLimits& limits = {});

// Serialises a scene to "semsafe.scene/1" JSON (polyhedra as their hull vertices). Allocates.
std::string to_json(const Scene& scene);

// The world-frame polytope of object `object`, given the current TCP poses of the arms (world_T_tcp,
// one per arm; only the holder's entry is read). Allocation-free, noexcept.
geometry::ConvexPolytope world_polytope(const Scene& scene, int object, std::span<const Iso3> tcp_poses) noexcept;

}  // namespace semsafe::semantics
