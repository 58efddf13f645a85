// Two-body truth model: gravity (with J2) against the potential's gradient, Hill-frame
// conversions, and agreement with HCW to first order in the separation.
#include "dynamics/two_body.h"

#include <gtest/gtest.h>

#include "core/scenario.h"
#include "dynamics/integrator.h"
#include "dynamics/truth.h"

namespace rcvs::dynamics {
namespace {

TEST(Gravity, J2AccelerationIsTheGradientOfThePotential) {
  // U = μ/r [1 − J2 (R/r)² (3 sin²φ − 1)/2],  a = ∇U.
  GravityModel g;
  g.use_j2 = true;
  auto U = [&](const Vec3& r) {
    const double rn = r.norm(), sphi = r.z() / rn;
    return g.mu / rn * (1.0 - g.j2 * std::pow(g.radius / rn, 2) * (3 * sphi * sphi - 1) / 2);
  };
  const Vec3 r(4.1e6, -3.3e6, 4.2e6);
  Vec3 grad;
  for (int i = 0; i < 3; ++i) {
    Vec3 rp = r, rm = r;
    rp[i] += 1.0;
    rm[i] -= 1.0;
    grad[i] = (U(rp) - U(rm)) / 2.0;
  }
  EXPECT_LT((g.Acceleration(r) - grad).norm() / grad.norm(), 1e-9);
}

TEST(TwoBody, CircularOrbitReturnsAfterOnePeriod) {
  const Scenario s = DefaultScenario();
  const double a = s.orbit.SemiMajorAxis();
  const InertialState x0 = CircularOrbitState(s.orbit.mu_m3_s2, a, 0.9, 0.3, 0.2);
  EXPECT_NEAR(x0.r_N.norm(), a, 1e-6);
  EXPECT_NEAR(x0.r_N.dot(x0.v_N), 0.0, 1e-3);
  GravityModel g;
  Vec6 rv;
  rv << x0.r_N, x0.v_N;
  DopriOptions opt;
  opt.rtol = 1e-13;
  opt.atol = 1e-9;
  const Vec6 rv1 = IntegrateDopri([&](double, const Vec6& y) { return TwoBodyRhs(y, g); }, 0.0, rv,
                                  2 * kPi / s.orbit.MeanMotion(), opt);
  EXPECT_LT((rv1.head<3>() - x0.r_N).norm(), 1e-3);  // 1 mm after 5700 s
}

TEST(TwoBody, HillConversionsAreInverse) {
  const InertialState tgt = CircularOrbitState(3.986004418e14, 6.878e6, 0.5, 1.0, 2.0);
  Vec6 rel;
  rel << 12.0, -25.0, 7.0, 0.01, -0.02, 0.005;
  const Vec3 a_pert(1e-5, -2e-5, 3e-5);
  const Vec6 back = InertialToHill(tgt, HillToInertial(tgt, rel, a_pert), a_pert);
  EXPECT_LT((back - rel).norm(), 1e-8);
  // Hill frame: x radial, z along the orbit normal.
  const Mat3 dcm_HN = HillDcm(tgt);
  EXPECT_LT((dcm_HN.row(0).transpose() - tgt.r_N.normalized()).norm(), 1e-15);
  EXPECT_LT((dcm_HN.row(2).transpose() - tgt.r_N.cross(tgt.v_N).normalized()).norm(), 1e-15);
  EXPECT_NEAR(dcm_HN.determinant(), 1.0, 1e-14);
}

TEST(TwoBody, CircularHillDcmMatchesTheOrbitGeometry) {
  Scenario s = DefaultScenario();
  s.orbit.raan_deg = 40;
  s.orbit.arg_latitude_deg = 70;
  for (double t : {0.0, 500.0}) {
    const InertialState x = CircularOrbitState(s.orbit.mu_m3_s2, s.orbit.SemiMajorAxis(), s.orbit.inclination_deg * kDegToRad,
                                               s.orbit.raan_deg * kDegToRad,
                                               s.orbit.arg_latitude_deg * kDegToRad + s.orbit.MeanMotion() * t);
    EXPECT_LT((CircularHillDcm(s.orbit, t) - HillDcm(x)).norm(), 1e-13);
  }
}

// The truth model agrees with HCW to first order: the discrepancy over a quarter orbit scales
// with the square of the separation (second-order terms), so it is negligible at ~20 m.
TEST(TwoBodyTruth, AgreesWithHcwToFirstOrderAndTheErrorGrowsQuadratically) {
  std::vector<double> errs;
  const std::vector<double> scales = {1.0, 10.0, 100.0};
  for (double k : scales) {
    Scenario s = DefaultScenario();
    s.relative_orbit.rho_x_m *= k;
    s.relative_orbit.rho_z_m *= k;
    const TwoBodyTruth truth(s);
    const HcwPassiveOrbit hcw = MakeHcwOrbit(s);
    std::vector<double> times;
    const double quarter = 0.5 * kPi / s.orbit.MeanMotion();
    for (int i = 1; i <= 10; ++i) times.push_back(quarter * i / 10.0);
    const auto rel = truth.RelativeStates(times);
    double worst = 0.0;
    for (size_t i = 0; i < times.size(); ++i) worst = std::max(worst, (rel[i].head<3>() - hcw.Position(times[i])).norm());
    errs.push_back(worst);
    const double size = 30.0 * k;
    EXPECT_LT(worst / size, 1e-4 * k) << "scale " << k;  // first-order agreement
  }
  // Quadratic growth: a 10× larger orbit has ~100× the discrepancy (between 50× and 200×).
  EXPECT_GT(errs[1] / errs[0], 50.0);
  EXPECT_LT(errs[1] / errs[0], 200.0);
  EXPECT_GT(errs[2] / errs[1], 50.0);
  EXPECT_LT(errs[2] / errs[1], 200.0);
}

TEST(TwoBodyTruth, J2PerturbsTheRelativeMotionOnlySlightly) {
  Scenario s = DefaultScenario();
  s.orbit.truth_model = TruthModel::kTwoBody;
  const std::vector<double> times = {50.0, 500.0};
  const auto plain = TwoBodyTruth(s).RelativeStates(times);
  s.orbit.j2 = true;
  const auto j2 = TwoBodyTruth(s).RelativeStates(times);
  const double d = (plain[1].head<3>() - j2[1].head<3>()).norm();
  EXPECT_GT(d, 1e-6);   // it does something
  EXPECT_LT(d, 1.0);    // but little over 500 s at ~30 m separation
}

}  // namespace
}  // namespace rcvs::dynamics
