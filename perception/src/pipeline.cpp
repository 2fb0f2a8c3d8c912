// The perception pipeline: depth → points → world → fusion → self-point removal → voxels →
// RANSAC table → clustering → conservative k-DOP hulls → features → classifier.
#include <algorithm>
#include <chrono>
#include <ctime>
#include <cmath>
#include <limits>

#include <Eigen/Eigenvalues>

#include "semsafe/dynamics.hpp"
#include "semsafe/error.hpp"
#include "semsafe/perception/perception.hpp"

namespace semsafe::perception {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Stage times are CPU time of the calling thread (stable on a loaded machine, where wall time
// also counts the time other processes held the core).
struct CpuTime {
  double ms;
};
CpuTime cpu_now() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return {ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6};
}
double ms_since(CpuTime t0) { return cpu_now().ms - t0.ms; }

inline std::uint64_t hash64(std::uint64_t k) {
  k ^= k >> 33;
  k *= 0xff51afd7ed558ccdull;
  k ^= k >> 33;
  k *= 0xc4ceb9fe1a85ec53ull;
  return k ^ (k >> 33);
}

constexpr std::int64_t kKeyOffset = 1 << 20;
inline std::uint64_t voxel_key(std::int64_t x, std::int64_t y, std::int64_t z) {
  return (static_cast<std::uint64_t>(x + kKeyOffset) << 42) | (static_cast<std::uint64_t>(y + kKeyOffset) << 21) |
         static_cast<std::uint64_t>(z + kKeyOffset);
}

double segment_dist2(const Vec3& p, const Vec3& a, const Vec3& b) {
  const Vec3 ab = b - a;
  const double L = ab.squaredNorm();
  double s = L > 0 ? (p - a).dot(ab) / L : 0.0;
  s = std::clamp(s, 0.0, 1.0);
  return (p - (a + s * ab)).squaredNorm();
}

}  // namespace

const char* feature_name(int i) noexcept {
  static const char* names[kNumFeatures] = {"height", "major", "minor", "aspect", "mean_r", "mean_g", "mean_b",
                                            "brightness_std", "top_r", "top_g", "top_b", "chroma", "top_minus_mean", "squareness"};
  return i >= 0 && i < kNumFeatures ? names[i] : "?";
}

struct Perceiver::Impl {
  Cell cell;
  std::vector<CameraInfo> cams;
  Classifier clf;
  PipelineParams p;
  std::optional<semantics::Scene> task;
  FrameStats stats;

  // Per camera: unit-z ray table (undistorted normalised coordinates) and its pose source.
  struct CamWork {
    std::vector<float> rx, ry;
    int arm = -1, frame = -1;
  };
  std::vector<CamWork> cw;
  // Robots: FK data and capsules in link coordinates.
  std::vector<std::unique_ptr<Data>> data;
  struct LinkCapsule {
    int arm, link;  // link −1 = base
    Vec3 a, b;
    double r;
  };
  std::vector<LinkCapsule> caps;
  std::vector<geometry::Capsule> world_caps;
  std::vector<Vec3> cap_lo, cap_hi;  // inflated AABBs
  std::vector<int> tcp_frame;
  struct Held {
    int arm;
    geometry::ConvexPolytope shape;  // tcp frame
  };
  std::vector<Held> held;
  std::vector<geometry::ConvexPolytope> held_world;

  // Voxel grid (open addressing, generation-stamped so that clearing is O(1)).
  int hash_bits = 0;
  std::vector<std::uint64_t> hkey;
  std::vector<std::uint32_t> hgen;
  std::vector<std::int32_t> hidx;
  std::uint32_t gen = 0;
  struct Voxel {
    std::uint64_t key;
    float sx, sy, sz;
    float r, g, b;
    std::int32_t n;
    std::int32_t cam, pix;
    Vec3 c;
    std::uint8_t kind;  // 0 free, 1 robot, 2 table, 3 object, 4 below
    std::int32_t cluster;
  };
  std::vector<Voxel> vox;
  int nvox = 0;
  std::vector<std::int32_t> queue, members;
  struct ClusterInfo {
    int begin, size;
  };
  std::vector<ClusterInfo> clusters;
  std::vector<int> order;
  std::vector<Vec3> pts;
  std::vector<geometry::HalfSpace> hs;
  std::vector<Detection> out;
  // Pixel-list buffers of the detection slots: kept across frames (also when fewer detections
  // leave slots unused), each reserved for kPixelReserve entries, so they grow only for a
  // cluster larger than any earlier one in that slot.
  std::vector<std::vector<std::pair<int, int>>> pixel_pool;
  static constexpr std::size_t kPixelReserve = 8192;
  std::uint64_t rng = 0x5eed;

