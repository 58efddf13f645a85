// The stage registry (which scenario sections and upstream stages each stage reads: the
// runner's input hash is made of exactly these) and the loaders every stage shares.
#include <cmath>
#include <filesystem>

#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/io.h"
#include "core/json_io.h"
#include "errormodel/error_model.h"
#include "pipeline/pipeline.h"
#include "report/report.h"

namespace rcvs::pipeline {

namespace fs = std::filesystem;

guidance::NominalTrajectory LoadNominal(const RunContext& ctx) {
  const fs::path path = ctx.out_dir / "nominal.csv";
  if (!fs::exists(path)) throw InputError("nominal.csv: not found in " + ctx.out_dir.string() + " (run `rcvs nominal` first)");
  return guidance::NominalFromCsv(ParseCsv(ReadFile(path, "nominal.csv"), path.string()), path.string());
}

errormodel::ErrorProfile LoadErrorProfile(const RunContext& ctx, const guidance::NominalTrajectory& nominal) {
  const std::string mode = ctx.scenario.synthesis.error_model;
  const fs::path learned = ctx.out_dir / "error_model.json";
  if (mode == "learned" || (mode == "auto" && fs::exists(learned))) {
    if (!fs::exists(learned)) {
      throw InputError("synthesis.error_model: \"learned\" needs " + learned.string() + " (run `rcvs errmodel`)");
    }
    errormodel::ErrorProfile p = errormodel::ErrorModelFromJson(ReadJsonFile(learned, "errmodel"), learned.string());
    if (std::abs(p.r - ctx.scenario.scaling.safe_set_radius) > 1e-12 * std::max(1.0, p.r)) {
      throw InputError(learned.string() + ": r = " + FormatFull(p.r) + " differs from scaling.safe_set_radius = " +
                       FormatFull(ctx.scenario.scaling.safe_set_radius) + " (the error model and the LMIs must use the same safe set)");
    }
    return p;
  }
  return errormodel::SyntheticErrorProfile(ctx.scenario, nominal);
}

StageRunner MakeStageRunner() {
  StageRunner r;
  r.Add({"nominal",
         {"orbit", "relative_orbit", "ego", "camera", "horizon", "constraints", "initial", "guidance", "controller"},
         {},
         {"nominal.csv"},
         RunNominalStage});
  r.Add({"dataset",
         {"orbit", "relative_orbit", "target", "ego", "camera", "horizon", "constraints", "initial", "guidance",
          "controller", "render", "dataset", "scaling", "seeds"},
         {"nominal"},
         {"dataset/S0/labels.csv", "dataset/S1/labels.csv", "dataset/S2/labels.csv"},
         RunDatasetStage});
  r.Add({"train", {"camera", "render", "train", "seeds"}, {"dataset"}, {"model.rcvsnet", "training_curve.csv"},
         RunTrainStage});
  // [horizon] and [verify]: the calibration counts the in-loop measurements per vision run as
  // horizon.duration_s × verify.vision_rate_hz (error_model.json's calibration.per_run_bound).
  StageDef errmodel{"errmodel",
                    {"orbit", "relative_orbit", "target", "ego", "camera", "horizon", "gyro", "errmodel", "scaling",
                     "verify", "seeds"},
                    {"nominal", "dataset", "train"},
                    {"error_model.json", "error_samples.csv"},
                    RunErrmodelStage};
  errmodel.code_version = "3";  // kStageCodeVersions
  r.Add(errmodel);
  StageDef synthesize{"synthesize",
                      {"orbit", "relative_orbit", "ego", "camera", "horizon", "constraints", "initial", "guidance",
                       "scaling", "synthesis", "synthetic_error", "seeds"},
                      {"nominal", "errmodel"},
                      {"funnel.json", "funnel_uniform.json", "gains.csv", "gains.json"},
                      [](const RunContext& ctx) { return RunSynthesizeStage(ctx); }};
  // 2: γ is the rigorous remainder bound (docs/theory.md § Rigorous γ); 3: the funnel covers the
  // sampled-data hold (§ Sampled-data feedback); 4: gains.csv carries A and B for the prediction
  // between frames (docs/export.md); 5: the error channels' basis change bounded for every t
  // (docs/theory.md § Per-channel error model).
  synthesize.code_version = "5";  // kStageCodeVersions
  r.Add(synthesize);
  StageDef verify{"verify",
                  {"orbit", "relative_orbit", "ego", "camera", "horizon", "constraints", "initial", "guidance", "scaling",
                   "synthesis", "synthetic_error", "verify", "seeds"},
                  {"nominal", "errmodel", "synthesize"},
                  {"verify.json", "mc_trajectories.csv"},
                  RunVerifyStage,
                  // Vision in the loop renders images and runs the CNN of the train stage; [controller]: the
                  // uncertified tracking law flown on the same estimates beside the certified one.
                  {{[](const Scenario& s) { return s.verify.vision_runs > 0; }, {"target", "render", "gyro", "controller"},
                    {"train"}}}};
  // 2: the rate limit and the field of view proved for every t (docs/theory.md § State limits for every t).
  verify.code_version = "2";  // kStageCodeVersions
  r.Add(verify);
  r.Add({"report",
         {"orbit", "relative_orbit", "target", "ego", "camera", "horizon", "constraints", "render", "scaling",
          "synthesis", "synthetic_error", "seeds"},
         {"nominal", "errmodel", "synthesize", "verify"},
         report::ReportArtifacts(),
         RunReportStage});
  return r;
}

}  // namespace rcvs::pipeline
