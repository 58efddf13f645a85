// The sweep file: a grid is the Cartesian product in file order with readable case names; a
// case list takes per-case scenario files and overrides; every case is validated when the file
// is read, and a bad one is one line naming the case and the field.  The case queue hands out
// cases whose upstream no running case shares first.
#include <filesystem>
#include <fstream>
#include <string>
#include <unistd.h>

#include <gtest/gtest.h>

#include "core/error.h"
#include "sweep/sweep.h"
#include "sweep/sweep_file.h"

namespace {

namespace fs = std::filesystem;
using rcvs::InputError;
using rcvs::sweep::ParseSweep;

std::string ErrorOf(const std::string& text, const fs::path& file = "s.toml") {
  try {
    ParseSweep(text, file);
  } catch (const InputError& e) {
    return e.what();
  }
  return "no error";
}

TEST(SweepFile, GridIsTheCartesianProductInFileOrder) {
  const auto spec = ParseSweep(R"(
title = "two fields"
[set]
verify.mc_runs = 20
[grid]
synthesis.mu = [0.05, 0.1, 0.2]
"camera.fov_deg" = [35.0, 40.0]
)",
                               "dir/s.toml");
  EXPECT_EQ(spec.title, "two fields");
  ASSERT_EQ(spec.varied, (std::vector<std::string>{"synthesis.mu", "camera.fov_deg"}));
  ASSERT_EQ(spec.cases.size(), 6u);
  EXPECT_EQ(spec.cases[0].name, "mu=0.05,fov_deg=35.0");
  EXPECT_EQ(spec.cases[1].name, "mu=0.05,fov_deg=40.0");
  EXPECT_EQ(spec.cases[5].name, "mu=0.2,fov_deg=40.0");
  EXPECT_DOUBLE_EQ(spec.cases[5].scenario.synthesis.mu, 0.2);
  EXPECT_DOUBLE_EQ(spec.cases[5].scenario.camera.fov_deg, 40.0);
  EXPECT_EQ(spec.cases[3].scenario.verify.mc_runs, 20);  // [set] reaches every case
  EXPECT_EQ(rcvs::sweep::CaseValue(spec, spec.cases[2], "synthesis.mu"), "0.1");
}

TEST(SweepFile, CaseListTakesScenarioFilesAndOverrides) {
  const fs::path dir = fs::temp_directory_path() / ("rcvs_sweep_file_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  std::ofstream(dir / "narrow.toml") << "[camera]\nfov_deg = 30.0\n";
  const auto spec = ParseSweep(R"(
[[case]]
name = "default"
[[case]]
scenario = "narrow.toml"
constraints.u_max_Nm = 1.5
[[case]]
name = "solver"
synthesis.solver = "dsdp"
)",
                               dir / "list.toml");
  ASSERT_EQ(spec.cases.size(), 3u);
  EXPECT_EQ(spec.cases[0].name, "default");
  EXPECT_EQ(spec.cases[1].name, "case-002");
  EXPECT_DOUBLE_EQ(spec.cases[1].scenario.camera.fov_deg, 30.0);
  EXPECT_DOUBLE_EQ(spec.cases[1].scenario.constraints.u_max_Nm, 1.5);
  EXPECT_DOUBLE_EQ(spec.cases[0].scenario.camera.fov_deg, 40.0);
  EXPECT_EQ(spec.cases[2].scenario.synthesis.solver, rcvs::SdpBackendKind::kDsdp);
  ASSERT_EQ(spec.varied, (std::vector<std::string>{"scenario", "constraints.u_max_Nm", "synthesis.solver"}));
  EXPECT_EQ(rcvs::sweep::CaseValue(spec, spec.cases[1], "scenario"), "narrow");
  EXPECT_EQ(rcvs::sweep::CaseValue(spec, spec.cases[0], "scenario"), "default");
  EXPECT_EQ(rcvs::sweep::CaseValue(spec, spec.cases[2], "synthesis.solver"), "dsdp");
  fs::remove_all(dir);
}

TEST(SweepFile, BadCaseIsOneLineNamingTheCaseAndTheField) {
  const std::string bad = ErrorOf("[grid]\ncamera.fov_deg = [40.0, -5.0]\n");
  EXPECT_NE(bad.find("case 'fov_deg=-5.0'"), std::string::npos) << bad;
  EXPECT_NE(bad.find("camera.fov_deg"), std::string::npos) << bad;
  EXPECT_EQ(bad.find('\n'), std::string::npos) << bad;
  const std::string typo = ErrorOf("[[case]]\nname = \"a\"\ncamera.fov_dg = 30.0\n");
  EXPECT_NE(typo.find("case 'a'"), std::string::npos) << typo;
  EXPECT_NE(typo.find("fov_dg"), std::string::npos) << typo;
  EXPECT_NE(ErrorOf("[[case]]\nname = \"a\"\n[[case]]\nname = \"a\"\n").find("two cases have this name"),
            std::string::npos);
  EXPECT_NE(ErrorOf("[[case]]\nname = \"../x\"\n").find("name: use letters"), std::string::npos);
  EXPECT_NE(ErrorOf("[grid]\ncamera.fov_deg = 30.0\n").find("grid.camera.fov_deg: expected a non-empty array"),
            std::string::npos);
  EXPECT_NE(ErrorOf("[grid]\ncamera.fov_deg = [30.0]\n[[case]]\nname = \"a\"\n").find("both were given"),
            std::string::npos);
  EXPECT_NE(ErrorOf("bse = \"x.toml\"\n[grid]\ncamera.fov_deg = [30.0]\n").find("unknown key 'bse'"), std::string::npos);
  EXPECT_NE(ErrorOf("[[case]]\nscenario = \"missing.toml\"\n").find("missing.toml"), std::string::npos);
}

TEST(CaseQueue, HandsOutCasesWhoseUpstreamNoRunningCaseShares) {
  // Cases 0–2 share an upstream (one training); 3 has its own.
  rcvs::sweep::CaseQueue q({"A", "A", "A", "B"}, {0, 1, 2, 3});
  EXPECT_EQ(q.Next(), 0);
  EXPECT_EQ(q.Next(), 3);  // 1 would only wait for 0's training
  EXPECT_EQ(q.Next(), 1);  // nothing free: the next in order
  q.Done(0);
  q.Done(3);
  q.Done(1);
  EXPECT_EQ(q.Next(), 2);
  EXPECT_EQ(q.Next(), std::nullopt);
  q.Done(2);
  EXPECT_EQ(q.finished(), 4);
}

}  // namespace
