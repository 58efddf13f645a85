// rcvs synthesize: Q_max/R_max, the γ-iteration (Q- and M-problems) → funnel.json, and the
// uniform-error baseline → funnel_uniform.json (docs/funnel.md, docs/theory.md).
#include <malloc.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <future>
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
#include "perception/perception_map.h"
#include "perception/pose_net.h"
#include "sdp/solver.h"
#include "verify/verify.h"
#include "verify/vision.h"

namespace rcvs::pipeline {

namespace fs = std::filesystem;

sdp::SolverOptions SolverOptionsFor(const RunContext&) {
  sdp::SolverOptions o;
  o.max_iterations = 200;
  return o;
}

namespace {

/// One round of the design flights (docs/funnel.md § Margins from design flights).
struct DesignFlightRound {
  int flights = 0;
  std::uint64_t seed = 0;
  std::array<double, 4> margins{};  ///< the bounds' margins the round's funnel was synthesised with
  std::array<double, 4> worst{};    ///< per bound: the pilots' worst ratio / margin
  int contained = 0;                ///< flights in the funnel and every limit
  std::array<double, 4> asked{};    ///< the margins asked for (= margins when none is raised)
  bool exceeded = false;            ///< some bound's worst ratio × headroom is above its margin
  std::string outcome;              ///< "kept", "re-synthesised", or why the new design was not taken
  double seconds = 0.0;
};

/// The design flights: `flights` pilot flights with the camera and the CNN in the loop on the
/// funnel `fj` (read back as verify reads it), their own seed per round.
DesignFlightRound FlyDesignRound(const RunContext& ctx, const guidance::NominalTrajectory& nominal,
                                 const errormodel::ErrorProfile& errors, const perception::PerceptionMap& map,
                                 const nlohmann::json& fj, int round) {
  Stopwatch clock;
  const auto& syn = ctx.scenario.synthesis;
  const funnel::FunnelCertificate cert =
      funnel::FunnelCertificateFromJson(ctx.scenario, nominal, errors, fj, "funnel.json (design flights)");
  DesignFlightRound r;
  r.flights = syn.design_flights;
  r.seed = DesignFlightSeed(ctx.scenario.seeds.base, round);
  r.margins = cert.problem->bound_margins();
  verify::MonteCarloOptions fo = verify::MonteCarloOptions::FromConfig(ctx.scenario.verify, r.seed, ctx.threads);
  fo.runs = syn.design_flights;
  fo.control_rate_hz = ctx.scenario.verify.vision_rate_hz;
  fo.boundary_fraction = ctx.scenario.verify.flight_start == FlightStart::kBoundary ? 1.0 : 0.0;
  fo.record_runs = 0;
  fo.job = ctx.job;
  const verify::MonteCarloResult mc = verify::RunVisionMonteCarlo(
      *cert.problem, cert.solution, cert.bounds.R_max, fo, verify::MakeCameraMeasurement(ctx.scenario, map, ctx.threads, r.seed));
  for (size_t i = 0; i < mc.run_bound_scores.size(); ++i) {
    for (size_t b = 0; b < 4; ++b) r.worst[b] = std::max(r.worst[b], mc.run_bound_scores[i][b]);
    r.contained += mc.run_contained[i];
  }
  // A bound whose worst pilot ratio × headroom exceeds 1 (relative to its margin) asks for that
  // margin, within its declared range [setting, design_max_margin].
  const std::array<double, 4> floor = syn.BoundMargins();
  for (size_t b = 0; b < 4; ++b) {
    const double want = r.margins[b] * r.worst[b] * syn.design_flight_headroom;
    r.exceeded = r.exceeded || !(want <= r.margins[b]);
    r.asked[b] = want > r.margins[b] ? std::clamp(want, floor[b], std::max(floor[b], syn.design_max_margin)) : r.margins[b];
    if (!std::isfinite(want)) r.asked[b] = std::max(floor[b], syn.design_max_margin);
  }
  r.seconds = clock.Seconds();
  return r;
}

nlohmann::json DesignFlightsToJson(const Scenario& s, const std::vector<DesignFlightRound>& rounds) {
  nlohmann::json j;
  j["flights_per_round"] = s.synthesis.design_flights;
  j["headroom"] = s.synthesis.design_flight_headroom;
  j["max_rounds"] = s.synthesis.design_flight_rounds;
  j["max_margin"] = s.synthesis.design_max_margin;
  j["start"] = std::string(EnumName(s.verify.flight_start));
  nlohmann::json arr = nlohmann::json::array();
  for (const auto& r : rounds) {
    nlohmann::json o;
    o["flights"] = r.flights;
    o["seed"] = r.seed;
    o["margins"] = funnel::BoundMarginsToJson(r.margins);
    nlohmann::json w = nlohmann::json::object();
    for (int b = 0; b < 4; ++b)
      w[b == 0 ? "scalar" : errormodel::ErrorChannelName(b - 1)] =
          std::isfinite(r.worst[static_cast<size_t>(b)]) ? nlohmann::json(r.worst[static_cast<size_t>(b)]) : nlohmann::json("inf");
    o["worst_over_margin"] = w;
    o["contained"] = r.contained;
    o["asked"] = funnel::BoundMarginsToJson(r.asked);
    o["outcome"] = r.outcome;
    o["seconds"] = r.seconds;
    arr.push_back(o);
  }
  j["rounds"] = arr;
  return j;
}

std::string MarginsText(const std::array<double, 4>& m) {
  return fmt::format("scalar {:.3f}, roll {:.3f}, line of sight {:.3f}, rate {:.3f}", m[0], m[1], m[2], m[3]);
}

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
  // With two or more threads the Q-problems are solved in child processes, so that the
  // independent ones (the offset budget's candidates, the uniform baseline beside the exit
  // tightening) run at once; the outcome is the same either way (SolverOptions::own_process).
  opt.solver.own_process = ctx.threads > 1;
  // A fork copies the page tables of all the memory the process holds.  An earlier stage of
  // this process (the training, under src/perception/pose_net.cc's M_TRIM_THRESHOLD) may keep
  // its freed memory mapped; it is returned first, so that each solve's fork copies what is in use.
  if (opt.solver.own_process) malloc_trim(0);
  // One cache for every solve of the stage: the channels' μ searches at γ = 0 are the same
  // Q-problems (the channel does not enter), as are the node bounds (sdp::SolveCache).
  opt.solver.cache = std::make_shared<sdp::SolveCache>();
  if (!flags.export_sdpa_dir.empty()) {
    // The first Q-problem the synthesis solves (funnel::StartingQProblemInput for the first gain
    // schedule tried) in SDPA sparse format (at γ = 0 the channel does not enter).
    const funnel::GainSource first_gain = ctx.scenario.synthesis.gain_schedule.value_or(funnel::GainSource::kTracking);
    const funnel::FunnelProblem problem(ctx.scenario, nominal, errors, funnel::NonlinearityChannel::kPaper, first_gain);
    const funnel::QProblemInput in = funnel::StartingQProblemInput(problem, funnel::ComputeNodeBounds(problem, *backend, opt.solver));
    sdp::Program prog;
    std::vector<sdp::SymmetricVariable> Q;
    std::vector<sdp::MatrixVariable> Y;
    std::vector<funnel::LmiGainMultiplierVariables> m;
    funnel::BuildQProblem(problem, in, funnel::ComputeQProblemConstants(problem, in), &prog, &Q, &Y, &m);
    fs::create_directories(flags.export_sdpa_dir);
    const std::string path = (fs::path(flags.export_sdpa_dir) / "qproblem_iteration0.dat-s").string();
    sdp::WriteSdpaFile(prog, path);
    spdlog::info("synthesize: exported the first Q-problem ({} variables, {} LMIs) to {}", prog.num_variables(),
                 prog.lmis().size(), path);
  }
  // The uniform baseline (one s and one l for the whole horizon) of a kept design, started when
  // the design is kept and run beside its exit tightening; a later design (the design flights'
  // re-synthesis) starts another, and the last one started is the final design's.
  struct Baseline {
    std::optional<funnel::FunnelProblem> problem;
    funnel::FunnelSynthesis synthesis;
  };
  std::vector<std::future<Baseline>> baselines;
  auto run_baseline = [&nominal, &errors, &backend, opt](const Scenario& design, funnel::NonlinearityChannel channel,
                                                               funnel::GainSource gain) {
    // Its entry, tightened at the same entry_fraction, is what is compared; the tightening's
    // re-linearisation and the exit refinements (they change only the exit) are not spent on it.
    Scenario uniform_scenario = design;
    uniform_scenario.synthesis.exit_refinements = 0;
    Baseline b;
    b.problem.emplace(uniform_scenario, nominal, errors.Uniform(), channel, gain);
    funnel::GammaIterationOptions uni_opt = opt;
    uni_opt.diagnose_every_mu = false;  // a comparison, not the user's funnel: a short diagnosis suffices
    uni_opt.on_design_kept = nullptr;
    uni_opt.relinearise_exit = false;
    try {
      b.synthesis = funnel::RunGammaIteration(*b.problem, *backend, uni_opt);
    } catch (const RunError& e) {
      // A baseline that cannot be posed (e.g. the uniform error's torque alone exceeds the fixed
      // gain's room) is an infeasible baseline, recorded as such; the certified funnel stands.
      b.synthesis.converged = false;
      b.synthesis.message = e.what();
    }
    return b;
  };
  opt.on_design_kept = [&](const Scenario& design, const funnel::FunnelProblem& kept) {
    baselines.push_back(std::async(std::launch::async, run_baseline, design, kept.channel(), kept.gain_schedule()));
  };
  std::optional<funnel::FunnelProblem> chosen;
  // The synthesis, and the design search when it fails on the torque budget (docs/funnel.md
  // § Design search); `design.scenario` is the kept design's.
  funnel::DesignSearchResult design = funnel::SynthesizeWithDesignSearch(ctx.scenario, nominal, errors, *backend, opt, &chosen);
  nlohmann::json fj;
  if (design.synthesis.converged && design.synthesis.solution.ok()) {
    fj = funnel::FunnelToJson(*chosen, design.synthesis, nominal);
    fj["design"] = funnel::DesignToJson(ctx.scenario, design);
  }
  // The design flights (docs/funnel.md § Margins from design flights): pilot flights on the
  // funnel; the bounds they exceed get a margin and the funnel is re-synthesised, a bounded number
  // of times.  A re-synthesis that fails keeps the last certified funnel.
  std::vector<DesignFlightRound> rounds;
  if (ctx.scenario.synthesis.design_flights > 0 && !fj.is_null()) {
    const fs::path model = ctx.out_dir / "model.rcvsnet";
    if (!fs::exists(model)) {
      throw InputError("synthesis.design_flights = " + std::to_string(ctx.scenario.synthesis.design_flights) + " needs " +
                       model.string() + " (written by `rcvs train`): the pilot flights fly the CNN");
    }
    const perception::PerceptionMap map(ctx.scenario,
                                        perception::PoseNet::Load(model, ctx.scenario.camera.width_px, ctx.scenario.camera.height_px));
    for (int round = 0;; ++round) {
      DesignFlightRound r = FlyDesignRound(ctx, nominal, errors, map, fj, round);
      spdlog::info("synthesize: design flights, round {}: {} flights ({} contained) on margins {}: worst ratio / margin {}",
                   round, r.flights, r.contained, MarginsText(r.margins), MarginsText(r.worst));
      if (!r.exceeded || r.asked == r.margins) {
        r.outcome = !r.exceeded ? "kept: every bound's worst pilot ratio x headroom is within its margin"
                                : "kept: the pilots ask for more than synthesis.design_max_margin = " +
                                      FormatShort(ctx.scenario.synthesis.design_max_margin, 4);
        rounds.push_back(r);
        break;
      }
      if (round >= ctx.scenario.synthesis.design_flight_rounds) {
        r.outcome = "kept: the pilots ask for margins " + MarginsText(r.asked) + ", but the re-syntheses (synthesis.design_flight_rounds = " +
                    std::to_string(ctx.scenario.synthesis.design_flight_rounds) + ") are spent";
        rounds.push_back(r);
        break;
      }
      std::vector<std::pair<std::string, std::string>> overrides;
      for (int b = 0; b < 4; ++b) overrides.emplace_back(funnel::BoundMarginField(b), FormatFull(r.asked[static_cast<size_t>(b)]));
      const Scenario raised = WithOverrides(ctx.scenario, overrides, "design flights");
      std::optional<funnel::FunnelProblem> next_problem;
      funnel::DesignSearchResult next = funnel::SynthesizeWithDesignSearch(raised, nominal, errors, *backend, opt, &next_problem);
      if (!next.synthesis.converged || !next.synthesis.solution.ok()) {
        r.outcome = "kept the last funnel: the synthesis at margins " + MarginsText(r.asked) + " failed: " + next.synthesis.message;
        spdlog::warn("synthesize: design flights: {}", r.outcome);
        rounds.push_back(r);
        break;
      }
      r.outcome = "re-synthesised at margins " + MarginsText(r.asked);
      spdlog::info("synthesize: design flights: {}", r.outcome);
      rounds.push_back(r);
      // The new design: the margins recorded as chosen freedoms (verify rebuilds the problem
      // from the scenario and design.chosen), beside the bandwidth search's.
      next.scenario = raised;
      for (int b = 0; b < 4; ++b) {
        if (r.asked[static_cast<size_t>(b)] != ctx.scenario.synthesis.BoundMargins()[static_cast<size_t>(b)])
          next.chosen.emplace_back(funnel::BoundMarginField(b), r.asked[static_cast<size_t>(b)]);
      }
      next.attempts.insert(next.attempts.begin(), design.attempts.begin(), design.attempts.end());
      design = std::move(next);
      chosen = std::move(next_problem);
      fj = funnel::FunnelToJson(*chosen, design.synthesis, nominal);
      fj["design"] = funnel::DesignToJson(ctx.scenario, design);
    }
    fj["design"]["flights"] = DesignFlightsToJson(ctx.scenario, rounds);
  }
  const funnel::FunnelSynthesis& syn = design.synthesis;
  const Scenario& scenario = design.scenario;
  if (!ctx.quiet && design.attempts.size() > 1) {
    std::printf("design attempts (synthesis.design = \"%s\"%s):\n", std::string(EnumName(ctx.scenario.synthesis.design)).c_str(),
                rounds.empty() ? "" : ", and the design flights' re-syntheses");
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
  if (!ctx.quiet) {
    for (size_t i = 0; i < rounds.size(); ++i) {
      const DesignFlightRound& r = rounds[i];
      std::printf("design flights, round %zu: %d flights (%d contained), margins %s; worst ratio / margin %s; %s (%.1f s)\n", i,
                  r.flights, r.contained, MarginsText(r.margins).c_str(), MarginsText(r.worst).c_str(), r.outcome.c_str(),
                  r.seconds);
    }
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
  WriteFileAtomic(ctx.out_dir / "funnel.json", fj.dump(1) + "\n");
  WriteFileAtomic(ctx.out_dir / "gains.csv", [&](std::ostream& os) { funnel::WriteGainsCsv(os, problem, syn.solution); });
  WriteFileAtomic(ctx.out_dir / "gains.json", funnel::GainsToJson(problem, syn.solution).dump(1) + "\n");

  // The final design's baseline: the last one started (every started one is waited for; should
  // none have been, it runs now).
  std::optional<Baseline> last;
  for (auto& f : baselines) last = f.get();
  if (!last) last = run_baseline(scenario, problem.channel(), problem.gain_schedule());
  const funnel::FunnelProblem& uniform_problem = *last->problem;
  const funnel::FunnelSynthesis& uni = last->synthesis;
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
