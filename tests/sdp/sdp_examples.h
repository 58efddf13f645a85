// Problems with known answers, run against every backend (Drake's FindCommonLyapunov /
// FindOuterEllipsoid style): each function builds a Program, solves it with the given backend
// and checks the closed-form optimum.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Eigenvalues>

#include "sdp/program.h"
#include "sdp/solver.h"

namespace rcvs::sdp::testing {

// OpenBLAS reads OPENBLAS_NUM_THREADS when it is loaded; the backends also call
// openblas_set_num_threads(SolverOptions::blas_threads).  Both keep the 2 shared cores calm.
inline const bool kSingleThreadedBlas = [] {
  setenv("OPENBLAS_NUM_THREADS", "1", 1);
  return true;
}();

inline SolverOptions DefaultOptions() { return SolverOptions{}; }

// Everything a solve returns except its wall time and the reuse flag.
inline void ExpectSameResult(const SolveResult& a, const SolveResult& b) {
  EXPECT_EQ(a.status, b.status);
  EXPECT_EQ(a.message, b.message);
  EXPECT_EQ(a.backend, b.backend);
  EXPECT_EQ(a.backend_phase, b.backend_phase);
  EXPECT_EQ(a.iterations, b.iterations);
  // Bit for bit (NaN == NaN by representation).
  const auto same = [](double x, double y) { return x == y || (std::isnan(x) && std::isnan(y)); };
  EXPECT_TRUE(same(a.primal_objective, b.primal_objective)) << a.primal_objective << " vs " << b.primal_objective;
  EXPECT_TRUE(same(a.dual_objective, b.dual_objective));
  EXPECT_TRUE(same(a.gap, b.gap));
  EXPECT_TRUE(same(a.max_violation, b.max_violation));
  ASSERT_EQ(a.x.size(), b.x.size());
  EXPECT_TRUE(a.x == b.x);
  ASSERT_EQ(a.lmi_duals.size(), b.lmi_duals.size());
  for (std::size_t k = 0; k < a.lmi_duals.size(); ++k) EXPECT_TRUE(a.lmi_duals[k] == b.lmi_duals[k]) << k;
  ASSERT_EQ(a.linear_duals.size(), b.linear_duals.size());
  for (Eigen::Index r = 0; r < a.linear_duals.size(); ++r) EXPECT_TRUE(same(a.linear_duals[r], b.linear_duals[r]));
}

/// Seeded random symmetric positive definite matrix with eigenvalues in [lo, hi].
inline MatX RandomSpd(int n, unsigned seed, double lo, double hi) {
  std::mt19937 gen(seed);
  std::normal_distribution<double> normal;
  std::uniform_real_distribution<double> uni(lo, hi);
  MatX G(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) G(i, j) = normal(gen);
  const Eigen::HouseholderQR<MatX> qr(G);
  const MatX U = qr.householderQ();
  VecX d(n);
  for (int i = 0; i < n; ++i) d[i] = uni(gen);
  return U * d.asDiagonal() * U.transpose();
}

inline double RelErr(const MatX& a, const MatX& b) {
  return (a - b).norm() / std::max(1.0, b.norm());
}

inline double RelErr(double a, double b) { return std::abs(a - b) / std::max(1.0, std::abs(b)); }

/// max (det Q)^{1/n} s.t. Q ⪯ Qmax has the unique solution Q = Qmax (det is increasing in
/// the Loewner order), with t = det(Qmax)^{1/n}.
inline void TestMaxDetBelowQmax(const SolverBackend& backend, int n, unsigned seed, double tol) {
  SCOPED_TRACE(backend.name() + " n = " + std::to_string(n));
  const MatX Qmax = RandomSpd(n, seed, 0.5, 2.0);
  Program prog;
  const SymmetricVariable Q = prog.NewSymmetricVariable(n, "Q");
  prog.AddLmi(Qmax - Q, "Q <= Qmax");
  const Variable t = prog.AddMaximizeLogDet(Q, "logdet");
  const SolveResult r = backend.Solve(prog, DefaultOptions());
  ASSERT_TRUE(r.HasSolution()) << r.message;
  const double expected_t = std::pow(Qmax.determinant(), 1.0 / n);
  EXPECT_LT(RelErr(r.GetSolution(Q), Qmax), tol) << r.GetSolution(Q) << "\nvs\n" << Qmax;
  EXPECT_LT(RelErr(r.GetSolution(t), expected_t), tol);
  EXPECT_LT(RelErr(r.primal_objective, -expected_t), tol);
}

/// The maximum-volume ellipsoid {B u + d : |u| ≤ 1} inside the box lo ≤ x ≤ hi is the
/// axis-aligned one with semi-axes (hi − lo)/2 centred at (hi + lo)/2.  Each face aᵀx ≤ b
/// holds for the whole ellipsoid iff |B a| + aᵀd ≤ b, i.e. [(b − aᵀd) I, B a; (B a)ᵀ, b − aᵀd] ⪰ 0.
inline void TestMaxVolumeEllipsoidInBox(const SolverBackend& backend, double tol) {
  SCOPED_TRACE(backend.name());
  const VecX lo = (VecX(3) << -1.0, 0.0, -2.0).finished();
  const VecX hi = (VecX(3) << 3.0, 1.0, -1.5).finished();
  const int n = 3;
  Program prog;
  const SymmetricVariable B = prog.NewSymmetricVariable(n, "B");
  const MatrixVariable d = prog.NewMatrixVariable(n, 1, "d");
  for (int i = 0; i < n; ++i) {
    for (int sign : {+1, -1}) {
      VecX a = VecX::Zero(n);
      a[i] = sign;
      const double b = sign > 0 ? hi[i] : -lo[i];
      const AffineExpr slack = AffineExpr(b) - sign * AffineExpr(d(i, 0));
      AffineMatrix M(n + 1, n + 1);
      M.SetBlock(0, 0, AffineMatrix::Identity(n, slack));
      const AffineMatrix Ba = B * a;
      M.SetBlock(0, n, Ba);
      M.SetBlock(n, 0, Ba.transpose());
      M(n, n) = slack;
      prog.AddLmi(M, "face " + std::to_string(i) + (sign > 0 ? "+" : "-"));
    }
  }
  prog.AddMaximizeLogDet(B, "volume");
  const SolveResult r = backend.Solve(prog, DefaultOptions());
  ASSERT_TRUE(r.HasSolution()) << r.message;
  const MatX expected_B = (0.5 * (hi - lo)).asDiagonal();
  EXPECT_LT(RelErr(r.GetSolution(B), expected_B), tol) << r.GetSolution(B);
  EXPECT_LT(RelErr(r.GetSolution(d), 0.5 * (hi + lo)), tol) << r.GetSolution(d);
}

/// Solution of AᵀP + PA = −I by the Kronecker form (Iₙ ⊗ Aᵀ + Aᵀ ⊗ Iₙ) vec P = −vec I.
inline MatX SolveLyapunov(const MatX& A) {
  const int n = static_cast<int>(A.rows());
  const MatX I = MatX::Identity(n, n);
  MatX K = MatX::Zero(n * n, n * n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      K.block(i * n, j * n, n, n) += I(i, j) * A.transpose();
      K.block(i * n, j * n, n, n) += A(j, i) * I;
    }
  const VecX p = K.fullPivLu().solve(-Eigen::Map<const VecX>(I.data(), n * n));
  return Eigen::Map<const MatX>(p.data(), n, n);
}

/// min trace P s.t. AᵀP + PA ⪯ −I, P ⪰ 0, for Hurwitz A.  Any feasible P is
/// P_L + ∫ e^{Aᵀt} S e^{At} dt with S = −I − AᵀP − PA ⪰ 0, so the optimum is the Lyapunov
/// solution P_L (S = 0).
inline void TestLyapunov(const SolverBackend& backend, double tol) {
  SCOPED_TRACE(backend.name());
  MatX A(3, 3);
  A << -1.0, 2.0, 0.0,  //
      -0.5, -2.0, 1.0,  //
      0.3, 0.0, -0.7;
  ASSERT_LT(Eigen::EigenSolver<MatX>(A).eigenvalues().real().maxCoeff(), 0.0);
  Program prog;
  const SymmetricVariable P = prog.NewSymmetricVariable(3, "P");
  const AffineMatrix Pm = P;
  const LmiId decrease =
      prog.AddLmi(-AffineMatrix(MatX::Identity(3, 3)) - A.transpose() * Pm - Pm * A, "decrease");
  prog.AddLmi(Pm, "P >= 0");
  AffineExpr trace;
  for (int i = 0; i < 3; ++i) trace += P(i, i);
  prog.AddLinearCost(trace);
  const SolveResult r = backend.Solve(prog, DefaultOptions());
  ASSERT_TRUE(r.HasSolution()) << r.message;
  const MatX PL = SolveLyapunov(A);
  EXPECT_LT(RelErr(r.GetSolution(P), PL), tol) << r.GetSolution(P) << "\nvs\n" << PL;
  EXPECT_LT(RelErr(r.primal_objective, PL.trace()), tol);
  // The dual of the decrease LMI is the Gramian-like Y with AY + YAᵀ = −I ... it is ⪰ 0.
  const MatX Y = r.GetDual(decrease);
  EXPECT_GT(Eigen::SelfAdjointEigenSolver<MatX>(Y).eigenvalues().minCoeff(), -1e-6);
}

/// The sign convention of AddLmi / AddLinearInequality: M ⪰ 0 and e ≥ 0, cost minimised.
inline void TestSignConvention(const SolverBackend& backend, double tol) {
  SCOPED_TRACE(backend.name());
  {
    // max x s.t. 2 − x ≥ 0 (1×1 LMI)  →  x = 2.
    Program prog;
    const Variable x = prog.NewScalarVariable("x");
    AffineMatrix M(1, 1);
    M(0, 0) = 2.0 - AffineExpr(x);
    prog.AddLmi(M, "x <= 2");
    prog.AddLinearCost(-AffineExpr(x));
    const SolveResult r = backend.Solve(prog, DefaultOptions());
    ASSERT_TRUE(r.HasSolution()) << r.message;
    EXPECT_NEAR(r.GetSolution(x), 2.0, tol);
    EXPECT_NEAR(r.primal_objective, -2.0, tol);
  }
  {
    // min x s.t. [x 1; 1 x] ⪰ 0  →  x = 1 (the off-diagonal entry counts once, not twice).
    Program prog;
    const Variable x = prog.NewScalarVariable("x");
    AffineMatrix M(2, 2);
    M(0, 0) = x;
    M(1, 1) = x;
    M(0, 1) = 1.0;
    M(1, 0) = 1.0;
    prog.AddLmi(M, "[x 1; 1 x] >= 0");
    prog.AddLinearCost(x);
    const SolveResult r = backend.Solve(prog, DefaultOptions());
    ASSERT_TRUE(r.HasSolution()) << r.message;
    EXPECT_NEAR(r.GetSolution(x), 1.0, tol);
  }
  {
    // min x s.t. x ≥ 3 as an LP row.
    Program prog;
    const Variable x = prog.NewScalarVariable("x");
    const LinearConstraintId row = prog.AddLinearInequality(x >= 3.0, "x >= 3");
    prog.AddLinearCost(x);
    const SolveResult r = backend.Solve(prog, DefaultOptions());
    ASSERT_TRUE(r.HasSolution()) << r.message;
    EXPECT_NEAR(r.GetSolution(x), 3.0, tol);
    EXPECT_NEAR(r.GetDual(row), 1.0, tol);  // ∂(cost)/∂(rhs)
  }
}

/// min x s.t. x ≥ 1 ("x >= 1") and x ≤ 0 ("x <= 0"): plainly infeasible.
inline Program ContradictoryProgram() {
  Program prog;
  const Variable x = prog.NewScalarVariable("x");
  AffineMatrix a(1, 1), b(1, 1);
  a(0, 0) = AffineExpr(x) - 1.0;
  b(0, 0) = -AffineExpr(x);
  prog.AddLmi(a, "x >= 1");
  prog.AddLmi(b, "x <= 0");
  prog.AddLinearCost(AffineExpr(x));
  return prog;
}

/// x ≥ 1 and x ≤ 0 contradict; "y >= -5" is innocent and must not be blamed.
inline SolveResult TestContradictoryLmis(const SolverBackend& backend) {
  Program prog;
  const Variable x = prog.NewScalarVariable("x");
  const Variable y = prog.NewScalarVariable("y");
  AffineMatrix a(1, 1), b(1, 1), c(1, 1);
  a(0, 0) = AffineExpr(x) - 1.0;
  b(0, 0) = -AffineExpr(x);
  c(0, 0) = AffineExpr(y) + 5.0;
  prog.AddLmi(a, "x >= 1");
  prog.AddLmi(b, "x <= 0");
  prog.AddLmi(c, "y >= -5");
  prog.AddLinearCost(AffineExpr(x) + AffineExpr(y));
  SolveResult r = backend.Solve(prog, DefaultOptions());
  EXPECT_EQ(r.status, SolveStatus::kInfeasible) << r.message;
  EXPECT_EQ(r.InfeasibleConstraintNames(prog), (std::vector<std::string>{"x >= 1", "x <= 0"}));
  EXPECT_NE(r.message.find("Relax one or more of: 'x >= 1', 'x <= 0'."), std::string::npos)
      << r.message;
  EXPECT_FALSE(r.HasSolution());
  EXPECT_THROW((void)r.GetSolution(x), std::invalid_argument);
  return r;
}

/// A 2×2 LMI that needs x ≥ 1 against an LP row x ≤ 1/2: both are named.
inline void TestInfeasibleLmiAgainstLpRow(const SolverBackend& backend) {
  SCOPED_TRACE(backend.name());
  Program prog;
  const Variable x = prog.NewScalarVariable("x");
  const Variable z = prog.NewScalarVariable("z");
  AffineMatrix M(2, 2);
  M(0, 0) = x;
  M(1, 1) = x;
  M(0, 1) = M(1, 0) = 1.0;
  prog.AddLmi(M, "[x 1; 1 x] >= 0");
  prog.AddLinearInequality(x <= 0.5, "x <= 1/2");
  prog.AddLinearInequality(z >= -1.0, "z >= -1");
  prog.AddLinearCost(z);
  const SolveResult r = backend.Solve(prog, DefaultOptions());
  EXPECT_EQ(r.status, SolveStatus::kInfeasible) << r.message;
  EXPECT_EQ(r.InfeasibleConstraintNames(prog),
            (std::vector<std::string>{"[x 1; 1 x] >= 0", "x <= 1/2"}));
}

/// min x s.t. x ≤ 1: unbounded below.
inline void TestUnbounded(const SolverBackend& backend) {
  SCOPED_TRACE(backend.name());
  Program prog;
  const Variable x = prog.NewScalarVariable("x");
  AffineMatrix M(1, 1);
  M(0, 0) = 1.0 - AffineExpr(x);
  prog.AddLmi(M, "x <= 1");
  prog.AddLinearCost(x);
  const SolveResult r = backend.Solve(prog, DefaultOptions());
  EXPECT_EQ(r.status, SolveStatus::kDualInfeasible) << r.message;
}

/// min x + y s.t. x − y = 1, diag(x, y + 2) ⪰ 0  →  x = 0, y = −1, objective −1, with
/// multipliers Y = diag(2, 0) on the LMI and λ = −1 on the equality
/// (stationarity: (1, 1) = (Y₀₀, Y₁₁) + λ (1, −1)).
inline void TestEquality(const SolverBackend& backend, double tol) {
  SCOPED_TRACE(backend.name());
  Program prog;
  const Variable x = prog.NewScalarVariable("x");
  const Variable y = prog.NewScalarVariable("y");
  const LinearConstraintId eq = prog.AddLinearEquality(AffineExpr(x) - AffineExpr(y), 1.0, "x - y = 1");
  const LmiId lmi = prog.AddLmi(AffineMatrix::Diagonal({AffineExpr(x), AffineExpr(y) + 2.0}),
                                "diag(x, y + 2) >= 0");
  prog.AddLinearCost(AffineExpr(x) + AffineExpr(y));
  const SolveResult r = backend.Solve(prog, DefaultOptions());
  ASSERT_TRUE(r.HasSolution()) << r.message;
  EXPECT_NEAR(r.GetSolution(x), 0.0, tol);
  EXPECT_NEAR(r.GetSolution(y), -1.0, tol);
  EXPECT_NEAR(r.primal_objective, -1.0, tol);
  EXPECT_NEAR(r.GetDual(eq), -1.0, 1e3 * tol);
  EXPECT_NEAR(r.GetDual(lmi)(0, 0), 2.0, 1e3 * tol);
  EXPECT_NEAR(r.GetDual(lmi)(1, 1), 0.0, 1e3 * tol);
}

/// The max-volume origin-centred ellipsoid {η : ηᵀQ⁻¹η ≤ 1} inside the polytope |aᵢᵀη| ≤ 1,
/// i.e. max log det Q s.t. aᵢᵀQaᵢ ≤ 1 (LP rows), Q ⪯ q_hi I — the shape of the funnel's Q_max
/// problem (paper Eq. 38).  Random aᵢ, seeded.  Used to compare backends.
inline Program MediumLogDetProblem(int n, int rows, unsigned seed, SymmetricVariable* Q_out) {
  std::mt19937 gen(seed);
  std::normal_distribution<double> normal;
  Program prog;
  const SymmetricVariable Q = prog.NewSymmetricVariable(n, "Q");
  for (int r = 0; r < rows; ++r) {
    VecX a(n);
    for (int i = 0; i < n; ++i) a[i] = normal(gen);
    AffineExpr aQa;
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) aQa += a[i] * a[j] * AffineExpr(Q(i, j));
    prog.AddLinearInequality(aQa <= 1.0, "face " + std::to_string(r));
  }
  prog.AddLmi(4.0 * AffineMatrix(MatX::Identity(n, n)) - Q, "Q <= 4 I");
  prog.AddMaximizeLogDet(Q, "logdet");
  if (Q_out != nullptr) *Q_out = Q;
  return prog;
}

}  // namespace rcvs::sdp::testing
