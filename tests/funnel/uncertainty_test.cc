// The real world's difference from the model (docs/theory.md § The real world in the proof): the
// bound of BoundedDisturbance and InputGainFraction written out again from public values, and
// sampled worlds of the [uncertainty] set (inertias, wheels, environmental torques, rates and
// torques up to their bounds) whose exact difference Δ = E_ω J̄⁻¹ξ + Δ₀ never exceeds it.
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "core/scenario.h"
#include "errormodel/error_profile.h"
#include "funnel/certificate.h"
#include "funnel/channel_errors.h"
#include "funnel/funnel_like_bound.h"
#include "funnel/gamma_iteration.h"
#include "funnel/qproblem.h"
#include "funnel/remainder_bound.h"
#include "guidance/nominal.h"
#include "sdp/solver.h"
#include "verify/robustness_margin.h"

namespace rcvs::funnel {
namespace {

Scenario WorldScenario() {
  Scenario s = DefaultScenario();
  s.ego.inertia_kg_m2 = Vec3(700.0, 900.0, 1100.0).asDiagonal();
  s.uncertainty.inertia_fraction = 0.05;
  s.uncertainty.actuator_scale = 0.02;
  s.uncertainty.actuator_bias_Nm = 3e-3;
  s.uncertainty.torque_residual_Nm = 2e-3;
  s.uncertainty.gravity_gradient = true;
  return s;
}

TEST(Uncertainty, TheBoundIsTheLemmaWrittenOutAgain) {
  const Scenario s = WorldScenario();
  const double w_b = 0.03, u_nom = 1.2, range = 40.0;
  const DisturbanceBound d = BoundedDisturbance(s, w_b, u_nom, range);
  // λmin 700, λmax 1100, f = 0.05: ‖ΔJ‖ ≤ δ = 55, ℓ = 0.95·700 = 665, ‖J⁻¹ − J̄⁻¹‖ ≤ 0.05/665.
  const double f = 0.05, delta = 55.0, ell = 665.0, lmin = 700.0, lmax = 1100.0;
  const double inv_diff = f / ell;
  const double R = s.orbit.earth_radius_m + s.orbit.altitude_m - range;
  auto near = [](double a, double b) { EXPECT_NEAR(a, b, 1e-14 * std::abs(b)) << a << " vs " << b; };
  near(d.inertia_torque, inv_diff * u_nom);
  near(d.inertia_gyro, w_b * w_b * (delta / ell + inv_diff * 0.5 * (lmax - lmin)));
  near(d.actuator, (0.02 * u_nom + std::sqrt(3.0) * 3e-3) / ell);
  near(d.gravity_gradient, 3.0 * s.orbit.mu_m3_s2 / (R * R * R) * (0.5 * (lmax - lmin) + 0.5 * f * (lmax + lmin)) / ell);
  near(d.residual, 2e-3 / ell);
  near(d.total(), d.inertia_torque + d.inertia_gyro + d.actuator + d.gravity_gradient + d.residual);
  near(InputGainFraction(s), std::sqrt(lmax / lmin) * f / (1 - f) + 0.02 * lmax / ell);
  // Without a set every term is 0.
  Scenario none = s;
  none.uncertainty = UncertaintyConfig::None();
  EXPECT_EQ(BoundedDisturbance(none, w_b, u_nom, range).total(), 0.0);
  EXPECT_EQ(InputGainFraction(none), 0.0);
}

// Random worlds of the set, with corners: Δ computed from Euler's equation for the true and the
// model spacecraft.  ‖E_ω‖ ≤ ε and ‖Δ − E_ω J̄⁻¹ξ‖ ≤ total() for every sample, and the corners come
// close (the bound is not loose by a large factor).
TEST(Uncertainty, SampledWorldsStayWithinTheBound) {
  const Scenario s = WorldScenario();
  const UncertaintyConfig& u = s.uncertainty;
  const Mat3 J0 = s.ego.inertia_kg_m2, J0inv = J0.inverse();
  const Mat3 S = Eigen::SelfAdjointEigenSolver<Mat3>(J0).operatorSqrt();  // J = S(I + Δ̂)S
  const double f = u.inertia_fraction;
  const double w_b = 0.03, u_nom = 1.2, range = 40.0, a = s.orbit.earth_radius_m + s.orbit.altitude_m;
  const DisturbanceBound db = BoundedDisturbance(s, w_b, u_nom, range);
  const double eps = InputGainFraction(s);
  std::mt19937_64 rng(5);
  std::normal_distribution<double> g;
  std::uniform_real_distribution<double> U(0.0, 1.0);
  auto unit = [&]() {
    Vec3 v(g(rng), g(rng), g(rng));
    return Vec3(v.normalized());
  };
  double worst = 0.0, worst_gain = 0.0;
  for (int trial = 0; trial < 20000; ++trial) {
    const bool corner = trial % 2 == 0;
    Mat3 G3;
    for (int i = 0; i < 9; ++i) G3(i % 3, i / 3) = g(rng);
    const Mat3 Rot = Eigen::HouseholderQR<Mat3>(G3).householderQ();
    Vec3 lam;
    for (int i = 0; i < 3; ++i) lam[i] = corner ? (U(rng) < 0.5 ? -f : f) : f * (2 * U(rng) - 1);
    // The worst inertia error of the torque term: Δ̂ = −fI (J = (1 − f)J̄), ū on the smallest axis.
    if (trial % 10 == 0) {
      lam = Vec3::Constant(-f);
    }
    const Mat3 dJ = S * Rot * lam.asDiagonal() * Rot.transpose() * S;
    const Mat3 J = J0 + dJ, Jinv = J.inverse();
    Vec3 S_diag, b;
    for (int i = 0; i < 3; ++i) {
      S_diag[i] = u.actuator_scale * (corner ? (U(rng) < 0.5 ? -1 : 1) : 2 * U(rng) - 1);
      b[i] = u.actuator_bias_Nm * (corner ? (U(rng) < 0.5 ? -1 : 1) : 2 * U(rng) - 1);
    }
    const Vec3 ubar = (trial % 10 == 0 ? Vec3::UnitX() : unit()) * u_nom * (corner ? 1.0 : U(rng));
    const Vec3 xi = unit() * 3.0 * U(rng);
    const Vec3 u_cmd = ubar + xi;
    const Vec3 w = (trial % 10 == 0 ? Vec3::Zero() : Vec3(unit() * w_b * (corner ? 1.0 : U(rng))));
    const Vec3 tau_res = unit() * u.torque_residual_Nm * (corner ? 1.0 : U(rng));
    const double R = a - range * U(rng);
    const Vec3 r = unit();
    const Vec3 tau_gg = 3.0 * s.orbit.mu_m3_s2 / (R * R * R) * r.cross(J * r);
    const Vec3 applied = u_cmd + S_diag.cwiseProduct(u_cmd) + b + tau_gg + tau_res;
    const Vec3 true_rate = Jinv * ((J * w).cross(w) + applied);
    const Vec3 model_rate = J0inv * ((J0 * w).cross(w) + u_cmd);
    const Mat3 E = Jinv * (S_diag.asDiagonal() * J0 - dJ);
    const Vec3 delta0 = true_rate - model_rate - E * (J0inv * xi);
    const double en = Eigen::JacobiSVD<Mat3>(E).singularValues()(0);
    worst_gain = std::max(worst_gain, en / eps);
    worst = std::max(worst, delta0.norm() / db.total());
  }
  std::printf("sampled worlds: |Delta0| / bound %.3f, |E_omega| / eps %.3f\n", worst, worst_gain);
  EXPECT_LE(worst, 1.0 + 1e-12);
  EXPECT_LE(worst_gain, 1.0 + 1e-12);
  EXPECT_GT(worst, 0.6);
  EXPECT_GT(worst_gain, 0.6);
}

// The input channel's columns of the LMI gain's decrease matrix (docs/theory.md § The real world
// in the proof): with Q-congruence the S-procedure terms τ_u(ε²‖B̃_ωK̃η̃‖² − ‖w₁‖²) and
// τ_w(slope²‖η̃‖² − ‖w₂‖²), w₁, w₂ entering the rate rows G = [0; I₃], add exactly
// (τ̃_u + τ̃_w)GGᵀ + ε²YᵀB̃_ωᵀB̃_ωY/τ̃_u + slope²Q²/τ̃_w to the Schur complement (K̃Q = Y,
// τ̃_u = 1/τ_u, τ̃_w = 1/τ_w; each its own, not the remainder's τ̃).
TEST(Uncertainty, TheLmiGainsInputChannelAddsItsSProcedureTerms) {
  Scenario s = DefaultScenario();
  s.horizon.nodes = 6;
  s.synthesis.formulation = Formulation::kIss;
  s.uncertainty.inertia_fraction = 0.02;
  s.uncertainty.actuator_scale = 0.005;
  const guidance::NominalTrajectory nominal = guidance::SimulateNominal(s);
  const errormodel::ErrorProfile errors = errormodel::SyntheticErrorProfile(s, nominal);
  const FunnelProblem p(s, nominal, errors, NonlinearityChannel::kDirect, GainSource::kLmi);
  QProblemInput in;
  in.bound = testing::FunnelLikeBound(p.num_nodes(), 0.5);
  in.R_max.assign(p.num_nodes(), Mat3::Identity());
  in.gamma.assign(p.num_nodes() - 1, 0.01);
  in.defect.assign(p.num_nodes() - 1, 1e-3);
  const QProblemConstants c = ComputeQProblemConstants(p, in);
  const int j = 2;
  ASSERT_GT(c.input_gain, 0.0);
  ASSERT_GT(c.input_error_slope[j], 0.0);
  // The error's share: slope = ε ‖B̃‖ k̄ s', its offset ε ‖B̃‖ k̄ l' in d̄.
  const double kb = Eigen::JacobiSVD<MatX>(MatX(p.B())).singularValues()(0) * c.k_bar;
  EXPECT_NEAR(c.input_error_slope[j], c.input_gain * kb * c.held[j].s, 1e-15);
  EXPECT_NEAR(c.defect[j], 1e-3 + c.input_gain * kb * c.held[j].l, 1e-15);
  QProblemConstants c0 = c;
  c0.input_gain = 0.0;
  std::mt19937_64 rng(3);
  std::normal_distribution<double> g;
  MatX X(6, 6), Y(3, 6);
  for (int i = 0; i < 36; ++i) X(i) = g(rng);
  for (int i = 0; i < 18; ++i) Y(i) = g(rng);
  const Mat6 Q = X * X.transpose() + Mat6::Identity(), Qdot = 0.01 * Mat6::Identity();
  IntervalMultipliers m{1.7, 0.6, 0.0, 0.9};
  m.offset = 2e-3;
  m.defect = 1e-3;
  m.tau_input = 0.8;
  m.tau_input_error = 2.3;
  const Mat6& A = p.nodes()[j].A;
  auto schur = [](const MatX& M) {
    const int k = static_cast<int>(M.rows()) - 6;
    return MatX(M.topLeftCorner(6, 6) - M.topRightCorner(6, k) * M.bottomRightCorner(k, k).inverse() * M.bottomLeftCorner(k, 6));
  };
  const MatX with = schur(DmiMatrixNumeric(p, A, Q, Y, Qdot, m, in.gamma[j], c, j));
  const MatX without = schur(DmiMatrixNumeric(p, A, Q, Y, Qdot, m, in.gamma[j], c0, j));
  MatX G = MatX::Zero(6, 3);
  G.bottomRows(3).setIdentity();
  const MatX BwY = p.B().bottomRows<3>() * Y;
  const double eps = c.input_gain, sl = c.input_error_slope[j];
  const MatX oracle = (m.tau_input + m.tau_input_error) * G * G.transpose() + eps * eps * BwY.transpose() * BwY / m.tau_input +
                      sl * sl * Q * Q / m.tau_input_error;
  EXPECT_LT((with - without - oracle).norm(), 1e-10 * (1.0 + oracle.norm()));
}

// A synthesis with the input channel (2 % inertia, 0.5 % wheel scale; 6 nodes, the fixed gain,
// the exit tightened without refinements): the solver gives the input channel's parts
// multipliers of their own (τ̃_u, τ̃_w unequal to the remainder's τ̃ on some interval), the vertex
// proof holds with them, and funnel.json carries them through a round trip; a file without them
// (written before they existed) reads them as the remainder's τ̃, the shared multiplier it was
// proved with. The tightened funnel's d̄ is the remainder's offsets plus the input channel's share
// once (as provenance recomputes it), and the robustness margin's proof at ×1 holds.
TEST(Uncertainty, TheInputChannelsOwnMultipliersAreSolvedProvedAndRecorded) {
  Scenario s = DefaultScenario();
  s.horizon.nodes = 6;
  s.uncertainty.inertia_fraction = 0.02;
  s.uncertainty.actuator_scale = 0.005;
  s.synthesis.samples_per_interval = 300;
  s.synthesis.offset_budget_search = false;
  s.synthesis.entry_fraction = 0.9;
  s.synthesis.exit_refinements = 0;
  s.synthetic_error.range_exponent = 0.0;
  const guidance::NominalTrajectory nominal = guidance::SimulateNominal(s);
  const errormodel::ErrorProfile errors = testing::ChannelErrors(s, nominal);
  const FunnelProblem p(s, nominal, errors, NonlinearityChannel::kDirect, GainSource::kTracking);
  GammaIterationOptions o;
  o.threads = 1;
  const FunnelSynthesis syn = RunGammaIteration(p, *sdp::MakeSdpaBackend(), o);
  ASSERT_TRUE(syn.converged) << syn.message;
  const QProblemSolution& sol = syn.solution;
  ASSERT_GT(sol.constants.input_gain, 0.0);
  EXPECT_TRUE(ProveDecreaseVertices(p, sol).proved);
  double apart = 0.0;
  for (const IntervalMultipliers& m : sol.multipliers) {
    EXPECT_GT(m.tau_input, 0.0);
    EXPECT_GT(m.tau_input_error, 0.0);
    apart = std::max({apart, std::abs(std::log(m.tau_input / m.tau)), std::abs(std::log(m.tau_input_error / m.tau))});
  }
  EXPECT_GT(apart, 0.1) << "the input channel's multipliers equal the remainder's everywhere";
  QProblemInput in;
  in.bound = syn.bound;
  for (const auto& b : syn.original) in.R_max.push_back(b.R_max);
  in.gamma = sol.gamma;
  in.offset_budget = sol.constants.offset_budget;
  in.error_scale = sol.constants.error_scale;  // synthesis.error_margin
  for (const RemainderBound& rb : RigorousRemainderBound(p, syn.bound, 0.0)) in.defect.push_back(rb.offset());
  const QProblemConstants rc = ComputeQProblemConstants(p, in);
  for (size_t j = 0; j < sol.gamma.size(); ++j) {
    EXPECT_GT(rc.defect[j], in.defect[j]);  // the input channel's share
    EXPECT_EQ(sol.constants.defect[j], rc.defect[j]) << "interval " << j;
  }
  std::string why;
  EXPECT_TRUE(verify::HoldsWithErrorScale(p, syn.bound, in.R_max, sol, 1.0, *sdp::MakeSdpaBackend(), {}, &why)) << why;
  nlohmann::json j = FunnelToJson(p, syn, nominal);
  const QProblemSolution back = FunnelSolutionFromJson(p, j, "f.json");
  for (size_t k = 0; k < back.multipliers.size(); ++k) {
    EXPECT_EQ(back.multipliers[k].tau_input, sol.multipliers[k].tau_input);
    EXPECT_EQ(back.multipliers[k].tau_input_error, sol.multipliers[k].tau_input_error);
  }
  EXPECT_TRUE(ProveDecreaseVertices(p, back).proved);
  for (auto& node : j.at("nodes")) {
    node.erase("tau_input");
    node.erase("tau_input_error");
  }
  const QProblemSolution older = FunnelSolutionFromJson(p, j, "f.json");
  for (const IntervalMultipliers& m : older.multipliers) {
    EXPECT_EQ(m.tau_input, m.tau);
    EXPECT_EQ(m.tau_input_error, m.tau);
  }
}

}  // namespace
}  // namespace rcvs::funnel
