// core/definiteness.h: the rounding-safe proof of positive definiteness (docs/theory.md
// § Rounding-safe definiteness) on matrices whose definiteness is known in closed form.
#include <cmath>
#include <random>

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include "core/definiteness.h"
#include "core/eigenvalues.h"

namespace rcvs {
namespace {

// Q diag(λ) Qᵀ with a random orthogonal Q: its spectrum is λ to rounding.
MatX WithSpectrum(const VecX& lambda, std::mt19937_64& rng) {
  std::normal_distribution<double> nd;
  const int n = static_cast<int>(lambda.size());
  MatX G(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) G(i, j) = nd(rng);
  const MatX Q = Eigen::HouseholderQR<MatX>(G).householderQ();
  const MatX S = Q * lambda.asDiagonal() * Q.transpose();
  return 0.5 * (S + S.transpose());
}

TEST(Definiteness, TheToleranceCounterexampleIsRejected) {
  // λmax = −9.9e-8 passes a check λmax ≤ 1e-9·max(1, ‖M‖), yet the Schur complement of the
  // 1e-6 entry is −1e-4 + c²/1e-6 = +1e-5 > 0: M is not negative definite.
  const double c = std::sqrt(1.1e-10);
  MatX M(3, 3);
  M << -1e-4, c, 0, c, -1e-6, 0, 0, 0, -100;
  ASSERT_LE(SymmetricLambdaMax(M), 1e-9 * std::max(1.0, M.norm()));  // the old check's premise
  const DefinitenessProof p = ProveNegativeDefinite(M);
  EXPECT_FALSE(p.proved);
  EXPECT_LE(p.margin, 0.0);
  // With c² = 0.9e-10 the Schur complement is −1e-5: negative definite, and proved.
  M(0, 1) = M(1, 0) = std::sqrt(0.9e-10);
  const DefinitenessProof q = ProveNegativeDefinite(M);
  EXPECT_TRUE(q.proved);
  EXPECT_GT(q.margin, 0.0);
}

TEST(Definiteness, TheMarginIsALowerBoundOfTheScaledSpectrum) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> ud(0.0, 1.0);
  for (int trial = 0; trial < 200; ++trial) {
    const int n = 2 + trial % 40;
    VecX lambda(n);
    for (int i = 0; i < n; ++i) lambda[i] = std::pow(10.0, -6.0 * ud(rng));
    const MatX S = WithSpectrum(lambda, rng);
    const DefinitenessProof p = ProvePositiveDefinite(S);
    ASSERT_TRUE(p.proved) << "n = " << n << ", lambda_min = " << lambda.minCoeff();
    // The Jacobi scaling D = diag(2^k) with (DSD)_ii in [1/2, 2): its λmin bounds the margin.
    VecX d(n);
    for (int i = 0; i < n; ++i) {
      int e = 0;
      std::frexp(S(i, i), &e);
      d[i] = std::ldexp(1.0, -static_cast<int>(std::floor(0.5 * e)));
      ASSERT_GE(d[i] * d[i] * S(i, i), 0.5);
      ASSERT_LT(d[i] * d[i] * S(i, i), 2.0);
    }
    const MatX DSD = d.asDiagonal() * S * d.asDiagonal();
    EXPECT_LE(p.margin, LambdaMin(DSD)) << n;
    EXPECT_GT(p.margin, 0.0);
    EXPECT_GT(p.required, 0.0);
    EXPECT_LT(p.required, 1e-12);  // exact entries: only the factorization's own rounding
  }
}

TEST(Definiteness, IndefiniteAndSingularMatricesAreNotProved) {
  std::mt19937_64 rng(12);
  for (const double lmin : {-1e-3, -1e-9, -1e-14, 0.0}) {
    VecX lambda = VecX::LinSpaced(8, 1.0, 2.0);
    lambda[3] = lmin;
    EXPECT_FALSE(ProvePositiveDefinite(WithSpectrum(lambda, rng)).proved) << lmin;
  }
  MatX ones = MatX::Ones(2, 2);  // exactly singular, positive semidefinite: not strictly
  EXPECT_FALSE(ProvePositiveDefinite(ones).proved);
  MatX bad = MatX::Identity(3, 3);
  bad(1, 1) = 0.0;
  EXPECT_EQ(ProvePositiveDefinite(bad).margin, -INFINITY);
  bad(1, 1) = NAN;
  EXPECT_FALSE(ProvePositiveDefinite(bad).proved);
  bad(1, 1) = 1.0;
  bad(2, 0) = bad(0, 2) = INFINITY;
  EXPECT_FALSE(ProvePositiveDefinite(bad).proved);
  EXPECT_FALSE(ProvePositiveDefinite(MatX::Identity(2, 3)).proved);
  EXPECT_TRUE(ProvePositiveDefinite(MatX(0, 0)).proved);
}

TEST(Definiteness, HilbertMatricesAreProvedWhileTheirSpectrumClearsTheRounding) {
  // H_ij = 1/(i + j + 1): λmin(H₈) ≈ 1.1e-10, λmin(H₁₄) ≈ 1e-19 — below what binary64 can
  // resolve against a unit diagonal, so the proof must fail there, not guess.
  auto hilbert = [](int n) {
    MatX H(n, n);
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) H(i, j) = 1.0 / (i + j + 1);
    return H;
  };
  EXPECT_TRUE(ProvePositiveDefinite(hilbert(6)).proved);
  EXPECT_TRUE(ProvePositiveDefinite(hilbert(8)).proved);
  EXPECT_FALSE(ProvePositiveDefinite(hilbert(14)).proved);
}

