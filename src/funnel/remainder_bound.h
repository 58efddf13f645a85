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
  double gamma_direct = 0.0;   ///< Λ + higher_order + offset()/√μ: sup ‖g̃ − d̃ − d̃_u‖/‖η̃‖ (μ ≤ 0: Λ + higher_order)
  double gamma = 0.0;          ///< in the problem's channel: γ_direct·‖E⁺‖/σmin(F) for "paper"
  /// sup ‖D Δ₀‖ (scaled) of the real world's difference from the model on E_bound that is not
  /// proportional to the feedback torque ([uncertainty]: BoundedDisturbance / ω_s)
  double disturbance = 0.0;
  /// The bounded disturbance the proof carries: the defect and the real world's difference
  /// together (the offset d̄ of formulation "iss"; d̄/√μ in γ for "paper"; 2d in the hold).
  double offset() const { return defect + disturbance; }
};

/// The offset d̄_j = RemainderBound::offset() of each interval: the Q-problem's d̄ input in
/// formulation "iss" (ComputeQProblemConstants adds the input channel's share to it).
std::vector<double> RemainderOffsets(const std::vector<RemainderBound>& remainder);

/// The real world's difference from Eq. 57 in ω̇ [rad/s²] (docs/theory.md § The real world in the
/// proof): with the true inertia J in the relative set (1 − f)J̄ ⪯ J ⪯ (1 + f)J̄ (InertiaSet), the
/// wheels' torque (I + S)u + b (|s_i| ≤ s̄, |b_i| ≤ b̄), the gravity gradient τ_gg and a residual
/// torque (‖τ_res‖ ≤ τ̄),
///   Δ = J⁻¹((I + S)u + b + τ_gg + τ_res − ω × Jω) − J̄⁻¹(u − ω × J̄ω),   u = ū + ξ,
///   Δ = E_ω J̄⁻¹ξ + Δ₀,  E_ω = J⁻¹(S J̄ − ΔJ),  ‖E_ω‖ ≤ ε (InputGainFraction),
/// the feedback's part proportional to its own torque (a channel of the Q-problem), and the rest
/// ‖Δ₀‖ ≤ the sum of these terms for ‖ū‖ ≤ u_nom and ‖ω‖ ≤ ω_b (an offset).
struct DisturbanceBound {
  double inertia_torque = 0.0;    ///< ‖(J⁻¹ − J̄⁻¹)ū‖ ≤ f/((1 − f)λmin(J̄)) u_nom
  double inertia_gyro = 0.0;      ///< ω_b² (δ/ℓ + f/((1 − f)λmin) (λmax − λmin)(J̄)/2)
  double actuator = 0.0;          ///< (s̄ u_nom + √3 b̄)/ℓ
  double gravity_gradient = 0.0;  ///< 3 μ/R_min³ ((λmax − λmin)(J̄)/2 + f (λmax + λmin)(J̄)/2)/ℓ
  double residual = 0.0;          ///< τ̄/ℓ
  double total() const { return inertia_torque + inertia_gyro + actuator + gravity_gradient + residual; }
};

/// The offset part for body rates up to omega_bound [rad/s], the nominal torque ‖ū‖ ≤ u_nom [N·m]
/// and the ego at least R_min = a − range_max from the Earth's centre (a the target's orbit
/// radius, range_max [m] the largest ego–target range).
DisturbanceBound BoundedDisturbance(const Scenario& s, double omega_bound_rad_s, double u_nom_Nm, double range_max_m);

/// The inertia set of [uncertainty]: J = J̄^½(I + Δ̂)J̄^½ with Δ̂ symmetric, ‖Δ̂‖₂ ≤ f =
/// inertia_fraction < 1 (each principal moment within ±f of its own value, the relative form a
/// mass-properties budget states), and what the proof uses of it.
struct InertiaSet {
  double lmin = 0.0, lmax = 0.0;  ///< J̄'s smallest and largest principal moments [kg·m²]
  double fraction = 0.0;          ///< f
  Mat3 sqrt_J = Mat3::Zero();     ///< J̄^½
  double delta = 0.0;             ///< ‖J − J̄‖₂ ≤ δ = f λmax
  double ell = 0.0;               ///< λmin(J) ≥ ℓ = (1 − f)λmin
  double inv_diff = 0.0;          ///< ‖J⁻¹ − J̄⁻¹‖₂ ≤ f/((1 − f)λmin)
  double relative_gain = 0.0;     ///< ‖J⁻¹(J − J̄)‖₂ ≤ √(λmax/λmin) f/(1 − f)
};
InertiaSet InertiaSetOf(const Scenario& s);

/// ε = √(λmax/λmin) f/(1 − f) + s̄ λmax/ℓ: ‖E_ω‖ of the feedback torque's own error (above).
double InputGainFraction(const Scenario& s);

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
