// Modified Rodrigues parameters (MRPs), Schaub & Junkins [1] §3.8.
//
// sigma_BN = ê tan(Φ/4) is the attitude of B relative to N (principal axis ê, angle Φ).
// dcm_BN = MrpToDcm(sigma_BN) maps N components to B components.  The shadow set
// sigma^S = −sigma/|sigma|² describes the same attitude; we keep |sigma| ≤ 1.
#pragma once

#include <Eigen/Geometry>

#include "core/types.h"

namespace rcvs::dynamics {

/// [C] = I + (8[σ̃]² − 4(1 − σ²)[σ̃]) / (1 + σ²)²      ([1] Eq. 3.152)
Mat3 MrpToDcm(const Vec3& sigma);

/// The MRP with |σ| ≤ 1 of a proper orthogonal DCM (via Sheppard's quaternion method).
Vec3 DcmToMrp(const Mat3& dcm);

/// Shadow set σ^S = −σ/σ²   ([1] Eq. 3.154)
Vec3 MrpShadow(const Vec3& sigma);

/// σ if |σ| ≤ 1, else its shadow set (the switching used in propagation).
Vec3 MrpToShortSet(const Vec3& sigma);

/// Euler parameters (quaternion) of the same attitude: β0 = (1 − σ²)/(1 + σ²), β = 2σ/(1 + σ²)
/// ([1] Eq. 3.146).  Returned as Eigen::Quaterniond(w = β0, x, y, z) of the *passive* rotation,
/// i.e. q.toRotationMatrix() == dcm_BN^T == dcm_NB (Eigen's active convention, see frames.h).
Eigen::Quaterniond MrpToQuaternion(const Vec3& sigma);

/// Inverse of MrpToQuaternion (returns the short set).
Vec3 QuaternionToMrp(const Eigen::Quaterniond& q);

/// [B(σ)] = (1 − σ²)I + 2[σ̃] + 2σσᵀ, so that σ̇ = ¼[B(σ)]ω   ([1] Eq. 3.163).
/// The paper's Eq. 57 writes the same map as ½[((1 − σᵀσ)/2)I + S(σ) + σσᵀ].
Mat3 MrpBMatrix(const Vec3& sigma);

/// MRP kinematic differential equation σ̇_BN = ¼[B(σ_BN)]ω_BN_B.
Vec3 MrpRate(const Vec3& sigma_BN, const Vec3& omega_BN_B);

/// Relative attitude: σ_BR from σ_BN and σ_RN (dcm_BR = dcm_BN dcm_RNᵀ).
Vec3 MrpSubtract(const Vec3& sigma_BN, const Vec3& sigma_RN);

/// Principal rotation angle Φ ∈ [0, π] of an MRP: Φ = 4 atan(|σ|) for the short set.
double MrpAngle(const Vec3& sigma);

}  // namespace rcvs::dynamics
