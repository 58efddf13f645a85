// The M-problem (paper Eqs. 48–51 with docs/theory.md item 8; docs/theory.md § M-problem):
// estimate the local Lipschitz constant γ of the structured nonlinearity on each interval by
// sampling times and states in the current state bound.  Item 8: Δ is fitted to the model
// remainder g(η) alone (it does not depend on the perception error), and the error channel is
// treated exactly with γ_e = k̄.
//
// Inner problem (48) for one sample: min ‖Δ‖₂ s.t. E Δ a = g, a = F η.  It depends on Δ only
// through p = Δ a, and the least ‖Δ‖₂ with Δ a = p is ‖p‖/‖a‖ (Δ = p aᵀ/‖a‖², rank one), so
//   Γ(η) = ‖E⁺ g‖ / ‖F η‖,   E⁺ = Eᵀ(E Eᵀ)⁻¹  (the least-norm p with E p = g).
#pragma once

#include <cstdint>
#include <vector>

#include "core/types.h"
#include "funnel/problem.h"

namespace rcvs::funnel {

/// Closed-form inner problem: min ‖Δ‖₂ s.t. E Δ a = g.  E_pinv = E⁺ (precomputed).  Returns 0
/// when g = 0 and +inf when a = 0 but g ≠ 0.
double InnerGamma(const MatX& E_pinv, const VecX& g, const VecX& a);

/// The rank-one minimiser Δ* = p aᵀ/‖a‖² (for tests).
MatX InnerMinimizer(const MatX& E_pinv, const VecX& g, const VecX& a);

struct MProblemOptions {
  int samples_per_interval = 2000;  ///< N_s
  double boundary_fraction = 0.5;   ///< share of samples on the boundary of the bound
  int threads = 1;
  std::uint64_t seed = 1;
};

struct MProblemResult {
  std::vector<double> gamma;       ///< per interval, max Γ over its samples
  std::vector<double> worst_t;     ///< [s] time of the worst sample per interval
  std::vector<Vec6> worst_eta;     ///< scaled η of the worst sample per interval
  long samples = 0;
  double seconds = 0.0;
};

/// Samples N_s (time, η̃) per interval: t uniform on the interval, η̃ in E_{Q(t)} with Q(t) the
/// first-order hold of `bound` (scaled, per node) — uniform in the ellipsoid and, for a share,
/// uniform on its boundary.  Deterministic for a seed, independent of the thread count.
MProblemResult SolveMProblem(const FunnelProblem& problem, const std::vector<Mat6>& bound, const MProblemOptions& opt);

/// A point uniform in the unit ball of R^n (boundary: on the unit sphere) from a 64-bit stream.
template <class Rng>
Vec6 SampleUnitBall6(Rng& rng, bool on_boundary);

}  // namespace rcvs::funnel

#include <random>

namespace rcvs::funnel {
template <class Rng>
Vec6 SampleUnitBall6(Rng& rng, bool on_boundary) {
  std::normal_distribution<double> n01(0.0, 1.0);
  Vec6 v;
  for (int i = 0; i < 6; ++i) v[i] = n01(rng);
  v.normalize();
  if (on_boundary) return v;
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  return v * std::pow(u01(rng), 1.0 / 6.0);
}
}  // namespace rcvs::funnel
