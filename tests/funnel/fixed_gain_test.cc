// The fixed-gain funnel with the per-channel error bound (docs/theory.md § Fixed-gain funnel,
// § Per-channel error model): the channel basis, the per-channel fit, the interval bounds with
// the basis rotation, and — on a real SDPA certificate of a small horizon — the decrease
// condition's temporal decomposition, the S-procedure against sampled V̇ with every channel on
// its own bound, the control condition against sampled torques, and the funnel.json round trip.
#include <cmath>
#include <memory>
#include <random>

#include <gtest/gtest.h>

#include "core/error.h"
#include "dynamics/mrp.h"
#include "errormodel/error_model.h"
#include "funnel/certificate.h"
#include "funnel/gamma_iteration.h"
#include "guidance/pointing.h"
#include "sdp/solver.h"
#include "verify/verify.h"

namespace rcvs::funnel {
namespace {

double MaxEig(const MatX& M) { return Eigen::SelfAdjointEigenSolver<MatX>(0.5 * (M + M.transpose())).eigenvalues().maxCoeff(); }

TEST(ErrorChannelBasis, IsOrthogonalAndRowZeroReadsTheRollAboutTheBoresight) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-0.25, 0.25);  // |σ| < 1: DcmToMrp returns the same set
  for (int trial = 0; trial < 20; ++trial) {
    const Vec3 sigma(u(rng), u(rng), u(rng));
    const Mat6 T = errormodel::ErrorChannelBasis(sigma);
    EXPECT_LT((T * T.transpose() - Mat6::Identity()).norm(), 1e-12);
    // A small rotation δθ about body axis i: dcm_BN ← (I − [δθ×]) dcm_BN.  Its MRP change, read
    // by T, is (1 + |σ|²)δθ/4 along row i alone (rows 0, 1, 2 = body x, y, z).
    for (int i = 0; i < 3; ++i) {
      const double h = 1e-6;
      Vec3 dtheta = Vec3::Zero();
      dtheta[i] = h;
      const Mat3 dcm = (Mat3::Identity() - Skew(dtheta)) * dynamics::MrpToDcm(sigma);
      Vec6 d = Vec6::Zero();
      d.head<3>() = dynamics::DcmToMrp(dcm) - sigma;
      const Vec6 read = T * d;
      const double expect = (1.0 + sigma.squaredNorm()) * h / 4.0;
      for (int r = 0; r < 3; ++r) EXPECT_NEAR(read[r], r == i ? expect : 0.0, 1e-11) << "axis " << i << " row " << r;
    }
  }
  EXPECT_EQ(errormodel::ErrorChannelSize(0) + errormodel::ErrorChannelSize(1) + errormodel::ErrorChannelSize(2), 6);
  EXPECT_EQ(errormodel::ErrorChannelFirstRow(2), 3);
}

// σ ↦ B(σ)ᵀ/(1+|σ|²) — the rotation whose Rodrigues parameters are σ — is 2-Lipschitz in the
// 2-norm (docs/theory.md § Per-channel error model): never exceeded on random pairs up to
// |σ| = 1, and reached near σ = 0.
TEST(ErrorChannelBasis, TheBasisIsTwoLipschitz) {
  std::mt19937_64 rng(9);
  std::normal_distribution<double> n01(0, 1);
  std::uniform_real_distribution<double> u01(0, 1);
  for (double S : {0.1, 0.5, 1.0}) {
    double worst = 0.0;
    for (int trial = 0; trial < 20000; ++trial) {
      Vec3 a(n01(rng), n01(rng), n01(rng)), v(n01(rng), n01(rng), n01(rng));
      a *= S * std::cbrt(u01(rng)) / a.norm();
      const Vec3 b = a + (trial % 2 ? 1e-3 : 0.3) * S * u01(rng) * v.normalized();
      const double ratio = Eigen::JacobiSVD<Mat6>(errormodel::ErrorChannelBasis(a) - errormodel::ErrorChannelBasis(b)).singularValues()(0) /
                           (a - b).norm();
      worst = std::max(worst, ratio);
    }
    EXPECT_LE(worst, 2.0) << "S " << S;
    EXPECT_GE(worst, 1.98) << "S " << S;
  }
}

