// rcvs nominal: the flags of the nominal stage (src/pipeline/nominal_stage.cc holds the stage).
#include "app/common.h"

namespace rcvs::app {

void RegisterNominalCommand(CLI::App& app, int* exit_code) {
  RegisterStageCommand(app, exit_code, "nominal", "Simulate the nominal pointing trajectory and write nominal.csv");
}

}  // namespace rcvs::app
