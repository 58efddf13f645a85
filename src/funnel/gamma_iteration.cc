#include "funnel/gamma_iteration.h"

#include <algorithm>
#include <cmath>
#include <exception>

#include "core/eigenvalues.h"
#include "core/error.h"
#include "core/io.h"
#include "core/log.h"
#include "core/parallel.h"
#include "funnel/certificate.h"
#include "funnel/remainder_bound.h"
#include "funnel/terminal_bound.h"
#include "guidance/pointing.h"

namespace rcvs::funnel {

double FillRatio(const Mat6& Q, const Mat6& bound) {
  double k = INFINITY;
  for (int i = 0; i < 6; ++i) k = std::min(k, std::sqrt(Q(i, i) / bound(i, i)));
  return k;
}

namespace {

// The μ of the γ = 0 start (docs/theory.md item 3: μ has a two-sided window, large enough for
// Rα̃ ≤ μλ̃, small enough for μI ⪯ Q_max): synthesis.mu alone, or with synthesis.mu_search its
// multiples μ·2^k, k = −3..3, below λmin(Q_max); empty when none is.
std::vector<double> MuCandidates(const SynthesisConfig& syn, double lam_min_qmax) {
  if (syn.formulation == Formulation::kIss) {
    // The offset budget α (docs/theory.md § Bounded-disturbance form) has a two-sided window
    // too: large enough to pay the offsets, small enough for the decay it adds to the corner.
    if (!syn.offset_budget_search) return {syn.offset_budget_per_s};
    std::vector<double> alphas;
    for (int k = -2; k <= 2; ++k) alphas.push_back(syn.offset_budget_per_s * std::pow(2.0, k));
    return alphas;
  }
  if (!syn.mu_search) return {syn.mu};
  std::vector<double> mus;
  for (int k = -3; k <= 3; ++k) {
    const double mu = syn.mu * std::pow(2.0, k);
    if (mu < lam_min_qmax) mus.push_back(mu);
  }
  return mus;
}

// No μ gave a γ = 0 funnel: the message says why — the control period when the hold cannot be
// proved, else the binding constraint family of the elastic diagnosis (docs/theory.md
// § Infeasibility diagnosis) when the Q-problem was infeasible.
void ExplainInfeasibleStart(const FunnelProblem& p, QProblemInput in, const sdp::SolverBackend& backend,
                            const GammaIterationOptions& opt, const std::vector<double>& mus,
                            const QProblemSolution& last_fail, FunnelSynthesis* out) {
  const auto& syn = p.scenario().synthesis;
  if (!last_fail.constants.hold_failure.empty()) {  // the control period, not the LMIs
    out->message = last_fail.constants.hold_failure;
    return;
  }
  const std::string what =
      "infeasible even without model nonlinearity (gamma = 0)" +
      std::string(syn.formulation == Formulation::kIss ? (syn.offset_budget_search ? " for every alpha tried" : "")
                                                       : (syn.mu_search ? " for every mu tried" : ""));
  out->message = what + ": " + last_fail.message;
  if (last_fail.result.status != sdp::SolveStatus::kInfeasible) return;
  const bool iss = syn.formulation == Formulation::kIss;
  (iss ? in.offset_budget : in.mu) = iss ? syn.offset_budget_per_s : syn.mu;
  out->diagnosis = DiagnoseQProblem(p, in, backend, opt.solver, opt.diagnose_every_mu ? mus : std::vector<double>{});
  out->message = what + (iss ? "; at alpha = " : "; at mu = ") +
                 FormatShort(out->diagnosis->solved ? out->diagnosis->mu : (iss ? syn.offset_budget_per_s : syn.mu)) +
                 (mus.size() > 1 && opt.diagnose_every_mu ? " (the closest to feasible)" : "") + ", " +
                 out->diagnosis->Summary();
}

// "Funnels that shrink" (docs/theory.md § Bounded-disturbance form): the converged funnel has the
// largest entry; the same Q-problem (its bound, on which γ is proved, its γ and constants) is
// solved again for the least certified terminal pointing bound with the entry volume kept at
// synthesis.entry_fraction of that largest one.  The bound θ_nom + g(c₁ + ρ³/3 + ρ²p) is increasing
// in z = c₁² = λmax(W Q̃(tf) Wᵀ) and in r = λmax(Q̃_σσ(tf)) (ρ = σ_s √r); it is minimised through
// its first-order model w_z z + w_r r at the current funnel, re-linearised once.
//
// The tightened funnel is far inside the bound its γ was proved on (near tf by the factor the exit
// shrank), so each of synthesis.exit_refinements rounds moves the bound to B ← θB + (1 − θ)Q̃
// (θ = kExitBoundKeep: between the funnel and the old bound, so it stays inside Q_max and the
// funnel stays strictly inside it), re-proves γ on it (smaller, it is a bound on a smaller set) and
// tightens again.  The previous funnel is feasible for the new problem (smaller γ, inside the new
// bound, the same entry), so a round can only lower the objective; a round that does not solve
// keeps the previous funnel with its own bound and γ.  Each funnel passes the same checks as any
// Q-problem solution (SolveQProblem), and verify re-proves γ on the bound the file records.
constexpr double kExitBoundKeep = 0.25;

void TightenExit(const FunnelProblem& p, const sdp::SolverBackend& backend, const GammaIterationOptions& opt,
                 QProblemInput in, FunnelSynthesis* out) {
  const auto& syn = p.scenario().synthesis;
  const bool iss = syn.formulation == Formulation::kIss;
  in.bound = out->bound;
  in.gamma = out->solution.gamma;
  // d̄'s input: the remainder's offsets on this bound. The solution's `defect` also holds the
  // input channel's share of the error offset, which ComputeQProblemConstants adds again.
  if (iss) in.defect = RemainderOffsets(out->remainder);
  in.entry_floor = syn.entry_fraction * std::exp(out->solution.log_det_Q0 / 6.0);
  const double sigma_s = p.scenario().scaling.sigma_scale;
  const double p_perp = p.nodes().back().sigma_nom.tail<2>().norm();
  Stopwatch clock;
  const double log_det_max = out->solution.log_det_Q0;
  // The first-order model of the bound at the funnel Qf (its terminal node), into `q`.
  auto linearise_at = [&](const Mat6& Qf_tf, QProblemInput* q) {
    const ExitConstraint ex = MakeExitConstraint(p, q->bound.back(), 1.0);
    const double z = std::max(LambdaMax(MatX(ex.W * Qf_tf * ex.W.transpose())), 1e-300);
    const double r = std::max(LambdaMax(Mat3(Qf_tf.topLeftCorner<3, 3>())), 1e-300);
    const double c1 = std::sqrt(z), rho = sigma_s * std::sqrt(r);
    // ∂/∂z of c₁ = √z, ∂/∂r of ρ³/3 + ρ²p (times r); normalised so that the cost is 1 at the
    // current funnel.
    const double wz = c1 / (2.0 * z), wr = (0.5 * rho * rho * rho + rho * rho * p_perp) / r;
    const double unit = wz * z + wr * r;
    q->exit_weight_z = wz * z / unit;
    q->exit_weight_r = wr * r / unit;
    q->exit_scale_z = z;
    q->exit_scale_r = r;
  };
  // A solved tightening becomes the funnel, with the bound and γ it was solved on.
  int solves = 0;
  std::string why;
  auto accept = [&](QProblemSolution tight, const QProblemInput& q, std::vector<RemainderBound> remainder) {
    tight.log_det_Q0 = std::log(tight.Q[0].determinant());
    out->solution = std::move(tight);
    out->bound = q.bound;
    out->remainder = std::move(remainder);
    in = q;
    ++solves;
  };
  // Round 0: linearised at the largest-entry funnel, then once more at that tightening (a
  // re-linearisation that does not solve keeps the first).
  for (int pass = 0; pass < (opt.relinearise_exit ? 2 : 1); ++pass) {
    QProblemInput q = in;
    linearise_at(out->solution.Q.back(), &q);
    QProblemSolution tight = SolveQProblem(p, q, backend, opt.solver);
    if (!tight.ok()) {
      why = tight.message;
      break;
    }
    accept(std::move(tight), q, out->remainder);
  }
  // Refinements: γ re-proved on a bound between the funnel and the previous bound; the model's
  // weights kept (the previous funnel stays feasible, so the objective cannot rise).
  int rounds = 0;
  for (int round = 1; round <= syn.exit_refinements && solves > 0; ++round) {
    QProblemInput q = in;
    for (size_t k = 1; k < q.bound.size(); ++k)
      q.bound[k] = kExitBoundKeep * in.bound[k] + (1.0 - kExitBoundKeep) * out->solution.Q[k];
    std::vector<RemainderBound> remainder = RigorousRemainderBound(p, q.bound, iss ? 0.0 : q.mu);
    q.gamma.clear();
    for (const RemainderBound& rb : remainder) q.gamma.push_back(rb.gamma);
    // The offset d̄ on the new bound (the disturbance's rate bound shrinks with it).
    if (iss) q.defect = RemainderOffsets(remainder);
    QProblemSolution tight = SolveQProblem(p, q, backend, opt.solver);
    if (!tight.ok()) {
      why = "refinement " + std::to_string(round) + ": " + tight.message;
      break;
    }
    accept(std::move(tight), q, std::move(remainder));
    rounds = round;
  }
  if (rounds > 0) {
    // The sampled γ (a lower bound of the same supremum, reported beside the rigorous one) on the
    // bound the funnel now records.
    MProblemOptions mo;
    mo.samples_per_interval = syn.samples_per_interval;
    mo.threads = opt.threads;
    mo.seed = opt.seed + 1000003u;
    out->mproblem = SolveMProblem(p, out->bound, mo);
  }
  if (solves > 0) {
    out->entry_max_log_det_Q0 = log_det_max;
    out->message += "; exit tightened at entry_fraction " + FormatShort(syn.entry_fraction) +
                    (rounds > 0 ? " with gamma re-proved " + std::to_string(rounds) + " times" : "");
  } else {
    out->message += "; the exit tightening did not solve (" + why + "): the largest-entry funnel is kept";
  }
  spdlog::info("synthesize: exit tightening at entry fraction {}: {} solves, {} of {} refinements{} in {:.1f} s",
               syn.entry_fraction, solves, rounds, syn.exit_refinements, why.empty() ? "" : " (last: " + why + ")",
               clock.Seconds());
}

// The certified terminal pointing bound of a converged synthesis's funnel (docs/theory.md
// § Certified terminal pointing bound).
double CertifiedTerminalBoundDeg(const FunnelProblem& p, const FunnelSynthesis& syn) {
  const FunnelNode& last = p.nodes().back();
  return ComputeTerminalPointingBound(QToPhysical(p, syn.solution.Q.back()), last.sigma_nom,
                                      guidance::PointingGuidance(p.scenario()).PointingErrorDeg(last.sigma_nom, last.t))
      .bound_deg;
}

}  // namespace

QProblemInput StartingQProblemInput(const FunnelProblem& p, const std::vector<NodeBounds>& original) {
  QProblemInput in;
  for (const auto& nb : original) {
    in.bound.push_back(nb.Q_max);
    in.R_max.push_back(nb.R_max);
  }
  in.gamma.assign(p.num_nodes() - 1, 0.0);
  in.error_scale = p.scenario().synthesis.error_margin;
  if (p.scenario().synthesis.formulation == Formulation::kIss) {
    // The offset d̄ on Q_max: the defect does not depend on the bound, the [uncertainty]
    // disturbance only through its rate bound, so the γ = 0 start pays both on the largest bound.
    in.defect = RemainderOffsets(RigorousRemainderBound(p, in.bound, 0.0));
  }
  return in;
}

FunnelSynthesis RunGammaIteration(const FunnelProblem& p, const sdp::SolverBackend& backend,
                                  const GammaIterationOptions& opt) {
  Stopwatch clock;
  const auto& syn = p.scenario().synthesis;
  FunnelSynthesis out;
  out.backend = backend.name();
  // The node bounds' small solves stay in this process (a fork would cost more than they do).
  sdp::SolverOptions node_solver = opt.solver;
  node_solver.own_process = false;
  out.original = ComputeNodeBounds(p, backend, node_solver);
  spdlog::info("synthesize: Q_max/R_max at {} nodes in {:.2f} s", p.num_nodes(), clock.Seconds());
  QProblemInput in = StartingQProblemInput(p, out.original);
  const bool iss = syn.formulation == Formulation::kIss;
  // The start value μ (paper) or α (iss) of a candidate (MuCandidates), and the value of an input.
  auto set_start = [&](QProblemInput* q, double v) { (iss ? q->offset_budget : q->mu) = v; };
  auto start_of = [&](const QProblemInput& q) { return iss ? q.offset_budget : q.mu; };
  const char* start_name = iss ? "alpha" : "mu";

  auto record = [&](int it, const QProblemSolution& sol, const MProblemResult* mp, double qs) {
    IterationRecord r;
    r.iteration = it;
    r.gamma = in.gamma;
    r.gamma_max = *std::max_element(in.gamma.begin(), in.gamma.end());
    if (mp) r.gamma_sampled = mp->gamma;
    r.status = sol.result.status;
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
                 it, r.gamma_max, to_string(r.status), r.kappa, r.kappa_original, r.log_det_Q0, qs, r.solver_iterations);
  };

