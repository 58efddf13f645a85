// Shared helpers of the render tests: attitudes that look at a point, pixel statistics.
#pragma once

#include <cmath>

#include "core/scenario.h"
#include "core/types.h"
#include "dynamics/mrp.h"
#include "dynamics/truth.h"
#include "render/image.h"

namespace rcvs::render::testing {

/// sigma_BN with x_B along lookHat_H and z_B as close to upHat_H as possible (Hill frame at time t).
inline Vec3 LookAt(const Scenario& s, double t, const Vec3& look_H, const Vec3& up_H) {
  const Mat3 dcm_HN = dynamics::CircularHillDcm(s.orbit, t);
  const Vec3 x = look_H.normalized();
  const Vec3 y = up_H.cross(x).normalized();
  const Vec3 z = x.cross(y);
  Mat3 dcm_BH;
  dcm_BH.row(0) = x.transpose();
  dcm_BH.row(1) = y.transpose();
  dcm_BH.row(2) = z.transpose();
  return dynamics::DcmToMrp(dcm_BH * dcm_HN);
}

/// Intensity-weighted centroid (pixel centres at i + ½) of the gray image; returns false if dark.
inline bool Centroid(const Image& img, double* u, double* v) {
  double s = 0.0, su = 0.0, sv = 0.0;
  for (int j = 0; j < img.height; ++j)
    for (int i = 0; i < img.width; ++i) {
      const double g = img.Gray(i, j);
      s += g;
      su += g * (i + 0.5);
      sv += g * (j + 0.5);
    }
  if (s <= 0.0) return false;
  *u = su / s;
  *v = sv / s;
  return true;
}

inline int MaxValue(const Image& img) {
  int m = 0;
  for (auto b : img.data) m = std::max<int>(m, b);
  return m;
}

}  // namespace rcvs::render::testing
