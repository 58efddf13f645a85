#include "render/camera.h"

#include <gtest/gtest.h>

namespace rcvs::render {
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
  EXPECT_EQ(cam.Validate().value_or(""), "PinholeCamera::fov_deg = 0.000000. Violated: 0 < fov_deg < 179");
}

}  // namespace
}  // namespace rcvs::render
