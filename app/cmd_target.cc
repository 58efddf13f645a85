// rcvs target: write the procedural satellite as a mesh file (--export), or load the scenario's
// target and report its parts (a mesh file is checked exactly as the renderer will read it).
#include <cstdio>
#include <filesystem>

#include "app/common.h"
#include "core/error.h"
#include "core/scenario.h"
#include "render/target.h"

namespace rcvs::app {

namespace {
struct TargetFlags {
  std::string scenario_path;
  std::string export_path;
};

int RunTarget(const TargetFlags& flags) {
  const Scenario s = flags.scenario_path.empty() ? DefaultScenario() : LoadScenario(flags.scenario_path);
  if (!flags.export_path.empty()) {
    const std::filesystem::path out(flags.export_path);
    if (out.extension() != ".obj") throw InputError("--export: '" + out.string() + "' must end in .obj (Wavefront OBJ + MTL)");
    RequireWritableLocation("--export", out);
    const std::size_t parts = render::ExportProceduralSatellite(s.render, out);
    std::printf("wrote the procedural satellite (%zu parts) to %s and %s\n", parts, out.c_str(),
                std::filesystem::path(out).replace_extension(".mtl").c_str());
    return 0;
  }
  std::fputs(render::DescribeTarget(s).c_str(), stdout);
  return 0;
}
}  // namespace

void RegisterTargetCommand(CLI::App& app, int* exit_code) {
  static TargetFlags flags_storage;  // flag storage: lives as long as the process
  auto* flags = &flags_storage;
  auto* cmd = app.add_subcommand("target", "Export the procedural satellite as OBJ, or check the scenario's target mesh");
  cmd->add_option("--scenario", flags->scenario_path, "Scenario file (default: the built-in default)");
  cmd->add_option("--export", flags->export_path, "Write the procedural satellite to this .obj (and .mtl beside it)");
  cmd->callback([flags, exit_code] { *exit_code = RunTarget(*flags); });
}

}  // namespace rcvs::app
