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

}  // namespace
}  // namespace rcvs
