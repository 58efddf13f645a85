#include "sdp/internal/solve_common.h"

#include <algorithm>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <unordered_map>
#include <unordered_set>

#include "core/blas.h"
#include "core/error.h"

namespace rcvs::sdp::internal {
namespace {

double PowerOfTwoNear(double v) {
  if (!(v > 0.0) || !std::isfinite(v)) return 1.0;
  return std::ldexp(1.0, static_cast<int>(std::lround(std::log2(v))));
}

std::string Sci(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.3g", v);
  return buf;
}

double MaxAbsData(const AffineExpr& e) {
  double m = std::abs(e.constant());
  for (const Term& t : e.terms()) m = std::max(m, std::abs(t.coefficient));
  return m;
}

// Fills the multipliers of the equalities (entries that are NaN in `linear`) from
// stationarity, c − Σ Yₖ•Mₖⱼ − Σ yᵣ aᵣⱼ = Σ λₑ aₑⱼ (for a certificate, with 0 in place of c), by
// least squares over the variables that appear in the equalities.
void CompleteEqualityDuals(const Program& program, const std::vector<MatX>& lmi, VecX& linear,
                           bool certificate) {
  const auto& lin = program.linear_constraints();
  std::vector<int> eqs;
  for (int r = 0; r < static_cast<int>(lin.size()); ++r)
    if (std::isnan(linear[r])) eqs.push_back(r);
  if (eqs.empty()) return;
  VecX g = VecX::Zero(program.num_variables());
  for (std::size_t k = 0; k < lmi.size(); ++k) {
    const AffineMatrix& M = program.lmis()[k].matrix;
    if (lmi[k].size() == 0) continue;
    for (int j = 0; j < M.cols(); ++j)
      for (int i = 0; i < M.rows(); ++i)
        for (const Term& t : M(i, j).terms()) g[t.index] += lmi[k](i, j) * t.coefficient;
  }
  for (int r = 0; r < static_cast<int>(lin.size()); ++r) {
    if (std::isnan(linear[r])) continue;
    for (const Term& t : lin[r].expr.terms()) g[t.index] += linear[r] * t.coefficient;
  }
  VecX rhs = -g;
  if (!certificate) {
    for (const Term& t : program.cost().terms()) rhs[t.index] += t.coefficient;
  }
  std::vector<int> cols;
  for (int r : eqs)
    for (const Term& t : lin[r].expr.terms()) cols.push_back(t.index);
  std::sort(cols.begin(), cols.end());
  cols.erase(std::unique(cols.begin(), cols.end()), cols.end());
  MatX A = MatX::Zero(static_cast<int>(cols.size()), static_cast<int>(eqs.size()));
  VecX b(static_cast<int>(cols.size()));
  for (std::size_t i = 0; i < cols.size(); ++i) b[i] = rhs[cols[i]];
  for (std::size_t e = 0; e < eqs.size(); ++e) {
    for (const Term& t : lin[eqs[e]].expr.terms()) {
      const auto it = std::lower_bound(cols.begin(), cols.end(), t.index);
      A(it - cols.begin(), e) = t.coefficient;
    }
  }
  const VecX lambda = A.size() > 0 ? VecX(A.colPivHouseholderQr().solve(b)) : VecX::Zero(eqs.size());
  for (std::size_t e = 0; e < eqs.size(); ++e) linear[eqs[e]] = lambda[e];
}

std::string Describe(const std::string& backend, const std::string& phase) {
  return backend + " (phase " + phase + ")";
}

// The certificate is a direction: scale it so the largest weight is 1.
void NormaliseCertificate(const Program& program, std::vector<MatX>& lmi, VecX& linear) {
  const std::vector<double> w = CertificateWeights(program, lmi, linear);
  const double wmax = w.empty() ? 0.0 : *std::max_element(w.begin(), w.end());
  if (!(wmax > 0.0) || !std::isfinite(wmax)) return;
  for (MatX& Y : lmi) Y /= wmax;
  linear /= wmax;
}

void FillInfeasibleMessage(const Program& program, const std::string& why, SolveResult& r) {
  const std::vector<std::string> names = r.InfeasibleConstraintNames(program);
  r.message = "The problem is infeasible: " + why + ".";
  if (names.empty()) {
    r.message += " The certificate singles out no constraint; check the constraint data.";
  } else {
    r.message += " Relax one or more of: " + JoinQuoted(names) + ".";
  }
}

}  // namespace

std::vector<double> CertificateWeights(const Program& program, const std::vector<MatX>& lmi,
                                       const VecX& linear) {
  std::vector<double> w;
  for (std::size_t k = 0; k < program.lmis().size(); ++k) {
    const AffineMatrix& M = program.lmis()[k].matrix;
    double scale = 0.0;
    for (int j = 0; j < M.cols(); ++j)
      for (int i = 0; i < M.rows(); ++i) scale = std::max(scale, MaxAbsData(M(i, j)));
    const double tr = k < lmi.size() && lmi[k].size() > 0 ? lmi[k].trace() : 0.0;
    w.push_back(std::abs(tr) * scale);
  }
  const auto& lin = program.linear_constraints();
  for (std::size_t r = 0; r < lin.size(); ++r) {
    const double y = static_cast<Eigen::Index>(r) < linear.size() ? linear[r] : 0.0;
    w.push_back(std::isfinite(y) ? std::abs(y) * MaxAbsData(lin[r].expr) : 0.0);
  }
  return w;
}

Scaling ComputeScaling(const SdpaProblemData& data, bool enabled) {
  Scaling s;
  for (const SdpaBlock& b : data.blocks) {
    s.block.push_back(VecX::Ones(b.kind == SdpaBlockKind::kLp ? b.size : 1));
  }
  if (!enabled) return s;
  std::vector<VecX> maxabs;
  for (const VecX& v : s.block) maxabs.push_back(VecX::Zero(v.size()));
  // Coefficients of the variables only (F₁…F_m): F₀ is what the variables must balance.
  for (std::size_t i = 1; i < data.F.size(); ++i) {
    for (const SdpaEntry& e : data.F[i]) {
      const int slot = data.blocks[e.block].kind == SdpaBlockKind::kLp ? e.row : 0;
      maxabs[e.block][slot] = std::max(maxabs[e.block][slot], std::abs(e.value));
    }
  }
  for (std::size_t b = 0; b < s.block.size(); ++b)
    for (int k = 0; k < s.block[b].size(); ++k) s.block[b][k] = PowerOfTwoNear(1.0 / maxabs[b][k]);
  const double cmax = data.c.size() ? data.c.cwiseAbs().maxCoeff() : 0.0;
  s.cost = cmax > 0.0 ? PowerOfTwoNear(1.0 / cmax) : 1.0;
  return s;
}

SdpaProblemData ApplyScaling(const SdpaProblemData& data, const Scaling& s) {
  SdpaProblemData out = data;
  for (auto& f : out.F) {
    for (SdpaEntry& e : f) {
      const int slot = out.blocks[e.block].kind == SdpaBlockKind::kLp ? e.row : 0;
      e.value *= s.block[e.block][slot];
    }
  }
  out.c *= s.cost;
  return out;
}

double RelativeGap(double p, double d) {
  return std::abs(p - d) / std::max(1.0, 0.5 * (std::abs(p) + std::abs(d)));
}

void RequireValid(const SolverOptions& options) {
  if (auto why = options.Validate()) throw std::invalid_argument(*why);
}

void SetBlasThreads(int n) { SetOpenBlasThreads(n); }

SolveResult FinishResult(const Program& program, const SdpaProblemData& data, const Scaling& scaling,
                         const RawOutcome& raw, const SolverOptions& options,
                         const std::string& backend) {
  SolveResult r;
  r.backend = backend;
  r.backend_phase = raw.phase;
  r.iterations = raw.iterations;
  r.solve_time_s = raw.solve_time_s;
  const double sigma = scaling.cost;
  r.primal_objective = raw.primal_objective / sigma + data.objective_constant;
  r.dual_objective = raw.dual_objective / sigma + data.objective_constant;
  r.gap = RelativeGap(r.primal_objective, r.dual_objective);
  if (raw.z.size() == data.m) r.x = data.ProgramPoint(raw.z);

  // Duals back in program units: Yₖ = (s_b/σ)·Y'_b (see Scaling).
  const int num_lmis = static_cast<int>(program.lmis().size());
  const auto& lin = program.linear_constraints();
  std::vector<MatX> lmi(num_lmis);
  for (int k = 0; k < num_lmis; ++k) lmi[k] = MatX::Zero(program.lmis()[k].matrix.rows(), program.lmis()[k].matrix.rows());
  VecX linear = VecX::Zero(static_cast<int>(lin.size()));
  for (std::size_t r2 = 0; r2 < lin.size(); ++r2)
    if (lin[r2].kind == LinearConstraintKind::kEqualZero) linear[r2] = SolveResult::kNaN;
  const bool have_duals = raw.block_duals.size() == data.blocks.size();
  if (have_duals) {
    for (std::size_t b = 0; b < data.blocks.size(); ++b) {
      const SdpaBlock& blk = data.blocks[b];
      if (blk.kind == SdpaBlockKind::kSdp) {
        lmi[blk.lmi] = raw.block_duals[b] * (scaling.block[b][0] / sigma);
      } else {
        for (int d = 0; d < blk.size; ++d)
          linear[blk.linear_rows[d]] = raw.block_duals[b](d, 0) * (scaling.block[b][d] / sigma);
      }
    }
  }

  SolveStatus status = raw.status;
  std::string note;
  if (status == SolveStatus::kSolved || status == SolveStatus::kSolvedInaccurate) {
    if (r.x.size() != program.num_variables()) {
      status = SolveStatus::kNumericalError;
      note = "the backend reported success but returned no solution";
    } else {
      const PointCheck check = program.CheckPoint(r.x);
      r.max_violation = check.worst_violation;
      if (!std::isfinite(r.primal_objective) || !r.x.allFinite()) {
        status = SolveStatus::kNumericalError;
        note = "the returned point or objective is not finite";
      } else if (check.worst_violation > 1000.0 * options.violation_tolerance) {
        // Never hand out a point that does not satisfy the constraints.
        status = SolveStatus::kNumericalError;
        note = "the returned point violates '" + check.worst_constraint + "' by " +
               Sci(check.worst_violation) + " (relative), so it was rejected";
      } else if (check.worst_violation > options.violation_tolerance) {
        status = SolveStatus::kSolvedInaccurate;
        note = "the returned point violates '" + check.worst_constraint + "' by " +
               Sci(check.worst_violation) + " (relative, above violation_tolerance " +
               Sci(options.violation_tolerance) + ")";
      }
    }
  }
  if (status == SolveStatus::kInfeasible) {
    CompleteEqualityDuals(program, lmi, linear, /*certificate=*/true);
    NormaliseCertificate(program, lmi, linear);
  } else if (have_duals) {
    CompleteEqualityDuals(program, lmi, linear, /*certificate=*/false);
  }
  r.lmi_duals = std::move(lmi);
  r.linear_duals = std::move(linear);
  r.status = status;

  const std::string who = Describe(backend, raw.phase);
  const std::string it = std::to_string(raw.iterations) + " iterations";
  switch (status) {
    case SolveStatus::kSolved:
      r.message = "Solved by " + who + " in " + it + ": objective " + Sci(r.primal_objective) +
                  ", relative gap " + Sci(r.gap) + ".";
      break;
    case SolveStatus::kSolvedInaccurate:
      r.message = "Solved inaccurately by " + who + " in " + it + ": " +
                  (note.empty() ? "the relative gap " + Sci(r.gap) + " is above gap_tolerance " +
                                      Sci(options.gap_tolerance) + " (at most " +
                                      Sci(options.inaccurate_gap_tolerance) + " is accepted)"
                                : note) +
                  "; objective " + Sci(r.primal_objective) + ". Check the solution before relying on it.";
      break;
    case SolveStatus::kInfeasible:
      FillInfeasibleMessage(program, "no point satisfies all constraints (" + who + ")", r);
      break;
    case SolveStatus::kDualInfeasible:
      r.message = "The cost is unbounded below on the feasible set (" + who +
                  "). Bound the variables in the cost or check its sign.";
      break;
    case SolveStatus::kIterationLimit:
      r.message = who + " stopped at the iteration limit (" + std::to_string(options.max_iterations) +
                  ") with relative gap " + Sci(r.gap) +
                  ". Raise SolverOptions::max_iterations or rescale the problem.";
      break;
    case SolveStatus::kNumericalError:
      r.message = who + " failed after " + it + ": " +
                  (note.empty() ? (raw.detail.empty() ? "numerical trouble" : raw.detail) : note) +
                  ". Rescale the problem (variables and constraints of similar magnitude) or "
                  "try the other backend.";
      break;
    case SolveStatus::kNotRun:
      r.message = "Solve was not called.";
      break;
  }
  return r;
}

SolveResult PresolvedResult(const Program& program, const SdpaProblemData& data) {
  RCVS_DEMAND(data.presolved.has_value());
  const PresolveOutcome& out = *data.presolved;
  SolveResult r;
  r.backend = "presolve";
  r.backend_phase = "presolve";
  r.iterations = 0;
  r.solve_time_s = 0.0;
  r.status = out.status;
  const int num_lmis = static_cast<int>(program.lmis().size());
  const auto& lin = program.linear_constraints();
  switch (out.status) {
    case SolveStatus::kSolved: {
      r.x = data.ProgramPoint(VecX::Zero(0));
      r.primal_objective = r.dual_objective = program.EvaluateCost(r.x);
      r.gap = 0.0;
      r.max_violation = program.CheckPoint(r.x).worst_violation;
      r.lmi_duals.clear();
      for (int k = 0; k < num_lmis; ++k) {
        const int n = program.lmis()[k].matrix.rows();
        r.lmi_duals.push_back(MatX::Zero(n, n));
      }
      r.linear_duals = VecX::Zero(static_cast<int>(lin.size()));
      for (std::size_t i = 0; i < lin.size(); ++i)
        if (lin[i].kind == LinearConstraintKind::kEqualZero) r.linear_duals[i] = SolveResult::kNaN;
      CompleteEqualityDuals(program, r.lmi_duals, r.linear_duals, /*certificate=*/false);
      r.message = "Solved in presolve: " + out.reason + "; objective " + Sci(r.primal_objective) + ".";
      break;
    }
    case SolveStatus::kInfeasible: {
      std::vector<MatX> lmi = out.lmi_duals;
      lmi.resize(num_lmis);
      for (int k = 0; k < num_lmis; ++k) {
        const int n = program.lmis()[k].matrix.rows();
        if (lmi[k].size() == 0) lmi[k] = MatX::Zero(n, n);
      }
      VecX linear = out.linear_duals;
      CompleteEqualityDuals(program, lmi, linear, /*certificate=*/true);
      NormaliseCertificate(program, lmi, linear);
      r.lmi_duals = std::move(lmi);
      r.linear_duals = std::move(linear);
      FillInfeasibleMessage(program, out.reason, r);
      break;
    }
    case SolveStatus::kDualInfeasible:
      r.message = "The cost is unbounded below: " + out.reason +
                  ". Constrain those variables or remove them from the cost.";
      break;
    case SolveStatus::kSolvedInaccurate:
    case SolveStatus::kIterationLimit:
    case SolveStatus::kNumericalError:
    case SolveStatus::kNotRun:
      RCVS_DEMAND(false && "presolve produces kSolved, kInfeasible or kDualInfeasible only");
  }
  return r;
}

}  // namespace rcvs::sdp::internal

