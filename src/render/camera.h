// Pinhole camera of the ego (SPEC §5): boresight +x_C, camera frame C = body frame B.
//
// Image axes (docs/rendering.md): column u grows to the right along −y_C, row v grows downward
// along −z_C, so "image up" is +z_B (the camera-up axis of docs/frames.md) and the image is not
// mirrored (right × up = −boresight, a real camera seen from behind).  Pixel (i, j) covers
// [i, i+1) × [j, j+1); its centre is (i + ½, j + ½).
//   u = W/2 + f · (−y_C / x_C),   v = H/2 + f · (−z_C / x_C),   f = (W/2) / tan(fov/2)   (P1)
#pragma once

#include <optional>

#include <Eigen/Core>

#include "core/scenario.h"
#include "core/types.h"

namespace rcvs::render {

struct PinholeCamera {
  double fov_deg = 40.0;  ///< [deg] full horizontal field of view (square pixels)
  int width_px = 128;     ///< [px]
  int height_px = 128;    ///< [px]

  static PinholeCamera FromConfig(const CameraConfig& c) { return {c.fov_deg, c.width_px, c.height_px}; }
  double FocalPx() const;  ///< [px] f of (P1)

  /// Continuous pixel coordinates (u, v) of a point p_C (camera frame, m), or nullopt when the
  /// point is behind the camera (x_C ≤ 0).  May lie outside the image.
  std::optional<Eigen::Vector2d> Project(const Vec3& p_C) const;

  /// Unit ray direction in C through the continuous pixel position (u, v) (inverse of (P1)).
  Vec3 RayDirection(double u, double v) const;

  [[nodiscard]] std::optional<std::string> Validate() const;
};

}  // namespace rcvs::render
