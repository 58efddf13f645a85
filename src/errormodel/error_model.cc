#include "errormodel/error_model.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "core/error.h"
#include "core/io.h"
#include "core/json_io.h"
#include "errormodel/calibration.h"

namespace rcvs::errormodel {


AffineBound TightestAffineBound(const std::vector<double>& a, const std::vector<double>& b, double rho_ref) {
  if (a.size() != b.size()) throw std::invalid_argument("TightestAffineBound: a and b differ in length");
  if (a.empty()) return {};
  // f(s) = s·ρ_ref + max(0, max_i (b_i − s a_i)) is convex and piecewise linear in s, so its
  // minimum over s ≥ 0 is at s = 0, where two of the lines b_i − s a_i cross, or where one
  // crosses zero: try every such s.
  auto offset = [&](double s) {
    double l = 0.0;
    for (size_t i = 0; i < a.size(); ++i) l = std::max(l, b[i] - s * a[i]);
    return l;
  };
  AffineBound best{0.0, offset(0.0)};
  double best_f = best.l;
  auto consider = [&](double s) {
    if (!(s > 0.0) || !std::isfinite(s)) return;
    const double l = offset(s), f = s * rho_ref + l;
    if (f < best_f) {
      best_f = f;
      best = {s, l};
    }
  };
  for (size_t i = 0; i < a.size(); ++i) {
    if (a[i] > 0.0) consider(b[i] / a[i]);
    for (size_t j = i + 1; j < a.size(); ++j) {
      if (a[i] != a[j]) consider((b[i] - b[j]) / (a[i] - a[j]));
    }
  }
  return best;
}

namespace {
// The channel fits: the scalar construction of BuildErrorModel applied to ‖P_c ẽ‖.
void FitChannels(ErrorProfile* p, const std::vector<ErrorSample>& nominal, const std::vector<ErrorSample>& slope,
                 const ErrorModelOptions& opt) {
  const size_t n = p->t.size();
  p->channels.assign(kNumErrorChannels, ChannelProfile{std::vector<double>(n, 0.0), std::vector<double>(n, 0.0)});
  for (int c = 0; c < kNumErrorChannels; ++c) {
    const int r0 = ErrorChannelFirstRow(c), nc = ErrorChannelSize(c);
    auto proj = [&](const Vec6& e, int stamp) -> double {
      return (ErrorChannelBasis(p->sigma_nom[stamp]) * e).segment(r0, nc).norm();
    };
    auto& ch = p->channels[c];
    if (opt.method == ErrorModelMethod::kLipschitz) {
      std::vector<double> max_slope(n, 0.0);
      for (const auto& smp : slope) {
        const ErrorSample& d = nominal[smp.stamp];
        const double dx = (smp.eta - d.eta).norm();
        if (dx <= 0.0 || dx < opt.slope_min_radius * opt.r) continue;
        max_slope[smp.stamp] = std::max(max_slope[smp.stamp], proj(smp.e - d.e, smp.stamp) / dx);
      }
      for (size_t k = 0; k < n; ++k) {
        ch.s[k] = opt.slope_safety * max_slope[k];
        ch.l[k] = opt.r * ch.s[k] + proj(nominal[k].e, static_cast<int>(k));
      }
      continue;
    }
    std::vector<std::vector<double>> a(n), b(n);
    for (size_t k = 0; k < n; ++k) {
      a[k].push_back(nominal[k].eta.norm());
      b[k].push_back(proj(nominal[k].e, static_cast<int>(k)));
    }
    for (const auto& smp : slope) {
      a[smp.stamp].push_back(smp.eta.norm());
      b[smp.stamp].push_back(proj(smp.e, smp.stamp));
    }
    for (size_t k = 0; k < n; ++k) {
      const AffineBound fit = TightestAffineBound(a[k], b[k], opt.envelope_weight * opt.r);
      ch.s[k] = opt.slope_safety * fit.s;
      ch.l[k] = opt.slope_safety * fit.l;
    }
  }
}
}  // namespace

ErrorProfile BuildErrorModel(const std::vector<double>& stamps, const std::vector<ErrorSample>& nominal,
                             const std::vector<ErrorSample>& slope, const ErrorModelOptions& opt,
                             const std::vector<Vec3>& sigma_nom) {
  const size_t n = stamps.size();
  if (nominal.size() != n) throw std::invalid_argument("BuildErrorModel: one nominal (S0) sample per stamp is required");
  ErrorProfile p;
  p.source = "learned";
  p.r = opt.r;
  p.t = stamps;
  p.gamma.assign(n, 0.0);
  p.s.assign(n, 0.0);
  for (size_t k = 0; k < n; ++k) {
    if (nominal[k].stamp != static_cast<int>(k)) throw std::invalid_argument("BuildErrorModel: nominal samples must be in stamp order");
    p.gamma[k] = nominal[k].e.norm();
  }
  std::vector<double> max_slope(n, 0.0);
  for (const auto& smp : slope) {
    if (smp.stamp < 0 || smp.stamp >= static_cast<int>(n)) throw std::invalid_argument("BuildErrorModel: stamp out of range");
    const ErrorSample& d = nominal[smp.stamp];
    const double dx = (smp.eta - d.eta).norm();
    // Slopes only from the shell: a tiny deviation measures noise / ‖δx‖, not a slope.
    if (dx <= 0.0 || dx < opt.slope_min_radius * opt.r) continue;
    max_slope[smp.stamp] = std::max(max_slope[smp.stamp], (smp.e - d.e).norm() / dx);
  }
  p.l.assign(n, 0.0);
  if (!sigma_nom.empty()) {
    if (sigma_nom.size() != n) throw std::invalid_argument("BuildErrorModel: one sigma_nom per stamp is required");
    p.sigma_nom = sigma_nom;
    FitChannels(&p, nominal, slope, opt);
  }
  if (opt.method == ErrorModelMethod::kLipschitz) {
    for (size_t k = 0; k < n; ++k) {
      p.s[k] = opt.slope_safety * max_slope[k];
      p.l[k] = opt.r * p.s[k] + p.gamma[k];
    }
    return p;
  }
  std::vector<std::vector<double>> a(n), b(n);
  for (size_t k = 0; k < n; ++k) {
    a[k].push_back(nominal[k].eta.norm());
    b[k].push_back(nominal[k].e.norm());
  }
  for (const auto& smp : slope) {
    a[smp.stamp].push_back(smp.eta.norm());
    b[smp.stamp].push_back(smp.e.norm());
  }
  for (size_t k = 0; k < n; ++k) {
    const AffineBound fit = TightestAffineBound(a[k], b[k], opt.envelope_weight * opt.r);
    p.s[k] = opt.slope_safety * fit.s;
    p.l[k] = opt.slope_safety * fit.l;
  }
  return p;
}

CoverageReport Coverage(const ErrorProfile& p, const std::vector<ErrorSample>& held) {
  CoverageReport c;
  if (!p.channels.empty()) c.channel_covered.assign(kNumErrorChannels, 0);
  for (const auto& smp : held) {
    for (size_t ch = 0; ch < c.channel_covered.size(); ++ch) {
      const int r0 = ErrorChannelFirstRow(static_cast<int>(ch)), nc = ErrorChannelSize(static_cast<int>(ch));
      const double ec = (ErrorChannelBasis(p.sigma_nom.at(smp.stamp)) * smp.e).segment(r0, nc).norm();
      c.channel_covered[ch] += ec <= p.channels[ch].s.at(smp.stamp) * smp.eta.norm() + p.channels[ch].l.at(smp.stamp);
    }
    const double bound = p.s.at(smp.stamp) * smp.eta.norm() + p.l.at(smp.stamp);
    const double err = smp.e.norm();
    ++c.samples;
    if (err <= bound) {
      ++c.covered;
    } else {
      c.violations.push_back("stamp " + std::to_string(smp.stamp) + " (t = " + std::to_string(p.t[smp.stamp]) +
                             " s): |e| = " + std::to_string(err) + " > s|eta| + l = " + std::to_string(bound));
    }
  }
  c.fraction = c.samples ? static_cast<double>(c.covered) / c.samples : 0.0;
  return c;
}

nlohmann::json ErrorModelToJson(const ErrorProfile& p, const CoverageReport& c, const ErrorModelOptions& opt) {
  nlohmann::json j;
  j["format"] = "rcvs.error_model/1";
  j["coordinates"] = "scaled: norms are |D v| with D = diag(1/sigma_s I, 1/omega_s I) of the synthesis";
  j["method"] = ErrorModelMethodName(opt.method);
  j["r"] = p.r;
  j["slope_safety"] = opt.slope_safety;
  if (opt.method == ErrorModelMethod::kEnvelope) j["envelope_weight"] = opt.envelope_weight;
  nlohmann::json st = nlohmann::json::array();
  for (size_t k = 0; k < p.t.size(); ++k) st.push_back({{"t", p.t[k]}, {"s", p.s[k]}, {"gamma", p.gamma[k]}, {"l", p.l[k]}});
  j["stamps"] = st;
  const ErrorProfile u = p.Uniform();
  j["uniform"] = {{"s", u.s.empty() ? 0.0 : u.s[0]}, {"l", u.l.empty() ? 0.0 : u.l[0]}};
  j["coverage"] = {{"samples", c.samples}, {"covered", c.covered}, {"fraction", c.fraction}, {"violations", c.violations}};
  if (!p.channels.empty()) {
    nlohmann::json chs = nlohmann::json::object();
    for (int ch = 0; ch < kNumErrorChannels; ++ch) {
      const auto& cp = p.channels[ch];
      const double cov = c.samples ? static_cast<double>(c.channel_covered.at(ch)) / c.samples : 0.0;
      chs[ErrorChannelName(ch)] = {{"rows", {ErrorChannelFirstRow(ch), ErrorChannelFirstRow(ch) + ErrorChannelSize(ch)}},
                                   {"s", cp.s}, {"l", cp.l},
                                   {"s_max", *std::max_element(cp.s.begin(), cp.s.end())},
                                   {"l_max", *std::max_element(cp.l.begin(), cp.l.end())},
                                   {"coverage_fraction", cov}};
    }
    nlohmann::json sig = nlohmann::json::array();
    for (const auto& v : p.sigma_nom) sig.push_back({v[0], v[1], v[2]});
    j["channels"] = {{"basis", "rows of T(sigma_nom) = [B(sigma_nom)^T / (1 + |sigma_nom|^2), 0; 0, I]: roll about +x_B (row 0), "
                               "line of sight (rows 1-2), rate (rows 3-5) (docs/theory.md, Per-channel error model)"},
                     {"sigma_nom", sig}, {"bounds", chs}};
  }
  if (p.calibration) j["calibration"] = ErrorCalibrationToJson(*p.calibration);
  return j;
}

ErrorProfile ErrorModelFromJson(const nlohmann::json& j, const std::string& src) {
  RequireFormat(j, "rcvs.error_model/1", src);
  ErrorProfile p;
  p.source = "learned";
  p.r = JsonNumber(j, "r", src);
  const nlohmann::json& stamps = JsonArray(j, "stamps", src);
  for (size_t k = 0; k < stamps.size(); ++k) {
    const std::string w = src + ": stamps[" + std::to_string(k) + "]";
    p.t.push_back(JsonNumber(stamps[k], "t", w));
    p.s.push_back(JsonNumber(stamps[k], "s", w));
    p.gamma.push_back(JsonNumber(stamps[k], "gamma", w));
    p.l.push_back(JsonNumber(stamps[k], "l", w));
  }
  if (j.contains("channels")) {
    const nlohmann::json& cj = JsonObject(j, "channels", src);
    const std::string wc = src + ": channels";
    const nlohmann::json& sigma = JsonArray(cj, "sigma_nom", wc);
    for (size_t k = 0; k < sigma.size(); ++k) {
      const MatX v = JsonMatrix(nlohmann::json{{"v", nlohmann::json::array({sigma[k]})}}, "v", 1, 3,
                                wc + ".sigma_nom[" + std::to_string(k) + "]");
      p.sigma_nom.push_back(Vec3(v(0, 0), v(0, 1), v(0, 2)));
    }
    const nlohmann::json& bounds = JsonObject(cj, "bounds", wc);
    for (int c = 0; c < kNumErrorChannels; ++c) {
      const std::string wb = wc + ".bounds." + ErrorChannelName(c);
      const nlohmann::json& b = JsonObject(bounds, ErrorChannelName(c), wc + ".bounds");
      p.channels.push_back({JsonNumbers(b, "s", wb), JsonNumbers(b, "l", wb)});
    }
  }
  // Files written before the calibration existed have none: their s, l are the fit as it was.
  if (j.contains("calibration")) p.calibration = ErrorCalibrationFromJson(JsonObject(j, "calibration", src), src + ": calibration");
  if (auto err = p.Validate()) throw InputError(src + ": " + *err);
  return p;
}

namespace {
nlohmann::json PercentilesToJson(const Percentiles& p) { return {{"median", p.median}, {"p95", p.p95}, {"max", p.max}}; }
Percentiles PercentilesFromJson(const nlohmann::json& o, const std::string& key, const std::string& where) {
  const nlohmann::json& p = JsonObject(o, key, where);
  const std::string w = JsonFieldName(where, key);
  return {JsonNumber(p, "median", w), JsonNumber(p, "p95", w), JsonNumber(p, "max", w)};
}
ErrorModelMethod MethodField(const nlohmann::json& o, const std::string& key, const std::string& where) {
  const std::string name = JsonString(o, key, where);
  if (const auto m = TryParseEnum<ErrorModelMethod>(name)) return *m;
  throw InputError(JsonFieldName(where, key) + ": \"" + name + "\" is not a method (" + EnumChoicesText<ErrorModelMethod>() + ")");
}
}  // namespace

nlohmann::json ErrorModelRecordToJson(const ErrorModelRecord& r) {
  CoverageReport coverage = r.coverage;
  // The per-channel fractions as the file keeps them (ErrorModelToJson divides by the samples).
  if (!r.profile.channels.empty() && coverage.channel_covered.empty()) coverage.channel_covered.assign(kNumErrorChannels, 0);
  nlohmann::json j = ErrorModelToJson(r.profile, coverage, r.options);
  if (!r.profile.channels.empty()) {
    for (int c = 0; c < kNumErrorChannels; ++c) j["channels"]["bounds"][ErrorChannelName(c)]["coverage_fraction"] = r.channel_coverage[c];
  }
  if (r.profile.calibration) {
    j["calibration"]["fit_coverage"] = {{"covered", r.fit_coverage.covered}, {"fraction", r.fit_coverage.fraction},
                                        {"note", "the scalar bound before the factor, on S2 (held out from the fit)"}};
  }
  j["alternative"] = {{"method", ErrorModelMethodName(r.alternative.method)},
                      {"s_max", r.alternative.s_max},
                      {"l_max", r.alternative.l_max},
                      {"coverage_fraction", r.alternative.coverage_fraction},
                      {"note", "computed on the same samples for comparison; not used by the synthesis"}};
  const ErrorModelRecord::Perception& p = r.perception;
  j["perception"] = {
      {"map", "CNN relative pose (docs/perception.md) + TRIAD on the known line of sight and target attitude; "
              "rate from the modelled gyro"},
      {"s2_samples", p.s2_samples},
      {"attitude_error_deg", PercentilesToJson(p.attitude_error_deg)},
      {"cnn_attitude_error_deg", PercentilesToJson(p.cnn_attitude_error_deg)},
      {"direction_error_deg", PercentilesToJson(p.direction_error_deg)},
      {"range_error_m", PercentilesToJson(p.range_error_m)},
      {"range_error_percent", PercentilesToJson(p.range_error_percent)}};
  j["gyro"] = {{"bias_max_rad_s", r.gyro.bias_max_rad_s},
               {"noise_sigma_rad_s", r.gyro.noise_sigma_rad_s},
               {"noise_truncation_sigma", r.gyro.noise_truncation_sigma}};
  j["min_coverage"] = r.min_coverage;
  return j;
}

ErrorModelRecord ErrorModelRecordFromJson(const nlohmann::json& j, const std::string& src) {
  if (!j.is_object()) throw InputError(JsonFieldName(src, "format") + ": missing (the file is not a JSON object)");
  ErrorModelRecord r;
  r.profile = ErrorModelFromJson(j, src);
  JsonString(j, "coordinates", src);
  r.options.method = MethodField(j, "method", src);
  r.options.r = r.profile.r;
  r.options.slope_safety = JsonNumber(j, "slope_safety", src);
  if (r.options.method == ErrorModelMethod::kEnvelope) r.options.envelope_weight = JsonNumber(j, "envelope_weight", src);
  const nlohmann::json& u = JsonObject(j, "uniform", src);
  JsonNumber(u, "s", src + ": uniform");
  JsonNumber(u, "l", src + ": uniform");
  {
    const nlohmann::json& c = JsonObject(j, "coverage", src);
    const std::string w = src + ": coverage";
    r.coverage.samples = static_cast<int>(JsonInteger(c, "samples", w));
    r.coverage.covered = static_cast<int>(JsonInteger(c, "covered", w));
    r.coverage.fraction = JsonNumber(c, "fraction", w);
    const nlohmann::json& v = JsonArray(c, "violations", w);
    for (size_t i = 0; i < v.size(); ++i) {
      if (!v[i].is_string()) throw InputError(w + ".violations[" + std::to_string(i) + "]: not a string");
      r.coverage.violations.push_back(v[i].get<std::string>());
    }
  }
  if (!r.profile.channels.empty()) {
    const nlohmann::json& cj = j["channels"];
    JsonString(cj, "basis", src + ": channels");
    for (int c = 0; c < kNumErrorChannels; ++c) {
      const std::string wb = src + ": channels.bounds." + ErrorChannelName(c);
      const nlohmann::json& b = cj["bounds"][ErrorChannelName(c)];
      const std::vector<double> rows = JsonNumbers(b, "rows", wb);
      if (rows.size() != 2) throw InputError(wb + ".rows: expected 2 numbers");
      JsonNumber(b, "s_max", wb);
      JsonNumber(b, "l_max", wb);
      r.channel_coverage[c] = JsonNumber(b, "coverage_fraction", wb);
    }
  }
  if (r.profile.calibration) {
    const nlohmann::json& fc = JsonObject(JsonObject(j, "calibration", src), "fit_coverage", src + ": calibration");
    const std::string w = src + ": calibration.fit_coverage";
    r.fit_coverage.covered = static_cast<int>(JsonInteger(fc, "covered", w));
    r.fit_coverage.fraction = JsonNumber(fc, "fraction", w);
    JsonString(fc, "note", w);
  }
  {
    const nlohmann::json& a = JsonObject(j, "alternative", src);
    const std::string w = src + ": alternative";
    r.alternative.method = MethodField(a, "method", w);
    r.alternative.s_max = JsonNumber(a, "s_max", w);
    r.alternative.l_max = JsonNumber(a, "l_max", w);
    r.alternative.coverage_fraction = JsonNumber(a, "coverage_fraction", w);
    JsonString(a, "note", w);
  }
  {
    const nlohmann::json& p = JsonObject(j, "perception", src);
    const std::string w = src + ": perception";
    JsonString(p, "map", w);
    r.perception.s2_samples = JsonInteger(p, "s2_samples", w);
    r.perception.attitude_error_deg = PercentilesFromJson(p, "attitude_error_deg", w);
    r.perception.cnn_attitude_error_deg = PercentilesFromJson(p, "cnn_attitude_error_deg", w);
    r.perception.direction_error_deg = PercentilesFromJson(p, "direction_error_deg", w);
    r.perception.range_error_m = PercentilesFromJson(p, "range_error_m", w);
    r.perception.range_error_percent = PercentilesFromJson(p, "range_error_percent", w);
  }
  {
    const nlohmann::json& g = JsonObject(j, "gyro", src);
    const std::string w = src + ": gyro";
    r.gyro.bias_max_rad_s = JsonNumber(g, "bias_max_rad_s", w);
    r.gyro.noise_sigma_rad_s = JsonNumber(g, "noise_sigma_rad_s", w);
    r.gyro.noise_truncation_sigma = JsonNumber(g, "noise_truncation_sigma", w);
  }
  r.min_coverage = JsonNumber(j, "min_coverage", src);
  return r;
}

ErrorModelRecord ReadErrorModelRecord(const std::filesystem::path& path) {
  return ErrorModelRecordFromJson(ReadJsonFile(path, "errmodel"), path.string());
}

std::vector<ErrorSampleRow> ErrorSampleRows(const ErrorProfile& p, int split, const std::vector<ErrorSample>& samples) {
  std::vector<ErrorSampleRow> rows;
  for (const auto& smp : samples) {
    rows.push_back({split, smp.stamp, p.t[smp.stamp], smp.eta.norm(), smp.e.norm(),
                    p.s[smp.stamp] * smp.eta.norm() + p.l[smp.stamp]});
  }
  return rows;
}

void WriteErrorSamplesCsv(std::ostream& os, const std::vector<ErrorSampleRow>& rows) {
  os << "split,stamp,t,eta_norm,e_norm,bound\n";
  os.precision(9);
  for (const auto& r : rows) {
    os << r.split << ',' << r.stamp << ',' << r.t << ',' << r.eta_norm << ',' << r.e_norm << ',' << r.bound << '\n';
  }
}

std::vector<ErrorSampleRow> ReadErrorSamplesCsv(const std::filesystem::path& path) {
  const std::string src = path.string();
  const CsvTable tab = ParseCsv(ReadFile(path, "error_samples.csv"), src);
  const std::vector<std::string> header = {"split", "stamp", "t", "eta_norm", "e_norm", "bound"};
  if (tab.header != header) throw InputError(src + ":1: expected the header 'split,stamp,t,eta_norm,e_norm,bound'");
  std::vector<ErrorSampleRow> rows;
  for (size_t i = 0; i < tab.rows.size(); ++i) {
    const std::vector<double>& v = tab.rows[i];
    const std::string at = src + ": row " + std::to_string(i + 1);
    if (v[0] != 1.0 && v[0] != 2.0) throw InputError(at + ": column 'split': " + FormatShort(v[0]) + " is not 1 or 2");
    if (v[1] != std::floor(v[1]) || v[1] < 0) throw InputError(at + ": column 'stamp': " + FormatShort(v[1]) + " is not an index");
    for (int c = 2; c < 6; ++c) {
      if (!std::isfinite(v[c])) throw InputError(at + ": column '" + header[c] + "': not a finite number");
    }
    rows.push_back({static_cast<int>(v[0]), static_cast<int>(v[1]), v[2], v[3], v[4], v[5]});
  }
  return rows;
}

}  // namespace rcvs::errormodel
