// Throughput of the vision loop's measurement (render + CNN + TRIAD), frames/s on 2 threads, on
// the default scenario's trained model at the poses the vision campaign flies: 50 runs and their
// baseline (100 frames per control step) near the nominal (MRP deviations of ~0.01, rates of
// ~1e-3 rad/s), at 10 control steps spread over the 50-s flight.
//
// The model: RCVS_BENCH_MODEL=<run>/model.rcvsnet (default: runs/default/model.rcvsnet under the
// source tree, written by `rcvs run`); the benchmarks are skipped without it.
//
// BM_VisionLoop alternates, step by step in one process (so both see the same machine load):
//   today  — main's path at dd4839c: each group of 16 frames rendered on the workers, then its
//            CNN batch on the calling thread, group after group (re-implemented here from
//            main's MakeCameraMeasurement and MeasureGroups; it runs on this build's renderer);
//   new    — MakeCameraMeasurement with the whole step: the workers render and, as each batch's
//            last image is done, run its CNN, across the step's groups.
// Both give the same estimates bit for bit (checked on every step; the benchmark fails if not).
// Counters: frames/s of each, their ratio, and the new path's CPU time per frame in rendering
// and in the CNN + TRIAD (ms; the split holds under load, where wall time does not).
// BM_Cnn: the CNN + TRIAD alone on one thread, batches of 16, 32, 64 frames (the group size).
// Run: build/release/bench/vision_loop_bench
#include <benchmark/benchmark.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "core/hash.h"
#include "core/parallel.h"
#include "core/scenario.h"
#include "dynamics/hcw.h"
#include "dynamics/truth.h"
#include "guidance/nominal.h"
#include "perception/perception_map.h"
#include "render/renderer.h"
#include "verify/vision.h"

namespace {

using rcvs::Vec3;
using rcvs::Vec6;
using rcvs::verify::VisionFrame;

constexpr int kThreads = 2;
constexpr int kRuns = 50;
constexpr int kGroup = 16;  // main's kVisionGroup

std::string ModelPath() {
  const char* env = std::getenv("RCVS_BENCH_MODEL");
  return env != nullptr ? env : std::string(RCVS_SOURCE_DIR) + "/runs/default/model.rcvsnet";
}

struct Setup {
  rcvs::Scenario scenario = rcvs::DefaultScenario();
  std::unique_ptr<rcvs::perception::PerceptionMap> map;
  std::vector<std::vector<VisionFrame>> steps;  // 100 frames each
  std::string error;

