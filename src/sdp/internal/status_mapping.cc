#include "sdp/internal/status_mapping.h"

namespace rcvs::sdp::internal {

std::string_view to_string(SdpaPhase phase) {
  switch (phase) {
    case SdpaPhase::kNoInfo: return "noINFO";
    case SdpaPhase::kPFeas: return "pFEAS";
    case SdpaPhase::kDFeas: return "dFEAS";
    case SdpaPhase::kPdFeas: return "pdFEAS";
    case SdpaPhase::kPdInf: return "pdINF";
    case SdpaPhase::kPFeasDInf: return "pFEAS_dINF";
    case SdpaPhase::kPInfDFeas: return "pINF_dFEAS";
    case SdpaPhase::kPdOpt: return "pdOPT";
    case SdpaPhase::kPUnbd: return "pUNBD";
    case SdpaPhase::kDUnbd: return "dUNBD";
  }
  return "unknown";
}

SdpaPhase PhaseFromSdpaString(std::string_view s) {
  while (!s.empty() && (s.back() == ' ' || s.back() == '\0')) s.remove_suffix(1);
  while (!s.empty() && s.front() == ' ') s.remove_prefix(1);
  for (SdpaPhase p : {SdpaPhase::kNoInfo, SdpaPhase::kPFeas, SdpaPhase::kDFeas, SdpaPhase::kPdFeas,
                      SdpaPhase::kPdInf, SdpaPhase::kPFeasDInf, SdpaPhase::kPInfDFeas,
                      SdpaPhase::kPdOpt, SdpaPhase::kPUnbd, SdpaPhase::kDUnbd}) {
    if (s == to_string(p)) return p;
  }
  return SdpaPhase::kNoInfo;
}

SdpaPhase SwapPrimalDual(SdpaPhase phase) {
  switch (phase) {
    case SdpaPhase::kPFeas: return SdpaPhase::kDFeas;
    case SdpaPhase::kDFeas: return SdpaPhase::kPFeas;
    case SdpaPhase::kPFeasDInf: return SdpaPhase::kPInfDFeas;
    case SdpaPhase::kPInfDFeas: return SdpaPhase::kPFeasDInf;
    case SdpaPhase::kPUnbd: return SdpaPhase::kDUnbd;
    case SdpaPhase::kDUnbd: return SdpaPhase::kPUnbd;
    case SdpaPhase::kNoInfo:
    case SdpaPhase::kPdFeas:
    case SdpaPhase::kPdInf:
    case SdpaPhase::kPdOpt:
      return phase;
  }
  return phase;
}

SolveStatus MapSdpaPhase(SdpaPhase phase, double relative_gap, bool iteration_limit_reached,
                         double inaccurate_gap_tolerance) {
  const auto not_converged = iteration_limit_reached ? SolveStatus::kIterationLimit
                                                     : SolveStatus::kNumericalError;
  switch (phase) {
    case SdpaPhase::kPdOpt:
      return SolveStatus::kSolved;
    case SdpaPhase::kPdFeas:
      // Both feasible, gap above epsilonStar: SDPA usually ends here on the funnel problem, with
      // relative gap 1e-7…7e-7 (docs/sdp.md § Assumptions and limitations).  Usable, but never
      // folded into kSolved (docs/sdp.md § Status mapping).
      return relative_gap <= inaccurate_gap_tolerance ? SolveStatus::kSolvedInaccurate
                                                      : not_converged;
    case SdpaPhase::kPInfDFeas:
    case SdpaPhase::kDUnbd:
    case SdpaPhase::kPdInf:
      return SolveStatus::kInfeasible;
    case SdpaPhase::kPFeasDInf:
    case SdpaPhase::kPUnbd:
      return SolveStatus::kDualInfeasible;
    case SdpaPhase::kPFeas:
    case SdpaPhase::kDFeas:
    case SdpaPhase::kNoInfo:
      return not_converged;
  }
  return SolveStatus::kNumericalError;
}

std::string_view to_string(DsdpStopReason reason) {
  switch (reason) {
    case DsdpStopReason::kConverged: return "DSDP_CONVERGED";
    case DsdpStopReason::kInfeasibleStart: return "DSDP_INFEASIBLE_START";
    case DsdpStopReason::kSmallSteps: return "DSDP_SMALL_STEPS";
    case DsdpStopReason::kIndefiniteSchurMatrix: return "DSDP_INDEFINITE_SCHUR_MATRIX";
    case DsdpStopReason::kMaxIterations: return "DSDP_MAX_IT";
    case DsdpStopReason::kNumericalError: return "DSDP_NUMERICAL_ERROR";
    case DsdpStopReason::kUpperBound: return "DSDP_UPPERBOUND";
    case DsdpStopReason::kUserTermination: return "DSDP_USER_TERMINATION";
    case DsdpStopReason::kContinueIterating: return "CONTINUE_ITERATING";
  }
  return "unknown";
}

std::string_view to_string(DsdpSolutionType type) {
  switch (type) {
    case DsdpSolutionType::kUnknown: return "DSDP_PDUNKNOWN";
    case DsdpSolutionType::kPdFeasible: return "DSDP_PDFEASIBLE";
    case DsdpSolutionType::kUnbounded: return "DSDP_UNBOUNDED";
    case DsdpSolutionType::kInfeasible: return "DSDP_INFEASIBLE";
  }
  return "unknown";
}

SolveStatus MapDsdpOutcome(DsdpStopReason reason, DsdpSolutionType type, double relative_gap,
                           double inaccurate_gap_tolerance) {
  // The solution type is DSDP's verdict on feasibility; it takes precedence.
  if (type == DsdpSolutionType::kInfeasible) return SolveStatus::kInfeasible;
  if (type == DsdpSolutionType::kUnbounded) return SolveStatus::kDualInfeasible;
  const bool small_gap = relative_gap <= inaccurate_gap_tolerance;
  const bool feasible = type == DsdpSolutionType::kPdFeasible;
  switch (reason) {
    case DsdpStopReason::kConverged:
      if (feasible) return SolveStatus::kSolved;
      return small_gap ? SolveStatus::kSolvedInaccurate : SolveStatus::kNumericalError;
    case DsdpStopReason::kUpperBound:
      // The dual objective bᵀy = −cᵀz passed DSDP's bound: our cost is unbounded below.
      return SolveStatus::kDualInfeasible;
    case DsdpStopReason::kMaxIterations:
      return feasible && small_gap ? SolveStatus::kSolvedInaccurate : SolveStatus::kIterationLimit;
    case DsdpStopReason::kSmallSteps:
    case DsdpStopReason::kIndefiniteSchurMatrix:
    case DsdpStopReason::kNumericalError:
    case DsdpStopReason::kInfeasibleStart:
      return feasible && small_gap ? SolveStatus::kSolvedInaccurate : SolveStatus::kNumericalError;
    case DsdpStopReason::kUserTermination:
    case DsdpStopReason::kContinueIterating:
      return SolveStatus::kNumericalError;
  }
  return SolveStatus::kNumericalError;
}

}  // namespace rcvs::sdp::internal
