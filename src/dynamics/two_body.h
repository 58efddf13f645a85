// Higher-fidelity truth model: target T and ego B each propagated inertially under two-body
// gravity (optionally J2), and the conversion of their inertial states to the Hill frame of T.
#pragma once

#include "core/types.h"

namespace rcvs::dynamics {

struct GravityModel {
  double mu = 3.986004418e14;       ///< [m^3/s^2]
  double radius = 6378137.0;        ///< [m] reference radius for J2
  bool use_j2 = false;
  double j2 = 1.08262668e-3;        ///< [-]

  /// Inertial acceleration at r_N [m/s²]: −μ r/|r|³ (+ J2, Vallado Eq. 8-30, z = spin axis).
  Vec3 Acceleration(const Vec3& r_N) const;
};

/// Inertial position/velocity [m, m/s].
struct InertialState {
  Vec3 r_N = Vec3::Zero();
  Vec3 v_N = Vec3::Zero();
};

/// Circular orbit of radius a: position/velocity at argument of latitude u, for inclination i and
/// RAAN Ω (angles in rad).
InertialState CircularOrbitState(double mu, double a, double inclination, double raan, double arg_latitude);

/// dcm_HN of the Hill frame of a spacecraft at (r_N, v_N): rows x̂ = r/|r|, ŷ = ẑ × x̂, ẑ = h/|h|.
Mat3 HillDcm(const InertialState& target);

/// ω_HN_H, the Hill frame's inertial rate in H components: (|r|/|h| (a·ẑ), 0, |h|/|r|²)
/// (the x component is non-zero only under out-of-plane perturbing acceleration a_N, e.g. J2).
Vec3 HillRate(const InertialState& target, const Vec3& accel_N = Vec3::Zero());

/// Relative state of `ego` in the Hill frame of `target`: r_BT_H and rPrime_BT_H (derivative
/// taken in H):  r_H = [HN](r_B − r_T),  r'_H = [HN](v_B − v_T) − ω_HN_H × r_H.
Vec6 InertialToHill(const InertialState& target, const InertialState& ego, const Vec3& target_accel_N = Vec3::Zero());

/// Inverse of InertialToHill.
InertialState HillToInertial(const InertialState& target, const Vec6& rel_H,
                             const Vec3& target_accel_N = Vec3::Zero());

/// State derivative of one spacecraft [r; v] under `gravity`.
Vec6 TwoBodyRhs(const Vec6& rv_N, const GravityModel& gravity);

}  // namespace rcvs::dynamics
