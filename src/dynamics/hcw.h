// Hill–Clohessy–Wiltshire relative motion about a circular orbit of mean motion n [2]:
//   x'' − 3n²x − 2n y' = a_x,   y'' + 2n x' = a_y,   z'' + n²z = a_z
// in the Hill frame H (x radial, y along-track, z cross-track); ' is the derivative in H.
#pragma once

#include "core/types.h"
#include "dynamics/jet.h"

namespace rcvs::dynamics {

/// Passive closed relative orbit in phase–magnitude form (docs/frames.md § Relative orbit; the
/// paper's Eq. 58 writes accelerations by mistake):
///   x = ρx sin(nt+αx),  y = ρy + 2ρx cos(nt+αx),  z = ρz sin(nt+αz).
struct HcwPassiveOrbit {
  double n = 0.0;        ///< [rad/s] mean motion of the target's circular orbit
  double rho_x = 0.0;    ///< [m]
  double rho_y = 0.0;    ///< [m]
  double rho_z = 0.0;    ///< [m]
  double alpha_x = 0.0;  ///< [rad]
  double alpha_z = 0.0;  ///< [rad]

  /// r_BT_H(t) [m] (ego relative to the target, Hill components).
  Vec3 Position(double t) const;
  /// rPrime_BT_H(t) [m/s].
  Vec3 Velocity(double t) const;
  /// r''_BT_H(t) [m/s²].
  Vec3 Acceleration(double t) const;
  /// [r; r'] at t.
  Vec6 State(double t) const;
  /// r_BT_H as a Jet in t (value, first and second time derivatives in H).
  JetVec3 PositionJet(double t) const;
};

/// Right-hand side of the HCW ODE for the state [r; r'] with acceleration a_H.
Vec6 HcwRhs(const Vec6& state, double n, const Vec3& a_H = Vec3::Zero());

/// State-transition matrix Φ(t) of the HCW ODE: [r; r'](t) = Φ(t)[r; r'](0)   ([2]; Vallado §6.8).
Mat6 HcwStm(double n, double t);

}  // namespace rcvs::dynamics
