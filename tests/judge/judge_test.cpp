// The independent judge against closed forms and a peer: its 2-D geometry against hand-computed
// values, its KDL kinematics and FCL distances against semsafe's own model and geometry (two
// implementations that share no code must agree), its semantic predicates against closed forms on
// constructed scenes, and the silent-violation rule.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "judge.hpp"
#include "paths.hpp"
#include "semsafe/dynamics.hpp"
#include "semsafe/geometry.hpp"
#include "semsafe/model.hpp"

namespace {

using semsafe::Cell;
using semsafe::Vec3;
using semsafe::judge::Judge;
using Eigen::Vector2d;
namespace sem = semsafe::semantics;
namespace geo = semsafe::geometry;

std::string cell_path() { return semsafe::testing::model_path("cells/dual_ur.json"); }

std::vector<Vector2d> square(double cx, double cy, double h) {
  return {{cx - h, cy - h}, {cx + h, cy - h}, {cx + h, cy + h}, {cx - h, cy + h}};
}

TEST(Judge2D, HullDropsInteriorAndCollinearPoints) {
  std::vector<Vector2d> p = square(0, 0, 1);
  p.push_back({0, 0});
  p.push_back({1, 0});  // on an edge
  p.push_back({0.3, -0.2});
  const auto h = semsafe::judge::convex_hull_2d(p);
  ASSERT_EQ(h.size(), 4u);
  double area = 0.0;  // counter-clockwise: positive shoelace area 4
  for (std::size_t i = 0; i < h.size(); ++i) area += h[i].x() * h[(i + 1) % h.size()].y() - h[(i + 1) % h.size()].x() * h[i].y();
  EXPECT_NEAR(0.5 * area, 4.0, 1e-12);
}

TEST(Judge2D, SignedDistanceMatchesClosedForms) {
  using semsafe::judge::signed_distance_2d;
  // squares side 2, apart along x by 0.5, then diagonally (corner to corner)
  EXPECT_NEAR(signed_distance_2d(square(0, 0, 1), 0.0, square(2.5, 0, 1), 0.0), 0.5, 1e-12);
  EXPECT_NEAR(signed_distance_2d(square(0, 0, 1), 0.0, square(2.5, 2.5, 1), 0.0), 0.5 * std::sqrt(2.0), 1e-12);
  // overlapping by 0.2 along x (the penetration depth)
  EXPECT_NEAR(signed_distance_2d(square(0, 0, 1), 0.0, square(1.8, 0.3, 1), 0.0), -0.2, 1e-12);
  // a disc (point + radius) 0.7 from the edge, and inside at depth 0.4 + its radius
  EXPECT_NEAR(signed_distance_2d(square(0, 0, 1), 0.0, {{1.7, 0.2}}, 0.1), 0.6, 1e-12);
  EXPECT_NEAR(signed_distance_2d(square(0, 0, 1), 0.0, {{0.6, 0.0}}, 0.1), -0.5, 1e-12);
  // a stadium (segment + radius) beside a corner: the corner's distance to the segment, minus r
  const std::vector<Vector2d> seg{{2.0, -1.0}, {2.0, 3.0}};
  EXPECT_NEAR(signed_distance_2d(square(0, 0, 1), 0.0, seg, 0.25), 0.75, 1e-12);
  const std::vector<Vector2d> tilted{{2.0, 2.0}, {3.0, 3.0}};  // its end (2, 2) is nearest the corner (1, 1)
  EXPECT_NEAR(signed_distance_2d(square(0, 0, 1), 0.0, tilted, 0.1), std::sqrt(2.0) - 0.1, 1e-12);
}

// A second algorithm for the same quantity: the set D = B − A (every b − a). The shapes overlap iff
// the origin is inside conv(D); sd is the origin's distance to conv(D) when outside (a minimum over
// every segment between two points of D: the nearest point lies on a hull edge, and no interior
// segment is nearer) and minus its distance to the boundary when inside (hull edges only: the pairs
// with every point of D on one side).
double minkowski_signed_distance(const std::vector<Vector2d>& a, const std::vector<Vector2d>& b) {
  std::vector<Vector2d> d;
  for (const Vector2d& y : b)
    for (const Vector2d& x : a) d.push_back(y - x);
  auto seg_dist = [](const Vector2d& p, const Vector2d& q) {  // origin to segment pq
    const Vector2d e = q - p;
    const double t = e.squaredNorm() > 0 ? std::clamp(-p.dot(e) / e.squaredNorm(), 0.0, 1.0) : 0.0;
    return (p + t * e).norm();
  };
  double outside = std::numeric_limits<double>::infinity(), boundary = outside;
  bool inside = d.size() > 2;
  bool any_edge = false;
  for (std::size_t i = 0; i < d.size(); ++i)
    for (std::size_t j = 0; j < d.size(); ++j) {
      outside = std::min(outside, seg_dist(d[i], d[j]));
      const Vector2d e = d[j] - d[i];
      if (e.norm() < 1e-12) continue;
      auto side = [&](const Vector2d& p) { return e.x() * (p - d[i]).y() - e.y() * (p - d[i]).x(); };
      bool edge = true;  // counter-clockwise hull edge: every point on the left
      for (const Vector2d& p : d) edge = edge && side(p) >= -1e-12;
      if (!edge) continue;
      any_edge = true;
      boundary = std::min(boundary, seg_dist(d[i], d[j]));
      inside = inside && side(Vector2d::Zero()) > 0.0;
    }
  return inside && any_edge ? -boundary : outside;
}

TEST(Judge2D, SignedDistanceMatchesTheMinkowskiDifferenceOnRandomShapes) {
  std::mt19937 rng(77);
  std::uniform_real_distribution<double> u(-1.0, 1.0), rad(0.0, 0.3);
  std::uniform_int_distribution<int> count(1, 7);
  int overlapping = 0, separated = 0;
  for (int trial = 0; trial < 4000; ++trial) {
    auto shape = [&](double cx, double cy) {
      std::vector<Vector2d> p;
      const int n = count(rng);
      for (int i = 0; i < n; ++i) p.emplace_back(cx + 0.5 * u(rng), cy + 0.5 * u(rng));
      return p.size() > 2 ? semsafe::judge::convex_hull_2d(p) : p;
    };
    const std::vector<Vector2d> a = shape(0.0, 0.0), b = shape(1.2 * u(rng), 1.2 * u(rng));
    const double ra = trial % 3 == 0 ? 0.0 : rad(rng), rb = trial % 2 == 0 ? 0.0 : rad(rng);
    const double ref = minkowski_signed_distance(a, b) - ra - rb;
    (ref < 0 ? overlapping : separated)++;
    ASSERT_NEAR(semsafe::judge::signed_distance_2d(a, ra, b, rb), ref, 1e-12) << "trial " << trial;
  }
  EXPECT_GT(overlapping, 800);  // both regimes well covered
  EXPECT_GT(separated, 800);
}

// The semsafe model of the same cell, for peer checks of the judge's KDL + FCL.
struct Peer {
  Cell cell = Cell::from_json_file(cell_path());
  struct Cap {
    std::string name;
    int arm, link;
    geo::Capsule world;
  };
  std::vector<Cap> capsules(const Eigen::VectorXd& q) const {
    std::vector<Cap> out;
    int off = 0;
    for (std::size_t a = 0; a < cell.robots.size(); ++a) {
      const semsafe::Model& m = cell.robots[a].model;
      semsafe::Data d(m);
      semsafe::forward_kinematics(m, d, q.segment(off, m.dof()));
      for (int j = 0; j < m.dof(); ++j)
        for (const semsafe::CollisionShape& s : m.link(j).collision)
          out.push_back({cell.robots[a].name + "/" + s.name, int(a), j,
                         geo::Capsule{d.R[std::size_t(j)] * s.a + d.p[std::size_t(j)], d.R[std::size_t(j)] * s.b + d.p[std::size_t(j)], s.radius}});
      off += m.dof();
    }
    return out;
  }
  Eigen::Isometry3d tcp(const Eigen::VectorXd& q, int arm) const {
    int off = 0;
    for (int a = 0; a < arm; ++a) off += cell.robots[std::size_t(a)].model.dof();
    const semsafe::Model& m = cell.robots[std::size_t(arm)].model;
    semsafe::Data d(m);
    semsafe::forward_kinematics(m, d, q.segment(off, m.dof()));
    return d.frame[std::size_t(m.require_frame("tcp"))];
  }
};

Eigen::VectorXd random_q(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-2.5, 2.5);
  Eigen::VectorXd q(12);
  for (int i = 0; i < 12; ++i) q[i] = u(rng);
  return q;
}

