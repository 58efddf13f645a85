// The nominal trajectory {x̄(t), ū(t)} (stage "nominal", docs/nominal.md): the ego's attitude under
// the tracking law, the relative orbit from the closed-form HCW solution, sampled every
// horizon.output_step_s, and its nominal.csv form.
#pragma once

#include <filesystem>

#include <string>
#include <vector>

#include "core/io.h"
#include "core/scenario.h"
#include "core/types.h"

namespace rcvs::guidance {

struct NominalSample {
  double t = 0.0;                     ///< [s]
  Vec3 r_BT_H = Vec3::Zero();         ///< [m] ego relative to target, Hill frame
  Vec3 rPrime_BT_H = Vec3::Zero();    ///< [m/s]
  Vec3 sigma_BN = Vec3::Zero();       ///< [-]
  Vec3 omega_BN_B = Vec3::Zero();     ///< [rad/s]
  Vec3 u_B = Vec3::Zero();            ///< [N·m]
  double pointing_error_deg = 0.0;    ///< [deg] boresight to target
  Vec3 sigma_RN = Vec3::Zero();       ///< [-] guidance reference
  Vec3 omega_RN_R = Vec3::Zero();     ///< [rad/s]
  Vec3 sigma_PN = Vec3::Zero();       ///< [-] on-target pointing frame

  Vec6 AttitudeState() const {
    Vec6 x;
    x << sigma_BN, omega_BN_B;
    return x;
  }
};

struct NominalTrajectory {
  std::vector<NominalSample> samples;
};

struct NominalSummary {
  double time_within_0p1deg_s = -1.0;  ///< [s] from then on the error stays < 0.1° (−1: never)
  double final_pointing_error_deg = -1.0;
  double max_pointing_error_deg = -1.0;
  double peak_torque_Nm = -1.0;        ///< max_i,t |u_i|
  double peak_rate_rad_s = -1.0;       ///< max_i,t |ω_BN_B,i|
  double min_range_m = -1.0;
  bool saturated = false;              ///< the torque clip was active somewhere
  bool passed = false;
  std::string message;                 ///< why it failed, or "ok"
};

/// x̄(t), ū(t) at any t in [t0, tf] from the rows of a nominal trajectory: σ, ω by cubic Hermite
/// interpolation using ẋ = f(x̄, ū) (Eq. 57) at each row (error O(h⁴)); u linearly.
class NominalInterpolator {
 public:
  NominalInterpolator(const NominalTrajectory& traj, const Mat3& inertia);
  Vec6 State(double t) const;   ///< [σ_BN; ω_BN_B]
  Vec3 Torque(double t) const;  ///< ū_B [N·m]
  /// d/dt of State(t): the derivative of the cubic Hermite, which is not f(x̄, ū) between the rows
  /// (their difference is the interpolation defect the remainder bound accounts for).
  Vec6 StateRate(double t) const;
  double t0() const { return t_.front(); }
  double tf() const { return t_.back(); }
  /// The rows' times [s] (x̄ is one cubic per row segment, ū one line).
  const std::vector<double>& row_times() const { return t_; }

  /// Per component, bounds on x̄(t) over [t_a, t_b]: lo ≤ x̄_i(t) ≤ hi for every t there.  Each
  /// row segment overlapping [t_a, t_b] contributes its cubic's four Bernstein control points
  /// (CubicHermiteBernstein); a cubic lies in the convex hull of its control points.  Rigorous
  /// for the interpolant, at most the whole segment wider than the interval (a superset of t).
  void StateBounds(double t_a, double t_b, Vec6* lo, Vec6* hi) const;
  /// max over t in [t_a, t_b] of |ū_i(t)| per axis, exactly: ū is linear between rows, so its
  /// extremes are at the rows inside and at t_a, t_b.
  Vec3 MaxAbsTorque(double t_a, double t_b) const;
  /// The row segments k ([row_times()[k], row_times()[k+1]]) that overlap [t_a, t_b] with positive length.
  std::vector<size_t> SegmentsOverlapping(double t_a, double t_b) const;
  /// The Bernstein control points of row segment k, [row_times()[k], row_times()[k+1]]
  /// (CubicHermiteBernstein): x̄(t) lies in their convex hull there.
  Eigen::Matrix<double, 6, 4> SegmentControlPoints(size_t k) const;

 private:
  size_t Segment(double t, double* tau) const;
  std::vector<double> t_;
  std::vector<Vec6> x_, xdot_;
  std::vector<Vec3> u_;
};

/// The Bernstein control points of the cubic Hermite on a segment of length h with end values
/// p0, p1 and end derivatives v0, v1: (p0, p0 + h v0/3, p1 − h v1/3, p1) (column c: point c).
/// The cubic is Σ_c b_c,3(τ) point_c, so it lies in their convex hull for τ ∈ [0, 1].
Eigen::Matrix<double, 6, 4> CubicHermiteBernstein(const Vec6& p0, const Vec6& v0, const Vec6& p1, const Vec6& v1,
                                                   double h);

/// Simulates the nominal (RK4, horizon.integration_step_s; MRP shadow switching).  Throws
/// InputError if the scenario's geometry is unusable (ego passes through the target, line of
/// sight along the roll reference axis).
NominalTrajectory SimulateNominal(const Scenario& s);

NominalSummary SummarizeNominal(const Scenario& s, const NominalTrajectory& traj);

/// nominal.csv (docs/nominal.md § Inputs & outputs): the 16 required columns, then
/// pointing_error_deg, sigma_RN_*, omega_RN_R_*, sigma_PN_*.
CsvTable NominalToCsv(const NominalTrajectory& traj);
/// The table's trajectory; InputError naming `source` when a required column is missing, there
/// are fewer than two rows or t does not increase.
NominalTrajectory NominalFromCsv(const CsvTable& table, const std::string& source);
/// nominal.csv at `path`, the one reader of the file (InputError naming it when it is missing,
/// saying that `rcvs nominal` writes it, or when it is malformed).
NominalTrajectory ReadNominalCsv(const std::filesystem::path& path);
/// Writes nominal.csv at `path` atomically (a temporary name, then renamed).
void WriteNominalCsv(const std::filesystem::path& path, const NominalTrajectory& traj);

}  // namespace rcvs::guidance