namespace rcvs::sdp {

struct SolveCache::Impl {
  mutable std::mutex mutex;
  std::condition_variable stored;  ///< notified when a pending key is stored or given up
  std::unordered_map<std::string, internal::RawOutcome> outcomes;
  std::unordered_set<std::string> pending;  ///< keys being solved by some thread
  int hits = 0;
  int misses = 0;
};

SolveCache::SolveCache() : impl_(std::make_unique<Impl>()) {}
SolveCache::~SolveCache() = default;
int SolveCache::hits() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->hits;
}
int SolveCache::misses() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->misses;
}
std::size_t SolveCache::size() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->outcomes.size();
}

}  // namespace rcvs::sdp

namespace rcvs::sdp::internal {

class SolveCacheAccess {
 public:
  // The stored outcome of `key`; while another thread solves the same key, waits for its
  // outcome instead of solving it a second time.  nullopt: a miss, and the key is now pending
  // for the caller, who must Store or Abandon it.
  static std::optional<RawOutcome> Find(SolveCache& cache, const std::string& key) {
    SolveCache::Impl& c = *cache.impl_;
    std::unique_lock<std::mutex> lock(c.mutex);
    for (;;) {
      const auto it = c.outcomes.find(key);
      if (it != c.outcomes.end()) {
        ++c.hits;
        return it->second;
      }
      if (c.pending.count(key) == 0) break;
      c.stored.wait(lock);
    }
    ++c.misses;
    c.pending.insert(key);
    return std::nullopt;
  }
  static void Store(SolveCache& cache, std::string key, const RawOutcome& raw) {
    SolveCache::Impl& c = *cache.impl_;
    {
      std::lock_guard<std::mutex> lock(c.mutex);
      c.pending.erase(key);
      c.outcomes.emplace(std::move(key), raw);
    }
    c.stored.notify_all();
  }
  // A pending key whose solve threw: a waiting thread solves it itself.
  static void Abandon(SolveCache& cache, const std::string& key) {
    SolveCache::Impl& c = *cache.impl_;
    {
      std::lock_guard<std::mutex> lock(c.mutex);
      c.pending.erase(key);
    }
    c.stored.notify_all();
  }
};

namespace {

// The bytes of everything a backend's solve_scaled reads: the scaled data (not the names, the
// presolve map or the comments, which only FinishResult uses), the objective's constant and
// scale, and the options (verbose excluded: the cache is bypassed then; violation_tolerance too:
// only FinishResult reads it, and that runs for the asking program on every hit).
class KeyWriter {
 public:
  template <typename T>
  void Put(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    const auto* p = reinterpret_cast<const char*>(&v);
    bytes_.append(p, sizeof(T));
  }
  void Put(const std::string& s) {
    Put(s.size());
    bytes_.append(s);
  }
  std::string Take() { return std::move(bytes_); }

