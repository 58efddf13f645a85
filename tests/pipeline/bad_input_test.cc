// The bad-input corpus (docs/funnel.md § Reading the artifacts): every case runs the real `rcvs`
// on a copy of one small run directory (nominal, synthesize, verify on a 6-node horizon with the
// synthetic error model) with one artifact removed, truncated, re-tagged or with one field
// broken, or with one flag out of range or an output path that cannot be written.  Each must end
// with exit status 2, exactly one line on stderr that names the file and the field (or the flag),
// and the run directory as it was: no new, changed or half-written artifact.
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <sstream>
#include <string>
#include <vector>
#include <unistd.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "cli_util.h"

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

std::string Slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

json ReadJson(const fs::path& p) { return json::parse(Slurp(p)); }
void WriteJson(const fs::path& p, const json& j) { std::ofstream(p, std::ios::binary) << j.dump(1) << "\n"; }
void EditJson(const fs::path& p, const std::function<void(json&)>& edit) {
  json j = ReadJson(p);
  edit(j);
  WriteJson(p, j);
}
void Truncate(const fs::path& p) {
  const std::string text = Slurp(p);
  std::ofstream(p, std::ios::binary | std::ios::trunc) << text.substr(0, text.size() / 2);
}
void Replace(const fs::path& p, const std::string& from, const std::string& to) {
  std::string text = Slurp(p);
  const size_t at = text.find(from);
  ASSERT_NE(at, std::string::npos) << from << " not in " << p;
  text.replace(at, from.size(), to);
  std::ofstream(p, std::ios::binary | std::ios::trunc) << text;
}

// The prepared run, made once per build of the binary (tests/cli_util.h SharedRunDir).
const fs::path& PreparedRun() {
  static const fs::path dir = rcvs::testing::SharedRunDir("rcvs_bad_input_", [](const fs::path& d) {
    if (fs::exists(d / "run" / "verify.json")) return;
    std::ofstream(d / "s.toml") << "[horizon]\nnodes = 6\n[synthesis]\nsamples_per_interval = 100\nmu_search = false\noffset_budget_search = false\n"
                                   "error_model = \"synthetic\"\n[verify]\nmc_runs = 4\ndense_points_per_interval = 3\n"
                                   "gamma_sample_factor = 2\nvision_runs = 0\n";
    std::ofstream(d / "mesh.toml") << Slurp(d / "s.toml") << "[target]\nmesh = \"no_such_mesh.obj\"\n";
    std::ofstream(d / "learned.toml") << Slurp(d / "s.toml") << "";
    Replace(d / "learned.toml", "error_model = \"synthetic\"", "error_model = \"learned\"");
    const std::string common = " --scenario " + (d / "s.toml").string() + " --out " + (d / "run").string() + " --threads 2 --quiet";
    for (const char* stage : {"nominal", "synthesize", "verify"}) {
      const rcvs::testing::CmdResult r = rcvs::testing::Rcvs(stage + common);
      if (r.status != 0) throw std::runtime_error(std::string(stage) + " failed: " + r.out);
    }
  });
  return dir;
}

struct Case {
  std::string name;
  std::function<void(const fs::path& run)> corrupt;  ///< applied to a copy of the prepared run
  std::string command;   ///< rcvs subcommand and its own flags ({base}: the prepared run's folder); the common flags are appended
  std::string expected;  ///< a part of the one stderr line
  std::string scenario = "s.toml";
  bool common_flags = true;  ///< append --out <the copy> --scenario --threads 1 --quiet
};

void PrintTo(const Case& c, std::ostream* os) { *os << c.name << ": rcvs " << c.command; }

// Every file under `dir` with its content: what must not change.
std::map<std::string, std::string> Snapshot(const fs::path& dir) {
  std::map<std::string, std::string> files;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (e.is_regular_file()) files[fs::relative(e.path(), dir).string()] = Slurp(e.path());
  }
  return files;
}

class BadInput : public ::testing::TestWithParam<Case> {};

