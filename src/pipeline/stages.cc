// The stage registry (which scenario sections and upstream stages each stage reads: the
// runner's input hash is made of exactly these) and the loaders every stage shares.
#include <algorithm>
#include <cmath>
#include <filesystem>

#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/io.h"
#include "core/json_io.h"
#include "errormodel/error_model.h"
#include "perception/pose_net.h"
#include "pipeline/pipeline.h"
#include "report/report.h"

namespace rcvs::pipeline {

namespace fs = std::filesystem;

guidance::NominalTrajectory LoadNominal(const RunContext& ctx) { return guidance::ReadNominalCsv(ctx.out_dir / "nominal.csv"); }

errormodel::ErrorProfile LoadErrorProfile(const RunContext& ctx, const guidance::NominalTrajectory& nominal) {
  const std::optional<ErrorModelSource> mode = ctx.scenario.synthesis.error_model;
  const fs::path learned = ctx.out_dir / "error_model.json";
  if (mode == ErrorModelSource::kLearned || (!mode && fs::exists(learned))) {
    if (!fs::exists(learned)) {
      throw InputError("synthesis.error_model: \"learned\" needs " + learned.string() + " (run `rcvs errmodel`)");
    }
    errormodel::ErrorProfile p = errormodel::ReadErrorModelRecord(learned).profile;
    if (std::abs(p.r - ctx.scenario.scaling.safe_set_radius) > 1e-12 * std::max(1.0, p.r)) {
      throw InputError(learned.string() + ": r = " + FormatFull(p.r) + " differs from scaling.safe_set_radius = " +
                       FormatFull(ctx.scenario.scaling.safe_set_radius) + " (the error model and the LMIs must use the same safe set)");
    }
    return p;
  }
  return errormodel::SyntheticErrorProfile(ctx.scenario, nominal);
}

namespace {

// The stages that run LibTorch or the BLAS (train, errmodel, synthesize, verify) run on the CPU
// kernels train.portable_kernels chooses (docs/perception.md § Reproducibility), chosen before
// their first LibTorch or BLAS call: the CNN's, and OpenBLAS's for the SDP solvers too, so that
// a stage run alone computes what it computes in `rcvs run`.  They declare [train] for it; the
// others (nominal, dataset, report) choose nothing, so a first run's later train stage can
// still choose either.
void AddOnChosenKernels(StageRunner& r, StageDef def) {
  if (std::find(def.sections.begin(), def.sections.end(), "train") != def.sections.end()) {
    def.run = [run = std::move(def.run)](const RunContext& ctx) {
      perception::SelectKernels(ctx.scenario.train.portable_kernels);
      return run(ctx);
    };
  }
  r.Add(std::move(def));
}

}  // namespace

StageRunner MakeStageRunner() {
  StageRunner r;
  AddOnChosenKernels(r, {.name = "nominal",
         .sections = {"orbit", "relative_orbit", "ego", "camera", "horizon", "constraints", "initial", "guidance",
                      "controller"},
         .artifacts = {"nominal.csv"},
         .run = RunNominalStage});
  AddOnChosenKernels(r, {.name = "dataset",
         .sections = {"orbit", "relative_orbit", "target", "ego", "camera", "horizon", "constraints", "initial",
                      "guidance", "controller", "render", "dataset", "scaling", "seeds"},
         .upstream = {"nominal"},
         .artifacts = {"dataset/S0/labels.csv", "dataset/S1/labels.csv", "dataset/S2/labels.csv"},
         .run = RunDatasetStage,
         .code_version = "2",  // S2's times in their stamps' cells
         .artifact_dirs = {"dataset/S0", "dataset/S1", "dataset/S2"}});
  AddOnChosenKernels(r, {.name = "train",
         .sections = {"camera", "render", "train", "seeds"},
         .upstream = {"dataset"},
         .artifacts = {"model.rcvsnet", "training_curve.csv"},
         .run = RunTrainStage});
  // [horizon] and [verify]: the calibration counts the in-loop measurements per vision run as
  // horizon.duration_s × verify.vision_rate_hz (error_model.json's calibration.per_run_bound).
  AddOnChosenKernels(r, {.name = "errmodel",
         .sections = {"orbit", "relative_orbit", "target", "ego", "camera", "horizon", "gyro", "errmodel", "scaling",
                      "verify", "seeds", "train"},
         .upstream = {"nominal", "dataset", "train"},
         .artifacts = {"error_model.json", "error_samples.csv"},
         .run = RunErrmodelStage,
         .code_version = "3"});  // each code version's meaning: docs/sweep.md § Code versions
  AddOnChosenKernels(r, {.name = "synthesize",
         .sections = {"orbit", "relative_orbit", "ego", "camera", "horizon", "constraints", "initial", "guidance",
                      "scaling", "synthesis", "synthetic_error", "uncertainty", "seeds", "train"},
         .upstream = {"nominal", "errmodel"},
         .artifacts = {"funnel.json", "funnel_uniform.json", "gains.csv", "gains.json"},
         .run = [](const RunContext& ctx) { return RunSynthesizeStage(ctx); },
         // The design flights fly the CNN with verify's vision loop (docs/funnel.md § Margins
         // from design flights).
         .conditional = {{.when = [](const Scenario& s) { return s.synthesis.design_flights > 0; },
                          .sections = {"target", "render", "gyro", "verify"},
                          .upstream = {"train"}}},
         .code_version = "17"});
  // Vision in the loop renders images and runs the CNN of the train stage; [controller]: the
  // uncertified tracking law flown on the same estimates beside the certified one.
  AddOnChosenKernels(r, {.name = "verify",
         .sections = {"orbit", "relative_orbit", "ego", "camera", "horizon", "constraints", "initial", "guidance",
                      "scaling", "synthesis", "synthetic_error", "verify", "uncertainty", "seeds", "train"},
         .upstream = {"nominal", "errmodel", "synthesize"},
         .artifacts = {"verify.json", "mc_trajectories.csv"},
         .run = RunVerifyStage,
         .conditional = {{.when = [](const Scenario& s) { return s.verify.vision_runs > 0; },
                          .sections = {"target", "render", "gyro", "controller"},
                          .upstream = {"train"}}},
         .code_version = "12"});
  AddOnChosenKernels(r, {.name = "report",
         .sections = {"orbit", "relative_orbit", "target", "ego", "camera", "horizon", "constraints", "render",
                      "scaling", "synthesis", "synthetic_error", "seeds"},
         .upstream = {"nominal", "errmodel", "synthesize", "verify"},
         .artifacts = report::ReportArtifacts(),
         .run = RunReportStage});
  return r;
}

}  // namespace rcvs::pipeline
