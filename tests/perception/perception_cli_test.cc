// nominal → dataset → train → errmodel through the real binary on a tiny scenario: the artifacts,
// the stage cache, and clear errors for a model of the wrong size.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/io.h"

namespace {

namespace fs = std::filesystem;

struct CmdResult {
  int status = -1;
  std::string out;
};

CmdResult Rcvs(const std::string& args) {
  const std::string cmd = std::string(RCVS_BINARY_PATH) + " " + args + " 2>&1";
  CmdResult r;
  FILE* p = popen(cmd.c_str(), "r");
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
  const int st = pclose(p);
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

const char* kTiny = R"([camera]
width_px = 64
height_px = 64
[render]
samples_per_pixel = 1
[dataset]
s0_stamps = 20
s0_per_stamp = 8
stamps = 3
s1_per_stamp = 6
s2_per_stamp = 4
[train]
epochs = 4
batch = 16
[errmodel]
min_coverage = 0.0
)";

TEST(PerceptionCli, DatasetTrainErrmodelWriteTheirArtifactsAndCache) {
  const fs::path d = fs::temp_directory_path() / ("rcvs_perception_cli_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  std::ofstream(d / "tiny.toml") << kTiny;
  const std::string args = " --scenario " + (d / "tiny.toml").string() + " --out " + (d / "run").string();
  ASSERT_EQ(Rcvs("nominal" + args).status, 0);
  const CmdResult ds = Rcvs("dataset" + args);
  ASSERT_EQ(ds.status, 0) << ds.out;
  EXPECT_NE(ds.out.find(" 21 images at 3 stamps"), std::string::npos) << ds.out;
  for (const char* split : {"S0", "S1", "S2"}) EXPECT_TRUE(fs::exists(d / "run" / "dataset" / split / "labels.csv"));
  EXPECT_TRUE(fs::exists(d / "run" / "dataset" / "S0" / "000159.png"));

  const CmdResult tr = Rcvs("train" + args);
  ASSERT_EQ(tr.status, 0) << tr.out;
  EXPECT_TRUE(fs::exists(d / "run" / "model.rcvsnet"));
  const rcvs::CsvTable curve = rcvs::ParseCsv(rcvs::ReadFile(d / "run" / "training_curve.csv", "curve"), "curve");
  ASSERT_GE(curve.rows.size(), 2u);
  const int loss = curve.Column("train_loss");
  EXPECT_LT(curve.rows.back()[loss], curve.rows.front()[loss]) << "training reduces the loss";

  const CmdResult em = Rcvs("errmodel" + args);
  ASSERT_EQ(em.status, 0) << em.out;
  std::ifstream in(d / "run" / "error_model.json");
  const auto j = nlohmann::json::parse(in);
  EXPECT_EQ(j["format"], "rcvs.error_model/1");
  EXPECT_EQ(j["stamps"].size(), 3u);
  EXPECT_EQ(j["coverage"]["samples"].get<int>(), 12);
  EXPECT_EQ(j["perception"]["s2_samples"].get<int>(), 12);
  EXPECT_GT(j["perception"]["attitude_error_deg"]["max"].get<double>(), 0.0);
  for (const auto& s : j["stamps"]) {
    EXPECT_NEAR(s["l"].get<double>(), j["r"].get<double>() * s["s"].get<double>() + s["gamma"].get<double>(), 1e-12);
  }

  // Nothing changed: every stage is skipped.
  const CmdResult again = Rcvs("dataset" + args);
  EXPECT_EQ(again.status, 0);
  EXPECT_NE(again.out.find("up to date, skipped"), std::string::npos) << again.out;

  // A model trained for 64x64 images is refused for a 128x128 camera, naming the problem.
  std::string big = kTiny;
  const std::string small_camera = "width_px = 64\nheight_px = 64";
  big.replace(big.find(small_camera), small_camera.size(), "width_px = 128\nheight_px = 128");
  std::ofstream(d / "big.toml") << big;
  const CmdResult wrong =
      Rcvs("errmodel --scenario " + (d / "big.toml").string() + " --out " + (d / "run").string() + " --force");
  EXPECT_EQ(wrong.status, 2) << wrong.out;
  EXPECT_NE(wrong.out.find("model.rcvsnet"), std::string::npos) << wrong.out;
  fs::remove_all(d);
}

}  // namespace
