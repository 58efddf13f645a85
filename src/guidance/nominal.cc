#include "guidance/nominal.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <stdexcept>

#include "camera/fov.h"
#include "core/error.h"
#include "core/io.h"
#include "dynamics/attitude.h"
#include "dynamics/integrator.h"
#include "dynamics/mrp.h"
#include "guidance/controller.h"
#include "guidance/pointing.h"
#include "core/interp.h"

namespace rcvs::guidance {

namespace {
const std::vector<std::string> kRequiredColumns = {
    "t",          "r_H_x",      "r_H_y",      "r_H_z",        "v_H_x",        "v_H_y",
    "v_H_z",      "sigma_BN_1", "sigma_BN_2", "sigma_BN_3",   "omega_BN_B_1", "omega_BN_B_2",
    "omega_BN_B_3", "u_B_1",    "u_B_2",      "u_B_3"};
const std::vector<std::string> kExtraColumns = {
    "pointing_error_deg", "sigma_RN_1", "sigma_RN_2",   "sigma_RN_3", "omega_RN_R_1",
    "omega_RN_R_2",       "omega_RN_R_3", "sigma_PN_1", "sigma_PN_2", "sigma_PN_3"};
}  // namespace

NominalTrajectory SimulateNominal(const Scenario& s) {
  const PointingGuidance guidance(s);
  const dynamics::RigidBody body(s.ego.inertia_kg_m2);
  const TrackingLaw law(s.ego.inertia_kg_m2, {s.controller.K_Nm, s.controller.P_Nms, s.constraints.u_max_Nm});
  const double T = s.horizon.duration_s, h = s.horizon.integration_step_s, dt_out = s.horizon.output_step_s;

  // Geometry checks over the horizon: the line of sight must exist and not be along the roll axis.
  double min_range = INFINITY, t_min_range = 0.0;
  for (double t = 0.0; t <= T + 1e-9; t += 0.1 * dt_out) {
    const double r = guidance.orbit().Position(t).norm();
    if (r < min_range) {
      min_range = r;
      t_min_range = t;
    }
  }
  if (min_range < 1.0) {
    throw InputError("relative_orbit: the ego passes within " + FormatFull(min_range) + " m of the target at t = " +
                     FormatFull(t_min_range) + " s; the line of sight is undefined (change rho_* or alpha_*)");
  }
  const double roll_angle = guidance.MinRollReferenceAngleDeg(T, 0.1 * dt_out);
  if (roll_angle < 5.0) {
    throw InputError("guidance.roll_reference_H: the line of sight comes within " + FormatFull(roll_angle) +
                     " deg of the roll reference axis (need >= 5 deg); choose another axis");
  }

  // Continuous-time feedback: the law is evaluated at every RK4 stage.
  auto f = [&](double t, const Vec6& x) {
    const Vec3 u = law.Torque(x.head<3>(), x.tail<3>(), guidance.Reference(t));
    return body.AttitudeRhs(x, u);
  };
  auto shadow = [](Vec6& x) { x.head<3>() = dynamics::MrpToShortSet(x.head<3>()); };

  Vec6 x;
  x << guidance.InitialSigmaBN(), guidance.InitialOmegaBN_B();
  const long n_out = std::lround(T / dt_out);
  const long sub = std::lround(dt_out / h);
  NominalTrajectory traj;
  traj.samples.reserve(static_cast<size_t>(n_out + 1));
  for (long k = 0; k <= n_out; ++k) {
    const double t = static_cast<double>(k) * dt_out;
    if (k > 0) {
      const double t_prev = static_cast<double>(k - 1) * dt_out;
      for (long j = 0; j < sub; ++j) {
        const double tj = t_prev + static_cast<double>(j) * h;
        x = dynamics::Rk4Step(f, tj, x, h);
        shadow(x);
      }
    }
    const ReferenceState ref = guidance.Reference(t);
    NominalSample smp;
    smp.t = t;
    smp.r_BT_H = guidance.orbit().Position(t);
    smp.rPrime_BT_H = guidance.orbit().Velocity(t);
    smp.sigma_BN = x.head<3>();
    smp.omega_BN_B = x.tail<3>();
    smp.u_B = law.Torque(smp.sigma_BN, smp.omega_BN_B, ref);
    smp.pointing_error_deg = guidance.PointingErrorDeg(smp.sigma_BN, t);
    smp.sigma_RN = ref.sigma_RN;
    smp.omega_RN_R = ref.omega_RN_R;
    smp.sigma_PN = guidance.OnTarget(t).sigma_RN;
    traj.samples.push_back(smp);
  }
  return traj;
}

NominalSummary SummarizeNominal(const Scenario& s, const NominalTrajectory& traj) {
  NominalSummary sum;
  const PointingGuidance guidance(s);
  const TrackingLaw law(s.ego.inertia_kg_m2, {s.controller.K_Nm, s.controller.P_Nms, s.constraints.u_max_Nm});
  double peak_u = 0.0, peak_w = 0.0, max_err = 0.0, min_range = INFINITY;
  double last_above = -1.0;
  bool saturated = false;
  for (const auto& smp : traj.samples) {
    peak_u = std::max(peak_u, smp.u_B.cwiseAbs().maxCoeff());
    peak_w = std::max(peak_w, smp.omega_BN_B.cwiseAbs().maxCoeff());
    max_err = std::max(max_err, smp.pointing_error_deg);
    min_range = std::min(min_range, smp.r_BT_H.norm());
    if (smp.pointing_error_deg >= 0.1) last_above = smp.t;
    const Vec3 raw = law.UnclippedTorque(smp.sigma_BN, smp.omega_BN_B, guidance.Reference(smp.t));
    if (raw.cwiseAbs().maxCoeff() > s.constraints.u_max_Nm) saturated = true;
  }
  sum.peak_torque_Nm = peak_u;
  sum.peak_rate_rad_s = peak_w;
  sum.max_pointing_error_deg = max_err;
  sum.min_range_m = min_range;
  sum.saturated = saturated;
  sum.final_pointing_error_deg = traj.samples.back().pointing_error_deg;
  const bool settles = traj.samples.back().pointing_error_deg < 0.1;
  if (settles) {
    sum.time_within_0p1deg_s = last_above < 0.0 ? 0.0 : last_above + s.horizon.output_step_s;
  }
  // The cone every direction of which the camera sees with the margin, lens distortion included
  // (the one the certificate proves, camera/fov.h).
  const double fov_limit = camera::FovConeHalfAngleDeg(s.camera, s.constraints.fov_margin_deg);
  std::string msg;
  const SlewPlan plan = PlanSlew(s);
  if (plan.peak_Nm > s.constraints.u_max_Nm && plan.slew_time_s > 0.0) {
    // The honest "no" of docs/nominal.md § Torque budget: the slew itself, at the slowest the
    // budget may choose, needs more than the wheel.
    msg = "the nominal slew alone needs " + FormatShort(plan.peak_Nm) + " N m against constraints.u_max_Nm = " +
          FormatShort(s.constraints.u_max_Nm) + " (" + FormatShort(100.0 * (plan.peak_Nm / s.constraints.u_max_Nm - 1.0)) +
          " % over) with the slowest slew in range, T_s = " + FormatShort(plan.slew_time_s) +
          " s (guidance.slew_time_max_fraction x horizon.duration_s): no room for the feedback; a longer horizon, a "
          "smaller initial.pointing_error_deg or a stronger wheel";
  } else if (peak_u > s.constraints.u_max_Nm * (1 + 1e-12)) {
    msg = "peak torque " + FormatFull(peak_u) + " N m exceeds constraints.u_max_Nm";
  } else if (peak_w > s.constraints.omega_max_rad_s) {
    msg = "peak body rate " + FormatFull(peak_w) + " rad/s exceeds constraints.omega_max_rad_s = " +
          FormatFull(s.constraints.omega_max_rad_s) + " (lengthen guidance.slew_time_s or lower the gains)";
  } else if (max_err > fov_limit) {
    msg = "the target leaves the usable field of view (pointing error " + FormatFull(max_err) + " deg > " +
          FormatFull(fov_limit) + " deg)";
  } else if (!(sum.final_pointing_error_deg < s.guidance.settle_tolerance_deg)) {
    msg = "final pointing error " + FormatFull(sum.final_pointing_error_deg) +
          " deg is not below guidance.settle_tolerance_deg = " + FormatFull(s.guidance.settle_tolerance_deg);
  }
  sum.passed = msg.empty();
  sum.message = msg.empty() ? "ok" : msg;
  return sum;
}

NominalInterpolator::NominalInterpolator(const NominalTrajectory& traj, const Mat3& inertia) {
  const dynamics::RigidBody body(inertia);
  for (size_t k = 0; k < traj.samples.size(); ++k) {
    const auto& smp = traj.samples[k];
    if (k > 0 && !(smp.t > t_.back())) throw InputError("nominal: time column is not increasing at row " + std::to_string(k + 2));
    if (k > 0 && (smp.sigma_BN - x_.back().head<3>()).norm() > 0.5) {
      throw InputError("nominal: the MRP switches to its shadow set at t = " + FormatFull(smp.t) +
                       " s; the funnel needs a nominal that stays in one MRP set (change orbit.raan_deg or the initial attitude)");
    }
    t_.push_back(smp.t);
    x_.push_back(smp.AttitudeState());
    xdot_.push_back(body.AttitudeRhs(smp.AttitudeState(), smp.u_B));
    u_.push_back(smp.u_B);
  }
  if (t_.size() < 2) throw InputError("nominal: needs at least 2 rows");
}

size_t NominalInterpolator::Segment(double t, double* tau) const {
  if (t < t_.front() - 1e-9 || t > t_.back() + 1e-9) {
    throw std::invalid_argument("NominalInterpolator: t = " + FormatFull(t) + " is outside [" + FormatFull(t_.front()) +
                                ", " + FormatFull(t_.back()) + "]");
  }
  size_t k = static_cast<size_t>(std::upper_bound(t_.begin(), t_.end(), t) - t_.begin());
  k = std::clamp<size_t>(k, 1, t_.size() - 1) - 1;
  *tau = std::clamp((t - t_[k]) / (t_[k + 1] - t_[k]), 0.0, 1.0);
  return k;
}

Vec6 NominalInterpolator::State(double t) const {
  double s;
  const size_t k = Segment(t, &s);
  const double h = t_[k + 1] - t_[k];
  const double s2 = s * s, s3 = s2 * s;
  const double h00 = 2 * s3 - 3 * s2 + 1, h10 = s3 - 2 * s2 + s, h01 = -2 * s3 + 3 * s2, h11 = s3 - s2;
  return h00 * x_[k] + h10 * h * xdot_[k] + h01 * x_[k + 1] + h11 * h * xdot_[k + 1];
}

Vec6 NominalInterpolator::StateRate(double t) const {
  double s;
  const size_t k = Segment(t, &s);
  const double h = t_[k + 1] - t_[k];
  const double s2 = s * s;
  const double d00 = 6 * s2 - 6 * s, d10 = 3 * s2 - 4 * s + 1, d01 = -6 * s2 + 6 * s, d11 = 3 * s2 - 2 * s;
  return (d00 * x_[k] + d01 * x_[k + 1]) / h + d10 * xdot_[k] + d11 * xdot_[k + 1];
}

Eigen::Matrix<double, 6, 4> CubicHermiteBernstein(const Vec6& p0, const Vec6& v0, const Vec6& p1, const Vec6& v1,
                                                   double h) {
  // Hermite basis in Bernstein form: h00 = b0 + b1, h10 = b1/3, h01 = b2 + b3, h11 = −b2/3.
  Eigen::Matrix<double, 6, 4> c;
  c.col(0) = p0;
  c.col(1) = p0 + h * v0 / 3.0;
  c.col(2) = p1 - h * v1 / 3.0;
  c.col(3) = p1;
  return c;
}

void NominalInterpolator::StateBounds(double t_a, double t_b, Vec6* lo, Vec6* hi) const {
  *lo = *hi = State(t_a);
  const Vec6 xb = State(t_b);
  *lo = lo->cwiseMin(xb);
  *hi = hi->cwiseMax(xb);
  for (const size_t k : SegmentsOverlapping(t_a, t_b)) {
    const auto c = SegmentControlPoints(k);
    *lo = lo->cwiseMin(c.rowwise().minCoeff());
    *hi = hi->cwiseMax(c.rowwise().maxCoeff());
  }
}

std::vector<size_t> NominalInterpolator::SegmentsOverlapping(double t_a, double t_b) const {
  std::vector<size_t> out;
  for (size_t k = 0; k + 1 < t_.size(); ++k)
    if (t_[k + 1] > t_a && t_[k] < t_b) out.push_back(k);  // overlap of positive length
  return out;
}

Eigen::Matrix<double, 6, 4> NominalInterpolator::SegmentControlPoints(size_t k) const {
  if (k + 1 >= t_.size()) throw std::out_of_range("NominalInterpolator::SegmentControlPoints: no segment " + std::to_string(k));
  return CubicHermiteBernstein(x_[k], xdot_[k], x_[k + 1], xdot_[k + 1], t_[k + 1] - t_[k]);
}

Vec3 NominalInterpolator::MaxAbsTorque(double t_a, double t_b) const {
  Vec3 m = Torque(t_a).cwiseAbs().cwiseMax(Torque(t_b).cwiseAbs());
  for (size_t k = 0; k < t_.size(); ++k)
    if (t_[k] > t_a && t_[k] < t_b) m = m.cwiseMax(u_[k].cwiseAbs());
  return m;
}

Vec3 NominalInterpolator::Torque(double t) const {
  double s;
  const size_t k = Segment(t, &s);
  return FirstOrderHold(u_[k], u_[k + 1], s);
}

CsvTable NominalToCsv(const NominalTrajectory& traj) {
  CsvTable t;
  t.header = kRequiredColumns;
  t.header.insert(t.header.end(), kExtraColumns.begin(), kExtraColumns.end());
  for (const auto& s : traj.samples) {
    std::vector<double> row = {s.t};
    auto push = [&](const Vec3& v) { row.insert(row.end(), {v.x(), v.y(), v.z()}); };
    push(s.r_BT_H);
    push(s.rPrime_BT_H);
    push(s.sigma_BN);
    push(s.omega_BN_B);
    push(s.u_B);
    row.push_back(s.pointing_error_deg);
    push(s.sigma_RN);
    push(s.omega_RN_R);
    push(s.sigma_PN);
    t.rows.push_back(std::move(row));
  }
  return t;
}

NominalTrajectory NominalFromCsv(const CsvTable& table, const std::string& source) {
  std::vector<int> idx;
  for (const auto& c : kRequiredColumns) idx.push_back(table.Column(c, source));
  std::vector<int> extra;
  for (const auto& c : kExtraColumns) {
    int j = -1;
    for (size_t i = 0; i < table.header.size(); ++i)
      if (table.header[i] == c) j = static_cast<int>(i);
    extra.push_back(j);
  }
  NominalTrajectory traj;
  for (const auto& row : table.rows) {
    auto v3 = [&](int a) { return Vec3(row[idx[a]], row[idx[a + 1]], row[idx[a + 2]]); };
    auto e3 = [&](int a) {
      return extra[a] < 0 ? Vec3(Vec3::Zero()) : Vec3(row[extra[a]], row[extra[a + 1]], row[extra[a + 2]]);
    };
    NominalSample s;
    s.t = row[idx[0]];
    s.r_BT_H = v3(1);
    s.rPrime_BT_H = v3(4);
    s.sigma_BN = v3(7);
    s.omega_BN_B = v3(10);
    s.u_B = v3(13);
    s.pointing_error_deg = extra[0] < 0 ? 0.0 : row[extra[0]];
    s.sigma_RN = e3(1);
    s.omega_RN_R = e3(4);
    s.sigma_PN = e3(7);
    traj.samples.push_back(s);
  }
  if (traj.samples.size() < 2) throw InputError(source + ": needs at least 2 rows");
  for (size_t k = 1; k < traj.samples.size(); ++k) {
    if (!(traj.samples[k].t > traj.samples[k - 1].t)) {
      throw InputError(source + ": data row " + std::to_string(k + 1) + ": column 't' = " + FormatFull(traj.samples[k].t) +
                       " does not increase (previous row " + FormatFull(traj.samples[k - 1].t) + ")");
    }
  }
  return traj;
}

NominalTrajectory ReadNominalCsv(const std::filesystem::path& path) {
  if (!std::filesystem::exists(path)) {
    throw InputError(path.string() + ": missing (written by `rcvs nominal`; run it first)");
  }
  return NominalFromCsv(ParseCsv(ReadFile(path, "nominal.csv"), path.string()), path.string());
}

void WriteNominalCsv(const std::filesystem::path& path, const NominalTrajectory& traj) {
  WriteFileAtomic(path, [&](std::ostream& os) { WriteCsv(os, NominalToCsv(traj)); });
}

}  // namespace rcvs::guidance
