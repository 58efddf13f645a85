// The funnel synthesis end to end on the default scenario with the synthetic error model, and
// its pieces against independent computations.
#include <algorithm>
#include <random>

#include <gtest/gtest.h>

#include "funnel/certificate.h"

#include <filesystem>
#include <fstream>
#include <unistd.h>

#include "core/error.h"
#include "core/io.h"
#include "rcvs/gain_schedule.h"
#include "funnel/gamma_iteration.h"
#include "verify/verify.h"

namespace rcvs::funnel {
namespace {

MatX ReadJsonMatrixForTest(const nlohmann::json& j) {
  MatX m(j.size(), j[0].size());
  for (int i = 0; i < m.rows(); ++i)
    for (int c = 0; c < m.cols(); ++c) m(i, c) = j[i][c].get<double>();
  return m;
}

struct Fixture {
  Scenario s = DefaultScenario();
  guidance::NominalTrajectory nom = guidance::SimulateNominal(s);
  FunnelProblem p{s, nom, errormodel::SyntheticErrorProfile(s, nom)};
  std::unique_ptr<sdp::SolverBackend> sdpa = sdp::MakeSdpaBackend();
};

const FunnelSynthesis& DefaultSynthesis(const Fixture& f) {
  static const FunnelSynthesis syn = [&] {
    GammaIterationOptions o;
    o.threads = 2;
    return RunGammaIteration(f.p, *f.sdpa, o);
  }();
  return syn;
}

Fixture& F() {
  static Fixture f;
  return f;
}

TEST(GammaIteration, DefaultScenarioConvergesAndTheCertificateVerifies) {
  const auto& syn = DefaultSynthesis(F());
  ASSERT_TRUE(syn.converged) << syn.message;
  EXPECT_GE(syn.history.back().kappa, F().s.synthesis.kappa_tol);
  std::vector<Mat3> R;
  for (const auto& b : syn.original) R.push_back(b.R_max);
  const verify::DenseCheckResult dense = verify::DenseCertificateCheck(F().p, syn.solution, syn.bound, R, 20);
  for (const auto& c : dense.conditions) EXPECT_TRUE(c.holds) << c.name << " worst " << c.worst << " at " << c.t_worst;
  const verify::GammaCheckResult g = verify::RecheckGamma(F().p, syn.solution, 10 * F().s.synthesis.samples_per_interval, 2, 5, 20);
  EXPECT_TRUE(g.holds) << "margin " << g.min_margin << " gain " << g.max_gain_scaled;
  verify::MonteCarloOptions mo;
  mo.runs = 200;
  mo.control_rate_hz = 50.0;
  mo.threads = 2;
  const verify::MonteCarloResult mc = verify::RunModelMonteCarlo(F().p, syn.solution, R, mo);
  EXPECT_EQ(mc.fraction_in_funnel, 1.0);
  EXPECT_EQ(mc.fraction_control_in_Rmax, 1.0);
  EXPECT_LE(mc.max_torque_Nm, F().s.constraints.u_max_Nm);
}

TEST(GammaIteration, CertificateRoundTripsThroughFunnelJson) {
  const auto& syn = DefaultSynthesis(F());
  ASSERT_TRUE(syn.converged);
  const auto j = nlohmann::json::parse(FunnelToJson(F().p, syn, F().nom).dump());
  EXPECT_EQ(j["format"], "rcvs.funnel/3");
  EXPECT_EQ(j["nodes"].size(), 26u);
  const QProblemSolution back = FunnelSolutionFromJson(F().p, j, "test");
  for (size_t k = 0; k < back.Q.size(); ++k) {
    EXPECT_LT((back.Q[k] - syn.solution.Q[k]).norm(), 1e-12 * syn.solution.Q[k].norm());
    EXPECT_LT((back.Y[k] - syn.solution.Y[k]).norm(), 1e-12 * (1 + syn.solution.Y[k].norm()));
  }
  // Physical K = Y Q⁻¹ in the file equals D_u⁻¹ K̃ D.
  const MatX K0 = ReadJsonMatrixForTest(j["nodes"][0]["K"]);
  EXPECT_LT((K0 - F().p.Du().inverse() * syn.solution.K[0] * F().p.D()).norm(), 1e-9 * K0.norm());
  // Every field the writer writes passes the reader's type check, and the record the report
  // reads holds the same physical nodes.
  EXPECT_NO_THROW(CheckFunnelJson(j, "test"));
  const FunnelRecord rec = FunnelRecordFromJson(j, "test");
  ASSERT_EQ(rec.t.size(), 26u);
  EXPECT_EQ(rec.converged, syn.converged);
  EXPECT_EQ(rec.message, syn.message);
  for (size_t k = 0; k < rec.t.size(); ++k) {
    EXPECT_EQ(rec.t[k], F().p.nodes()[k].t);
    EXPECT_EQ(rec.Q[k], QToPhysical(F().p, syn.solution.Q[k]));
  }
}

TEST(GammaIteration, GainsJsonRoundTripsThroughTheReader) {
  const auto& syn = DefaultSynthesis(F());
  ASSERT_TRUE(syn.converged);
  const auto path = std::filesystem::temp_directory_path() / ("rcvs_gains_json_" + std::to_string(::getpid()) + ".json");
  const nlohmann::json written = GainsToJson(F().p, syn.solution);
  WriteFileAtomic(path, written.dump(1) + "\n");
  const GainsRecord g = ReadGainsRecord(path);
  EXPECT_EQ(g.format, "rcvs.gains/1");
  EXPECT_EQ(g.num_nodes, F().p.num_nodes());
  nlohmann::json bad = written;
  bad["nodes"][3]["K"][1] = {0.0};
  WriteFileAtomic(path, bad.dump(1) + "\n");
  try {
    ReadGainsRecord(path);
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()), path.string() + ": nodes[3].K: row 1 must have 6 numbers");
  }
  std::filesystem::remove(path);
}

