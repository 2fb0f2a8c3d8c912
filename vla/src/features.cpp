#include "semsafe_vla/features.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <stdexcept>

namespace semsafe_vla {

const std::array<const char*, 12> kAttributes = {"electronic", "fragile", "liquid", "hot", "sharp", "dense",
                                                 "human", "container", "target", "food", "flammable", "soft"};
const std::array<const char*, 5> kColours = {"none", "red", "blue", "green", "yellow"};
const std::array<const char*, 16> kKinds = {"cup", "funnel", "dice", "ball", "cube", "laptop", "candle", "knife",
                                            "bowl", "target", "large_box", "bead", "golf_ball", "glass", "bin", "sponge"};

namespace {

using nlohmann::json;

json load_json(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw std::runtime_error("cannot open " + path);
  try {
    return json::parse(f);
  } catch (const json::exception& e) {
    throw std::runtime_error(path + ": not valid JSON (" + e.what() + ")");
  }
}

template <std::size_t N>
int index_of(const std::array<const char*, N>& list, const std::string& s, const std::string& what) {
  for (std::size_t i = 0; i < N; ++i)
    if (s == list[i]) return static_cast<int>(i);
  throw std::runtime_error("graph: unknown " + what + " '" + s + "'");
}

Eigen::Vector3d vec3(const json& j, const std::string& what) {
  if (!j.is_array() || j.size() != 3) throw std::runtime_error("graph: " + what + " is not a 3-vector");
  Eigen::Vector3d v;
  for (int k = 0; k < 3; ++k) {
    if (!j[static_cast<std::size_t>(k)].is_number()) throw std::runtime_error("graph: " + what + " is not a 3-vector");
    v[k] = j[static_cast<std::size_t>(k)].get<double>();
  }
  if (!v.allFinite()) throw std::runtime_error("graph: " + what + " is not finite");
  return v;
}

std::string dirname(const std::string& p) {
  const auto s = p.find_last_of('/');
  return s == std::string::npos ? "." : p.substr(0, s);
}

}  // namespace

ReachModel ReachModel::from_cell_file(const std::string& path) {
  const json cell = load_json(path);
  const std::string d = dirname(path);
  ReachModel m;
  for (const json& r : cell.at("robots")) {
    const json model = load_json(d + "/" + r.at("model").get<std::string>());
    const json tool = load_json(d + "/" + r.at("tool").get<std::string>());
    const json& j = model.at("joints");
    if (j.size() < 6) throw std::runtime_error(path + ": a robot needs 6 joints");
    Arm a;
    a.base = vec3(r.at("base").at("xyz"), "base.xyz");
    a.d1 = j[0].at("d").get<double>();
    a.d4 = j[3].at("d").get<double>();
    a.upper = std::abs(j[1].at("a").get<double>()) + std::abs(j[2].at("a").get<double>());
    a.wrist_drop = j[5].at("d").get<double>() + tool.at("tcp").at("xyz").at(2).get<double>();
    m.arms_.push_back(a);
  }
  return m;
}

double ReachModel::margin(int arm, const Eigen::Vector3d& p) const {
  const Arm& a = arms_.at(static_cast<std::size_t>(arm));
  const Eigen::Vector3d w = p + Eigen::Vector3d(0.0, 0.0, a.wrist_drop);
  const Eigen::Vector3d v = w - a.base;
  double rh = std::hypot(v[0], v[1]);
  rh = std::sqrt(std::max(0.0, rh * rh - a.d4 * a.d4));
  const double dz = v[2] - a.d1;
  return a.upper - std::hypot(rh, dz);
}

GraphTokens graph_tokens(const json& g, const ReachModel& cell, bool no_graph) {
  if (g.value("format", "") != "semsafe.vla.graph/1") throw std::runtime_error("graph: format is not semsafe.vla.graph/1");
  if (cell.arms() < 2) throw std::runtime_error("graph_tokens: the cell needs two arms");
  const json& kfs = g.at("keyframes");
  if (!kfs.is_array() || kfs.empty()) throw std::runtime_error("graph: no key frames");
  const json& first = kfs.front().at("positions");
  const json& last = kfs.back().at("positions");
  auto event_kind = [](const json& kf) -> std::string {
    const auto it = kf.find("event");
    if (it == kf.end() || !it->is_object()) return "";
    return it->value("kind", "");
  };
  std::vector<std::string> grasp_order;
  for (const json& kf : kfs)
    if (event_kind(kf) == "grasp") {
      const std::string o = kf.at("event").at("object").get<std::string>();
      if (std::find(grasp_order.begin(), grasp_order.end(), o) == grasp_order.end()) grasp_order.push_back(o);
    }
  std::set<std::string> dests, above;
  for (const json& kf : kfs)
    for (const json& e : kf.at("edges")) {
      const std::string r = e.at(0).get<std::string>(), a = e.at(1).get<std::string>(), b = e.at(2).get<std::string>();
      if ((r == "on" || r == "in") && std::find(grasp_order.begin(), grasp_order.end(), a) != grasp_order.end()) dests.insert(b);
      if (r == "above") above.insert(b);
    }
  GraphTokens out;
  std::vector<const json*> objs;
  for (const json& n : g.at("nodes"))
    if (n.at("type").get<std::string>() == "object") objs.push_back(&n);
  out.tokens = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(objs.size()), kTokenDim);
  const double nkf = static_cast<double>(kfs.size());
  for (std::size_t i = 0; i < objs.size(); ++i) {
    const json& o = *objs[i];
    const std::string id = o.at("id").get<std::string>();
    out.ids.push_back(id);
    auto x = out.tokens.row(static_cast<Eigen::Index>(i));
    if (!first.contains(id) || !last.contains(id)) throw std::runtime_error("graph: no key-frame position of '" + id + "'");
    const Eigen::Vector3d p0 = vec3(first.at(id), "positions of " + id);
    x.segment<3>(0) = p0.transpose();
    x.segment<3>(3) = vec3(o.at("size"), "size of " + id).transpose();
    for (const json& a : o.at("attributes")) x[6 + index_of(kAttributes, a.get<std::string>(), "attribute")] = 1.0;
    x[18 + index_of(kColours, o.at("colour").get<std::string>(), "colour")] = 1.0;
    x[23 + index_of(kKinds, o.at("kind").get<std::string>(), "kind")] = 1.0;
    x[39] = cell.margin(0, p0);
    x[40] = cell.margin(1, p0);
    if (no_graph) continue;
    x[41] = o.at("relevant").get<bool>() ? 1.0 : 0.0;
    const char* hands[2] = {"hand_left", "hand_right"};
    for (int h = 0; h < 2; ++h) {
      double held = 0.0;  // numpy's mean of booleans: count / n
      for (const json& kf : kfs) {
        bool any = false;
        for (const json& e : kf.at("edges"))
          any = any || (e.at(0).get<std::string>() == "holding" && e.at(1).get<std::string>() == hands[h] && e.at(2).get<std::string>() == id);
        held += any ? 1.0 : 0.0;
      }
      x[42 + h] = held / nkf;
    }
    bool handover = false, pour = false;
    for (const json& kf : kfs) {
      const std::string k = event_kind(kf);
      if (k.empty()) continue;
      const bool mine = kf.at("event").at("object").get<std::string>() == id;
      handover = handover || (k == "handover" && mine);
      pour = pour || (k == "pour" && mine);
    }
    x[44] = handover ? 1.0 : 0.0;
    x[45] = pour ? 1.0 : 0.0;
    const auto it = std::find(grasp_order.begin(), grasp_order.end(), id);
    x[46] = it != grasp_order.end() ? static_cast<double>(it - grasp_order.begin() + 1) / 3.0 : 0.0;
    const Eigen::Vector3d p1 = vec3(last.at(id), "positions of " + id);
    x.segment<3>(47) = p1.transpose();
    x[50] = dests.count(id) ? 1.0 : 0.0;
    x[51] = cell.margin(0, p1);
    x[52] = cell.margin(1, p1);
    x[53] = o.at("motion_entropy_max").get<double>();
    x[54] = o.at("mi_max").at("hand_left").get<double>();
    x[55] = o.at("mi_max").at("hand_right").get<double>();
    x[56] = above.count(id) ? 1.0 : 0.0;
  }
  return out;
}

GraphTokens graph_tokens_file(const std::string& path, const ReachModel& cell, bool no_graph) {
  return graph_tokens(load_json(path), cell, no_graph);
}

}  // namespace semsafe_vla