  // Steps 2–4: γ = 0, solve, and take the result as the first bound; of the μ candidates
  // (MuCandidates) the one with the largest funnel is kept.
  double lam_min_qmax = INFINITY;
  for (const auto& nb : out.original) lam_min_qmax = std::min(lam_min_qmax, LambdaMin(nb.Q_max));
  const std::vector<double> mus = MuCandidates(syn, lam_min_qmax);
  if (mus.empty()) {  // paper only: every α is a candidate
    out.message = "no mu works: every candidate mu * 2^k (k = -3..3, mu = " + std::to_string(syn.mu) +
                  ") is above lambda_min(Q_max) = " + std::to_string(lam_min_qmax) + "; lower synthesis.mu";
    out.seconds = clock.Seconds();
    return out;
  }
  Stopwatch qc;
  std::vector<QProblemSolution> starts;
  QProblemSolution last_fail;
  std::vector<double> start_log_det(mus.size(), -INFINITY);  // -∞: not tried or not solved
  std::vector<bool> tried_mu(mus.size(), false);
  // The candidates of one round are independent Q-problems: when they are solved in child
  // processes (SolverOptions::own_process: SDPA is not reentrant) they run at once on opt.threads
  // workers; either way they are recorded in the order given, so that what is kept never depends on
  // which solve finished first.
  auto try_starts = [&](const std::vector<size_t>& order) {
    std::vector<size_t> todo;
    for (size_t i : order)
      if (i < mus.size() && !tried_mu[i]) {
        tried_mu[i] = true;
        todo.push_back(i);
      }
    if (todo.empty()) return;
    std::vector<QProblemSolution> cands(todo.size());
    ParallelFor(static_cast<int>(todo.size()), opt.solver.own_process ? opt.threads : 1, [&](int k) {
      QProblemInput q = in;
      set_start(&q, mus[todo[static_cast<size_t>(k)]]);
      cands[static_cast<size_t>(k)] = SolveQProblem(p, q, backend, opt.solver);
    });
    set_start(&in, mus[todo.back()]);
    for (size_t k = 0; k < todo.size(); ++k) {
      const size_t i = todo[k];
      QProblemSolution& cand = cands[k];
      out.mu_search.push_back({mus[i], cand.result.status, cand.ok() ? cand.log_det_Q0 : 0.0});
      spdlog::info("synthesize: {} = {:.4g}: {}{}", start_name, mus[i], to_string(cand.result.status),
                   cand.ok() ? fmt::format(", log det Q0 {:.3f}", cand.log_det_Q0) : "");
      if (cand.ok()) {
        start_log_det[i] = cand.log_det_Q0;
        starts.push_back(std::move(cand));
      } else {
        last_fail = std::move(cand);
      }
    }
  };
  if (iss && mus.size() == 5) {
    // The offset budget's window (MuCandidates): α₀ and its neighbours first, then outwards only
    // where a neighbour beat α₀ (or where none of the three solved); the same candidates, the
    // one chosen is among them.
    try_starts({2, 1, 3});
    const auto best = std::max_element(start_log_det.begin(), start_log_det.begin() + 4) - start_log_det.begin();
    const bool none = starts.empty();
    std::vector<size_t> outwards;
    if (none || best == 1) outwards.push_back(0);
    if (none || best == 3) outwards.push_back(4);
    try_starts(outwards);
  } else {
    std::vector<size_t> all(mus.size());
    for (size_t i = 0; i < mus.size(); ++i) all[i] = i;
    try_starts(all);
  }
  if (starts.empty()) {
    record(0, last_fail, nullptr, qc.Seconds());
    ExplainInfeasibleStart(p, in, backend, opt, mus, last_fail, &out);
    out.seconds = clock.Seconds();
    return out;
  }
  // Largest first funnel first; a μ whose iteration cannot converge (the contracted bound falls
  // below μI) hands over to the next candidate.
  std::sort(starts.begin(), starts.end(),
            [](const QProblemSolution& a, const QProblemSolution& b) { return a.log_det_Q0 > b.log_det_Q0; });
  const double q0_seconds = qc.Seconds();
  std::optional<QProblemInput> last_infeasible;  // of the γ > 0 iterations, for the diagnosis
  const std::vector<double> gamma0 = in.gamma, defect0 = in.defect;
  for (size_t c = 0; c < starts.size() && !out.converged; ++c) {
    QProblemSolution sol = starts[c];
    set_start(&in, iss ? sol.constants.offset_budget : sol.constants.mu);
    in.gamma = gamma0;
    in.defect = defect0;
    out.mu = start_of(in);
    for (size_t k = 0; k < in.bound.size(); ++k) in.bound[k] = out.original[k].Q_max;
    record(0, sol, nullptr, c == 0 ? q0_seconds : 0.0);
    out.history.back().note = std::string(start_name) + " = " + std::to_string(out.mu);
    out.history.back().mu = out.mu;
    in.bound = sol.Q;
    for (int it = 1; it <= syn.max_iterations; ++it) {
      MProblemOptions mo;
      mo.samples_per_interval = syn.samples_per_interval;
      mo.threads = opt.threads;
      mo.seed = opt.seed + static_cast<std::uint64_t>(it);
      // γ is the rigorous bound of docs/theory.md § Rigorous γ; the M-problem's sampled maximum
      // is a lower bound of the same supremum, kept to report the bound's conservatism.
      out.mproblem = SolveMProblem(p, in.bound, mo);
      out.remainder = RigorousRemainderBound(p, in.bound, iss ? 0.0 : in.mu);
      in.gamma.clear();
      for (const RemainderBound& rb : out.remainder) in.gamma.push_back(rb.gamma);
      if (iss) in.defect = RemainderOffsets(out.remainder);  // d̄ on the bound γ is proved on
      Stopwatch qk;
      sol = SolveQProblem(p, in, backend, opt.solver);
      record(it, sol, &out.mproblem, qk.Seconds());
      if (sol.result.status == sdp::SolveStatus::kInfeasible) last_infeasible = in;
      if (sol.ok() && out.history.back().kappa >= syn.kappa_tol) {
        out.converged = true;
        out.solution = sol;
        out.bound = in.bound;
        out.message = "converged in " + std::to_string(it) + " iterations with " + start_name + " = " + std::to_string(out.mu) +
                      " (kappa " + std::to_string(out.history.back().kappa) + " >= " + std::to_string(syn.kappa_tol) + ")";
        break;
      }
      // Contract the bound (docs/theory.md item 5: Q_max only; Y_max is not defined anywhere).
      for (auto& B : in.bound) B *= syn.contraction;
      double lam_min_bound = INFINITY;
      for (const auto& B : in.bound) lam_min_bound = std::min(lam_min_bound, LambdaMin(B));
      if (!iss && lam_min_bound < in.mu) {
        out.message = "with mu = " + std::to_string(in.mu) + " the contracted bound falls below mu I after " +
                      std::to_string(it) + " iterations (last: " + (sol.ok() ? "kappa " + std::to_string(out.history.back().kappa) : sol.message) + ")";
        spdlog::info("synthesize: {}", out.message);
        break;
      }
      if (it == syn.max_iterations) {
        out.message = "did not converge within synthesis.max_iterations = " + std::to_string(syn.max_iterations) +
                      " (last: " + (sol.ok() ? "kappa " + std::to_string(out.history.back().kappa) : sol.message) +
                      "); raise max_iterations, lower kappa_tol, or reduce the perception error";
      }
    }
  }
  if (!out.converged) {
    out.message = std::string("not converged for any ") + start_name + " tried; " + out.message;
    if (last_infeasible) {
      out.diagnosis = DiagnoseQProblem(p, *last_infeasible, backend, opt.solver);
      out.message += std::string("; the last infeasible Q-problem (") + start_name + " = " +
                     FormatShort(start_of(*last_infeasible)) + "): " + out.diagnosis->Summary();
    }
  } else {
    out.final_input = in;
    if (opt.tighten_exit) TightenFunnelExit(p, backend, opt, &out);
  }
  out.seconds = clock.Seconds();
  return out;
}

