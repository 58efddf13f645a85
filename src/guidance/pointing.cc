#include "guidance/pointing.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <mutex>
#include <string>

#include "dynamics/mrp.h"
#include "dynamics/truth.h"
#include "guidance/controller.h"

namespace rcvs::guidance {

namespace {
Mat3 Value(const dynamics::JetMat3& m) {
  Mat3 v;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) v(r, c) = m[r][c].v;
  return v;
}
Mat3 Deriv1(const dynamics::JetMat3& m) {
  Mat3 v;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) v(r, c) = m[r][c].d;
  return v;
}
Mat3 Deriv2(const dynamics::JetMat3& m) {
  Mat3 v;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) v(r, c) = m[r][c].dd;
  return v;
}

// Principal-rotation DCM [C] = cosθ I + (1 − cosθ) ââᵀ − sinθ [ã]   ([1] Eq. 3.72).
dynamics::JetMat3 PrvDcm(const Vec3& a, dynamics::Jet theta) {
  const dynamics::Jet c = cos(theta), s = sin(theta);
  const dynamics::Jet one_c = dynamics::Jet(1.0) - c;
  const Mat3 at = Skew(a);
  dynamics::JetMat3 m{};
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k) m[r][k] = (r == k ? c : dynamics::Jet(0.0)) + one_c * (a[r] * a[k]) - s * at(r, k);
  return m;
}
}  // namespace

ReferenceState ReferenceFromDcmJet(const dynamics::JetMat3& dcm) {
  ReferenceState ref;
  const Mat3 C = Value(dcm), Cd = Deriv1(dcm), Cdd = Deriv2(dcm);
  ref.dcm_RN = C;
  ref.sigma_RN = dynamics::DcmToMrp(C);
  ref.omega_RN_R = Unskew(-Cd * C.transpose());
  ref.omegaDot_RN_R = Unskew(-Cdd * C.transpose() - Cd * Cd.transpose());
  return ref;
}

PointingGuidance::PointingGuidance(const Scenario& s) : PointingGuidance(s, PlanSlew(s).slew_time_s) {}

PointingGuidance::PointingGuidance(const Scenario& s, double slew_time_s)
    : s_(s), hcw_(dynamics::MakeHcwOrbit(s)), k_H_(s.guidance.roll_reference_H.normalized()),
      slew_time_s_(slew_time_s) {
  const double phi = s.initial.offset_direction_deg * kDegToRad;
  axis_P_ = Vec3(0.0, std::cos(phi), std::sin(phi));
  theta0_ = s.initial.pointing_error_deg * kDegToRad;
}

double ReferencePeakTorque(const Scenario& s, double slew_time_s) {
  const PointingGuidance g(s, slew_time_s);
  // The feed-forward alone: on the reference σ_BR = 0, ω_BR = 0, so the law's feedback is zero.
  const TrackingLaw law(s.ego.inertia_kg_m2, {s.controller.K_Nm, s.controller.P_Nms, s.constraints.u_max_Nm});
  const long n = std::lround(s.horizon.duration_s / s.horizon.output_step_s);
  double peak = 0.0;
  for (long k = 0; k <= n; ++k) {
    const ReferenceState ref = g.Reference(static_cast<double>(k) * s.horizon.output_step_s);
    peak = std::max(peak, law.UnclippedTorque(ref.sigma_RN, ref.omega_RN_R, ref).cwiseAbs().maxCoeff());
  }
  return peak;
}

namespace {
SlewPlan ComputeSlewPlan(const Scenario& s) {
  SlewPlan p;
  const auto& gd = s.guidance;
  p.requested_s = p.slew_time_s = gd.slew_time_s;
  p.budget_Nm = gd.nominal_torque_share * s.constraints.u_max_Nm;
  p.requested_peak_Nm = p.peak_Nm = ReferencePeakTorque(s, gd.slew_time_s);
  const double t_max = gd.slew_time_max_fraction * s.horizon.duration_s;
  // T_s = 0 tracks the on-target frame (no slew to lengthen); a slew already at or beyond the
  // range's end is the user's.
  if (p.within_budget() || !(gd.slew_time_s > 0.0) || !(t_max > gd.slew_time_s)) return p;
  const double peak_max = ReferencePeakTorque(s, t_max);
  if (peak_max > p.budget_Nm) {  // none in range meets the budget: the least peak of the range
    p.slew_time_s = t_max;
    p.peak_Nm = peak_max;
    return p;
  }
  // The slew's torque falls with T_s (the septic's acceleration scales as 1/T_s²): bisection to
  // 0.05 s, the shortest slew on a 0.1 s grid that meets the budget (t_max when none shorter does).
  double lo = gd.slew_time_s, hi = t_max, peak_hi = peak_max;
  while (hi - lo > 0.05) {
    const double mid = 0.5 * (lo + hi), pk = ReferencePeakTorque(s, mid);
    if (pk <= p.budget_Nm) {
      hi = mid;
      peak_hi = pk;
    } else {
      lo = mid;
    }
  }
  const double grid = std::ceil(hi * 10.0 - 1e-9) / 10.0;
  const double peak_grid = grid < t_max ? ReferencePeakTorque(s, grid) : peak_max;
  if (grid < t_max && peak_grid <= p.budget_Nm) {
    p.slew_time_s = grid;
    p.peak_Nm = peak_grid;
  } else {
    p.slew_time_s = hi;
    p.peak_Nm = peak_hi;
  }
  return p;
}
}  // namespace

