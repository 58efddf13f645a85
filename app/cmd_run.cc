// rcvs run: every stage in order in one run directory, skipping the ones whose inputs are
// unchanged; a per-stage time table at the end.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "app/common.h"
#include "pipeline/pipeline.h"
#include "core/log.h"

namespace rcvs::app {


void RegisterRunCommand(CLI::App& app, int* exit_code) {
  static CommonOptions opt_storage;  // flag storage: lives as long as the process
  auto* opt = &opt_storage;
  static std::string from_storage;
  auto* from = &from_storage;
  auto* cmd = app.add_subcommand("run", "Run all stages on the scenario (default: the built-in one)");
  AddCommonFlags(cmd, opt);
  cmd->add_option("--from", *from, "Redo this stage and every later one");
  cmd->callback([opt, from, exit_code] {
    const RunContext ctx = MakeContext(*opt);
    const StageRunner runner = pipeline::MakeStageRunner();
    Stopwatch clock;
    const auto outcomes = runner.RunAll(ctx, *from);
    int status = 0;
    std::printf("\nstage         status    time\n");
    for (const auto& o : outcomes) {
      std::printf("%-12s  %-8s  %7.2f s\n", o.name.c_str(), o.skipped ? "cached" : (o.status == 0 ? "ok" : "FAILED"),
                  o.seconds);
      if (o.status != 0) status = o.status;
    }
    std::printf("total                   %7.2f s   (run directory %s)\n", clock.Seconds(), ctx.out_dir.c_str());
    if (!ctx.quiet) pipeline::PrintRunSummary(ctx.out_dir);
    *exit_code = status;
  });
}

}  // namespace rcvs::app
