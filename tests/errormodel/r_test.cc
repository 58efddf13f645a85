// The error model at the default safe-set radius r = 0.8 (not 1, where a dropped factor r is
// invisible), each fit compared with its exact value computed here from the samples, and the
// interval maxima of a profile whose stamps do not fall on the funnel nodes (the stamps' time cells
// of docs/theory.md § Perception error).
#include <random>

#include <gtest/gtest.h>

#include "core/stamp_cells.h"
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

// MaxSlope/MaxOffset on [t0, t1]: the stamps whose time cells (core/stamp_cells.h: closed, between
// the midpoints to the neighbours, the end cells open outwards) meet [t0, t1].
TEST(ErrorProfileMaxima, TakeTheStampsWhoseCellsMeetTheInterval) {
  ErrorProfile p;
  p.r = kR;
  p.t = {0.0, 3.0, 7.0, 12.0, 20.0};  // cells [-inf, 1.5], [1.5, 5], [5, 9.5], [9.5, 16], [16, inf]
  p.s = {0.9, 0.1, 0.2, 0.0, 0.0};
  p.l = {0.0, 0.01, 0.02, 0.5, 0.7};
  p.gamma.assign(5, 0.0);
  ASSERT_FALSE(p.Validate().has_value());
  EXPECT_EQ(p.MaxSlope(2.0, 8.0), 0.2);   // cells of 3 and 7 s; stamp 0's ends at 1.5 s
  EXPECT_EQ(p.MaxOffset(2.0, 8.0), 0.02);  // stamp 12's cell starts at 9.5 s
  EXPECT_EQ(p.MaxSlope(3.0, 7.0), 0.2);
  EXPECT_EQ(p.MaxSlope(4.0, 5.0), 0.2);    // no stamp inside: the cells of 3 s and (closed at 5 s) 7 s
  EXPECT_EQ(p.MaxOffset(4.0, 5.0), 0.02);
  EXPECT_EQ(p.MaxOffset(4.0, 4.9), 0.01);  // stamp 3 s alone
  EXPECT_EQ(p.MaxOffset(13.0, 20.0), 0.7);
  EXPECT_EQ(p.MaxOffset(12.0, 13.0), 0.5);  // 20 s's cell starts at 16 s
  EXPECT_EQ(p.MaxSlope(1.0, 1.4), 0.9);
  EXPECT_EQ(p.MaxOffset(1.5, 1.5), 0.01);  // a cell boundary belongs to both cells
  EXPECT_EQ(p.MaxSlope(1.5, 1.5), 0.9);
  EXPECT_EQ(p.MaxSlope(-5.0, -1.0), 0.9);  // beyond the grid: its end stamp
  EXPECT_EQ(p.MaxOffset(25.0, 30.0), 0.7);

  // The funnel's intervals use them: nodes every 10 s of a 50-s horizon, stamps every 4 s (cells
  // [4k − 2, 4k + 2]).
  Scenario s = DefaultScenario();
  s.horizon.nodes = 6;
  const guidance::NominalTrajectory nominal = guidance::SimulateNominal(s);
  ErrorProfile q;
  q.r = kR;
  for (int k = 0; k <= 13; ++k) {
    q.t.push_back(4.0 * k);
    q.s.push_back(k == 2 ? 0.3 : 0.1);  // t = 8 s: cell [6, 10], up to node 1
    q.l.push_back(k == 5 ? 0.2 : 0.02);  // t = 20 s: on node 2
    q.gamma.push_back(0.0);
  }
  const funnel::FunnelProblem fp(s, nominal, q);
  EXPECT_EQ(fp.intervals()[0].s, 0.3);  // [0, 10] contains t = 8
  EXPECT_EQ(fp.intervals()[1].s, 0.3);  // [10, 20]: 8 s's cell reaches node 1
  EXPECT_EQ(fp.intervals()[2].s, 0.1);
  EXPECT_EQ(fp.intervals()[1].l, 0.2);  // the stamp on node 2 belongs to both intervals
  EXPECT_EQ(fp.intervals()[2].l, 0.2);
  EXPECT_EQ(fp.intervals()[0].l, 0.02);  // [0, 10]: 12 s's cell [10, 14] meets it; 20 s's does not
  EXPECT_EQ(fp.intervals()[3].l, 0.02);
  // The basis rotation δ_j covers the basis of every stamp whose bound the interval takes, those
  // outside [t_j, t_j+1] too (12 s for [0, 10]; on a sparse grid 0 s for [10, 20], taken during
  // the slew, far from the interval's own nominal).
  ErrorProfile sparse = q;
  sparse.t = {0.0, 30.0, 50.0};
  sparse.s = {0.1, 0.1, 0.1};
  sparse.l = {0.02, 0.02, 0.02};
  sparse.gamma = {0.0, 0.0, 0.0};
  for (const ErrorProfile* prof : {&q, &sparse}) {
    const funnel::FunnelProblem pp(s, nominal, *prof);
    for (int j = 0; j + 1 < pp.num_nodes(); ++j) {
      const funnel::FunnelInterval& iv = pp.intervals()[j];
      for (size_t i = 0; i < prof->t.size(); ++i) {
        if (!StampCellMeets(prof->t, i, pp.nodes()[j].t, pp.nodes()[j + 1].t)) continue;
        const Mat6 dT = ErrorChannelBasis(pp.nominal().State(std::min(prof->t[i], pp.nominal().tf())).head<3>()) - iv.basis;
        EXPECT_LE(Eigen::JacobiSVD<Mat6>(dT).singularValues()(0), iv.basis_rotation)
            << "interval " << j << ", stamp " << prof->t[i];
      }
    }
  }
}

