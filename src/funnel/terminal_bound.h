// The certified terminal pointing bound of a funnel (docs/theory.md § Certified terminal
// pointing bound): used by the synthesis to choose between gain schedules and by verify.
#pragma once

#include "core/types.h"

namespace rcvs::funnel {

/// The certified terminal pointing bound (docs/theory.md § Certified terminal pointing bound):
/// for every state in E_Q(tf), the angle between the boresight and the target is at most
///   θ_nom + 4/(1+m²)² (c₁ + ρ³/3 + ρ²‖P⊥σ̄‖),
/// with σ̄ = σ̄(tf), ρ = √λmax(Q_σσ(tf)) (the largest MRP deviation in the funnel), m =
/// max(0, ‖σ̄‖ − ρ), P⊥ = diag(0, 1, 1) (off-boresight body axes), c₁ = √λmax(P⊥B(σ̄)ᵀ Q_σσ B(σ̄) P⊥)
/// and θ_nom the nominal's own pointing error at tf.  Proof: along the straight MRP path
/// σ̄ + sδσ the boresight turns at ‖P⊥ω‖ = 4‖P⊥B(σ)ᵀδσ‖/(1+|σ|²)², and
/// B(σ̄+sδ)ᵀδ = B(σ̄)ᵀδ + s²|δ|²δ + 2s|δ|²σ̄ exactly.
struct TerminalPointingBound {
  double bound_deg = 0.0;         ///< [deg] the certified bound (θ_nom included)
  double first_order_deg = 0.0;   ///< [deg] 4 c₁/(1+‖σ̄‖²)² (the linearised part)
  double nominal_error_deg = 0.0; ///< [deg] θ_nom
  double max_sigma_dev = 0.0;     ///< [-] ρ
  double max_rate_dev_rad_s = 0.0;  ///< [rad/s] √λmax(Q_ωω(tf)): the certified terminal rate error
};

/// `Q_tf` physical (6×6) at tf, σ̄(tf) and the nominal's own error at tf.
TerminalPointingBound ComputeTerminalPointingBound(const Mat6& Q_tf, const Vec3& sigma_nom_tf, double nominal_error_deg);

}  // namespace rcvs::funnel
