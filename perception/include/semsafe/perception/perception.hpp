#pragma once
// semsafe::perception — reference RGB-D perception client.
//
//   frames (rendered or recorded) ─► per-camera point cloud ─► world (cell) frame ─► fusion
//   ─► robot self-point removal (link capsules at the measured joint state, held objects)
//   ─► voxel grid ─► RANSAC table plane ─► Euclidean clustering ─► conservative polytope per
//   cluster (k-DOP of the hull, inflated) ─► features ─► softmax classifier ─► attributes
//   ─► tracker (stable ids, persistence) ─► semsafe.scene/1 (semantics::Scene)
//
// Conventions: metres, radians, world = the cell frame (table plane z = cell.table_height).
// Camera frames are ROS optical frames: +z forward, +x right, +y down. Depth is metric along +z
// ("z-depth", as RGB-D drivers publish it); 0 or NaN = no measurement.
// Set-up code allocates and throws semsafe::Error; Perceiver::process allocates nothing in its
// point stages (Perceiver::segment) and, per detection, only inside the core's hull construction
// (ConvexPolytope::from_half_spaces); the Tracker and the Scene allocate — they run at the ~5 Hz
// semantic rate, not in the control loop. Measured counts: perception/README.md, "Allocation".
#include <Eigen/Core>
#include <Eigen/Geometry>

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <random>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "semsafe/geometry.hpp"
#include "semsafe/model.hpp"
#include "semsafe/scene.hpp"

