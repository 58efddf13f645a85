// The robustness margin (docs/theory.md § Robustness margin): the largest factor on every
// perception bound for which the funnel still proves the certificate (its Q, gain and γ fixed,
// the multipliers re-chosen), and the design's margin (the final Q-problem re-solved).  verify
// reports both; neither is part of the verdict.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "core/types.h"
#include "funnel/problem.h"
#include "funnel/qproblem.h"
#include "sdp/solver.h"

namespace rcvs::verify {

/// Does the funnel of `sol` (its Q, gain and γ fixed) still prove the certificate when every
/// perception bound is `error_scale` × the recorded one?  Per interval, the multipliers are
/// re-chosen by a small SDP in them alone (decrease vertex LMIs, error rows, multiplier bounds),
/// the solution is accepted only when its vertex matrices pass the exact check (λmax ≤ 1e-9 of
/// ‖M‖), and the control condition, which has no multiplier, is evaluated directly; the hold's
/// bound must close (docs/theory.md § Robustness margin).  `why`: the first failing part.
bool HoldsWithErrorScale(const funnel::FunnelProblem& problem, const std::vector<Mat6>& bound,
                         const std::vector<Mat3>& R_max, const funnel::QProblemSolution& sol, double error_scale, const sdp::SolverBackend& backend,
                         const sdp::SolverOptions& options, std::string* why = nullptr);

/// The largest c (to a relative `rel_tol`, at most `c_max`) for which HoldsWithErrorScale holds:
/// bisection on the proof, never on samples.  0 when it fails at c = 1.
struct RobustnessMargin {
  double factor = 0.0;     ///< [-] c
  double failing = 0.0;    ///< [-] the smallest factor tried that fails (∞ when c_max holds)
  std::string limit;       ///< what fails there
  int evaluations = 0;
  double seconds = 0.0;
};
/// Doubling from 1 (at most c_max), then bisection to `rel_tol`, of a predicate monotone in the
/// factor; a factor whose predicate throws RunError (its constants cannot be posed, e.g. the fixed
/// gain's error torque alone exceeds the room) fails, with the error's text as the limit.
RobustnessMargin BisectMargin(const std::function<bool(double, std::string*)>& holds_at, double c_max, double rel_tol);

RobustnessMargin ComputeRobustnessMargin(const funnel::FunnelProblem& problem, const std::vector<Mat6>& bound,
                                         const std::vector<Mat3>& R_max, const funnel::QProblemSolution& sol,
                                         const sdp::SolverBackend& backend, const sdp::SolverOptions& options,
                                         double c_max = 8.0, double rel_tol = 0.01);

/// The design's margin: the largest c (to `rel_tol`, at most `c_max`) for which the final
/// Q-problem of `sol` — its state bound, R_max, γ (valid on the bound), μ and λ_V — is still
/// feasible with every perception bound × c and its solution passes the vertex proof: a
/// smaller funnel, but a certificate, exists for errors c× the bound (docs/theory.md
/// § Robustness margin).  One Q-problem per step.
RobustnessMargin ComputeSynthesisMargin(const funnel::FunnelProblem& problem, const std::vector<Mat6>& bound,
                                        const std::vector<Mat3>& R_max, const funnel::QProblemSolution& sol,
                                        const sdp::SolverBackend& backend, const sdp::SolverOptions& options,
                                        double c_max = 8.0, double rel_tol = 0.05);

}  // namespace rcvs::verify
