// The nominal trajectory: acceptance on the default scenario, and nominal.csv satisfies Eq. 57
// (a finite-difference derivative of its σ, ω columns equals f(x, u) from its u columns).
#include "guidance/nominal.h"

#include <filesystem>
#include <fstream>
#include <unistd.h>

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/io.h"
#include "core/scenario.h"
#include "dynamics/attitude.h"

namespace rcvs {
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
  const RigidBody body(s.ego.inertia_kg_m2);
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

}  // namespace
}  // namespace rcvs
