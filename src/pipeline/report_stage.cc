// rcvs report: the figures (paper Figs. 3, 5–8) and the self-contained report/report.html of a
// run directory (docs/report.md).
#include <cstdio>

#include "pipeline/pipeline.h"
#include "core/log.h"
#include "report/report.h"

namespace rcvs::pipeline {

int RunReportStage(const RunContext& ctx) {
  report::ReportOptions opt;
  opt.threads = ctx.threads;
  const report::ReportResult r = report::WriteReport(ctx.scenario, ctx.out_dir, opt);
  if (!ctx.quiet) {
    std::printf("report: %zu figures (PNG + SVG) and %s in %.1f s\n", r.figures.size(), r.html.c_str(), r.seconds);
    for (const auto& n : r.notes) std::printf("  note: %s\n", n.c_str());
  }
  return 0;
}

}  // namespace rcvs::pipeline
