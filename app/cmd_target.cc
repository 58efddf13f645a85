// rcvs target: write the procedural satellite as a mesh file (--export), or load the scenario's
// target and report its parts (a mesh file is checked exactly as the renderer will read it).
#include <cstdio>
#include <filesystem>

#include "app/common.h"
#include "core/error.h"
#include "core/scenario.h"
#include "render/mesh_file.h"
#include "render/satellite.h"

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
    if (out.has_parent_path()) std::filesystem::create_directories(out.parent_path());
    // The materials a scenario sets ([render] foil_albedo, cell_specular, ...) go into the MTL.
    const auto parts = render::BuildSatellite(render::SatelliteMaterials::FromConfig(s.render));
    render::WriteObj(parts, out);
    std::printf("wrote the procedural satellite (%zu parts) to %s and %s\n", parts.size(), out.c_str(),
                std::filesystem::path(out).replace_extension(".mtl").c_str());
    return 0;
  }
  const auto parts = s.target.mesh.empty()
                         ? render::BuildSatellite()
                         : render::LoadMeshFile(s.target.mesh, render::MeshPlacement::FromConfig(s.target));
  std::printf("target: %s\n", s.target.mesh.empty() ? "the procedural satellite" : s.target.mesh.c_str());
  size_t triangles = 0;
  for (const auto& p : parts) {
    triangles += p.triangles.size();
    std::printf("  %-16s %6zu triangles  albedo (%.3f, %.3f, %.3f)  k_s %.3f  n %.1f%s\n", p.name.c_str(),
                p.triangles.size(), p.material.albedo.x(), p.material.albedo.y(), p.material.albedo.z(),
                p.material.specular, p.material.shininess, p.material.texture ? "  textured" : "");
  }
  std::printf("  %zu parts, %zu triangles, bounding radius %.4f m (target frame T)\n", parts.size(), triangles,
              render::BoundingRadius(parts));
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
