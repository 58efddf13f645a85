// The certified terminal pointing bound (docs/theory.md § Certified terminal pointing bound):
// never below the true boresight–target angle over E_Q(tf), tight to first order, and its MRP
// identity B(σ̄+sδ)ᵀδ = B(σ̄)ᵀδ + s²|δ|²δ + 2s|δ|²σ̄ exact.
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "dynamics/mrp.h"
#include "funnel/mproblem.h"
#include "verify/verify.h"

namespace rcvs::verify {
namespace {

// Angle between the boresight +x_B of attitude σ and that of σ̄ (the target direction when the
// nominal points exactly).
double BoresightAngle(const Vec3& sigma, const Vec3& sigma_bar) {
  const Vec3 b = dynamics::MrpToDcm(sigma).transpose() * Vec3::UnitX();
  const Vec3 b_bar = dynamics::MrpToDcm(sigma_bar).transpose() * Vec3::UnitX();
  return std::atan2(b.cross(b_bar).norm(), b.dot(b_bar));
}

Mat6 RandomQ(std::mt19937_64& rng, double scale) {
  std::normal_distribution<double> n01(0, 1);
  Mat6 G;
  for (int i = 0; i < 36; ++i) G.data()[i] = n01(rng);
  return scale * scale * (G * G.transpose() / 6.0 + 0.05 * Mat6::Identity());
}

TEST(TerminalPointingBound, MrpIdentityOfTheStraightPathIsExact) {
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(-0.6, 0.6);
  for (int i = 0; i < 1000; ++i) {
    const Vec3 sb(u(rng), u(rng), u(rng)), d(u(rng), u(rng), u(rng));
    const double s = std::abs(u(rng));
    const Vec3 lhs = dynamics::MrpBMatrix(sb + s * d).transpose() * d;
    const Vec3 rhs = dynamics::MrpBMatrix(sb).transpose() * d + s * s * d.squaredNorm() * d + 2 * s * d.squaredNorm() * sb;
    EXPECT_LT((lhs - rhs).norm(), 1e-13);
  }
}

TEST(TerminalPointingBound, NeverBelowTheTrueAngleOverTheEllipsoidAndTightToFirstOrder) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  for (int trial = 0; trial < 60; ++trial) {
    const Vec3 sigma_bar(u(rng), u(rng), u(rng));
    const double scale = trial < 30 ? 2e-3 : 3e-2;  // ≈ 0.5° and ≈ 7° funnels
    const Mat6 Q = RandomQ(rng, scale);
    const funnel::TerminalPointingBound b = funnel::ComputeTerminalPointingBound(Q, sigma_bar, 0.0);
    const Mat6 L = Eigen::LLT<Mat6>(Q).matrixL();
    double worst = 0.0;
    for (int i = 0; i < 4000; ++i) {
      const Vec6 eta = L * funnel::SampleUnitBall6(rng, true);
      worst = std::max(worst, BoresightAngle(sigma_bar + eta.head<3>(), sigma_bar) * 180.0 / M_PI);
    }
    EXPECT_LE(worst, b.bound_deg) << "trial " << trial;
    if (trial < 30) {
      // Small funnels: the bound is its first-order part plus a negligible remainder, and the
      // sampled maximum comes within a few percent of it (4000 boundary samples in 6-D).
      EXPECT_LT(b.bound_deg, b.first_order_deg * 1.02) << "trial " << trial;
      EXPECT_GT(worst, 0.85 * b.bound_deg) << "trial " << trial;
    }
  }
}

TEST(TerminalPointingBound, RollAboutTheBoresightDoesNotCountAndTheNominalErrorAdds) {
  // A funnel that is wide only in the MRP component along the boresight (roll at σ̄ = 0).
  Mat6 Q = 1e-12 * Mat6::Identity();
  Q(0, 0) = 1e-2;
  Q(3, 3) = 4e-6;
  const funnel::TerminalPointingBound b = funnel::ComputeTerminalPointingBound(Q, Vec3::Zero(), 0.25);
  // ρ = 0.1 (a 23° roll): only the cubic remainder 4ρ³/3 (∫₀¹ s²ρ³ ds) survives, plus the
  // nominal's 0.25°.
  EXPECT_NEAR(b.max_sigma_dev, 0.1, 1e-9);
  EXPECT_LT(b.first_order_deg, 1e-3);
  EXPECT_NEAR(b.bound_deg, 0.25 + 4 * (1e-6 + 1e-3 / 3) * 180 / M_PI, 1e-9);
  EXPECT_NEAR(b.max_rate_dev_rad_s, 2e-3, 1e-12);
}

}  // namespace
}  // namespace rcvs::verify
