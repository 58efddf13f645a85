// rcvs synthesize: the flags of the synthesize stage (src/pipeline/synthesize_stage.cc holds the stage).
#include "app/common.h"
#include "pipeline/pipeline.h"

namespace rcvs::app {

void RegisterSynthesizeCommand(CLI::App& app, int* exit_code) {
  static CommonOptions opt_storage;  // flag storage: lives as long as the process
  auto* opt = &opt_storage;
  struct Flags {
    pipeline::SynthesizeOptions options;
    std::string error_model;  // overrides synthesis.error_model
  };
  static Flags flags_storage;  // flag storage: lives as long as the process
  auto* flags = &flags_storage;
  auto* cmd = app.add_subcommand("synthesize", "Synthesize the robust funnel (gamma-iteration) and write funnel.json");
  AddCommonFlags(cmd, opt);
  cmd->add_option("--export-sdpa", flags->options.export_sdpa_dir, "Also write the first Q-problem in SDPA sparse format (.dat-s) to DIR");
  cmd->add_option("--error-model", flags->error_model, "Perception error model: auto, synthetic or learned (overrides synthesis.error_model)");
  cmd->callback([opt, flags, exit_code] {
    RunContext ctx = MakeContext(*opt);
    if (!flags->error_model.empty()) {
      ctx.scenario.synthesis.error_model = ParseChoice<ErrorModelSource>(flags->error_model, "--error-model");
    }
    if (!flags->options.export_sdpa_dir.empty()) {
      *exit_code = pipeline::RunSynthesizeStage(ctx, flags->options);
      return;
    }
    *exit_code = pipeline::MakeStageRunner().Run("synthesize", ctx).status;
  });
}

}  // namespace rcvs::app
