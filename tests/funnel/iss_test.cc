// The bounded-disturbance ("iss") form of the Q-problem (docs/theory.md § Bounded-disturbance
// form): the Minkowski split of each channel's error; the fixed-gain decrease LMI against the
// homogenised S-procedure quadratic form it stands for (by polarisation, as
// tests/funnel/oracle_test.cc does for the paper's form); the map of a feasible point of the
// paper's form to a feasible point of this one (dominance); γ without the defect; and the exit
// tightening of synthesis.entry_fraction on a real SDPA certificate; and (ConcurrentSynthesis)
// the synthesis with its independent solves at once against the sequential one.
#include <cmath>
#include <memory>
#include <optional>
#include <random>

#include <gtest/gtest.h>

#include "funnel/certificate.h"
#include "funnel/gamma_iteration.h"
#include "funnel/internal/qproblem_build.h"
#include "funnel/qproblem.h"
#include "funnel/remainder_bound.h"
#include "funnel/terminal_bound.h"
#include "guidance/pointing.h"
#include "sdp/solver.h"

namespace rcvs::funnel {
namespace {

double IssMaxEig(const MatX& M) { return Eigen::SelfAdjointEigenSolver<MatX>(0.5 * (M + M.transpose())).eigenvalues().maxCoeff(); }

Mat6 IssRandomSpd(std::mt19937_64& rng, double lo, double hi) {
  std::uniform_real_distribution<double> u(std::log(lo), std::log(hi));
  const Mat6 R = Eigen::HouseholderQR<Mat6>(Mat6::Random()).householderQ();
  Vec6 d;
  for (int i = 0; i < 6; ++i) d[i] = std::exp(u(rng));
  return R * d.asDiagonal() * R.transpose();
}

VecX RandomIn(std::mt19937_64& rng, int n, double radius) {
  std::normal_distribution<double> n01;
  std::uniform_real_distribution<double> u01;
  VecX v(n);
  for (int i = 0; i < n; ++i) v[i] = n01(rng);
  return v.normalized() * radius * std::pow(u01(rng), 1.0 / n);
}

// Sampled admissible errors decompose, and every decomposition is admissible.
TEST(IssForm, MinkowskiSplitOfAnAdmissibleErrorIsExactAndEverySumIsAdmissible) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int trial = 0; trial < 20000; ++trial) {
    const int n = 1 + trial % 3;
    const double a = u(rng) * (trial % 7 == 0 ? 0.0 : 1.0), l = u(rng);
    const VecX e = RandomIn(rng, n, a + l);
    const ErrorSplit sp = SplitError(e, a);
    EXPECT_LT((sp.slope + sp.offset - e).norm(), 1e-15);
    EXPECT_LE(sp.slope.norm(), a * (1 + 1e-15) + 1e-300);
    EXPECT_LE(sp.offset.norm(), l * (1 + 1e-14) + 1e-15);
    const VecX sum = RandomIn(rng, n, a) + RandomIn(rng, n, l);
    EXPECT_LE(sum.norm(), (a + l) * (1 + 1e-15));
  }
  // On the bound itself (‖e‖ = a + l) the split's parts reach both radii.
  const VecX e = VecX::Unit(3, 1) * 0.7;
  const ErrorSplit sp = SplitError(e, 0.5);
  EXPECT_NEAR(sp.slope.norm(), 0.5, 1e-15);
  EXPECT_NEAR(sp.offset.norm(), 0.2, 1e-15);
}

struct SmallProblem {
  Scenario s;
  guidance::NominalTrajectory nominal;
  errormodel::ErrorProfile errors;
  std::unique_ptr<FunnelProblem> p;
  // real_world: the default [uncertainty] with inertia and wheel-scale errors (the input channel's
  // columns, the offsets and the late frames in the hold); off: the exact model the other lemmas
  // are stated for.
  explicit SmallProblem(Formulation f, bool real_world = false) {
    s = DefaultScenario();
    if (!real_world) s.uncertainty = UncertaintyConfig::None();
    if (real_world) {  // the input channel too (off by default)
      s.uncertainty.inertia_fraction = 0.02;
      s.uncertainty.actuator_scale = 0.005;
    }
    s.horizon.nodes = 6;
    s.synthesis.formulation = f;
    s.synthesis.samples_per_interval = 300;
    s.synthesis.mu_search = false;
    s.synthesis.mu = 0.05;
    s.synthesis.offset_budget_search = false;
    s.synthetic_error.range_exponent = 0.0;
    nominal = guidance::SimulateNominal(s);
    errors = errormodel::SyntheticErrorProfile(s, nominal);
    const size_t n = errors.t.size();
    const double sc[3] = {0.1, 0.02, 0.005}, lc[3] = {0.02, 0.004, 0.002};
    for (int c = 0; c < 3; ++c) errors.channels.push_back({std::vector<double>(n, sc[c]), std::vector<double>(n, lc[c])});
    const guidance::NominalInterpolator interp(nominal, s.ego.inertia_kg_m2);
    for (double t : errors.t) errors.sigma_nom.push_back(interp.State(t).head<3>());
    p = std::make_unique<FunnelProblem>(s, nominal, errors, NonlinearityChannel::kDirect, GainSource::kTracking);
  }
};