  Setup() {
    if (!std::filesystem::exists(ModelPath())) {
      error = "no model at " + ModelPath() + " (set RCVS_BENCH_MODEL)";
      return;
    }
    map = std::make_unique<rcvs::perception::PerceptionMap>(
        scenario, rcvs::perception::PoseNet::Load(ModelPath(), scenario.camera.width_px, scenario.camera.height_px));
    const rcvs::guidance::NominalTrajectory nominal = rcvs::guidance::SimulateNominal(scenario);
    const rcvs::guidance::NominalInterpolator nom(nominal, scenario.ego.inertia_kg_m2);
    std::mt19937_64 rng(7);
    std::normal_distribution<double> N(0.0, 1.0);
    for (int j = 0; j < 10; ++j) {
      const long k = 12 + 25 * j;  // control steps at 5 Hz over the 50-s flight
      const double t = k / 5.0;
      const Vec6 xbar = nom.State(t);
      std::vector<VisionFrame> frames;
      for (int set = 0; set < 2; ++set)
        for (int r = 0; r < kRuns; ++r) {
          Vec6 x = xbar;
          x.head<3>() += 0.01 * Vec3(N(rng), N(rng), N(rng));
          x.tail<3>() += 1e-3 * Vec3(N(rng), N(rng), N(rng));
          frames.push_back({r, k, t, x, xbar.head<3>()});
        }
      steps.push_back(frames);
    }
  }
};

Setup& TheSetup() {
  static Setup s;
  return s;
}

double ProcessCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// main's measurement at dd4839c: groups of 16, each rendered on the workers, then its CNN batch
// on this thread (MakeCameraMeasurement's body, MeasureGroups' loop on one rank).
std::vector<Vec6> TodaysPath(const rcvs::Scenario& s, const rcvs::render::Renderer& renderer,
                             const rcvs::perception::PerceptionMap& map, std::uint64_t seed,
                             const std::vector<VisionFrame>& frames, double* render_s, double* cnn_s) {
  const rcvs::dynamics::HcwPassiveOrbit orbit = rcvs::dynamics::MakeHcwOrbit(s);
  constexpr std::uint64_t kGyroStream = 0x6E1505ull;  // vision.cc's
  std::vector<Vec6> out;
  using Clock = std::chrono::steady_clock;
  for (size_t b0 = 0; b0 < frames.size(); b0 += kGroup) {
    const size_t b1 = std::min(frames.size(), b0 + kGroup);
    const int n = static_cast<int>(b1 - b0);
    std::vector<rcvs::render::Image> images(n);
    const auto t0 = Clock::now();
    rcvs::ParallelFor(n, kThreads, [&](int i) {
      const VisionFrame& f = frames[b0 + i];
      rcvs::render::RenderPose pose;
      pose.t = f.t;
      pose.sigma_BN = f.x.head<3>();
      pose.r_BT_H = orbit.Position(f.t);
      pose.noise_seed = rcvs::verify::VisionNoiseSeed(seed, f.run, f.step);
      pose.omega_BN_B = f.x.tail<3>();
      images[i] = renderer.Render(pose);
    });
    const auto t1 = Clock::now();
    std::vector<const rcvs::render::Image*> ptrs;
    std::vector<double> t;
    std::vector<Vec3> omega, sigma_ref;
    for (int i = 0; i < n; ++i) {
      const VisionFrame& f = frames[b0 + i];
      ptrs.push_back(&images[i]);
      t.push_back(f.t);
      omega.push_back(rcvs::perception::GyroMeasurement(s.gyro, f.x.tail<3>(), rcvs::HashCounter(seed, kGyroStream, f.run),
                                                        static_cast<std::uint64_t>(f.step)));
      sigma_ref.push_back(f.sigma_ref);
    }
    const std::vector<Vec6> est = map.MeasureBatch(ptrs, t, omega, sigma_ref);
    out.insert(out.end(), est.begin(), est.end());
    *render_s += std::chrono::duration<double>(t1 - t0).count();
    *cnn_s += std::chrono::duration<double>(Clock::now() - t1).count();
  }
  return out;
}

void BM_VisionLoop(benchmark::State& state) {
  Setup& su = TheSetup();
  if (!su.error.empty()) {
    state.SkipWithError(su.error.c_str());
    return;
  }
  const std::uint64_t seed = 12345;
  rcvs::verify::CameraMeasurementTimes times;
  const rcvs::verify::VisionMeasurement camera =
      rcvs::verify::MakeCameraMeasurement(su.scenario, *su.map, kThreads, seed, &times);
  const rcvs::render::Renderer renderer(su.scenario, rcvs::render::RenderOptions::FromScenario(su.scenario, 1));
  using Clock = std::chrono::steady_clock;
  double t_new = 0.0, t_today = 0.0, cpu_new = 0.0, cpu_today = 0.0, today_render = 0.0, today_cnn = 0.0;
  long frames = 0;
  size_t j = 0;
  for (auto _ : state) {
    const std::vector<VisionFrame>& step = su.steps[j++ % su.steps.size()];
    const double c0 = ProcessCpuSeconds();
    const auto t0 = Clock::now();
    const std::vector<Vec6> a = camera(step);
    const auto t1 = Clock::now();
    const double c1 = ProcessCpuSeconds();
    const std::vector<Vec6> b = TodaysPath(su.scenario, renderer, *su.map, seed, step, &today_render, &today_cnn);
    const auto t2 = Clock::now();
    cpu_today += ProcessCpuSeconds() - c1;
    cpu_new += c1 - c0;
    t_new += std::chrono::duration<double>(t1 - t0).count();
    t_today += std::chrono::duration<double>(t2 - t1).count();
    frames += static_cast<long>(step.size());
    for (size_t i = 0; i < a.size(); ++i) {
      if (a[i] != b[i]) {
        state.SkipWithError("the new path's estimate differs from today's");
        return;
      }
    }
  }
  const double n = static_cast<double>(frames);
  state.counters["new_frames_per_s"] = n / t_new;
  state.counters["today_frames_per_s"] = n / t_today;
  state.counters["new_over_today"] = t_today / t_new;
  state.counters["new_cpu_ms_per_frame"] = 1e3 * cpu_new / n;
  state.counters["today_cpu_ms_per_frame"] = 1e3 * cpu_today / n;
  state.counters["new_render_cpu_ms_per_frame"] = 1e3 * times.render_s / n;
  state.counters["new_cnn_cpu_ms_per_frame"] = 1e3 * times.cnn_s / n;
  state.counters["today_render_wall_ms_per_frame"] = 1e3 * today_render / n;
  state.counters["today_cnn_wall_ms_per_frame"] = 1e3 * today_cnn / n;
}
BENCHMARK(BM_VisionLoop)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(20);

// The CNN + TRIAD alone, one thread, in batches of state.range(0) frames of the step's images.
void BM_Cnn(benchmark::State& state) {
  Setup& su = TheSetup();
  if (!su.error.empty()) {
    state.SkipWithError(su.error.c_str());
    return;
  }
  const int batch = static_cast<int>(state.range(0));
  const rcvs::render::Renderer renderer(su.scenario, rcvs::render::RenderOptions::FromScenario(su.scenario, kThreads));
  const rcvs::dynamics::HcwPassiveOrbit orbit = rcvs::dynamics::MakeHcwOrbit(su.scenario);
  std::vector<rcvs::render::Image> images;
  std::vector<double> t;
  std::vector<Vec3> omega, sigma_ref;
  for (const VisionFrame& f : su.steps[3]) {
    rcvs::render::RenderPose pose;
    pose.t = f.t;
    pose.sigma_BN = f.x.head<3>();
    pose.r_BT_H = orbit.Position(f.t);
    pose.noise_seed = 1 + f.run;
    images.push_back(renderer.Render(pose));
    t.push_back(f.t);
    omega.push_back(f.x.tail<3>());
    sigma_ref.push_back(f.sigma_ref);
  }
  const int n = 64;  // frames per iteration: a multiple of every batch size
  long frames = 0;
  for (auto _ : state) {
    for (int b0 = 0; b0 < n; b0 += batch) {
      std::vector<const rcvs::render::Image*> ptrs;
      for (int i = b0; i < b0 + batch; ++i) ptrs.push_back(&images[i]);
      const std::vector<double> tb(t.begin() + b0, t.begin() + b0 + batch);
      const std::vector<Vec3> ob(omega.begin() + b0, omega.begin() + b0 + batch);
      const std::vector<Vec3> sb(sigma_ref.begin() + b0, sigma_ref.begin() + b0 + batch);
      benchmark::DoNotOptimize(su.map->MeasureBatch(ptrs, tb, ob, sb));
    }
    frames += n;
  }
  state.counters["frames_per_s"] = benchmark::Counter(static_cast<double>(frames), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_Cnn)->ArgName("batch")->Arg(16)->Arg(32)->Arg(64)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);

// The renderer alone on kThreads workers, one image each (as the vision loop renders).
void BM_RenderStep(benchmark::State& state) {
  Setup& su = TheSetup();
  const rcvs::render::Renderer renderer(su.scenario, rcvs::render::RenderOptions::FromScenario(su.scenario, 1));
  const rcvs::dynamics::HcwPassiveOrbit orbit = rcvs::dynamics::MakeHcwOrbit(su.scenario);
  if (su.steps.empty()) {
    state.SkipWithError(su.error.c_str());
    return;
  }
  long frames = 0;
  size_t j = 0;
  for (auto _ : state) {
    const std::vector<VisionFrame>& step = su.steps[j++ % su.steps.size()];
    rcvs::ParallelFor(static_cast<int>(step.size()), kThreads, [&](int i) {
      rcvs::render::RenderPose pose;
      pose.t = step[i].t;
      pose.sigma_BN = step[i].x.head<3>();
      pose.r_BT_H = orbit.Position(step[i].t);
      pose.noise_seed = 1 + step[i].run;
      benchmark::DoNotOptimize(renderer.Render(pose).data.data());
    });
    frames += static_cast<long>(step.size());
  }
  state.counters["images_per_s"] = benchmark::Counter(static_cast<double>(frames), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_RenderStep)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(3.0);

}  // namespace
