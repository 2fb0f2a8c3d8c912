// C_self and C_env rows: capsule pairs between and within the arms; the table, static convex
// obstacles, moving spheres and the workspace box against every collision body (or TCP).
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "terms.hpp"

namespace semsafe::barriers {

std::vector<std::pair<int, int>> self_pairs(const BarrierContext& ctx, int within_arm_min_separation) {
  std::vector<std::pair<int, int>> pairs;
  const auto& bodies = ctx.bodies;
  for (std::size_t i = 0; i < bodies.size(); ++i)
    for (std::size_t j = i + 1; j < bodies.size(); ++j) {
      const CollisionBody &a = bodies[i], &b = bodies[j];
      // Within an arm: only links far enough apart along the chain (adjacent links touch by design
      // at their joints).
      if (a.arm == b.arm && std::abs(a.link - b.link) < within_arm_min_separation) continue;
      pairs.emplace_back(static_cast<int>(i), static_cast<int>(j));
    }
  return pairs;
}

void plan_self_rows(const BarrierContext& ctx, std::span<const std::pair<int, int>> pairs, RowPlan& plan) {
  for (const auto& [i, j] : pairs)
    plan.specs.push_back({RowKind::kPair, BarrierCategory::kSelf, -1, -1, i, j,
                          plan.name("C_self " + ctx.bodies[static_cast<std::size_t>(i)].name + " ~ " + ctx.bodies[static_cast<std::size_t>(j)].name)});
}

double body_reach(const BarrierContext& ctx, const CollisionBody& b) noexcept {
  const Model& m = *ctx.arms[static_cast<std::size_t>(b.arm)].model;
  double r = std::max(b.shape.a.norm(), b.shape.b.norm()) + b.shape.radius;
  for (int k = b.link; k >= 0; k = m.parent(k)) r += m.compiled(k).X_t.norm();
  return r;
}

void plan_environment_rows(const BarrierContext& ctx, const BarrierParams& p, RowPlan& plan) {
  const Environment& env = ctx.environment();
  for (std::size_t bi = 0; bi < ctx.bodies.size(); ++bi) {
    const CollisionBody& b = ctx.bodies[bi];
    const Vec3 base = ctx.arms[static_cast<std::size_t>(b.arm)].model->base().translation();
    const double reach = body_reach(ctx, b);
    const bool two = (b.shape.b - b.shape.a).norm() > 0.0;
    // Table rows per capsule end point: min over the ends is not smooth when the capsule turns
    // through parallel to the table (the deepest end switches), two smooth rows are equivalent.
    if (env.table && b.link >= 1) {
      plan.specs.push_back({RowKind::kTable, BarrierCategory::kEnvironment, -1, 0, -1, int(bi), plan.name("C_env table ~ " + b.name + (two ? " (end a)" : ""))});
      if (two) plan.specs.push_back({RowKind::kTable, BarrierCategory::kEnvironment, -1, 1, -1, int(bi), plan.name("C_env table ~ " + b.name + " (end b)")});
    }
    // Obstacle rows: the capsule, plus its two ends against the separating plane of the capsule's
    // witness pair (environment_row). When the capsule lies parallel to a facet its witness jumps
    // along the overlap as the capsule tilts, and the distance's rate with it; the end rows bound
    // every point's rate, so no jump can take the capsule in.
    for (std::size_t k = 0; k < env.obstacles.size(); ++k) {
      const geometry::DistanceResult d = geometry::distance(env.obstacles[k], geometry::Sphere{base, 0.0});
        if (d.ok() && d.distance > reach + p.margin_env_m + kReachSlack) {
          char note[64];
          std::snprintf(note, sizeof note, "%.3f m from the base, reach %.3f m", d.distance, reach);
          plan.notes.push_back("C_env " + env.obstacle_names[k] + " ~ " + b.name + ": no rows, the body cannot reach the obstacle (" + note + ")");
          continue;
        }
        const std::string base = "C_env " + env.obstacle_names[k] + " ~ " + b.name;
        plan.specs.push_back({RowKind::kObstacle, BarrierCategory::kEnvironment, -1, -1, int(k), int(bi), plan.name(base)});
        if (two) {
          plan.specs.push_back({RowKind::kObstacle, BarrierCategory::kEnvironment, -1, 0, int(k), int(bi), plan.name(base + " (end a)")});
          plan.specs.push_back({RowKind::kObstacle, BarrierCategory::kEnvironment, -1, 1, int(k), int(bi), plan.name(base + " (end b)")});
        }
      }
    for (std::size_t k = 0; k < env.moving.size(); ++k)
        plan.specs.push_back({RowKind::kMoving, BarrierCategory::kEnvironment, -1, -1, int(k), int(bi), plan.name("C_env " + env.moving[k].name + " ~ " + b.name)});
  }
  if (env.workspace_enabled)
    for (std::size_t ai = 0; ai < ctx.arms.size(); ++ai)
      for (int f = 0; f < 6; ++f)
        plan.specs.push_back({RowKind::kWorkspace, BarrierCategory::kEnvironment, int(ai), f, -1, -1,
                              plan.name("C_env workspace " + std::string("xyz").substr(static_cast<std::size_t>(f % 3), 1) + (f < 3 ? "_min ~ " : "_max ~ ") +
                                        ctx.cell().robots[ai].name + " tcp")});
}

namespace detail {
namespace {

using geometry::DistanceResult;

// Witness features of the drift-shifted query match the current ones (no feature switch inside ε).
bool same_witnesses(const DistanceResult& re, const DistanceResult& r) noexcept {
  return re.ok() && (re.point_a - r.point_a).norm() < 1e-4 && (re.point_b - r.point_b).norm() < 1e-4;
}

[[gnu::always_inline]] inline RowTerms pair_row(const BarrierContext& ctx, const RowSpec& sp, RowEmitter& out) noexcept {
  const BarrierParams& s = out.params();
  const auto ia = static_cast<std::size_t>(sp.body_a), ib = static_cast<std::size_t>(sp.body_b);
  const CollisionBody &A = ctx.bodies[ia], &B = ctx.bodies[ib];
  const geometry::Capsule &wa = ctx.world[ia], &wb = ctx.world[ib];
  DistanceResult r;
  if (!far_field(s, ctx.world_center[ia], ctx.world_bound[ia], wa.radius, ctx.world_center[ib], ctx.world_bound[ib], wb.radius, r))
    r = geometry::distance(wa, wb);
  if (!r.ok()) return {RowTerms::State::kFailed};
  RowTerms t;
  t.h = r.distance - s.margin_self_m;
  const ArmContext &aa = ctx.arms[static_cast<std::size_t>(A.arm)], &ab = ctx.arms[static_cast<std::size_t>(B.arm)];
  // Witnesses on the capsule axes (material points of the links): the same first-order rate as the
  // surface witnesses, and an exact second-order term for spheres/planes.
  const Vec3 pb = r.point_b + B.shape.radius * r.normal, pa = r.point_a - A.shape.radius * r.normal;
  Eigen::VectorXd& grad = out.grad();
  add_point_gradient(ab, B.link, pb, r.normal, 1.0, grad);
  add_point_gradient(aa, A.link, pa, r.normal, -1.0, grad);
  if (ctx.level() == FilterLevel::kTorque) {
    t.bias = point_bias(ab, B.link, pb, r.normal) - point_bias(aa, A.link, pa, r.normal);
    // The full drift term q̇ᵀ∇²h q̇ includes the motion of the witness points along the capsules
    // and the turning of the normal, which the point term above leaves out: take it as a
    // directional difference of ḣ along the drift, q → q + ε q̇, unless a witness feature switches
    // inside ε (then the point term stands).
    const DistanceResult re = t.h < s.exact_drift_distance_m
        ? geometry::distance(ctx.world_eps[ia], ctx.world_eps[ib])
        : DistanceResult{0.0, {}, {}, Vec3::UnitZ(), geometry::QueryStatus::kInvalidShape, 0};
    if (same_witnesses(re, r)) {
      const Vec3 pbe = re.point_b + B.shape.radius * re.normal, pae = re.point_a - A.shape.radius * re.normal;
      const double hdot_eps = re.normal.dot(point_velocity(*ab.model, *ab.ahead, B.link, pbe).head<3>() -
                                            point_velocity(*aa.model, *aa.ahead, A.link, pae).head<3>());
      t.bias = (hdot_eps - grad.dot(*ctx.qd)) / BarrierContext::kDriftEps;
    }
  }
  return t;
}

// Table, static obstacle (capsule or one end sphere) and moving sphere against a body.
[[gnu::always_inline]] inline RowTerms environment_row(const BarrierContext& ctx, const RowSpec& sp, RowEmitter& out) noexcept {
  const BarrierParams& s = out.params();
  const Environment& env = ctx.environment();
  const auto ib = static_cast<std::size_t>(sp.body_b);
  const CollisionBody& B = ctx.bodies[ib];
  geometry::Capsule cap = ctx.world[ib];
  geometry::Capsule cap_eps = ctx.world_eps[ib];
  RowTerms t;
  if (sp.kind == RowKind::kObstacle && sp.joint >= 0) {
    // An end-sphere row guards the capsule's ends while its closest feature switches; when the
    // whole capsule is in the far field its segment row (the capsule's bounding sphere, which
    // contains both end spheres) already covers them: the row is disabled.
    const geometry::ConvexPolytope& ob = env.obstacles[static_cast<std::size_t>(sp.body_a)];
    DistanceResult rf;
    if (far_field(s, ob.centroid(), ctx.obstacle_radius[static_cast<std::size_t>(sp.body_a)], 0.0, ctx.world_center[ib], ctx.world_bound[ib],
                  cap.radius, rf)) {
      t.h = rf.distance - s.margin_env_m;
      t.state = RowTerms::State::kDisabled;
      return t;
    }
    // The end's distance to the separating plane of the capsule's witness pair: n·(end − x_P) − r.
    // Every point of the segment lies on the far side of that plane by at least the smaller of
    // the two ends' values (a linear function along the segment), so the two end rows bound the
    // capsule's distance from below, and equal it when the witness is inside the segment (n is
    // then normal to the segment). A rigid segment's point rates are linear along it: the rate at
    // any witness — also one that jumps along a capsule lying parallel to a facet, where the
    // distance has a kink — is bounded below by the ends' rates that these rows constrain. n is
    // held over the step; its turning around a convex obstacle only raises the distance, which
    // the point term leaves out on the safe side (torque level).
    const DistanceResult rc = geometry::distance(ob, cap);
    if (!rc.ok()) return {RowTerms::State::kFailed};
    const Vec3& end = sp.joint == 0 ? cap.a : cap.b;
    t.h = rc.normal.dot(end - rc.point_a) - cap.radius - s.margin_env_m;
    const ArmContext& ab = ctx.arms[static_cast<std::size_t>(B.arm)];
    add_point_gradient(ab, B.link, end, rc.normal, 1.0, out.grad());
    if (ctx.level() == FilterLevel::kTorque) t.bias = point_bias(ab, B.link, end, rc.normal);
    return t;
  }
  DistanceResult r;
  Vec3 v_obs = Vec3::Zero();
  if (sp.kind == RowKind::kTable) {
    const Vec3& end = sp.joint == 0 ? cap.a : cap.b;
    r.distance = end.z() - ctx.cell().table_height - cap.radius;
    r.normal = Vec3::UnitZ();
    r.point_b = end - cap.radius * r.normal;
    r.point_a = r.point_b - r.distance * r.normal;
    r.status = geometry::QueryStatus::kOk;
  } else if (sp.kind == RowKind::kObstacle) {
    const geometry::ConvexPolytope& ob = env.obstacles[static_cast<std::size_t>(sp.body_a)];
    if (!far_field(s, ob.centroid(), ctx.obstacle_radius[static_cast<std::size_t>(sp.body_a)], 0.0, capsule_center(cap), capsule_bound(cap),
                   cap.radius, r))
      r = geometry::distance(ob, cap);
  } else {
    const MovingObstacle& mo = env.moving[static_cast<std::size_t>(sp.body_a)];
    r = geometry::distance(mo.sphere, cap);
    v_obs = mo.velocity;
  }
  if (!r.ok()) return {RowTerms::State::kFailed};
  t.h = r.distance - s.margin_env_m;
  const ArmContext& ab = ctx.arms[static_cast<std::size_t>(B.arm)];
  const Vec3 pb = r.point_b + B.shape.radius * r.normal;
  Eigen::VectorXd& grad = out.grad();
  add_point_gradient(ab, B.link, pb, r.normal, 1.0, grad);
  t.hdot_extra = -r.normal.dot(v_obs);  // the obstacle's own motion: ḣ gains −nᵀ v_obs
  if (ctx.level() == FilterLevel::kTorque) {
    t.bias = point_bias(ab, B.link, pb, r.normal);
    // table rows are exact (constant normal, axis point); far rows keep the point term
    if (sp.kind != RowKind::kTable && t.h < s.exact_drift_distance_m) {
      // full drift term by a directional difference of ḣ, as for the pair rows
      DistanceResult re;
      if (sp.kind == RowKind::kObstacle) {
        re = geometry::distance(env.obstacles[static_cast<std::size_t>(sp.body_a)], cap_eps);
      } else {
        geometry::Sphere moved = env.moving[static_cast<std::size_t>(sp.body_a)].sphere;
        moved.center += BarrierContext::kDriftEps * v_obs;
        re = geometry::distance(moved, cap_eps);
      }
      if (same_witnesses(re, r)) {
        const Vec3 pbe = re.point_b + B.shape.radius * re.normal;
        const double hdot_eps = re.normal.dot(point_velocity(*ab.model, *ab.ahead, B.link, pbe).head<3>() - v_obs);
        t.bias = (hdot_eps - (grad.dot(*ctx.qd) + t.hdot_extra)) / BarrierContext::kDriftEps;
      }
    }
  }
  return t;
}

// One face of the workspace box against an arm's TCP.
[[gnu::always_inline]] inline RowTerms workspace_row(const BarrierContext& ctx, const RowSpec& sp, RowEmitter& out) noexcept {
  const Environment& env = ctx.environment();
  const ArmContext& a = ctx.arms[static_cast<std::size_t>(sp.arm)];
  const Vec3 p = a.data->frame[static_cast<std::size_t>(a.tcp)].translation();
  const int axis = sp.joint % 3;
  const bool lower = sp.joint < 3;
  Vec3 nrm = Vec3::Zero();
  nrm[axis] = lower ? 1.0 : -1.0;
  RowTerms t;
  t.h = lower ? p[axis] - env.workspace_min[axis] : env.workspace_max[axis] - p[axis];
  add_point_gradient(a, a.tcp_link, p, nrm, 1.0, out.grad());
  if (ctx.level() == FilterLevel::kTorque) t.bias = point_bias(a, a.tcp_link, p, nrm);
  return t;
}

[[gnu::always_inline]] inline RowTerms collision_row(const BarrierContext& ctx, const RowSpec& sp, RowEmitter& out) noexcept {
  switch (sp.kind) {
    case RowKind::kPair: return pair_row(ctx, sp, out);
    case RowKind::kTable:
    case RowKind::kObstacle:
    case RowKind::kMoving: return environment_row(ctx, sp, out);
    case RowKind::kWorkspace: return workspace_row(ctx, sp, out);
    default: return {RowTerms::State::kFailed};
  }
}

}  // namespace

bool build_collision_rows(const BarrierContext& ctx, std::span<const RowSpec> run, RowEmitter& out) noexcept {
  for (const RowSpec& sp : run)
    if (!finish_row(sp, collision_row(ctx, sp, out), ctx, out)) return false;
  return true;
}

}  // namespace detail
}  // namespace semsafe::barriers
