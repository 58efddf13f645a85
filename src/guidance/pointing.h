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
//                         T_s is PlanSlew(s).slew_time_s: guidance.slew_time_s, lengthened when
//                         the slew's own peak torque leaves the feedback less than its share of
//                         the wheel (docs/nominal.md § Torque budget).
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

/// The slew the nominal flies (docs/nominal.md § Torque budget): guidance.slew_time_s when the
/// nominal's peak torque max_i,t |ū_i| stays within guidance.nominal_torque_share × u_max;
/// otherwise the shortest slew up to guidance.slew_time_max_fraction × horizon.duration_s that
/// does (the longest of that range when none does).
struct SlewPlan {
  double requested_s = 0.0;  ///< [s] guidance.slew_time_s
  double slew_time_s = 0.0;  ///< [s] the slew the nominal flies
  double requested_peak_Nm = 0.0;  ///< [N·m] the nominal's peak torque with requested_s
  double peak_Nm = 0.0;      ///< [N·m] the nominal's peak torque with slew_time_s
  double budget_Nm = 0.0;    ///< [N·m] guidance.nominal_torque_share × constraints.u_max_Nm
  bool replanned() const { return slew_time_s != requested_s; }
  bool within_budget() const { return peak_Nm <= budget_Nm; }
};
/// Computed on the reference: started on it (initial.omega_BR_B_rad_s = 0) the nominal is the
/// reference, ū = J ω̇_RN + ω_RN × J ω_RN at the rows of nominal.csv.  Remembered per scenario
/// (the sections it reads), so that every PointingGuidance of a run agrees at no cost.
SlewPlan PlanSlew(const Scenario& s);
/// [N·m] max over the rows t = k · horizon.output_step_s of |ū_i(t)| on the reference with a
/// slew of `slew_time_s` (the feed-forward of the tracking law, unclipped).
double ReferencePeakTorque(const Scenario& s, double slew_time_s);

class PointingGuidance {
 public:
  /// The slew of PlanSlew(s).
  explicit PointingGuidance(const Scenario& s);
  /// A slew of `slew_time_s` (what PlanSlew tries).
  PointingGuidance(const Scenario& s, double slew_time_s);
  /// [s] the slew's duration T_s.
  double slew_time_s() const { return slew_time_s_; }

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
  double slew_time_s_;
};

}  // namespace rcvs::guidance