// A random point of a fixed-gain "iss" decrease matrix: the constants of random state bounds
// (γ 0.02, d̄ 3e-3, α 0.013), a random Q and Q̇ (indefinite) and random multipliers.
struct FixedGainPoint {
  QProblemInput in;
  QProblemConstants c;
  Mat6 Q, Qdot;
  IntervalMultipliers m;
};
FixedGainPoint RandomFixedGainPoint(const FunnelProblem& p, std::uint64_t seed) {
  FixedGainPoint pt;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.2, 3.0);
  for (int k = 0; k < p.num_nodes(); ++k) {
    pt.in.bound.push_back(IssRandomSpd(rng, 0.05, 0.8));
    pt.in.R_max.push_back(Mat3::Identity());
  }
  pt.in.gamma.assign(p.num_nodes() - 1, 0.02);
  pt.in.defect.assign(p.num_nodes() - 1, 3e-3);
  pt.in.offset_budget = 0.013;
  pt.c = ComputeQProblemConstants(p, pt.in);
  pt.Q = IssRandomSpd(rng, 0.1, 2.0);
  pt.Qdot = IssRandomSpd(rng, 0.01, 0.1) - 0.05 * Mat6::Identity();
  pt.m.tau = u(rng);
  for (int ch = 0; ch < 3; ++ch) {
    pt.m.lambda_c[ch] = u(rng);
    pt.m.offset_c[ch] = 1e-3 * u(rng);
  }
  pt.m.defect = 1e-3 * u(rng);
  pt.m.tau_input = u(rng);
  pt.m.tau_input_error = u(rng);
  return pt;
}

