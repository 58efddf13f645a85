// `rcvs sweep` through the real binary on a tiny sweep (4 tiny cases: three synthesis settings
// and one whose synthesis is infeasible, all on one upstream): every case is recorded, the
// failing one with its stage and reason, the CNN is trained once for all four, the page renders
// in headless Chromium, the same sweep on two MPI ranks gives the same summary, a sweep killed
// midway resumes to the same summary, and a bad case stops everything before it runs.
#include <csignal>
#include <filesystem>
#include <fstream>
#include <functional>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "cli_util.h"
#include "core/cluster.h"
#include "sweep/case_record.h"

extern char** environ;

namespace {

namespace fs = std::filesystem;
using rcvs::testing::CmdResult;
using rcvs::testing::Mpirun;
using rcvs::testing::Shell;

// A tiny but real scenario: every stage runs (a 20-image dataset, one epoch), the funnel has 6
// nodes, 20 Monte Carlo runs; the synthetic error model keeps the funnel independent of the CNN.
const char* kTinyScenario = R"(
[horizon]
nodes = 6
[synthesis]
samples_per_interval = 100
mu_search = false
offset_budget_search = false
error_model = "synthetic"
[camera]
width_px = 64
height_px = 64
[render]
samples_per_pixel = 1
[dataset]
s0_stamps = 5
s0_per_stamp = 4
stamps = 2
s1_per_stamp = 2
s2_per_stamp = 2
[train]
epochs = 1
[errmodel]
min_coverage = 0.0
# a handful of S2 samples: the calibration needs (1 - alpha)^n <= delta (docs/errormodel.md § Calibration)
alpha = 0.9
[verify]
mc_runs = 20
dense_points_per_interval = 3
gamma_sample_factor = 2
vision_runs = 0
)";

// decay_rate_per_s = 0.5 asks V to halve every 1.4 s: no funnel exists (synthesis fails).
const char* kTinySweep = R"(
title = "tiny synthesis sweep"
base = "tiny.toml"
[grid]
synthesis.decay_rate_per_s = [0.005, 0.01, 0.02, 0.5]
)";

std::string Slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

nlohmann::json ReadJson(const fs::path& p) { return nlohmann::json::parse(Slurp(p)); }

// What must not differ between two runs of one sweep: everything but wall times and ranks.
nlohmann::json Normalized(nlohmann::json s) {
  s.erase("wall_time_s");
  s.erase("ranks");
  for (auto& c : s["cases"]) c.erase("wall_time_s");
  return s;
}

// ctest runs every TEST in its own process: the one-process reference sweep is made once per
// build of the binary (tests/cli_util.h SharedRunDir).
class SweepCli : public ::testing::Test {
 protected:
  static fs::path shared_, scratch_;
  static CmdResult ref_;

  static void SetUpTestSuite() {
    scratch_ = fs::temp_directory_path() / ("rcvs_sweep_scratch_" + std::to_string(::getpid()));
    fs::remove_all(scratch_);
    fs::create_directories(scratch_);
    shared_ = rcvs::testing::SharedRunDir("rcvs_sweep_test_", [](const fs::path& dir) {
      std::ofstream(dir / "tiny.toml") << kTinyScenario;
      std::ofstream(dir / "sweep.toml") << kTinySweep;
      if (!fs::exists(dir / "status")) {
        shared_ = dir;
        ref_ = Sweep(dir / "ref", "--jobs 2");
        std::ofstream(dir / "out") << ref_.out;
        std::ofstream(dir / "status") << ref_.status;
      } else {
        ref_.out = Slurp(dir / "out");
        ref_.status = std::stoi(Slurp(dir / "status"));
      }
    });
  }
  static void TearDownTestSuite() { fs::remove_all(scratch_); }

  static std::string SweepArgs(const fs::path& out, const std::string& extra) {
    return "sweep --sweep " + (shared_ / "sweep.toml").string() + " --out " + out.string() + " --threads 2 " + extra;
  }
  static CmdResult Sweep(const fs::path& out, const std::string& extra = "") {
    return rcvs::testing::Rcvs(SweepArgs(out, extra));
  }
  static fs::path Ref() { return shared_ / "ref"; }
};
fs::path SweepCli::shared_;
fs::path SweepCli::scratch_;
CmdResult SweepCli::ref_;

