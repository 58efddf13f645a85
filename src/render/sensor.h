// Sensor model (docs/rendering.md § Sensor model): exposure, Poisson shot noise, Gaussian read
// noise, 8-bit quantisation.  Every random draw comes from a counter-based hash of (seed,
// pixel·channel, draw), so an image depends only on the seed, never on the thread count or the
// order in which pixels are done.
//
//   μ_e = exposure · L · full_well_e                                   (S1) mean signal [e⁻]
//   n_e ~ Poisson(μ_e) + N(0, read_noise_e²)                           (S2)
//   DN  = clamp(round(255 · n_e / full_well_e), 0, 255)                (S3)
// With noise off, n_e = μ_e.  L is the linear scene radiance (1 = a white Lambertian surface
// facing the sun); the response is linear (no gamma).
#pragma once

#include <algorithm>
#include <cstdint>
#include <optional>
#include <string>

#include "core/hash.h"
#include "core/scenario.h"

namespace rcvs::render {

/// The defaults are the scenario's (RenderConfig, [render]): one place for each.
struct SensorModel {
  double exposure = RenderConfig{}.exposure;          ///< [-] scale of (S1); 1: white Lambertian at normal incidence → full scale
  double full_well_e = RenderConfig{}.full_well_e;    ///< [e⁻] electrons at full scale (DN 255)
  double read_noise_e = RenderConfig{}.read_noise_e;  ///< [e⁻] standard deviation of the Gaussian read noise
  bool noise = RenderConfig{}.noise;                  ///< false: noiseless (S3) of the mean signal

  /// The sensor of the scenario's [render] section.
  static SensorModel FromConfig(const RenderConfig& rc);

  [[nodiscard]] std::optional<std::string> Validate() const;
};

// HashCounter (the project's counter-based hash) is in core/hash.h.
/// Uniform in (0, 1) from HashCounter.
double HashUniform(std::uint64_t seed, std::uint64_t counter, std::uint64_t draw);

/// HashUniform(seed, counter, draw) from HashCounterMixed(SplitMix64(seed), counter, draw): the
/// same number, the seed's word worked out once.
inline double HashUniformMixed(std::uint64_t mixed_seed, std::uint64_t counter, std::uint64_t draw) {
  return (static_cast<double>(HashCounterMixed(mixed_seed, counter, draw) >> 11) + 0.5) * (1.0 / 9007199254740992.0);
}

/// μ_e of (S1) [e⁻] for radiance L (L ≤ 0 or NaN: 0).
inline double SensorMeanSignal(const SensorModel& s, double radiance) {
  return s.exposure * std::max(0.0, radiance) * s.full_well_e;
}

/// (S1)–(S3) for one pixel channel of linear radiance L; `counter` identifies the pixel channel.
std::uint8_t SensorResponse(const SensorModel& sensor, double radiance, std::uint64_t seed, std::uint64_t counter);

/// SensorResponse with the sensor's constants worked out once (the renderer's per-pixel path).
/// It returns the same DN for every input.  A dark channel (μ_e = 0) reads σ_r·N electrons, and
/// that rounds to DN 0 unless N reaches T = full_well_e / (510 σ_r); the Box–Muller normal
/// N = √(−2 ln u₁)·cos(2π u₂) is at most √(−2 ln u₁).  So a first uniform u₁ above
/// exp(−(0.998 T)²/2) gives DN 0, and neither the logarithm, the cosine nor the second uniform
/// is computed.  The 0.2 % margin covers the rounding of every step (docs/rendering.md
/// § Sensor model gives the argument).  With the default sensor (T = 1.96), 85 % of the dark
/// channels stop there.  Of the others, those with u₂ in [¼, ¾] stop at the second uniform:
/// there cos(2π u₂) ≤ 0 up to the cosine's rounding (|cos| < 1e-15 at the ends), so
/// N < 9e-15 (u₁ ≥ 2⁻⁵⁴) and σ_r·N rounds to DN 0 whenever σ_r < 1e9 full_well_e; half of them.
class SensorReadout {
 public:
  explicit SensorReadout(const SensorModel& sensor);
  std::uint8_t operator()(double radiance, std::uint64_t seed, std::uint64_t counter) const {
    return Read(radiance, SplitMix64(seed), counter);
  }
  /// The same DN with the seed's word SplitMix64(seed) given (once per image).
  std::uint8_t Read(double radiance, std::uint64_t mixed_seed, std::uint64_t counter) const {
    // Poisson(0) draws nothing, so u₁ is the read noise's first uniform (StandardNormal draw 0).
    if (sensor_.noise && SensorMeanSignal(sensor_, radiance) == 0.0 && HashUniformMixed(mixed_seed, counter, 0) >= dark_u1_min_) return 0;
    return ReadRest(radiance, mixed_seed, counter);
  }

 private:
  std::uint8_t ReadRest(double radiance, std::uint64_t mixed_seed, std::uint64_t counter) const;

  SensorModel sensor_;
  double dark_u1_min_;  ///< a dark channel whose first uniform is at least this reads DN 0 (2: never decided early)
  bool dark_u2_exit_;   ///< a dark channel with u₂ in [¼, ¾] reads DN 0 (noise on, σ_r < 1e9 full_well_e)
};

}  // namespace rcvs::render
