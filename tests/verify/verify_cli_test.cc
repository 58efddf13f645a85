// The synthesize → verify pipeline through the real binary: a certified default, a tampered
// certificate that verification must reject, an infeasible scenario with a clear message, and
// vision in the loop end to end on a tiny scenario (rendered images through a tiny CNN).
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <unistd.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "cli_util.h"
#include "core/io.h"
#include "core/seeds.h"
#include "errormodel/error_model.h"
#include "sdp/solver.h"

namespace {

namespace fs = std::filesystem;

using rcvs::testing::CmdResult;

CmdResult Rcvs(const std::string& args) { return rcvs::testing::Rcvs(args + " --quiet"); }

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

// The default scenario on the coarser grid of the scenario-file tests (11 nodes, 300 M-problem
// samples per interval, the direct channel only): for the CLI paths below that do not depend on
// the grid, about a tenth of the default synthesis's time.
std::string CoarseScenario(const fs::path& dir, const std::string& extra = "") {
  const fs::path p = dir / "coarse.toml";
  std::ofstream(p) << "[horizon]\nnodes = 11\n[synthesis]\nsamples_per_interval = 300\n"
                      "nonlinearity_channel = \"direct\"\n"
                   << extra;
  return " --scenario " + p.string();
}

TEST(VerifyCli, DefaultScenarioIsCertifiedAndATamperedFunnelIsRejected) {
  const fs::path d = TempDir("default");
  // The sanitizer build flies 200 model-error runs instead of 1000 (the same funnel).
  const int mc_runs = rcvs::testing::kSanitizerBuild ? 200 : 1000;
  std::string scenario;
  if (rcvs::testing::kSanitizerBuild) {
    std::ofstream(d / "sanitizer_sized.toml") << "[verify]\nmc_runs = " << mc_runs << "\n";
    scenario = " --scenario " + (d / "sanitizer_sized.toml").string();
  }
  // No CNN here: the default scenario's vision runs are switched off.
  const std::string out = "--out " + d.string() + " --threads 2 --vision-runs 0" + scenario;
  ASSERT_EQ(Rcvs("nominal " + out).status, 2) << "--vision-runs belongs to verify only";
  const std::string common = "--out " + d.string() + " --threads 2" + scenario;
  ASSERT_EQ(Rcvs("nominal " + common).status, 0);
  const CmdResult syn = Rcvs("synthesize " + common);
  ASSERT_EQ(syn.status, 0) << syn.out;
  ASSERT_TRUE(fs::exists(d / "funnel.json"));
  ASSERT_TRUE(fs::exists(d / "funnel_uniform.json"));
  const auto f = ReadJson(d / "funnel.json");
  EXPECT_EQ(f["format"], "rcvs.funnel/3");
  EXPECT_TRUE(f["converged"].get<bool>());
  EXPECT_EQ(f["scaling"].size(), 6u);
  const CmdResult ver = Rcvs("verify " + out);
  ASSERT_EQ(ver.status, 0) << ver.out;
  const auto v = ReadJson(d / "verify.json");
  EXPECT_TRUE(v["certified"].get<bool>());
  EXPECT_EQ(v["monte_carlo"]["model"]["fraction_in_funnel"].get<double>(), 1.0);
  EXPECT_GE(v["monte_carlo"]["model"]["runs"].get<int>(), mc_runs);
  EXPECT_FALSE(v["monte_carlo"].contains("vision"));
  EXPECT_TRUE(v["passed"].get<bool>());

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

  // An edited constant: the dense check and the γ re-check use the file's numbers and may pass,
  // the recomputation from the scenario and the upstream artifacts names it (exit 1).
  auto edited = f;
  edited["nodes"][4]["s_q"] = 0.5 * edited["nodes"][4]["s_q"].get<double>();
  {
    std::ofstream o(d / "funnel.json");
    o << edited.dump();
  }
  const CmdResult ed = Rcvs("verify " + out);
  EXPECT_EQ(ed.status, 1) << ed.out;
  EXPECT_NE(ed.out.find("disagrees with the scenario and the upstream artifacts: nodes[4].s_q"), std::string::npos)
      << ed.out;
  EXPECT_FALSE(ReadJson(d / "verify.json")["provenance"]["holds"].get<bool>());

  // A missing key: bad input naming it, exit 2, one line.
  auto missing = f;
  missing["nodes"][5].erase("Y");
  {
    std::ofstream o(d / "funnel.json");
    o << missing.dump();
  }
  const CmdResult mk = Rcvs("verify " + out);
  EXPECT_EQ(mk.status, 2) << mk.out;
  EXPECT_NE(mk.out.find("funnel.json: nodes[5].Y: missing"), std::string::npos) << mk.out;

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

// A tiny scenario: 64x64 images at 1 spp, a CNN trained for 2 epochs on 80 images, an 11-node
// funnel; 4 vision runs at 2 Hz (400 images) and 6 calibration flights (600 images).
const char* kTinyVision = R"([camera]
width_px = 64
height_px = 64
[render]
samples_per_pixel = 1
[dataset]
s0_stamps = 10
s0_per_stamp = 8
stamps = 3
s1_per_stamp = 2
s2_per_stamp = 2
[train]
epochs = 2
batch = 16
[horizon]
nodes = 11
[verify]
mc_runs = 20
dense_points_per_interval = 4
gamma_sample_factor = 2
vision_runs = 4
vision_rate_hz = 2.0
control_rate_hz = 2.0
# 6 calibration flights: (1 - 0.4)^6 = 0.047 <= 0.1, so j = 0 and c_run is the worst flight's score
flight_runs = 6
flight_alpha = 0.4
flight_delta = 0.1
[synthesis]
# frames every 0.5 s: the certificate must cover that period (docs/theory.md § Sampled-data feedback)
control_period_s = 0.5
samples_per_interval = 200
mu_search = false
offset_budget_search = false
error_model = "synthetic"
)";

TEST(VerifyCli, VisionInTheLoopRunsEndToEndAndFillsVerifyJson) {
  const fs::path d = TempDir("vision");
  std::ofstream(d / "tiny.toml") << kTinyVision;
  const std::string args = " --scenario " + (d / "tiny.toml").string() + " --out " + (d / "run").string() + " --threads 2";
  for (const char* stage : {"nominal", "dataset", "train", "synthesize"}) {
    const CmdResult r = Rcvs(std::string(stage) + args);
    ASSERT_EQ(r.status, 0) << stage << ": " << r.out;
  }
  const CmdResult ver = Rcvs("verify" + args);
  ASSERT_TRUE(ver.status == 0 || ver.status == 1) << ver.out;
  const auto v = ReadJson(d / "run" / "verify.json");
  ASSERT_TRUE(v["monte_carlo"].contains("vision")) << v.dump(2);
  const auto& vis = v["monte_carlo"]["vision"];
  EXPECT_EQ(vis["runs"].get<int>(), 4);
  EXPECT_EQ(vis["control_rate_hz"].get<double>(), 2.0);
  EXPECT_EQ(v["control_period_s"].get<double>(), 0.5);
  EXPECT_EQ(v["sampled_data"]["vision_period_s"].get<double>(), 0.5);
  EXPECT_LT(v["sampled_data"]["c1_max"].get<double>(), 1.0);
  for (const char* key : {"fraction_in_funnel", "fraction_control_in_Rmax", "worst_max_V", "worst_max_control",
                          "max_torque_Nm", "wall_time_s"}) {
    EXPECT_TRUE(vis[key].is_number()) << key;
  }
  EXPECT_TRUE(vis["terminal_pointing_error_deg"]["max"].is_number());
  const auto& pe = vis["perception_error"];
  EXPECT_EQ(pe["measurements"].get<long>(), 4 * 100);  // 50 s at 2 Hz
  EXPECT_GT(pe["max_error_scaled"].get<double>(), 0.0);
  EXPECT_GT(pe["attitude_error_deg"]["max"].get<double>(), 0.0);
  EXPECT_TRUE(pe["fraction_within_bound"].is_number());
  // The gyro is wired to the true rate: |ω̂ − ω| ≤ √3 (bias_max + 3 σ_g) of the default [gyro].
  EXPECT_LE(pe["rate_error_max_rad_s"].get<double>(), std::sqrt(3.0) * (2e-5 + 3e-5) + 1e-12);
  // The per-flight statement: 6 flights of their own (campaign "flights", their own seed), j = 0,
  // c_run the worst flight's score.  The synthetic error bound is far below a 2-epoch CNN's errors,
  // so c_run exceeds the margin, the re-proof at c_run fails and the run is not certified per
  // flight, with both numbers printed (exit 1).
  ASSERT_TRUE(v.contains("flight_calibration")) << v.dump(2);
  const auto& fc = v["flight_calibration"];
  EXPECT_EQ(fc["flights"].get<int>(), 6);
  EXPECT_EQ(fc["allowed_exceedances"].get<int>(), 0);
  EXPECT_EQ(fc["start_distribution"].get<std::string>(), "uniform");
  EXPECT_EQ(fc["seed"].get<std::uint64_t>(), rcvs::StageSeed(1, "verify.flights"));
  EXPECT_NE(fc["seed"].get<std::uint64_t>(), rcvs::StageSeed(1, "verify.vision"));
  ASSERT_EQ(fc["scores"].size(), 6u);
  double worst = 0.0;
  for (const auto& sc : fc["scores"]) worst = std::max(worst, sc.is_number() ? sc.get<double>() : INFINITY);
  EXPECT_EQ(fc["c_run"].get<double>(), worst);
  ASSERT_TRUE(v["monte_carlo"].contains("flights"));
  EXPECT_EQ(v["monte_carlo"]["flights"]["runs"].get<int>(), 6);
  EXPECT_EQ(v["monte_carlo"]["flights"]["perception_error"]["measurements"].get<long>(), 6 * 100);
  EXPECT_EQ(fc["measurements"].get<long>(), 6 * 100);
  EXPECT_GT(fc["c_run"].get<double>(), fc["c_design"].get<double>());
  EXPECT_TRUE(fc["reproved"].get<bool>());
  EXPECT_FALSE(fc["certified_per_flight"].get<bool>());
  EXPECT_NE(ver.out.find("NOT certified per flight: c_run " + rcvs::FormatShort(fc["c_run"].get<double>(), 4) +
                         " exceeds the margin this funnel is proved at (x " +
                         rcvs::FormatShort(fc["c_design"].get<double>(), 4) + " = synthesis.error_margin"),
            std::string::npos)
      << ver.out;
  // Exit status and "passed": the certificate, every vision run and the per-flight statement.
  const bool contained = vis["fraction_in_funnel"].get<double>() == 1.0 &&
                         vis["fraction_control_in_Rmax"].get<double>() == 1.0;
  EXPECT_FALSE(v["passed"].get<bool>());
  EXPECT_EQ(ver.status, 1);
  EXPECT_EQ(ver.status, v["passed"].get<bool>() ? 0 : 1) << ver.out;
  EXPECT_EQ(vis["failures"].empty(), contained);
  // Kept vision trajectories beside the model ones.
  std::ifstream csv(d / "run" / "mc_trajectories.csv");
  std::string line;
  int vision_rows = 0, model_rows = 0;
  while (std::getline(csv, line)) {
    vision_rows += line.rfind("vision,", 0) == 0;
    model_rows += line.rfind("model,", 0) == 0;
  }
  EXPECT_EQ(vision_rows, 4 * 101);  // every run kept, at 2 Hz plus t = T
  EXPECT_GT(model_rows, 0);

  // The design flights (docs/funnel.md § Margins from design flights): 3 pilot flights on the
  // funnel; the tiny CNN's errors are far above the synthetic bound, so the bounds they exceed ask
  // for their worst ratio x 1.1, within [1, design_max_margin = 1.5], and the funnel is
  // re-synthesised once — or, if that synthesis fails, the first funnel is kept, saying so.
  {
    std::ofstream(d / "pilots.toml") << kTinyVision << "design_flights = 3\ndesign_flight_rounds = 1\ndesign_max_margin = 1.5\n";
    const std::string pargs = " --scenario " + (d / "pilots.toml").string() + " --out " + (d / "run").string() + " --threads 2";
    const CmdResult syn = Rcvs("synthesize" + pargs);
    ASSERT_EQ(syn.status, 0) << syn.out;
    const auto f = ReadJson(d / "run" / "funnel.json");
    const auto& fl = f["design"]["flights"];
    ASSERT_GE(fl["rounds"].size(), 1u) << fl.dump(1);
    const auto& r0 = fl["rounds"][0];
    EXPECT_EQ(r0["flights"].get<int>(), 3);
    EXPECT_EQ(r0["seed"].get<std::uint64_t>(), rcvs::DesignFlightSeed(1, 0));
    EXPECT_NE(r0["seed"].get<std::uint64_t>(), rcvs::StageSeed(1, "verify.flights"));
    bool raised = false;
    for (const char* b : {"scalar", "roll", "line_of_sight", "rate"}) {
      EXPECT_EQ(r0["margins"][b].get<double>(), 1.0) << b;
      const double w = r0["worst_over_margin"][b].is_number() ? r0["worst_over_margin"][b].get<double>() : INFINITY;
      const double want = w * 1.1 > 1.0 ? std::min(1.5, w * 1.1) : 1.0;
      EXPECT_DOUBLE_EQ(r0["asked"][b].get<double>(), want) << b;
      raised = raised || want > 1.0;
    }
    ASSERT_TRUE(raised) << r0.dump(1);
    const std::string outcome = r0["outcome"].get<std::string>();
    if (outcome.rfind("re-synthesised at margins", 0) == 0) {
      // The new funnel carries the asked margins, as chosen design freedoms verify rebuilds from.
      for (const char* b : {"scalar", "roll", "line_of_sight", "rate"}) {
        EXPECT_DOUBLE_EQ(f["bound_margins"][b].get<double>(), r0["asked"][b].get<double>()) << b;
      }
      EXPECT_DOUBLE_EQ(f["design"]["chosen"]["synthesis.margin_roll"].get<double>(), r0["asked"]["roll"].get<double>());
      ASSERT_EQ(fl["rounds"].size(), 2u);
      EXPECT_EQ(fl["rounds"][1]["seed"].get<std::uint64_t>(), rcvs::DesignFlightSeed(1, 1));
      EXPECT_EQ(fl["rounds"][1]["outcome"].get<std::string>().rfind("kept", 0), 0u);
    } else {
      EXPECT_EQ(outcome.rfind("kept the last funnel: the synthesis at margins", 0), 0u) << outcome;
      EXPECT_EQ(f["bound_margins"]["roll"].get<double>(), 1.0);
    }
    const CmdResult pv = Rcvs("verify" + pargs);
    ASSERT_TRUE(pv.status == 0 || pv.status == 1) << pv.out;
    const auto v2 = ReadJson(d / "run" / "verify.json");
    EXPECT_TRUE(v2["provenance"]["holds"].get<bool>()) << v2["provenance"].dump(1);
    const auto& bm = v2["flight_calibration"]["bound_margins"];
    ASSERT_EQ(bm.size(), 4u);
    EXPECT_DOUBLE_EQ(bm[1].get<double>(), f["bound_margins"]["roll"].get<double>());
    // A chosen margin outside its declared range is bad input naming it.
    if (f["design"]["chosen"].contains("synthesis.margin_roll")) {
      auto t = f;
      t["design"]["chosen"]["synthesis.margin_roll"] = 1.7;
      std::ofstream(d / "run" / "funnel.json") << t.dump(1);
      const CmdResult bad = Rcvs("verify" + pargs);
      EXPECT_EQ(bad.status, 2) << bad.out;
      EXPECT_NE(bad.out.find("design.chosen.synthesis.margin_roll: 1.7 is outside the declared range"), std::string::npos)
          << bad.out;
    }
    // Back to the funnel of the scenario without pilots for the rest of the test.
    ASSERT_EQ(Rcvs("synthesize --force" + args).status, 0);
  }

  // Without vision runs there is no vision campaign, and the CNN is not needed.
  fs::rename(d / "run" / "model.rcvsnet", d / "model.rcvsnet");
  const CmdResult none = Rcvs("verify --vision-runs 0" + args);
  EXPECT_EQ(none.status, ReadJson(d / "run" / "verify.json")["certified"].get<bool>() ? 0 : 1) << none.out;
  EXPECT_FALSE(ReadJson(d / "run" / "verify.json")["monte_carlo"].contains("vision"));
  // Vision runs without model.rcvsnet: bad input, one line naming the file and the way out.
  const CmdResult missing = Rcvs("verify --vision-runs 2" + args);
  EXPECT_EQ(missing.status, 2) << missing.out;
  EXPECT_EQ(missing.out, "rcvs: error: " + (d / "run" / "model.rcvsnet").string() +
                             ": missing (written by `rcvs train`); verify.vision_runs = 2 needs it: run `rcvs train` "
                             "first or pass --vision-runs 0\n");
  EXPECT_EQ(Rcvs("verify --vision-runs -1" + args).status, 2);
  fs::remove_all(d);
}

TEST(VerifyCli, InfeasibleScenarioFailsWithAMessageAndNoFunnel) {
  const fs::path d = TempDir("infeasible");
  const std::string out = "--out " + d.string() + CoarseScenario(d, "decay_rate_per_s = 1.0\n");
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
  const std::string out = "--out " + d.string() + CoarseScenario(d);
  ASSERT_EQ(Rcvs("nominal " + out).status, 0);
  // Without the file, "learned" is bad input.
  EXPECT_EQ(Rcvs("synthesize " + out + " --error-model learned").status, 2);
  rcvs::errormodel::ErrorModelRecord em;
  em.profile.r = 0.8;
  for (int k = 0; k <= 25; ++k) {
    const double t = 2.0 * k, s = 0.01, gamma = 0.005 + 0.01 * t / 50.0;  // training error growing with time
    em.profile.t.push_back(t);
    em.profile.s.push_back(s);
    em.profile.gamma.push_back(gamma);
    em.profile.l.push_back(0.8 * s + gamma);
  }
  {
    std::ofstream o(d / "error_model.json");
    o << rcvs::errormodel::ErrorModelRecordToJson(em).dump();
  }
  const CmdResult syn = Rcvs("synthesize " + out + " --error-model learned");
  ASSERT_EQ(syn.status, 0) << syn.out;
  EXPECT_EQ(ReadJson(d / "funnel.json")["error_model"], "learned");
  EXPECT_EQ(ReadJson(d / "funnel_uniform.json")["error_model"], "learned+uniform");
  fs::remove_all(d);
}

TEST(VerifyCli, ExportSdpaWritesTheFirstQProblem) {
  const fs::path d = TempDir("export");
  const std::string out = "--out " + d.string() + CoarseScenario(d);
  ASSERT_EQ(Rcvs("nominal " + out).status, 0);
  ASSERT_EQ(Rcvs("synthesize " + out + " --export-sdpa " + (d / "sdpa").string()).status, 0);
  std::ifstream in(d / "sdpa" / "qproblem_iteration0.dat-s");
  ASSERT_TRUE(in.good());
  std::stringstream ss;
  ss << in.rdbuf();
  EXPECT_GT(ss.str().size(), 10000u);
  // It is the synthesis's first Q-problem: solved from the file, its optimum -(det Q~(t0))^(1/6)
  // is the first offset-budget candidate's (the export is the unscaled program, the synthesis
  // solves it equilibrated, so the two agree to the solver's accuracy, not bit for bit).
  const rcvs::sdp::SolveResult r =
      rcvs::sdp::SolveSdpaFile((d / "sdpa" / "qproblem_iteration0.dat-s").string(), rcvs::sdp::SolverOptions{});
  ASSERT_TRUE(r.HasSolution()) << r.message;
  const nlohmann::json f = ReadJson(d / "funnel.json");
  const double log_det = f["mu_search"][0]["log_det_Q0_scaled"].get<double>();
  EXPECT_NEAR(r.primal_objective, -std::exp(log_det / 6.0), 1e-4 * std::exp(log_det / 6.0)) << f["mu_search"].dump();
  fs::remove_all(d);
}

}  // namespace
