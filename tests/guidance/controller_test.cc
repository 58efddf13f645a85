// The tracking law: with it the closed loop obeys J ω̇_BR = −K σ_BR − P ω_BR exactly (feed-forward
// and gyroscopic terms cancel), and the clip respects u_max.
#include "guidance/controller.h"

#include <random>

#include <gtest/gtest.h>

#include "core/scenario.h"
#include "dynamics/attitude.h"
#include "dynamics/mrp.h"

namespace rcvs::guidance {
namespace {

TEST(TrackingLaw, ClosedLoopErrorDynamicsAreLinearPd) {
  Mat3 J;
  J << 900, 10, -5, 10, 600, 20, -5, 20, 450;
  const dynamics::RigidBody body(J);
  const TrackingLaw law(J, {36.0, 180.0, 1e9});
  const Scenario s = DefaultScenario();
  const PointingGuidance g(s);
  std::mt19937 rng(31);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    const double t = 2.0 * trial;
    const ReferenceState ref = g.Reference(t);
    const Vec3 sigma_BN = dynamics::MrpToShortSet(ref.sigma_RN + 0.05 * Vec3(u(rng), u(rng), u(rng)));
    const Vec3 w = 0.01 * Vec3(u(rng), u(rng), u(rng));
    const Vec3 torque = law.Torque(sigma_BN, w, ref);
    const Vec3 wdot = body.OmegaDot(w, torque);
    const Mat3 dcm_BR = dynamics::MrpToDcm(sigma_BN) * ref.dcm_RN.transpose();
    const Vec3 w_RN_B = dcm_BR * ref.omega_RN_R;
    // Body-frame derivative of ω_BR = ω_BN − ω_RN:  ω̇_BN − ([BR]ω̇_RN_R − ω_BN × ω_RN_B).
    const Vec3 wdot_BR = wdot - (dcm_BR * ref.omegaDot_RN_R - w.cross(w_RN_B));
    const Vec3 expected = J.inverse() * (-36.0 * dynamics::DcmToMrp(dcm_BR) - 180.0 * (w - w_RN_B));
    EXPECT_LT((wdot_BR - expected).norm(), 1e-13) << trial;
  }
}

TEST(TrackingLaw, ClipsEachAxisToTheTorqueLimit) {
  const Mat3 J = Mat3::Identity() * 900;
  const TrackingLaw law(J, {1e4, 1e5, 2.0});
  ReferenceState ref;
  const Vec3 u = law.Torque(Vec3(0.3, -0.2, 0.1), Vec3(0.1, 0.0, -0.1), ref);
  EXPECT_LE(u.cwiseAbs().maxCoeff(), 2.0);
  EXPECT_GT(law.UnclippedTorque(Vec3(0.3, -0.2, 0.1), Vec3(0.1, 0.0, -0.1), ref).cwiseAbs().maxCoeff(), 2.0);
}

// The options hold no defaults of their own: every value comes from the scenario's sections.
TEST(TrackingLaw, OptionsComeFromTheScenario) {
  Scenario s = DefaultScenario();
  s.controller.K_Nm = 12.5;
  s.controller.P_Nms = 77.0;
  s.constraints.u_max_Nm = 3.25;
  const TrackingLawOptions o = TrackingLawOptions::FromScenario(s);
  EXPECT_EQ(o.K, 12.5);
  EXPECT_EQ(o.P, 77.0);
  EXPECT_EQ(o.u_max, 3.25);
}

}  // namespace
}  // namespace rcvs::guidance
