// Randomised property tests of every lemma the funnel synthesis relies on (docs/theory.md): each
// test samples instances and would fail if the statement (or its implementation) were false.
#include <random>

#include <gtest/gtest.h>

#include "funnel/mproblem.h"
#include "funnel/qproblem.h"
#include "dynamics/mrp.h"
#include "guidance/nominal.h"

namespace rcvs::funnel {
namespace {

std::mt19937_64& Rng() {
  static std::mt19937_64 rng(20261212);
  return rng;
}
double U(double a, double b) { return std::uniform_real_distribution<double>(a, b)(Rng()); }
Mat6 RandomSpd(double lo, double hi) {
  const Mat6 R = Eigen::HouseholderQR<Mat6>(Mat6::Random()).householderQ();
  Vec6 d;
  for (int i = 0; i < 6; ++i) d[i] = std::exp(U(std::log(lo), std::log(hi)));
  return R * d.asDiagonal() * R.transpose();
}
Vec6 UnitVec() {
  std::normal_distribution<double> n(0, 1);
  Vec6 v;
  for (int i = 0; i < 6; ++i) v[i] = n(Rng());
  return v.normalized();
}

// docs/theory.md item 1: ‖e‖ ≤ s‖η‖ + l ⇒ ‖e‖² ≤ (1+ε)s²‖η‖² + (1+1/ε)l².
TEST(Lemma, QuadraticFormOfTheErrorBound) {
  for (int i = 0; i < 100000; ++i) {
    const double s = U(0, 2), l = U(0, 1), eps = std::exp(U(-5, 5)), eta = U(0, 3);
    const double e = U(0, 1) * (s * eta + l);
    EXPECT_LE(e * e, (1 + eps) * s * s * eta * eta + (1 + 1 / eps) * l * l + 1e-12);
  }
}

// docs/theory.md item 2 (corrected Theorem 4): η ∈ E_Q, ‖e‖ ≤ s‖η‖ + l ⇒ η + e ∈ E_{(1+β)²Q} with
// β = (s√λmax(Q) + l)/√λmin(Q).  Errors are taken on the bound in the most harmful direction.
TEST(Lemma, CorrectedTheorem4PutsTheOutputInTheInflatedEllipsoid) {
  for (int trial = 0; trial < 200; ++trial) {
    const Mat6 Q = RandomSpd(1e-3, 10.0);
    Eigen::SelfAdjointEigenSolver<Mat6> es(Q);
    const double s = U(0, 1), l = U(0, 0.5);
    const double beta = (s * std::sqrt(es.eigenvalues().maxCoeff()) + l) / std::sqrt(es.eigenvalues().minCoeff());
    const Mat6 Qy_inv = (((1 + beta) * (1 + beta)) * Q).inverse();
    const Mat6 L = Eigen::LLT<Mat6>(Q).matrixL();
    for (int i = 0; i < 200; ++i) {
      const Vec6 eta = L * UnitVec() * std::pow(U(0, 1), 1.0 / 6);
      const double bound = s * eta.norm() + l;
      // Worst direction for y = η + e: along Q⁻¹-steepest ascent, plus a random one.
      const Vec6 d1 = (Qy_inv * eta).normalized(), d2 = UnitVec();
      for (const Vec6& d : {d1, d2}) {
        const Vec6 y = eta + bound * d;
        EXPECT_LE(y.dot(Qy_inv * y), 1.0 + 1e-9);
      }
    }
  }
}

// docs/theory.md item 2: the paper's Theorem 4 is false — ‖e‖ ≤ s‖η‖ with η ∈ E_Q does not put e in
// E_{s²Q} for a thin ellipsoid.  This test finds the counterexample.
TEST(Lemma, PapersTheorem4FailsForAThinEllipsoid) {
  Mat6 Q = Mat6::Identity();
  Q(0, 0) = 100.0;  // long axis along e1, short along the others
  const double s = 0.5;
  const Vec6 eta = 10.0 * Vec6::UnitX();  // on ∂E_Q
  const Vec6 e = s * eta.norm() * Vec6::UnitY();  // ‖e‖ = s‖η‖, along a short axis
  EXPECT_GT(e.dot((s * s * Q).inverse() * e), 1.0);  // e ∉ E_{s²Q}
}

// E_Q ⊕ E_{β²Q} = E_{(1+β)²Q}: sums of points of the two are inside.
TEST(Lemma, MinkowskiSumOfSimilarEllipsoids) {
  for (int trial = 0; trial < 200; ++trial) {
    const Mat6 Q = RandomSpd(1e-2, 10.0);
    const double beta = U(0, 3);
    const Mat6 L = Eigen::LLT<Mat6>(Q).matrixL();
    const Mat6 big_inv = (((1 + beta) * (1 + beta)) * Q).inverse();
    for (int i = 0; i < 100; ++i) {
      const Vec6 y = L * UnitVec() + beta * (L * UnitVec());
      EXPECT_LE(y.dot(big_inv * y), 1.0 + 1e-9);
    }
    // and the sum reaches the boundary (same direction): it is not a loose over-approximation.
    const Vec6 v = UnitVec();
    const Vec6 y = (1 + beta) * (L * v);
    EXPECT_NEAR(y.dot(big_inv * y), 1.0, 1e-9);
  }
}

// Item 3: Q ⪰ μI puts the region {‖η‖² < μ} inside E_Q: every boundary point of E_Q has ‖η‖² ≥ μ.
TEST(Lemma, MuRegionInsideTheFunnel) {
  for (int trial = 0; trial < 200; ++trial) {
    const double mu = U(0.01, 1.0);
    const Mat6 Q = RandomSpd(mu, 10.0);  // λmin ≥ μ
    const Mat6 L = Eigen::LLT<Mat6>(Q).matrixL();
    for (int i = 0; i < 100; ++i) EXPECT_GE((L * UnitVec()).squaredNorm(), mu * (1 - 1e-12));
  }
}

// Item 8: [k²I, Y; Yᵀ, 2νQ − ν²I] ⪰ 0 ⇒ ‖YQ⁻¹‖ ≤ k.
TEST(Lemma, GainBoundLmiBoundsTheGain) {
  int accepted = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    const Mat6 Q = RandomSpd(0.1, 3.0);
    const double nu = U(0.05, 0.2), k = U(0.2, 3.0);
    const MatX Y = MatX::Random(3, 6) * U(0.01, 2.0);
    MatX M(9, 9);
    M << k * k * Mat3::Identity(), Y, Y.transpose(), 2 * nu * Q - nu * nu * Mat6::Identity();
    if (Eigen::SelfAdjointEigenSolver<MatX>(M).eigenvalues().minCoeff() < 0) continue;
    ++accepted;
    EXPECT_LE(Eigen::JacobiSVD<MatX>(Y * Q.inverse()).singularValues()(0), k * (1 + 1e-9));
  }
  EXPECT_GT(accepted, 100);
}

// The M-problem's inner closed form: Δ* = p aᵀ/‖a‖² satisfies EΔ*a = g with ‖Δ*‖₂ = Γ, and no
// random feasible Δ (Δ* plus a null-space perturbation) has a smaller norm.
TEST(Lemma, InnerProblemClosedFormIsFeasibleAndMinimal) {
  MatX E = MatX::Zero(6, 12);
  E.block<3, 3>(0, 0).setIdentity();
  for (int c = 1; c < 4; ++c) E.block<3, 3>(3, 3 * c).setIdentity();
  const MatX Ep = E.transpose() * (E * E.transpose()).inverse();
  for (int trial = 0; trial < 200; ++trial) {
    const VecX g = VecX::Random(6), a = VecX::Random(12);
    const MatX D = InnerMinimizer(Ep, g, a);
    EXPECT_LT((E * D * a - g).norm(), 1e-12);
    const double gam = InnerGamma(Ep, g, a);
    EXPECT_NEAR(Eigen::JacobiSVD<MatX>(D).singularValues()(0), gam, 1e-12);
    for (int i = 0; i < 20; ++i) {
      // Any Δ with EΔa = g: Δ* + N where E N a = 0.
      MatX N = MatX::Random(12, 12);
      const VecX Na = N * a;
      N -= (Ep * (E * Na)) * a.transpose() / a.squaredNorm();
      EXPECT_LT((E * (D + N) * a - g).norm(), 1e-10);
      EXPECT_GE(Eigen::JacobiSVD<MatX>(D + N).singularValues()(0), gam * (1 - 1e-12));
    }
  }
}

// Temporal decomposition (n_M = 2): along an interval with FOH A, Q, Y the decrease matrix is
// exactly (1−σ)² M₀₀ + 2σ(1−σ) M₀₁ + σ² M₁₁, so M₀₀, M₀₁, M₁₁ ⪯ 0 ⇒ M(σ) ⪯ 0 on [0, 1].
TEST(Lemma, TemporalDecompositionIsExactAndSufficient) {
  const Scenario s = DefaultScenario();
  const guidance::NominalTrajectory nom = guidance::SimulateNominal(s);
  const FunnelProblem p(s, nom, errormodel::SyntheticErrorProfile(s, nom));
  for (int trial = 0; trial < 20; ++trial) {
    const Mat6 A0 = Mat6::Random(), A1 = Mat6::Random(), Q0 = RandomSpd(0.1, 2), Q1 = RandomSpd(0.1, 2);
    const MatX Y0 = MatX::Random(3, 6), Y1 = MatX::Random(3, 6);
    const Mat6 Qdot = (Q1 - Q0) / 2.0;
    const IntervalMultipliers m{U(0.1, 5), U(0.1, 5), U(0.1, 5), U(0.1, 5)};
    const double g = U(0, 0.1);
    QProblemConstants c;  // either form: the "iss" offset and defect columns are constant in σ
    c.formulation = trial % 2 ? Formulation::kIss : Formulation::kPaper;
    c.lambda_V = 0.02;
    c.offset_budget = U(0, 0.05);
    c.k_bar = U(0.1, 2);
    c.s_q = {U(0, 0.1)};
    c.R = {U(0, 0.01)};
    c.defect = {U(0, 1e-3)};
    const IntervalMultipliers mi = [&] {
      IntervalMultipliers x = m;
      x.offset = U(0.1, 5);
      x.defect = U(0.1, 5);
      return x;
    }();
    auto Mn = [&](const Mat6& A, const Mat6& Q, const MatX& Y) { return DmiMatrixNumeric(p, A, Q, Y, Qdot, mi, g, c, 0); };
    const MatX M00 = Mn(A0, Q0, Y0);
    const MatX M11 = Mn(A1, Q1, Y1);
    const MatX M01 = 0.5 * (Mn(A0, Q1, Y1) + Mn(A1, Q0, Y0));
    for (double sg = 0.0; sg <= 1.0; sg += 0.05) {
      const MatX direct = Mn((1 - sg) * A0 + sg * A1, (1 - sg) * Q0 + sg * Q1, (1 - sg) * Y0 + sg * Y1);
      const MatX decomposed = (1 - sg) * (1 - sg) * M00 + 2 * sg * (1 - sg) * M01 + sg * sg * M11;
      EXPECT_LT((direct - decomposed).norm(), 1e-10 * (1 + direct.norm()));
    }
  }
  // Sufficiency: non-negative weights of negative semidefinite matrices.
  for (int trial = 0; trial < 100; ++trial) {
    const MatX X = -RandomSpd(1e-3, 1), Z = -RandomSpd(1e-3, 1), W = -RandomSpd(1e-3, 1);
    for (double sg = 0.0; sg <= 1.0; sg += 0.1) {
      const MatX M = (1 - sg) * (1 - sg) * X + 2 * sg * (1 - sg) * W + sg * sg * Z;
      EXPECT_LE(Eigen::SelfAdjointEigenSolver<MatX>(M).eigenvalues().maxCoeff(), 0.0);
    }
  }
}

}  // namespace
}  // namespace rcvs::funnel

#include "funnel/qmax.h"

namespace rcvs::funnel {
namespace {

TEST(FieldOfView, ImagePlaneJacobianMatchesCentralDifferences) {
  std::mt19937_64 rng(77);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int trial = 0; trial < 100; ++trial) {
    const Vec3 sigma(0.5 * u(rng), 0.5 * u(rng), 0.5 * u(rng));
    // A line of sight near the boresight of that attitude (inside a 30° cone).
    const Vec3 l_N = (dynamics::MrpToDcm(sigma).transpose() * Vec3(1.0, 0.3 * u(rng), 0.3 * u(rng))).normalized();
    const Eigen::Matrix<double, 2, 3> J = ImagePlaneJacobian(sigma, l_N);
    for (int j = 0; j < 3; ++j) {
      Vec3 sp = sigma, sm = sigma;
      sp[j] += 1e-6;
      sm[j] -= 1e-6;
      const Eigen::Vector2d fd = (ImagePlane(sp, l_N) - ImagePlane(sm, l_N)) / 2e-6;
      EXPECT_LT((fd - J.col(j)).norm(), 1e-7 * (1 + fd.norm())) << trial << " " << j;
    }
  }
}

}  // namespace
}  // namespace rcvs::funnel
