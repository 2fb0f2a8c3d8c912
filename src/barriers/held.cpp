// C_self and C_env rows of the objects the arms hold. A held object (from the attached scene) is
// a collision body of its arm, rigidly attached to the TCP link: it keeps margin_env_m from every
// static obstacle (its table rows are in semantic.cpp) and margin_self_m from every body of the
// other arms, from their held objects, and from its own arm's links at least
// within_arm_min_separation links from the TCP link. Far pairs use the bounding spheres (the
// object's about its centroid, a material point), as the planned pair rows do.
#include <cmath>
#include <cstdio>

#include "terms.hpp"

namespace semsafe::barriers {

namespace sem = semantics;
using detail::add_point_gradient;
using detail::arm_count;
using detail::far_field;
using detail::point_bias;

void SemanticRowBuilder::held_pair_row(const BarrierContext& ctx, int arm_a, const Held& A, int arm_b, int link_b, const geometry::Capsule* capsule_b,
                                       const Held* held_b, const Vec3& center_b, double bound_b, const char* detail, RowEmitter& out) noexcept {
  const BarrierParams& s = out.params();
  geometry::DistanceResult r;
  const bool far = far_field(s, A.center, A.bound, A.bound, center_b, bound_b, capsule_b ? capsule_b->radius : bound_b, r);
  if (!far) r = capsule_b ? geometry::distance(A.world, *capsule_b) : geometry::distance(A.world, held_b->world);
  if (!r.ok()) return;
  const double h = r.distance - s.margin_self_m;
  const ArmContext &aa = ctx.arms[static_cast<std::size_t>(arm_a)], &ab = ctx.arms[static_cast<std::size_t>(arm_b)];
  const int row = out.push_dynamic(BarrierCategory::kSelf, h, held_names_[static_cast<std::size_t>(arm_a)].c_str(), detail);
  if (row >= 0) {  // (a row beyond the capacity is counted by push_dynamic, as are the end rows below)
    // material witnesses: on the held object (its surface point, or its centroid in the far field)
    // and on B (a capsule's axis point; the other held object's surface point or centroid)
    const Vec3 pa = far ? A.center : r.point_a;
    const Vec3 pb = capsule_b ? Vec3(r.point_b + capsule_b->radius * r.normal) : (far ? center_b : r.point_b);
    Eigen::VectorXd& grad = out.grad();
    add_point_gradient(ab, link_b, pb, r.normal, 1.0, grad);
    add_point_gradient(aa, aa.tcp_link, pa, r.normal, -1.0, grad);
    double bias = 0.0;
    if (ctx.level() == FilterLevel::kTorque) bias = point_bias(ab, link_b, pb, r.normal) - point_bias(aa, aa.tcp_link, pa, r.normal);
    // a held object is a polytope whose witness switches between vertices: the polytope rows' margin
    out.emit(row, BarrierCategory::kSelf, h - s.semantic_robustness_m, 0.0, bias, *ctx.qd);
  }
  // Near a capsule: its two axis ends against the separating plane through the held object's
  // witness, n·(end − x_A) − r_B (as for the obstacles' end rows). The smaller is the distance; the
  // rate of every point of the capsule lies between the ends' rates, so the witness jumping along
  // a capsule that lies parallel to a face of the held object cannot take the pair in.
  if (far || !capsule_b || (capsule_b->b - capsule_b->a).squaredNorm() == 0.0) return;
  static const char* const end_detail[2] = {" (end a)", " (end b)"};
  for (int e = 0; e < 2; ++e) {
    const Vec3& end = e == 0 ? capsule_b->a : capsule_b->b;
    const double he = r.normal.dot(end - r.point_a) - capsule_b->radius - s.margin_self_m;
    char name[128];
    std::snprintf(name, sizeof name, "%s%s", detail, end_detail[e]);
    const int erow = out.push_dynamic(BarrierCategory::kSelf, he, held_names_[static_cast<std::size_t>(arm_a)].c_str(), name);
    if (erow < 0) continue;
    Eigen::VectorXd& g = out.grad();
    g.setZero();
    add_point_gradient(ab, link_b, end, r.normal, 1.0, g);
    add_point_gradient(aa, aa.tcp_link, r.point_a, r.normal, -1.0, g);
    double eb = 0.0;
    if (ctx.level() == FilterLevel::kTorque) eb = point_bias(ab, link_b, end, r.normal) - point_bias(aa, aa.tcp_link, r.point_a, r.normal);
    out.emit(erow, BarrierCategory::kSelf, he - s.semantic_robustness_m, 0.0, eb, *ctx.qd);
  }
}

void SemanticRowBuilder::held_body_rows(const BarrierContext& ctx, const sem::CompiledScene& scene, RowEmitter& out) noexcept {
  const auto objects = scene.objects();
  const int narms = arm_count(ctx);
  const bool torque = ctx.level() == FilterLevel::kTorque;
  const BarrierParams& s = out.params();
  bool any = false;
  for (int a = 0; a < narms; ++a) {
    Held& H = held_[static_cast<std::size_t>(a)];
    const int held = scene.held_object[static_cast<std::size_t>(a)];
    H.valid = held >= 0 && held < static_cast<int>(objects.size());
    if (!H.valid) continue;
    any = true;
    const ArmContext& aw = ctx.arms[static_cast<std::size_t>(a)];
    const Iso3& T = tcp_pose_[static_cast<std::size_t>(a)];
    const geometry::ConvexPolytope& shape = objects[static_cast<std::size_t>(held)].shape;
    H.world = shape.transformed(T.linear(), T.translation());
    if (torque) {
      const Iso3& Te = aw.ahead->frame[static_cast<std::size_t>(aw.tcp)];
      H.eps = shape.transformed(Te.linear(), Te.translation());
    }
    H.center = H.world.centroid();
    H.bound = 0.0;
    for (int v = 0; v < H.world.num_vertices(); ++v) H.bound = std::max(H.bound, (H.world.vertex(v) - H.center).norm());
  }
  if (!any) return;
  const Environment& env = ctx.environment();
  for (int a = 0; a < narms; ++a) {
    const Held& H = held_[static_cast<std::size_t>(a)];
    if (!H.valid) continue;
    const ArmContext& aw = ctx.arms[static_cast<std::size_t>(a)];
    // C_env: the static obstacles
    for (std::size_t k = 0; k < env.obstacles.size(); ++k) {
      const geometry::ConvexPolytope& ob = env.obstacles[k];
      geometry::DistanceResult r, re;
      const bool far = far_field(s, ob.centroid(), ctx.obstacle_radius[k], 0.0, H.center, H.bound, H.bound, r);
      if (!far) {
        r = geometry::distance(ob, H.world);
        if (torque) re = geometry::distance(ob, H.eps);
      }
      distance_row(ctx, r, torque && !far ? &re : nullptr, a, aw.tcp_link, far ? H.bound : 0.0, s.margin_env_m,
                   held_names_[static_cast<std::size_t>(a)].c_str(), env.obstacle_names[k].c_str(), out, BarrierCategory::kEnvironment);
    }
    // C_self: the bodies of the other arms and the own arm's distant links
    for (std::size_t bi = 0; bi < ctx.bodies.size(); ++bi) {
      const CollisionBody& b = ctx.bodies[bi];
      if (b.arm == a && aw.tcp_link - b.link < within_arm_sep_) continue;
      held_pair_row(ctx, a, H, b.arm, b.link, &ctx.world[bi], nullptr, ctx.world_center[bi], ctx.world_bound[bi], b.name.c_str(), out);
    }
    // C_self: the other arms' held objects (each pair once)
    for (int o = a + 1; o < narms; ++o) {
      const Held& B = held_[static_cast<std::size_t>(o)];
      if (!B.valid) continue;
      held_pair_row(ctx, a, H, o, ctx.arms[static_cast<std::size_t>(o)].tcp_link, nullptr, &B, B.center, B.bound,
                    held_detail_[static_cast<std::size_t>(o)].c_str(), out);
    }
  }
}

}  // namespace semsafe::barriers
