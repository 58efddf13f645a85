// One solver interface for Programs (program.h) with two real backends: SDPA 7.3 (main) and
// DSDP 5.8 (second, for cross-checks); docs/sdp.md.
//
//   Program prog;  auto Q = prog.NewSymmetricVariable(3, "Q");
//   prog.AddLmi(Qmax - Q, "Q below Qmax");  prog.AddMaximizeLogDet(Q, "logdet");
//   SolveResult r = MakeSdpaBackend()->Solve(prog, SolverOptions{});
//   if (r.HasSolution()) { MatX Qv = r.GetSolution(Q); }
//   else                 { std::cerr << r.message; }   // names the constraints to relax
//
// No solver header is included here; the backends live in sdpa_backend.cc / dsdp_backend.cc.
#pragma once

#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/scenario.h"  // SdpBackendKind
#include "core/types.h"
#include "sdp/program.h"

namespace rcvs::sdp {

/// How a solve ended (kept apart from API misuse, which throws std::invalid_argument).
enum class SolveStatus {
  kSolved,            ///< optimal to the requested tolerances (SDPA pdOPT, DSDP converged)
  kSolvedInaccurate,  ///< feasible, small but not converged gap (SDPA pdFEAS): usable, check it
  kInfeasible,        ///< no point satisfies the constraints; `message` names what to relax
  kDualInfeasible,    ///< the constraints are feasible but the cost is unbounded below
  kIterationLimit,    ///< stopped at SolverOptions::max_iterations without convergence
  kNumericalError,    ///< the backend failed (stalled, indefinite Schur matrix, bad solution)
  kNotRun,            ///< Solve was not called
};
std::string_view to_string(SolveStatus status);
/// The status `to_string` names ("kSolved", …); nullopt for any other text (an artifact's reader
/// reports it as bad input).
std::optional<SolveStatus> SolveStatusFromName(std::string_view name);
/// Whether a solve that ended so has a usable point: kSolved or kSolvedInaccurate.
bool HasSolution(SolveStatus status);

class SolveCache;

struct SolverOptions {
  int max_iterations = 100;               ///< [-] SDPA maxIteration / DSDP MaxIts
  double gap_tolerance = 1e-7;            ///< [-] relative duality gap (SDPA epsilonStar, DSDP GapTolerance)
  double feasibility_tolerance = 1e-7;    ///< [-] SDPA epsilonDash; DSDP RTolerance
  /// [-] a backend ending "feasible, not converged" (SDPA pdFEAS) with a relative gap at most
  /// this is reported kSolvedInaccurate (never kSolved); above it the run failed.
  double inaccurate_gap_tolerance = 1e-4;
  /// [-] relative constraint violation (Program::CheckPoint) above which kSolved becomes
  /// kSolvedInaccurate; above 1000× this the point is rejected as kNumericalError.
  double violation_tolerance = 1e-6;
  /// [-] SDPA lowerBound/upperBound on the objectives.  SDPA's defaults (±1e5) stopped it at
  /// iteration 0 on the funnel problem, so they are wide (docs/sdp.md § Assumptions and
  /// limitations).
  double objective_lower_bound = -1e12;
  double objective_upper_bound = 1e12;
  /// Equilibrate the data before solving (costs to max |c| = 1, each LMI block and LP row to
  /// max |coefficient| = 1, by powers of two; results are mapped back, see docs/sdp.md).
  bool scale_problem = true;
  int threads = 1;       ///< [-] SDPA's own worker threads
  int blas_threads = 1;  ///< [-] OpenBLAS threads set before solving (0: leave unchanged)
  bool verbose = false;  ///< print the backend's iteration log to stdout
  /// SDPA only: solve in a forked child process instead of in this one under the process-wide
  /// lock (SDPA is not reentrant), so that solves asked for from several threads run at once.
  /// The child runs the same code on the same data, so the outcome is the in-process one; a child
  /// that dies is reported as kNumericalError.  The DSDP backend ignores it.
  bool own_process = false;
  /// When set, a solve whose backend input is exactly that of an earlier one is answered from
  /// it (SolveCache).  Not consulted when verbose, or with threads or blas_threads other than 1.
  std::shared_ptr<SolveCache> cache;
  /// nullopt when valid, else "SolverOptions::<field> = <value>. Violated: <condition>".
  [[nodiscard]] std::optional<std::string> Validate() const;
};

struct SolveResult {
  SolveStatus status = SolveStatus::kNotRun;
  std::string message = "Solve was not called.";
  static constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  double primal_objective = kNaN;  ///< program cost at x (incl. constant)
  double dual_objective = kNaN;    ///< the backend's dual bound, in the same units
  double gap = kNaN;               ///< |p − d| / max(1, (|p| + |d|)/2)
  double max_violation = kNaN;     ///< Program::CheckPoint(x).worst_violation
  int iterations = -1;
  double solve_time_s = -1.0;      ///< [s] wall time of the backend call (0 when reused)
  /// Answered by SolverOptions::cache from an identical earlier solve, without the backend.
  bool reused = false;
  std::string backend;             ///< "sdpa", "dsdp", or "presolve" when no solver was needed
  std::string backend_phase;       ///< raw backend outcome, e.g. "pdOPT" or "DSDP_CONVERGED/PDFEASIBLE"
  VecX x;                          ///< all program variables (the last iterate if !HasSolution())
  /// One Y ⪰ 0 per LMI and one multiplier per linear constraint (y ≥ 0 for rows, free for
  /// equalities), for the Lagrangian cᵀx − Σ Yₖ•Mₖ(x) − Σ yᵣ eᵣ(x).  For kInfeasible they
  /// are instead a Farkas certificate (Σ Yₖ•Mₖ(x) + Σ yᵣ eᵣ(x) < 0 for every x), scaled so its
  /// largest weight is 1.
  std::vector<MatX> lmi_duals;
  VecX linear_duals;

