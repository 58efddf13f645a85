// rcvs train: the pose CNN on S0 (docs/perception.md) → model.rcvsnet + training_curve.csv.
#include <cstdio>
#include <filesystem>

#include "pipeline/pipeline.h"
#include "core/error.h"
#include "core/io.h"
#include "core/log.h"
#include "core/seeds.h"
#include "dynamics/mrp.h"
#include "perception/dataset.h"
#include "perception/pose_net.h"
#include "render/sensor.h"

namespace rcvs::pipeline {

namespace fs = std::filesystem;

int RunTrainStage(const RunContext& ctx) {
  Stopwatch clock;
  const fs::path root = ctx.out_dir / "dataset";
  const perception::Dataset s0 = perception::LoadDataset(root, perception::Split::kS0);
  const std::vector<render::Image> images = perception::LoadDatasetImages(root, s0, ctx.scenario.camera, ctx.threads);
  std::vector<const render::Image*> ptrs;
  std::vector<perception::RelativePose> labels;
  for (size_t i = 0; i < images.size(); ++i) {
    ptrs.push_back(&images[i]);
    labels.push_back({s0.samples[i].r_TB_C, dynamics::MrpToDcm(s0.samples[i].sigma_CT)});
  }
  spdlog::info("train: {} S0 images loaded in {:.2f} s", images.size(), clock.Seconds());

  const TrainConfig& tc = ctx.scenario.train;
  perception::TrainOptions to = perception::TrainOptions::FromConfig(tc);
  to.seed = StageSeed(ctx.scenario.seeds.base, "train");
  to.sensor = render::SensorModel::FromConfig(ctx.scenario.render);
  Progress progress("train", tc.epochs);
  to.on_epoch = [&](const perception::EpochStats& e) {
    if (!ctx.quiet) progress.Update(e.epoch);
    spdlog::info("train: epoch {:3d}  loss {:.4f}  val {:.4f} (position {:.4f}, attitude {:.4f})  lr {:.2e}  {:.1f} s{}",
                 e.epoch, e.train_loss, e.val_loss, e.val_position_loss, e.val_rotation_loss, e.learning_rate,
                 e.seconds, e.best ? "  best" : "");
  };
  std::vector<perception::EpochStats> curve;
  const perception::PoseNet net = perception::PoseNet::Train(ptrs, labels, perception::PoseNetOptions{}, to, &curve);
  if (!ctx.quiet) progress.Finish();
  net.Save(ctx.out_dir / "model.rcvsnet");
  CsvTable table;
  table.header = {"epoch", "train_loss", "val_loss", "val_position_loss", "val_rotation_loss", "learning_rate",
                  "seconds", "best"};
  for (const auto& e : curve) {
    table.rows.push_back({static_cast<double>(e.epoch), e.train_loss, e.val_loss, e.val_position_loss,
                          e.val_rotation_loss, e.learning_rate, e.seconds, e.best ? 1.0 : 0.0});
  }
  WriteFileAtomic(ctx.out_dir / "training_curve.csv", [&](std::ostream& os) { WriteCsv(os, table); });
  double best = 0.0;
  for (const auto& e : curve)
    if (e.best) best = e.val_loss;
  spdlog::info("train: {} epochs, best validation loss {:.4f}, model written in {:.1f} s ({} shards on {} workers, {} "
               "kernels)",
               curve.size(), best, clock.Seconds(), tc.shards, tc.threads, perception::KernelsInEffect());
  if (!ctx.quiet) {
    std::printf("train: %zu epochs on %zu S0 images, best validation loss %.4f, %.1f s -> %s\n", curve.size(),
                images.size(), best, clock.Seconds(), (ctx.out_dir / "model.rcvsnet").c_str());
  }
  return 0;
}

}  // namespace rcvs::pipeline