SlewPlan PlanSlew(const Scenario& s) {
  // The plan depends on these sections only (the feed-forward does not depend on [controller]
  // gains: on the reference the feedback term is zero); a run builds many PointingGuidance of one
  // scenario.
  std::string key;
  for (const char* sec : {"orbit", "relative_orbit", "ego", "horizon", "constraints", "initial", "guidance"})
    key += SectionToToml(s, sec);
  static std::mutex m;
  static std::map<std::string, SlewPlan> memo;
  {
    const std::lock_guard<std::mutex> lock(m);
    if (auto it = memo.find(key); it != memo.end()) return it->second;
  }
  const SlewPlan p = ComputeSlewPlan(s);
  const std::lock_guard<std::mutex> lock(m);
  if (memo.size() > 64) memo.clear();
  memo.emplace(key, p);
  return p;
}

dynamics::JetMat3 PointingGuidance::OnTargetDcmJet(double t) const {
  const dynamics::JetVec3 r = hcw_.PositionJet(t);
  const dynamics::JetVec3 l = dynamics::Normalized(dynamics::JetVec3{-r[0], -r[1], -r[2]});  // target relative to ego, in H
  const dynamics::JetVec3 k{dynamics::Jet(k_H_.x()), dynamics::Jet(k_H_.y()), dynamics::Jet(k_H_.z())};
  const dynamics::JetVec3 y = dynamics::Normalized(dynamics::Cross(k, l));
  const dynamics::JetVec3 z = dynamics::Cross(l, y);
  const dynamics::JetMat3 dcm_PH{l, y, z};
  return dynamics::MatMul(dcm_PH, dynamics::CircularHillDcmJet(s_.orbit, t));
}

Vec3 PointingGuidance::LineOfSightN(double t) const {
  const Vec3 l_H = -hcw_.Position(t).normalized();
  return dynamics::CircularHillDcm(s_.orbit, t).transpose() * l_H;
}

ReferenceState PointingGuidance::OnTarget(double t) const { return ReferenceFromDcmJet(OnTargetDcmJet(t)); }

ReferenceState PointingGuidance::Reference(double t) const {
  const double Ts = slew_time_s_;
  if (!(Ts > 0.0)) return OnTarget(t);
  dynamics::Jet tau(t / Ts, 1.0 / Ts, 0.0);
  dynamics::Jet shape;
  if (tau.v <= 0.0) {
    shape = dynamics::Jet(0.0);
  } else if (tau.v >= 1.0) {
    shape = dynamics::Jet(1.0);
  } else {
    // s(τ) = 35τ⁴ − 84τ⁵ + 70τ⁶ − 20τ⁷: rate, acceleration and jerk vanish at both ends.
    const dynamics::Jet t2 = tau * tau, t3 = t2 * tau, t4 = t2 * t2;
    shape = t4 * (dynamics::Jet(35.0) - tau * 84.0 + t2 * 70.0 - t3 * 20.0);
  }
  const dynamics::Jet theta = (dynamics::Jet(1.0) - shape) * theta0_;
  return ReferenceFromDcmJet(dynamics::MatMul(PrvDcm(axis_P_, theta), OnTargetDcmJet(t)));
}

Vec3 PointingGuidance::InitialSigmaBN() const {
  const Mat3 dcm_PN = Value(OnTargetDcmJet(0.0));
  const Mat3 dcm_BP = Value(PrvDcm(axis_P_, dynamics::Jet(theta0_)));
  return dynamics::DcmToMrp(dcm_BP * dcm_PN);
}

Vec3 PointingGuidance::InitialOmegaBN_B() const {
  const ReferenceState ref = Reference(0.0);
  const Mat3 dcm_BR = dynamics::MrpToDcm(InitialSigmaBN()) * ref.dcm_RN.transpose();
  return dcm_BR * ref.omega_RN_R + s_.initial.omega_BR_B_rad_s;
}

double PointingGuidance::PointingErrorDeg(const Vec3& sigma_BN, double t) const {
  const Vec3 boresight_N = dynamics::MrpToDcm(sigma_BN).transpose() * Vec3::UnitX();
  const double c = std::clamp(boresight_N.dot(LineOfSightN(t)), -1.0, 1.0);
  // atan2 of |cross| and dot keeps precision for small angles.
  return std::atan2(boresight_N.cross(LineOfSightN(t)).norm(), c) * kRadToDeg;
}

double PointingGuidance::MinRollReferenceAngleDeg(double duration_s, double step_s) const {
  double best = 180.0;
  for (double t = 0.0; t <= duration_s + 1e-9; t += step_s) {
    const Vec3 l_H = -hcw_.Position(t).normalized();
    const double ang = std::acos(std::clamp(std::abs(l_H.dot(k_H_)), 0.0, 1.0)) * kRadToDeg;
    best = std::min(best, ang);
  }
  return best;
}

}  // namespace rcvs::guidance
