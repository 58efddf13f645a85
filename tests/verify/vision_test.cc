// Vision in the loop without the camera: the measurement hook of RunVisionMonteCarlo replaced by
// the exact state (e = 0) must reproduce the error-free closed loop of the model campaign — same
// starts, same ZOH, same dynamics — to 1e-12, and the frames must carry the true state of the
// trajectory.  A sign or frame slip in y = x̂ − x̄(t) (or a measurement of the nominal instead of
// the true state) changes the trajectories and fails here.  A known injected error checks the
// perception statistics against the error model's bound.
#include <algorithm>
#include <cmath>
#include <map>
#include <utility>

#include <gtest/gtest.h>

#include "core/error.h"
#include "dynamics/attitude.h"
#include "dynamics/integrator.h"
#include "dynamics/mrp.h"
#include "guidance/controller.h"
#include "guidance/pointing.h"
#include "errormodel/error_profile.h"
#include "funnel/problem.h"
#include "funnel/qmax.h"
#include "funnel/qproblem.h"
#include "dynamics/truth.h"
#include "verify/internal/closed_loop.h"
#include "verify/verify.h"
#include "verify/vision.h"

namespace rcvs::verify {
namespace {

// A small scaled funnel by hand (no SDP): Q̃ = q I at every node and a PD gain K̃ (physical
// u = −4 J ω_n² δσ − 2 ζ J ω_n δω, σ ≈ θ/4), so the closed loop does something non-trivial.
struct Fixture {
  Scenario s;
  guidance::NominalTrajectory nominal;
  std::unique_ptr<funnel::FunnelProblem> p;
  funnel::QProblemSolution sol;
  std::vector<Mat3> R_max;

