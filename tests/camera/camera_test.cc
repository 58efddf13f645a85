// The camera model (camera/camera.h, docs/rendering.md (P1)–(P3)): the projection's axes and
// image border, the fov_deg pinhole's closed form bit for bit, the intrinsics and the lens
// model's inverse, and the validation shared with the scenario.
#include "camera/camera.h"

#include <gtest/gtest.h>

#include <cmath>

namespace rcvs::camera {
namespace {

TEST(PinholeCamera, BoresightProjectsToTheImageCentre) {
  const PinholeCamera cam{40.0, 128, 96};
  const auto uv = cam.Project(Vec3(10.0, 0.0, 0.0));
  ASSERT_TRUE(uv.has_value());
  EXPECT_DOUBLE_EQ(uv->x(), 64.0);
  EXPECT_DOUBLE_EQ(uv->y(), 48.0);
}

TEST(PinholeCamera, ImageUpIsPlusZAndImageRightIsMinusY) {
  const PinholeCamera cam{40.0, 128, 128};
  EXPECT_LT(cam.Project(Vec3(10.0, 0.0, 1.0))->y(), 64.0);   // +z_C above the centre
  EXPECT_GT(cam.Project(Vec3(10.0, -1.0, 0.0))->x(), 64.0);  // −y_C right of the centre
}

TEST(PinholeCamera, HalfFieldOfViewReachesTheImageEdge) {
  const PinholeCamera cam{40.0, 128, 128};
  const double a = 20.0 * M_PI / 180.0;
  EXPECT_NEAR(cam.Project(Vec3(std::cos(a), -std::sin(a), 0.0))->x(), 128.0, 1e-9);
}

TEST(PinholeCamera, RayDirectionInvertsProjection) {
  const PinholeCamera cam{33.0, 100, 80};
  for (double u : {0.0, 12.5, 50.0, 99.9})
    for (double v : {0.0, 40.0, 79.5}) {
      const auto uv = cam.Project(cam.RayDirection(u, v));
      ASSERT_TRUE(uv.has_value());
      EXPECT_NEAR(uv->x(), u, 1e-9);
      EXPECT_NEAR(uv->y(), v, 1e-9);
    }
}

TEST(PinholeCamera, PointsBehindTheCameraDoNotProject) {
  const PinholeCamera cam;
  EXPECT_FALSE(cam.Project(Vec3(-1.0, 0.0, 0.0)).has_value());
}

TEST(PinholeCamera, RejectsZeroFieldOfView) {
  const PinholeCamera cam{0.0, 128, 128};
  EXPECT_EQ(cam.Validate().value_or(""), "camera.fov_deg: 0.0 must satisfy 0 < fov_deg < 179");
}

// The focal length of the fov_deg pinhole in closed form, (W/2) / tan(fov/2): the image border
// at the half field of view, for square and non-square images; the camera model and the
// scenario's configuration give the same number, bit for bit.
TEST(PinholeCamera, FocalLengthIsTheClosedFormOfTheFieldOfView) {
  for (const double fov_deg : {20.0, 40.0, 90.0}) {
    for (const int width_px : {64, 128, 160}) {
      const PinholeCamera cam{fov_deg, width_px, 96};
      const double f = 0.5 * width_px / std::tan(0.5 * fov_deg * M_PI / 180.0);
      EXPECT_EQ(cam.FocalPx(), f);
      EXPECT_EQ(cam.Fy(), f);
      EXPECT_EQ(FovFocalPx(fov_deg, width_px), f);
      EXPECT_EQ(cam.Config().Fx(), f);
      EXPECT_EQ(cam.Cx(), 0.5 * width_px);
      EXPECT_EQ(cam.Cy(), 48.0);
      if (fov_deg == 90.0) {
        EXPECT_NEAR(f, 0.5 * width_px, 1e-12);  // tan 45° = 1
      }
    }
  }
}

// The fov_deg camera's projection and rays are the plain pinhole's formulas bit for bit: the
// dataset labels, images and funnel of the default scenario depend on it.
TEST(PinholeCamera, DefaultCameraKeepsTheOriginalFormulasBitForBit) {
  const PinholeCamera cam = PinholeCamera::FromConfig(CameraConfig{});
  const double f = 0.5 * 128 / std::tan(0.5 * 40.0 * M_PI / 180.0);
  EXPECT_EQ(cam.FocalPx(), f);
  for (const Vec3& p : {Vec3(30.0, 0.7, -1.3), Vec3(12.0, -2.5, 0.01), Vec3(1.0, 0.3, 0.2)}) {
    const auto uv = cam.Project(p);
    ASSERT_TRUE(uv.has_value());
    EXPECT_EQ(uv->x(), 0.5 * 128 + f * (-p.y() / p.x()));
    EXPECT_EQ(uv->y(), 0.5 * 128 + f * (-p.z() / p.x()));
  }
  const PixelRays rays(cam);  // the renderer's path: intrinsics evaluated once
  for (const double u : {0.125, 63.5, 127.875})
    for (const double v : {0.375, 64.0, 100.625}) {
      const Vec3 d = cam.RayDirection(u, v);
      const Vec3 d_orig = Vec3(f, -(u - 0.5 * 128), -(v - 0.5 * 128)).normalized();
      EXPECT_EQ(d, d_orig);
      EXPECT_EQ(rays.Direction(u, v), d_orig);
    }
}

CameraConfig CalibratedCamera() {
  CameraConfig c;
  c.width_px = 160;
  c.height_px = 120;
  c.fx_px = 190.0;
  c.fy_px = 186.5;
  c.cx_px = 83.25;
  c.cy_px = 57.5;
  c.k1 = -0.12;
  c.k2 = 0.03;
  c.k3 = -0.004;
  c.p1 = 1.5e-3;
  c.p2 = -8e-4;
  return c;
}

// FromConfig and Config are inverse: every field (intrinsics and the five lens coefficients)
// goes through, so the validation of the scenario sees the camera the model projects with.
TEST(PinholeCamera, ConfigIsTheInverseOfFromConfig) {
  CameraConfig c = CalibratedCamera();
  c.fov_deg = 33.0;
  const CameraConfig back = PinholeCamera::FromConfig(c).Config();
  EXPECT_EQ(back.fov_deg, c.fov_deg);
  EXPECT_EQ(back.width_px, c.width_px);
  EXPECT_EQ(back.height_px, c.height_px);
  EXPECT_EQ(Eigen::Vector4d(back.fx_px, back.fy_px, back.cx_px, back.cy_px), Eigen::Vector4d(c.fx_px, c.fy_px, c.cx_px, c.cy_px));
  EXPECT_EQ((Eigen::Matrix<double, 5, 1>() << back.k1, back.k2, back.k3, back.p1, back.p2).finished(),
            (Eigen::Matrix<double, 5, 1>() << c.k1, c.k2, c.k3, c.p1, c.p2).finished());
}

TEST(PinholeCamera, BoresightLandsAtThePrincipalPoint) {
  const PinholeCamera cam = PinholeCamera::FromConfig(CalibratedCamera());
  const auto uv = cam.Project(Vec3(7.0, 0.0, 0.0));
  ASSERT_TRUE(uv.has_value());
  EXPECT_EQ(uv->x(), 83.25);
  EXPECT_EQ(uv->y(), 57.5);
  EXPECT_EQ(cam.RayDirection(83.25, 57.5), Vec3(1.0, 0.0, 0.0));
}

TEST(LensDistortion, UndistortInvertsDistortToANanopixel) {
  const PinholeCamera cam = PinholeCamera::FromConfig(CalibratedCamera());
  double worst_px = 0.0;
  for (double u = 0.0; u <= 160.0; u += 4.0) {
    for (double v = 0.0; v <= 120.0; v += 4.0) {
      const Eigen::Vector2d xy((u - cam.Cx()) / cam.Fx(), (v - cam.Cy()) / cam.Fy());  // as undistorted point
      const auto back = cam.distortion.Undistort(cam.distortion.Distort(xy));
      ASSERT_TRUE(back.has_value()) << u << ", " << v;
      worst_px = std::max({worst_px, cam.Fx() * std::abs(back->x() - xy.x()), cam.Fy() * std::abs(back->y() - xy.y())});
    }
  }
  EXPECT_LT(worst_px, 1e-9);
}

TEST(PinholeCamera, RayDirectionInvertsTheDistortedProjection) {
  const PinholeCamera cam = PinholeCamera::FromConfig(CalibratedCamera());
  ASSERT_FALSE(cam.Validate().has_value());
  for (double u : {0.0, 12.5, 83.25, 159.9})
    for (double v : {0.0, 40.0, 119.5}) {
      const auto uv = cam.Project(cam.RayDirection(u, v));
      ASSERT_TRUE(uv.has_value());
      EXPECT_NEAR(uv->x(), u, 1e-9);
      EXPECT_NEAR(uv->y(), v, 1e-9);
    }
}

TEST(LensDistortion, JacobianMatchesFiniteDifferences) {
  const LensDistortion d{-0.12, 0.03, -0.004, 1.5e-3, -8e-4};
  const Eigen::Vector2d xy(0.31, -0.22);
  const double h = 1e-6;
  for (int j = 0; j < 2; ++j) {
    Eigen::Vector2d e = Eigen::Vector2d::Zero();
    e[j] = h;
    const Eigen::Vector2d fd = (d.Distort(xy + e) - d.Distort(xy - e)) / (2 * h);
    EXPECT_NEAR((d.Jacobian(xy).col(j) - fd).norm(), 0.0, 1e-8);
  }
}

TEST(PinholeCamera, RejectsALensThatFoldsBackInsideTheImage) {
  CameraConfig c = CalibratedCamera();
  c.k1 = -0.9;  // ρ(r) = r − 0.9 r³ peaks at r = 0.61 (ρ = 0.41), short of the corner radius 0.55
  c.k2 = c.k3 = 0.0;
  const PinholeCamera cam = PinholeCamera::FromConfig(c);
  EXPECT_EQ(cam.Validate().value_or(""),
            "camera.k1: the lens distortion (k1, k2, k3) folds back at normalised radius 0.609, inside the image "
            "(corner radius 0.552); the lens model must be one-to-one");
  EXPECT_NEAR(cam.distortion.MonotonicRadius(), std::sqrt(1.0 / 2.7), 1e-12);
}

TEST(PinholeCamera, PointsBeyondTheMonotonicRadiusDoNotProject) {
  const PinholeCamera cam = PinholeCamera::FromConfig(CalibratedCamera());
  const double r = cam.distortion.MonotonicRadius();
  ASSERT_TRUE(std::isfinite(r));
  EXPECT_TRUE(cam.Project(Vec3(1.0, -0.99 * r, 0.0)).has_value());
  EXPECT_FALSE(cam.Project(Vec3(1.0, -1.01 * r, 0.0)).has_value());
}

}  // namespace
}  // namespace rcvs::camera