// The fixed-gain "iss" LMI's Schur complement on its multiplier block equals Q S(N) Q, with N
// the matrix (by polarisation) of the homogenised form in z = (η̃, w, e^s_c, e^l_c, d)
//   Φ = V̇ + (λ_V + α)V + τ(γ²‖η̃‖² − ‖w‖²) + Σ_c λ_c(s_c²‖η̃‖² − ‖e^s_c‖²) − Σ_c λ^l_c‖e^l_c‖² − λ_d‖d‖²,
//   V̇ = 2η̃ᵀP(A_cl η̃ + B̃K̃ Σ_c P_cᵀ(e^s_c + e^l_c) + w − d) − η̃ᵀPQ̇Pη̃,
// τ = 1/τ̃, λ_c = 1/λ̃_c, λ^l_c = β_c/l_c², λ_d = β_d/d̄² (the offsets' constants Σβ_c + β_d ≤ α
// are the budget row).  A misprinted column, block or the corner's α moves it.
TEST(IssForm, FixedGainDecreaseLmiIsTheHomogenisedSProcedureForm) {
  const SmallProblem sp(Formulation::kIss, true);
  const FunnelProblem& p = *sp.p;
  const FixedGainPoint pt = RandomFixedGainPoint(p, 31);
  const QProblemInput& in = pt.in;
  const QProblemConstants& c = pt.c;
  ASSERT_TRUE(c.iss());
  const int j = 2;
  const Mat6 &Q = pt.Q, &Qdot = pt.Qdot;
  const Mat6& A = p.nodes()[j].A;
  const MatX& K = p.nodes()[j].K_fixed;
  const Mat6& T = p.intervals()[j].basis;
  const IntervalMultipliers& m = pt.m;
  const MatX M = FixedGainDmiNumeric(p, A, K, Q, Qdot, T, m, in.gamma[j], c, j);
  const int k = static_cast<int>(M.rows()) - 6;
  const MatX schur_lmi = M.topLeftCorner(6, 6) - M.topRightCorner(6, k) * M.bottomRightCorner(k, k).inverse() * M.bottomLeftCorner(k, 6);

  const Mat6 P = Q.inverse();
  const Mat6 Acl = A + p.B() * K;
  const double g = in.gamma[j], a = c.offset_budget, lv = c.lambda_V, dbar = c.defect[j];
  // The real world's input channel: w₁ (‖w₁‖ ≤ ε‖B̃_ωK̃η̃‖) with τ_u = 1/τ̃_u and w₂ (‖w₂‖ ≤
  // slope‖η̃‖) with τ_w = 1/τ̃_w, in the rate rows; their offset ε Σ_c k_c l_c is part of d̄.
  const double eps_u = c.input_gain, slope_u = c.input_error_slope[j];
  ASSERT_GT(eps_u, 0.0);
  ASSERT_NE(m.tau_input, m.tau);  // each part's multiplier is its own
  ASSERT_NE(m.tau_input_error, m.tau_input);
  ASSERT_GT(slope_u, 0.0);
  const MatX BwK = p.B().bottomRows<3>() * K;
  const int nz = 6 + 6 + 6 + 6 + 6 + 3 + 3;  // η̃, w, e^s (3 channels), e^l (3 channels), d, w₁, w₂
  auto phi = [&](const VecX& z) {
    const Vec6 eta = z.segment<6>(0), w = z.segment<6>(6), es = z.segment<6>(12), el = z.segment<6>(18), d = z.segment<6>(24);
    const Vec3 w1 = z.segment<3>(30), w2 = z.segment<3>(33);
    Vec6 etadot = Acl * eta + p.B() * K * (T.transpose() * (es + el)) + w - d;
    etadot.tail<3>() += w1 + w2;
    const double V = eta.dot(P * eta);
    double f = 2 * eta.dot(P * etadot) - eta.dot(P * Qdot * P * eta) + (lv + a) * V +
               (1 / m.tau) * (g * g * eta.squaredNorm() - w.squaredNorm()) - (m.defect / (dbar * dbar)) * d.squaredNorm() +
               (1 / m.tau_input) * (eps_u * eps_u * (BwK * eta).squaredNorm() - w1.squaredNorm()) +
               (1 / m.tau_input_error) * (slope_u * slope_u * eta.squaredNorm() - w2.squaredNorm());
    for (int ch = 0; ch < 3; ++ch) {
      const int r0 = errormodel::ErrorChannelFirstRow(ch), n = errormodel::ErrorChannelSize(ch);
      const double sc = std::sqrt(c.s_qc[j][ch]), lc = std::sqrt(c.R_c[j][ch]);
      f += (1 / m.lambda_c[ch]) * (sc * sc * eta.squaredNorm() - es.segment(r0, n).squaredNorm());
      f -= (m.offset_c[ch] / (lc * lc)) * el.segment(r0, n).squaredNorm();
    }
    return f;
  };
  MatX N(nz, nz);
  for (int i = 0; i < nz; ++i) {
    for (int l = 0; l < nz; ++l) {
      const VecX ei = VecX::Unit(nz, i), el = VecX::Unit(nz, l);
      N(i, l) = 0.5 * (phi(ei + el) - phi(ei) - phi(el));
    }
  }
  const MatX Nzz = N.bottomRightCorner(nz - 6, nz - 6);
  const MatX S = N.topLeftCorner(6, 6) - N.topRightCorner(6, nz - 6) * Nzz.inverse() * N.bottomLeftCorner(nz - 6, 6);
  const MatX oracle = Q * S * Q;
  EXPECT_LT((schur_lmi - oracle).norm(), 1e-9 * (1 + oracle.norm()));
  // The iss constants: no Young split (s_q,c = s_c², R_c = l_c²) and the defect as given.
  for (int ch = 0; ch < 3; ++ch) {
    EXPECT_DOUBLE_EQ(c.s_qc[j][ch], c.held[j].s_c[ch] * c.held[j].s_c[ch]);
    EXPECT_DOUBLE_EQ(c.R_c[j][ch], c.held[j].l_c[ch] * c.held[j].l_c[ch]);
  }
  // d̄ = the given offset + the input channel's offset ε Σ_c k_c l'_c; the slope ε Σ_c k_c s'_c
  // (k_c the nodes' larger ‖B̃K̃P_cᵀ‖), written out again here.
  double ks = 0.0, kl = 0.0;
  for (int ch = 0; ch < 3; ++ch) {
    const MatX Pt = T.middleRows(errormodel::ErrorChannelFirstRow(ch), errormodel::ErrorChannelSize(ch)).transpose();
    double kc = 0.0;
    for (const int nk : {j, j + 1}) kc = std::max(kc, Eigen::JacobiSVD<MatX>(p.B() * p.nodes()[nk].K_fixed * Pt).singularValues()(0));
    ks += kc * c.held[j].s_c[ch];
    kl += kc * c.held[j].l_c[ch];
  }
  EXPECT_NEAR(c.defect[j], 3e-3 + eps_u * kl, 1e-15);
  EXPECT_NEAR(slope_u, eps_u * ks, 1e-15);
  EXPECT_NEAR(eps_u, InputGainFraction(p.scenario()), 0.0);
  EXPECT_EQ(c.mu, 0.0);
}

