// The headline numbers of a run directory, read back from its artifacts so that a cached stage
// reports too (`rcvs run`'s summary, the Python module, `rcvs sweep`).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include <Eigen/Dense>

#include "core/error.h"
#include "core/io.h"
#include "errormodel/error_model.h"
#include "funnel/certificate.h"
#include "perception/dataset.h"
#include "pipeline/pipeline.h"
#include "verify/verify_record.h"

namespace rcvs::pipeline {

namespace fs = std::filesystem;

nlohmann::json RunSummary(const fs::path& dir) {
  // Each artifact through its typed reader: an absent one leaves its part out, a malformed one is
  // an InputError naming the file and the field.
  nlohmann::json out = nlohmann::json::object();
  out["run_dir"] = dir.string();
  if (fs::exists(dir / "error_model.json")) {
    const errormodel::ErrorModelRecord em = errormodel::ReadErrorModelRecord(dir / "error_model.json");
    double s_max = 0.0, l_max = 0.0;
    for (double s : em.profile.s) s_max = std::max(s_max, s);
    for (double l : em.profile.l) l_max = std::max(l_max, l);
    out["perception"] = {{"attitude_error_median_deg", em.perception.attitude_error_deg.median},
                         {"attitude_error_p95_deg", em.perception.attitude_error_deg.p95},
                         {"s_max", s_max},
                         {"l_max", l_max},
                         {"s2_coverage", em.s2_coverage()}};
    // The calibrated bound's coverage of S2 is in-sample (S2 chose the factor); the held-out figure
    // is the fit's before the factor (docs/errormodel.md § Calibration).
    if (em.profile.calibration) {
      out["perception"]["calibration_factor"] = em.profile.calibration->factor;
      out["perception"]["alpha"] = em.profile.calibration->alpha;
      out["perception"]["delta"] = em.profile.calibration->delta;
      out["perception"]["s2_coverage_of_fit"] = em.fit_coverage.fraction;
    }
  }
  if (fs::exists(dir / "funnel.json")) {
    const funnel::FunnelRecord funnel = funnel::ReadFunnelRecord(dir / "funnel.json");
    nlohmann::json f = {{"converged", funnel.converged},
                        {"message", funnel.message},
                        {"error_model", funnel.error_model.empty() ? std::string("unknown") : funnel.error_model}};
    if (funnel.HasNodes()) f["entry_volume"] = funnel.EntryVolume();
    if (!funnel.history.empty()) f["kappa"] = funnel.history.back().kappa;
    if (std::isfinite(funnel.mu)) f["mu"] = funnel.mu;
    if (funnel.design_syntheses > 0) {
      nlohmann::json chosen = nlohmann::json::object();
      for (const auto& [k, v] : funnel.design_chosen) chosen[k] = v;
      f["design"] = {{"chosen", chosen}, {"verdict", funnel.design_verdict}, {"syntheses", funnel.design_syntheses}};
    }
    out["funnel"] = f;
  }
  if (fs::exists(dir / "funnel_uniform.json")) {
    const funnel::FunnelRecord uniform = funnel::ReadFunnelRecord(dir / "funnel_uniform.json", /*allow_infeasible=*/true);
    nlohmann::json u = {{"converged", uniform.converged},
                        {"uniform_s", std::isfinite(uniform.uniform_s) ? uniform.uniform_s : 0.0},
                        {"uniform_l", std::isfinite(uniform.uniform_l) ? uniform.uniform_l : 0.0}};
    if (uniform.converged && uniform.HasNodes()) u["entry_volume"] = uniform.EntryVolume();
    out["uniform_baseline"] = u;
  }
  if (fs::exists(dir / "verify.json")) {
    const verify::VerifyRecord verify = verify::ReadVerifyRecord(dir / "verify.json");
    // A verdict on another funnel.json (verify.json funnel_json_hash) is none on this one.
    const bool judged = verify::JudgedFunnel(verify, dir / "funnel.json");
    nlohmann::json v = {{"certified", judged && verify.certified}, {"passed", judged && verify.passed},
                        {"ranks", verify.ranks}, {"judged_this_funnel", judged}};
    v["monte_carlo"] = verify::MonteCarloToJson(verify);
    if (verify.flight_calibration) {
      const verify::FlightCalibration& f = *verify.flight_calibration;
      v["per_flight"] = {{"certified_per_flight", judged && f.certified_per_flight},
                         {"alpha", f.alpha},
                         {"delta", f.delta},
                         {"flights", f.flights},
                         {"allowed_exceedances", f.allowed_exceedances},
                         {"c_run", std::isfinite(f.c_run) ? nlohmann::json(f.c_run) : nlohmann::json("inf")},
                         {"margin", f.margin},
                         {"statement", verify::FlightStatementLine(f)}};
    }
    out["verify"] = v;
  }
  out["report"] = fs::exists(dir / "report" / "report.html") ? (dir / "report" / "report.html").string() : "";
  return out;
}

nlohmann::json StageSummary(const std::string& stage, const RunContext& ctx) {
  const fs::path& dir = ctx.out_dir;
  if (stage == "nominal") {
    const guidance::NominalTrajectory traj = LoadNominal(ctx);
    const guidance::NominalSummary s = guidance::SummarizeNominal(ctx.scenario, traj);
    return {{"rows", traj.samples.size()},
            {"time_within_0p1deg_s", s.time_within_0p1deg_s},
            {"final_pointing_error_deg", s.final_pointing_error_deg},
            {"max_pointing_error_deg", s.max_pointing_error_deg},
            {"peak_torque_Nm", s.peak_torque_Nm},
            {"peak_rate_rad_s", s.peak_rate_rad_s},
            {"min_range_m", s.min_range_m},
            {"saturated", s.saturated},
            {"acceptance", s.passed ? "passed" : s.message}};
  }
  if (stage == "dataset") {
    nlohmann::json out = nlohmann::json::object();
    for (auto split : {perception::Split::kS0, perception::Split::kS1, perception::Split::kS2}) {
      const perception::Dataset ds = perception::LoadDataset(dir / "dataset", split);
      long in_view = 0;
      for (const auto& smp : ds.samples) in_view += smp.in_view ? 1 : 0;
      out[std::string(perception::SplitName(split))] = {
          {"images", ds.samples.size()}, {"stamps", ds.stamp_times.size()}, {"in_view", in_view}};
    }
    return out;
  }
  if (stage == "train") {
    const fs::path curve_path = dir / "training_curve.csv";
    if (!fs::exists(curve_path)) throw InputError(curve_path.string() + ": not found (run `rcvs train` first)");
    const CsvTable curve = ParseCsv(ReadFile(curve_path, "training_curve.csv"), curve_path.string());
    const int val = curve.Column("val_loss", curve_path.string()), best = curve.Column("best", curve_path.string());
    double best_val = NAN;
    for (const auto& row : curve.rows)
      if (row[best] != 0.0) best_val = row[val];  // the weights early stopping kept: the last "best" epoch
    return {{"epochs", curve.rows.size()}, {"best_val_loss", best_val}, {"model", (dir / "model.rcvsnet").string()}};
  }
  const nlohmann::json run = RunSummary(dir);
  auto part = [&](const char* key, const char* artifact) -> nlohmann::json {
    if (!run.contains(key)) throw InputError((dir / artifact).string() + ": missing (run the stage that writes it)");
    return run[key];
  };
  if (stage == "errmodel") return part("perception", "error_model.json");
  if (stage == "synthesize") {
    nlohmann::json out = {{"funnel", part("funnel", "funnel.json")}};
    if (run.contains("uniform_baseline")) out["uniform_baseline"] = run["uniform_baseline"];
    return out;
  }
  if (stage == "verify") return part("verify", "verify.json");
  if (stage == "report") {
    if (run["report"].get<std::string>().empty()) throw InputError((dir / "report" / "report.html").string() + ": not found");
    return {{"html", run["report"]}};
  }
  std::string known;
  const StageRunner runner = MakeStageRunner();  // a named object: stages() refers into it
  for (const auto& def : runner.stages()) known += (known.empty() ? "" : ", ") + def.name;
  throw InputError("stage: unknown stage '" + stage + "' (stages: " + known + ")");
}

void PrintRunSummary(const fs::path& dir) {
  const nlohmann::json s = RunSummary(dir);
  std::printf("\nsummary\n");
  if (s.contains("perception")) {
    const auto& p = s["perception"];
    std::printf("  perception: attitude error on S2 median %.3f deg, p95 %.3f deg; learned error model s max %.3g, "
                "l max %.3g (scaled), ",
                p["attitude_error_median_deg"].get<double>(), p["attitude_error_p95_deg"].get<double>(),
                p["s_max"].get<double>(), p["l_max"].get<double>());
    if (p.contains("calibration_factor")) {
      std::printf("calibrated (factor %.3f, alpha %.3g at 1 - delta = %.3g); S2 coverage of the fit %.2f %%\n",
                  p["calibration_factor"].get<double>(), p["alpha"].get<double>(), 1.0 - p["delta"].get<double>(),
                  100.0 * p.value("s2_coverage_of_fit", p["s2_coverage"].get<double>()));
    } else {
      std::printf("S2 coverage %.2f %%\n", 100.0 * p["s2_coverage"].get<double>());
    }
  }
  if (s.contains("funnel")) {
    const auto& f = s["funnel"];
    std::printf("  funnel: %s (%s), error model: %s\n", f["converged"].get<bool>() ? "converged" : "NOT converged",
                f["message"].get<std::string>().c_str(), f["error_model"].get<std::string>().c_str());
    if (f.contains("design") && !f["design"]["chosen"].empty()) {
      std::string chosen;
      for (const auto& [k, v] : f["design"]["chosen"].items()) chosen += (chosen.empty() ? "" : ", ") + k + " = " + FormatShort(v.get<double>(), 4);
      std::printf("  design (search, %d syntheses): %s\n", f["design"]["syntheses"].get<int>(), chosen.c_str());
    }
    if (f.contains("entry_volume") && s.contains("uniform_baseline")) {
      const auto& u = s["uniform_baseline"];
      const double entry = f["entry_volume"].get<double>();
      if (u.contains("entry_volume")) {
        const double ue = u["entry_volume"].get<double>();
        std::printf("  entry volume (det Q(t0))^(1/6): %.4e, uniform-error baseline %.4e (ratio %.3f)\n", entry, ue,
                    entry / ue);
      } else {
        std::printf("  entry volume (det Q(t0))^(1/6): %.4e; the uniform-error baseline (s = %.3g, l = %.3g for the "
                    "whole horizon) is infeasible\n",
                    entry, u["uniform_s"].get<double>(), u["uniform_l"].get<double>());
      }
    }
  }
  if (s.contains("verify")) {
    const auto& v = s["verify"];
    std::printf("  certificate: %s; verify %s\n", v["certified"].get<bool>() ? "HOLDS" : "DOES NOT HOLD",
                v["passed"].get<bool>() ? "passed (exit 0)" : "FAILED (exit 1)");
    for (const auto& [name, mc] : v["monte_carlo"].items()) {
      std::printf("  Monte Carlo (%s%s): %d runs, %.1f %% stayed in the funnel, %.1f %% control in R_max", name.c_str(),
                  mc.value("certified_law", true) ? "" : ", uncertified law",
                  mc.value("runs", 0), 100.0 * mc.value("fraction_in_funnel", 0.0),
                  100.0 * mc.value("fraction_control_in_Rmax", 0.0));
      if (mc.contains("perception_error")) {
        const auto& pe = mc["perception_error"];
        std::printf("; CNN attitude error along the runs median %.3f deg, max %.3f deg, %.1f %% within the error model",
                    pe["attitude_error_deg"].value("median", 0.0), pe["attitude_error_deg"].value("max", 0.0),
                    100.0 * pe.value("fraction_within_bound", 0.0));
      }
      std::printf("\n");
    }
    if (v.contains("per_flight")) std::printf("  %s\n", v["per_flight"]["statement"].get<std::string>().c_str());
  }
  if (!s["report"].get<std::string>().empty()) std::printf("  report: %s\n", s["report"].get<std::string>().c_str());
  std::printf("  artifacts in %s\n", dir.c_str());
}

}  // namespace rcvs::pipeline
