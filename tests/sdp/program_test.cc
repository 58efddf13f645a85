// The problem builder on its own: expressions, matrices, handles, misuse, the geometric-mean
// construction's structure, and CheckPoint.
#include "sdp/program.h"

#include <gtest/gtest.h>

#include <cmath>

#include "sdp_examples.h"

namespace rcvs::sdp {
namespace {

TEST(ProgramAffineExpr, MergesDuplicateTermsAndDropsZeros) {
  Program prog;
  const Variable x = prog.NewScalarVariable("x");
  const Variable y = prog.NewScalarVariable("y");
  const AffineExpr e = 2.0 * AffineExpr(x) + AffineExpr(y) + 3.0 * AffineExpr(x) - AffineExpr(y) + 1.5;
  ASSERT_EQ(e.terms().size(), 1u);
  EXPECT_EQ(e.terms()[0].index, x.index);
  EXPECT_DOUBLE_EQ(e.terms()[0].coefficient, 5.0);
  EXPECT_DOUBLE_EQ(e.constant(), 1.5);
  EXPECT_DOUBLE_EQ(e.coefficient(y.index), 0.0);
  EXPECT_EQ(prog.ToString(e), "5*x + 1.5");
  const AffineExpr f = AffineExpr::FromTerms({{1, 2.0}, {0, 1.0}, {1, -0.5}}, -1.0);
  EXPECT_EQ(prog.ToString(f), "x + 1.5*y - 1");
}

TEST(ProgramAffineExpr, ComparisonsMeanDifferenceNonNegative) {
  Program prog;
  const Variable x = prog.NewScalarVariable("x");
  const LinearInequality ge = x >= 3.0;   // x − 3 ≥ 0
  const LinearInequality le = x <= 3.0;   // 3 − x ≥ 0
  EXPECT_EQ(prog.ToString(ge.expr), "x - 3");
  EXPECT_EQ(prog.ToString(le.expr), "-x + 3");
}

TEST(ProgramAffineExpr, EvaluateRejectsShortVectors) {
  Program prog;
  prog.NewScalarVariable("x");
  const Variable y = prog.NewScalarVariable("y");
  EXPECT_THROW((void)AffineExpr(y).Evaluate(VecX::Zero(1)), std::invalid_argument);
  EXPECT_DOUBLE_EQ((2.0 * AffineExpr(y) + 1.0).Evaluate((VecX(2) << 0.0, 4.0).finished()), 9.0);
}

TEST(ProgramSymmetricVariable, SharesOneScalarPerOffDiagonalPair) {
  Program prog;
  const SymmetricVariable P = prog.NewSymmetricVariable(3, "P");
  EXPECT_EQ(prog.num_variables(), 6);
  EXPECT_EQ(P(0, 2).index, P(2, 0).index);
  EXPECT_EQ(prog.variable_name(P(2, 1).index), "P(2,1)");
  EXPECT_EQ(prog.variable_name(P(1, 2).index), "P(2,1)");
  EXPECT_THROW((void)P(3, 0), std::invalid_argument);
  EXPECT_THROW(prog.NewSymmetricVariable(0, "empty"), std::invalid_argument);
}

TEST(ProgramAffineMatrix, ProductsWithConstantsMatchEigen) {
  Program prog;
  const SymmetricVariable Q = prog.NewSymmetricVariable(3, "Q");
  const MatrixVariable Y = prog.NewMatrixVariable(2, 3, "Y");
  MatX A(3, 3);
  A << 1, 2, 0, -1, 0.5, 3, 0, 1, -2;
  MatX B(3, 2);
  B << 1, 0, 2, -1, 0, 3;
  VecX x(prog.num_variables());
  for (int i = 0; i < x.size(); ++i) x[i] = std::sin(1.0 + i);
  const AffineMatrix Qm = Q;
  const AffineMatrix M = A * Qm + Qm * A.transpose() + B * AffineMatrix(Y) + (B * AffineMatrix(Y)).transpose();
  const MatX Qv = AffineMatrix(Q).Evaluate(x);
  const MatX Yv = AffineMatrix(Y).Evaluate(x);
  const MatX expected = A * Qv + Qv * A.transpose() + B * Yv + (B * Yv).transpose();
  EXPECT_LT((M.Evaluate(x) - expected).norm(), 1e-12);
  EXPECT_TRUE((Qv - Qv.transpose()).norm() == 0.0);
  EXPECT_THROW((void)(AffineMatrix(Y) * A.block(0, 0, 2, 2)), std::invalid_argument);
}

TEST(ProgramAffineMatrix, SetBlockAssemblesBlockMatrices) {
  Program prog;
  const SymmetricVariable Q = prog.NewSymmetricVariable(2, "Q");
  const Variable t = prog.NewScalarVariable("t");
  AffineMatrix M(3, 3);
  M.SetBlock(0, 0, Q);
  M.SetBlock(2, 2, AffineMatrix::Identity(1, t));
  M.SetBlock(0, 2, MatX::Ones(2, 1));
  M.SetBlock(2, 0, MatX::Ones(1, 2));
  VecX x = (VecX(4) << 1.0, 2.0, 3.0, 7.0).finished();
  MatX expected(3, 3);
  expected << 1, 2, 1, 2, 3, 1, 1, 1, 7;
  EXPECT_EQ(M.Evaluate(x), expected);
  EXPECT_EQ(M.Block(0, 0, 2, 2).Evaluate(x), expected.block(0, 0, 2, 2));
  EXPECT_THROW(M.SetBlock(2, 2, AffineMatrix(2, 2)), std::invalid_argument);
}

TEST(Program, AddLmiRejectsAsymmetricMatrixNamingTheEntries) {
  Program prog;
  const SymmetricVariable Q = prog.NewSymmetricVariable(2, "Q");
  MatX A(2, 2);
  A << 1, 2, 0, 1;
  try {
    prog.AddLmi(A * AffineMatrix(Q), "A Q only");
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()),
              "Program::AddLmi('A Q only'): the matrix is not symmetric: entry (1,0) is Q(1,0) "
              "but entry (0,1) is Q(1,0) + 2*Q(1,1).");
  }
}