// Samples whose channel norms are known: the fit of each channel is the tightest affine bound
// of its projected norms times the safety factor, at r = 0.8.
TEST(ChannelFit, IsTheScalarConstructionOnEachChannelsProjection) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const std::vector<double> stamps = {0.0, 1.0, 2.0};
  const std::vector<Vec3> sigma = {Vec3(0.1, -0.2, 0.05), Vec3(0.12, -0.19, 0.06), Vec3(0.14, -0.18, 0.07)};
  std::vector<errormodel::ErrorSample> nominal(3), slope;
  for (int k = 0; k < 3; ++k) {
    nominal[k].stamp = k;
    nominal[k].e = errormodel::ErrorChannelBasis(sigma[k]).transpose() * (Vec6() << 0.05, 0.004, 0.003, 0.001, 0.0, 0.0).finished();
  }
  for (int i = 0; i < 60; ++i) {
    errormodel::ErrorSample smp;
    smp.stamp = i % 3;
    for (int j = 0; j < 6; ++j) smp.eta[j] = 0.8 * (u(rng) - 0.5);
    const double a = smp.eta.norm();
    // roll grows with |η̃| (slope 0.5), the line of sight barely (0.05), the rate not at all.
    const Vec6 chan = (Vec6() << 0.05 + 0.5 * a * u(rng), 0.004 + 0.05 * a * u(rng), 0.0, 0.001 * u(rng), 0.0, 0.0).finished();
    smp.e = errormodel::ErrorChannelBasis(sigma[smp.stamp]).transpose() * chan;
    slope.push_back(smp);
  }
  errormodel::ErrorModelOptions opt;
  opt.method = errormodel::ErrorModelMethod::kEnvelope;
  opt.r = 0.8;
  opt.slope_safety = 1.2;
  opt.envelope_weight = 0.5;
  const errormodel::ErrorProfile p = errormodel::BuildErrorModel(stamps, nominal, slope, opt, sigma);
  ASSERT_EQ(p.channels.size(), 3u);
  EXPECT_FALSE(p.Validate().has_value());
  for (int c = 0; c < 3; ++c) {
    for (int k = 0; k < 3; ++k) {
      std::vector<double> a = {0.0}, b = {(errormodel::ErrorChannelBasis(sigma[k]) * nominal[k].e).segment(errormodel::ErrorChannelFirstRow(c), errormodel::ErrorChannelSize(c)).norm()};
      for (const auto& smp : slope) {
        if (smp.stamp != k) continue;
        a.push_back(smp.eta.norm());
        b.push_back((errormodel::ErrorChannelBasis(sigma[k]) * smp.e).segment(errormodel::ErrorChannelFirstRow(c), errormodel::ErrorChannelSize(c)).norm());
      }
      const errormodel::AffineBound fit = errormodel::TightestAffineBound(a, b, 0.4);
      EXPECT_NEAR(p.channels[c].s[k], 1.2 * fit.s, 1e-14) << c << " " << k;
      EXPECT_NEAR(p.channels[c].l[k], 1.2 * fit.l, 1e-14) << c << " " << k;
    }
  }
  // The channels are tighter than the scalar bound where the error has no component.
  EXPECT_LT(p.channels[1].s[0], 0.3 * p.s[0]);
  EXPECT_LT(p.channels[2].l[0], 0.1 * p.l[0]);
  // Every fitted sample is covered, per channel, and the JSON round trip keeps the channels.
  const errormodel::CoverageReport cov = errormodel::Coverage(p, slope);
  ASSERT_EQ(cov.channel_covered.size(), 3u);
  for (int c = 0; c < 3; ++c) EXPECT_EQ(cov.channel_covered[c], cov.samples);
  const errormodel::ErrorProfile back = errormodel::ErrorModelFromJson(errormodel::ErrorModelToJson(p, cov, opt), "test");
  ASSERT_EQ(back.channels.size(), 3u);
  EXPECT_EQ(back.channels[0].s, p.channels[0].s);
  EXPECT_EQ(back.sigma_nom[2], p.sigma_nom[2]);
}

// A small fixed-gain certificate: 6 nodes, the synthetic scalar profile plus per-channel bounds
// (roll ≫ line of sight), the direct channel, SDPA.
struct FixedGainCertificate {
  Scenario s;
  guidance::NominalTrajectory nominal;
  errormodel::ErrorProfile errors;
  std::unique_ptr<FunnelProblem> p;
  FunnelSynthesis syn;
};

