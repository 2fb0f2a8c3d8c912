#pragma once
// semsafe_vla::graph_tokens — the C++ port of vla/semsafe_vla/features.py: a temporal scene graph
// ("semsafe.vla.graph/1", written by semsafe-plan as graph.json) → one token of kTokenDim floats
// per object node, the planner's input (Planner::infer). Same layout, same arithmetic as the
// Python featuriser (tests/vla/test_features.py compares them to 1e-12 on every task family):
//   static  [0:3] start position, [3:6] size, [6:18] attributes (kAttributes order), [18:23]
//           colour one-hot (kColours), [23:39] kind one-hot (kKinds), [39:41] reach margin of
//           ur5e / ur10e at the start position
//   graph   (zero with no_graph) [41] relevant, [42:44] fraction of key frames held by hand_left /
//           hand_right, [44] hand-over, [45] pour, [46] (rank of its first grasp + 1) / 3 (0 = never
//           grasped), [47:50] final position, [50] destination (a grasped object ends on/in it),
//           [51:53] reach margins at the final position, [53] max motion entropy, [54:56] max MI
//           with hand_left / hand_right, [56] passed above by a carried object
// Reach margin (vla/semsafe_vla/assign.py): |a2| + |a3| minus the shoulder → wrist distance of a
// top-down grasp at p, from the cell's robot and tool model files.
// Errors: std::runtime_error naming the field (unknown attribute / colour / kind, missing
// positions, wrong sizes, bad files). Allocates (planning side, not a real-time path).
#include <Eigen/Core>
#include <array>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

namespace semsafe_vla {

inline constexpr int kTokenDim = 57;
inline constexpr int kStaticDim = 41;
extern const std::array<const char*, 12> kAttributes;
extern const std::array<const char*, 5> kColours;
extern const std::array<const char*, 16> kKinds;

// The reach geometry of the cell's arms (cell order).
class ReachModel {
 public:
  // models/cells/<cell>.json with its robot and tool files (paths relative to the cell file).
  static ReachModel from_cell_file(const std::string& path);
  double margin(int arm, const Eigen::Vector3d& p) const;
  int arms() const { return static_cast<int>(arms_.size()); }

 private:
  struct Arm {
    Eigen::Vector3d base = Eigen::Vector3d::Zero();
    double d1 = 0, d4 = 0, upper = 0, wrist_drop = 0;
  };
  std::vector<Arm> arms_;
};

// Object ids in node order (the token rows) and the tokens.
struct GraphTokens {
  std::vector<std::string> ids;
  Eigen::MatrixXd tokens;  // (objects, kTokenDim)
};

GraphTokens graph_tokens(const nlohmann::json& graph, const ReachModel& cell, bool no_graph = false);
GraphTokens graph_tokens_file(const std::string& graph_json_path, const ReachModel& cell, bool no_graph = false);

}  // namespace semsafe_vla