void TightenFunnelExit(const FunnelProblem& p, const sdp::SolverBackend& backend, const GammaIterationOptions& opt,
                       FunnelSynthesis* out) {
  if (!out->converged || !out->final_input || p.scenario().synthesis.entry_fraction >= 1.0 ||
      !std::isnan(out->entry_max_log_det_Q0))
    return;
  Stopwatch clock;
  TightenExit(p, backend, opt, *out->final_input, out);
  out->seconds += clock.Seconds();
}

void TightenKeptCandidate(const FunnelProblem& p, const sdp::SolverBackend& backend, const GammaIterationOptions& opt,
                          FunnelSynthesis* syn) {
  if (!syn->converged || !syn->solution.ok()) return;
  TightenFunnelExit(p, backend, opt, syn);
  for (ChannelCandidate& kept : syn->channel_search) {
    if (kept.channel != p.channel() || kept.gain != p.gain_schedule() || !kept.converged) continue;
    // Its record gets the exported funnel's volume and bound.
    kept.log_det_Q0 = syn->solution.log_det_Q0;
    kept.terminal_bound_deg = CertifiedTerminalBoundDeg(p, *syn);
    kept.message = syn->message;
    kept.seconds = syn->seconds;
    spdlog::info("synthesize: {} / {} kept: log det Q0 {:.3f}, certified terminal pointing bound {:.3f} deg",
                 EnumName(kept.gain), EnumName(kept.channel), kept.log_det_Q0, kept.terminal_bound_deg);
  }
}

