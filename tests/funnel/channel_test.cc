// The nonlinearity channels (docs/theory.md § Nonlinearity channels): the direct channel's
// data, its γ against an independent evaluation of the remainder, its decrease LMI against the
// S-procedure quadratic form it stands for, and the channel choice of "auto".
#include <memory>
#include <random>

#include <gtest/gtest.h>

#include "core/error.h"
#include "funnel/certificate.h"
#include "funnel/gamma_iteration.h"
#include "funnel/mproblem.h"
#include "guidance/pointing.h"
#include "sdp/solver.h"
#include "verify/verify.h"

namespace rcvs::funnel {
namespace {

struct Setup {
  Scenario s = DefaultScenario();
  guidance::NominalTrajectory nom = guidance::SimulateNominal(s);
  FunnelProblem paper{s, nom, errormodel::SyntheticErrorProfile(s, nom), NonlinearityChannel::kPaper};
  FunnelProblem direct{s, nom, errormodel::SyntheticErrorProfile(s, nom), NonlinearityChannel::kDirect};
};
const Setup& S() {
  static const Setup setup;
  return setup;
}

TEST(NonlinearityChannel, DirectChannelIsTheIdentityAndThePaperChannelIsUnchanged) {
  EXPECT_EQ(S().direct.E(), MatX::Identity(6, 6));
  EXPECT_EQ(S().direct.F(), MatX::Identity(6, 6));
  EXPECT_EQ(S().direct.G_tilde().rows(), 6);
  // The paper's E (6×12), F (12×6): ‖E‖‖F‖ ≈ 4.43 (the inflation the direct channel removes).
  ASSERT_EQ(S().paper.E().rows(), 6);
  ASSERT_EQ(S().paper.E().cols(), 12);
  ASSERT_EQ(S().paper.F().rows(), 12);
  const double nE = Eigen::JacobiSVD<MatX>(S().paper.E()).singularValues()(0);
  const double nF = Eigen::JacobiSVD<MatX>(S().paper.F()).singularValues()(0);
  EXPECT_NEAR(nE * nF, 4.43, 0.01);
  EXPECT_EQ(EnumName(NonlinearityChannel::kDirect), "direct");
  EXPECT_THROW(ParseEnum<NonlinearityChannel>("diagonal", "synthesis.nonlinearity_channel"), InputError);
}

// γ of the direct channel is sup ‖g̃‖/‖η̃‖, with g̃ evaluated here from the attitude dynamics
// itself (f(x̄+η) − f(x̄) − A_FOH η, not FunnelProblem::Remainder); the M-problem's sampled
// maximum must equal the largest ratio over the same samples, and bound every sample.
TEST(NonlinearityChannel, DirectGammaIsTheLargestRemainderRatioOfIndependentlyEvaluatedSamples) {
  const FunnelProblem& p = S().direct;
  std::vector<Mat6> bound(p.num_nodes(), 0.25 * Mat6::Identity());
  MProblemOptions mo;
  mo.samples_per_interval = 300;
  mo.seed = 3;
  const MProblemResult mp = SolveMProblem(p, bound, mo);
  const Mat6 D = p.D(), Dinv = D.inverse();
  for (int j = 0; j + 1 < p.num_nodes(); j += 6) {
    // The worst sample reproduces γ_j from first principles.
    const double t = mp.worst_t[j];
    const Vec6 eta_s = mp.worst_eta[j];
    const Vec6 xbar = p.nominal().State(t);
    const Vec3 ubar = p.nominal().Torque(t);
    double sg;
    const int jj = p.IntervalAt(t, &sg);
    const Mat6 A_phys = (1 - sg) * p.nodes()[jj].A_phys + sg * p.nodes()[jj + 1].A_phys;
    const Vec6 eta = Dinv * eta_s;
    const Vec6 g = p.body().AttitudeRhs(xbar + eta, ubar) - p.body().AttitudeRhs(xbar, ubar) - A_phys * eta;
    EXPECT_NEAR(mp.gamma[j], (D * g).norm() / eta_s.norm(), 1e-9 * mp.gamma[j]);
    // And no other sample of the interval exceeds it.
    std::mt19937_64 rng(100 + j);
    std::uniform_real_distribution<double> u01(0, 1);
    for (int i = 0; i < 200; ++i) {
      const double sg2 = u01(rng);
      const double t2 = p.nodes()[j].t + sg2 * (p.nodes()[j + 1].t - p.nodes()[j].t);
      const Vec6 e2 = 0.5 * SampleUnitBall6(rng, true);
      EXPECT_LE(p.Remainder(e2, t2).norm() / e2.norm(), 1.5 * mp.gamma[j] + 1e-12);
    }
  }
}

// The decrease LMI with the direct channel is the S-procedure certificate of
//   V̇ + λ_V V ≤ 0  for every η̃ and every remainder w with ‖w‖ ≤ γ‖η̃‖.
// On A = −aI + S (S skew), Q = I, Y = 0 the true condition holds iff 2a ≥ λ_V + 2γ (w aligned
// with η̃ is the worst case), and the LMI's Schur complement −2a + λ_V + τ̃ + γ²/τ̃ (+ the
// negligible e- and μ-columns) is ≤ 0 for some τ̃ iff the same inequality holds (τ̃ = γ).  So
// the LMI must be satisfiable just above the threshold and unsatisfiable just below it: a
// mis-assembled γ column (γ → 2γ, F ↔ E, a missing block) moves the threshold and fails here.
TEST(NonlinearityChannel, DirectChannelLmiIsSatisfiableExactlyWhenTheDecreaseHoldsForEveryAdmissibleRemainder) {
  const FunnelProblem& p = S().direct;
  const double gamma = 0.05, lambda_V = 0.01, alpha = 1e7, tau_e = 1e-10;
  Mat6 Skew = Mat6::Zero();
  std::mt19937_64 rng(9);
  std::normal_distribution<double> n01(0, 1);
  for (int i = 0; i < 6; ++i)
    for (int k = i + 1; k < 6; ++k) Skew(i, k) = n01(rng), Skew(k, i) = -Skew(i, k);
  const double BBt = (p.B() * p.B().transpose()).eval().norm();
  const double threshold = lambda_V + 2 * gamma + 1.0 / alpha + tau_e * BBt;  // = 2a at the edge
  auto lmi_holds = [&](double a) {
    const Mat6 A = -a * Mat6::Identity() + Skew;
    for (int k = -60; k <= 60; ++k) {
      const IntervalMultipliers m{gamma * std::exp(0.01 * k), tau_e, alpha, 1.0};
      QProblemConstants c;  // the paper's form: the μ-region column of α̃
      c.lambda_V = lambda_V;
      c.s_q = {0.0};
      c.R = {0.0};
      const MatX M = DmiMatrixNumeric(p, A, Mat6::Identity(), MatX::Zero(3, 6), Mat6::Zero(), m, gamma, c, 0);
      EXPECT_EQ(M.rows(), 6 + 6 + 6 + 3 + 6 + 6);
      if (Eigen::SelfAdjointEigenSolver<MatX>(M).eigenvalues().maxCoeff() <= 0.0) return true;
    }
    return false;
  };
  const double a_hi = 0.5 * threshold * (1 + 2e-3), a_lo = 0.5 * threshold * (1 - 2e-3);
  EXPECT_TRUE(lmi_holds(a_hi));
  EXPECT_FALSE(lmi_holds(a_lo));
  // The decrease itself, evaluated directly (V = |η̃|², V̇ = 2η̃ᵀ(Aη̃ + w)) on admissible samples.
  double worst_hi = -INFINITY, worst_lo = -INFINITY;
  for (int i = 0; i < 20000; ++i) {
    Vec6 eta, w;
    for (int k = 0; k < 6; ++k) eta[k] = n01(rng), w[k] = n01(rng);
    if (i % 2 == 0) w = eta;  // the aligned worst case
    w *= gamma * eta.norm() / w.norm();
    for (double a : {a_hi, a_lo}) {
      const Mat6 A = -a * Mat6::Identity() + Skew;
      const double v = (2 * eta.dot(A * eta + w) + lambda_V * eta.squaredNorm()) / eta.squaredNorm();
      (a == a_hi ? worst_hi : worst_lo) = std::max(a == a_hi ? worst_hi : worst_lo, v);
    }
  }
  EXPECT_LE(worst_hi, 0.0);
  EXPECT_GT(worst_lo, 0.0);  // the LMI was right to refuse
}

TEST(NonlinearityChannel, AutoKeepsTheLargerConvergedFunnelAndRecordsBothAndTheFileNamesTheChannel) {
  Scenario s = S().s;
  s.synthesis.nonlinearity_channel = std::nullopt;
  s.synthesis.gain_schedule = GainSource::kLmi;  // the channel choice alone (the gain choice: fixed_gain_test.cc)
  const auto backend = sdp::MakeSdpaBackend();
  GammaIterationOptions o;
  o.threads = 2;
  std::optional<FunnelProblem> chosen;
  const FunnelSynthesis syn = SynthesizeOverChannels(s, S().nom, errormodel::SyntheticErrorProfile(s, S().nom), *backend, o, &chosen);
  ASSERT_TRUE(syn.converged) << syn.message;
  ASSERT_EQ(syn.channel_search.size(), 2u);
  ASSERT_TRUE(chosen.has_value());
  double best = -INFINITY;
  NonlinearityChannel best_channel = NonlinearityChannel::kPaper;
  for (const auto& c : syn.channel_search) {
    if (c.converged && c.log_det_Q0 > best) {
      best = c.log_det_Q0;
      best_channel = c.channel;
    }
  }
  EXPECT_EQ(chosen->channel(), best_channel);
  EXPECT_DOUBLE_EQ(syn.solution.log_det_Q0, best);
  // With one sdp::SolveCache, as the synthesize stage runs it: the same funnel bit for bit, and
  // the second channel's μ search at γ = 0 (where the channel does not enter) is the first's.
  GammaIterationOptions oc = o;
  oc.solver.cache = std::make_shared<sdp::SolveCache>();
  std::optional<FunnelProblem> chosen_cached;
  const FunnelSynthesis cached =
      SynthesizeOverChannels(s, S().nom, errormodel::SyntheticErrorProfile(s, S().nom), *backend, oc, &chosen_cached);
  EXPECT_GE(oc.solver.cache->hits(), static_cast<int>(syn.mu_search.size()));
  ASSERT_TRUE(cached.converged) << cached.message;
  EXPECT_EQ(chosen_cached->channel(), best_channel);
  EXPECT_EQ(cached.solution.log_det_Q0, syn.solution.log_det_Q0);
  ASSERT_EQ(cached.solution.Q.size(), syn.solution.Q.size());
  for (std::size_t k = 0; k < syn.solution.Q.size(); ++k) {
    EXPECT_TRUE(cached.solution.Q[k] == syn.solution.Q[k]) << k;
    EXPECT_TRUE(cached.solution.Y[k] == syn.solution.Y[k]) << k;
  }
  ASSERT_EQ(cached.channel_search.size(), syn.channel_search.size());
  for (std::size_t c = 0; c < syn.channel_search.size(); ++c) {
    EXPECT_EQ(cached.channel_search[c].log_det_Q0, syn.channel_search[c].log_det_Q0) << c;
    EXPECT_EQ(cached.channel_search[c].message, syn.channel_search[c].message) << c;
  }
  // The certificate names its channel; reading it with the other channel's problem fails.
  const nlohmann::json j = FunnelToJson(*chosen, syn, S().nom);
  EXPECT_EQ(j["nonlinearity_channel"], std::string(EnumName(best_channel)));
  EXPECT_EQ(j["channel_search"].size(), 2u);
  EXPECT_EQ(FunnelChannelFromJson(j, "f.json"), best_channel);
  const FunnelProblem& other = best_channel == NonlinearityChannel::kPaper ? S().direct : S().paper;
  EXPECT_THROW(FunnelSolutionFromJson(other, j, "f.json"), InputError);
  nlohmann::json missing = j;
  missing.erase("nonlinearity_channel");
  try {
    FunnelChannelFromJson(missing, "f.json");
    ADD_FAILURE() << "no error for a missing channel";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("f.json: nonlinearity_channel: missing"), std::string::npos) << e.what();
  }
}

// The exit constraint: asked for 90 % of the unconstrained funnel's certified terminal bound, the
// synthesis must meet it (the rigorous bound of verify, not the LMI's own linearisation), and an
// angle below the nominal's own error must be refused with the setting named.
TEST(ExitConstraint, TheCertifiedTerminalBoundOfTheFunnelMeetsTheRequestedAngle) {
  Scenario s = S().s;
  s.synthesis.nonlinearity_channel = NonlinearityChannel::kDirect;
  // The coarser grid of the scenario-file tests: the exit constraint does not depend on it, and
  // the three syntheses below take a tenth of the default grid's time.
  s.horizon.nodes = 11;
  s.synthesis.samples_per_interval = 300;
  const auto backend = sdp::MakeSdpaBackend();
  GammaIterationOptions o;
  o.threads = 2;
  auto certified_bound = [&](const Scenario& sc, FunnelSynthesis* out) -> double {
    std::optional<FunnelProblem> p;
    *out = SynthesizeOverChannels(sc, S().nom, errormodel::SyntheticErrorProfile(sc, S().nom), *backend, o, &p);
    if (!out->converged) return INFINITY;
    const FunnelNode& last = p->nodes().back();
    return ComputeTerminalPointingBound(QToPhysical(*p, out->solution.Q.back()), last.sigma_nom,
                                        guidance::PointingGuidance(sc).PointingErrorDeg(last.sigma_nom, last.t))
        .bound_deg;
  };
  FunnelSynthesis free_syn, exit_syn;
  const double free_bound = certified_bound(s, &free_syn);
  ASSERT_TRUE(free_syn.converged) << free_syn.message;
  s.synthesis.terminal_pointing_deg = 0.9 * free_bound;
  const double exit_bound = certified_bound(s, &exit_syn);
  ASSERT_TRUE(exit_syn.converged) << exit_syn.message;
  EXPECT_LE(exit_bound, s.synthesis.terminal_pointing_deg * (1 + 1e-6));
  EXPECT_LT(exit_bound, free_bound);
  s.synthesis.terminal_pointing_deg = 1e-9;
  FunnelSynthesis refused;
  try {
    certified_bound(s, &refused);
    ADD_FAILURE() << "an exit angle below the nominal's own error was accepted";
  } catch (const RunError& e) {
    EXPECT_NE(std::string(e.what()).find("synthesis.terminal_pointing_deg"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace rcvs::funnel
