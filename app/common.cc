#include "app/common.h"

#include <deque>

#include "core/error.h"
#include "core/log.h"
#include "report/report.h"

namespace rcvs::app {

void AddCommonFlags(CLI::App* cmd, CommonOptions* opt) {
  cmd->add_option("--scenario", opt->scenario_path, "Scenario file (TOML); default: the built-in scenario");
  cmd->add_option("--out", opt->out_dir, "Run directory for all artifacts")->capture_default_str();
  cmd->add_flag("--force", opt->force, "Re-run even if the stage's inputs are unchanged");
  cmd->add_option("--threads", opt->threads, "Worker threads")->capture_default_str();
  cmd->add_option("--seed", opt->seed, "Override the scenario's seeds.base");
  cmd->add_flag("--quiet", opt->quiet, "Only warnings and errors");
}

CLI::App* RegisterStageCommand(CLI::App& app, int* exit_code, const std::string& stage, const std::string& description) {
  static std::deque<CommonOptions> storage;  // flag storage: stable addresses, lives as long as the process
  auto* opt = &storage.emplace_back();
  auto* cmd = app.add_subcommand(stage, description);
  AddCommonFlags(cmd, opt);
  cmd->callback([opt, exit_code, stage] {
    const RunContext ctx = MakeContext(*opt);
    *exit_code = MakeStageRunner().Run(stage, ctx).status;
  });
  return cmd;
}

RunContext MakeContext(const CommonOptions& opt) {
  RunContext ctx;
  ctx.scenario = opt.scenario_path.empty() ? DefaultScenario() : LoadScenario(opt.scenario_path);
  if (opt.threads < 1 || opt.threads > 256) {
    throw InputError("--threads: " + std::to_string(opt.threads) + " is not in 1..256");
  }
  if (opt.seed != -1) {
    if (opt.seed < 0) throw InputError("--seed: must be >= 0, got " + std::to_string(opt.seed));
    ctx.scenario.seeds.base = opt.seed;
  }
  if (opt.out_dir.empty()) throw InputError("--out: the run directory must not be empty");
  ctx.out_dir = opt.out_dir;
  ctx.threads = opt.threads;
  ctx.force = opt.force;
  ctx.quiet = opt.quiet;
  return ctx;
}

StageRunner MakeStageRunner() {
  StageRunner r;
  r.Add({"nominal",
         {"orbit", "relative_orbit", "ego", "camera", "horizon", "constraints", "initial", "guidance", "controller"},
         {},
         {"nominal.csv"},
         RunNominalStage});
  r.Add({"dataset",
         {"orbit", "relative_orbit", "target", "ego", "camera", "horizon", "constraints", "initial", "guidance",
          "controller", "render", "dataset", "scaling", "seeds"},
         {"nominal"},
         {"dataset/S0/labels.csv", "dataset/S1/labels.csv", "dataset/S2/labels.csv"},
         RunDatasetStage});
  r.Add({"train", {"camera", "render", "train", "seeds"}, {"dataset"}, {"model.rcvsnet", "training_curve.csv"},
         RunTrainStage});
  r.Add({"errmodel",
         {"orbit", "relative_orbit", "target", "ego", "camera", "gyro", "errmodel", "scaling", "seeds"},
         {"nominal", "dataset", "train"},
         {"error_model.json", "error_samples.csv"},
         RunErrmodelStage});
  r.Add({"synthesize",
         {"orbit", "relative_orbit", "ego", "camera", "horizon", "constraints", "initial", "guidance", "scaling", "synthesis",
          "synthetic_error", "seeds"},
         {"nominal", "errmodel"},
         {"funnel.json", "funnel_uniform.json", "gains.csv", "gains.json"},
         RunSynthesizeStage});
  r.Add({"verify",
         {"orbit", "relative_orbit", "ego", "camera", "horizon", "constraints", "initial", "guidance", "scaling", "synthesis",
          "synthetic_error", "verify", "seeds"},
         {"nominal", "errmodel", "synthesize"},
         {"verify.json", "mc_trajectories.csv"},
         RunVerifyStage,
         // Vision in the loop renders images and runs the CNN of the train stage.
         {{[](const Scenario& s) { return s.verify.vision_runs > 0; }, {"target", "render", "gyro"}, {"train"}}}});
  r.Add({"report",
         {"orbit", "relative_orbit", "target", "ego", "camera", "horizon", "constraints", "render", "scaling",
          "synthesis", "synthetic_error", "seeds"},
         {"nominal", "errmodel", "synthesize", "verify"},
         report::ReportArtifacts(),
         RunReportStage});
  return r;
}

}  // namespace rcvs::app
