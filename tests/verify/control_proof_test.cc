// The fixed gain's control condition per torque axis (src/verify/internal/control_proof.h,
// docs/theory.md § Fixed-gain funnel, "Control condition on the whole interval, per torque
// axis"): proved on the three Bernstein coefficients of each axis's 7×7 matrix, against the
// condition itself, k_i(σ)ᵀQ(σ)k_i(σ) ≤ shrink_i R_ii(σ), evaluated on a dense grid of σ.
#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "verify/internal/control_proof.h"

namespace rcvs::verify {
namespace {

struct Interval {
  Mat6 Q0, Q1;
  MatX K0, K1;
  Mat3 R0, R1;
};

Mat6 RandomSpd(std::mt19937_64& rng) {
  std::normal_distribution<double> n01;
  Mat6 A;
  for (int i = 0; i < 36; ++i) A.data()[i] = n01(rng);
  return A * A.transpose() + 0.5 * Mat6::Identity();
}

// Q and K vary along the interval by a fraction `vary`, so the cross coefficient matters.
Interval RandomInterval(std::mt19937_64& rng, double vary) {
  std::normal_distribution<double> n01;
  std::uniform_real_distribution<double> u(0.5, 2.0);
  Interval iv;
  iv.Q0 = RandomSpd(rng);
  iv.Q1 = iv.Q0 + vary * RandomSpd(rng);
  iv.K0 = MatX(3, 6);
  iv.K1 = MatX(3, 6);
  for (int i = 0; i < 18; ++i) {
    iv.K0.data()[i] = n01(rng);
    iv.K1.data()[i] = iv.K0.data()[i] + vary * n01(rng);
  }
  iv.R0 = Vec3(u(rng), u(rng), u(rng)).asDiagonal();
  iv.R1 = Vec3(u(rng), u(rng), u(rng)).asDiagonal();
  return iv;
}

// max over σ of k_i(σ)ᵀQ(σ)k_i(σ) / R_ii(σ): the smallest shrink_i the condition itself admits.
double SampledNeed(const Interval& iv, int i) {
  double need = 0.0;
  for (int s = 0; s <= 400; ++s) {
    const double sg = s / 400.0;
    const Mat6 Q = (1 - sg) * iv.Q0 + sg * iv.Q1;
    const VecX k = ((1 - sg) * iv.K0 + sg * iv.K1).row(i).transpose();
    need = std::max(need, k.dot(Q * k) / ((1 - sg) * iv.R0(i, i) + sg * iv.R1(i, i)));
  }
  return need;
}

double Proof(const Interval& iv, const Vec3& shrink, int* where = nullptr, int* axis = nullptr) {
  return internal::FixedGainControlProofMargin(iv.Q0, iv.Q1, iv.K0, iv.K1, iv.R0, iv.R1, shrink, where, axis);
}

TEST(FixedGainControlProof, EachAxisIsProvedOnItsOwnRoomAndAnAxisShortOfItIsNamed) {
  std::mt19937_64 rng(5);
  for (int trial = 0; trial < 40; ++trial) {
    const Interval iv = RandomInterval(rng, 0.3);
    Vec3 need;
    for (int i = 0; i < 3; ++i) need(i) = SampledNeed(iv, i);
    // Twice what each axis needs: proved.
    EXPECT_GT(Proof(iv, 2.0 * need), 0.0) << "trial " << trial;
    // One axis 1 % short of its own need (the others generous): no proof can pass, and the
    // failure is that axis's.
    for (int i = 0; i < 3; ++i) {
      Vec3 shrink = 2.0 * need;
      shrink(i) = 0.99 * need(i);
      int where = -1, axis = -1;
      EXPECT_LE(Proof(iv, shrink, &where, &axis), 0.0) << "trial " << trial << " axis " << i;
      EXPECT_EQ(axis, i) << "trial " << trial;
      EXPECT_GE(where, 0);
      EXPECT_LE(where, 2);
    }
  }
}

// At the smallest shrink (one factor on the three axes' needs) the proof accepts, the condition
// holds at every sampled σ: the proof is sound, also where Q and K vary by half along the interval.
TEST(FixedGainControlProof, WhatItAcceptsHoldsAtEveryTimeOfTheInterval) {
  std::mt19937_64 rng(9);
  int close = 0;
  for (int trial = 0; trial < 60; ++trial) {
    const Interval iv = RandomInterval(rng, 0.5);
    Vec3 need;
    for (int i = 0; i < 3; ++i) need(i) = SampledNeed(iv, i);
    double lo = 0.2, hi = 5.0;  // bisection on the factor: Proof(hi) > 0 ≥ Proof(lo)
    ASSERT_GT(Proof(iv, hi * need), 0.0);
    if (Proof(iv, lo * need) > 0.0) hi = lo;
    for (int it = 0; it < 40 && hi > lo; ++it) {
      const double mid = 0.5 * (lo + hi);
      (Proof(iv, mid * need) > 0.0 ? hi : lo) = mid;
    }
    // Accepted at hi: the sampled condition itself must hold there (factor ≥ 1 up to the grid).
    EXPECT_GE(hi, 1.0 - 1e-6) << "trial " << trial << ": accepted a room the condition does not have";
    if (hi < 1.2) ++close;
  }
  // The Bernstein coefficients are not grossly conservative on these intervals.
  EXPECT_GT(close, 30);
}

// Dominance over the one matrix condition K Q Kᵀ ⪯ shrink·R (format rcvs.funnel/2): what it
// proves, the axes prove; and a torque ellipsoid that pokes out of the inscribed ellipsoid into
// the box's corner is proved by the axes and not by the matrix condition.
TEST(FixedGainControlProof, TheAxesProveWhatTheMatrixConditionProvedAndTheBoxsCorners) {
  std::mt19937_64 rng(13);
  for (int trial = 0; trial < 40; ++trial) {
    const Interval iv = RandomInterval(rng, 0.2);
    double need = 0.0;  // λmax of R^-½ K Q Kᵀ R^-½ over σ: the matrix condition's shrink
    for (int s = 0; s <= 200; ++s) {
      const double sg = s / 200.0;
      const Mat6 Q = (1 - sg) * iv.Q0 + sg * iv.Q1;
      const MatX K = (1 - sg) * iv.K0 + sg * iv.K1;
      const Mat3 Rh = ((1 - sg) * iv.R0 + sg * iv.R1).diagonal().cwiseSqrt().cwiseInverse().asDiagonal();
      need = std::max(need, Eigen::SelfAdjointEigenSolver<Mat3>(Mat3(Rh * K * Q * K.transpose() * Rh)).eigenvalues().maxCoeff());
    }
    EXPECT_GT(Proof(iv, Vec3::Constant(1.5 * need)), 0.0) << "trial " << trial;
  }
  // Q = I, K = [1 1 0 0 0 0; 1 1 0 0 0 0; 0 0 1 0 0 0], R = I: K Kᵀ has eigenvalue 4 (the torque
  // ellipsoid reaches 2 along (1, 1, 0)/√2), each axis's k_iᵀk_i = 2.  Shrink 3 proves the axes;
  // the matrix condition would need 4.
  Interval corner;
  corner.Q0 = corner.Q1 = Mat6::Identity();
  corner.K0 = MatX::Zero(3, 6);
  corner.K0(0, 0) = corner.K0(0, 1) = corner.K0(1, 0) = corner.K0(1, 1) = corner.K0(2, 2) = 1.0;
  corner.K1 = corner.K0;
  corner.R0 = corner.R1 = Mat3::Identity();
  EXPECT_GT(Proof(corner, Vec3::Constant(3.0)), 0.0);
  EXPECT_LE(Proof(corner, Vec3(1.9, 3.0, 3.0)), 0.0);
}

}  // namespace
}  // namespace rcvs::verify
