// The γ-iteration (paper Algorithm 1 with docs/theory.md items 4, 5): alternate the M-problem
// (γ on the current state bound) and the Q-problem (funnel inside that bound), contracting the
// bound by ζ until the fill ratio κ = min_i √(Q_ii / bound_ii) at t0 reaches κ_tol.
#pragma once

#include <cmath>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "funnel/diagnosis.h"
#include "funnel/mproblem.h"
#include "funnel/qmax.h"
#include "funnel/qproblem.h"
#include "funnel/remainder_bound.h"

namespace rcvs::funnel {

struct IterationRecord {
  int iteration = 0;
  double gamma_max = 0.0;          ///< max over intervals
  std::vector<double> gamma;       ///< per interval: the rigorous bound used (docs/theory.md § Rigorous γ)
  std::vector<double> gamma_sampled;  ///< per interval: the M-problem's sampled maximum, a lower bound
  double kappa = 0.0;              ///< fill ratio at t0 against the bound used (Algorithm 1)
  double kappa_original = 0.0;     ///< fill ratio at t0 against the original Q_max of Eq. 38
  double log_det_Q0 = 0.0;
  sdp::SolveStatus status = sdp::SolveStatus::kNotRun;  ///< how the Q-problem's solve ended
  double qproblem_seconds = 0.0;
  double mproblem_seconds = 0.0;
  int solver_iterations = 0;
  std::string note;
  /// The μ (formulation "paper") or α [1/s] ("iss") of the candidate this record opens
  /// (iteration 0 of a candidate's γ-iteration); NaN on every other record.
  double mu = NAN;
};

struct MuCandidate {
  double mu = 0.0;  ///< μ (formulation "paper") or α ("iss")
  sdp::SolveStatus status = sdp::SolveStatus::kNotRun;  ///< how its first Q-problem's solve ended
  double log_det_Q0 = 0.0;  ///< scaled; meaningful when status is solved
};

/// One nonlinearity channel tried by SynthesizeOverChannels.
struct ChannelCandidate {
  NonlinearityChannel channel = NonlinearityChannel::kPaper;
  GainSource gain = GainSource::kLmi;
  /// Certified terminal pointing bound, meaningful when converged: of the exported (tightened)
  /// funnel for the candidate kept, of its largest-entry funnel for the others.
  double terminal_bound_deg = 0.0;
  bool converged = false;
  double log_det_Q0 = 0.0;  ///< scaled; meaningful when converged
  std::string message;
  /// Not converged because a Q-problem was infeasible: the binding family of its diagnosis and its advice.
  std::string binding;
  double seconds = 0.0;
};

struct FunnelSynthesis {
  bool converged = false;
  std::string message = "RunGammaIteration was not called.";
  std::vector<NodeBounds> original;   ///< Q_max, R_max of Eq. 38
  std::vector<Mat6> bound;            ///< the bound of the final Q-problem (γ is valid on it)
  QProblemSolution solution;          ///< the certificate candidate
  MProblemResult mproblem;            ///< the final sampled γ (a lower bound, for the conservatism)
  std::vector<RemainderBound> remainder;  ///< the final rigorous γ and its parts, per interval
  std::vector<IterationRecord> history;
  /// The μ (formulation "paper") or offset budget α ("iss") values tried at the first Q-problem.
  std::vector<MuCandidate> mu_search;
  double mu = 0.0;                     ///< the μ (paper) or α (iss) used
  /// With synthesis.entry_fraction < 1: log det Q̃(t0) of the largest-entry funnel the exported
  /// one was tightened from (NaN: not tightened).
  double entry_max_log_det_Q0 = NAN;
  /// The converged funnel's Q-problem input (its bound, γ, α or μ, constants' inputs): what the
  /// exit tightening re-solves.
  std::optional<QProblemInput> final_input;
  std::vector<ChannelCandidate> channel_search;  ///< the channels tried (synthesis.nonlinearity_channel)
  /// When not converged because a Q-problem was infeasible: the elastic re-solve of the last
  /// infeasible one (at synthesis.mu when no μ was feasible at γ = 0).
  std::optional<QProblemDiagnosis> diagnosis;
  double seconds = 0.0;
  std::string backend;
};

struct GammaIterationOptions {
  /// On failure, diagnose at every μ candidate (the closest to feasible is kept) rather than at
  /// synthesis.mu alone; SynthesizeOverChannels keeps it for its first candidate only.
  bool diagnose_every_mu = true;
  /// Tighten the exit (synthesis.entry_fraction < 1) inside RunGammaIteration; false returns the
  /// largest-entry funnel, for TightenFunnelExit to tighten once a candidate is chosen.
  bool tighten_exit = true;
  /// The exit tightening's second pass, its objective re-linearised at the first tightening; it
  /// changes the exit only (the entry floor binds in both), so a funnel whose entry alone is
  /// compared (the uniform baseline) goes without it.
  bool relinearise_exit = true;
  int threads = 1;
  std::uint64_t seed = 1;
  sdp::SolverOptions solver;
  /// SynthesizeWithDesignSearch: called with the kept design's scenario and problem just before
  /// its exit is tightened, so that work depending only on the design (the synthesize stage's
  /// uniform baseline) can run beside the tightening.
  std::function<void(const Scenario& design, const FunnelProblem& kept)> on_design_kept;
};

/// Fill ratio κ = min_i √(Q_ii / bound_ii).
double FillRatio(const Mat6& Q, const Mat6& bound);

/// The γ = 0 Q-problem input the γ-iteration starts from, μ or α left at the scenario's value:
/// the bounds Q_max, R_max, γ = 0, the designed-in margin and, for "iss", the offsets d̄ on
/// Q_max.  Also what `rcvs synthesize --export-sdpa` writes.
QProblemInput StartingQProblemInput(const FunnelProblem& problem, const std::vector<NodeBounds>& original);

FunnelSynthesis RunGammaIteration(const FunnelProblem& problem, const sdp::SolverBackend& backend,
                                  const GammaIterationOptions& options);

/// "Funnels that shrink" (docs/theory.md § Bounded-disturbance form): with
/// synthesis.entry_fraction < 1, re-solves a converged synthesis's final Q-problem for the least
/// certified terminal pointing bound at that fraction of its entry, then synthesis.exit_refinements
/// rounds that re-prove γ on a bound closer to the funnel.  No-op when not converged, when
/// entry_fraction is 1, or when it was already tightened.
void TightenFunnelExit(const FunnelProblem& problem, const sdp::SolverBackend& backend,
                       const GammaIterationOptions& options, FunnelSynthesis* synthesis);

/// TightenFunnelExit on the synthesis SynthesizeOverChannels returned for `problem` (its
/// problem), and the kept candidate's record in its channel_search updated to the exported
/// funnel's volume, certified terminal bound, message and time.  No-op when not converged.
void TightenKeptCandidate(const FunnelProblem& problem, const sdp::SolverBackend& backend,
                          const GammaIterationOptions& options, FunnelSynthesis* synthesis);

/// The γ-iteration for the channel(s) synthesis.nonlinearity_channel names: "paper", "direct",
/// or "auto" (both; the converged one with the larger log det Q̃(t0) is kept — the same D scales
/// both, so the volumes compare), for each gain schedule synthesis.gain_schedule names ("lmi",
/// "tracking", or "auto": "tracking", and "lmi" only when "tracking" does not converge).  `problem` receives the problem of the returned
/// synthesis; every candidate is recorded in FunnelSynthesis::channel_search.  The candidates
/// are synthesised without the exit tightening; the one kept is then tightened
/// (TightenKeptCandidate) when options.tighten_exit, and returned as its largest-entry funnel
/// otherwise, for a caller that chooses among several syntheses to tighten once (the design search).
FunnelSynthesis SynthesizeOverChannels(const Scenario& scenario, const guidance::NominalTrajectory& nominal,
                                       const errormodel::ErrorProfile& errors, const sdp::SolverBackend& backend,
                                       const GammaIterationOptions& options, std::optional<FunnelProblem>* problem);

}  // namespace rcvs::funnel
