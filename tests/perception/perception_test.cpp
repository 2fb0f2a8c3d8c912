// perception/: ray-caster exactness, noise statistics, image/calibration I/O, the pipeline against
// ground truth (hazard recall, hull containment, robot points, labels), scene output loadable by the
// semantics loader, tracking, bad input.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>

#include "semsafe/error.hpp"
#include "semsafe/perception/perception.hpp"
#include "semsafe/rules.hpp"
#include "paths.hpp"

using namespace semsafe;
using namespace semsafe::perception;

namespace {

const Cell& cell() {
  static const Cell c = Cell::from_json_file(semsafe::testing::model_path("cells/dual_ur.json"));
  return c;
}
const Classifier& clf() {
  static const Classifier c = load_classifier(default_classifier_path());
  return c;
}
semantics::Scene scene_file(const std::string& name) {
  return semantics::load_scene_file(semsafe::testing::model_path("scenes/" + name + ".json"), semantics::SceneLimits::for_cell(cell()));
}

// A world with one box on the table and the robots folded away out of view.
SynthWorld one_box_world(const Vec3& size, const Vec3& centre_xy) {
  semantics::Scene s;
  s.arms = {"ur5e", "ur10e"};
  semantics::SceneObject o;
  o.id = "block";
  o.label = "block";
  o.pose.translation() = Vec3(centre_xy.x(), centre_xy.y(), size.z() / 2);
  std::vector<Vec3> v;
  for (int i = 0; i < 8; ++i) v.push_back(Vec3((i & 1 ? 0.5 : -0.5) * size.x(), (i & 2 ? 0.5 : -0.5) * size.y(), (i & 4 ? 0.5 : -0.5) * size.z()));
  o.shape = geometry::ConvexPolytope::from_vertices(v);
  s.objects.push_back(o);
  SynthWorld w = world_from_scene(cell(), s, default_joint_states(), 1);
  w.robot.clear();  // robots out of the picture
  return w;
}

CameraInfo down_camera(double height, const Vec3& xy) {
  CameraInfo c = look_at_camera("down", 64, 48, 60.0, Vec3(xy.x(), xy.y() + 1e-7, height), Vec3(xy.x(), xy.y(), 0));
  c.cx = 31.5;
  c.cy = 23.5;
  return c;
}

}  // namespace

TEST(PerceptionRender, DepthIsExactForBoxAndTable) {
  const SynthWorld w = one_box_world(Vec3(0.1, 0.1, 0.05), Vec3(0.6, 0.0, 0));
  // Straight down from 0.8 m above (0.6, 0): the box top (z = 0.05) at depth 0.75.
  const CameraInfo cam = down_camera(0.8, Vec3(0.6, 0.0, 0));
  const RenderOutput r = render(w, cam, cam.parent_T_camera);
  // Pixel (31, 23) looks along the ray through (31 − 31.5, 23 − 23.5)/60: hits the top face.
  const std::size_t centre = 23 * 64 + 31;
  EXPECT_NEAR(r.depth.z[centre], 0.75, 1e-6);
  EXPECT_EQ(r.instances.id[centre], 0);
  // Corner pixel (0, 0): ray (−31.5, −23.5)/60 from 0.8 m: table at z-depth 0.8 unless the box is
  // hit; the box spans ±0.05 → at depth 0.75 the ray is at 0.39 m off-centre: table.
  EXPECT_NEAR(r.depth.z[0], 0.8, 1e-6);
  EXPECT_EQ(r.instances.id[0], InstanceImage::kTable);
  // Count of top-face pixels equals the analytic footprint: |u − 31.5| ≤ 0.05·60/0.75 = 4 px.
  int top = 0;
  for (int v = 0; v < 48; ++v)
    for (int u = 0; u < 64; ++u) {
      const bool inside = std::abs(u - 31.5) < 4.0 && std::abs(v - 23.5) < 4.0;
      const std::int32_t id = r.instances.id[static_cast<std::size_t>(v) * 64 + u];
      EXPECT_EQ(id == 0, inside) << u << "," << v;
      top += id == 0;
    }
  EXPECT_EQ(top, 64);
}

