// C_sem rows: the attached scene's rules (keep_out, not_above, keep_upright, speed_near), the held
// objects above the table, and the scene's UR-style TCP/elbow speed and momentum limits.
#include <cmath>
#include <limits>

#include "terms.hpp"

namespace semsafe::barriers {

namespace sem = semantics;
using detail::add_point_gradient;
using detail::point_bias;

SemanticRowBuilder::SemanticRowBuilder(const BarrierContext& ctx, int within_arm_min_separation) : within_arm_sep_(within_arm_min_separation) {
  for (const auto& robot : ctx.cell().robots) {
    held_table_names_.push_back("held_above_table(" + robot.name + ".held_object)");
    held_names_.push_back(robot.name + ".held_object ~ ");
    held_detail_.push_back(robot.name + ".held_object");
  }
}

using detail::arm_count;

// A distance row between a static region (shape A, world) and a point-attached body of arm
// `arm_index`/`link` (the witness on B), with h = distance − margin. `radius_b` moves the witness
// from B's surface onto its core (capsule axis); 0 for polytopes. `r_eps` (torque level, may be
// null): the same query at q + ε q̇, for the exact drift term.
void SemanticRowBuilder::distance_row(const BarrierContext& ctx, const geometry::DistanceResult& r, const geometry::DistanceResult* r_eps,
                                      int arm_index, int link, double radius_b, double margin, const char* rule_name, const char* detail,
                                      RowEmitter& out, BarrierCategory category, int region_arm, const Vec3* region_point,
                                      const Vec3* region_point_eps, double extra, double extra_rate, const Vec3* region_velocity) noexcept {
  if (!r.ok()) return;
  const BarrierParams& s = out.params();
  const double h = r.distance - margin;  // against the rule's own margin: what the diagnostics report
  const int row = out.push_dynamic(category, h, rule_name, detail);
  if (row >= 0 && extra > 0.0) out.rows().tightened[static_cast<std::size_t>(row)] = 1;
  if (row < 0) return;
  Eigen::VectorXd& grad = out.grad();
  grad.setZero();
  const ArmContext& ab = ctx.arms[static_cast<std::size_t>(arm_index)];
  const Vec3 pb = r.point_b + radius_b * r.normal;
  add_point_gradient(ab, link, pb, r.normal, 1.0, grad);
  // a region held by another arm moves with it: its witness (or the given point) on that arm's TCP link
  const ArmContext* ar = region_arm >= 0 ? &ctx.arms[static_cast<std::size_t>(region_arm)] : nullptr;
  const Vec3 pa = region_point ? *region_point : r.point_a;
  if (ar) add_point_gradient(*ar, ar->tcp_link, pa, r.normal, -1.0, grad);
  double bias = 0.0;
  if (ctx.level() == FilterLevel::kTorque) {
    bias = point_bias(ab, link, pb, r.normal);
    if (ar) bias -= point_bias(*ar, ar->tcp_link, pa, r.normal);
    if (r_eps && r_eps->ok() && h < s.exact_drift_distance_m && (r_eps->point_a - r.point_a).norm() < 1e-4 &&
        (r_eps->point_b - r.point_b).norm() < 1e-4) {
      const Vec3 pbe = r_eps->point_b + radius_b * r_eps->normal;
      Vec3 v = point_velocity(*ab.model, *ab.ahead, link, pbe).head<3>();
      if (ar) v -= point_velocity(*ar->model, *ar->ahead, ar->tcp_link, region_point_eps ? *region_point_eps : r_eps->point_a).head<3>();
      bias = (r_eps->normal.dot(v) - grad.dot(*ctx.qd)) / BarrierContext::kDriftEps;
    }
  }
  // the row keeps a small robustness margin inside the boundary (polytope witnesses switch between
  // vertices, the same for a rule's region and a held object's obstacle or table rows) and the
  // tightening `extra` (growing at extra_rate: the boundary moves towards the subject, ḣ_row =
  // ḣ − extra_rate); diagnostics report h
  // a free region moving at v (a sliding object): ḣ = n·(v_b − v), n from the region to the subject
  const double region_rate = region_velocity ? r.normal.dot(*region_velocity) : 0.0;
  out.emit(row, category, h - extra - s.semantic_robustness_m, -extra_rate - region_rate, bias, *ctx.qd);
}

// A weighted sum of point velocities s = Σ wᵢ v(pᵢ) (a TCP or elbow speed: one point, w = 1; an
// arm's momentum: the link CoMs weighted by their masses) held to ‖s‖ ≤ v_allow. v_allow_rate:
// d v_allow/dt when the bound itself changes with the motion (speed_near outside its radius) or
// with time (a stale scene); v_rule: the rule's own bound, against which h is reported.
//
// Velocity level: the ball is replaced by its inscribed cube, six rows ∓(∂s/∂q̇) u ≥ −v_allow/√3
// per world axis (the command can point anywhere, so no direction is preferred); a falling bound
// is taken at the end of the period.
//
// Torque level: the norm itself, h = v_allow − ‖s‖, whose derivative is ḣ = v̇_allow − ŝ·ṡ (one row
// along ŝ: the cube's three corner rows plus the joint speed limits and a tilt row are more
// active rows than a 6-joint arm has joints). A linear row on the norm lets a turning point creep
// past it between samples: ‖s + ṡ dt‖² = (‖s‖ + ŝ·ṡ dt)² + ‖ṡ⊥‖² dt², so four more rows hold the
// turning part, ±e·ṡ ≤ γ κ v_allow along the two directions e ⊥ ŝ. At the bound the speed then
// settles at most γ dt κ² v_allow / 2 past the row's own bound, which the robustness fraction ε
// covers with κ = √(ε / (γ dt)) (κ in [0.25, 1]; turning at the bound up to γ κ rad/s). Below it
// the turn may also use half the room left per period, ½ √(v_r² − ‖s‖²) / dt (v_r = (1 − ε)
// v_allow), so that an arm far below its bound is free to swerve.
void SemanticRowBuilder::speed_rows(const BarrierContext& ctx, int arm_index, std::span<const WeightedPoint> pts, double v_allow,
                                    const char* rule_name, double v_allow_rate, RowEmitter& out, double v_rule, bool tightened) noexcept {
  const BarrierParams& s = out.params();
  const bool torque = ctx.level() == FilterLevel::kTorque;
  const ArmContext& a = ctx.arms[static_cast<std::size_t>(arm_index)];
  Vec3 vel = Vec3::Zero(), acc_bias = Vec3::Zero();
  for (const WeightedPoint& wp : pts) {
    vel += wp.w * point_velocity(*a.model, *a.data, wp.link, wp.p).head<3>();
    if (torque) acc_bias += wp.w * point_bias_acceleration(*a.model, *a.data, wp.link, wp.p).head<3>();
  }
  const ClassK& ck = s.class_k[static_cast<std::size_t>(BarrierCategory::kSemantic)];
  // the rows' directions e and bounds e·s ≤ scale · v_allow
  std::array<Vec3, 6> dir{};
  std::array<double, 6> scale{};
  int nrows = 0;
  double turn_room = 0.0;  // torque level: the turn rows' allowance beyond γ κ v_allow [m/s²]
  static const char* axis_detail[6] = {" (v_x+)", " (v_x-)", " (v_y+)", " (v_y-)", " (v_z+)", " (v_z-)"};
  static const char* norm_detail[5] = {" (|v|)", " (turn 1+)", " (turn 1-)", " (turn 2+)", " (turn 2-)"};
  const char* const* detail = axis_detail;
  if (!torque) {
    const double inv_sqrt3 = 1.0 / std::sqrt(3.0);
    for (int k = 0; k < 6; ++k) {
      dir[static_cast<std::size_t>(k)] = Vec3::Zero();
      dir[static_cast<std::size_t>(k)][k / 2] = k % 2 ? -1.0 : 1.0;
      scale[static_cast<std::size_t>(k)] = inv_sqrt3;
    }
    nrows = 6;
  } else {
    const double speed = vel.norm();
    const Vec3 e1 = speed > 1e-12 ? Vec3(vel / speed) : Vec3::UnitX();
    Eigen::Index least = 0;
    e1.cwiseAbs().minCoeff(&least);
    const Vec3 e2 = e1.cross(Vec3::Unit(least)).normalized(), e3 = e1.cross(e2);
    const double gdt = ck.gamma * ctx.period_s;
    const double kappa = gdt > 0.0 ? std::clamp(std::sqrt(s.semantic_speed_robustness / gdt), 0.25, 1.0) : 1.0;
    dir = {e1, e2, -e2, e3, -e3, Vec3::Zero()};
    scale = {1.0, kappa, kappa, kappa, kappa, 0.0};
    nrows = 5;
    detail = norm_detail;
    // below the row's own bound v_r = (1 − ε) v_allow the turn may use half the room left, ½ √(v_r² − ‖s‖²)
    // per period: the turn alone then cannot take ‖s‖ past v_r within the period, and far below
    // the bound the turn rows are out of the way
    const double v_r = (1.0 - s.semantic_speed_robustness) * v_allow;
    turn_room = ctx.period_s > 0.0 ? 0.5 * std::sqrt(std::max(0.0, v_r * v_r - speed * speed)) / ctx.period_s : 0.0;
  }
  RowSet& rows = out.rows();
  Eigen::VectorXd& grad = out.grad();
  for (int k = 0; k < nrows; ++k) {
    const Vec3& e = dir[static_cast<std::size_t>(k)];
    const double c = scale[static_cast<std::size_t>(k)];
    const double se = e.dot(vel), bound = c * v_allow, bound_rate = c * v_allow_rate;
    const double h = bound - se;
    const int row = out.push_semantic(c * v_rule - se, rule_name, detail[k]);  // reported against the rule's bound
    if (row < 0) return;
    if (tightened || v_allow < v_rule) rows.tightened[static_cast<std::size_t>(row)] = 1;
    grad.setZero();
    for (const WeightedPoint& wp : pts) add_point_gradient(a, wp.link, wp.p, e, wp.w, grad);  // grad·q̇ = e·s
    if (!torque) {
      // the commanded speed, the fraction ε inside the bound: the drive follows q̇_cmd within a
      // period, not exactly, and the measured speed is what the rule is about. The command holds
      // over the period, so a falling bound is the one at its end; a first-order loop of time
      // constant τ ends the period at α u + (1 − α) q̇ (α = 1 − e^(−dt/τ)), so a measured speed
      // above the bound is taken down by a command below it: row −grad·u ≥ (−v_end + (1 − α) s)/α
      const double alpha = out.plant_follow();
      const double v_end = std::max(0.0, bound + std::min(0.0, bound_rate) * ctx.period_s);
      rows.A.row(row) = -grad.transpose();
      rows.b[row] = (-(1.0 - s.semantic_speed_robustness) * v_end + (1.0 - alpha) * se) / alpha;
    } else {
      // ḣ = −e·ṡ = −grad M⁻¹(Γ − nle) − e·(Σ wᵢ J̇q̇ᵢ) ≥ −γ (h − ε bound): the row acts the fraction
      // ε = semantic_speed_robustness of the bound inside it
      // the turn rows: ±e·ṡ ≤ γ κ v_allow + the room's allowance, a bound on the acceleration
      // across v̂ (no barrier: e·s = 0 at every state)
      double rhs = k == 0 ? -ck.gamma * (h - s.semantic_speed_robustness * bound) + e.dot(acc_bias) - bound_rate
                          : -(ck.gamma * bound + turn_room) + e.dot(acc_bias);
      const double* g = grad.data() + a.offset;
      for (int col = 0; col < a.dof; ++col) {
        double acc = 0.0;
        for (int kk = 0; kk < a.dof; ++kk) acc += g[kk] * a.Minv(kk, col);
        rows.A(row, a.offset + col) = -acc;
        rhs -= acc * a.data->nle[col];
        rhs += g[col] * a.qdd_corr[col];
      }
      const double* A_row = rows.A.data() + a.offset * rows.A.outerStride() + row;
      rows.b[row] = rhs + a.robust_term(A_row, rows.A.outerStride()) + a.lag_term(A_row, rows.A.outerStride());
    }
  }
}

// UR-style limits of the scene's SafetyLimits (normal or reduced set, by flag or trigger plane):
// TCP speed, elbow speed (origin of the forearm link, link 2) and momentum (link CoMs with their
// masses, tool included, plus a held object's mass at the TCP). Returns whether some arm ran under
// its reduced set.
bool SemanticRowBuilder::ur_limit_rows(const BarrierContext& ctx, const sem::CompiledScene& scene, RowEmitter& out) noexcept {
  const int narms = arm_count(ctx);
  std::array<Vec3, sem::kMaxArms> tcp_p{};
  for (int a = 0; a < narms; ++a) tcp_p[static_cast<std::size_t>(a)] = tcp_pose_[static_cast<std::size_t>(a)].translation();
  const std::span<const Vec3> tcps(tcp_p.data(), static_cast<std::size_t>(narms));
  const sem::ActiveLimits lim = sem::active_limits(scene.limits, out.params().reduced_mode, tcps);
  // a stale scene moves the limits the share tight_.reduced of the way to the reduced set, and the
  // share tight_.stale of the way to the stale policy's own limits
  const sem::ActiveLimits lim_r = tight_.reduced > 0.0 ? sem::active_limits(scene.limits, true, tcps) : lim;
  const double eps = out.params().semantic_speed_robustness;
  // the rule's bound n (normal set, or the reduced one in force without the stale policy), the
  // bound enforced (blended towards the stale target r and scaled) and its rate; `onset`: the
  // speed the arm had on the stale phase's first step — where a blend starts when there is no
  // normal bound (inside the rows' robustness fraction, so that the first stale step is feasible)
  struct Bound {
    double rule = std::numeric_limits<double>::infinity(), allow = std::numeric_limits<double>::infinity(), rate = 0.0;
    bool policy = false;  // the stale policy's own limit (no rule behind it)
  };
  // the TCP's schedule of a limit without a normal value (stale): from `start` (the onset speed) to
  // the target at the policy's deceleration, or over ramp_s when that is longer — the share of the way
  // done and its rate, for every quantity of the arm alike
  const sem::StalePolicy& pol = *policy_;
  const auto onset_start = [&](double onset, double to) { return std::max(to, onset / (1.0 - eps) + 1e-3); };
  const auto schedule = [&](double start, double target, double& share, double& share_rate) {
    const double span = std::max(pol.ramp_s, pol.deceleration_mps2 > 0.0 ? (start - target) / pol.deceleration_mps2 : 0.0);
    share = span > 0.0 ? std::min(1.0, tight_.since_onset / span) : 1.0;
    share_rate = share < 1.0 ? 1.0 / span : 0.0;
  };
  const auto bound = [&](double n, double r, double onset, double share_onset, double share_onset_rate) {
    Bound b;
    r = std::min(n, r);
    if (!std::isfinite(n) && !std::isfinite(r)) return b;
    if (!std::isfinite(n) && tight_.stale > 0.0) {
      // no normal bound to blend from: from the onset speed to r scaled, on the TCP's schedule;
      // the policy's own limit has no rule behind it, so h is measured against the bound in force
      const double to = r * pol.speed_scale, from = onset_start(onset, to);
      b.allow = from + share_onset * (to - from);
      b.rate = share_onset_rate * (to - from);
      b.rule = b.allow;
      b.policy = true;
      return b;
    }
    if (!std::isfinite(n)) {  // a reduced set in force, no stale scene: at once
      b.rule = r;
      b.allow = r * tight_.scale;
      b.rate = r * tight_.scale_rate;
      return b;
    }
    const double share = tight_.stale > 0.0 ? tight_.stale : tight_.reduced, share_rate = tight_.stale > 0.0 ? tight_.stale_rate : tight_.reduced_rate;
    const double v = n + share * (r - n), v_rate = share_rate * (r - n);
    b.rule = n;
    b.allow = v * tight_.scale;
    b.rate = v_rate * tight_.scale + v * tight_.scale_rate;
    return b;
  };
  const auto box_speed = [&](int a, std::span<const WeightedPoint> pts) {  // √3 · max |axis component|
    const ArmContext& aw = ctx.arms[static_cast<std::size_t>(a)];
    Vec3 v = Vec3::Zero();
    for (const WeightedPoint& wp : pts) v += wp.w * point_velocity(*aw.model, *aw.data, wp.link, wp.p).head<3>();
    return std::sqrt(3.0) * v.cwiseAbs().maxCoeff();
  };
  bool any_reduced = false;
  for (int a = 0; a < narms; ++a) {
    const auto ai = static_cast<std::size_t>(a);
    const sem::LimitSet& L = lim.arm[ai];
    sem::LimitSet R = lim_r.arm[ai];
    if (tight_.stale > 0.0) R = sem::stricter(R, pol.limits);
    any_reduced = any_reduced || lim.reduced[ai] || tight_.reduced > 0.0 || tight_.stale > 0.0;
    const ArmContext& aw = ctx.arms[ai];
    // the points: the TCP (and the held object's vertex farthest from it), the elbow, the masses
    const WeightedPoint tcp_pt{aw.tcp_link, tcp_p[ai], 1.0};
    const WeightedPoint elbow_pt{2, aw.dof > 2 ? aw.data->p[2] : Vec3::Zero(), 1.0};
    std::array<WeightedPoint, 16> mass_pts{};
    int np = 0;
    for (int j = 0; j < aw.dof && np < 15; ++j) mass_pts[static_cast<std::size_t>(np++)] = {j, aw.data->com[static_cast<std::size_t>(j)], aw.model->compiled(j).mass};
    const int held = scene.held_object[ai];
    const bool holds = held >= 0 && held < scene.num_objects();
    if (holds && scene.objects()[static_cast<std::size_t>(held)].mass_kg > 0.0)
      mass_pts[static_cast<std::size_t>(np++)] = {aw.tcp_link, tcp_p[ai], scene.objects()[static_cast<std::size_t>(held)].mass_kg};
    WeightedPoint far_pt = tcp_pt;
    if (holds && tight_.stale > 0.0) {
      const geometry::ConvexPolytope& shape = scene.objects()[static_cast<std::size_t>(held)].shape;
      double best = 0.0;
      for (int v = 0; v < shape.num_vertices(); ++v)
        if (shape.vertex(v).squaredNorm() > best) {
          best = shape.vertex(v).squaredNorm();
          far_pt.p = tcp_pose_[ai] * shape.vertex(v);
        }
    }
    const std::span<const WeightedPoint> tcp_span(&tcp_pt, 1), elbow_span(&elbow_pt, 1), far_span(&far_pt, 1),
        mass_span(mass_pts.data(), static_cast<std::size_t>(np));
    std::array<double, 3>& onset = onset_speed_[ai];
    if (tight_.onset) onset = {std::max(box_speed(a, tcp_span), box_speed(a, far_span)), aw.dof > 2 ? box_speed(a, elbow_span) : 0.0, box_speed(a, mass_span)};
    double share = 1.0, share_rate = 0.0;
    const double tcp_to = R.tcp_speed_mps * pol.speed_scale;
    if (std::isfinite(tcp_to)) schedule(onset_start(onset[0], tcp_to), tcp_to, share, share_rate);
    else if (pol.ramp_s > 0.0) schedule(0.0, 0.0, share, share_rate);
    const Bound tcp = bound(L.tcp_speed_mps, R.tcp_speed_mps, onset[0], share, share_rate),
                elbow = bound(L.elbow_speed_mps, R.elbow_speed_mps, onset[1], share, share_rate),
                mom = bound(L.momentum_kgmps, R.momentum_kgmps, onset[2], share, share_rate);
    if (std::isfinite(tcp.allow)) {
      speed_rows(ctx, a, tcp_span, tcp.allow, "tcp_speed_limit", tcp.rate, out, tcp.rule, tcp.policy);
      if (far_pt.p != tcp_pt.p) speed_rows(ctx, a, far_span, tcp.allow, "held_speed_limit", tcp.rate, out, tcp.rule, tcp.policy);
    }
    if (std::isfinite(elbow.allow) && aw.dof > 2)
      speed_rows(ctx, a, elbow_span, elbow.allow, "elbow_speed_limit", elbow.rate, out, elbow.rule, elbow.policy);
    if (std::isfinite(mom.allow))
      speed_rows(ctx, a, mass_span, mom.allow, "momentum_limit", mom.rate, out, mom.rule, mom.policy);
  }
  return any_reduced;
}

// A held object is part of the arm for the table: its lowest vertices may touch the table but not
// be pushed into it (the arm's own capsules have C_env table rows; the object it carries would
// otherwise be driven into the table by a low target). h = z − table + kHeldTableContact: an
// object is grasped from and placed onto the table, so contact (and the 2 mm by which a modelled
// object may sit in it) is allowed, not the clearance the arm keeps.
void SemanticRowBuilder::held_table_rows(const BarrierContext& ctx, const sem::CompiledScene& scene, RowEmitter& out) noexcept {
  const auto objects = scene.objects();
  const int narms = arm_count(ctx);
  const double table = ctx.cell().table_height;
  const bool torque = ctx.level() == FilterLevel::kTorque;
  for (int a = 0; a < narms; ++a) {
    const int held = scene.held_object[static_cast<std::size_t>(a)];
    if (held < 0 || held >= static_cast<int>(objects.size())) continue;
    const ArmContext& aw = ctx.arms[static_cast<std::size_t>(a)];
    const Iso3& T = tcp_pose_[static_cast<std::size_t>(a)];
    const Iso3& Te = aw.ahead->frame[static_cast<std::size_t>(aw.tcp)];
    const geometry::ConvexPolytope& shape = objects[static_cast<std::size_t>(held)].shape;
    held_world_ = shape.transformed(T.linear(), T.translation());
    if (torque) held_world_eps_ = shape.transformed(Te.linear(), Te.translation());
    constexpr int kLowest = 4;
    const std::array<int, kLowest> low = detail::smallest_vertices<kLowest>(held_world_, [](const Vec3& p) { return p.z(); });
    static const char* detail[kLowest] = {" [lowest vertex 1]", " [lowest vertex 2]", " [lowest vertex 3]", " [lowest vertex 4]"};
    auto table_query = [&](const Vec3& p) {
      geometry::DistanceResult r;
      r.distance = p.z() - table;
      r.normal = Vec3::UnitZ();
      r.point_b = p;
      r.point_a = Vec3(p.x(), p.y(), table);
      r.status = geometry::QueryStatus::kOk;
      return r;
    };
    for (int c = 0; c < kLowest; ++c) {
      const int v = low[static_cast<std::size_t>(c)];
      if (v < 0) continue;
      const geometry::DistanceResult re = torque ? table_query(held_world_eps_.vertex(v)) : geometry::DistanceResult{};
      constexpr double kHeldTableContact = 0.002;  // [m]
      distance_row(ctx, table_query(held_world_.vertex(v)), torque ? &re : nullptr, a, aw.tcp_link, 0.0, -kHeldTableContact,
                   held_table_names_[static_cast<std::size_t>(a)].c_str(), detail[c], out, BarrierCategory::kEnvironment);
    }
  }
}

bool SemanticRowBuilder::build(const BarrierContext& ctx, const sem::CompiledScene& scene, double stale_fraction, double stale_rate,
                               const sem::StalePolicy& policy, RowEmitter& out, double scene_age_s, long stale_steps) noexcept {
  scene_age_ = std::isfinite(scene_age_s) ? std::clamp(scene_age_s, 0.0, kMaxExtrapolation) : 0.0;
  const double f = std::isfinite(stale_fraction) ? std::clamp(stale_fraction, 0.0, 1.0) : 1.0;
  const double fr = f < 1.0 && std::isfinite(stale_rate) ? std::max(0.0, stale_rate) : 0.0;
  tight_ = Tightening{};
  // the extra margin, and the growth by what an unseen object may have moved since the capture
  // (age × object speed, capped; an age that is not finite — no scene — counts as the cap)
  const double vo = std::max(0.0, policy.object_speed_mps), cap = std::max(0.0, policy.margin_growth_max_m);
  const double age = scene_age_s >= 0.0 ? scene_age_s : 0.0;  // NaN and negative: 0
  const double growth = std::min(cap, vo * age);
  const double growth_rate = vo * age < cap ? vo : 0.0;
  tight_.margin = (policy.extra_margin_m + growth) * f;
  tight_.margin_rate = (policy.extra_margin_m + growth) * fr + growth_rate * f;
  tight_.stale = f;
  tight_.stale_rate = fr;
  tight_.onset = stale_steps == 1 && f > 0.0;
  tight_.since_onset = stale_steps > 0 ? static_cast<double>(stale_steps - 1) * ctx.period_s : 0.0;
  policy_ = &policy;
  tight_.scale = 1.0 - (1.0 - policy.speed_scale) * f;
  tight_.scale_rate = -(1.0 - policy.speed_scale) * fr;
  if (policy.force_reduced_limits) {
    tight_.reduced = f;
    tight_.reduced_rate = fr;
  }
  const int narms = arm_count(ctx);
  for (int a = 0; a < narms; ++a) {
    const ArmContext& aw = ctx.arms[static_cast<std::size_t>(a)];
    tcp_pose_[static_cast<std::size_t>(a)] = aw.data->frame[static_cast<std::size_t>(aw.tcp)];
  }
  const bool reduced = ur_limit_rows(ctx, scene, out);
  if (ctx.environment().table) held_table_rows(ctx, scene, out);
  held_body_rows(ctx, scene, out);
  for (const sem::CompiledRule& rule : scene.rules()) rule_rows(ctx, scene, rule, out);
  return reduced;
}

}  // namespace semsafe::barriers
