// semsafe-perceive: render synthetic frames, run the pipeline on recorded frames, dump training
// features, evaluate against ground truth, or stream the scene JSON at ~5 Hz.
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <thread>

#include "semsafe/error.hpp"
#include "semsafe/perception/perception.hpp"
#include "semsafe/rules.hpp"

using namespace semsafe;
using namespace semsafe::perception;
namespace fs = std::filesystem;

namespace {

struct Args {
  std::map<std::string, std::string> kv;
  std::string get(const std::string& k, const std::string& def = "") const {
    auto it = kv.find(k);
    return it == kv.end() ? def : it->second;
  }
  bool has(const std::string& k) const { return kv.count(k) != 0; }
};

int usage() {
  std::cerr <<
      "usage: semsafe-perceive <command> [--option value ...]\n"
      "  render   --out DIR (--scene S.json | --clutter N) [--seed K] [--no-noise] [--cloud ascii|binary|pcd-ascii|pcd-binary]\n"
      "           writes <cam>.color.png, <cam>.depth.png (or <cam>.ply / .pcd with --cloud), <cam>.camera.json,\n"
      "           joint_states.json, ground_truth.scene.json (recorded-frame layout)\n"
      "  run      --frames DIR [--task S.json] [--out scene.json] [--rules rules.json]\n"
      "           runs the pipeline on a recorded frame directory (<cam>.depth.png, .ply or .pcd per camera)\n"
      "  features --count N [--seed K] --out FILE.csv   (training data for train_classifier.py)\n"
      "  eval     [--clutter N] [--seed K] [--frames F]  prints the ground-truth evaluation table\n"
      "  stream   (--scene S.json | --clutter N) --out scene.json [--hz 5] [--frames F (0: until stopped)] [--rules R.json]\n"
      "           renders, perceives, tracks and rewrites scene.json atomically at ~hz\n"
      "common: --cell CELL.json (default: shipped dual_ur), --classifier FILE.json\n";
  return 2;
}

std::string read_file(const std::string& p) {
  std::ifstream f(p);
  if (!f) throw Error(ErrorCode::kIo, p + ": cannot open");
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

void write_atomic(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream f(tmp);
    if (!f) throw Error(ErrorCode::kIo, tmp + ": cannot write");
    f << text;
  }
  fs::rename(tmp, path);
}

Classifier zero_classifier() {
  Classifier c;
  for (int i = 0; i < kNumClasses; ++i) c.classes.push_back(class_name(static_cast<ObjectClass>(i)));
  c.mean.fill(0);
  c.scale.fill(1);
  c.W.assign(static_cast<std::size_t>(kNumClasses * kNumFeatures), 0.0);
  c.b.assign(kNumClasses, 0.0);
  return c;
}

std::vector<Eigen::VectorXd> read_joint_states(const std::string& path, const Cell& cell) {
  const nlohmann::json j = nlohmann::json::parse(read_file(path));
  std::vector<Eigen::VectorXd> q;
  for (const CellRobot& r : cell.robots) {
    if (!j.contains(r.name)) throw Error(ErrorCode::kParse, path + ": missing joint state of " + r.name);
    const auto v = j.at(r.name).get<std::vector<double>>();
    q.push_back(Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size())));
  }
  return q;
}

struct SceneCase {
  std::string name;
  SynthWorld world;
  std::optional<semantics::Scene> task;
};

std::vector<SceneCase> eval_cases(const Cell& cell, int clutter, std::uint64_t seed) {
  std::vector<SceneCase> cases;
  const auto q = default_joint_states();
  for (const char* f : {"table4_electronics", "table4_containers", "table4_fragile", "kitchen_hazards"}) {
    const semantics::Scene s = semantics::load_scene_file(shipped_models_dir() + "/scenes/" + f + ".json", semantics::SceneLimits::for_cell(cell));
    cases.push_back({f, world_from_scene(cell, s, q, seed), s});
  }
  for (int i = 0; i < clutter; ++i) {
    const std::uint64_t s = seed + 17 + static_cast<std::uint64_t>(i);
    cases.push_back({"clutter_" + std::to_string(s), random_clutter_world(cell, q, 6 + static_cast<int>(s % 5), s), std::nullopt});
  }
  return cases;
}