FunnelSynthesis SynthesizeOverChannels(const Scenario& s, const guidance::NominalTrajectory& nominal, const errormodel::ErrorProfile& errors,
                                       const sdp::SolverBackend& backend, const GammaIterationOptions& opt,
                                       std::optional<FunnelProblem>* problem) {
  // "auto" (nullopt): both channels; the larger certified funnel is kept.
  const std::vector<NonlinearityChannel> channels =
      s.synthesis.nonlinearity_channel ? std::vector<NonlinearityChannel>{*s.synthesis.nonlinearity_channel}
                                       : std::vector<NonlinearityChannel>{NonlinearityChannel::kPaper, NonlinearityChannel::kDirect};
  // "auto": the fixed tracking gain first (it points ~10× better, docs/theory.md § Fixed-gain
  // funnel); the LMI gain only when it does not certify.
  const std::vector<GainSource> gains = s.synthesis.gain_schedule
                                            ? std::vector<GainSource>{*s.synthesis.gain_schedule}
                                            : std::vector<GainSource>{GainSource::kTracking, GainSource::kLmi};
  std::vector<ChannelCandidate> tried;
  std::optional<FunnelSynthesis> best;
  double best_bound = INFINITY;
  for (const GainSource gain : gains) {
    // Within a gain schedule: the larger funnel (channels); across: the smaller terminal bound.
    std::optional<FunnelSynthesis> best_gain;
    std::optional<FunnelProblem> best_gain_problem;
    double best_gain_bound = INFINITY;
    // The channels' γ-iterations are independent: when the Q-problems are solved in child
    // processes they run at once (their offset-budget candidates at γ = 0 are the same
    // Q-problems, which the solve cache solves once for both); what is kept is decided below,
    // in channel order, so it does not depend on which finished first.
    const size_t nc = channels.size();
    std::vector<std::optional<FunnelProblem>> problems(nc);
    std::vector<FunnelSynthesis> syntheses(nc);
    std::vector<std::exception_ptr> errors_of(nc);
    const bool first_gain = tried.empty();
    auto run_channel = [&](int c) {
      const NonlinearityChannel ch = channels[static_cast<size_t>(c)];
      problems[static_cast<size_t>(c)].emplace(s, nominal, errors, ch, gain);
      spdlog::info("synthesize: gain schedule \"{}\", nonlinearity channel \"{}\"", EnumName(gain), EnumName(ch));
      try {
        GammaIterationOptions o = opt;
        o.diagnose_every_mu = first_gain && c == 0;  // the others' messages name their binding family only
        o.tighten_exit = false;                      // only the candidate kept is tightened (below)
        syntheses[static_cast<size_t>(c)] = RunGammaIteration(*problems[static_cast<size_t>(c)], backend, o);
      } catch (const RunError&) {
        errors_of[static_cast<size_t>(c)] = std::current_exception();
      }
    };
    const bool together = nc > 1 && opt.threads > 1 && opt.solver.own_process;
    ParallelFor(static_cast<int>(nc), together ? static_cast<int>(nc) : 1, run_channel);
    for (size_t c = 0; c < nc; ++c) {
      const NonlinearityChannel ch = channels[c];
      FunnelProblem p = std::move(*problems[c]);
      FunnelSynthesis syn = std::move(syntheses[c]);
      if (errors_of[c]) {
        try {
          std::rethrow_exception(errors_of[c]);
        } catch (const RunError& e) {
          // "auto": a fixed-gain candidate that cannot be posed (e.g. the error's torque alone
          // exceeds the room) hands over to the LMI gain, which reports a setting's error itself.
          if (gain != GainSource::kTracking || gains.size() == 1) throw;
          syn.message = e.what();
        }
      }
      const bool ok = syn.converged && syn.solution.ok();
      ChannelCandidate cand{ch, gain, 0.0, ok, ok ? syn.solution.log_det_Q0 : 0.0, syn.message, "", syn.seconds};
      if (!ok && syn.diagnosis && !syn.diagnosis->needed.empty()) {
        // The family and its advice: another candidate's setting may be the one that helps.
        const FamilyRelaxation& fr = syn.diagnosis->needed.front();
        cand.binding = std::string(to_string(fr.family)) + (fr.advice.empty() ? "" : " (" + fr.advice + ")");
      }
      if (ok) {
        cand.terminal_bound_deg = CertifiedTerminalBoundDeg(p, syn);
        spdlog::info("synthesize: {} / {}: log det Q0 {:.3f}, certified terminal pointing bound {:.3f} deg (largest entry)",
                     EnumName(gain), EnumName(ch), cand.log_det_Q0, cand.terminal_bound_deg);
      }
      tried.push_back(cand);
      if (!best_gain || (ok && (!best_gain->converged || syn.solution.log_det_Q0 > best_gain->solution.log_det_Q0))) {
        best_gain = std::move(syn);
        best_gain_problem.emplace(std::move(p));
        best_gain_bound = ok ? cand.terminal_bound_deg : INFINITY;
      }
    }
    const bool ok = best_gain->converged && best_gain->solution.ok();
    const double bound = best_gain_bound;
    // The first candidate is kept even when it fails, so that a failure reports its message.
    if (!best || (ok && (!best->converged || bound < best_bound))) {
      best = std::move(best_gain);
      best_bound = bound;
      problem->emplace(std::move(*best_gain_problem));
    }
    if (best->converged) break;  // "auto": the first gain schedule that certifies
  }
  best->channel_search = tried;
  // The candidate kept (the first gain schedule that certifies, its larger-entry channel) is the
  // one tightened; the others stay largest-entry funnels.
  if (opt.tighten_exit) TightenKeptCandidate(**problem, backend, opt, &*best);
  if (!best->converged && tried.size() > 1) {
    // The first candidate (the default's) in full, the others by their binding family.
    const auto label = [](const ChannelCandidate& c) {
      return std::string(EnumName(c.gain)) + " gain, " + std::string(EnumName(c.channel)) + " channel";
    };
    std::string msg = label(tried.front()) + ": " + tried.front().message + ". Also tried: ";
    for (size_t i = 1; i < tried.size(); ++i) {
      const auto& c = tried[i];
      msg += (i > 1 ? "; " : "") + label(c) + ": " +
             (c.binding.empty() ? c.message : "binding constraint " + c.binding);
    }
    best->message = msg;
  }
  return *best;
}

}  // namespace rcvs::funnel
