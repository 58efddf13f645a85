// MRP conversions and kinematics, checked against Eigen's rotation types and against an
// independent integration of the quaternion kinematics.
#include "dynamics/mrp.h"

#include <random>

#include <gtest/gtest.h>

#include "dynamics/integrator.h"

namespace rcvs::dynamics {
namespace {

Vec3 RandomUnit(std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  return Vec3(n(rng), n(rng), n(rng)).normalized();
}

TEST(Mrp, DcmMatchesEigenAngleAxisTransposed) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> ang(0.0, kPi);
  for (int i = 0; i < 200; ++i) {
    const Vec3 e = RandomUnit(rng);
    const double phi = ang(rng);
    const Vec3 sigma = e * std::tan(phi / 4.0);
    // B's orientation in N as an Eigen rotation gives dcm_NB = dcm_BN^T (frames.h).
    const Mat3 dcm_NB = Eigen::AngleAxisd(phi, e).toRotationMatrix();
    EXPECT_LT((MrpToDcm(sigma) - dcm_NB.transpose()).norm(), 1e-13) << i;
  }
}

TEST(Mrp, DcmRoundTripReturnsTheShortSet) {
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> mag(0.0, 3.0);
  for (int i = 0; i < 500; ++i) {
    const Vec3 sigma = RandomUnit(rng) * mag(rng);
    const Vec3 back = DcmToMrp(MrpToDcm(sigma));
    EXPECT_LE(back.norm(), 1.0 + 1e-12);
    EXPECT_LT((back - MrpToShortSet(sigma)).norm(), 1e-10 * std::max(1.0, sigma.norm())) << sigma.transpose();
  }
  // Near 180 deg: both sets have |σ| ≈ 1.
  const Vec3 e = Vec3(1, 2, 3).normalized();
  const Vec3 s = e * std::tan((kPi - 1e-7) / 4.0);
  EXPECT_LT((MrpToDcm(DcmToMrp(MrpToDcm(s))) - MrpToDcm(s)).norm(), 1e-12);
}

TEST(Mrp, ShadowSetIsTheSameAttitude) {
  std::mt19937 rng(3);
  for (int i = 0; i < 100; ++i) {
    const Vec3 sigma = RandomUnit(rng) * 0.7;
    EXPECT_LT((MrpToDcm(MrpShadow(sigma)) - MrpToDcm(sigma)).norm(), 1e-13);
    EXPECT_NEAR(MrpShadow(sigma).norm(), 1.0 / 0.7, 1e-12);
  }
}

TEST(Mrp, QuaternionConversionMatchesEigen) {
  std::mt19937 rng(4);
  for (int i = 0; i < 100; ++i) {
    const Vec3 sigma = RandomUnit(rng) * 0.9;
    const Eigen::Quaterniond q = MrpToQuaternion(sigma);
    EXPECT_NEAR(q.norm(), 1.0, 1e-14);
    EXPECT_LT((q.toRotationMatrix() - MrpToDcm(sigma).transpose()).norm(), 1e-13);
    EXPECT_LT((QuaternionToMrp(q) - sigma).norm(), 1e-13);
    // The same quaternion with flipped sign maps to the same MRP short set.
    Eigen::Quaterniond qn(-q.w(), -q.x(), -q.y(), -q.z());
    EXPECT_LT((QuaternionToMrp(qn) - sigma).norm(), 1e-13);
  }
}

TEST(Mrp, KinematicsEqualThePapersEquation57Form) {
  // Eq. 57: σ̇ = ½[((1 − σᵀσ)/2) I + S(σ) + σσᵀ] ω, written out here independently.
  std::mt19937 rng(5);
  for (int i = 0; i < 50; ++i) {
    const Vec3 s = RandomUnit(rng) * 0.8, w = RandomUnit(rng) * 0.3;
    Mat3 S;
    S << 0, -s.z(), s.y(), s.z(), 0, -s.x(), -s.y(), s.x(), 0;
    const Vec3 paper = 0.5 * (((1.0 - s.dot(s)) / 2.0) * Mat3::Identity() + S + s * s.transpose()) * w;
    EXPECT_LT((MrpRate(s, w) - paper).norm(), 1e-15);
  }
}

TEST(Mrp, RateMatchesPoissonEquationOfTheDcm) {
  // d/dt dcm_BN = −[ω̃_BN_B] dcm_BN, checked by a central difference along σ̇.
  std::mt19937 rng(6);
  for (int i = 0; i < 50; ++i) {
    const Vec3 s = RandomUnit(rng) * 0.6, w = RandomUnit(rng) * 0.5;
    const Vec3 sdot = MrpRate(s, w);
    const double h = 1e-6;
    const Mat3 dC = (MrpToDcm(s + h * sdot) - MrpToDcm(s - h * sdot)) / (2 * h);
    EXPECT_LT((dC + Skew(w) * MrpToDcm(s)).norm(), 1e-8);
  }
}

TEST(Mrp, KinematicsAgreeWithQuaternionKinematicsIntegration) {
  // Integrate σ̇ = ¼Bω (with shadow switching) and the quaternion kinematics
  // q̇ = ½ q ⊗ (0, ω_B) (Eigen's q represents dcm_NB) for a time-varying body rate over 60 s with
  // several full turns; the attitudes must agree to 1e-9.
  auto omega = [](double t) { return Vec3(0.3 * std::sin(0.2 * t), 0.5, -0.2 + 0.1 * std::cos(0.37 * t)); };
  using X7 = Eigen::Matrix<double, 7, 1>;
  auto f = [&](double t, const X7& x) {
    X7 d;
    d.head<3>() = MrpRate(x.head<3>(), omega(t));
    const Eigen::Quaterniond q(x[3], x[4], x[5], x[6]);
    const Vec3 w = omega(t);
    const Eigen::Quaterniond qd = q * Eigen::Quaterniond(0.0, w.x(), w.y(), w.z());
    d[3] = 0.5 * qd.w();
    d[4] = 0.5 * qd.x();
    d[5] = 0.5 * qd.y();
    d[6] = 0.5 * qd.z();
    return d;
  };
  int switches = 0;
  auto post = [&](X7& x) {
    if (x.head<3>().squaredNorm() > 1.0) {
      x.head<3>() = MrpShadow(x.head<3>());
      ++switches;
    }
  };
  const Vec3 s0(0.1, -0.2, 0.3);
  const Eigen::Quaterniond q0 = MrpToQuaternion(s0);
  X7 x;
  x << s0, q0.w(), q0.x(), q0.y(), q0.z();
  DopriOptions opt;
  opt.rtol = 1e-13;
  opt.atol = 1e-14;
  opt.max_step = 0.05;
  x = IntegrateDopri(f, 0.0, x, 60.0, opt, nullptr, post);
  const Eigen::Quaterniond q(x[3], x[4], x[5], x[6]);
  EXPECT_GT(switches, 2);
  EXPECT_LT((MrpToDcm(x.head<3>()) - q.normalized().toRotationMatrix().transpose()).norm(), 1e-9);
}

TEST(Mrp, AngleOfPrincipalRotation) {
  EXPECT_NEAR(MrpAngle(Vec3(0, 0, std::tan(0.3 / 4))), 0.3, 1e-14);
  EXPECT_NEAR(MrpAngle(MrpShadow(Vec3(0, 0, std::tan(0.3 / 4)))), 0.3, 1e-14);
}

TEST(Mrp, SubtractGivesTheRelativeAttitude) {
  const Vec3 a(0.1, 0.2, -0.3), b(-0.2, 0.05, 0.1);
  EXPECT_LT((MrpToDcm(MrpSubtract(a, b)) - MrpToDcm(a) * MrpToDcm(b).transpose()).norm(), 1e-14);
}

}  // namespace
}  // namespace rcvs::dynamics