  std::int32_t find_or_insert(std::uint64_t key) {
    const std::uint64_t mask = (1ull << hash_bits) - 1;
    std::uint64_t h = hash64(key) & mask;
    for (;;) {
      if (hgen[h] != gen) {
        if (nvox >= p.max_voxels) return -1;
        hgen[h] = gen;
        hkey[h] = key;
        hidx[h] = nvox;
        Voxel& v = vox[static_cast<std::size_t>(nvox)];
        v.key = key;
        v.sx = v.sy = v.sz = v.r = v.g = v.b = 0;
        v.n = 0;
        v.kind = 0;
        v.cluster = -1;
        return nvox++;
      }
      if (hkey[h] == key) return hidx[h];
      h = (h + 1) & mask;
    }
  }
  std::int32_t find(std::uint64_t key) const {
    const std::uint64_t mask = (1ull << hash_bits) - 1;
    std::uint64_t h = hash64(key) & mask;
    for (;;) {
      if (hgen[h] != gen) return -1;
      if (hkey[h] == key) return hidx[h];
      h = (h + 1) & mask;
    }
  }
  double urand() {
    std::uint64_t z = (rng += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return static_cast<double>((z ^ (z >> 31)) >> 11) * (1.0 / 9007199254740992.0);
  }
};

Perceiver::Perceiver(const Cell& cell, std::vector<CameraInfo> cameras, Classifier classifier, PipelineParams params,
                     const semantics::Scene* task)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.cell = cell;
  m.cams = std::move(cameras);
  m.clf = std::move(classifier);
  m.p = params;
  if (m.cams.empty()) throw Error(ErrorCode::kInvalidArgument, "Perceiver: no cameras (missing calibration)");
  if (m.clf.b.size() != static_cast<std::size_t>(kNumClasses)) throw Error(ErrorCode::kInvalidArgument, "Perceiver: classifier not loaded");
  if (!(m.p.voxel > 0.0005) || m.p.max_voxels < 1024 || m.p.cluster_reach < 1 || m.p.cluster_reach > 4)
    throw Error(ErrorCode::kInvalidArgument, "Perceiver: voxel must be > 0.5 mm, max_voxels ≥ 1024, cluster_reach in [1, 4]");
  if (task) m.task = *task;
  for (std::size_t r = 0; r < cell.robots.size(); ++r) {
    const Model& mod = cell.robots[r].model;
    m.data.push_back(std::make_unique<Data>(mod));
    for (const CollisionShape& cs : mod.base_collision()) m.caps.push_back({static_cast<int>(r), -1, cs.a, cs.b, cs.radius});
    for (int j = 0; j < mod.dof(); ++j)
      for (const CollisionShape& cs : mod.link(j).collision) m.caps.push_back({static_cast<int>(r), j, cs.a, cs.b, cs.radius});
    const int f = mod.frame_id("tcp");
    m.tcp_frame.push_back(f >= 0 ? f : static_cast<int>(mod.frames().size()) - 1);
  }
  m.world_caps.resize(m.caps.size());
  m.cap_lo.resize(m.caps.size());
  m.cap_hi.resize(m.caps.size());
  if (m.task)
    for (const semantics::Grasp& g : m.task->grasps) {
      const semantics::SceneObject& o = m.task->objects[static_cast<std::size_t>(g.object)];
      m.held.push_back({g.arm, o.shape.transformed(g.tcp_T_object.linear(), g.tcp_T_object.translation())});
    }
  m.held_world.resize(m.held.size());
  for (const CameraInfo& c : m.cams) {
    Impl::CamWork w;
    if (c.width <= 0 || c.height <= 0 || !(c.fx > 0) || !(c.fy > 0))
      throw Error(ErrorCode::kInvalidArgument, "Perceiver: camera " + c.name + ": invalid intrinsics");
    if (c.parent != "world" && !c.parent.empty()) {
      const auto slash = c.parent.find('/');
      if (slash == std::string::npos) throw Error(ErrorCode::kInvalidArgument, "camera " + c.name + ": parent must be \"world\" or \"<arm>/<frame>\"");
      w.arm = cell.robot_index(c.parent.substr(0, slash));
      if (w.arm < 0) throw Error(ErrorCode::kInvalidArgument, "camera " + c.name + ": unknown arm in parent \"" + c.parent + "\"");
      w.frame = cell.robots[static_cast<std::size_t>(w.arm)].model.require_frame(c.parent.substr(slash + 1));
    }
    // Undistortion table: invert the plumb_bob model by fixed-point iteration per pixel.
    const std::size_t N = static_cast<std::size_t>(c.width) * c.height;
    w.rx.resize(N);
    w.ry.resize(N);
    const auto& D = c.D;
    for (int v = 0; v < c.height; ++v)
      for (int u = 0; u < c.width; ++u) {
        const double xd = (u - c.cx) / c.fx, yd = (v - c.cy) / c.fy;
        double x = xd, y = yd;
        for (int it = 0; it < 20; ++it) {
          const double r2 = x * x + y * y, rad = 1 + D[0] * r2 + D[1] * r2 * r2 + D[4] * r2 * r2 * r2;
          const double dx = 2 * D[2] * x * y + D[3] * (r2 + 2 * x * x), dy = D[2] * (r2 + 2 * y * y) + 2 * D[3] * x * y;
          x = (xd - dx) / rad;
          y = (yd - dy) / rad;
        }
        const std::size_t i = static_cast<std::size_t>(v) * c.width + u;
        w.rx[i] = static_cast<float>(x);
        w.ry[i] = static_cast<float>(y);
      }
    m.cw.push_back(std::move(w));
  }
  m.hash_bits = 1;
  while ((1 << m.hash_bits) < 2 * m.p.max_voxels) ++m.hash_bits;
  const std::size_t H = std::size_t{1} << m.hash_bits;
  m.hkey.assign(H, 0);
  m.hgen.assign(H, 0);
  m.hidx.assign(H, 0);
  m.vox.resize(static_cast<std::size_t>(m.p.max_voxels));
  m.queue.reserve(static_cast<std::size_t>(m.p.max_voxels));
  m.members.reserve(static_cast<std::size_t>(m.p.max_voxels));
  // every cluster has ≥ 1 voxel: max_voxels bounds both (so no frame can make them grow)
  m.clusters.reserve(static_cast<std::size_t>(m.p.max_voxels));
  m.order.reserve(static_cast<std::size_t>(m.p.max_voxels));
  m.pts.reserve(static_cast<std::size_t>(m.p.max_voxels));
  m.hs.reserve(64);
  m.out.reserve(static_cast<std::size_t>(m.p.max_clusters));
  m.pixel_pool.resize(static_cast<std::size_t>(m.p.max_clusters));
  for (auto& px : m.pixel_pool) px.reserve(Impl::kPixelReserve);
}

