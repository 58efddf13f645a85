#include "verify/verify_record.h"

#include <cmath>

#include "core/error.h"
#include "core/json_io.h"
#include "core/stage_runner.h"
#include "errormodel/error_profile.h"

namespace rcvs::verify {

using nlohmann::json;

namespace {

// ---- the writer ------------------------------------------------------------------------------

constexpr const char* kGammaStatement =
    "gamma_used is the rigorous remainder bound (docs/theory.md, Rigorous gamma), recomputed by the provenance check; "
    "gamma_sampled, the maximum over random samples of E_Q(t), is a lower bound of the same supremum and must not "
    "exceed it";
constexpr const char* kTerminalStatement =
    "every state in E_Q(tf) points the boresight within certified_bound_deg of the target (docs/theory.md, Certified "
    "terminal pointing bound)";
constexpr const char* kProvenanceStatement =
    "every constant funnel.json records (settings, Q_max, R_max, the error profile's s and l per interval and channel, "
    "the sampled-data hold's constants and widened bound, the rigorous gamma, eps, s_q, R, beta, q_lo, nu, ctrl_shrink, "
    "A, the fixed gain K) equals the value recomputed from the scenario, nominal.csv and the error profile (relative "
    "1e-9; Q_max, an SDP optimum, 1e-6), and Q_bound <= Q_max";
constexpr const char* kCalibrationNote =
    "the calibration holds for measurements drawn like S2 (docs/dataset.md), not for the closed loop's states, and the "
    "in-loop measurements of one run are not independent: compared, not implied; not a certificate condition";
constexpr const char* kRobustnessStatement =
    "funnel: the largest c (1 % bisection, at most 8) for which this funnel, its gain and gamma still prove the "
    "certificate with every perception bound (s, l per channel) multiplied by c, multipliers re-chosen per interval "
    "and accepted by the vertex proof; design: the largest c (5 %) for which the final Q-problem (the same state "
    "bound, gamma, mu, decay rate) is still feasible and its funnel passes the vertex check (docs/theory.md § "
    "Robustness margin); 0: not computed (the certificate failed)";
constexpr const char* kSampledStatement =
    "proved for measurements at most control_period_s apart, each held until the next: u(t) = u_nom(t) + K(t) y_k "
    "(docs/theory.md § Sampled-data feedback)";
constexpr const char* kContinuousStatement =
    "proved for continuous-time feedback; the campaigns' sampled loops are not covered";
constexpr const char* kNoFailingFactor = "none up to 8";
constexpr const char* kCertifiedLaw = "certified u = u_nom + K(t) y";
constexpr const char* kBaselineLaw = "uncertified nominal tracking law on the estimate";

json Percentiles(double median, double p95, double max) { return {{"median", median}, {"p95", p95}, {"max", max}}; }

json CalibrationToJson(const CalibrationInLoopRecord& c) {
  return {{"alpha", c.alpha},
          {"delta", c.delta},
          {"n", c.n},
          {"allowed_exceedances", c.allowed_exceedances},
          {"factor", c.factor},
          {"measurements_per_run", c.measurements_per_run},
          {"per_run_bound", c.per_run_bound},
          {"measured_exceedances", c.measured_exceedances},
          {"measurements", c.measurements},
          {"measured_fraction", c.measured_fraction},
          {"clopper_pearson_upper", c.clopper_pearson_upper},
          {"note", kCalibrationNote}};
}

json PerceptionToJson(const PerceptionErrorStats& e) {
  json j = {{"measurements", e.measurements},
            {"max_error_scaled", e.max_error_scaled},
            {"max_error_over_bound", e.max_error_over_bound},
            {"t_max_over_bound", e.t_max_over_bound},
            {"run_max_over_bound", e.run_max_over_bound},
            {"fraction_within_bound", e.fraction_within_bound},
            {"within_every_bound", e.within_every_bound},
            {"attitude_error_deg", Percentiles(e.attitude_error_median_deg, e.attitude_error_p95_deg, e.attitude_error_max_deg)},
            {"rate_error_max_rad_s", e.rate_error_max_rad_s},
            {"seconds", e.seconds}};
  json ch;
  for (int k = 0; k < errormodel::kNumErrorChannels; ++k) {
    ch[errormodel::ErrorChannelName(k)] = {{"fraction_within_bound", e.channel_fraction_within_bound[k]},
                                           {"max_error_over_bound", e.channel_max_error_over_bound[k]}};
  }
  j["channels"] = ch;
  return j;
}

json CampaignToJson(const MonteCarloResult& c) {
  const Vec3& w = c.max_rate_axis_rad_s;
  json j = {{"runs", c.runs},
            {"fraction_in_funnel", c.fraction_in_funnel},
            {"fraction_control_in_Rmax", c.fraction_control_in_Rmax},
            {"worst_max_V", c.worst_max_V},
            {"worst_max_control", c.worst_max_control},
            {"max_torque_Nm", c.max_torque_Nm},
            {"max_rate_rad_s", c.max_rate_rad_s},
            {"max_off_boresight_deg", c.max_off_boresight_deg},
            {"max_time_outside_fov_margin_s", c.max_outside_fov_s},
            {"runs_outside_fov_margin", c.runs_outside_fov},
            {"max_rate_axis_rad_s", {w[0], w[1], w[2]}},
            {"runs_above_rate_limit", c.runs_above_rate_limit},
            {"max_fov_constraint", c.max_fov_constraint},
            {"runs_leaving_fov", c.runs_leaving_fov},
            {"certified_law", c.certified_law},
            {"law", c.certified_law ? kCertifiedLaw : kBaselineLaw},
            {"terminal_pointing_error_deg",
             Percentiles(c.terminal_error_median_deg, c.terminal_error_p95_deg, c.terminal_error_max_deg)},
            {"control_rate_hz", c.control_rate_hz},
            {"wall_time_s", c.seconds},
            {"failures", c.failures}};
  if (c.perception.measurements > 0) j["perception_error"] = PerceptionToJson(c.perception);
  return j;
}

json MarginToJson(const RobustnessMargin& m) {
  return {{"factor", m.factor},
          {"failing_factor", std::isfinite(m.failing) ? json(m.failing) : json(kNoFailingFactor)},
          {"limit", m.limit},
          {"evaluations", m.evaluations},
          {"seconds", m.seconds}};
}

// ---- the reader ------------------------------------------------------------------------------

// A number, or null where the writer records a value that is not finite (the text of ±∞ is
// null): `if_null` then.  A record not yet written may hold the infinity itself.
double NumberOr(const json& o, const std::string& key, const std::string& w, double if_null) {
  const json& v = JsonMember(o, key, w);
  if (v.is_null()) return if_null;
  if (v.is_number() && std::isinf(v.get<double>())) return v.get<double>();
  return JsonNumber(o, key, w);
}
int Int(const json& o, const std::string& key, const std::string& w) { return static_cast<int>(JsonInteger(o, key, w)); }
std::vector<std::string> Strings(const json& o, const std::string& key, const std::string& w) {
  const json& a = JsonArray(o, key, w);
  std::vector<std::string> out;
  for (size_t i = 0; i < a.size(); ++i) {
    if (!a[i].is_string()) throw InputError(JsonFieldName(w, key) + "[" + std::to_string(i) + "]: not a string");
    out.push_back(a[i].get<std::string>());
  }
  return out;
}
void Percentiles(const json& o, const std::string& key, const std::string& w, double* median, double* p95, double* max) {
  const json& p = JsonObject(o, key, w);
  const std::string wp = JsonFieldName(w, key);
  *median = JsonNumber(p, "median", wp);
  *p95 = JsonNumber(p, "p95", wp);
  *max = JsonNumber(p, "max", wp);
}

DenseCheckResult DenseFromJson(const json& j, const std::string& w) {
  DenseCheckResult d;
  d.points = Int(j, "points", w);
  d.holds = JsonBool(j, "holds", w);
  const json& conds = JsonArray(j, "conditions", w);
  for (size_t i = 0; i < conds.size(); ++i) {
    const std::string wc = JsonFieldName(w, "conditions") + "[" + std::to_string(i) + "]";
    if (!conds[i].is_object()) throw InputError(wc + ": not an object");
    ConditionCheck c;
    c.name = JsonString(conds[i], "name", wc);
    c.worst = NumberOr(conds[i], "worst", wc, INFINITY);
    c.t_worst = JsonNumber(conds[i], "t_worst", wc);
    c.tolerance = JsonNumber(conds[i], "tolerance", wc);
    c.holds = JsonBool(conds[i], "holds", wc);
    c.required = JsonBool(conds[i], "required", wc);
    d.conditions.push_back(c);
  }
  return d;
}

GammaCheckResult GammaFromJson(const json& j, const std::string& w) {
  GammaCheckResult g;
  g.gamma_used = JsonNumbers(j, "gamma_used", w);
  g.gamma_sampled = JsonNumbers(j, "gamma_sampled", w);
  g.min_margin = NumberOr(j, "min_relative_margin", w, INFINITY);
  g.conservatism_median = JsonNumber(j, "conservatism_median", w);
  g.conservatism_max = JsonNumber(j, "conservatism_max", w);
  JsonString(j, "statement", w);
  g.k_bar = JsonNumber(j, "gamma_e_used", w);
  g.max_gain_scaled = JsonNumber(j, "max_gain_scaled", w);
  g.holds = JsonBool(j, "holds", w);
  g.seconds = JsonNumber(j, "seconds", w);
  return g;
}

CalibrationInLoopRecord CalibrationFromJson(const json& j, const std::string& w) {
  CalibrationInLoopRecord c;
  c.alpha = JsonNumber(j, "alpha", w);
  c.delta = JsonNumber(j, "delta", w);
  c.n = Int(j, "n", w);
  c.allowed_exceedances = Int(j, "allowed_exceedances", w);
  c.factor = JsonNumber(j, "factor", w);
  c.measurements_per_run = Int(j, "measurements_per_run", w);
  c.per_run_bound = JsonNumber(j, "per_run_bound", w);
  c.measured_exceedances = JsonInteger(j, "measured_exceedances", w);
  c.measurements = JsonInteger(j, "measurements", w);
  c.measured_fraction = JsonNumber(j, "measured_fraction", w);
  c.clopper_pearson_upper = JsonNumber(j, "clopper_pearson_upper", w);
  JsonString(j, "note", w);
  return c;
}

PerceptionErrorStats PerceptionFromJson(const json& j, const std::string& w) {
  PerceptionErrorStats e;
  e.measurements = JsonInteger(j, "measurements", w);
  e.max_error_scaled = JsonNumber(j, "max_error_scaled", w);
  e.max_error_over_bound = JsonNumber(j, "max_error_over_bound", w);
  e.t_max_over_bound = JsonNumber(j, "t_max_over_bound", w);
  e.run_max_over_bound = Int(j, "run_max_over_bound", w);
  e.fraction_within_bound = JsonNumber(j, "fraction_within_bound", w);
  e.within_every_bound = JsonInteger(j, "within_every_bound", w);
  Percentiles(j, "attitude_error_deg", w, &e.attitude_error_median_deg, &e.attitude_error_p95_deg, &e.attitude_error_max_deg);
  e.rate_error_max_rad_s = JsonNumber(j, "rate_error_max_rad_s", w);
  e.seconds = JsonNumber(j, "seconds", w);
  const json& ch = JsonObject(j, "channels", w);
  const std::string wc = JsonFieldName(w, "channels");
  for (int k = 0; k < errormodel::kNumErrorChannels; ++k) {
    const json& c = JsonObject(ch, errormodel::ErrorChannelName(k), wc);
    const std::string wk = JsonFieldName(wc, errormodel::ErrorChannelName(k));
    e.channel_fraction_within_bound[k] = JsonNumber(c, "fraction_within_bound", wk);
    e.channel_max_error_over_bound[k] = JsonNumber(c, "max_error_over_bound", wk);
  }
  return e;
}

MonteCarloResult CampaignFromJson(const std::string& name, const json& j, const std::string& w) {
  MonteCarloResult c;
  c.campaign = name;
  c.runs = Int(j, "runs", w);
  c.fraction_in_funnel = JsonNumber(j, "fraction_in_funnel", w);
  c.fraction_control_in_Rmax = JsonNumber(j, "fraction_control_in_Rmax", w);
  c.worst_max_V = JsonNumber(j, "worst_max_V", w);
  c.worst_max_control = JsonNumber(j, "worst_max_control", w);
  c.max_torque_Nm = JsonNumber(j, "max_torque_Nm", w);
  c.max_rate_rad_s = JsonNumber(j, "max_rate_rad_s", w);
  c.max_off_boresight_deg = JsonNumber(j, "max_off_boresight_deg", w);
  c.max_outside_fov_s = JsonNumber(j, "max_time_outside_fov_margin_s", w);
  c.runs_outside_fov = Int(j, "runs_outside_fov_margin", w);
  const std::vector<double> axis = JsonNumbers(j, "max_rate_axis_rad_s", w);
  if (axis.size() != 3) throw InputError(JsonFieldName(w, "max_rate_axis_rad_s") + ": expected 3 numbers");
  c.max_rate_axis_rad_s = Vec3(axis[0], axis[1], axis[2]);
  c.runs_above_rate_limit = Int(j, "runs_above_rate_limit", w);
  c.max_fov_constraint = NumberOr(j, "max_fov_constraint", w, -INFINITY);
  c.runs_leaving_fov = Int(j, "runs_leaving_fov", w);
  c.certified_law = JsonBool(j, "certified_law", w);
  JsonString(j, "law", w);
  Percentiles(j, "terminal_pointing_error_deg", w, &c.terminal_error_median_deg, &c.terminal_error_p95_deg,
              &c.terminal_error_max_deg);
  c.control_rate_hz = JsonNumber(j, "control_rate_hz", w);
  c.seconds = JsonNumber(j, "wall_time_s", w);
  c.failures = Strings(j, "failures", w);
  if (j.contains("perception_error")) {
    c.perception = PerceptionFromJson(JsonObject(j, "perception_error", w), JsonFieldName(w, "perception_error"));
  }
  return c;
}

RobustnessMargin MarginFromJson(const json& j, const std::string& w) {
  RobustnessMargin m;
  m.factor = JsonNumber(j, "factor", w);
  const json& failing = JsonMember(j, "failing_factor", w);
  if (failing.is_string() && failing.get<std::string>() == kNoFailingFactor) {
    m.failing = INFINITY;
  } else if (failing.is_number()) {
    m.failing = JsonNumber(j, "failing_factor", w);
  } else {
    throw InputError(JsonFieldName(w, "failing_factor") + ": not a number or \"" + kNoFailingFactor + "\"");
  }
  m.limit = JsonString(j, "limit", w);
  m.evaluations = Int(j, "evaluations", w);
  m.seconds = JsonNumber(j, "seconds", w);
  return m;
}

SampledDataRecord SampledDataFromJson(const json& j, const std::string& w) {
  SampledDataRecord s;
  s.control_period_s = JsonNumber(j, "control_period_s", w);
  s.model_period_s = JsonNumber(j, "model_period_s", w);
  s.vision_period_s = JsonNumber(j, "vision_period_s", w);
  s.c1_max = JsonNumber(j, "c1_max", w);
  JsonString(j, "statement", w);
  if (j.contains("widening")) {
    const json& wj = JsonObject(j, "widening", w);
    const std::string ww = JsonFieldName(w, "widening");
    s.widening_s.emplace();
    s.widening_l.emplace();
    for (int c = 0; c < errormodel::kNumErrorChannels; ++c) {
      const json& cj = JsonObject(wj, errormodel::ErrorChannelName(c), ww);
      const std::string wc = JsonFieldName(ww, errormodel::ErrorChannelName(c));
      (*s.widening_s)[c] = JsonNumber(cj, "s_max", wc);
      (*s.widening_l)[c] = JsonNumber(cj, "l_max", wc);
    }
  }
  return s;
}

ProvenanceCheck ProvenanceFromJson(const json& j, const std::string& w) {
  ProvenanceCheck p;
  p.holds = JsonBool(j, "holds", w);
  p.compared = Int(j, "compared", w);
  p.max_relative_deviation = JsonNumber(j, "max_relative_deviation", w);
  p.mismatches = Strings(j, "mismatches", w);
  p.bound_outside_qmax = JsonNumber(j, "bound_outside_qmax", w);
  JsonString(j, "statement", w);
  p.seconds = JsonNumber(j, "seconds", w);
  return p;
}

funnel::TerminalPointingBound TerminalFromJson(const json& j, const std::string& w) {
  funnel::TerminalPointingBound b;
  b.bound_deg = JsonNumber(j, "certified_bound_deg", w);
  b.first_order_deg = JsonNumber(j, "first_order_deg", w);
  b.nominal_error_deg = JsonNumber(j, "nominal_error_deg", w);
  b.max_sigma_dev = JsonNumber(j, "max_sigma_deviation", w);
  b.max_rate_dev_rad_s = JsonNumber(j, "certified_rate_error_rad_s", w);
  JsonString(j, "statement", w);
  return b;
}

}  // namespace

const MonteCarloResult* VerifyRecord::Campaign(const std::string& name) const {
  for (const auto& c : campaigns) {
    if (c.campaign == name) return &c;
  }
  return nullptr;
}

json MonteCarloToJson(const VerifyRecord& r) {
  json mc = json::object();
  for (const auto& c : r.campaigns) mc[c.campaign] = CampaignToJson(c);
  if (r.vision_calibration && mc.contains("vision") && mc["vision"].contains("perception_error")) {
    mc["vision"]["perception_error"]["calibration"] = CalibrationToJson(*r.vision_calibration);
  }
  return mc;
}

json VerifyToJson(const VerifyRecord& r) {
  json j;
  j["format"] = "rcvs.verify/2";
  j["certified"] = r.certified;
  json conds = json::array();
  for (const auto& c : r.dense_check.conditions) {
    conds.push_back({{"name", c.name}, {"worst", c.worst}, {"t_worst", c.t_worst}, {"tolerance", c.tolerance},
                     {"holds", c.holds}, {"required", c.required}});
  }
  j["dense_check"] = {{"points", r.dense_check.points}, {"holds", r.dense_check.holds}, {"conditions", conds}};
  const GammaCheckResult& g = r.gamma_check;
  j["gamma_check"] = {{"gamma_used", g.gamma_used},
                      {"gamma_sampled", g.gamma_sampled},
                      {"min_relative_margin", g.min_margin},
                      {"conservatism_median", g.conservatism_median},
                      {"conservatism_max", g.conservatism_max},
                      {"statement", kGammaStatement},
                      {"gamma_e_used", g.k_bar},
                      {"max_gain_scaled", g.max_gain_scaled},
                      {"holds", g.holds},
                      {"seconds", g.seconds}};
  j["monte_carlo"] = MonteCarloToJson(r);
  const funnel::TerminalPointingBound& tp = r.terminal_pointing;
  j["terminal_pointing"] = {{"certified_bound_deg", tp.bound_deg},
                            {"first_order_deg", tp.first_order_deg},
                            {"nominal_error_deg", tp.nominal_error_deg},
                            {"max_sigma_deviation", tp.max_sigma_dev},
                            {"certified_rate_error_rad_s", tp.max_rate_dev_rad_s},
                            {"statement", kTerminalStatement}};
  const ProvenanceCheck& p = r.provenance;
  j["provenance"] = {{"holds", p.holds},
                     {"compared", p.compared},
                     {"max_relative_deviation", p.max_relative_deviation},
                     {"mismatches", p.mismatches},
                     {"bound_outside_qmax", p.bound_outside_qmax},
                     {"statement", kProvenanceStatement},
                     {"seconds", p.seconds}};
  j["nonlinearity_channel"] = r.nonlinearity_channel;
  j["robustness"] = {{"funnel", MarginToJson(r.robustness_funnel)},
                     {"design", MarginToJson(r.robustness_design)},
                     {"statement", kRobustnessStatement}};
  j["control_period_s"] = r.control_period_s;
  j["funnel_json_hash"] = r.funnel_hash;
  const SampledDataRecord& sd = r.sampled_data;
  j["sampled_data"] = {{"control_period_s", sd.control_period_s},
                       {"model_period_s", sd.model_period_s},
                       {"vision_period_s", sd.vision_period_s},
                       {"c1_max", sd.c1_max},
                       {"statement", sd.control_period_s > 0.0 ? kSampledStatement : kContinuousStatement}};
  if (sd.widening_s && sd.widening_l) {
    for (int c = 0; c < errormodel::kNumErrorChannels; ++c) {
      j["sampled_data"]["widening"][errormodel::ErrorChannelName(c)] = {{"s_max", (*sd.widening_s)[c]},
                                                                        {"l_max", (*sd.widening_l)[c]}};
    }
  }
  if (r.flight_calibration) j["flight_calibration"] = FlightCalibrationToJson(*r.flight_calibration);
  j["passed"] = r.passed;
  j["ranks"] = r.ranks;
  return j;
}

VerifyRecord VerifyRecordFromJson(const json& j, const std::string& src) {
  if (!j.is_object()) throw InputError(JsonFieldName(src, "format") + ": missing (the file is not a JSON object)");
  VerifyRecord v;
  v.path = src;
  RequireFormat(j, "rcvs.verify/2", src);
  v.certified = JsonBool(j, "certified", src);
  v.passed = j.contains("passed") ? JsonBool(j, "passed", src) : v.certified;
  v.ranks = j.contains("ranks") ? Int(j, "ranks", src) : 1;
  const json& mc = JsonObject(j, "monte_carlo", src);
  const std::string wm = JsonFieldName(src, "monte_carlo");
  for (const auto& [name, campaign] : mc.items()) {
    const std::string wc = JsonFieldName(wm, name);
    JsonObject(mc, name, wm);
    v.campaigns.push_back(CampaignFromJson(name, campaign, wc));
    if (campaign.contains("perception_error") && campaign["perception_error"].contains("calibration")) {
      if (name != "vision") throw InputError(JsonFieldName(wc, "perception_error.calibration") + ": only the vision campaign has one");
      const std::string wp = JsonFieldName(wc, "perception_error");
      v.vision_calibration = CalibrationFromJson(JsonObject(campaign["perception_error"], "calibration", wp),
                                                 JsonFieldName(wp, "calibration"));
    }
  }
  v.dense_check = DenseFromJson(JsonObject(j, "dense_check", src), JsonFieldName(src, "dense_check"));
  v.gamma_check = GammaFromJson(JsonObject(j, "gamma_check", src), JsonFieldName(src, "gamma_check"));
  v.terminal_pointing = TerminalFromJson(JsonObject(j, "terminal_pointing", src), JsonFieldName(src, "terminal_pointing"));
  v.provenance = ProvenanceFromJson(JsonObject(j, "provenance", src), JsonFieldName(src, "provenance"));
  v.nonlinearity_channel = JsonString(j, "nonlinearity_channel", src);
  const json& rob = JsonObject(j, "robustness", src);
  const std::string wr = JsonFieldName(src, "robustness");
  v.robustness_funnel = MarginFromJson(JsonObject(rob, "funnel", wr), JsonFieldName(wr, "funnel"));
  v.robustness_design = MarginFromJson(JsonObject(rob, "design", wr), JsonFieldName(wr, "design"));
  JsonString(rob, "statement", wr);
  v.control_period_s = JsonNumber(j, "control_period_s", src);
  v.sampled_data = SampledDataFromJson(JsonObject(j, "sampled_data", src), JsonFieldName(src, "sampled_data"));
  if (j.contains("funnel_json_hash")) v.funnel_hash = JsonString(j, "funnel_json_hash", src);
  if (j.contains("flight_calibration")) {
    v.flight_calibration =
        FlightCalibrationFromJson(JsonObject(j, "flight_calibration", src), JsonFieldName(src, "flight_calibration"));
  }
  return v;
}

bool JudgedFunnel(const VerifyRecord& record, const std::filesystem::path& funnel_json) {
  return !record.funnel_hash.empty() && record.funnel_hash == HashFile(funnel_json);
}

VerifyRecord ReadVerifyRecord(const std::filesystem::path& path) {
  return VerifyRecordFromJson(ReadJsonFile(path, "verify"), path.string());
}

}  // namespace rcvs::verify