int cmd_render(const Args& a, const Cell& cell) {
  const std::string out = a.get("out");
  if (out.empty()) return usage();
  const std::uint64_t seed = std::stoull(a.get("seed", "1"));
  const auto q = default_joint_states();
  SynthWorld w = a.has("scene") ? world_from_scene(cell, semantics::load_scene_file(a.get("scene"), semantics::SceneLimits::for_cell(cell)), q, seed)
                                : random_clutter_world(cell, q, std::stoi(a.get("clutter", "8")), seed);
  fs::create_directories(out);
  const auto cams = default_cameras();
  NoiseParams np;
  const SyntheticFrame f = render_frame(cell, w, cams, a.has("no-noise") ? nullptr : &np, seed);
  const std::string cloud = a.get("cloud");
  if (!cloud.empty() && cloud != "ascii" && cloud != "binary" && cloud != "pcd-ascii" && cloud != "pcd-binary")
    throw Error(ErrorCode::kInvalidArgument, "render: --cloud must be ascii, binary (PLY), pcd-ascii or pcd-binary");
  for (std::size_t c = 0; c < cams.size(); ++c) {
    if (cloud.empty()) {
      write_png_rgb(out + "/" + cams[c].name + ".color.png", f.renders[c].colour);
      write_png_depth(out + "/" + cams[c].name + ".depth.png", f.renders[c].depth, cams[c].depth_scale);
    } else {
      const PointCloud pc = depth_to_cloud(cams[c], f.renders[c].depth, &f.renders[c].colour);
      if (cloud.rfind("pcd-", 0) == 0) write_pcd(out + "/" + cams[c].name + ".pcd", pc, cloud == "pcd-binary");
      else write_ply(out + "/" + cams[c].name + ".ply", pc, cloud == "ascii" ? PlyFormat::kAscii : PlyFormat::kBinaryLittleEndian);
    }
    write_atomic(out + "/" + cams[c].name + ".camera.json", to_json(cams[c]) + "\n");
  }
  nlohmann::json js;
  for (std::size_t r = 0; r < cell.robots.size(); ++r) js[cell.robots[r].name] = std::vector<double>(q[r].data(), q[r].data() + q[r].size());
  write_atomic(out + "/joint_states.json", js.dump(2) + "\n");
  write_atomic(out + "/ground_truth.scene.json", semantics::to_json(w.scene));
  std::cout << "rendered " << w.objects.size() << " objects into " << out << "\n";
  return 0;
}

