// Pointing guidance (docs/frames.md § Pointing reference and roll choice): the reference attitude
// that puts the camera boresight (+x_B) on the target, and a shaped slew onto it.
//
//   P (on-target frame):  x_P = l̂ (line of sight ego → target), y_P = (k × l̂)/|k × l̂|,
//                         z_P = x_P × y_P, with k = guidance.roll_reference_H (Hill axis):
//                         body z stays as close as possible to k, body y stays ⟂ k.
//   R (tracked reference): dcm_RN(t) = Rot(â, θ(t)) dcm_PN(t), θ(t) = θ0 (1 − s(t/T_s)), with
//                         the septic s(τ) = 35τ⁴ − 84τ⁵ + 70τ⁶ − 20τ⁷ (zero rate, acceleration and
//                         jerk at both ends, so ū(t) is continuously differentiable),
//                         θ0 = initial.pointing_error_deg and â = (0, cos φ, sin φ)_P,
//                         φ = initial.offset_direction_deg.  T_s = 0: R = P.
// ω_RN and ω̇_RN come exactly from the DCM's time derivatives (dynamics/jet.h):
//   [ω̃_RN_R] = −Ċ Cᵀ,   [(ω̇_RN_R)~] = −C̈ Cᵀ − Ċ Ċᵀ     (C = dcm_RN; Poisson's equation Ċ = −[ω̃]C).
#pragma once

#include "core/scenario.h"
#include "core/types.h"
#include "dynamics/hcw.h"
#include "dynamics/jet.h"

namespace rcvs::guidance {

struct ReferenceState {
  Mat3 dcm_RN = Mat3::Identity();
  Vec3 sigma_RN = Vec3::Zero();       ///< [-] short-set MRP
  Vec3 omega_RN_R = Vec3::Zero();     ///< [rad/s]
  Vec3 omegaDot_RN_R = Vec3::Zero();  ///< [rad/s²] derivative of omega_RN_R's components
};

/// C, Ċ, C̈ of a DCM given as Jets → the reference state.
ReferenceState ReferenceFromDcmJet(const dynamics::JetMat3& dcm_RN);

class PointingGuidance {
 public:
  explicit PointingGuidance(const Scenario& s);

  /// Line of sight from the ego to the target, unit, in N, at t (HCW design model).
  Vec3 LineOfSightN(double t) const;
  /// On-target frame P at t.
  ReferenceState OnTarget(double t) const;
  /// Shaped reference R at t.
  ReferenceState Reference(double t) const;

  /// Ego attitude at t0: dcm_BN(0) = Rot(â, θ0) dcm_PN(0) (the target θ0 off the boresight).
  Vec3 InitialSigmaBN() const;
  /// ω_BN_B(0) = ω_RN(0) in B plus initial.omega_BR_B_rad_s.
  Vec3 InitialOmegaBN_B() const;

  /// Angle between the boresight of attitude σ_BN and the target at t [deg].
  double PointingErrorDeg(const Vec3& sigma_BN, double t) const;

  /// Smallest angle between the line of sight and the roll reference axis on [0, T] [deg]
  /// (the P frame is singular where it is zero).
  double MinRollReferenceAngleDeg(double duration_s, double step_s) const;

  const dynamics::HcwPassiveOrbit& orbit() const { return hcw_; }

 private:
  dynamics::JetMat3 OnTargetDcmJet(double t) const;
  Scenario s_;
  dynamics::HcwPassiveOrbit hcw_;
  Vec3 k_H_;
  Vec3 axis_P_;
  double theta0_;
};

}  // namespace rcvs::guidance
