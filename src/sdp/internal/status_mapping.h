// Backend outcomes → SolveStatus.  The backend enums are mirrored here so that the mapping is
// one testable function per backend without any solver header (one switch, in the manner of
// Drake's mapping of a backend's status to one result enum).  sdpa_backend.cc / dsdp_backend.cc
// translate the libraries' enums into these mirrors with static_asserts on the numeric values.
#pragma once

#include <string_view>

#include "sdp/solver.h"

namespace rcvs::sdp::internal {

/// SDPA's phases, named as in SDPA's user manual, whose "p" is the x-problem
/// min cᵀx s.t. Σ Fᵢxᵢ − F₀ ⪰ 0 — i.e. our Program.  SDPA solves the reverse pair internally
/// (sdpa_tool.h: REVERSE_PRIMAL_DUAL) and SDPA::getPhaseValue() returns the phase in those
/// internal terms (pFEAS and dFEAS, pINF_dFEAS and pFEAS_dINF, pUNBD and dUNBD swapped), while
/// SDPA::getPhaseString() and the printed log use manual terms.  The backend therefore parses
/// getPhaseString() (PhaseFromSdpaString); tests/sdp/sdpa_backend_test.cc pins it:
///   x-problem infeasible → pINF_dFEAS (pdINF on some data, although the dual is feasible;
///                          dUNBD when the dual objective passes upperBound),
///   x-problem unbounded  → pFEAS_dINF (pUNBD when the primal objective passes lowerBound).
enum class SdpaPhase { kNoInfo, kPFeas, kDFeas, kPdFeas, kPdInf, kPFeasDInf, kPInfDFeas, kPdOpt, kPUnbd, kDUnbd };
/// SDPA's own spelling ("pdOPT", "pINF_dFEAS", …).
std::string_view to_string(SdpaPhase phase);
/// Inverse of to_string, ignoring the blank padding SDPA adds ("pdOPT     "); kNoInfo for
/// anything unknown.
SdpaPhase PhaseFromSdpaString(std::string_view s);
/// The same phase with primal and dual exchanged (SDPA's internal naming ↔ manual naming).
SdpaPhase SwapPrimalDual(SdpaPhase phase);

/// relative_gap = |p − d| / max(1, (|p| + |d|)/2) of the final iterate.
SolveStatus MapSdpaPhase(SdpaPhase phase, double relative_gap, bool iteration_limit_reached,
                         double inaccurate_gap_tolerance);

/// DSDPTerminationReason and DSDPSolutionType (dsdpbasictypes.h), same numeric values.
enum class DsdpStopReason {
  kConverged = 1,
  kInfeasibleStart = -6,
  kSmallSteps = -2,
  kIndefiniteSchurMatrix = -8,
  kMaxIterations = -3,
  kNumericalError = -9,
  kUpperBound = 5,
  kUserTermination = 7,
  kContinueIterating = 0,
};
enum class DsdpSolutionType { kUnknown = 0, kPdFeasible = 1, kUnbounded = 3, kInfeasible = 4 };
std::string_view to_string(DsdpStopReason reason);
std::string_view to_string(DsdpSolutionType type);

/// DSDP solves the dual form max bᵀy s.t. C − Σ Aᵢyᵢ ⪰ 0, which is our Program with y = z,
/// b = −c: its "(D) infeasible" (DSDP_INFEASIBLE) is our kInfeasible, its "(D) unbounded"
/// (DSDP_UNBOUNDED) our kDualInfeasible.
SolveStatus MapDsdpOutcome(DsdpStopReason reason, DsdpSolutionType type, double relative_gap,
                           double inaccurate_gap_tolerance);

}  // namespace rcvs::sdp::internal
