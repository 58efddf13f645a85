#include "render/camera.h"

#include <cmath>
#include <string>

namespace rcvs::render {

double PinholeCamera::FocalPx() const {
  return 0.5 * width_px / std::tan(0.5 * fov_deg * M_PI / 180.0);
}

std::optional<Eigen::Vector2d> PinholeCamera::Project(const Vec3& p_C) const {
  if (p_C.x() <= 0.0) return std::nullopt;
  const double f = FocalPx();
  return Eigen::Vector2d(0.5 * width_px + f * (-p_C.y() / p_C.x()), 0.5 * height_px + f * (-p_C.z() / p_C.x()));
}

Vec3 PinholeCamera::RayDirection(double u, double v) const {
  const double f = FocalPx();
  return Vec3(f, -(u - 0.5 * width_px), -(v - 0.5 * height_px)).normalized();
}

std::optional<std::string> PinholeCamera::Validate() const {
  if (!(fov_deg > 0.0 && fov_deg < 179.0))
    return "PinholeCamera::fov_deg = " + std::to_string(fov_deg) + ". Violated: 0 < fov_deg < 179";
  if (width_px < 1 || width_px > 8192)
    return "PinholeCamera::width_px = " + std::to_string(width_px) + ". Violated: 1 <= width_px <= 8192";
  if (height_px < 1 || height_px > 8192)
    return "PinholeCamera::height_px = " + std::to_string(height_px) + ". Violated: 1 <= height_px <= 8192";
  return std::nullopt;
}

}  // namespace rcvs::render
