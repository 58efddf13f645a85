// A rigorous upper bound of the model remainder γ (docs/theory.md § Rigorous γ): for every t of an
// interval and every η̃ in the ellipsoid E_bound(t),
//   ‖g̃(η̃, t) − d̃(t)‖ ≤ γ_j ‖η̃‖  whenever ‖η̃‖² ≥ μ   (direct channel),
// with g̃ = D[f(x̄+η, ū) − f(x̄, ū) − A_FOH(t)η] and d̃ = D[x̄̇ − f(x̄, ū)] the interpolation defect of
// the nominal.  The attitude dynamics are polynomial (MRP kinematics cubic, Euler's equation
// quadratic), so f(x̄+η) − f(x̄) − A(x̄)η is exactly a quadratic plus a cubic form in η, bounded by
// norm inequalities on the ellipsoid's σ and ω extents; the time dependence (|σ̄(t)|, |ω̄(t)|,
// A(x̄(t)) − A_FOH(t), d̃(t)) is bounded by Bernstein coefficients on each piece between nominal
// rows, where x̄ is one cubic and ū one affine function of t.  The sampled maximum of the
// M-problem stays a lower bound beside it.
#pragma once

#include <vector>

#include "core/types.h"
#include "funnel/problem.h"

namespace rcvs::funnel {

/// The parts of the bound on one interval (every one a supremum over the interval).
struct RemainderBound {
  double linearisation = 0.0;  ///< Λ = sup_t ‖D(A(x̄(t)) − A_FOH(t))D⁻¹‖₂ (the FOH's own error)
  double higher_order = 0.0;   ///< sup of the quadratic + cubic Taylor terms' ‖·‖/‖η̃‖ on E_bound
  double higher_order_sigma = 0.0;  ///< the same for the σ rows alone (MRP kinematics)
  double higher_order_omega = 0.0;  ///< the same for the ω rows alone (Euler's equation)
  double defect = 0.0;         ///< sup_t ‖d̃(t)‖ (absolute; enters as defect/√μ, or as the offset d̄ when μ ≤ 0)
  double sigma_nom_max = 0.0;  ///< sup_t |σ̄(t)|
  double omega_nom_max = 0.0;  ///< sup_t |ω̄(t)| [rad/s]
  double rho_sigma = 0.0;      ///< √λmax of the bound's σ block (scaled), max of the two nodes
  double rho_omega = 0.0;      ///< √λmax of the bound's ω block (scaled)
  double gamma_direct = 0.0;   ///< Λ + higher_order + defect/√μ: sup ‖g̃ − d̃‖/‖η̃‖ (μ ≤ 0: Λ + higher_order)
  double gamma = 0.0;          ///< in the problem's channel: γ_direct·‖E⁺‖/σmin(F) for "paper"
};

/// sup over unit w of ‖J⁻¹((Jw) × w)‖ is at most ‖J⁻¹‖₂ (λmax(J) − λmin(J))/2, because
/// (Jw) × w = ((J − cI)w) × w for every c.
double EulerQuadraticBound(const Mat3& J);

/// The bound on every interval j, for the state bound `bound` (scaled, per node; FOH between
/// nodes) and the μ-region ‖η̃‖² < μ outside which the decrease condition is imposed.  μ ≤ 0
/// (formulation "iss"): γ bounds ‖g̃‖/‖η̃‖ on all of E_bound and the defect is left out of it
/// (the Q-problem carries it as the offset d̄ = `defect`).
std::vector<RemainderBound> RigorousRemainderBound(const FunnelProblem& problem, const std::vector<Mat6>& bound,
                                                   double mu);

/// The γ_j of RigorousRemainderBound only.
std::vector<double> RigorousGamma(const FunnelProblem& problem, const std::vector<Mat6>& bound, double mu);

}  // namespace rcvs::funnel