TEST(PerceptionRender, NoiseFollowsSigmaZSquaredAndIsSeeded) {
  SynthWorld w = one_box_world(Vec3(0.01, 0.01, 0.01), Vec3(1.4, 0.7, 0));  // tiny box far away
  CameraInfo cam = look_at_camera("down", 160, 120, 150.0, Vec3(0.6, 1e-7, 1.2), Vec3(0.6, 0, 0));
  const RenderOutput clean = render(w, cam, cam.parent_T_camera);
  NoiseParams p;
  p.random_dropout = 0.0;
  RenderOutput a = clean, b = clean, c = clean;
  add_noise(a, p, 5);
  add_noise(b, p, 5);
  add_noise(c, p, 6);
  EXPECT_EQ(a.depth.z, b.depth.z);
  EXPECT_NE(a.depth.z, c.depth.z);
  double s2 = 0, n = 0;
  for (std::size_t i = 0; i < clean.depth.z.size(); ++i)
    if (clean.instances.id[i] == InstanceImage::kTable && a.depth.z[i] > 0) {
      const double z = clean.depth.z[i], e = (a.depth.z[i] - z) / (p.sigma_per_m2 * z * z);
      s2 += e * e;
      ++n;
    }
  ASSERT_GT(n, 10000);
  EXPECT_NEAR(std::sqrt(s2 / n), 1.0, 0.03);  // unit normalised spread
}

TEST(PerceptionIo, PngAndCalibrationRoundTrip) {
  const auto dir = std::filesystem::temp_directory_path() / ("semsafe_perc_io_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  RgbImage rgb{3, 2, {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 250, 251, 252, 0, 128, 255}};
  DepthImage d{3, 2, {0.0f, 0.5f, 1.2345f, std::nanf(""), 2.0f, 65.0f}};
  write_png_rgb((dir / "c.png").string(), rgb);
  write_png_depth((dir / "d.png").string(), d, 0.001);
  EXPECT_EQ(read_png_rgb((dir / "c.png").string()).rgb, rgb.rgb);
  const DepthImage dd = read_png_depth((dir / "d.png").string(), 0.001);
  const float expect[] = {0.0f, 0.5f, 1.235f, 0.0f, 2.0f, 65.0f};  // NaN → 0 (invalid)
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(dd.z[static_cast<std::size_t>(i)], expect[i], 1e-6);
  EXPECT_THROW(read_png_depth((dir / "c.png").string(), 0.001), Error);  // colour PNG as depth → clear error
  const CameraInfo w = default_cameras()[1];
  const CameraInfo w2 = parse_camera_info(to_json(w));
  EXPECT_EQ(w2.parent, "ur5e/flange");
  EXPECT_TRUE(w2.parent_T_camera.isApprox(w.parent_T_camera, 1e-12));
  EXPECT_EQ(w2.fx, w.fx);
  try {
    load_camera_info((dir / "missing.json").string());
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::kIo);
  }
  try {
    parse_camera_info(R"({"format": "semsafe.camera/1", "width": 640, "height": 480, "parent_T_camera": {}})", "cam.json");
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::kParse);
    EXPECT_NE(std::string(e.what()).find("cam.json: $.K"), std::string::npos) << e.what();
  }
  std::filesystem::remove_all(dir);
}

namespace {

struct Totals {
  int gt = 0, haz = 0, det = 0, haz_ok = 0, contained = 0, label = 0, robot = 0;
  double iou = 0, worst = -1;
  void add(const EvalResult& e) {
    gt += e.gt_objects, haz += e.gt_hazardous, det += e.detected, haz_ok += e.hazard_recalled, contained += e.contained;
    label += e.label_correct, robot += e.robot_voxels_in_clusters, iou += e.iou_sum;
    worst = std::max(worst, e.worst_containment_m);
  }
};

}  // namespace

