#include "render/sensor.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace rcvs::render {
namespace {

TEST(SensorModel, DefaultsAreValid) { EXPECT_FALSE(SensorModel{}.Validate().has_value()); }

// The sensor is the [render] section's: every field from the config, and the defaults the same.
TEST(SensorModel, FromConfigTakesEveryRenderSensorSetting) {
  RenderConfig rc;
  rc.exposure = 0.7;
  rc.full_well_e = 12345.0;
  rc.read_noise_e = 3.5;
  rc.noise = false;
  const SensorModel m = SensorModel::FromConfig(rc);
  EXPECT_EQ(m.exposure, 0.7);
  EXPECT_EQ(m.full_well_e, 12345.0);
  EXPECT_EQ(m.read_noise_e, 3.5);
  EXPECT_FALSE(m.noise);
  const SensorModel d = SensorModel::FromConfig(RenderConfig{});
  EXPECT_EQ(d.exposure, SensorModel{}.exposure);
  EXPECT_EQ(d.full_well_e, SensorModel{}.full_well_e);
  EXPECT_EQ(d.read_noise_e, SensorModel{}.read_noise_e);
  EXPECT_EQ(d.noise, SensorModel{}.noise);
}

TEST(SensorModel, NoiselessResponseIsLinearAndSaturates) {
  SensorModel s;
  s.noise = false;
  EXPECT_EQ(SensorResponse(s, 0.0, 1, 0), 0);
  EXPECT_EQ(SensorResponse(s, 0.5, 1, 0), 128);  // round(127.5)
  EXPECT_EQ(SensorResponse(s, 1.0, 1, 0), 255);
  EXPECT_EQ(SensorResponse(s, 7.0, 1, 0), 255);
  s.exposure = 0.5;
  EXPECT_EQ(SensorResponse(s, 1.0, 1, 0), 128);
}

TEST(SensorModel, NoiseDependsOnlyOnSeedAndCounter) {
  const SensorModel s;
  for (std::uint64_t c = 0; c < 100; ++c) EXPECT_EQ(SensorResponse(s, 0.3, 7, c), SensorResponse(s, 0.3, 7, c));
  int differ = 0;
  for (std::uint64_t c = 0; c < 100; ++c) differ += SensorResponse(s, 0.3, 7, c) != SensorResponse(s, 0.3, 8, c);
  EXPECT_GT(differ, 30);
}

// Shot + read noise: at L = 0.5 the electron count has mean 10000 and variance 10000 + 20²,
// i.e. 127.5 ± 1.30 DN (plus quantisation, 1/12 DN²).  10⁴ samples: mean within 0.1 DN (≫ 5σ).
TEST(SensorModel, NoiseHasTheShotPlusReadVariance) {
  const SensorModel s;
  double sum = 0.0, sum2 = 0.0;
  const int n = 10000;
  for (int c = 0; c < n; ++c) {
    const double dn = SensorResponse(s, 0.5, 3, static_cast<std::uint64_t>(c));
    sum += dn;
    sum2 += dn * dn;
  }
  const double mean = sum / n, var = sum2 / n - mean * mean;
  EXPECT_NEAR(mean, 127.5, 0.1);
  const double expected = std::pow(255.0 / 20000.0, 2) * (10000.0 + 400.0) + 1.0 / 12.0;
  EXPECT_NEAR(var, expected, 0.15 * expected);
}

TEST(SensorModel, LowSignalPoissonHasTheRightMean) {
  SensorModel s;
  s.read_noise_e = 0.0;
  s.full_well_e = 255.0;  // one electron per DN
  double sum = 0.0;
  const int n = 20000;
  for (int c = 0; c < n; ++c) sum += SensorResponse(s, 3.0 / 255.0, 5, static_cast<std::uint64_t>(c));
  EXPECT_NEAR(sum / n, 3.0, 0.06);  // σ_mean = √3/√n = 0.012
}

// The renderer's SensorReadout decides most dark channels from the first uniform alone; it must
// give SensorResponse's DN for every input.  Sensors around the early decision: the default
// (T = FW / (510 σ_r) = 1.96), T = 0.39, 0.5 and 19.6, no read noise (T = ∞), T just below the
// 0.01 where the early decision is switched off, and noise off.  Dark (L ≤ 0) and lit channels,
// 4·10⁵ counters each.
TEST(SensorReadout, GivesSensorResponseForEveryInput) {
  std::vector<SensorModel> sensors(7);
  sensors[1].read_noise_e = 100.0;
  sensors[2].full_well_e = 255.0;
  sensors[2].read_noise_e = 1.0;
  sensors[3].read_noise_e = 2.0;
  sensors[4].read_noise_e = 0.0;
  sensors[5].read_noise_e = 20000.0 / (510.0 * 0.0099);
  sensors[6].noise = false;
  for (size_t k = 0; k < sensors.size(); ++k) {
    const SensorReadout readout(sensors[k]);
    for (const double radiance : {0.0, -0.25, 1e-4, 0.5}) {
      long mismatches = 0, dark_ones = 0;
      for (std::uint64_t c = 0; c < 400000; ++c) {
        const std::uint8_t dn = SensorResponse(sensors[k], radiance, 11 + k, c);
        mismatches += readout(radiance, 11 + k, c) != dn;
        dark_ones += dn == 1;
      }
      EXPECT_EQ(mismatches, 0) << "sensor " << k << ", L = " << radiance;
      if (k == 0 && radiance == 0.0) {
        // P(N ≥ 1.9608) = 0.02496: the dark channels that read 1 DN, σ = 2.5e-4.
        EXPECT_NEAR(dark_ones / 400000.0, 0.02496, 0.0015);
      }
    }
  }
}

TEST(SensorModel, RejectsNegativeReadNoise) {
  SensorModel s;
  s.read_noise_e = -1.0;
  EXPECT_EQ(s.Validate().value_or(""), "SensorModel::read_noise_e = -1.000000. Violated: read_noise_e >= 0");
}

}  // namespace
}  // namespace rcvs::render
