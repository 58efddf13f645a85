// `mpirun -n 2 rcvs verify` splits the model-error Monte Carlo runs and the vision frames over
// the ranks with the results of one process: verify.json equal but for wall times and "ranks",
// mc_trajectories.csv byte for byte (the gathered records are the computed doubles, not a
// printed form).
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <unistd.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "cli_util.h"
#include "core/cluster.h"

namespace {

namespace fs = std::filesystem;
using rcvs::testing::CmdResult;

std::string Slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// Wall times differ from run to run; everything else must not.
nlohmann::json WithoutTimes(nlohmann::json j) {
  if (j.is_object()) {
    j.erase("wall_time_s");
    j.erase("seconds");
    for (auto& [k, v] : j.items()) v = WithoutTimes(v);
  } else if (j.is_array()) {
    for (auto& v : j) v = WithoutTimes(v);
  }
  return j;
}

TEST(VerifyMpi, TwoRanksGiveTheOneProcessResultsBitwise) {
  if (!rcvs::BuiltWithMpi()) GTEST_SKIP() << "built with RCVS_WITH_MPI=OFF";
  const fs::path d = fs::temp_directory_path() / ("rcvs_verify_mpi_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  // 61 runs: an odd count, so the ranks get different numbers of runs; 20 of them kept.
  std::ofstream(d / "s.toml") << "[horizon]\nnodes = 6\n[synthesis]\nsamples_per_interval = 100\nmu_search = false\noffset_budget_search = false\n"
                                 "error_model = \"synthetic\"\n[verify]\nmc_runs = 61\ndense_points_per_interval = 3\n"
                                 "gamma_sample_factor = 2\nvision_runs = 0\n";
  const std::string common = " --scenario " + (d / "s.toml").string() + " --out " + d.string() + " --threads 1 --quiet";
  ASSERT_EQ(rcvs::testing::Rcvs("nominal" + common).status, 0);
  const CmdResult syn = rcvs::testing::Rcvs("synthesize" + common);
  ASSERT_EQ(syn.status, 0) << syn.out;
  const CmdResult one = rcvs::testing::Rcvs("verify" + common);
  ASSERT_EQ(one.status, 0) << one.out;
  const nlohmann::json v1 = nlohmann::json::parse(Slurp(d / "verify.json"));
  const std::string csv1 = Slurp(d / "mc_trajectories.csv");
  EXPECT_EQ(v1["ranks"], 1);

  const CmdResult two = rcvs::testing::Shell(
      rcvs::testing::Mpirun(2) + RCVS_BINARY_PATH + " verify --force" + common);
  ASSERT_EQ(two.status, 0) << two.out;
  const nlohmann::json v2 = nlohmann::json::parse(Slurp(d / "verify.json"));
  EXPECT_EQ(v2["ranks"], 2);
  EXPECT_EQ(v2["monte_carlo"]["model"]["runs"], 61);
  nlohmann::json a = WithoutTimes(v1), b = WithoutTimes(v2);
  a.erase("ranks");
  b.erase("ranks");
  EXPECT_EQ(a.dump(1), b.dump(1));
  EXPECT_EQ(Slurp(d / "mc_trajectories.csv"), csv1) << "the kept trajectories differ";
  // The stage cache: a second split verify finds the stage current on every rank and skips it.
  const CmdResult again = rcvs::testing::Shell(
      rcvs::testing::Mpirun(2) + RCVS_BINARY_PATH + " verify" + common);
  EXPECT_EQ(again.status, 0) << again.out;
  fs::remove_all(d);
}

// The vision campaign: 13 runs and their baseline are 26 frames a step, two groups of the CNN
// (16 and 10), one per rank, then 20 calibration flights (groups of 16 and 4, j = 5); a 30-s horizon, a tiny camera, dataset and one-epoch CNN (the
// estimates need not be good, only the same).
TEST(VerifyMpi, TwoRanksShareTheVisionFramesWithTheOneProcessResultsBitwise) {
  if (!rcvs::BuiltWithMpi()) GTEST_SKIP() << "built with RCVS_WITH_MPI=OFF";
  const fs::path d = fs::temp_directory_path() / ("rcvs_verify_mpi_vision_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  std::ofstream(d / "s.toml") << "[horizon]\nnodes = 6\nduration_s = 30\n[guidance]\nslew_time_s = 25\n[synthesis]\n"
                                 "samples_per_interval = 100\nmu_search = false\noffset_budget_search = false\nerror_model = \"synthetic\"\n[camera]\nwidth_px = 64\nheight_px = 64\n"
                                 "[render]\nsamples_per_pixel = 1\n[dataset]\ns0_stamps = 5\ns0_per_stamp = 4\n"
                                 "stamps = 2\ns1_per_stamp = 2\ns2_per_stamp = 2\n[train]\nepochs = 1\n"
                                 "[verify]\nmc_runs = 5\ndense_points_per_interval = 3\ngamma_sample_factor = 2\n"
                                 "vision_runs = 13\nflight_runs = 20\nflight_alpha = 0.5\nflight_delta = 0.05\n";
  const std::string common = " --scenario " + (d / "s.toml").string() + " --out " + d.string() + " --threads 1 --quiet";
  for (const char* stage : {"nominal", "dataset", "train", "synthesize"}) {
    const CmdResult r = rcvs::testing::Rcvs(stage + common);
    ASSERT_EQ(r.status, 0) << stage << ": " << r.out;
  }
  const CmdResult one = rcvs::testing::Rcvs("verify" + common);
  ASSERT_TRUE(one.status == 0 || one.status == 1) << one.out;  // 1: the one-epoch CNN may leave the funnel
  const nlohmann::json v1 = nlohmann::json::parse(Slurp(d / "verify.json"));
  const std::string csv1 = Slurp(d / "mc_trajectories.csv");
  ASSERT_EQ(v1["monte_carlo"]["vision"]["runs"], 13);
  EXPECT_EQ(v1["monte_carlo"]["vision"]["perception_error"]["measurements"],
            v1["monte_carlo"]["vision_baseline"]["perception_error"]["measurements"]);

  const CmdResult two = rcvs::testing::Shell(
      rcvs::testing::Mpirun(2) + RCVS_BINARY_PATH + " verify --force" + common);
  EXPECT_EQ(two.status, one.status) << two.out;
  const nlohmann::json v2 = nlohmann::json::parse(Slurp(d / "verify.json"));
  EXPECT_EQ(v2["ranks"], 2);
  nlohmann::json a = WithoutTimes(v1), b = WithoutTimes(v2);
  a.erase("ranks");
  b.erase("ranks");
  EXPECT_EQ(a["monte_carlo"]["vision"].dump(1), b["monte_carlo"]["vision"].dump(1));
  // The calibration flights (two groups of the CNN, one per rank; j = 5) and
  // the per-flight statement: the one-process record.
  ASSERT_TRUE(v1.contains("flight_calibration"));
  EXPECT_EQ(v1["flight_calibration"]["flights"], 20);
  EXPECT_EQ(v1["flight_calibration"]["allowed_exceedances"], 5);
  EXPECT_EQ(a["flight_calibration"].dump(1), b["flight_calibration"].dump(1));
  EXPECT_EQ(a["monte_carlo"]["flights"].dump(1), b["monte_carlo"]["flights"].dump(1));
  EXPECT_EQ(a.dump(1), b.dump(1));
  EXPECT_EQ(Slurp(d / "mc_trajectories.csv"), csv1) << "the kept trajectories differ";
  fs::remove_all(d);
}

}  // namespace
