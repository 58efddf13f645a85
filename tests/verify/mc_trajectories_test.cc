// verify/verify.h mc_trajectories.csv: the kept Monte Carlo runs written by McTrajectoriesToCsv
// and read back by McTrajectoriesFromCsv sample for sample, every malformed field named.
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/error.h"
#include "verify/verify.h"

namespace rcvs::verify {
namespace {

std::vector<MonteCarloResult> KeptRuns() {
  std::vector<MonteCarloResult> campaigns(2);
  campaigns[0].campaign = "model";
  campaigns[1].campaign = "vision";
  for (int run : {0, 5}) {
    for (double t : {0.0, 0.2, 1.0 / 3.0}) {
      McTrajectorySample s;
      s.run = run;
      s.t = t;
      s.eta << 1e-3 * run, -2e-4, 3e-5 * t, 1e-6, -1e-7, 0.1 / 7.0;
      s.u_B = Vec3(0.01, -0.02, 1.0 / 3.0);
      s.V = 0.25 + t;
      s.omega_BN_B = Vec3(1e-3, 2e-3, -3e-3);
      s.off_boresight_deg = 2.5 + run;
      campaigns[0].trajectories.push_back(s);
      if (run == 5) campaigns[1].trajectories.push_back(s);
    }
  }
  return campaigns;
}

std::string CsvErrorOf(const std::string& text) {
  try {
    McTrajectoriesFromCsv(text, "runs/x/mc_trajectories.csv");
  } catch (const InputError& e) {
    return e.what();
  }
  return "no InputError";
}

TEST(McTrajectoriesCsv, WrittenAndReadBackIsTheSameFile) {
  const std::string text = McTrajectoriesToCsv(KeptRuns());
  const std::vector<MonteCarloResult> back = McTrajectoriesFromCsv(text, "mc_trajectories.csv");
  ASSERT_EQ(back.size(), 2u);
  EXPECT_EQ(back[0].campaign, "model");
  EXPECT_EQ(back[1].campaign, "vision");
  ASSERT_EQ(back[0].trajectories.size(), 6u);
  EXPECT_EQ(back[0].trajectories[4].t, 0.2);
  EXPECT_EQ(back[0].trajectories[5].eta[5], 0.1 / 7.0);
  EXPECT_EQ(back[1].trajectories[0].off_boresight_deg, 7.5);
  EXPECT_EQ(McTrajectoriesToCsv(back), text);
}

TEST(McTrajectoriesCsv, FilesBeforeTheStateLimitColumnsReadWithoutThem) {
  const std::string text = "campaign,run,t,eta_1,eta_2,eta_3,eta_4,eta_5,eta_6,u_B_1,u_B_2,u_B_3,V\nmodel,0,0,1,2,3,4,5,6,7,8,9,0.5\n";
  const std::vector<MonteCarloResult> back = McTrajectoriesFromCsv(text, "m.csv");
  ASSERT_EQ(back.size(), 1u);
  EXPECT_EQ(back[0].trajectories[0].u_B[2], 9.0);
  EXPECT_EQ(back[0].trajectories[0].off_boresight_deg, 0.0);
}

TEST(McTrajectoriesCsv, NamesTheLineAndTheFieldOfABadRow) {
  const std::string text = McTrajectoriesToCsv(KeptRuns());
  const std::string header = text.substr(0, text.find('\n') + 1);
  EXPECT_EQ(CsvErrorOf("kampagne" + text.substr(8)).rfind("runs/x/mc_trajectories.csv:1: expected the header '", 0), 0u);
  EXPECT_EQ(CsvErrorOf(header + "model,0,0\n"), "runs/x/mc_trajectories.csv:2: expected 17 fields, got 3");
  EXPECT_EQ(CsvErrorOf(header + "model,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,deg\n"),
            "runs/x/mc_trajectories.csv:2: field 17 ('deg') is not a finite number");
  EXPECT_EQ(CsvErrorOf(header + "model,1.5,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0\n"),
            "runs/x/mc_trajectories.csv:2: field 2 ('1.5') is not a run index");
  EXPECT_EQ(CsvErrorOf(""), "runs/x/mc_trajectories.csv:1: expected the header '" + header.substr(0, header.size() - 1) +
                                "' (or its first 13 columns)");
}

}  // namespace
}  // namespace rcvs::verify
