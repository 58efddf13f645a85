// The rigorous remainder bound (docs/theory.md § Rigorous γ): the Bernstein bounds, the Taylor
// terms' norm inequalities pointwise (and tight), and the whole bound against a multi-start local
// maximisation of the true remainder on a funnel-like ellipsoid.
#include <random>

#include <gtest/gtest.h>

#include "core/bernstein.h"
#include "funnel/funnel_like_bound.h"
#include "funnel/mproblem.h"
#include "funnel/remainder_bound.h"
#include "guidance/nominal.h"

namespace rcvs::funnel {
namespace {

double Binomial(int n, int k) {
  double b = 1.0;
  for (int i = 1; i <= k; ++i) b = b * (n - k + i) / i;
  return b;
}

TEST(RemainderBound, BernsteinCoefficientsFromValuesAreExactAndBoundThePolynomial) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  for (int n : {3, 6, 9}) {
    Eigen::VectorXd c(n + 1);
    for (int k = 0; k <= n; ++k) c[k] = u(rng);
    auto p = [&](double s) {
      double v = 0;
      for (int k = 0; k <= n; ++k) v += c[k] * Binomial(n, k) * std::pow(s, k) * std::pow(1 - s, n - k);
      return v;
    };
    Eigen::VectorXd y(n + 1);
    for (int i = 0; i <= n; ++i) y[i] = p(static_cast<double>(i) / n);
    const Eigen::VectorXd got = BernsteinFromValues(n) * y;
    EXPECT_LT((got - c).cwiseAbs().maxCoeff(), 1e-12 * c.cwiseAbs().maxCoeff()) << "n = " << n;
    double pmax = 0;
    for (int i = 0; i <= 2000; ++i) pmax = std::max(pmax, std::abs(p(i / 2000.0)));
    EXPECT_LE(pmax, got.cwiseAbs().maxCoeff() * (1 + kRoundoffInflation));
  }
}

TEST(RemainderBound, EulerQuadraticBoundHoldsAndIsAttainedForAnAxisymmetricBody) {
  // J = diag(1, 1, 2): w = (1, 0, 1)/√2 gives ‖J⁻¹((Jw) × w)‖ = 1/2 = (2 − 1)/(2·1).
  EXPECT_NEAR(EulerQuadraticBound(Vec3(1, 1, 2).asDiagonal()), 0.5, 1e-15);
  const Mat3 J = Vec3(1, 1, 2).asDiagonal();
  const Vec3 w = Vec3(1, 0, 1).normalized();
  EXPECT_NEAR((J.inverse() * (J * w).cross(w)).norm(), 0.5, 1e-15);
  std::mt19937_64 rng(5);
  std::normal_distribution<double> g;
  for (int trial = 0; trial < 20; ++trial) {
    const Mat3 R = Eigen::HouseholderQR<Mat3>(Mat3::Random()).householderQ();
    const Mat3 Jr = R * Vec3(500 + 400 * std::abs(g(rng)), 700, 900 + 300 * std::abs(g(rng))).asDiagonal() * R.transpose();
    const double bound = EulerQuadraticBound(Jr);
    double worst = 0;
    for (int i = 0; i < 20000; ++i) {
      const Vec3 v = Vec3(g(rng), g(rng), g(rng)).normalized();
      worst = std::max(worst, (Jr.inverse() * (Jr * v).cross(v)).norm());
    }
    EXPECT_LE(worst, bound);
    EXPECT_GT(worst, 0.5 * bound);  // the bound is within 2× of the true supremum
  }
}

// The Taylor terms of the MRP kinematics and Euler's equation, pointwise: with a = |δ|, b = |w|,
// ‖H_σ‖ ≤ ¼[W a² + 2(1+S) a b + a² b] and ‖H_ω‖ ≤ c_J b² (physical units; docs/theory.md
// § Rigorous γ), with equality approached — so a misprinted coefficient fails one side.
TEST(RemainderBound, TaylorTermsObeyTheirNormInequalitiesTightly) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> g;
  const dynamics::RigidBody body(Vec3(900, 700, 1100).asDiagonal());
  const double c_J = EulerQuadraticBound(body.J());
  double ratio_sigma = 0, ratio_omega = 0;
  for (int i = 0; i < 200000; ++i) {
    const double scale_x = std::exp(-3 * std::abs(g(rng)));
    const Vec6 x = scale_x * Vec6(g(rng), g(rng), g(rng), 0.01 * g(rng), 0.01 * g(rng), 0.01 * g(rng));
    const double scale_e = std::exp(-2 * std::abs(g(rng)));
    const Vec6 eta = scale_e * Vec6(0.05 * g(rng), 0.05 * g(rng), 0.05 * g(rng), 0.01 * g(rng), 0.01 * g(rng), 0.01 * g(rng));
    const Vec6 H = body.AttitudeRhs(x + eta, Vec3::Zero()) - body.AttitudeRhs(x, Vec3::Zero()) - body.StateJacobian(x) * eta;
    const double a = eta.head<3>().norm(), b = eta.tail<3>().norm();
    const double S = x.head<3>().norm(), W = x.tail<3>().norm();
    const double bs = 0.25 * (W * a * a + 2 * (1 + S) * a * b + a * a * b), bo = c_J * b * b;
    ASSERT_LE(H.head<3>().norm(), bs * (1 + 1e-9) + 1e-18) << i;
    ASSERT_LE(H.tail<3>().norm(), bo * (1 + 1e-9) + 1e-18) << i;
    ratio_sigma = std::max(ratio_sigma, H.head<3>().norm() / bs);
    ratio_omega = std::max(ratio_omega, H.tail<3>().norm() / bo);
  }
  EXPECT_GT(ratio_sigma, 0.9);
  EXPECT_GT(ratio_omega, 0.5);
}

