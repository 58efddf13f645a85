// rcvs scenario: print the default scenario (with a comment per field), the field reference, or
// check and print a scenario file as resolved.
#include <cstdio>

#include "app/common.h"
#include "core/error.h"
#include "core/scenario.h"

namespace rcvs::app {

void RegisterScenarioCommand(CLI::App& app, int* exit_code) {
  struct Opts {
    bool print_default = false;
    bool print_docs = false;
    std::string check;
  };
  static Opts o_storage;  // flag storage: lives as long as the process
  auto* o = &o_storage;
  auto* cmd = app.add_subcommand("scenario", "Print the default scenario, the field reference, or check a file");
  cmd->add_flag("--print-default", o->print_default, "Print the built-in default scenario (TOML, commented)");
  cmd->add_flag("--print-docs", o->print_docs, "Print the field reference as Markdown (docs/scenario.md)");
  cmd->add_option("--check", o->check, "Validate a scenario file and print it as resolved (defaults filled in)");
  cmd->callback([o, exit_code] {
    if (o->print_default) {
      std::fputs(ScenarioToToml(DefaultScenario(), true).c_str(), stdout);
    } else if (o->print_docs) {
      std::fputs(ScenarioFieldsMarkdown().c_str(), stdout);
    } else if (!o->check.empty()) {
      std::fputs(ScenarioToToml(LoadScenario(o->check), false).c_str(), stdout);
    } else {
      throw InputError("scenario: give one of --print-default, --print-docs or --check FILE");
    }
    *exit_code = 0;
  });
}

}  // namespace rcvs::app
