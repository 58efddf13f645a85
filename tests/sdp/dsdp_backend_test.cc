// DSDP backend: the same known-answer problems as SDPA, and its status mapping.
#include <gtest/gtest.h>

#include "sdp_examples.h"

namespace rcvs::sdp {
namespace {

std::unique_ptr<SolverBackend> Dsdp() { return MakeDsdpBackend(); }

TEST(DsdpBackend, PinsTheSignConvention) { testing::TestSignConvention(*Dsdp(), 1e-6); }

TEST(DsdpBackend, MaxDetBelowQmaxReturnsQmaxForN1To7) {
  for (int n = 1; n <= 7; ++n) testing::TestMaxDetBelowQmax(*Dsdp(), n, 10 + n, 1e-6);
}

TEST(DsdpBackend, MaxVolumeEllipsoidInABoxIsTheInscribedAxisAlignedOne) {
  testing::TestMaxVolumeEllipsoidInBox(*Dsdp(), 1e-6);
}

TEST(DsdpBackend, MinTraceLyapunovLmiGivesTheLyapunovEquationSolution) {
  testing::TestLyapunov(*Dsdp(), 1e-6);
}

TEST(DsdpBackend, EqualityConstraintsAreEliminatedAndGetMultipliers) {
  testing::TestEquality(*Dsdp(), 1e-6);
}

TEST(DsdpBackend, ReportsInfeasibleForContradictoryLmi) {
  const SolveResult r = testing::TestContradictoryLmis(*Dsdp());
  EXPECT_EQ(r.backend_phase, "DSDP_CONVERGED/DSDP_INFEASIBLE");
}

TEST(DsdpBackend, NamesAnLmiAndAnLpRowThatContradict) { testing::TestInfeasibleLmiAgainstLpRow(*Dsdp()); }

TEST(DsdpBackend, ReportsDualInfeasibleForAnUnboundedCost) { testing::TestUnbounded(*Dsdp()); }

TEST(DsdpBackend, ReportsTheIterationLimit) {
  SymmetricVariable Q;
  const Program prog = testing::MediumLogDetProblem(5, 12, 3, &Q);
  SolverOptions o;
  o.max_iterations = 3;
  const SolveResult r = Dsdp()->Solve(prog, o);
  EXPECT_EQ(r.status, SolveStatus::kIterationLimit) << r.message;
  EXPECT_FALSE(r.HasSolution());
}

}  // namespace
}  // namespace rcvs::sdp