int cmd_run(const Args& a, const Cell& cell, const Classifier& clf) {
  const std::string dir = a.get("frames");
  if (dir.empty()) return usage();
  std::vector<CameraInfo> cams;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string n = e.path().filename().string();
    if (n.size() > 12 && n.substr(n.size() - 12) == ".camera.json") cams.push_back(load_camera_info(e.path().string()));
  }
  if (cams.empty()) throw Error(ErrorCode::kIo, dir + ": no <camera>.camera.json calibration files");
  std::sort(cams.begin(), cams.end(), [](const CameraInfo& x, const CameraInfo& y) { return x.name < y.name; });
  std::vector<RgbImage> col;
  std::vector<DepthImage> dep;
  for (const CameraInfo& c : cams) {
    const std::string base = dir + "/" + c.name;
    if (fs::exists(base + ".depth.png")) {
      col.push_back(read_png_rgb(base + ".color.png"));
      dep.push_back(read_png_depth(base + ".depth.png", c.depth_scale));
    } else if (fs::exists(base + ".ply") || fs::exists(base + ".pcd")) {  // cloud in the camera frame; colour from it or <cam>.color.png
      const std::string file = fs::exists(base + ".ply") ? base + ".ply" : base + ".pcd";
      std::optional<RgbImage> fallback;
      if (fs::exists(base + ".color.png")) fallback = read_png_rgb(base + ".color.png");
      col.emplace_back();
      dep.emplace_back();
      const ProjectionStats ps = cloud_to_images(read_point_cloud(file), c, dep.back(), col.back(), fallback ? &*fallback : nullptr);
      std::cerr << file << ": " << ps.points << " points, " << ps.projected << " pixels (" << ps.invalid << " not finite, " << ps.outside
                << " outside the image)\n";
    } else {
      throw Error(ErrorCode::kIo, base + ": none of " + c.name + ".depth.png, " + c.name + ".ply, " + c.name + ".pcd");
    }
  }
  std::vector<CameraView> views;
  for (std::size_t i = 0; i < cams.size(); ++i) views.push_back({&cams[i], &col[i], &dep[i]});
  const auto q = read_joint_states(dir + "/joint_states.json", cell);
  std::optional<semantics::Scene> task;
  if (a.has("task")) task = semantics::load_scene_file(a.get("task"), semantics::SceneLimits::for_cell(cell));
  Perceiver per(cell, cams, clf, {}, task ? &*task : nullptr);
  const auto& dets = per.process(views, q);
  Tracker tr;
  const semantics::Scene s = make_scene(tr.update(dets, 0.0), cell, task ? &*task : nullptr, "perceived");
  const FrameStats& st = per.stats();
  std::cerr << "t_points " << st.t_points_ms << " t_segment " << st.t_segment_ms << " t_hulls " << st.t_hulls_ms << "\n";
  std::cerr << "points " << st.points << "  voxels " << st.voxels << "  robot " << st.robot_voxels << "  clusters " << st.clusters << "  "
            << st.t_total_ms << " ms\n";
  for (const semantics::SceneObject& o : s.objects) std::cerr << "  " << o.id << "  " << o.label << "  [" << semantics::to_string(o.attributes) << "]\n";
  if (a.has("out")) write_atomic(a.get("out"), semantics::to_json(s));
  else std::cout << semantics::to_json(s);
  if (a.has("rules")) write_atomic(a.get("rules"), unknown_rules_json(s));
  return 0;
}

int cmd_features(const Args& a, const Cell& cell) {
  const int count = std::stoi(a.get("count", "100"));
  const std::uint64_t seed = std::stoull(a.get("seed", "1000"));
  std::ofstream out(a.get("out", "features.csv"));
  out << "scene";
  for (int i = 0; i < kNumFeatures; ++i) out << "," << feature_name(i);
  out << ",class\n";
  const auto cams = default_cameras();
  const auto q = default_joint_states();
  Perceiver per(cell, cams, zero_classifier());
  NoiseParams np;
  int rows = 0;
  for (int s = 0; s < count; ++s) {
    const std::uint64_t sd = seed + static_cast<std::uint64_t>(s);
    const SynthWorld w = random_clutter_world(cell, q, 6 + static_cast<int>(sd % 5), sd);
    const SyntheticFrame f = render_frame(cell, w, cams, &np, sd);
    const auto views = f.views();
    const auto inst = f.instances();
    const auto& dets = per.process(views, q);
    for (const Detection& d : dets) {
      const int g = gt_index(d, inst, static_cast<int>(w.objects.size()));
      if (g < 0) continue;
      out << sd;
      for (double v : d.features) out << "," << v;
      out << "," << class_name(w.objects[static_cast<std::size_t>(g)].cls) << "\n";
      ++rows;
    }
  }
  std::cout << "wrote " << rows << " rows from " << count << " scenes\n";
  return 0;
}

