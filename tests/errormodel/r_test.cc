// The error model at the default safe-set radius r = 0.8 (not 1, where a dropped factor r is
// invisible), each fit compared with its exact value computed here from the samples, and the
// interval maxima of a profile whose stamps do not fall on the funnel nodes (the neighbour
// stamps of docs/theory.md § Perception error).
#include <random>

#include <gtest/gtest.h>

#include "errormodel/error_model.h"
#include "funnel/problem.h"

namespace rcvs::errormodel {
namespace {

constexpr double kR = 0.8;  // scaling.safe_set_radius of the default scenario

// Samples of a map e(η) = A_k η + c_k at 4 stamps: the nominal sample and 60 S1 samples at
// radii in [0.1 r, r].
struct LinearMapSamples {
  std::vector<double> stamps;
  std::vector<ErrorSample> s0, s1;
  explicit LinearMapSamples(std::uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> n01(0, 1);
    std::uniform_real_distribution<double> radius(0.1 * kR, kR);
    for (int k = 0; k < 4; ++k) {
      const Mat6 A = 0.1 * (k + 1) * Mat6::Random();
      const Vec6 c = 0.02 * (k + 1) * Vec6::Random();
      stamps.push_back(2.0 * k);
      s0.push_back({k, Vec6::Zero(), c});
      for (int i = 0; i < 60; ++i) {
        Vec6 v;
        for (int d = 0; d < 6; ++d) v[d] = n01(rng);
        const Vec6 eta = radius(rng) * v.normalized();
        s1.push_back({k, eta, A * eta + c});
      }
    }
  }
};

// Lipschitz (docs/errormodel.md, the paper's construction): s = safety · max ‖e_i − e(x̄)‖/‖η_i‖ over the stamp's S1 samples at
// ‖η_i‖ ≥ slope_min_radius · r, l = r s + γ, γ = ‖e(x̄)‖ — to rounding, not within a band.
TEST(ErrorModelAtRadius, LipschitzSlopeAndOffsetAreTheExactFitWithTheSafetyFactorAndR) {
  const LinearMapSamples smp(7);
  ErrorModelOptions opt;
  opt.r = kR;
  opt.slope_safety = 1.2;
  opt.slope_min_radius = 0.5;  // samples below 0.4 are left out (0.5 of r, not 0.5 itself)
  const ErrorProfile p = BuildErrorModel(smp.stamps, smp.s0, smp.s1, opt);
  EXPECT_EQ(p.r, kR);
  for (int k = 0; k < 4; ++k) {
    double slope = 0.0;
    int used = 0, below_half = 0;
    for (const auto& e : smp.s1) {
      if (e.stamp != k) continue;
      const double dx = e.eta.norm();
      if (dx < 0.5 * kR) continue;
      ++used;
      below_half += dx < 0.5;
      slope = std::max(slope, (e.e - smp.s0[k].e).norm() / dx);
    }
    ASSERT_GT(used, 10);
    ASSERT_GT(below_half, 0) << "no sample tells 0.5 r from 0.5";
    const double gamma = smp.s0[k].e.norm();
    EXPECT_NEAR(p.gamma[k], gamma, 1e-15);
    EXPECT_NEAR(p.s[k], 1.2 * slope, 1e-14 * slope) << "stamp " << k;
    EXPECT_NEAR(p.l[k], kR * 1.2 * slope + gamma, 1e-14) << "stamp " << k;
  }
}

// Envelope: (s, l) = safety · argmin s·w·r + l(s) (docs/errormodel.md § Envelope).  Points
// (‖η̃‖, ‖ẽ‖) = (0, 0.1), (0.5, 0.3), (1, 0.4): their upper hull has slopes 0.4 then 0.2, so the
// optimum is s = 0.4, l = 0.1 for w·r < 0.5 and s = 0.2, l = 0.2 above it.  With w = 0.55 the
// radius decides: w·r = 0.44 gives the first, w alone (or r = 1) the second.
TEST(ErrorModelAtRadius, EnvelopeIsTightestAtTheWeightTimesTheRadius) {
  const std::vector<double> stamps = {0.0};
  const std::vector<ErrorSample> s0 = {{0, Vec6::Zero(), 0.1 * Vec6::UnitX()}};
  const std::vector<ErrorSample> s1 = {{0, 0.5 * Vec6::UnitY(), 0.3 * Vec6::UnitZ()},
                                       {0, 1.0 * Vec6::UnitZ(), 0.4 * Vec6::UnitY()}};
  ErrorModelOptions opt;
  opt.method = ErrorModelMethod::kEnvelope;
  opt.r = kR;
  opt.envelope_weight = 0.55;
  opt.slope_safety = 1.2;
  const ErrorProfile p = BuildErrorModel(stamps, s0, s1, opt);
  EXPECT_NEAR(p.s[0], 1.2 * 0.4, 1e-14);
  EXPECT_NEAR(p.l[0], 1.2 * 0.1, 1e-14);
  opt.r = 1.0;
  const ErrorProfile q = BuildErrorModel(stamps, s0, s1, opt);
  EXPECT_NEAR(q.s[0], 1.2 * 0.2, 1e-14);
  EXPECT_NEAR(q.l[0], 1.2 * 0.2, 1e-14);
}

// MaxSlope/MaxOffset on [t0, t1]: every stamp inside, plus the last stamp before t0 and the
// first after t1 when no stamp falls on t0 (t1) itself.
TEST(ErrorProfileMaxima, IncludeTheNeighbourStampsOutsideTheInterval) {
  ErrorProfile p;
  p.r = kR;
  p.t = {0.0, 3.0, 7.0, 12.0, 20.0};
  p.s = {0.9, 0.1, 0.2, 0.0, 0.0};
  p.l = {0.0, 0.01, 0.02, 0.5, 0.7};
  p.gamma.assign(5, 0.0);
  ASSERT_FALSE(p.Validate().has_value());
  EXPECT_EQ(p.MaxSlope(2.0, 8.0), 0.9);   // stamp 0 (left neighbour of 2 s) counts
  EXPECT_EQ(p.MaxOffset(2.0, 8.0), 0.5);  // stamp 12 (right neighbour of 8 s) counts, 20 does not
  EXPECT_EQ(p.MaxSlope(3.0, 7.0), 0.2);   // stamps on both ends: no neighbour is needed
  EXPECT_EQ(p.MaxOffset(3.0, 7.0), 0.02);
  EXPECT_EQ(p.MaxSlope(4.0, 5.0), 0.2);   // no stamp inside: the two around it
  EXPECT_EQ(p.MaxOffset(4.0, 5.0), 0.02);
  EXPECT_EQ(p.MaxOffset(13.0, 20.0), 0.7);
  EXPECT_EQ(p.MaxOffset(12.0, 13.0), 0.7);

  // The funnel's intervals use them: nodes every 10 s of a 50-s horizon, stamps every 4 s.
  Scenario s = DefaultScenario();
  s.horizon.nodes = 6;
  const guidance::NominalTrajectory nominal = guidance::SimulateNominal(s);
  ErrorProfile q;
  q.r = kR;
  for (int k = 0; k <= 13; ++k) {
    q.t.push_back(4.0 * k);
    q.s.push_back(k == 2 ? 0.3 : 0.1);  // t = 8 s: just before node 1 (10 s)
    q.l.push_back(k == 5 ? 0.2 : 0.02);  // t = 20 s: on node 2
    q.gamma.push_back(0.0);
  }
  const funnel::FunnelProblem fp(s, nominal, q);
  EXPECT_EQ(fp.intervals()[0].s, 0.3);  // [0, 10] contains t = 8
  EXPECT_EQ(fp.intervals()[1].s, 0.3);  // [10, 20]: 8 s is its left neighbour
  EXPECT_EQ(fp.intervals()[2].s, 0.1);
  EXPECT_EQ(fp.intervals()[1].l, 0.2);  // the stamp on node 2 belongs to both intervals
  EXPECT_EQ(fp.intervals()[2].l, 0.2);
  EXPECT_EQ(fp.intervals()[0].l, 0.02);  // [0, 10]: right neighbour 12 s, not 20 s
  EXPECT_EQ(fp.intervals()[3].l, 0.02);  // [30, 40]: stamps 28 (left), 32, 36, 40
}

}  // namespace
}  // namespace rcvs::errormodel
