// What both backends share: equilibration of the SDPA-form data, and turning a backend's raw
// outcome into a SolveResult (unscaling, program variables, duals, the check of the returned
// point, infeasibility names, messages).
#pragma once

#include <functional>

#include <string>
#include <vector>

#include "core/types.h"
#include "sdp/internal/sdpa_format.h"
#include "sdp/program.h"
#include "sdp/solver.h"

namespace rcvs::sdp::internal {

/// Fᵢ ← s_b Fᵢ per block (per row in the LP block) and c ← σ c.  Scaling a block by s > 0
/// does not change its feasible set; scaling c changes the objective by σ.  Powers of two, so
/// the scaled data are exact.
struct Scaling {
  std::vector<VecX> block;  ///< per block: one factor (SDP) or one per row (LP)
  double cost = 1.0;        ///< σ
};
Scaling ComputeScaling(const SdpaProblemData& data, bool enabled);
SdpaProblemData ApplyScaling(const SdpaProblemData& data, const Scaling& s);

/// A backend's raw answer on the *scaled* problem (min σcᵀz side).
struct RawOutcome {
  SolveStatus status = SolveStatus::kNumericalError;
  std::string phase;                 ///< raw phase / reason string
  std::string detail;                ///< extra words for failures ("DSDPSolve returned 3")
  VecX z;                            ///< size m, or empty if nothing came back
  std::vector<MatX> block_duals;     ///< per block: Y (SDP, n×n) or y (LP, n×1); may be empty
  double primal_objective = SolveResult::kNaN;
  double dual_objective = SolveResult::kNaN;
  int iterations = -1;
  double solve_time_s = -1.0;
  bool iteration_limit_reached = false;
};

/// |p − d| / max(1, (|p| + |d|)/2).
double RelativeGap(double p, double d);

SolveResult FinishResult(const Program& program, const SdpaProblemData& data, const Scaling& scaling,
                         const RawOutcome& raw, const SolverOptions& options,
                         const std::string& backend);

/// The result when presolve decided the problem (data.presolved set).
SolveResult PresolvedResult(const Program& program, const SdpaProblemData& data);

/// Weight of each constraint in an infeasibility certificate (LMIs, then linear constraints):
/// |trace Yₖ|·max|data of Mₖ| and |yᵣ|·max|data of eᵣ|, invariant to rescaling a constraint.
std::vector<double> CertificateWeights(const Program& program, const std::vector<MatX>& lmi,
                                       const VecX& linear);

/// Throws std::invalid_argument with the message of options.Validate() if it fails.
void RequireValid(const SolverOptions& options);

/// The frame every backend shares: validate the options, convert the program to SDPA form,
/// return presolved problems directly, scale, validate the scaled data (a failure is reported as
/// kNumericalError without calling the solver), call `solve_scaled` to fill the raw outcome, and
/// map it back (FinishResult).  `solve_scaled(scaled, data, scaling, raw)` is the backend.
SolveResult SolveScaledProgram(
    const Program& program, const SolverOptions& options, const std::string& backend_name,
    const std::function<void(const SdpaProblemData& scaled, const SdpaProblemData& data, const Scaling& scaling,
                             RawOutcome& raw)>& solve_scaled);

/// A backend in SolveScaledProgram's frame: Solve is that frame, and a backend writes only
/// SolveScaled, its solver on the equilibrated data.
class ScaledBackend : public SolverBackend {
 public:
  [[nodiscard]] SolveResult Solve(const Program& program, const SolverOptions& options) const final;

 private:
  /// Fills `raw` from the solver run on `scaled` (`data` and `scaling` are what it came from).
  virtual void SolveScaled(const SdpaProblemData& scaled, const SdpaProblemData& data, const Scaling& scaling,
                           const SolverOptions& options, RawOutcome& raw) const = 0;
};

/// openblas_set_num_threads(n) when OpenBLAS is the loaded BLAS and n > 0 (found with dlsym,
/// so a reference BLAS works too).
void SetBlasThreads(int n);

}  // namespace rcvs::sdp::internal
