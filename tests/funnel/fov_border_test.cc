// Lemma B1 (funnel/fov_border.h, docs/theory.md § State limits for every t, "The border
// planes"): at one time (a segment with no drift and no turn) the bound on n·C(σ̄ + δ)l̂ is never
// above its value at sampled points of random ellipsoids around random attitudes and planes, it
// is within a stated factor of the sampled minimum for small ellipsoids, and it is exact to
// second order where the target direction is the plane's normal (the 8ρ²/(1+m²)² term alone).
#include "funnel/fov_border.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <Eigen/QR>
#include <gtest/gtest.h>

#include "dynamics/mrp.h"

namespace rcvs::funnel {
namespace {

Vec3 RandomUnit(std::mt19937_64& rng) {
  std::normal_distribution<double> n01(0, 1);
  return Vec3(n01(rng), n01(rng), n01(rng)).normalized();
}

// A segment of zero length at attitude σ̄ with the target along t̄ = C(σ̄) l̂.
FovSegment AtOneTime(const Vec3& sigma, const Vec3& l) {
  FovSegment seg;
  seg.sigma_r = sigma;
  seg.t_nom_C = dynamics::MrpToDcm(sigma) * l;
  seg.B_r = dynamics::MrpBMatrix(sigma);
  seg.S = sigma.norm();
  return seg;
}

TEST(FovBorderLemma, NeverAboveTheSampledMarginAndTightForSmallEllipsoids) {
  std::mt19937_64 rng(21);
  std::uniform_real_distribution<double> u01(0, 1);
  std::normal_distribution<double> n01(0, 1);
  double tight_small = 0.0;
  for (int trial = 0; trial < 300; ++trial) {
    const Vec3 sigma = 0.4 * u01(rng) * RandomUnit(rng);
    const Vec3 l = RandomUnit(rng), n = RandomUnit(rng);
    Mat3 G;
    for (int i = 0; i < 9; ++i) G.data()[i] = n01(rng);
    const Mat3 R = Eigen::HouseholderQR<Mat3>(G).householderQ();
    const double a = trial < 150 ? 0.002 : 0.08 * u01(rng);  // MRP semi-axis: 0.5° and up to 18°
    const Mat3 Qs = R * Vec3(a * a, a * a / 4, a * a / 16).asDiagonal() * R.transpose();
    const Mat3 L = Eigen::LLT<Mat3>(Qs).matrixL();
    const FovSegment seg = AtOneTime(sigma, l);
    const Vec3 g = FovBorderGradient(seg, n);
    const double bound = FovBorderMargin(seg, n, std::sqrt(g.dot(Qs * g)), a);
    double lowest = INFINITY;
    for (int i = 0; i < 400; ++i) {
      Vec3 v(n01(rng), n01(rng), n01(rng));
      if (i == 0) v = -(L.transpose() * g);  // the first-order worst point
      const Vec3 delta = L * v.normalized();
      lowest = std::min(lowest, n.dot(dynamics::MrpToDcm(sigma + delta) * l));
    }
    ASSERT_GE(lowest, bound) << "trial " << trial;
    if (trial < 150) {
      const double drop = n.dot(seg.t_nom_C) - lowest, allowed = n.dot(seg.t_nom_C) - bound;
      tight_small = std::max(tight_small, drop / allowed);
    }
  }
  EXPECT_GT(tight_small, 0.99);  // the first-order part dominates at 0.5° (measured 0.995)
}

// t̄ = n: the first-order part vanishes (g = B(σ̄)(n × n) = 0), and at σ̄ = 0 the MRP δ ⊥ n is a
// rotation by φ = 4 atan|δ| that moves n·t to cos φ ≈ 1 − 8|δ|²: the bound's 8ρ² term is what
// covers it, to within the higher-order terms.
TEST(FovBorderLemma, TheCurvatureTermIsTightWhereTheTargetIsOnThePlanesNormal) {
  const Vec3 n(1, 0, 0);
  const FovSegment seg = AtOneTime(Vec3::Zero(), n);
  for (const double rho : {1e-3, 1e-2, 4e-2}) {
    const double bound = FovBorderMargin(seg, n, 0.0, rho);
    const Vec3 delta(0, rho, 0);
    const double truth = n.dot(dynamics::MrpToDcm(delta) * n);
    EXPECT_GE(truth, bound);
    EXPECT_LT((1.0 - truth) / (1.0 - bound), 1.0);
    EXPECT_GT((1.0 - truth) / (1.0 - bound), 0.9) << rho;  // halving 8ρ² would fail the line above
  }
}

}  // namespace
}  // namespace rcvs::funnel