TEST(Program, AddLmiRejectsNonSquareAndNonFiniteData) {
  Program prog;
  const Variable x = prog.NewScalarVariable("x");
  EXPECT_THROW(prog.AddLmi(AffineMatrix(2, 3), "rect"), std::invalid_argument);
  EXPECT_THROW(prog.AddLmi(AffineMatrix(0, 0), "empty"), std::invalid_argument);
  AffineMatrix M(1, 1);
  M(0, 0) = std::nan("") * AffineExpr(x);
  EXPECT_THROW(prog.AddLmi(M, "nan"), std::invalid_argument);
  EXPECT_THROW(prog.AddLinearCost(AffineExpr(std::numeric_limits<double>::infinity())),
               std::invalid_argument);
}

TEST(Program, RejectsVariablesFromAnotherProgram) {
  Program small, big;
  big.NewScalarVariable("a");
  const Variable b = big.NewScalarVariable("b");
  small.NewScalarVariable("only");
  try {
    small.AddLinearInequality(AffineExpr(b), "foreign");
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()),
              "Program::AddLinearInequality('foreign'): a term uses variable index 1 but the "
              "program has only 1 variables (was it created by another Program?).");
  }
}

// The geometric-mean tower for n = 1..7: one big LMI of size 2n, then 2×2 LMIs for a binary
// tree over k = 2^⌈log₂ n⌉ leaves (k − 1 of them), or one LP row when n = 1.
TEST(Program, GeometricMeanTowerHasTheStandardShapeForN1To7) {
  for (int n = 1; n <= 7; ++n) {
    Program prog;
    const SymmetricVariable Q = prog.NewSymmetricVariable(n, "Q");
    prog.AddGeometricMeanLowerBound(Q, "gm");
    int k = 1;
    while (k < n) k *= 2;
    ASSERT_GE(prog.lmis().size(), 1u);
    EXPECT_EQ(prog.lmis()[0].matrix.rows(), 2 * n);
    if (n == 1) {
      EXPECT_EQ(prog.lmis().size(), 1u);
      EXPECT_EQ(prog.linear_constraints().size(), 1u);
    } else {
      EXPECT_EQ(static_cast<int>(prog.lmis().size()), 1 + (k - 1)) << "n = " << n;
      for (std::size_t i = 1; i < prog.lmis().size(); ++i) EXPECT_EQ(prog.lmis()[i].matrix.rows(), 2);
    }
    EXPECT_TRUE(prog.cost().is_constant());
  }
}

