// `rcvs target`'s work in the render stage (render/target.h): the procedural satellite exported
// into a folder that does not exist yet reads back part for part, and a scenario's target is
// described with one line per part and the totals.
#include "render/target.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <unistd.h>

#include "render/mesh_file.h"
#include "render/satellite.h"

namespace rcvs::render {
namespace {

namespace fs = std::filesystem;

TEST(ExportProceduralSatellite, WritesObjAndMtlIntoANewFolderThatReadBackPartForPart) {
  const fs::path dir = fs::temp_directory_path() / ("rcvs_target_export_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  const fs::path obj = dir / "nested" / "satellite.obj";
  const std::size_t parts = ExportProceduralSatellite(DefaultScenario().render, obj);
  EXPECT_EQ(parts, BuildSatellite().size());
  ASSERT_TRUE(fs::exists(obj));
  EXPECT_TRUE(fs::exists(dir / "nested" / "satellite.mtl"));
  const auto back = LoadMeshFile(obj.string(), MeshPlacement{});
  ASSERT_EQ(back.size(), parts);
  for (std::size_t i = 0; i < parts; ++i) EXPECT_EQ(back[i].triangles.size(), BuildSatellite()[i].triangles.size()) << i;
  fs::remove_all(dir);
}

TEST(DescribeTarget, ListsTheProceduralSatellitePartByPartWithTheTotals) {
  const std::string text = DescribeTarget(DefaultScenario());
  EXPECT_EQ(text.rfind("target: the procedural satellite\n", 0), 0u) << text;
  const auto parts = BuildSatellite();
  std::size_t lines = 0;
  for (const char c : text) lines += c == '\n';
  EXPECT_EQ(lines, parts.size() + 2) << text;  // the source, one line per part, the totals
  for (const auto& p : parts) EXPECT_NE(text.find("  " + p.name + " "), std::string::npos) << p.name;
  EXPECT_NE(text.find("  " + std::to_string(parts.size()) + " parts, "), std::string::npos) << text;
  EXPECT_NE(text.find(" m (target frame T)\n"), std::string::npos) << text;
}

}  // namespace
}  // namespace rcvs::render
