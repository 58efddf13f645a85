#include "app/common.h"

#include <deque>
#include <filesystem>

#include "core/error.h"
#include "core/log.h"
#include "pipeline/pipeline.h"

namespace rcvs::app {

void AddCommonFlags(CLI::App* cmd, CommonOptions* opt) {
  cmd->add_option("--scenario", opt->scenario_path, "Scenario file (TOML); default: the built-in scenario");
  cmd->add_option("--out", opt->out_dir, "Run directory for all artifacts")->capture_default_str();
  cmd->add_flag("--force", opt->force, "Re-run even if the stage's inputs are unchanged");
  cmd->add_option("--threads", opt->threads, "Worker threads")->capture_default_str();
  cmd->add_option("--seed", opt->seed, "Override the scenario's seeds.base (a whole number in 0..2^53)");
  cmd->add_flag("--quiet", opt->quiet, "Only warnings and errors");
}

CLI::App* RegisterStageCommand(CLI::App& app, int* exit_code, const std::string& stage, const std::string& description) {
  static std::deque<CommonOptions> storage;  // flag storage: stable addresses, lives as long as the process
  auto* opt = &storage.emplace_back();
  auto* cmd = app.add_subcommand(stage, description);
  AddCommonFlags(cmd, opt);
  cmd->callback([opt, exit_code, stage] {
    const RunContext ctx = MakeContext(*opt);
    *exit_code = pipeline::MakeStageRunner().Run(stage, ctx).status;
  });
  return cmd;
}

RunContext MakeContext(const CommonOptions& opt) {
  RunContextRequest r;
  r.scenario = opt.scenario_path.empty() ? DefaultScenario() : LoadScenario(opt.scenario_path);
  r.out_dir = opt.out_dir;
  r.threads = opt.threads;
  r.force = opt.force;
  r.quiet = opt.quiet;
  r.seed = opt.seed;
  return MakeRunContext(std::move(r));
}

}  // namespace rcvs::app
