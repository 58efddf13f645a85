// The field of view of the camera model (docs/rendering.md § Camera model, docs/theory.md
// § Feasibility and § State limits for every t): the image border as a constraint on the
// direction t_C of the target (camera frame C = body frame B, boresight +x_C), the limits of the
// synthesis's linearised facets, and the cone about the boresight inside the constraint.
//
// Every direction is kept constraints.fov_margin_deg inside the border.  The square fov_deg
// pinhole (no intrinsics, W = H, no distortion) has the square constraint
//   max(|t_y/t_x|, |t_z/t_x|) ≤ tan(fov/2 − margin)                                   (F1)
// in gnomonic coordinates; any other camera has the true border: the four corners (α ± m, β ± m)
// of the margin box around the direction's axis angles, tan α = −t_y/t_x, tan β = −t_z/t_x, must
// project (with distortion) into the image [0, W] × [0, H]                           (F2)
#pragma once

#include <array>

#include "core/scenario.h"
#include "core/types.h"

namespace rcvs::camera {

/// Whether the camera is the square fov_deg pinhole of (F1): no intrinsics, a square image and no
/// lens distortion.
bool IsSquarePinhole(const CameraConfig& c);

/// [-] tan(fov/2 − margin): the limit of (F1) on both gnomonic coordinates.
double SquareFovLimit(const CameraConfig& c, double margin_deg);

/// Limits of the gnomonic coordinates (t_y/t_x, t_z/t_x) along the image axes through the
/// principal point, lim[axis][side] with side 0 for "+" and 1 for "−": the border's half-angle
/// there minus the margin (t_y/t_x > 0 is left of the principal point, t_z/t_x > 0 above it).
/// SquareFovLimit on all four for the square pinhole.
std::array<std::array<double, 2>, 2> FovGnomonicLimits(const CameraConfig& c, double margin_deg);

/// The field-of-view constraint value of the direction t_C (any length; ≤ 0 inside, with the
/// margin): (F1) max(|t_y/t_x|, |t_z/t_x|) − SquareFovLimit for the square pinhole; otherwise
/// (F2) the worst margin-box corner's distance outside the image in normalised distorted units
/// (pixels / f).  1e9 behind the camera, at an axis angle of 90° or beyond the lens model's
/// one-to-one radius.
double FovConstraint(const CameraConfig& c, double margin_deg, const Vec3& t_C);

/// [deg] The half-angle of a cone about the boresight every direction of which satisfies
/// FovConstraint ≤ 0 (docs/theory.md § State limits for every t): MinHalfFovDeg − margin for an
/// undistorted camera; with lens distortion the largest θ (bisection) for which the lens maps the
/// square [−tan(θ + m), tan(θ + m)]² of undistorted coordinates inside the image (interval
/// arithmetic); −margin if not even the boresight's margin box fits.
double FovConeHalfAngleDeg(const CameraConfig& c, double margin_deg);

/// The field of view as four planes through the camera's centre (docs/theory.md § State limits
/// for every t, "The border planes"): the box of axis angles −A[a][1] ≤ α_a ≤ A[a][0] (a = 0: tan α_0 =
/// t_y/t_x, a = 1: tan α_1 = t_z/t_x) every direction of which satisfies FovConstraint ≤ 0.  Plane
/// p = 2a + side has the unit normal `normal[p]` with n·t_C ≥ 0 on its inner side:
/// (sin A, −cos A) on side 0 (t_·/t_x ≤ tan A), (sin A, +cos A) on side 1 (t_·/t_x ≥ −tan A).
struct FovBorder {
  std::array<std::array<double, 2>, 2> half_angle_rad{};  ///< A[axis][side] [rad], the margin taken off
  std::array<Vec3, 4> normal{};                          ///< unit, in C
  /// Whether the box is the constraint itself (undistorted cameras: (F1), or (F2) whose margin
  /// box's corners lie inside the image exactly when both axis angles are within the border's
  /// axis half-angles minus the margin); with distortion it is inside the constraint.
  bool exact = true;
  static const char* PlaneName(int p);  ///< "+y", "-y", "+z", "-z"
};

/// The border box of the camera: undistorted, A = FovGnomonicLimits' half-angles (exact); with lens
/// distortion the undistorted axis limits X (the border's midpoints undistorted) scaled by the
/// largest λ ≤ 1 (bisection) for which the lens maps the box λX of undistorted coordinates into
/// the image (interval arithmetic), A = atan(λX) − margin.  Throws RunError (naming
/// constraints.fov_margin_deg) when a half-angle is not positive.
FovBorder FovBorderPlanes(const CameraConfig& c, double margin_deg);

}  // namespace rcvs::camera
