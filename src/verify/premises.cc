#include "verify/premises.h"

#include "core/io.h"
#include "errormodel/error_profile.h"
#include "verify/verify.h"

namespace rcvs::verify {

namespace {
std::string Num(double v) { return FormatShort(v, 6); }

std::string Vec3Text(const Vec3& v) { return "[" + Num(v.x()) + ", " + Num(v.y()) + ", " + Num(v.z()) + "]"; }

std::string DiagOrFull(const Mat3& J) {
  const bool diag = J(0, 1) == 0.0 && J(0, 2) == 0.0 && J(1, 2) == 0.0 && J(1, 0) == 0.0 && J(2, 0) == 0.0 && J(2, 1) == 0.0;
  if (diag) return "diag" + Vec3Text(J.diagonal());
  return "[" + Vec3Text(J.row(0).transpose()) + ", " + Vec3Text(J.row(1).transpose()) + ", " + Vec3Text(J.row(2).transpose()) + "]";
}
}  // namespace

std::vector<Premise> CertificatePremises(const Scenario& s, const VerifyRecord& r, const errormodel::ErrorProfile& errors) {
  std::vector<Premise> out;
  const auto& syn = s.synthesis;
  const UncertaintyConfig& u = s.uncertainty;
  // The real world within [uncertainty] is a bounded term of the proof (docs/theory.md § The real
  // world in the proof); beyond it, assumed.
  out.push_back({"dynamics",
                 "the attitude follows Eq. 57 with the true inertia within uncertainty.inertia_fraction of ego.inertia_kg_m2 "
                 "(relatively: (1 - f) J0 <= J <= (1 + f) J0), the gravity-gradient torque of the orbit" +
                     std::string(u.gravity_gradient ? "" : " left out (uncertainty.gravity_gradient = false)") +
                     " and every other environmental torque at most uncertainty.torque_residual_Nm, and each wheel "
                     "applying (1 + s_i) u_i + b_i with |s_i| <= uncertainty.actuator_scale and |b_i| <= "
                     "uncertainty.actuator_bias_Nm: each is a bounded disturbance of the proof; no saturation within "
                     "u_max",
                 "proved",
                 {{"ego.inertia_kg_m2", DiagOrFull(s.ego.inertia_kg_m2)},
                  {"uncertainty.inertia_fraction", Num(u.inertia_fraction)},
                  {"uncertainty.gravity_gradient", u.gravity_gradient ? "true" : "false"},
                  {"uncertainty.torque_residual_Nm", Num(u.torque_residual_Nm)},
                  {"uncertainty.actuator_scale", Num(u.actuator_scale)},
                  {"uncertainty.actuator_bias_Nm", Num(u.actuator_bias_Nm)},
                  {"constraints.u_max_Nm", Num(s.constraints.u_max_Nm)}}});
  out.push_back({"line_of_sight",
                 "the target's direction is the one the nominal was computed with (the HCW relative orbit of "
                 "[relative_orbit] about the circular orbit of [orbit]; the funnel is about the attitude only; the "
                 "campaigns fly orbit.truth_model)",
                 "assumed",
                 {{"orbit.altitude_m", Num(s.orbit.altitude_m)}, {"orbit.truth_model", std::string(EnumName(s.orbit.truth_model))}}});
  out.push_back({"timing",
                 "the first frame exposed at t0 and applied at once; after it camera frames at most h apart and at "
                 "every node time, each applied at most uncertainty.latency_s after its exposure, at most "
                 "uncertainty.dropped_frames lost in a row (the law applies the last frame received, propagated "
                 "from its exposure by the certificate's linear closed loop): the oldest measurement applied is (k + 1) h "
                 "+ latency, proved in the sampled-data hold",
                 "proved",
                 {{"synthesis.control_period_s", Num(r.control_period_s)},
                  {"uncertainty.latency_s", Num(u.latency_s)},
                  {"uncertainty.dropped_frames", std::to_string(u.dropped_frames)},
                  {"verify.vision_rate_hz", Num(s.verify.vision_rate_hz)}}});
  out.push_back({"start", "the initial state lies in E_Q(t0)", "assumed",
                 {{"initial.pointing_error_deg", Num(s.initial.pointing_error_deg)}}});
  const std::array<double, 4> m = syn.BoundMargins();
  const std::vector<std::pair<std::string, std::string>> margins = {{"synthesis.error_margin", Num(syn.error_margin)},
                                                                    {"synthesis.margin_scalar", Num(m[0])},
                                                                    {"synthesis.margin_roll", Num(m[1])},
                                                                    {"synthesis.margin_line_of_sight", Num(m[2])},
                                                                    {"synthesis.margin_rate", Num(m[3])}};
  const std::string bound =
      "at every frame the estimate's error (the gyro's rate included) is within the bound: the scalar bound and each "
      "channel's (roll, line of sight, rate) s(t)|D eta| + l(t), times error_margin and its margin";
  if (errors.calibration) {
    // The calibration error_model.json records (the stage that wrote it read [errmodel]).
    std::vector<std::pair<std::string, std::string>> set = {{"errmodel.alpha", Num(errors.calibration->alpha)},
                                                            {"errmodel.delta", Num(errors.calibration->delta)}};
    set.insert(set.end(), margins.begin(), margins.end());
    out.push_back({"perception",
                   bound + " — calibrated per measurement on the held-out S2 samples (probability <= alpha of "
                           "exceeding it for a measurement drawn like S2, with confidence 1 - delta), not for a "
                           "flight's frames",
                   "calibrated", set});
  } else {
    std::vector<std::pair<std::string, std::string>> set = {{"synthetic_error.s0", Num(s.synthetic_error.s0)},
                                                            {"synthetic_error.l0", Num(s.synthetic_error.l0)}};
    set.insert(set.end(), margins.begin(), margins.end());
    out.push_back({"perception", bound + " — a synthetic profile, not calibrated on images", "assumed", set});
  }
  // The field of view: the border-plane proof is required, so a verdict that holds has it; the
  // CNN's bound presupposes the target in the image, so the perception premise rests on it too.
  bool fov_proved = false;
  for (const auto& c : r.dense_check.conditions)
    if (c.name == kFieldOfViewProvedCondition) fov_proved = c.holds;
  const std::string fov = fov_proved ? "proved" : "not proved";
  out.push_back({"field_of_view",
                 "the target within constraints.fov_margin_deg inside the image border for every t and every state "
                 "of E_Q(t) (proved against the image's four border planes, docs/theory.md § State limits for every "
                 "t; with lens distortion the planes bound a box inside the distorted border), hence in the image "
                 "the CNN's bound was calibrated on",
                 fov,
                 {{"constraints.fov_margin_deg", Num(s.constraints.fov_margin_deg)}, {"camera.fov_deg", Num(s.camera.fov_deg)}}});
  if (r.flight_calibration) {
    const FlightCalibration& f = *r.flight_calibration;
    out.push_back({"flights",
                   "per flight only: a real flight is a draw of the calibration flights' simulated world (Eq. 57, the "
                   "renderer and its noise, the gyro model) from D0, and the flights are independent",
                   "assumed",
                   {{"verify.flight_start", f.start},
                    {"verify.flight_runs", std::to_string(f.flights)},
                    {"verify.flight_alpha", Num(f.alpha)},
                    {"verify.flight_delta", Num(f.delta)}}});
  }
  return out;
}

nlohmann::json PremisesToJson(const std::vector<Premise>& premises) {
  nlohmann::json a = nlohmann::json::array();
  for (const Premise& p : premises) {
    nlohmann::json settings = nlohmann::json::object();
    for (const auto& [k, v] : p.settings) settings[k] = v;
    a.push_back({{"name", p.name}, {"statement", p.statement}, {"status", p.status}, {"settings", settings}});
  }
  return a;
}

}  // namespace rcvs::verify