  explicit Fixture(double s0, double l0) {
    s = DefaultScenario();
    s.uncertainty = UncertaintyConfig::None();  // the exact model (each run's world: EachRunFliesItsOwnWorld…)
    s.horizon.nodes = 6;
    s.synthetic_error.s0 = s0;
    s.synthetic_error.l0 = l0;
    nominal = guidance::SimulateNominal(s);
    p = std::make_unique<funnel::FunnelProblem>(s, nominal, errormodel::SyntheticErrorProfile(s, nominal));
    const Mat3 J = s.ego.inertia_kg_m2;
    const double wn = 0.3, zeta = 0.8;
    MatX K_phys(3, 6);
    K_phys << -4.0 * wn * wn * J, -2.0 * zeta * wn * J;
    const MatX K_s = p->Du() * K_phys * p->D().inverse();
    for (int j = 0; j < p->num_nodes(); ++j) {
      const Mat6 Q = 2.0 * Mat6::Identity();
      sol.Q.push_back(Q);
      sol.Y.push_back(K_s * Q);
      if (j + 1 < p->num_nodes()) R_max.push_back(1e6 * Mat3::Identity());
    }
    R_max.push_back(1e6 * Mat3::Identity());
  }
};

MonteCarloOptions SmallCampaign() {
  MonteCarloOptions o;
  o.runs = 6;
  o.boundary_fraction = 0.5;
  o.control_rate_hz = 5.0;
  o.record_runs = 6;       // every run ...
  o.record_rate_hz = 5.0;  // ... at every step
  o.seed = 7;
  o.threads = 1;
  return o;
}

// Each run flies its own world of [uncertainty] (docs/theory.md § The real world in the proof):
// every other run at the set's corners (the inertia error's eigenvalues ±δ, the wheels' scale and
// bias and the residual torque at their bounds, the latency, k of every k + 1 frames lost), the
// others inside; without a set the truth is Eq. 57 bit for bit, and with one the campaign's
// trajectories differ from the exact model's.
TEST(VisionMonteCarlo, EachRunFliesItsOwnWorldOfTheUncertaintySet) {
  const Fixture f(0.0, 0.0);
  Scenario s = f.s;
  s.uncertainty.inertia_fraction = 0.05;
  s.uncertainty.actuator_scale = 0.01;
  s.uncertainty.actuator_bias_Nm = 2e-3;
  s.uncertainty.torque_residual_Nm = 1e-3;
  s.uncertainty.latency_s = 0.05;
  s.uncertainty.dropped_frames = 1;
  s.uncertainty.gravity_gradient = true;
  const funnel::FunnelProblem pw(s, f.nominal, errormodel::SyntheticErrorProfile(s, f.nominal));
  Scenario s0 = f.s;
  s0.uncertainty = UncertaintyConfig::None();
  const funnel::FunnelProblem p0(s0, f.nominal, errormodel::SyntheticErrorProfile(s0, f.nominal));
  const MonteCarloOptions o = SmallCampaign();
  const internal::ClosedLoop world(pw, f.sol, f.R_max, o), exact(p0, f.sol, f.R_max, o);
  // J = J̄^½(I + Δ̂)J̄^½: Δ̂ = J̄^-½ J J̄^-½ − I has eigenvalues within ±f (0.05), at ±f on the corners.
  const double frac = 0.05;
  const Mat3 S_inv = Eigen::SelfAdjointEigenSolver<Mat3>(s.ego.inertia_kg_m2).operatorInverseSqrt();
  for (int r = 0; r < 6; ++r) {
    std::mt19937_64 rng = world.RunRng(r);
    const internal::LoopRun run = world.Start(r, rng);
    EXPECT_EQ(run.corner, r % 2 == 0);
    const Vec3 lam = Eigen::SelfAdjointEigenSolver<Mat3>(Mat3(S_inv * run.J * S_inv - Mat3::Identity())).eigenvalues();
    for (int i = 0; i < 3; ++i) {
      EXPECT_LE(std::abs(lam[i]), frac * (1 + 1e-12));
      if (run.corner) EXPECT_NEAR(std::abs(lam[i]), frac, 1e-9 * frac);
      EXPECT_LE(std::abs(run.wheel_scale[i]), 0.01);
      EXPECT_LE(std::abs(run.wheel_bias[i]), 2e-3);
      if (run.corner) EXPECT_EQ(std::abs(run.wheel_scale[i]), 0.01);
    }
    EXPECT_LE(run.tau_residual.norm(), 1e-3 * (1 + 1e-12));
    EXPECT_LE(run.latency_s, 0.05);
    if (run.corner) {
      EXPECT_NEAR(run.tau_residual.norm(), 1e-3, 1e-15);
      EXPECT_EQ(run.latency_s, 0.05);
      EXPECT_EQ(run.loss_probability, 1.0);
    }
    // Euler's equation of the run's own spacecraft, with the gravity gradient of its attitude.
    const Vec6 x = f.nominal.samples[10].AttitudeState();
    const Vec3 u(0.3, -0.2, 0.1);
    const double t = 2.0;
    const Vec6 fx = world.TruthRhs(run, t, x, u);
    const OrbitConfig& orb = s.orbit;
    const Vec3 r_H = Vec3(orb.SemiMajorAxis(), 0, 0) + guidance::PointingGuidance(s).orbit().Position(t);
    const Vec3 r_B = dynamics::MrpToDcm(x.head<3>()) * (dynamics::CircularHillDcm(orb, t).transpose() * r_H.normalized());
    const double R = r_H.norm();
    const Vec3 tau = u + run.wheel_scale.cwiseProduct(u) + run.wheel_bias + run.tau_residual +
                     3.0 * orb.mu_m3_s2 / (R * R * R) * r_B.cross(run.J * r_B);
    const Vec3 w = x.tail<3>();
    EXPECT_LT((fx.tail<3>() - run.J.inverse() * ((run.J * w).cross(w) + tau)).norm(), 1e-15);
    EXPECT_EQ(fx.head<3>(), dynamics::MrpRate(x.head<3>(), w));
    // Without a set: Eq. 57 bit for bit.
    std::mt19937_64 rng0 = exact.RunRng(r);
    const internal::LoopRun run0 = exact.Start(r, rng0);
    EXPECT_EQ(exact.TruthRhs(run0, t, x, u), p0.body().AttitudeRhs(x, u));
    EXPECT_EQ(run0.x, run.x);  // the start keeps its stream
  }
  const MonteCarloResult a = RunModelMonteCarlo(pw, f.sol, f.R_max, o), b = RunModelMonteCarlo(p0, f.sol, f.R_max, o);
  ASSERT_EQ(a.trajectories.size(), b.trajectories.size());
  double diff = 0.0;
  for (size_t i = 0; i < a.trajectories.size(); ++i) diff = std::max(diff, (a.trajectories[i].eta - b.trajectories[i].eta).norm());
  EXPECT_GT(diff, 1e-6) << "the campaign flies the world, not the model";
}

TEST(VisionMonteCarlo, ExactMeasurementReproducesTheErrorFreeModelClosedLoop) {
  const Fixture f(0.0, 0.0);  // the model campaign's errors are s‖η̃‖ + l = 0
  const MonteCarloOptions o = SmallCampaign();
  const MonteCarloResult model = RunModelMonteCarlo(*f.p, f.sol, f.R_max, o);

  std::map<std::pair<int, long>, Vec6> seen;  // (run, step) → the frame's state
  const VisionMeasurement exact = [&](const std::vector<VisionFrame>& frames) {
    std::vector<Vec6> x_hat;
    for (const auto& fr : frames) {
      EXPECT_NEAR(fr.t, fr.step / o.control_rate_hz, 1e-12);
      EXPECT_EQ((fr.sigma_ref - f.p->nominal().State(fr.t).head<3>()).norm(), 0.0);
      seen[{fr.run, fr.step}] = fr.x;
      x_hat.push_back(fr.x);
    }
    return x_hat;
  };
  const MonteCarloResult vision = RunVisionMonteCarlo(*f.p, f.sol, f.R_max, o, exact);

  EXPECT_EQ(vision.campaign, "vision");
  EXPECT_EQ(vision.runs, 6);
  EXPECT_EQ(vision.control_rate_hz, 5.0);
  const long steps = std::lround(f.s.horizon.duration_s * o.control_rate_hz);
  EXPECT_EQ(static_cast<long>(seen.size()), 6 * steps);
  ASSERT_EQ(vision.trajectories.size(), model.trajectories.size());
  ASSERT_EQ(vision.trajectories.size(), static_cast<size_t>(6 * (steps + 1)));
  double max_eta = 0.0, max_du = 0.0;
  for (size_t i = 0; i < model.trajectories.size(); ++i) {
    const McTrajectorySample& a = model.trajectories[i];
    const McTrajectorySample& b = vision.trajectories[i];
    ASSERT_EQ(a.run, b.run);
    ASSERT_EQ(a.t, b.t);
    EXPECT_LE((a.eta - b.eta).norm(), 1e-12 * (1.0 + a.eta.norm())) << "run " << a.run << " t " << a.t;
    EXPECT_LE((a.u_B - b.u_B).norm(), 1e-12 * (1.0 + a.u_B.norm())) << "run " << a.run << " t " << a.t;
    EXPECT_NEAR(a.V, b.V, 1e-12 * (1.0 + a.V));
    max_eta = std::max(max_eta, a.eta.norm());
    max_du = std::max(max_du, (a.u_B - f.p->nominal().Torque(a.t)).norm());
    // The measurement was taken of the trajectory's own (true) state.
    const long k = std::lround(b.t * o.control_rate_hz);
    if (k < steps) {
      const Vec6 eta_frame = seen.at({b.run, k}) - f.p->nominal().State(b.t);
      EXPECT_LE((eta_frame - b.eta).norm(), 1e-12 * (1.0 + b.eta.norm()));
    }
  }
  EXPECT_GT(max_eta, 1e-4) << "the runs start off the nominal";
  EXPECT_GT(max_du, 1e-3) << "the feedback acts";
  EXPECT_EQ(vision.fraction_in_funnel, model.fraction_in_funnel);
  EXPECT_EQ(vision.worst_max_V, model.worst_max_V);
  EXPECT_EQ(vision.terminal_error_max_deg, model.terminal_error_max_deg);
  EXPECT_EQ(vision.perception.measurements, 6 * steps);
  EXPECT_EQ(vision.perception.max_error_scaled, 0.0);
  EXPECT_EQ(vision.perception.fraction_within_bound, 1.0);

  // The wrong sign of the feedback (y = x̄ − x̂, i.e. x̂ = 2x̄ − x) must not pass for the same loop.
  const VisionMeasurement flipped = [&](const std::vector<VisionFrame>& frames) {
    std::vector<Vec6> x_hat;
    for (const auto& fr : frames) x_hat.push_back(2.0 * f.p->nominal().State(fr.t) - fr.x);
    return x_hat;
  };
  const MonteCarloResult wrong = RunVisionMonteCarlo(*f.p, f.sol, f.R_max, o, flipped);
  double diff = 0.0;
  for (size_t i = 0; i < model.trajectories.size(); ++i)
    diff = std::max(diff, (model.trajectories[i].eta - wrong.trajectories[i].eta).norm());
  EXPECT_GT(diff, 1e-3);
}

TEST(VisionMonteCarlo, InjectedErrorIsMeasuredAgainstTheErrorModelBound) {
  const Fixture f(0.05, 0.2);
  MonteCarloOptions o = SmallCampaign();
  o.runs = 3;
  // A constant rate error of 0.1 in scaled units (ω_s · 0.1 rad/s on axis 2): ‖ẽ‖ = 0.1 < l(t).
  const double omega_s = f.s.scaling.omega_scale_rad_s;
  const VisionMeasurement biased = [&](const std::vector<VisionFrame>& frames) {
    std::vector<Vec6> x_hat;
    for (const auto& fr : frames) x_hat.push_back(fr.x + 0.1 * omega_s * Vec6::Unit(4));
    return x_hat;
  };
  const MonteCarloResult r = RunVisionMonteCarlo(*f.p, f.sol, f.R_max, o, biased);
  EXPECT_NEAR(r.perception.max_error_scaled, 0.1, 1e-9);
  EXPECT_NEAR(r.perception.rate_error_max_rad_s, 0.1 * omega_s, 1e-12);
  EXPECT_EQ(r.perception.attitude_error_max_deg, 0.0);
  double l_min = INFINITY;
  for (const auto& iv : f.p->intervals()) l_min = std::min(l_min, iv.l);
  ASSERT_GT(l_min, 0.1);
  EXPECT_EQ(r.perception.fraction_within_bound, 1.0);
  EXPECT_LT(r.perception.max_error_over_bound, 0.1 / l_min + 1e-12);
  EXPECT_GT(r.perception.max_error_over_bound, 0.0);
  // Per channel: a rate error is in the rate channel alone (the basis is the identity on the
  // rates), measured against that channel's own bound.
  double lc_rate_min = INFINITY;
  for (const auto& iv : f.p->intervals()) lc_rate_min = std::min(lc_rate_min, iv.l_c[2]);
  for (int c = 0; c < 2; ++c) {
    EXPECT_EQ(r.perception.channel_fraction_within_bound[c], 1.0) << errormodel::ErrorChannelName(c);
    EXPECT_EQ(r.perception.channel_max_error_over_bound[c], 0.0) << errormodel::ErrorChannelName(c);
  }
  EXPECT_EQ(r.perception.channel_fraction_within_bound[2], 1.0);
  EXPECT_GT(r.perception.channel_max_error_over_bound[2], 0.0);
  EXPECT_LE(r.perception.channel_max_error_over_bound[2], 0.1 / lc_rate_min + 1e-12);
  EXPECT_EQ(r.perception.within_every_bound, r.perception.measurements);  // the calibration's event
  // Each run's score (the per-flight statement's, docs/theory.md § Per-flight statement) is its
  // worst frame over the scalar bound and every channel's: the campaign's largest is the largest
  // of those maxima (here the scalar bound's, just above the rate channel's).
  ASSERT_EQ(r.run_scores.size(), 3u);
  ASSERT_EQ(r.run_contained.size(), 3u);
  double worst = r.perception.max_error_over_bound;
  for (double c : r.perception.channel_max_error_over_bound) worst = std::max(worst, c);
  ASSERT_GT(r.perception.max_error_over_bound, r.perception.channel_max_error_over_bound[2]);
  EXPECT_EQ(*std::max_element(r.run_scores.begin(), r.run_scores.end()), worst);
  for (double sc : r.run_scores) EXPECT_GT(sc, 0.0);
  // Each run's per-bound parts: their maximum is the score, the scalar bound's is the largest.
  ASSERT_EQ(r.run_bound_scores.size(), 3u);
  for (size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(*std::max_element(r.run_bound_scores[i].begin(), r.run_bound_scores[i].end()), r.run_scores[i]);
    EXPECT_EQ(r.run_bound_scores[i][0], r.run_scores[i]);
    EXPECT_EQ(r.run_bound_scores[i][1], 0.0);  // no roll error
    EXPECT_GT(r.run_bound_scores[i][3], 0.0);  // the rate channel's
  }
  {
    // With the bounds' own margins (synthesis.margin_*) each part is divided by its margin, and
    // the per-measurement statistics stay against the error model's bound.
    Scenario sm = f.s;
    sm.synthesis.margin_scalar = 2.0;
    sm.synthesis.margin_rate = 4.0;
    const funnel::FunnelProblem pm(sm, f.nominal, errormodel::SyntheticErrorProfile(sm, f.nominal));
    const MonteCarloResult rm = RunVisionMonteCarlo(pm, f.sol, f.R_max, o, biased);
    ASSERT_EQ(rm.run_bound_scores.size(), 3u);
    // The scalar bound's part is divided by its margin; a channel's is against the bound the
    // funnel is proved with, m_c s_c,own + δ Σ m s_own: with the other channels' margins 1 that is
    // below 4 × the unscaled (mixed) bound, so the rate's part is a little above a quarter.
    bool mixed = false;
    for (const auto& iv : pm.intervals()) mixed = mixed || iv.basis_rotation > 0.0;
    ASSERT_TRUE(mixed);
    for (size_t i = 0; i < 3; ++i) {
      EXPECT_DOUBLE_EQ(rm.run_bound_scores[i][0], r.run_bound_scores[i][0] / 2.0);
      EXPECT_GT(rm.run_bound_scores[i][3], r.run_bound_scores[i][3] / 4.0);
      EXPECT_LT(rm.run_bound_scores[i][3], r.run_bound_scores[i][3] / 4.0 * 1.05);
      EXPECT_EQ(rm.run_scores[i], std::max(rm.run_bound_scores[i][0], rm.run_bound_scores[i][3]));
    }
    EXPECT_EQ(rm.perception.max_error_over_bound, r.perception.max_error_over_bound);
  }

  // 10× that: above the bound wherever l(t) + s(t)‖η̃‖ < 1, and the ratio says by how much.
  const VisionMeasurement big = [&](const std::vector<VisionFrame>& frames) {
    std::vector<Vec6> x_hat;
    for (const auto& fr : frames) x_hat.push_back(fr.x + 1.0 * omega_s * Vec6::Unit(4));
    return x_hat;
  };
  const MonteCarloResult rb = RunVisionMonteCarlo(*f.p, f.sol, f.R_max, o, big);
  EXPECT_LT(rb.perception.fraction_within_bound, 1.0);
  EXPECT_GT(rb.perception.max_error_over_bound, 1.0);
  EXPECT_LT(rb.perception.channel_fraction_within_bound[2], 1.0);
  EXPECT_GT(rb.perception.channel_max_error_over_bound[2], 1.0);
  EXPECT_EQ(rb.perception.channel_fraction_within_bound[0], 1.0);
  // Within every bound: at most as many as within the scalar bound and within the rate channel's.
  const double n_meas = static_cast<double>(rb.perception.measurements);
  EXPECT_LE(rb.perception.within_every_bound, std::lround(rb.perception.fraction_within_bound * n_meas));
  EXPECT_LE(rb.perception.within_every_bound, std::lround(rb.perception.channel_fraction_within_bound[2] * n_meas));
  EXPECT_LT(rb.perception.within_every_bound, rb.perception.measurements);
}

TEST(VisionMonteCarlo, AMeasurementOfTheWrongLengthIsARunError) {
  const Fixture f(0.0, 0.0);
  MonteCarloOptions o = SmallCampaign();
  o.runs = 2;
  const VisionMeasurement short_by_one = [](const std::vector<VisionFrame>& frames) {
    return std::vector<Vec6>(frames.size() - 1, Vec6::Zero());
  };
  try {
    (void)RunVisionMonteCarlo(*f.p, f.sol, f.R_max, o, short_by_one);
    FAIL() << "expected RunError";
  } catch (const RunError& e) {
    EXPECT_STREQ(e.what(), "verify: vision: the measurement returned 1 estimates for 2 frames");
  }
}

TEST(VisionNoiseSeed, DiffersPerRunAndStepAndIsExactInADouble) {
  EXPECT_NE(VisionNoiseSeed(3, 0, 1), VisionNoiseSeed(3, 1, 0));
  EXPECT_NE(VisionNoiseSeed(3, 0, 1), VisionNoiseSeed(4, 0, 1));
  EXPECT_EQ(VisionNoiseSeed(3, 5, 7), VisionNoiseSeed(3, 5, 7));
  const std::uint64_t s = VisionNoiseSeed(3, 5, 7);
  EXPECT_LT(s, std::uint64_t{1} << 53);
  EXPECT_EQ(s & 1u, 1u);
}

}  // namespace
}  // namespace rcvs::verify