 private:
  std::string bytes_;
};

std::string CacheKey(const SdpaProblemData& scaled, const SdpaProblemData& data, const Scaling& scaling,
                     const SolverOptions& o, const std::string& backend) {
  KeyWriter k;
  k.Put(backend);
  k.Put(o.max_iterations);
  k.Put(o.gap_tolerance);
  k.Put(o.feasibility_tolerance);
  k.Put(o.inaccurate_gap_tolerance);
  k.Put(o.objective_lower_bound);
  k.Put(o.objective_upper_bound);
  k.Put(o.scale_problem);
  k.Put(o.threads);
  k.Put(o.blas_threads);
  k.Put(data.objective_constant);
  k.Put(scaling.cost);
  k.Put(scaled.m);
  k.Put(scaled.blocks.size());
  for (const SdpaBlock& b : scaled.blocks) {
    k.Put(b.kind);
    k.Put(b.size);
  }
  k.Put(static_cast<std::size_t>(scaled.c.size()));
  for (Eigen::Index i = 0; i < scaled.c.size(); ++i) k.Put(scaled.c[i]);
  k.Put(scaled.F.size());
  for (const auto& Fi : scaled.F) {
    k.Put(Fi.size());
    for (const SdpaEntry& e : Fi) {
      k.Put(e.block);
      k.Put(e.row);
      k.Put(e.col);
      k.Put(e.value);
    }
  }
  return k.Take();
}

}  // namespace

SolveResult SolveScaledProgram(
    const Program& program, const SolverOptions& options, const std::string& backend_name,
    const std::function<void(const SdpaProblemData&, const SdpaProblemData&, const Scaling&, RawOutcome&)>& solve_scaled) {
  RequireValid(options);
  const SdpaProblemData data(program);
  if (data.presolved) return PresolvedResult(program, data);
  const Scaling scaling = ComputeScaling(data, options.scale_problem);
  const SdpaProblemData scaled = ApplyScaling(data, scaling);
  RawOutcome raw;
  if (auto why = scaled.Validate()) {
    raw.status = SolveStatus::kNumericalError;
    raw.phase = "not started";
    raw.detail = "internal error: the SDP data failed validation (" + *why + ")";
    return FinishResult(program, data, scaling, raw, options, backend_name);
  }
  // One thread everywhere, so the backend is deterministic and an identical input may be answered
  // by an earlier outcome (SolveCache).
  const bool cached = options.cache && !options.verbose && options.threads == 1 && options.blas_threads == 1;
  if (!cached) {
    solve_scaled(scaled, data, scaling, raw);
    return FinishResult(program, data, scaling, raw, options, backend_name);
  }
  std::string key = CacheKey(scaled, data, scaling, options, backend_name);
  if (std::optional<RawOutcome> earlier = SolveCacheAccess::Find(*options.cache, key)) {
    earlier->solve_time_s = 0.0;
    SolveResult r = FinishResult(program, data, scaling, *earlier, options, backend_name);
    r.reused = true;
    return r;
  }
  try {
    solve_scaled(scaled, data, scaling, raw);
  } catch (...) {
    SolveCacheAccess::Abandon(*options.cache, key);
    throw;
  }
  SolveCacheAccess::Store(*options.cache, std::move(key), raw);
  return FinishResult(program, data, scaling, raw, options, backend_name);
}

SolveResult ScaledBackend::Solve(const Program& program, const SolverOptions& options) const {
  return SolveScaledProgram(program, options, name(),
                            [&](const SdpaProblemData& scaled, const SdpaProblemData& data, const Scaling& scaling,
                                RawOutcome& raw) { SolveScaled(scaled, data, scaling, options, raw); });
}

}  // namespace rcvs::sdp::internal
