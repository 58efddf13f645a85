// The target as `rcvs target` handles it (docs/rendering.md § Mesh targets): the procedural
// satellite written out as a mesh file, and a scenario's target loaded as the renderer reads it
// and described part by part.
#pragma once

#include <cstddef>
#include <filesystem>
#include <string>

#include "core/scenario.h"

namespace rcvs::render {

/// Writes the procedural satellite, with the materials of `render` ([render] foil_albedo,
/// cell_specular, ...), as Wavefront OBJ at obj_path and its MTL beside it (same stem), creating
/// the parent folder.  Returns the number of parts.  Throws RunError if it cannot write.
std::size_t ExportProceduralSatellite(const RenderConfig& render, const std::filesystem::path& obj_path);

/// The scenario's target (target.mesh through LoadMeshFile, or the procedural satellite) as
/// lines of text: its source, one line per part (triangles, albedo, k_s, n, texture) and the
/// totals with the bounding radius in T.  Throws InputError for a bad mesh file.
std::string DescribeTarget(const Scenario& s);

}  // namespace rcvs::render