Perceiver::~Perceiver() = default;
const FrameStats& Perceiver::stats() const noexcept { return impl_->stats; }
const std::vector<CameraInfo>& Perceiver::cameras() const noexcept { return impl_->cams; }
const PipelineParams& Perceiver::params() const noexcept { return impl_->p; }
const Classifier& Perceiver::classifier() const noexcept { return impl_->clf; }
const semantics::Scene* Perceiver::task() const noexcept { return impl_->task ? &*impl_->task : nullptr; }

int Perceiver::segment(std::span<const CameraView> views, std::span<const Eigen::VectorXd> q) {
  Impl& m = *impl_;
  const PipelineParams& P = m.p;
  const auto t0 = cpu_now();
  m.stats = FrameStats{};
  m.order.clear();
  // ---- input checks (before touching any state: a bad frame changes nothing) ----
  if (views.size() != m.cams.size())
    throw Error(ErrorCode::kSizeMismatch, "process: " + std::to_string(views.size()) + " camera views for " + std::to_string(m.cams.size()) + " cameras");
  if (q.size() != m.cell.robots.size())
    throw Error(ErrorCode::kSizeMismatch, "process: " + std::to_string(q.size()) + " joint states for " + std::to_string(m.cell.robots.size()) + " arms");
  for (std::size_t r = 0; r < q.size(); ++r) {
    if (q[r].size() != m.cell.robots[r].model.dof())
      throw Error(ErrorCode::kSizeMismatch, "process: joint state of " + m.cell.robots[r].name + " has " + std::to_string(q[r].size()) + " values");
    if (!q[r].allFinite()) throw Error(ErrorCode::kNotFinite, "process: joint state of " + m.cell.robots[r].name + " is not finite");
  }
  for (std::size_t c = 0; c < views.size(); ++c) {
    const CameraInfo& ci = m.cams[c];
    const CameraView& v = views[c];
    if (!v.depth || !v.colour) throw Error(ErrorCode::kInvalidArgument, "process: camera " + ci.name + ": missing colour or depth image");
    if (v.depth->width != ci.width || v.depth->height != ci.height || v.depth->z.size() != static_cast<std::size_t>(ci.width) * ci.height)
      throw Error(ErrorCode::kSizeMismatch, "process: camera " + ci.name + ": depth image is " + std::to_string(v.depth->width) + "×" +
                                                std::to_string(v.depth->height) + ", calibration says " + std::to_string(ci.width) + "×" + std::to_string(ci.height));
    if (v.colour->width != ci.width || v.colour->height != ci.height || v.colour->rgb.size() != static_cast<std::size_t>(ci.width) * ci.height * 3)
      throw Error(ErrorCode::kSizeMismatch, "process: camera " + ci.name + ": colour image size differs from the depth image / calibration");
  }
  // ---- kinematics: capsules, held objects, camera poses ----
  for (std::size_t r = 0; r < q.size(); ++r) forward_kinematics(m.cell.robots[r].model, *m.data[r], q[r]);
  for (std::size_t k = 0; k < m.caps.size(); ++k) {
    const Impl::LinkCapsule& c = m.caps[k];
    const Data& d = *m.data[static_cast<std::size_t>(c.arm)];
    if (c.link < 0) {
      const Iso3& B = m.cell.robots[static_cast<std::size_t>(c.arm)].model.base();
      m.world_caps[k] = {B * c.a, B * c.b, c.r};
    } else {
      const auto l = static_cast<std::size_t>(c.link);
      m.world_caps[k] = {d.p[l] + d.R[l] * c.a, d.p[l] + d.R[l] * c.b, c.r};
    }
    const double R = c.r + P.robot_margin;
    m.cap_lo[k] = m.world_caps[k].a.cwiseMin(m.world_caps[k].b) - Vec3::Constant(R);
    m.cap_hi[k] = m.world_caps[k].a.cwiseMax(m.world_caps[k].b) + Vec3::Constant(R);
  }
  for (std::size_t h = 0; h < m.held.size(); ++h) {
    const Data& d = *m.data[static_cast<std::size_t>(m.held[h].arm)];
    const Iso3& T = d.frame[static_cast<std::size_t>(m.tcp_frame[static_cast<std::size_t>(m.held[h].arm)])];
    m.held_world[h] = m.held[h].shape.transformed(T.linear(), T.translation());
  }
  // ---- points → world → voxels (fusion: one grid for all cameras) ----
  ++m.gen;
  if (m.gen == 0) {
    std::fill(m.hgen.begin(), m.hgen.end(), 0u);
    m.gen = 1;
  }
  m.nvox = 0;
  const double inv = 1.0 / P.voxel;
  int points = 0;
  for (std::size_t c = 0; c < views.size(); ++c) {
    const CameraInfo& ci = m.cams[c];
    const Impl::CamWork& w = m.cw[c];
    Iso3 T = ci.parent_T_camera;
    if (w.arm >= 0) T = m.data[static_cast<std::size_t>(w.arm)]->frame[static_cast<std::size_t>(w.frame)] * ci.parent_T_camera;
    const Mat3 R = T.linear();
    const Vec3 t = T.translation();
    const float* z = views[c].depth->z.data();
    const std::uint8_t* rgb = views[c].colour->rgb.data();
    const std::size_t N = views[c].depth->z.size();
    const float zmin = static_cast<float>(ci.min_depth), zmax = static_cast<float>(ci.max_depth);
    std::uint64_t last_key = ~0ull;
    std::int32_t last_vi = -1;
    for (std::size_t i = 0; i < N; ++i) {
      const float zi = z[i];
      if (!(zi >= zmin && zi <= zmax)) continue;  // also rejects NaN and 0
      const Vec3 pc(w.rx[i] * zi, w.ry[i] * zi, zi);
      const Vec3 pw = R * pc + t;
      if ((pw.array() < P.crop_min.array()).any() || (pw.array() > P.crop_max.array()).any()) continue;
      ++points;
      const std::uint64_t key = voxel_key(static_cast<std::int64_t>(std::floor(pw.x() * inv)), static_cast<std::int64_t>(std::floor(pw.y() * inv)),
                                          static_cast<std::int64_t>(std::floor(pw.z() * inv)));
      // Neighbouring pixels mostly fall into the same voxel: skip the hash lookup then.
      if (key != last_key || last_vi < 0) {
        last_vi = m.find_or_insert(key);
        last_key = key;
      }
      const std::int32_t vi = last_vi;
      if (vi < 0) continue;  // grid full: reported below
      Impl::Voxel& v = m.vox[static_cast<std::size_t>(vi)];
      if (v.n == 0) {
        v.cam = static_cast<std::int32_t>(c);
        v.pix = static_cast<std::int32_t>(i);
      }
      v.sx += static_cast<float>(pw.x());
      v.sy += static_cast<float>(pw.y());
      v.sz += static_cast<float>(pw.z());
      v.r += rgb[3 * i];
      v.g += rgb[3 * i + 1];
      v.b += rgb[3 * i + 2];
      ++v.n;
    }
  }
  m.stats.points = points;
  m.stats.voxels = m.nvox;
  if (points == 0) throw Error(ErrorCode::kInvalidArgument, "process: no valid depth in the workspace (empty, all-NaN or out-of-range depth images)");
  if (m.nvox >= P.max_voxels) throw Error(ErrorCode::kCapacity, "process: voxel grid capacity " + std::to_string(P.max_voxels) + " exceeded");
  // ---- self-point removal ----
  for (int i = 0; i < m.nvox; ++i) {
    Impl::Voxel& v = m.vox[static_cast<std::size_t>(i)];
    v.c = Vec3(v.sx, v.sy, v.sz) / v.n;
    for (std::size_t k = 0; k < m.caps.size() && v.kind == 0; ++k) {
      if ((v.c.array() < m.cap_lo[k].array()).any() || (v.c.array() > m.cap_hi[k].array()).any()) continue;
      const double R = m.world_caps[k].radius + P.robot_margin;
      if (segment_dist2(v.c, m.world_caps[k].a, m.world_caps[k].b) <= R * R) v.kind = 1;
    }
    for (std::size_t h = 0; h < m.held_world.size() && v.kind == 0; ++h)
      if (m.held_world[h].max_face_violation(v.c) <= P.held_margin) v.kind = 1;
    if (v.kind == 1) ++m.stats.robot_voxels;
  }
  m.stats.t_points_ms = ms_since(t0);
  const auto t1 = cpu_now();
  // ---- RANSAC table plane over the free voxels ----
  m.queue.clear();
  for (int i = 0; i < m.nvox; ++i)
    if (m.vox[static_cast<std::size_t>(i)].kind == 0) m.queue.push_back(i);
  if (m.queue.size() < 50) throw Error(ErrorCode::kInvalidArgument, "process: too few points to find the table plane");
  const std::size_t nc = m.queue.size();
  const std::size_t stride = std::max<std::size_t>(1, nc / 3000);
  Vec3 best_n = Vec3::UnitZ();
  double best_d = 0;
  int best_count = -1;
  const double cos_tilt = std::cos(P.max_table_tilt_rad);
  for (int it = 0; it < P.ransac_iterations; ++it) {
    const Vec3& a = m.vox[static_cast<std::size_t>(m.queue[static_cast<std::size_t>(m.urand() * static_cast<double>(nc)) % nc])].c;
    const Vec3& b = m.vox[static_cast<std::size_t>(m.queue[static_cast<std::size_t>(m.urand() * static_cast<double>(nc)) % nc])].c;
    const Vec3& c = m.vox[static_cast<std::size_t>(m.queue[static_cast<std::size_t>(m.urand() * static_cast<double>(nc)) % nc])].c;
    Vec3 n = (b - a).cross(c - a);
    if (n.norm() < 1e-9) continue;
    n.normalize();
    if (n.z() < 0) n = -n;
    if (n.z() < cos_tilt) continue;
    const double d = n.dot(a);
    int count = 0;
    for (std::size_t s = 0; s < nc; s += stride)
      if (std::abs(n.dot(m.vox[static_cast<std::size_t>(m.queue[s])].c) - d) < P.ransac_inlier) ++count;
    // Prefer the lowest plane among near-equal ones? No: the largest support is the table.
    if (count > best_count) {
      best_count = count;
      best_n = n;
      best_d = d;
    }
  }
  if (best_count < 20) throw Error(ErrorCode::kInvalidArgument, "process: no table plane found");
  {  // least-squares refit on the inliers
    Vec3 mean = Vec3::Zero();
    int n = 0;
    for (std::size_t s = 0; s < nc; ++s) {
      const Vec3& x = m.vox[static_cast<std::size_t>(m.queue[s])].c;
      if (std::abs(best_n.dot(x) - best_d) < P.ransac_inlier) {
        mean += x;
        ++n;
      }
    }
    mean /= n;
    Mat3 C = Mat3::Zero();
    for (std::size_t s = 0; s < nc; ++s) {
      const Vec3& x = m.vox[static_cast<std::size_t>(m.queue[s])].c;
      if (std::abs(best_n.dot(x) - best_d) < P.ransac_inlier) C += (x - mean) * (x - mean).transpose();
    }
    Eigen::SelfAdjointEigenSolver<Mat3> es(C, Eigen::ComputeEigenvectors);
    Vec3 nn = es.eigenvectors().col(0);
    if (nn.z() < 0) nn = -nn;
    if (nn.z() >= cos_tilt) {
      best_n = nn;
      best_d = nn.dot(mean);
    }
  }
  m.stats.table_normal = best_n;
  m.stats.table_offset = best_d;
  m.members.clear();
  for (std::size_t s = 0; s < nc; ++s) {
    Impl::Voxel& v = m.vox[static_cast<std::size_t>(m.queue[s])];
    const double h = best_n.dot(v.c) - best_d;
    if (h > P.table_threshold) {
      v.kind = 3;
      m.members.push_back(m.queue[s]);
    } else {
      v.kind = h < -P.table_threshold ? 4 : 2;
      if (v.kind == 2) ++m.stats.table_voxels;
    }
  }
  m.stats.object_voxels = static_cast<int>(m.members.size());
  // ---- Euclidean clustering (connected components over ±reach voxels) ----
  m.clusters.clear();
  m.queue.clear();
  const int R = P.cluster_reach;
  for (std::int32_t seed : m.members) {
    if (m.vox[static_cast<std::size_t>(seed)].cluster >= 0) continue;
    const int cid = static_cast<int>(m.clusters.size());
    const int begin = static_cast<int>(m.queue.size());
    m.vox[static_cast<std::size_t>(seed)].cluster = cid;
    m.queue.push_back(seed);
    for (std::size_t head = static_cast<std::size_t>(begin); head < m.queue.size(); ++head) {
      const std::uint64_t key = m.vox[static_cast<std::size_t>(m.queue[head])].key;
      const std::int64_t kx = static_cast<std::int64_t>(key >> 42) - kKeyOffset, ky = static_cast<std::int64_t>((key >> 21) & 0x1FFFFF) - kKeyOffset,
                         kz = static_cast<std::int64_t>(key & 0x1FFFFF) - kKeyOffset;
      for (int dx = -R; dx <= R; ++dx)
        for (int dy = -R; dy <= R; ++dy)
          for (int dz = -R; dz <= R; ++dz) {
            const std::int32_t j = m.find(voxel_key(kx + dx, ky + dy, kz + dz));
            if (j < 0) continue;
            Impl::Voxel& vj = m.vox[static_cast<std::size_t>(j)];
            if (vj.kind != 3 || vj.cluster >= 0) continue;
            vj.cluster = cid;
            m.queue.push_back(j);
          }
    }
    m.clusters.push_back({begin, static_cast<int>(m.queue.size()) - begin});
  }
  m.order.clear();
  for (std::size_t c = 0; c < m.clusters.size(); ++c) {
    const Impl::ClusterInfo& ci = m.clusters[c];
    if (ci.size < P.min_cluster_voxels) continue;
    int high = 0;
    for (int s = 0; s < ci.size && high < P.min_high_voxels; ++s)
      high += best_n.dot(m.vox[static_cast<std::size_t>(m.queue[static_cast<std::size_t>(ci.begin + s)])].c) - best_d > P.high_threshold;
    if (high >= P.min_high_voxels) m.order.push_back(static_cast<int>(c));
  }
  std::sort(m.order.begin(), m.order.end(), [&](int a, int b) { return m.clusters[static_cast<std::size_t>(a)].size > m.clusters[static_cast<std::size_t>(b)].size; });
  if (static_cast<int>(m.order.size()) > P.max_clusters)
    throw Error(ErrorCode::kCapacity, "process: " + std::to_string(m.order.size()) + " clusters exceed max_clusters " + std::to_string(P.max_clusters));
  m.stats.clusters = static_cast<int>(m.order.size());
  m.stats.t_segment_ms = ms_since(t1);
  return m.stats.clusters;
}

