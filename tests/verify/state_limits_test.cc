// The state limits for every t (docs/theory.md § State limits for every t): the border-plane
// bound of every piece is never above the true n·t_C at random times and boundary points of
// E_Q(t), it is tight to a stated factor, every term is the theory's formula written out again,
// and the condition fails exactly where a piece's bound leaves a plane.  (Lemma B1 itself is
// sampled in tests/funnel/fov_border_test.cc, the planes in tests/camera/fov_test.cc.)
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

// Index of the piece that holds t (the first one; pieces come four planes at a time).
size_t PieceAt(const std::vector<FovBorderBound>& pieces, double t) {
  for (size_t i = 0; i < pieces.size(); i += 4)
    if (t >= pieces[i].t_a && t <= pieces[i].t_b) return i;
  ADD_FAILURE() << "no piece holds t = " << t;
  return 0;
}

TEST(FovBorderBound, NeverAboveTheTrueMarginAtRandomTimesAndBoundaryPointsAndTightToAStatedFactor) {
  const Piecewise& c = Problem();
  const guidance::PointingGuidance guidance(c.s);
  const camera::FovBorder border = camera::FovBorderPlanes(c.s.camera, c.s.constraints.fov_margin_deg);
  const double ss = c.s.scaling.sigma_scale, tf = c.p->nodes().back().t;
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> ut(0.0, tf);
  std::normal_distribution<double> n01(0, 1);
  // About 2.3°, 7° and 18° of attitude deviation, and how close the true drop of n·t_C below the
  // nominal's must come to the bound's funnel part somewhere.
  for (const auto& [a, tight] : std::vector<std::pair<double, double>>{{0.01, 0.95}, {0.03, 0.9}, {0.08, 0.77}}) {
    const std::vector<Mat6> Q = Funnel(c, a, rng);
    const std::vector<FovBorderBound> pieces = FieldOfViewBorderBounds(*c.p, Q);
    ASSERT_GE(pieces.size(), 4 * 400u);  // 0.1-s rows over 50 s, four planes
    double worst_ratio = 0.0;  // max over samples of the true drop / the funnel part
    for (int i = 0; i < 4000; ++i) {
      const double t = ut(rng);
      int j = 0;
      while (j + 2 < c.p->num_nodes() && t > c.p->nodes()[j + 1].t) ++j;
      const double sg = (t - c.p->nodes()[j].t) / (c.p->nodes()[j + 1].t - c.p->nodes()[j].t);
      const Mat3 Qs = ((1 - sg) * Q[j] + sg * Q[j + 1]).topLeftCorner<3, 3>();
      const Mat3 L = Eigen::LLT<Mat3>(Qs).matrixL();
      const size_t first = PieceAt(pieces, t);
      const Vec3 sigma_nom = c.p->nominal().State(t).head<3>();
      const Vec3 l_N = guidance.LineOfSightN(t);
      const Vec3 t_nom = dynamics::MrpToDcm(sigma_nom) * l_N;
      for (int plane = 0; plane < 4; ++plane) {
        const Vec3& n = border.normal[plane];
        // Half the samples at the boundary point that lowers n·t_C most to first order.
        Vec3 v(n01(rng), n01(rng), n01(rng));
        if (i % 2) v = -(L.transpose() * dynamics::MrpBMatrix(sigma_nom) * t_nom.cross(n));
        const Vec3 sigma = sigma_nom + ss * (L * v.normalized());
        const double inside = n.dot(dynamics::MrpToDcm(sigma) * l_N);
        const FovBorderBound& b = pieces[first + plane];
        ASSERT_GE(inside, b.margin()) << "a " << a << " t " << t << " plane " << plane;
        worst_ratio = std::max(worst_ratio, (n.dot(t_nom) - inside) / b.deviation);
      }
    }
    EXPECT_GT(worst_ratio, tight) << "a " << a;  // measured 0.963, 0.915, 0.792
  }
}