  /// kSolved or kSolvedInaccurate.
  [[nodiscard]] bool HasSolution() const;
  /// Values at the solution; throw std::invalid_argument when !HasSolution() or on a bad handle.
  double GetSolution(Variable v) const;
  double GetSolution(const AffineExpr& e) const;
  MatX GetSolution(const SymmetricVariable& v) const;
  MatX GetSolution(const MatrixVariable& v) const;
  MatX GetSolution(const AffineMatrix& m) const;
  MatX GetDual(LmiId id) const;
  double GetDual(LinearConstraintId id) const;
  /// For kInfeasible: descriptions of the constraints the certificate relies on (weight
  /// trace(Yₖ)·max|coefficient of Mₖ| at least tol × the largest weight), in program order
  /// (LMIs first, then linear constraints).  Empty for any other status.
  std::vector<std::string> InfeasibleConstraintNames(const Program& program, double tol = 1e-3) const;
  /// One line: status, objective, gap, iterations, time, backend phase.
  std::string BriefReport() const;
};

namespace internal {
class SolveCacheAccess;
}

/// The outcomes of earlier solves, keyed by exactly what the backend receives: the equilibrated
/// SDPA data bit for bit (every block size and coefficient), the objective's constant and scale,
/// the backend's name and every option that reaches it.  The backends are deterministic on one
/// thread, so an identical input gives the identical raw outcome; that outcome is then finished
/// for the asking Program (its map back to the variables, its constraint names, the check of the
/// point), so a reused result equals the one the solve would have returned, except for
/// solve_time_s (0) and reused (true).  Thread-safe: a thread asking for an input another
/// thread is solving waits for that outcome (counted as a hit) rather than solving it again.
/// Keys are kept whole (no hash is trusted),
/// so memory grows with the data of the distinct solves until the cache is destroyed.
///
/// Used by the synthesize stage: at γ = 0 the nonlinearity channel does not enter the
/// Q-problem, so the second channel's μ search repeats the first channel's solves.
class SolveCache {
 public:
  SolveCache();
  ~SolveCache();
  SolveCache(const SolveCache&) = delete;
  SolveCache& operator=(const SolveCache&) = delete;

  int hits() const;    ///< solves answered from the cache
  int misses() const;  ///< solves that consulted the cache and ran the backend
  std::size_t size() const;  ///< distinct inputs stored

 private:
  friend class internal::SolveCacheAccess;
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

class SolverBackend {
 public:
  virtual ~SolverBackend() = default;
  /// Solves `program`.  Throws std::invalid_argument for invalid options; every solver outcome
  /// (including failures) is reported in the result, never by an exception or exit().
  [[nodiscard]] virtual SolveResult Solve(const Program& program,
                                          const SolverOptions& options) const = 0;
  virtual std::string name() const = 0;
};

std::unique_ptr<SolverBackend> MakeSdpaBackend();
std::unique_ptr<SolverBackend> MakeDsdpBackend();
/// The backend synthesis.solver names.
std::unique_ptr<SolverBackend> MakeBackend(SdpBackendKind kind);
/// "sdpa" or "dsdp" (the names of SdpBackendKind); anything else throws std::invalid_argument.
std::unique_ptr<SolverBackend> MakeBackend(std::string_view name);
std::vector<std::string> BackendNames();

/// Solves an SDPA sparse file (.dat-s) with SDPA, reading it with SDPA's own reader after our
/// parser has checked it (so a malformed file raises InputError instead of SDPA's exit()).
/// The result's x is the file's x vector (no Program; duals are left empty).  Used to check
/// that WriteSdpaFile output is what SDPA expects, and to re-run exported problems.
[[nodiscard]] SolveResult SolveSdpaFile(const std::string& path, const SolverOptions& options);

}  // namespace rcvs::sdp
