// Rigid-body attitude dynamics (Eq. 57): exact Jacobians against central finite differences,
// conservation laws for a non-isotropic body, and the analytic axisymmetric solution.
#include "dynamics/attitude.h"

#include <random>

#include <gtest/gtest.h>

#include "dynamics/integrator.h"
#include "dynamics/mrp.h"

namespace rcvs::dynamics {
namespace {

Mat3 NonIsotropicInertia() {
  Mat3 J;
  J << 900, 15, -20,  //
      15, 700, 30,    //
      -20, 30, 500;
  return J;
}

TEST(RigidBody, StateJacobianMatchesCentralDifferences) {
  const RigidBody body(NonIsotropicInertia());
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 50; ++trial) {
    Vec6 x;
    x << 0.6 * u(rng), 0.6 * u(rng), 0.6 * u(rng), 0.05 * u(rng), 0.05 * u(rng), 0.05 * u(rng);
    const Vec3 torque(u(rng), u(rng), u(rng));
    const Mat6 A = body.StateJacobian(x);
    Mat6 A_fd;
    for (int j = 0; j < 6; ++j) {
      const double h = 1e-6 * std::max(1.0, std::abs(x[j]));
      Vec6 xp = x, xm = x;
      xp[j] += h;
      xm[j] -= h;
      A_fd.col(j) = (body.AttitudeRhs(xp, torque) - body.AttitudeRhs(xm, torque)) / (2 * h);
    }
    EXPECT_LT((A - A_fd).cwiseAbs().maxCoeff(), 1e-9) << "trial " << trial << "\n" << A - A_fd;
  }
}

TEST(RigidBody, InputJacobianIsInverseInertiaAndMatchesDifferences) {
  const RigidBody body(NonIsotropicInertia());
  const Mat63 B = body.InputJacobian();
  EXPECT_LT((B.topRows<3>()).norm(), 0.0 + 1e-300);
  EXPECT_LT((B.bottomRows<3>() - NonIsotropicInertia().inverse()).norm(), 1e-15);
  Vec6 x;
  x << 0.1, -0.2, 0.3, 0.01, 0.02, -0.03;
  for (int j = 0; j < 3; ++j) {
    Vec3 up = Vec3::Zero(), um = Vec3::Zero();
    up[j] = 1e-3;
    um[j] = -1e-3;
    const Vec6 col = (body.AttitudeRhs(x, up) - body.AttitudeRhs(x, um)) / 2e-3;
    EXPECT_LT((col - B.col(j)).norm(), 1e-12);
  }
}

TEST(RigidBody, TorqueFreeMotionConservesEnergyAndInertialMomentum) {
  // Non-isotropic J, tumbling at ~0.2 rad/s for 1000 s; energy ½ωᵀJω and H_N = [NB] J ω are
  // conserved to 1e-9 relative.
  const Mat3 J = NonIsotropicInertia();
  const RigidBody body(J);
  auto f = [&](double, const Vec6& x) { return body.AttitudeRhs(x, Vec3::Zero()); };
  auto shadow = [](Vec6& x) { x.head<3>() = MrpToShortSet(x.head<3>()); };
  Vec6 x;
  x << 0.2, -0.1, 0.4, 0.12, -0.15, 0.1;
  const double E0 = body.KineticEnergy(x.tail<3>());
  const Vec3 H0 = MrpToDcm(x.head<3>()).transpose() * (J * x.tail<3>());
  DopriOptions opt;
  opt.rtol = 1e-13;
  opt.atol = 1e-15;
  opt.max_step = 0.5;
  DopriStats stats;
  x = IntegrateDopri(f, 0.0, x, 1000.0, opt, &stats, shadow);
  const double E1 = body.KineticEnergy(x.tail<3>());
  const Vec3 H1 = MrpToDcm(x.head<3>()).transpose() * (J * x.tail<3>());
  EXPECT_LT(std::abs(E1 - E0) / E0, 1e-9);
  EXPECT_LT((H1 - H0).norm() / H0.norm(), 1e-9);
  // Fixed-step RK4 at 0.01 s does as well.
  Vec6 y;
  y << 0.2, -0.1, 0.4, 0.12, -0.15, 0.1;
  y = IntegrateRk4(f, 0.0, y, 1000.0, 0.01, shadow);
  EXPECT_LT(std::abs(body.KineticEnergy(y.tail<3>()) - E0) / E0, 1e-9);
  EXPECT_LT((MrpToDcm(y.head<3>()).transpose() * (J * y.tail<3>()) - H0).norm() / H0.norm(), 1e-9);
}

TEST(RigidBody, AxisymmetricBodyNutatesAtTheAnalyticRate) {
  // J = diag(I1, I1, I3): ω3 constant and (ω1, ω2) rotate at λ = (I3 − I1)/I1 · ω3:
  // ω1(t) = ω1(0) cos λt − ω2(0) sin λt. A sign error in (Jω)×ω reverses the rotation.
  const double I1 = 800, I3 = 400;
  const RigidBody body(Vec3(I1, I1, I3).asDiagonal());
  const Vec3 w0(0.05, 0.02, 0.3);
  const double lambda = (I3 - I1) / I1 * w0.z();
  auto f = [&](double, const Vec3& w) { return Vec3(body.OmegaDot(w, Vec3::Zero())); };
  const double T = 40.0;
  const Vec3 w = IntegrateRk4(f, 0.0, w0, T, 0.001);
  const Vec3 expected(w0.x() * std::cos(lambda * T) - w0.y() * std::sin(lambda * T),
                      w0.x() * std::sin(lambda * T) + w0.y() * std::cos(lambda * T), w0.z());
  EXPECT_LT((w - expected).norm(), 1e-11);
}

TEST(RigidBody, RejectsNonPositiveDefiniteInertia) {
  EXPECT_THROW(RigidBody(Vec3(1, -1, 1).asDiagonal()), std::invalid_argument);
}

}  // namespace
}  // namespace rcvs::dynamics