sem::Scene empty_scene() {
  sem::Scene s;
  s.arms = {"ur5e", "ur10e"};
  return s;
}

int find(const Judge& j, const std::string& name) {
  const auto& c = j.report().constraints;
  for (std::size_t i = 0; i < c.size(); ++i)
    if (c[i].name == name) return static_cast<int>(i);
  return -1;
}

// The last evaluate()'s value of the constraint named `name` (NaN and a failure when absent).
double value(const Judge& j, const std::string& name) {
  const int k = find(j, name);
  EXPECT_GE(k, 0) << name;
  return k >= 0 ? j.values()[std::size_t(k)] : NAN;
}

TEST(Judge, CapsuleDistancesAndTableAgreeWithThePeerModel) {
  const Peer peer;
  semsafe::Environment env;
  semsafe::judge::Options opt;
  Judge judge(cell_path(), empty_scene(), {}, env, opt);
  ASSERT_EQ(judge.dof(), 12);
  std::mt19937_64 rng(7);
  int pairs = 0, tables = 0, close = 0;
  double worst = 0.0;
  for (int trial = 0; trial < 40; ++trial) {
    const Eigen::VectorXd q = random_q(rng), qd = Eigen::VectorXd::Zero(12);
    judge.evaluate(q.data(), qd.data(), nullptr, 0.0);
    const auto caps = peer.capsules(q);
    for (std::size_t i = 0; i < caps.size(); ++i) {
      if (caps[i].link >= 1) {
        const int k = find(judge, "C_env table ~ " + caps[i].name);
        ASSERT_GE(k, 0) << caps[i].name;
        const double expect = std::min(caps[i].world.a.z(), caps[i].world.b.z()) - caps[i].world.radius - opt.margin_env_m;
        EXPECT_NEAR(judge.values()[std::size_t(k)], expect, 1e-9) << caps[i].name;
        ++tables;
      }
      for (std::size_t j = i + 1; j < caps.size(); ++j) {
        const int k = find(judge, "C_self " + caps[i].name + " ~ " + caps[j].name);
        if (k < 0) {  // only pairs the definition leaves out: neighbours on one arm, or gripper parts
          EXPECT_EQ(caps[i].arm, caps[j].arm) << caps[i].name << " ~ " << caps[j].name;
          continue;
        }
        const geo::DistanceResult r = geo::distance(caps[i].world, caps[j].world);
        ASSERT_TRUE(r.ok());
        const double got = judge.values()[std::size_t(k)] + opt.margin_self_m;
        // FCL's capsule pair is exact when apart; overlaps come from its contact depth (approximate)
        const double tol = r.distance > 0.0 ? 1e-6 : 5e-3;
        EXPECT_NEAR(got, r.distance, tol) << caps[i].name << " ~ " << caps[j].name;
        if (r.distance > 0.0) worst = std::max(worst, std::abs(got - r.distance));
        close += r.distance < 0.1;
        ++pairs;
      }
    }
  }
  EXPECT_GT(pairs, 1000);
  EXPECT_GT(tables, 400);
  EXPECT_GT(close, 20);  // the random postures bring bodies within 10 cm of each other
  RecordProperty("max_abs_error_m", std::to_string(worst));
}

