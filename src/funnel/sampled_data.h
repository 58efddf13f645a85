// The certificate at the camera rate (docs/theory.md § Sampled-data feedback).  The deployed law
// takes a measurement y_k = η(t_k) + e_k at frames t_k with t_k+1 − t_k ≤ h and, between frames,
// propagates it with the certificate's own linear closed loop:
//   ŷ(t_k) = y_k,  dŷ/dt = (Ã(t) + B̃K̃(t)) ŷ,  u(t) = ū(t) + K(t) ŷ(t)      (scaled ŷ = D y).
// The torque cancels in the prediction error e(t) = ŷ(t) − η̃(t): ė = Ã e − g̃ + d̃, so e stays
// near the perception error e_k.  With Grönwall's inequality over one period
//   ‖P_c e(t)‖ ≤ s'_c ‖η̃(t)‖ + l'_c,
// and the continuous-time conditions of the funnel hold with (s'_c, l'_c) in place of the
// perception bound.  h = 0 gives s' = s, l' = l.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "core/types.h"
#include "funnel/problem.h"

namespace rcvs::funnel {

/// The hold bound of one interval (scaled coordinates; every constant a supremum over the
/// interval and the period before it).
struct SampledDataBound {
  double h = 0.0;        ///< [s] the measurement age covered: (k + 1) h + τ̄ (h alone when frames arrive on time)
  double a_sigma = 0.0;  ///< [1/s] max ‖rows σ of Ã‖ (σ̇ has no input)
  double a_omega = 0.0;  ///< [1/s] max ‖rows ω of Ã‖
  double g_sigma = 0.0;  ///< [1/s] ‖g̃_σ‖ ≤ g_σ ‖η̃‖ on E_bound (rows σ of the remainder)
  double g_omega = 0.0;  ///< [1/s] ‖g̃_ω‖ ≤ g_ω ‖η̃‖
  double defect = 0.0;   ///< [1/s] sup ‖d̃‖ of the interpolated nominal
  double a_cl = 0.0;     ///< [1/s] max ‖Ã + B̃K̃‖ (the predictor's growth)
  /// [1/s] the held feedback's drift per ‖η̃(t_k)‖: (1 + ε) b_K, b_K = ‖B̃K̃‖e^{a_cl h} +
  /// Σ_c ‖B̃K̃P_cᵀ‖s_c + ‖B̃K̃‖(e^{a_cl h} − 1) S, S = Σ_c s_c, ε the real world's input gain
  double b = 0.0;
  /// [1/s] (1 + ε) c_K + 2 sup‖d̃‖, c_K = Σ_c ‖B̃K̃P_cᵀ‖l_c + ‖B̃K̃‖(e^{a_cl h} − 1) L (d̃ the defect
  /// and the real world's offset)
  double c0 = 0.0;
  double phi = 0.0;      ///< [s] (e^{ah} − 1)/a, a = a_σ + a_ω + g_σ + g_ω
  double c1 = 0.0;       ///< [-] φ(a + b): ‖η̃(t_k)‖ ≤ (‖η̃(t)‖ + φ c₀)/(1 − c₁); must be < 1
  double p = 0.0, q = 0.0;              ///< ‖e(t) − e_k‖ ≤ p ‖η̃(t_k)‖ + q (all rows)
  double p_sigma = 0.0, q_sigma = 0.0;  ///< rows σ of e(t) − e_k
  double p_omega = 0.0, q_omega = 0.0;  ///< rows ω of e(t) − e_k
  double s = 0.0, l = 0.0;               ///< the scalar bound ‖e(t)‖ ≤ s‖η̃(t)‖ + l
  std::array<double, 3> s_c{}, l_c{};    ///< per channel (the interval's basis)
  bool ok() const { return c1 < 1.0; }
  /// h at which c₁ = φ(h)(a + b) reaches 1 with this interval's a and b.
  double longest_period() const;
};

/// The hold bound on every interval for the state bound `bound` (scaled, per node: every
/// funnel Q ⪯ bound, so the remainder bound on E_bound holds on the funnel) and the gain's norm
/// bound `k_bar` (used for an LMI gain; a fixed gain's own norms are used).
/// `error_scale` multiplies the interval's perception bound first (1: as recorded).
std::vector<SampledDataBound> SampledDataErrorBounds(const FunnelProblem& problem, const std::vector<Mat6>& bound,
                                                     double k_bar, double error_scale = 1.0);

/// One line naming the first interval whose hold bound does not close, or "" when all do.
std::string SampledDataFailure(const FunnelProblem& problem, const std::vector<SampledDataBound>& held);

}  // namespace rcvs::funnel