// The builders' decrease LMIs (the affine matrices SDPA solves) are the numeric matrices the
// vertex proof checks, with [uncertainty]'s input channel on its own multipliers τ̃_u, τ̃_w: every
// multiplier set to a different random value, so one put on another's variable (the remainder's
// τ̃, say) moves the difference; for the fixed gain and for the LMI gain.
TEST(IssForm, TheBuildersDecreaseLmisAreTheNumericMatricesWithTheInputChannelsOwnMultipliers) {
  for (const GainSource gain : {GainSource::kTracking, GainSource::kLmi}) {
    const SmallProblem sp(Formulation::kIss, true);
    const FunnelProblem p(sp.s, sp.nominal, sp.errors, NonlinearityChannel::kDirect, gain);
    FixedGainPoint pt = RandomFixedGainPoint(p, 41);
    const QProblemConstants& c = pt.c;
    ASSERT_GT(c.input_gain, 0.0);
    sdp::Program prog;
    internal::ConstraintSink sink(&prog, 0);
    std::vector<sdp::SymmetricVariable> Qv;
    std::vector<sdp::MatrixVariable> Yv;
    std::vector<LmiGainMultiplierVariables> mv;
    std::vector<FixedGainMultiplierVariables> fmv;
    internal::BuildInto(p, pt.in, c, sink, &Qv, &Yv, &mv, &fmv);
    std::mt19937_64 rng(43);
    std::uniform_real_distribution<double> u(0.2, 3.0);
    VecX x = VecX::Zero(prog.num_variables());
    std::vector<Mat6> Q;
    std::vector<MatX> Y;
    for (int k = 0; k < p.num_nodes(); ++k) {
      Q.push_back(IssRandomSpd(rng, 0.1, 2.0));
      Y.push_back(MatX::Random(3, 6));
      for (int b = 0; b < 6; ++b)
        for (int a = b; a < 6; ++a) x[Qv[k](a, b).index] = Q[k](a, b);
      if (gain == GainSource::kLmi) {
        for (int b = 0; b < 6; ++b)
          for (int a = 0; a < 3; ++a) x[Yv[k](a, b).index] = Y[k](a, b);
      }
    }
    const int j = 2;
    ASSERT_GT(c.input_error_slope[j], 0.0);
    IntervalMultipliers m;
    auto draw = [&](const sdp::Variable& v, double* value) {
      ASSERT_GE(v.index, 0);
      *value = u(rng);
      x[v.index] = *value;
    };
    if (gain == GainSource::kTracking) {
      ASSERT_EQ(fmv.size(), static_cast<size_t>(p.num_nodes() - 1));
      const FixedGainMultiplierVariables& v = fmv[j];
      draw(v[0], &m.tau);
      for (int ch = 0; ch < 3; ++ch) {
        draw(v[1 + ch], &m.lambda_c[ch]);
        draw(v[4 + ch], &m.offset_c[ch]);
      }
      draw(v[7], &m.defect);
      draw(v[8], &m.tau_input);
      draw(v[9], &m.tau_input_error);
    } else {
      ASSERT_EQ(mv.size(), static_cast<size_t>(p.num_nodes() - 1));
      const LmiGainMultiplierVariables& v = mv[j];
      draw(v[0], &m.tau);
      draw(v[1], &m.tau_e);
      draw(v[2], &m.offset);
      draw(v[3], &m.lambda);
      draw(v[4], &m.defect);
      draw(v[5], &m.tau_input);
      draw(v[6], &m.tau_input_error);
    }
    const std::string at = " (interval " + std::to_string(j) + ")";
    MatX lmi;
    for (int i = 0; i < static_cast<int>(prog.lmis().size()); ++i) {
      if (prog.lmis()[i].description == "decrease condition at the start" + at) lmi = -prog.EvaluateLmi(sdp::LmiId{i}, x);
    }
    ASSERT_GT(lmi.rows(), 0);
    const Mat6 Qdot = (Q[j + 1] - Q[j]) / (p.nodes()[j + 1].t - p.nodes()[j].t);
    const MatX numeric =
        gain == GainSource::kTracking
            ? FixedGainDmiNumeric(p, p.nodes()[j].A, p.nodes()[j].K_fixed, Q[j], Qdot, p.intervals()[j].basis, m, pt.in.gamma[j], c, j)
            : DmiMatrixNumeric(p, p.nodes()[j].A, Q[j], Y[j], Qdot, m, pt.in.gamma[j], c, j);
    ASSERT_EQ(lmi.rows(), numeric.rows());
    EXPECT_LT((lmi - numeric).norm(), 1e-12 * numeric.norm()) << (gain == GainSource::kLmi ? "lmi gain" : "fixed gain");
    // The layout's variables exist exactly where the problem has the term.
    EXPECT_TRUE(FixedGainMultiplierUsed(c, j, 8) && FixedGainMultiplierUsed(c, j, 9));
    QProblemConstants exact = c;
    exact.input_gain = 0.0;
    EXPECT_FALSE(FixedGainMultiplierUsed(exact, j, 8) || LmiGainMultiplierUsed(exact, j, 5) || LmiGainMultiplierUsed(exact, j, 6));
  }
}

