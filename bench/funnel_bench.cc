// Funnel synthesis timings: one Q-problem (γ = 0 on Q_max) at 26, 51 and 101 nodes with
// SDPA and with DSDP, the whole γ-iteration on the default scenario, and M-problem inner solves
// per second (closed form of docs/theory.md § M-problem, 2 threads).
#include <benchmark/benchmark.h>

#include "funnel/gamma_iteration.h"

namespace rcvs {
namespace {

struct Setup {
  Scenario s;
  guidance::NominalTrajectory nom;
  std::unique_ptr<funnel::FunnelProblem> p;
  funnel::QProblemInput in;
  explicit Setup(int nodes) {
    s = DefaultScenario();
    s.horizon.nodes = nodes;
    nom = guidance::SimulateNominal(s);
    p = std::make_unique<funnel::FunnelProblem>(s, nom, errormodel::SyntheticErrorProfile(s, nom));
    const auto bounds = funnel::ComputeNodeBounds(*p, *sdp::MakeSdpaBackend(), {});
    for (const auto& b : bounds) {
      in.bound.push_back(b.Q_max);
      in.R_max.push_back(b.R_max);
    }
    in.gamma.assign(nodes - 1, 0.0);
  }
};

void BM_QProblem(benchmark::State& state, const char* backend_name) {
  const Setup setup(static_cast<int>(state.range(0)));
  const auto backend = sdp::MakeBackend(backend_name);
  sdp::SolverOptions o;
  o.max_iterations = 200;
  for (auto _ : state) {
    const funnel::QProblemSolution sol = funnel::SolveQProblem(*setup.p, setup.in, *backend, o);
    if (!sol.ok()) state.SkipWithError(sol.message.c_str());
    state.counters["log_det_Q0"] = sol.log_det_Q0;
    state.counters["solver_iterations"] = sol.result.iterations;
  }
}
BENCHMARK_CAPTURE(BM_QProblem, sdpa, "sdpa")->Arg(26)->Arg(51)->Arg(101)->Unit(benchmark::kSecond)->Iterations(1);
BENCHMARK_CAPTURE(BM_QProblem, dsdp, "dsdp")->Arg(26)->Arg(51)->Arg(101)->Unit(benchmark::kSecond)->Iterations(1);

void BM_GammaIterationDefault(benchmark::State& state) {
  const Setup setup(26);
  const auto backend = sdp::MakeSdpaBackend();
  funnel::GammaIterationOptions o;
  o.threads = 2;
  for (auto _ : state) {
    const funnel::FunnelSynthesis syn = funnel::RunGammaIteration(*setup.p, *backend, o);
    if (!syn.converged) state.SkipWithError(syn.message.c_str());
    state.counters["iterations"] = static_cast<double>(syn.history.size() - 1);
  }
}
BENCHMARK(BM_GammaIterationDefault)->Unit(benchmark::kSecond)->Iterations(1);

void BM_MProblemInnerSolves(benchmark::State& state) {
  const Setup setup(26);
  funnel::MProblemOptions o;
  o.samples_per_interval = 40000;
  o.threads = static_cast<int>(state.range(0));
  long total = 0;
  for (auto _ : state) {
    const funnel::MProblemResult r = funnel::SolveMProblem(*setup.p, setup.in.bound, o);
    total += r.samples;
    benchmark::DoNotOptimize(r.gamma);
  }
  state.SetItemsProcessed(total);  // items/s = inner solves per second (incl. sampling and g(η))
}
BENCHMARK(BM_MProblemInnerSolves)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace rcvs
