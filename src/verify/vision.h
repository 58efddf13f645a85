// Vision in the loop: closed-loop runs in which every control step
// takes a measurement of the TRUE state — by default the image rendered at that state through
// the CNN and the composed perception map (perception_map.h, with the modelled gyro) — forms
// y = x̂ − x̄(t) and applies u = ū(t) + K(t) y, held over one camera period, on the same nonlinear
// attitude dynamics and with the same funnel bookkeeping as the model-error Monte Carlo
// (RunModelMonteCarlo).  All runs advance in lock-step, so the images of one control step are
// rendered in parallel and go through the CNN in batches of 16 frames — fixed groups, so that
// under MPI (MonteCarloOptions::job) the ranks share them and every estimate is the one-process
// one bit for bit.  docs/verify.md § Vision in the loop.
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include "core/scenario.h"
#include "verify/verify.h"

namespace rcvs::perception {
class PerceptionMap;
}

namespace rcvs::verify {

/// What a measurement is taken of: one run at one control step.
struct VisionFrame {
  int run = 0;                    ///< [-] run index
  long step = 0;                  ///< [-] control step k (t = k / rate)
  double t = 0.0;                 ///< [s]
  Vec6 x = Vec6::Zero();          ///< [-, rad/s] true state [σ_BN; ω_BN_B]
  Vec3 sigma_ref = Vec3::Zero();  ///< [-] σ̄_BN(t): the estimate is returned in the MRP set nearest it
};

/// The measurement of the vision loop: x̂ = [σ̂_BN; ω̂_BN_B] for every frame of one control step
/// given (all at the same t; under MPI a rank's groups of 16, concatenated).  The default is
/// MakeCameraMeasurement, whose CNN batches are 16 consecutive frames of the call; a test can put
/// the exact state (e = 0) in its place.  Must return frames.size() estimates.
using VisionMeasurement = std::function<std::vector<Vec6>(const std::vector<VisionFrame>& frames)>;

/// Where the camera measurement's time goes (accumulated over its calls).  Rendering and the CNN
/// overlap on the workers, so their split is in CPU time.
struct CameraMeasurementTimes {
  long images = 0;
  double render_s = 0.0;  ///< [s] CPU time of the workers rendering
  double cnn_s = 0.0;     ///< [s] CPU time of the workers in the CNN and TRIAD (one batch of 16 frames at a time)
  double wall_s = 0.0;    ///< [s] wall time of the calls
};

/// The camera: the image rendered at the frame's true state (Embree, the scenario's [render]
/// and [camera], the HCW relative position at t, a sensor-noise seed per run and step), the
/// gyro's ω̂ (GyroMeasurement, seed per run, counter = step), and `map` (the CNN in batches of
/// 16 consecutive frames of the call, then TRIAD).  `threads` workers render the frames, one image
/// each, and the worker that renders a batch's last frame runs its CNN (one LibTorch thread), so
/// the estimates do not depend on `threads`.  `map` (and `times`, if given) must outlive the
/// returned function.
/// Throws InputError for an invalid [render] section or an unreadable Earth texture.
VisionMeasurement MakeCameraMeasurement(const Scenario& scenario, const perception::PerceptionMap& map, int threads,
                                        std::uint64_t seed, CameraMeasurementTimes* times = nullptr);

/// The sensor-noise seed of run r's image at step k (< 2^53, odd).
std::uint64_t VisionNoiseSeed(std::uint64_t seed, int run, long step);

/// `opt.runs` closed-loop runs at `opt.control_rate_hz` (the camera rate); initial deviations as
/// in RunModelMonteCarlo (the first boundary_fraction on ∂E_Q(t0), the rest inside; same seed →
/// same starts).  opt.worst_case_fraction and opt.threads are not used (the measurement does
/// its own threading); with opt.job of several ranks, each rank measures its groups and gets the
/// others' (every rank returns the whole result).  Returns campaign "vision" with the perception
/// error statistics.  Throws RunError if the measurement returns the wrong number of estimates
/// or fails on any rank (on every rank, with the failing rank's message).
/// With `baseline` non-null, a second set of opt.runs runs flies in lock-step from the same
/// starts with the nominal tracking law of [controller] (guidance/controller.h) fed by the same
/// measurement, x̂ → u = law(σ̂, ω̂, reference(t)) — the uncertified law a user would try first;
/// its frames carry the same run index (so the same sensor-noise and gyro seeds) and are measured
/// in the same control step, after the certified law's.  *baseline receives campaign "vision_baseline" (certified_law =
/// false); the funnel and torque bookkeeping are the same, the perception statistics its own.
MonteCarloResult RunVisionMonteCarlo(const funnel::FunnelProblem& problem, const funnel::QProblemSolution& sol,
                                     const std::vector<Mat3>& R_max, const MonteCarloOptions& opt,
                                     const VisionMeasurement& measure, MonteCarloResult* baseline = nullptr);

}  // namespace rcvs::verify