// The rounding bound's |M|_abs (docs/theory.md § Rounding-safe definiteness) is the decrease
// matrix with every input replaced by its absolute value and every minus sign by a plus,
// assembled here block by block: a term dropped from (or a sign left in) the absolute
// evaluation moves it, and the vertex proof would then under-count the rounding.
TEST(IssForm, TheFixedGainMatrixsAbsoluteEvaluationSumsEveryTermsAbsoluteValue) {
  const SmallProblem sp(Formulation::kIss, true);
  const FunnelProblem& p = *sp.p;
  const FixedGainPoint pt = RandomFixedGainPoint(p, 37);
  const QProblemInput& in = pt.in;
  const QProblemConstants& c = pt.c;
  const int j = 1;
  const Mat6 &Q = pt.Q, &Qdot = pt.Qdot;
  const Mat6& A = p.nodes()[j].A;
  const MatX& K = p.nodes()[j].K_fixed;
  const Mat6& T = p.intervals()[j].basis;
  const IntervalMultipliers& m = pt.m;
  const double g = in.gamma[j];
  const MatX Ma = FixedGainDmiNumeric(p, A, K, Q, Qdot, T, m, g, c, j, Evaluation::kAbsolute);
  const MatX Mv = FixedGainDmiNumeric(p, A, K, Q, Qdot, T, m, g, c, j);
  ASSERT_EQ(Ma.rows(), Mv.rows());
  const MatX Qa = Q.cwiseAbs(), Ba = MatX(p.B()).cwiseAbs(), Ka = K.cwiseAbs();
  const MatX Acla = A.cwiseAbs() + Ba * Ka;
  MatX oracle = MatX::Zero(Mv.rows(), Mv.cols());
  oracle.topLeftCorner(6, 6) = Qa * Acla.transpose() + Acla * Qa + Qdot.cwiseAbs() + (c.lambda_V + c.offset_budget) * Qa;
  int at = 6;
  auto put = [&](const MatX& col, double diag) {
    oracle.block(0, at, 6, col.cols()) = col;
    oracle.block(at, 0, col.cols(), 6) = col.transpose();
    oracle.block(at, at, col.cols(), col.cols()) = diag * MatX::Identity(col.cols(), col.cols());
    at += static_cast<int>(col.cols());
  };
  put(m.tau * p.E().cwiseAbs(), m.tau);
  put(g * Qa * p.F().cwiseAbs().transpose(), m.tau);
  for (int ch = 0; ch < 3; ++ch) {
    const MatX Pa = T.middleRows(errormodel::ErrorChannelFirstRow(ch), errormodel::ErrorChannelSize(ch)).transpose().cwiseAbs();
    put(m.lambda_c[ch] * Ba * Ka * Pa, m.lambda_c[ch]);
    put(std::sqrt(c.s_qc[j][ch]) * Qa, m.lambda_c[ch]);
    put(std::sqrt(c.R_c[j][ch]) * Ba * Ka * Pa, m.offset_c[ch]);
  }
  put(c.defect[j] * MatX::Identity(6, 6), m.defect);
  // The real world's input channel (w₁ with τ̃_u, w₂ with τ̃_w).
  MatX G = MatX::Zero(6, 3);
  G.bottomRows(3).setIdentity();
  ASSERT_GT(c.input_error_slope[j], 0.0);
  put(m.tau_input * G, m.tau_input);
  put(c.input_gain * Qa * Ka.transpose() * Ba.bottomRows(3).transpose(), m.tau_input);
  put(m.tau_input_error * G, m.tau_input_error);
  put(c.input_error_slope[j] * Qa, m.tau_input_error);
  ASSERT_EQ(at, Mv.rows());
  EXPECT_LT((Ma - oracle).cwiseAbs().maxCoeff(), 1e-13 * oracle.cwiseAbs().maxCoeff());
  // Every entry of the value is bounded by its absolute evaluation, and the corner strictly
  // exceeds it where Q̇ and the rest cancel.
  EXPECT_TRUE(((Mv.cwiseAbs() - Ma).array() <= 1e-13 * Ma.cwiseAbs().maxCoeff()).all());
  // The rounding bound is the absolute evaluation times 2γ₄₀ (zero where the entry is exactly zero).
  const MatX bound = RoundingBound(Ma, kVertexRoundingDepth);
  for (Eigen::Index i = 0; i < bound.size(); ++i) {
    if (Ma(i) == 0.0) {
      EXPECT_EQ(bound(i), 0.0);
    } else {
      EXPECT_GE(bound(i), 2.0 * 40.0 * 0x1p-53 * Ma(i));
      EXPECT_LT(bound(i), 2.01 * 40.0 * 0x1p-53 * Ma(i) + 1e-290);
    }
  }
}

// γ of formulation "iss" bounds the remainder alone (μ ≤ 0); the paper's adds d̄/√μ.
TEST(IssForm, TheRemainderBoundLeavesTheDefectOutWithoutAMuRegion) {
  const SmallProblem sp(Formulation::kIss);
  std::vector<Mat6> bound(sp.p->num_nodes(), 0.5 * Mat6::Identity());
  const auto iss = RigorousRemainderBound(*sp.p, bound, 0.0);
  const auto paper = RigorousRemainderBound(*sp.p, bound, 0.05);
  for (size_t j = 0; j < iss.size(); ++j) {
    EXPECT_GT(iss[j].defect, 0.0);
    EXPECT_NEAR(paper[j].gamma_direct - iss[j].gamma_direct, iss[j].defect / std::sqrt(0.05) * (1 + 1e-9),
                1e-12 * paper[j].gamma_direct);
  }
}

const FunnelSynthesis& PaperSynthesis(const SmallProblem& sp) {
  static const FunnelSynthesis syn = RunGammaIteration(*sp.p, *sdp::MakeSdpaBackend(), {});
  return syn;
}

