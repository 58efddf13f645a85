// End-to-end tests of the rcvs binary's handling of bad input (docs/scenario.md § Errors): a bad
// scenario gives exit status 2, exactly one line "rcvs: error: ..." on stderr, and no artifact (nor
// a leftover temp file) in the run directory.  Runs the real binary (RCVS_BINARY_PATH) via a shell.
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/bad_scenarios.h"
#include "core/scenario.h"

namespace rcvs {
namespace {

namespace fs = std::filesystem;

using testing::CorpusDir;
using testing::ReadText;

std::string Quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += (c == '\'') ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

// "# expect: <text>" on line 1 of a corpus file.
std::string FirstLineExpectation(const fs::path& file) {
  std::ifstream in(file);
  std::string line;
  std::getline(in, line);
  const std::string tag = "# expect: ";
  return line.rfind(tag, 0) == 0 ? line.substr(tag.size()) : "";
}

struct RunResult {
  int status = -1;  // exit status, or -1 if the process did not exit normally
  std::string out;
  std::string err;
};

class CliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    std::string name = std::string(info->test_suite_name()) + "_" + info->name();
    std::replace_if(name.begin(), name.end(), [](char c) { return !std::isalnum(static_cast<unsigned char>(c)); }, '_');
    dir_ = fs::temp_directory_path() / ("rcvs_cli_test_" + std::to_string(::getpid()) + "_" + name);
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }

  // Runs `rcvs <args>` (args already shell-quoted where needed).
  RunResult Run(const std::string& args) const {
    const fs::path out = dir_ / "stdout.txt", err = dir_ / "stderr.txt";
    const std::string cmd =
        Quote(RCVS_BINARY_PATH) + " " + args + " >" + Quote(out.string()) + " 2>" + Quote(err.string()) + " </dev/null";
    const int raw = std::system(cmd.c_str());
    RunResult r;
    if (raw != -1 && WIFEXITED(raw)) r.status = WEXITSTATUS(raw);
    r.out = ReadText(out);
    r.err = ReadText(err);
    return r;
  }

  fs::path dir_;
};

// stderr is exactly one line starting with "rcvs: error: ".
void ExpectOneErrorLine(const RunResult& r) {
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << "stderr:\n" << r.err;
  EXPECT_FALSE(r.err.empty() || r.err.back() != '\n') << "stderr:\n" << r.err;
  EXPECT_EQ(r.err.rfind("rcvs: error: ", 0), 0u) << "stderr:\n" << r.err;
}

// No nominal.csv and no "*.tmp.*" anywhere under `dir` (if it exists at all).
void ExpectNoArtifacts(const fs::path& dir) {
  if (!fs::exists(dir)) return;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    const std::string name = e.path().filename().string();
    EXPECT_NE(name, "nominal.csv") << e.path();
    EXPECT_EQ(name.find(".tmp."), std::string::npos) << e.path();
  }
}

class CliBadScenario : public CliTest, public ::testing::WithParamInterface<std::string> {};

TEST_P(CliBadScenario, ScenarioCheckExitsTwoWithOneErrorLine) {
  const fs::path file = CorpusDir() / GetParam();
  const std::string expect = FirstLineExpectation(file);
  ASSERT_FALSE(expect.empty());
  const RunResult r = Run("scenario --check " + Quote(file.string()));
  EXPECT_EQ(r.status, 2);
  ExpectOneErrorLine(r);
  EXPECT_NE(r.err.find("rcvs: error: " + file.string() + expect), std::string::npos) << r.err;
  EXPECT_EQ(r.out, "");
}

TEST_P(CliBadScenario, NominalExitsTwoAndLeavesNoArtifact) {
  const fs::path file = CorpusDir() / GetParam();
  const fs::path out_dir = dir_ / "run";
  fs::create_directories(out_dir);
  const RunResult r = Run("nominal --scenario " + Quote(file.string()) + " --out " + Quote(out_dir.string()));
  EXPECT_EQ(r.status, 2);
  ExpectOneErrorLine(r);
  EXPECT_NE(r.err.find("rcvs: error: " + file.string() + FirstLineExpectation(file)), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out_dir / "nominal.csv"));
  ExpectNoArtifacts(out_dir);
}