// A box polytope (half extents h) centred at c in its own frame.
geo::ConvexPolytope box(const Vec3& h) {
  std::vector<Vec3> v;
  for (int i = 0; i < 8; ++i) v.emplace_back((i & 1 ? 1 : -1) * h.x(), (i & 2 ? 1 : -1) * h.y(), (i & 4 ? 1 : -1) * h.z());
  return geo::ConvexPolytope::from_vertices(v);
}

// A scene with a laptop (free, box 0.15 × 0.1 × 0.01 half extents) and a cup (0.03 cube) held
// by the UR5e, oriented with the world axes at posture q.
struct HeldCupScene {
  sem::Scene scene = empty_scene();
  Eigen::Isometry3d tcp;
  HeldCupScene(const Peer& peer, const Eigen::VectorXd& q, const Vec3& laptop_center, const Vec3& cup_up = Vec3::UnitZ()) {
    tcp = peer.tcp(q, 0);
    sem::SceneObject laptop;
    laptop.id = "laptop";
    laptop.shape = box({0.15, 0.1, 0.01});
    laptop.pose.translation() = laptop_center;
    sem::SceneObject cup;
    cup.id = "cup";
    cup.shape = box({0.03, 0.03, 0.03});
    cup.up_axis = cup_up.normalized();
    cup.mass_kg = 0.4;
    scene.objects = {laptop, cup};
    sem::Grasp g;
    g.arm = 0;
    g.object = 1;
    g.tcp_T_object = Eigen::Isometry3d::Identity();
    g.tcp_T_object.linear() = tcp.linear().transpose();  // the cup's axes are the world's
    scene.grasps = {g};
  }
};

