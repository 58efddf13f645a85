#include "verify/vision.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <ctime>
#include <exception>
#include <memory>
#include <string>

#include "core/cluster.h"
#include "core/error.h"
#include "core/hash.h"
#include "core/log.h"
#include "core/parallel.h"
#include "dynamics/hcw.h"
#include "dynamics/mrp.h"
#include "dynamics/truth.h"
#include "guidance/controller.h"
#include "guidance/pointing.h"
#include "perception/perception_map.h"
#include "render/renderer.h"
#include "render/sensor.h"
#include "verify/internal/bytes.h"
#include "verify/internal/closed_loop.h"
#include "core/stats.h"

namespace rcvs::verify {

namespace {
constexpr std::uint64_t kSeedMask = (std::uint64_t{1} << 53) - 1;  // exact in a double, as the dataset's
constexpr std::uint64_t kGyroStream = 0x6E1505ull;
}  // namespace

std::uint64_t VisionNoiseSeed(std::uint64_t seed, int run, long step) {
  return (HashCounter(seed, static_cast<std::uint64_t>(run), static_cast<std::uint64_t>(step)) & kSeedMask) | 1u;
}

namespace {
// The CNN's batches: kVisionGroup consecutive frames of a control step (run order, the certified
// law's set first), the last one shorter.  A batch's result for one image may depend on the
// batch it is in (GEMM edge kernels), so the batches are these whatever the number of threads
// and ranks, and every estimate is the one-process estimate bit for bit.  Under MPI, group g is
// measured on rank g mod N; 16 keeps 50 runs and their baseline (7 groups) balanced over 2 ranks
// within 8 %.  Larger batches are no faster per frame on this CNN (docs/verify.md § Throughput of
// the vision loop), so 16 stays, and the estimates are those of main before the throughput work.
constexpr int kVisionGroup = 16;

// CPU time of the calling thread [s]: the split of the measurement's work between rendering and
// the CNN, which overlap on the workers (wall time would count one in the other).
double ThreadCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}
}  // namespace

