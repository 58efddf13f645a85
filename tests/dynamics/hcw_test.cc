// HCW relative motion: the corrected Eq. 58 and the state-transition matrix, both against a
// numerical integration of the HCW ODE over one orbit (agreement ≤ 1e-9 relative).
#include "dynamics/hcw.h"

#include <random>

#include <gtest/gtest.h>

#include "core/scenario.h"
#include "dynamics/integrator.h"
#include "dynamics/truth.h"

namespace rcvs::dynamics {
namespace {

double MeanMotion() { return DefaultScenario().orbit.MeanMotion(); }

DopriOptions Tight() {
  DopriOptions o;
  o.rtol = 1e-13;
  o.atol = 1e-13;
  return o;
}

TEST(Hcw, PassiveOrbitSolvesTheOdeOverOneOrbit) {
  HcwPassiveOrbit orb{MeanMotion(), 15.0, 3.0, 12.0, 0.4, -1.1};
  const double period = 2 * kPi / orb.n;
  auto f = [&](double, const Vec6& x) { return HcwRhs(x, orb.n); };
  Vec6 x = orb.State(0.0);
  double t = 0.0;
  const double scale = orb.State(0.0).head<3>().norm() + 1.0;
  for (int k = 1; k <= 8; ++k) {
    const double tk = period * k / 8.0;
    x = IntegrateDopri(f, t, x, tk, Tight());
    t = tk;
    const Vec6 ref = orb.State(tk);
    EXPECT_LT((x.head<3>() - ref.head<3>()).norm() / scale, 1e-9) << "t = " << tk;
    EXPECT_LT((x.tail<3>() - ref.tail<3>()).norm() / (orb.n * scale), 1e-9) << "t = " << tk;
  }
}

TEST(Hcw, PassiveOrbitAccelerationSatisfiesTheOdePointwise) {
  // x'' = 3n²x + 2ny', y'' = −2nx', z'' = −n²z at every t (the paper's Eq. 58 as printed — with
  // accelerations on the left — would fail this).
  HcwPassiveOrbit orb{MeanMotion(), 15.0, -4.0, 15.0, 0.3, 1.2};
  for (double t = 0.0; t < 6000.0; t += 377.0) {
    const Vec6 rhs = HcwRhs(orb.State(t), orb.n);
    EXPECT_LT((rhs.tail<3>() - orb.Acceleration(t)).norm(), 1e-15) << t;
    EXPECT_LT((rhs.head<3>() - orb.Velocity(t)).norm(), 1e-15) << t;
  }
  // Closed: the orbit returns to its start after one period.
  const double period = 2 * kPi / orb.n;
  EXPECT_LT((orb.State(period) - orb.State(0.0)).norm(), 1e-10);
}

TEST(Hcw, PositionJetCarriesVelocityAndAcceleration) {
  HcwPassiveOrbit orb{MeanMotion(), 15.0, 2.0, 15.0, 0.3, 1.2};
  for (double t : {0.0, 12.5, 1000.0}) {
    const JetVec3 j = orb.PositionJet(t);
    for (int i = 0; i < 3; ++i) {
      EXPECT_NEAR(j[i].v, orb.Position(t)[i], 1e-12);
      EXPECT_NEAR(j[i].d, orb.Velocity(t)[i], 1e-15);
      EXPECT_NEAR(j[i].dd, orb.Acceleration(t)[i], 1e-17);
    }
  }
}

TEST(Hcw, StateTransitionMatrixMatchesIntegrationOverOneOrbit) {
  const double n = MeanMotion();
  const double period = 2 * kPi / n;
  auto f = [&](double, const Vec6& x) { return HcwRhs(x, n); };
  std::mt19937 rng(21);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 5; ++trial) {
    Vec6 x0;
    x0 << 20 * u(rng), 20 * u(rng), 20 * u(rng), 0.02 * u(rng), 0.02 * u(rng), 0.02 * u(rng);
    const double scale = x0.head<3>().norm() + x0.tail<3>().norm() / n;
    Vec6 x = x0;
    double t = 0.0;
    for (int k = 1; k <= 4; ++k) {
      const double tk = period * k / 4.0;
      x = IntegrateDopri(f, t, x, tk, Tight());
      t = tk;
      const Vec6 ref = HcwStm(n, tk) * x0;
      EXPECT_LT((x.head<3>() - ref.head<3>()).norm() / scale, 1e-9);
      EXPECT_LT((x.tail<3>() - ref.tail<3>()).norm() / (n * scale), 1e-9);
    }
  }
}

TEST(Hcw, StateTransitionMatrixIsASemigroup) {
  const double n = MeanMotion();
  EXPECT_LT((HcwStm(n, 0.0) - Mat6::Identity()).norm(), 1e-15);
  const Mat6 a = HcwStm(n, 700.0) * HcwStm(n, 1300.0);
  const Mat6 b = HcwStm(n, 2000.0);
  EXPECT_LT((a - b).norm() / b.norm(), 1e-12);
}

TEST(Hcw, StateTransitionMatrixReproducesThePassiveOrbit) {
  HcwPassiveOrbit orb{MeanMotion(), 15.0, 5.0, 15.0, 0.0, 0.7};
  for (double t : {10.0, 50.0, 2500.0}) {
    EXPECT_LT((HcwStm(orb.n, t) * orb.State(0.0) - orb.State(t)).norm(), 1e-10);
  }
}

}  // namespace
}  // namespace rcvs::dynamics
