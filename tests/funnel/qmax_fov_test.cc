// The field-of-view constraint of the synthesis for a camera with intrinsics and distortion
// (funnel/qmax.cc, docs/rendering.md § Field of view in the synthesis).
#include <cmath>
#include <string>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "camera/camera.h"
#include "core/scenario.h"
#include "dynamics/mrp.h"
#include "funnel/qmax.h"
#include "guidance/pointing.h"

namespace rcvs::funnel {
namespace {

// The attitude at t = 0 that puts the target's line of sight along d_C.
Vec3 AttitudeSeeing(const Scenario& s, const Vec3& d_C) {
  const Vec3 l_N = guidance::PointingGuidance(s).LineOfSightN(0.0);
  const Mat3 dcm_BN = Eigen::Quaterniond::FromTwoVectors(l_N, d_C.normalized()).toRotationMatrix();
  return dynamics::DcmToMrp(dcm_BN);
}

// The default pinhole written as explicit intrinsics takes the general code path; it must give
// the square constraint's verdict on both sides of the margin box along both axes.
TEST(FovConstraint, IntrinsicsOfTheDefaultPinholeGiveTheSquareVerdict) {
  const Scenario square = DefaultScenario();
  Scenario explicit_camera = square;
  explicit_camera.camera.fx_px = explicit_camera.camera.fy_px = square.camera.Fx();
  explicit_camera.camera.cx_px = explicit_camera.camera.cy_px = 64.0;
  const double limit_deg = 0.5 * square.camera.fov_deg - square.constraints.fov_margin_deg;  // 16°
  for (const double angle_deg : {limit_deg - 0.05, limit_deg + 0.05}) {
    const double a = std::tan(angle_deg * kDegToRad);
    for (const Vec3& d_C : {Vec3(1, a, 0), Vec3(1, -a, 0), Vec3(1, 0, a), Vec3(1, 0.3 * a, -a)}) {
      const Vec3 sigma = AttitudeSeeing(square, d_C);
      const double g_square = FovConstraint(square, sigma, 0.0);
      const double g_explicit = FovConstraint(explicit_camera, sigma, 0.0);
      EXPECT_EQ(g_square > 0.0, g_explicit > 0.0) << angle_deg << " deg, d_C " << d_C.transpose();
      EXPECT_EQ(g_square > 0.0, angle_deg > limit_deg);
    }
  }
}

// With zero margin, a line of sight that projects (with distortion) onto the image border has a
// constraint value of zero; just inside it is negative, just outside positive.
TEST(FovConstraint, IsTheDistortedImageBorderAtZeroMargin) {
  // The calibrated 160 x 120 camera with distortion of the example scenario.
  Scenario s = DefaultScenario();
  s.camera = LoadScenario(std::string(RCVS_SOURCE_DIR) + "/scenarios/mesh_target.toml").camera;
  ASSERT_NE(s.camera.k1, 0.0);
  s.constraints.fov_margin_deg = 0.0;
  const camera::PinholeCamera cam = camera::PinholeCamera::FromConfig(s.camera);
  for (const Eigen::Vector2d& border : {Eigen::Vector2d(0.0, 58.0), Eigen::Vector2d(160.0, 30.0),
                                        Eigen::Vector2d(100.0, 0.0), Eigen::Vector2d(40.0, 120.0)}) {
    const Eigen::Vector2d inward = (Eigen::Vector2d(80.0, 60.0) - border).normalized();
    auto value_at = [&](const Eigen::Vector2d& uv) { return FovConstraint(s, AttitudeSeeing(s, cam.RayDirection(uv.x(), uv.y())), 0.0); };
    EXPECT_NEAR(value_at(border), 0.0, 1e-9) << border.transpose();
    EXPECT_LT(value_at(border + 0.5 * inward), 0.0) << border.transpose();
    EXPECT_GT(value_at(border - 0.5 * inward), 0.0) << border.transpose();
  }
}

}  // namespace
}  // namespace rcvs::funnel
