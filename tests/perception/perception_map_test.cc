// The composed perception map's geometry (docs/perception.md § Composed perception map p): TRIAD on
// the line of sight and the target's attitude, the gyro model's bounds, the MRP set choice.
#include "perception/perception_map.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "dynamics/mrp.h"

namespace rcvs::perception {
namespace {

Mat3 RandomDcm(std::mt19937_64& rng) {
  std::normal_distribution<double> n;
  Eigen::Quaterniond q(n(rng), n(rng), n(rng), n(rng));
  return q.normalized().toRotationMatrix();
}

Mat3 SmallRotation(const Vec3& axis_angle) {
  return Eigen::AngleAxisd(axis_angle.norm(), axis_angle.normalized()).toRotationMatrix();
}

TEST(TriadAttitude, RecoversTheAttitudeFromAnExactPose) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n;
  for (int k = 0; k < 200; ++k) {
    const Mat3 dcm_BN = RandomDcm(rng), dcm_TN = RandomDcm(rng);
    const Vec3 r_TB_N = 30.0 * Vec3(n(rng), n(rng), n(rng));
    RelativePose pose;
    pose.r_TB_C = dcm_BN * r_TB_N;
    pose.dcm_CT = dcm_BN * dcm_TN.transpose();
    EXPECT_LT((TriadAttitude(pose, dcm_TN, r_TB_N) - dcm_BN).norm(), 1e-12) << k;
  }
}

TEST(TriadAttitude, KeepsTheLineOfSightAndTakesOnlyTheRollFromTheCnnAttitude) {
  std::mt19937_64 rng(5);
  std::normal_distribution<double> n;
  for (int k = 0; k < 100; ++k) {
    const Mat3 dcm_BN = RandomDcm(rng), dcm_TN = RandomDcm(rng);
    const Vec3 r_TB_N = 25.0 * Vec3(n(rng), n(rng), n(rng)).normalized();
    const Vec3 los_B = dcm_BN * r_TB_N.normalized();
    // The CNN's attitude is off by 2° about an axis perpendicular to the line of sight: the
    // estimate must not move (the line of sight fixes those two axes exactly).
    const Vec3 perp = los_B.cross(Vec3(n(rng), n(rng), n(rng))).normalized();
    RelativePose pose;
    pose.r_TB_C = dcm_BN * r_TB_N;
    pose.dcm_CT = SmallRotation(perp * (2.0 * M_PI / 180)) * dcm_BN * dcm_TN.transpose();
    const Mat3 est = TriadAttitude(pose, dcm_TN, r_TB_N);
    EXPECT_LT((est * r_TB_N.normalized() - los_B).norm(), 1e-12);
    // An error about the line of sight (roll) passes through unchanged in size.
    pose.dcm_CT = SmallRotation(los_B * (0.5 * M_PI / 180)) * dcm_BN * dcm_TN.transpose();
    const Mat3 est_roll = TriadAttitude(pose, dcm_TN, r_TB_N);
    const double angle = Eigen::AngleAxisd(est_roll * dcm_BN.transpose()).angle();
    EXPECT_NEAR(angle, 0.5 * M_PI / 180, 1e-9) << k;
    EXPECT_LT((est_roll * r_TB_N.normalized() - los_B).norm(), 1e-12);
  }
}

TEST(TriadAttitude, RejectsAZeroLineOfSight) {
  RelativePose pose;
  pose.r_TB_C = Vec3::Zero();
  EXPECT_THROW(TriadAttitude(pose, Mat3::Identity(), Vec3(1, 0, 0)), std::invalid_argument);
}

TEST(GyroMeasurement, IsBoundedDeterministicWithAConstantBiasPerSensor) {
  GyroConfig g;
  g.bias_max_rad_s = 2e-5;
  g.noise_sigma_rad_s = 1e-5;
  const Vec3 w(0.01, -0.002, 0.004);
  // One sensor (seed), many measurements: the mean error is its bias (noise averages out),
  // within ±bias_max, and the same bias at every counter.
  Vec3 mean = Vec3::Zero();
  const int n = 20000;
  for (int k = 0; k < n; ++k) {
    const Vec3 m = GyroMeasurement(g, w, 17, k);
    EXPECT_EQ(m, GyroMeasurement(g, w, 17, k));
    mean += (m - w) / n;
  }
  EXPECT_LE(mean.cwiseAbs().maxCoeff(), g.bias_max_rad_s + 1e-6);
  EXPECT_GT(mean.cwiseAbs().maxCoeff(), 1e-6) << "a non-zero bias (uniform on ±2e-5: |b| > 1e-6 on some axis)";
  GyroConfig no_noise = g;
  no_noise.noise_sigma_rad_s = 0.0;
  EXPECT_EQ(GyroMeasurement(no_noise, w, 17, 3), GyroMeasurement(no_noise, w, 17, 4000)) << "constant bias";
  // Many sensors: bounded, the bound approached, zero mean over sensors.
  Vec3 mean_over_sensors = Vec3::Zero();
  double max_abs = 0.0;
  for (int seed = 1; seed <= n; ++seed) {
    const Vec3 e = GyroMeasurement(g, w, seed, 0) - w;
    mean_over_sensors += e / n;
    max_abs = std::max(max_abs, e.cwiseAbs().maxCoeff());
  }
  EXPECT_LE(max_abs, g.bias_max_rad_s + 3.0 * g.noise_sigma_rad_s);
  EXPECT_GT(max_abs, 0.8 * (g.bias_max_rad_s + 3.0 * g.noise_sigma_rad_s));  // the bound is approached
  EXPECT_LT(mean_over_sensors.cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_NE(GyroMeasurement(g, w, 17, 1), GyroMeasurement(g, w, 18, 1));
  GyroConfig perfect;
  perfect.bias_max_rad_s = perfect.noise_sigma_rad_s = 0.0;
  EXPECT_EQ(GyroMeasurement(perfect, w, 1, 2), w);
}

TEST(MrpNearest, PicksTheSetClosestToTheReference) {
  const Vec3 sigma(0.0, 0.0, 0.98);  // near the switching surface
  const Mat3 dcm = dynamics::MrpToDcm(sigma);
  EXPECT_LT((MrpNearest(dcm, sigma) - sigma).norm(), 1e-12);
  const Vec3 shadow = dynamics::MrpShadow(sigma);
  EXPECT_LT((MrpNearest(dcm, shadow) - shadow).norm(), 1e-12);
  EXPECT_LT((dynamics::MrpToDcm(MrpNearest(dcm, shadow)) - dcm).norm(), 1e-12);
}

}  // namespace
}  // namespace rcvs::perception
