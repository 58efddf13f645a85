// rcvs train: the flags of the train stage (src/pipeline/train_stage.cc holds the stage).
#include "app/common.h"

namespace rcvs::app {

void RegisterTrainCommand(CLI::App& app, int* exit_code) {
  RegisterStageCommand(app, exit_code, "train", "Train the pose CNN on S0 and write model.rcvsnet and training_curve.csv");
}

}  // namespace rcvs::app