TEST(QProblem, DecreaseLmiOfTheBuilderEqualsTheNumericMatrix) {
  // Pins the affine builder (signs, blocks, Schur layout) against the independent numeric form.
  const auto& f = F();
  QProblemInput in;
  for (int k = 0; k < f.p.num_nodes(); ++k) {
    in.bound.push_back(Mat6::Identity());
    in.R_max.push_back(Mat3::Identity() * 0.5);
  }
  in.gamma.assign(f.p.num_nodes() - 1, 0.01);
  const QProblemConstants c = ComputeQProblemConstants(f.p, in);
  sdp::Program prog;
  std::vector<sdp::SymmetricVariable> Q;
  std::vector<sdp::MatrixVariable> Y;
  std::vector<LmiGainMultiplierVariables> m;
  BuildQProblem(f.p, in, c, &prog, &Q, &Y, &m);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  VecX x(prog.num_variables());
  for (int i = 0; i < x.size(); ++i) x[i] = u(rng);
  sdp::SolveResult fake;
  fake.status = sdp::SolveStatus::kSolved;
  fake.x = x;
  const Mat6 Q0 = fake.GetSolution(Q[0]), Q1 = fake.GetSolution(Q[1]);
  const MatX Y0 = fake.GetSolution(Y[0]);
  IntervalMultipliers mult{fake.GetSolution(m[0][0]), fake.GetSolution(m[0][1]), fake.GetSolution(m[0][2]),
                           fake.GetSolution(m[0][3])};
  if (c.iss()) {  // m = [τ̃, τ̃_e, β, λ̃, β_d] (docs/theory.md § Bounded-disturbance form)
    mult.offset = mult.alpha;
    mult.alpha = 0.0;
    mult.defect = fake.GetSolution(m[0][4]);
  }
  const double dt = f.p.nodes()[1].t - f.p.nodes()[0].t;
  const MatX expected = -DmiMatrixNumeric(f.p, f.p.nodes()[0].A, Q0, Y0, (Q1 - Q0) / dt, mult, 0.01, c, 0);
  bool found = false;
  for (int i = 0; i < static_cast<int>(prog.lmis().size()); ++i) {
    if (prog.lmis()[i].description != "decrease condition at the start (interval 0)") continue;
    found = true;
    EXPECT_LT((prog.EvaluateLmi(sdp::LmiId{i}, x) - expected).norm(), 1e-12 * expected.norm());
  }
  EXPECT_TRUE(found);
}

