// The report stage through the real binary on a small scenario (few nodes, few Monte Carlo runs,
// so the whole pipeline takes seconds): every figure exists as PNG and SVG and is non-trivial,
// report.html renders in headless Chromium with every figure decoded (the page's own check
// writes "figures-loaded N/N"), the screenshot is not blank; missing optional artifacts give a
// note and a second trajectory set is overlaid; a missing required artifact is exit 2 and one line.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>
#include <unistd.h>

#include <gtest/gtest.h>

#include "cli_util.h"
#include "errormodel/error_model.h"
#include "core/error.h"
#include "core/io.h"
#include "core/scenario.h"
#include "render/image.h"
#include "report/report.h"

namespace {

namespace fs = std::filesystem;

using rcvs::testing::CmdResult;
using rcvs::testing::Shell;

CmdResult Rcvs(const std::string& args) { return rcvs::testing::Rcvs(args + " --quiet"); }

std::string Slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// A small but real scenario: the default geometry with 6 nodes, fewer M-problem samples and
// 40 Monte Carlo runs.
const char* kSmallScenario = R"(
[horizon]
nodes = 11
[synthesis]
samples_per_interval = 200
mu_search = false
offset_budget_search = false
error_model = "synthetic"
[camera]
width_px = 64
height_px = 64
[render]
samples_per_pixel = 1
[dataset]
s0_stamps = 10
s0_per_stamp = 4
stamps = 3
s1_per_stamp = 4
s2_per_stamp = 2
[train]
epochs = 2
[errmodel]
min_coverage = 0.0
# a handful of S2 samples: the calibration needs (1 - alpha)^n <= delta (docs/errormodel.md § Calibration)
alpha = 0.9
[verify]
mc_runs = 40
dense_points_per_interval = 4
gamma_sample_factor = 2
vision_runs = 0  # a 2-epoch CNN leaves the funnel: verify would exit 1 and stop the run
)";

// ctest runs every TEST in its own process, so the small run is shared between them: one
// directory per build of the binary (its path, size and mtime name it), filled once under a file
// lock; later processes find every stage current and `rcvs run` skips them all.
class ReportTest : public ::testing::Test {
 protected:
  static fs::path shared_;   // the shared run (scenario + run/)
  static fs::path scratch_;  // this process's copies
  static CmdResult run_;

  static void SetUpTestSuite() {
    scratch_ = fs::temp_directory_path() / ("rcvs_report_scratch_" + std::to_string(::getpid()));
    fs::remove_all(scratch_);
    fs::create_directories(scratch_);
    shared_ = rcvs::testing::SharedRunDir("rcvs_report_test_", [](const fs::path& dir) {
      std::ofstream(dir / "small.toml") << kSmallScenario;
      run_ = Rcvs("run --scenario " + (dir / "small.toml").string() + " --out " + (dir / "run").string() + " --threads 2");
    });
  }
  static void TearDownTestSuite() { fs::remove_all(scratch_); }

  static fs::path Run() { return shared_ / "run"; }

  /// A private copy of the run directory (without the report) to tamper with.
  static fs::path CopyRun(const std::string& name) {
    const fs::path d = scratch_ / name;
    fs::remove_all(d);
    fs::create_directories(d);
    for (const auto& e : fs::directory_iterator(Run())) {
      if (e.is_regular_file()) fs::copy_file(e.path(), d / e.path().filename());
    }
    return d;
  }

  static std::string Scenario() { return " --scenario " + (shared_ / "small.toml").string(); }
};
fs::path ReportTest::shared_;
fs::path ReportTest::scratch_;
CmdResult ReportTest::run_;

double PixelVariance(const rcvs::render::Image& img) {
  double sum = 0, sum2 = 0;
  const double n = static_cast<double>(img.width) * img.height;
  for (int v = 0; v < img.height; ++v)
    for (int u = 0; u < img.width; ++u) {
      const double g = img.Gray(u, v);
      sum += g;
      sum2 += g * g;
    }
  return sum2 / n - (sum / n) * (sum / n);
}

