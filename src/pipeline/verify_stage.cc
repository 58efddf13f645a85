// rcvs verify: re-check the certificate in funnel.json (docs/verify.md) → verify.json.  Exit 0 only
// if every condition held, 100 % of the model-error Monte Carlo runs stayed in the funnel and, when
// vision runs were asked for (verify.vision_runs > 0, --vision-runs), 100 % of the vision runs did.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>
#include <filesystem>

#include "pipeline/pipeline.h"
#include "core/cluster.h"
#include "core/error.h"
#include "core/io.h"
#include "core/log.h"
#include "core/seeds.h"
#include "core/stage_runner.h"
#include "funnel/certificate.h"
#include "funnel/qmax.h"
#include "guidance/pointing.h"
#include "perception/perception_map.h"
#include "sdp/solver.h"
#include "verify/flight_calibration.h"
#include "verify/premises.h"
#include "verify/provenance.h"
#include "verify/robustness_margin.h"
#include "verify/verify.h"
#include "verify/verify_record.h"
#include "verify/vision.h"

namespace rcvs::pipeline {

namespace fs = std::filesystem;

namespace {
/// The CNN of the train stage for the vision runs; InputError naming the file when it is missing.
perception::PoseNet LoadVisionModel(const RunContext& ctx) {
  const fs::path model = ctx.out_dir / "model.rcvsnet";
  if (!fs::exists(model)) {
    throw InputError(model.string() + ": missing (written by `rcvs train`); verify.vision_runs = " +
                     std::to_string(ctx.scenario.verify.vision_runs) +
                     " needs it: run `rcvs train` first or pass --vision-runs 0");
  }
  // Torch keeps its default of 1 intra-op thread: 2 threads made the per-step batches 25x slower
  // on 2 cores (docs/verify.md § Vision in the loop, Threads); the renderer uses the --threads
  // workers instead.
  return perception::PoseNet::Load(model, ctx.scenario.camera.width_px, ctx.scenario.camera.height_px);
}

void PrintCampaign(const verify::MonteCarloResult& mc) {
  std::printf("  Monte Carlo '%s' (%d runs, frames at %g Hz): %.1f %% in the funnel, %.1f %% control in R_max, worst max V %.4f, "
              "terminal pointing error median %.4f deg, p95 %.4f deg, max %.4f deg, peak torque %.4f N m, %.1f s\n"
              "    peak |omega_i| %.3e / %.3e / %.3e rad/s (%d runs above the rate limit); target at most %.3f deg off the "
              "boresight, field-of-view constraint max %+.3e (%d runs left the field of view)\n",
              mc.campaign.c_str(), mc.runs, mc.control_rate_hz, 100 * mc.fraction_in_funnel,
              100 * mc.fraction_control_in_Rmax, mc.worst_max_V, mc.terminal_error_median_deg, mc.terminal_error_p95_deg,
              mc.terminal_error_max_deg, mc.max_torque_Nm, mc.seconds, mc.max_rate_axis_rad_s[0], mc.max_rate_axis_rad_s[1],
              mc.max_rate_axis_rad_s[2], mc.runs_above_rate_limit, mc.max_off_boresight_deg, mc.max_fov_constraint,
              mc.runs_leaving_fov);
  const auto& e = mc.perception;
  if (e.measurements > 0) {
    std::printf("    perception along the runs (%ld images, %.1f s): attitude error median %.3f deg, p95 %.3f deg, max %.3f "
                "deg; max |D e| %.3g; max |D e| / (s|D eta| + l) %.3g (run %d, t = %.1f s); %.1f %% within the error model\n",
                e.measurements, e.seconds, e.attitude_error_median_deg, e.attitude_error_p95_deg, e.attitude_error_max_deg,
                e.max_error_scaled, e.max_error_over_bound, e.run_max_over_bound, e.t_max_over_bound,
                100 * e.fraction_within_bound);
    std::printf("    per error channel, within its own bound s_c|D eta| + l_c (worst ratio):");
    for (int c = 0; c < errormodel::kNumErrorChannels; ++c) {
      std::printf("%s %s %.2f %% (%.3g)", c ? "," : "", errormodel::ErrorChannelName(c), 100 * e.channel_fraction_within_bound[c],
                  e.channel_max_error_over_bound[c]);
    }
    std::printf("\n");
  }
  for (const auto& f : mc.failures) std::printf("    %s\n", f.c_str());
}

bool Contained(const verify::MonteCarloResult& mc, double u_max) {
  return mc.fraction_in_funnel == 1.0 && mc.fraction_control_in_Rmax == 1.0 && mc.max_torque_Nm <= u_max &&
         mc.runs_above_rate_limit == 0 && mc.runs_leaving_fov == 0;
}

/// The certificate's own checks: the dense check, the provenance of every constant and the γ
/// re-check, each logged.
struct CertificateChecks {
  verify::DenseCheckResult dense;
  verify::ProvenanceCheck provenance;
  verify::GammaCheckResult gamma;
  std::string gain_note;  ///< how the gain is bounded, for the γ line
};

CertificateChecks CheckCertificate(const RunContext& ctx, const funnel::FunnelCertificate& cert,
                                   const guidance::NominalTrajectory& nominal) {
  const auto& vc = ctx.scenario.verify;
  const funnel::FunnelProblem& problem = *cert.problem;
  const funnel::QProblemSolution& sol = cert.solution;
  const std::string path = (ctx.out_dir / "funnel.json").string();
  CertificateChecks out;
  out.dense = verify::DenseCertificateCheck(problem, sol, cert.bounds.bound, cert.bounds.R_max, vc.dense_points_per_interval);
  spdlog::info("verify: dense check on {} points: {}", out.dense.points, out.dense.holds ? "holds" : "VIOLATED");
  for (const auto& c : out.dense.conditions) {
    if (!c.holds && c.required) spdlog::error("verify: {} violated: worst {:.3e} at t = {:.2f} s", c.name, c.worst, c.t_worst);
    if (!c.holds && !c.required) {
      spdlog::warn("verify: {} does not hold (worst {:.3e} at t = {:.2f} s); it is not required", c.name, c.worst,
                   c.t_worst);
    }
  }
  const verify::ProvenanceCheck& provenance = out.provenance =
      verify::CheckFunnelProvenance(problem, sol, cert.bounds, cert.file, *sdp::MakeBackend(ctx.scenario.synthesis.solver),
                                    SolverOptionsFor(ctx));
  // What a consumer reads is what was checked: funnel.json's exported fields, gains.csv and
  // gains.json against the values verified (docs/verify.md § The exported controller).  Its
  // mismatches are provenance's, so part of the verdict; its count is logged apart from the
  // recomputed constants'.
  const verify::ExportCheck exported = verify::CheckExportedController(problem, cert.file, nominal, ctx.out_dir);
  spdlog::info("verify: exported controller (funnel.json nodes and nominal, gains.csv, gains.json): {} numbers, {}",
               exported.compared, exported.holds ? "each the value verified" : "MISMATCH");
  out.provenance.holds = out.provenance.holds && exported.holds;
  for (const std::string& m : exported.mismatches) out.provenance.mismatches.push_back("exported: " + m);
  spdlog::info("verify: {} constants of funnel.json recomputed in {:.2f} s: {}", provenance.compared, provenance.seconds,
               provenance.holds ? "all agree" : "MISMATCH");
  if (!provenance.mismatches.empty()) {
    spdlog::error("verify: {}: disagrees with the scenario and the upstream artifacts: {}{}", path,
                  provenance.mismatches.front(),
                  provenance.mismatches.size() > 1
                      ? fmt::format(" (and {} more, verify.json provenance)", provenance.mismatches.size() - 1)
                      : "");
  } else if (!provenance.holds) {
    spdlog::error("verify: {}: Q_bound is outside Q_max re-solved from the scenario (by {:.2e} relative)", path,
                  provenance.bound_outside_qmax);
  }
  const verify::GammaCheckResult& gamma = out.gamma =
      verify::RecheckGamma(problem, sol, vc.gamma_sample_factor * ctx.scenario.synthesis.samples_per_interval, ctx.threads,
                           StageSeed(ctx.scenario.seeds.base, "verify.gamma"), vc.dense_points_per_interval);
  out.gain_note = problem.fixed_gain() ? "(fixed gain: data, not bounded by k_bar)" : fmt::format("<= k_bar {:.3f}", gamma.k_bar);
  spdlog::info("verify: gamma sampled with {}x samples: below the rigorous bound by {:.3f} at least (bound/sample median "
               "{:.2f}, max {:.2f}), max |K~| {:.3f} {}",
               vc.gamma_sample_factor, gamma.min_margin, gamma.conservatism_median, gamma.conservatism_max,
               gamma.max_gain_scaled, out.gain_note);
  return out;
}

/// The robustness margins (docs/theory.md § Robustness margin): the largest factor on every
/// perception bound for which this funnel, and the design, still prove the certificate (reported,
/// not a verdict).
void ComputeMargins(const RunContext& ctx, const funnel::FunnelCertificate& cert, verify::VerifyRecord* record) {
  const auto backend = sdp::MakeBackend(ctx.scenario.synthesis.solver);
  const funnel::FunnelBounds& b = cert.bounds;
  const verify::RobustnessMargin robust =
      verify::ComputeRobustnessMargin(*cert.problem, b.bound, b.R_max, cert.solution, *backend, SolverOptionsFor(ctx));
  spdlog::info("verify: robustness margin of this funnel {:.3f} ({} proofs, {:.1f} s){}", robust.factor, robust.evaluations,
               robust.seconds, robust.limit.empty() ? "" : "; beyond it: " + robust.limit);
  const verify::RobustnessMargin design =
      verify::ComputeSynthesisMargin(*cert.problem, b.bound, b.R_max, cert.solution, *backend, SolverOptionsFor(ctx));
  spdlog::info("verify: robustness margin of the design {:.3f} ({} Q-problems, {:.1f} s){}", design.factor,
               design.evaluations, design.seconds, design.limit.empty() ? "" : "; beyond it: " + design.limit);
  record->robustness_funnel = robust;
  record->robustness_design = design;
}

/// The vision campaign (and its uncertified baseline when asked for), after the model campaign.
/// Every rank measures its share of the frames; the result is the one-process result on every rank.
void RunVisionCampaigns(const RunContext& ctx, const funnel::FunnelCertificate& cert, const perception::PerceptionMap& map,
                        const verify::MonteCarloOptions& mo, std::vector<verify::MonteCarloResult>* campaigns) {
  const auto& vc = ctx.scenario.verify;
  verify::MonteCarloOptions vo = mo;
  vo.runs = vc.vision_runs;
  vo.control_rate_hz = vc.vision_rate_hz;
  vo.seed = StageSeed(ctx.scenario.seeds.base, "verify.vision");
  vo.record_rate_hz = std::min(mo.record_rate_hz, vc.vision_rate_hz);
  verify::CameraMeasurementTimes times;
  verify::MonteCarloResult base;
  const verify::MonteCarloResult vis = verify::RunVisionMonteCarlo(
      *cert.problem, cert.solution, cert.bounds.R_max, vo,
      verify::MakeCameraMeasurement(ctx.scenario, map, ctx.threads, vo.seed, &times), vc.vision_baseline ? &base : nullptr);
  spdlog::info("verify: vision in the loop: {} images, rendering {:.1f} s, CNN + TRIAD {:.1f} s", times.images,
               times.render_s, times.cnn_s);
  campaigns->push_back(vis);
  if (vc.vision_baseline) campaigns->push_back(base);  // reported beside it, never part of the verdict
}

/// The calibration flights of the per-flight statement (docs/verify.md § Per-flight calibration):
/// verify.flight_runs flights of the certified law with the camera and the CNN in the loop at
/// the vision campaign's frame rate, from D0 (verify.flight_start), with their own seed — never
/// the vision campaign's starts or noise.  Shared over the ranks like the vision campaign.
verify::MonteCarloResult RunCalibrationFlights(const RunContext& ctx, const funnel::FunnelCertificate& cert,
                                               const perception::PerceptionMap& map, const verify::MonteCarloOptions& mo,
                                               std::uint64_t seed) {
  const auto& vc = ctx.scenario.verify;
  verify::MonteCarloOptions fo = mo;
  fo.runs = vc.flight_runs;
  fo.control_rate_hz = vc.vision_rate_hz;
  fo.seed = seed;
  fo.boundary_fraction = vc.flight_start == FlightStart::kBoundary ? 1.0 : 0.0;
  fo.record_runs = 0;
  verify::CameraMeasurementTimes times;
  verify::MonteCarloResult flights = verify::RunVisionMonteCarlo(*cert.problem, cert.solution, cert.bounds.R_max, fo,
                                                                 verify::MakeCameraMeasurement(ctx.scenario, map, ctx.threads, seed, &times));
  flights.campaign = "flights";
  spdlog::info("verify: calibration flights: {} flights, {} images, rendering {:.1f} s, CNN + TRIAD {:.1f} s, {:.1f} s",
               flights.runs, times.images, times.render_s, times.cnn_s, flights.seconds);
  return flights;
}

/// What `rcvs verify` prints: every check of the record, the campaigns and the verdict.
void PrintVerification(const RunContext& ctx, const verify::VerifyRecord& r, const std::string& gain_note,
                       const errormodel::ErrorProfile& errors, const std::vector<verify::Premise>& premises, bool vision,
                       bool vision_contained, double seconds) {
  const auto& vc = ctx.scenario.verify;
  const verify::ProvenanceCheck& provenance = r.provenance;
  const verify::GammaCheckResult& gamma = r.gamma_check;
  std::printf("verification of %s\n", (ctx.out_dir / "funnel.json").c_str());
  for (const auto& c : r.dense_check.conditions) {
    std::printf("  %-62s worst %+.3e at t = %6.2f s  %s\n", c.name.c_str(), c.worst, c.t_worst,
                c.holds ? "ok" : (c.required ? "VIOLATED" : "does not hold (not required)"));
  }
  std::printf("  %-62s %d numbers, max relative deviation %.1e, Q_bound - Q_max <= %.1e  %s\n",
              "constants recomputed from the scenario and upstream artifacts", provenance.compared,
              provenance.max_relative_deviation, provenance.bound_outside_qmax, provenance.holds ? "ok" : "VIOLATED");
  for (size_t i = 0; i < std::min<size_t>(provenance.mismatches.size(), 5); ++i)
    std::printf("    disagrees: %s\n", provenance.mismatches[i].c_str());
  if (provenance.mismatches.size() > 5) std::printf("    … and %zu more (verify.json provenance)\n", provenance.mismatches.size() - 5);
  std::printf("  gamma: the rigorous remainder bound (recomputed above); sampled on E_Q(t) (%dx samples) below it by "
              "%.3f at least, bound/sample median %.2f, max %.2f; max |K~(t)| %.4f %s  %s\n",
              vc.gamma_sample_factor, gamma.min_margin, gamma.conservatism_median, gamma.conservatism_max,
              gamma.max_gain_scaled, gain_note.c_str(), gamma.holds ? "ok" : "VIOLATED");
  const verify::SampledDataRecord& sd = r.sampled_data;
  if (sd.control_period_s > 0.0) {
    // Late and lost frames (docs/theory.md § The real world in the proof): the hold's measurement age.
    const UncertaintyConfig& u = ctx.scenario.uncertainty;
    std::printf("  sampled-data feedback: proved for frames at every node and at most h = %.3g s apart, each applied up to "
                "%.3g s after its exposure with up to %d lost in a row (measurement age %.3g s), the last one received "
                "propagated by the certified linear closed loop (c1 <= %.3f < 1); the hold widens the error bound by at most",
                sd.control_period_s, u.latency_s, u.dropped_frames, u.MeasurementAge(sd.control_period_s), sd.c1_max);
    for (int c = 0; c < errormodel::kNumErrorChannels && sd.widening_s; ++c)
      std::printf("%s %s s +%.3g, l +%.3g", c ? "," : "", errormodel::ErrorChannelName(c), (*sd.widening_s)[c],
                  (*sd.widening_l)[c]);
    std::printf("\n");
  } else {
    std::printf("  continuous-time feedback (synthesis.control_period_s = 0): the campaigns' sampled loops are not covered by the proof\n");
  }
  const verify::RobustnessMargin& robust = r.robustness_funnel;
  const verify::RobustnessMargin& design = r.robustness_design;
  if (robust.evaluations > 0) {
    std::printf("  robustness margin: this funnel still proves the certificate with every perception bound x %.3f "
                "(%d proofs, %.1f s; beyond it: %s); the design (the final Q-problem re-solved) certifies a smaller "
                "funnel up to x %.2f (%d Q-problems, %.1f s)\n",
                robust.factor, robust.evaluations, robust.seconds, robust.limit.empty() ? "-" : robust.limit.c_str(),
                design.factor, design.evaluations, design.seconds);
  }
  const funnel::TerminalPointingBound& terminal = r.terminal_pointing;
  std::printf("  certified terminal pointing bound %.4f deg over E_Q(tf) (first order %.4f deg, nominal %.2e deg); "
              "certified terminal rate error %.2e rad/s\n",
              terminal.bound_deg, terminal.first_order_deg, terminal.nominal_error_deg, terminal.max_rate_dev_rad_s);
  for (const auto& c : r.campaigns) PrintCampaign(c);
  if (r.vision_calibration) std::printf("  %s\n", verify::CalibrationInLoopLine(*errors.calibration, r.campaigns[1]).c_str());
  if (r.flight_calibration) std::printf("  %s\n", verify::FlightStatementLine(*r.flight_calibration).c_str());
  std::printf("  torque limit %.4f N m\n", ctx.scenario.constraints.u_max_Nm);
  {
    // What the verdict rests on (docs/verify.md § Premises): names by status.
    std::string line;
    for (const char* status : {"not proved", "assumed", "calibrated", "proved"}) {
      std::string names;
      for (const auto& p : premises)
        if (p.status == status) names += (names.empty() ? "" : ", ") + p.name;
      if (!names.empty()) line += (line.empty() ? "" : "; ") + names + " " + status;
    }
    std::printf("  premises (verify.json premises, each with its settings): %s\n", line.c_str());
  }
  std::printf("  certificate %s", r.certified ? "HOLDS" : "DOES NOT HOLD");
  if (vision) std::printf("; vision in the loop %s", vision_contained ? "contained" : "NOT contained");
  if (r.flight_calibration) {
    std::printf("; %s per flight", r.flight_calibration->certified_per_flight ? "certified" : "NOT certified");
  }
  std::printf(" (%.1f s)\n", seconds);
}
}  // namespace

int RunVerifyStage(const RunContext& ctx) {
  Stopwatch clock;
  const auto& vc = ctx.scenario.verify;
  // Fail fast (before minutes of checks) when the vision runs cannot be done.
  std::optional<perception::PerceptionMap> map;
  if (vc.vision_runs > 0) map.emplace(ctx.scenario, LoadVisionModel(ctx));
  const guidance::NominalTrajectory nominal = LoadNominal(ctx);
  const errormodel::ErrorProfile errors = LoadErrorProfile(ctx, nominal);
  // The verdict names the file it judged (verify.json funnel_json_hash): hashed before it is read.
  const std::string funnel_hash = HashFile(ctx.out_dir / "funnel.json");
  const funnel::FunnelCertificate cert = funnel::ReadFunnelCertificate(ctx.scenario, nominal, errors, ctx.out_dir / "funnel.json");
  const funnel::FunnelProblem& problem = *cert.problem;
  const CertificateChecks checks = CheckCertificate(ctx, cert, nominal);
  // Rank 0 alone writes verify.json (the other ranks only share the Monte Carlo campaigns).
  const bool root = ctx.job == nullptr || ctx.job->is_root();
  verify::VerifyRecord record;
  if (checks.dense.holds && checks.provenance.holds && root) ComputeMargins(ctx, cert, &record);
  verify::MonteCarloOptions mo =
      verify::MonteCarloOptions::FromConfig(vc, StageSeed(ctx.scenario.seeds.base, "verify.model"), ctx.threads);
  mo.job = ctx.job;
  std::vector<verify::MonteCarloResult> campaigns = {
      verify::RunModelMonteCarlo(problem, cert.solution, cert.bounds.R_max, mo)};
  // Rank 0 has every model run's record; the other ranks measure their share of the vision
  // frames (RunVisionMonteCarlo), then rank 0 alone writes (docs/sweep.md).
  const double u_max = ctx.scenario.constraints.u_max_Nm;
  const bool certified = checks.dense.holds && checks.provenance.holds && checks.gamma.holds && Contained(campaigns[0], u_max);
  bool vision_contained = true;
  const bool flights = map && vc.flight_runs > 0;
  if (vc.flight_runs > 0 && !map) {
    spdlog::warn("verify: verify.flight_runs = {} needs the camera in the loop (verify.vision_runs > 0): no calibration "
                 "flights, no per-flight statement", vc.flight_runs);
  }
  const std::uint64_t flight_seed = StageSeed(ctx.scenario.seeds.base, "verify.flights");
  if (map) {
    RunVisionCampaigns(ctx, cert, *map, mo, &campaigns);
    if (flights) campaigns.push_back(RunCalibrationFlights(ctx, cert, *map, mo, flight_seed));
    if (!root) return 0;
    const verify::MonteCarloResult& vis = campaigns[1];
    spdlog::info("verify: vision in the loop: {} runs at {} Hz, {}/{} in the funnel, {:.1f} s", vis.runs, vc.vision_rate_hz,
                 static_cast<int>(std::lround(vis.fraction_in_funnel * vis.runs)), vis.runs, vis.seconds);
    vision_contained = Contained(vis, u_max);
  }
  if (!root) return 0;
  WriteFileAtomic(ctx.out_dir / "mc_trajectories.csv", verify::McTrajectoriesToCsv(campaigns));
  const funnel::FunnelNode& last = problem.nodes().back();
  record.certified = certified;
  record.passed = certified && vision_contained;
  record.ranks = ctx.job ? ctx.job->size() : 1;
  record.dense_check = checks.dense;
  record.gamma_check = checks.gamma;
  record.campaigns = campaigns;
  for (auto& c : record.campaigns) c.trajectories.clear();  // mc_trajectories.csv holds them
  // The error model's calibrated statement beside what vision in the loop measured (never part
  // of the verdict).
  if (map && errors.calibration) record.vision_calibration = verify::CompareCalibrationInLoop(*errors.calibration, campaigns[1]);
  record.terminal_pointing = funnel::ComputeTerminalPointingBound(
      funnel::QToPhysical(problem, cert.solution.Q.back()), last.sigma_nom,
      guidance::PointingGuidance(ctx.scenario).PointingErrorDeg(last.sigma_nom, last.t));
  record.provenance = checks.provenance;
  record.nonlinearity_channel = std::string(EnumName(problem.channel()));
  // The measurement period the proof covers (docs/theory.md § Sampled-data feedback) and the
  // campaigns' measurement periods, which must not exceed it (Scenario::Validate).
  record.control_period_s = problem.control_period();
  record.sampled_data = verify::SampledDataOf(problem, cert.solution, vc);
  record.funnel_hash = funnel_hash;
  if (flights) {
    // c_run against the scale this funnel is proved at: the recorded error_margin (checked by
    // provenance), else a re-proof of this funnel with every bound x c_run.
    const auto backend = sdp::MakeBackend(ctx.scenario.synthesis.solver);
    const funnel::FunnelBounds& b = cert.bounds;
    record.flight_calibration = verify::CalibrateFlights(
        campaigns.back(), vc.flight_alpha, vc.flight_delta, std::string(EnumName(vc.flight_start)), flight_seed,
        cert.solution.constants.error_scale, certified, [&](double c, std::string* why) {
          if (!certified) {
            *why = "the certificate itself does not hold";
            return false;
          }
          return verify::HoldsWithErrorScale(problem, b.bound, b.R_max, cert.solution, c, *backend, SolverOptionsFor(ctx),
                                             why);
        },
        problem.bound_margins());
    record.passed = record.passed && record.flight_calibration->certified_per_flight;
    spdlog::log(record.flight_calibration->certified_per_flight ? spdlog::level::info : spdlog::level::err, "verify: {}",
                verify::FlightStatementLine(*record.flight_calibration));
  }
  // What the verdict assumes rather than proves, each with its settings (docs/verify.md § Premises),
  // for the scenario of the design verified (design.chosen applied).
  const std::vector<verify::Premise> premises = verify::CertificatePremises(problem.scenario(), record, errors);
  nlohmann::json vj = verify::VerifyToJson(record);
  vj["premises"] = verify::PremisesToJson(premises);
  WriteFileAtomic(ctx.out_dir / "verify.json", vj.dump(2) + "\n");
  if (!ctx.quiet) PrintVerification(ctx, record, checks.gain_note, errors, premises, map.has_value(), vision_contained, clock.Seconds());
  if (certified && !vision_contained) {
    const verify::MonteCarloResult& vis = campaigns[1];
    spdlog::error("verify: vision in the loop: {:.1f} % of {} runs stayed in the funnel, {:.1f} % control in R_max, peak "
                  "torque {:.3f} N m (the certificate itself holds); first failure: {}",
                  100 * vis.fraction_in_funnel, vis.runs, 100 * vis.fraction_control_in_Rmax, vis.max_torque_Nm,
                  vis.failures.empty() ? "torque limit" : vis.failures.front());
  }
  return record.passed ? 0 : 1;
}

}  // namespace rcvs::pipeline