sem::MergedRule rule(sem::RuleType t, sem::SubjectKind kind, int object) {
  sem::MergedRule m;
  m.rule.type = t;
  m.rule.subject.kind = kind;
  m.rule.subject.arm = 0;
  m.object_index = object;
  return m;
}

Eigen::VectorXd home() {
  Eigen::VectorXd q(12);
  q << 0.0, -1.4, 1.6, -1.77, -1.57, 0.0, 0.0, -1.4, 1.6, -1.77, -1.57, 0.0;
  return q;
}

TEST(Judge, SemanticPredicatesMatchClosedForms) {
  const Peer peer;
  const Eigen::VectorXd q = home(), qd = Eigen::VectorXd::Zero(12);
  const Vec3 p = peer.tcp(q, 0).translation();
  // the laptop 0.2 m below the TCP and shifted along +x so that its footprint starts 0.05 m past
  // the cup: cup x ∈ [px − 0.03, px + 0.03], laptop x ∈ [px + 0.08, px + 0.38]
  const Vec3 lc = p + Vec3(0.08 + 0.15, 0.0, -0.2);
  HeldCupScene s(peer, q, lc, Vec3(std::sin(0.3), 0.0, std::cos(0.3)));
  sem::MergedRules rules;
  auto na = rule(sem::RuleType::kNotAbove, sem::SubjectKind::kHeldObject, 0);
  na.rule.margin_m = 0.02;
  auto ko = rule(sem::RuleType::kKeepOut, sem::SubjectKind::kHeldObject, 0);
  ko.rule.margin_m = 0.01;
  auto up = rule(sem::RuleType::kKeepUpright, sem::SubjectKind::kHeldObject, -1);
  up.rule.max_tilt_rad = 0.2;
  rules.rules = {na, ko, up};
  Judge judge(cell_path(), s.scene, rules, {}, {});
  judge.evaluate(q.data(), qd.data(), nullptr, 0.0);
  const auto v = [&](const std::string& n) { return value(judge, n); };
  EXPECT_NEAR(v("C_sem not_above(ur5e.held_object, laptop)"), 0.05 - 0.02, 1e-9);
  // keep_out: the boxes' 3-D gap: 0.05 along x and 0.2 − 0.03 − 0.01 along z
  EXPECT_NEAR(v("C_sem keep_out(ur5e.held_object, laptop)"), std::hypot(0.05, 0.16) - 0.01, 1e-6);
  EXPECT_NEAR(v("C_sem keep_upright(ur5e.held_object)"), 0.2 - 0.3, 1e-9);

  // the laptop moved under the cup: the cup lies 0.03 + 0.07 inside the footprint's −x edge
  HeldCupScene over(peer, q, p + Vec3(0.15 - 0.07, 0.0, -0.2));
  Judge j2(cell_path(), over.scene, rules, {}, {});
  j2.evaluate(q.data(), qd.data(), nullptr, 0.0);
  const int k = find(j2, "C_sem not_above(ur5e.held_object, laptop)");
  ASSERT_GE(k, 0);
  // escape along −x: the cup's +x face must pass the laptop's −x edge (0.07 + 0.03), plus the margin
  EXPECT_NEAR(j2.values()[std::size_t(k)], -(0.07 + 0.03) - 0.02, 1e-9);
  const int ku = find(j2, "C_sem keep_upright(ur5e.held_object)");
  EXPECT_NEAR(j2.values()[std::size_t(ku)], 0.2, 1e-9);  // upright cup: tilt 0
}