// The formulas of docs/theory.md § State limits for every t written out again from the
// interpolator's public values (rows, State and StateRate at the rows), the HCW orbit and the
// square pinhole's half-angle, for every piece and plane: the rate limit's margin and both parts
// of the border-plane bound.  Pins every term, including those too small on the default nominal
// for a sampled test to see (the B-matrix drift (2 + 6S)d₀ρ, the turn's share of c).
TEST(StateLimitsOracle, TheRateAndFieldOfViewBoundsAreTheFormulasOfTheTheory) {
  const Piecewise& c = Problem();
  const Scenario& s = c.s;
  std::mt19937_64 rng(5);
  const std::vector<Mat6> Q = Funnel(c, 0.02, rng);
  const guidance::PointingGuidance guidance(s);
  const dynamics::HcwPassiveOrbit& hcw = guidance.orbit();
  const double ss = s.scaling.sigma_scale, ws = s.scaling.omega_scale_rad_s, w_max = s.constraints.omega_max_rad_s;
  const double n_orbit = s.orbit.MeanMotion();
  const double v_max = hcw.n * std::sqrt(4 * hcw.rho_x * hcw.rho_x + hcw.rho_z * hcw.rho_z);
  // The square pinhole's planes: |t_y/t_x|, |t_z/t_x| ≤ tan A, A = fov/2 − margin.
  const double A = (0.5 * s.camera.fov_deg - s.constraints.fov_margin_deg) * kDegToRad;
  const Vec3 normals[4] = {{std::sin(A), -std::cos(A), 0}, {std::sin(A), std::cos(A), 0},
                           {std::sin(A), 0, -std::cos(A)}, {std::sin(A), 0, std::cos(A)}};
  const auto& rows = c.p->nominal().row_times();
  const std::vector<FovBorderBound> pieces = FieldOfViewBorderBounds(*c.p, Q);
  auto lmax = [](const Mat3& M) { return Eigen::SelfAdjointEigenSolver<Mat3>(M).eigenvalues().maxCoeff(); };
  double rate_worst = INFINITY, fov_worst = INFINITY;
  size_t i = 0;
  for (int j = 0; j + 1 < c.p->num_nodes(); ++j) {
    const double tj = c.p->nodes()[j].t, tj1 = c.p->nodes()[j + 1].t;
    auto hold = [&](double t) { const double g = (t - tj) / (tj1 - tj); return Mat6((1 - g) * Q[j] + g * Q[j + 1]); };
    for (size_t k = 0; k + 1 < rows.size(); ++k) {
      if (rows[k + 1] <= tj || rows[k] >= tj1) continue;
      const double ta = std::max(rows[k], tj), tb = std::min(rows[k + 1], tj1), h = rows[k + 1] - rows[k];
      const Vec6 x0 = c.p->nominal().State(rows[k]), x1 = c.p->nominal().State(rows[k + 1]);
      const Vec6 P[4] = {x0, x0 + h / 3 * c.p->nominal().StateRate(rows[k]),
                         x1 - h / 3 * c.p->nominal().StateRate(rows[k + 1]), x1};
      const Mat6 Qa = hold(ta), Qb = hold(tb);
      for (int a = 0; a < 3; ++a) {
        double w = 0.0;
        for (const Vec6& p : P) w = std::max(w, std::abs(p[3 + a]));
        rate_worst = std::min(rate_worst, 1.0 - (w + ws * std::sqrt(std::max(Qa(3 + a, 3 + a), Qb(3 + a, 3 + a)))) / w_max - 1e-12);
      }
      double d0 = 0, S = 0;
      for (const Vec6& p : P) {
        d0 = std::max(d0, (p - P[0]).head<3>().norm());
        S = std::max(S, p.head<3>().norm());
      }
      const Vec3 P0 = P[0].head<3>();
      const double turn = 4 * d0 + n_orbit * h + std::asin(v_max * h / hcw.Position(rows[k]).norm());
      const Vec3 t_nom = dynamics::MrpToDcm(P0) * guidance.LineOfSightN(rows[k]);
      const Mat3 Sa = ss * ss * Qa.topLeftCorner<3, 3>(), Sb = ss * ss * Qb.topLeftCorner<3, 3>();
      const double rho = std::sqrt(std::max(lmax(Sa), lmax(Sb)));
      const double m = std::max(0.0, P0.norm() - d0 - rho), f = 4 / std::pow(1 + m * m, 2);
      for (int plane = 0; plane < 4; ++plane) {
        ASSERT_LT(i, pieces.size());
        const FovBorderBound& b = pieces[i++];
        EXPECT_EQ(b.t_a, ta);
        EXPECT_EQ(b.t_b, tb);
        EXPECT_EQ(b.plane, plane);
        const Vec3& n = normals[plane];
        EXPECT_NEAR(b.nominal, n.dot(t_nom) - turn, 1e-13) << ta;
        const Vec3 g = dynamics::MrpBMatrix(P0) * t_nom.cross(n);
        const double cg = std::sqrt(std::max(g.dot(Sa * g), g.dot(Sb * g)));
        const double dev = f * (cg + ((2 + 6 * S) * d0 + (1 + P0.squaredNorm()) * turn) * rho + std::pow(rho, 3) / 3 +
                                rho * rho * S) +
                           8 * rho * rho / std::pow(1 + m * m, 2) + 1e-12;
        EXPECT_NEAR(b.deviation, dev, 1e-13) << ta << " plane " << plane;
        fov_worst = std::min(fov_worst, std::asin(b.nominal - b.deviation) * kRadToDeg);
      }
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
  EXPECT_TRUE(checks[1].required);  // the field of view is proved or the certificate fails
  EXPECT_TRUE(checks[2].required);
  EXPECT_NEAR(checks[0].worst, rate_worst, 1e-14);
  EXPECT_NEAR(checks[1].worst, fov_worst, 1e-10);
}

// Hand-made funnels widened in attitude until the proof fails: the condition fails exactly when
// some piece's bound crosses a plane, and names the piece's start.
TEST(FovBorderBound, TheProvedConditionFailsWhereAPieceLeavesABorderPlane) {
  const Piecewise& c = Problem();
  std::mt19937_64 rng(11);
  for (double a : {0.02, 0.1}) {
    std::vector<Mat6> Q = Funnel(c, a, rng);
    funnel::QProblemSolution sol;
    sol.Q = Q;
    double worst = INFINITY, t_worst = 0.0;
    for (const auto& b : FieldOfViewBorderBounds(*c.p, Q))
      if (b.margin_deg() < worst) worst = b.margin_deg(), t_worst = b.t_a;
    const std::vector<ConditionCheck> checks = StateLimitChecks(*c.p, sol, 4);
    const auto it = std::find_if(checks.begin(), checks.end(),
                                 [](const ConditionCheck& k) { return k.name == kFieldOfViewProvedCondition; });
    ASSERT_NE(it, checks.end());
    EXPECT_DOUBLE_EQ(it->worst, worst);
    EXPECT_DOUBLE_EQ(it->t_worst, t_worst);
    EXPECT_EQ(a < 0.05, worst >= 0.0) << "a " << a << " worst " << worst;
  }
}

}  // namespace
}  // namespace rcvs::verify
