#pragma once
// semsafe::dds — conversions between the IDL samples (src/dds/semsafe_msgs.idl, compiled by idlc
// into the C types semsafe_msg_*) and the C++ scene, rule and command types.
//
// Encoding (sending side) never fails for a scene that passed validate_scene. Decoding (receiving
// side) validates EVERY value of a sample: NUL-terminated strings within their bounds, finite
// numbers, unit quaternions, attribute bits in the vocabulary, hull vertex sets that span a convex
// polytope, arm names equal to the cell's, grasp indices in range, rule types / subjects / links /
// parameters in the ranges of semsafe.rules/1 (src/semantics/README.md), waypoint times strictly
// increasing. A sample that fails any check throws semsafe::Error (message names the field, e.g.
// "scene objects[2].vertices[5]: not finite") and must be dropped and counted by the caller: it
// is never applied, the previous scene / command stays in force.
//
// A merged rule set travels as one Rule entry per contributing source (with that source's own
// parameters, origin and reason); the receiver merges them again (merge_rules) so that the
// strictest parameters, the provenance and the activity in the scene are reproduced. The merged
// safety limits travel as one set (their per-source provenance is reduced to "dds:<source>").
//
// Thread-safety: free functions are re-entrant; the *Sample classes are values (one per thread).
// Allocation: encoding and decoding allocate (semantic side, DDS thread), never the 500 Hz loop.
#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "semsafe/rules.hpp"
#include "semsafe/scene.hpp"
#include "semsafe_msgs.h"

namespace semsafe::dds {

using Iso3 = Eigen::Isometry3d;

inline constexpr int kMaxWaypoints = semsafe_msg_MAX_WAYPOINTS;

// A SemanticScene sample that owns its sequence buffers (msg's pointers point into them).
class SceneSample {
 public:
  SceneSample();
  SceneSample(const SceneSample&) = delete;
  SceneSample& operator=(const SceneSample&) = delete;
  semsafe_msg_SemanticScene msg{};

 private:
  friend void encode_scene(const semantics::Scene&, const semantics::MergedRules&, std::string_view, std::uint64_t,
                           std::int64_t, SceneSample&);
  std::vector<std::array<char, 32>> arms_;
  std::vector<semsafe_msg_SceneObject> objects_;
  std::vector<std::vector<semsafe_msg_Vec3>> vertices_;
  std::vector<semsafe_msg_Grasp> grasps_;
  std::vector<semsafe_msg_Rule> rules_;
  std::vector<semsafe_msg_TriggerPlane> triggers_;
  std::vector<semsafe_msg_Vec3> velocities_;
};

// Fills `out` from a validated scene and its merged rules. `source` ≤ 31 chars (the publishing
// node's name, the topic key). Throws semsafe::Error (kCapacity) when a bound of the IDL is
// exceeded (more than 32 objects, 256 rule contributions, strings too long).
void encode_scene(const semantics::Scene& scene, const semantics::MergedRules& rules, std::string_view source,
                  std::uint64_t serial, std::int64_t stamp_ns, SceneSample& out);

struct DecodedScene {
  std::string source;
  std::uint64_t serial = 0;
  std::int64_t stamp_ns = 0;
  semantics::Scene scene;
  semantics::MergedRules rules;
};

// Validates and converts a received sample. `limits.arms` (SceneLimits::for_cell) must be the
// cell's arm names: the sample's arms must equal them. `context` resolves rule subjects (links).
// Throws semsafe::Error naming the offending field.
DecodedScene decode_scene(const semsafe_msg_SemanticScene& msg, const semantics::SceneLimits& limits,
                          const semantics::RuleContext& context);

// --- nominal command --------------------------------------------------------------------------

struct Waypoint {
  Iso3 tcp = Iso3::Identity();  // desired world_T_tcp
  double time_from_start_s = 0.0;
};

// Fixed capacity (no allocation when copied): travels through a TripleBuffer to the 500 Hz loop.
struct ArmCommand {
  int arm = -1;
  std::uint64_t serial = 0;       // 0 = none received yet
  std::int64_t stamp_ns = 0;
  bool active = false;
  int num_waypoints = 0;
  std::array<Waypoint, kMaxWaypoints> waypoints{};
  std::uint64_t reset_serial = 0;  // protective-stop reset request (larger than the last seen: reset once)

  // The set-point at `t` seconds after the command was received: linear interpolation of the
  // position and slerp of the orientation between the bracketing waypoints; before the first
  // waypoint's time the first, after the last the last. noexcept, no allocation.
  Iso3 target_at(double t) const noexcept;
};

class CommandSample {
 public:
  CommandSample() = default;
  CommandSample(const CommandSample&) = delete;
  CommandSample& operator=(const CommandSample&) = delete;
  semsafe_msg_NominalCommand msg{};

 private:
  friend void encode_command(const ArmCommand&, CommandSample&);
  std::vector<semsafe_msg_Waypoint> waypoints_;
};

void encode_command(const ArmCommand& command, CommandSample& out);
// Validates (arm in [0, num_arms), 1..64 waypoints when active, finite, unit quaternions, times
// ≥ 0 and strictly increasing) and converts. Throws semsafe::Error naming the field.
ArmCommand decode_command(const semsafe_msg_NominalCommand& msg, int num_arms);

// --- small helpers ----------------------------------------------------------------------------

// Copies `s` into a bounded IDL string; throws kCapacity (naming `what`) when it does not fit.
void copy_bounded(char* dst, std::size_t capacity, std::string_view s, const char* what);
// Reads a bounded IDL string; throws kParse (naming `what`) when it is not NUL-terminated.
std::string read_bounded(const char* src, std::size_t capacity, const std::string& what);

semsafe_msg_Pose to_msg(const Iso3& pose) noexcept;
// Throws semsafe::Error (naming `what`) on a non-finite or non-unit (|1 − ‖q‖| > 1e-6) quaternion.
Iso3 from_msg(const semsafe_msg_Pose& pose, const std::string& what);

// CLOCK_REALTIME in nanoseconds (the stamps on the wire).
std::int64_t wall_clock_ns() noexcept;

}  // namespace semsafe::dds
