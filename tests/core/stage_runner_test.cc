// The stage runner's input hash: conditional inputs (verify reads the CNN of the train stage and
// the [render] section only when verify.vision_runs > 0) count exactly when their condition holds.
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <unistd.h>

#include "core/stage_runner.h"

namespace rcvs {
namespace {

namespace fs = std::filesystem;

TEST(StageRunner, ConditionalInputsEnterTheHashOnlyWhenTheirConditionHolds) {
  const fs::path d = fs::temp_directory_path() / ("rcvs_stage_runner_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  StageRunner runner;
  runner.Add({"train", {"train"}, {}, {"model.bin"}, [](const RunContext&) { return 0; }});
  StageDef verify{"verify", {"verify"}, {}, {"verify.json"}, [](const RunContext&) { return 0; }};
  verify.conditional.push_back({[](const Scenario& s) { return s.verify.vision_runs > 0; }, {"render"}, {"train"}});
  runner.Add(verify);
  const StageDef& v = runner.stages().back();

  RunContext ctx;
  ctx.scenario = DefaultScenario();
  ctx.out_dir = d;
  ctx.scenario.verify.vision_runs = 0;
  const std::string off = runner.InputHash(v, ctx);
  std::ofstream(d / "model.bin") << "weights 1";
  ctx.scenario.render.samples_per_pixel = 9;
  EXPECT_EQ(runner.InputHash(v, ctx), off) << "without vision runs neither the model nor [render] counts";

  ctx.scenario.verify.vision_runs = 3;
  const std::string on = runner.InputHash(v, ctx);
  EXPECT_NE(on, off);
  std::ofstream(d / "model.bin") << "weights 2";
  EXPECT_NE(runner.InputHash(v, ctx), on) << "a retrained model re-runs verify";
  const std::string on2 = runner.InputHash(v, ctx);
  ctx.scenario.render.samples_per_pixel = 4;
  EXPECT_NE(runner.InputHash(v, ctx), on2) << "so does a [render] change";
  fs::remove_all(d);
}

// A folder of artifacts (the dataset's images) counts file by file: deleting or changing one image
// makes the stage that wrote them and every stage reading them stale, not only labels.csv.
TEST(StageRunner, EveryFileOfAnArtifactFolderEntersTheHash) {
  const fs::path d = fs::temp_directory_path() / ("rcvs_stage_runner_dirs_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d / "images");
  std::ofstream(d / "images" / "labels.csv") << "t\n0\n";
  std::ofstream(d / "images" / "0.png") << "a";
  std::ofstream(d / "images" / "1.png") << "b";
  auto run = [](const RunContext&) { return 0; };
  StageRunner runner;
  runner.Add({.name = "dataset", .sections = {}, .artifacts = {"images/labels.csv"}, .run = run,
              .artifact_dirs = {"images"}});
  runner.Add({.name = "train", .sections = {}, .upstream = {"dataset"}, .artifacts = {"model.bin"}, .run = run});
  RunContext ctx;
  ctx.out_dir = d;
  const StageDef& dataset = runner.Find("dataset");
  const StageDef& train = runner.Find("train");
  runner.WriteStamp(dataset, ctx, runner.InputHash(dataset, ctx), 0.0);
  EXPECT_TRUE(runner.IsCurrent(dataset, ctx));
  const std::string all = runner.InputHash(train, ctx);

  fs::remove(d / "images" / "1.png");
  EXPECT_FALSE(runner.IsCurrent(dataset, ctx)) << "an image deleted";
  EXPECT_NE(runner.InputHash(train, ctx), all);
  std::ofstream(d / "images" / "1.png") << "c";
  EXPECT_FALSE(runner.IsCurrent(dataset, ctx)) << "an image changed";
  EXPECT_NE(runner.InputHash(train, ctx), all);
  std::ofstream(d / "images" / "1.png") << "b";
  EXPECT_TRUE(runner.IsCurrent(dataset, ctx)) << "the same bytes again";
  EXPECT_EQ(runner.InputHash(train, ctx), all);
  fs::rename(d / "images" / "1.png", d / "images" / "2.png");
  EXPECT_NE(runner.InputHash(train, ctx), all) << "a renamed image";
  fs::remove_all(d);
}

// The sweep's case records key on CodeVersions(): every stage that has a code version, in stage
// order, and nothing else; a bumped version changes it.
TEST(StageRunner, CodeVersionsListEveryVersionedStageInOrder) {
  auto run = [](const RunContext&) { return 0; };
  StageRunner runner;
  runner.Add({.name = "a", .sections = {}, .artifacts = {}, .run = run});
  runner.Add({.name = "b", .sections = {}, .artifacts = {}, .run = run, .code_version = "3"});
  runner.Add({.name = "c", .sections = {}, .artifacts = {}, .run = run});
  runner.Add({.name = "d", .sections = {}, .artifacts = {}, .run = run, .code_version = "12"});
  EXPECT_EQ(runner.CodeVersions(), "b-3 d-12");
  StageRunner none;
  none.Add({.name = "a", .sections = {}, .artifacts = {}, .run = run});
  EXPECT_EQ(none.CodeVersions(), "");
}

}  // namespace
}  // namespace rcvs