TEST_P(BadInput, ExitsTwoWithOneLineNamingTheFieldAndWritesNothing) {
  const Case& c = GetParam();
  const fs::path base = PreparedRun();
  const fs::path dir = fs::temp_directory_path() / ("rcvs_bad_input_case_" + c.name + "_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  fs::copy(base / "run", dir / "run", fs::copy_options::recursive);
  c.corrupt(dir / "run");
  const auto before = Snapshot(dir);
  std::string cmd = c.command;
  for (size_t at; (at = cmd.find("{base}")) != std::string::npos;) cmd.replace(at, 6, base.string());
  if (c.common_flags) {
    if (cmd.find("--out ") == std::string::npos) cmd += " --out " + (dir / "run").string();
    cmd += " --scenario " + (base / c.scenario).string() + " --quiet";
    if (cmd.find("--threads ") == std::string::npos) cmd += " --threads 1";
  }
  // stderr alone (stdout to /dev/null): the group's stderr is what Shell captures.
  const rcvs::testing::CmdResult r =
      rcvs::testing::Shell("{ " + std::string(RCVS_BINARY_PATH) + " " + cmd + " 2>&1 >/dev/null; }");
  EXPECT_EQ(r.status, 2) << r.out;
  ASSERT_FALSE(r.out.empty());
  EXPECT_EQ(r.out.find('\n'), r.out.size() - 1) << "not one line:\n" << r.out;
  EXPECT_NE(r.out.find(c.expected), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("internal error"), std::string::npos) << r.out;
  // Every artifact as it was.  The one exception: a stage that started removes its own stamp
  // (.rcvs/<stage>.stamp.json, core/stage_runner.cc), so that the next `rcvs run` re-runs it.
  const auto after = Snapshot(dir);
  for (const auto& [name, text] : before) {
    const auto it = after.find(name);
    if (it == after.end()) {
      EXPECT_EQ(name.rfind("run/.rcvs/", 0), 0u) << name << " vanished";
    } else {
      EXPECT_TRUE(it->second == text) << name << " changed";
    }
  }
  for (const auto& [name, text] : after) EXPECT_TRUE(before.count(name)) << "new file " << name;
  EXPECT_FALSE(fs::exists(fs::temp_directory_path() / "rcvs_bad_input_no_such_run")) << "a run directory was created";
  fs::remove_all(dir);
}

auto Remove(const std::string& file) {
  return [file](const fs::path& run) { fs::remove(run / file); };
}
auto Cut(const std::string& file) {
  return [file](const fs::path& run) { Truncate(run / file); };
}
auto Edit(const std::string& file, std::function<void(json&)> edit) {
  return [file, edit](const fs::path& run) { EditJson(run / file, edit); };
}
auto Nothing() {
  return [](const fs::path&) {};
}
// A minimal error_model.json of the right format with one field broken.
auto ErrorModelWithoutL() {
  return [](const fs::path& run) {
    json stamps = json::array();
    stamps.push_back({{"t", 0.0}, {"s", 0.1}, {"gamma", 0.0}, {"l", 0.01}});
    stamps.push_back({{"t", 50.0}, {"s", 0.1}, {"gamma", 0.0}});
    WriteJson(run / "error_model.json", {{"format", "rcvs.error_model/1"}, {"r", 1.0}, {"stamps", stamps}});
  };
}

std::vector<Case> Corpus() {
  const std::string readme = std::string(RCVS_SOURCE_DIR) + "/README.md";
  return {
      // funnel.json, read by verify (FunnelSolutionFromJson) and the report (ReadFunnelRecord).
      {"funnel_missing", Remove("funnel.json"), "verify", "funnel.json: missing (written by `rcvs synthesize`"},
      {"funnel_truncated", Cut("funnel.json"), "verify", "funnel.json: not valid JSON"},
      {"funnel_is_a_directory",
       [](const fs::path& run) {
         fs::remove(run / "funnel.json");
         fs::create_directory(run / "funnel.json");
       },
       "verify", "funnel.json: is a directory, not a file"},
      {"funnel_wrong_version", Edit("funnel.json", [](json& j) { j["format"] = "rcvs.funnel/1"; }), "verify",
       "funnel.json: format is \"rcvs.funnel/1\", expected \"rcvs.funnel/3\""},
      {"funnel_formulation_unknown", Edit("funnel.json", [](json& j) { j["formulation"] = "quantum"; }), "verify",
       "funnel.json: formulation: 'quantum' is not one of"},
      {"funnel_node_Y_missing", Edit("funnel.json", [](json& j) { j["nodes"][5].erase("Y"); }), "verify",
       "funnel.json: nodes[5].Y: missing"},
      {"funnel_node_Y_missing_report", Edit("funnel.json", [](json& j) { j["nodes"][5].erase("Y"); }), "report",
       "funnel.json: nodes[5].Y: missing"},
      {"funnel_Q_not_a_number", Edit("funnel.json", [](json& j) { j["nodes"][1]["Q"][0][0] = "x"; }), "report",
       "funnel.json: nodes[1].Q: row 0 entry 0: not a number"},
      {"funnel_mu_mistyped", Edit("funnel.json", [](json& j) { j["mu"] = "fast"; }), "report", "funnel.json: mu: not a number"},
      {"funnel_is_an_array", Edit("funnel.json", [](json& j) { j = json::array({j}); }), "verify",
       "funnel.json: format: missing (the file is an array, not an object)"},
      {"funnel_is_a_string", Edit("funnel.json", [](json& j) { j = "rcvs.funnel/3"; }), "verify",
       "funnel.json: format: missing (the file is a string, not an object)"},
      // Fields verification itself does not read are type-checked all the same (CheckFunnelJson).
      {"funnel_node_t_mistyped", Edit("funnel.json", [](json& j) { j["nodes"][3]["t"] = "6.0"; }), "verify",
       "funnel.json: nodes[3].t: not a number"},
      {"funnel_converged_mistyped", Edit("funnel.json", [](json& j) { j["converged"] = "yes"; }), "verify",
       "funnel.json: converged: not true/false"},
      {"funnel_control_period_mistyped", Edit("funnel.json", [](json& j) { j["control_period_s"] = "fast"; }), "verify",
       "funnel.json: control_period_s: not a number"},
      {"funnel_node_u_nom_mistyped", Edit("funnel.json", [](json& j) { j["nodes"][5]["u_nom"] = "x"; }), "verify",
       "funnel.json: nodes[5].u_nom: not an array"},
      {"funnel_nominal_t_short",
       Edit("funnel.json",
            [](json& j) {
              for (int i = 0; i < 3; ++i) j["nominal"]["t"].erase(j["nominal"]["t"].size() - 1);
            }),
       "verify", "funnel.json: nominal.t: "},
      {"funnel_uniform_truncated", Cut("funnel_uniform.json"), "report", "funnel_uniform.json: not valid JSON"},
      {"funnel_uniform_converged_mistyped", Edit("funnel_uniform.json", [](json& j) { j["converged"] = "maybe"; }),
       "report", "funnel_uniform.json: converged: not true/false"},
      // verify.json, read by the report (ReadVerifyRecord).
      {"verify_missing", Remove("verify.json"), "report", "verify.json: missing (written by `rcvs verify`"},
      {"verify_truncated", Cut("verify.json"), "report", "verify.json: not valid JSON"},
      {"verify_wrong_version", Edit("verify.json", [](json& j) { j["format"] = "rcvs.verify/0"; }), "report",
       "verify.json: format is \"rcvs.verify/0\", expected \"rcvs.verify/2\""},
      {"verify_certified_mistyped", Edit("verify.json", [](json& j) { j["certified"] = "yes"; }), "report",
       "verify.json: certified: not true/false"},
      // A field of a campaign only the report reads; the page of an earlier report stays as it was.
      {"verify_certified_law_mistyped",
       [](const fs::path& run) {
         EditJson(run / "verify.json", [](json& j) {
           j["monte_carlo"]["vision"] = j["monte_carlo"]["model"];
           j["monte_carlo"]["vision"]["certified_law"] = "yes";
         });
         fs::create_directories(run / "report");
         std::ofstream(run / "report" / "report.html") << "<html>an earlier report</html>\n";
       },
       "report", "verify.json: monte_carlo.vision.certified_law: not true/false"},
      {"verify_campaign_runs_missing", Edit("verify.json", [](json& j) { j["monte_carlo"]["model"].erase("runs"); }),
       "report", "verify.json: monte_carlo.model.runs: missing"},
      // gains.json (ReadGainsRecord).
      {"gains_missing", Remove("gains.json"), "report", "gains.json: missing (written by `rcvs synthesize`"},
      {"gains_wrong_version", Edit("gains.json", [](json& j) { j["format"] = "rcvs.gains/7"; }), "report",
       "gains.json: format is \"rcvs.gains/7\""},
      // nominal.csv (LoadNominal).
      {"nominal_missing", Remove("nominal.csv"), "synthesize", "nominal.csv: missing (written by `rcvs nominal`"},
      {"nominal_truncated", Cut("nominal.csv"), "synthesize", "nominal.csv:"},
      {"nominal_not_a_number", [](const fs::path& run) { Replace(run / "nominal.csv", "\n0,", "\nzero,"); }, "verify",
       "nominal.csv:2: column 't': 'zero' is not a number"},
      {"nominal_nan", [](const fs::path& run) { Replace(run / "nominal.csv", "\n0,", "\nnan,"); }, "synthesize",
       "nominal.csv:2: column 't': 'nan' is not a finite number"},
      {"nominal_inf", [](const fs::path& run) { Replace(run / "nominal.csv", "\n0,", "\n-inf,"); }, "report",
       "nominal.csv:2: column 't': '-inf' is not a finite number"},
      {"nominal_t_not_increasing", [](const fs::path& run) { Replace(run / "nominal.csv", "\n0,", "\n1e3,"); },
       "synthesize", "nominal.csv: data row 2: column 't' = "},
      // mc_trajectories.csv (the report's LoadTrajectories).
      {"mc_trajectories_truncated", [](const fs::path& run) { Replace(run / "mc_trajectories.csv", "campaign,", "kampagne,"); },
       "report", "mc_trajectories.csv:1: expected the header"},
      // error_model.json (ErrorModelFromJson): read by the report when present, by synthesize when learned.
      {"error_model_truncated", [](const fs::path& run) { std::ofstream(run / "error_model.json") << "{\"format\": \"rcvs.err"; },
       "report", "error_model.json: not valid JSON"},
      {"error_model_wrong_version", [](const fs::path& run) { WriteJson(run / "error_model.json", {{"format", "rcvs.error_model/0"}}); },
       "report", "error_model.json: format is \"rcvs.error_model/0\""},
      {"error_model_stamp_l_missing", ErrorModelWithoutL(), "synthesize", "error_model.json: stamps[1].l: missing", "learned.toml"},
      // A stage stamp of the wrong shape is the runner's cache, not an input: the stage re-runs
      // (here it then fails on the broken funnel.json, whose error must be the one line).
      {"stamp_mistyped_and_funnel_missing",
       [](const fs::path& run) {
         std::ofstream(run / ".rcvs" / "verify.stamp.json") << "{\"input_hash\": 5, \"status\": \"ok\"}";
         fs::remove(run / "funnel.json");
       },
       "verify", "funnel.json: missing"},
      // Flags out of range and output paths that cannot be written.
      {"empty_run_directory", Nothing(), "report --out " + fs::temp_directory_path().string() + "/rcvs_bad_input_no_such_run",
       "rcvs_bad_input_no_such_run/nominal.csv: missing (written by `rcvs nominal`"},
      {"threads_zero", Nothing(), "verify --threads 0", "--threads: 0 is not in 1..256"},
      {"mesh_missing_check", Nothing(), "scenario --check {base}/mesh.toml", "mesh.toml: target.mesh: '", "s.toml", false},
      {"mesh_missing_nominal", Nothing(), "nominal --force", "mesh.toml: target.mesh: '", "mesh.toml"},
      {"vision_runs_negative", Nothing(), "verify --vision-runs -3", "--vision-runs: -3 is not in"},
      {"seed_negative", Nothing(), "nominal --force --seed -5", "--seed: '-5' is not a whole number in 0..9007199254740992"},
      {"seed_minus_one", Nothing(), "nominal --force --seed -1", "--seed: '-1' is not a whole number"},
      {"seed_exponent", Nothing(), "nominal --force --seed 1e30", "--seed: '1e30' is not a whole number"},
      {"seed_above_int64", Nothing(), "nominal --force --seed 9223372036854775808", "--seed: '9223372036854775808' is not"},
      {"seed_above_2_53", Nothing(), "nominal --force --seed 9007199254740993", "--seed: '9007199254740993' is not"},
      {"render_time_outside", Nothing(), "render --t 1e9", "--t: 1e+09 s is outside the nominal trajectory"},
      {"unknown_command", Nothing(), "frobnicate", "unknown command 'frobnicate'", "s.toml", false},
      {"out_is_a_file", Nothing(), "nominal --out " + readme, "--out: '" + readme + "' exists and is not a directory"},
      {"out_under_a_file", Nothing(), "nominal --out " + readme + "/run", "which is not a directory"},
      {"out_png_under_a_file", Nothing(), "render --t 1 --out-png " + readme + "/x.png", "--out-png: '" + readme + "/x.png' is under"},
      {"export_under_a_file", Nothing(), "target --export " + readme + "/x.obj", "--export: '" + readme + "/x.obj' is under",
       "s.toml", false},
  };
}

INSTANTIATE_TEST_SUITE_P(Corpus, BadInput, ::testing::ValuesIn(Corpus()),
                         [](const ::testing::TestParamInfo<Case>& info) { return info.param.name; });

}  // namespace
