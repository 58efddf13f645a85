// rcvs synthesize: Q_max/R_max, the γ-iteration (Q- and M-problems) → funnel.json, and the
// uniform-error baseline → funnel_uniform.json (docs/funnel.md, docs/theory.md).
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>

#include "pipeline/pipeline.h"
#include "core/error.h"
#include "core/io.h"
#include "core/log.h"
#include "core/seeds.h"
#include "errormodel/error_model.h"
#include "funnel/certificate.h"
#include "funnel/design_search.h"
#include "sdp/solver.h"

namespace rcvs::pipeline {

namespace fs = std::filesystem;

sdp::SolverOptions SolverOptionsFor(const RunContext&) {
  sdp::SolverOptions o;
  o.max_iterations = 200;
  return o;
}

namespace {
double EntryVolume(const funnel::FunnelProblem& p, const funnel::FunnelSynthesis& s) {
  return std::pow(funnel::QToPhysical(p, s.solution.Q[0]).determinant(), 1.0 / 6.0);
}
}  // namespace

int RunSynthesizeStage(const RunContext& ctx, const SynthesizeOptions& flags) {
  Stopwatch clock;
  const guidance::NominalTrajectory nominal = LoadNominal(ctx);
  const errormodel::ErrorProfile errors = LoadErrorProfile(ctx, nominal);
  const auto backend = sdp::MakeBackend(ctx.scenario.synthesis.solver);
  funnel::GammaIterationOptions opt;
  opt.threads = ctx.threads;
  opt.seed = StageSeed(ctx.scenario.seeds.base, "synthesize");
  opt.solver = SolverOptionsFor(ctx);
  // One cache for every solve of the stage: the channels' μ searches at γ = 0 are the same
  // Q-problems (the channel does not enter), as are the node bounds (sdp::SolveCache).
  opt.solver.cache = std::make_shared<sdp::SolveCache>();
  if (!flags.export_sdpa_dir.empty()) {
    // The first Q-problem (γ = 0 on the original Q_max) in SDPA sparse format (at γ = 0 the
    // channel does not enter).
    const funnel::FunnelProblem problem(ctx.scenario, nominal, errors);
    const auto bounds = funnel::ComputeNodeBounds(problem, *backend, opt.solver);
    funnel::QProblemInput in;
    for (const auto& b : bounds) {
      in.bound.push_back(b.Q_max);
      in.R_max.push_back(b.R_max);
    }
    in.gamma.assign(problem.num_nodes() - 1, 0.0);
    sdp::Program prog;
    std::vector<sdp::SymmetricVariable> Q;
    std::vector<sdp::MatrixVariable> Y;
    std::vector<std::array<sdp::Variable, 5>> m;
    funnel::BuildQProblem(problem, in, funnel::ComputeQProblemConstants(problem, in), &prog, &Q, &Y, &m);
    fs::create_directories(flags.export_sdpa_dir);
    const std::string path = (fs::path(flags.export_sdpa_dir) / "qproblem_iteration0.dat-s").string();
    sdp::WriteSdpaFile(prog, path);
    spdlog::info("synthesize: exported the first Q-problem ({} variables, {} LMIs) to {}", prog.num_variables(),
                 prog.lmis().size(), path);
  }
  std::optional<funnel::FunnelProblem> chosen;
  // The synthesis, and the design search when it fails on the torque budget (docs/funnel.md
  // § Design search); `design.scenario` is the kept design's.
  const funnel::DesignSearchResult design =
      funnel::SynthesizeWithDesignSearch(ctx.scenario, nominal, errors, *backend, opt, &chosen);
  const funnel::FunnelSynthesis& syn = design.synthesis;
  const Scenario& scenario = design.scenario;
  if (!ctx.quiet && design.attempts.size() > 1) {
    std::printf("design search (synthesis.design = \"auto\"):\n");
    for (size_t i = 0; i < design.attempts.size(); ++i) {
      const auto& a = design.attempts[i];
      std::printf("  %zu: tracking bandwidth %.4f rad/s, roll %.4f rad/s (fraction %.3f, gain %s): %s%s, %.1f s\n", i,
                  a.tracking_bandwidth_rad_s, a.tracking_roll_bandwidth_rad_s, a.bandwidth_fraction, a.gain_schedule.c_str(),
                  a.converged ? "certified" : ("not certified, " + a.binding).c_str(),
                  std::isfinite(a.torque_needed_Nm) ? fmt::format(" (needs about {:.3g} N m)", a.torque_needed_Nm).c_str() : "",
                  a.seconds);
    }
    std::printf("  %s\n", design.verdict.c_str());
  }
  if (!syn.converged || !syn.solution.ok()) {
    // The search's verdict first: a sweep keeps the last error as the case's reason.
    spdlog::error("synthesize: {}", syn.message);
    if (design.searched) spdlog::error("synthesize: design search: {}", design.verdict);
    std::printf("synthesis failed: %s\n", syn.message.c_str());
    if (design.searched) std::printf("design search: %s\n", design.verdict.c_str());
    return 1;
  }
  const funnel::FunnelProblem& problem = *chosen;
  nlohmann::json fj = funnel::FunnelToJson(problem, syn, nominal);
  fj["design"] = funnel::DesignToJson(ctx.scenario, design);
  WriteFileAtomic(ctx.out_dir / "funnel.json", fj.dump(1) + "\n");
  WriteFileAtomic(ctx.out_dir / "gains.csv", [&](std::ostream& os) { funnel::WriteGainsCsv(os, problem, syn.solution); });
  WriteFileAtomic(ctx.out_dir / "gains.json", funnel::GainsToJson(problem, syn.solution).dump(1) + "\n");

  // Uniform baseline: one s and one l for the whole horizon.  Its entry, tightened at the same
  // entry_fraction, is what is compared; the exit refinements (they change only the exit) are
  // not spent on it.
  Scenario uniform_scenario = scenario;  // the kept design's
  uniform_scenario.synthesis.exit_refinements = 0;
  const funnel::FunnelProblem uniform_problem(uniform_scenario, nominal, errors.Uniform(), problem.channel(), problem.gain_schedule());
  funnel::GammaIterationOptions uni_opt = opt;
  uni_opt.diagnose_every_mu = false;  // a comparison, not the user's funnel: a short diagnosis suffices
  funnel::FunnelSynthesis uni;
  try {
    uni = funnel::RunGammaIteration(uniform_problem, *backend, uni_opt);
  } catch (const RunError& e) {
    // A baseline that cannot be posed (e.g. the uniform error's torque alone exceeds the fixed
    // gain's room) is an infeasible baseline, recorded as such; the certified funnel stands.
    uni.converged = false;
    uni.message = e.what();
  }
  spdlog::info("synthesize: {} of {} SDP solves answered from an identical earlier one", opt.solver.cache->hits(),
               opt.solver.cache->hits() + opt.solver.cache->misses());
  double ratio = NAN;
  if (uni.converged && uni.solution.ok()) {
    WriteFileAtomic(ctx.out_dir / "funnel_uniform.json", funnel::FunnelToJson(uniform_problem, uni, nominal).dump(1) + "\n");
    ratio = EntryVolume(problem, syn) / EntryVolume(uniform_problem, uni);
  } else {
    // Still written, so that a baseline from an earlier run cannot be mistaken for this one's:
    // converged = false, no nodes (docs/funnel.md § Summary).
    spdlog::warn("synthesize: the uniform baseline did not converge: {}", uni.message);
    const errormodel::ErrorProfile u = errors.Uniform();
    const nlohmann::json fail = funnel::FunnelFailureToJson(uni.message, uniform_problem.errors().source,
                                                            u.s.empty() ? 0.0 : u.s[0], u.l.empty() ? 0.0 : u.l[0]);
    WriteFileAtomic(ctx.out_dir / "funnel_uniform.json", fail.dump(1) + "\n");
  }
  if (!ctx.quiet) {
    std::printf("funnel synthesis (%s error model, %s, %s gain schedule, %s nonlinearity channel)\n", errors.source.c_str(),
                backend->name().c_str(), std::string(EnumName(problem.gain_schedule())).c_str(),
                std::string(EnumName(problem.channel())).c_str());
    for (const auto& c : syn.channel_search) {
      std::printf("  gain %-8s channel %-6s: %s%s, %.1f s\n", std::string(EnumName(c.gain)).c_str(),
                  std::string(EnumName(c.channel)).c_str(), c.converged ? "converged" : "not converged",
                  c.converged ? fmt::format(", log det Q0~ {:.3f}, terminal pointing bound {:.3f} deg", c.log_det_Q0,
                                            c.terminal_bound_deg).c_str()
                              : "",
                  c.seconds);
    }
    std::printf("  %s\n", syn.message.c_str());
    for (const auto& r : syn.history) {
      // A μ candidate's history starts with an iteration 0 whose note names the μ (mu search);
      // a failed Q-problem's note is its message.
      const bool mu_header = std::isfinite(r.mu);
      if (mu_header) std::printf("  %s:\n", r.note.c_str());
      std::printf("  iteration %d: gamma_max %.3e  kappa %.3f (vs Q_max %.3f)  log det Q0~ %.3f  %s  %.2f s\n", r.iteration,
                  r.gamma_max, r.kappa, r.kappa_original, r.log_det_Q0, std::string(sdp::to_string(r.status)).c_str(),
                  r.qproblem_seconds);
      if (!mu_header && !r.note.empty()) std::printf("      %s\n", r.note.c_str());
    }
    if (std::isfinite(ratio)) {
      std::printf("  entry volume (det Q(t0))^(1/6): %.4e  (uniform baseline %.4e, ratio %.3f)\n", EntryVolume(problem, syn),
                  EntryVolume(uniform_problem, uni), ratio);
    } else {
      std::printf("  entry volume (det Q(t0))^(1/6): %.4e  (the uniform baseline is infeasible: no funnel with one s, l)\n",
                  EntryVolume(problem, syn));
    }
    std::printf("  time %.1f s (gamma-iteration %.1f s)\n", clock.Seconds(), syn.seconds);
  }
  return 0;
}

}  // namespace rcvs::pipeline
