// Peer check of the exact CPU ray-caster (render) against MuJoCo's OpenGL renderer
// (render_depth_mujoco, headless EGL on Mesa): the same synthetic world (Table 4 and kitchen
// scenes with both arms at the default joint states) from the same cameras must give the same
// z-depth per pixel — two independent implementations (analytic ray intersection vs rasterised
// triangles and the depth buffer).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "semsafe/error.hpp"
#include "semsafe/perception/perception.hpp"
#include "paths.hpp"

using namespace semsafe;
using namespace semsafe::perception;

namespace {

const Cell& cell() {
  static const Cell c = Cell::from_json_file(semsafe::testing::model_path("cells/dual_ur.json"));
  return c;
}

struct Agreement {
  int both = 0, only_ray = 0, only_mj = 0, within_1mm = 0, over_1cm = 0;
  int obj = 0, obj_1mm = 0, robot = 0, robot_1mm = 0;
  double median = 0, p99 = 0;
  double frac() const { return both ? within_1mm / static_cast<double>(both) : 0.0; }
  double obj_frac() const { return obj ? obj_1mm / static_cast<double>(obj) : 0.0; }
  double robot_frac() const { return robot ? robot_1mm / static_cast<double>(robot) : 0.0; }
};

// Per pixel over the pixels valid in both; objects and robot links by the ray-caster's instances.
Agreement compare(const DepthImage& a, const InstanceImage& ids, const DepthImage& b) {
  Agreement g;
  std::vector<double> d;
  for (std::size_t i = 0; i < a.z.size(); ++i) {
    const bool va = a.z[i] > 0, vb = b.z[i] > 0;
    if (va && vb) {
      const double e = std::abs(static_cast<double>(a.z[i]) - b.z[i]);
      d.push_back(e);
      g.within_1mm += e <= 0.001;
      g.over_1cm += e > 0.01;
      if (ids.id[i] >= 0 && ids.id[i] < InstanceImage::kRobotBase) {
        ++g.obj;
        g.obj_1mm += e <= 0.001;
      } else if (ids.id[i] >= InstanceImage::kRobotBase) {
        ++g.robot;
        g.robot_1mm += e <= 0.001;
      }
    } else if (va) {
      ++g.only_ray;
    } else if (vb) {
      ++g.only_mj;
    }
  }
  g.both = static_cast<int>(d.size());
  if (!d.empty()) {
    std::sort(d.begin(), d.end());
    g.median = d[d.size() / 2];
    g.p99 = d[static_cast<std::size_t>(0.99 * static_cast<double>(d.size() - 1))];
  }
  return g;
}

// MuJoCo's depth, or a skip reason when no EGL context can be made on this machine.
bool mujoco_depth(const SynthWorld& w, const CameraInfo& cam, const Iso3& T, DepthImage& out, std::string& skip) {
  try {
    out = render_depth_mujoco(w, cam, T);
    return true;
  } catch (const Error& e) {
    const std::string msg = e.what();
    if (msg.find("render_depth_mujoco: EGL:") == std::string::npos) throw;
    skip = "no headless EGL context on this machine: " + msg;
    return false;
  }
}

}  // namespace

TEST(PerceptionMujoco, DepthAgreesWithTheRayCaster) {
  if (!mujoco_renderer_built()) GTEST_SKIP() << "perception built without MuJoCo/EGL (libmujoco-dev, libegl-dev, libopengl-dev)";
  const auto q = default_joint_states();
  for (const char* name : {"table4_electronics", "kitchen_hazards"}) {
    const semantics::Scene s =
        semantics::load_scene_file(semsafe::testing::model_path(std::string("scenes/") + name + ".json"), semantics::SceneLimits::for_cell(cell()));
    const SynthWorld w = world_from_scene(cell(), s, q, 3);
    for (const CameraInfo& cam : default_cameras()) {
      const Iso3 T = camera_pose(cell(), cam, q);
      const RenderOutput ray = render(w, cam, T);
      DepthImage mj;
      std::string skip;
      if (!mujoco_depth(w, cam, T, mj, skip)) GTEST_SKIP() << skip;
      const Agreement g = compare(ray.depth, ray.instances, mj);
      const double n = static_cast<double>(ray.depth.z.size());
      std::printf("[mujoco] %-18s %-8s valid in both %6d: within 1 mm %.4f (objects %d px %.4f, robot %d px %.4f), > 1 cm %d px, median %.1e m, "
                  "p99 %.1e m; valid in one only: ray-caster %d, MuJoCo %d\n",
                  name, cam.name.c_str(), g.both, g.frac(), g.obj, g.obj_frac(), g.robot, g.robot_frac(), g.over_1cm, g.median, g.p99, g.only_ray,
                  g.only_mj);
      EXPECT_GT(g.both, 0.5 * n) << name << " " << cam.name;
      EXPECT_GE(g.frac(), 0.995) << name << " " << cam.name;
      EXPECT_GT(g.obj, 1000) << name << " " << cam.name;  // the objects are in view and compared
      EXPECT_GE(g.obj_frac(), 0.98) << name << " " << cam.name;  // silhouette pixels may hit object vs table
      if (g.robot > 1000) {
        EXPECT_GE(g.robot_frac(), 0.98) << name << " " << cam.name;  // 64-slice capsules: ≤ 0.1 mm
      }
      EXPECT_LT(g.median, 1e-4) << name << " " << cam.name;
      EXPECT_LE(g.only_ray + g.only_mj, 0.002 * n) << name << " " << cam.name;  // the depth range clips alike
    }
  }
}

TEST(PerceptionMujoco, ComparisonSeesAFewMillimetreShift) {
  // Sensitivity: the same comparison with every object moved by (4, 3, 5) mm (a generic direction:
  // a pure lift would leave vertical faces in their planes) in the MuJoCo world only — the object
  // pixels must now disagree (table, floor, robot still agree).
  if (!mujoco_renderer_built()) GTEST_SKIP() << "perception built without MuJoCo/EGL (libmujoco-dev, libegl-dev, libopengl-dev)";
  const auto q = default_joint_states();
  const semantics::Scene s =
      semantics::load_scene_file(semsafe::testing::model_path("scenes/table4_electronics.json"), semantics::SceneLimits::for_cell(cell()));
  const SynthWorld w = world_from_scene(cell(), s, q, 3);
  SynthWorld shifted = w;
  for (SynthObject& o : shifted.objects) o.shape = o.shape.transformed(Mat3::Identity(), Vec3(0.004, 0.003, 0.005));
  const CameraInfo cam = default_cameras()[0];
  const Iso3 T = camera_pose(cell(), cam, q);
  const RenderOutput ray = render(w, cam, T);
  DepthImage mj;
  std::string skip;
  if (!mujoco_depth(shifted, cam, T, mj, skip)) GTEST_SKIP() << skip;
  const Agreement g = compare(ray.depth, ray.instances, mj);
  std::printf("[mujoco] objects moved by (4, 3, 5) mm in MuJoCo only: objects within 1 mm %.4f of %d px; all pixels %.4f\n", g.obj_frac(), g.obj, g.frac());
  EXPECT_GT(g.obj, 1000);
  EXPECT_LT(g.obj_frac(), 0.2);
}