VisionMeasurement MakeCameraMeasurement(const Scenario& s, const perception::PerceptionMap& map, int threads,
                                        std::uint64_t seed, CameraMeasurementTimes* times) {
  // One image per worker at a time, as the dataset renders (results do not depend on threads).
  const render::RenderOptions ro = render::RenderOptions::FromScenario(s, 1);
  if (auto err = ro.Validate()) throw InputError("render: " + *err);
  auto renderer = std::make_shared<const render::Renderer>(s, ro);
  const dynamics::HcwPassiveOrbit orbit = dynamics::MakeHcwOrbit(s);
  const GyroConfig gyro = s.gyro;
  return [renderer, orbit, gyro, &map, threads, seed, times](const std::vector<VisionFrame>& frames) {
    Stopwatch wall_clock;
    const int n = static_cast<int>(frames.size());
    const int batches = (n + kVisionGroup - 1) / kVisionGroup;
    std::vector<render::Image> images(n);
    std::vector<std::string> errors(n);           // rendering, per frame
    std::vector<std::exception_ptr> batch_errors(batches);  // the CNN's, per batch (rethrown as they are)
    std::vector<Vec6> x_hat(n, Vec6::Zero());
    // Frames rendered but not yet measured, per batch: the worker that renders a batch's last
    // frame runs its CNN at once, so rendering and the CNN overlap on the workers and no worker
    // waits for a step's last image before the CNN starts.  The batches are the same.
    std::unique_ptr<std::atomic<int>[]> pending(new std::atomic<int>[static_cast<size_t>(std::max(batches, 1))]);
    for (int b = 0; b < batches; ++b) pending[b] = std::min(n, (b + 1) * kVisionGroup) - b * kVisionGroup;
    std::atomic<std::int64_t> render_ns{0}, cnn_ns{0};
    auto measure_batch = [&](int b) {
      const int b0 = b * kVisionGroup, b1 = std::min(n, b0 + kVisionGroup);
      for (int i = b0; i < b1; ++i)
        if (!errors[i].empty()) return;  // reported below, by frame
      std::vector<const render::Image*> ptrs;
      std::vector<double> t;
      std::vector<Vec3> omega_meas, sigma_ref;
      for (int i = b0; i < b1; ++i) {
        const VisionFrame& f = frames[i];
        ptrs.push_back(&images[i]);
        t.push_back(f.t);
        omega_meas.push_back(perception::GyroMeasurement(gyro, f.x.tail<3>(), HashCounter(seed, kGyroStream, f.run),
                                                         static_cast<std::uint64_t>(f.step)));
        sigma_ref.push_back(f.sigma_ref);
      }
      try {
        const std::vector<Vec6> est = map.MeasureBatch(ptrs, t, omega_meas, sigma_ref);
        std::copy(est.begin(), est.end(), x_hat.begin() + b0);
      } catch (...) {
        batch_errors[b] = std::current_exception();
      }
      for (int i = b0; i < b1; ++i) images[i] = render::Image{};  // a step's memory stays a few batches
    };
    ParallelFor(n, threads, [&](int i) {
      const double cpu0 = ThreadCpuSeconds();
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
      const double cpu1 = ThreadCpuSeconds();
      render_ns += static_cast<std::int64_t>(1e9 * (cpu1 - cpu0));
      if (--pending[i / kVisionGroup] == 0) {  // acq_rel: the batch's other images are visible here
        measure_batch(i / kVisionGroup);
        cnn_ns += static_cast<std::int64_t>(1e9 * (ThreadCpuSeconds() - cpu1));
      }
    });
    for (int i = 0; i < n; ++i)
      if (!errors[i].empty()) throw RunError("verify: vision: rendering failed: " + errors[i]);
    for (int b = 0; b < batches; ++b)
      if (batch_errors[b]) std::rethrow_exception(batch_errors[b]);
    if (times) {
      times->images += n;
      times->render_s += 1e-9 * static_cast<double>(render_ns.load());
      times->cnn_s += 1e-9 * static_cast<double>(cnn_ns.load());
      times->wall_s += wall_clock.Seconds();
    }
    return x_hat;
  };
}