// A point built from the Cholesky factor satisfies every constraint of the construction with
// t = (det Q)^{1/n}: the bound is attainable, so maximising t maximises det Q.
TEST(Program, GeometricMeanBoundIsAttainedAtTheCholeskyFactor) {
  for (int n = 1; n <= 7; ++n) {
    Program prog;
    const SymmetricVariable Q = prog.NewSymmetricVariable(n, "Q");
    const Variable t = prog.AddGeometricMeanLowerBound(Q, "gm");
    const MatX Qv = testing::RandomSpd(n, 100 + n, 0.3, 3.0);
    // Q = L D⁻¹ Lᵀ with L = C·diag(C) for the Cholesky factor C: then det Q = Π Lᵢᵢ.
    const MatX C = Qv.llt().matrixL();
    const MatX L = C * C.diagonal().asDiagonal();
    const double gm = std::pow(Qv.determinant(), 1.0 / n);
    VecX x = VecX::Zero(prog.num_variables());
    for (int j = 0; j < n; ++j)
      for (int i = j; i < n; ++i) x[Q(i, j).index] = Qv(i, j);
    // Fill L, t and the tower bottom-up by name.
    for (int idx = 0; idx < prog.num_variables(); ++idx) {
      const std::string& name = prog.variable_name(idx);
      int i = 0, j = 0;
      if (std::sscanf(name.c_str(), "gm.L(%d,%d)", &i, &j) == 2) x[idx] = L(i, j);
    }
    x[t.index] = gm;
    // Tower nodes: w = √(a b) level by level (they were created in order).
    for (int pass = 0; pass < 4; ++pass) {
      for (std::size_t k = 1; k < prog.lmis().size(); ++k) {
        const AffineMatrix& M = prog.lmis()[k].matrix;
        const AffineExpr& w = M(0, 1);
        if (w.terms().size() == 1 && w.terms()[0].index != t.index) {
          x[w.terms()[0].index] = std::sqrt(M(0, 0).Evaluate(x) * M(1, 1).Evaluate(x));
        }
      }
    }
    const PointCheck check = prog.CheckPoint(x);
    EXPECT_LT(check.worst_violation, 1e-12) << "n = " << n << " " << check.worst_constraint;
    // And a slightly larger t is infeasible.
    x[t.index] = gm * (1.0 + 1e-6);
    EXPECT_GT(prog.CheckPoint(x).worst_violation, 1e-9) << "n = " << n;
  }
}

TEST(Program, CheckPointReportsTheWorstRelativeViolation) {
  Program prog;
  const Variable x = prog.NewScalarVariable("x");
  AffineMatrix M(2, 2);
  M(0, 0) = M(1, 1) = x;
  M(0, 1) = M(1, 0) = 1.0;
  prog.AddLmi(M, "[x 1; 1 x]");
  prog.AddLinearInequality(x <= 10.0, "x <= 10");
  EXPECT_EQ(prog.CheckPoint((VecX(1) << 2.0).finished()).worst_violation, 0.0);
  const PointCheck c = prog.CheckPoint((VecX(1) << 0.5).finished());
  EXPECT_EQ(c.worst_constraint, "[x 1; 1 x]");
  EXPECT_NEAR(c.worst_violation, 0.5 / 1.0, 1e-12);  // λmin = x − 1 = −0.5, terms of size ≤ 1
  EXPECT_THROW((void)prog.CheckPoint(VecX::Zero(2)), std::invalid_argument);
}

}  // namespace
}  // namespace rcvs::sdp