TEST(QProblem, SdpaAndDsdpAgreeOnTheFunnelProblem) {
  const auto& f = F();
  const auto bounds = ComputeNodeBounds(f.p, *f.sdpa, {});
  QProblemInput in;
  for (const auto& b : bounds) {
    in.bound.push_back(b.Q_max);
    in.R_max.push_back(b.R_max);
  }
  in.gamma.assign(f.p.num_nodes() - 1, 0.0);
  sdp::SolverOptions o;
  o.max_iterations = 200;
  const QProblemSolution a = SolveQProblem(f.p, in, *f.sdpa, o);
  const QProblemSolution b = SolveQProblem(f.p, in, *sdp::MakeDsdpBackend(), o);
  ASSERT_TRUE(a.ok()) << a.message;
  ASSERT_TRUE(b.ok()) << b.message;
  // The objective (det Q0)^(1/6) agrees to 1e-6 relative.
  const double ga = std::exp(a.log_det_Q0 / 6), gb = std::exp(b.log_det_Q0 / 6);
  EXPECT_NEAR(ga, gb, 1e-6 * ga);
}

TEST(QMax, EllipsoidSatisfiesTheLinearisedAndTheTrueConstraints) {
  const auto& f = F();
  const auto bounds = ComputeNodeBounds(f.p, *f.sdpa, {});
  std::mt19937_64 rng(9);
  for (int k : {0, 5, 12, 25}) {
    const auto& nb = bounds[k];
    // The extreme point of E_Qmax along every half-space normal satisfies every half-space.
    for (const auto& h : nb.halfspaces) {
      const Vec6 v = nb.Q_max * h.a / std::sqrt(h.a.dot(nb.Q_max * h.a));
      for (const auto& h2 : nb.halfspaces) EXPECT_LE(h2.a.dot(v), h2.b * (1 + 1e-6)) << h.name << " / " << h2.name;
    }
    // The true (nonlinear) field-of-view constraint on sampled points of E_Qmax.
    const Mat6 L = Eigen::LLT<Mat6>(nb.Q_max).matrixL();
    for (int i = 0; i < 300; ++i) {
      const Vec6 eta = L * SampleUnitBall6(rng, i % 2 == 0);
      const Vec3 sigma = f.p.nodes()[k].sigma_nom + f.s.scaling.sigma_scale * eta.head<3>();
      EXPECT_LE(FovConstraint(f.s, sigma, f.p.nodes()[k].t), 0.0);
      const Vec3 w = f.p.nodes()[k].omega_nom + f.s.scaling.omega_scale_rad_s * eta.tail<3>();
      EXPECT_LE(w.cwiseAbs().maxCoeff(), f.s.constraints.omega_max_rad_s * (1 + 1e-9));
    }
    EXPECT_LE(Eigen::SelfAdjointEigenSolver<Mat6>(nb.Q_max).eigenvalues().maxCoeff(),
              f.s.scaling.safe_set_radius * f.s.scaling.safe_set_radius * (1 + 1e-6));
    // R_max: the box |ū_i(t) + ξ_i| ≤ u_max in scaled units, diagonal closed form, with the
    // largest |ū_i| over the node's two adjacent intervals: ū is linear between the nominal rows,
    // so the rows inside them and the intervals' ends (here the nodes, which are rows) give it.
    const double ta = f.p.nodes()[std::max(k - 1, 0)].t, tb = f.p.nodes()[std::min(k + 1, f.p.num_nodes() - 1)].t;
    Vec3 u_peak = Vec3::Zero();
    for (const auto& row : f.nom.samples)
      if (row.t >= ta - 1e-9 && row.t <= tb + 1e-9) u_peak = u_peak.cwiseMax(row.u_B.cwiseAbs());
    for (int i = 0; i < 3; ++i) {
      EXPECT_NEAR(std::sqrt(nb.R_max(i, i)), 1.0 - u_peak[i] / f.s.constraints.u_max_Nm, 1e-12);
    }
  }
}

