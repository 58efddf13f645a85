#include "dynamics/mrp.h"

#include <cmath>

namespace rcvs::dynamics {

Mat3 MrpToDcm(const Vec3& s) {
  const double s2 = s.squaredNorm();
  const Mat3 st = Skew(s);
  const double d = 1.0 + s2;
  return Mat3::Identity() + (8.0 * st * st - 4.0 * (1.0 - s2) * st) / (d * d);
}

Vec3 DcmToMrp(const Mat3& C) {
  // Sheppard's method for the Euler parameters of C ([1] §3.5.2), then σ = β/(1 + β0) with
  // β0 ≥ 0, which is the short set.
  const double tr = C.trace();
  const double b0sq = 0.25 * (1.0 + tr);
  const double b1sq = 0.25 * (1.0 + 2.0 * C(0, 0) - tr);
  const double b2sq = 0.25 * (1.0 + 2.0 * C(1, 1) - tr);
  const double b3sq = 0.25 * (1.0 + 2.0 * C(2, 2) - tr);
  double b0, b1, b2, b3;
  if (b0sq >= b1sq && b0sq >= b2sq && b0sq >= b3sq) {
    b0 = std::sqrt(b0sq);
    b1 = (C(1, 2) - C(2, 1)) / (4.0 * b0);
    b2 = (C(2, 0) - C(0, 2)) / (4.0 * b0);
    b3 = (C(0, 1) - C(1, 0)) / (4.0 * b0);
  } else if (b1sq >= b2sq && b1sq >= b3sq) {
    b1 = std::sqrt(b1sq);
    b0 = (C(1, 2) - C(2, 1)) / (4.0 * b1);
    b2 = (C(0, 1) + C(1, 0)) / (4.0 * b1);
    b3 = (C(2, 0) + C(0, 2)) / (4.0 * b1);
  } else if (b2sq >= b3sq) {
    b2 = std::sqrt(b2sq);
    b0 = (C(2, 0) - C(0, 2)) / (4.0 * b2);
    b1 = (C(0, 1) + C(1, 0)) / (4.0 * b2);
    b3 = (C(1, 2) + C(2, 1)) / (4.0 * b2);
  } else {
    b3 = std::sqrt(b3sq);
    b0 = (C(0, 1) - C(1, 0)) / (4.0 * b3);
    b1 = (C(2, 0) + C(0, 2)) / (4.0 * b3);
    b2 = (C(1, 2) + C(2, 1)) / (4.0 * b3);
  }
  if (b0 < 0.0) {
    b0 = -b0;
    b1 = -b1;
    b2 = -b2;
    b3 = -b3;
  }
  return Vec3(b1, b2, b3) / (1.0 + b0);
}

Vec3 MrpShadow(const Vec3& s) { return -s / s.squaredNorm(); }

Vec3 MrpToShortSet(const Vec3& s) { return s.squaredNorm() > 1.0 ? MrpShadow(s) : s; }

Eigen::Quaterniond MrpToQuaternion(const Vec3& s) {
  const double s2 = s.squaredNorm();
  const double d = 1.0 + s2;
  // Euler parameters β of dcm_BN; Eigen's quaternion with the same components represents the
  // active rotation whose matrix is dcm_BN^T.
  return Eigen::Quaterniond((1.0 - s2) / d, 2.0 * s.x() / d, 2.0 * s.y() / d, 2.0 * s.z() / d);
}

Vec3 QuaternionToMrp(const Eigen::Quaterniond& q_in) {
  Eigen::Quaterniond q = q_in.normalized();
  if (q.w() < 0.0) q.coeffs() = -q.coeffs();
  return q.vec() / (1.0 + q.w());
}

Mat3 MrpBMatrix(const Vec3& s) {
  return (1.0 - s.squaredNorm()) * Mat3::Identity() + 2.0 * Skew(s) + 2.0 * s * s.transpose();
}

Vec3 MrpRate(const Vec3& sigma_BN, const Vec3& omega_BN_B) { return 0.25 * MrpBMatrix(sigma_BN) * omega_BN_B; }

Vec3 MrpSubtract(const Vec3& sigma_BN, const Vec3& sigma_RN) {
  return DcmToMrp(MrpToDcm(sigma_BN) * MrpToDcm(sigma_RN).transpose());
}

double MrpAngle(const Vec3& s) { return 4.0 * std::atan(MrpToShortSet(s).norm()); }

}  // namespace rcvs::dynamics
