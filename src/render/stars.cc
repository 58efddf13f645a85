#include "render/stars.h"

#include <algorithm>
#include <cmath>

#include "render/sensor.h"

namespace rcvs::render {

namespace {
constexpr double kSunMagnitude = -26.74;       // [mag] apparent visual magnitude of the sun
constexpr double kCountSlope = 0.51;           // (ST1)
constexpr double kCountOffset = 0.6;           // (ST1)
constexpr std::uint64_t kSkySeed = 0x5747A25;  // the one generated sky
}  // namespace

std::vector<Star> BrightStars(double magnitude_limit) {
  const double limit = std::min(magnitude_limit, 8.0);
  const double n_total = std::pow(10.0, kCountSlope * limit + kCountOffset);
  std::vector<Star> stars;
  stars.reserve(static_cast<size_t>(n_total) + 1);
  for (long i = 0;; ++i) {
    const double m = (std::log10(i + 0.5) - kCountOffset) / kCountSlope;
    if (m > limit) break;
    // Uniform on the sphere: z uniform in [−1, 1], azimuth uniform.
    const double z = 2.0 * HashUniform(kSkySeed, static_cast<std::uint64_t>(i), 0) - 1.0;
    const double phi = 2.0 * M_PI * HashUniform(kSkySeed, static_cast<std::uint64_t>(i), 1);
    const double rho = std::sqrt(std::max(0.0, 1.0 - z * z));
    stars.push_back({Vec3(rho * std::cos(phi), rho * std::sin(phi), z), m});
  }
  return stars;
}

double StarPixelRadiance(double magnitude, double fx_px, double fy_px) {
  return M_PI * std::pow(10.0, -0.4 * (magnitude - kSunMagnitude)) * fx_px * fy_px;
}

}  // namespace rcvs::render