namespace {
// x̂ of every frame on every rank: each rank measures its groups, rank 0 gathers them and
// broadcasts the whole step (the raw doubles), so all ranks fly the same runs.  A rank whose
// measurement fails sends its message instead, and every rank throws it: none is left waiting.
std::vector<Vec6> MeasureGroups(const VisionMeasurement& measure, const std::vector<VisionFrame>& frames,
                                const Cluster* job) {
  const int n = static_cast<int>(frames.size());
  const int groups = (n + kVisionGroup - 1) / kVisionGroup;
  const int ranks = job ? job->size() : 1;
  const int rank = job ? job->rank() : 0;
  std::vector<Vec6> x_hat(static_cast<size_t>(n), Vec6::Zero());
  // This rank's groups, concatenated in order, go to the measurement in one call so that its
  // workers render and measure across the groups (MakeCameraMeasurement batches kVisionGroup
  // consecutive frames).  Every group but the step's last has kVisionGroup frames and the last
  // one comes last, so the batches of the call are the groups.
  std::vector<VisionFrame> mine_frames;
  for (int g = rank; g < groups; g += ranks)
    mine_frames.insert(mine_frames.end(), frames.begin() + g * kVisionGroup,
                       frames.begin() + std::min(n, (g + 1) * kVisionGroup));
  std::string error;
  auto measure_mine = [&] {
    if (mine_frames.empty()) return;
    const std::vector<Vec6> est = measure(mine_frames);
    if (est.size() != mine_frames.size()) {
      throw RunError("verify: vision: the measurement returned " + std::to_string(est.size()) + " estimates for " +
                     std::to_string(mine_frames.size()) + " frames");
    }
    size_t at = 0;
    for (int g = rank; g < groups; g += ranks)
      for (int i = g * kVisionGroup; i < std::min(n, (g + 1) * kVisionGroup); ++i) x_hat[static_cast<size_t>(i)] = est[at++];
  };
  if (ranks == 1) {
    measure_mine();  // one process: the exception itself
  } else {
    try {
      measure_mine();
    } catch (const std::exception& e) {
      error = "rank " + std::to_string(rank) + ": " + e.what();
    }
  }
  if (ranks == 1) return x_hat;
  // Own groups as "V" + their doubles in frame order, or "E" + the error.
  std::string mine = error.empty() ? "V" : "E" + error;
  if (error.empty()) {
    for (int g = rank; g < groups; g += ranks)
      for (int i = g * kVisionGroup; i < std::min(n, (g + 1) * kVisionGroup); ++i)
        internal::PutMatrix(&mine, x_hat[static_cast<size_t>(i)]);
  }
  std::string step(1, 'V');
  const std::vector<std::string> all = job->Gather(mine);
  if (job->is_root()) {
    for (const auto& m : all) {
      if (m.empty()) step = std::string("Ea rank sent nothing");
      if (!m.empty() && m[0] != 'V') step = m;
    }
    if (step.size() == 1) {
      std::vector<size_t> at(all.size(), 1);
      for (int g = 0; g < groups; ++g) {
        const size_t r = static_cast<size_t>(g % ranks);
        for (int i = g * kVisionGroup; i < std::min(n, (g + 1) * kVisionGroup); ++i) {
          if (at[r] + 6 * sizeof(double) > all[r].size()) {
            step = "Erank " + std::to_string(r) + " sent too few estimates";
            break;
          }
          step.append(all[r], at[r], 6 * sizeof(double));
          at[r] += 6 * sizeof(double);
        }
      }
    }
  }
  step = job->Broadcast(step);
  if (step.empty() || step[0] != 'V') throw RunError("verify: vision: " + (step.empty() ? std::string("empty step") : step.substr(1)));
  if (step.size() != 1 + static_cast<size_t>(n) * 6 * sizeof(double))
    throw RunError("verify: vision: the gathered step has " + std::to_string(step.size()) + " bytes");
  internal::ByteReader in(step, "verify: vision: the gathered step");
  in.Get<char>();  // 'V'
  for (Vec6& x : x_hat) in.GetMatrix(&x);
  return x_hat;
}

// The perception-error bookkeeping of one campaign: ẽ = D (x̂ − x) against s(t)‖η̃‖ + l(t).
class ErrorTally {
 public:
  ErrorTally(const funnel::FunnelProblem& p, int runs)
      : p_(p), D_(p.D()), margins_(p.bound_margins()), above_(runs, 0), max_ratio_(runs, 0.0), score_(runs, 0.0),
        bound_score_(runs, std::array<double, 4>{}) {}

