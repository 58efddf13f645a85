// rcvs errmodel: the learned perception error model (docs/errormodel.md) from the composed map on S1 (γ, s)
// and its coverage on the held-out S2 → error_model.json.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include <nlohmann/json.hpp>

#include "pipeline/pipeline.h"
#include "core/error.h"
#include "core/io.h"
#include "core/log.h"
#include "dynamics/mrp.h"
#include "errormodel/calibration.h"
#include "errormodel/error_model.h"
#include "perception/dataset.h"
#include "perception/perception_map.h"
#include "core/stats.h"

namespace rcvs::pipeline {

namespace fs = std::filesystem;

namespace {
struct Evaluated {
  std::vector<errormodel::ErrorSample> samples;
  std::vector<double> attitude_err_deg, cnn_attitude_err_deg, direction_err_deg, range_err_m, range_err_pct;
};

Evaluated Evaluate(const RunContext& ctx, const perception::PerceptionMap& map, const perception::Dataset& ds,
                   const guidance::NominalInterpolator& nominal) {
  const fs::path root = ctx.out_dir / "dataset";
  const auto images = perception::LoadDatasetImages(root, ds, ctx.scenario.camera, ctx.threads);
  std::vector<const render::Image*> ptrs;
  std::vector<double> t;
  std::vector<Vec3> omega_meas, sigma_ref;
  for (size_t i = 0; i < images.size(); ++i) {
    const auto& smp = ds.samples[i];
    ptrs.push_back(&images[i]);
    t.push_back(smp.t);
    omega_meas.push_back(perception::GyroMeasurement(ctx.scenario.gyro, smp.omega_BN_B, smp.noise_seed, 0));
    sigma_ref.push_back(nominal.State(smp.t).head<3>());
  }
  const std::vector<perception::RelativePose> poses = map.net().Predict(ptrs);
  Vec6 D;
  D << Vec3::Constant(1.0 / ctx.scenario.scaling.sigma_scale), Vec3::Constant(1.0 / ctx.scenario.scaling.omega_scale_rad_s);
  Evaluated ev;
  for (size_t i = 0; i < images.size(); ++i) {
    const auto& smp = ds.samples[i];
    const Mat3 dcm_BN_hat = map.AttitudeFromPose(poses[i], smp.t);
    Vec6 x_hat, x;
    x_hat << perception::MrpNearest(dcm_BN_hat, sigma_ref[i]), omega_meas[i];
    x << smp.sigma_BN, smp.omega_BN_B;
    errormodel::ErrorSample es;
    es.stamp = smp.stamp;
    es.eta = smp.eta_scaled;
    es.e = D.cwiseProduct(x_hat - x);
    ev.samples.push_back(es);
    const Mat3 dcm_BN = dynamics::MrpToDcm(smp.sigma_BN);
    ev.attitude_err_deg.push_back(perception::RotationAngleBetween(dcm_BN_hat, dcm_BN) * 180.0 / M_PI);
    ev.cnn_attitude_err_deg.push_back(perception::RotationAngleBetween(poses[i].dcm_CT, dynamics::MrpToDcm(smp.sigma_CT)) * 180.0 /
                                      M_PI);
    const double cosang = std::clamp(poses[i].r_TB_C.normalized().dot(smp.r_TB_C.normalized()), -1.0, 1.0);
    ev.direction_err_deg.push_back(std::acos(cosang) * 180.0 / M_PI);
    const double dr = std::abs(poses[i].r_TB_C.norm() - smp.r_TB_C.norm());
    ev.range_err_m.push_back(dr);
    ev.range_err_pct.push_back(100.0 * dr / smp.r_TB_C.norm());
  }
  return ev;
}
}  // namespace

int RunErrmodelStage(const RunContext& ctx) {
  Stopwatch clock;
  const guidance::NominalTrajectory nominal_traj = LoadNominal(ctx);
  const guidance::NominalInterpolator nominal(nominal_traj, ctx.scenario.ego.inertia_kg_m2);
  const fs::path model = ctx.out_dir / "model.rcvsnet";
  perception::PoseNet net = perception::PoseNet::Load(model, ctx.scenario.camera.width_px, ctx.scenario.camera.height_px);
  const perception::PerceptionMap map(ctx.scenario, std::move(net));
  const fs::path root = ctx.out_dir / "dataset";
  const perception::Dataset s1 = perception::LoadDataset(root, perception::Split::kS1);
  const perception::Dataset s2 = perception::LoadDataset(root, perception::Split::kS2);
  if (s1.stamp_times != s2.stamp_times) {
    throw InputError(root.string() + ": S1 and S2 have different time stamps (re-run `rcvs dataset`)");
  }
  // Before the composed map runs on every image: can S2's size give the requested (α, δ) at all?
  errormodel::RequireAttainable(static_cast<int>(s2.samples.size()), ctx.scenario.errmodel.alpha, ctx.scenario.errmodel.delta);
  const Evaluated e1 = Evaluate(ctx, map, s1, nominal);
  const Evaluated e2 = Evaluate(ctx, map, s2, nominal);
  spdlog::info("errmodel: composed map on {} S1 + {} S2 images in {:.2f} s", e1.samples.size(), e2.samples.size(),
               clock.Seconds());

  std::vector<errormodel::ErrorSample> anchors(s1.stamp_times.size()), slope;
  for (size_t i = 0; i < e1.samples.size(); ++i) {
    if (s1.samples[i].on_nominal) {
      anchors[e1.samples[i].stamp] = e1.samples[i];
    } else {
      slope.push_back(e1.samples[i]);
    }
  }
  errormodel::ErrorModelOptions opt;
  opt.method = ctx.scenario.errmodel.method;
  opt.r = ctx.scenario.scaling.safe_set_radius;
  opt.slope_safety = ctx.scenario.errmodel.slope_safety;
  opt.envelope_weight = ctx.scenario.errmodel.envelope_weight;
  opt.slope_min_radius = 0.5;  // the Lipschitz slopes from the S1 shell [r/2, r] (docs/dataset.md)
  std::vector<Vec3> sigma_stamp;  // the channel basis T(σ̄(t)) of each stamp
  for (double ts : s1.stamp_times) sigma_stamp.push_back(nominal.State(ts).head<3>());
  errormodel::ErrorProfile profile = errormodel::BuildErrorModel(s1.stamp_times, anchors, slope, opt, sigma_stamp);
  // The S1 fit's held-out coverage (the acceptance), then the split-conformal factor from the
  // same S2 samples (docs/theory.md § Calibrated error bound): from here on S2 is the
  // calibration set, so the coverage of the published bound is in-sample.
  const errormodel::CoverageReport fit_coverage = errormodel::Coverage(profile, e2.samples);
  const auto& ec = ctx.scenario.errmodel;
  errormodel::ErrorCalibration cal = errormodel::CalibrateErrorModel(&profile, e2.samples, ec.alpha, ec.delta);
  // N as the vision loop counts it: one measurement per control step k = 0 … T·rate − 1.
  cal.vision_rate_hz = ctx.scenario.verify.vision_rate_hz;
  cal.measurements_per_run = static_cast<int>(std::lround(ctx.scenario.horizon.duration_s * cal.vision_rate_hz));
  cal.per_run_bound = errormodel::PerRunExceedanceBound(cal.measurements_per_run, cal.alpha);
  profile.calibration = cal;
  const errormodel::CoverageReport coverage = errormodel::Coverage(profile, e2.samples);
  // The other construction on the same samples, for comparison in the file and the log only.
  errormodel::ErrorModelOptions alt_opt = opt;
  alt_opt.method = opt.method == errormodel::ErrorModelMethod::kEnvelope ? errormodel::ErrorModelMethod::kLipschitz : errormodel::ErrorModelMethod::kEnvelope;
  const errormodel::ErrorProfile alt = errormodel::BuildErrorModel(s1.stamp_times, anchors, slope, alt_opt);
  const errormodel::CoverageReport alt_coverage = errormodel::Coverage(alt, e2.samples);

  errormodel::ErrorModelRecord record;
  record.profile = profile;
  record.options = opt;
  record.coverage = coverage;
  for (size_t c = 0; c < coverage.channel_covered.size(); ++c) {
    record.channel_coverage[c] = coverage.samples ? static_cast<double>(coverage.channel_covered[c]) / coverage.samples : 0.0;
  }
  record.fit_coverage = {fit_coverage.covered, fit_coverage.fraction};
  {
    const errormodel::ErrorProfile au = alt.Uniform();
    record.alternative = {alt_opt.method, au.s.empty() ? 0.0 : au.s[0], au.l.empty() ? 0.0 : au.l[0], alt_coverage.fraction};
  }
  record.perception.s2_samples = static_cast<long>(e2.samples.size());
  record.perception.attitude_error_deg = SummarizeSample(e2.attitude_err_deg);
  record.perception.cnn_attitude_error_deg = SummarizeSample(e2.cnn_attitude_err_deg);
  record.perception.direction_error_deg = SummarizeSample(e2.direction_err_deg);
  record.perception.range_error_m = SummarizeSample(e2.range_err_m);
  record.perception.range_error_percent = SummarizeSample(e2.range_err_pct);
  record.gyro = {ctx.scenario.gyro.bias_max_rad_s, ctx.scenario.gyro.noise_sigma_rad_s, 3.0};
  record.min_coverage = ctx.scenario.errmodel.min_coverage;
  // Every sample's (‖Dη‖, ‖De‖) and its bound, for the report's Fig. 6 scatter (docs/errormodel.md).
  std::vector<errormodel::ErrorSampleRow> rows = errormodel::ErrorSampleRows(profile, 1, e1.samples);
  for (const auto& r : errormodel::ErrorSampleRows(profile, 2, e2.samples)) rows.push_back(r);
  WriteFileAtomic(ctx.out_dir / "error_samples.csv", [&](std::ostream& os) { errormodel::WriteErrorSamplesCsv(os, rows); });
  WriteFileAtomic(ctx.out_dir / "error_model.json", errormodel::ErrorModelRecordToJson(record).dump(2) + "\n");

  const errormodel::ErrorProfile u = profile.Uniform();
  const auto att = SummarizeSample(e2.attitude_err_deg), dir = SummarizeSample(e2.direction_err_deg);
  const auto rng = SummarizeSample(e2.range_err_m), rngp = SummarizeSample(e2.range_err_pct);
  const double smax = *std::max_element(profile.s.begin(), profile.s.end());
  const double gmax = *std::max_element(profile.gamma.begin(), profile.gamma.end());
  spdlog::info("errmodel: s max {:.4g}, gamma max {:.4g}, uniform l {:.4g}; S2 coverage of the fit {}/{} = {:.4f}; "
               "calibration factor {:.4g} (alpha {}, delta {}, n {}, j {}); {:.2f} s",
               smax, gmax, u.l.empty() ? 0.0 : u.l[0], fit_coverage.covered, fit_coverage.samples, fit_coverage.fraction,
               cal.factor, cal.alpha, cal.delta, cal.n, cal.allowed_exceedances, clock.Seconds());
  if (!ctx.quiet) {
    std::printf("error model (%s)\n", (ctx.out_dir / "error_model.json").c_str());
    std::printf("  S2 attitude error (composed map)  median %.3f deg, p95 %.3f deg, max %.3f deg\n", att.median, att.p95,
                att.max);
    std::printf("  S2 line-of-sight error (CNN)      median %.4f deg, p95 %.4f deg\n", dir.median, dir.p95);
    std::printf("  S2 range error (CNN)              median %.3f m (%.2f%%), p95 %.3f m (%.2f%%)\n", rng.median,
                rngp.median, rng.p95, rngp.p95);
    const double smed = SummarizeSample(profile.s).median;
    std::printf("  %s fit: s(t) median %.4g, max %.4g, gamma(t) max %.4g (scaled), uniform s %.4g, l %.4g\n",
                errormodel::ErrorModelMethodName(opt.method).c_str(), smed, smax, gmax, u.s.empty() ? 0.0 : u.s[0],
                u.l.empty() ? 0.0 : u.l[0]);
    const errormodel::ErrorProfile au = alt.Uniform();
    std::printf("  (%s fit on the same samples: s max %.4g, l max %.4g, S2 coverage %.2f%%; not used)\n",
                errormodel::ErrorModelMethodName(alt_opt.method).c_str(), au.s.empty() ? 0.0 : au.s[0], au.l.empty() ? 0.0 : au.l[0],
                100.0 * alt_coverage.fraction);
    std::printf("  S2 coverage of the fit %d/%d = %.2f%% (required %.2f%%); %d of %d S2 samples above a bound (scalar or "
                "channel)\n",
                fit_coverage.covered, fit_coverage.samples, 100.0 * fit_coverage.fraction,
                100.0 * ctx.scenario.errmodel.min_coverage, cal.exceedances_before, cal.n);
    std::printf("  calibrated bound: factor %.4g on every s and l (%d exceedances allowed of n = %d): P(exceed) <= alpha = "
                "%g per measurement at confidence 1 - delta = %g; a vision run's %d measurements: <= %.3g (union bound)\n",
                cal.factor, cal.allowed_exceedances, cal.n, cal.alpha, 1.0 - cal.delta, cal.measurements_per_run,
                cal.per_run_bound);
    for (int c = 0; c < errormodel::kNumErrorChannels && !profile.channels.empty(); ++c) {
      const auto& ch = profile.channels[c];
      std::printf("  channel %-13s s max %.4g, l max %.4g, S2 coverage %.2f%% (calibrated)\n", errormodel::ErrorChannelName(c),
                  *std::max_element(ch.s.begin(), ch.s.end()), *std::max_element(ch.l.begin(), ch.l.end()),
                  100.0 * coverage.channel_covered[c] / std::max(1, coverage.samples));
    }
    for (const auto& v : coverage.violations) std::printf("    above the calibrated scalar bound: %s\n", v.c_str());
  }
  if (fit_coverage.fraction < ctx.scenario.errmodel.min_coverage) {
    spdlog::error("errmodel: S2 coverage of the fit {:.4f} is below errmodel.min_coverage = {:.4f}", fit_coverage.fraction,
                  ctx.scenario.errmodel.min_coverage);
    return 1;
  }
  return 0;
}

}  // namespace rcvs::pipeline
