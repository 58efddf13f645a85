#include "camera/camera.h"

#include <Eigen/LU>

#include <cmath>
#include <limits>
#include <string>

namespace rcvs::camera {

Eigen::Vector2d LensDistortion::Distort(const Eigen::Vector2d& xy) const {
  const double x = xy.x(), y = xy.y(), r2 = x * x + y * y;
  const double radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
  return Eigen::Vector2d(x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
                         y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y);
}

Eigen::Matrix2d LensDistortion::Jacobian(const Eigen::Vector2d& xy) const {
  const double x = xy.x(), y = xy.y(), r2 = x * x + y * y;
  const double radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
  const double dradial_dr2 = k1 + r2 * (2.0 * k2 + r2 * 3.0 * k3);  // ∂radial/∂x = 2x · this
  Eigen::Matrix2d J;
  J(0, 0) = radial + 2.0 * x * x * dradial_dr2 + 2.0 * p1 * y + 6.0 * p2 * x;
  J(0, 1) = 2.0 * x * y * dradial_dr2 + 2.0 * p1 * x + 2.0 * p2 * y;
  J(1, 0) = 2.0 * x * y * dradial_dr2 + 2.0 * p1 * x + 2.0 * p2 * y;
  J(1, 1) = radial + 2.0 * y * y * dradial_dr2 + 6.0 * p1 * y + 2.0 * p2 * x;
  return J;
}

Eigen::Vector2d LensDistortion::UndistortNewton(const Eigen::Vector2d& xy_d) const {
  const double tol = 1e-15 * std::max(1.0, xy_d.norm());
  Eigen::Vector2d xy = xy_d;
  for (int it = 0; it < 100; ++it) {
    const Eigen::Vector2d residual = Distort(xy) - xy_d;
    if (residual.norm() <= tol) return xy;
    xy -= Jacobian(xy).inverse() * residual;
    if (!xy.allFinite() || xy.norm() > 1e3) break;
  }
  // Newton may stall a few ulps above tol: accept that, nothing worse.
  if (xy.allFinite() && (Distort(xy) - xy_d).norm() <= 100.0 * tol) return xy;
  return Eigen::Vector2d::Constant(std::numeric_limits<double>::quiet_NaN());
}

std::optional<Eigen::Vector2d> LensDistortion::Undistort(const Eigen::Vector2d& xy_d) const {
  const Eigen::Vector2d xy = UndistortNewton(xy_d);
  if (!xy.allFinite() || !(xy.norm() < MonotonicRadius())) return std::nullopt;
  return xy;
}

double LensDistortion::MonotonicRadius() const {
  // d/dr [r (1 + k1 r² + k2 r⁴ + k3 r⁶)] = 1 + 3 k1 r² + 5 k2 r⁴ + 7 k3 r⁶: first zero, scanned
  // then bisected.
  auto slope = [&](double r) {
    const double r2 = r * r;
    return 1.0 + r2 * (3.0 * k1 + r2 * (5.0 * k2 + r2 * 7.0 * k3));
  };
  if (k1 == 0.0 && k2 == 0.0 && k3 == 0.0) return std::numeric_limits<double>::infinity();
  constexpr double kMax = 100.0;
  for (double lo = 0.0, r = 1e-3; r <= kMax; lo = r, r *= 1.01) {  // relative steps of 1 %
    if (slope(r) > 0.0) continue;
    double hi = r;
    for (int i = 0; i < 60; ++i) (slope(0.5 * (lo + hi)) > 0.0 ? lo : hi) = 0.5 * (lo + hi);
    return lo;
  }
  return std::numeric_limits<double>::infinity();
}

PinholeCamera PinholeCamera::FromConfig(const CameraConfig& c) {
  PinholeCamera cam{c.fov_deg, c.width_px, c.height_px, c.fx_px, c.fy_px, c.cx_px, c.cy_px, {}};
  cam.distortion = {c.k1, c.k2, c.k3, c.p1, c.p2};
  return cam;
}

CameraConfig PinholeCamera::Config() const {
  return {fov_deg, width_px, height_px, fx_px, fy_px, cx_px, cy_px,
          distortion.k1, distortion.k2, distortion.k3, distortion.p1, distortion.p2};
}

double PinholeCamera::FocalPx() const { return Config().Fx(); }
double PinholeCamera::Fy() const { return Config().Fy(); }
double PinholeCamera::Cx() const { return Config().Cx(); }
double PinholeCamera::Cy() const { return Config().Cy(); }

std::optional<Eigen::Vector2d> PinholeCamera::Project(const Vec3& p_C) const {
  if (p_C.x() <= 0.0) return std::nullopt;
  Eigen::Vector2d xy(-p_C.y() / p_C.x(), -p_C.z() / p_C.x());
  if (!distortion.IsZero()) {
    if (!(xy.norm() < distortion.MonotonicRadius())) return std::nullopt;
    xy = distortion.Distort(xy);
  }
  return Eigen::Vector2d(Cx() + Fx() * xy.x(), Cy() + Fy() * xy.y());
}

Vec3 PinholeCamera::RayDirection(double u, double v) const { return PixelRays(*this).Direction(u, v); }

PixelRays::PixelRays(const PinholeCamera& camera)
    : fx_(camera.Fx()),
      fy_(camera.Fy()),
      cx_(camera.Cx()),
      cy_(camera.Cy()),
      fx_over_fy_(fx_ / fy_),
      distortion_(camera.distortion),
      distorted_(!camera.distortion.IsZero()) {}

Vec3 PixelRays::Direction(double u, double v) const {
  if (!distorted_) {
    // fx / fy is exactly 1 for square pixels: the square pinhole's ray, bit for bit.
    return Vec3(fx_, -(u - cx_), -(v - cy_) * fx_over_fy_).normalized();
  }
  const Eigen::Vector2d xy = distortion_.UndistortNewton(Eigen::Vector2d((u - cx_) / fx_, (v - cy_) / fy_));
  return Vec3(1.0, -xy.x(), -xy.y()).normalized();
}

std::optional<std::string> PinholeCamera::Validate() const { return ValidateCamera(Config()); }

}  // namespace rcvs::camera