const FixedGainCertificate& Small() {
  static const FixedGainCertificate* c = [] {
    auto* out = new FixedGainCertificate;
    out->s = DefaultScenario();
    out->s.horizon.nodes = 6;
    out->s.synthesis.samples_per_interval = 500;
    out->s.synthesis.mu_search = false;
    out->s.synthesis.offset_budget_search = false;
    out->s.synthesis.mu = 0.05;
    out->s.synthetic_error.range_exponent = 0.0;
    out->nominal = guidance::SimulateNominal(out->s);
    out->errors = errormodel::SyntheticErrorProfile(out->s, out->nominal);
    const size_t n = out->errors.t.size();
    const double sc[3] = {0.1, 0.02, 0.005}, lc[3] = {0.02, 0.004, 0.002};
    for (int c = 0; c < 3; ++c) out->errors.channels.push_back({std::vector<double>(n, sc[c]), std::vector<double>(n, lc[c])});
    const guidance::NominalInterpolator interp(out->nominal, out->s.ego.inertia_kg_m2);
    for (double t : out->errors.t) out->errors.sigma_nom.push_back(interp.State(t).head<3>());
    out->p = std::make_unique<FunnelProblem>(out->s, out->nominal, out->errors, NonlinearityChannel::kDirect,
                                             GainSource::kTracking);
    GammaIterationOptions o;
    o.threads = 2;
    out->syn = RunGammaIteration(*out->p, *sdp::MakeSdpaBackend(), o);
    return out;
  }();
  return *c;
}

TEST(FixedGainFunnel, ConvergesWithTheTrackingGainAndTheIntervalBoundsCoverTheStamps) {
  const auto& c = Small();
  ASSERT_TRUE(c.syn.converged) << c.syn.message;
  const auto& p = *c.p;
  for (int k = 0; k < p.num_nodes(); ++k) {
    // K̃ is the tracking law's linearisation: a stabilising PD on the pointing axes.
    const MatX& K = p.nodes()[k].K_fixed;
    ASSERT_EQ(K.rows(), 3);
    EXPECT_LT((c.syn.solution.K[k] - K).norm(), 1e-12);
    EXPECT_LT((c.syn.solution.Y[k] - K * c.syn.solution.Q[k]).norm(), 1e-9);
    const Eigen::EigenSolver<Mat6> es(p.nodes()[k].A + p.B() * K);
    EXPECT_LT(es.eigenvalues().real().maxCoeff(), 0.0) << "node " << k;
  }
  std::mt19937_64 rng(4);
  for (int j = 0; j + 1 < p.num_nodes(); ++j) {
    // δ_j bounds the basis change at every t of the interval, not only at the rows.
    const FunnelInterval& iv = p.intervals()[j];
    std::uniform_real_distribution<double> ut(p.nodes()[j].t, p.nodes()[j + 1].t);
    for (int i = 0; i < 200; ++i) {
      const Mat6 dT = errormodel::ErrorChannelBasis(p.nominal().State(ut(rng)).head<3>()) - iv.basis;
      EXPECT_LE(Eigen::JacobiSVD<Mat6>(dT).singularValues()(0), iv.basis_rotation) << "interval " << j;
    }
  }
  for (const auto& iv : p.intervals()) {
    EXPECT_GE(iv.basis_rotation, 0.0);
    EXPECT_LT(iv.basis_rotation, 0.1);  // 10 s intervals through the slew
    EXPECT_GE(iv.s_c[0], 0.1);
    EXPECT_GE(iv.l_c[1], 0.004);
    EXPECT_LE(iv.l_c[1], 0.004 + iv.basis_rotation * (0.02 + 0.004 + 0.002) + 1e-15);
  }
}

// M(σ) of the interval (FOH Ã, K̃, Q) is the Bernstein combination of the three vertex matrices
// the builder imposes, so the three LMIs imply the DMI on the whole interval.
TEST(FixedGainFunnel, DecreaseMatrixIsTheBernsteinCombinationOfTheThreeVertices) {
  const auto& c = Small();
  ASSERT_TRUE(c.syn.converged);
  const auto& p = *c.p;
  const auto& sol = c.syn.solution;
  for (int j = 0; j + 1 < p.num_nodes(); ++j) {
    const double t0 = p.nodes()[j].t, t1 = p.nodes()[j + 1].t;
    // The vertices verification checks (DecreaseVertexMatrices) against M(t) evaluated directly.
    const auto [M00, M11, M01] = DecreaseVertexMatrices(p, sol, j);
    EXPECT_LE(MaxEig(M00), 1e-6 * M00.norm());
    EXPECT_LE(MaxEig(M11), 1e-6 * M11.norm());
    EXPECT_LE(MaxEig(M01), 1e-6 * M01.norm());
    for (double sg : {0.0, 0.3, 0.77}) {
      const MatX direct = DecreaseConditionMatrix(p, sol, t0 + sg * (t1 - t0));
      const MatX bern = (1 - sg) * (1 - sg) * M00 + 2 * sg * (1 - sg) * M01 + sg * sg * M11;
      EXPECT_LT((direct - bern).norm(), 1e-9 * std::max(1.0, direct.norm())) << "interval " << j << " sigma " << sg;
    }
  }
}