TEST(PerceptionPipeline, Table4AndKitchenScenesAgainstGroundTruth) {
  Totals t;
  for (const char* name : {"table4_electronics", "table4_containers", "table4_fragile", "kitchen_hazards"}) {
    const semantics::Scene task = scene_file(name);
    const SynthWorld w = world_from_scene(cell(), task, default_joint_states(), 3);
    Perceiver per(cell(), default_cameras(), clf(), {}, &task);
    NoiseParams np;
    for (std::uint64_t fr = 0; fr < 2; ++fr) {
      const SyntheticFrame f = render_frame(cell(), w, default_cameras(), &np, 100 + fr);
      const auto views = f.views();
      const auto inst = f.instances();
      const auto& dets = per.process(views, w.q);
      const EvalResult e = evaluate(w, dets, inst);
      SCOPED_TRACE(name);
      EXPECT_EQ(e.false_detections, 0);
      t.add(e);
    }
  }
  EXPECT_GT(t.gt, 15);
  EXPECT_EQ(t.det, t.gt) << "every non-flat free object is detected";
  EXPECT_EQ(t.haz_ok, t.haz) << "hazard recall must be 100 %";
  EXPECT_EQ(t.contained, t.det) << "worst GT vertex outside its hull: " << t.worst << " m";
  EXPECT_EQ(t.robot, 0) << "robot points became obstacles";
  EXPECT_GE(static_cast<double>(t.label) / t.det, 0.75);
  EXPECT_GT(t.iou / t.det, 0.2);
}

TEST(PerceptionPipeline, RandomClutterAgainstGroundTruth) {
  Totals t;
  Perceiver per(cell(), default_cameras(), clf());
  NoiseParams np;
  for (std::uint64_t seed = 9001; seed < 9007; ++seed) {
    const SynthWorld w = random_clutter_world(cell(), default_joint_states(), 8, seed);
    const SyntheticFrame f = render_frame(cell(), w, default_cameras(), &np, seed);
    const auto views = f.views();
    const auto inst = f.instances();
    t.add(evaluate(w, per.process(views, w.q), inst));
  }
  EXPECT_GT(t.gt, 30);
  EXPECT_EQ(t.det, t.gt);
  EXPECT_EQ(t.haz_ok, t.haz);
  EXPECT_EQ(t.contained, t.det) << "worst GT vertex outside its hull: " << t.worst << " m";
  EXPECT_EQ(t.robot, 0);
  EXPECT_GE(static_cast<double>(t.label) / t.det, 0.75);
  // Peer check: without the noise margin the hulls do not contain the objects (the containment
  // assertion above measures something the margin provides).
  PipelineParams bare;
  bare.hull_margin = 0.0;
  Perceiver tight(cell(), default_cameras(), clf(), bare);
  const SynthWorld w = random_clutter_world(cell(), default_joint_states(), 8, 9001);
  const SyntheticFrame f = render_frame(cell(), w, default_cameras(), &np, 9001);
  const auto views = f.views();
  const auto inst = f.instances();
  const EvalResult e = evaluate(w, tight.process(views, w.q), inst);
  EXPECT_LT(e.contained, e.detected);
  EXPECT_GT(e.worst_containment_m, 0.002);
}

TEST(PerceptionPipeline, RobotPointsNeverBecomeObstaclesAndRemovalIsWhatPreventsIt) {
  // An empty table with both arms in view: nothing may be detected. Peer check: with the capsule
  // removal disabled, the arms do show up as clusters (so the first assertion can fail).
  semantics::Scene empty;
  empty.arms = {"ur5e", "ur10e"};
  const SynthWorld w = world_from_scene(cell(), empty, default_joint_states(), 1);
  NoiseParams np;
  const SyntheticFrame f = render_frame(cell(), w, default_cameras(), &np, 4);
  const auto views = f.views();
  const auto inst = f.instances();
  Perceiver per(cell(), default_cameras(), clf());
  EXPECT_TRUE(per.process(views, w.q).empty());
  EXPECT_GT(per.stats().robot_voxels, 1000);
  PipelineParams off;
  off.robot_margin = -1.0;  // radius + margin < 0: nothing is removed
  Perceiver raw(cell(), default_cameras(), clf(), off);
  const EvalResult e = evaluate(w, raw.process(views, w.q), inst);
  EXPECT_GT(e.robot_voxels_in_clusters, 100);
}

