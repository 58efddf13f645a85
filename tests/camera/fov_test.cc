// The field of view of the camera model (camera/fov.h, docs/rendering.md § Camera model): the
// cone about the boresight lies inside the constraint and touches it for the square pinhole, an
// off-centre undistorted camera and a distorted one; the constraint is the projection of the
// image border (pixel projection of border points); the facets' limits are the border's
// half-angles; and the renderer and the synthesis see the same camera, number for number.
#include "camera/fov.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "camera/camera.h"
#include "camera/test_cameras.h"
#include "core/error.h"
#include "core/scenario.h"
#include "dynamics/mrp.h"
#include "funnel/qmax.h"
#include "render/renderer.h"

namespace rcvs::camera {
namespace {

// Directions at angle θ [deg] off the boresight +x, `n` azimuths.
std::vector<Vec3> ConeDirections(double theta_deg, int n) {
  std::vector<Vec3> out;
  const double th = theta_deg * kDegToRad;
  for (int i = 0; i < n; ++i) {
    const double az = 2.0 * M_PI * i / n;
    out.emplace_back(std::cos(th), std::sin(th) * std::cos(az), std::sin(th) * std::sin(az));
  }
  return out;
}

// Largest FovConstraint over the cone of half-angle θ.
double WorstOnCone(const Scenario& s, double theta_deg) {
  double worst = -INFINITY;
  for (const Vec3& d : ConeDirections(theta_deg, 3600))
    worst = std::max(worst, FovConstraint(s.camera, s.constraints.fov_margin_deg, d));
  return worst;
}

Scenario OffCentreCamera() {  // undistorted, principal point off centre, fy ≠ fx
  Scenario s = DefaultScenario();
  s.camera.width_px = 160;
  s.camera.height_px = 120;
  s.camera.fx_px = 200.0;
  s.camera.fy_px = 190.0;
  s.camera.cx_px = 86.0;
  s.camera.cy_px = 55.0;
  return s;
}

Scenario DistortedCamera() {  // the calibrated 160 x 120 camera with distortion of the example scenario
  return LoadScenario(std::string(RCVS_SOURCE_DIR) + "/scenarios/mesh_target.toml");
}

TEST(FovCone, TheConeIsInsideTheConstraintAndTouchesItForThreeCameras) {
  Scenario square = DefaultScenario();
  EXPECT_DOUBLE_EQ(FovConeHalfAngleDeg(square.camera, square.constraints.fov_margin_deg),
                   0.5 * square.camera.fov_deg - square.constraints.fov_margin_deg);

  const Scenario offset = OffCentreCamera();
  // The nearest border: atan(55/190) = 16.15°, minus the 4° margin.
  EXPECT_NEAR(FovConeHalfAngleDeg(offset.camera, offset.constraints.fov_margin_deg),
              std::atan(55.0 / 190.0) * kRadToDeg - 4.0, 1e-12);

  const Scenario distorted = DistortedCamera();
  ASSERT_NE(distorted.camera.k1, 0.0);

  for (const Scenario* s : std::vector<const Scenario*>{&square, &offset, &distorted}) {
    const double cone = FovConeHalfAngleDeg(s->camera, s->constraints.fov_margin_deg);
    ASSERT_GT(cone, 1.0);
    for (double f : {0.25, 0.5, 0.75, 0.999}) EXPECT_LE(WorstOnCone(*s, f * cone), 0.0) << f;
    // Tight: half a degree wider, some direction of the cone leaves the field of view (for the
    // distorted camera the interval enclosure may give away a little more: 1°).
    const double wider = s == &distorted ? 1.0 : 0.05;
    EXPECT_GT(WorstOnCone(*s, cone + wider), 0.0) << "cone " << cone;
  }
}

// The border planes (docs/theory.md § State limits for every t, "The border planes") are the
// constraint itself for undistorted cameras: a direction 1e-6 rad inside one plane (and well
// inside the others) satisfies FovConstraint, 1e-6 rad outside it does not, along each plane.
TEST(FovBorderPlanes, AreTheConstraintForUndistortedCameras) {
  for (const Scenario& s : {DefaultScenario(), OffCentreCamera()}) {
    const FovBorder border = FovBorderPlanes(s.camera, s.constraints.fov_margin_deg);
    EXPECT_TRUE(border.exact);
    const auto& A = border.half_angle_rad;
    for (int a = 0; a < 2; ++a) {
      for (int side = 0; side < 2; ++side) {
        const Vec3& n = border.normal[2 * a + side];
        EXPECT_NEAR(n.norm(), 1.0, 1e-15);
        for (const double f : {-0.9, 0.0, 0.9}) {  // the other axis angle, a fraction of its box
          for (const double eps : {-1e-6, 1e-6}) {
            const double sign = side == 0 ? 1.0 : -1.0;
            Vec3 d(1.0, 0.0, 0.0);
            d[1 + a] = sign * std::tan(A[a][side] - eps);
            d[2 - a] = std::tan(f > 0 ? f * A[1 - a][0] : -f * -A[1 - a][1]);
            EXPECT_EQ(n.dot(d.normalized()) >= 0.0, eps > 0.0);
            EXPECT_EQ(FovConstraint(s.camera, s.constraints.fov_margin_deg, d) <= 0.0, eps > 0.0)
                << FovBorder::PlaneName(2 * a + side) << " f " << f << " eps " << eps;
          }
        }
      }
    }
  }
  // The square pinhole's four planes are at fov/2 − margin.
  const Scenario sq = DefaultScenario();
  for (const auto& axis : FovBorderPlanes(sq.camera, sq.constraints.fov_margin_deg).half_angle_rad)
    for (const double A : axis) EXPECT_NEAR(A, (0.5 * sq.camera.fov_deg - sq.constraints.fov_margin_deg) * kDegToRad, 1e-15);
}

// With lens distortion the box is inside the border: directions drawn in the box satisfy the
// constraint, and it gives away little (each half-angle within 1° of the border's own axis
// half-angle minus the margin).  For the example camera and a wide one with stronger barrel
// distortion, narrower vertically.
TEST(FovBorderPlanes, AreInsideTheDistortedBorderAndClose) {
  Scenario wide = DefaultScenario();
  wide.camera = testing::WideBarrelCamera();
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u01(0, 1);
  for (const Scenario& s : {DistortedCamera(), wide}) {
    const FovBorder border = FovBorderPlanes(s.camera, s.constraints.fov_margin_deg);
    EXPECT_FALSE(border.exact);
    const auto& A = border.half_angle_rad;
    const auto lim = FovGnomonicLimits(s.camera, s.constraints.fov_margin_deg);
    for (int a = 0; a < 2; ++a)
      for (int side = 0; side < 2; ++side) {
        EXPECT_LE(A[a][side], std::atan(lim[a][side]) + 1e-12);
        EXPECT_GT(A[a][side], std::atan(lim[a][side]) - 1.0 * kDegToRad) << a << side;
      }
    double worst = -INFINITY;
    for (int i = 0; i < 20000; ++i) {
      // Axis angles in the box, a quarter of them on its corners.
      double ay = -A[0][1] + u01(rng) * (A[0][0] + A[0][1]), az = -A[1][1] + u01(rng) * (A[1][0] + A[1][1]);
      if (i % 4 == 0) ay = (i % 8 ? A[0][0] : -A[0][1]), az = (i % 16 < 8 ? A[1][0] : -A[1][1]);
      const Vec3 d(1.0, std::tan(ay), std::tan(az));
      for (const Vec3& n : border.normal) EXPECT_GE(n.dot(d), -1e-12);
      worst = std::max(worst, FovConstraint(s.camera, s.constraints.fov_margin_deg, d));
    }
    EXPECT_LE(worst, 0.0);
  }
}

// A margin that leaves no field of view on a side is named.
TEST(FovBorderPlanes, AMarginThatLeavesNoFieldOfViewIsNamed) {
  try {
    FovBorderPlanes(CameraConfig{}, 25.0);
    FAIL() << "no error";
  } catch (const RunError& e) {
    EXPECT_NE(std::string(e.what()).find("constraints.fov_margin_deg"), std::string::npos) << e.what();
  }
}

// The default camera is the square pinhole of (F1); intrinsics, a non-square image or a lens
// make it the general border (F2).
TEST(FovConstraint, TheSquarePinholeIsTheDefaultCameraOnly) {
  EXPECT_TRUE(IsSquarePinhole(CameraConfig{}));
  EXPECT_FALSE(IsSquarePinhole(OffCentreCamera().camera));
  EXPECT_FALSE(IsSquarePinhole(DistortedCamera().camera));
  CameraConfig wide;
  wide.width_px = 160;
  EXPECT_FALSE(IsSquarePinhole(wide));
  CameraConfig lens;
  lens.k1 = -0.01;
  EXPECT_FALSE(IsSquarePinhole(lens));
}

// With zero margin the constraint is the pixel projection of the direction against the image
// border: 0 on the border, < 0 just inside, > 0 just outside, for points along all four sides of
// three cameras (the border points' directions are the camera's rays through them).
TEST(FovConstraint, IsThePixelProjectionOfTheBorderPoints) {
  for (const Scenario& base : {DefaultScenario(), OffCentreCamera(), DistortedCamera()}) {
    const PinholeCamera cam = PinholeCamera::FromConfig(base.camera);
    const double W = cam.width_px, H = cam.height_px;
    const Eigen::Vector2d centre(cam.Cx(), cam.Cy());
    for (const double f : {0.2, 0.5, 0.8}) {
      for (const Eigen::Vector2d& border : {Eigen::Vector2d(0.0, f * H), Eigen::Vector2d(W, f * H),
                                            Eigen::Vector2d(f * W, 0.0), Eigen::Vector2d(f * W, H)}) {
        const Eigen::Vector2d inward = (centre - border).normalized();
        auto value_at = [&](const Eigen::Vector2d& uv) {
          return FovConstraint(base.camera, 0.0, cam.RayDirection(uv.x(), uv.y()));
        };
        // The square pinhole's value is in gnomonic units (tan), the general one in pixels / f.
        EXPECT_NEAR(value_at(border), 0.0, 1e-9) << border.transpose();
        EXPECT_LT(value_at(border + 0.5 * inward), 0.0) << border.transpose();
        EXPECT_GT(value_at(border - 0.5 * inward), 0.0) << border.transpose();
        // The pixel projection agrees: inside the image just inside, outside just outside.
        EXPECT_TRUE(cam.InImage(*cam.Project(cam.RayDirection(border.x() + 0.5 * inward.x(), border.y() + 0.5 * inward.y()))));
        EXPECT_FALSE(cam.InImage(*cam.Project(cam.RayDirection(border.x() - 0.5 * inward.x(), border.y() - 0.5 * inward.y()))));
      }
    }
  }
  EXPECT_EQ(FovConstraint(CameraConfig{}, 4.0, Vec3(-1.0, 0.0, 0.0)), 1e9);  // behind the camera
}

// The facets' limits are the border's half-angles along the image axes through the principal
// point, minus the margin: the gnomonic coordinates (t_y/t_x, t_z/t_x) of the rays through the
// border points (0, c_y), (W, c_y), (c_x, 0), (c_x, H), each pulled in by the margin.
TEST(FovGnomonicLimits, AreTheHalfAnglesOfTheRaysThroughTheBorderOnTheAxes) {
  for (const Scenario& s : {DefaultScenario(), OffCentreCamera(), DistortedCamera()}) {
    const PinholeCamera cam = PinholeCamera::FromConfig(s.camera);
    const double m = s.constraints.fov_margin_deg * kDegToRad;
    const auto lim = FovGnomonicLimits(s.camera, s.constraints.fov_margin_deg);
    auto expected = [&](double u, double v) {  // tan(angle of the ray off the boresight − m)
      const Vec3 d = cam.RayDirection(u, v);
      return std::tan(std::atan(std::hypot(d.y(), d.z()) / d.x()) - m);
    };
    EXPECT_NEAR(lim[0][0], expected(0.0, cam.Cy()), 1e-12);
    EXPECT_NEAR(lim[0][1], expected(cam.width_px, cam.Cy()), 1e-12);
    EXPECT_NEAR(lim[1][0], expected(cam.Cx(), 0.0), 1e-12);
    EXPECT_NEAR(lim[1][1], expected(cam.Cx(), cam.height_px), 1e-12);
  }
  const CameraConfig square;
  EXPECT_EQ(FovGnomonicLimits(square, 4.0)[1][1], std::tan((0.5 * 40.0 - 4.0) * kDegToRad));
  EXPECT_EQ(SquareFovLimit(square, 4.0), std::tan((0.5 * 40.0 - 4.0) * kDegToRad));
}

// The renderer draws and the synthesis constrains with the same camera: the renderer's camera
// is the model built from the scenario (the same intrinsics bit for bit), and the synthesis's
// field-of-view constraint at an attitude is the model's at the line of sight in body axes.
TEST(CameraModel, TheRendererAndTheSynthesisGetTheSameNumbers) {
  for (Scenario s : {DefaultScenario(), OffCentreCamera(), DistortedCamera()}) {
    s.target.mesh.clear();  // the procedural satellite: no mesh file to read
    render::RenderOptions options = render::RenderOptions::FromScenario(s, 1);
    options.draw_earth = false;
    const render::Renderer renderer(s, options);
    const PinholeCamera& drawn = renderer.camera();
    const PinholeCamera model = PinholeCamera::FromConfig(s.camera);
    EXPECT_EQ(drawn.Fx(), model.Fx());
    EXPECT_EQ(drawn.Fy(), model.Fy());
    EXPECT_EQ(drawn.Cx(), model.Cx());
    EXPECT_EQ(drawn.Cy(), model.Cy());
    EXPECT_EQ(drawn.Fx(), s.camera.Fx());
    EXPECT_EQ(drawn.Fy(), s.camera.Fy());
    for (const double u : {0.5, 40.25, static_cast<double>(drawn.width_px) - 0.5})
      for (const double v : {0.5, 33.75}) EXPECT_EQ(drawn.RayDirection(u, v), model.RayDirection(u, v));
    for (const Vec3& sigma_BN : {Vec3(0.0, 0.0, 0.0), Vec3(0.02, -0.05, 0.03), Vec3(-0.1, 0.04, 0.07)}) {
      const Vec3 l_N = Vec3(0.9, 0.3, -0.2).normalized();
      EXPECT_EQ(funnel::FovConstraintAlong(s, sigma_BN, l_N),
                FovConstraint(s.camera, s.constraints.fov_margin_deg, dynamics::MrpToDcm(sigma_BN) * l_N));
    }
  }
}

}  // namespace
}  // namespace rcvs::camera