// The default geometry on a 6-node horizon, non-isotropic inertia (so Euler's term is not zero).
struct Small {
  Scenario s;
  guidance::NominalTrajectory nominal;
  errormodel::ErrorProfile errors;
  Small() {
    s = DefaultScenario();
    s.uncertainty = UncertaintyConfig::None();  // the remainder alone (the real world: uncertainty_test.cc)
    s.horizon.nodes = 6;
    s.ego.inertia_kg_m2 = Vec3(900.0, 700.0, 1100.0).asDiagonal();
    nominal = guidance::SimulateNominal(s);
    errors.source = "synthetic";
    errors.r = s.scaling.safe_set_radius;
    for (int k = 0; k <= 10; ++k) {
      errors.t.push_back(5.0 * k);
      errors.s.push_back(0.05);
      errors.l.push_back(0.01);
      errors.gamma.push_back(0.0);
    }
  }
};

using testing::FunnelLikeBound;

// Multi-start local maximisation of ‖g̃(η̃, t)‖/‖η̃‖ over ∂E_bound(t) × interval (the ratio grows
// outward along rays, so the supremum is on the boundary): η̃ = L z/|z|, random restarts plus
// coordinate ascent in (z, t) with shrinking steps.
double LocalMaximum(const FunnelProblem& p, const std::vector<Mat6>& bound, int j, std::mt19937_64& rng) {
  std::normal_distribution<double> g;
  std::uniform_real_distribution<double> u01(0, 1);
  const double t0 = p.nodes()[j].t, t1 = p.nodes()[j + 1].t;
  auto ratio = [&](Vec6 z, double sg) {
    sg = std::clamp(sg, 0.0, 1.0);
    const Mat6 L = Eigen::LLT<Mat6>(Mat6((1 - sg) * bound[j] + sg * bound[j + 1])).matrixL();
    const Vec6 eta = L * z.normalized();
    return p.Remainder(eta, t0 + sg * (t1 - t0)).norm() / eta.norm();
  };
  double best = 0;
  for (int start = 0; start < 12; ++start) {
    Vec6 z;
    for (int i = 0; i < 6; ++i) z[i] = g(rng);
    double sg = u01(rng), f = ratio(z, sg);
    for (double step = 0.5; step > 1e-4; step *= 0.6) {
      for (int sweep = 0; sweep < 4; ++sweep) {
        for (int c = 0; c < 7; ++c) {
          for (double dir : {1.0, -1.0}) {
            Vec6 z2 = z;
            double s2 = sg;
            if (c < 6) z2[c] += dir * step * z.norm(); else s2 = std::clamp(sg + dir * step, 0.0, 1.0);
            const double f2 = ratio(z2, s2);
            if (f2 > f) { f = f2; z = z2; sg = s2; }
          }
        }
      }
    }
    best = std::max(best, f);
  }
  return best;
}

