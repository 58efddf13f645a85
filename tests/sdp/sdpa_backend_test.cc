// SDPA backend: the shared known-answer problems, the phase mapping on problems whose answer
// is known (SDPA's "reverse primal-dual" naming), and the .dat-s export read back by SDPA.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "core/error.h"

#include "sdp/internal/sdpa_format.h"
#include "sdp_examples.h"

namespace rcvs::sdp {
namespace {

std::unique_ptr<SolverBackend> Sdpa() { return MakeSdpaBackend(); }

TEST(SdpaBackend, PinsTheSignConvention) { testing::TestSignConvention(*Sdpa(), 1e-6); }

TEST(SdpaBackend, MaxDetBelowQmaxReturnsQmaxForN2To6) {
  for (int n = 2; n <= 6; ++n) testing::TestMaxDetBelowQmax(*Sdpa(), n, 10 + n, 1e-6);
}

TEST(SdpaBackend, MaxDetTowerWorksForEveryNFrom1To7) {
  for (int n = 1; n <= 7; ++n) testing::TestMaxDetBelowQmax(*Sdpa(), n, 40 + n, 1e-6);
}

TEST(SdpaBackend, MaxVolumeEllipsoidInABoxIsTheInscribedAxisAlignedOne) {
  testing::TestMaxVolumeEllipsoidInBox(*Sdpa(), 1e-6);
}

TEST(SdpaBackend, MinTraceLyapunovLmiGivesTheLyapunovEquationSolution) {
  testing::TestLyapunov(*Sdpa(), 1e-6);
}

TEST(SdpaBackend, EqualityConstraintsAreEliminatedAndGetMultipliers) {
  testing::TestEquality(*Sdpa(), 1e-6);
}

// x ≥ 1, x ≤ 0 (and an innocent y ≥ −5): SDPA ends "pdINF" here; both map to kInfeasible.
TEST(SdpaBackend, ReportsInfeasibleForContradictoryLmi) {
  const SolveResult r = testing::TestContradictoryLmis(*Sdpa());
  EXPECT_EQ(r.backend_phase, "pdINF");
  EXPECT_EQ(r.message,
            "The problem is infeasible: no point satisfies all constraints (sdpa (phase "
            "pdINF)). Relax one or more of: 'x >= 1', 'x <= 0'.");
}

// The phase pin: SDPA's getPhaseValue() is in its internal, primal-dual-reversed naming
// (it says pFEAS_dINF here); the backend reports the manual's name, in which our program is
// the primal: a plainly infeasible x-problem is "pINF_dFEAS".
TEST(SdpaBackend, NamesTheInfeasibleXProblemPinfDfeas) {
  const Program prog = testing::ContradictoryProgram();
  const SolveResult r = Sdpa()->Solve(prog, SolverOptions{});
  EXPECT_EQ(r.backend_phase, "pINF_dFEAS");
  EXPECT_EQ(r.status, SolveStatus::kInfeasible);
  EXPECT_EQ(r.message,
            "The problem is infeasible: no point satisfies all constraints (sdpa (phase "
            "pINF_dFEAS)). Relax one or more of: 'x >= 1', 'x <= 0'.");
  // The certificate: equal weight on both blocks (Y₁ = Y₂ makes the x terms cancel).
  EXPECT_NEAR(r.GetDual(LmiId{0})(0, 0), 1.0, 1e-9);
  EXPECT_NEAR(r.GetDual(LmiId{1})(0, 0), 1.0, 1e-3);
}

TEST(SdpaBackend, NamesAnLmiAndAnLpRowThatContradict) { testing::TestInfeasibleLmiAgainstLpRow(*Sdpa()); }

// With a small upperBound SDPA stops on the growing dual objective instead: dUNBD, which is
// still our problem being infeasible.
TEST(SdpaBackend, ReportsInfeasibleWhenTheDualObjectivePassesUpperBound) {
  const Program prog = testing::ContradictoryProgram();
  SolverOptions o;
  o.objective_upper_bound = 1e2;
  const SolveResult r = Sdpa()->Solve(prog, o);
  EXPECT_EQ(r.backend_phase, "dUNBD");
  EXPECT_EQ(r.status, SolveStatus::kInfeasible);
}

// min x s.t. x ≤ 1: "pFEAS_dINF", or "pUNBD" once the objective passes lowerBound.
TEST(SdpaBackend, ReportsDualInfeasibleForAnUnboundedCost) {
  testing::TestUnbounded(*Sdpa());
  Program prog;
  const Variable x = prog.NewScalarVariable("x");
  AffineMatrix M(1, 1);
  M(0, 0) = 1.0 - AffineExpr(x);
  prog.AddLmi(M, "x <= 1");
  prog.AddLinearCost(x);
  const SolveResult wide = Sdpa()->Solve(prog, SolverOptions{});
  EXPECT_EQ(wide.backend_phase, "pFEAS_dINF");
  SolverOptions o;
  o.objective_lower_bound = -1e2;
  const SolveResult narrow = Sdpa()->Solve(prog, o);
  EXPECT_EQ(narrow.backend_phase, "pUNBD");
  EXPECT_EQ(narrow.status, SolveStatus::kDualInfeasible);
}

TEST(SdpaBackend, ReportsTheIterationLimit) {
  SymmetricVariable Q;
  const Program prog = testing::MediumLogDetProblem(5, 12, 3, &Q);
  SolverOptions o;
  o.max_iterations = 3;
  const SolveResult r = Sdpa()->Solve(prog, o);
  EXPECT_EQ(r.status, SolveStatus::kIterationLimit) << r.message;
  EXPECT_EQ(r.iterations, 3);
  EXPECT_FALSE(r.HasSolution());
}

// The exported file is what SDPA itself reads: solving it from disk gives the Program's optimum
// min x + 2y + 0.5 s.t. xy ≥ 1, x + y ≥ 3  →  y = (3 − √5)/2, objective 3.5 + y (the file's
// objective leaves out the constant 0.5).
TEST(SdpaBackend, SolvesTheExportedFileToTheSameOptimum) {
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
  const double y_star = (3.0 - std::sqrt(5.0)) / 2.0;
  const SolveResult direct = Sdpa()->Solve(prog, SolverOptions{});
  ASSERT_TRUE(direct.HasSolution()) << direct.message;
  EXPECT_NEAR(direct.primal_objective, 3.5 + y_star, 1e-6);
  EXPECT_NEAR(direct.GetSolution(y), y_star, 1e-6);

  const std::string path =
      (std::filesystem::temp_directory_path() / "rcvs_sdp_exported.dat-s").string();
  WriteSdpaFile(prog, path);
  const SolveResult from_file = SolveSdpaFile(path, SolverOptions{});
  std::filesystem::remove(path);
  ASSERT_TRUE(from_file.HasSolution()) << from_file.message;
  // Both runs are accurate to SDPA's relative gap (1e-7); the direct one was scaled.
  EXPECT_LT(testing::RelErr(from_file.primal_objective + 0.5, direct.primal_objective), 1e-6);
  ASSERT_EQ(from_file.x.size(), 2);
  EXPECT_NEAR(from_file.x[0], direct.GetSolution(x), 1e-6);
  EXPECT_NEAR(from_file.x[1], direct.GetSolution(y), 1e-6);
}

TEST(SdpaBackend, ExportedMediumProblemHasTheSameOptimumFromFile) {
  SymmetricVariable Q;
  const Program prog = testing::MediumLogDetProblem(4, 10, 5, &Q);
  const SolveResult direct = Sdpa()->Solve(prog, SolverOptions{});
  ASSERT_TRUE(direct.HasSolution()) << direct.message;
  const std::string path =
      (std::filesystem::temp_directory_path() / "rcvs_sdp_medium.dat-s").string();
  WriteSdpaFile(prog, path);
  const SolveResult from_file = SolveSdpaFile(path, SolverOptions{});
  std::filesystem::remove(path);
  ASSERT_TRUE(from_file.HasSolution()) << from_file.message;
  EXPECT_LT(testing::RelErr(from_file.primal_objective, direct.primal_objective), 1e-6);
}

TEST(SdpaBackend, SolveSdpaFileRejectsAMalformedFileWithoutExiting) {
  const std::string path = (std::filesystem::temp_directory_path() / "rcvs_sdp_bad.dat-s").string();
  {
    std::ofstream out(path);
    out << "2 = mDIM\n1 = nBLOCK\n2 = bLOCKsTRUCT\n1 1\n3 1 1 1 1.0\n";
  }
  EXPECT_THROW((void)SolveSdpaFile(path, SolverOptions{}), InputError);
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace rcvs::sdp
