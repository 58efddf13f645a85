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
    *exit_code = pipeline::MakeStageRunner().Run(stage, ctx).status;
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
  std::error_code ec;
  if (std::filesystem::exists(opt.out_dir, ec) && !std::filesystem::is_directory(opt.out_dir, ec)) {
    throw InputError("--out: '" + opt.out_dir + "' exists and is not a directory");
  }
  RequireWritableLocation("--out", opt.out_dir);
  ctx.out_dir = opt.out_dir;
  ctx.threads = opt.threads;
  ctx.force = opt.force;
  ctx.quiet = opt.quiet;
  return ctx;
}


}  // namespace rcvs::app
