#include "render/target.h"

#include <algorithm>
#include <cstdio>
#include <string>

#include "render/mesh_file.h"
#include "render/satellite.h"

namespace rcvs::render {

namespace {
// printf into a string of any length (a mesh file's part names have no bound).
template <typename... Args>
void AppendFormatted(std::string* out, const char* format, Args... args) {
  std::string buf(256, '\0');
  const int n = std::snprintf(buf.data(), buf.size(), format, args...);
  if (n >= static_cast<int>(buf.size())) {
    buf.resize(static_cast<size_t>(n) + 1);
    std::snprintf(buf.data(), buf.size(), format, args...);
  }
  buf.resize(static_cast<size_t>(std::max(n, 0)));
  *out += buf;
}
}  // namespace

std::size_t ExportProceduralSatellite(const RenderConfig& render, const std::filesystem::path& obj_path) {
  if (obj_path.has_parent_path()) std::filesystem::create_directories(obj_path.parent_path());
  const auto parts = BuildSatellite(SatelliteMaterials::FromConfig(render));
  WriteObj(parts, obj_path);
  return parts.size();
}

std::string DescribeTarget(const Scenario& s) {
  const auto parts = s.target.mesh.empty() ? BuildSatellite() : LoadMeshFile(s.target.mesh, MeshPlacement::FromConfig(s.target));
  std::string out = "target: " + (s.target.mesh.empty() ? std::string("the procedural satellite") : s.target.mesh) + "\n";
  size_t triangles = 0;
  for (const auto& p : parts) {
    triangles += p.triangles.size();
    AppendFormatted(&out, "  %-16s %6zu triangles  albedo (%.3f, %.3f, %.3f)  k_s %.3f  n %.1f%s\n", p.name.c_str(),
                  p.triangles.size(), p.material.albedo.x(), p.material.albedo.y(), p.material.albedo.z(),
                  p.material.specular, p.material.shininess, p.material.texture ? "  textured" : "");
  }
  AppendFormatted(&out, "  %zu parts, %zu triangles, bounding radius %.4f m (target frame T)\n", parts.size(),
                triangles, BoundingRadius(parts));
  return out;
}

}  // namespace rcvs::render
