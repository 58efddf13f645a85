// rcvs: robust controller synthesis for vision-based spacecraft guidance and control.
// Exit status: 0 when the stage's acceptance checks passed, 2 for bad input, 1 for a failed run.
#include <cstdio>
#include <exception>
#include <string>

#include <CLI/CLI.hpp>

#include "app/common.h"
#include "core/error.h"
#include "core/log.h"

int main(int argc, char** argv) {
  CLI::App app{"rcvs: certified robust vision-based attitude control (see README.md)"};
  app.require_subcommand(1);
  bool quiet_any = false;
  for (int i = 1; i < argc; ++i)
    if (std::string(argv[i]) == "--quiet") quiet_any = true;
  rcvs::InitLogging(quiet_any);
  int exit_code = 0;
  rcvs::app::RegisterRunCommand(app, &exit_code);
  rcvs::app::RegisterScenarioCommand(app, &exit_code);
  rcvs::app::RegisterNominalCommand(app, &exit_code);
  rcvs::app::RegisterSynthesizeCommand(app, &exit_code);
  rcvs::app::RegisterVerifyCommand(app, &exit_code);
  rcvs::app::RegisterRenderCommand(app, &exit_code);
  rcvs::app::RegisterTargetCommand(app, &exit_code);
  rcvs::app::RegisterDatasetCommand(app, &exit_code);
  rcvs::app::RegisterTrainCommand(app, &exit_code);
  rcvs::app::RegisterErrmodelCommand(app, &exit_code);
  rcvs::app::RegisterReportCommand(app, &exit_code);
  rcvs::app::RegisterSweepCommand(app, &exit_code);
  // A first word that is neither a flag nor a subcommand: name it and list the commands (CLI11
  // would only say that a subcommand is required).
  if (argc > 1 && argv[1][0] != '-') {
    bool known = false;
    std::string names;
    for (const CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; })) {
      known = known || sub->get_name() == argv[1];
      names += (names.empty() ? "" : ", ") + sub->get_name();
    }
    if (!known) {
      std::fprintf(stderr, "rcvs: unknown command '%s'; the commands are: %s (see rcvs --help)\n", argv[1], names.c_str());
      return 2;
    }
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "rcvs: %s (see rcvs --help)\n", e.what());
    return 2;
  } catch (const rcvs::InputError& e) {
    std::fprintf(stderr, "rcvs: error: %s\n", e.what());
    return 2;
  } catch (const rcvs::RunError& e) {
    std::fprintf(stderr, "rcvs: failed: %s\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rcvs: internal error: %s\n", e.what());
    return 1;
  }
  return exit_code;
}