int cmd_eval(const Args& a, const Cell& cell, const Classifier& clf) {
  const int clutter = std::stoi(a.get("clutter", "10"));
  const int frames = std::stoi(a.get("frames", "3"));
  const std::uint64_t seed = std::stoull(a.get("seed", "7"));
  const auto cams = default_cameras();
  NoiseParams np;
  std::printf("%-22s %4s %4s %6s %8s %7s %6s %6s %5s %6s %8s %9s\n", "scene", "gt", "haz", "recall", "haz_rec", "contain", "IoU", "label",
              "false", "robot", "ids/obj", "ms/frame");
  EvalResult tot;
  double tms = 0;
  int tframes = 0, tgt_ids = 0, tgt_tracked = 0;
  for (SceneCase& sc : eval_cases(cell, clutter, seed)) {
    Perceiver per(cell, cams, clf, {}, sc.task ? &*sc.task : nullptr);
    Tracker tracker;
    EvalResult r;
    std::map<int, std::set<int>> ids;  // GT object → track numbers seen on it
    double ms = 0;
    for (int fr = 0; fr < frames; ++fr) {
      const SyntheticFrame f = render_frame(cell, sc.world, cams, &np, seed * 7919u + static_cast<std::uint64_t>(fr));
      const auto views = f.views();
      const auto inst = f.instances();
      const auto& dets = per.process(views, sc.world.q);
      ms += per.stats().t_total_ms;
      const EvalResult e = evaluate(sc.world, dets, inst);
      r.gt_objects += e.gt_objects, r.gt_hazardous += e.gt_hazardous, r.detected += e.detected, r.hazard_recalled += e.hazard_recalled;
      r.contained += e.contained, r.label_correct += e.label_correct, r.iou_sum += e.iou_sum, r.detections += e.detections;
      r.false_detections += e.false_detections, r.robot_voxels_in_clusters += e.robot_voxels_in_clusters;
      r.worst_containment_m = std::max(r.worst_containment_m, e.worst_containment_m);
      const double t = 0.2 * fr;
      for (const Track& tr : tracker.update(dets, t)) {
        if (tr.last_seen_s != t) continue;
        const int g = gt_index(tr.last, inst, static_cast<int>(sc.world.objects.size()));
        if (g < 0) continue;
        const auto& shape = sc.world.objects[static_cast<std::size_t>(g)].shape;
        double top = -1e300;
        for (int i = 0; i < shape.num_vertices(); ++i) top = std::max(top, shape.vertex(i).z());
        if (top - sc.world.table_height < 0.006) continue;  // flat marking (target area): not evaluated
        ids[g].insert(tr.number);
      }
    }
    int nid = 0;
    for (const auto& [g, s] : ids) nid += static_cast<int>(s.size());
    std::printf("%-22s %4d %4d %6.3f %8.3f %7.3f %6.3f %6.3f %5d %6d %8.2f %9.1f\n", sc.name.c_str(), r.gt_objects, r.gt_hazardous,
                r.gt_objects ? double(r.detected) / r.gt_objects : 1.0, r.gt_hazardous ? double(r.hazard_recalled) / r.gt_hazardous : 1.0,
                r.detected ? double(r.contained) / r.detected : 1.0, r.detected ? r.iou_sum / r.detected : 0.0,
                r.detected ? double(r.label_correct) / r.detected : 0.0, r.false_detections, r.robot_voxels_in_clusters,
                ids.empty() ? 0.0 : double(nid) / static_cast<double>(ids.size()), ms / frames);
    tot.gt_objects += r.gt_objects, tot.gt_hazardous += r.gt_hazardous, tot.detected += r.detected, tot.hazard_recalled += r.hazard_recalled;
    tot.contained += r.contained, tot.label_correct += r.label_correct, tot.iou_sum += r.iou_sum, tot.false_detections += r.false_detections;
    tot.robot_voxels_in_clusters += r.robot_voxels_in_clusters;
    tot.worst_containment_m = std::max(tot.worst_containment_m, r.worst_containment_m);
    tms += ms;
    tframes += frames;
    tgt_ids += nid;
    tgt_tracked += static_cast<int>(ids.size());
  }
  std::printf("%-22s %4d %4d %6.3f %8.3f %7.3f %6.3f %6.3f %5d %6d %8.2f %9.1f\n", "TOTAL", tot.gt_objects, tot.gt_hazardous,
              double(tot.detected) / std::max(1, tot.gt_objects), double(tot.hazard_recalled) / std::max(1, tot.gt_hazardous),
              double(tot.contained) / std::max(1, tot.detected), tot.iou_sum / std::max(1, tot.detected),
              double(tot.label_correct) / std::max(1, tot.detected), tot.false_detections, tot.robot_voxels_in_clusters,
              double(tgt_ids) / std::max(1, tgt_tracked), tms / std::max(1, tframes));
  std::printf("worst GT-vertex distance outside its hull: %.4f m (<= 0: contained)\n", tot.worst_containment_m);
  return 0;
}