TEST(PerceptionScene, OutputLoadsThroughTheSemanticsLoader) {
  const semantics::Scene task = scene_file("table4_electronics");
  const SynthWorld w = world_from_scene(cell(), task, default_joint_states(), 3);
  Perceiver per(cell(), default_cameras(), clf(), {}, &task);
  NoiseParams np;
  const SyntheticFrame f = render_frame(cell(), w, default_cameras(), &np, 11);
  const auto views = f.views();
  Tracker tr;
  const semantics::Scene s = make_scene(tr.update(per.process(views, w.q), 0.0), cell(), &task);
  const semantics::Scene back = semantics::parse_scene(semantics::to_json(s), semantics::SceneLimits::for_cell(cell()), "perceived.json");
  ASSERT_EQ(back.objects.size(), s.objects.size());
  // Free objects perceived (laptop, phone) + the two held ones with their grasps.
  EXPECT_EQ(back.grasps.size(), 2u);
  int electronic = 0;
  for (const auto& o : back.objects) electronic += o.attributes.has(semantics::Attribute::kElectronic);
  EXPECT_EQ(electronic, 2);
  for (std::size_t i = 0; i < s.objects.size(); ++i) {
    const auto& a = s.objects[i].shape;
    const auto& b = back.objects[i].shape;
    EXPECT_EQ(a.num_vertices(), b.num_vertices());
  }
  // Unknown objects get keep_out rules that the rules parser accepts.
  semantics::Scene u = s;
  u.objects[0].label = "unknown";
  const auto rules = semantics::parse_rules(unknown_rules_json(u), semantics::RuleContext::for_cell(cell()), &u, "unknown_rules.json");
  EXPECT_EQ(rules.rules.size(), 2u);  // one per arm
}

TEST(PerceptionTracking, StableIdsAndPersistence) {
  const SynthWorld w = random_clutter_world(cell(), default_joint_states(), 7, 4242);
  Perceiver per(cell(), default_cameras(), clf());
  Tracker tracker;
  NoiseParams np;
  std::map<int, std::set<std::string>> ids;
  std::size_t live = 0;
  for (int fr = 0; fr < 5; ++fr) {
    const SyntheticFrame f = render_frame(cell(), w, default_cameras(), &np, 300 + static_cast<std::uint64_t>(fr));
    const auto views = f.views();
    const auto inst = f.instances();
    const auto& tracks = tracker.update(per.process(views, w.q), 0.2 * fr);
    for (const Track& t : tracks) {
      const int g = gt_index(t.last, inst, static_cast<int>(w.objects.size()));
      ASSERT_GE(g, 0);
      ids[g].insert(t.id);
    }
    live = tracks.size();
  }
  EXPECT_GE(ids.size(), 5u);
  for (const auto& [g, s] : ids) EXPECT_EQ(s.size(), 1u) << "object " << w.objects[static_cast<std::size_t>(g)].id << " changed id";
  // The objects leave view (empty frames fail or see nothing): tracks persist persist_s, then go.
  const TrackerParams tp;
  EXPECT_EQ(tracker.update({}, 0.8 + tp.persist_s - 0.1).size(), live);
  EXPECT_EQ(tracker.age(0.8 + tp.persist_s + 0.1).size(), 0u);
}

