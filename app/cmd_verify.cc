// rcvs verify: re-check the certificate in funnel.json (SPEC §8.2) → verify.json.  Exit 0 only
// if every condition held and 100 % of the Monte Carlo runs stayed in the funnel.
#include <cstdio>
#include <filesystem>

#include "app/common.h"
#include "core/error.h"
#include "core/io.h"
#include "core/log.h"
#include "funnel/certificate.h"
#include "funnel/qmax.h"
#include "sdp/solver.h"
#include "verify/verify.h"

namespace rcvs::app {

namespace fs = std::filesystem;

NominalTrajectory LoadNominal(const RunContext& ctx);
ErrorProfile LoadErrorProfile(const RunContext& ctx, const NominalTrajectory& nominal);

int RunVerifyStage(const RunContext& ctx) {
  Stopwatch clock;
  const NominalTrajectory nominal = LoadNominal(ctx);
  const ErrorProfile errors = LoadErrorProfile(ctx, nominal);
  const FunnelProblem problem(ctx.scenario, nominal, errors);
  const fs::path path = ctx.out_dir / "funnel.json";
  const nlohmann::json fj = [&] {
    try {
      return nlohmann::json::parse(ReadFile(path, "funnel.json"));
    } catch (const nlohmann::json::exception& e) {
      throw InputError(path.string() + ": not valid JSON (" + e.what() + ")");
    }
  }();
  const QProblemSolution sol = FunnelSolutionFromJson(problem, fj, path.string());
  std::vector<Mat6> bound;
  std::vector<Mat3> R_max;
  const Mat6 D = problem.D();
  const Mat3 Du = problem.Du();
  for (const auto& node : fj.at("nodes")) {
    Mat6 Qb;
    Mat3 R;
    for (int i = 0; i < 6; ++i)
      for (int j = 0; j < 6; ++j) Qb(i, j) = node.at("Q_bound")[i][j].get<double>();
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) R(i, j) = node.at("R_max")[i][j].get<double>();
    bound.push_back(D * Qb * D);
    R_max.push_back(Du * R * Du);
  }
  const auto& vc = ctx.scenario.verify;
  const DenseCheckResult dense = DenseCertificateCheck(problem, sol, bound, R_max, vc.dense_points_per_interval);
  spdlog::info("verify: dense check on {} points: {}", dense.points, dense.holds ? "holds" : "VIOLATED");
  const GammaCheckResult gamma =
      RecheckGamma(problem, sol, vc.gamma_sample_factor * ctx.scenario.synthesis.samples_per_interval, ctx.threads,
                   static_cast<std::uint64_t>(ctx.scenario.seeds.base), vc.dense_points_per_interval);
  spdlog::info("verify: gamma re-estimated with {}x samples: min margin {:.3f}, max |K~| {:.3f} <= k_bar {:.3f}",
               vc.gamma_sample_factor, gamma.min_margin, gamma.max_gain_scaled, gamma.k_bar);
  MonteCarloOptions mo;
  mo.runs = vc.mc_runs;
  mo.boundary_fraction = vc.boundary_fraction;
  mo.worst_case_fraction = vc.worst_case_fraction;
  mo.control_rate_hz = vc.control_rate_hz;
  mo.threads = ctx.threads;
  mo.seed = static_cast<std::uint64_t>(ctx.scenario.seeds.base) + 101;
  MonteCarloResult mc = RunModelMonteCarlo(problem, sol, R_max, mo);
  const bool certified = dense.holds && gamma.holds && mc.fraction_in_funnel == 1.0 &&
                         mc.fraction_control_in_Rmax == 1.0 && mc.max_torque_Nm <= ctx.scenario.constraints.u_max_Nm;
  WriteFileAtomic(ctx.out_dir / "mc_trajectories.csv", McTrajectoriesToCsv({mc}));
  WriteFileAtomic(ctx.out_dir / "verify.json", VerifyToJson(dense, gamma, {mc}, certified).dump(2) + "\n");
  if (!ctx.quiet) {
    std::printf("verification of %s\n", path.c_str());
    for (const auto& c : dense.conditions) {
      std::printf("  %-62s worst %+.3e at t = %6.2f s  %s\n", c.name.c_str(), c.worst, c.t_worst, c.holds ? "ok" : "VIOLATED");
    }
    std::printf("  gamma re-estimated (%dx samples): min relative margin %.3f; max |K~(t)| %.4f vs gamma_e %.4f  %s\n",
                vc.gamma_sample_factor, gamma.min_margin, gamma.max_gain_scaled, gamma.k_bar, gamma.holds ? "ok" : "VIOLATED");
    std::printf("  Monte Carlo (%d runs, %.0f Hz ZOH): %.1f %% in the funnel, %.1f %% control in E_Rmax, worst max V %.4f, "
                "terminal pointing error median %.4f deg, p95 %.4f deg, %.1f s\n",
                mc.runs, vc.control_rate_hz, 100 * mc.fraction_in_funnel, 100 * mc.fraction_control_in_Rmax,
                mc.worst_max_V, mc.terminal_error_median_deg, mc.terminal_error_p95_deg, mc.seconds);
    std::printf("  peak torque in the Monte Carlo %.4f N m (limit %.4f)\n", mc.max_torque_Nm, ctx.scenario.constraints.u_max_Nm);
    for (const auto& f : mc.failures) std::printf("    %s\n", f.c_str());
    std::printf("  certificate %s (%.1f s)\n", certified ? "HOLDS" : "DOES NOT HOLD", clock.Seconds());
  }
  return certified ? 0 : 1;
}

void RegisterVerifyCommand(CLI::App& app, int* exit_code) {
  RegisterStageCommand(app, exit_code, "verify", "Re-check funnel.json: dense LMI check, gamma margins, closed-loop Monte Carlo");
}

}  // namespace rcvs::app