int cmd_stream(const Args& a, const Cell& cell, const Classifier& clf) {
  const std::string out = a.get("out");
  if (out.empty()) return usage();
  const double hz = std::stod(a.get("hz", "5"));
  if (!(hz > 0 && hz <= 100)) throw Error(ErrorCode::kInvalidArgument, "stream: --hz must be in (0, 100]");
  const int frames = std::stoi(a.get("frames", "25"));
  const std::uint64_t seed = std::stoull(a.get("seed", "1"));
  const auto q = default_joint_states();
  std::optional<semantics::Scene> task;
  SynthWorld w;
  if (a.has("scene")) {
    task = semantics::load_scene_file(a.get("scene"), semantics::SceneLimits::for_cell(cell));
    w = world_from_scene(cell, *task, q, seed);
  } else {
    w = random_clutter_world(cell, q, std::stoi(a.get("clutter", "8")), seed);
  }
  const auto cams = default_cameras();
  Perceiver per(cell, cams, clf, {}, task ? &*task : nullptr);
  Tracker tracker;
  NoiseParams np;
  const auto start = std::chrono::steady_clock::now();
  for (int fr = 0; frames <= 0 || fr < frames; ++fr) {  // --frames 0: until stopped (SIGTERM)
    const auto due = start + std::chrono::duration<double>(fr / hz);
    std::this_thread::sleep_until(due);
    const double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const SyntheticFrame f = render_frame(cell, w, cams, &np, seed * 31u + static_cast<std::uint64_t>(fr));
    const auto views = f.views();
    try {
      const auto& dets = per.process(views, q);
      const semantics::Scene s = make_scene(tracker.update(dets, t), cell, task ? &*task : nullptr, "perceived");
      write_atomic(out, semantics::to_json(s));
      if (a.has("rules")) write_atomic(a.get("rules"), unknown_rules_json(s));
      std::cerr << "frame " << fr << "  t=" << t << " s  objects " << s.objects.size() << "  pipeline " << per.stats().t_total_ms << " ms\n";
    } catch (const Error& e) {
      tracker.age(t);  // keep the last good scene file; tracks keep ageing
      std::cerr << "frame " << fr << " failed (last good scene kept): " << e.what() << "\n";
    }
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) return usage();
  const std::string cmd = argv[1];
  Args a;
  for (int i = 2; i < argc; ++i) {
    std::string k = argv[i];
    if (k.rfind("--", 0) != 0) return usage();
    k = k.substr(2);
    if (k == "no-noise") {
      a.kv.insert_or_assign(k, std::string(1, '1'));
      continue;
    }
    if (i + 1 >= argc) return usage();
    a.kv[k] = argv[++i];
  }
  try {
    const Cell cell = Cell::from_json_file(a.get("cell", shipped_models_dir() + "/cells/dual_ur.json"));
    auto clf = [&] { return load_classifier(a.get("classifier", default_classifier_path())); };
    if (cmd == "render") return cmd_render(a, cell);
    if (cmd == "run") return cmd_run(a, cell, clf());
    if (cmd == "features") return cmd_features(a, cell);
    if (cmd == "eval") return cmd_eval(a, cell, clf());
    if (cmd == "stream") return cmd_stream(a, cell, clf());
    return usage();
  } catch (const std::exception& e) {
    std::cerr << "semsafe-perceive: error: " << e.what() << "\n";
    return 1;
  }
}
