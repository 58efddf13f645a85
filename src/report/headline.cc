#include "report/internal/headline.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <string>

#include "report/internal/format.h"

namespace rcvs::report::internal {

namespace {

const char* kNotRecorded = "not recorded";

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
  if (funnel.formulation == Formulation::kIss) {  // docs/theory.md § Bounded-disturbance form
    H.push_back({"form, α, λ_V, k̄, error margin",
                 "iss, " + Fmt("%g 1/s", funnel.offset_budget) + ", " + Fmt("%g 1/s", funnel.lambda_V) + ", " +
                     Fmt("%g", funnel.k_bar) + ", " + Fmt("%g", funnel.error_margin),
                 "funnel.json formulation, offset_budget, lambda_V, k_bar, error_margin"});
  } else {
    H.push_back({"form, μ, λ_V, k̄, error margin",
                 "paper, " + Fmt("%g", funnel.mu) + ", " + Fmt("%g 1/s", funnel.lambda_V) + ", " + Fmt("%g", funnel.k_bar) +
                     ", " + Fmt("%g", funnel.error_margin),
                 "funnel.json formulation, mu, lambda_V, k_bar, error_margin"});
  }
  {
    // docs/funnel.md § Margins from design flights: each bound's own margin on top of error_margin.
    const auto& m = funnel.bound_margins;
    H.push_back({"bound margins (scalar, roll, line of sight, rate)",
                 Fmt("%.4g", m[0]) + ", " + Fmt("%.4g", m[1]) + ", " + Fmt("%.4g", m[2]) + ", " + Fmt("%.4g", m[3]),
                 "funnel.json bound_margins"});
  }
  H.push_back({"error model", (funnel.error_model.empty() ? kNotRecorded : funnel.error_model) + (in.learned ? " (error_model.json present)" : " (no error_model.json)"),
               "funnel.json error_model"});
}

void AddCheckRows(const verify::VerifyRecord& verify, std::vector<HtmlRow>* rows) {
  const verify::DenseCheckResult& dc = verify.dense_check;
  double worst = INFINITY;
  std::string worst_name = "no conditions recorded";
  for (const auto& c : dc.conditions) {
    if (c.worst < worst) {
      worst = c.worst;
      worst_name = c.name.empty() ? std::string("name ") + kNotRecorded : c.name;
    }
  }
  const std::string margin = std::isfinite(worst) ? "smallest margin " + Fmt("%.3g", worst) + " (" + worst_name + ")"
                                                  : worst_name;
  rows->push_back({"dense certificate check",
                   std::string(dc.holds ? "holds" : "VIOLATED") + " on " + std::to_string(dc.points) + " points; " + margin,
                   "verify.json dense_check"});
  const verify::GammaCheckResult& g = verify.gamma_check;
  rows->push_back({"γ re-check (dense samples)",
                   std::string(g.holds ? "holds" : "VIOLATED") + ", min relative margin " + Fmt("%.3f", g.min_margin) +
                       ", max ‖K̃‖ " + Fmt("%.3f", g.max_gain_scaled) + " ≤ k̄",
                   "verify.json gamma_check"});
}

/// The rows of one Monte Carlo campaign of verify.json; returns its peak torque [N·m] if it ran
/// the certified law (the uncertified baseline is listed, not counted), else 0.
double AddCampaignRows(const verify::MonteCarloResult& c, std::vector<HtmlRow>* rows) {
  auto& H = *rows;
  const std::string& name = c.campaign;
  const std::string w = "verify.json.monte_carlo." + name;
  H.push_back({"Monte Carlo '" + name + "': runs in the funnel",
               Pct(c.fraction_in_funnel) + " of " + std::to_string(c.runs) + " (control in R_max: " +
                   Pct(c.fraction_control_in_Rmax) + ", worst max V " + Fmt("%.4f", c.worst_max_V) + ")",
               w});
  H.push_back({"Monte Carlo '" + name + "': terminal pointing error",
               "median " + Fmt("%.4f deg", c.terminal_error_median_deg) + ", p95 " + Fmt("%.4f deg", c.terminal_error_p95_deg) +
                   ", max " + Fmt("%.4f deg", c.terminal_error_max_deg),
               w + ".terminal_pointing_error_deg"});
  const verify::PerceptionErrorStats& pe = c.perception;
  if (pe.measurements > 0) {  // the vision campaign: the CNN's errors along the runs
    const std::string wp = w + ".perception_error";
    H.push_back({"Monte Carlo '" + name + "': perception error along the runs",
                 "attitude median " + Fmt("%.3f deg", pe.attitude_error_median_deg) + ", p95 " +
                     Fmt("%.3f deg", pe.attitude_error_p95_deg) + ", max " + Fmt("%.3f deg", pe.attitude_error_max_deg) +
                     "; " + Pct(pe.fraction_within_bound) + " of " + std::to_string(pe.measurements) +
                     " measurements within the error model (worst " + Fmt("%.2f", pe.max_error_over_bound) + "× the bound)",
                 wp});
    // Each channel against its own bound s_c|Dη| + l_c, in the file's (alphabetical) order.
    std::map<std::string, int> channels;
    for (int k = 0; k < errormodel::kNumErrorChannels; ++k) channels[errormodel::ErrorChannelName(k)] = k;
    std::string text;
    for (const auto& [ch, k] : channels) {
      text += (text.empty() ? "" : "; ") + ch + " " + Pct(pe.channel_fraction_within_bound[k]) + " (worst " +
              Fmt("%.2f", pe.channel_max_error_over_bound[k]) + "×)";
    }
    H.push_back({"Monte Carlo '" + name + "': perception error per channel, within its own bound", text, wp + ".channels"});
  }
  const double peak = c.certified_law ? c.max_torque_Nm : 0.0;
  H.push_back({"Monte Carlo '" + name + "': wall time", Fmt("%.2f s", c.seconds), w + ".wall_time_s"});
  return peak;
}

}  // namespace

