#include "report/internal/headline.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "report/internal/format.h"

namespace rcvs::report::internal {

namespace {

const char* kNotRecorded = "not recorded";

/// j[key] when it is a string, else "<key> not recorded".
std::string TextOr(const json& j, const std::string& key) {
  return j.contains(key) && j[key].is_string() ? j[key].get<std::string>() : key + " " + kNotRecorded;
}

/// max over the nominal rows and axes of |ū_i| + sqrt((K Q Kᵀ)_ii): the largest torque the funnel
/// certifies [N·m].
double FunnelTorqueBound(const guidance::NominalTrajectory& nominal, const Funnel& funnel) {
  double peak = 0.0;
  for (const auto& s : nominal.samples) {
    const Mat3 KQK = funnel.FeedbackRangeAt(s.t);
    for (int i = 0; i < 3; ++i) peak = std::max(peak, std::abs(s.u_B[i]) + std::sqrt(std::max(KQK(i, i), 0.0)));
  }
  return peak;
}

/// The synthesis time of a funnel file.  A synthesis that found no funnel (the uniform baseline
/// can be infeasible, docs/funnel.md) records no solver: "infeasible"; otherwise "not recorded".
std::string SolverTime(const Funnel& f) {
  if (f.solver.is_object() && f.solver.contains("total_seconds") && f.solver["total_seconds"].is_number()) {
    return Fmt("%.1f s", f.solver["total_seconds"].get<double>());
  }
  return !f.converged && !f.HasNodes() ? "infeasible" : kNotRecorded;
}

void AddSynthesisRows(const ReportInputs& in, std::vector<HtmlRow>* rows) {
  auto& H = *rows;
  const Funnel& funnel = in.funnel;
  const funnel::IterationRecord& last = funnel.history.back();
  H.push_back({"funnel converged", funnel.converged ? "yes" : "no", "funnel.json converged"});
  H.push_back({"synthesis message", funnel.message.empty() ? kNotRecorded : funnel.message, "funnel.json message"});
  H.push_back({"γ-iterations", std::to_string(funnel.history.size()), "funnel.json kappa_history"});
  H.push_back({"κ (vs contracted bound / vs original Q_max)",
               Fmt("%.4f", last.kappa) + " / " + Fmt("%.4f", last.kappa_original),
               "funnel.json kappa_history[-1]"});
  H.push_back({"μ, λ_V, k̄", Fmt("%g", funnel.mu) + ", " + Fmt("%g 1/s", funnel.lambda_V) + ", " + Fmt("%g", funnel.k_bar),
               "funnel.json mu, lambda_V, k_bar"});
  H.push_back({"error model", (funnel.error_model.empty() ? kNotRecorded : funnel.error_model) + (in.learned ? " (error_model.json present)" : " (no error_model.json)"),
               "funnel.json error_model"});
}

void AddCheckRows(const verify::VerifyRecord& verify, std::vector<HtmlRow>* rows) {
  if (verify.dense_check.is_object() && verify.dense_check.contains("conditions")) {
    const json& dc = verify.dense_check;
    double worst = INFINITY;
    std::string worst_name = "no conditions recorded";
    for (const auto& c : dc["conditions"]) {
      const double w = Num(c, "worst", "verify.json.dense_check.conditions[]");
      if (w < worst) {
        worst = w;
        worst_name = TextOr(c, "name");
      }
    }
    const std::string margin = std::isfinite(worst) ? "smallest margin " + Fmt("%.3g", worst) + " (" + worst_name + ")"
                                                    : worst_name;
    rows->push_back({"dense certificate check",
                     std::string(Bool(dc, "holds", "verify.json.dense_check") ? "holds" : "VIOLATED") + " on " +
                         std::to_string(dc.value("points", 0)) + " points; " + margin,
                     "verify.json dense_check"});
  }
  if (verify.gamma_check.is_object()) {
    const json& g = verify.gamma_check;
    rows->push_back({"γ re-check (dense samples)",
                     std::string(Bool(g, "holds", "verify.json.gamma_check") ? "holds" : "VIOLATED") + ", min relative margin " +
                         Fmt("%.3f", Num(g, "min_relative_margin", "verify.json.gamma_check")) + ", max ‖K̃‖ " +
                         Fmt("%.3f", Num(g, "max_gain_scaled", "verify.json.gamma_check")) + " ≤ k̄",
                     "verify.json gamma_check"});
  }
}

/// The rows of one Monte Carlo campaign of verify.json; returns its peak torque [N·m] if it ran
/// the certified law (the uncertified baseline is listed, not counted), else 0.
double AddCampaignRows(const std::string& name, const json& c, std::vector<HtmlRow>* rows) {
  auto& H = *rows;
  const std::string w = "verify.json.monte_carlo." + name;
  H.push_back({"Monte Carlo '" + name + "': runs in the funnel",
               Pct(Num(c, "fraction_in_funnel", w)) + " of " + std::to_string(static_cast<int>(Num(c, "runs", w))) +
                   " (control in E_Rmax: " + Pct(Num(c, "fraction_control_in_Rmax", w)) + ", worst max V " +
                   Fmt("%.4f", Num(c, "worst_max_V", w)) + ")",
               w});
  if (c.contains("terminal_pointing_error_deg")) {
    const json& te = c["terminal_pointing_error_deg"];
    H.push_back({"Monte Carlo '" + name + "': terminal pointing error",
                 "median " + Fmt("%.4f deg", Num(te, "median", w)) + ", p95 " + Fmt("%.4f deg", Num(te, "p95", w)) +
                     ", max " + Fmt("%.4f deg", Num(te, "max", w)),
                 w + ".terminal_pointing_error_deg"});
  }
  if (c.contains("perception_error")) {  // the vision campaign: the CNN's errors along the runs
    const std::string wp = w + ".perception_error";
    const json& pe = c["perception_error"];
    const json& ad = Field(pe, "attitude_error_deg", wp);
    H.push_back({"Monte Carlo '" + name + "': perception error along the runs",
                 "attitude median " + Fmt("%.3f deg", Num(ad, "median", wp)) + ", p95 " +
                     Fmt("%.3f deg", Num(ad, "p95", wp)) + ", max " + Fmt("%.3f deg", Num(ad, "max", wp)) + "; " +
                     Pct(Num(pe, "fraction_within_bound", wp)) + " of " +
                     std::to_string(static_cast<int>(Num(pe, "measurements", wp))) +
                     " measurements within the error model (worst " + Fmt("%.2f", Num(pe, "max_error_over_bound", wp)) +
                     "× the bound)",
                 wp});
    if (pe.contains("channels")) {  // each channel against its own bound s_c|Dη| + l_c
      std::string text;
      for (const auto& [ch, v] : pe["channels"].items()) {
        const std::string wc = wp + ".channels." + ch;
        text += (text.empty() ? "" : "; ") + ch + " " + Pct(Num(v, "fraction_within_bound", wc)) + " (worst " +
                Fmt("%.2f", Num(v, "max_error_over_bound", wc)) + "×)";
      }
      H.push_back({"Monte Carlo '" + name + "': perception error per channel, within its own bound", text,
                   wp + ".channels"});
    }
  }
  const double peak = c.value("certified_law", true) ? Num(c, "max_torque_Nm", w) : 0.0;
  H.push_back({"Monte Carlo '" + name + "': wall time", Fmt("%.2f s", Num(c, "wall_time_s", w)), w + ".wall_time_s"});
  return peak;
}

}  // namespace

std::vector<HtmlRow> HeadlineTable(const Scenario& scenario, const ReportInputs& in, const Stopwatch& stage_clock) {
  std::vector<HtmlRow> H;
  const verify::VerifyRecord& verify = in.verify;
  AddSynthesisRows(in, &H);
  H.push_back({"certified", in.verify.certified ? "yes" : "NO", "verify.json certified"});
  AddCheckRows(verify, &H);
  double mc_peak = 0.0;
  for (const auto& [name, c] : in.monte_carlo().items()) mc_peak = std::max(mc_peak, AddCampaignRows(name, c, &H));
  if (verify.terminal_pointing) {
    const verify::TerminalPointingRecord& tp = *verify.terminal_pointing;
    H.push_back({"certified terminal pointing bound over E_Q(tf)",
                 Fmt("%.4f deg", tp.certified_bound_deg) + " (first order " + Fmt("%.4f deg", tp.first_order_deg) + ")",
                 "verify.json.terminal_pointing"});
  }
  H.push_back({"entry volume ratio vs uniform baseline", EntryVolumeRatioText(in.funnel, in.uniform),
               "(det Q(t0))^(1/6), funnel.json / funnel_uniform.json"});
  double nominal_peak = 0.0;
  for (const auto& s : in.nominal.samples) nominal_peak = std::max(nominal_peak, s.u_B.cwiseAbs().maxCoeff());
  H.push_back({"peak torque: nominal / funnel bound / Monte Carlo (limit)",
               Fmt("%.3f", nominal_peak) + " / " + Fmt("%.3f", FunnelTorqueBound(in.nominal, in.funnel)) + " / " +
                   Fmt("%.3f", mc_peak) + " N m (" + Fmt("%g N m", scenario.constraints.u_max_Nm) + ")",
               "nominal.csv; max |ū_i| + sqrt((KQKᵀ)_ii); verify.json max_torque_Nm"});
  H.push_back({"synthesis time (state-dependent / uniform)", SolverTime(in.funnel) + " / " + SolverTime(in.uniform),
               "funnel*.json solver.total_seconds"});
  if (verify.gamma_check.is_object() && verify.gamma_check.contains("seconds")) {
    H.push_back({"verify: γ re-check time", Fmt("%.2f s", Num(verify.gamma_check, "seconds", "verify.json.gamma_check")),
                 "verify.json gamma_check.seconds"});
  }
  H.push_back({"controller export", (in.gains.format.empty() ? std::string("format ") + kNotRecorded : in.gains.format) + ", " +
                                        std::to_string(in.gains.num_nodes) + " nodes",
               "gains.json"});
  H.push_back({"report: figures and renders", Fmt("%.1f s", stage_clock.Seconds()), "this stage, before writing the page"});
  return H;
}

}  // namespace rcvs::report::internal
