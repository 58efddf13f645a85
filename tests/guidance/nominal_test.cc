// The nominal trajectory: acceptance on the default scenario, and nominal.csv satisfies Eq. 57
// (a finite-difference derivative of its σ, ω columns equals f(x, u) from its u columns).
#include "guidance/nominal.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <unistd.h>

#include <gtest/gtest.h>

#include "camera/fov.h"

#include "core/error.h"
#include "core/io.h"
#include "core/scenario.h"
#include "dynamics/attitude.h"
#include "guidance/pointing.h"

namespace rcvs::guidance {
namespace {

NominalTrajectory WriteAndReadBack(const NominalTrajectory& traj) {
  const auto dir = std::filesystem::temp_directory_path() / ("rcvs_nominal_test_" + std::to_string(::getpid()));
  const auto path = dir / "nominal.csv";
  WriteFileAtomic(path, [&](std::ostream& os) { WriteCsv(os, NominalToCsv(traj)); });
  const auto back = NominalFromCsv(ParseCsv(ReadFile(path, "nominal.csv"), path.string()), path.string());
  std::filesystem::remove_all(dir);
  return back;
}

// Central differences of the σ, ω columns against f(x, u) of Eq. 57 evaluated on the row.
double WorstEq57Residual(const Scenario& s, const NominalTrajectory& traj) {
  const dynamics::RigidBody body(s.ego.inertia_kg_m2);
  double worst = 0.0, scale = 0.0;
  for (size_t k = 1; k + 1 < traj.samples.size(); ++k) {
    const auto& a = traj.samples[k - 1];
    const auto& b = traj.samples[k];
    const auto& c = traj.samples[k + 1];
    if (std::abs(a.sigma_BN.norm() - c.sigma_BN.norm()) > 0.5) continue;  // shadow switch
    const Vec6 fd = (c.AttitudeState() - a.AttitudeState()) / (c.t - a.t);
    const Vec6 f = body.AttitudeRhs(b.AttitudeState(), b.u_B);
    worst = std::max(worst, (fd - f).cwiseAbs().maxCoeff());
    scale = std::max(scale, f.cwiseAbs().maxCoeff());
  }
  return worst / scale;
}

TEST(Nominal, DefaultScenarioCentresTheTargetWellBeforeTheEnd) {
  const Scenario s = DefaultScenario();
  const NominalTrajectory traj = SimulateNominal(s);
  const NominalSummary sum = SummarizeNominal(s, traj);
  EXPECT_TRUE(sum.passed) << sum.message;
  EXPECT_EQ(traj.samples.size(), 501u);
  EXPECT_NEAR(traj.samples.front().pointing_error_deg, 8.0, 1e-9);
  EXPECT_LT(sum.final_pointing_error_deg, 0.05);
  EXPECT_GE(sum.time_within_0p1deg_s, 0.0);
  EXPECT_LT(sum.time_within_0p1deg_s, 0.6 * s.horizon.duration_s);
  EXPECT_LE(sum.peak_torque_Nm, s.constraints.u_max_Nm);
  EXPECT_FALSE(sum.saturated);
  EXPECT_LT(sum.peak_rate_rad_s, s.constraints.omega_max_rad_s);
}

// The nominal's field-of-view acceptance is the cone the certificate proves (lens distortion
// included), not the undistorted pinhole's half-angle: a pincushion lens that narrows the seen
// cone below the nominal's 8° rejects a nominal the pinhole's 16° would accept.
TEST(Nominal, FieldOfViewAcceptanceUsesTheDistortedCone) {
  Scenario s = DefaultScenario();
  const NominalTrajectory traj = SimulateNominal(s);
  ASSERT_TRUE(SummarizeNominal(s, traj).passed);
  double cone = camera::FovConeHalfAngleDeg(s.camera, s.constraints.fov_margin_deg);
  for (double k1 = 0.1; cone > 7.0 && k1 < 50.0; k1 *= 1.5) {
    s.camera.k1 = k1;
    cone = camera::FovConeHalfAngleDeg(s.camera, s.constraints.fov_margin_deg);
  }
  ASSERT_LT(cone, 8.0) << "no pincushion lens narrowed the cone enough";
  ASSERT_FALSE(ValidateCamera(s.camera).has_value()) << *ValidateCamera(s.camera);
  ASSERT_GT(s.camera.MinHalfFovDeg() - s.constraints.fov_margin_deg, 8.0) << "the pinhole's cone alone would accept";
  const NominalSummary sum = SummarizeNominal(s, traj);
  EXPECT_FALSE(sum.passed);
  EXPECT_NE(sum.message.find("leaves the usable field of view"), std::string::npos) << sum.message;
}

TEST(Nominal, CsvSatisfiesEquation57) {
  const Scenario s = DefaultScenario();
  const NominalTrajectory traj = WriteAndReadBack(SimulateNominal(s));
  EXPECT_LT(WorstEq57Residual(s, traj), 1e-3);
}

TEST(Nominal, CsvSatisfiesEquation57ForANonIsotropicBody) {
  Scenario s = DefaultScenario();
  s.ego.inertia_kg_m2 << 900, 20, -10, 20, 650, 15, -10, 15, 480;
  const NominalTrajectory traj = WriteAndReadBack(SimulateNominal(s));
  EXPECT_TRUE(SummarizeNominal(s, traj).passed);
  EXPECT_LT(WorstEq57Residual(s, traj), 1e-3);
}

TEST(Nominal, ADifferentTorqueColumnBreaksEquation57) {
  // The residual test can fail: perturb ū by 10 % and it does.
  const Scenario s = DefaultScenario();
  NominalTrajectory traj = SimulateNominal(s);
  for (auto& smp : traj.samples) smp.u_B *= 1.1;
  EXPECT_GT(WorstEq57Residual(s, traj), 1e-2);
}

TEST(Nominal, CsvRoundTripIsExact) {
  const NominalTrajectory traj = SimulateNominal(DefaultScenario());
  const NominalTrajectory back = WriteAndReadBack(traj);
  ASSERT_EQ(back.samples.size(), traj.samples.size());
  for (size_t k = 0; k < traj.samples.size(); ++k) {
    EXPECT_EQ(back.samples[k].t, traj.samples[k].t);
    EXPECT_EQ(back.samples[k].sigma_BN, traj.samples[k].sigma_BN);
    EXPECT_EQ(back.samples[k].omega_BN_B, traj.samples[k].omega_BN_B);
    EXPECT_EQ(back.samples[k].u_B, traj.samples[k].u_B);
  }
}

TEST(Nominal, CsvHasTheSpecColumnsFirst) {
  const CsvTable t = NominalToCsv(SimulateNominal(DefaultScenario()));
  const std::vector<std::string> spec = {"t", "r_H_x", "r_H_y", "r_H_z", "v_H_x", "v_H_y", "v_H_z",
                                         "sigma_BN_1", "sigma_BN_2", "sigma_BN_3", "omega_BN_B_1",
                                         "omega_BN_B_2", "omega_BN_B_3", "u_B_1", "u_B_2", "u_B_3"};
  ASSERT_GE(t.header.size(), spec.size());
  for (size_t i = 0; i < spec.size(); ++i) EXPECT_EQ(t.header[i], spec[i]);
}

TEST(Nominal, WithoutSlewShapingTheSaturatedLawStillSettles) {
  Scenario s = DefaultScenario();
  s.guidance.slew_time_s = 0.0;
  s.controller.K_Nm = 200.0;
  s.controller.P_Nms = 600.0;
  const NominalSummary sum = SummarizeNominal(s, SimulateNominal(s));
  EXPECT_TRUE(sum.saturated);
  EXPECT_LE(sum.peak_torque_Nm, s.constraints.u_max_Nm);
  EXPECT_GE(sum.time_within_0p1deg_s, 0.0) << sum.message;
}

TEST(Nominal, EgoThroughTheTargetIsABadScenario) {
  Scenario s = DefaultScenario();
  s.relative_orbit.rho_x_m = 0.0;
  s.relative_orbit.rho_y_m = 0.0;
  s.relative_orbit.alpha_z_deg = 0.0;  // z = 15 sin(nt) passes through 0 at t = 0
  EXPECT_THROW(SimulateNominal(s), InputError);
}

// The cubic Hermite written out here (not NominalInterpolator::State):
// h00 p0 + h10 h v0 + h01 p1 + h11 h v1.
Vec6 HermiteAt(const Vec6& p0, const Vec6& v0, const Vec6& p1, const Vec6& v1, double h, double tau) {
  const double t2 = tau * tau, t3 = t2 * tau;
  return (2 * t3 - 3 * t2 + 1) * p0 + (t3 - 2 * t2 + tau) * h * v0 + (-2 * t3 + 3 * t2) * p1 + (t3 - t2) * h * v1;
}

// The Bernstein control points bound the cubic: never below (above) a dense sample of it, and,
// when they are monotone (tangents of the chord's sign, h(v0 + v1)/3 within the chord), the
// bound is the larger end value, which the cubic attains.
TEST(CubicHermiteBernstein, BoundsEveryDenseSampleAndIsTheEndValueWhenMonotone) {
  std::mt19937_64 rng(42);
  std::normal_distribution<double> n01(0.0, 1.0);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  for (int trial = 0; trial < 200; ++trial) {
    const double h = 0.05 + u01(rng);
    Vec6 p0, v0, p1, v1;
    for (int i = 0; i < 6; ++i) {
      p0[i] = n01(rng), p1[i] = n01(rng), v0[i] = 3 * n01(rng), v1[i] = 3 * n01(rng);
    }
    const auto c = CubicHermiteBernstein(p0, v0, p1, v1, h);
    const Vec6 lo = c.rowwise().minCoeff(), hi = c.rowwise().maxCoeff();
    const Vec6 abs_bound = c.cwiseAbs().rowwise().maxCoeff();
    for (int k = 0; k <= 400; ++k) {
      const Vec6 x = HermiteAt(p0, v0, p1, v1, h, k / 400.0);
      for (int i = 0; i < 6; ++i) {
        EXPECT_LE(x[i], hi[i] + 1e-12) << trial;
        EXPECT_GE(x[i], lo[i] - 1e-12) << trial;
        EXPECT_LE(std::abs(x[i]), abs_bound[i] + 1e-12) << trial;
      }
    }
    // Monotone data on the same ends: v = chord · w with w ≥ 0, w0 + w1 ≤ 3 (control points in order).
    Vec6 m0, m1;
    for (int i = 0; i < 6; ++i) {
      const double chord = (p1[i] - p0[i]) / h, w0 = 1.5 * u01(rng), w1 = 1.5 * u01(rng);
      m0[i] = w0 * chord;
      m1[i] = w1 * chord;
    }
    const auto cm = CubicHermiteBernstein(p0, m0, p1, m1, h);
    double sampled_max = 0.0;
    for (int i = 0; i < 6; ++i) {
      const double end_max = std::max(std::abs(p0[i]), std::abs(p1[i]));
      EXPECT_NEAR(cm.row(i).cwiseAbs().maxCoeff(), end_max, 1e-12 * (1 + end_max)) << trial;
      double prev = p0[i];
      sampled_max = std::max(sampled_max, std::abs(prev));
      for (int k = 1; k <= 200; ++k) {  // the cubic is monotone too (variation diminishing)
        const double x = HermiteAt(p0, m0, p1, m1, h, k / 200.0)[i];
        EXPECT_GE((x - prev) * (p1[i] - p0[i]), -1e-12) << trial;
        prev = x;
        sampled_max = std::max(sampled_max, std::abs(x));
      }
    }
    EXPECT_NEAR(sampled_max, std::max(p0.cwiseAbs().maxCoeff(), p1.cwiseAbs().maxCoeff()), 1e-12);
  }
}

// On the default nominal: StateBounds contains x̄(t) at 2000 random t of a window, and
// MaxAbsTorque is the maximum of |ū(t)| (attained at a row or at an end).
TEST(NominalInterpolator, StateBoundsContainTheInterpolantAndMaxAbsTorqueIsItsMaximum) {
  const Scenario s = DefaultScenario();
  const NominalTrajectory traj = SimulateNominal(s);
  const NominalInterpolator interp(traj, s.ego.inertia_kg_m2);
  std::mt19937_64 rng(7);
  for (const auto& [ta, tb] : {std::pair{0.0, 4.0}, std::pair{6.05, 10.0}, std::pair{13.0, 17.0}}) {
    Vec6 lo, hi;
    interp.StateBounds(ta, tb, &lo, &hi);
    std::uniform_real_distribution<double> t_of(ta, tb);
    Vec3 sampled = Vec3::Zero();
    for (int k = 0; k < 2000; ++k) {
      const double t = t_of(rng);
      const Vec6 x = interp.State(t);
      EXPECT_TRUE((x.array() <= hi.array() + 1e-15).all() && (x.array() >= lo.array() - 1e-15).all()) << t;
      sampled = sampled.cwiseMax(interp.Torque(t).cwiseAbs());
    }
    for (const double t : interp.row_times())
      if (t >= ta && t <= tb) sampled = sampled.cwiseMax(interp.Torque(t).cwiseAbs());
    sampled = sampled.cwiseMax(interp.Torque(ta).cwiseAbs()).cwiseMax(interp.Torque(tb).cwiseAbs());
    EXPECT_LT((interp.MaxAbsTorque(ta, tb) - sampled).cwiseAbs().maxCoeff(), 1e-15);
  }
}

}  // namespace
}  // namespace rcvs::guidance