// The default grid (stamps every 1 s, nodes every 2 s) with a 20-ms latency: each interval's bound
// covers the frames exposed from t_j − (h + τ̄) = t_j − 0.22 s on (docs/theory.md § The real world in
// the proof), which lies in the cell of the stamp on node j, so the stamp before the node does not
// enter (under the neighbour rule before the cells, it did).
TEST(ErrorProfileMaxima, TheLatencysReachBackStaysInTheCellOfTheStampOnTheNode) {
  Scenario s = DefaultScenario();
  s.uncertainty.latency_s = 0.02;
  ASSERT_TRUE(s.uncertainty.LateOrLostFrames());
  const guidance::NominalTrajectory nominal = guidance::SimulateNominal(s);
  ErrorProfile q;
  q.r = kR;
  for (int k = 0; k <= 50; ++k) {
    q.t.push_back(1.0 * k);
    q.s.push_back(k == 9 ? 0.5 : 0.1);
    q.l.push_back(k == 9 ? 0.3 : 0.02);
    q.gamma.push_back(0.0);
  }
  const funnel::FunnelProblem fp(s, nominal, q);
  ASSERT_EQ(fp.nodes()[5].t, 10.0);
  EXPECT_NEAR(fp.frame_reach_back(), 0.22, 1e-15);
  EXPECT_EQ(fp.intervals()[4].s, 0.5);  // [8, 10] ∋ 9 s
  EXPECT_EQ(fp.intervals()[4].l, 0.3);
  EXPECT_EQ(fp.intervals()[5].s, 0.1);  // [9.78, 12]: in the cells of 10, 11, 12 s only
  EXPECT_EQ(fp.intervals()[5].l, 0.02);
  for (int c = 0; c < kNumErrorChannels; ++c) EXPECT_EQ(fp.intervals()[5].s_c_own[c], 0.1) << c;
  // The stamp at 9 s enters only a window that reaches its cell, [8.5, 9.5] (the neighbour rule
  // before the cells took it for any window starting after 9 s, the 0.22-s reach-back's too).
  EXPECT_EQ(q.MaxSlope(9.4, 12.0), 0.5);
  EXPECT_EQ(q.MaxSlope(9.5, 12.0), 0.5);  // the boundary of 9 s's cell
  EXPECT_EQ(q.MaxSlope(9.51, 12.0), 0.1);
}

}  // namespace
}  // namespace rcvs::errormodel