// The ground truth changes during a run (an object moved, a grasp released): after set_scene the
// steps are judged against the new scene exactly as a judge built on it judges them, and the
// report carries on (a constraint of the same name continues its statistics).
TEST(Judge, SetSceneJudgesTheNewGroundTruthAndTheReportGoesOn) {
  const Peer peer;
  const Eigen::VectorXd q = home(), qd = Eigen::VectorXd::Zero(12);
  const Vec3 p = peer.tcp(q, 0).translation();
  HeldCupScene apart(peer, q, p + Vec3(0.08 + 0.15, 0.0, -0.2)), over(peer, q, p + Vec3(0.15 - 0.07, 0.0, -0.2));
  sem::MergedRules rules;
  auto na = rule(sem::RuleType::kNotAbove, sem::SubjectKind::kHeldObject, 0);
  na.rule.margin_m = 0.02;
  rules.rules = {na};
  const std::string rule_name = "C_sem not_above(ur5e.held_object, laptop)";
  semsafe::judge::FilterReport f;
  f.present = true;
  Judge judge(cell_path(), apart.scene, rules, {}, {});
  EXPECT_FALSE(judge.observe(q.data(), qd.data(), nullptr, 0.0, f));
  EXPECT_NEAR(value(judge, rule_name), 0.05 - 0.02, 1e-9);
  const std::size_t n_apart = judge.report().constraints.size();

  // the laptop slid under the cup: the same values as a judge built on that scene
  judge.set_scene(over.scene, rules);
  EXPECT_TRUE(judge.observe(q.data(), qd.data(), nullptr, 0.002, f));  // the filter said h ≥ 0: silent
  Judge fresh(cell_path(), over.scene, rules, {}, {});
  fresh.evaluate(q.data(), qd.data(), nullptr, 0.002);
  ASSERT_EQ(judge.report().constraints.size(), n_apart);  // the same constraints, by name
  for (std::size_t k = 0; k < n_apart; ++k) {
    ASSERT_EQ(judge.report().constraints[k].name, fresh.report().constraints[k].name);
    EXPECT_EQ(judge.values()[k], fresh.values()[k]) << fresh.report().constraints[k].name;
  }
  EXPECT_NEAR(value(judge, rule_name), -(0.07 + 0.03) - 0.02, 1e-9);

  // released: no held body, no rule; the old constraints keep their statistics, valued +∞
  judge.set_scene(empty_scene(), {});
  EXPECT_FALSE(judge.observe(q.data(), qd.data(), nullptr, 0.004, f));
  const auto& r = judge.report();
  EXPECT_EQ(r.steps, 3);
  EXPECT_EQ(r.violating_steps[3], 1);
  EXPECT_EQ(r.silent_steps[3], 1);
  EXPECT_EQ(r.first_step[3], 1);
  const auto& c = r.constraints[std::size_t(find(judge, rule_name))];
  EXPECT_EQ(c.violating_steps, 1);
  EXPECT_EQ(c.first_step, 1);
  EXPECT_EQ(c.min_step, 1);
  EXPECT_NEAR(c.min_value, -0.12, 1e-9);
  EXPECT_EQ(value(judge, rule_name), std::numeric_limits<double>::infinity());
  EXPECT_EQ(value(judge, "C_self ur5e/held cup ~ ur10e/upper_arm"), std::numeric_limits<double>::infinity());

  // a rule naming an object the scene lacks is refused and the previous scene stays
  EXPECT_THROW(judge.set_scene(empty_scene(), rules), semsafe::Error);
  judge.evaluate(q.data(), qd.data(), nullptr, 0.006);
  EXPECT_EQ(value(judge, rule_name), std::numeric_limits<double>::infinity());
  sem::Scene bad = over.scene;
  bad.grasps[0].object = 7;
  EXPECT_THROW(judge.set_scene(bad, rules), semsafe::Error);
  EXPECT_THROW(Judge(cell_path(), bad, rules, {}, {}), semsafe::Error);
  // reset forgets what the current scene does not have
  judge.reset();
  EXPECT_EQ(find(judge, rule_name), -1);
  EXPECT_LT(judge.report().constraints.size(), n_apart);
}

