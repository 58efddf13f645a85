// The synthesize → verify pipeline through the real binary: a certified default, a tampered
// certificate that verification must reject, an infeasible scenario with a clear message.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace {

namespace fs = std::filesystem;

struct CmdResult {
  int status = -1;
  std::string out;
};

CmdResult Rcvs(const std::string& args) {
  const std::string cmd = std::string(RCVS_BINARY_PATH) + " " + args + " --quiet 2>&1";
  CmdResult r;
  FILE* p = popen(cmd.c_str(), "r");
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
  const int st = pclose(p);
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

fs::path TempDir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("rcvs_verify_cli_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

nlohmann::json ReadJson(const fs::path& p) {
  std::ifstream in(p);
  return nlohmann::json::parse(in);
}

TEST(VerifyCli, DefaultScenarioIsCertifiedAndATamperedFunnelIsRejected) {
  const fs::path d = TempDir("default");
  const std::string out = "--out " + d.string() + " --threads 2";
  ASSERT_EQ(Rcvs("nominal " + out).status, 0);
  const CmdResult syn = Rcvs("synthesize " + out);
  ASSERT_EQ(syn.status, 0) << syn.out;
  ASSERT_TRUE(fs::exists(d / "funnel.json"));
  ASSERT_TRUE(fs::exists(d / "funnel_uniform.json"));
  const auto f = ReadJson(d / "funnel.json");
  EXPECT_EQ(f["format"], "rcvs.funnel/1");
  EXPECT_TRUE(f["converged"].get<bool>());
  EXPECT_EQ(f["scaling"].size(), 6u);
  const CmdResult ver = Rcvs("verify " + out);
  ASSERT_EQ(ver.status, 0) << ver.out;
  const auto v = ReadJson(d / "verify.json");
  EXPECT_TRUE(v["certified"].get<bool>());
  EXPECT_EQ(v["monte_carlo"]["model"]["fraction_in_funnel"].get<double>(), 1.0);
  EXPECT_GE(v["monte_carlo"]["model"]["runs"].get<int>(), 1000);

  // Inflate Q at every node by 4: the bound Q ⪯ Q_bound and the decrease LMI no longer hold,
  // and verification must say so (exit 1).
  auto bad = f;
  for (auto& node : bad["nodes"])
    for (auto& row : node["Q"])
      for (auto& x : row) x = 4.0 * x.get<double>();
  {
    std::ofstream o(d / "funnel.json");
    o << bad.dump();
  }
  const CmdResult rej = Rcvs("verify " + out);
  EXPECT_EQ(rej.status, 1) << rej.out;
  EXPECT_FALSE(ReadJson(d / "verify.json")["certified"].get<bool>());

  // Not JSON at all: bad input, exit 2.
  {
    std::ofstream o(d / "funnel.json");
    o << "{ not json";
  }
  const CmdResult garbage = Rcvs("verify " + out);
  EXPECT_EQ(garbage.status, 2) << garbage.out;
  EXPECT_NE(garbage.out.find("funnel.json"), std::string::npos);
  fs::remove_all(d);
}

TEST(VerifyCli, InfeasibleScenarioFailsWithAMessageAndNoFunnel) {
  const fs::path d = TempDir("infeasible");
  {
    std::ofstream o(d / "s.toml");
    o << "[synthesis]\ndecay_rate_per_s = 1.0\n";
  }
  const std::string out = "--out " + d.string() + " --scenario " + (d / "s.toml").string();
  ASSERT_EQ(Rcvs("nominal " + out).status, 0);
  const CmdResult syn = Rcvs("synthesize " + out);
  EXPECT_EQ(syn.status, 1) << syn.out;
  EXPECT_NE(syn.out.find("infeasible"), std::string::npos) << syn.out;
  EXPECT_NE(syn.out.find("decay_rate_per_s"), std::string::npos) << syn.out;
  EXPECT_FALSE(fs::exists(d / "funnel.json"));
  fs::remove_all(d);
}

TEST(VerifyCli, SynthesisUsesALearnedErrorModelFile) {
  const fs::path d = TempDir("learned");
  const std::string out = "--out " + d.string();
  ASSERT_EQ(Rcvs("nominal " + out).status, 0);
  // Without the file, "learned" is bad input.
  EXPECT_EQ(Rcvs("synthesize " + out + " --error-model learned").status, 2);
  nlohmann::json em = {{"format", "rcvs.error_model/1"}, {"r", 0.8}, {"stamps", nlohmann::json::array()}};
  for (int k = 0; k <= 25; ++k) {
    const double t = 2.0 * k, s = 0.01, gamma = 0.005 + 0.01 * t / 50.0;  // training error growing with time
    em["stamps"].push_back({{"t", t}, {"s", s}, {"gamma", gamma}, {"l", 0.8 * s + gamma}});
  }
  {
    std::ofstream o(d / "error_model.json");
    o << em.dump();
  }
  const CmdResult syn = Rcvs("synthesize " + out + " --error-model learned");
  ASSERT_EQ(syn.status, 0) << syn.out;
  EXPECT_EQ(ReadJson(d / "funnel.json")["error_model"], "learned");
  EXPECT_EQ(ReadJson(d / "funnel_uniform.json")["error_model"], "learned+uniform");
  fs::remove_all(d);
}

TEST(VerifyCli, ExportSdpaWritesTheFirstQProblem) {
  const fs::path d = TempDir("export");
  const std::string out = "--out " + d.string();
  ASSERT_EQ(Rcvs("nominal " + out).status, 0);
  ASSERT_EQ(Rcvs("synthesize " + out + " --export-sdpa " + (d / "sdpa").string()).status, 0);
  std::ifstream in(d / "sdpa" / "qproblem_iteration0.dat-s");
  ASSERT_TRUE(in.good());
  std::stringstream ss;
  ss << in.rdbuf();
  EXPECT_GT(ss.str().size(), 10000u);
  fs::remove_all(d);
}

}  // namespace
