// The report's figures: one builder per figure, listed in page order in FigureRegistry().  A
// builder writes its data files into the gnuplot session and returns the script body and caption;
// WriteReport renders it (report/gnuplot.h) and puts it on the page.
#pragma once

#include <string>
#include <vector>

#include "core/scenario.h"
#include "guidance/nominal.h"
#include "guidance/pointing.h"
#include "camera/camera.h"
#include "report/gnuplot.h"
#include "report/internal/artifacts.h"
#include "report/report.h"

namespace rcvs::report::internal {

/// What every builder draws with besides the artifacts: the scenario, the gnuplot session and the
/// quantities derived once from the nominal and the scenario.
struct FigureContext {
  FigureContext(const Scenario& scenario, const ReportInputs& in, const ReportOptions& options, GnuplotSession& gp);

  const Scenario& scenario;
  const ReportOptions& options;
  GnuplotSession& gp;
  double T0 = 0, T = 0;              ///< [s] the nominal's first and last row
  guidance::NominalInterpolator interp;        ///< x̄(t), cubic Hermite between the nominal rows
  camera::PinholeCamera cam;
  guidance::PointingGuidance guidance;
};

/// A figure ready for gnuplot: the script body (after `set terminal`/`set output`) and its size.
struct FigureDraw {
  std::string caption;
  std::string body;
  int width = 1200;   ///< [px]
  int height = 600;   ///< [px]
};

struct FigureSpec {
  std::string stem;   ///< report/<stem>.png, report/<stem>.svg
  std::string title;  ///< the page's heading for the figure
  FigureDraw (*build)(const ReportInputs&, const FigureContext&);
};

/// Every figure of the report, in page order (FigureStems() lists their stems).
const std::vector<FigureSpec>& FigureRegistry();

}  // namespace rcvs::report::internal
