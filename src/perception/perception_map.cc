#include "perception/perception_map.h"

#include <cmath>
#include <stdexcept>

#include "dynamics/hcw.h"
#include "dynamics/mrp.h"
#include "dynamics/truth.h"
#include "render/sensor.h"

namespace rcvs::perception {

namespace {
/// Orthonormal triad [v1, v1×v2/|v1×v2|, v1×(v1×v2)/|..|] as columns.
Mat3 Triad(const Vec3& v1, const Vec3& v2) {
  const Vec3 t1 = v1.normalized();
  const Vec3 t2 = t1.cross(v2).normalized();
  const Vec3 t3 = t1.cross(t2);
  Mat3 m;
  m << t1, t2, t3;
  return m;
}
}  // namespace

Mat3 TriadAttitude(const RelativePose& est, const Mat3& dcm_TN, const Vec3& r_TB_N) {
  if (!(est.r_TB_C.norm() > 0.0) || !(r_TB_N.norm() > 0.0)) {
    throw std::invalid_argument("TriadAttitude: zero line of sight");
  }
  const Vec3 los_T = dcm_TN * r_TB_N.normalized();
  // The target axis most perpendicular to the line of sight: the secondary pair is then well
  // conditioned (|a × los| ≥ sqrt(2/3)).
  int k = 0;
  for (int i = 1; i < 3; ++i)
    if (std::abs(los_T[i]) < std::abs(los_T[k])) k = i;
  const Vec3 a_T = Vec3::Unit(k);
  const Mat3 body = Triad(est.r_TB_C, est.dcm_CT * a_T);      // columns in C = B
  const Mat3 ref = Triad(r_TB_N, dcm_TN.transpose() * a_T);  // the same triad in N
  return body * ref.transpose();                             // dcm_BN: N components → B
}

Vec3 GyroMeasurement(const GyroConfig& g, const Vec3& omega_BN_B, std::uint64_t seed, std::uint64_t counter) {
  Vec3 out = omega_BN_B;
  for (int i = 0; i < 3; ++i) {
    const std::uint64_t c = 3 * counter + static_cast<std::uint64_t>(i);
    // The bias is the sensor's: one draw per seed and axis, the same for every measurement
    // (counter) of that seed.  Stream (seed, axis, 0); the noise uses draws >= 1, so they never
    // collide (and at counter 0, as in the datasets, the values are those of the per-draw model).
    const double bias = g.bias_max_rad_s * (2.0 * render::HashUniform(seed, static_cast<std::uint64_t>(i), 0) - 1.0);
    // Box–Muller, truncated at 3σ (resampled: the bound of the error model must hold).
    double n = 0.0;
    for (std::uint64_t draw = 1;; draw += 2) {
      const double u1 = render::HashUniform(seed, c, draw), u2 = render::HashUniform(seed, c, draw + 1);
      n = std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
      if (std::abs(n) <= 3.0) break;
    }
    out[i] += bias + g.noise_sigma_rad_s * n;
  }
  return out;
}

Vec3 MrpNearest(const Mat3& dcm, const Vec3& sigma_ref) {
  const Vec3 s = dynamics::DcmToMrp(dcm);
  const Vec3 sh = dynamics::MrpShadow(s);
  return (s - sigma_ref).norm() <= (sh - sigma_ref).norm() ? s : sh;
}

PerceptionMap::PerceptionMap(const Scenario& scenario, PoseNet net) : scenario_(scenario), net_(std::move(net)) {}

Mat3 PerceptionMap::AttitudeFromPose(const RelativePose& est, double t) const {
  const Mat3 dcm_HN = dynamics::CircularHillDcm(scenario_.orbit, t);
  const Mat3 dcm_TN = dynamics::MrpToDcm(scenario_.target.sigma_TH) * dcm_HN;
  const Vec3 r_TB_N = -(dcm_HN.transpose() * dynamics::MakeHcwOrbit(scenario_).Position(t));
  return TriadAttitude(est, dcm_TN, r_TB_N);
}

Vec6 PerceptionMap::Measure(const render::Image& image, double t, const Vec3& omega_meas_B,
                            const Vec3& sigma_ref) const {
  return MeasureBatch({&image}, {t}, {omega_meas_B}, {sigma_ref}).front();
}

std::vector<Vec6> PerceptionMap::MeasureBatch(const std::vector<const render::Image*>& images,
                                              const std::vector<double>& t, const std::vector<Vec3>& omega_meas_B,
                                              const std::vector<Vec3>& sigma_ref) const {
  if (t.size() != images.size() || omega_meas_B.size() != images.size() || sigma_ref.size() != images.size()) {
    throw std::invalid_argument("PerceptionMap::MeasureBatch: images, t, omega and sigma_ref differ in length");
  }
  const std::vector<RelativePose> poses = net_.Predict(images);
  std::vector<Vec6> out(images.size());
  for (size_t i = 0; i < images.size(); ++i) {
    out[i] << MrpNearest(AttitudeFromPose(poses[i], t[i]), sigma_ref[i]), omega_meas_B[i];
  }
  return out;
}

}  // namespace rcvs::perception