// The S-procedure, sampled: on ∂E_Q(t) outside the μ-region, with every channel's error on its
// own bound (random directions and the direction that maximises V̇) and the true remainder, V̇ ≤ −λ_V V;
// and the torque K̃(η̃ + ẽ) stays in R_max's box on each axis, also in each axis's worst case.
TEST(FixedGainFunnel, SampledVdotAndTorqueRespectTheCertificateWithEveryChannelOnItsBound) {
  const auto& c = Small();
  ASSERT_TRUE(c.syn.converged);
  const auto& p = *c.p;
  const auto& sol = c.syn.solution;
  std::mt19937_64 rng(11);
  std::normal_distribution<double> n01;
  std::uniform_real_distribution<double> u01;
  const double T = p.nodes().back().t;
  int checked = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    const double t = T * u01(rng) * 0.999;
    double sg;
    const int j = p.IntervalAt(t, &sg);
    const Mat6 Q = QAt(p, sol.Q, t), Qi = Q.inverse();
    const Mat6 Qdot = (sol.Q[j + 1] - sol.Q[j]) / (p.nodes()[j + 1].t - p.nodes()[j].t);
    Vec6 z;
    for (int i = 0; i < 6; ++i) z[i] = n01(rng);
    const Vec6 eta = Eigen::LLT<Mat6>(Q).matrixL() * z.normalized();  // V = 1
    if (eta.squaredNorm() < sol.constants.mu) continue;
    const MatX K = p.FixedGainAt(t);
    const FunnelInterval& iv = p.intervals()[j];
    const Vec6 worst = (p.B() * K).transpose() * (Qi * eta);
    Vec6 e = Vec6::Zero();
    for (int ch = 0; ch < 3; ++ch) {
      const MatX Pc = iv.basis.middleRows(errormodel::ErrorChannelFirstRow(ch), errormodel::ErrorChannelSize(ch));
      VecX d = Pc * worst;
      if (trial % 2) {
        for (int i = 0; i < d.size(); ++i) d[i] = n01(rng);
      }
      e += Pc.transpose() * ((iv.s_c[ch] * eta.norm() + iv.l_c[ch]) * d.normalized());
    }
    const Vec6 etadot = (p.A_at(t) + p.B() * K) * eta + p.B() * K * e + p.Remainder(eta, t);
    const double V = eta.dot(Qi * eta);
    const double Vdot = 2.0 * eta.dot(Qi * etadot) - eta.dot(Qi * Qdot * Qi * eta);
    EXPECT_LE(Vdot, -sol.constants.lambda_V * V + 1e-7) << "t = " << t;
    // The torque, axis by axis (the box the control condition proves): on this η̃ with this
    // error, and on the axis's own worst case, η̃ = Qk_i/√(k_iᵀQk_i) on ∂E_Q(t) and each channel's
    // error on its bound along P_c k_i.
    const Mat3 R = (1 - sg) * c.syn.original[j].R_max + sg * c.syn.original[j + 1].R_max;
    const Vec3 xi = K * (eta + e);
    for (int i = 0; i < 3; ++i) {
      EXPECT_LE(xi(i) * xi(i), R(i, i) * (1.0 + 1e-7)) << "t = " << t << " axis " << i;
      const Vec6 k_i = K.row(i).transpose();
      const Vec6 eta_i = Q * k_i / std::sqrt(k_i.dot(Q * k_i));
      Vec6 e_i = Vec6::Zero();
      for (int ch = 0; ch < 3; ++ch) {
        const MatX Pc = iv.basis.middleRows(errormodel::ErrorChannelFirstRow(ch), errormodel::ErrorChannelSize(ch));
        const VecX d = Pc * k_i;
        if (d.norm() > 0.0) e_i += Pc.transpose() * ((iv.s_c[ch] * eta_i.norm() + iv.l_c[ch]) * d.normalized());
      }
      const double torque_i = k_i.dot(eta_i + e_i);
      EXPECT_LE(torque_i * torque_i, R(i, i) * (1.0 + 1e-7)) << "t = " << t << " axis " << i << " (its worst case)";
    }
    ++checked;
  }
  EXPECT_GT(checked, 1000);
}