TEST(QMax, TightFieldOfViewBindsAndStillHoldsOnTheTrueGeometry) {
  Scenario s = DefaultScenario();
  s.scaling.safe_set_radius = 5.0;  // let the FOV and rate limits bind (FOV room ~4.3 scaled at t0)
  const guidance::NominalTrajectory nom = guidance::SimulateNominal(s);
  const FunnelProblem p(s, nom, errormodel::SyntheticErrorProfile(s, nom));
  const auto bounds = ComputeNodeBounds(p, *F().sdpa, {});
  std::mt19937_64 rng(11);
  const Mat6 L = Eigen::LLT<Mat6>(bounds[0].Q_max).matrixL();
  double worst = -1e9;
  for (int i = 0; i < 2000; ++i) {
    const Vec6 eta = L * SampleUnitBall6(rng, true);
    worst = std::max(worst, FovConstraint(s, p.nodes()[0].sigma_nom + s.scaling.sigma_scale * eta.head<3>(), 0.0));
  }
  EXPECT_LE(worst, 0.0);
  EXPECT_GT(worst, -0.05);  // the constraint is active: the ellipsoid reaches the FOV edge
}

TEST(MProblem, InnerClosedFormMatchesABruteForceSdp) {
  // min t s.t. [tI Δ; Δᵀ tI] ⪰ 0, E Δ a = g (the unreduced problem), by SDPA.
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int trial = 0; trial < 4; ++trial) {
    const int nw = 4, nh = 3, nx = 2;
    MatX E(nx, nw);
    VecX g(nx), a(nh);
    for (int i = 0; i < E.size(); ++i) E.data()[i] = u(rng);
    for (int i = 0; i < nx; ++i) g[i] = u(rng);
    for (int i = 0; i < nh; ++i) a[i] = u(rng);
    const MatX Ep = E.transpose() * (E * E.transpose()).inverse();
    sdp::Program prog;
    const auto D = prog.NewMatrixVariable(nw, nh, "Delta");
    const auto t = prog.NewScalarVariable("t");
    sdp::AffineMatrix M(nw + nh, nw + nh);
    M.SetBlock(0, 0, sdp::AffineMatrix::Identity(nw, t));
    M.SetBlock(nw, nw, sdp::AffineMatrix::Identity(nh, t));
    M.SetBlock(0, nw, sdp::AffineMatrix(D));
    M.SetBlock(nw, 0, sdp::AffineMatrix(D).transpose());
    prog.AddLmi(M, "spectral norm");
    const sdp::AffineMatrix EDa = E * (sdp::AffineMatrix(D) * MatX(a));
    for (int i = 0; i < nx; ++i) prog.AddLinearEquality(EDa(i, 0), g[i], "E Delta a = g");
    prog.AddLinearCost(t);
    sdp::SolverOptions o;
    o.gap_tolerance = 1e-12;
    o.feasibility_tolerance = 1e-12;
    const auto r = F().sdpa->Solve(prog, o);
    ASSERT_TRUE(r.HasSolution()) << r.message;
    const double closed = InnerGamma(Ep, g, a);
    // SDPA's interior point stops ~5e-7 relative above the optimum; the closed form is exact
    // (Lemma.InnerProblemClosedFormIsFeasibleAndMinimal checks minimality to 1e-12).
    EXPECT_NEAR(r.GetSolution(t), closed, 2e-6 * closed) << "trial " << trial;
    EXPECT_GE(r.GetSolution(t), closed * (1 - 1e-9));
  }
}

TEST(MProblem, SamplingIsDeterministicAndIndependentOfThreads) {
  const auto& f = F();
  std::vector<Mat6> bound(f.p.num_nodes(), Mat6::Identity());
  MProblemOptions o;
  o.samples_per_interval = 200;
  o.threads = 1;
  const auto a = SolveMProblem(f.p, bound, o);
  o.threads = 2;
  const auto b = SolveMProblem(f.p, bound, o);
  EXPECT_EQ(a.gamma, b.gamma);
  EXPECT_GT(*std::max_element(a.gamma.begin(), a.gamma.end()), 0.0);
}

TEST(GammaIteration, ImpossibleDecayRateIsReportedAsInfeasibleWithAdvice) {
  Scenario s = DefaultScenario();
  s.synthesis.decay_rate_per_s = 1.0;
  s.horizon.nodes = 11;  // the coarse grid of the scenario-file tests: no decay rate of 1/s on any grid
  s.synthesis.samples_per_interval = 300;
  const guidance::NominalTrajectory nom = guidance::SimulateNominal(s);
  const FunnelProblem p(s, nom, errormodel::SyntheticErrorProfile(s, nom));
  const FunnelSynthesis syn = RunGammaIteration(p, *F().sdpa, {});
  EXPECT_FALSE(syn.converged);
  EXPECT_NE(syn.message.find("infeasible"), std::string::npos) << syn.message;
  EXPECT_NE(syn.message.find("binding constraint: decrease condition"), std::string::npos) << syn.message;
  ASSERT_TRUE(syn.diagnosis.has_value());
  EXPECT_EQ(syn.diagnosis->needed.front().setting, "synthesis.decay_rate_per_s");
}

}  // namespace
}  // namespace rcvs::funnel