namespace semsafe::perception {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using Iso3 = Eigen::Isometry3d;

// ------------------------------------------------------------------------------------------
// Images and calibration
// ------------------------------------------------------------------------------------------

struct RgbImage {
  int width = 0, height = 0;
  std::vector<std::uint8_t> rgb;  // row-major, 3 bytes per pixel
};
struct DepthImage {
  int width = 0, height = 0;
  std::vector<float> z;  // metres; 0 or NaN = invalid
};
// Ground-truth instance ids per pixel (synthetic frames only): kBackground, kTable, object index
// (0-based, into SynthWorld::objects) or kRobotBase + body index.
struct InstanceImage {
  int width = 0, height = 0;
  std::vector<std::int32_t> id;
  static constexpr std::int32_t kBackground = -1;
  static constexpr std::int32_t kTable = -2;
  static constexpr std::int32_t kRobotBase = 100000;
};

// camera_info-like calibration ("semsafe.camera/1", see perception/README.md).
struct CameraInfo {
  std::string name;
  int width = 0, height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  std::array<double, 5> D{};        // plumb_bob k1 k2 t1 t2 k3
  double depth_scale = 0.001;       // metres per unit of the 16-bit depth PNG
  double min_depth = 0.1, max_depth = 3.0;  // valid range [m]
  // The frame the extrinsics are given in: "world", or "<arm>/<frame>" for a camera on a robot
  // (e.g. "ur5e/flange"); then the camera pose follows the arm's forward kinematics.
  std::string parent = "world";
  Iso3 parent_T_camera = Iso3::Identity();
};
CameraInfo parse_camera_info(const std::string& json_text, const std::string& origin = "<string>");
CameraInfo load_camera_info(const std::string& path);
std::string to_json(const CameraInfo& c);
// A pinhole camera looking from `eye` at `target` (world up = +z), ideal lens.
CameraInfo look_at_camera(const std::string& name, int width, int height, double fx, const Vec3& eye, const Vec3& target);

// PNG I/O (libpng). Throw semsafe::Error (kIo / kParse) with the file name.
void write_png_rgb(const std::string& path, const RgbImage& img);
// Depth as 16-bit grey, value = round(z / depth_scale), 0 = invalid.
void write_png_depth(const std::string& path, const DepthImage& img, double depth_scale);
RgbImage read_png_rgb(const std::string& path);
DepthImage read_png_depth(const std::string& path, double depth_scale);

// ------------------------------------------------------------------------------------------
// Point clouds (PLY, PCD): one cloud per camera, in that camera's ROS optical frame (metres), as RGB-D
// drivers record them; the calibration's extrinsics place it in the cell. The pipeline consumes
// it after projection into the camera's image (cloud_to_images), so PLY and PNG frames run the
// same code.
// ------------------------------------------------------------------------------------------
struct PointCloud {
  std::vector<std::array<float, 3>> xyz;          // NaN = no measurement (organised clouds)
  std::vector<std::array<std::uint8_t, 3>> rgb;   // empty, or one colour per point
};
enum class PlyFormat { kAscii, kBinaryLittleEndian };
// Reads ascii or binary_little_endian PLY: element "vertex" with float or double x, y, z and
// optional uchar red, green, blue (other properties and elements are skipped; lists only after
// the vertices). Throws semsafe::Error (kParse / kIo / kCapacity) naming the file and the problem:
// no magic, no format / end_header, missing x/y/z, big-endian, truncated data, data beyond the
// declared count.
PointCloud parse_ply(std::string_view bytes, const std::string& origin = "<string>");
PointCloud read_ply(const std::string& path);
void write_ply(const std::string& path, const PointCloud& cloud, PlyFormat format, bool as_double = false);
// PCD v0.7 (the Point Cloud Library's format): DATA ascii or binary (binary_compressed is
// rejected), fields x y z as single floats or doubles (TYPE F), optional packed rgb / rgba
// (4 bytes, F or U: 0x00RRGGBB), other fields skipped; WIDTH × HEIGHT must equal POINTS and
// VIEWPOINT must be the identity (the points are in the camera frame). Errors as for PLY.
PointCloud parse_pcd(std::string_view bytes, const std::string& origin = "<string>");
PointCloud read_pcd(const std::string& path);
void write_pcd(const std::string& path, const PointCloud& cloud, bool binary);
// read_ply or read_pcd by the file's extension.
PointCloud read_point_cloud(const std::string& path);
// The camera-frame cloud of a depth image (valid pixels only), with colours when given.
PointCloud depth_to_cloud(const CameraInfo& cam, const DepthImage& depth, const RgbImage* colour);
struct ProjectionStats {
  int points = 0, projected = 0, occluded = 0, invalid = 0, behind = 0, outside = 0;
};
// Projects a camera-frame cloud into the camera (intrinsics + plumb_bob distortion; a z-buffer
// keeps the nearest point per pixel): z-depth image and colour image (the cloud's colours, else
// `fallback_colour`, else grey). Throws (kInvalidArgument) when no point lands in the image —
// an empty or all-NaN cloud is a failed frame, as an all-invalid depth image is.
ProjectionStats cloud_to_images(const PointCloud& cloud, const CameraInfo& cam, DepthImage& depth, RgbImage& colour,
                                const RgbImage* fallback_colour = nullptr);

// ------------------------------------------------------------------------------------------
// Object classes of the synthetic world and the classifier, and their scene attributes
// ------------------------------------------------------------------------------------------
enum class ObjectClass : int { kLaptop, kPhone, kGlass, kCandle, kKnife, kCup, kContainer, kBall, kBlock, kHand };
inline constexpr int kNumClasses = 10;
const char* class_name(ObjectClass c) noexcept;
std::optional<ObjectClass> class_from_name(std::string_view name) noexcept;
// laptop, phone → electronic; glass → fragile, container; candle → hot, flammable; knife → sharp;
// cup → liquid, container; container → container; hand → human; ball, block → none.
semantics::AttributeSet class_attributes(ObjectClass c) noexcept;
// The class a scene object's label/id names by keyword ("wine glass" → glass, "mug" → cup, …).
std::optional<ObjectClass> class_from_label(std::string_view label) noexcept;
// Hazard attributes (electronic, fragile, liquid, hot, sharp, human): what recall is measured on.
semantics::AttributeSet hazard_mask() noexcept;

// ------------------------------------------------------------------------------------------
// Synthetic world, exact CPU ray-caster and stereo noise model
// ------------------------------------------------------------------------------------------
struct SynthObject {
  std::string id;
  ObjectClass cls = ObjectClass::kBlock;
  Vec3 colour = Vec3(0.5, 0.5, 0.5);      // linear RGB in [0,1] of the sides
  Vec3 top_colour = Vec3(0.5, 0.5, 0.5);  // of upward faces (a lit candle's top glows)
  geometry::ConvexPolytope shape;         // world frame
  int held_by = -1;                       // arm index, or −1 for a free object
};

struct SynthWorld {
  std::vector<SynthObject> objects;
  semantics::Scene scene;        // ground truth (free objects at their poses, grasps)
  double table_height = 0.0;
  Vec3 table_min = Vec3(-0.4, -0.8, 0), table_max = Vec3(1.6, 0.8, 0);  // table top extent (x, y)
  double floor_drop = 0.75;      // floor this far below the table
  std::vector<Eigen::VectorXd> q;            // joint state per arm
  std::vector<geometry::Capsule> robot;      // robot collision capsules in the world at q
};

// Robot capsules (link collision shapes, tools included) of every arm at joint states q.
std::vector<geometry::Capsule> robot_capsules(const Cell& cell, std::span<const Eigen::VectorXd> q);
// World pose of a camera (resolves "<arm>/<frame>" parents by forward kinematics at q).
Iso3 camera_pose(const Cell& cell, const CameraInfo& cam, std::span<const Eigen::VectorXd> q);

// From a scene: every object becomes a rendered polytope; its class from its label (unknown
// labels → block), colours from the class palette (seeded by `seed`). Held objects are placed
// at the holder's TCP at q.
SynthWorld world_from_scene(const Cell& cell, const semantics::Scene& scene, std::span<const Eigen::VectorXd> q,
                            std::uint64_t seed);
// Random clutter: `count` objects of random classes, sizes, yaws and colours, placed without
// overlap (≥ 4 cm apart) in the table region seen by the default cameras. Deterministic in seed.
SynthWorld random_clutter_world(const Cell& cell, std::span<const Eigen::VectorXd> q, int count, std::uint64_t seed);

struct RenderOutput {
  RgbImage colour;
  DepthImage depth;  // exact z-depth
  InstanceImage instances;
};
// Exact ray casting (every primitive intersected analytically), Lambertian shading with one
// directional light. Deterministic.
RenderOutput render(const SynthWorld& world, const CameraInfo& cam, const Iso3& world_T_camera);

// Peer renderer (optional, built with Debian's MuJoCo 2.2 + EGL): the same world as a generated
// MuJoCo model (objects as meshes — MuJoCo's convex hull of their vertices —, link capsules, the
// table slab, the floor), rendered offscreen in a surfaceless Mesa EGL context; the depth buffer
// converted to z-depth (min/max_depth applied as by render()). Needs fx == fy and a centred
// principal point (MuJoCo cameras). Throws semsafe::Error: kIo with the EGL/MuJoCo reason when no
// context can be made ("render_depth_mujoco: EGL: ..."), kInvalidArgument when not built.
bool mujoco_renderer_built() noexcept;
DepthImage render_depth_mujoco(const SynthWorld& world, const CameraInfo& cam, const Iso3& world_T_camera);

// Short-range stereo depth noise: z += N(0, (sigma_per_m2·z²)²) (per pixel, plus a per-pixel
// sub-pixel disparity quantisation is not modelled); pixels whose 4-neighbourhood spans a depth
// step > edge_step are dropped with probability edge_dropout, others with random_dropout; colour
// gets ±colour_noise uniform noise. Seeded (splitmix64 + Box–Muller: identical on every platform).
struct NoiseParams {
  double sigma_per_m2 = 0.0015;   // σ(z) = 0.0015·z² m (1.5 mm at 1 m, 3.4 mm at 1.5 m)
  double edge_step = 0.02;        // m
  double edge_dropout = 0.7;
  double random_dropout = 0.01;
  int colour_noise = 6;           // ± grey levels
};
void add_noise(RenderOutput& frame, const NoiseParams& p, std::uint64_t seed);

// The default rig: overhead camera at 45° elevation looking at the table centre from −y, and the
// wrist camera on the UR5e flange (looking along the tool axis, offset 8 cm). 640×480, fx = 525.
std::vector<CameraInfo> default_cameras();
// Joint states that point the UR5e wrist camera down over the table and park the UR10e.
std::vector<Eigen::VectorXd> default_joint_states();

// ------------------------------------------------------------------------------------------
// Classifier (softmax regression over cluster features; weights from perception/model/*.json)
// ------------------------------------------------------------------------------------------
inline constexpr int kNumFeatures = 14;
const char* feature_name(int i) noexcept;

struct Classifier {
  std::vector<std::string> classes;            // class names (kNumClasses, in ObjectClass order)
  std::array<double, kNumFeatures> mean{}, scale{};
  std::vector<double> W;                       // classes × kNumFeatures, row-major
  std::vector<double> b;                       // classes
  // Class probabilities (softmax) into p (size classes). noexcept, no allocation.
  void predict(const std::array<double, kNumFeatures>& f, std::span<double> p) const noexcept;
};
Classifier parse_classifier(const std::string& json_text, const std::string& origin = "<string>");
Classifier load_classifier(const std::string& path);
// The committed model file (perception/model/classifier.json in the source tree).
std::string default_classifier_path();

// ------------------------------------------------------------------------------------------
// The pipeline
// ------------------------------------------------------------------------------------------
struct PipelineParams {
  double voxel = 0.005;                  // voxel edge [m]
  Vec3 crop_min = Vec3(-0.3, -0.75, -0.05), crop_max = Vec3(1.5, 0.75, 0.6);  // workspace box
  double robot_margin = 0.03;            // capsule inflation for self-point removal [m]
  double held_margin = 0.03;             // inflation of held objects for their removal [m]
  int ransac_iterations = 150;
  double ransac_inlier = 0.004;          // [m]
  double max_table_tilt_rad = 0.2;
  double table_threshold = 0.006;        // a voxel is above the table when its distance exceeds this
  int cluster_reach = 2;                 // voxels: neighbours within ±reach join a cluster (≤ 1 cm gap)
  int min_cluster_voxels = 6;
  // Hysteresis: a cluster is kept only if ≥ min_high_voxels of its voxels rise more than
  // high_threshold above the table (drops noise fragments of flat markings such as the 5 mm
  // target areas; a 8 mm phone still has hundreds).
  double high_threshold = 0.009;
  int min_high_voxels = 8;
  // Conservative inflation of every hull [m]: 3σ of the noise at 1.5 m (1.0 cm) + half a voxel
  // diagonal (0.43 cm, voxel centroids lie inside their voxel) + one lost edge pixel at 1.5 m
  // (0.3 cm) + 0.27 cm for the unseen back of round objects, rounded up.
  double hull_margin = 0.02;
  double bottom_margin = 0.01;           // hull bottom this far below the fitted table plane
  int horizontal_directions = 8;         // k-DOP side faces (about the footprint rectangle's yaw)
  int tilted_directions = 4;             // faces at 45° elevation
  double unknown_probability = 0.55;     // top class below this → "unknown" (keep_out)
  double attribute_probability = 0.2;    // attributes of every class at least this likely are kept
  int max_voxels = 1 << 18;              // capacity of the voxel grid per frame
  int max_clusters = 32;
};

// One camera's input for one frame.
struct CameraView {
  const CameraInfo* info = nullptr;
  const RgbImage* colour = nullptr;
  const DepthImage* depth = nullptr;
};

struct Detection {
  geometry::ConvexPolytope hull;          // inflated, world frame
  Vec3 centroid = Vec3::Zero();           // of the cluster's voxels
  int voxels = 0;
  std::array<double, kNumFeatures> features{};
  std::array<double, kNumClasses> probabilities{};
  int cls = -1;                           // argmax class, −1 = unknown
  semantics::AttributeSet attributes;
  // For evaluation: (camera index, pixel index) of one source pixel per voxel of the cluster.
  std::vector<std::pair<int, int>> pixels;
};

struct FrameStats {
  int points = 0, voxels = 0, robot_voxels = 0, table_voxels = 0, object_voxels = 0, clusters = 0;
  Vec3 table_normal = Vec3::UnitZ();
  double table_offset = 0;
  double t_points_ms = 0, t_segment_ms = 0, t_hulls_ms = 0, t_total_ms = 0;
};

class Perceiver {
 public:
  // `task` (optional) supplies the held objects (their shapes and grasps are removed from the
  // point cloud at the measured joint state and passed through to the output scene).
  Perceiver(const Cell& cell, std::vector<CameraInfo> cameras, Classifier classifier,
            PipelineParams params = {}, const semantics::Scene* task = nullptr);
  ~Perceiver();
  Perceiver(const Perceiver&) = delete;
  Perceiver& operator=(const Perceiver&) = delete;

