// rcvs report: the flags of the report stage (src/pipeline/report_stage.cc holds the stage).
#include "app/common.h"

namespace rcvs::app {

void RegisterReportCommand(CLI::App& app, int* exit_code) {
  RegisterStageCommand(app, exit_code, "report",
                       "Figures (PNG + SVG) and the self-contained report/report.html of the run directory");
}

}  // namespace rcvs::app