namespace rcvs::funnel {
namespace {

// The paper's form (Lemma 1); the "iss" form needs no ε (tests/funnel/iss_test.cc).
TEST(QProblem, EpsIsTheMinimiserOfTheQuadraticBoundAtTheFunnelBoundary) {
  const auto& f = F();
  Scenario paper = f.s;
  paper.synthesis.formulation = Formulation::kPaper;
  const FunnelProblem p(paper, f.nom, errormodel::SyntheticErrorProfile(paper, f.nom));
  QProblemInput in;
  for (int k = 0; k < p.num_nodes(); ++k) {
    in.bound.push_back(2.0 * Mat6::Identity());
    in.R_max.push_back(Mat3::Identity());
  }
  in.gamma.assign(p.num_nodes() - 1, 0.0);
  const QProblemConstants c = ComputeQProblemConstants(p, in);
  for (size_t j = 0; j < c.eps.size(); ++j) {
    // The bound after the camera-rate hold (docs/theory.md § Sampled-data feedback).
    const double s = c.held[j].s, l = c.held[j].l, r = std::sqrt(2.0);
    EXPECT_GE(s, p.intervals()[j].s);
    EXPECT_NEAR(c.eps[j], l / (s * r), 1e-12);
    // At ‖η‖ = r the quadratic bound equals (s r + l)²: no slack where the funnel is widest …
    EXPECT_NEAR(c.s_q[j] * r * r + c.R[j], (s * r + l) * (s * r + l), 1e-12);
    // … and every other ε gives a larger bound there.
    for (double e : {0.5 * c.eps[j], 2.0 * c.eps[j]}) EXPECT_GT((1 + e) * s * s * r * r + (1 + 1 / e) * l * l, c.s_q[j] * r * r + c.R[j]);
  }
}

TEST(GammaIteration, MuSearchFindsAWorkingMuWhenTheConfiguredOneFails) {
  Scenario s = DefaultScenario();
  s.synthesis.formulation = Formulation::kPaper;  // the μ-region's form
  s.synthesis.mu = 0.4;  // alone it does not converge on the default scenario; 0.4/4 = 0.1 does
  const guidance::NominalTrajectory nom = guidance::SimulateNominal(s);
  const FunnelProblem p(s, nom, errormodel::SyntheticErrorProfile(s, nom));
  const FunnelSynthesis found = RunGammaIteration(p, *F().sdpa, {});
  EXPECT_TRUE(found.converged) << found.message;
  EXPECT_LT(found.mu, 0.4);
  EXPECT_GE(found.mu_search.size(), 3u);
  s.synthesis.mu_search = false;
  const FunnelProblem q(s, nom, errormodel::SyntheticErrorProfile(s, nom));
  const FunnelSynthesis fixed = RunGammaIteration(q, *F().sdpa, {});
  EXPECT_FALSE(fixed.converged);
  EXPECT_NE(fixed.message.find("not converged"), std::string::npos) << fixed.message;
  EXPECT_NE(fixed.message.find("mu = 0.4"), std::string::npos) << fixed.message;
}

}  // namespace
}  // namespace rcvs::funnel

