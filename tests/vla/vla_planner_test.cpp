// The Eigen planner (semsafe_vla) against torch: the fixture tests/vla/data/planner_fixture.json holds
// inputs and the torch (float64) outputs of the committed weights vla/weights/planner.json, written
// by the training command; test_models.py checks that torch still reproduces the fixture.
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "semsafe_vla/planner.hpp"

namespace {

Eigen::MatrixXd mat(const nlohmann::json& j) {
  Eigen::MatrixXd m(static_cast<Eigen::Index>(j.size()), static_cast<Eigen::Index>(j[0].size()));
  for (std::size_t i = 0; i < j.size(); ++i)
    for (std::size_t k = 0; k < j[i].size(); ++k) m(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(k)) = j[i][k].get<double>();
  return m;
}

Eigen::VectorXd vec(const nlohmann::json& j) {
  Eigen::VectorXd v(static_cast<Eigen::Index>(j.size()));
  for (std::size_t i = 0; i < j.size(); ++i) v(static_cast<Eigen::Index>(i)) = j[i].get<double>();
  return v;
}

const semsafe_vla::Planner& planner() {
  static const semsafe_vla::Planner p = semsafe_vla::Planner::load(SEMSAFE_VLA_WEIGHTS);
  return p;
}

TEST(VlaPlanner, MatchesTorchOnTheFixture) {
  std::ifstream f(SEMSAFE_VLA_FIXTURE);
  ASSERT_TRUE(f) << SEMSAFE_VLA_FIXTURE;
  const nlohmann::json fx = nlohmann::json::parse(f);
  ASSERT_GE(fx.at("cases").size(), 3u);
  double worst = 0.0;
  for (const auto& c : fx.at("cases")) {
    const auto ids = c.at("ids").get<std::vector<int>>();
    const semsafe_vla::PlannerOutput out = planner().infer(ids, mat(c.at("tokens")), vec(c.at("video")));
    const Eigen::VectorXd fam = vec(c.at("family"));
    const Eigen::MatrixXd role = mat(c.at("role")), arm = mat(c.at("arm"));
    ASSERT_EQ(out.family.size(), fam.size());
    ASSERT_EQ(out.role.rows(), role.rows());
    worst = std::max({worst, (out.family - fam).cwiseAbs().maxCoeff(), (out.role - role).cwiseAbs().maxCoeff(),
                      (out.arm - arm).cwiseAbs().maxCoeff()});
    // the decisions agree too
    Eigen::Index a = 0, b = 0;
    out.family.maxCoeff(&a);
    fam.maxCoeff(&b);
    EXPECT_EQ(a, b);
  }
  EXPECT_LT(worst, 1e-9) << "largest |C++ - torch| over all logits";
  std::printf("largest |Eigen - torch| logit difference: %.3e\n", worst);
}

TEST(VlaPlanner, Tokeniser) {
  const auto& p = planner();
  const auto a = p.encode("Pick UP the cube!");
  const auto b = p.encode("pick up the cube");
  EXPECT_EQ(a, b);
  ASSERT_EQ(a.size(), 4u);
  for (int id : a) EXPECT_GT(id, 0);
  EXPECT_EQ(p.encode("zzqx"), std::vector<int>{0});  // unknown word → <unk>
  EXPECT_EQ(p.encode(""), std::vector<int>{0});
}

TEST(VlaPlanner, BadInputIsAnErrorNotACrash) {
  const auto& p = planner();
  const Eigen::VectorXd v = Eigen::VectorXd::Zero(p.video_dim());
  EXPECT_THROW(p.infer(std::vector<int>{1}, Eigen::MatrixXd::Zero(2, p.token_dim() + 1), v), std::runtime_error);
  EXPECT_THROW(p.infer(std::vector<int>{1}, Eigen::MatrixXd::Zero(0, p.token_dim()), v), std::runtime_error);
  EXPECT_THROW(p.infer(std::vector<int>{1}, Eigen::MatrixXd::Zero(2, p.token_dim()), Eigen::VectorXd::Zero(3)), std::runtime_error);
  Eigen::MatrixXd x = Eigen::MatrixXd::Zero(2, p.token_dim());
  x(1, 3) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(p.infer(std::vector<int>{1}, x, v), std::runtime_error);
  EXPECT_THROW(p.infer(std::vector<int>{100000}, Eigen::MatrixXd::Zero(2, p.token_dim()), v), std::runtime_error);
  EXPECT_THROW(semsafe_vla::Planner::load("/nonexistent/planner.json"), std::runtime_error);
  EXPECT_THROW(semsafe_vla::Planner::load(SEMSAFE_VLA_FIXTURE), std::runtime_error);  // wrong format
  // a token order permutation permutes the per-token outputs (no positional encoding)
  Eigen::MatrixXd t = Eigen::MatrixXd::Random(3, p.token_dim());
  const auto o1 = p.infer(std::vector<int>{1, 2}, t, v);
  Eigen::MatrixXd t2 = t;
  t2.row(0) = t.row(2);
  t2.row(2) = t.row(0);
  const auto o2 = p.infer(std::vector<int>{1, 2}, t2, v);
  EXPECT_LT((o1.role.row(0) - o2.role.row(2)).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((o1.family - o2.family).cwiseAbs().maxCoeff(), 1e-12);
}

}  // namespace
