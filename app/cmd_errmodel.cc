// rcvs errmodel: the flags of the errmodel stage (src/pipeline/errmodel_stage.cc holds the stage).
#include "app/common.h"

namespace rcvs::app {

void RegisterErrmodelCommand(CLI::App& app, int* exit_code) {
  RegisterStageCommand(app, exit_code, "errmodel",
                       "Build the learned error model (gamma, s, l per time stamp) and its S2 coverage: error_model.json");
}

}  // namespace rcvs::app