// docs/nominal.md § Torque budget.
namespace rcvs::guidance {
namespace {

TEST(TorqueBudget, TheDefaultSlewIsKeptAndItsPeakIsTheSimulatedNominals) {
  const Scenario s = DefaultScenario();
  const SlewPlan plan = PlanSlew(s);
  EXPECT_FALSE(plan.replanned());
  EXPECT_EQ(plan.slew_time_s, s.guidance.slew_time_s);
  EXPECT_EQ(PointingGuidance(s).slew_time_s(), s.guidance.slew_time_s);
  // Started on the reference the nominal is the reference: its rows' peak is the feed-forward's.
  const NominalSummary sum = SummarizeNominal(s, SimulateNominal(s));
  EXPECT_NEAR(plan.peak_Nm, sum.peak_torque_Nm, 1e-6);
  EXPECT_LE(plan.peak_Nm, plan.budget_Nm);
  EXPECT_TRUE(sum.passed) << sum.message;
}

TEST(TorqueBudget, AHeavierBodyGetsTheShortestSlewOnTheGridThatMeetsTheBudget) {
  Scenario s = DefaultScenario();
  s.ego.inertia_kg_m2 = Mat3::Identity() * 1800.0;  // the septic slew of 30 s peaks at ~1.8 N m
  const SlewPlan plan = PlanSlew(s);
  ASSERT_TRUE(plan.replanned());
  EXPECT_DOUBLE_EQ(plan.budget_Nm, s.guidance.nominal_torque_share * s.constraints.u_max_Nm);
  EXPECT_GT(plan.requested_peak_Nm, plan.budget_Nm);
  EXPECT_LE(plan.peak_Nm, plan.budget_Nm);
  EXPECT_GT(plan.slew_time_s, s.guidance.slew_time_s);
  EXPECT_LE(plan.slew_time_s, s.guidance.slew_time_max_fraction * s.horizon.duration_s);
  // Shortest: 0.1 s less breaks the budget; on the 0.1 s grid.
  EXPECT_GT(ReferencePeakTorque(s, plan.slew_time_s - 0.1), plan.budget_Nm);
  EXPECT_NEAR(plan.slew_time_s * 10.0, std::round(plan.slew_time_s * 10.0), 1e-9);
  // Every consumer flies the planned slew, and the simulated nominal meets the budget.
  EXPECT_EQ(PointingGuidance(s).slew_time_s(), plan.slew_time_s);
  const NominalSummary sum = SummarizeNominal(s, SimulateNominal(s));
  EXPECT_TRUE(sum.passed) << sum.message;
  EXPECT_LE(sum.peak_torque_Nm, plan.budget_Nm + 1e-6);
  EXPECT_NEAR(sum.peak_torque_Nm, plan.peak_Nm, 1e-6);
}

TEST(TorqueBudget, WhenNoSlewInRangeMeetsItTheLongestIsFlown) {
  Scenario s = DefaultScenario();
  s.ego.inertia_kg_m2 = Mat3::Identity() * 1800.0;
  s.guidance.slew_time_max_fraction = 0.65;  // 32.5 s: the budget needs ~37 s
  const SlewPlan plan = PlanSlew(s);
  EXPECT_DOUBLE_EQ(plan.slew_time_s, 0.65 * s.horizon.duration_s);
  EXPECT_FALSE(plan.within_budget());
  EXPECT_LT(plan.peak_Nm, plan.requested_peak_Nm);
}

TEST(TorqueBudget, ANominalAboveTheLimitWithTheSlowestSlewIsAnHonestNo) {
  Scenario s = DefaultScenario();
  s.constraints.u_max_Nm = 0.3;  // the slowest slew in range (40 s) still needs ~0.51 N m
  const SlewPlan plan = PlanSlew(s);
  EXPECT_DOUBLE_EQ(plan.slew_time_s, s.guidance.slew_time_max_fraction * s.horizon.duration_s);
  ASSERT_GT(plan.peak_Nm, s.constraints.u_max_Nm);
  const NominalSummary sum = SummarizeNominal(s, SimulateNominal(s));
  EXPECT_FALSE(sum.passed);
  // It names the limit, the need and the slew it was found with.
  EXPECT_NE(sum.message.find("the nominal slew alone needs " + FormatShort(plan.peak_Nm) +
                             " N m against constraints.u_max_Nm = 0.3"),
            std::string::npos)
      << sum.message;
  EXPECT_NE(sum.message.find("T_s = 40 s"), std::string::npos) << sum.message;
}

TEST(TorqueBudget, SettingsAreValidated) {
  EXPECT_THROW(ParseScenario("[guidance]\nnominal_torque_share = 0\n"), InputError);
  EXPECT_THROW(ParseScenario("[guidance]\nnominal_torque_share = 1.5\n"), InputError);
  EXPECT_THROW(ParseScenario("[guidance]\nslew_time_max_fraction = -0.1\n"), InputError);
  try {
    ParseScenario("[guidance]\nslew_time_max_fraction = 2\n");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("guidance.slew_time_max_fraction"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace rcvs::guidance
