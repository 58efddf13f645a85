#include "verify/vision.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <string>

#include "core/error.h"
#include "core/log.h"
#include "dynamics/hcw.h"
#include "dynamics/mrp.h"
#include "dynamics/truth.h"
#include "perception/perception_map.h"
#include "render/renderer.h"
#include "render/sensor.h"
#include "verify/internal/closed_loop.h"

namespace rcvs {

namespace {
constexpr std::uint64_t kSeedMask = (std::uint64_t{1} << 53) - 1;  // exact in a double, as the dataset's
constexpr std::uint64_t kGyroStream = 0x6E1505ull;
}  // namespace

std::uint64_t VisionNoiseSeed(std::uint64_t seed, int run, long step) {
  return (render::HashCounter(seed, static_cast<std::uint64_t>(run), static_cast<std::uint64_t>(step)) & kSeedMask) | 1u;
}

VisionMeasurement MakeCameraMeasurement(const Scenario& s, const perception::PerceptionMap& map, int threads,
                                        std::uint64_t seed, CameraMeasurementTimes* times) {
  // One image per worker at a time, as the dataset renders (results do not depend on threads).
  const render::RenderOptions ro = render::RenderOptions::FromScenario(s, 1);
  if (auto err = ro.Validate()) throw InputError("render: " + *err);
  auto renderer = std::make_shared<const render::Renderer>(s, ro);
  const HcwPassiveOrbit orbit = MakeHcwOrbit(s);
  const GyroConfig gyro = s.gyro;
  return [renderer, orbit, gyro, &map, threads, seed, times](const std::vector<VisionFrame>& frames) {
    Stopwatch render_clock;
    const int n = static_cast<int>(frames.size());
    std::vector<render::Image> images(n);
    std::vector<const render::Image*> ptrs(n);
    std::vector<double> t(n);
    std::vector<Vec3> omega_meas(n), sigma_ref(n);
    std::vector<std::string> errors(n);
    ParallelFor(n, threads, [&](int i) {
      const VisionFrame& f = frames[i];
      try {
        render::RenderPose pose;
        pose.t = f.t;
        pose.sigma_BN = f.x.head<3>();  // the camera looks from the TRUE attitude (C = B)
        pose.r_BT_H = orbit.Position(f.t);
        pose.noise_seed = VisionNoiseSeed(seed, f.run, f.step);
        pose.omega_BN_B = f.x.tail<3>();  // motion blur at the true rate (render.exposure_time_s)
        images[i] = renderer->Render(pose);
      } catch (const std::exception& e) {
        errors[i] = e.what();
      }
    });
    const double render_s = render_clock.Seconds();
    for (int i = 0; i < n; ++i) {
      if (!errors[i].empty()) throw RunError("verify: vision: rendering failed: " + errors[i]);
      const VisionFrame& f = frames[i];
      ptrs[i] = &images[i];
      t[i] = f.t;
      omega_meas[i] = perception::GyroMeasurement(gyro, f.x.tail<3>(), render::HashCounter(seed, kGyroStream, f.run),
                                                  static_cast<std::uint64_t>(f.step));
      sigma_ref[i] = f.sigma_ref;
    }
    Stopwatch cnn_clock;
    std::vector<Vec6> x_hat = map.MeasureBatch(ptrs, t, omega_meas, sigma_ref);
    if (times) {
      times->images += n;
      times->render_s += render_s;
      times->cnn_s += cnn_clock.Seconds();
    }
    return x_hat;
  };
}

MonteCarloResult RunVisionMonteCarlo(const FunnelProblem& p, const QProblemSolution& sol, const std::vector<Mat3>& R_max,
                                     const MonteCarloOptions& opt, const VisionMeasurement& measure) {
  Stopwatch clock;
  const internal::ClosedLoop loop(p, sol, R_max, opt);
  const Mat6 D = p.D();
  std::vector<internal::LoopRun> runs;
  for (int r = 0; r < opt.runs; ++r) {
    std::mt19937_64 rng = loop.RunRng(r);
    runs.push_back(loop.Start(r, rng));
  }
  struct RunErrors {
    long above = 0;  // measurements with ‖ẽ‖ above the bound
    double max_ratio = 0.0;
  };
  std::vector<RunErrors> run_errors(opt.runs);
  PerceptionErrorStats pe;
  std::vector<double> attitude_deg;
  long within = 0;
  Progress progress("verify: vision in the loop", loop.steps() * static_cast<std::int64_t>(opt.runs));
  std::vector<internal::LoopStep> steps(opt.runs);
  std::vector<VisionFrame> frames(opt.runs);
  for (long k = 0;; ++k) {
    for (int r = 0; r < opt.runs; ++r) {
      steps[r] = loop.Observe(&runs[r], k);
      frames[r] = {r, k, steps[r].t, runs[r].x, steps[r].xbar.head<3>()};
    }
    if (opt.runs == 0 || steps[0].last) break;
    Stopwatch measure_clock;
    const std::vector<Vec6> x_hat = measure(frames);
    pe.seconds += measure_clock.Seconds();
    if (x_hat.size() != frames.size()) {
      throw RunError("verify: vision: the measurement returned " + std::to_string(x_hat.size()) + " estimates for " +
                     std::to_string(frames.size()) + " frames");
    }
    for (int r = 0; r < opt.runs; ++r) {
      const internal::LoopStep& st = steps[r];
      const Vec6 y_s = D * (x_hat[r] - st.xbar);  // ỹ = D (x̂ − x̄(t)) = η̃ + ẽ
      // The measured perception error against the funnel's error model.
      const Vec6 e_s = D * (x_hat[r] - runs[r].x);
      const double bound = p.intervals()[st.interval].s * st.eta_s.norm() + p.intervals()[st.interval].l;
      const double err = e_s.norm();
      const double ratio = bound > 0.0 ? err / bound : (err > 0.0 ? INFINITY : 0.0);
      ++pe.measurements;
      pe.max_error_scaled = std::max(pe.max_error_scaled, err);
      if (!(ratio <= pe.max_error_over_bound)) {
        pe.max_error_over_bound = ratio;
        pe.t_max_over_bound = st.t;
        pe.run_max_over_bound = r;
      }
      if (err <= bound) {
        ++within;
      } else {
        ++run_errors[r].above;
      }
      run_errors[r].max_ratio = std::max(run_errors[r].max_ratio, ratio);
      const double att_deg =
          perception::RotationAngleBetween(MrpToDcm(x_hat[r].head<3>()), MrpToDcm(runs[r].x.head<3>())) * 180.0 / M_PI;
      attitude_deg.push_back(std::isfinite(att_deg) ? att_deg : INFINITY);  // a NaN estimate sorts last
      pe.rate_error_max_rad_s = std::max(pe.rate_error_max_rad_s, (x_hat[r].tail<3>() - runs[r].x.tail<3>()).norm());
      loop.Apply(&runs[r], st, y_s);
    }
    progress.Update((k + 1) * static_cast<std::int64_t>(opt.runs));
  }
  progress.Finish();
  for (auto& run : runs) {
    loop.Finish(&run);
    const RunErrors& re = run_errors[run.index];
    if (!run.why.empty()) {
      run.why += "; perception error above the error model's bound at " + std::to_string(re.above) + " of " +
                 std::to_string(loop.steps()) + " steps (max |De| / (s|D eta| + l) = " + std::to_string(re.max_ratio) + ")";
    }
  }
  MonteCarloResult out = loop.Summarize("vision", &runs);
  if (pe.measurements > 0) {
    pe.fraction_within_bound = static_cast<double>(within) / static_cast<double>(pe.measurements);
    std::sort(attitude_deg.begin(), attitude_deg.end());
    const size_t n = attitude_deg.size();
    pe.attitude_error_median_deg = attitude_deg[n / 2];
    pe.attitude_error_p95_deg = attitude_deg[std::min(n - 1, static_cast<size_t>(0.95 * n))];
    pe.attitude_error_max_deg = attitude_deg.back();
  }
  out.perception = pe;
  out.seconds = clock.Seconds();
  return out;
}

}  // namespace rcvs
