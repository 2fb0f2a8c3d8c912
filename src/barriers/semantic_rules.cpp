// C_sem rows of one rule: keep_out and not_above (distance rows against a region), keep_upright
// (tilt of a held object), speed_near (TCP speed near an object).
#include <cmath>
#include <limits>

#include "terms.hpp"

namespace semsafe::barriers {

namespace sem = semantics;

void SemanticRowBuilder::rule_rows(const BarrierContext& ctx, const sem::CompiledScene& scene, const sem::CompiledRule& rule,
                                   RowEmitter& out) noexcept {
  const auto objects = scene.objects();
  const int arm = rule.subject.arm;
  if (arm < 0 || arm >= detail::arm_count(ctx)) return;
  const ArmContext& aw = ctx.arms[static_cast<std::size_t>(arm)];
  const int tcp_link = aw.tcp_link;
  const char* rname = rule.name.data();
  const bool object_ok = rule.object >= 0 && rule.object < static_cast<int>(objects.size());
  const sem::CompiledObject* obj = object_ok ? &objects[static_cast<std::size_t>(rule.object)] : nullptr;
  // the held object (subject of kHeldObject rules) in the world
  const bool held_subject = rule.subject.kind == sem::SubjectKind::kHeldObject && rule.subject_object >= 0 &&
                            rule.subject_object < static_cast<int>(objects.size());
  const bool torque = ctx.level() == FilterLevel::kTorque;
  const Iso3& T = tcp_pose_[static_cast<std::size_t>(arm)];
  if (held_subject) {
    const Iso3& T_eps = aw.ahead->frame[static_cast<std::size_t>(aw.tcp)];  // TCP at q + ε q̇ (torque level)
    const sem::CompiledObject& ho = objects[static_cast<std::size_t>(rule.subject_object)];
    held_world_ = ho.shape.transformed(T.linear(), T.translation());
    if (torque) held_world_eps_ = ho.shape.transformed(T_eps.linear(), T_eps.translation());
  }
  switch (rule.type) {
    case sem::RuleType::kKeepOut:
    case sem::RuleType::kNotAbove: region_rows(ctx, rule, obj, held_subject, out); break;
    case sem::RuleType::kKeepUpright: {
      if (!held_subject) break;
      const sem::CompiledObject& ho = objects[static_cast<std::size_t>(rule.subject_object)];
      const Vec3 u = T.linear() * ho.up_axis;  // world up axis of the object
      const Vec3 z = Vec3::UnitZ();
      const double h = u.dot(z) - std::cos(rule.max_tilt_rad);
      const int row = out.push_semantic(h, rname, " [tilt]");
      if (row < 0) break;
      // ḣ = (ω × u)·z = ω·(u × z), ω = Σ z_k q̇_k over the TCP link's joints
      const Vec3 w = u.cross(z);
      Eigen::VectorXd& grad = out.grad();
      grad.setZero();
      const Data& d = *aw.data;
      for (int k = tcp_link; k >= 0; k = aw.model->compiled(k).parent) grad[aw.offset + k] = d.axis[static_cast<std::size_t>(k)].dot(w);
      double bias = 0.0;
      if (torque) {
        const Vec3& om = d.omega[static_cast<std::size_t>(tcp_link)];
        const Vec3 alpha_b = point_bias_acceleration(*aw.model, d, tcp_link, T.translation()).tail<3>();
        bias = z.dot(om.cross(om.cross(u))) + alpha_b.dot(w);  // ḧ at q̈ = 0
      }
      // the row keeps the tilt semantic_tilt_robustness_rad inside the limit; diagnostics report h
      const double h_row = u.dot(z) - std::cos(std::max(0.0, rule.max_tilt_rad - out.params().semantic_tilt_robustness_rad));
      out.emit(row, BarrierCategory::kSemantic, h_row, 0.0, bias, *ctx.qd);
      break;
    }
    case sem::RuleType::kSpeedNear: {
      if (!obj) break;
      const BarrierParams& s = out.params();
      const Vec3 p = T.translation();
      const geometry::ConvexPolytope* oshape = &obj->shape;  // an object another arm holds: where its TCP has it now
      if (obj->held_by >= 0 && obj->held_by < detail::arm_count(ctx)) {
        const Iso3& TB = tcp_pose_[static_cast<std::size_t>(obj->held_by)];
        region_world_ = obj->shape.transformed(TB.linear(), TB.translation());
        oshape = &region_world_;
      }
      const geometry::DistanceResult r = geometry::distance(*oshape, geometry::Sphere{p, 0.0});
      if (!r.ok()) break;
      const double blend = s.speed_blend_per_m * std::max(0.0, r.distance - rule.radius_m);
      const double v = rule.v_max_mps * tight_.scale + blend;
      // outside the radius the bound shrinks as the TCP approaches: v̇ = blend · ṙ, ṙ = n·v_tcp;
      // a stale scene's speed scale shrinks it at its rate
      // velocity level: the command holds over the period while the TCP closes in by at most
      // v·dt, so the rate is the worst case over the period (the bound at its end, not its start)
      const double dt = ctx.period_s;
      const double approach = torque || !(dt > 0.0) ? 0.0 : std::min(blend, s.speed_blend_per_m * v * dt) / dt;
      const double v_rate = (torque && r.distance > rule.radius_m
                                 ? s.speed_blend_per_m * r.normal.dot(point_velocity(*aw.model, *aw.data, tcp_link, p).head<3>())
                                 : -approach) +
                            rule.v_max_mps * tight_.scale_rate;
      const WeightedPoint wp{tcp_link, p, 1.0};
      speed_rows(ctx, arm, std::span<const WeightedPoint>(&wp, 1), v, rname, v_rate, out, rule.v_max_mps + blend);
      break;
    }
  }
}

// keep_out (the object's own shape) and not_above (the vertical prism over its footprint): a
// distance row per subject body, or for a held subject its hull and its nearest vertices.
//
// An object another arm holds is a region that moves with that arm's TCP (its compiled shape is
// in the TCP frame); the rows then carry the holder's motion too. keep_out: the held shape itself,
// whose witness is a material point of the holder. not_above: the prism over the object's
// bounding circle about its centroid (containing the footprint, so conservative), which
// translates with the centroid whatever the object's rotation. The subject's own held object is
// no region for itself.
void SemanticRowBuilder::region_rows(const BarrierContext& ctx, const sem::CompiledRule& rule, const sem::CompiledObject* obj,
                                     bool held_subject, RowEmitter& out) noexcept {
  const int arm = rule.subject.arm;
  const ArmContext& aw = ctx.arms[static_cast<std::size_t>(arm)];
  const int tcp_link = aw.tcp_link;
  const char* rname = rule.name.data();
  const bool torque = ctx.level() == FilterLevel::kTorque;
  if (!obj) return;
  const int region_arm = obj->held_by;
  if (region_arm == arm || region_arm >= detail::arm_count(ctx)) return;
  const bool moving = region_arm >= 0;
  const bool keep_out = rule.type == sem::RuleType::kKeepOut;
  const double margin = keep_out ? rule.margin_m : 0.0;  // a stale scene's extra margin: tight_ (enforced, not reported)
  // the prism from the object's bottom to 3 m above its top, over its footprint inflated by the margin
  const auto make_prism = [&](const Vec3& lo_in, const Vec3& hi_in) {
    const Vec3 lo(lo_in.x() - rule.margin_m, lo_in.y() - rule.margin_m, lo_in.z());
    const Vec3 hi(hi_in.x() + rule.margin_m, hi_in.y() + rule.margin_m, hi_in.z() + 3.0);
    geometry::Box b;
    b.center = 0.5 * (lo + hi);
    b.half_extents = 0.5 * (hi - lo);
    return b;
  };
  const geometry::ConvexPolytope* region = &obj->shape;
  const geometry::ConvexPolytope* region_eps = &obj->shape;
  geometry::Box prism, prism_eps;
  Vec3 centroid = Vec3::Zero(), centroid_eps = Vec3::Zero();
  if (moving) {
    const ArmContext& ab = ctx.arms[static_cast<std::size_t>(region_arm)];
    const Iso3& TB = tcp_pose_[static_cast<std::size_t>(region_arm)];
    region_world_ = obj->shape.transformed(TB.linear(), TB.translation());
    region = &region_world_;
    centroid = region_world_.centroid();
    double rad = 0.0;
    for (int v = 0; v < region_world_.num_vertices(); ++v) rad = std::max(rad, (region_world_.vertex(v) - centroid).norm());
    const Vec3 ext(rad, rad, rad);
    if (!keep_out) prism = make_prism(centroid - ext, centroid + ext);
    if (torque) {
      const Iso3& TBe = ab.ahead->frame[static_cast<std::size_t>(ab.tcp)];
      region_world_eps_ = obj->shape.transformed(TBe.linear(), TBe.translation());
      region_eps = &region_world_eps_;
      centroid_eps = region_world_eps_.centroid();
      if (!keep_out) prism_eps = make_prism(centroid_eps - ext, centroid_eps + ext);
    }
  } else if (obj->velocity != Vec3::Zero()) {
    // a free object sliding at v: where it is now (captured scene_age_ ago), and moving
    const Vec3 shift = scene_age_ * obj->velocity;
    if (keep_out) {
      region_world_ = obj->shape.transformed(Mat3::Identity(), shift);
      region = region_eps = &region_world_;
    } else {
      prism = prism_eps = make_prism(obj->aabb_min + shift, obj->aabb_max + shift);
    }
  } else if (!keep_out) {
    prism = prism_eps = make_prism(obj->aabb_min, obj->aabb_max);
  }
  const Vec3* region_velocity = !moving && obj->velocity != Vec3::Zero() ? &obj->velocity : nullptr;
  const auto query = [&](const auto& shape, bool at_eps) {
    return keep_out ? geometry::distance(at_eps ? *region_eps : *region, shape) : geometry::distance(at_eps ? prism_eps : prism, shape);
  };
  // the region's velocity point: the witness on a held shape (keep_out), the prism's centroid (not_above)
  const Vec3* rp = moving && !keep_out ? &centroid : nullptr;
  const Vec3* rp_eps = moving && !keep_out ? &centroid_eps : nullptr;
  const auto row = [&](const geometry::DistanceResult& r, const geometry::DistanceResult* re, int link, double radius, const char* detail) {
    distance_row(ctx, r, re, arm, link, radius, margin, rname, detail, out, BarrierCategory::kSemantic, region_arm, rp, rp_eps, tight_.margin,
                 tight_.margin_rate, region_velocity);
  };
  if (held_subject) {
    geometry::DistanceResult re;
    if (torque) re = query(held_world_eps_, true);
    row(query(held_world_, false), torque ? &re : nullptr, tcp_link, 0.0, " [held]");
    // Plus the held object's nearest vertices as point rows: when a face of the held object
    // lies parallel to the region's face, the hull witness is the middle of the contact and
    // moves with the mean of its corners; the vertex rows keep each corner out.
    constexpr int kNearest = 4;
    const std::array<int, kNearest> best_v = detail::smallest_vertices<kNearest>(held_world_, [&](const Vec3& p) {
      const geometry::DistanceResult rv = query(geometry::Sphere{p, 0.0}, false);
      return rv.ok() ? rv.distance : std::numeric_limits<double>::infinity();
    });
    static const char* corner[kNearest] = {" [held corner 1]", " [held corner 2]", " [held corner 3]", " [held corner 4]"};
    for (int c = 0; c < kNearest; ++c) {
      const int v = best_v[static_cast<std::size_t>(c)];
      if (v < 0) continue;
      geometry::DistanceResult rc;
      if (torque) rc = query(geometry::Sphere{held_world_eps_.vertex(v), 0.0}, true);
      row(query(geometry::Sphere{held_world_.vertex(v), 0.0}, false), torque ? &rc : nullptr, tcp_link, 0.0, corner[c]);
    }
  } else {
    for (std::size_t bi = 0; bi < ctx.bodies.size(); ++bi) {
      const CollisionBody& b = ctx.bodies[bi];
      if (!detail::subject_has_body(ctx, rule.subject, b)) continue;
      geometry::DistanceResult re;
      if (torque) re = query(ctx.world_eps[bi], true);
      row(query(ctx.world[bi], false), torque ? &re : nullptr, b.link, b.shape.radius, b.name.c_str() + b.name.find('/'));
    }
  }
}

}  // namespace semsafe::barriers
