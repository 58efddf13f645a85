// The composed perception map p (paper Eqs. 4, 7): image (+ gyro) → state estimate
// x̂ = [σ̂_BN; ω̂_BN_B], so that y = x̂ − x̄(t) = η + e.  docs/perception.md § Composed perception
// map p.
//
// Attitude.  The CNN estimates the target's pose in the camera frame, r̂_TB_C and dcm_CT^.  With
// the target's attitude dcm_TN(t) and the relative position r_TB_N(t) known (the target's
// attitude is held in the Hill frame, the relative orbit is the passive HCW solution;
// docs/frames.md), the ego attitude follows by TRIAD:
//   primary   b1 = r̂_TB_C / |r̂_TB_C|            ↔  n1 = r_TB_N / |r_TB_N|   (line of sight)
//   secondary b2 = dcm_CT^ a                     ↔  n2 = dcm_TNᵀ a,
// with a the target axis most perpendicular to the line of sight.  The line of sight is what the
// image measures best (the CNN's direction error is ~0.01°, its attitude error ~0.2°), so TRIAD
// keeps it exactly and takes only the roll about it from dcm_CT^.
//
// Rate.  A modelled rate gyro (spacecraft carry one): ω̂ = ω + b + n, the bias b uniform in
// [−b_max, b_max] per axis and constant for one sensor (seed), the noise n Gaussian with
// standard deviation σ_g truncated at 3σ_g and new at every measurement (counter) — both bounded,
// as the error model requires.  Draws are counter-based (seed, counter).
#pragma once

#include <cstdint>
#include <vector>

#include "core/scenario.h"
#include "core/types.h"
#include "perception/pose_net.h"

namespace rcvs::perception {

/// dcm_BN from the CNN's relative pose by TRIAD (above).  Throws std::invalid_argument if the
/// line of sight is zero.
Mat3 TriadAttitude(const RelativePose& estimate, const Mat3& dcm_TN, const Vec3& r_TB_N);

/// ω̂ of the gyro model above for the true rate ω; `counter` identifies the measurement.
Vec3 GyroMeasurement(const GyroConfig& gyro, const Vec3& omega_BN_B, std::uint64_t seed, std::uint64_t counter);

/// The MRP of dcm in the set (short or shadow) nearest to sigma_ref, so that σ̂ − σ̄ is a small
/// deviation even where σ̄ is near the |σ| = 1 switching surface.
Vec3 MrpNearest(const Mat3& dcm, const Vec3& sigma_ref);

/// p: images at times t (with the gyro's ω̂) → x̂.  Holds the CNN; thread-compatible.
class PerceptionMap {
 public:
  PerceptionMap(const Scenario& scenario, PoseNet net);

  /// x̂ = [σ̂_BN; ω̂_BN_B] for one image taken at t; σ̂ in the MRP set nearest sigma_ref.
  [[nodiscard]] Vec6 Measure(const render::Image& image, double t, const Vec3& omega_meas_B,
                             const Vec3& sigma_ref) const;
  /// Batched (the CNN runs in chunks of 64).
  [[nodiscard]] std::vector<Vec6> MeasureBatch(const std::vector<const render::Image*>& images,
                                               const std::vector<double>& t, const std::vector<Vec3>& omega_meas_B,
                                               const std::vector<Vec3>& sigma_ref) const;
  /// The attitude from a pose estimate at t (TRIAD with the known geometry at t).
  [[nodiscard]] Mat3 AttitudeFromPose(const RelativePose& estimate, double t) const;

  const PoseNet& net() const { return net_; }

 private:
  Scenario scenario_;
  PoseNet net_;
};

}  // namespace rcvs::perception
