// The certificate at the camera rate (docs/theory.md § Sampled-data feedback): the Grönwall bounds
// of the prediction error against the simulated law on random frames, h = 0 as the
// continuous-time case, and a period too long to certify reported as the reason.
#include <algorithm>
#include <random>

#include <gtest/gtest.h>

#include "core/error.h"
#include "dynamics/integrator.h"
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
TEST(SampledData, TheHoldsTermsAreTheLemmaWrittenOutAgain) {
  HeldSmall sm;
  const FunnelProblem p(sm.s, sm.nominal, sm.errors, NonlinearityChannel::kDirect, GainSource::kTracking);
  const auto bound = FunnelLikeBound(p.num_nodes(), 1.0);
  const std::vector<SampledDataBound> held = SampledDataErrorBounds(p, bound, 0.5);
  const std::vector<RemainderBound> rem = RigorousRemainderBound(p, bound, 1.0);
  const double h = p.control_period();
  ASSERT_GT(h, 0.0);
  auto n2 = [](const MatX& M) { return Eigen::JacobiSVD<MatX>(M).singularValues()(0); };
  auto rel = [](double x) { return 1e-12 * std::max(1.0, std::abs(x)); };
  for (int j = 0; j + 1 < p.num_nodes(); ++j) {
    const SampledDataBound& hb = held[j];
    const FunnelInterval& iv = p.intervals()[j];
    double as = 0, ao = 0, ass = 0, aso = 0, aos = 0, aoo = 0, kB = 0, acl = 0;
    std::array<double, 3> kc{};
    for (const int k : {j, j + 1}) {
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
    const double gs = rem[j].linearisation + rem[j].higher_order_sigma, go = rem[j].linearisation + rem[j].higher_order_omega;
    const double d = rem[j].defect;
    // Roll and line of sight are the attitude channels (rows σ), the third the rate (rows ω).
    const double S = iv.s_c[0] + iv.s_c[1] + iv.s_c[2], L = iv.l_c[0] + iv.l_c[1] + iv.l_c[2];
    const double Ss = iv.s_c[0] + iv.s_c[1], Ls = iv.l_c[0] + iv.l_c[1], So = iv.s_c[2], Lo = iv.l_c[2];
    const double grow = std::exp(acl * h);
    const double b = kB * grow + (kc[0] * iv.s_c[0] + kc[1] * iv.s_c[1] + kc[2] * iv.s_c[2]) + kB * (grow - 1) * S;
    const double c0 = (kc[0] * iv.l_c[0] + kc[1] * iv.l_c[1] + kc[2] * iv.l_c[2]) + kB * (grow - 1) * L + 2 * d;
    const double a = as + ao + gs + go, phi = (std::exp(a * h) - 1) / a, c1 = phi * (a + b);
    const double aA = as + ao, phiA = (std::exp(aA * h) - 1) / aA;
    const double P = phiA * (aA * S + (gs + go) * (1 + c1));
    const double Qe = phiA * (aA * L + (gs + go) * phi * c0 + 2 * d);
    const double ps = h * (ass * (Ss + P) + aso * (So + P) + gs * (1 + c1));
    const double qs = h * (ass * (Ls + Qe) + aso * (Lo + Qe) + gs * phi * c0 + d);
    const double po = h * (aos * (Ss + P) + aoo * (So + P) + go * (1 + c1));
    const double qo = h * (aos * (Ls + Qe) + aoo * (Lo + Qe) + go * phi * c0 + d);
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

TEST(SampledData, TheSimulatedLawStaysWithinTheGronwallBounds) {
  HeldSmall sm;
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
    const Mat6 L = Eigen::LLT<Mat6>(Mat6((1 - sg) * bound[j] + sg * bound[j + 1])).matrixL();
    Vec6 z;
    for (int i = 0; i < 6; ++i) z[i] = g(rng);
    const Vec6 eta_k = L * z.normalized() * std::pow(u01(rng), 1.0 / 6.0) * 0.9;
    const double n_k = eta_k.norm();
    Vec6 e_k = Vec6::Zero();
    for (int c = 0; c < errormodel::kNumErrorChannels; ++c) {
      const MatX Pc = iv.basis.middleRows(errormodel::ErrorChannelFirstRow(c), errormodel::ErrorChannelSize(c));
      VecX d(Pc.rows());
      for (int i = 0; i < d.size(); ++i) d[i] = g(rng);
      e_k += Pc.transpose() * ((iv.s_c[c] * n_k + iv.l_c[c]) * d.normalized());
    }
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

TEST(SampledData, APeriodTooLongToCertifyIsTheReason) {
  HeldSmall sm;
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
  ok.s.synthesis.control_period_s = 0.9 * longest;
  ok.s.synthesis.tracking_bandwidth_rad_s = 0.5;
  const FunnelProblem p2(ok.s, ok.nominal, ok.errors, NonlinearityChannel::kDirect, GainSource::kTracking);
  EXPECT_LT(SampledDataErrorBounds(p2, in.bound, 0.5)[0].c1, 1.0);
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