TEST_F(SweepCli, RecordsEveryCaseTheFailingOneWithItsStageAndReason) {
  EXPECT_EQ(ref_.status, 11) << "10 + one failed case\n" << ref_.out;
  const auto s = ReadJson(Ref() / "summary.json");
  EXPECT_EQ(s["format"], "rcvs.sweep/1");
  EXPECT_EQ(s["ranks"], 1);
  EXPECT_EQ(s["cases_total"], 4);
  EXPECT_EQ(s["cases_failed"], 1);
  ASSERT_EQ(s["cases"].size(), 4u);
  EXPECT_EQ(s["varied"], nlohmann::json::array({"synthesis.decay_rate_per_s"}));
  for (int i = 0; i < 3; ++i) {
    const auto& c = s["cases"][i];
    EXPECT_EQ(c["status"], "passed") << c.dump();
    EXPECT_TRUE(c["certified"].get<bool>()) << c.dump();
    EXPECT_GT(c["entry_volume"].get<double>(), 0.0);
    EXPECT_GT(c["kappa"].get<double>(), 0.0);
    EXPECT_GT(c["terminal_pointing_error_max_deg"].get<double>(), 0.0);
    EXPECT_GT(c["peak_torque_Nm"].get<double>(), 0.0);
    EXPECT_LE(c["peak_torque_Nm"].get<double>(), 2.0);
    EXPECT_GT(c["wall_time_s"].get<double>(), 0.0);
  }
  EXPECT_EQ(s["cases"][0]["name"], "decay_rate_per_s=0.005");
  EXPECT_EQ(s["cases"][0]["values"]["synthesis.decay_rate_per_s"], "0.005");
  // A faster required decay gives a smaller funnel.
  EXPECT_GT(s["cases"][0]["entry_volume"].get<double>(), s["cases"][2]["entry_volume"].get<double>());
  const auto& bad = s["cases"][3];
  EXPECT_EQ(bad["status"], "failed");
  EXPECT_FALSE(bad["certified"].get<bool>());
  EXPECT_EQ(bad["failed_stage"], "synthesize");
  const std::string reason = bad["reason"].get<std::string>();
  EXPECT_FALSE(reason.empty());
  EXPECT_EQ(reason.find('\n'), std::string::npos);
  EXPECT_FALSE(bad.contains("entry_volume"));
  // The CSV: a header and one row per case, the reason quoted when it has a comma.
  const std::string csv = Slurp(Ref() / "summary.csv");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 5);
  EXPECT_EQ(csv.rfind("name,synthesis.decay_rate_per_s,status,certified,failed_stage,reason,entry_volume,", 0), 0u) << csv;
  EXPECT_NE(csv.find("decay_rate_per_s=0.5,0.5,failed,false,synthesize,"), std::string::npos) << csv;
  // Each case directory is a complete run directory (its scenario and its log beside it).
  for (const char* f : {"scenario.toml", "log.txt", "case.json", "nominal.csv", "funnel.json", "verify.json",
                        "report/report.html"}) {
    EXPECT_TRUE(fs::exists(Ref() / "cases" / "decay_rate_per_s=0.01" / f)) << f;
  }
}

TEST_F(SweepCli, CasesWithEqualUpstreamSectionsTrainTheCnnOnce) {
  ASSERT_TRUE(fs::exists(Ref() / "summary.json")) << ref_.out;
  std::map<std::string, int> train;
  std::set<ino_t> inodes;
  int synth_ran = 0;
  for (const auto& e : fs::directory_iterator(Ref() / "cases")) {
    const auto rec = ReadJson(e.path() / "case.json");
    // The typed reader reads back every field the case runner wrote, and nothing else is there.
    EXPECT_EQ(rcvs::sweep::ToJson(*rcvs::sweep::ReadCaseRecord(e.path())), rec);
    for (const auto& st : rec["stages"]) {
      if (st["stage"] == "train") ++train[st["source"].get<std::string>()];
      if (st["stage"] == "synthesize" && st["source"] == "ran") ++synth_ran;
    }
    struct stat sb;
    ASSERT_EQ(::stat((e.path() / "model.rcvsnet").c_str(), &sb), 0);
    inodes.insert(sb.st_ino);
  }
  EXPECT_EQ(train["ran"], 1);
  EXPECT_EQ(train["shared"], 3);
  EXPECT_EQ(synth_ran, 4);  // the synthesis settings differ: each case synthesises its own funnel
  EXPECT_EQ(inodes.size(), 1u) << "the cases hard-link one model";
  int entries = 0;
  for (const auto& e : fs::directory_iterator(Ref() / "store" / "train")) entries += e.is_directory();
  EXPECT_EQ(entries, 1);
}