namespace rcvs::funnel {
namespace {

// The dependency-free evaluator reproduces the control law the verification simulates.
TEST(GainSchedule, HeaderOnlyEvaluatorReproducesTheSimulatorsControl) {
  const auto& syn = DefaultSynthesis(F());
  ASSERT_TRUE(syn.converged);
  const auto dir = std::filesystem::temp_directory_path() / ("rcvs_gains_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  WriteFileAtomic(dir / "gains.csv", [&](std::ostream& os) { WriteGainsCsv(os, F().p, syn.solution); });
  WriteFileAtomic(dir / "nominal.csv", [&](std::ostream& os) { WriteCsv(os, guidance::NominalToCsv(F().nom)); });
  const GainSchedule g = GainSchedule::Load((dir / "gains.csv").string(), (dir / "nominal.csv").string());
  std::mt19937_64 rng(123);
  std::uniform_real_distribution<double> u01(0, 1), u(-1, 1);
  const Mat6 D = F().p.D();
  const Mat3 Dui = F().p.Du().inverse();
  double worst = 0.0;
  for (int i = 0; i < 2000; ++i) {
    const double t = (i == 0) ? 0.0 : (i == 1 ? 50.0 : 50.0 * u01(rng));
    Vec6 y;
    y << 0.002 * u(rng), 0.002 * u(rng), 0.002 * u(rng), 0.001 * u(rng), 0.001 * u(rng), 0.001 * u(rng);
    const Mat6 Q = QAt(F().p, syn.solution.Q, t);
    const MatX Y = YAt(F().p, syn.solution.Y, t);
    const Vec3 u_sim = F().p.nominal().Torque(t) + Dui * (Y * Q.inverse()) * (D * y);
    const auto u_ev = g.Control(t, {y[0], y[1], y[2], y[3], y[4], y[5]});
    for (int k = 0; k < 3; ++k) worst = std::max(worst, std::abs(u_ev[k] - u_sim[k]) / (1.0 + std::abs(u_sim[k])));
  }
  EXPECT_LT(worst, 1e-12);

  // Between frames: Predict against the library's own closed loop in scaled units,
  // dỹ/dt = (Ã(t) + B̃K̃(t)) ỹ (FunnelProblem::A_at, GainAt), integrated with 1 ms RK4 steps;
  // frames 0.2 s long inside an interval and across a node, and one over the whole horizon.
  ASSERT_TRUE(g.can_predict());
  auto reference = [&](double t_k, const Vec6& y_k, double t) {
    Vec6 ys = D * y_k;
    auto f = [&](double a, const Vec6& v) -> Vec6 { return (F().p.A_at(a) + F().p.B() * GainAt(F().p, syn.solution, a)) * v; };
    const int n = std::max(1, static_cast<int>(std::ceil((t - t_k) / 1e-3)));
    const double h = (t - t_k) / n;
    for (int i = 0; i < n; ++i) {
      const double a = t_k + i * h;
      const Vec6 k1 = f(a, ys), k2 = f(a + h / 2, ys + h / 2 * k1), k3 = f(a + h / 2, ys + h / 2 * k2), k4 = f(a + h, ys + h * k3);
      ys += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
    }
    return Vec6(D.inverse() * ys);
  };
  const double node = F().p.nodes()[3].t;
  double worst_predict = 0.0, moved = 0.0;
  for (const auto& [t_k, t] : std::vector<std::pair<double, double>>{{5.05, 5.25}, {node - 0.1, node + 0.1}, {0.0, 50.0}}) {
    Vec6 y;
    y << 0.002 * u(rng), 0.002 * u(rng), 0.002 * u(rng), 0.001 * u(rng), 0.001 * u(rng), 0.001 * u(rng);
    const auto p = g.Predict(t_k, {y[0], y[1], y[2], y[3], y[4], y[5]}, t);
    const Vec6 ref = reference(t_k, y, t);
    for (int k = 0; k < 6; ++k) worst_predict = std::max(worst_predict, std::abs(p[k] - ref[k]) / (ref.norm() + 1e-12));
    moved = std::max(moved, (ref - y).norm() / y.norm());
    const auto same = g.Predict(t_k, {y[0], y[1], y[2], y[3], y[4], y[5]}, t_k);
    for (int k = 0; k < 6; ++k) EXPECT_EQ(same[k], y[k]);
  }
  std::printf("Predict against the scaled closed loop: worst relative difference %.2e (the frames moved y by up to %.2f)\n",
              worst_predict, moved);
  EXPECT_LT(worst_predict, 1e-9);
  EXPECT_GT(moved, 1e-3) << "the frames must be long enough for the prediction to matter";
  EXPECT_THROW(g.Predict(1.0, {0, 0, 0, 0, 0, 0}, 0.5), std::runtime_error);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace rcvs::funnel

namespace rcvs::funnel {
namespace {

// A solution that fails the vertex proof (a loose solver tolerance leaves the decrease
// condition violated) is re-solved, with tighter tolerances and then a decrease margin, until it
// passes; without the re-solve (polish = false) the same solve fails the check, so the re-solve
// is what makes it pass.
TEST(QProblem, ASolutionFailingTheVertexCheckIsReSolvedWithAMargin) {
  const auto& f = F();
  const auto& syn = DefaultSynthesis(f);
  ASSERT_TRUE(syn.converged) << syn.message;
  // The γ-iteration's final Q-problem (the largest-entry one, before the exit tightening and its
  // refinements move the bound).
  ASSERT_TRUE(syn.final_input.has_value());
  QProblemInput in;
  in.bound = syn.final_input->bound;
  for (const auto& b : syn.original) in.R_max.push_back(b.R_max);
  in.gamma = syn.final_input->gamma;
  in.mu = syn.solution.constants.mu;
  // The decay rate of the default before 2026-12-24: with it the loose solve below lands outside
  // the exact check (at 0.002 it happens to pass it, and the re-solve is not exercised).
  in.decay_rate = 0.01;
  sdp::SolverOptions loose;
  loose.gap_tolerance = 1e-3;
  loose.feasibility_tolerance = 1e-3;
  loose.inaccurate_gap_tolerance = 1e-1;
  loose.violation_tolerance = 5e-3;
  QProblemInput once = in;
  once.polish = false;
  const QProblemSolution raw = SolveQProblem(f.p, once, *f.sdpa, loose);
  ASSERT_TRUE(raw.ok()) << raw.message;
  const double raw_violation = WorstVertexViolation(f.p, raw);
  EXPECT_GT(raw_violation, 1e-9);  // λmax above 1e-9‖M‖: far outside, not a rounding question
  EXPECT_FALSE(ProveDecreaseVertices(f.p, raw).proved);
  const QProblemSolution polished = SolveQProblem(f.p, in, *f.sdpa, loose);
  ASSERT_TRUE(polished.ok()) << polished.message << " " << to_string(polished.result.status);
  const VertexProof proof = ProveDecreaseVertices(f.p, polished);
  EXPECT_TRUE(proof.proved);
  EXPECT_EQ(polished.vertex_proof_margin, proof.margin);
  EXPECT_EQ(polished.vertex_violation, WorstVertexViolation(f.p, polished));
  EXPECT_GE(polished.resolves, 1);
  EXPECT_EQ(raw.resolves, 0);
  std::printf("loose solve: vertex violation %.3e; %d re-solve(s), margin %.3e: %.3e\n", raw_violation,
              polished.resolves, polished.decrease_margin, polished.vertex_violation);

  // The second re-solve's decrease margin d (QProblemInput::decrease_margin): every vertex
  // matrix's 6×6 corner then stays d below zero, M + d·[I₆ 0; 0 0] ⪯ 0 to the solver's accuracy,
  // where the solution posed without it binds (the same expression > 0).
  const double d = 1e-4;
  auto worst_with_corner = [&](const QProblemSolution& sol) {
    double worst = -INFINITY;
    for (int j = 0; j + 1 < f.p.num_nodes(); ++j) {
      for (MatX M : DecreaseVertexMatrices(f.p, sol, j)) {
        M.topLeftCorner(6, 6) += d * Mat6::Identity();
        worst = std::max(worst, Eigen::SelfAdjointEigenSolver<MatX>(0.5 * (M + M.transpose())).eigenvalues().maxCoeff());
      }
    }
    return worst;
  };
  const QProblemSolution plain = SolveQProblem(f.p, once, *f.sdpa, sdp::SolverOptions{});
  ASSERT_TRUE(plain.ok()) << plain.message;
  QProblemInput with_margin = once;
  with_margin.decrease_margin = d;
  const QProblemSolution kept = SolveQProblem(f.p, with_margin, *f.sdpa, sdp::SolverOptions{});
  ASSERT_TRUE(kept.ok()) << kept.message;
  std::printf("corner + %.0e: %.3e without the margin, %.3e with it; log det %.4f -> %.4f\n", d, worst_with_corner(plain),
              worst_with_corner(kept), plain.log_det_Q0, kept.log_det_Q0);
  EXPECT_GT(worst_with_corner(plain), 0.1 * d) << "the decrease condition binds without the margin";
  EXPECT_LE(worst_with_corner(kept), 1e-3 * d);
  EXPECT_LT(kept.log_det_Q0, plain.log_det_Q0) << "the margin costs volume";
}

}  // namespace
}  // namespace rcvs::funnel