std::vector<HtmlRow> HeadlineTable(const Scenario& scenario, const ReportInputs& in, const Stopwatch& stage_clock) {
  std::vector<HtmlRow> H;
  const verify::VerifyRecord& verify = in.verify;
  AddSynthesisRows(in, &H);
  H.push_back({"certified", in.verify.certified ? "yes" : "NO", "verify.json certified"});
  if (verify.flight_calibration) {
    const verify::FlightCalibration& f = *verify.flight_calibration;
    H.push_back({"per flight", std::string(f.certified_per_flight ? "certified" : "NOT certified") + ": c_run " +
                                   Fmt("%.4g", f.c_run) + ", margin " + Fmt("%.4g", f.margin) + " (" +
                                   std::to_string(f.flights) + " flights, j = " + std::to_string(f.allowed_exceedances) +
                                   ", alpha " + Fmt("%g", f.alpha) + ", delta " + Fmt("%g", f.delta) + ")",
                 "verify.json flight_calibration (" + verify::FlightStatementLine(f) + ")"});
  }
  AddCheckRows(verify, &H);
  double mc_peak = 0.0;
  for (const auto& c : verify.campaigns) mc_peak = std::max(mc_peak, AddCampaignRows(c, &H));
  const funnel::TerminalPointingBound& tp = verify.terminal_pointing;
  H.push_back({"certified terminal pointing bound over E_Q(tf)",
               Fmt("%.4f deg", tp.bound_deg) + " (first order " + Fmt("%.4f deg", tp.first_order_deg) + ")",
               "verify.json.terminal_pointing"});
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
  H.push_back({"verify: γ re-check time", Fmt("%.2f s", verify.gamma_check.seconds), "verify.json gamma_check.seconds"});
  H.push_back({"controller export", (in.gains.format.empty() ? std::string("format ") + kNotRecorded : in.gains.format) + ", " +
                                        std::to_string(in.gains.num_nodes) + " nodes",
               "gains.json"});
  H.push_back({"report: figures and renders", Fmt("%.1f s", stage_clock.Seconds()), "this stage, before writing the page"});
  return H;
}

}  // namespace rcvs::report::internal
