#include "errormodel/error_model.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "core/error.h"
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

ErrorModelRecord ErrorModelRecordFromJson(const nlohmann::json& j, const std::string& src) {
  ErrorModelRecord r;
  r.profile = ErrorModelFromJson(j, src);
  r.method = j.contains("method") ? JsonString(j, "method", src) : "lipschitz";  // absent before the envelope fit
  r.s2_coverage = JsonNumber(JsonObject(j, "coverage", src), "fraction", src + ": coverage");
  if (j.contains("perception")) {
    const nlohmann::json& ad = JsonObject(JsonObject(j, "perception", src), "attitude_error_deg", src + ": perception");
    r.s2_attitude_error = ErrorModelRecord::AttitudeError{JsonNumber(ad, "median", src + ": perception.attitude_error_deg"),
                                                          JsonNumber(ad, "p95", src + ": perception.attitude_error_deg")};
  }
  if (j.contains("calibration") && j["calibration"].contains("fit_coverage")) {
    r.s2_coverage_of_fit = JsonNumber(JsonObject(j["calibration"], "fit_coverage", src + ": calibration"), "fraction",
                                      src + ": calibration.fit_coverage");
  }
  return r;
}

ErrorModelRecord ReadErrorModelRecord(const std::filesystem::path& path) {
  return ErrorModelRecordFromJson(ReadJsonFile(path, "errmodel"), path.string());
}

}  // namespace rcvs::errormodel