  void Add(int r, const internal::LoopStep& st, const Vec6& x, const Vec6& x_hat) {
    const Vec6 e_s = D_ * (x_hat - x);
    const double bound = p_.intervals()[st.interval].s * st.eta_s.norm() + p_.intervals()[st.interval].l;
    const double err = e_s.norm();
    const double ratio = bound > 0.0 ? err / bound : (err > 0.0 ? INFINITY : 0.0);
    ++pe_.measurements;
    pe_.max_error_scaled = std::max(pe_.max_error_scaled, err);
    if (!(ratio <= pe_.max_error_over_bound)) {
      pe_.max_error_over_bound = ratio;
      pe_.t_max_over_bound = st.t;
      pe_.run_max_over_bound = r;
    }
    if (err <= bound) {
      ++within_;
    } else {
      ++above_[r];
    }
    max_ratio_[r] = std::max(max_ratio_[r], ratio);
    RaiseScore(r, 0, ratio);
    const funnel::FunnelInterval& iv = p_.intervals()[st.interval];
    const Vec6 e_c = iv.basis * e_s;
    std::array<double, 3> margined_s{}, margined_l{};
    funnel::MarginedChannelBounds(iv, margins_, &margined_s, &margined_l);
    bool within_every = err <= bound;
    for (int c = 0; c < errormodel::kNumErrorChannels; ++c) {
      const double err_c = e_c.segment(errormodel::ErrorChannelFirstRow(c), errormodel::ErrorChannelSize(c)).norm();
      const double bound_c = iv.s_c[c] * st.eta_s.norm() + iv.l_c[c];
      if (err_c <= bound_c) ++channel_within_[c];
      within_every = within_every && err_c <= bound_c;
      const double ratio_c = bound_c > 0.0 ? err_c / bound_c : (err_c > 0.0 ? INFINITY : 0.0);
      pe_.channel_max_error_over_bound[c] = std::max(pe_.channel_max_error_over_bound[c], ratio_c);
      // The score's part: against the bound the funnel is proved with, each channel's margin
      // applied before the basis rotation mixes the channels (with unequal margins that is not
      // the unscaled bound × m_c).
      const double bound_cm = margined_s[c] * st.eta_s.norm() + margined_l[c];
      RaiseScore(r, c + 1, bound_cm > 0.0 ? err_c / bound_cm : (err_c > 0.0 ? INFINITY : 0.0));
    }
    pe_.within_every_bound += within_every;
    const double att_deg = perception::RotationAngleBetween(dynamics::MrpToDcm(x_hat.head<3>()), dynamics::MrpToDcm(x.head<3>())) * 180.0 / M_PI;
    attitude_deg_.push_back(std::isfinite(att_deg) ? att_deg : INFINITY);  // a NaN estimate sorts last
    pe_.rate_error_max_rad_s = std::max(pe_.rate_error_max_rad_s, (x_hat.tail<3>() - x.tail<3>()).norm());
  }

  // Appends the run's perception record to its failure message and summarises the campaign.
  MonteCarloResult Finish(const internal::ClosedLoop& loop, const std::string& campaign, std::vector<internal::LoopRun>* runs,
                          double measure_seconds) {
    for (auto& run : *runs) {
      loop.Finish(&run);
      if (!run.why.empty()) {
        run.why += "; perception error above the error model's bound at " + std::to_string(above_[run.index]) + " of " +
                   std::to_string(loop.steps()) + " steps (max |De| / (s|D eta| + l) = " +
                   std::to_string(max_ratio_[run.index]) + ")";
      }
    }
    MonteCarloResult out = loop.Summarize(campaign, runs);
    out.run_scores = score_;
    out.run_bound_scores = bound_score_;
    if (pe_.measurements > 0) {
      pe_.fraction_within_bound = static_cast<double>(within_) / static_cast<double>(pe_.measurements);
      for (int c = 0; c < errormodel::kNumErrorChannels; ++c)
        pe_.channel_fraction_within_bound[c] = static_cast<double>(channel_within_[c]) / static_cast<double>(pe_.measurements);
      std::sort(attitude_deg_.begin(), attitude_deg_.end());
      pe_.attitude_error_median_deg = QuantileOfSorted(attitude_deg_, 0.5);
      pe_.attitude_error_p95_deg = QuantileOfSorted(attitude_deg_, 0.95);
      pe_.attitude_error_max_deg = attitude_deg_.back();
    }
    pe_.seconds = measure_seconds;
    out.perception = pe_;
    return out;
  }

 private:
  // The run's score is the largest ratio of its frames to the bounds the funnel is proved with
  // (the scalar bound's ratio divided by its margin here, the channels' computed against their
  // margined bounds by the caller); a NaN ratio (a non-finite estimate) makes it +∞, so such a
  // flight sorts last and is never inside a finite factor.
  void RaiseScore(int r, int b, double ratio) {
    double v = b == 0 ? ratio / margins_[0] : ratio;
    if (std::isnan(v)) v = INFINITY;
    bound_score_[r][static_cast<size_t>(b)] = std::max(bound_score_[r][static_cast<size_t>(b)], v);
    score_[r] = std::max(score_[r], v);
  }

