// The state limits for every t (docs/theory.md § State limits for every t): the angle bound of
// every piece is never below the true angle between the boresight and the target at random times
// and boundary points of E_Q(t), its nominal part never below a 1-ms scan of the nominal's own
// angle, and each is tight to a stated factor.  (The cone about the boresight those bounds are
// compared with is tested with the camera model, tests/camera/fov_test.cc.)
#include <algorithm>
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "camera/fov.h"
#include "core/scenario.h"
#include "dynamics/mrp.h"
#include "errormodel/error_profile.h"
#include "funnel/qmax.h"
#include "guidance/pointing.h"
#include "verify/verify.h"

namespace rcvs::verify {
namespace {

// A problem on the default scenario with six nodes and hand-made funnels: Q_σσ a random
// rotation of diag(a², (a/2)², (a/3)²) (physical MRP units a), the rate block small.
struct Piecewise {
  Scenario s;
  guidance::NominalTrajectory nominal;
  std::unique_ptr<funnel::FunnelProblem> p;
};

const Piecewise& Problem() {
  static const Piecewise* c = [] {
    auto* out = new Piecewise;
    out->s = DefaultScenario();
    out->s.horizon.nodes = 6;
    out->nominal = guidance::SimulateNominal(out->s);
    out->p = std::make_unique<funnel::FunnelProblem>(out->s, out->nominal, errormodel::SyntheticErrorProfile(out->s, out->nominal),
                                             funnel::NonlinearityChannel::kDirect);
    return out;
  }();
  return *c;
}

std::vector<Mat6> Funnel(const Piecewise& c, double a, std::mt19937_64& rng) {
  std::normal_distribution<double> n01(0, 1);
  const double ss = c.s.scaling.sigma_scale;
  std::vector<Mat6> Q;
  for (int k = 0; k < c.p->num_nodes(); ++k) {
    Mat3 G;
    for (int i = 0; i < 9; ++i) G.data()[i] = n01(rng);
    const Mat3 R = Eigen::HouseholderQR<Mat3>(G).householderQ();
    const double ak = a * (1.0 + 0.3 * k / c.p->num_nodes());
    Mat6 q = Mat6::Identity() * 1e-4;
    q.topLeftCorner<3, 3>() = R * Vec3(ak * ak, ak * ak / 4, ak * ak / 9).asDiagonal() * R.transpose() / (ss * ss);
    Q.push_back(q);
  }
  return Q;
}

const FovSegmentBound& PieceAt(const std::vector<FovSegmentBound>& pieces, double t) {
  for (const auto& b : pieces)
    if (t >= b.t_a && t <= b.t_b) return b;
  ADD_FAILURE() << "no piece holds t = " << t;
  return pieces.front();
}

TEST(FovBound, NeverBelowTheTrueAngleAtRandomTimesAndBoundaryPointsAndTightToAStatedFactor) {
  const Piecewise& c = Problem();
  const guidance::PointingGuidance guidance(c.s);
  const double ss = c.s.scaling.sigma_scale, tf = c.p->nodes().back().t;
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> ut(0.0, tf);
  std::normal_distribution<double> n01(0, 1);
  // About 2.3°, 7° and 18° of attitude deviation, and how close a sample along the widest axis
  // must come to the bound somewhere (the ρ³ and (2 + 6S)d₀ρ terms grow with the funnel).
  for (const auto& [a, tight] : std::vector<std::pair<double, double>>{{0.01, 0.93}, {0.03, 0.9}, {0.08, 0.8}}) {
    const std::vector<Mat6> Q = Funnel(c, a, rng);
    const std::vector<FovSegmentBound> pieces = FieldOfViewBounds(*c.p, Q);
    ASSERT_GE(pieces.size(), 400u);  // 0.1-s rows over 50 s
    double worst_ratio = 0.0;  // max over samples of angle / bound
    for (int i = 0; i < 4000; ++i) {
      const double t = ut(rng);
      int j = 0;
      while (j + 2 < c.p->num_nodes() && t > c.p->nodes()[j + 1].t) ++j;
      const double sg = (t - c.p->nodes()[j].t) / (c.p->nodes()[j + 1].t - c.p->nodes()[j].t);
      const Mat3 Qs = ((1 - sg) * Q[j] + sg * Q[j + 1]).topLeftCorner<3, 3>();
      const Mat3 L = Eigen::LLT<Mat3>(Qs).matrixL();
      Vec3 v(n01(rng), n01(rng), n01(rng));
      // Half the samples on the boundary's widest axis, where the angle peaks.
      if (i % 2) v = Eigen::SelfAdjointEigenSolver<Mat3>(Qs).eigenvectors().col(2) * (v.x() > 0 ? 1 : -1);
      const Vec3 sigma = c.p->nominal().State(t).head<3>() + ss * (L * (L.inverse() * v).normalized());
      const double angle = guidance.PointingErrorDeg(sigma, t);
      const FovSegmentBound& b = PieceAt(pieces, t);
      ASSERT_LE(angle, b.bound_deg()) << "a " << a << " t " << t;
      worst_ratio = std::max(worst_ratio, angle / b.bound_deg());
    }
    EXPECT_GT(worst_ratio, tight) << "a " << a;  // measured 0.970, 0.950, 0.864
  }
}

TEST(FovBound, TheNominalPartIsNeverBelowAOneMillisecondScanOfTheNominalsAngle) {
  const Piecewise& c = Problem();
  const guidance::PointingGuidance guidance(c.s);
  std::mt19937_64 rng(3);
  const std::vector<FovSegmentBound> pieces = FieldOfViewBounds(*c.p, Funnel(c, 0.01, rng));
  double max_excess = 0.0;
  for (const FovSegmentBound& b : pieces) {
    double scan = 0.0;
    for (double t = b.t_a; t <= b.t_b + 1e-12; t += 1e-3)
      scan = std::max(scan, guidance.PointingErrorDeg(c.p->nominal().State(t).head<3>(), t));
    EXPECT_LE(scan, b.nominal_deg) << "piece at " << b.t_a;
    max_excess = std::max(max_excess, b.nominal_deg - scan);
  }
  // What the piece-wise bound gives away over one 0.1-s row (4d + n h + asin(v h / r) against
  // the turn itself): measured 0.021°.
  EXPECT_LT(max_excess, 0.03);
}

// The formulas of docs/theory.md § State limits for every t written out again from the
// interpolator's public values (rows, State and StateRate at the rows) and the HCW orbit, for
// every piece: the rate limit's margin and both parts of the angle bound.  Pins every term,
// including those too small on the default nominal for a sampled test to see (the B-matrix
// drift (2 + 6S)d₀ρ, the control points' hull of ω̄).
TEST(StateLimitsOracle, TheRateAndFieldOfViewBoundsAreTheFormulasOfTheTheory) {
  const Piecewise& c = Problem();
  const Scenario& s = c.s;
  std::mt19937_64 rng(5);
  const std::vector<Mat6> Q = Funnel(c, 0.02, rng);
  const guidance::PointingGuidance guidance(s);
  const dynamics::HcwPassiveOrbit& hcw = guidance.orbit();
  const double ss = s.scaling.sigma_scale, ws = s.scaling.omega_scale_rad_s, w_max = s.constraints.omega_max_rad_s;
  const double n = s.orbit.MeanMotion();
  const double v_max = hcw.n * std::sqrt(4 * hcw.rho_x * hcw.rho_x + hcw.rho_z * hcw.rho_z);
  const auto& rows = c.p->nominal().row_times();
  const std::vector<FovSegmentBound> pieces = FieldOfViewBounds(*c.p, Q);
  auto lmax = [](const Mat3& M) { return Eigen::SelfAdjointEigenSolver<Mat3>(M).eigenvalues().maxCoeff(); };
  double rate_worst = INFINITY;
  size_t i = 0;
  for (int j = 0; j + 1 < c.p->num_nodes(); ++j) {
    const double tj = c.p->nodes()[j].t, tj1 = c.p->nodes()[j + 1].t;
    auto hold = [&](double t) { const double g = (t - tj) / (tj1 - tj); return Mat6((1 - g) * Q[j] + g * Q[j + 1]); };
    for (size_t k = 0; k + 1 < rows.size(); ++k) {
      if (rows[k + 1] <= tj || rows[k] >= tj1) continue;
      ASSERT_LT(i, pieces.size());
      const FovSegmentBound& b = pieces[i++];
      const double ta = std::max(rows[k], tj), tb = std::min(rows[k + 1], tj1), h = rows[k + 1] - rows[k];
      EXPECT_EQ(b.t_a, ta);
      EXPECT_EQ(b.t_b, tb);
      const Vec6 x0 = c.p->nominal().State(rows[k]), x1 = c.p->nominal().State(rows[k + 1]);
      const Vec6 P[4] = {x0, x0 + h / 3 * c.p->nominal().StateRate(rows[k]),
                         x1 - h / 3 * c.p->nominal().StateRate(rows[k + 1]), x1};
      const Mat6 Qa = hold(ta), Qb = hold(tb);
      for (int a = 0; a < 3; ++a) {
        double w = 0.0;
        for (const Vec6& p : P) w = std::max(w, std::abs(p[3 + a]));
        rate_worst = std::min(rate_worst, 1.0 - (w + ws * std::sqrt(std::max(Qa(3 + a, 3 + a), Qb(3 + a, 3 + a)))) / w_max);
      }
      double d0 = 0, d3 = 0, S = 0, perp = 0;
      for (const Vec6& p : P) {
        d0 = std::max(d0, (p - P[0]).head<3>().norm());
        d3 = std::max(d3, (p - P[3]).head<3>().norm());
        S = std::max(S, p.head<3>().norm());
        perp = std::max(perp, p.segment<2>(1).norm());
      }
      double nominal = INFINITY;
      for (int e = 0; e < 2; ++e) {
        const double te = rows[k + e], r = hcw.Position(te).norm();
        nominal = std::min(nominal, guidance.PointingErrorDeg(P[3 * e].head<3>(), te) * kDegToRad +
                                        4 * (e ? d3 : d0) + n * h + std::asin(v_max * h / r));
      }
      EXPECT_NEAR(b.nominal_deg, nominal * kRadToDeg, 1e-12 * std::max(1.0, b.nominal_deg)) << ta;
      const Mat3 Sa = ss * ss * Qa.topLeftCorner<3, 3>(), Sb = ss * ss * Qb.topLeftCorner<3, 3>();
      const double rho = std::sqrt(std::max(lmax(Sa), lmax(Sb)));
      Mat3 W = dynamics::MrpBMatrix(P[0].head<3>()).transpose();
      W.row(0).setZero();  // P⊥: the boresight's own component does not move it
      const double c1 = std::sqrt(std::max(lmax(W * Sa * W.transpose()), lmax(W * Sb * W.transpose()))) +
                        (2 + 6 * S) * d0 * rho;
      const double m = std::max(0.0, P[0].head<3>().norm() - d0 - rho);
      const double dev = 4 / std::pow(1 + m * m, 2) * (c1 + std::pow(rho, 3) / 3 + rho * rho * perp);
      EXPECT_NEAR(b.deviation_deg, dev * kRadToDeg, 1e-12 * std::max(1.0, b.deviation_deg)) << ta;
    }
  }
  EXPECT_EQ(i, pieces.size());
  funnel::QProblemSolution sol;
  sol.Q = Q;
  const std::vector<ConditionCheck> checks = StateLimitChecks(*c.p, sol, 4);
  ASSERT_EQ(checks.size(), 3u);
  EXPECT_EQ(checks[0].name, kRateLimitCondition);
  EXPECT_TRUE(checks[0].required);
  EXPECT_EQ(checks[1].name, kFieldOfViewProvedCondition);
  EXPECT_FALSE(checks[1].required);  // its failure leaves the field of view to the sampled check
  EXPECT_TRUE(checks[2].required);
  EXPECT_NEAR(checks[0].worst, rate_worst, 1e-12);
}

// The certified small problem's funnel widened in attitude until the proof fails: the condition
// fails exactly when some piece's bound passes the cone, and names the piece's start.
TEST(FovBound, TheProvedConditionFailsWhereAPieceLeavesTheCone) {
  const Piecewise& c = Problem();
  std::mt19937_64 rng(11);
  const double cone = camera::FovConeHalfAngleDeg(c.s.camera, c.s.constraints.fov_margin_deg);
  for (double a : {0.02, 0.06}) {
    std::vector<Mat6> Q = Funnel(c, a, rng);
    funnel::QProblemSolution sol;
    sol.Q = Q;
    const std::vector<FovSegmentBound> pieces = FieldOfViewBounds(*c.p, Q);
    double worst = INFINITY, t_worst = 0.0;
    for (const auto& b : pieces)
      if (cone - b.bound_deg() < worst) worst = cone - b.bound_deg(), t_worst = b.t_a;
    const std::vector<ConditionCheck> checks = StateLimitChecks(*c.p, sol, 4);
    const auto it = std::find_if(checks.begin(), checks.end(),
                                 [](const ConditionCheck& k) { return k.name == kFieldOfViewProvedCondition; });
    ASSERT_NE(it, checks.end());
    EXPECT_DOUBLE_EQ(it->worst, worst);
    EXPECT_DOUBLE_EQ(it->t_worst, t_worst);
    EXPECT_EQ(a < 0.03, worst >= 0.0) << "a " << a << " worst " << worst;
  }
}

}  // namespace
}  // namespace rcvs::verify
