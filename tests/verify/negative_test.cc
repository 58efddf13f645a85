// The verifier must be able to say no (docs/verify.md § How the verifier itself is tested).
// Each dense condition of docs/theory.md § Verification is violated alone on a real certificate
// (a small horizon synthesised by SDPA) and must be the one condition rejected, at the interval
// or node that was broken; the γ re-check must refuse a γ below the remainder and a gain above
// k̄; the Monte Carlo must see a run leave a shrunken funnel and a control leave a shrunken
// R_max at the step an independent evaluation of V and max_i ξ̃_i²/R̃_ii on the recorded trajectory
// says, start half its runs on ∂E_Q(t0) (V(0) ≈ 1), and draw worst-case errors of magnitude
// s‖η̃‖ + l in the direction that maximises V̇ — the applied torque is recomputed from the
// recorded state.  Along the certified runs V̇ + λ_V V ≤ 0 is evaluated on the true dynamics.
#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <string>

#include <gtest/gtest.h>

#include "core/eigenvalues.h"
#include "dynamics/integrator.h"

#include "funnel/gamma_iteration.h"
#include "funnel/qmax.h"
#include "guidance/pointing.h"
#include "sdp/solver.h"
#include "verify/verify.h"

namespace rcvs::verify {
namespace {

// A real certificate on a 6-node horizon (intervals of 10 s), the direct channel: the γ-iteration
// with SDPA, as `rcvs synthesize` runs it, on a problem small enough for a unit test (~1 s).
struct Certified {
  Scenario s;
  guidance::NominalTrajectory nominal;
  std::unique_ptr<funnel::FunnelProblem> p;
  funnel::FunnelSynthesis syn;
  std::vector<Mat3> R_max;  ///< scaled, per node (E_Rmax of the synthesis)
};

// Formulation: "paper" for Small() (its μ-region's conditions), "iss" for SmallIss() (the offset
// budget, docs/theory.md § Bounded-disturbance form).
Certified MakeCertified(Formulation f) {
  Certified c;
  Certified* out = &c;
  {
    out->s = DefaultScenario();
    out->s.uncertainty = UncertaintyConfig::None();  // the campaigns against the exact model (the world: vision_test.cc)
    out->s.synthesis.formulation = f;
    out->s.synthesis.entry_fraction = 1.0;  // the γ-iteration's own funnel (the premises below are its)
    out->s.horizon.nodes = 6;
    out->s.synthesis.samples_per_interval = 500;
    out->s.synthesis.mu_search = false;
    out->s.synthesis.offset_budget_search = false;
    out->s.synthetic_error.range_exponent = 0.0;  // s = s0, l = l0 exactly on every interval
    out->nominal = guidance::SimulateNominal(out->s);
    out->p = std::make_unique<funnel::FunnelProblem>(out->s, out->nominal, errormodel::SyntheticErrorProfile(out->s, out->nominal),
                                             funnel::NonlinearityChannel::kDirect);
    funnel::GammaIterationOptions o;
    o.threads = 2;
    out->syn = funnel::RunGammaIteration(*out->p, *sdp::MakeSdpaBackend(), o);
    for (const auto& nb : out->syn.original) out->R_max.push_back(nb.R_max);
  }
  return c;
}
const Certified& Small() {
  static const Certified c = MakeCertified(Formulation::kPaper);
  return c;
}
const Certified& SmallIss() {
  static const Certified c = MakeCertified(Formulation::kIss);
  return c;
}

double LambdaMin(const Mat6& M) { return Eigen::SelfAdjointEigenSolver<Mat6>(M).eigenvalues().minCoeff(); }
double LambdaMax(const Mat6& M) { return Eigen::SelfAdjointEigenSolver<Mat6>(M).eigenvalues().maxCoeff(); }

const char* const kDecrease = "decrease condition -lambda_max(M(t))/|M(t)| (sampled)";
const char* const kStateBound = "state bound Q_bound - Q > 0 (proved at the nodes, every t)";
const char* const kLowerBound = "lower bound Q - max(q_lo, mu) I > 0 (proved at the nodes, every t)";
const char* const kControl = "control bound [(1+beta)^-2 Q, Y'; Y, R_max] > 0 (proved at the nodes, every t)";
const char* const kGain = "gain bound [k^2 I, Y; Y', 2 nu Q - nu^2 I] > 0 (proved at the nodes, every t)";
const char* const kRows = "multiplier rows min(tau_e - k^2 lambda, mu lambda - R alpha) (exact lower bound)";
const char* const kVertices = "decrease condition at the interval vertices, proved with rounding (every t)";

// The dense check of a (perturbed) certificate; only `broken` may fail, and it must fail at a
// time in [t_lo, t_hi].  A broken decrease condition also breaks its vertex check (the samples
// are convex combinations of the vertices), which must fail on the same interval.
void ExpectOnlyThisConditionFails(const DenseCheckResult& r, const std::string& broken, double t_lo, double t_hi) {
  ASSERT_EQ(r.conditions.size(), 10u);
  EXPECT_FALSE(r.holds) << broken;
  bool seen = false;
  for (const auto& c : r.conditions) {
    if (c.name == broken || (broken == kDecrease && c.name == kVertices)) {
      seen = true;
      EXPECT_FALSE(c.holds) << c.name << " worst " << c.worst;
      EXPECT_LT(c.worst, -c.tolerance);
      EXPECT_GE(c.t_worst, t_lo - 1e-9) << c.name;
      EXPECT_LE(c.t_worst, t_hi + 1e-9) << c.name;
    } else {
      EXPECT_TRUE(c.holds) << c.name << " failed (worst " << c.worst << ") when only " << broken << " was broken";
    }
  }
  EXPECT_TRUE(seen) << "no condition named " << broken;
}

DenseCheckResult Dense(const funnel::QProblemSolution& sol, const std::vector<Mat6>& bound, const std::vector<Mat3>& R_max) {
  return DenseCertificateCheck(*Small().p, sol, bound, R_max, 10);
}

// The unperturbed certificate holds every condition: the negative tests below break one each.
// It also holds its own decay rate: a builder that imposed a smaller λ_V than the constants it
// records (e.g. λ_V/2) leaves a decrease matrix with λmax > 0 at λ_V (the decrease LMI binds).
TEST(NegativeDenseCheck, TheSynthesisedCertificateHoldsEveryConditionAtItsOwnDecayRate) {
  const Certified& c = Small();
  ASSERT_TRUE(c.syn.converged) << c.syn.message;
  const DenseCheckResult r = Dense(c.syn.solution, c.syn.bound, c.R_max);
  ASSERT_EQ(r.conditions.size(), 10u);
  EXPECT_EQ(r.points, 5 * 11);
  for (const auto& cd : r.conditions) EXPECT_TRUE(cd.holds) << cd.name << " worst " << cd.worst << " at " << cd.t_worst;
  EXPECT_TRUE(r.holds);
  // The vertex check's matrices (LMI gain) combine to M(t) evaluated directly: (1−σ)²M₀₀ +
  // 2σ(1−σ)M₀₁ + σ²M₁₁ (docs/theory.md § Temporal decomposition).
  const funnel::FunnelProblem& p = *c.p;
  for (int j = 0; j + 1 < p.num_nodes(); ++j) {
    const auto [M00, M11, M01] = funnel::DecreaseVertexMatrices(p, c.syn.solution, j);
    const double t0 = p.nodes()[j].t, t1 = p.nodes()[j + 1].t;
    for (double sg : {0.0, 0.4, 0.9}) {
      const MatX direct = funnel::DecreaseConditionMatrix(p, c.syn.solution, t0 + sg * (t1 - t0));
      const MatX bern = (1 - sg) * (1 - sg) * M00 + 2 * sg * (1 - sg) * M01 + sg * sg * M11;
      EXPECT_LT((direct - bern).norm(), 1e-9 * std::max(1.0, direct.norm())) << "interval " << j << " sigma " << sg;
    }
  }
  EXPECT_EQ(c.syn.solution.constants.lambda_V, c.s.synthesis.decay_rate_per_s);
}

const double kT2 = 20.0, kT3 = 30.0;  // interval 2 = [t_2, t_3] of the 6-node horizon

TEST(NegativeDenseCheck, ADecreaseMatrixWithPositiveEigenvalueOnOneIntervalIsRejectedThere) {
  funnel::QProblemSolution sol = Small().syn.solution;
  sol.constants.s_q[2] *= 1e4;  // the error slope term √s_q Q of interval 2 only
  ExpectOnlyThisConditionFails(Dense(sol, Small().syn.bound, Small().R_max), kDecrease, kT2, kT3);
}

// The vertex proof is not a tolerance (docs/theory.md § Rounding-safe definiteness): a decrease
// condition broken by less than 1e-12·‖M‖ — three orders inside the λmax ≤ 1e-9·max(1, ‖M‖) the
// check accepted before it was a proof — is rejected, and only the proof sees it.
TEST(NegativeDenseCheck, ADecreaseViolationBelowAnyRelativeToleranceIsRejectedByTheVertexProof) {
  const Certified& c = Small();
  const funnel::FunnelProblem& p = *c.p;
  auto broken = [&](double factor) {  // the slope term of interval 2 scaled
    funnel::QProblemSolution sol = c.syn.solution;
    sol.constants.s_q[2] *= factor;
    return sol;
  };
  auto worst = [&](double factor) {  // max of λmax/max(1, ‖M‖) over interval 2's vertex matrices
    double w = -INFINITY;
    for (const MatX& M : funnel::DecreaseVertexMatrices(p, broken(factor), 2)) w = std::max(w, SymmetricLambdaMax(M) / std::max(1.0, M.norm()));
    return w;
  };
  ASSERT_LT(worst(1.0), 0.0);
  double lo = 1.0, hi = 1e4;
  ASSERT_GT(worst(hi), 0.0);
  for (int i = 0; i < 200 && !(worst(hi) < 1e-12); ++i) {
    const double mid = std::sqrt(lo * hi);
    (worst(mid) > 0.0 ? hi : lo) = mid;
  }
  ASSERT_GT(worst(hi), 0.0);
  ASSERT_LT(worst(hi), 1e-12);
  EXPECT_FALSE(funnel::ProveDecreaseVertices(p, broken(hi)).proved);
  EXPECT_TRUE(funnel::ProveDecreaseVertices(p, c.syn.solution).proved);
  ExpectOnlyThisConditionFails(Dense(broken(hi), Small().syn.bound, Small().R_max), kVertices, kT2, kT2);
}

TEST(NegativeDenseCheck, ADecayRateAboveTheCertifiedOneIsRejectedAsADecreaseFailure) {
  funnel::QProblemSolution sol = Small().syn.solution;
  sol.constants.lambda_V *= 20.0;
  ExpectOnlyThisConditionFails(Dense(sol, Small().syn.bound, Small().R_max), kDecrease, 0.0, 50.0);
}

TEST(NegativeDenseCheck, AFunnelOutsideTheStateBoundAtOneNodeIsRejectedAtThatNode) {
  std::vector<Mat6> bound = Small().syn.bound;
  bound[3] = 0.5 * Small().syn.solution.Q[3];  // Q_3 ⋠ bound_3; λmin(bound − Q) is concave along the FOH
  ExpectOnlyThisConditionFails(Dense(Small().syn.solution, bound, Small().R_max), kStateBound, kT3, kT3);
}

TEST(NegativeDenseCheck, AFunnelBelowItsLowerBoundIsRejected) {
  funnel::QProblemSolution sol = Small().syn.solution;
  // The interval uses min(q_lo_j, q_lo_j+1): both nodes of interval 2 are raised above λmin(Q).
  const double q = 1.5 * std::max(LambdaMin(sol.Q[2]), LambdaMin(sol.Q[3]));
  sol.constants.q_lo[2] = sol.constants.q_lo[3] = q;
  ASSERT_GT(q, sol.constants.mu);
  ExpectOnlyThisConditionFails(Dense(sol, Small().syn.bound, Small().R_max), kLowerBound, kT2, kT3);
}

TEST(NegativeDenseCheck, AnInflationFactorBetaTheGainCannotAbsorbIsRejectedAsAControlFailure) {
  funnel::QProblemSolution sol = Small().syn.solution;
  sol.constants.beta_interval[2] = 100.0;  // K Q_y Kᵀ ⪯ R_max with Q_y = 101² Q on interval 2
  ExpectOnlyThisConditionFails(Dense(sol, Small().syn.bound, Small().R_max), kControl, kT2, kT3);
}

TEST(NegativeDenseCheck, AControlEllipsoidSmallerThanTheCommandIsRejectedAsAControlFailure) {
  std::vector<Mat3> R = Small().R_max;
  for (auto& Rk : R) Rk *= 1e-4;
  ExpectOnlyThisConditionFails(Dense(Small().syn.solution, Small().syn.bound, R), kControl, 0.0, 50.0);
}

TEST(NegativeDenseCheck, ANuAboveTwiceLambdaMinOfQIsRejectedAsAGainFailure) {
  funnel::QProblemSolution sol = Small().syn.solution;
  // 2νQ − ν²I ≺ 0 once ν > 2λmax(Q): the gain LMI cannot hold whatever Y is (the −ν²I term).
  sol.constants.nu[2] = 3.0 * std::max(LambdaMax(sol.Q[2]), LambdaMax(sol.Q[3]));
  ExpectOnlyThisConditionFails(Dense(sol, Small().syn.bound, Small().R_max), kGain, kT2, kT3);
}

TEST(NegativeDenseCheck, AnErrorOffsetTheMuRegionCannotAbsorbIsRejectedAsAMultiplierRowFailure) {
  funnel::QProblemSolution sol = Small().syn.solution;
  const funnel::IntervalMultipliers& m = sol.multipliers[2];
  ASSERT_GT(m.alpha, 0.0);
  sol.constants.R[2] = 2.0 * sol.constants.mu * m.lambda / m.alpha + 1.0;  // R α̃ > μ λ̃
  ExpectOnlyThisConditionFails(Dense(sol, Small().syn.bound, Small().R_max), kRows, kT2, kT2);
}

// The "iss" certificate holds every condition (with its own names), and a budget overspent on one
// interval — Σ_c β + β_d > α — is rejected there as the multiplier row, the only failure.
TEST(NegativeDenseCheck, TheIssCertificateHoldsAndAnOverspentOffsetBudgetIsRejected) {
  const Certified& c = SmallIss();
  ASSERT_TRUE(c.syn.converged) << c.syn.message;
  const DenseCheckResult r = DenseCertificateCheck(*c.p, c.syn.solution, c.syn.bound, c.R_max, 10);
  for (const auto& cd : r.conditions) EXPECT_TRUE(cd.holds) << cd.name << " worst " << cd.worst;
  const std::string rows = "multiplier rows min(tau_e - k^2 lambda, alpha - beta - beta_d) (exact lower bound)";
  funnel::QProblemSolution sol = c.syn.solution;
  ASSERT_TRUE(sol.constants.iss());
  sol.multipliers[2].defect += 1.5 * sol.constants.offset_budget;  // β_d alone above α
  const DenseCheckResult bad = DenseCertificateCheck(*c.p, sol, c.syn.bound, c.R_max, 10);
  EXPECT_FALSE(bad.holds);
  for (const auto& cd : bad.conditions) {
    if (cd.name == rows) {
      EXPECT_FALSE(cd.holds);
      EXPECT_NEAR(cd.t_worst, kT2, 1e-9);
    } else {
      // A larger β_d only lowers the defect's Schur term d̄²/β_d: the decrease matrices still hold.
      EXPECT_TRUE(cd.holds) << cd.name;
    }
  }
}

// The γ re-check: γ_used below what E_Q(t) needs, and a gain above k̄, must each be refused.
TEST(NegativeGammaCheck, AGammaBelowTheRemainderAndAGainAboveKBarAreRefused) {
  const Certified& c = Small();
  const GammaCheckResult good = RecheckGamma(*c.p, c.syn.solution, 2000, 2, 5, 10);
  EXPECT_TRUE(good.holds) << good.min_margin;
  EXPECT_GE(good.min_margin, 0.0);
  // max_t ‖K̃(t)‖ on the same grid, evaluated here.
  double max_gain = 0.0;
  for (int j = 0; j + 1 < c.p->num_nodes(); ++j) {
    for (int i = 0; i <= 10; ++i) {
      const double sg = i / 10.0;
      const Mat6 Q = (1 - sg) * c.syn.solution.Q[j] + sg * c.syn.solution.Q[j + 1];
      const MatX Y = (1 - sg) * c.syn.solution.Y[j] + sg * c.syn.solution.Y[j + 1];
      max_gain = std::max(max_gain, Eigen::JacobiSVD<MatX>(Y * Q.inverse()).singularValues()(0));
    }
  }
  EXPECT_NEAR(good.max_gain_scaled, max_gain, 1e-12 * max_gain);
  EXPECT_LE(max_gain, c.s.synthesis.gain_bound * (1 + 1e-6));

  funnel::QProblemSolution low_gamma = c.syn.solution;
  for (double& g : low_gamma.gamma) g *= 0.5;
  const GammaCheckResult bad = RecheckGamma(*c.p, low_gamma, 2000, 2, 5, 10);
  EXPECT_FALSE(bad.holds);
  EXPECT_LT(bad.min_margin, 0.0);
  EXPECT_EQ(bad.gamma_sampled, good.gamma_sampled);  // γ is re-estimated on E_Q(t), not taken from the file

  funnel::QProblemSolution low_k = c.syn.solution;
  low_k.constants.k_bar = 0.9 * max_gain;
  const GammaCheckResult gain = RecheckGamma(*c.p, low_k, 2000, 2, 5, 10);
  EXPECT_FALSE(gain.holds);
  EXPECT_GE(gain.min_margin, 0.0);  // only the gain bound broke
}

// ----- The Monte Carlo -----

MonteCarloOptions Recorded(int runs) {
  MonteCarloOptions o;
  o.runs = runs;
  o.control_rate_hz = 50.0;   // frames faster than the camera's (allowed: a frame at every node)
  o.record_runs = runs;       // every run ...
  o.record_rate_hz = o.control_rate_hz;  // ... at every control step
  o.threads = 2;
  o.seed = 11;
  return o;
}

// Q̃(t), Ỹ(t), R̃(t) by first-order hold, written here (not funnel's QAt/YAt).
template <class M>
M Foh(const std::vector<M>& nodes, double t, double T) {
  const int n = static_cast<int>(nodes.size());
  const double x = std::clamp(t / T, 0.0, 1.0) * (n - 1);
  const int j = std::min(static_cast<int>(x), n - 2);
  const double sg = x - j;
  return (1 - sg) * nodes[j] + sg * nodes[j + 1];
}

Mat6 ScaleD(const Scenario& s) {
  Mat6 D = Mat6::Zero();
  D.diagonal() << Vec3::Constant(1.0 / s.scaling.sigma_scale), Vec3::Constant(1.0 / s.scaling.omega_scale_rad_s);
  return D;
}

// Runs of the certificate with every error worst-case (deterministic, smooth commands).
MonteCarloResult WorstCaseRuns(const Certified& c, int runs) {
  MonteCarloOptions o = Recorded(runs);
  o.worst_case_fraction = 1.0;
  return RunModelMonteCarlo(*c.p, c.syn.solution, c.R_max, o);
}

// B̃ = D [0; J⁻¹] u_max, written here (not FunnelProblem::B).
Mat63 ScaledInputMatrix(const Scenario& s) {
  Mat63 B = Mat63::Zero();
  B.bottomRows<3>() = s.ego.inertia_kg_m2.inverse() * s.constraints.u_max_Nm / s.scaling.omega_scale_rad_s;
  return B;
}

// "run r left the funnel at t = X s (V = ...)" / "run r: control left R_max at t = X s" → X.
double FailureTime(const std::string& why) {
  const size_t at = why.find("at t = ");
  return at == std::string::npos ? NAN : std::stod(why.substr(at + 7));
}

int FailureRun(const std::string& why) { return std::stoi(why.substr(4)); }

// Boundary starts are on ∂E_Q(t0) (V(0) = 1 − 2e-9, evaluated here from the recorded state),
// interior ones strictly inside: the first round(½·runs) runs.
TEST(NegativeMonteCarlo, BoundaryStartsHaveVOfOneAndInteriorStartsAreInside) {
  const Certified& c = Small();
  const MonteCarloResult mc = RunModelMonteCarlo(*c.p, c.syn.solution, c.R_max, Recorded(8));
  const Mat6 D = ScaleD(c.s);
  const Mat6 Q0inv = c.syn.solution.Q[0].inverse();
  int boundary = 0, interior = 0;
  for (const auto& smp : mc.trajectories) {
    if (smp.t != 0.0) continue;
    const Vec6 eta_s = D * smp.eta;
    const double V0 = eta_s.dot(Q0inv * eta_s);
    EXPECT_NEAR(smp.V, V0, 1e-12);
    if (smp.run < 4) {
      EXPECT_NEAR(V0, 1.0, 1e-8) << "run " << smp.run;
      ++boundary;
    } else {
      EXPECT_LT(V0, 1.0 - 1e-6) << "run " << smp.run;
      ++interior;
    }
  }
  EXPECT_EQ(boundary, 4);
  EXPECT_EQ(interior, 4);
  EXPECT_EQ(mc.fraction_in_funnel, 1.0);
  EXPECT_EQ(mc.fraction_control_in_Rmax, 1.0);
  EXPECT_NEAR(mc.worst_max_V, 1.0, 1e-6);
}

// Worst-case errors: ẽ = (s‖η̃‖ + l)·d/‖d‖, d = (B̃K̃)ᵀQ̃⁻¹η̃ (the direction maximising
// V̇ = 2η̃ᵀQ̃⁻¹(… + B̃K̃ẽ)), so the torque of every step follows from the recorded state:
// u = ū(t) + u_max K̃(η̃ + ẽ).  A negated direction, a dropped l, or V taken with Q̃ for Q̃⁻¹
// changes u.
TEST(NegativeMonteCarlo, WorstCaseErrorsHaveTheBoundsMagnitudeInTheDirectionThatMaximisesVdot) {
  const Certified& c = Small();
  const MonteCarloResult mc = WorstCaseRuns(c, 4);
  const Mat6 D = ScaleD(c.s);
  const double T = c.s.horizon.duration_s, u_max = c.s.constraints.u_max_Nm;
  const Mat63 B = ScaledInputMatrix(c.s);
  const double s0 = c.s.synthetic_error.s0, l0 = c.s.synthetic_error.l0;
  ASSERT_GT(l0, 0.0);
  double worst = 0.0, max_harm = 0.0;
  long checked = 0;
  for (const auto& smp : mc.trajectories) {
    if (smp.t >= T) continue;  // the last sample holds the previous command
    const Vec6 eta_s = D * smp.eta;
    const Mat6 Qinv = Foh(c.syn.solution.Q, smp.t, T).inverse();
    const MatX K = Foh(c.syn.solution.Y, smp.t, T) * Qinv;
    const Vec6 d = (B * K).transpose() * (Qinv * eta_s);
    // On the bound the funnel is proved for: the calibrated one × error_margin.
    const Vec6 e_s = c.syn.solution.constants.error_scale * (s0 * eta_s.norm() + l0) * d.normalized();
    const Vec3 u = c.p->nominal().Torque(smp.t) + u_max * (K * (eta_s + e_s));
    worst = std::max(worst, (u - smp.u_B).norm() / (1.0 + u.norm()));
    max_harm = std::max(max_harm, (Qinv * eta_s).dot(B * (K * e_s)));  // the error's share of V̇/2
    ++checked;
  }
  EXPECT_EQ(checked, 4 * 2500);
  EXPECT_LT(worst, 1e-9);
  EXPECT_GT(max_harm, 0.0);
}

// The fixed-gain campaign (docs/theory.md § Fixed-gain funnel): every error channel c on its own
// bound, ‖P_c ẽ‖ = s_c‖η̃‖ + l_c, along P_c of the direction that maximises the error's share of
// V̇; the torque recorded at each frame is ū + K(t)(η̃ + ẽ) with K(t) the FOH of the nodes' fixed
// gain and that ẽ, rebuilt here.  (The funnel is the LMI one of Small(); the check is of the
// injected errors, not of containment.)
TEST(NegativeMonteCarlo, FixedGainWorstCaseErrorsPutEveryChannelOnItsOwnBound) {
  const Certified& c = Small();
  const funnel::FunnelProblem p(c.s, c.nominal, errormodel::SyntheticErrorProfile(c.s, c.nominal), funnel::NonlinearityChannel::kDirect,
                        funnel::GainSource::kTracking);
  ASSERT_TRUE(p.fixed_gain());
  MonteCarloOptions o = Recorded(3);
  o.worst_case_fraction = 1.0;
  // The errors are on the bound the funnel is proved for: the calibrated one × error_margin.
  funnel::QProblemSolution sol = c.syn.solution;
  sol.constants.error_scale = 1.25;
  const MonteCarloResult mc = RunModelMonteCarlo(p, sol, c.R_max, o);
  const Mat6 D = ScaleD(c.s);
  const double T = c.s.horizon.duration_s, u_max = c.s.constraints.u_max_Nm;
  const Mat63 B = ScaledInputMatrix(c.s);
  double worst = 0.0, offsets = 0.0;
  long checked = 0;
  for (const auto& smp : mc.trajectories) {
    if (smp.t >= T) continue;
    double sg;
    const int j = p.IntervalAt(smp.t, &sg);
    const funnel::FunnelInterval& iv = p.intervals()[j];
    const Vec6 eta_s = D * smp.eta;
    const Mat6 Qinv = Foh(c.syn.solution.Q, smp.t, T).inverse();
    const MatX K = (1 - sg) * p.nodes()[j].K_fixed + sg * p.nodes()[j + 1].K_fixed;
    const Vec6 d = (B * K).transpose() * (Qinv * eta_s);
    Vec6 e_s = Vec6::Zero();
    for (int ch = 0; ch < errormodel::kNumErrorChannels; ++ch) {
      const MatX Pc = iv.basis.middleRows(errormodel::ErrorChannelFirstRow(ch), errormodel::ErrorChannelSize(ch));
      e_s += Pc.transpose() * (1.25 * (iv.s_c[ch] * eta_s.norm() + iv.l_c[ch]) * VecX(Pc * d).normalized());
      offsets = std::max(offsets, iv.l_c[ch]);
    }
    const Vec3 u = c.p->nominal().Torque(smp.t) + u_max * (K * (eta_s + e_s));
    worst = std::max(worst, (u - smp.u_B).norm() / (1.0 + u.norm()));
    ++checked;
  }
  EXPECT_GT(checked, 100);
  EXPECT_GT(offsets, 0.0);
  EXPECT_LT(worst, 1e-9);
}

// A funnel shrunk to 30 % after t = 20 s: the boundary runs of the certificate must leave it,
// and each is reported at the first control step where V, evaluated here from the recorded state
// and the shrunken Q̃(t), exceeds 1 + 1e-6 — not before, not later.  The shrink is gradual
// (V grows by ~10 %/s at the crossing), so a looser threshold would report a later step.
TEST(NegativeMonteCarlo, ARunLeavingAShrunkenFunnelIsReportedAtTheStepItLeaves) {
  const Certified& c = Small();
  funnel::QProblemSolution shrunk = c.syn.solution;
  for (int k = 3; k < c.p->num_nodes(); ++k) {
    shrunk.Q[k] *= 0.3;
    shrunk.Y[k] *= 0.3;  // the same gain at the nodes
  }
  const MonteCarloResult mc = RunModelMonteCarlo(*c.p, shrunk, c.R_max, Recorded(8));
  const Mat6 D = ScaleD(c.s);
  const double T = c.s.horizon.duration_s;
  std::map<int, double> first_exit;  // run → t of the first step with V > 1 + 1e-6
  std::map<int, double> v_at_exit;
  for (const auto& smp : mc.trajectories) {
    const Vec6 eta_s = D * smp.eta;
    const double V = eta_s.dot(Foh(shrunk.Q, smp.t, T).inverse() * eta_s);
    EXPECT_NEAR(smp.V, V, 1e-9 * (1 + V));
    if (V > 1.0 + 1e-6 && !first_exit.count(smp.run)) {
      first_exit[smp.run] = smp.t;
      v_at_exit[smp.run] = V;
    }
  }
  ASSERT_FALSE(first_exit.empty()) << "no run left the shrunken funnel";
  EXPECT_EQ(mc.failures.size(), first_exit.size());
  EXPECT_NEAR(mc.fraction_in_funnel, 1.0 - first_exit.size() / 8.0, 1e-12);
  for (const auto& why : mc.failures) {
    const int r = FailureRun(why);
    ASSERT_TRUE(first_exit.count(r)) << why;
    EXPECT_NEAR(FailureTime(why), first_exit[r], 1e-6) << why;
    EXPECT_GT(first_exit[r], kT2) << why;  // inside the certified part it stayed in
    EXPECT_LT(v_at_exit[r], 1.1) << why;   // caught as it crossed, not after
    EXPECT_NE(why.find("left the funnel"), std::string::npos) << why;
  }
}

// R_max shrunk after t = 20 s (to half the certified runs' largest max_i ξ̃_i²/R̃_ii there): the
// control check reports each run at the first step where max_i ξ̃_i²/R̃_ii(t) > 1 + 1e-6 with
// ξ̃ = D_u(u − ū(t)) from the recorded torque.  A command with |uᵢ| > u_max (a gain ×30 from
// t = 20 s) is outside R_max and its peak is the one recorded.
TEST(NegativeMonteCarlo, AControlLeavingAShrunkenRoomAndATorqueAboveTheLimitAreReported) {
  const Certified& c = Small();
  const double T = c.s.horizon.duration_s, u_max = c.s.constraints.u_max_Nm;
  MonteCarloOptions o = Recorded(8);
  o.worst_case_fraction = 1.0;  // smooth commands: the crossing is resolved step by step
  auto control_value = [&](const McTrajectorySample& smp, const std::vector<Mat3>& R) {
    const Vec3 xi_s = (smp.u_B - c.p->nominal().Torque(smp.t)) / u_max;
    return xi_s.cwiseAbs2().cwiseQuotient(Foh(R, smp.t, T).diagonal()).maxCoeff();
  };
  double all_max = 0.0, late_max = 0.0;
  for (const auto& smp : RunModelMonteCarlo(*c.p, c.syn.solution, c.R_max, o).trajectories) {
    if (smp.t >= T) continue;
    all_max = std::max(all_max, control_value(smp, c.R_max));
    if (smp.t > kT3) late_max = std::max(late_max, control_value(smp, c.R_max));
  }
  ASSERT_GT(late_max, 0.0);
  // Room 2× the largest command up to t_2, then down to half the late commands at t_3: the
  // room closes on the commands over a whole interval, not within one step.
  std::vector<Mat3> R = c.R_max;
  for (int k = 0; k < c.p->num_nodes(); ++k) R[k] *= k <= 2 ? 2.0 * all_max : 0.5 * late_max;
  const MonteCarloResult mc = RunModelMonteCarlo(*c.p, c.syn.solution, R, o);
  std::map<int, double> first_exit, c_at_exit;
  for (const auto& smp : mc.trajectories) {
    if (smp.t >= T) continue;
    const double cval = control_value(smp, R);
    if (cval > 1.0 + 1e-6 && !first_exit.count(smp.run)) {
      first_exit[smp.run] = smp.t;
      c_at_exit[smp.run] = cval;
    }
  }
  ASSERT_FALSE(first_exit.empty()) << "no control left the shrunken room";
  EXPECT_NEAR(mc.fraction_control_in_Rmax, 1.0 - first_exit.size() / 8.0, 1e-12);
  EXPECT_EQ(mc.fraction_in_funnel, 1.0);
  EXPECT_EQ(mc.failures.size(), first_exit.size());
  for (const auto& why : mc.failures) {
    const int r = FailureRun(why);
    ASSERT_TRUE(first_exit.count(r)) << why;
    EXPECT_NE(why.find("control left R_max"), std::string::npos) << why;
    // The check and this recomputation evaluate the same max_i ξ̃_i²/R̃_ii along other rounding paths
    // (D_u(u − ū) against (u − ū)/u_max, R̃ interpolated per interval against Foh), so a step
    // whose value sits on the threshold 1 + 1e-6 may be flagged by one and not the other: the
    // reported time is that step or the previous recorded one.
    EXPECT_LE(FailureTime(why), first_exit[r] + 1e-6) << why;
    EXPECT_GE(FailureTime(why), first_exit[r] - 1.0 / o.record_rate_hz - 1e-6) << why;
    EXPECT_GT(first_exit[r], kT2) << why;
    EXPECT_LT(c_at_exit[r], 1.1) << why;
  }

  funnel::QProblemSolution hard = c.syn.solution;
  for (int k = 2; k < c.p->num_nodes(); ++k) hard.Y[k] *= 30.0;
  const MonteCarloResult big = RunModelMonteCarlo(*c.p, hard, c.R_max, Recorded(4));
  double peak = 0.0;
  for (const auto& smp : big.trajectories) peak = std::max(peak, smp.u_B.cwiseAbs().maxCoeff());
  // The torque limit itself is checked on max_torque_Nm (`verify` requires ≤ u_max): R_max is
  // the FOH of its nodes and does not follow ū(t) between them (docs/theory.md § Feasibility),
  // so a command can leave the box while its ξ̃ is still inside the interpolated room.
  EXPECT_GT(peak, u_max);
  EXPECT_EQ(big.max_torque_Nm, peak);
}

// V̇ + λ_V V ≤ 0 along the certified runs (docs/theory.md § Invariance), evaluated at every
// recorded state with the true nonlinear dynamics: V = η̃ᵀQ̃⁻¹η̃, V̇ = 2η̃ᵀQ̃⁻¹η̃̇ − η̃ᵀQ̃⁻¹Q̃̇Q̃⁻¹η̃,
// η̃̇ = D[f(x, ū + u_max K̃(η̃ + ẽ)) − f(x̄, ū)], ẽ the worst error on the bound — the statement the
// certificate makes wherever ‖η̃‖² ≥ μ.  Also at the same directions pushed out to ∂E_Q(t).
TEST(NegativeMonteCarlo, TheCertifiedRunsDecreaseVAtLeastAtTheDecayRate) {
  const Certified& c = Small();
  const MonteCarloResult mc = WorstCaseRuns(c, 4);
  const Mat6 D = ScaleD(c.s);
  const double T = c.s.horizon.duration_s, u_max = c.s.constraints.u_max_Nm, dt_node = T / (c.p->num_nodes() - 1);
  const double lambda_V = c.s.synthesis.decay_rate_per_s, mu = c.syn.solution.constants.mu;
  const Mat63 B = ScaledInputMatrix(c.s);
  const double s0 = c.s.synthetic_error.s0, l0 = c.s.synthetic_error.l0;
  auto vdot_plus_decay = [&](double t, const Vec6& eta_s) {
    const Mat6 Q = Foh(c.syn.solution.Q, t, T), Qinv = Q.inverse();
    const int j = std::min(static_cast<int>(t / dt_node), c.p->num_nodes() - 2);
    const Mat6 Qdot = (c.syn.solution.Q[j + 1] - c.syn.solution.Q[j]) / dt_node;
    const MatX K = Foh(c.syn.solution.Y, t, T) * Qinv;
    const Vec6 e_s = c.syn.solution.constants.error_scale * (s0 * eta_s.norm() + l0) * ((B * K).transpose() * (Qinv * eta_s)).normalized();
    const Vec6 xbar = c.p->nominal().State(t);
    const Vec3 ubar = c.p->nominal().Torque(t);
    const Vec6 x = xbar + D.inverse() * eta_s;
    const Vec6 eta_dot = D * (c.p->body().AttitudeRhs(x, ubar + u_max * (K * (eta_s + e_s))) - c.p->body().AttitudeRhs(xbar, ubar));
    const Vec6 P_eta = Qinv * eta_s;
    return (2.0 * P_eta.dot(eta_dot) - P_eta.dot(Qdot * P_eta) + lambda_V * eta_s.dot(P_eta)) / eta_s.dot(P_eta);
  };
  double worst_run = -INFINITY, worst_boundary = -INFINITY;
  int evaluated = 0;
  for (const auto& smp : mc.trajectories) {
    if (smp.t >= T || smp.run >= 2) continue;  // the boundary starts
    const Vec6 eta_s = D * smp.eta;
    if (eta_s.squaredNorm() < mu) continue;
    worst_run = std::max(worst_run, vdot_plus_decay(smp.t, eta_s));
    worst_boundary = std::max(worst_boundary, vdot_plus_decay(smp.t, eta_s / std::sqrt(smp.V)));
    ++evaluated;
  }
  EXPECT_GT(evaluated, 1000);
  EXPECT_LE(worst_run, 0.0);
  EXPECT_LE(worst_boundary, 0.0);
}

// The certified sampled-data law (docs/theory.md § Sampled-data feedback): between frames the
// measurement ỹ_k is propagated by dŷ/dt = (Ã(t) + B̃K̃(t))ŷ and u(t) = ū(t) + u_max K̃(t)ŷ(t).
// Each recorded frame's successor is re-integrated here from the recorded state and the
// worst-case error (RK4 on plant and predictor, Ã the FOH of the nodes' A, K̃ = Ỹ Q̃⁻¹ by FOH,
// written here) and must match the campaign; the same frame held without prediction ends
// measurably elsewhere, so a loop that holds the measurement is caught.
TEST(NegativeMonteCarlo, TheSampledDataLawPropagatesTheFrame) {
  const Certified& c = Small();
  MonteCarloOptions o = Recorded(2);
  o.control_rate_hz = 5.0;
  o.record_rate_hz = 5.0;
  o.worst_case_fraction = 1.0;
  const MonteCarloResult mc = RunModelMonteCarlo(*c.p, c.syn.solution, c.R_max, o);
  const Mat6 D = ScaleD(c.s);
  const double T = c.s.horizon.duration_s, u_max = c.s.constraints.u_max_Nm, dt = 0.2;
  const Mat63 B = ScaledInputMatrix(c.s);
  const double s0 = c.s.synthetic_error.s0, l0 = c.s.synthetic_error.l0;
  std::vector<Mat6> A_nodes;
  for (const auto& n : c.p->nodes()) A_nodes.push_back(n.A);
  auto K_at = [&](double t) { return MatX(Foh(c.syn.solution.Y, t, T) * Foh(c.syn.solution.Q, t, T).inverse()); };
  const int sub = std::max(2, static_cast<int>(std::ceil(dt / c.s.horizon.integration_step_s - 1e-9)));
  using X12 = Eigen::Matrix<double, 12, 1>;
  double worst_predicted = 0.0, least_held = INFINITY;
  int pairs = 0;
  for (size_t i = 0; i + 1 < mc.trajectories.size(); ++i) {
    const auto& a = mc.trajectories[i];
    const auto& b = mc.trajectories[i + 1];
    if (a.run != b.run || std::abs(b.t - a.t - dt) > 1e-9 || b.t >= T) continue;
    const Vec6 eta_s = D * a.eta;
    const Mat6 Qinv = Foh(c.syn.solution.Q, a.t, T).inverse();
    const Vec6 e_s = c.syn.solution.constants.error_scale * (s0 * eta_s.norm() + l0) *
                     ((B * K_at(a.t)).transpose() * (Qinv * eta_s)).normalized();
    const Vec6 y_k = eta_s + e_s;
    for (const bool predict : {true, false}) {
      auto f = [&](double t, const X12& z) -> X12 {
        const Vec6 y = z.tail<6>();
        const Vec3 u = c.p->nominal().Torque(t) + u_max * (K_at(t) * y);
        X12 dz;
        dz.head<6>() = c.p->body().AttitudeRhs(z.head<6>(), u);
        dz.tail<6>() = predict ? Vec6(Foh(A_nodes, t, T) * y + B * (K_at(t) * y)) : Vec6::Zero();
        return dz;
      };
      X12 z;
      z << c.p->nominal().State(a.t) + a.eta, y_k;
      for (int k = 0; k < sub; ++k) z = dynamics::Rk4Step(f, a.t + k * dt / sub, z, dt / sub);
      const double dev = (D * (z.head<6>() - c.p->nominal().State(b.t)) - D * b.eta).norm() / (D * b.eta).norm();
      if (predict) worst_predicted = std::max(worst_predicted, dev);
      else least_held = std::min(least_held, dev);
    }
    ++pairs;
  }
  EXPECT_GT(pairs, 400);
  EXPECT_LT(worst_predicted, 1e-8);
  EXPECT_GT(least_held, 1e3 * std::max(worst_predicted, 1e-12));
}

// ----- The state limits on E_Q(t) (docs/verify.md § State limits on E_Q(t)) -----

const ConditionCheck& Condition(const DenseCheckResult& r, const std::string& name) {
  for (const auto& c : r.conditions)
    if (c.name == name) return c;
  ADD_FAILURE() << "no condition named " << name;
  return r.conditions.front();
}

// A rate block inflated at t_3 so that |ω̄₂(t_3)| + ω_s√Q̃_ωω,22(t_3) = 1.05 ω_max: the rate
// limit is rejected there, by name, with the margin −0.05 computed here; the attitude block is
// untouched, so the field of view still holds.
TEST(NegativeStateLimits, ARateBlockAboveTheRateLimitAtOneNodeIsRejectedThere) {
  const Certified& c = Small();
  const double w_max = c.s.constraints.omega_max_rad_s, ws = c.s.scaling.omega_scale_rad_s;
  const DenseCheckResult good = Dense(c.syn.solution, c.syn.bound, c.R_max);
  EXPECT_TRUE(Condition(good, kRateLimitCondition).holds) << Condition(good, kRateLimitCondition).worst;
  EXPECT_TRUE(Condition(good, kFieldOfViewCondition).holds) << Condition(good, kFieldOfViewCondition).worst;
  funnel::QProblemSolution sol = c.syn.solution;
  const double w_nom = std::abs(c.p->nominal().State(kT3)[4]);
  sol.Q[3](4, 4) = std::pow((1.05 * w_max - w_nom) / ws, 2);  // a larger diagonal entry keeps Q ≻ 0
  const DenseCheckResult r = Dense(sol, c.syn.bound, c.R_max);
  const ConditionCheck& rate = Condition(r, kRateLimitCondition);
  EXPECT_FALSE(rate.holds);
  EXPECT_FALSE(r.holds);
  // For every t: |ω̄ᵢ| is bounded on the node's adjacent row segments by their control points,
  // at least |ω̄ᵢ(t3)| and at most that plus the nominal's change over a row (0.1 s).
  const double w_dot = 1e-4;  // [rad/s²] above the default slew's largest |dω̄/dt|
  EXPECT_LE(rate.worst, -0.05 + 1e-9);
  EXPECT_GE(rate.worst, -0.05 - w_dot * 0.1 / w_max);
  EXPECT_NEAR(rate.t_worst, kT3, 0.1 + 1e-9);
  EXPECT_TRUE(Condition(r, kFieldOfViewCondition).holds);
  EXPECT_TRUE(Condition(r, kFieldOfViewProvedCondition).holds);
}

// The attitude block widened 3× (by congruence, so Q stays ≻ 0) at every node: 27° of attitude
// deviation, beyond the 16° the camera allows (20° half field of view minus the 4° margin).  The
// sampled field-of-view check rejects it, by name; the rate limit still holds.
TEST(NegativeStateLimits, AnAttitudeBlockTooWideForTheCameraIsRejectedAsAFieldOfViewFailure) {
  const Certified& c = Small();
  funnel::QProblemSolution sol = c.syn.solution;
  Mat6 S = Mat6::Identity();
  S.topLeftCorner<3, 3>() *= 3.0;
  for (auto& Q : sol.Q) Q = S * Q * S;
  const DenseCheckResult r = Dense(sol, c.syn.bound, c.R_max);
  const ConditionCheck& fov = Condition(r, kFieldOfViewCondition);
  EXPECT_FALSE(fov.holds);
  EXPECT_LT(fov.worst, 0.0);
  EXPECT_FALSE(Condition(r, kFieldOfViewProvedCondition).holds);  // the proof cannot hold where a sample fails
  EXPECT_TRUE(Condition(r, kRateLimitCondition).holds);
  // The worst sampled point is really outside: some boundary point at t_worst violates the
  // constraint at least as much (a brute-force scan written here).
  const double t = fov.t_worst;
  const Mat6 Q = Foh(sol.Q, t, c.s.horizon.duration_s);
  const Mat3 L = Eigen::LLT<Mat3>(Mat3(Q.topLeftCorner<3, 3>())).matrixL();
  const Vec3 sigma_nom = c.p->nominal().State(t).head<3>();
  double scan = -INFINITY;
  for (int a = 0; a < 200; ++a)
    for (int b = 0; b <= 100; ++b) {
      const double th = M_PI * b / 100, ph = 2 * M_PI * a / 200;
      const Vec3 v(std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph), std::cos(th));
      scan = std::max(scan, funnel::FovConstraint(c.s, sigma_nom + c.s.scaling.sigma_scale * (L * v), t));
    }
  EXPECT_GT(scan, 0.0);
  EXPECT_GE(-fov.worst, scan * (1 - 1e-3));  // the local ascent reaches the scan's maximum (to its grid)
}

// The Monte Carlo records each run's peak |ω_i| and the target's largest angle off the
// boresight: equal to an evaluation of the recorded states (every step kept) here.  With the
// rate limit lowered below the peak, or the field of view closed onto the target's largest
// offset, the runs that cross are counted and named as failures.
TEST(NegativeStateLimits, TheMonteCarloRecordsTheRatePeakAndCountsRunsBeyondTheLimits) {
  const Certified& c = Small();
  const MonteCarloResult mc = RunModelMonteCarlo(*c.p, c.syn.solution, c.R_max, Recorded(4));
  const guidance::PointingGuidance guidance(c.s);
  Vec3 peak = Vec3::Zero();
  double off = 0.0;
  std::vector<double> run_peak(4, 0.0), run_off(4, 0.0);
  for (const auto& smp : mc.trajectories) {
    const Vec6 x = c.p->nominal().State(smp.t) + smp.eta;
    const Vec3 w = x.tail<3>().cwiseAbs();
    EXPECT_LT((smp.omega_BN_B - x.tail<3>()).norm(), 1e-15);
    peak = peak.cwiseMax(w);
    run_peak[smp.run] = std::max(run_peak[smp.run], w.maxCoeff());
    const double deg = guidance.PointingErrorDeg(x.head<3>(), smp.t);
    EXPECT_NEAR(smp.off_boresight_deg, deg, 1e-9);
    off = std::max(off, deg);
    run_off[smp.run] = std::max(run_off[smp.run], deg);
  }
  EXPECT_LT((mc.max_rate_axis_rad_s - peak).cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_NEAR(mc.max_rate_rad_s, peak.maxCoeff(), 1e-15);
  EXPECT_NEAR(mc.max_off_boresight_deg, off, 1e-9);
  EXPECT_EQ(mc.runs_above_rate_limit, 0);
  EXPECT_EQ(mc.runs_leaving_fov, 0);
  EXPECT_LT(mc.max_fov_constraint, 0.0);

  // The same certificate flown with ω_max between the runs' peaks.
  std::vector<double> sorted = run_peak;
  std::sort(sorted.begin(), sorted.end());
  Scenario slow = c.s;
  slow.constraints.omega_max_rad_s = 0.5 * (sorted[1] + sorted[2]);
  const funnel::FunnelProblem p_slow(slow, c.nominal, errormodel::SyntheticErrorProfile(slow, c.nominal), funnel::NonlinearityChannel::kDirect);
  const MonteCarloResult r = RunModelMonteCarlo(p_slow, c.syn.solution, c.R_max, Recorded(4));
  EXPECT_EQ(r.runs_above_rate_limit, 2);
  int named = 0;
  for (const auto& why : r.failures) named += why.find("body rate above constraints.omega_max_rad_s") != std::string::npos;
  EXPECT_EQ(named, 2);

  // The field of view's margin raised until the square limit tan(half fov − margin) is below the
  // target's largest offset (its angle off the boresight bounds both image-plane coordinates).
  Scenario narrow = c.s;
  narrow.constraints.fov_margin_deg = 0.5 * narrow.camera.fov_deg - 0.5 * off;
  const funnel::FunnelProblem p_narrow(narrow, c.nominal, errormodel::SyntheticErrorProfile(narrow, c.nominal), funnel::NonlinearityChannel::kDirect);
  const MonteCarloResult f = RunModelMonteCarlo(p_narrow, c.syn.solution, c.R_max, Recorded(4));
  EXPECT_GE(f.runs_leaving_fov, 1);
  EXPECT_GT(f.max_fov_constraint, 0.0);
  bool fov_named = false;
  for (const auto& why : f.failures) fov_named = fov_named || why.find("left the field of view") != std::string::npos;
  EXPECT_TRUE(fov_named);
}

}  // namespace
}  // namespace rcvs::verify