TEST(FixedGainFunnel, VerifiesAndTheCertificateFileRoundTrips) {
  const auto& c = Small();
  ASSERT_TRUE(c.syn.converged);
  const auto& p = *c.p;
  std::vector<Mat3> R_max;
  for (const auto& nb : c.syn.original) R_max.push_back(nb.R_max);
  const verify::DenseCheckResult dense = verify::DenseCertificateCheck(p, c.syn.solution, c.syn.bound, R_max, 10);
  EXPECT_TRUE(dense.holds);
  const nlohmann::json j = FunnelToJson(p, c.syn, c.nominal);
  EXPECT_EQ(j.at("gain_schedule"), "tracking");
  EXPECT_EQ(FunnelGainFromJson(j, "f"), GainSource::kTracking);
  const QProblemSolution back = FunnelSolutionFromJson(p, j, "f");
  for (size_t k = 0; k < back.multipliers.size(); ++k) {
    for (int ch = 0; ch < 3; ++ch) {
      EXPECT_DOUBLE_EQ(back.multipliers[k].lambda_c[ch], c.syn.solution.multipliers[k].lambda_c[ch]);
      EXPECT_DOUBLE_EQ(back.multipliers[k].alpha_c[ch], c.syn.solution.multipliers[k].alpha_c[ch]);
      EXPECT_DOUBLE_EQ(back.constants.s_qc[k][ch], c.syn.solution.constants.s_qc[k][ch]);
    }
    for (int i = 0; i < 3; ++i) EXPECT_DOUBLE_EQ(back.constants.ctrl_shrink[k](i), c.syn.solution.constants.ctrl_shrink[k](i));
  }
  EXPECT_TRUE(verify::DenseCertificateCheck(p, back, c.syn.bound, R_max, 10).holds);
  // The law the certificate states is the FOH of K between nodes, also after the round trip.
  const double t = 0.37 * p.nodes()[1].t + 0.63 * p.nodes()[2].t;
  EXPECT_LT((GainAt(p, back, t) - p.FixedGainAt(t)).norm(), 1e-12);
  // A file of the other gain schedule is refused by name.
  const FunnelProblem lmi(c.s, c.nominal, c.errors, NonlinearityChannel::kDirect, GainSource::kLmi);
  try {
    FunnelSolutionFromJson(lmi, j, "f.json");
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("gain_schedule"), std::string::npos) << e.what();
  }
}

// "auto": the tracking gain when it certifies; the LMI gain when it does not (here: a bandwidth
// whose torque for the error alone exceeds the room).  Every candidate is recorded.
TEST(FixedGainFunnel, AutoKeepsTheTrackingGainWhenItCertifiesAndFallsBackToTheLmiGain) {
  const auto& c = Small();
  Scenario s = c.s;
  s.synthesis.gain_schedule = std::nullopt;
  s.synthesis.nonlinearity_channel = NonlinearityChannel::kDirect;
  GammaIterationOptions o;
  o.threads = 2;
  const auto backend = sdp::MakeSdpaBackend();
  std::optional<FunnelProblem> chosen;
  const FunnelSynthesis syn = SynthesizeOverChannels(s, c.nominal, c.errors, *backend, o, &chosen);
  ASSERT_TRUE(syn.converged) << syn.message;
  ASSERT_EQ(syn.channel_search.size(), 1u);
  EXPECT_EQ(chosen->gain_schedule(), GainSource::kTracking);
  const FunnelNode& last = chosen->nodes().back();
  EXPECT_NEAR(ComputeTerminalPointingBound(QToPhysical(*chosen, syn.solution.Q.back()), last.sigma_nom,
                                           guidance::PointingGuidance(s).PointingErrorDeg(last.sigma_nom, last.t))
                  .bound_deg,
              syn.channel_search[0].terminal_bound_deg, 1e-12);

  // A gain far too stiff: with frames 0.2 s apart its prediction grows by e^(|A + BK| h) within a
  // period and the hold's bound cannot close (docs/theory.md § Sampled-data feedback); in
  // continuous time the error's torque share exceeds the room.  Either way "auto" falls back.
  s.synthesis.tracking_bandwidth_rad_s = 3.0;
  s.uncertainty = UncertaintyConfig::None();  // h = 0: continuous-time feedback, no latency
  for (const double h : {0.2, 0.0}) {
    s.synthesis.control_period_s = h;
    const FunnelSynthesis fallback = SynthesizeOverChannels(s, c.nominal, c.errors, *backend, o, &chosen);
    ASSERT_EQ(fallback.channel_search.size(), 2u);
    EXPECT_FALSE(fallback.channel_search[0].converged);
    EXPECT_NE(fallback.channel_search[0].message.find(h > 0 ? "synthesis.control_period_s: h = 0.2 s is too long" : "torque"),
              std::string::npos)
        << fallback.channel_search[0].message;
    EXPECT_TRUE(fallback.converged) << fallback.message;
    EXPECT_EQ(chosen->gain_schedule(), GainSource::kLmi);
  }
}

}  // namespace
}  // namespace rcvs::funnel