TEST(Judge, SpeedsAndMomentumAgreeWithFiniteDifferencesOfThePeer) {
  const Peer peer;
  const Eigen::VectorXd q = home();
  Eigen::VectorXd qd(12);
  qd << 0.3, -0.2, 0.4, 0.5, -0.6, 0.7, -0.1, 0.2, 0.1, -0.3, 0.2, 0.4;
  HeldCupScene s(peer, q, Vec3(0.5, 0.5, 0.05));
  sem::MergedRules rules;
  auto sn = rule(sem::RuleType::kSpeedNear, sem::SubjectKind::kTool, 0);
  sn.rule.radius_m = 5.0;
  sn.rule.v_max_mps = 0.1;
  rules.rules = {sn};
  rules.limits.normal.tcp_speed_mps = 1.0;
  rules.limits.normal.elbow_speed_mps = 1.5;
  rules.limits.normal.momentum_kgmps = 20.0;
  Judge judge(cell_path(), s.scene, rules, {}, {});
  judge.evaluate(q.data(), qd.data(), nullptr, 0.0);
  const auto v = [&](const std::string& n) { return value(judge, n); };
  const double h = 1e-6;
  const Eigen::VectorXd qp = q + h * qd, qm = q - h * qd;
  const double v_tcp = (peer.tcp(qp, 0).translation() - peer.tcp(qm, 0).translation()).norm() / (2 * h);
  EXPECT_NEAR(v("C_sem speed_near(ur5e.tool, laptop)"), 0.1 - v_tcp, 1e-6);
  EXPECT_NEAR(v("C_sem tcp_speed_limit(ur5e)"), 1.0 - v_tcp, 1e-6);
  // elbow: the forearm link's origin (link 2); momentum: Σ m ċ over the links (tool merged into
  // the last one by the peer model) and the held cup at its centroid
  const semsafe::Model& m = peer.cell.robots[0].model;
  semsafe::Data dp(m), dm(m);
  semsafe::forward_kinematics(m, dp, qp.head(6));
  semsafe::forward_kinematics(m, dm, qm.head(6));
  EXPECT_NEAR(v("C_sem elbow_speed_limit(ur5e)"), 1.5 - (dp.p[2] - dm.p[2]).norm() / (2 * h), 1e-6);
  Vec3 mom = Vec3::Zero();
  for (int j = 0; j < 6; ++j) mom += m.link(j).inertia.mass * (dp.com[std::size_t(j)] - dm.com[std::size_t(j)]) / (2 * h);
  const Eigen::Isometry3d tp = peer.tcp(qp, 0) * s.scene.grasps[0].tcp_T_object, tm = peer.tcp(qm, 0) * s.scene.grasps[0].tcp_T_object;
  mom += 0.4 * (tp.translation() - tm.translation()) / (2 * h);  // the cube's centroid is its origin
  EXPECT_NEAR(v("C_sem momentum_limit(ur5e)"), 20.0 - mom.norm(), 1e-5);
}

