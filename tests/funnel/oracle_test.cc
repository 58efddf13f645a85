// Independent oracles for the certificate path (docs/verify.md § How the verifier itself is
// tested): the Q-problem constants against the formulas of docs/theory.md written out here; the
// decrease LMI (start, end and cross term, both nonlinearity channels) and the verifier's numeric
// decrease matrix against the S-procedure quadratic form they stand for, assembled here by
// polarisation of the scalar form; the remainder g̃ against f(x̄+η) − f(x̄) − Aη with A from
// central differences; the paper channel's γ against its hand-written E⁺ and F; the fill ratio κ.
#include <random>

#include <gtest/gtest.h>

#include "funnel/gamma_iteration.h"
#include "funnel/mproblem.h"
#include "funnel/qproblem.h"
#include "sdp/solver.h"

namespace rcvs::funnel {
namespace {

Mat6 RandomSpd(std::mt19937_64& rng, double lo, double hi) {
  std::uniform_real_distribution<double> u(std::log(lo), std::log(hi));
  const Mat6 R = Eigen::HouseholderQR<Mat6>(Mat6::Random()).householderQ();
  Vec6 d;
  for (int i = 0; i < 6; ++i) d[i] = std::exp(u(rng));
  return R * d.asDiagonal() * R.transpose();
}
double LambdaMin(const Mat6& M) { return Eigen::SelfAdjointEigenSolver<Mat6>(M).eigenvalues().minCoeff(); }
double LambdaMax(const Mat6& M) { return Eigen::SelfAdjointEigenSolver<Mat6>(M).eigenvalues().maxCoeff(); }

// A 6-node horizon whose error profile changes from stamp to stamp (s and l per interval differ,
// so every max/min over the two nodes of an interval matters).
struct VaryingErrorsSmall {
  Scenario s;
  guidance::NominalTrajectory nominal;
  errormodel::ErrorProfile errors;
  std::unique_ptr<FunnelProblem> paper, direct;
  explicit VaryingErrorsSmall(double q_lo_fraction = 0.15) {
    s = DefaultScenario();
    s.uncertainty = UncertaintyConfig::None();  // the exact model (the input channel: iss_test.cc, uncertainty_test.cc)
    s.horizon.nodes = 6;
    // A non-isotropic inertia: with J = 900 I the gyroscopic term ω × Jω vanishes, the rate rows
    // of g̃ are zero, and E⁺ could not be told from Eᵀ.
    s.ego.inertia_kg_m2 = Vec3(900.0, 700.0, 1100.0).asDiagonal();
    s.synthesis.q_lo_fraction = q_lo_fraction;
    s.synthesis.formulation = Formulation::kPaper;  // the μ-region's constants (tests/funnel/iss_test.cc: "iss")
    nominal = guidance::SimulateNominal(s);
    errors.source = "synthetic";
    errors.r = s.scaling.safe_set_radius;
    for (int k = 0; k <= 10; ++k) {
      errors.t.push_back(5.0 * k);
      errors.s.push_back(0.05 + 0.01 * ((3 * k) % 7));
      errors.l.push_back(0.01 + 0.004 * ((5 * k) % 9));
      errors.gamma.push_back(0.0);
    }
    paper = std::make_unique<FunnelProblem>(s, nominal, errors, NonlinearityChannel::kPaper);
    direct = std::make_unique<FunnelProblem>(s, nominal, errors, NonlinearityChannel::kDirect);
  }
};

QProblemInput RandomInput(const FunnelProblem& p, std::mt19937_64& rng) {
  QProblemInput in;
  for (int k = 0; k < p.num_nodes(); ++k) {
    in.bound.push_back(RandomSpd(rng, 0.05, 0.8));
    in.R_max.push_back(Mat3::Identity());
  }
  in.gamma.assign(p.num_nodes() - 1, 0.02);
  return in;
}

// docs/theory.md § Perception error (Lemma 1), § Feasibility (control inclusion, gain bound):
//   q_lo,k = q_lo_fraction λmin(bound_k);  ν = min_k min(2 q_lo,k, √(q_lo,k λmax,k));
//   on interval j: Λ_j = max(λmax(bound_j), λmax(bound_j+1)), ε_j = l_j/(s_j √Λ_j),
//   s_q = (1+ε)s², R = (1+1/ε)l², β_j = (s_j √Λ_j + l_j)/√min(q_lo,j, q_lo,j+1);
//   β at a node = the larger β of its intervals.
void ExpectConstantsMatchTheory(const FunnelProblem& p, const QProblemInput& in) {
  const QProblemConstants c = ComputeQProblemConstants(p, in);
  const auto& syn = p.scenario().synthesis;
  const int n = p.num_nodes();
  double nu = INFINITY;
  for (int k = 0; k < n; ++k) {
    const double q_lo = syn.q_lo_fraction * LambdaMin(in.bound[k]);
    EXPECT_NEAR(c.q_lo[k], q_lo, 1e-14) << "node " << k;
    nu = std::min({nu, 2.0 * q_lo, std::sqrt(q_lo * LambdaMax(in.bound[k]))});
  }
  for (int k = 0; k < n; ++k) EXPECT_NEAR(c.nu[k], nu, 1e-14) << "node " << k;
  std::vector<double> beta(n - 1);
  for (int j = 0; j + 1 < n; ++j) {
    // The error bound the feedback sees: the profile's, widened by the camera-rate hold when
    // synthesis.control_period_s > 0 (docs/theory.md § Sampled-data feedback, tested in
    // tests/funnel/sampled_data_test.cc); equal to the profile's in continuous time.
    const double s_prof = p.errors().MaxSlope(p.nodes()[j].t, p.nodes()[j + 1].t);
    const double l_prof = p.errors().MaxOffset(p.nodes()[j].t, p.nodes()[j + 1].t);
    const double s = c.held[j].s, l = c.held[j].l;
    if (p.control_period() == 0.0) {
      EXPECT_EQ(s, s_prof);
      EXPECT_EQ(l, l_prof);
    } else {
      EXPECT_GT(s, s_prof);
      EXPECT_GT(l, l_prof);
    }
    const double big = std::max(LambdaMax(in.bound[j]), LambdaMax(in.bound[j + 1]));
    const double eps = syn.eps > 0.0 ? syn.eps : l / (s * std::sqrt(big));
    const double q_lo = syn.q_lo_fraction * std::min(LambdaMin(in.bound[j]), LambdaMin(in.bound[j + 1]));
    beta[j] = (s * std::sqrt(big) + l) / std::sqrt(q_lo);
    EXPECT_NEAR(c.eps[j], eps, 1e-12 * eps) << "interval " << j;
    EXPECT_NEAR(c.s_q[j], (1 + eps) * s * s, 1e-14) << "interval " << j;
    EXPECT_NEAR(c.R[j], (1 + 1 / eps) * l * l, 1e-12 * c.R[j]) << "interval " << j;
    EXPECT_NEAR(c.beta_interval[j], beta[j], 1e-12 * beta[j]) << "interval " << j;
  }
  for (int k = 0; k < n; ++k) {
    const double b = std::max(k > 0 ? beta[k - 1] : 0.0, k + 1 < n ? beta[k] : 0.0);
    EXPECT_NEAR(c.beta[k], b, 1e-12 * b) << "node " << k;
  }
  EXPECT_EQ(c.lambda_V, syn.decay_rate_per_s);
  EXPECT_EQ(c.k_bar, syn.gain_bound);
  EXPECT_EQ(c.mu, in.mu > 0 ? in.mu : syn.mu);
}

TEST(QProblemConstantsOracle, BetaEpsQloAndNuAreTheFormulasOfTheTheory) {
  std::mt19937_64 rng(17);
  const VaryingErrorsSmall a;  // 4 q_lo < λmax: ν = 2 q_lo
  ExpectConstantsMatchTheory(*a.paper, RandomInput(*a.paper, rng));
  const VaryingErrorsSmall b(0.6);  // a nearly round bound with a large fraction: ν = √(q_lo λmax) somewhere
  QProblemInput in = RandomInput(*b.paper, rng);
  for (auto& B : in.bound) B = 0.5 * Mat6::Identity() + 0.02 * B;
  const QProblemConstants c = ComputeQProblemConstants(*b.paper, in);
  EXPECT_LT(c.nu[0], 2.0 * *std::min_element(c.q_lo.begin(), c.q_lo.end()));
  ExpectConstantsMatchTheory(*b.paper, in);
  VaryingErrorsSmall fixed;
  fixed.s.synthesis.eps = 0.3;  // synthesis.eps > 0 fixes ε
  const FunnelProblem p(fixed.s, fixed.nominal, fixed.errors);
  in.mu = 0.01;
  ExpectConstantsMatchTheory(p, in);
}

// The fixed-gain funnel's constants (docs/theory.md § Fixed-gain funnel), per channel c of the
// interval's held bound (s_c, l_c): ε_c = l_c/(s_c √Λ) (or synthesis.eps), s_q,c = (1+ε_c)s_c²,
// R_c = (1+1/ε_c)l_c², β = √(Σ_c (s_c√Λ + l_c)²)/√q_lo, and the error's torque share
// c = Σ_c max(‖K̃_j P_cᵀ‖, ‖K̃_j+1 P_cᵀ‖)(s_c √Λ + l_c)/√min(λmin R_max,j, λmin R_max,j+1), so that
// the control condition's factor is (1 − c)².
TEST(QProblemConstantsOracle, FixedGainChannelConstantsAndTheTorqueShareAreTheFormulasOfTheTheory) {
  std::mt19937_64 rng(23);
  const VaryingErrorsSmall a;
  const FunnelProblem p(a.s, a.nominal, a.errors, NonlinearityChannel::kDirect, GainSource::kTracking);
  QProblemInput in = RandomInput(p, rng);
  // A room of its own per axis and node, so that each axis's share uses its own R_ii.
  for (int k = 0; k < p.num_nodes(); ++k) in.R_max[k] = Vec3(0.5 + 0.1 * k, 0.9 - 0.05 * k, 0.7 + 0.02 * k).asDiagonal();
  const QProblemConstants c = ComputeQProblemConstants(p, in);
  const auto& syn = p.scenario().synthesis;
  ASSERT_TRUE(p.fixed_gain());
  for (int j = 0; j + 1 < p.num_nodes(); ++j) {
    const auto& h = c.held[j];
    const double big = std::max(LambdaMax(in.bound[j]), LambdaMax(in.bound[j + 1]));
    const double q_lo = syn.q_lo_fraction * std::min(LambdaMin(in.bound[j]), LambdaMin(in.bound[j + 1]));
    const double r_min = std::min(in.R_max[j].eigenvalues().real().minCoeff(), in.R_max[j + 1].eigenvalues().real().minCoeff());
    double rho2 = 0.0, share = 0.0;
    Vec3 share_axis = Vec3::Zero();
    for (int ch = 0; ch < errormodel::kNumErrorChannels; ++ch) {
      const double sc = h.s_c[ch], lc = h.l_c[ch];
      ASSERT_GT(lc, 0.0) << "interval " << j << " channel " << ch;
      const double eps = syn.eps > 0.0 ? syn.eps : lc / (sc * std::sqrt(big));
      EXPECT_NEAR(c.eps_c[j][ch], eps, 1e-12 * eps) << "interval " << j << " channel " << ch;
      EXPECT_NEAR(c.s_qc[j][ch], (1 + eps) * sc * sc, 1e-14) << "interval " << j << " channel " << ch;
      EXPECT_NEAR(c.R_c[j][ch], (1 + 1 / eps) * lc * lc, 1e-12 * c.R_c[j][ch]) << "interval " << j << " channel " << ch;
      const double rho_c = sc * std::sqrt(big) + lc;
      rho2 += rho_c * rho_c;
      const MatX Pt = p.intervals()[j].basis.middleRows(errormodel::ErrorChannelFirstRow(ch), errormodel::ErrorChannelSize(ch)).transpose();
      auto norm2 = [](const MatX& M) { return Eigen::JacobiSVD<MatX>(M).singularValues()(0); };
      share += std::max(norm2(p.nodes()[j].K_fixed * Pt), norm2(p.nodes()[j + 1].K_fixed * Pt)) * rho_c;
      for (int i = 0; i < 3; ++i) {
        const double k0 = std::sqrt((Pt.transpose() * p.nodes()[j].K_fixed.row(i).transpose()).squaredNorm());
        const double k1 = std::sqrt((Pt.transpose() * p.nodes()[j + 1].K_fixed.row(i).transpose()).squaredNorm());
        share_axis(i) += std::max(k0, k1) * rho_c;
      }
    }
    for (int i = 0; i < 3; ++i) {
      // Axis i: c_i = Σ_c max_nodes ‖P_c k_i‖ ρ_c / √min_nodes R_ii.
      const double frac_i = share_axis(i) / std::sqrt(std::min(in.R_max[j](i, i), in.R_max[j + 1](i, i)));
      ASSERT_LT(frac_i, 1.0) << "interval " << j << " axis " << i << ": the torque share must leave room";
      EXPECT_NEAR(c.ctrl_shrink[j](i), (1 - frac_i) * (1 - frac_i), 1e-12) << "interval " << j << " axis " << i;
    }
    // Dominance over the one matrix condition K̃QK̃ᵀ ⪯ (1 − c)²R̃ (c with the operator norms and
    // λmin(R̃)): c_i ≤ c, and its diagonal is each axis's condition with (1 − c)² ≤ (1 − c_i)².
    const double frac = share / std::sqrt(r_min);
    ASSERT_LT(frac, 1.0) << "interval " << j;
    for (int i = 0; i < 3; ++i) EXPECT_GE(c.ctrl_shrink[j](i), (1 - frac) * (1 - frac) - 1e-15) << "interval " << j;
    EXPECT_GT(c.ctrl_shrink[j].maxCoeff(), (1 - frac) * (1 - frac) + 1e-3) << "interval " << j << ": the axes' rooms differ";
    EXPECT_NEAR(c.beta_interval[j], std::sqrt(rho2) / std::sqrt(q_lo), 1e-12 * c.beta_interval[j]) << "interval " << j;
  }
}

// ----- The decrease LMI against the S-procedure quadratic form -----

// The quadratic form of docs/theory.md § Invariance in z = (η̃, w, w_e) once the e-row and the
// constant are split off (they are the multiplier rows):
//   Φ(z) = V̇ + λ_V V + τ(γ²‖Fη̃‖² − ‖w‖²) − τ_e‖w_e‖² + λ s_q‖η̃‖² + α‖η̃‖²,
//   V = η̃ᵀPη̃, P = Q⁻¹, V̇ = 2η̃ᵀP(Aη̃ + BKη̃ + Ew + Bw_e) − η̃ᵀPQ̇Pη̃, K = YQ⁻¹,
// with the physical multipliers τ = 1/τ̃, τ_e = 1/τ̃_e, α = 1/α̃, λ = 1/λ̃.  Its matrix N (by
// polarisation of the scalar Φ) is ⪯ 0 iff the LMI holds; precisely, by congruence with
// diag(Q, ·) and Schur complements, the LMI's Schur complement on its diagonal multiplier block
// is Q S(N) Q with S(N) = N_ηη − N_η,w N_w,w⁻¹ N_w,η.  Both channels: E (6×n_w), F (n_h×6).
MatX SchurOfQuadraticForm(const MatX& E, const MatX& F, const Mat63& B, const Mat6& A, const Mat6& Q, const MatX& Y,
                          const Mat6& Qdot, const IntervalMultipliers& m, double gamma, double s_q, double lambda_V) {
  const int nw = static_cast<int>(E.cols()), nz = 6 + nw + 3;
  const Mat6 P = Q.inverse();
  const MatX K = Y * P;
  const double tau = 1 / m.tau, tau_e = 1 / m.tau_e, alpha = 1 / m.alpha, lambda = 1 / m.lambda;
  auto phi = [&](const VecX& z) {
    const Vec6 eta = z.head<6>();
    const VecX w = z.segment(6, nw);
    const Vec3 we = z.tail<3>();
    const Vec6 eta_dot = A * eta + B * (K * eta) + E * w + B * we;
    const double V = eta.dot(P * eta);
    const double Vdot = 2 * eta.dot(P * eta_dot) - eta.dot(P * Qdot * P * eta);
    return Vdot + lambda_V * V + tau * (gamma * gamma * (F * eta).squaredNorm() - w.squaredNorm()) -
           tau_e * we.squaredNorm() + lambda * s_q * eta.squaredNorm() + alpha * eta.squaredNorm();
  };
  MatX N(nz, nz);
  for (int i = 0; i < nz; ++i) {
    for (int k = 0; k < nz; ++k) {
      const VecX ei = VecX::Unit(nz, i), ek = VecX::Unit(nz, k);
      N(i, k) = 0.5 * (phi(ei + ek) - phi(ei) - phi(ek));
    }
  }
  const MatX Nww = N.bottomRightCorner(nw + 3, nw + 3);
  const MatX S = N.topLeftCorner(6, 6) - N.topRightCorner(6, nw + 3) * Nww.inverse() * N.bottomLeftCorner(nw + 3, 6);
  return Q * S * Q;
}

// The Schur complement of the LMI matrix M (size 6 + k) on its lower-right block.
MatX SchurOfLmi(const MatX& M) {
  const int k = static_cast<int>(M.rows()) - 6;
  return M.topLeftCorner(6, 6) - M.topRightCorner(6, k) * M.bottomRightCorner(k, k).inverse() * M.bottomLeftCorner(k, 6);
}

// Sets the program variables of node k's Q (SPD), Y and interval j's multipliers (positive).
struct NodeValues {
  Mat6 Q;
  MatX Y;
};

void SetSymmetric(const sdp::SymmetricVariable& v, const Mat6& value, VecX* x) {
  for (int j = 0; j < 6; ++j)
    for (int i = j; i < 6; ++i) (*x)[v(i, j).index] = value(i, j);
}
void SetMatrix(const sdp::MatrixVariable& v, const MatX& value, VecX* x) {
  for (int j = 0; j < v.cols(); ++j)
    for (int i = 0; i < v.rows(); ++i) (*x)[v(i, j).index] = value(i, j);
}

void ExpectDecreaseLmisMatchTheQuadraticForm(const FunnelProblem& p, double gamma) {
  std::mt19937_64 rng(23);
  std::uniform_real_distribution<double> u(0.2, 3.0);
  QProblemInput in = RandomInput(p, rng);
  in.gamma.assign(p.num_nodes() - 1, gamma);
  const QProblemConstants c = ComputeQProblemConstants(p, in);
  sdp::Program prog;
  std::vector<sdp::SymmetricVariable> Qv;
  std::vector<sdp::MatrixVariable> Yv;
  std::vector<LmiGainMultiplierVariables> mv;
  BuildQProblem(p, in, c, &prog, &Qv, &Yv, &mv);
  VecX x = VecX::Zero(prog.num_variables());
  std::vector<NodeValues> node;
  for (int k = 0; k < p.num_nodes(); ++k) {
    node.push_back({RandomSpd(rng, 0.1, 2.0), MatX::Random(3, 6)});
    SetSymmetric(Qv[k], node[k].Q, &x);
    SetMatrix(Yv[k], node[k].Y, &x);
  }
  std::vector<IntervalMultipliers> mult;
  for (const auto& m : mv) {
    mult.push_back({u(rng), u(rng), u(rng), u(rng)});
    x[m[0].index] = mult.back().tau;
    x[m[1].index] = mult.back().tau_e;
    x[m[2].index] = mult.back().alpha;
    x[m[3].index] = mult.back().lambda;
  }
  const int nw = static_cast<int>(p.E().cols()), nh = static_cast<int>(p.F().rows());
  const int size = 6 + (gamma > 0 ? nw + nh : 0) + 15;
  // The builder's three LMIs of interval j (they encode −M ⪰ 0).
  auto lmi = [&](const std::string& description) {
    for (int i = 0; i < static_cast<int>(prog.lmis().size()); ++i)
      if (prog.lmis()[i].description == description) return MatX(-prog.EvaluateLmi(sdp::LmiId{i}, x));
    ADD_FAILURE() << "no LMI " << description;
    return MatX(MatX::Zero(size, size));
  };
  for (int j : {0, 3}) {
    const std::string at = " (interval " + std::to_string(j) + ")";
    const MatX M00 = lmi("decrease condition at the start" + at);
    const MatX M11 = lmi("decrease condition at the end" + at);
    const MatX M01 = lmi("decrease condition cross term" + at);
    ASSERT_EQ(M00.rows(), size);
    ASSERT_EQ(M01.rows(), size);
    ASSERT_EQ(M11.rows(), size);
    const double dt = p.nodes()[j + 1].t - p.nodes()[j].t;
    const Mat6 Qdot = (node[j + 1].Q - node[j].Q) / dt;
    // Lemma 6: along the interval M(σ) = (1−σ)²M₀₀ + 2σ(1−σ)M₀₁ + σ²M₁₁ is the decrease matrix of
    // the FOH data at σ; its Schur complement must be the quadratic form's at σ.
    for (double sg : {0.0, 0.3, 0.5, 1.0}) {
      const MatX M = (1 - sg) * (1 - sg) * M00 + 2 * sg * (1 - sg) * M01 + sg * sg * M11;
      const Mat6 A = (1 - sg) * p.nodes()[j].A + sg * p.nodes()[j + 1].A;
      const Mat6 Q = (1 - sg) * node[j].Q + sg * node[j + 1].Q;
      const MatX Y = (1 - sg) * node[j].Y + sg * node[j + 1].Y;
      const MatX oracle = SchurOfQuadraticForm(gamma > 0 ? p.E() : MatX::Zero(6, 0), p.F(), p.B(), A, Q, Y, Qdot,
                                               mult[j], gamma, c.s_q[j], c.lambda_V);
      EXPECT_LT((SchurOfLmi(M) - oracle).norm(), 1e-9 * (1 + oracle.norm())) << "interval " << j << " sigma " << sg;
      // The multiplier block is negative definite (the Schur complement is the whole condition).
      EXPECT_LT(Eigen::SelfAdjointEigenSolver<MatX>(M.bottomRightCorner(size - 6, size - 6)).eigenvalues().maxCoeff(), 0.0);
      // The verifier's own numeric matrix (DmiMatrixNumeric) is the same condition.
      const MatX numeric = DmiMatrixNumeric(p, A, Q, Y, Qdot, mult[j], gamma, c, j);
      ASSERT_EQ(numeric.rows(), size);
      EXPECT_LT((SchurOfLmi(numeric) - oracle).norm(), 1e-9 * (1 + oracle.norm())) << "interval " << j << " sigma " << sg;
    }
    // And the dense check's matrix at t on the interval (FOH Q, Y, A; Q̇ of the interval).
    QProblemSolution sol;
    sol.constants = c;
    sol.gamma = in.gamma;
    sol.multipliers = mult;
    for (const auto& nv : node) {
      sol.Q.push_back(nv.Q);
      sol.Y.push_back(nv.Y);
    }
    const double sg = 0.3, t = p.nodes()[j].t + sg * dt;
    const MatX oracle = SchurOfQuadraticForm(gamma > 0 ? p.E() : MatX::Zero(6, 0), p.F(), p.B(),
                                             (1 - sg) * p.nodes()[j].A + sg * p.nodes()[j + 1].A,
                                             (1 - sg) * node[j].Q + sg * node[j + 1].Q,
                                             (1 - sg) * node[j].Y + sg * node[j + 1].Y, Qdot, mult[j], gamma, c.s_q[j],
                                             c.lambda_V);
    EXPECT_LT((SchurOfLmi(DecreaseConditionMatrix(p, sol, t)) - oracle).norm(), 1e-9 * (1 + oracle.norm()));
  }
}

TEST(DecreaseLmiOracle, StartEndAndCrossTermsAreTheSProcedureFormOfThePaperChannel) {
  const VaryingErrorsSmall f;
  ExpectDecreaseLmisMatchTheQuadraticForm(*f.paper, 0.03);
}

TEST(DecreaseLmiOracle, StartEndAndCrossTermsAreTheSProcedureFormOfTheDirectChannel) {
  const VaryingErrorsSmall f;
  ExpectDecreaseLmisMatchTheQuadraticForm(*f.direct, 0.03);
}

TEST(DecreaseLmiOracle, WithoutNonlinearityTheChannelColumnsAreDropped) {
  const VaryingErrorsSmall f;
  ExpectDecreaseLmisMatchTheQuadraticForm(*f.paper, 0.0);
}

// ----- The remainder and γ -----

// A(t) at a node by central differences of f (not RigidBody::StateJacobian).
Mat6 JacobianByDifferences(const FunnelProblem& p, double t) {
  const Vec6 x = p.nominal().State(t);
  const Vec3 u = p.nominal().Torque(t);
  Mat6 A;
  for (int i = 0; i < 6; ++i) {
    const double h = 1e-6 * (i < 3 ? 1.0 : 0.01);
    const Vec6 d = h * Vec6::Unit(i);
    A.col(i) = (p.body().AttitudeRhs(x + d, u) - p.body().AttitudeRhs(x - d, u)) / (2 * h);
  }
  return A;
}

// g̃(η̃, t) = D[f(x̄+η, ū) − f(x̄, ū) − A_FOH(t) η] (docs/theory.md § Dynamics), at times between
// the nodes (the FOH of A, not the node's A, and not the exact Jacobian at t).
TEST(RemainderOracle, IsTheDynamicsMinusTheirFohLinearisation) {
  const VaryingErrorsSmall f;
  const FunnelProblem& p = *f.paper;
  const double sigma_s = f.s.scaling.sigma_scale, omega_s = f.s.scaling.omega_scale_rad_s;
  std::mt19937_64 rng(31);
  std::uniform_real_distribution<double> u01(0, 1);
  std::normal_distribution<double> n01(0, 1);
  double worst = 0.0;
  for (int i = 0; i < 200; ++i) {
    const int j = i % 5;
    const double sg = u01(rng), t = p.nodes()[j].t + sg * (p.nodes()[j + 1].t - p.nodes()[j].t);
    const Mat6 A = (1 - sg) * JacobianByDifferences(p, p.nodes()[j].t) + sg * JacobianByDifferences(p, p.nodes()[j + 1].t);
    Vec6 eta_s;
    for (int k = 0; k < 6; ++k) eta_s[k] = 0.5 * n01(rng);
    Vec6 eta;
    eta << sigma_s * eta_s.head<3>(), omega_s * eta_s.tail<3>();
    const Vec6 xbar = p.nominal().State(t);
    const Vec3 ubar = p.nominal().Torque(t);
    const Vec6 g = p.body().AttitudeRhs(xbar + eta, ubar) - p.body().AttitudeRhs(xbar, ubar) - A * eta;
    Vec6 g_s;
    g_s << g.head<3>() / sigma_s, g.tail<3>() / omega_s;
    const Vec6 got = p.Remainder(eta_s, t);
    worst = std::max(worst, (got - g_s).norm() / (1e-9 + g_s.norm()));
    // The remainder is second order: it is not the whole increment.
    EXPECT_LT(g_s.norm(), 0.5 * (p.body().AttitudeRhs(xbar + eta, ubar) - p.body().AttitudeRhs(xbar, ubar)).cwiseQuotient(
                                  (Vec6() << Vec3::Constant(sigma_s), Vec3::Constant(omega_s)).finished()).norm());
  }
  EXPECT_LT(worst, 1e-4);  // central differences at h = 1e-6
}

// The paper channel (docs/theory.md § Dynamics): E = [I 0 0 0; 0 I I I], F = [I 0; I I; I I; I I],
// written here; γ_j = max over the interval's samples of ‖E⁺g̃‖/‖Fη̃‖ with E⁺ = Eᵀ(EEᵀ)⁻¹ =
// Eᵀ diag(I, I/3).  The worst sample reproduces γ_j, and no sample exceeds it.
TEST(PaperChannelGammaOracle, IsTheLargestLeastNormRatioOverTheSamples) {
  const VaryingErrorsSmall f;
  const FunnelProblem& p = *f.paper;
  const Mat3 I = Mat3::Identity();
  MatX E = MatX::Zero(6, 12), F = MatX::Zero(12, 6);
  E.block<3, 3>(0, 0) = I;
  E.block<3, 3>(3, 3) = E.block<3, 3>(3, 6) = E.block<3, 3>(3, 9) = I;
  F.block<3, 3>(0, 0) = I;
  for (int c = 1; c < 4; ++c) F.block<3, 3>(3 * c, 0) = F.block<3, 3>(3 * c, 3) = I;
  EXPECT_EQ(p.E(), E);
  EXPECT_EQ(p.F(), F);
  MatX W = MatX::Identity(6, 6);
  W.bottomRightCorner(3, 3) /= 3.0;
  const MatX E_pinv = E.transpose() * W;
  auto ratio = [&](const Vec6& eta_s, double t) { return (E_pinv * p.Remainder(eta_s, t)).norm() / (F * eta_s).norm(); };
  std::vector<Mat6> bound(p.num_nodes(), 0.3 * Mat6::Identity());
  MProblemOptions mo;
  mo.samples_per_interval = 400;
  const MProblemResult mp = SolveMProblem(p, bound, mo);
  std::mt19937_64 rng(41);
  std::uniform_real_distribution<double> u01(0, 1);
  for (int j = 0; j + 1 < p.num_nodes(); ++j) {
    ASSERT_GT(mp.gamma[j], 0.0);
    EXPECT_NEAR(mp.gamma[j], ratio(mp.worst_eta[j], mp.worst_t[j]), 1e-12 * mp.gamma[j]) << "interval " << j;
    for (int i = 0; i < 100; ++i) {
      const double t = p.nodes()[j].t + u01(rng) * (p.nodes()[j + 1].t - p.nodes()[j].t);
      const Vec6 eta_s = std::sqrt(0.3) * SampleUnitBall6(rng, false);
      EXPECT_LE(ratio(eta_s, t), 1.5 * mp.gamma[j]) << "interval " << j;  // a sample maximum, not far below
    }
  }
}

// κ = min_i √(Q_ii(t0)/bound_ii(t0)) (docs/theory.md § γ-iteration), evaluated here on the
// returned certificate and its bound, must be the recorded κ and reach κ_tol.
TEST(FillRatioOracle, TheRecordedKappaIsTheDiagonalFillOfTheCertificate) {
  Mat6 Q = Mat6::Identity(), bound = Mat6::Identity();
  Q.diagonal() << 0.25, 0.5, 0.36, 1.0, 0.81, 0.64;
  bound.diagonal() << 1.0, 1.0, 0.9, 1.0, 1.0, 0.8;
  EXPECT_NEAR(FillRatio(Q, bound), 0.5, 1e-15);
  Scenario s = DefaultScenario();
  s.uncertainty = UncertaintyConfig::None();
  s.horizon.nodes = 6;
  s.synthesis.samples_per_interval = 300;
  s.synthesis.mu_search = false;
  s.synthesis.offset_budget_search = false;
  s.synthesis.entry_fraction = 1.0;  // κ is the γ-iteration's, of its own (largest-entry) funnel
  const guidance::NominalTrajectory nom = guidance::SimulateNominal(s);
  const FunnelProblem p(s, nom, errormodel::SyntheticErrorProfile(s, nom), NonlinearityChannel::kDirect);
  const FunnelSynthesis syn = RunGammaIteration(p, *sdp::MakeSdpaBackend(), {});
  ASSERT_TRUE(syn.converged) << syn.message;
  double kappa = INFINITY;
  for (int i = 0; i < 6; ++i) kappa = std::min(kappa, std::sqrt(syn.solution.Q[0](i, i) / syn.bound[0](i, i)));
  EXPECT_NEAR(syn.history.back().kappa, kappa, 1e-12);
  EXPECT_GE(kappa, s.synthesis.kappa_tol);
  EXPECT_LT(kappa, 1.0 + 1e-9);  // Q ⪯ bound
}

}  // namespace
}  // namespace rcvs::funnel