  // Runs the pipeline on one frame. views: one per camera, in the constructor's order. q: per arm.
  // Throws semsafe::Error on bad input (size mismatches, wrong number of views, non-finite joint
  // values, no valid depth at all, no table found).
  const std::vector<Detection>& process(std::span<const CameraView> views, std::span<const Eigen::VectorXd> q);
  // Stages 1–4 of process() alone (points → fusion → self-point removal → table → clusters):
  // returns the number of kept clusters and fills stats() up to t_segment_ms. Same errors as
  // process(). Allocates nothing (every buffer is sized at construction).
  int segment(std::span<const CameraView> views, std::span<const Eigen::VectorXd> q);
  const FrameStats& stats() const noexcept;
  const std::vector<CameraInfo>& cameras() const noexcept;
  const PipelineParams& params() const noexcept;
  const Classifier& classifier() const noexcept;
  // Held objects of the task scene in the world at q (for rendering / evaluation).
  const semantics::Scene* task() const noexcept;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// ------------------------------------------------------------------------------------------
// Tracking and the output scene
// ------------------------------------------------------------------------------------------
struct TrackerParams {
  double gate = 0.08;            // m: a detection joins the nearest track whose centroid is closer
  double persist_s = 3.0;        // an unmatched track (occluded or out of view) is kept this long
  double label_smoothing = 0.5;  // class probabilities: p ← (1−a)·p + a·p_new
};

struct Track {
  int number = 0;
  std::string id;                // "<class>_<number>" fixed at creation ("unknown_<n>")
  Detection last;
  std::array<double, kNumClasses> probabilities{};
  int cls = -1;
  semantics::AttributeSet attributes;
  double first_seen_s = 0, last_seen_s = 0;
  int hits = 0;
};

class Tracker {
 public:
  explicit Tracker(TrackerParams p = {}, PipelineParams pp = {});
  // Associates detections at time t (seconds, monotonic) with tracks; returns the live tracks.
  const std::vector<Track>& update(const std::vector<Detection>& detections, double t);
  // Advances time without a usable frame (a failed frame): tracks age and expire.
  const std::vector<Track>& age(double t);
  const std::vector<Track>& tracks() const noexcept { return tracks_; }