// Dominance: a feasible point of the paper's form maps to a feasible point of the "iss" form
// with the same Q (docs/theory.md § Bounded-disturbance form): per interval λ̃^s_c = λ̃_c/(1+ε_c),
// β_c = R_c/λ̃_c, δ = d̄/(√μ γ_iss), τ̃' = τ̃/(1+δ), β_d = (1+1/δ)d̄²/τ̃ and α_j = Σ_c β_c + β_d.
TEST(IssForm, AFeasiblePointOfThePapersFormMapsToAFeasiblePointOfTheIssForm) {
  static const SmallProblem paper(Formulation::kPaper);
  const FunnelSynthesis& syn = PaperSynthesis(paper);
  ASSERT_TRUE(syn.converged) << syn.message;
  const SmallProblem iss(Formulation::kIss);
  const FunnelProblem& p = *iss.p;
  const QProblemSolution& ps = syn.solution;
  const auto& pc = ps.constants;
  const auto rem = RigorousRemainderBound(p, syn.bound, 0.0);
  QProblemInput in;
  in.bound = syn.bound;
  for (const auto& nb : syn.original) in.R_max.push_back(nb.R_max);
  for (const auto& rb : rem) {
    in.gamma.push_back(rb.gamma);
    in.defect.push_back(rb.defect);
  }
  int checked = 0;
  for (int j = 0; j + 1 < p.num_nodes(); ++j) {
    const IntervalMultipliers& pm = ps.multipliers[j];
    IntervalMultipliers im;
    const double gi = in.gamma[j], dbar = in.defect[j];
    ASSERT_GE(ps.gamma[j], gi + dbar / std::sqrt(pc.mu)) << "interval " << j;
    const double delta = dbar / (std::sqrt(pc.mu) * gi);
    im.tau = pm.tau / (1 + delta);
    im.defect = dbar > 0.0 ? (1 + 1 / delta) * dbar * dbar / pm.tau : 0.0;
    double alpha = im.defect;
    for (int ch = 0; ch < 3; ++ch) {
      im.lambda_c[ch] = pm.lambda_c[ch] / (1 + pc.eps_c[j][ch]);
      im.offset_c[ch] = pc.R_c[j][ch] / pm.lambda_c[ch];
      alpha += im.offset_c[ch];
    }
    in.offset_budget = alpha;
    const QProblemConstants c = ComputeQProblemConstants(p, in);
    const double dt = p.nodes()[j + 1].t - p.nodes()[j].t;
    const Mat6 Qdot = (ps.Q[j + 1] - ps.Q[j]) / dt;
    auto M = [&](int kA, int kQ) {
      return FixedGainDmiNumeric(p, p.nodes()[kA].A, p.nodes()[kA].K_fixed, ps.Q[kQ], Qdot, p.intervals()[j].basis, im,
                                 gi, c, j);
    };
    for (const MatX& V : {M(j, j), M(j + 1, j + 1), MatX(0.5 * (M(j, j + 1) + M(j + 1, j)))}) {
      EXPECT_LE(IssMaxEig(V), 1e-9 * std::max(1.0, V.norm())) << "interval " << j;
      ++checked;
    }
  }
  EXPECT_EQ(checked, 3 * (p.num_nodes() - 1));
}

// The certified terminal pointing bound of a synthesis's exported funnel.
double IssTerminalBound(const FunnelProblem& p, const FunnelSynthesis& f) {
  const guidance::PointingGuidance g(p.scenario());
  const FunnelNode& last = p.nodes().back();
  return ComputeTerminalPointingBound(QToPhysical(p, f.solution.Q.back()), last.sigma_nom,
                                      g.PointingErrorDeg(last.sigma_nom, last.t))
      .bound_deg;
}

// synthesis.entry_fraction: the exported funnel keeps at least that fraction of the largest
// entry volume and has a smaller certified terminal pointing bound, and is a solution that
// passes the vertex proof.
TEST(IssForm, ExitTighteningKeepsTheEntryFractionAndShrinksTheTerminalBound) {
  SmallProblem wide(Formulation::kIss);
  wide.s.synthesis.entry_fraction = 1.0;  // the largest-entry funnel itself
  const FunnelProblem pw(wide.s, wide.nominal, wide.errors, NonlinearityChannel::kDirect, GainSource::kTracking);
  const FunnelSynthesis big = RunGammaIteration(pw, *sdp::MakeSdpaBackend(), {});
  ASSERT_TRUE(big.converged) << big.message;
  SmallProblem tight(Formulation::kIss);
  tight.s.synthesis.entry_fraction = 0.8;
  const FunnelProblem p(tight.s, tight.nominal, tight.errors, NonlinearityChannel::kDirect, GainSource::kTracking);
  const FunnelSynthesis small = RunGammaIteration(p, *sdp::MakeSdpaBackend(), {});
  ASSERT_TRUE(small.converged) << small.message;
  EXPECT_NEAR(small.entry_max_log_det_Q0, big.solution.log_det_Q0, 1e-9);
  EXPECT_GE(std::exp(small.solution.log_det_Q0 / 6), 0.8 * std::exp(big.solution.log_det_Q0 / 6) * (1 - 1e-6));
  auto bound = [&](const FunnelSynthesis& f) { return IssTerminalBound(p, f); };
  EXPECT_LT(bound(small), 0.9 * bound(big));
  EXPECT_TRUE(ProveDecreaseVertices(p, small.solution).proved);
}

