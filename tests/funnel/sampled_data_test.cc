// The certificate at the camera rate (docs/theory.md § Sampled-data feedback): the Grönwall bounds
// of the prediction error against the simulated law on random frames, h = 0 as the
// continuous-time case, and a period too long to certify reported as the reason.
#include <algorithm>
#include <random>

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/io.h"
#include "dynamics/integrator.h"
#include "dynamics/mrp.h"
#include "funnel/funnel_like_bound.h"
#include "funnel/qproblem.h"
#include "funnel/remainder_bound.h"
#include "funnel/sampled_data.h"
#include "guidance/nominal.h"

namespace rcvs::funnel {
namespace {

// The default geometry on a 6-node horizon with a non-isotropic inertia and a per-channel error
// profile (roll larger than the line of sight, as the CNN's).
struct HeldSmall {
  Scenario s;
  guidance::NominalTrajectory nominal;
  errormodel::ErrorProfile errors;
  HeldSmall() {
    s = DefaultScenario();
    s.horizon.nodes = 6;
    s.ego.inertia_kg_m2 = Vec3(900.0, 700.0, 1100.0).asDiagonal();
    nominal = guidance::SimulateNominal(s);
    errors.source = "synthetic";
    errors.r = s.scaling.safe_set_radius;
    for (int k = 0; k <= 10; ++k) {
      errors.t.push_back(5.0 * k);
      errors.s.push_back(0.3);
      errors.l.push_back(0.1);
      errors.gamma.push_back(0.0);
      errors.sigma_nom.push_back(nominal.samples.front().sigma_BN);
    }
    const std::array<double, 3> sc = {0.3, 0.06, 0.01}, lc = {0.08, 0.015, 0.007};
    for (int c = 0; c < errormodel::kNumErrorChannels; ++c) {
      errors.channels.push_back({std::vector<double>(errors.t.size(), sc[c]), std::vector<double>(errors.t.size(), lc[c])});
    }
  }
};

using testing::FunnelLikeBound;

// Each bound's own margin (synthesis.margin_*): at h = 0 the bound the feedback sees is the
// margin's, written out here from the interval's public parts: the scalar bound × m_scalar, and a
// channel's own stamp bound × m_c before the basis rotation δ mixes the channels,
// s_c = c_design (m_c s_c,own + δ Σ_c' m_c' s_c',own).  A margin applied after the mixing, or
// one channel's margin given to another, fails.
TEST(SampledData, EachBoundsMarginScalesItsOwnBoundBeforeTheBasisRotationMixes) {
  HeldSmall sm;
  sm.s.uncertainty = UncertaintyConfig::None();
  sm.s.synthesis.control_period_s = 0.0;
  const FunnelProblem p1(sm.s, sm.nominal, sm.errors, NonlinearityChannel::kDirect, GainSource::kTracking);
  sm.s.synthesis.margin_scalar = 1.1;
  sm.s.synthesis.margin_roll = 1.7;
  sm.s.synthesis.margin_line_of_sight = 1.3;
  sm.s.synthesis.margin_rate = 1.05;
  const FunnelProblem p(sm.s, sm.nominal, sm.errors, NonlinearityChannel::kDirect, GainSource::kTracking);
  const std::array<double, 4> m = {1.1, 1.7, 1.3, 1.05};
  EXPECT_EQ(p.bound_margins(), m);
  const auto bound = FunnelLikeBound(p.num_nodes(), 1.0);
  const double c_design = 1.25;
  const std::vector<SampledDataBound> held = SampledDataErrorBounds(p, bound, 0.5, c_design);
  const std::vector<SampledDataBound> held1 = SampledDataErrorBounds(p1, bound, 0.5);
  bool mixed = false;
  for (int j = 0; j + 1 < p.num_nodes(); ++j) {
    const FunnelInterval& iv = p.intervals()[j];
    EXPECT_NEAR(held[j].s, c_design * 1.1 * iv.s, 1e-15);
    EXPECT_NEAR(held[j].l, c_design * 1.1 * iv.l, 1e-15);
    const double d = iv.basis_rotation;
    mixed = mixed || d > 0.0;
    double ssum = 0.0, lsum = 0.0;
    for (int c = 0; c < 3; ++c) {
      ssum += m[c + 1] * iv.s_c_own[c];
      lsum += m[c + 1] * iv.l_c_own[c];
      // The problem's own per-channel bound is the unscaled one; every margin 1 gives it bit for bit.
      EXPECT_EQ(iv.s_c[c], p1.intervals()[j].s_c[c]);
      EXPECT_EQ(held1[j].s_c[c], p1.intervals()[j].s_c[c]);
      EXPECT_EQ(held1[j].l_c[c], p1.intervals()[j].l_c[c]);
    }
    for (int c = 0; c < 3; ++c) {
      EXPECT_NEAR(held[j].s_c[c], c_design * (m[c + 1] * iv.s_c_own[c] + d * ssum), 1e-14) << j << " " << c;
      EXPECT_NEAR(held[j].l_c[c], c_design * (m[c + 1] * iv.l_c_own[c] + d * lsum), 1e-14) << j << " " << c;
      // Scaling after the mixing would understate the channels with the smaller margins.
      if (d > 0.0 && m[c + 1] < 1.7) {
        EXPECT_GT(held[j].s_c[c], c_design * m[c + 1] * iv.s_c[c]);
      }
    }
  }
  EXPECT_TRUE(mixed);  // the test exercises the mixing
}

TEST(SampledData, ZeroPeriodIsTheContinuousTimeBound) {
  HeldSmall sm;
  sm.s.uncertainty = UncertaintyConfig::None();
  sm.s.synthesis.control_period_s = 0.0;
  const FunnelProblem p(sm.s, sm.nominal, sm.errors, NonlinearityChannel::kDirect, GainSource::kTracking);
  const auto bound = FunnelLikeBound(p.num_nodes(), 1.0);
  const std::vector<SampledDataBound> held = SampledDataErrorBounds(p, bound, 0.5);
  for (int j = 0; j + 1 < p.num_nodes(); ++j) {
    EXPECT_EQ(held[j].c1, 0.0);
    EXPECT_EQ(held[j].s, p.intervals()[j].s);
    EXPECT_EQ(held[j].l, p.intervals()[j].l);
    for (int c = 0; c < errormodel::kNumErrorChannels; ++c) {
      EXPECT_EQ(held[j].s_c[c], p.intervals()[j].s_c[c]);
      EXPECT_EQ(held[j].l_c[c], p.intervals()[j].l_c[c]);
    }
  }
  // A short period is close to it (the constants are continuous in h) and a longer one wider.
  double last_s = 0.0;
  for (const double h : {1e-6, 0.05, 0.2, 0.5}) {
    HeldSmall sh;
    sh.s.uncertainty = UncertaintyConfig::None();
    sh.s.synthesis.control_period_s = h;
    const FunnelProblem ph(sh.s, sh.nominal, sh.errors, NonlinearityChannel::kDirect, GainSource::kTracking);
    const SampledDataBound hb = SampledDataErrorBounds(ph, bound, 0.5)[2];
    const double rel = hb.s_c[0] / p.intervals()[2].s_c[0] - 1.0;
    if (h == 1e-6) {
      EXPECT_LT(rel, 1e-5);
    }
    EXPECT_GT(hb.s_c[0], last_s);
    EXPECT_GT(hb.l_c[1], p.intervals()[2].l_c[1]);
    last_s = hb.s_c[0];
  }
}

// The law of § Sampled-data feedback simulated on the nonlinear attitude dynamics from random
// frames: state in a funnel-like ellipsoid, every channel's error on its bound in a random
// direction.  Over one period the Grönwall bounds must hold: ‖e(t) − e_k‖ ≤ p‖η̃_k‖ + q (and per
// block of rows), ‖η̃_k‖ ≤ (‖η̃(t)‖ + φc₀)/(1 − c₁), ‖P_c e(t)‖ ≤ s'_c‖η̃(t)‖ + l'_c.  Without the
// prediction (the measurement held as it is) the error bound is violated: the cancellation of the
// torque is what the proof relies on.
// Every term of the hold's bound (docs/theory.md § Sampled-data feedback, the claim's constants)
// written out again here from public values — the nodes' Ã and K̃, B̃, the interval's channel
// basis and error bound, the remainder's parts on E_bound — so that dropping or misprinting one
// term of src/funnel/sampled_data.cc fails this test (the state limits' oracle does the same).
// With [uncertainty] (docs/theory.md § The real world in the proof) the period is the measurement
// age (k + 1)h + τ̄, the constants reach back to the node at or before t_j − age, the defect is the
// remainder's offset (defect + the real world's), and the feedback torque's own error ε enters
// the drift (factor 1 + ε) and the prediction error (ε‖B̃K̃ŷ‖); without it every one of these is
// the exact model's.
void ExpectTheHoldsTermsWrittenOutAgain(const Scenario& scenario, const guidance::NominalTrajectory& nominal,
                                        const errormodel::ErrorProfile& errors) {
  const FunnelProblem p(scenario, nominal, errors, NonlinearityChannel::kDirect, GainSource::kTracking);
  const auto bound = FunnelLikeBound(p.num_nodes(), 1.0);
  const std::vector<SampledDataBound> held = SampledDataErrorBounds(p, bound, 0.5);
  const std::vector<RemainderBound> rem = RigorousRemainderBound(p, bound, 1.0);
  const UncertaintyConfig& u = scenario.uncertainty;
  const double h = (u.dropped_frames + 1) * scenario.synthesis.control_period_s + u.latency_s;
  const double reach = u.latency_s > 0.0 || u.dropped_frames > 0 ? h : 0.0;
  const double eps = InputGainFraction(scenario);
  ASSERT_GT(h, 0.0);
  auto n2 = [](const MatX& M) { return Eigen::JacobiSVD<MatX>(M).singularValues()(0); };
  auto rel = [](double x) { return 1e-12 * std::max(1.0, std::abs(x)); };
  for (int j = 0; j + 1 < p.num_nodes(); ++j) {
    const SampledDataBound& hb = held[j];
    const FunnelInterval& iv = p.intervals()[j];
    double as = 0, ao = 0, ass = 0, aso = 0, aos = 0, aoo = 0, kB = 0, acl = 0;
    std::array<double, 3> kc{};
    int k0 = j;
    while (k0 > 0 && p.nodes()[k0].t > p.nodes()[j].t - reach) --k0;
    for (int k = k0; k <= j + 1; ++k) {
      const MatX A = p.nodes()[k].A, BK = p.B() * p.nodes()[k].K_fixed;
      as = std::max(as, n2(A.topRows(3)));
      ao = std::max(ao, n2(A.bottomRows(3)));
      ass = std::max(ass, n2(A.topLeftCorner(3, 3)));
      aso = std::max(aso, n2(A.topRightCorner(3, 3)));
      aos = std::max(aos, n2(A.bottomLeftCorner(3, 3)));
      aoo = std::max(aoo, n2(A.bottomRightCorner(3, 3)));
      kB = std::max(kB, n2(BK));
      acl = std::max(acl, n2(A + BK));
      for (int c = 0; c < 3; ++c) {
        const MatX P = iv.basis.middleRows(errormodel::ErrorChannelFirstRow(c), errormodel::ErrorChannelSize(c));
        kc[c] = std::max(kc[c], n2(BK * P.transpose()));
      }
    }
    double gs = 0, go = 0, d = 0;
    for (int i = k0; i <= j; ++i) {
      gs = std::max(gs, rem[i].linearisation + rem[i].higher_order_sigma);
      go = std::max(go, rem[i].linearisation + rem[i].higher_order_omega);
      d = std::max(d, rem[i].defect + rem[i].disturbance);
    }
    // Roll and line of sight are the attitude channels (rows σ), the third the rate (rows ω).
    const double S = iv.s_c[0] + iv.s_c[1] + iv.s_c[2], L = iv.l_c[0] + iv.l_c[1] + iv.l_c[2];
    const double Ss = iv.s_c[0] + iv.s_c[1], Ls = iv.l_c[0] + iv.l_c[1], So = iv.s_c[2], Lo = iv.l_c[2];
    const double grow = std::exp(acl * h);
    const double bK = kB * grow + (kc[0] * iv.s_c[0] + kc[1] * iv.s_c[1] + kc[2] * iv.s_c[2]) + kB * (grow - 1) * S;
    const double cK = (kc[0] * iv.l_c[0] + kc[1] * iv.l_c[1] + kc[2] * iv.l_c[2]) + kB * (grow - 1) * L;
    const double b = (1 + eps) * bK, c0 = (1 + eps) * cK + 2 * d;
    const double a = as + ao + gs + go, phi = (std::exp(a * h) - 1) / a, c1 = phi * (a + b);
    const double aA = as + ao, phiA = (std::exp(aA * h) - 1) / aA;
    const double P = phiA * (aA * S + (gs + go) * (1 + c1) + eps * bK);
    const double Qe = phiA * (aA * L + (gs + go) * phi * c0 + 2 * d + eps * cK);
    const double ps = h * (ass * (Ss + P) + aso * (So + P) + gs * (1 + c1));
    const double qs = h * (ass * (Ls + Qe) + aso * (Lo + Qe) + gs * phi * c0 + d);
    const double po = h * (aos * (Ss + P) + aoo * (So + P) + go * (1 + c1) + eps * bK);
    const double qo = h * (aos * (Ls + Qe) + aoo * (Lo + Qe) + go * phi * c0 + d + eps * cK);
    EXPECT_NEAR(hb.h, h, 1e-15);
    const std::string at = "interval " + std::to_string(j);
    EXPECT_NEAR(hb.a_sigma, as, rel(as)) << at;
    EXPECT_NEAR(hb.a_omega, ao, rel(ao)) << at;
    EXPECT_NEAR(hb.a_cl, acl, rel(acl)) << at;
    EXPECT_NEAR(hb.g_sigma, gs, rel(gs)) << at;
    EXPECT_NEAR(hb.g_omega, go, rel(go)) << at;
    EXPECT_NEAR(hb.defect, d, rel(d)) << at;
    EXPECT_NEAR(hb.b, b, rel(b)) << at;
    EXPECT_NEAR(hb.c0, c0, rel(c0)) << at;
    EXPECT_NEAR(hb.phi, phi, rel(phi)) << at;
    EXPECT_NEAR(hb.c1, c1, rel(c1)) << at;
    ASSERT_LT(c1, 1.0) << at;
    EXPECT_NEAR(hb.p, P, rel(P)) << at;
    EXPECT_NEAR(hb.q, Qe, rel(Qe)) << at;
    EXPECT_NEAR(hb.p_sigma, ps, rel(ps)) << at;
    EXPECT_NEAR(hb.q_sigma, qs, rel(qs)) << at;
    EXPECT_NEAR(hb.p_omega, po, rel(po)) << at;
    EXPECT_NEAR(hb.q_omega, qo, rel(qo)) << at;
    for (int c = 0; c < 3; ++c) {
      const double pc = c < 2 ? ps : po, qc = c < 2 ? qs : qo;
      const double sp = (iv.s_c[c] + pc) / (1 - c1), lp = iv.l_c[c] + qc + (iv.s_c[c] + pc) * phi * c0 / (1 - c1);
      EXPECT_NEAR(hb.s_c[c], sp, rel(sp)) << at << " channel " << c;
      EXPECT_NEAR(hb.l_c[c], lp, rel(lp)) << at << " channel " << c;
    }
  }
}

TEST(SampledData, TheHoldsTermsAreTheLemmaWrittenOutAgain) {
  HeldSmall sm;
  sm.s.uncertainty = UncertaintyConfig::None();
  ExpectTheHoldsTermsWrittenOutAgain(sm.s, sm.nominal, sm.errors);
}

TEST(SampledData, TheHoldsTermsWithTheRealWorldAreTheLemmaWrittenOutAgain) {
  HeldSmall sm;  // the default [uncertainty] (a latency, torques) with inertia and wheel errors, then a lost frame
  sm.s.uncertainty.inertia_fraction = 0.02;
  sm.s.uncertainty.actuator_scale = 0.005;
  ASSERT_GT(InputGainFraction(sm.s), 0.0);
  ASSERT_TRUE(sm.s.uncertainty.LateOrLostFrames());
  ExpectTheHoldsTermsWrittenOutAgain(sm.s, sm.nominal, sm.errors);
  sm.s.uncertainty.dropped_frames = 1;
  ExpectTheHoldsTermsWrittenOutAgain(sm.s, sm.nominal, sm.errors);
  // Frames lost for longer than an interval: the constants reach back over two nodes (0.5-s
  // intervals, the measurement age 0.85 s).
  sm.s.horizon.nodes = 101;
  sm.s.uncertainty.dropped_frames = 3;
  ExpectTheHoldsTermsWrittenOutAgain(sm.s, sm.nominal, sm.errors);
}

// A state drawn in E_{scale² Q} (a Gaussian direction, radius ∝ u^(1/6): uniform in volume).
Vec6 DrawInEllipsoid(const Mat6& Q, double scale, std::normal_distribution<double>& g,
                     std::uniform_real_distribution<double>& u01, std::mt19937_64& rng) {
  const Mat6 L = Eigen::LLT<Mat6>(Q).matrixL();
  Vec6 z;
  for (int i = 0; i < 6; ++i) z[i] = g(rng);
  return L * z.normalized() * std::pow(u01(rng), 1.0 / 6.0) * scale;
}

// A frame error with every channel of interval iv on its own bound s_c‖η̃‖ + l_c, in a random
// direction of the channel.
Vec6 DrawOnEachChannelsBound(const FunnelInterval& iv, double n_k, std::normal_distribution<double>& g,
                             std::mt19937_64& rng) {
  Vec6 e_k = Vec6::Zero();
  for (int c = 0; c < errormodel::kNumErrorChannels; ++c) {
    const MatX Pc = iv.basis.middleRows(errormodel::ErrorChannelFirstRow(c), errormodel::ErrorChannelSize(c));
    VecX d(Pc.rows());
    for (int i = 0; i < d.size(); ++i) d[i] = g(rng);
    e_k += Pc.transpose() * ((iv.s_c[c] * n_k + iv.l_c[c]) * d.normalized());
  }
  return e_k;
}

TEST(SampledData, TheSimulatedLawStaysWithinTheGronwallBounds) {
  HeldSmall sm;
  sm.s.uncertainty = UncertaintyConfig::None();
  const double h = 0.2;
  sm.s.synthesis.control_period_s = h;
  const FunnelProblem p(sm.s, sm.nominal, sm.errors, NonlinearityChannel::kDirect, GainSource::kTracking);
  const auto bound = FunnelLikeBound(p.num_nodes(), 0.5);
  const std::vector<SampledDataBound> held = SampledDataErrorBounds(p, bound, 0.5);
  const Mat6 D = p.D(), Dinv = D.inverse();
  const Mat3 Duinv = p.Du().inverse();
  std::mt19937_64 rng(17);
  std::normal_distribution<double> g;
  std::uniform_real_distribution<double> u01(0, 1);
  using X18 = Eigen::Matrix<double, 18, 1>;  // physical x, scaled ŷ, scaled held y_k
  double worst_pred = 0, worst_block = 0, worst_eta = 0, worst_channel = 0, tight_channel = 0, hold_violation = 0;
  for (int trial = 0; trial < 400; ++trial) {
    const int j = trial % (p.num_nodes() - 1);
    const double tj = p.nodes()[j].t, tj1 = p.nodes()[j + 1].t;
    const double tk = tj + u01(rng) * (tj1 - tj - h);
    const SampledDataBound& hb = held[j];
    const FunnelInterval& iv = p.intervals()[j];
    double sg;
    p.IntervalAt(tk, &sg);
    const Vec6 eta_k = DrawInEllipsoid((1 - sg) * bound[j] + sg * bound[j + 1], 0.9, g, u01, rng);
    const double n_k = eta_k.norm();
    const Vec6 e_k = DrawOnEachChannelsBound(iv, n_k, g, rng);
    const Vec6 y_k = eta_k + e_k;
    auto f = [&](double t, const X18& zz) -> X18 {
      const MatX K = p.FixedGainAt(t);
      const Vec6 yhat = zz.segment<6>(6);
      X18 dz = X18::Zero();
      dz.head<6>() = p.body().AttitudeRhs(zz.head<6>(), p.nominal().Torque(t) + Duinv * (K * yhat));
      dz.segment<6>(6) = p.A_at(t) * yhat + p.B() * (K * yhat);
      return dz;
    };
    X18 zz;
    zz << p.nominal().State(tk) + Dinv * eta_k, y_k, y_k;
    const int steps = 20;
    for (int i = 0; i < steps; ++i) {
      const double t = tk + h * i / steps;
      zz = dynamics::Rk4Step(f, t, zz, h / steps);
      const double tn = tk + h * (i + 1) / steps;
      const Vec6 eta = D * (zz.head<6>() - p.nominal().State(tn));
      const Vec6 e = zz.segment<6>(6) - eta;
      const double n = eta.norm();
      worst_pred = std::max(worst_pred, (e - e_k).norm() / (hb.p * n_k + hb.q));
      worst_block = std::max(worst_block, (e - e_k).head<3>().norm() / (hb.p_sigma * n_k + hb.q_sigma));
      worst_block = std::max(worst_block, (e - e_k).tail<3>().norm() / (hb.p_omega * n_k + hb.q_omega));
      worst_eta = std::max(worst_eta, n_k / ((n + hb.phi * hb.c0) / (1 - hb.c1)));
      for (int c = 0; c < errormodel::kNumErrorChannels; ++c) {
        const MatX Pc = iv.basis.middleRows(errormodel::ErrorChannelFirstRow(c), errormodel::ErrorChannelSize(c));
        const double r = (Pc * e).norm() / (hb.s_c[c] * n + hb.l_c[c]);
        worst_channel = std::max(worst_channel, r);
        if (c == 0) tight_channel = std::max(tight_channel, r);
      }
      // The same frame held without prediction: its error y_k − η̃(t) against the same bound.
      const Vec6 e_hold = y_k - eta;
      hold_violation = std::max(hold_violation, (e_hold - e_k).norm() / (hb.p * n_k + hb.q));
    }
  }
  std::printf("prediction error / bound %.3f, per block %.3f, |eta_k| / bound %.3f, channel / bound %.3f (roll %.3f), "
              "held without prediction / bound %.2f\n",
              worst_pred, worst_block, worst_eta, worst_channel, tight_channel, hold_violation);
  EXPECT_LE(worst_pred, 1.0);
  EXPECT_LE(worst_block, 1.0);
  EXPECT_LE(worst_eta, 1.0);
  EXPECT_LE(worst_channel, 1.0);
  EXPECT_GT(tight_channel, 0.8);  // each frame's error is on its bound: the widened bound is not loose
  EXPECT_GT(hold_violation, 1.0);
}

// The law with late and lost frames on a spacecraft that is not the model (docs/theory.md § The
// real world in the proof): the frame exposed at t_k ∈ [t_j − age, t_j+1 − age], its error on
// interval j's bound, predicted for the whole measurement age (no newer frame arrives) on a true
// inertia at a corner of the set, wheels with scale and bias at their bounds and a constant
// environmental torque at the offset's bound.  At every t of interval j the widened per-channel
// bound holds; the exact model's bound (period h, no real world) is exceeded, so the terms the
// real world adds are needed.
TEST(SampledData, LateLostFramesOnTheRealSpacecraftStayWithinTheWidenedBound) {
  HeldSmall sm;
  sm.s.uncertainty.latency_s = 0.05;
  sm.s.uncertainty.dropped_frames = 1;
  sm.s.uncertainty.inertia_fraction = 0.05;
  sm.s.uncertainty.actuator_scale = 0.01;
  const UncertaintyConfig& u = sm.s.uncertainty;
  ASSERT_TRUE(u.LateOrLostFrames());
  const FunnelProblem p(sm.s, sm.nominal, sm.errors, NonlinearityChannel::kDirect, GainSource::kTracking);
  HeldSmall exact;
  exact.s.uncertainty = UncertaintyConfig::None();
  const FunnelProblem pe(exact.s, exact.nominal, exact.errors, NonlinearityChannel::kDirect, GainSource::kTracking);
  const auto bound = FunnelLikeBound(p.num_nodes(), 0.5);
  const std::vector<SampledDataBound> held = SampledDataErrorBounds(p, bound, 0.5);
  const std::vector<SampledDataBound> held_exact = SampledDataErrorBounds(pe, bound, 0.5);
  const std::vector<RemainderBound> rem = RigorousRemainderBound(p, bound, 1.0);
  const double age = p.measurement_age();
  ASSERT_NEAR(age, 2 * 0.2 + 0.05, 1e-15);
  const Mat6 D = p.D(), Dinv = D.inverse();
  const Mat3 Duinv = p.Du().inverse();
  const Mat3& J0 = p.body().J();
  const InertiaSet inertia = InertiaSetOf(p.scenario());  // J = J̄^½(I + Δ̂)J̄^½, ‖Δ̂‖ ≤ f
  std::mt19937_64 rng(23);
  std::normal_distribution<double> g;
  std::uniform_real_distribution<double> u01(0, 1);
  auto sign = [&]() { return u01(rng) < 0.5 ? -1.0 : 1.0; };
  using X12 = Eigen::Matrix<double, 12, 1>;  // physical x, scaled ŷ
  double worst = 0, worst_exact = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const int j = 1 + trial % (p.num_nodes() - 2);
    const double tj = p.nodes()[j].t, tj1 = p.nodes()[j + 1].t;
    const double tk = tj - age + u01(rng) * (tj1 - tj);
    const FunnelInterval& iv = p.intervals()[j];
    // The true spacecraft: J = J̄^½(I + f R diag(±1) Rᵀ)J̄^½, wheels (1 + s_i)u_i + b_i, a constant torque.
    Mat3 G3;
    for (int i = 0; i < 9; ++i) G3(i % 3, i / 3) = g(rng);
    const Mat3 R = Eigen::HouseholderQR<Mat3>(G3).householderQ();
    const Mat3 J = inertia.sqrt_J *
                   (Mat3::Identity() + u.inertia_fraction * R * Vec3(sign(), sign(), sign()).asDiagonal() * R.transpose()) *
                   inertia.sqrt_J;
    const Mat3 Jinv = J.inverse();
    const Vec3 ws = u.actuator_scale * Vec3(sign(), sign(), sign());
    const Vec3 wb = u.actuator_bias_Nm * Vec3(sign(), sign(), sign());
    Vec3 tau_env(g(rng), g(rng), g(rng));
    const double w_b = rem[j].omega_nom_max + p.scenario().scaling.omega_scale_rad_s * rem[j].rho_omega;
    const DisturbanceBound db = BoundedDisturbance(p.scenario(), w_b, 0.0, p.max_range_m());
    tau_env *= (db.gravity_gradient + db.residual) * inertia.ell / tau_env.norm();
    double sg;
    p.IntervalAt(std::max(tk, 0.0), &sg);
    const int jk = p.IntervalAt(std::max(tk, 0.0), &sg);
    const Vec6 eta_k = DrawInEllipsoid((1 - sg) * bound[jk] + sg * bound[jk + 1], 0.8, g, u01, rng);
    const double n_k = eta_k.norm();
    const Vec6 e_k = DrawOnEachChannelsBound(iv, n_k, g, rng);
    auto f = [&](double t, const X12& zz) -> X12 {
      const MatX K = p.FixedGainAt(t);
      const Vec6 yhat = zz.tail<6>();
      const Vec3 cmd = p.nominal().Torque(t) + Duinv * (K * yhat);
      const Vec3 tau = cmd + ws.cwiseProduct(cmd) + wb + tau_env;
      const Vec3 w = zz.segment<3>(3);
      X12 dz;
      dz.head<3>() = dynamics::MrpRate(zz.head<3>(), w);
      dz.segment<3>(3) = Jinv * ((J * w).cross(w) + tau);
      dz.tail<6>() = p.A_at(t) * yhat + p.B() * (K * yhat);
      return dz;
    };
    X12 zz;
    zz << p.nominal().State(tk) + Dinv * eta_k, eta_k + e_k;
    const int steps = 45;
    for (int i = 0; i < steps; ++i) {
      const double t = tk + age * i / steps;
      zz = dynamics::Rk4Step(f, t, zz, age / steps);
      const double tn = tk + age * (i + 1) / steps;
      if (tn < tj || tn > tj1) continue;  // the claim is about t in interval j
      const Vec6 eta = D * (zz.head<6>() - p.nominal().State(tn));
      const Vec6 e = zz.tail<6>() - eta;
      const double n = eta.norm();
      for (int c = 0; c < errormodel::kNumErrorChannels; ++c) {
        const MatX Pc = iv.basis.middleRows(errormodel::ErrorChannelFirstRow(c), errormodel::ErrorChannelSize(c));
        worst = std::max(worst, (Pc * e).norm() / (held[j].s_c[c] * n + held[j].l_c[c]));
        worst_exact = std::max(worst_exact, (Pc * e).norm() / (held_exact[j].s_c[c] * n + held_exact[j].l_c[c]));
      }
    }
  }
  std::printf("late/lost frames on the real spacecraft: channel / widened bound %.3f, / the exact model's %.3f\n", worst,
              worst_exact);
  EXPECT_LE(worst, 1.0);
  EXPECT_GT(worst, 0.5);  // the frames' errors are on their bounds: the widened bound is not vacuous
  EXPECT_GT(worst_exact, 1.0);
}

// With a latency the frame fed back in interval j may have been exposed before t_j: each
// interval's error bound (and the basis rotation's span) covers [t_j − age, t_j+1], the stamps
// whose time cells meet it (docs/theory.md § The real world in the proof, § Perception error).  On
// a profile whose stamps fall in time, the interval's bound is written out here from the stamps;
// without the reach-back the long one would miss the stamp before t_j.
TEST(SampledData, LateFramesWidenEachIntervalsErrorBoundToTheFramesBeforeIt) {
  // Stamps every 5 s (cells [5k − 2.5, 5k + 2.5]), nodes every 10 s, a profile falling with k: an
  // interval's bound is the largest over the stamps whose cells meet [t_j − r, t_j+1], written out
  // here.  A 20-ms latency reaches 0.22 s back, inside the cell of the stamp on the node; twelve
  // lost frames besides it reach 2.62 s back, into the cell of the stamp before the node.
  for (const int lost : {0, 12}) {
    HeldSmall sm;
    sm.s.uncertainty = UncertaintyConfig::None();
    sm.s.uncertainty.latency_s = 0.02;
    sm.s.uncertainty.dropped_frames = lost;
    const size_t n = sm.errors.t.size();
    for (int c = 0; c < errormodel::kNumErrorChannels; ++c) {
      for (size_t k = 0; k < n; ++k) {
        sm.errors.channels[c].s[k] = (0.3 - 0.02 * k) / (c + 1);
        sm.errors.channels[c].l[k] = (0.08 - 0.005 * k) / (c + 1);
      }
    }
    const FunnelProblem p(sm.s, sm.nominal, sm.errors, NonlinearityChannel::kDirect, GainSource::kTracking);
    const double r = p.frame_reach_back();
    ASSERT_NEAR(r, (lost + 1) * 0.2 + 0.02, 1e-15);
    const std::vector<double>& ts = sm.errors.t;
    for (int j = 0; j + 1 < p.num_nodes(); ++j) {
      const double a = std::max(0.0, p.nodes()[j].t - r), b = p.nodes()[j + 1].t;
      for (int c = 0; c < errormodel::kNumErrorChannels; ++c) {
        double s_max = 0.0, l_max = 0.0;
        for (size_t k = 0; k < n; ++k) {
          const double lo = k == 0 ? -INFINITY : 0.5 * (ts[k - 1] + ts[k]);
          const double hi = k + 1 == n ? INFINITY : 0.5 * (ts[k] + ts[k + 1]);
          if (lo <= b && hi >= a) {
            s_max = std::max(s_max, sm.errors.channels[c].s[k]);
            l_max = std::max(l_max, sm.errors.channels[c].l[k]);
          }
        }
        EXPECT_EQ(p.intervals()[j].s_c_own[c], s_max) << "interval " << j << " channel " << c << ", lost " << lost;
        EXPECT_EQ(p.intervals()[j].l_c_own[c], l_max) << "interval " << j << " channel " << c << ", lost " << lost;
        // From the second interval on: the stamp on t_j, or with the long reach the one before it.
        if (j > 0) EXPECT_EQ(s_max, sm.errors.channels[c].s[lost > 0 ? 2 * j - 1 : 2 * j]) << "interval " << j;
      }
    }
  }
}

TEST(SampledData, APeriodTooLongToCertifyIsTheReason) {
  HeldSmall sm;
  sm.s.uncertainty = UncertaintyConfig::None();
  sm.s.synthesis.control_period_s = 10.0;  // one whole interval of the 6-node horizon
  sm.s.synthesis.tracking_bandwidth_rad_s = 0.5;
  const FunnelProblem p(sm.s, sm.nominal, sm.errors, NonlinearityChannel::kDirect, GainSource::kTracking);
  QProblemInput in;
  in.bound = FunnelLikeBound(p.num_nodes(), 1.0);
  in.R_max.assign(p.num_nodes(), Mat3::Identity());
  in.gamma.assign(p.num_nodes() - 1, 0.0);
  const QProblemConstants c = ComputeQProblemConstants(p, in);
  EXPECT_GE(c.held[0].c1, 1.0);
  EXPECT_NE(c.hold_failure.find("synthesis.control_period_s: h = 10 s is too long to certify: on interval 0"),
            std::string::npos)
      << c.hold_failure;
  const double longest = c.held[0].longest_period();
  EXPECT_GT(longest, 0.0);
  EXPECT_LT(longest, 10.0);
  // At the suggested period the bound closes on that interval.
  HeldSmall ok;
  ok.s.uncertainty = UncertaintyConfig::None();
  ok.s.synthesis.control_period_s = 0.9 * longest;
  ok.s.synthesis.tracking_bandwidth_rad_s = 0.5;
  const FunnelProblem p2(ok.s, ok.nominal, ok.errors, NonlinearityChannel::kDirect, GainSource::kTracking);
  EXPECT_LT(SampledDataErrorBounds(p2, in.bound, 0.5)[0].c1, 1.0);
  // With late and lost frames the message names them, and the period it suggests, (k + 1)h + τ̄ at
  // 0.9 of the longest age, closes too.
  HeldSmall late;
  late.s.uncertainty.latency_s = 0.0;
  late.s.uncertainty.dropped_frames = 1;
  late.s.synthesis.control_period_s = 10.0;
  late.s.synthesis.tracking_bandwidth_rad_s = 0.5;
  const FunnelProblem p3(late.s, late.nominal, late.errors, NonlinearityChannel::kDirect, GainSource::kTracking);
  const QProblemConstants c3 = ComputeQProblemConstants(p3, in);
  EXPECT_NE(c3.hold_failure.find("h = 10 s is too long to certify (measurement age 20 s with uncertainty.latency_s and "
                                 "uncertainty.dropped_frames): on interval"),
            std::string::npos)
      << c3.hold_failure;
  double longest3 = INFINITY;
  for (const auto& hb : c3.held) longest3 = std::min(longest3, hb.longest_period());
  late.s.synthesis.control_period_s = (0.9 * longest3 - late.s.uncertainty.latency_s) / (late.s.uncertainty.dropped_frames + 1);
  ASSERT_GT(late.s.synthesis.control_period_s, 0.0);
  EXPECT_NE(c3.hold_failure.find("use at most about " + FormatShort(late.s.synthesis.control_period_s) + " s"),
            std::string::npos)
      << c3.hold_failure;
  const FunnelProblem p4(late.s, late.nominal, late.errors, NonlinearityChannel::kDirect, GainSource::kTracking);
  for (const auto& hb : SampledDataErrorBounds(p4, in.bound, 0.5)) EXPECT_LT(hb.c1, 1.0);
}

TEST(SampledData, CampaignsSlowerThanThePeriodOrOffTheNodesAreRejected) {
  auto error_of = [](const std::string& toml) {
    try {
      ParseScenario(toml, "s.toml");
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(error_of(""), "");
  EXPECT_NE(error_of("[verify]\nvision_rate_hz = 2.0\n").find("verify.vision_rate_hz: 2.0 Hz takes frames further apart"),
            std::string::npos);
  EXPECT_NE(error_of("[verify]\ncontrol_rate_hz = 5.3\n").find("verify.control_rate_hz: 5.3 Hz does not take a frame at every node"),
            std::string::npos);
  EXPECT_NE(error_of("[synthesis]\ncontrol_period_s = 3.0\n").find("synthesis.control_period_s: 3.0 s is longer than one interval"),
            std::string::npos);
  EXPECT_EQ(error_of("[synthesis]\ncontrol_period_s = 0.0\n[verify]\nvision_rate_hz = 2.0\n"), "");
}

}  // namespace
}  // namespace rcvs::funnel
