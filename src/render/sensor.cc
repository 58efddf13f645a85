#include "render/sensor.h"

#include <algorithm>
#include <cmath>

namespace rcvs::render {

SensorModel SensorModel::FromConfig(const RenderConfig& rc) {
  return {.exposure = rc.exposure, .full_well_e = rc.full_well_e, .read_noise_e = rc.read_noise_e, .noise = rc.noise};
}

std::optional<std::string> SensorModel::Validate() const {
  if (!(exposure >= 0.0 && std::isfinite(exposure)))
    return "SensorModel::exposure = " + std::to_string(exposure) + ". Violated: exposure >= 0";
  if (!(full_well_e >= 1.0 && std::isfinite(full_well_e)))
    return "SensorModel::full_well_e = " + std::to_string(full_well_e) + ". Violated: full_well_e >= 1";
  if (!(read_noise_e >= 0.0 && std::isfinite(read_noise_e)))
    return "SensorModel::read_noise_e = " + std::to_string(read_noise_e) + ". Violated: read_noise_e >= 0";
  return std::nullopt;
}

namespace {
double StandardNormal(std::uint64_t mixed_seed, std::uint64_t counter, std::uint64_t draw) {
  // Box–Muller on two hashed uniforms.
  const double u1 = HashUniformMixed(mixed_seed, counter, draw);
  const double u2 = HashUniformMixed(mixed_seed, counter, draw + 1);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
}

double Poisson(double mean, std::uint64_t mixed_seed, std::uint64_t counter) {
  if (mean <= 0.0) return 0.0;
  if (mean > 40.0) {  // normal approximation (error in the 8-bit output far below one DN)
    return std::max(0.0, std::round(mean + std::sqrt(mean) * StandardNormal(mixed_seed, counter, 2)));
  }
  // Knuth's multiplication method with hashed uniforms (at most a few hundred draws here).
  const double limit = std::exp(-mean);
  double p = 1.0;
  int k = 0;
  for (std::uint64_t d = 8;; ++d) {
    p *= HashUniformMixed(mixed_seed, counter, d);
    if (p <= limit) return k;
    ++k;
  }
}

// (S2)–(S3) of the mean signal μ_e [e⁻]; mixed_seed = SplitMix64(seed) (HashCounterMixed).
std::uint8_t Respond(const SensorModel& s, double mean_e, std::uint64_t mixed_seed, std::uint64_t counter) {
  double e = mean_e;
  if (s.noise) e = Poisson(mean_e, mixed_seed, counter) + s.read_noise_e * StandardNormal(mixed_seed, counter, 0);
  const double dn = std::round(255.0 * e / s.full_well_e);
  return static_cast<std::uint8_t>(std::clamp(dn, 0.0, 255.0));
}
}  // namespace

double HashUniform(std::uint64_t seed, std::uint64_t counter, std::uint64_t draw) {
  return HashUniformMixed(SplitMix64(seed), counter, draw);
}

std::uint8_t SensorResponse(const SensorModel& s, double radiance, std::uint64_t seed, std::uint64_t counter) {
  return Respond(s, SensorMeanSignal(s, radiance), SplitMix64(seed), counter);
}

SensorReadout::SensorReadout(const SensorModel& sensor) : sensor_(sensor), dark_u1_min_(2.0), dark_u2_exit_(false) {
  // T = FW / (510 σ_r): below it σ_r·N rounds to DN 0.  T ≥ 0.01 keeps the additive rounding of
  // exp and log (~1e-14 in −2 ln u₁) far inside the margin (1 − 0.998) T; a noisier sensor, not
  // a real one, simply takes the full path.  σ_r = 0: every dark channel reads 0 (exp(−∞) = 0).
  if (sensor.noise) {
    const double T = sensor.read_noise_e > 0.0 ? sensor.full_well_e / (510.0 * sensor.read_noise_e) : INFINITY;
    if (T >= 0.01) dark_u1_min_ = std::exp(-0.5 * (0.998 * T) * (0.998 * T));
    dark_u2_exit_ = sensor.read_noise_e < 1e9 * sensor.full_well_e;
  }
}

std::uint8_t SensorReadout::ReadRest(double radiance, std::uint64_t mixed_seed, std::uint64_t counter) const {
  const double mean_e = SensorMeanSignal(sensor_, radiance);
  if (sensor_.noise && mean_e == 0.0 && dark_u2_exit_) {
    const double u2 = HashUniformMixed(mixed_seed, counter, 1);  // StandardNormal draw 0's second uniform
    if (u2 >= 0.25 && u2 <= 0.75) return 0;
  }
  return Respond(sensor_, mean_e, mixed_seed, counter);
}

}  // namespace rcvs::render
