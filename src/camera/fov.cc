#include "camera/fov.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Core>

#include "camera/camera.h"
#include "core/error.h"
#include "core/io.h"

namespace rcvs::camera {

namespace {

// A closed interval of the reals, for an enclosure of the lens model over a box.
struct Iv {
  double lo, hi;
};
Iv operator+(Iv a, Iv b) { return {a.lo + b.lo, a.hi + b.hi}; }
Iv operator*(Iv a, Iv b) {
  const double p[] = {a.lo * b.lo, a.lo * b.hi, a.hi * b.lo, a.hi * b.hi};
  return {*std::min_element(p, p + 4), *std::max_element(p, p + 4)};
}
Iv operator*(double c, Iv a) { return c >= 0 ? Iv{c * a.lo, c * a.hi} : Iv{c * a.hi, c * a.lo}; }
Iv Sq(Iv a) {  // x² is not x·x in interval arithmetic: it is never negative
  const double l = a.lo * a.lo, h = a.hi * a.hi;
  if (a.lo <= 0.0 && a.hi >= 0.0) return {0.0, std::max(l, h)};
  return {std::min(l, h), std::max(l, h)};
}

// Whether the lens maps every undistorted normalised point of [x0, x1] × [y0, y1] inside the image
// (normalised limits [x_lo, x_hi] × [y_lo, y_hi]), by natural interval extension of
// LensDistortion::Distort on 48² sub-boxes: a rigorous enclosure (the widening by 1e-12 covers
// the rounding of the extension's own arithmetic).
bool BoxMapsInside(const LensDistortion& d, double x0, double x1, double y0, double y1, double x_lo, double x_hi,
                   double y_lo, double y_hi) {
  constexpr int kBoxes = 48;
  constexpr double kPad = 1e-12;
  const double corner = std::hypot(std::max(-x0, x1), std::max(-y0, y1));
  if (!(corner < d.MonotonicRadius())) return false;  // beyond it the model folds back
  const double wx = (x1 - x0) / kBoxes, wy = (y1 - y0) / kBoxes;
  for (int a = 0; a < kBoxes; ++a) {
    for (int b = 0; b < kBoxes; ++b) {
      const Iv x{x0 + a * wx, a + 1 == kBoxes ? x1 : x0 + (a + 1) * wx};
      const Iv y{y0 + b * wy, b + 1 == kBoxes ? y1 : y0 + (b + 1) * wy};
      const Iv x2 = Sq(x), y2 = Sq(y), r2 = x2 + y2;
      const Iv radial = Iv{1.0, 1.0} + r2 * (Iv{d.k1, d.k1} + r2 * (Iv{d.k2, d.k2} + d.k3 * r2));
      const Iv xy = x * y;
      const Iv xd = x * radial + (2.0 * d.p1) * xy + d.p2 * (r2 + 2.0 * x2);
      const Iv yd = y * radial + d.p1 * (r2 + 2.0 * y2) + (2.0 * d.p2) * xy;
      if (xd.lo - kPad < x_lo || xd.hi + kPad > x_hi || yd.lo - kPad < y_lo || yd.hi + kPad > y_hi) return false;
    }
  }
  return true;
}

}  // namespace

bool IsSquarePinhole(const CameraConfig& c) {
  return !c.HasIntrinsics() && c.width_px == c.height_px && PinholeCamera::FromConfig(c).distortion.IsZero();
}

double SquareFovLimit(const CameraConfig& c, double margin_deg) {
  return std::tan((0.5 * c.fov_deg - margin_deg) * kDegToRad);
}

std::array<std::array<double, 2>, 2> FovGnomonicLimits(const CameraConfig& c, double margin_deg) {
  if (IsSquarePinhole(c)) {
    const double lim = SquareFovLimit(c, margin_deg);
    return {{{lim, lim}, {lim, lim}}};
  }
  const PinholeCamera cam = PinholeCamera::FromConfig(c);
  auto half_angle = [&](double u, double v) {  // undistorted angle of pixel (u, v) from the boresight axis
    const Eigen::Vector2d xy = cam.distortion.UndistortNewton({(u - cam.Cx()) / cam.Fx(), (v - cam.Cy()) / cam.Fy()});
    return std::atan(xy.norm());
  };
  auto lim = [&](double angle_rad) { return std::tan(angle_rad - margin_deg * kDegToRad); };
  return {{{lim(half_angle(0.0, cam.Cy())), lim(half_angle(cam.width_px, cam.Cy()))},
           {lim(half_angle(cam.Cx(), 0.0)), lim(half_angle(cam.Cx(), cam.height_px))}}};
}

double FovConstraint(const CameraConfig& c, double margin_deg, const Vec3& t_C) {
  if (t_C.x() <= 0.0) return 1e9;  // behind the camera
  if (IsSquarePinhole(c)) {
    return std::max(std::abs(t_C.y() / t_C.x()), std::abs(t_C.z() / t_C.x())) - SquareFovLimit(c, margin_deg);
  }
  // (F2): the corners of the margin box in axis angles of the normalised coordinates
  // (x, y) = (−t_y/t_x, −t_z/t_x), projected with distortion; the worst one's distance outside
  // [0, W] × [0, H] in pixels / f.
  const PinholeCamera cam = PinholeCamera::FromConfig(c);
  const double m = margin_deg * kDegToRad;
  const double alpha = std::atan(-t_C.y() / t_C.x()), beta = std::atan(-t_C.z() / t_C.x());
  double worst = -1e9;
  for (const double da : {-m, m}) {
    for (const double db : {-m, m}) {
      if (std::abs(alpha + da) >= 0.5 * M_PI || std::abs(beta + db) >= 0.5 * M_PI) return 1e9;
      const auto uv = cam.Project(Vec3(1.0, -std::tan(alpha + da), -std::tan(beta + db)));
      if (!uv) return 1e9;  // beyond the lens model's one-to-one radius
      worst = std::max({worst, -uv->x() / cam.Fx(), (uv->x() - cam.width_px) / cam.Fx(), -uv->y() / cam.Fy(),
                        (uv->y() - cam.height_px) / cam.Fy()});
    }
  }
  return worst;
}

double FovConeHalfAngleDeg(const CameraConfig& c, double margin_deg) {
  const double m = margin_deg;
  const PinholeCamera cam = PinholeCamera::FromConfig(c);
  // Undistorted: an axis angle |α| ≤ θ (tan α = t_y/t_x, |t_y| ≤ t_x tan θ inside the cone) keeps
  // the margin box's corners α ± m within the border's axis half-angles.
  if (cam.distortion.IsZero()) return c.MinHalfFovDeg() - m;
  // Distorted: the corners' undistorted coordinates (tan(α ± m), tan(β ± m)) lie in [−T, T]²
  // with T = tan(θ + m); bisect for the largest θ whose square the lens maps into the image.
  const double x_lo = -cam.Cx() / cam.Fx(), x_hi = (cam.width_px - cam.Cx()) / cam.Fx();
  const double y_lo = -cam.Cy() / cam.Fy(), y_hi = (cam.height_px - cam.Cy()) / cam.Fy();
  auto fits = [&](double theta_deg) {
    const double T = std::tan((theta_deg + m) * kDegToRad);
    return BoxMapsInside(cam.distortion, -T, T, -T, T, x_lo, x_hi, y_lo, y_hi);
  };
  if (!fits(0.0)) return -m;  // not even the boresight's margin box: no cone (the check fails)
  double lo = 0.0, hi = 89.0 - m;
  for (int it = 0; it < 40; ++it) {
    const double mid = 0.5 * (lo + hi);
    (fits(mid) ? lo : hi) = mid;
  }
  return lo;
}

const char* FovBorder::PlaneName(int p) {
  static const char* kNames[4] = {"+y", "-y", "+z", "-z"};
  return kNames[p];
}

FovBorder FovBorderPlanes(const CameraConfig& c, double margin_deg) {
  FovBorder out;
  const double m = margin_deg * kDegToRad;
  const PinholeCamera cam = PinholeCamera::FromConfig(c);
  if (cam.distortion.IsZero()) {
    const auto lim = FovGnomonicLimits(c, margin_deg);  // tan(half-angle − margin), exact (F1), (F2)
    for (int a = 0; a < 2; ++a)
      for (int side = 0; side < 2; ++side) out.half_angle_rad[a][side] = std::atan(lim[a][side]);
  } else {
    out.exact = false;
    // The border's midpoints on the axes through the principal point, undistorted, X[a][side] > 0,
    // in the normalised coordinates x = −t_y/t_x, y = −t_z/t_x of PinholeCamera::Project: side 0
    // (t_y/t_x > 0) is x < 0, the border at u = 0; the box is −X[0][0] ≤ x ≤ X[0][1] and likewise y.
    auto undistorted = [&](double u, double v) {
      return cam.distortion.UndistortNewton({(u - cam.Cx()) / cam.Fx(), (v - cam.Cy()) / cam.Fy()}).norm();
    };
    const double X[2][2] = {{undistorted(0.0, cam.Cy()), undistorted(cam.width_px, cam.Cy())},
                            {undistorted(cam.Cx(), 0.0), undistorted(cam.Cx(), cam.height_px)}};
    const double x_lo = -cam.Cx() / cam.Fx(), x_hi = (cam.width_px - cam.Cx()) / cam.Fx();
    const double y_lo = -cam.Cy() / cam.Fy(), y_hi = (cam.height_px - cam.Cy()) / cam.Fy();
    // The margin box of a direction inside the plane box: its corners' undistorted coordinates
    // tan(α ± m) lie in [−λX[·][0], λX[·][1]] when A = atan(λX) − m.
    auto fits = [&](double lam) {
      return BoxMapsInside(cam.distortion, -lam * X[0][0], lam * X[0][1], -lam * X[1][0], lam * X[1][1], x_lo, x_hi,
                           y_lo, y_hi);
    };
    double lo = 0.0, hi = 1.0;
    if (fits(hi)) {
      lo = hi;
    } else {
      for (int it = 0; it < 40; ++it) {  // the boxes nest, so the predicate is monotone in λ
        const double mid = 0.5 * (lo + hi);
        (fits(mid) ? lo : hi) = mid;
      }
    }
    for (int a = 0; a < 2; ++a)
      for (int side = 0; side < 2; ++side) out.half_angle_rad[a][side] = std::atan(lo * X[a][side]) - m;
  }
  for (int a = 0; a < 2; ++a) {
    for (int side = 0; side < 2; ++side) {
      const double A = out.half_angle_rad[a][side];
      if (!(A > 0.0)) {
        throw RunError("constraints.fov_margin_deg: " + FormatShort(margin_deg) +
                       " deg leaves no field of view on the " + FovBorder::PlaneName(2 * a + side) +
                       " side of the image (its border box, docs/theory.md § State limits for every t)");
      }
      Vec3 n(std::sin(A), 0.0, 0.0);
      n[1 + a] = (side == 0 ? -1.0 : 1.0) * std::cos(A);
      out.normal[2 * a + side] = n;
    }
  }
  return out;
}

}  // namespace rcvs::camera
