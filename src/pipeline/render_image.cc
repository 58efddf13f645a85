// rcvs render: one image of the target at time t on the nominal trajectory → PNG
// (docs/rendering.md).  The nominal is the run directory's nominal.csv when there is one, else
// a fresh simulation of the scenario's.
#include <algorithm>
#include <cstdio>
#include <filesystem>

#include "core/error.h"
#include "core/interp.h"
#include "core/io.h"
#include "core/log.h"
#include "guidance/nominal.h"
#include "pipeline/pipeline.h"
#include "render/renderer.h"

namespace rcvs::pipeline {

namespace fs = std::filesystem;

int RenderImage(const RunContext& ctx, const RenderImageRequest& request) {
  Stopwatch clock;
  const fs::path csv = ctx.out_dir / "nominal.csv";
  guidance::NominalTrajectory traj;
  std::string source;
  if (fs::exists(csv)) {
    traj = guidance::ReadNominalCsv(csv);
    source = csv.string();
  } else {
    traj = guidance::SimulateNominal(ctx.scenario);
    source = "a fresh nominal simulation";
  }
  if (traj.samples.size() < 2) throw InputError(source + ": fewer than two nominal samples");
  const double t0 = traj.samples.front().t, tf = traj.samples.back().t;
  if (!(request.t >= t0 && request.t <= tf)) {
    throw InputError("--t: " + FormatFull(request.t) + " s is outside the nominal trajectory [" + FormatFull(t0) + ", " +
                     FormatFull(tf) + "] s");
  }
  const guidance::NominalInterpolator interp(traj, ctx.scenario.ego.inertia_kg_m2);
  // r_BT_H: linear between the rows (rows are a fine step apart).
  size_t k = 0;
  while (k + 2 < traj.samples.size() && traj.samples[k + 1].t < request.t) ++k;
  const auto& a = traj.samples[k];
  const auto& b = traj.samples[k + 1];
  const double w = (b.t > a.t) ? std::clamp((request.t - a.t) / (b.t - a.t), 0.0, 1.0) : 0.0;

  render::RenderOptions opt = render::RenderOptions::FromScenario(ctx.scenario, ctx.threads);
  if (request.spp != 0) opt.samples_per_pixel = request.spp;
  if (request.no_noise) opt.sensor.noise = false;
  if (!request.sun_N.empty()) {
    const Vec3 s(request.sun_N[0], request.sun_N[1], request.sun_N[2]);
    if (!(s.norm() > 0.0)) throw InputError("--sun: the sun direction must not be zero");
    opt.sunHat_N = s.normalized();
  }
  if (auto err = opt.Validate()) throw InputError(*err);
  const fs::path png = request.out_png.empty() ? ctx.out_dir / "render.png" : fs::path(request.out_png);
  RequireWritableLocation("--out-png", png);  // before the render, not after it
  const render::Renderer renderer(ctx.scenario, opt);
  render::RenderPose pose;
  pose.t = request.t;
  pose.sigma_BN = interp.State(request.t).head<3>();
  pose.r_BT_H = FirstOrderHold(a.r_BT_H, b.r_BT_H, w);
  const render::Image img = renderer.Render(pose);
  if (png.has_parent_path()) fs::create_directories(png.parent_path());
  WriteFileAtomic(png, render::EncodePng(img));
  spdlog::info("render: {}x{} image at t = {} s from {} written to {} in {:.3f} s", img.width, img.height, request.t,
               source, png.string(), clock.Seconds());
  if (!ctx.quiet) {
    std::printf("rendered t = %.3f s (%dx%d, %d samples/pixel, seed %lld) -> %s\n", request.t, img.width, img.height,
                opt.samples_per_pixel, static_cast<long long>(ctx.scenario.seeds.base), png.c_str());
    std::printf("  r_BT_H = (%.3f, %.3f, %.3f) m, range %.3f m, mean gray %.2f DN\n", pose.r_BT_H.x(), pose.r_BT_H.y(),
                pose.r_BT_H.z(), pose.r_BT_H.norm(), img.MeanGray());
  }
  return 0;
}
}  // namespace rcvs::pipeline