TEST_F(ReportTest, RunWritesEveryFigureAsPngAndSvg) {
  ASSERT_EQ(run_.status, 0) << run_.out;
  const fs::path rep = Run() / "report";
  for (const auto& stem : rcvs::report::FigureStems()) {
    const fs::path png = rep / (stem + ".png"), svg = rep / (stem + ".svg");
    ASSERT_TRUE(fs::exists(png)) << png;
    ASSERT_TRUE(fs::exists(svg)) << svg;
    const rcvs::render::Image img = rcvs::render::DecodeImage(Slurp(png), png.string());
    EXPECT_GE(img.width, 800) << stem;
    EXPECT_GE(img.height, 300) << stem;
    EXPECT_GT(PixelVariance(img), 50.0) << stem << " looks blank";
    const std::string s = Slurp(svg);
    EXPECT_GT(s.size(), 10000u) << stem;
    EXPECT_NE(s.find("<svg"), std::string::npos) << stem;
    EXPECT_NE(s.find("</svg>"), std::string::npos) << stem;
  }
  EXPECT_TRUE(fs::exists(Run() / "mc_trajectories.csv"));
  // The page embeds every figure and lists the headline numbers.
  const std::string html = Slurp(rep / "report.html");
  EXPECT_EQ(html.find("src=\"http"), std::string::npos);
  size_t figures = 0;
  for (size_t p = 0; (p = html.find("data:image/svg+xml;base64,", p)) != std::string::npos; ++p) ++figures;
  EXPECT_EQ(figures, rcvs::report::FigureStems().size());
  for (const char* s : {"funnel converged", "certified", "entry volume ratio", "peak torque",
                        "Monte Carlo 'model': runs in the funnel", "the funnels do not use it"}) {
    EXPECT_NE(html.find(s), std::string::npos) << s;
  }
  // The stage is cached like every other: a second run skips it.
  const CmdResult again = Rcvs("report" + Scenario() + " --out " + Run().string());
  EXPECT_EQ(again.status, 0) << again.out;
}

TEST_F(ReportTest, PageRendersInHeadlessChromiumWithEveryFigureLoaded) {
  ASSERT_EQ(run_.status, 0) << run_.out;
  const fs::path html = Run() / "report" / "report.html";
  const fs::path shot = scratch_ / "screenshot.png";
  const std::string chromium = "/usr/bin/chromium --headless --no-sandbox --disable-gpu --hide-scrollbars "
                               "--user-data-dir=" + (scratch_ / "chromium-profile").string();
  // The page's load handler replaces "figure check pending" by "figures-loaded ok/total[ failed: ...]".
  // Headless Chromium on a loaded 2-core machine has been seen to dump the DOM before the handler
  // ran, so a pending check (never a failed one) is retried with a longer budget.
  const std::string n = std::to_string(rcvs::report::FigureStems().size());
  const std::string loaded = "<p id=\"figure-check\">figures-loaded " + n + "/" + n + "</p>";
  CmdResult dom;
  for (int budget_ms : {5000, 20000, 60000}) {
    dom = Shell(chromium + " --virtual-time-budget=" + std::to_string(budget_ms) + " --dump-dom 'file://" +
                html.string() + "'");
    if (dom.out.find(loaded) != std::string::npos || dom.out.find("figures-loaded") != std::string::npos) break;
  }
  ASSERT_NE(dom.out.find(loaded), std::string::npos) << dom.out.substr(dom.out.size() > 2000 ? dom.out.size() - 2000 : 0);
  const CmdResult sc = Shell(chromium + " --window-size=1200,4000 --screenshot=" + shot.string() + " 'file://" +
                             html.string() + "'");
  ASSERT_TRUE(fs::exists(shot)) << sc.out;
  const rcvs::render::Image img = rcvs::render::DecodeImage(Slurp(shot), shot.string());
  EXPECT_EQ(img.width, 1200);
  EXPECT_EQ(img.height, 4000);
  EXPECT_GT(PixelVariance(img), 100.0) << "the screenshot looks blank";
}

