// rcvs dataset: the image sets S0 (training), S1 (slope samples) and S2 (held out) (docs/dataset.md),
// rendered from the nominal trajectory into <run>/dataset/<split>/ with labels.csv.
#include <cstdio>
#include <filesystem>

#include "pipeline/pipeline.h"
#include "core/error.h"
#include "core/log.h"
#include "perception/dataset.h"

namespace rcvs::pipeline {

namespace fs = std::filesystem;

int RunDatasetStage(const RunContext& ctx) {
  Stopwatch clock;
  const guidance::NominalTrajectory nominal = LoadNominal(ctx);
  const fs::path root = ctx.out_dir / "dataset";
  std::vector<perception::Dataset> sets;
  for (auto split : {perception::Split::kS0, perception::Split::kS1, perception::Split::kS2}) {
    sets.push_back(perception::PlanDataset(ctx.scenario, nominal, split));
  }
  if (ctx.force) {  // redo: forget the plans, so every image is rendered again
    for (const auto& ds : sets) fs::remove(root / std::string(perception::SplitName(ds.split)) / "plan.hash");
  }
  const perception::DatasetRenderStats st = perception::RenderDatasets(ctx.scenario, sets, root, ctx.threads, ctx.quiet);
  int out_of_view = 0;
  for (const auto& ds : sets)
    for (const auto& smp : ds.samples) out_of_view += smp.in_view ? 0 : 1;
  spdlog::info("dataset: {} images rendered, {} reused, in {:.2f} s ({:.0f} images/s) into {}", st.rendered, st.reused,
               clock.Seconds(), st.rendered / std::max(1e-9, st.seconds), root.string());
  if (!ctx.quiet) {
    std::printf("dataset (%s)\n", root.c_str());
    for (const auto& ds : sets) {
      std::printf("  %s  %6zu images at %zu stamps\n", std::string(perception::SplitName(ds.split)).c_str(),
                  ds.samples.size(), ds.stamp_times.size());
    }
    std::printf("  rendered %d, reused %d, %.1f s (%.0f images/s on %d threads)\n", st.rendered, st.reused, st.seconds,
                st.rendered / std::max(1e-9, st.seconds), ctx.threads);
    if (out_of_view > 0) std::printf("  %d samples have the target's centre outside the image\n", out_of_view);
  }
  return 0;
}

}  // namespace rcvs::pipeline