TEST_F(SweepCli, PageRendersInHeadlessChromiumWithItsFigure) {
  const fs::path html = Ref() / "sweep.html";
  ASSERT_TRUE(fs::exists(html)) << ref_.out;
  const std::string page = Slurp(html);
  EXPECT_EQ(page.find("src=\"http"), std::string::npos);
  EXPECT_NE(page.find("data:image/svg+xml;base64,"), std::string::npos);
  EXPECT_NE(page.find("failed at synthesize"), std::string::npos);
  for (const char* name : {"decay_rate_per_s=0.005", "decay_rate_per_s=0.01", "decay_rate_per_s=0.02",
                           "decay_rate_per_s=0.5"}) {
    EXPECT_NE(page.find(std::string("<td>") + name + "</td>"), std::string::npos) << name;
  }
  const std::string chromium = "/usr/bin/chromium --headless --no-sandbox --disable-gpu --hide-scrollbars "
                               "--user-data-dir=" + (scratch_ / "chromium-profile").string();
  CmdResult dom;
  for (int budget_ms : {5000, 20000, 60000}) {  // a loaded machine may dump before the handler ran
    dom = Shell(chromium + " --virtual-time-budget=" + std::to_string(budget_ms) + " --dump-dom 'file://" + html.string() +
                "'");
    if (dom.out.find("figures-loaded") != std::string::npos) break;
  }
  EXPECT_NE(dom.out.find("<p id=\"figure-check\">figures-loaded 1/1</p>"), std::string::npos)
      << dom.out.substr(dom.out.size() > 2000 ? dom.out.size() - 2000 : 0);
}

TEST_F(SweepCli, TwoMpiRanksGiveTheOneProcessSummary) {
  if (!rcvs::BuiltWithMpi()) GTEST_SKIP() << "built with RCVS_WITH_MPI=OFF";
  ASSERT_TRUE(fs::exists(Ref() / "summary.json")) << ref_.out;
  const fs::path out = scratch_ / "mpi";
  const CmdResult r = Shell(Mpirun(2) + RCVS_BINARY_PATH + " " + SweepArgs(out, ""));
  EXPECT_EQ(r.status, 11) << r.out;
  const auto s = ReadJson(out / "summary.json");
  EXPECT_EQ(s["ranks"], 2);
  EXPECT_EQ(Normalized(s).dump(1), Normalized(ReadJson(Ref() / "summary.json")).dump(1));
  std::set<int> ranks;
  for (const auto& e : fs::directory_iterator(out / "cases")) ranks.insert(ReadJson(e.path() / "case.json")["rank"].get<int>());
  EXPECT_EQ(ranks, (std::set<int>{0, 1})) << "both ranks ran cases";
}

TEST_F(SweepCli, KilledSweepResumesToTheSameSummary) {
  ASSERT_TRUE(fs::exists(Ref() / "summary.json")) << ref_.out;
  const fs::path out = scratch_ / "killed";
  // Start the sweep, SIGKILL it as soon as the first case is recorded (the others are half done).
  std::vector<std::string> args = {RCVS_BINARY_PATH, "sweep", "--sweep", (shared_ / "sweep.toml").string(), "--out",
                                   out.string(), "--threads", "2", "--jobs", "2", "--quiet"};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid = -1;
  ASSERT_EQ(::posix_spawn(&pid, argv[0], nullptr, nullptr, argv.data(), environ), 0);
  auto recorded = [&] {
    int n = 0;
    if (fs::exists(out / "cases"))
      for (const auto& e : fs::directory_iterator(out / "cases")) n += fs::exists(e.path() / "case.json");
    return n;
  };
  int status = 0;
  bool exited = false;
  for (int i = 0; i < 6000 && recorded() == 0; ++i) {
    if (::waitpid(pid, &status, WNOHANG) == pid) {
      exited = true;
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ASSERT_FALSE(exited) << "the sweep ended before it could be killed";
  ::kill(pid, SIGKILL);
  ::waitpid(pid, &status, 0);
  const int done_before = recorded();
  ASSERT_GE(done_before, 1);
  ASSERT_LT(done_before, 4) << "the sweep was not killed midway";
  EXPECT_FALSE(fs::exists(out / "summary.json"));
  const CmdResult again = Sweep(out);
  EXPECT_EQ(again.status, 11) << again.out;
  EXPECT_NE(again.out.find("(" + std::to_string(done_before) + " kept from an earlier run"), std::string::npos)
      << again.out;
  EXPECT_EQ(Normalized(ReadJson(out / "summary.json")).dump(1), Normalized(ReadJson(Ref() / "summary.json")).dump(1));
  // Everything was finished: a third invocation keeps every case and runs nothing.
  const CmdResult third = Sweep(out);
  EXPECT_NE(third.out.find("(4 kept from an earlier run, 0 to run)"), std::string::npos) << third.out;
}

TEST(SweepCliInput, BadCaseStopsTheSweepBeforeAnythingRuns) {
  const fs::path d = fs::temp_directory_path() / ("rcvs_sweep_bad_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  std::ofstream(d / "bad.toml") << "[grid]\ncamera.fov_deg = [40.0, 200.0]\nverify.mc_runs = [20]\n";
  const CmdResult r = rcvs::testing::Rcvs("sweep --sweep " + (d / "bad.toml").string() + " --out " + (d / "out").string());
  EXPECT_EQ(r.status, 2) << r.out;
  EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1) << r.out;
  EXPECT_NE(r.out.find("case 'fov_deg=200.0,mc_runs=20'"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("camera.fov_deg"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(d / "out")) << "nothing may run (or be created) for a bad sweep";
  fs::remove_all(d);
}

}  // namespace
