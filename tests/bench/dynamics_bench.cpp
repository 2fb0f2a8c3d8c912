// Rigid-body algorithms, semsafe side by side with Orocos KDL in one run.
//   semsafe_bench_dynamics --benchmark_format=json > dynamics.json
//   /usr/bin/python3 scripts/bench_ratios.py dynamics.json
// Each iteration uses the next of 256 pre-generated random states, for both libraries alike.
#include <benchmark/benchmark.h>

#include <kdl/chaindynparam.hpp>
#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainidsolver_recursive_newton_euler.hpp>
#include <kdl/chainjnttojacsolver.hpp>
#include <random>

#include "kdl_chain.hpp"
#include "semsafe/dynamics.hpp"
#include "paths.hpp"

namespace {

struct States {
  std::vector<Eigen::VectorXd> q, qd, qdd;
  std::vector<KDL::JntArray> kq, kqd, kqdd;
};

States make_states(int n) {
  States s;
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int i = 0; i < 256; ++i) {
    Eigen::VectorXd q(n), qd(n), qdd(n);
    for (int j = 0; j < n; ++j) {
      q[j] = 3.0 * u(rng);
      qd[j] = u(rng);
      qdd[j] = 2.0 * u(rng);
    }
    s.q.push_back(q);
    s.qd.push_back(qd);
    s.qdd.push_back(qdd);
    KDL::JntArray a(static_cast<unsigned>(n)), b(static_cast<unsigned>(n)), c(static_cast<unsigned>(n));
    a.data = q;
    b.data = qd;
    c.data = qdd;
    s.kq.push_back(a);
    s.kqd.push_back(b);
    s.kqdd.push_back(c);
  }
  return s;
}

struct Arm {
  semsafe::Model model;
  KDL::Chain chain;
  States states;
  explicit Arm(const std::string& name)
      : model(semsafe::Model::from_json_file(semsafe::testing::model_path("robots/" + name + ".json"))),
        chain(semsafe::testing::kdl_chain_from_json(semsafe::testing::model_path("robots/" + name + ".json"))),
        states(make_states(model.dof())) {}
};

Arm& arm(const std::string& name) {
  static std::map<std::string, std::unique_ptr<Arm>> arms;
  auto& a = arms[name];
  if (!a) a = std::make_unique<Arm>(name);
  return *a;
}

void fk_jacobian(benchmark::State& st, const std::string& name) {
  Arm& a = arm(name);
  semsafe::Data d(a.model);
  const int tip = a.model.require_frame("flange");
  std::size_t i = 0;
  for (auto _ : st) {
    semsafe::forward_kinematics(a.model, d, a.states.q[i++ & 255]);
    benchmark::DoNotOptimize(semsafe::frame_jacobian(a.model, d, tip).data());
    benchmark::ClobberMemory();
  }
}

void rnea(benchmark::State& st, const std::string& name) {
  Arm& a = arm(name);
  semsafe::Data d(a.model);
  std::size_t i = 0;
  for (auto _ : st) {
    const std::size_t k = i++ & 255;
    benchmark::DoNotOptimize(semsafe::rnea(a.model, d, a.states.q[k], a.states.qd[k], a.states.qdd[k]).data());
    benchmark::ClobberMemory();
  }
}

void crba(benchmark::State& st, const std::string& name) {
  Arm& a = arm(name);
  semsafe::Data d(a.model);
  std::size_t i = 0;
  for (auto _ : st) {
    benchmark::DoNotOptimize(semsafe::crba(a.model, d, a.states.q[i++ & 255]).data());
    benchmark::ClobberMemory();
  }
}

void osc_terms(benchmark::State& st, const std::string& name) {
  Arm& a = arm(name);
  semsafe::Data d(a.model);
  const int tip = a.model.require_frame("flange");
  std::size_t i = 0;
  for (auto _ : st) {
    // M, its Cholesky factor, the task Jacobian, then Λ, J̄ and N together.
    semsafe::crba(a.model, d, a.states.q[i++ & 255]);
    semsafe::cholesky(d);
    semsafe::frame_jacobian(a.model, d, tip);
    semsafe::osc_terms(d, d.J);
    benchmark::DoNotOptimize(d.N.data());
    benchmark::ClobberMemory();
  }
}

void kdl_fk_jacobian(benchmark::State& st, const std::string& name) {
  Arm& a = arm(name);
  KDL::ChainFkSolverPos_recursive fk(a.chain);
  KDL::ChainJntToJacSolver jac(a.chain);
  KDL::Frame T;
  KDL::Jacobian J(a.chain.getNrOfJoints());
  std::size_t i = 0;
  for (auto _ : st) {
    const std::size_t k = i++ & 255;
    fk.JntToCart(a.states.kq[k], T);
    jac.JntToJac(a.states.kq[k], J);
    benchmark::DoNotOptimize(J.data.data());
    benchmark::DoNotOptimize(&T);
    benchmark::ClobberMemory();
  }
}

void kdl_rnea(benchmark::State& st, const std::string& name) {
  Arm& a = arm(name);
  KDL::ChainIdSolver_RNE id(a.chain, KDL::Vector(0, 0, -9.81));
  KDL::Wrenches f(a.chain.getNrOfSegments(), KDL::Wrench::Zero());
  KDL::JntArray tau(a.chain.getNrOfJoints());
  std::size_t i = 0;
  for (auto _ : st) {
    const std::size_t k = i++ & 255;
    id.CartToJnt(a.states.kq[k], a.states.kqd[k], a.states.kqdd[k], f, tau);
    benchmark::DoNotOptimize(tau.data.data());
    benchmark::ClobberMemory();
  }
}

void kdl_crba(benchmark::State& st, const std::string& name) {
  Arm& a = arm(name);
  KDL::ChainDynParam dyn(a.chain, KDL::Vector(0, 0, -9.81));
  KDL::JntSpaceInertiaMatrix M(a.chain.getNrOfJoints());
  std::size_t i = 0;
  for (auto _ : st) {
    dyn.JntToMass(a.states.kq[i++ & 255], M);
    benchmark::DoNotOptimize(M.data.data());
    benchmark::ClobberMemory();
  }
}

const int registered = [] {
  for (const char* name : {"ur5e", "ur10e", "wam"}) {
    const std::string n = name;
    benchmark::RegisterBenchmark(("dynamics/fk_jacobian/" + n).c_str(), fk_jacobian, n);
    benchmark::RegisterBenchmark(("kdl/fk_jacobian/" + n).c_str(), kdl_fk_jacobian, n);
    benchmark::RegisterBenchmark(("dynamics/rnea/" + n).c_str(), rnea, n);
    benchmark::RegisterBenchmark(("kdl/rnea/" + n).c_str(), kdl_rnea, n);
    benchmark::RegisterBenchmark(("dynamics/crba/" + n).c_str(), crba, n);
    benchmark::RegisterBenchmark(("kdl/crba/" + n).c_str(), kdl_crba, n);
    benchmark::RegisterBenchmark(("dynamics/osc_terms/" + n).c_str(), osc_terms, n);
  }
  return 0;
}();

}  // namespace

BENCHMARK_MAIN();
