// rcvs run: every stage in order in one run directory, skipping the ones whose inputs are
// unchanged; a per-stage time table at the end.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "app/common.h"
#include "core/log.h"

namespace rcvs::app {

namespace {
// The headline numbers of the run, read back from the artifacts (so a cached stage reports too).
void PrintSummary(const std::filesystem::path& dir) {
  auto read = [&](const char* name) -> nlohmann::json {
    std::ifstream in(dir / name);
    if (!in) return nullptr;
    try {
      return nlohmann::json::parse(in);
    } catch (...) {
      return nullptr;
    }
  };
  const auto funnel = read("funnel.json");
  const auto uniform = read("funnel_uniform.json");
  const auto verify = read("verify.json");
  const auto errmodel = read("error_model.json");
  std::printf("\nsummary\n");
  if (errmodel.is_object()) {
    double s_max = 0.0, l_max = 0.0;
    for (const auto& st : errmodel["stamps"]) {
      s_max = std::max(s_max, st.value("s", 0.0));
      l_max = std::max(l_max, st.value("l", 0.0));
    }
    const auto& pe = errmodel["perception"];
    std::printf("  perception: attitude error on S2 median %.3f deg, p95 %.3f deg; learned error model s max %.3g, "
                "l max %.3g (scaled), S2 coverage %.2f %%\n",
                pe["attitude_error_deg"].value("median", 0.0), pe["attitude_error_deg"].value("p95", 0.0), s_max, l_max,
                100.0 * errmodel["coverage"].value("fraction", 0.0));
  }
  if (funnel.is_object()) {
    std::printf("  funnel: %s (%s), error model: %s\n", funnel.value("converged", false) ? "converged" : "NOT converged",
                funnel.value("message", "").c_str(), funnel.value("error_model", std::string("?")).c_str());
    auto entry = [](const nlohmann::json& f) {
      // (det Q(t0))^(1/6) of the physical Q at the first node.
      Eigen::Matrix<double, 6, 6> Q;
      for (int i = 0; i < 6; ++i)
        for (int j = 0; j < 6; ++j) Q(i, j) = f["nodes"][0]["Q"][i][j].get<double>();
      return std::pow(Q.determinant(), 1.0 / 6.0);
    };
    if (uniform.is_object() && uniform.value("converged", false) && uniform["nodes"].size() > 0) {
      std::printf("  entry volume (det Q(t0))^(1/6): %.4e, uniform-error baseline %.4e (ratio %.3f)\n", entry(funnel),
                  entry(uniform), entry(funnel) / entry(uniform));
    } else if (uniform.is_object()) {
      std::printf("  entry volume (det Q(t0))^(1/6): %.4e; the uniform-error baseline (s = %.3g, l = %.3g for the whole "
                  "horizon) is infeasible\n",
                  entry(funnel), uniform.value("uniform_s", 0.0), uniform.value("uniform_l", 0.0));
    }
  }
  if (verify.is_object()) {
    const bool certified = verify.value("certified", false);
    std::printf("  certificate: %s; verify %s\n", certified ? "HOLDS" : "DOES NOT HOLD",
                verify.value("passed", certified) ? "passed (exit 0)" : "FAILED (exit 1)");
    for (const auto& [name, mc] : verify["monte_carlo"].items()) {
      std::printf("  Monte Carlo (%s): %d runs, %.1f %% stayed in the funnel, %.1f %% control in E_Rmax", name.c_str(),
                  mc.value("runs", 0), 100.0 * mc.value("fraction_in_funnel", 0.0),
                  100.0 * mc.value("fraction_control_in_Rmax", 0.0));
      if (mc.contains("perception_error")) {
        const auto& pe = mc["perception_error"];
        std::printf("; CNN attitude error along the runs median %.3f deg, max %.3f deg, %.1f %% within the error model",
                    pe["attitude_error_deg"].value("median", 0.0), pe["attitude_error_deg"].value("max", 0.0),
                    100.0 * pe.value("fraction_within_bound", 0.0));
      }
      std::printf("\n");
    }
  }
  if (std::filesystem::exists(dir / "report" / "report.html")) {
    std::printf("  report: %s\n", (dir / "report" / "report.html").c_str());
  }
  std::printf("  artifacts in %s\n", dir.c_str());
}
}  // namespace

void RegisterRunCommand(CLI::App& app, int* exit_code) {
  static CommonOptions opt_storage;  // flag storage: lives as long as the process
  auto* opt = &opt_storage;
  static std::string from_storage;
  auto* from = &from_storage;
  auto* cmd = app.add_subcommand("run", "Run all stages on the scenario (default: the built-in one)");
  AddCommonFlags(cmd, opt);
  cmd->add_option("--from", *from, "Redo this stage and every later one");
  cmd->callback([opt, from, exit_code] {
    const RunContext ctx = MakeContext(*opt);
    const StageRunner runner = MakeStageRunner();
    Stopwatch clock;
    const auto outcomes = runner.RunAll(ctx, *from);
    int status = 0;
    std::printf("\nstage         status    time\n");
    for (const auto& o : outcomes) {
      std::printf("%-12s  %-8s  %7.2f s\n", o.name.c_str(), o.skipped ? "cached" : (o.status == 0 ? "ok" : "FAILED"),
                  o.seconds);
      if (o.status != 0) status = o.status;
    }
    std::printf("total                   %7.2f s   (run directory %s)\n", clock.Seconds(), ctx.out_dir.c_str());
    if (!ctx.quiet) PrintSummary(ctx.out_dir);
    *exit_code = status;
  });
}

}  // namespace rcvs::app
