// rcvs dataset: the flags of the dataset stage (src/pipeline/dataset_stage.cc holds the stage).
#include "app/common.h"

namespace rcvs::app {

void RegisterDatasetCommand(CLI::App& app, int* exit_code) {
  RegisterStageCommand(app, exit_code, "dataset",
                       "Render the image sets S0 (training), S1 (slope samples) and S2 (held out) with labels.csv");
}

}  // namespace rcvs::app