// synthesis.exit_refinements: each round re-proves γ on a bound between the tightened funnel and
// the previous bound, and the funnel, its bound and its γ are recorded together: the bound lies
// inside Q_max and contains the funnel, the recorded γ is the rigorous remainder bound on it (what
// verify's provenance recomputes), no larger than before, and the exit is no worse.
TEST(IssForm, ExitRefinementsReproveGammaOnTheBoundTheFunnelRecords) {
  auto run = [](int refinements, SmallProblem* sp) {
    sp->s.synthesis.entry_fraction = 0.8;
    sp->s.synthesis.exit_refinements = refinements;
    sp->p = std::make_unique<FunnelProblem>(sp->s, sp->nominal, sp->errors, NonlinearityChannel::kDirect,
                                            GainSource::kTracking);
    return RunGammaIteration(*sp->p, *sdp::MakeSdpaBackend(), {});
  };
  SmallProblem a(Formulation::kIss), b(Formulation::kIss);
  const FunnelSynthesis plain = run(0, &a), refined = run(2, &b);
  ASSERT_TRUE(plain.converged && refined.converged) << plain.message << " / " << refined.message;
  ASSERT_NE(refined.message.find("gamma re-proved"), std::string::npos) << refined.message;
  const FunnelProblem& p = *b.p;
  const std::vector<RemainderBound> rem = RigorousRemainderBound(p, refined.bound, 0.0);
  ASSERT_EQ(rem.size(), refined.solution.gamma.size());
  bool moved = false;
  for (size_t j = 0; j < rem.size(); ++j) {
    EXPECT_EQ(refined.solution.gamma[j], rem[j].gamma) << "interval " << j;
    EXPECT_LE(refined.solution.gamma[j], plain.solution.gamma[j] * (1 + 1e-12)) << "interval " << j;
    moved = moved || refined.solution.gamma[j] < 0.99 * plain.solution.gamma[j];
  }
  EXPECT_TRUE(moved) << "no interval's gamma fell";
  for (int k = 0; k < p.num_nodes(); ++k) {
    const Mat6& B = refined.bound[static_cast<size_t>(k)];
    EXPECT_LE(IssMaxEig(B - refined.original[static_cast<size_t>(k)].Q_max), 1e-12 * IssMaxEig(B)) << "node " << k;
    EXPECT_LE(IssMaxEig(refined.solution.Q[static_cast<size_t>(k)] - B), 1e-9 * IssMaxEig(B)) << "node " << k;
  }
  // Node 0's bound is kept (the entry floor leaves no room there).
  EXPECT_EQ((refined.bound[0] - plain.bound[0]).norm(), 0.0);
  EXPECT_GE(std::exp(refined.solution.log_det_Q0 / 6), 0.8 * std::exp(refined.entry_max_log_det_Q0 / 6) * (1 - 1e-6));
  auto bound = [&](const FunnelSynthesis& f) { return IssTerminalBound(p, f); };
  EXPECT_LE(bound(refined), bound(plain) * (1 + 1e-6));
  EXPECT_TRUE(ProveDecreaseVertices(p, refined.solution).proved);
}

// The offset budget's search tries α₀ and both neighbours first, walks outward only past a
// neighbour that beat α₀ (or when none of the three solved), and keeps the largest funnel of
// those it tried.
TEST(IssForm, OffsetBudgetSearchWalksOutwardOnlyWhereANeighbourBeatTheStart) {
  SmallProblem sp(Formulation::kIss);
  sp.s.synthesis.offset_budget_search = true;
  sp.s.synthesis.entry_fraction = 1.0;
  const double a0 = sp.s.synthesis.offset_budget_per_s;
  const FunnelProblem p(sp.s, sp.nominal, sp.errors, NonlinearityChannel::kDirect, GainSource::kTracking);
  const FunnelSynthesis f = RunGammaIteration(p, *sdp::MakeSdpaBackend(), {});
  ASSERT_GE(f.mu_search.size(), 3u);
  EXPECT_EQ(f.mu_search[0].mu, a0);
  EXPECT_EQ(f.mu_search[1].mu, 0.5 * a0);
  EXPECT_EQ(f.mu_search[2].mu, 2.0 * a0);
  auto solved = [](const MuCandidate& c) { return sdp::HasSolution(c.status); };
  const int best3 = [&] {
    int b = -1;
    for (int i = 0; i < 3; ++i)
      if (solved(f.mu_search[i]) && (b < 0 || f.mu_search[i].log_det_Q0 > f.mu_search[b].log_det_Q0)) b = i;
    return b;
  }();
  std::vector<double> expected = {a0, 0.5 * a0, 2.0 * a0};
  if (best3 < 0 || best3 == 1) expected.push_back(0.25 * a0);
  if (best3 < 0 || best3 == 2) expected.push_back(4.0 * a0);
  ASSERT_EQ(f.mu_search.size(), expected.size());
  for (size_t i = 0; i < expected.size(); ++i) EXPECT_EQ(f.mu_search[i].mu, expected[i]);
  ASSERT_TRUE(f.converged) << f.message;
  // The γ-iteration started from the largest first funnel among those tried (it converges here).
  double best_log_det = -INFINITY, best_mu = NAN;
  for (const MuCandidate& c : f.mu_search)
    if (solved(c) && c.log_det_Q0 > best_log_det) best_log_det = c.log_det_Q0, best_mu = c.mu;
  EXPECT_EQ(f.mu, best_mu);
}

