// Pointing reference: exact ω_RN, ω̇_RN against finite differences of the DCM, the geometry of
// the on-target frame, the roll choice, and the shaped slew.
#include "guidance/pointing.h"

#include <gtest/gtest.h>

#include "core/scenario.h"
#include "dynamics/mrp.h"
#include "dynamics/truth.h"

namespace rcvs::guidance {
namespace {

TEST(PointingGuidance, RatesMatchFiniteDifferencesOfTheDcm) {
  Scenario s = DefaultScenario();
  const PointingGuidance g(s);
  for (double t : {0.0, 3.0, 12.5, 24.0, 40.0}) {
    const double h = 1e-3;
    const ReferenceState r = g.Reference(t), rp = g.Reference(t + h), rm = g.Reference(t - h);
    // Ċ = −[ω̃]C  →  ω from the central difference of C.
    const Mat3 Cdot = (rp.dcm_RN - rm.dcm_RN) / (2 * h);
    const Vec3 w_fd = Unskew(-Cdot * r.dcm_RN.transpose());
    EXPECT_LT((w_fd - r.omega_RN_R).norm(), 1e-8) << t;
    const Vec3 wdot_fd = (rp.omega_RN_R - rm.omega_RN_R) / (2 * h);
    EXPECT_LT((wdot_fd - r.omegaDot_RN_R).norm(), 1e-8) << t;
    EXPECT_GT(r.omega_RN_R.norm(), 1e-4);  // the Hill frame alone turns at n ≈ 1.1e-3 rad/s
  }
}

TEST(PointingGuidance, OnTargetFramePutsTheBoresightOnTheLineOfSight) {
  Scenario s = DefaultScenario();
  s.relative_orbit.alpha_x_deg = 37;
  s.relative_orbit.alpha_z_deg = -20;
  const PointingGuidance g(s);
  for (double t : {0.0, 10.0, 50.0}) {
    const ReferenceState p = g.OnTarget(t);
    EXPECT_LT(g.PointingErrorDeg(p.sigma_RN, t), 1e-10);
    EXPECT_LT((p.dcm_RN.transpose() * Vec3::UnitX() - g.LineOfSightN(t)).norm(), 1e-12);
  }
}

TEST(PointingGuidance, RollKeepsBodyYPerpendicularToTheReferenceAxis) {
  Scenario s = DefaultScenario();
  const PointingGuidance g(s);
  for (double t : {0.0, 25.0}) {
    const ReferenceState p = g.OnTarget(t);
    // k in N: the Hill z axis.  y_P ⟂ k and z_P·k > 0 (as close as possible).
    const Vec3 k_N = dynamics::CircularHillDcm(s.orbit, t).transpose() * s.guidance.roll_reference_H;
    const Vec3 y_N = p.dcm_RN.row(1).transpose(), z_N = p.dcm_RN.row(2).transpose();
    EXPECT_NEAR(y_N.dot(k_N), 0.0, 1e-12);
    EXPECT_GT(z_N.dot(k_N), 0.0);
  }
}

TEST(PointingGuidance, InitialAttitudeIsOffByTheScenarioAngleAndSlewEndsOnTarget) {
  for (double err : {2.0, 8.0, 12.0}) {
    Scenario s = DefaultScenario();
    s.initial.pointing_error_deg = err;
    const PointingGuidance g(s);
    EXPECT_NEAR(g.PointingErrorDeg(g.InitialSigmaBN(), 0.0), err, 1e-9);
    // The reference starts at the initial attitude with the initial rate...
    EXPECT_LT(dynamics::MrpAngle(dynamics::MrpSubtract(g.InitialSigmaBN(), g.Reference(0.0).sigma_RN)), 1e-12);
    // ...and equals the on-target frame from the end of the slew on (the slew flown: 12 deg
    // needs a longer one than guidance.slew_time_s for the torque budget, docs/nominal.md).
    for (double t : {g.slew_time_s(), g.slew_time_s() + 10.0}) {
      EXPECT_LT(dynamics::MrpAngle(dynamics::MrpSubtract(g.Reference(t).sigma_RN, g.OnTarget(t).sigma_RN)), 1e-12);
      EXPECT_LT((g.Reference(t).omega_RN_R - g.OnTarget(t).omega_RN_R).norm(), 1e-14);
    }
  }
}

TEST(PointingGuidance, SlewProfileIsSmoothAtBothEnds) {
  // The septic has zero rate, acceleration and jerk at τ = 0 and 1: the reference's angular
  // velocity (compared in N) and acceleration join the on-target frame's continuously.
  Scenario s = DefaultScenario();
  const PointingGuidance g(s);
  const double Ts = s.guidance.slew_time_s;
  for (double t : {0.0, 1e-3, Ts - 1e-3, Ts}) {
    const ReferenceState r = g.Reference(t), p = g.OnTarget(t);
    const Vec3 wr_N = r.dcm_RN.transpose() * r.omega_RN_R, wp_N = p.dcm_RN.transpose() * p.omega_RN_R;
    EXPECT_LT((wr_N - wp_N).norm(), 1e-12) << t;
    const Vec3 ar_N = r.dcm_RN.transpose() * r.omegaDot_RN_R, ap_N = p.dcm_RN.transpose() * p.omegaDot_RN_R;
    EXPECT_LT((ar_N - ap_N).norm(), 1e-9) << t;  // the quintic would give ~5e-7 at 1 ms
  }
}

}  // namespace
}  // namespace rcvs::guidance