TEST_F(ReportTest, MissingOptionalArtifactsGiveNotesAndASecondCampaignIsOverlaid) {
  ASSERT_EQ(run_.status, 0) << run_.out;
  // No mc_trajectories.csv: the report still works and says why the trajectories are missing.
  const fs::path a = CopyRun("no_trajectories");
  fs::remove(a / "mc_trajectories.csv");
  const CmdResult ra = Rcvs("report --force" + Scenario() + " --out " + a.string());
  ASSERT_EQ(ra.status, 0) << ra.out;
  EXPECT_NE(Slurp(a / "report" / "report.html").find("mc_trajectories.csv is absent"), std::string::npos);

  // A second campaign ('vision'): the model rows again, renamed and perturbed.
  const fs::path b = CopyRun("vision");
  std::istringstream in(Slurp(b / "mc_trajectories.csv"));
  std::string line, extra;
  std::getline(in, line);
  int model_runs = 0;
  std::string baseline;
  while (std::getline(in, line)) {
    if (line.rfind("model,", 0) != 0) continue;
    extra += "vision," + line.substr(6) + "\n";
    if (line.rfind("model,0,", 0) == 0) baseline += "vision_baseline," + line.substr(6) + "\n";  // one run
    if (line.find(",0,", line.find(',', 6)) == line.find(',', 6)) ++model_runs;  // rows at t = 0: one per run
  }
  ASSERT_FALSE(extra.empty());
  std::ofstream(b / "mc_trajectories.csv", std::ios::app) << extra << baseline;
  const CmdResult rb = Rcvs("report --force" + Scenario() + " --out " + b.string());
  ASSERT_EQ(rb.status, 0) << rb.out;
  EXPECT_NE(Slurp(b / "report" / "fig7a_funnel_states.svg").find("Monte Carlo: vision"), std::string::npos);
  EXPECT_NE(Slurp(b / "report" / "fig7b_control.svg").find("Monte Carlo: vision"), std::string::npos);
  // Fig. 9 draws both laws of the vision campaign, each with its own count of runs.
  const std::string fig9 = Slurp(b / "report" / "fig9_pointing_error.svg");
  EXPECT_NE(fig9.find("certified law, CNN in the loop (" + std::to_string(model_runs) + " runs)"), std::string::npos);
  EXPECT_NE(fig9.find("uncertified tracking law on the CNN estimate (1 runs)"), std::string::npos);
  EXPECT_NE(fig9.find("nominal (exact state)"), std::string::npos);

  // A learned error model: Fig. 6 draws it, and the page says the funnel did not use it.
  {
    rcvs::errormodel::ErrorModelRecord em;
    em.profile.r = 1.0;
    em.profile.t = {0.0, 25.0, 50.0};
    em.profile.s = {0.12, 0.08, 0.05};
    em.profile.gamma = {0.01, 0.005, 0.004};
    em.profile.l = {0.13, 0.085, 0.054};
    em.coverage.samples = em.coverage.covered = 10;
    em.coverage.fraction = 1.0;
    std::ofstream(b / "error_model.json") << rcvs::errormodel::ErrorModelRecordToJson(em).dump(2) << "\n";
  }
  const CmdResult rl = Rcvs("report --force" + Scenario() + " --out " + b.string());
  ASSERT_EQ(rl.status, 0) << rl.out;
  const std::string html = Slurp(b / "report" / "report.html");
  EXPECT_NE(html.find("Source: learned (error_model.json)"), std::string::npos);
  EXPECT_NE(html.find("error_model.json is present but funnel.json was synthesized with the synthetic profile"),
            std::string::npos);
  fs::remove(b / "error_model.json");

  // A malformed trajectory file is bad input naming the file and the line.
  std::ofstream(b / "mc_trajectories.csv", std::ios::app) << "vision,1,2,3\n";
  const CmdResult rc = Rcvs("report --force" + Scenario() + " --out " + b.string());
  EXPECT_EQ(rc.status, 2) << rc.out;
  EXPECT_NE(rc.out.find("mc_trajectories.csv:"), std::string::npos) << rc.out;
  EXPECT_NE(rc.out.find("expected 17 fields"), std::string::npos) << rc.out;
}

TEST_F(ReportTest, MissingFunnelJsonIsExitTwoWithOneLineNamingTheFile) {
  ASSERT_EQ(run_.status, 0) << run_.out;
  const fs::path d = CopyRun("no_funnel");
  fs::remove(d / "funnel.json");
  const CmdResult r = Rcvs("report --force" + Scenario() + " --out " + d.string());
  EXPECT_EQ(r.status, 2) << r.out;
  EXPECT_EQ(r.out, "rcvs: error: " + (d / "funnel.json").string() +
                       ": missing (written by `rcvs synthesize`; run it first)\n");
  EXPECT_FALSE(fs::exists(d / "report" / "report.html"));
}

