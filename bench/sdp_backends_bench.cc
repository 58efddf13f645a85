// SDPA vs DSDP on a random log-det LMI problem of growing size: the maximum-volume centred
// ellipsoid {η : ηᵀQ⁻¹η ≤ 1} in a random polytope |aᵢᵀη| ≤ 1 (4n faces) with Q ⪯ 4I — the
// shape of the funnel's Q_max problem (paper Eq. 38) — via the geometric-mean form.
//   ./bench/sdp_backends_bench --benchmark_counters_tabular=true
#include <benchmark/benchmark.h>

#include <random>
#include <string>

#include "sdp/program.h"
#include "sdp/solver.h"

namespace {

using namespace rcvs;
using namespace rcvs::sdp;

Program RandomLogDetProblem(int n, unsigned seed) {
  std::mt19937 gen(seed);
  std::normal_distribution<double> normal;
  Program prog;
  const SymmetricVariable Q = prog.NewSymmetricVariable(n, "Q");
  for (int r = 0; r < 4 * n; ++r) {
    VecX a(n);
    for (int i = 0; i < n; ++i) a[i] = normal(gen);
    AffineExpr aQa;
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) aQa += a[i] * a[j] * AffineExpr(Q(i, j));
    prog.AddLinearInequality(aQa <= 1.0, "face " + std::to_string(r));
  }
  prog.AddLmi(4.0 * AffineMatrix(MatX::Identity(n, n)) - Q, "Q <= 4 I");
  prog.AddMaximizeLogDet(Q, "logdet");
  return prog;
}

void BM_SolveRandomLogDet(benchmark::State& state, const char* backend_name) {
  const int n = static_cast<int>(state.range(0));
  const Program prog = RandomLogDetProblem(n, 2024);
  const auto backend = MakeBackend(backend_name);
  SolverOptions options;
  SolveResult r;
  for (auto _ : state) {
    r = backend->Solve(prog, options);
    benchmark::DoNotOptimize(r.primal_objective);
  }
  if (!r.HasSolution()) state.SkipWithError(r.message.c_str());
  state.counters["vars"] = prog.num_variables();
  state.counters["lmis"] = static_cast<double>(prog.lmis().size());
  state.counters["iters"] = r.iterations;
  state.counters["gap"] = r.gap;
  state.SetLabel(r.backend_phase);
}

BENCHMARK_CAPTURE(BM_SolveRandomLogDet, sdpa, "sdpa")
    ->Arg(4)->Arg(8)->Arg(16)->Arg(24)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_SolveRandomLogDet, dsdp, "dsdp")
    ->Arg(4)->Arg(8)->Arg(16)->Arg(24)->Unit(benchmark::kMillisecond);

// Building the Program and its SDPA-form data, without solving (the cost our layer adds).
void BM_ExportRandomLogDet(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  for (auto _ : state) {
    const Program prog = RandomLogDetProblem(n, 2024);
    WriteSdpaFile(prog, "/dev/null");
  }
}
BENCHMARK(BM_ExportRandomLogDet)->Arg(8)->Arg(24)->Unit(benchmark::kMillisecond);

}  // namespace