TEST(Definiteness, ScalingByPowersOfTwoMakesBadlyScaledMatricesProvable) {
  // G C G with G = diag(1e-150, 1, 1e150) and C = [[1, .6, 0], [.6, 1, .6], [0, .6, 1]]
  // (λmin(C) = 1 − 0.6·√2 > 0): PD, and a ‖S‖-relative test cannot see the small block at all.
  MatX S(3, 3);
  const double a = 1e-150, b = 1.0, c = 1e150;
  S << a * a, 0.6 * a * b, 0.0, 0.6 * a * b, b * b, 0.6 * b * c, 0.0, 0.6 * b * c, c * c;
  EXPECT_TRUE(ProvePositiveDefinite(S).proved);
  S(1, 0) = S(0, 1) = 0.85 * a * b;  // C's λmin becomes 1 − √(0.85² + 0.6²) < 0
  EXPECT_FALSE(ProvePositiveDefinite(S).proved);
}

TEST(Definiteness, TheErrorBoundCoversEveryMatrixWithinIt) {
  // I₂ with off-diagonal uncertainty b: every matrix within it is PD iff b < 1.
  MatX I = MatX::Identity(2, 2);
  MatX bound = MatX::Zero(2, 2);
  bound(0, 1) = 0.9;  // one triangle given: the larger of (i, j), (j, i) is taken
  EXPECT_TRUE(ProvePositiveDefinite(I, bound).proved);
  bound(0, 1) = 1.0;  // [[1, 1], [1, 1]] is within it
  EXPECT_FALSE(ProvePositiveDefinite(I, bound).proved);
  bound(0, 1) = NAN;
  EXPECT_FALSE(ProvePositiveDefinite(I, bound).proved);
  // Sampled: a proved M with bound E, perturbed within E, stays positive definite.
  std::mt19937_64 rng(13);
  std::uniform_real_distribution<double> ud(-1.0, 1.0);
  for (int trial = 0; trial < 100; ++trial) {
    const int n = 3 + trial % 12;
    VecX lambda = VecX::LinSpaced(n, 0.1, 1.0);
    const MatX S = WithSpectrum(lambda, rng);
    const MatX E = MatX::Constant(n, n, 1e-3 / n);
    const DefinitenessProof p = ProvePositiveDefinite(S, E);
    ASSERT_TRUE(p.proved);
    MatX P = S;
    for (int i = 0; i < n; ++i)
      for (int j = 0; j <= i; ++j) P(i, j) = P(j, i) = S(i, j) + E(i, j) * (trial % 2 ? 1.0 : ud(rng));
    EXPECT_GT(LambdaMin(P), 0.0);
  }
}

// Lemma R2's shift for exact entries: γ_{n+1}·tr(DSD)/(1 − γ_{n+1}) + 4u + 2⁻¹⁰⁰⁰, rounded up.
TEST(Definiteness, TheRequiredShiftIsTheLemmasBound) {
  for (const int n : {1, 6, 30, 57}) {
    const double g = GammaRounding(n + 1), lemma = g * n / (1 - g) + 4 * 0x1p-53;
    const DefinitenessProof p = ProvePositiveDefinite(MatX::Identity(n, n));
    EXPECT_TRUE(p.proved);
    EXPECT_GE(p.required, lemma) << n;
    EXPECT_LE(p.required, lemma * (1 + 1e-12)) << n;
    EXPECT_NEAR(p.margin, 0.5 * (1.0 - p.required), 1e-15) << n;  // c halfway between the shift and λmin = 1
  }
}

TEST(Definiteness, GammaAndUpwardRoundingBoundTheExactValues) {
  EXPECT_GT(GammaRounding(1), 0x1p-53);
  EXPECT_LT(GammaRounding(1), 1.0000001 * 0x1p-53);
  EXPECT_GT(GammaRounding(41), 41.0 * 0x1p-53);
  // AddUp and MulUp are the neighbour above the rounded result, whichever way it rounded.
  const double s = AddUp(0.1, 0.2);
  EXPECT_GT(s, 0.1 + 0.2);
  EXPECT_EQ(s, std::nextafter(0.1 + 0.2, 1.0));
  EXPECT_GT(MulUp(1.0 / 3.0, 3.0), 1.0 / 3.0 * 3.0);
}

}  // namespace
}  // namespace rcvs