TEST_F(ReportTest, MalformedFieldNamesTheFieldAndWritesNoPage) {
  ASSERT_EQ(run_.status, 0) << run_.out;
  const fs::path d = CopyRun("bad_field");
  std::string f = Slurp(d / "funnel_uniform.json");
  const size_t p = f.find("\"converged\"");
  ASSERT_NE(p, std::string::npos);
  const size_t colon = f.find(':', p);
  const size_t end = f.find_first_of(",}", colon);
  f.replace(colon + 1, end - colon - 1, " \"maybe\"");
  std::ofstream(d / "funnel_uniform.json") << f;
  const CmdResult r = Rcvs("report --force" + Scenario() + " --out " + d.string());
  EXPECT_EQ(r.status, 2) << r.out;
  EXPECT_NE(r.out.find("funnel_uniform.json: converged: not true/false\n"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(d / "report" / "report.html"));
}

// synthesize writes a failure record when the uniform baseline is infeasible (docs/funnel.md): the
// page is still built, with the state-dependent funnel alone and the table saying so.
TEST_F(ReportTest, InfeasibleUniformBaselineIsReportedAndThePageBuilt) {
  ASSERT_EQ(run_.status, 0) << run_.out;
  const fs::path d = CopyRun("uniform_infeasible");
  std::ofstream(d / "funnel_uniform.json")
      << R"({"format": "rcvs.funnel/3", "converged": false, "message": "infeasible even without model nonlinearity",
             "error_model": "synthetic+uniform", "uniform_s": 0.7, "uniform_l": 0.05, "nodes": []})";
  const CmdResult r = Rcvs("report --force" + Scenario() + " --out " + d.string());
  ASSERT_EQ(r.status, 0) << r.out;
  const std::string html = Slurp(d / "report" / "report.html");
  EXPECT_NE(html.find("uniform baseline infeasible"), std::string::npos);
  EXPECT_NE(html.find("The uniform baseline is infeasible"), std::string::npos);
  EXPECT_TRUE(fs::exists(d / "report" / "fig_funnel_vs_uniform.png"));
  // A uniform file that claims convergence but has no nodes is still malformed.
  std::ofstream(d / "funnel_uniform.json")
      << R"({"format": "rcvs.funnel/3", "converged": true, "message": "", "error_model": "x", "nodes": []})";
  const CmdResult bad = Rcvs("report --force" + Scenario() + " --out " + d.string());
  EXPECT_EQ(bad.status, 2) << bad.out;
}

// gnuplot that exits 0 without drawing (a failing script can), and gnuplot that draws but reports
// an error: both are a one-line RunError naming the figure, and no page is written.
TEST_F(ReportTest, AFigureGnuplotDidNotDrawIsAnErrorNamingTheFigure) {
  ASSERT_EQ(run_.status, 0) << run_.out;
  const rcvs::Scenario scenario = rcvs::LoadScenario((shared_ / "small.toml").string());
  struct Case {
    std::string script, expected;
  };
  const Case cases[] = {
      {"[ \"$1\" = --version ] && exec gnuplot --version\nexit 0\n",
       "report: figure fig3_sample_images: gnuplot wrote no png (exit 0; script "},
      {"[ \"$1\" = --version ] && exec gnuplot --version\ngnuplot \"$@\"\necho '\"x.gp\" line 3: undefined variable: foo' >&2\n"
       "exit 0\n",
       "report: figure fig3_sample_images: gnuplot failed on the png (exit 0: \"x.gp\" line 3: undefined variable: foo; script "},
  };
  int i = 0;
  for (const auto& c : cases) {
    const fs::path d = CopyRun("fake_gnuplot_" + std::to_string(i));
    const fs::path fake = scratch_ / ("fake_gnuplot_" + std::to_string(i++) + ".sh");
    std::ofstream(fake) << "#!/bin/sh\n" << c.script;
    fs::permissions(fake, fs::perms::owner_all);
    rcvs::report::ReportOptions opt;
    opt.gnuplot = fake.string();
    try {
      rcvs::report::WriteReport(scenario, d, opt);
      ADD_FAILURE() << "no error with " << c.script;
    } catch (const rcvs::RunError& e) {
      const std::string msg = e.what();
      EXPECT_EQ(msg.rfind(c.expected, 0), 0u) << msg;
      EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
      // The scripts are kept for inspection; clean them up here.
      const size_t p = msg.rfind("script ");
      ASSERT_NE(p, std::string::npos);
      const fs::path script = msg.substr(p + 7, msg.size() - p - 8);
      EXPECT_TRUE(fs::exists(script)) << script;
      fs::remove_all(script.parent_path());
    }
    EXPECT_FALSE(fs::exists(d / "report" / "report.html"));
    EXPECT_FALSE(fs::exists(d / "report" / "fig3_sample_images.png"));
  }
}

TEST(Base64, EncodesTheRfc4648Vectors) {
  EXPECT_EQ(rcvs::report::Base64(""), "");
  EXPECT_EQ(rcvs::report::Base64("f"), "Zg==");
  EXPECT_EQ(rcvs::report::Base64("fo"), "Zm8=");
  EXPECT_EQ(rcvs::report::Base64("foo"), "Zm9v");
  EXPECT_EQ(rcvs::report::Base64("foob"), "Zm9vYg==");
  EXPECT_EQ(rcvs::report::Base64("fooba"), "Zm9vYmE=");
  EXPECT_EQ(rcvs::report::Base64("foobar"), "Zm9vYmFy");
}

}  // namespace
