// Renderer throughput: images/s at 64², 128², 256² pixels, 1 and 4 samples per pixel,
// 1 and 2 threads.  Scene: the satellite at 12 m, sunlit, Earth below the horizon, sensor noise.
// BM_MeshVsProcedural: the example mesh (scenarios/meshes/satellite.obj, read through assimp)
// against the procedural satellite it was exported from, 128², 4 spp, 2 threads, alternating
// in one process so that both see the same machine load; counter mesh_over_procedural is the
// ratio of their images/s.
// Run: build/<preset>/bench/render_bench --benchmark_filter=Render
#include <benchmark/benchmark.h>

#include <chrono>
#include <string>

#include "core/scenario.h"
#include "dynamics/mrp.h"
#include "dynamics/truth.h"
#include "render/renderer.h"

namespace {

using rcvs::Mat3;
using rcvs::Vec3;

void BM_Render(benchmark::State& state) {
  rcvs::Scenario s = rcvs::DefaultScenario();
  s.camera.width_px = s.camera.height_px = static_cast<int>(state.range(0));
  rcvs::render::RenderOptions o;
  o.samples_per_pixel = static_cast<int>(state.range(1));
  o.threads = static_cast<int>(state.range(2));
  const Mat3 dcm_HN = rcvs::dynamics::CircularHillDcm(s.orbit, 0.0);
  o.sunHat_N = dcm_HN.transpose() * Vec3(0.5, -1.0, 0.3).normalized();
  const rcvs::render::Renderer r(s, o);
  const Vec3 r_BT_H(0.0, -12.0, 1.0);
  const Vec3 x = (-r_BT_H).normalized(), y = Vec3(0, 0, 1).cross(x).normalized(), z = x.cross(y);
  Mat3 dcm_BH;
  dcm_BH << x.transpose(), y.transpose(), z.transpose();
  const rcvs::render::RenderPose pose{0.0, rcvs::dynamics::DcmToMrp(dcm_BH * dcm_HN), r_BT_H};
  for (auto _ : state) {
    auto img = r.Render(pose);
    benchmark::DoNotOptimize(img.data.data());
  }
  state.counters["images_per_s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
void BM_MeshVsProcedural(benchmark::State& state) {
  const rcvs::Scenario s = rcvs::DefaultScenario();
  rcvs::render::RenderOptions procedural = rcvs::render::RenderOptions::FromScenario(s, 2);
  rcvs::render::RenderOptions mesh = procedural;
  mesh.target = rcvs::render::TargetModel::kMesh;
  mesh.mesh_path = std::string(RCVS_SOURCE_DIR) + "/scenarios/meshes/satellite.obj";
  const rcvs::render::Renderer rp(s, procedural), rm(s, mesh);
  const Mat3 dcm_HN = rcvs::dynamics::CircularHillDcm(s.orbit, 0.0);
  const Vec3 r_BT_H(0.0, -12.0, 1.0);
  const Vec3 x = (-r_BT_H).normalized(), y = Vec3(0, 0, 1).cross(x).normalized(), z = x.cross(y);
  Mat3 dcm_BH;
  dcm_BH << x.transpose(), y.transpose(), z.transpose();
  const rcvs::render::RenderPose pose{0.0, rcvs::dynamics::DcmToMrp(dcm_BH * dcm_HN), r_BT_H};
  using Clock = std::chrono::steady_clock;
  double t_mesh = 0.0, t_proc = 0.0;
  for (auto _ : state) {
    const auto t0 = Clock::now();
    auto a = rp.Render(pose);
    const auto t1 = Clock::now();
    auto b = rm.Render(pose);
    const auto t2 = Clock::now();
    benchmark::DoNotOptimize(a.data.data());
    benchmark::DoNotOptimize(b.data.data());
    t_proc += std::chrono::duration<double>(t1 - t0).count();
    t_mesh += std::chrono::duration<double>(t2 - t1).count();
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["procedural_images_per_s"] = n / t_proc;
  state.counters["mesh_images_per_s"] = n / t_mesh;
  state.counters["mesh_over_procedural"] = t_proc / t_mesh;
}
BENCHMARK(BM_MeshVsProcedural)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(3.0);

BENCHMARK(BM_Render)
    ->ArgNames({"px", "spp", "threads"})
    ->ArgsProduct({{64, 128, 256}, {1, 4}, {1, 2}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace
