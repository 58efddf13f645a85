// Shared CLI plumbing: the common flags of SPEC §10 and the registry of stages.
#pragma once

#include <string>

#include <CLI/CLI.hpp>

#include "core/stage_runner.h"
#include "guidance/nominal.h"

namespace rcvs::app {

struct CommonOptions {
  std::string scenario_path;  // empty: built-in default
  std::string out_dir = "runs/default";
  bool force = false;
  int threads = 2;
  long long seed = -1;  // -1: the scenario's seeds.base
  bool quiet = false;
};

/// Adds --scenario, --out, --force, --threads, --seed, --quiet to a subcommand.
void AddCommonFlags(CLI::App* cmd, CommonOptions* opt);

/// Registers a subcommand that runs one stage through the runner (cached unless --force) with
/// the common flags; returns the subcommand so that a caller can add flags of its own.
CLI::App* RegisterStageCommand(CLI::App& app, int* exit_code, const std::string& stage, const std::string& description);

/// Loads the scenario and applies the flags (InputError on bad input).
RunContext MakeContext(const CommonOptions& opt);

/// All stages in data-flow order.
StageRunner MakeStageRunner();

/// Subcommand registration (one file each).
void RegisterScenarioCommand(CLI::App& app, int* exit_code);
void RegisterNominalCommand(CLI::App& app, int* exit_code);
void RegisterRunCommand(CLI::App& app, int* exit_code);
void RegisterSynthesizeCommand(CLI::App& app, int* exit_code);
void RegisterVerifyCommand(CLI::App& app, int* exit_code);
void RegisterRenderCommand(CLI::App& app, int* exit_code);
void RegisterTargetCommand(CLI::App& app, int* exit_code);
void RegisterDatasetCommand(CLI::App& app, int* exit_code);
void RegisterReportCommand(CLI::App& app, int* exit_code);
void RegisterTrainCommand(CLI::App& app, int* exit_code);
void RegisterErrmodelCommand(CLI::App& app, int* exit_code);

/// nominal.csv of the run directory (InputError if absent or malformed).
NominalTrajectory LoadNominal(const RunContext& ctx);

/// Stage bodies (used by the runner and by the single-stage subcommands).
int RunNominalStage(const RunContext& ctx);
int RunDatasetStage(const RunContext& ctx);
int RunTrainStage(const RunContext& ctx);
int RunErrmodelStage(const RunContext& ctx);
int RunSynthesizeStage(const RunContext& ctx);
int RunVerifyStage(const RunContext& ctx);
int RunReportStage(const RunContext& ctx);

}  // namespace rcvs::app
