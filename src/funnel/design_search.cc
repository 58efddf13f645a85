// The design search around the synthesis (funnel/design_search.h, docs/funnel.md § Design search).
#include "funnel/design_search.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "core/io.h"
#include "core/log.h"
#include "funnel/diagnosis.h"

namespace rcvs::funnel {

namespace {

constexpr const char* kBandwidth = "synthesis.tracking_bandwidth_rad_s";
constexpr const char* kRollBandwidth = "synthesis.tracking_roll_bandwidth_rad_s";

bool StartsWith(const std::string& s, const std::string& prefix) { return s.rfind(prefix, 0) == 0; }

// The attempt's record of one synthesis: converged, or why not — the torque budget when the
// diagnosis of a tracking-gain candidate names the control bound (its suggested u_max is the
// torque needed), or when the error's torque alone exceeds the room (the candidate cannot be
// posed; its message says so).
void Classify(const FunnelSynthesis& syn, DesignAttempt* a) {
  a->converged = syn.converged && syn.solution.ok();
  a->message = syn.message;
  if (a->converged) {
    a->log_det_Q0 = syn.solution.log_det_Q0;
    for (const auto& c : syn.channel_search)
      if (c.converged && c.log_det_Q0 == syn.solution.log_det_Q0) a->terminal_bound_deg = c.terminal_bound_deg;
    return;
  }
  const std::string control = to_string(QConstraintFamily::kControl);
  if (syn.diagnosis) {
    for (const FamilyRelaxation& fr : syn.diagnosis->needed) {
      if (fr.family != QConstraintFamily::kControl) continue;
      a->torque_bound = true;
      if (std::isfinite(fr.suggested)) a->torque_needed_Nm = std::max(std::isnan(a->torque_needed_Nm) ? 0.0 : a->torque_needed_Nm, fr.suggested);
    }
    if (!syn.diagnosis->needed.empty()) a->binding = to_string(syn.diagnosis->needed.front().family);
  }
  for (const auto& c : syn.channel_search) {
    if (c.gain != GainSource::kTracking) continue;
    if (StartsWith(c.binding, control)) a->torque_bound = true;
    if (c.binding.empty() && c.message.find("torque") != std::string::npos) {
      a->torque_bound = true;
      if (a->binding.empty()) a->binding = "error torque";
    }
  }
  if (a->torque_bound && a->binding.empty()) a->binding = control;
  if (a->binding.empty()) a->binding = syn.message.substr(0, 160);
}

double PeakTorque(const guidance::NominalTrajectory& nominal) {
  double u = 0.0;
  for (const auto& r : nominal.samples) u = std::max(u, r.u_B.cwiseAbs().maxCoeff());
  return u;
}

Scenario WithFraction(const Scenario& s, double f) {
  Scenario d = s;
  d.synthesis.tracking_bandwidth_rad_s = s.synthesis.tracking_bandwidth_rad_s * f;
  d.synthesis.tracking_roll_bandwidth_rad_s = s.synthesis.tracking_roll_bandwidth_rad_s * f;
  return d;
}

}  // namespace

std::vector<DesignFreedom> DesignFreedoms(const Scenario& s) {
  const double fmin = s.synthesis.design_min_bandwidth_fraction;
  std::vector<DesignFreedom> out = {
      {kBandwidth, fmin * s.synthesis.tracking_bandwidth_rad_s, s.synthesis.tracking_bandwidth_rad_s},
      {kRollBandwidth, fmin * s.synthesis.tracking_roll_bandwidth_rad_s, s.synthesis.tracking_roll_bandwidth_rad_s}};
  // The design flights' freedoms (docs/funnel.md § Margins from design flights): each bound's
  // margin from its setting up to design_max_margin.
  if (s.synthesis.design_flights > 0) {
    const std::array<double, 4> m = s.synthesis.BoundMargins();
    for (size_t b = 0; b < 4; ++b) out.push_back({BoundMarginField(static_cast<int>(b)), m[b], std::max(m[b], s.synthesis.design_max_margin)});
  }
  return out;
}

std::string BoundMarginField(int b) {
  static const char* kFields[4] = {"synthesis.margin_scalar", "synthesis.margin_roll", "synthesis.margin_line_of_sight",
                                   "synthesis.margin_rate"};
  return kFields[b];
}

DesignSearchResult SynthesizeWithDesignSearch(const Scenario& s, const guidance::NominalTrajectory& nominal,
                                              const errormodel::ErrorProfile& errors, const sdp::SolverBackend& backend,
                                              const GammaIterationOptions& opt, std::optional<FunnelProblem>* problem) {
  DesignSearchResult out;
  out.scenario = s;
  const double u_nom = PeakTorque(nominal);  // [N·m] the nominal's own peak
  const auto& syn_cfg = s.synthesis;
  // Every attempt is synthesised without the exit tightening (it changes the exit only, not
  // whether the funnel certifies); the design kept is tightened once, at the end.
  GammaIterationOptions attempt_opt = opt;
  attempt_opt.tighten_exit = false;
  size_t kept = 0;  // the attempt whose synthesis is out.synthesis
  auto attempt = [&](const Scenario& sc, double f, std::optional<FunnelProblem>* p, FunnelSynthesis* syn) {
    DesignAttempt a;
    a.bandwidth_fraction = f;
    a.tracking_bandwidth_rad_s = sc.synthesis.tracking_bandwidth_rad_s;
    a.tracking_roll_bandwidth_rad_s = sc.synthesis.tracking_roll_bandwidth_rad_s;
    a.gain_schedule = std::string(ChoiceName(sc.synthesis.gain_schedule));
    Stopwatch clock;
    try {
      *syn = SynthesizeOverChannels(sc, nominal, errors, backend, attempt_opt, p);
      Classify(*syn, &a);
    } catch (const RunError& e) {
      // A tracking-gain synthesis that cannot be posed because the error's torque alone exceeds
      // the room is a failure the search can act on; any other (no room at all where the nominal
      // reaches the limit, a field of view that cannot hold) propagates as without the search.
      const std::string what = e.what();
      if (what.find("torque") == std::string::npos || u_nom >= s.constraints.u_max_Nm) throw;
      syn->converged = false;
      syn->message = what;
      a.message = what;
      a.torque_bound = true;
      a.binding = "error torque";
    }
    a.seconds = clock.Seconds();
    spdlog::info("synthesize: design attempt {}: bandwidth fraction {:.3f} ({:.4f}, roll {:.4f} rad/s): {}{}",
                 out.attempts.size(), f, a.tracking_bandwidth_rad_s, a.tracking_roll_bandwidth_rad_s,
                 a.converged ? "converged" : "not converged, " + a.binding,
                 std::isfinite(a.torque_needed_Nm) ? fmt::format(" (needs about {:.3g} N m)", a.torque_needed_Nm) : "");
    out.attempts.push_back(a);
    return a;
  };

  // The exit tightening of the design kept (TightenKeptCandidate), once; its attempt's record
  // gets the exported funnel's volume and bound, and the tightening's time.
  auto finish = [&]() -> DesignSearchResult& {
    if (opt.tighten_exit && out.synthesis.converged && out.synthesis.solution.ok()) {
      if (opt.on_design_kept) opt.on_design_kept(out.scenario, **problem);
      Stopwatch clock;
      TightenKeptCandidate(**problem, backend, opt, &out.synthesis);
      DesignAttempt& a = out.attempts[kept];
      Classify(out.synthesis, &a);  // the exported funnel's volume, bound and message
      a.seconds += clock.Seconds();
    }
    return out;
  };
  // The settings as given: today's synthesis (a candidate that cannot be posed is recorded like
  // a failed one, so that the search can take over).
  attempt(s, 1.0, problem, &out.synthesis);
  const DesignAttempt first = out.attempts.front();
  if (first.converged) {
    out.verdict = "certified with the settings as given (no search)";
    return finish();
  }
  if (syn_cfg.design == DesignMode::kFixed) {
    out.verdict = "synthesis.design = \"fixed\": no search";
    return out;
  }
  if (!first.torque_bound) {
    out.verdict = "no search: the failure is not the torque budget (" + first.binding + ")";
    return out;
  }
  if (syn_cfg.gain_schedule == GainSource::kLmi) {
    out.verdict = "no search: synthesis.gain_schedule = \"lmi\" has no tracking bandwidth to lower";
    return out;
  }
  out.searched = true;
  const double u_max = s.constraints.u_max_Nm;
  const double f_min = syn_cfg.design_min_bandwidth_fraction;
  // Bandwidth is the only freedom here, so the attempts fly the tracking gain alone.
  Scenario base = s;
  base.synthesis.gain_schedule = GainSource::kTracking;
  double f_torque = 1.0;  // the lowest fraction known to fail on the torque
  double f_soft = NAN;    // the highest fraction below it known to fail otherwise (too soft a loop)
  double f_ok = NAN;      // the highest fraction that certified
  bool refined = false;   // one step up from the first certified design towards f_torque was taken
  double needed = first.torque_needed_Nm;
  for (int k = 0; k < syn_cfg.design_max_syntheses; ++k) {
    double f;
    if (std::isfinite(f_ok)) {
      // One step back up (the least performance spent), when the bracket is wide.
      if (refined || f_torque / f_ok < 1.3) break;
      f = std::sqrt(f_ok * f_torque);
      refined = true;
    } else if (std::isfinite(f_soft)) {
      f = std::sqrt(f_torque * f_soft);  // between a torque failure and a too-soft one
      if (f_torque / f_soft < 1.05) break;  // bracket within 5 %
    } else if (std::isfinite(needed) && needed > u_max && u_max > u_nom) {
      // The feedback's torque over a funnel of the same size scales between ω_n (rate gain) and
      // ω_n² (attitude gain): the step takes the room's ratio to the power 2/3.
      const double rho = (u_max - u_nom) / (needed - u_nom);
      f = std::min(f_torque * std::pow(rho, 2.0 / 3.0), 0.85 * f_torque);
    } else {
      f = 0.7 * f_torque;
    }
    f = std::max(f, f_min);
    if (!(f < f_torque * (1.0 - 1e-3))) break;  // the floor was tried
    const Scenario sc = WithFraction(base, f);
    std::optional<FunnelProblem> p;
    FunnelSynthesis syn;
    const DesignAttempt a = attempt(sc, f, &p, &syn);
    if (a.converged) {
      f_ok = f;
      kept = out.attempts.size() - 1;
      out.synthesis = std::move(syn);
      out.scenario = WithFraction(s, f);  // the scenario's own gain schedule; the problem's is the file's
      problem->emplace(std::move(*p));
      out.chosen = {{kBandwidth, sc.synthesis.tracking_bandwidth_rad_s},
                    {kRollBandwidth, sc.synthesis.tracking_roll_bandwidth_rad_s}};
    } else if (a.torque_bound) {
      f_torque = f;
      if (std::isfinite(a.torque_needed_Nm)) needed = a.torque_needed_Nm;
    } else {
      f_soft = f;
    }
  }
  if (std::isfinite(f_ok)) {
    out.verdict = "certified with the tracking bandwidths at " + FormatShort(f_ok) + " of the given (" +
                  FormatShort(out.scenario.synthesis.tracking_bandwidth_rad_s) + " rad/s, roll " +
                  FormatShort(out.scenario.synthesis.tracking_roll_bandwidth_rad_s) + " rad/s; " +
                  std::to_string(out.attempts.size()) + " syntheses)";
    return finish();
  }
  // The honest "no": the hardware limit for the design closest to it — the lowest bandwidth whose
  // diagnosis named the torque it needs (else the lowest that failed on the torque) — and what
  // the softer loops ran into.
  const DesignAttempt* best = nullptr;
  for (const auto& a : out.attempts)
    if (a.torque_bound && std::isfinite(a.torque_needed_Nm) && (!best || a.bandwidth_fraction <= best->bandwidth_fraction)) best = &a;
  if (!best) {
    for (const auto& a : out.attempts)
      if (a.binding == "error torque" && (!best || a.bandwidth_fraction <= best->bandwidth_fraction)) best = &a;
  }
  if (!best) best = &out.attempts.front();
  std::string v = "no design in range certifies (tracking bandwidths down to " + FormatShort(f_min) +
                  " of the given, " + std::to_string(out.attempts.size()) + " syntheses): at " +
                  FormatShort(best->tracking_bandwidth_rad_s) + " rad/s, roll " +
                  FormatShort(best->tracking_roll_bandwidth_rad_s) + " rad/s ";
  if (std::isfinite(best->torque_needed_Nm)) {
    v += "the control bound needs about " + FormatShort(best->torque_needed_Nm) + " N m against constraints.u_max_Nm = " +
         FormatShort(u_max) + " (the nominal alone peaks at " + FormatShort(u_nom) + " N m)";
  } else if (best->binding == "error torque") {
    v += "the perception error's torque alone exceeds the room the nominal (peak " + FormatShort(u_nom) +
         " N m) leaves in constraints.u_max_Nm = " + FormatShort(u_max);
  } else {
    v += "the " + best->binding + " binds with the control bound";
  }
  // The softer designs tried, and the family that bound first there.
  double f_lo = INFINITY;
  std::string soft_binding;
  for (const auto& a : out.attempts)
    if (a.bandwidth_fraction < best->bandwidth_fraction && a.binding != "error torque" && a.bandwidth_fraction < f_lo) {
      f_lo = a.bandwidth_fraction;
      soft_binding = a.binding + " at " + FormatShort(a.tracking_bandwidth_rad_s) + " rad/s";
    }
  if (std::isfinite(f_lo)) v += "; softer loops fail first on the " + soft_binding + " (they absorb less of the perception error)";
  out.verdict = v;
  return out;
}

nlohmann::json DesignToJson(const Scenario& requested, const DesignSearchResult& r) {
  nlohmann::json j;
  j["mode"] = std::string(EnumName(requested.synthesis.design));
  j["searched"] = r.searched;
  j["verdict"] = r.verdict;
  j["max_syntheses"] = requested.synthesis.design_max_syntheses;
  nlohmann::json ranges = nlohmann::json::object();
  for (const auto& fr : DesignFreedoms(requested)) ranges[fr.field] = {fr.lo, fr.hi};
  j["ranges"] = ranges;
  nlohmann::json chosen = nlohmann::json::object();
  for (const auto& [k, v] : r.chosen) chosen[k] = v;
  j["chosen"] = chosen;
  nlohmann::json att = nlohmann::json::array();
  for (const auto& a : r.attempts) {
    nlohmann::json o;
    o["bandwidth_fraction"] = a.bandwidth_fraction;
    o["tracking_bandwidth_rad_s"] = a.tracking_bandwidth_rad_s;
    o["tracking_roll_bandwidth_rad_s"] = a.tracking_roll_bandwidth_rad_s;
    o["gain_schedule"] = a.gain_schedule;
    o["converged"] = a.converged;
    o["binding"] = a.binding;
    o["torque_bound"] = a.torque_bound;
    o["torque_needed_Nm"] = std::isfinite(a.torque_needed_Nm) ? nlohmann::json(a.torque_needed_Nm) : nlohmann::json();
    o["log_det_Q0"] = a.log_det_Q0;
    o["terminal_bound_deg"] = std::isfinite(a.terminal_bound_deg) ? nlohmann::json(a.terminal_bound_deg) : nlohmann::json();
    o["seconds"] = a.seconds;
    o["message"] = a.message;
    att.push_back(o);
  }
  j["attempts"] = att;
  return j;
}

Scenario ScenarioOfDesign(const Scenario& s, const nlohmann::json& funnel, const std::string& src) {
  if (!funnel.is_object() || !funnel.contains("design")) return s;
  const auto& d = funnel["design"];
  if (!d.is_object() || !d.contains("chosen") || !d["chosen"].is_object()) {
    throw InputError(src + ": design.chosen: missing or not an object");
  }
  std::vector<std::pair<std::string, std::string>> overrides;
  const std::vector<DesignFreedom> freedoms = DesignFreedoms(s);
  for (const auto& [key, value] : d["chosen"].items()) {
    const auto it = std::find_if(freedoms.begin(), freedoms.end(), [&](const DesignFreedom& f) { return f.field == key; });
    if (it == freedoms.end()) throw InputError(src + ": design.chosen." + key + ": not a freedom of the design search");
    if (!value.is_number()) throw InputError(src + ": design.chosen." + key + ": not a number");
    const double v = value.get<double>();
    // The declared range of the scenario verification reads (a small tolerance for the product).
    if (!(v >= it->lo * (1.0 - 1e-12) && v <= it->hi * (1.0 + 1e-12))) {
      throw InputError(src + ": design.chosen." + key + ": " + FormatFull(v) + " is outside the declared range [" +
                       FormatFull(it->lo) + ", " + FormatFull(it->hi) + "] of the scenario");
    }
    overrides.emplace_back(key, FormatFull(v));
  }
  return overrides.empty() ? s : WithOverrides(s, overrides, src + ": design.chosen");
}

}  // namespace rcvs::funnel
