#pragma once
// Terms shared by the row builders (internal to src/barriers): distance-row gradients through the
// joint twists, the J̇q̇ bias of a point, the far-field bounding-sphere rows.
#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "semsafe/barriers/builders.hpp"
#include "semsafe/barriers/context.hpp"
#include "semsafe/dynamics.hpp"
#include "semsafe/geometry.hpp"

namespace semsafe::barriers::detail {

inline constexpr double kInf = std::numeric_limits<double>::infinity();

// out[k] += mask[k] · Σ_i zwT(k, i) w_i over the joints k (D = dof at compile time, 0: run time):
// a fixed-size D×6 matrix-vector product, which Eigen vectorises down zwT's contiguous columns.
template <int D>
inline void twist_pairing(const double* zwT, const double* mask, const double (&w)[6], double* out, int dof_rt) noexcept {
  if constexpr (D > 0) {
    (void)dof_rt;
    using VecD = Eigen::Matrix<double, D, 1>;
    const VecD acc = Eigen::Map<const Eigen::Matrix<double, D, 6>>(zwT).lazyProduct(Eigen::Map<const Vector6d>(w));
    Eigen::Map<VecD>(out) += Eigen::Map<const VecD>(mask).cwiseProduct(acc);
  } else {
    for (int k = 0; k < dof_rt; ++k) {
      double acc = zwT[k] * w[0];
      for (int i = 1; i < 6; ++i) acc += zwT[i * dof_rt + k] * w[i];
      out[k] += mask[k] * acc;
    }
  }
}

// row[off_arm + k] += sign · n · (z_k × (p − o_k)) over the joints moving `link`, evaluated as the
// pairing of the joint twist (z_k, o_k × z_k) with the wrench (p × n, n):
//   n · (z_k × (p − o_k)) = z_k · (p × n) + (o_k × z_k) · n.
inline void add_point_gradient(const ArmContext& a, int link, const Vec3& p, const Vec3& nrm, double sign, Eigen::VectorXd& row) noexcept {
  const Vec3 mom = sign * p.cross(nrm), force = sign * nrm;
  const double w[6] = {mom[0], mom[1], mom[2], force[0], force[1], force[2]};
  double* out = row.data() + a.offset;
  const double* mask = a.link_mask.data() + static_cast<Eigen::Index>(link) * a.dof;
  switch (a.dof) {  // the joint loop vectorises with the dof known at compile time
    case 6: twist_pairing<6>(a.zwT.data(), mask, w, out, 6); break;
    case 7: twist_pairing<7>(a.zwT.data(), mask, w, out, 7); break;
    default: twist_pairing<0>(a.zwT.data(), mask, w, out, a.dof); break;
  }
}

// nᵀ (J̇q̇)(p): the second-order drift of a point row at q̈ = 0.
inline double point_bias(const ArmContext& a, int link, const Vec3& p, const Vec3& nrm) noexcept {
  return nrm.dot(point_bias_acceleration(*a.model, *a.data, link, p).head<3>());
}

inline Vec3 capsule_center(const geometry::Capsule& c) noexcept { return 0.5 * (c.a + c.b); }
inline double capsule_bound(const geometry::Capsule& c) noexcept { return 0.5 * (c.b - c.a).norm() + c.radius; }

// The far-field cut-off: beyond the exact-drift range, so far rows never need the witness-sliding term.
inline double far_cutoff(const BarrierParams& s) noexcept {
  if (!(s.far_field_distance_m > 0.0)) return kInf;
  return std::max(s.far_field_distance_m, s.exact_drift_distance_m) + std::max(s.margin_self_m, s.margin_env_m);
}

// Far field: when the bounding spheres of two shapes are farther apart than the cut-off, the row
// is written for the bounding spheres instead of the shapes. Each sphere is centred on a material
// point of its body (a capsule's axis midpoint, an obstacle's centroid), so
// h_ff = ‖c_b − c_a‖ − R_a − R_b is a smooth barrier with h_ff ≤ h: keeping h_ff ≥ 0 keeps the
// shapes apart, and the switch to the exact row at the cut-off raises h (the constraint only
// loosens). Saves the exact query (GJK for polytopes) on far pairs. Returns true and fills `r`
// (witnesses on the axis-offset surfaces, normal from a to b) when the pair is in the far field.
inline bool far_field(const BarrierParams& s, const Vec3& ca, double Ra, double radius_a, const Vec3& cb, double Rb, double radius_b,
                      geometry::DistanceResult& r) noexcept {
  const Vec3 dv = cb - ca;
  const double dist = dv.norm();
  const double gap = dist - Ra - Rb;
  if (!(gap > far_cutoff(s)) || !(dist > 0.0)) return false;
  r.normal = dv / dist;
  r.distance = gap;
  r.point_a = ca + radius_a * r.normal;
  r.point_b = cb - radius_b * r.normal;
  r.status = geometry::QueryStatus::kOk;
  return true;
}

// Indices of the K vertices of `poly` with the smallest key(vertex), ascending; −1 where fewer
// than K vertices have a finite key. Insertion into a fixed array: no allocation.
template <int K, class Key>
std::array<int, K> smallest_vertices(const geometry::ConvexPolytope& poly, Key key) noexcept {
  std::array<double, K> best_d;
  std::array<int, K> best_v;
  best_d.fill(std::numeric_limits<double>::infinity());
  best_v.fill(-1);
  for (int v = 0; v < poly.num_vertices(); ++v) {
    const double d = key(poly.vertex(v));
    int slot = K - 1;
    if (!(d < best_d[static_cast<std::size_t>(slot)])) continue;
    while (slot > 0 && best_d[static_cast<std::size_t>(slot - 1)] > d) {
      best_d[static_cast<std::size_t>(slot)] = best_d[static_cast<std::size_t>(slot - 1)];
      best_v[static_cast<std::size_t>(slot)] = best_v[static_cast<std::size_t>(slot - 1)];
      --slot;
    }
    best_d[static_cast<std::size_t>(slot)] = d;
    best_v[static_cast<std::size_t>(slot)] = v;
  }
  return best_v;
}

// Arms a scene can address (the compiled scene holds at most semantics::kMaxArms).
inline int arm_count(const BarrierContext& ctx) noexcept { return static_cast<int>(std::min<std::size_t>(ctx.arms.size(), semantics::kMaxArms)); }

// True when body `b` belongs to a rule's subject: the arm's tool (last link) or one of its links.
inline bool subject_has_body(const BarrierContext& ctx, const semantics::Subject& sub, const CollisionBody& b) noexcept {
  if (b.arm != sub.arm) return false;
  if (sub.kind == semantics::SubjectKind::kTool) return b.link == ctx.arms[static_cast<std::size_t>(b.arm)].dof - 1;
  if (sub.kind == semantics::SubjectKind::kLinks) return b.link < 64 && ((sub.links >> b.link) & 1u);
  return false;
}

// The outcome of one planned row's builder.
struct RowTerms {
  enum class State : std::uint8_t {
    kEmit,      // grad() holds ∂h/∂q: the row is written by the emitter from h, extra and bias
    kDisabled,  // a row that cannot bind (b = −∞), kept so the row layout is fixed
    kWritten,   // the builder pushed and wrote its row itself
    kFailed,    // a geometry query failed (non-finite) or storage is full
  };
  State state = State::kEmit;
  double h = 0.0, hdot_extra = 0.0, bias = 0.0;
};

// Writes planned row `sp` from its builder's terms (the builder left ∂h/∂q in out.grad() for kEmit).
// Returns false when the builder failed or the storage is full.
inline bool finish_row(const RowSpec& sp, const RowTerms& t, const BarrierContext& ctx, RowEmitter& out) noexcept {
  switch (t.state) {
    case RowTerms::State::kFailed: return false;
    case RowTerms::State::kWritten: return true;
    case RowTerms::State::kDisabled: {
      const int r = out.push(sp.category, sp.name, t.h);  // zero row
      if (r < 0) return false;
      out.rows().b[r] = -kInf;
      return true;
    }
    case RowTerms::State::kEmit: break;
  }
  const int r = out.push(sp.category, sp.name, t.h, /*zero_row=*/false);  // emit writes all of it
  if (r < 0) return false;
  // w(q) is strongly curved near a singularity: its row acts 1 % of w_min inside the boundary so
  // that the discrete-time (sampled) error stays on the safe side; h reports w − w_min. C_self and
  // C_env rows act geometric_robustness_m inside theirs.
  const BarrierParams& s = out.params();
  double h_row = t.h;
  if (sp.kind == RowKind::kManipulability) h_row = t.h - 0.01 * s.manipulability_min;
  else if (sp.category == BarrierCategory::kSelf || sp.category == BarrierCategory::kEnvironment) h_row = t.h - s.geometric_robustness_m;
  out.emit(r, sp.category, h_row, t.hdot_extra, t.bias, *ctx.qd);
  return true;
}

// A run of consecutive planned rows of one family, each built and written in plan order (the loop
// lives with the builders so that they inline into it).
bool build_limit_rows(BarrierContext& ctx, std::span<const RowSpec> run, const Eigen::VectorXd& last_command, RowEmitter& out) noexcept;
bool build_collision_rows(const BarrierContext& ctx, std::span<const RowSpec> run, RowEmitter& out) noexcept;

}  // namespace semsafe::barriers::detail
