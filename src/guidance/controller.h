// Nominal nonlinear MRP tracking law with feed-forward (the "reference tracking" control of
// Schaub & Junkins, Analytical Mechanics of Space Systems, §8.4; docs/nominal.md § Algorithm),
// clipped to the torque box:
//   u = −K σ_BR − P ω_BR + J(ω̇_RN_B − ω_BN × ω_RN_B) + ω_BN × J ω_BN,   |u_i| ≤ u_max.
// With it the closed loop is J ω̇_BR = −K σ_BR − P ω_BR (while unsaturated), so tracking errors
// decay; started on the reference, the nominal *is* the reference.
#pragma once

#include "core/scenario.h"
#include "core/types.h"
#include "guidance/pointing.h"

namespace rcvs::guidance {

/// No defaults here: the scenario's [controller] and [constraints] hold them (FromScenario).
struct TrackingLawOptions {
  double K;      ///< [N·m] MRP gain
  double P;      ///< [N·m·s] rate gain
  double u_max;  ///< [N·m] per-axis clip

  /// The scenario's nominal tracking law: controller.K_Nm, controller.P_Nms, clipped at
  /// constraints.u_max_Nm.
  static TrackingLawOptions FromScenario(const Scenario& s);
};

class TrackingLaw {
 public:
  TrackingLaw(const Mat3& inertia, const TrackingLawOptions& opt);

  /// Control torque u_B [N·m] for the state (σ_BN, ω_BN_B) and reference `ref`.
  Vec3 Torque(const Vec3& sigma_BN, const Vec3& omega_BN_B, const ReferenceState& ref) const;
  /// The same before the clip (for saturation reporting).
  Vec3 UnclippedTorque(const Vec3& sigma_BN, const Vec3& omega_BN_B, const ReferenceState& ref) const;

 private:
  Mat3 J_;
  TrackingLawOptions opt_;
};

}  // namespace rcvs::guidance
