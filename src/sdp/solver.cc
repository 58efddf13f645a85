#include "sdp/solver.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "core/io.h"
#include "sdp/internal/solve_common.h"

namespace rcvs::sdp {
namespace {

std::string Num(double v) { return FormatShort(v, 6); }

}  // namespace

std::string_view to_string(SolveStatus status) {
  switch (status) {
    case SolveStatus::kSolved: return "kSolved";
    case SolveStatus::kSolvedInaccurate: return "kSolvedInaccurate";
    case SolveStatus::kInfeasible: return "kInfeasible";
    case SolveStatus::kDualInfeasible: return "kDualInfeasible";
    case SolveStatus::kIterationLimit: return "kIterationLimit";
    case SolveStatus::kNumericalError: return "kNumericalError";
    case SolveStatus::kNotRun: return "kNotRun";
  }
  return "unknown";
}

std::optional<std::string> SolverOptions::Validate() const {
  auto bad = [](const std::string& field, const std::string& value, const std::string& rule) {
    return std::optional<std::string>("SolverOptions::" + field + " = " + value +
                                      ". Violated: " + rule);
  };
  if (max_iterations < 1) return bad("max_iterations", std::to_string(max_iterations), "max_iterations >= 1");
  if (!(gap_tolerance > 0.0 && gap_tolerance < 1.0))
    return bad("gap_tolerance", Num(gap_tolerance), "0 < gap_tolerance < 1");
  if (!(feasibility_tolerance > 0.0 && feasibility_tolerance < 1.0))
    return bad("feasibility_tolerance", Num(feasibility_tolerance), "0 < feasibility_tolerance < 1");
  if (!(inaccurate_gap_tolerance >= gap_tolerance && inaccurate_gap_tolerance < 1.0))
    return bad("inaccurate_gap_tolerance", Num(inaccurate_gap_tolerance),
               "gap_tolerance <= inaccurate_gap_tolerance < 1");
  if (!(violation_tolerance > 0.0 && violation_tolerance < 1e-2))
    return bad("violation_tolerance", Num(violation_tolerance), "0 < violation_tolerance < 1e-2");
  if (!(objective_lower_bound < 0.0) || !std::isfinite(objective_lower_bound))
    return bad("objective_lower_bound", Num(objective_lower_bound), "-inf < objective_lower_bound < 0");
  if (!(objective_upper_bound > 0.0) || !std::isfinite(objective_upper_bound))
    return bad("objective_upper_bound", Num(objective_upper_bound), "0 < objective_upper_bound < inf");
  if (threads < 1) return bad("threads", std::to_string(threads), "threads >= 1");
  if (blas_threads < 0) return bad("blas_threads", std::to_string(blas_threads), "blas_threads >= 0");
  return std::nullopt;
}

std::optional<SolveStatus> SolveStatusFromName(std::string_view name) {
  for (SolveStatus s : {SolveStatus::kSolved, SolveStatus::kSolvedInaccurate, SolveStatus::kInfeasible,
                        SolveStatus::kDualInfeasible, SolveStatus::kIterationLimit, SolveStatus::kNumericalError,
                        SolveStatus::kNotRun}) {
    if (to_string(s) == name) return s;
  }
  return std::nullopt;
}

bool HasSolution(SolveStatus status) {
  return status == SolveStatus::kSolved || status == SolveStatus::kSolvedInaccurate;
}

bool SolveResult::HasSolution() const { return sdp::HasSolution(status); }

namespace {
void RequireSolution(const SolveResult& r, const char* what) {
  if (!r.HasSolution()) {
    throw std::invalid_argument(std::string("SolveResult::") + what + ": the result has status " +
                                std::string(to_string(r.status)) +
                                ", so there is no solution to read (" + r.message + ")");
  }
}
int RequireIndex(const SolveResult& r, int index, const char* what) {
  if (index < 0 || index >= r.x.size()) {
    throw std::invalid_argument(std::string("SolveResult::") + what + ": variable index " +
                                std::to_string(index) + " is outside the solution vector of size " +
                                std::to_string(r.x.size()) + " (a handle from another Program?).");
  }
  return index;
}
}  // namespace

double SolveResult::GetSolution(Variable v) const {
  RequireSolution(*this, "GetSolution");
  return x[RequireIndex(*this, v.index, "GetSolution")];
}

double SolveResult::GetSolution(const AffineExpr& e) const {
  RequireSolution(*this, "GetSolution");
  return e.Evaluate(x);
}

MatX SolveResult::GetSolution(const SymmetricVariable& v) const {
  RequireSolution(*this, "GetSolution");
  MatX m(v.rows(), v.cols());
  for (int j = 0; j < v.cols(); ++j)
    for (int i = 0; i < v.rows(); ++i) m(i, j) = x[RequireIndex(*this, v(i, j).index, "GetSolution")];
  return m;
}

MatX SolveResult::GetSolution(const MatrixVariable& v) const {
  RequireSolution(*this, "GetSolution");
  MatX m(v.rows(), v.cols());
  for (int j = 0; j < v.cols(); ++j)
    for (int i = 0; i < v.rows(); ++i) m(i, j) = x[RequireIndex(*this, v(i, j).index, "GetSolution")];
  return m;
}

MatX SolveResult::GetSolution(const AffineMatrix& m) const {
  RequireSolution(*this, "GetSolution");
  return m.Evaluate(x);
}

MatX SolveResult::GetDual(LmiId id) const {
  if (id.index < 0 || id.index >= static_cast<int>(lmi_duals.size())) {
    throw std::invalid_argument("SolveResult::GetDual: LmiId " + std::to_string(id.index) +
                                " is outside the " + std::to_string(lmi_duals.size()) +
                                " LMI duals of this result (status " + std::string(to_string(status)) + ").");
  }
  return lmi_duals[id.index];
}

double SolveResult::GetDual(LinearConstraintId id) const {
  if (id.index < 0 || id.index >= linear_duals.size()) {
    throw std::invalid_argument("SolveResult::GetDual: LinearConstraintId " + std::to_string(id.index) +
                                " is outside the " + std::to_string(linear_duals.size()) +
                                " linear duals of this result (status " + std::string(to_string(status)) + ").");
  }
  return linear_duals[id.index];
}

std::vector<std::string> SolveResult::InfeasibleConstraintNames(const Program& program, double tol) const {
  std::vector<std::string> names;
  if (status != SolveStatus::kInfeasible) return names;
  const std::vector<double> w = internal::CertificateWeights(program, lmi_duals, linear_duals);
  const double wmax = w.empty() ? 0.0 : *std::max_element(w.begin(), w.end());
  if (!(wmax > 0.0) || !std::isfinite(wmax)) return names;
  const std::size_t num_lmis = program.lmis().size();
  for (std::size_t k = 0; k < w.size(); ++k) {
    if (w[k] < tol * wmax) continue;
    names.push_back(k < num_lmis ? program.lmis()[k].description
                                 : program.linear_constraints()[k - num_lmis].description);
  }
  return names;
}

std::string SolveResult::BriefReport() const {
  return std::string(to_string(status)) + ": objective " + Num(primal_objective) + ", dual " +
         Num(dual_objective) + ", gap " + Num(gap) + ", violation " + Num(max_violation) + ", " +
         std::to_string(iterations) + " iterations, " + Num(solve_time_s) + " s, " + backend +
         " phase " + backend_phase;
}

std::unique_ptr<SolverBackend> MakeBackend(SdpBackendKind kind) {
  switch (kind) {
    case SdpBackendKind::kSdpa:
      return MakeSdpaBackend();
    case SdpBackendKind::kDsdp:
      return MakeDsdpBackend();
  }
  throw std::invalid_argument("MakeBackend: unknown SdpBackendKind");
}

std::unique_ptr<SolverBackend> MakeBackend(std::string_view name) {
  if (const auto kind = TryParseEnum<SdpBackendKind>(name)) return MakeBackend(*kind);
  throw std::invalid_argument("MakeBackend: unknown SDP backend '" + std::string(name) + "'; the backends are " +
                              EnumChoicesText<SdpBackendKind>() + ".");
}

std::vector<std::string> BackendNames() { return EnumNameList<SdpBackendKind>(); }

}  // namespace rcvs::sdp