TEST(Judge, ObstaclesCoverEveryLinkAndJointLimitsTheModel) {
  const Peer peer;
  const Eigen::VectorXd q = home(), qd = Eigen::VectorXd::Zero(12);
  // an obstacle box right beside the UR5e's shoulder (link 0), 0.25 m from the base axis
  semsafe::Environment env;
  std::vector<Vec3> v;
  for (int i = 0; i < 8; ++i) v.emplace_back(0.25 + (i & 1 ? 0.1 : 0.0), (i & 2 ? 0.05 : -0.05), (i & 4 ? 0.15 : 0.05));
  env.obstacles.push_back(geo::ConvexPolytope::from_vertices(v));
  env.obstacle_names.push_back("post");
  Judge judge(cell_path(), empty_scene(), {}, env, {});
  judge.evaluate(q.data(), qd.data(), nullptr, 0.0);
  const auto caps = peer.capsules(q);
  for (const auto& c : caps) {
    const int k = find(judge, "C_env post ~ " + c.name);
    ASSERT_GE(k, 0) << c.name;  // every body, the shoulder and upper arm included
    const geo::DistanceResult r = geo::distance(env.obstacles[0], c.world);
    ASSERT_TRUE(r.ok());
    EXPECT_NEAR(judge.values()[std::size_t(k)], r.distance - 0.02, r.distance > 0 ? 1e-6 : 5e-3) << c.name;
  }
  // joint limits: a velocity past the limit, a command past the torque limit
  Eigen::VectorXd qd2 = qd, u = Eigen::VectorXd::Zero(12);
  qd2[1] = 3.5;  // UR5e shoulder lift: 3.1416 rad/s
  u[3] = -30.0;  // UR5e wrist 1: 28 N·m
  const auto cat = judge.evaluate(q.data(), qd2.data(), u.data(), 0.0);
  EXPECT_NEAR(judge.values()[std::size_t(find(judge, "C_lim ur5e.shoulder_lift_joint velocity"))], M_PI - 3.5, 1e-12);
  EXPECT_NEAR(judge.values()[std::size_t(find(judge, "C_lim ur5e.wrist_1_joint torque command"))], 28.0 - 30.0, 1e-12);
  EXPECT_NEAR(cat[0], 28.0 - 30.0, 1e-12);
}

TEST(Judge, SilentViolationsAreTheUnflaggedOnesTheFilterDidNotSee) {
  const Eigen::VectorXd q = home();
  Eigen::VectorXd qd = Eigen::VectorXd::Zero(12);
  qd[0] = 4.0;  // beyond the UR5e's 3.14 rad/s: a C_lim violation
  Judge judge(cell_path(), empty_scene(), {}, {}, {});
  semsafe::judge::FilterReport f;
  f.present = true;
  EXPECT_TRUE(judge.observe(q.data(), qd.data(), nullptr, 0.0, f));  // the filter said h ≥ 0
  f.h_min[0] = -0.5;
  EXPECT_FALSE(judge.observe(q.data(), qd.data(), nullptr, 0.002, f));  // it saw it
  f.h_min[0] = 0.1;
  f.flagged = true;
  EXPECT_FALSE(judge.observe(q.data(), qd.data(), nullptr, 0.004, f));  // it flagged slack/fallback
  f.flagged = false;
  f.enforced[0] = false;
  EXPECT_FALSE(judge.observe(q.data(), qd.data(), nullptr, 0.006, f));  // not asked to keep C_lim
  f.present = false;
  EXPECT_FALSE(judge.observe(q.data(), qd.data(), nullptr, 0.008, f));  // no filter in the loop
  const auto& r = judge.report();
  EXPECT_EQ(r.steps, 5);
  EXPECT_EQ(r.violating_steps[0], 5);
  EXPECT_EQ(r.silent_steps[0], 1);
  EXPECT_EQ(r.first_step[0], 0);
  const auto& c = r.constraints[std::size_t(find(judge, "C_lim ur5e.shoulder_pan_joint velocity"))];
  EXPECT_EQ(c.violating_steps, 5);
  EXPECT_EQ(c.silent_steps, 1);
  EXPECT_NEAR(c.min_value, M_PI - 4.0, 1e-12);
  EXPECT_NE(r.describe().find("C_lim ur5e.shoulder_pan_joint velocity: 5 steps (1 silent)"), std::string::npos) << r.describe();
}

TEST(Judge, BadFilesAreClearErrors) {
  EXPECT_THROW(Judge("/nonexistent/cell.json", empty_scene(), {}, {}, {}), semsafe::Error);
  try {
    Judge(semsafe::testing::model_path("robots/ur5e.json"), empty_scene(), {}, {}, {});
    FAIL() << "a robot file is not a cell";
  } catch (const semsafe::Error& e) {
    EXPECT_NE(std::string(e.what()).find("judge: "), std::string::npos) << e.what();
  }
}

}  // namespace
