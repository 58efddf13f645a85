// rcvs verify: the flags of the verify stage (src/pipeline/verify_stage.cc holds the stage).
#include "app/common.h"
#include "core/cluster.h"
#include "core/error.h"
#include "pipeline/pipeline.h"

namespace rcvs::app {

void RegisterVerifyCommand(CLI::App& app, int* exit_code) {
  static CommonOptions opt_storage;  // flag storage: lives as long as the process
  auto* opt = &opt_storage;
  static int vision_runs_storage = 0;  // used only when the flag is given
  auto* vision_runs = &vision_runs_storage;
  static int flight_runs_storage = 0;  // used only when the flag is given
  auto* flight_runs = &flight_runs_storage;
  auto* cmd = app.add_subcommand("verify", "Re-check funnel.json: dense LMI check, gamma margins, closed-loop Monte Carlo "
                                           "with model errors and with the camera and CNN in the loop");
  AddCommonFlags(cmd, opt);
  cmd->add_option("--vision-runs", *vision_runs,
                  "Vision-in-the-loop runs (overrides verify.vision_runs; 0: none; needs model.rcvsnet otherwise)");
  cmd->add_option("--flight-runs", *flight_runs,
                  "Calibration flights of the per-flight statement (overrides verify.flight_runs; 0: none; they run "
                  "only with vision runs)");
  cmd->callback([cmd, opt, vision_runs, flight_runs, exit_code] {
    RunContext ctx = MakeContext(*opt);
    if (cmd->count("--vision-runs") > 0) {
      if (*vision_runs < 0 || *vision_runs > 100000) {
        throw InputError("--vision-runs: " + std::to_string(*vision_runs) + " is not in 0..100000");
      }
      ctx.scenario.verify.vision_runs = *vision_runs;
    }
    if (cmd->count("--flight-runs") > 0) {
      if (*flight_runs < 0 || *flight_runs > 1000000) {
        throw InputError("--flight-runs: " + std::to_string(*flight_runs) + " is not in 0..1000000");
      }
      ctx.scenario.verify.flight_runs = *flight_runs;
      if (auto err = ctx.scenario.Validate()) throw InputError("--flight-runs: " + *err);
    }
    // Under mpirun the Monte Carlo runs are split over the ranks (docs/sweep.md).
    if (Cluster::Job().size() > 1) ctx.job = &Cluster::Job();
    *exit_code = pipeline::RunStageOnJob(pipeline::MakeStageRunner(), "verify", ctx).status;
  });
}

}  // namespace rcvs::app