// With two threads the independent Q-problems (the offset budget's candidates, the two channels'
// γ-iterations) are solved at once in child processes (SolverOptions::own_process), sharing one
// solve cache; the synthesis is the sequential one bit for bit, the same candidates in the same
// order, and the cache solves each distinct Q-problem once either way.
TEST(ConcurrentSynthesis, TwoThreadsInChildProcessesGiveTheSequentialSynthesisBitForBit) {
  SmallProblem sp(Formulation::kIss);
  sp.s.synthesis.offset_budget_search = true;
  sp.s.synthesis.entry_fraction = 0.8;
  sp.s.synthesis.exit_refinements = 1;
  sp.s.synthesis.nonlinearity_channel = std::nullopt;  // "auto": both channels
  sp.s.synthesis.gain_schedule = GainSource::kTracking;
  const auto sdpa = sdp::MakeSdpaBackend();
  auto run = [&](int threads, bool own_process, std::optional<FunnelProblem>* kept) {
    GammaIterationOptions o;
    o.threads = threads;
    o.solver.own_process = own_process;
    o.solver.cache = std::make_shared<sdp::SolveCache>();
    FunnelSynthesis f = SynthesizeOverChannels(sp.s, sp.nominal, sp.errors, *sdpa, o, kept);
    return std::make_pair(std::move(f), o.solver.cache);
  };
  std::optional<FunnelProblem> kept1, kept2;
  const auto [one, cache1] = run(1, false, &kept1);
  const auto [two, cache2] = run(2, true, &kept2);
  ASSERT_TRUE(one.converged) << one.message;
  ASSERT_EQ(one.channel_search.size(), 2u);
  EXPECT_EQ(kept1->channel(), kept2->channel());
  EXPECT_EQ(two.message, one.message);
  ASSERT_EQ(two.solution.Q.size(), one.solution.Q.size());
  for (size_t k = 0; k < one.solution.Q.size(); ++k) EXPECT_TRUE(two.solution.Q[k] == one.solution.Q[k]) << "node " << k;
  EXPECT_EQ(two.solution.gamma, one.solution.gamma);
  ASSERT_EQ(two.mu_search.size(), one.mu_search.size());
  for (size_t i = 0; i < one.mu_search.size(); ++i) {
    EXPECT_EQ(two.mu_search[i].mu, one.mu_search[i].mu) << i;
    EXPECT_EQ(two.mu_search[i].status, one.mu_search[i].status) << i;
    EXPECT_EQ(two.mu_search[i].log_det_Q0, one.mu_search[i].log_det_Q0) << i;
  }
  for (size_t c = 0; c < 2; ++c) {
    EXPECT_EQ(two.channel_search[c].channel, one.channel_search[c].channel);
    EXPECT_EQ(two.channel_search[c].log_det_Q0, one.channel_search[c].log_det_Q0);
    EXPECT_EQ(two.channel_search[c].terminal_bound_deg, one.channel_search[c].terminal_bound_deg);
  }
  ASSERT_EQ(two.history.size(), one.history.size());
  for (size_t i = 0; i < one.history.size(); ++i) EXPECT_EQ(two.history[i].log_det_Q0, one.history[i].log_det_Q0) << i;
  EXPECT_EQ(cache2->misses(), cache1->misses());
  EXPECT_EQ(cache2->hits(), cache1->hits());
  EXPECT_GT(cache1->hits(), 0);  // the second channel's candidates at γ = 0 are the first's
}

// The uniform baseline's tightening skips the re-linearised second pass: the entry floor binds in
// both passes, so the entry (what the baseline is compared by) is the same.
TEST(ConcurrentSynthesis, TheBaselinesOnePassTighteningKeepsTheEntry) {
  SmallProblem sp(Formulation::kIss);
  sp.s.synthesis.entry_fraction = 0.8;
  sp.s.synthesis.exit_refinements = 0;
  const FunnelProblem p(sp.s, sp.nominal, sp.errors, NonlinearityChannel::kDirect, GainSource::kTracking);
  GammaIterationOptions two_passes, one_pass;
  two_passes.solver.cache = std::make_shared<sdp::SolveCache>();
  one_pass.solver.cache = std::make_shared<sdp::SolveCache>();
  one_pass.relinearise_exit = false;
  const FunnelSynthesis a = RunGammaIteration(p, *sdp::MakeSdpaBackend(), two_passes);
  const FunnelSynthesis b = RunGammaIteration(p, *sdp::MakeSdpaBackend(), one_pass);
  ASSERT_TRUE(a.converged && b.converged) << a.message << " / " << b.message;
  // The runs differ only by the second pass and its solves (here SDPA does not solve it, even
  // re-solved, so the first pass is kept by both; on the default scenario it solves, with the
  // same entry to 4 digits).
  EXPECT_GT(two_passes.solver.cache->misses(), one_pass.solver.cache->misses());
  EXPECT_EQ(b.entry_max_log_det_Q0, a.entry_max_log_det_Q0);
  EXPECT_NEAR(b.solution.log_det_Q0, a.solution.log_det_Q0, 1e-6);
  EXPECT_NEAR(std::exp(b.solution.log_det_Q0 / 6), 0.8 * std::exp(b.entry_max_log_det_Q0 / 6), 1e-6 * std::exp(b.entry_max_log_det_Q0 / 6));
  EXPECT_TRUE(ProveDecreaseVertices(p, b.solution).proved);
}

}  // namespace
}  // namespace rcvs::funnel
