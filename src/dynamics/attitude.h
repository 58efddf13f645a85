// Ego attitude dynamics in MRPs: the paper's Eq. 57 with q = σ_BN and ω = ω_BN_B (docs/frames.md):
//   σ̇ = ¼[B(σ)]ω,      J ω̇ = (Jω) × ω + u          (u: control torque in B [N·m])
// and its exact Jacobians A = ∂f/∂x, B = ∂f/∂u for x = [σ_BN; ω_BN_B].
#pragma once

#include "core/types.h"

namespace rcvs::dynamics {

/// Rigid body with inertia J (body axes, symmetric positive definite).
class RigidBody {
 public:
  explicit RigidBody(const Mat3& inertia_kg_m2);

  const Mat3& J() const { return J_; }
  const Mat3& Jinv() const { return Jinv_; }

  /// Euler's rotational equations: ω̇ = J⁻¹((Jω) × ω + u)   ([1] Eq. 4.33; paper Eq. 57).
  Vec3 OmegaDot(const Vec3& omega_BN_B, const Vec3& u_B) const;

  /// f(x, u) of Eq. 57 for x = [σ_BN; ω_BN_B].
  Vec6 AttitudeRhs(const Vec6& x, const Vec3& u_B) const;

  /// A = ∂f/∂x at x (6×6), exact:
  ///   ∂σ̇/∂σ = ½(−ωσᵀ − [ω̃] + (σᵀω)I + σωᵀ),   ∂σ̇/∂ω = ¼[B(σ)],
  ///   ∂ω̇/∂σ = 0,                                ∂ω̇/∂ω = J⁻¹([(Jω)~] − [ω̃]J).
  Mat6 StateJacobian(const Vec6& x) const;

  /// B = ∂f/∂u = [0; J⁻¹] (6×3), constant because f is affine in u.
  Mat63 InputJacobian() const;

  /// Rotational kinetic energy ½ωᵀJω [J].
  double KineticEnergy(const Vec3& omega_BN_B) const { return 0.5 * omega_BN_B.dot(J_ * omega_BN_B); }

 private:
  Mat3 J_;
  Mat3 Jinv_;
};

}  // namespace rcvs::dynamics