const std::vector<Detection>& Perceiver::process(std::span<const CameraView> views, std::span<const Eigen::VectorXd> q) {
  Impl& m = *impl_;
  const PipelineParams& P = m.p;
  const auto t0 = cpu_now();
  segment(views, q);
  const Vec3 best_n = m.stats.table_normal;
  const double best_d = m.stats.table_offset;
  const auto t2 = cpu_now();
  // ---- per cluster: conservative hull, features, class ----
  // the slots' pixel buffers go back to the pool before the resize and come out again after it
  for (std::size_t k = 0; k < m.out.size(); ++k) std::swap(m.out[k].pixels, m.pixel_pool[k]);
  m.out.resize(m.order.size());
  for (std::size_t k = 0; k < m.out.size(); ++k) std::swap(m.out[k].pixels, m.pixel_pool[k]);
  // Frame of the table: e3 = normal, e1/e2 in the plane.
  const Vec3 e3 = best_n;
  Vec3 ex = Vec3::UnitX() - e3.x() * e3;
  ex.normalize();
  const Vec3 ey = e3.cross(ex);
  for (std::size_t k = 0; k < m.order.size(); ++k) {
    const Impl::ClusterInfo& ci = m.clusters[static_cast<std::size_t>(m.order[k])];
    Detection& det = m.out[k];
    det.pixels.clear();
    m.pts.clear();
    Vec3 mean = Vec3::Zero(), rgb = Vec3::Zero();
    double hmax = 0, bsum = 0, bsum2 = 0;
    for (int s = 0; s < ci.size; ++s) {
      const Impl::Voxel& v = m.vox[static_cast<std::size_t>(m.queue[static_cast<std::size_t>(ci.begin + s)])];
      m.pts.push_back(v.c);
      det.pixels.emplace_back(v.cam, v.pix);
      mean += v.c;
      const Vec3 col = Vec3(v.r, v.g, v.b) / (255.0 * v.n);
      rgb += col;
      const double br = col.mean();
      bsum += br;
      bsum2 += br * br;
      hmax = std::max(hmax, e3.dot(v.c) - best_d);
    }
    const double n = ci.size;
    mean /= n;
    rgb /= n;
    // Yaw of the minimum-area bounding rectangle of the footprint (3° search; PCA is undefined
    // for square footprints).
    double yaw = 0, best_area = std::numeric_limits<double>::infinity();
    for (int k = 0; k < 30; ++k) {
      const double a = kPi / 2 * k / 30;
      const Vec3 d1 = std::cos(a) * ex + std::sin(a) * ey, d2 = e3.cross(d1);
      double lo1 = 1e300, hi1 = -1e300, lo2 = 1e300, hi2 = -1e300;
      for (const Vec3& x : m.pts) {
        const double u = d1.dot(x), v = d2.dot(x);
        lo1 = std::min(lo1, u), hi1 = std::max(hi1, u), lo2 = std::min(lo2, v), hi2 = std::max(hi2, v);
      }
      const double area = (hi1 - lo1) * (hi2 - lo2);
      if (area < best_area - 1e-12) best_area = area, yaw = a;
    }
    const Vec3 e1 = std::cos(yaw) * ex + std::sin(yaw) * ey, e2 = e3.cross(e1);
    // Top colour: voxels in the top quarter of the height.
    Vec3 top = Vec3::Zero();
    int ntop = 0;
    for (int s = 0; s < ci.size; ++s) {
      const Impl::Voxel& v = m.vox[static_cast<std::size_t>(m.queue[static_cast<std::size_t>(ci.begin + s)])];
      if (e3.dot(v.c) - best_d >= 0.75 * hmax) {
        top += Vec3(v.r, v.g, v.b) / (255.0 * v.n);
        ++ntop;
      }
    }
    top /= std::max(ntop, 1);
    // k-DOP: support planes of the cluster's hull in fixed directions about (e1, e2, e3).
    m.hs.clear();
    auto support = [&](const Vec3& d) {
      double s = -std::numeric_limits<double>::infinity();
      for (const Vec3& x : m.pts) s = std::max(s, d.dot(x));
      return s;
    };
    double w0 = 0, w45 = 0, w90 = 0;
    for (int i = 0; i < P.horizontal_directions; ++i) {
      const double a = 2 * kPi * i / P.horizontal_directions;
      const Vec3 d = std::cos(a) * e1 + std::sin(a) * e2;
      m.hs.push_back({d, support(d) + P.hull_margin});
    }
    for (int i = 0; i < P.tilted_directions; ++i) {
      const double a = 2 * kPi * (i + 0.5) / P.tilted_directions;
      const Vec3 d = (std::cos(a) * e1 + std::sin(a) * e2 + e3).normalized();
      m.hs.push_back({d, support(d) + P.hull_margin});
    }
    m.hs.push_back({e3, support(e3) + P.hull_margin});
    m.hs.push_back({-e3, -(best_d - P.bottom_margin)});
    auto width = [&](const Vec3& d) { return support(d) + support(-d); };
    w0 = width(e1);
    w90 = width(e2);
    w45 = width((e1 + e2).normalized());
    try {
      det.hull = geometry::ConvexPolytope::from_half_spaces(m.hs);
    } catch (const Error&) {
      // Degenerate direction set (cannot happen with ≥ 4 horizontal directions); fall back to
      // the inflated box in the same frame, which is conservative too.
      m.hs.resize(0);
      for (const Vec3& d : {e1, Vec3(-e1), e2, Vec3(-e2), e3}) m.hs.push_back({d, support(d) + P.hull_margin});
      m.hs.push_back({-e3, -(best_d - P.bottom_margin)});
      det.hull = geometry::ConvexPolytope::from_half_spaces(m.hs);
    }
    det.centroid = mean;
    det.voxels = ci.size;
    auto& f = det.features;
    const double major = std::max(w0, w90), minor = std::min(w0, w90);
    f[0] = hmax;
    f[1] = major;
    f[2] = minor;
    f[3] = minor / std::max(major, 1e-6);
    f[4] = rgb.x();
    f[5] = rgb.y();
    f[6] = rgb.z();
    f[7] = std::sqrt(std::max(0.0, bsum2 / n - (bsum / n) * (bsum / n)));
    f[8] = top.x();
    f[9] = top.y();
    f[10] = top.z();
    f[11] = rgb.maxCoeff() - rgb.minCoeff();
    f[12] = top.mean() - rgb.mean();
    f[13] = w45 / std::max((w0 + w90) / std::sqrt(2.0), 1e-6);
    m.clf.predict(f, det.probabilities);
    int arg = 0;
    for (int c = 1; c < kNumClasses; ++c)
      if (det.probabilities[static_cast<std::size_t>(c)] > det.probabilities[static_cast<std::size_t>(arg)]) arg = c;
    det.cls = det.probabilities[static_cast<std::size_t>(arg)] >= P.unknown_probability ? arg : -1;
    det.attributes = {};
    for (int c = 0; c < kNumClasses; ++c)
      if (det.probabilities[static_cast<std::size_t>(c)] >= P.attribute_probability || c == arg) det.attributes.bits |= class_attributes(static_cast<ObjectClass>(c)).bits;
  }
  m.stats.t_hulls_ms = ms_since(t2);
  m.stats.t_total_ms = ms_since(t0);
  return m.out;
}

}  // namespace semsafe::perception
