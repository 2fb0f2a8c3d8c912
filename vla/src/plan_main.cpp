// semsafe-vla-graph-plan: the planner's C++ path from a scene graph (graph.json, written by
// semsafe-plan) — no Python at run time for the featuriser and the planner network.
//
//   semsafe-vla-graph-plan graph.json [--cell models/cells/dual_ur.json] [--no-graph]
//                          [--weights vla/weights/planner.json --video video.json]
//
// Prints JSON {"format": "semsafe.vla.tokens/1", "ids": [...], "tokens": [[57 floats] ...]} and,
// with --weights and --video (a JSON array: the frozen video feature h̄; the video backbone is
// still Python, semsafe_vla/hralign.py), the planner's logits and decisions: "family", "roles",
// "arms" (argmax per object) and the raw logits. Exit 0 on success, 1 on errors, 2 on bad arguments.
#include <cstdio>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "semsafe_vla/features.hpp"
#include "semsafe_vla/planner.hpp"

namespace {

using nlohmann::json;

json matrix_json(const Eigen::MatrixXd& m) {
  json a = json::array();
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    json r = json::array();
    for (Eigen::Index k = 0; k < m.cols(); ++k) r.push_back(m(i, k));
    a.push_back(r);
  }
  return a;
}

int run(int argc, char** argv) {
  std::string graph, cell = SEMSAFE_VLA_MODELS_DIR "/cells/dual_ur.json", weights, video;
  bool no_graph = false;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--cell") && i + 1 < argc) cell = argv[++i];
    else if (!std::strcmp(argv[i], "--weights") && i + 1 < argc) weights = argv[++i];
    else if (!std::strcmp(argv[i], "--video") && i + 1 < argc) video = argv[++i];
    else if (!std::strcmp(argv[i], "--no-graph")) no_graph = true;
    else if (argv[i][0] != '-' && graph.empty()) graph = argv[i];
    else {
      std::fprintf(stderr, "usage: semsafe-vla-graph-plan graph.json [--cell f] [--no-graph] [--weights planner.json --video video.json]\n");
      return 2;
    }
  }
  if (graph.empty() || weights.empty() != video.empty()) {
    std::fprintf(stderr, "semsafe-vla-graph-plan: need a graph file (and --weights with --video together)\n");
    return 2;
  }
  const semsafe_vla::ReachModel reach = semsafe_vla::ReachModel::from_cell_file(cell);
  std::ifstream gf(graph);
  if (!gf) throw std::runtime_error("cannot open " + graph);
  const json g = json::parse(gf);
  const semsafe_vla::GraphTokens t = semsafe_vla::graph_tokens(g, reach, no_graph);
  json out = {{"format", "semsafe.vla.tokens/1"}, {"ids", t.ids}, {"tokens", matrix_json(t.tokens)}};
  if (!weights.empty()) {
    const semsafe_vla::Planner p = semsafe_vla::Planner::load(weights);
    std::ifstream vf(video);
    if (!vf) throw std::runtime_error("cannot open " + video);
    const std::vector<double> v = json::parse(vf).get<std::vector<double>>();
    const Eigen::VectorXd vid = Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size()));
    const semsafe_vla::PlannerOutput o = p.infer(g.at("instruction").get<std::string>(), t.tokens, vid);
    Eigen::Index fam = 0;
    o.family.maxCoeff(&fam);
    json roles = json::array(), arms = json::array();
    for (Eigen::Index i = 0; i < o.role.rows(); ++i) {
      Eigen::Index r = 0, a = 0;
      o.role.row(i).maxCoeff(&r);
      o.arm.row(i).maxCoeff(&a);
      roles.push_back(p.roles().at(static_cast<std::size_t>(r)));
      arms.push_back(p.arm_options().at(static_cast<std::size_t>(a)));
    }
    out["family"] = p.families().at(static_cast<std::size_t>(fam));
    out["roles"] = roles;
    out["arms"] = arms;
    out["logits"] = {{"family", std::vector<double>(o.family.data(), o.family.data() + o.family.size())},
                     {"role", matrix_json(o.role)},
                     {"arm", matrix_json(o.arm)}};
  }
  std::printf("%s\n", out.dump(-1, ' ', false, json::error_handler_t::strict).c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "semsafe-vla-graph-plan: error: %s\n", e.what());
    return 1;
  }
}