  const funnel::FunnelProblem& p_;
  Mat6 D_;
  std::array<double, 4> margins_;
  PerceptionErrorStats pe_;
  std::vector<double> attitude_deg_;
  std::vector<long> above_;
  std::vector<double> max_ratio_;
  std::vector<double> score_;
  std::vector<std::array<double, 4>> bound_score_;
  long within_ = 0;
  std::array<long, 3> channel_within_{};
};
}  // namespace

MonteCarloResult RunVisionMonteCarlo(const funnel::FunnelProblem& p, const funnel::QProblemSolution& sol, const std::vector<Mat3>& R_max,
                                     const MonteCarloOptions& opt, const VisionMeasurement& measure,
                                     MonteCarloResult* baseline) {
  Stopwatch clock;
  const internal::ClosedLoop loop(p, sol, R_max, opt);
  const Mat6 D = p.D();
  const int n = opt.runs;
  const int sets = baseline ? 2 : 1;  // set 0: the certified law; set 1: the baseline
  std::vector<std::vector<internal::LoopRun>> runs(sets);
  for (int r = 0; r < n; ++r) {
    std::mt19937_64 rng = loop.RunRng(r);
    runs[0].push_back(loop.Start(r, rng));
  }
  if (baseline) runs[1] = runs[0];  // the same starts
  std::vector<ErrorTally> tallies(sets, ErrorTally(p, n));
  const Scenario& sc = p.scenario();
  const guidance::PointingGuidance guidance(sc);
  const guidance::TrackingLaw law(sc.ego.inertia_kg_m2, guidance::TrackingLawOptions::FromScenario(sc));
  double measure_seconds = 0.0;
  Progress progress("verify: vision in the loop", loop.steps() * static_cast<std::int64_t>(n * sets));
  std::vector<internal::LoopStep> steps(n * sets);
  std::vector<VisionFrame> frames(n * sets);
  for (long k = 0;; ++k) {
    for (int c = 0; c < sets; ++c) {
      for (int r = 0; r < n; ++r) {
        steps[c * n + r] = loop.Observe(&runs[c][r], k);
        frames[c * n + r] = {r, k, steps[c * n + r].t, runs[c][r].x, steps[c * n + r].xbar.head<3>()};
      }
    }
    if (n == 0 || steps[0].last) break;
    Stopwatch measure_clock;
    const std::vector<Vec6> x_hat = MeasureGroups(measure, frames, opt.job);
    measure_seconds += measure_clock.Seconds();
    for (int c = 0; c < sets; ++c) {
      for (int r = 0; r < n; ++r) {
        const internal::LoopStep& st = steps[c * n + r];
        const Vec6& xh = x_hat[c * n + r];
        tallies[c].Add(r, st, runs[c][r].x, xh);
        if (c == 0) {
          loop.Apply(&runs[c][r], st, D * (xh - st.xbar));  // ỹ = D (x̂ − x̄(t)) = η̃ + ẽ
        } else {
          loop.ApplyTorque(&runs[c][r], st, law.Torque(xh.head<3>(), xh.tail<3>(), guidance.Reference(st.t)));
        }
      }
    }
    progress.Update((k + 1) * static_cast<std::int64_t>(n * sets));
  }
  progress.Finish();
  MonteCarloResult out = tallies[0].Finish(loop, "vision", &runs[0], measure_seconds);
  out.seconds = clock.Seconds();
  if (baseline) {
    *baseline = tallies[1].Finish(loop, "vision_baseline", &runs[1], measure_seconds);
    baseline->certified_law = false;
    baseline->seconds = out.seconds;
  }
  return out;
}

}  // namespace rcvs::verify