namespace rcvs::verify {
namespace {

// The uncertified baseline: the same starts, the same frames (one batch, the same run indices),
// and the nominal tracking law on the estimate.  With the exact state as the measurement its
// runs must be the tracking law's own ZOH closed loop, simulated here independently.
TEST(VisionMonteCarlo, BaselineFliesTheTrackingLawFromTheSameStartsInTheSameBatches) {
  const Fixture f(0.0, 0.0);
  MonteCarloOptions o = SmallCampaign();
  o.runs = 3;
  o.record_runs = 3;
  std::vector<size_t> batch_sizes;
  std::map<std::pair<int, long>, int> frames_per_run_step;
  const VisionMeasurement exact = [&](const std::vector<VisionFrame>& frames) {
    batch_sizes.push_back(frames.size());
    std::vector<Vec6> x_hat;
    for (const auto& fr : frames) {
      ++frames_per_run_step[{fr.run, fr.step}];
      x_hat.push_back(fr.x);
    }
    return x_hat;
  };
  MonteCarloResult base;
  const MonteCarloResult vision = RunVisionMonteCarlo(*f.p, f.sol, f.R_max, o, exact, &base);
  EXPECT_EQ(base.campaign, "vision_baseline");
  EXPECT_FALSE(base.certified_law);
  EXPECT_TRUE(vision.certified_law);
  EXPECT_EQ(base.runs, 3);
  for (size_t b : batch_sizes) EXPECT_EQ(b, 6u);                      // both laws in one CNN batch
  for (const auto& [key, count] : frames_per_run_step) EXPECT_EQ(count, 2);  // same run index → same seeds
  ASSERT_EQ(base.trajectories.size(), vision.trajectories.size());

  // Independent simulation of u = law(σ, ω, reference(t)) held over each camera period.
  const Scenario& s = f.s;
  const dynamics::RigidBody body(s.ego.inertia_kg_m2);
  const guidance::PointingGuidance guidance(s);
  const guidance::TrackingLaw law(s.ego.inertia_kg_m2, {s.controller.K_Nm, s.controller.P_Nms, s.constraints.u_max_Nm});
  const double dt = 1.0 / o.control_rate_hz;
  const int sub = std::max(2, static_cast<int>(std::ceil(dt / s.horizon.integration_step_s - 1e-9)));
  double max_dev = 0.0;
  for (int r = 0; r < 3; ++r) {
    // Run r's start, from its first kept sample (t = 0): x(0) = x̄(0) + η(0), the certified runs' too.
    const McTrajectorySample* first = nullptr;
    for (const auto& smp : base.trajectories)
      if (smp.run == r && smp.t == 0.0) first = &smp;
    ASSERT_NE(first, nullptr);
    for (const auto& smp : vision.trajectories) {
      if (smp.run == r && smp.t == 0.0) {
        EXPECT_EQ((smp.eta - first->eta).norm(), 0.0);
      }
    }
    Vec6 x = f.p->nominal().State(0.0) + first->eta;
    const long steps = std::lround(s.horizon.duration_s * o.control_rate_hz);
    for (long k = 0; k < steps; ++k) {
      const double t = k * dt;
      for (const auto& smp : base.trajectories) {
        if (smp.run == r && std::abs(smp.t - t) < 1e-12) {
          max_dev = std::max(max_dev, (x - f.p->nominal().State(t) - smp.eta).norm());
        }
      }
      const Vec3 u = law.Torque(x.head<3>(), x.tail<3>(), guidance.Reference(t));
      auto rhs = [&](double, const Vec6& xx) { return body.AttitudeRhs(xx, u); };
      const double h = dt / sub;
      for (int i = 0; i < sub; ++i) x = dynamics::Rk4Step(rhs, t + i * h, x, h);
    }
  }
  EXPECT_LT(max_dev, 1e-12);
  // The tracking law is not the certified K(t): the two campaigns' trajectories differ.
  double diff = 0.0;
  for (size_t i = 0; i < base.trajectories.size(); ++i)
    diff = std::max(diff, (base.trajectories[i].eta - vision.trajectories[i].eta).norm());
  EXPECT_GT(diff, 1e-4);

  // The constraint records, recomputed from the kept samples (every step, t = T included).
  const double limit = 0.5 * s.camera.fov_deg - s.constraints.fov_margin_deg;
  for (const MonteCarloResult* c : std::initializer_list<const MonteCarloResult*>{&vision, &base}) {
    double max_rate = 0.0, max_off = 0.0, max_fov = -INFINITY;
    Vec3 rate_axis = Vec3::Zero();
    std::map<int, double> outside;  // run → time beyond the FOV margin
    for (const auto& smp : c->trajectories) {
      const Vec6 x = f.p->nominal().State(smp.t) + smp.eta;
      const double off = guidance.PointingErrorDeg(x.head<3>(), smp.t);
      max_rate = std::max(max_rate, x.tail<3>().cwiseAbs().maxCoeff());
      rate_axis = rate_axis.cwiseMax(x.tail<3>().cwiseAbs());
      max_fov = std::max(max_fov, funnel::FovConstraint(s, x.head<3>(), smp.t));
      max_off = std::max(max_off, off);
      if (off > limit && smp.t < s.horizon.duration_s - 1e-9) outside[smp.run] += dt;
    }
    double max_outside = 0.0;
    for (const auto& [run, sec] : outside) max_outside = std::max(max_outside, sec);
    EXPECT_NEAR(c->max_rate_rad_s, max_rate, 1e-15) << c->campaign;
    EXPECT_LT((c->max_rate_axis_rad_s - rate_axis).cwiseAbs().maxCoeff(), 1e-15) << c->campaign;
    EXPECT_NEAR(c->max_fov_constraint, max_fov, 1e-12) << c->campaign;
    EXPECT_EQ(c->runs_leaving_fov == 0, !(max_fov > 0.0)) << c->campaign;
    EXPECT_EQ(c->runs_above_rate_limit == 0, !(max_rate > s.constraints.omega_max_rad_s)) << c->campaign;
    EXPECT_NEAR(c->max_off_boresight_deg, max_off, 1e-12) << c->campaign;
    EXPECT_NEAR(c->max_outside_fov_s, max_outside, 1e-12) << c->campaign;
    EXPECT_EQ(c->runs_outside_fov, static_cast<int>(outside.size())) << c->campaign;
    EXPECT_GT(max_off, 1.0) << "the runs start off the boresight";
  }
}

}  // namespace
}  // namespace rcvs::verify
