#include "dynamics/attitude.h"

#include <stdexcept>

#include "dynamics/mrp.h"

namespace rcvs::dynamics {

RigidBody::RigidBody(const Mat3& inertia) : J_(inertia) {
  Eigen::SelfAdjointEigenSolver<Mat3> eig(0.5 * (inertia + inertia.transpose()));
  if (!(eig.eigenvalues().minCoeff() > 0.0)) {
    throw std::invalid_argument("RigidBody: inertia is not positive definite");
  }
  Jinv_ = J_.inverse();
}

Vec3 RigidBody::OmegaDot(const Vec3& w, const Vec3& u) const { return Jinv_ * ((J_ * w).cross(w) + u); }

Vec6 RigidBody::AttitudeRhs(const Vec6& x, const Vec3& u) const {
  Vec6 f;
  const Vec3 sigma = x.head<3>();
  const Vec3 w = x.tail<3>();
  f.head<3>() = MrpRate(sigma, w);
  f.tail<3>() = OmegaDot(w, u);
  return f;
}

Mat6 RigidBody::StateJacobian(const Vec6& x) const {
  const Vec3 s = x.head<3>();
  const Vec3 w = x.tail<3>();
  Mat6 A = Mat6::Zero();
  // σ̇ = ¼[(1 − σᵀσ)ω + 2σ×ω + 2σ(σᵀω)]
  //   ∂/∂σ: ¼[−2ωσᵀ − 2[ω̃] + 2(σᵀω)I + 2σωᵀ]
  A.block<3, 3>(0, 0) = 0.5 * (-w * s.transpose() - Skew(w) + s.dot(w) * Mat3::Identity() + s * w.transpose());
  A.block<3, 3>(0, 3) = 0.25 * MrpBMatrix(s);
  // (Jω)×ω = −ω×(Jω):  ∂/∂ω = [(Jω)~] − [ω̃]J
  A.block<3, 3>(3, 3) = Jinv_ * (Skew(J_ * w) - Skew(w) * J_);
  return A;
}

Mat63 RigidBody::InputJacobian() const {
  Mat63 B = Mat63::Zero();
  B.block<3, 3>(3, 0) = Jinv_;
  return B;
}

}  // namespace rcvs::dynamics
