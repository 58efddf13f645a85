// `mpirun -n 2 rcvs verify` splits the model-error Monte Carlo runs over the ranks with the
// results of one process: verify.json equal but for wall times and "ranks", mc_trajectories.csv
// byte for byte (the gathered records are the computed doubles, not a printed form).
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
  std::ofstream(d / "s.toml") << "[horizon]\nnodes = 6\n[synthesis]\nsamples_per_interval = 100\nmu_search = false\n"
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
      "OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 " + std::string(RCVS_MPIEXEC) +
      " -n 2 --oversubscribe --bind-to none " + RCVS_BINARY_PATH + " verify --force" + common);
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
      "OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 " + std::string(RCVS_MPIEXEC) +
      " -n 2 --oversubscribe --bind-to none " + RCVS_BINARY_PATH + " verify" + common);
  EXPECT_EQ(again.status, 0) << again.out;
  fs::remove_all(d);
}

}  // namespace