TEST(PerceptionBadInput, ClearErrorsAndNoStateChange) {
  const auto cams = default_cameras();
  Perceiver per(cell(), cams, clf());
  const auto q = default_joint_states();
  const int W = cams[0].width, H = cams[0].height;
  RgbImage rgb{W, H, std::vector<std::uint8_t>(static_cast<std::size_t>(W) * H * 3, 100)};
  DepthImage zero{W, H, std::vector<float>(static_cast<std::size_t>(W) * H, 0.0f)};
  DepthImage nan{W, H, std::vector<float>(static_cast<std::size_t>(W) * H, std::nanf(""))};
  DepthImage small{W / 2, H, std::vector<float>(static_cast<std::size_t>(W / 2) * H, 1.0f)};
  auto code = [&](const DepthImage& d0, const DepthImage& d1, std::size_t nviews = 2) {
    std::vector<CameraView> v{{&cams[0], &rgb, &d0}, {&cams[1], &rgb, &d1}};
    v.resize(nviews);
    try {
      per.process(v, q);
    } catch (const Error& e) {
      return static_cast<int>(e.code());
    }
    return -1;
  };
  EXPECT_EQ(code(zero, zero), static_cast<int>(ErrorCode::kInvalidArgument));
  EXPECT_EQ(code(nan, nan), static_cast<int>(ErrorCode::kInvalidArgument));
  EXPECT_EQ(code(small, zero), static_cast<int>(ErrorCode::kSizeMismatch));
  EXPECT_EQ(code(zero, zero, 1), static_cast<int>(ErrorCode::kSizeMismatch));
  std::vector<Eigen::VectorXd> qbad = q;
  qbad[0][2] = std::nan("");
  std::vector<CameraView> v{{&cams[0], &rgb, &zero}, {&cams[1], &rgb, &zero}};
  EXPECT_THROW(per.process(v, qbad), Error);
  EXPECT_THROW(Perceiver(cell(), {}, clf()), Error);  // no calibration
  // A failed frame keeps the last good scene: the tracker only ages.
  const SynthWorld w = random_clutter_world(cell(), q, 5, 77);
  NoiseParams np;
  const SyntheticFrame f = render_frame(cell(), w, cams, &np, 1);
  const auto views = f.views();
  Tracker tr;
  const std::size_t n = tr.update(per.process(views, q), 0.0).size();
  ASSERT_GT(n, 0u);
  EXPECT_EQ(code(nan, nan), static_cast<int>(ErrorCode::kInvalidArgument));
  EXPECT_EQ(tr.age(1.0).size(), n);
  EXPECT_NO_THROW(make_scene(tr.tracks(), cell(), nullptr));
}

TEST(PerceptionIo, RecordedFramesThroughPngGiveTheSameGroundTruthResults) {
  // Render → 8-bit colour PNG + 16-bit depth PNG (1 mm) + camera JSON on disk → read back →
  // pipeline: the recorded-frame path (quantised depth) still meets recall and containment.
  const auto dir = std::filesystem::temp_directory_path() / ("semsafe_perc_rec_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const semantics::Scene task = scene_file("kitchen_hazards");
  const SynthWorld w = world_from_scene(cell(), task, default_joint_states(), 2);
  NoiseParams np;
  const SyntheticFrame f = render_frame(cell(), w, default_cameras(), &np, 21);
  std::vector<CameraInfo> cams;
  std::vector<RgbImage> col;
  std::vector<DepthImage> dep;
  for (std::size_t c = 0; c < f.cameras.size(); ++c) {
    const std::string base = (dir / f.cameras[c].name).string();
    write_png_rgb(base + ".color.png", f.renders[c].colour);
    write_png_depth(base + ".depth.png", f.renders[c].depth, f.cameras[c].depth_scale);
    {
      std::ofstream(base + ".camera.json") << to_json(f.cameras[c]);
    }
    cams.push_back(load_camera_info(base + ".camera.json"));
    col.push_back(read_png_rgb(base + ".color.png"));
    dep.push_back(read_png_depth(base + ".depth.png", cams.back().depth_scale));
  }
  std::vector<CameraView> views;
  for (std::size_t c = 0; c < cams.size(); ++c) views.push_back({&cams[c], &col[c], &dep[c]});
  Perceiver per(cell(), cams, clf(), {}, &task);
  const auto inst = f.instances();
  const EvalResult e = evaluate(w, per.process(views, w.q), inst);
  EXPECT_GE(e.gt_objects, 3);
  EXPECT_EQ(e.detected, e.gt_objects);
  EXPECT_EQ(e.hazard_recalled, e.gt_hazardous);
  EXPECT_EQ(e.contained, e.detected) << e.worst_containment_m;
  EXPECT_EQ(e.robot_voxels_in_clusters, 0);
  std::filesystem::remove_all(dir);
}