 private:
  void refresh(Track& tr) const;
  TrackerParams p_;
  PipelineParams pp_;
  std::vector<Track> tracks_;
  int next_ = 1;
};

// The scene: one object per track (label = class name or "unknown", attributes, pose at the hull
// centroid, polytope vertices in the object frame) plus the task's held objects and grasps.
// Validated with semantics::validate_scene. Allocates.
semantics::Scene make_scene(const std::vector<Track>& tracks, const Cell& cell, const semantics::Scene* task,
                            const std::string& name = "perceived");
// keep_out rules (semsafe.rules/1) of every arm's tool around every "unknown" object (margin
// 0.10 m): the conservative default for objects the classifier cannot name.
std::string unknown_rules_json(const semantics::Scene& scene, double margin = 0.10);

// ------------------------------------------------------------------------------------------
// Evaluation against ground truth
// ------------------------------------------------------------------------------------------
struct EvalResult {
  int gt_objects = 0, gt_hazardous = 0;
  int detected = 0;                 // GT objects with a matched detection
  int hazard_recalled = 0;          // hazardous GT objects matched with ⊇ their hazard attributes (or unknown)
  int contained = 0;                // GT objects whose every vertex lies inside the matched hull
  int label_correct = 0;
  double iou_sum = 0;               // over detected objects
  int detections = 0, false_detections = 0;   // detections not matched to any GT object
  int robot_voxels_in_clusters = 0; // voxels from robot pixels inside any detection
  double worst_containment_m = -1e300;  // max over GT vertices of the hull violation (m): ≤ 0 = contained
};
// Matches detections to GT objects by the instance majority of their source pixels (≥ 50 %).
EvalResult evaluate(const SynthWorld& world, const std::vector<Detection>& detections,
                    std::span<const InstanceImage* const> instances);
// The GT object (index into SynthWorld::objects) a detection mostly comes from (≥ 50 % of its
// voxels), or −1.
int gt_index(const Detection& d, std::span<const InstanceImage* const> instances, int num_objects);

// A rendered (and optionally noised) multi-camera frame of a synthetic world.
struct SyntheticFrame {
  std::vector<CameraInfo> cameras;
  std::vector<RenderOutput> renders;
  std::vector<CameraView> views() const;                 // point into this object
  std::vector<const InstanceImage*> instances() const;
};
SyntheticFrame render_frame(const Cell& cell, const SynthWorld& world, const std::vector<CameraInfo>& cameras,
                            const NoiseParams* noise, std::uint64_t seed);

// Volume IoU of two polytopes by a deterministic 40³ grid over their joint bounding box.
double polytope_iou(const geometry::ConvexPolytope& a, const geometry::ConvexPolytope& b);

}  // namespace semsafe::perception