TEST(RemainderBound, NeverBelowTheSampledOrLocallyMaximisedRemainderAndWithinAStatedFactor) {
  Small sm;
  std::mt19937_64 rng(11);
  for (const double scale : {1.0, 0.05}) {
    for (const auto channel : {NonlinearityChannel::kDirect, NonlinearityChannel::kPaper}) {
      const FunnelProblem p(sm.s, sm.nominal, sm.errors, channel, GainSource::kTracking);
      const auto bound = FunnelLikeBound(p.num_nodes(), scale);
      const double mu = 0.05 * scale;
      const std::vector<RemainderBound> rb = RigorousRemainderBound(p, bound, mu);
      MProblemOptions mo;
      mo.samples_per_interval = 4000;
      const MProblemResult mp = SolveMProblem(p, bound, mo);
      for (int j = 0; j + 1 < p.num_nodes(); ++j) {
        SCOPED_TRACE("interval " + std::to_string(j) + ", scale " + std::to_string(scale) + ", " +
                     std::string(EnumName(channel)));
        EXPECT_GE(rb[j].gamma, mp.gamma[j]);
        if (channel == NonlinearityChannel::kDirect) {
          const double local = LocalMaximum(p, bound, j, rng);
          EXPECT_GE(local, mp.gamma[j] * (1 - 1e-9));  // the local search starts at least as high as the samples
          EXPECT_GE(rb[j].linearisation + rb[j].higher_order, local);
          // Stated conservatism: within 4× of the local maximum on these ellipsoids.
          EXPECT_LT(rb[j].gamma, 4.0 * local);
          std::printf("interval %d scale %.2f: rigorous %.3e (lin %.3e, taylor %.3e, defect/sqrt(mu) %.3e), local max %.3e, sampled %.3e\n",
                      j, scale, rb[j].gamma, rb[j].linearisation, rb[j].higher_order, rb[j].defect / std::sqrt(mu), local,
                      mp.gamma[j]);
        }
      }
    }
  }
}

TEST(RemainderBound, EachTimeTermBoundsItsDenseSamples) {
  Small sm;
  const FunnelProblem p(sm.s, sm.nominal, sm.errors, NonlinearityChannel::kDirect, GainSource::kTracking);
  const auto bound = FunnelLikeBound(p.num_nodes(), 1.0);
  const std::vector<RemainderBound> rb = RigorousRemainderBound(p, bound, 0.05);
  const std::vector<RemainderBound> tiny = RigorousRemainderBound(p, bound, 1e-12);
  const guidance::NominalInterpolator& nom = p.nominal();
  const Mat6 D = p.D(), Dinv = D.inverse();
  for (int j = 0; j + 1 < p.num_nodes(); ++j) {
    const double t0 = p.nodes()[j].t, t1 = p.nodes()[j + 1].t;
    double lin = 0, defect = 0, S = 0, W = 0;
    for (int i = 0; i <= 4000; ++i) {
      const double sg = i / 4000.0, t = t0 + sg * (t1 - t0);
      const Vec6 x = nom.State(t);
      const Mat6 dA = D * p.body().StateJacobian(x) * Dinv - ((1 - sg) * p.nodes()[j].A + sg * p.nodes()[j + 1].A);
      lin = std::max(lin, Eigen::JacobiSVD<Mat6>(dA).singularValues()(0));
      defect = std::max(defect, (D * (nom.StateRate(t) - p.body().AttitudeRhs(x, nom.Torque(t)))).norm());
      S = std::max(S, x.head<3>().norm());
      W = std::max(W, x.tail<3>().norm());
    }
    EXPECT_GE(rb[j].linearisation, lin);
    EXPECT_LT(rb[j].linearisation, 3.0 * lin + 1e-12);
    EXPECT_GE(rb[j].defect, defect);
    EXPECT_GE(rb[j].sigma_nom_max, S);
    EXPECT_LT(rb[j].sigma_nom_max, S * 1.01 + 1e-12);
    EXPECT_GE(rb[j].omega_nom_max, W);
    EXPECT_LT(rb[j].omega_nom_max, W * 1.05 + 1e-12);
    // γ = (Λ + Taylor) + defect/√μ: the defect enters only outside the μ-region, so a tiny μ
    // makes it dominate (and nothing else depends on μ).
    EXPECT_GE(rb[j].gamma_direct, rb[j].linearisation + rb[j].defect / std::sqrt(0.05));
    EXPECT_GE(tiny[j].gamma_direct, rb[j].defect / 1e-6);
    EXPECT_NEAR(tiny[j].gamma_direct - rb[j].gamma_direct, rb[j].defect * (1e6 - 1 / std::sqrt(0.05)),
                1e-6 * tiny[j].gamma_direct);
  }
  // StateRate is the derivative of State (central differences).
  for (double t : {0.37, 11.05, 33.3}) {
    const Vec6 fd = (nom.State(t + 1e-5) - nom.State(t - 1e-5)) / 2e-5;
    EXPECT_LT((fd - nom.StateRate(t)).norm(), 1e-8 * (1 + fd.norm()));
  }
}

}  // namespace
}  // namespace rcvs::funnel
