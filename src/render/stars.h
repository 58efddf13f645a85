// The star background: a bright-star list the project generates (no catalogue file to ship or
// fetch), with the magnitude distribution of the real sky.
//
// Counts: the number of stars brighter than visual magnitude m over the whole sky follows
//   log10 N(< m) = 0.51 m + 0.6                                                   (ST1)
// (≈ 23 stars brighter than 1.5, ≈ 4500 brighter than 6, ≈ 48 000 brighter than 8; the Yale
// Bright Star Catalogue holds 9110 stars to 6.5, (ST1) gives 8000).  Star i (0-based, brightest
// first) gets the magnitude that (ST1) puts at N = i + ½, so the list is stratified, not sampled;
// directions are uniform on the sphere from a fixed seed (the real sky's concentration towards
// the galactic plane is not modelled).  The list is the same for every scenario.
//
// Flux: a star of magnitude m gives the irradiance E = E_sun 10^(−0.4 (m − m_sun)), m_sun = −26.74.
// In the renderer's radiance unit (1 = a white Lambertian surface facing the sun, E_sun / π), a
// point source spread over one pixel of solid angle Ω_px = 1 / (f_x f_y) has
//   L_px = π 10^(−0.4 (m − m_sun)) f_x f_y                                         (ST2)
#pragma once

#include <vector>

#include "core/types.h"

namespace rcvs::render {

struct Star {
  Vec3 uHat_N = Vec3::UnitX();  ///< [-] unit direction towards the star, inertial frame N
  double magnitude = 0.0;       ///< [mag] visual magnitude
};

/// Stars brighter than `magnitude_limit` (≤ 8), brightest first; (ST1).
std::vector<Star> BrightStars(double magnitude_limit);

/// [-] pixel radiance (ST2) of a star of magnitude m on a camera with focal lengths fx, fy [px].
double StarPixelRadiance(double magnitude, double fx_px, double fy_px);

}  // namespace rcvs::render
