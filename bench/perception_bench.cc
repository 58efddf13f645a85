// Pose-CNN speed: inference latency at batch 1 (goal ≤ 2 ms/image) and per image at
// batch 16 and 64, for 1 and 2 workers (whole chunks or gradient shards each), and training throughput (images/s over one epoch) at the
// default network options on 128×128 images.  Latency does not depend on the weights, so the
// network is trained for one epoch on synthetic images (a bright disc on a noisy background).
// ms per image = 1000 / images_per_s.  Run: build/release/bench/perception_bench
#include <benchmark/benchmark.h>

#include <algorithm>
#include <memory>
#include <random>
#include <vector>

#include "perception/pose_net.h"

namespace {

using rcvs::Mat3;
using rcvs::Vec3;
using rcvs::perception::PoseNet;
using rcvs::perception::RelativePose;

struct Data {
  std::vector<rcvs::render::Image> images;
  std::vector<RelativePose> labels;
  std::vector<const rcvs::render::Image*> ptrs;
};

Data MakeData(int n, int side) {
  Data d;
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> ang(-0.2, 0.2), range(20.0, 30.0);
  std::normal_distribution<double> noise(0.0, 3.0);
  for (int i = 0; i < n; ++i) {
    RelativePose l;
    const double y = ang(rng), z = ang(rng), r = range(rng);
    l.r_TB_C = r * Vec3(1.0, y, z).normalized();
    l.dcm_CT = Eigen::AngleAxisd(ang(rng), Vec3::UnitX()).toRotationMatrix();
    rcvs::render::Image im;
    im.width = im.height = side;
    im.data.resize(3 * side * side);
    const double uc = side * (0.5 + y), vc = side * (0.5 + z), rad = side * 3.0 / r;
    for (int v = 0; v < side; ++v)
      for (int u = 0; u < side; ++u) {
        const double g = ((u - uc) * (u - uc) + (v - vc) * (v - vc) < rad * rad ? 180.0 : 8.0) + noise(rng);
        for (int c = 0; c < 3; ++c) im.data[3 * (v * side + u) + c] = static_cast<std::uint8_t>(std::clamp(g, 0.0, 255.0));
      }
    d.images.push_back(std::move(im));
    d.labels.push_back(l);
  }
  for (const auto& im : d.images) d.ptrs.push_back(&im);
  return d;
}

const Data& SharedData() {
  static const Data d = MakeData(256, 128);
  return d;
}

PoseNet& SharedNet() {
  static PoseNet net = [] {
    rcvs::perception::TrainOptions o;
    o.epochs = 1;
    o.threads = 2;
    return PoseNet::Train(SharedData().ptrs, SharedData().labels, rcvs::perception::PoseNetOptions{}, o);
  }();
  return net;
}

void BM_InferBatch1(benchmark::State& state) {
  PoseNet& net = SharedNet();
  net.set_inference_threads(static_cast<int>(state.range(0)));
  const auto& img = SharedData().images[0];
  for (auto _ : state) benchmark::DoNotOptimize(net.Predict(img));
  state.counters["images_per_s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_InferBatch1)->ArgName("threads")->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

// Per image at batch 16 (the vision campaign's fixed group, verify/vision.h) and 64 (Predict's chunk).
void BM_InferBatch(benchmark::State& state) {
  PoseNet& net = SharedNet();
  net.set_inference_threads(static_cast<int>(state.range(1)));
  const auto n = static_cast<std::ptrdiff_t>(state.range(0));
  const std::vector<const rcvs::render::Image*> batch(SharedData().ptrs.begin(), SharedData().ptrs.begin() + n);
  for (auto _ : state) benchmark::DoNotOptimize(net.Predict(batch));
  state.counters["images_per_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * static_cast<double>(n), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_InferBatch)
    ->ArgNames({"batch", "threads"})
    ->Args({16, 1})
    ->Args({64, 1})
    ->Args({16, 2})
    ->Args({64, 2})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// One epoch over 256 images (230 train, 26 validation) at the default options.
void BM_TrainEpoch(benchmark::State& state) {
  rcvs::perception::TrainOptions o;
  o.epochs = 1;
  o.threads = static_cast<int>(state.range(0));
  double images = 0.0, seconds = 0.0;
  for (auto _ : state) {
    std::vector<rcvs::perception::EpochStats> curve;
    (void)PoseNet::Train(SharedData().ptrs, SharedData().labels, rcvs::perception::PoseNetOptions{}, o, &curve);
    images += 230.0;
    seconds += curve.front().seconds;
  }
  state.counters["train_images_per_s"] = images / seconds;
}
BENCHMARK(BM_TrainEpoch)->ArgName("threads")->Arg(1)->Arg(2)->Unit(benchmark::kSecond)->UseRealTime()->Iterations(2);

}  // namespace
