#include "funnel/gamma_iteration.h"

#include <algorithm>
#include <cmath>

#include "core/log.h"

namespace rcvs {

double FillRatio(const Mat6& Q, const Mat6& bound) {
  double k = INFINITY;
  for (int i = 0; i < 6; ++i) k = std::min(k, std::sqrt(Q(i, i) / bound(i, i)));
  return k;
}

FunnelSynthesis RunGammaIteration(const FunnelProblem& p, const sdp::SolverBackend& backend,
                                  const GammaIterationOptions& opt) {
  Stopwatch clock;
  const auto& syn = p.scenario().synthesis;
  FunnelSynthesis out;
  out.backend = backend.name();
  out.original = ComputeNodeBounds(p, backend, opt.solver);
  spdlog::info("synthesize: Q_max/R_max at {} nodes in {:.2f} s", p.num_nodes(), clock.Seconds());
  QProblemInput in;
  for (const auto& nb : out.original) {
    in.bound.push_back(nb.Q_max);
    in.R_max.push_back(nb.R_max);
  }
  const int m = p.num_nodes() - 1;
  in.gamma.assign(m, 0.0);

  auto record = [&](int it, const QProblemSolution& sol, const MProblemResult* mp, double qs) {
    IterationRecord r;
    r.iteration = it;
    r.gamma = in.gamma;
    r.gamma_max = *std::max_element(in.gamma.begin(), in.gamma.end());
    r.status = std::string(to_string(sol.result.status));
    r.qproblem_seconds = qs;
    r.mproblem_seconds = mp ? mp->seconds : 0.0;
    r.solver_iterations = sol.result.iterations;
    if (sol.ok()) {
      r.kappa = FillRatio(sol.Q[0], in.bound[0]);
      r.kappa_original = FillRatio(sol.Q[0], out.original[0].Q_max);
      r.log_det_Q0 = sol.log_det_Q0;
    } else {
      r.note = sol.message;
    }
    out.history.push_back(r);
    spdlog::info("synthesize: iteration {}: gamma_max {:.3e}, {} , kappa {:.3f} (vs Q_max {:.3f}), log det Q0 {:.3f}, "
                 "Q-problem {:.1f} s ({} it)",
                 it, r.gamma_max, r.status, r.kappa, r.kappa_original, r.log_det_Q0, qs, r.solver_iterations);
  };

  // Steps 2–4: γ = 0, solve, and take the result as the first bound.
  Stopwatch qc;
  QProblemSolution sol = SolveQProblem(p, in, backend, opt.solver);
  record(0, sol, nullptr, qc.Seconds());
  if (!sol.ok()) {
    out.message = "infeasible even without model nonlinearity (gamma = 0): " + sol.message;
    out.seconds = clock.Seconds();
    return out;
  }
  in.bound = sol.Q;
  Progress progress("synthesize", syn.max_iterations);
  for (int it = 1; it <= syn.max_iterations; ++it) {
    MProblemOptions mo;
    mo.samples_per_interval = syn.samples_per_interval;
    mo.threads = opt.threads;
    mo.seed = opt.seed + static_cast<std::uint64_t>(it);
    out.mproblem = SolveMProblem(p, in.bound, mo);
    in.gamma = out.mproblem.gamma;
    for (double& g : in.gamma) g *= syn.gamma_safety_factor;
    Stopwatch qk;
    sol = SolveQProblem(p, in, backend, opt.solver);
    record(it, sol, &out.mproblem, qk.Seconds());
    progress.Update(it);
    if (sol.ok() && out.history.back().kappa >= syn.kappa_tol) {
      out.converged = true;
      out.solution = sol;
      out.bound = in.bound;
      out.message = "converged in " + std::to_string(it) + " iterations (kappa " +
                    std::to_string(out.history.back().kappa) + " >= " + std::to_string(syn.kappa_tol) + ")";
      break;
    }
    // Contract the bound (item 5: Q_max only; Y_max is not defined anywhere).
    for (auto& B : in.bound) B *= syn.contraction;
    if (it == syn.max_iterations) {
      out.message = "did not converge within synthesis.max_iterations = " + std::to_string(syn.max_iterations) +
                    " (last: " + (sol.ok() ? "kappa " + std::to_string(out.history.back().kappa) : sol.message) +
                    "); raise max_iterations, lower kappa_tol, or reduce the perception error";
    }
  }
  out.seconds = clock.Seconds();
  return out;
}

}  // namespace rcvs
