#include "report/report.h"

#include <cmath>
#include <cstdint>

#include "core/io.h"
#include "core/log.h"
#include "report/gnuplot.h"
#include "report/internal/artifacts.h"
#include "report/internal/figures.h"
#include "report/internal/format.h"
#include "report/internal/headline.h"
#include "report/internal/html.h"

namespace rcvs::report {

namespace fs = std::filesystem;

std::optional<std::string> ReportOptions::Validate() const {
  if (threads < 1 || threads > 256) return "ReportOptions::threads = " + std::to_string(threads) + ". Violated: 1 <= threads <= 256";
  const int n = static_cast<int>(std::lround(std::sqrt(static_cast<double>(render_spp))));
  if (render_spp != 0 && (render_spp < 1 || n * n != render_spp)) {
    return "ReportOptions::render_spp = " + std::to_string(render_spp) + ". Violated: 0 or a perfect square >= 1";
  }
  return std::nullopt;
}

const std::vector<std::string>& FigureStems() {
  static const std::vector<std::string> stems = [] {
    std::vector<std::string> s;
    for (const auto& f : internal::FigureRegistry()) s.push_back(f.stem);
    return s;
  }();
  return stems;
}

std::vector<std::string> ReportArtifacts() {
  std::vector<std::string> a = {"report/report.html"};
  for (const auto& s : FigureStems()) {
    a.push_back("report/" + s + ".png");
    a.push_back("report/" + s + ".svg");
  }
  return a;
}

ReportResult WriteReport(const Scenario& scenario, const fs::path& run_dir, const ReportOptions& options) {
  Stopwatch clock;
  if (auto err = options.Validate()) throw std::invalid_argument(*err);
  const internal::ReportInputs in = internal::LoadReportInputs(run_dir);
  ReportResult result;
  internal::HtmlPage page;
  page.notes = in.notes;

  const fs::path out_dir = run_dir / "report";
  fs::create_directories(out_dir);
  // A page from an earlier run must not survive a failed redraw looking current.
  fs::remove(out_dir / "report.html");
  GnuplotSession gp(options.gnuplot);
  const auto& registry = internal::FigureRegistry();
  Progress progress("report: figures", static_cast<std::int64_t>(registry.size()));
  const internal::FigureContext ctx(scenario, in, options, gp);
  for (const internal::FigureSpec& spec : registry) {
    const internal::FigureDraw fig = spec.build(in, ctx);
    gp.Render(spec.stem, fig.body, fig.width, fig.height, out_dir);
    page.figures.push_back({spec.stem, spec.title, fig.caption, ReadFile(out_dir / (spec.stem + ".svg"), spec.stem + ".svg")});
    result.figures.push_back(spec.stem);
    progress.Update(static_cast<std::int64_t>(result.figures.size()));
  }
  progress.Finish();

  page.headline = internal::HeadlineTable(scenario, in, clock);
  page.title = "RCVS report — certified funnel for vision-based attitude tracking";
  page.subtitle = "Run directory " + run_dir.string() + ". Horizon " + internal::Fmt("%g s", ctx.T - ctx.T0) + ", " +
                  std::to_string(in.funnel.t.size()) + " funnel nodes, camera " +
                  internal::Fmt("%g deg", scenario.camera.fov_deg) + " / " + std::to_string(ctx.cam.width_px) + "x" +
                  std::to_string(ctx.cam.height_px) + " px. Certificate: " + (in.verify.certified ? "verified." : "NOT verified.");
  result.notes = page.notes;
  result.html = out_dir / "report.html";
  WriteFileAtomic(result.html, internal::BuildHtml(page));
  result.seconds = clock.Seconds();
  spdlog::info("report: wrote {} ({} figures) in {:.2f} s", result.html.string(), result.figures.size(), result.seconds);
  return result;
}

}  // namespace rcvs::report
