// The camera model (docs/rendering.md § Camera model): the pinhole of the ego with intrinsics and
// Brown–Conrady lens distortion, boresight +x_C, camera frame C = body frame B.  The renderer,
// the dataset's labels, the synthesis's field of view (camera/fov.h) and the verifier all project
// through it; the focal length of the fov_deg pinhole and the camera's validation are the
// functions beside CameraConfig (core/scenario.h), so that the scenario checks a camera as the
// camera model does.
//
// Image axes (docs/rendering.md): column u grows to the right along −y_C, row v grows downward
// along −z_C, so "image up" is +z_B (the camera-up axis of docs/frames.md) and the image is not
// mirrored (right × up = −boresight, a real camera seen from behind).  Pixel (i, j) covers
// [i, i+1) × [j, j+1); its centre is (i + ½, j + ½).
//   x = −y_C / x_C,  y = −z_C / x_C                              normalised (undistorted) coordinates
//   (x_d, y_d) = D(x, y)                                          (P2) Brown–Conrady [1]
//   u = c_x + f_x x_d,   v = c_y + f_y y_d                        (P1)
// Without intrinsics f_x = f_y = (W/2) / tan(fov/2) (FovFocalPx), (c_x, c_y) = (W/2, H/2) and D is
// the identity; the projection and the ray of that camera are then evaluated without the lens
// terms, so that they are the plain pinhole's floating-point operations.
//
// [1] D. C. Brown, "Decentering distortion of lenses", Photogrammetric Engineering 32(3), 1966;
//     the coefficient convention of OpenCV's calib3d (k1, k2, p1, p2, k3).
#pragma once

#include <optional>
#include <string>

#include <Eigen/Core>

#include "core/scenario.h"
#include "core/types.h"

namespace rcvs::camera {

/// Brown–Conrady distortion of normalised image coordinates, r² = x² + y²:     (P2)
///   x_d = x (1 + k1 r² + k2 r⁴ + k3 r⁶) + 2 p1 x y + p2 (r² + 2 x²)
///   y_d = y (1 + k1 r² + k2 r⁴ + k3 r⁶) + p1 (r² + 2 y²) + 2 p2 x y
struct LensDistortion {
  double k1 = 0.0, k2 = 0.0, k3 = 0.0;  ///< [-] radial
  double p1 = 0.0, p2 = 0.0;            ///< [-] tangential

  bool IsZero() const { return k1 == 0.0 && k2 == 0.0 && k3 == 0.0 && p1 == 0.0 && p2 == 0.0; }
  Eigen::Vector2d Distort(const Eigen::Vector2d& xy) const;
  /// ∂(x_d, y_d) / ∂(x, y).
  Eigen::Matrix2d Jacobian(const Eigen::Vector2d& xy) const;
  /// The (x, y) with Distort(x, y) = xy_d (Newton from x = x_d, to 1e-15), or nullopt if the
  /// iteration does not converge or ends beyond MonotonicRadius().
  std::optional<Eigen::Vector2d> Undistort(const Eigen::Vector2d& xy_d) const;
  /// Undistort without the MonotonicRadius() check, for points known to lie in the one-to-one
  /// region (pixels of a validated camera): NaN if Newton does not converge.
  Eigen::Vector2d UndistortNewton(const Eigen::Vector2d& xy_d) const;
  /// Smallest r > 0 at which the radial factor r (1 + k1 r² + k2 r⁴ + k3 r⁶) stops increasing
  /// (+inf if it never does below r = 100): beyond it the lens model folds back.
  double MonotonicRadius() const;
};

struct PinholeCamera {
  double fov_deg = 40.0;  ///< [deg] full horizontal field of view (used when fx_px = 0)
  int width_px = 128;     ///< [px]
  int height_px = 128;    ///< [px]
  double fx_px = 0.0;     ///< [px] focal lengths and principal point; fx_px = 0: from fov_deg
  double fy_px = 0.0;     ///< [px]
  double cx_px = 0.0;     ///< [px]
  double cy_px = 0.0;     ///< [px]
  LensDistortion distortion{};  ///< (P2); zero: none

  static PinholeCamera FromConfig(const CameraConfig& c);
  /// The same camera as the scenario's configuration (the inverse of FromConfig).
  CameraConfig Config() const;
  double FocalPx() const;  ///< [px] f_x of (P1): CameraConfig::Fx
  double Fx() const { return FocalPx(); }
  double Fy() const;  ///< [px]
  double Cx() const;  ///< [px]
  double Cy() const;  ///< [px]

  /// Continuous pixel coordinates (u, v) of a point p_C (camera frame, m), or nullopt when the
  /// point is behind the camera (x_C ≤ 0) or beyond the lens model's monotonic radius.  May lie
  /// outside the image.
  std::optional<Eigen::Vector2d> Project(const Vec3& p_C) const;

  /// Unit ray direction in C through the continuous pixel position (u, v) (inverse of (P1)–(P2));
  /// NaN if (u, v) has no undistorted preimage.  For many pixels use PixelRays.
  Vec3 RayDirection(double u, double v) const;

  /// Whether (u, v) lies in the image [0, W] × [0, H].
  bool InImage(const Eigen::Vector2d& uv) const {
    return uv.x() >= 0 && uv.x() <= width_px && uv.y() >= 0 && uv.y() <= height_px;
  }

  /// ValidateCamera (core/scenario.h) of Config().
  [[nodiscard]] std::optional<std::string> Validate() const;
};

/// PinholeCamera::RayDirection for many pixels: the intrinsics (and the tan of the focal length)
/// evaluated once, then the same arithmetic, so the directions are the same bit for bit and a
/// ray costs a normalisation.
class PixelRays {
 public:
  explicit PixelRays(const PinholeCamera& camera);
  /// Unit ray direction in C through (u, v); = camera.RayDirection(u, v).
  Vec3 Direction(double u, double v) const;

 private:
  double fx_, fy_, cx_, cy_, fx_over_fy_;
  LensDistortion distortion_;
  bool distorted_;
};

}  // namespace rcvs::camera
