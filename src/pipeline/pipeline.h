// The pipeline: one function per stage (its inputs, outputs, acceptance policy and printed
// summary), the stage registry the runner uses, and the headline numbers of a run directory.
// The CLI (`app/`), the Python module and `rcvs sweep` call these; none of them holds stage logic.
//
// Data flow (one way): nominal → dataset → train → errmodel → synthesize → verify → report.
// Every stage reads its scenario sections and the artifacts of the stages before it from
// RunContext::out_dir and writes its own artifacts there atomically (temporary name, rename).
// Status: 0 when the stage's acceptance checks passed, 1 for a failed run; bad input throws
// InputError (the CLI's exit status 2).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/stage_runner.h"
#include "errormodel/error_profile.h"
#include "guidance/nominal.h"
#include "sdp/solver.h"

namespace rcvs::pipeline {

/// nominal.csv of the run directory (InputError if absent or malformed).
guidance::NominalTrajectory LoadNominal(const RunContext& ctx);

/// The perception error profile the synthesis and verification use: the learned
/// error_model.json (synthesis.error_model = "learned", or "auto" when the file exists) or the
/// synthetic profile of [synthetic_error].  InputError naming the file when it is unusable.
errormodel::ErrorProfile LoadErrorProfile(const RunContext& ctx, const guidance::NominalTrajectory& nominal);

/// The SDP solver options of the synthesis; verification re-solves Q_max with the same.
sdp::SolverOptions SolverOptionsFor(const RunContext& ctx);

struct SynthesizeOptions {
  std::string export_sdpa_dir;  ///< non-empty: also write the first Q-problem (SDPA sparse format) there
};

int RunNominalStage(const RunContext& ctx);
int RunDatasetStage(const RunContext& ctx);
int RunTrainStage(const RunContext& ctx);
int RunErrmodelStage(const RunContext& ctx);
int RunSynthesizeStage(const RunContext& ctx, const SynthesizeOptions& options);
inline int RunSynthesizeStage(const RunContext& ctx) { return RunSynthesizeStage(ctx, SynthesizeOptions{}); }
int RunVerifyStage(const RunContext& ctx);
int RunReportStage(const RunContext& ctx);

/// `rcvs render`: one image at time t on the nominal trajectory (the run directory's
/// nominal.csv, else a fresh simulation), written as a PNG.  Not a stage: it writes no artifact
/// the others read.
struct RenderImageRequest {
  double t = 0.0;            ///< [s] time on the nominal trajectory
  std::string out_png;       ///< PNG path (empty: <out>/render.png)
  int spp = 0;               ///< [-] samples per pixel (0: render.samples_per_pixel)
  std::vector<double> sun_N; ///< sun direction in N (empty: render.sun_direction_N)
  bool no_noise = false;     ///< noiseless sensor (the mean signal)
};
int RenderImage(const RunContext& ctx, const RenderImageRequest& request);

/// Runner.Run(name, ctx) on every rank of ctx.job (null or one rank: Run alone).  Rank 0 decides
/// whether the stage is current and tells the others; if it is not, every rank runs the stage
/// body (which shares its work over the ranks) and rank 0 alone writes the artifacts and the stamp.
StageOutcome RunStageOnJob(const StageRunner& runner, const std::string& name, const RunContext& ctx);

/// All stages in data-flow order, with the scenario sections and upstream stages each reads.
StageRunner MakeStageRunner();

/// The headline numbers of a run directory, read back from its artifacts (so a cached stage
/// reports too): perception, funnel, certificate and campaigns.  Keys absent when the artifact is.
nlohmann::json RunSummary(const std::filesystem::path& run_dir);

/// The headline numbers of one stage, read back from its artifacts in ctx.out_dir (so a cached
/// stage reports too): nominal — SummarizeNominal of nominal.csv; dataset — images and stamps per
/// split; train — epochs and best validation loss; errmodel, synthesize, verify — their parts of
/// RunSummary; report — the page.  The Python module returns it from each stage function.
/// InputError for an unknown stage or a missing or malformed artifact.
nlohmann::json StageSummary(const std::string& stage, const RunContext& ctx);

/// RunSummary as the few lines `rcvs run` prints after its time table.
void PrintRunSummary(const std::filesystem::path& run_dir);

}  // namespace rcvs::pipeline