INSTANTIATE_TEST_SUITE_P(Corpus, CliBadScenario,
                         ::testing::Values("01_string_for_number.toml", "25_inertia_not_positive_definite.toml",
                                           "32_toml_syntax_error.toml", "35_newline_in_string.toml"),
                         [](const ::testing::TestParamInfo<std::string>& info) {
                           std::string name = info.param.substr(0, 2);  // "01", ...
                           name.insert(0, 1, 'f');
                           return name;
                         });

TEST_F(CliTest, NominalWithMissingScenarioFileExitsTwoNamingThePath) {
  const fs::path missing = dir_ / "no_such_scenario.toml";
  const fs::path out_dir = dir_ / "run";
  const RunResult r = Run("nominal --scenario " + Quote(missing.string()) + " --out " + Quote(out_dir.string()));
  EXPECT_EQ(r.status, 2);
  ExpectOneErrorLine(r);
  std::string quoted = missing.string();  // (built in place: GCC 12 warns falsely on "'" + s + "'")
  quoted.insert(0, 1, '\'');
  quoted.push_back('\'');
  EXPECT_NE(r.err.find(quoted), std::string::npos) << r.err;
  ExpectNoArtifacts(out_dir);
}

TEST_F(CliTest, PrintDefaultExitsZeroAndIsAcceptedByCheck) {
  const RunResult d = Run("scenario --print-default");
  ASSERT_EQ(d.status, 0) << d.err;
  EXPECT_EQ(d.err, "");
  EXPECT_EQ(d.out, ScenarioToToml(DefaultScenario(), true));
  const fs::path file = dir_ / "default.toml";
  std::ofstream(file, std::ios::binary) << d.out;
  const RunResult c = Run("scenario --check " + Quote(file.string()));
  EXPECT_EQ(c.status, 0) << c.err;
  EXPECT_EQ(c.err, "");
  EXPECT_EQ(c.out, ScenarioToToml(DefaultScenario(), false));
}

TEST_F(CliTest, PrintDocsPrintsTheFieldTable) {
  const RunResult r = Run("scenario --print-docs");
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.out, ScenarioFieldsMarkdown());
}

TEST_F(CliTest, UnknownFlagExitsTwo) {
  for (const std::string args : {"scenario --no-such-flag", "nominal --scenarioo x.toml", "--no-such-flag"}) {
    const RunResult r = Run(args);
    EXPECT_EQ(r.status, 2) << args;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << args << "\nstderr:\n" << r.err;
    EXPECT_EQ(r.err.rfind("rcvs: ", 0), 0u) << args << "\nstderr:\n" << r.err;
  }
}

TEST_F(CliTest, UnknownCommandIsNamedWithTheListOfCommands) {
  const RunResult r = Run("frobnicate");
  EXPECT_EQ(r.status, 2);
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_NE(r.err.find("unknown command 'frobnicate'"), std::string::npos) << r.err;
  for (const char* cmd : {"run", "nominal", "synthesize", "verify", "report"})
    EXPECT_NE(r.err.find(cmd), std::string::npos) << cmd << " not listed: " << r.err;
}

TEST_F(CliTest, OutputDirectoryThatIsAFileExitsTwoAndLeavesItAlone) {
  const fs::path file = dir_ / "not_a_dir.txt";
  std::ofstream(file) << "keep me\n";
  const RunResult r = Run("nominal --out " + Quote(file.string()));
  EXPECT_EQ(r.status, 2);
  ExpectOneErrorLine(r);
  EXPECT_NE(r.err.find("--out: '" + file.string() + "' exists and is not a directory"), std::string::npos) << r.err;
  EXPECT_EQ(ReadText(file), "keep me\n");
}

TEST_F(CliTest, ScenarioWithoutAnActionExitsTwo) {
  const RunResult r = Run("scenario");
  EXPECT_EQ(r.status, 2);
  ExpectOneErrorLine(r);
}

}  // namespace
}  // namespace rcvs
