// Conversion to SDPA's standard form and the .dat-s format, without any solver.
#include "sdp/internal/sdpa_format.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "core/error.h"

namespace rcvs::sdp::internal {
namespace {

std::string ReadAll(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string TempPath(const std::string& name) {
  return (std::filesystem::temp_directory_path() / ("rcvs_sdp_" + name)).string();
}

// min x + 2y + 0.5 s.t. [x 1; 1 y] ⪰ 0, x + y ≥ 3.
Program TwoVariableProgram() {
  Program prog;
  const Variable x = prog.NewScalarVariable("x");
  const Variable y = prog.NewScalarVariable("y");
  AffineMatrix M(2, 2);
  M(0, 0) = x;
  M(1, 1) = y;
  M(0, 1) = M(1, 0) = 1.0;
  prog.AddLmi(M, "xy >= 1");
  prog.AddLinearInequality(AffineExpr(x) + AffineExpr(y) >= 3.0, "x + y >= 3");
  prog.AddLinearCost(AffineExpr(x) + 2.0 * AffineExpr(y) + 0.5);
  return prog;
}

// The sign convention, pinned: M(x) = M₀ + Σ xⱼMⱼ ⪰ 0 becomes X = Σ Fⱼxⱼ − F₀ with F₀ = −M₀.
TEST(SdpaProblemData, LmiConstantGoesToMinusF0AndCoefficientsToFi) {
  Program prog;
  const Variable x = prog.NewScalarVariable("x");
  AffineMatrix M(2, 2);
  M(0, 0) = 3.0 * AffineExpr(x) + 5.0;
  M(0, 1) = M(1, 0) = -2.0;
  M(1, 1) = AffineExpr(x);
  prog.AddLmi(M, "pin");
  prog.AddLinearCost(7.0 * AffineExpr(x));
  const SdpaProblemData d(prog);
  ASSERT_FALSE(d.presolved);
  ASSERT_EQ(d.m, 1);
  ASSERT_EQ(d.blocks.size(), 1u);
  EXPECT_EQ(d.c[0], 7.0);
  ASSERT_EQ(d.F[0].size(), 2u);
  EXPECT_EQ(d.F[0][0].row, 0);
  EXPECT_EQ(d.F[0][0].col, 0);
  EXPECT_EQ(d.F[0][0].value, -5.0);
  EXPECT_EQ(d.F[0][1].row, 0);
  EXPECT_EQ(d.F[0][1].col, 1);
  EXPECT_EQ(d.F[0][1].value, 2.0);
  ASSERT_EQ(d.F[1].size(), 2u);
  EXPECT_EQ(d.F[1][0].value, 3.0);
  EXPECT_EQ(d.F[1][1].row, 1);
  EXPECT_EQ(d.F[1][1].value, 1.0);
  EXPECT_FALSE(d.Validate().has_value());
}

// A*Q + Q*Aᵀ puts several contributions of one variable into one entry; SDPA would keep only
// one of them, so the builder must hand it their sum.
TEST(SdpaProblemData, DuplicateContributionsAreMergedIntoOneEntry) {
  Program prog;
  const SymmetricVariable Q = prog.NewSymmetricVariable(2, "Q");
  MatX A(2, 2);
  A << 1.0, 2.0, 3.0, 4.0;
  const AffineMatrix Qm = Q;
  prog.AddLmi(A * Qm + Qm * A.transpose(), "AQ + QA'");
  const SdpaProblemData d(prog);
  ASSERT_FALSE(d.presolved);
  // (AQ + QAᵀ)(0,1) = Q00·a10 + Q01·(a11 + a00) + Q11·a01  →  Q(1,0) gets 1 + 4 = 5 once.
  const int z_q10 = 2;  // Q(0,0), Q(1,0), Q(1,1) → z1, z2, z3
  int count = 0;
  for (const SdpaEntry& e : d.F[z_q10]) {
    if (e.row == 0 && e.col == 1) {
      ++count;
      EXPECT_DOUBLE_EQ(e.value, 5.0);
    }
  }
  EXPECT_EQ(count, 1);
  std::vector<SdpaEntry> raw = {{0, 0, 1, 1.0}, {0, 0, 0, 2.0}, {0, 0, 1, 0.5}, {0, 1, 1, 1.0}, {0, 1, 1, -1.0}};
  NormalizeEntries(raw);
  ASSERT_EQ(raw.size(), 2u);
  EXPECT_EQ(raw[0].col, 0);
  EXPECT_EQ(raw[1].value, 1.5);
}

TEST(SdpaProblemData, LpRowsShareOneDiagonalBlockAfterTheLmis) {
  const SdpaProblemData d(TwoVariableProgram());
  ASSERT_EQ(d.blocks.size(), 2u);
  EXPECT_EQ(d.blocks[0].kind, SdpaBlockKind::kSdp);
  EXPECT_EQ(d.blocks[1].kind, SdpaBlockKind::kLp);
  EXPECT_EQ(d.blocks[1].linear_rows, std::vector<int>{0});
  EXPECT_EQ(d.objective_constant, 0.5);
}

TEST(WriteSdpaFile, MatchesTheHandWrittenFileForATwoVariableProblem) {
  const std::string path = TempPath("two_variable.dat-s");
  WriteSdpaFile(TwoVariableProgram(), path);
  EXPECT_EQ(ReadAll(path), ReadAll(std::string(RCVS_TEST_DATA_DIR) + "/two_variable.dat-s"));
  std::remove(path.c_str());
}

TEST(ReadSdpaFile, RoundTripsTheWrittenData) {
  const SdpaProblemData d(TwoVariableProgram());
  const std::string path = TempPath("roundtrip.dat-s");
  {
    std::ofstream out(path);
    WriteSdpaStream(d, out);
  }
  const SdpaProblemData r = ReadSdpaFile(path);
  std::remove(path.c_str());
  ASSERT_EQ(r.m, d.m);
  ASSERT_EQ(r.blocks.size(), d.blocks.size());
  for (std::size_t b = 0; b < d.blocks.size(); ++b) {
    EXPECT_EQ(r.blocks[b].kind, d.blocks[b].kind);
    EXPECT_EQ(r.blocks[b].size, d.blocks[b].size);
  }
  EXPECT_EQ(r.c, d.c);
  for (int i = 0; i <= d.m; ++i) {
    ASSERT_EQ(r.F[i].size(), d.F[i].size());
    for (std::size_t k = 0; k < d.F[i].size(); ++k) {
      EXPECT_EQ(r.F[i][k].block, d.F[i][k].block);
      EXPECT_EQ(r.F[i][k].row, d.F[i][k].row);
      EXPECT_EQ(r.F[i][k].col, d.F[i][k].col);
      EXPECT_EQ(r.F[i][k].value, d.F[i][k].value);  // %.17g round-trips exactly
    }
  }
}

TEST(ReadSdpaFile, ReadsSdpasOwnExampleWithBracesAndCommas) {
  // SDPA's example1.dat-s (manual §6): mDIM 3, one 2×2 block, c = {48, -8, 20}.
  const std::string path = TempPath("example1.dat-s");
  {
    std::ofstream out(path);
    out << "\"Example 1: mDim = 3, nBLOCK = 1, {2}\"\n   3  =  mDIM\n   1  =  nBLOCK\n"
           "   2  = bLOCKsTRUCT\n{48, -8, 20}\n0 1 1 1 -11\n0 1 2 2 23\n1 1 1 1 10\n"
           "1 1 1 2 4\n2 1 2 2 -8\n3 1 1 2 -8\n3 1 2 2 -2\n3 1 2 1 -1\n";
  }
  const SdpaProblemData d = ReadSdpaFile(path);
  std::remove(path.c_str());
  EXPECT_EQ(d.m, 3);
  EXPECT_EQ(d.c, (VecX(3) << 48, -8, 20).finished());
  // "3 1 2 1 -1" is the lower-triangle twin of (1,2): it is summed into it.
  ASSERT_EQ(d.F[3].size(), 2u);
  EXPECT_EQ(d.F[3][0].value, -9.0);
}

TEST(ReadSdpaFile, ReportsTheLineOfAnEntryOutsideItsBlock) {
  const std::string path = TempPath("bad.dat-s");
  {
    std::ofstream out(path);
    out << "1 = mDIM\n1 = nBLOCK\n2 = bLOCKsTRUCT\n1\n1 1 1 3 1.0\n";
  }
  try {
    (void)ReadSdpaFile(path);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()),
              "ReadSdpaFile: " + path + ":5: entry (1, 3) is outside block 1 of size 2.");
  }
  std::remove(path.c_str());
  EXPECT_THROW((void)ReadSdpaFile(TempPath("does_not_exist.dat-s")), InputError);
}

TEST(SdpaProblemData, EliminatesEqualitiesBeforeBuildingBlocks) {
  // x − y = 1 leaves one free variable.
  Program prog;
  const Variable x = prog.NewScalarVariable("x");
  const Variable y = prog.NewScalarVariable("y");
  prog.AddLinearEquality(AffineExpr(x) - AffineExpr(y), 1.0, "x - y = 1");
  prog.AddLmi(AffineMatrix::Diagonal({AffineExpr(x), AffineExpr(y) + 2.0}), "diag");
  prog.AddLinearCost(AffineExpr(x) + AffineExpr(y));
  const SdpaProblemData d(prog);
  ASSERT_FALSE(d.presolved);
  EXPECT_EQ(d.m, 1);
  const VecX xv = d.ProgramPoint((VecX(1) << 0.25).finished());
  EXPECT_DOUBLE_EQ(xv[0] - xv[1], 1.0);
}

TEST(SdpaProblemData, PresolveDecidesConstantAndContradictoryProblems) {
  {
    Program prog;  // inconsistent equalities
    const Variable x = prog.NewScalarVariable("x");
    prog.AddLinearEquality(AffineExpr(x), 1.0, "x = 1");
    prog.AddLinearEquality(2.0 * AffineExpr(x), 3.0, "2x = 3");
    const SdpaProblemData d(prog);
    ASSERT_TRUE(d.presolved);
    EXPECT_EQ(d.presolved->status, SolveStatus::kInfeasible);
    EXPECT_EQ(d.presolved->reason, "the linear equalities 'x = 1', '2x = 3' contradict each other");
  }
  {
    Program prog;  // an LMI made constant and violated by an equality
    const Variable x = prog.NewScalarVariable("x");
    prog.AddLinearEquality(AffineExpr(x), 2.0, "x = 2");
    AffineMatrix M(1, 1);
    M(0, 0) = 1.0 - AffineExpr(x);
    prog.AddLmi(M, "x <= 1");
    const SdpaProblemData d(prog);
    ASSERT_TRUE(d.presolved);
    EXPECT_EQ(d.presolved->status, SolveStatus::kInfeasible);
    EXPECT_EQ(d.presolved->reason,
              "the constraint 'x <= 1' is violated whatever the variables (after substituting the "
              "linear equalities)");
  }
  {
    Program prog;  // a variable with a cost and no constraint
    const Variable x = prog.NewScalarVariable("x");
    const Variable free = prog.NewScalarVariable("free");
    prog.AddLinearInequality(AffineExpr(x), "x >= 0");
    prog.AddLinearCost(AffineExpr(x) - AffineExpr(free));
    const SdpaProblemData d(prog);
    ASSERT_TRUE(d.presolved);
    EXPECT_EQ(d.presolved->status, SolveStatus::kDualInfeasible);
    EXPECT_EQ(d.presolved->reason,
              "variable 'free' has a nonzero cost coefficient but appears in no constraint");
  }
  {
    Program prog;  // unused variables without cost are fixed at 0 and not sent to the solver
    const Variable x = prog.NewScalarVariable("x");
    prog.NewScalarVariable("unused");
    prog.AddLinearInequality(AffineExpr(x), "x >= 0");
    prog.AddLinearCost(AffineExpr(x));
    const SdpaProblemData d(prog);
    ASSERT_FALSE(d.presolved);
    EXPECT_EQ(d.m, 1);
    EXPECT_EQ(d.z_source, std::vector<int>{0});
  }
}

TEST(WriteSdpaFile, RefusesAProblemThatPresolveAlreadyDecided) {
  Program prog;
  const Variable x = prog.NewScalarVariable("x");
  prog.AddLinearEquality(AffineExpr(x), 1.0, "x = 1");
  prog.AddLinearEquality(AffineExpr(x), 2.0, "x = 2");
  EXPECT_THROW(WriteSdpaFile(prog, TempPath("never.dat-s")), RunError);
}

}  // namespace
}  // namespace rcvs::sdp::internal
