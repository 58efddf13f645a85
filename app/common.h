// Shared CLI plumbing: the common flags and the registration of the subcommands (the stages
// themselves are in src/pipeline/).
#pragma once

#include <filesystem>
#include <string>

#include <CLI/CLI.hpp>

#include "core/io.h"  // RequireWritableLocation
#include "core/stage_runner.h"

namespace rcvs::app {

struct CommonOptions {
  std::string scenario_path;  // empty: built-in default
  std::string out_dir = "runs/default";
  bool force = false;
  int threads = 2;
  std::string seed;  // "": the scenario's seeds.base (MakeRunContext parses it)
  bool quiet = false;
};

/// Adds --scenario, --out, --force, --threads, --seed, --quiet to a subcommand.
void AddCommonFlags(CLI::App* cmd, CommonOptions* opt);

/// Registers a subcommand that runs one stage through the runner (cached unless --force) with
/// the common flags; returns the subcommand so that a caller can add flags of its own.
CLI::App* RegisterStageCommand(CLI::App& app, int* exit_code, const std::string& stage, const std::string& description);

/// Loads the scenario and applies the flags (InputError on bad input).
RunContext MakeContext(const CommonOptions& opt);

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
void RegisterSweepCommand(CLI::App& app, int* exit_code);

}  // namespace rcvs::app
