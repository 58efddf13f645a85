// The solver interface without a particular backend: options, statuses, the mapping tables,
// result accessors, presolve results, factories.
#include "sdp/solver.h"

#include <gtest/gtest.h>

#include "sdp/internal/status_mapping.h"
#include "sdp_examples.h"

namespace rcvs::sdp {
namespace {

using internal::DsdpSolutionType;
using internal::DsdpStopReason;
using internal::MapDsdpOutcome;
using internal::MapSdpaPhase;
using internal::SdpaPhase;

TEST(SdpSolverOptions, DefaultsAreValid) { EXPECT_FALSE(SolverOptions{}.Validate().has_value()); }

TEST(SdpSolverOptions, DefaultObjectiveBoundsAreTheWideOnesOfSpec81) {
  EXPECT_EQ(SolverOptions{}.objective_lower_bound, -1e12);
  EXPECT_EQ(SolverOptions{}.objective_upper_bound, 1e12);
  EXPECT_EQ(SolverOptions{}.threads, 1);
}

TEST(SdpSolverOptions, ValidateNamesTheFieldAndTheRule) {
  SolverOptions o;
  o.max_iterations = 0;
  EXPECT_EQ(o.Validate().value(), "SolverOptions::max_iterations = 0. Violated: max_iterations >= 1");
  o = SolverOptions{};
  o.gap_tolerance = -1.0;
  EXPECT_EQ(o.Validate().value(), "SolverOptions::gap_tolerance = -1. Violated: 0 < gap_tolerance < 1");
  o = SolverOptions{};
  o.inaccurate_gap_tolerance = 1e-9;
  EXPECT_EQ(o.Validate().value(),
            "SolverOptions::inaccurate_gap_tolerance = 1e-09. Violated: gap_tolerance <= "
            "inaccurate_gap_tolerance < 1");
  o = SolverOptions{};
  o.threads = 0;
  EXPECT_TRUE(o.Validate().has_value());
}

TEST(SdpSolveStatus, ToStringNamesEveryValue) {
  EXPECT_EQ(to_string(SolveStatus::kSolved), "kSolved");
  EXPECT_EQ(to_string(SolveStatus::kSolvedInaccurate), "kSolvedInaccurate");
  EXPECT_EQ(to_string(SolveStatus::kInfeasible), "kInfeasible");
  EXPECT_EQ(to_string(SolveStatus::kDualInfeasible), "kDualInfeasible");
  EXPECT_EQ(to_string(SolveStatus::kIterationLimit), "kIterationLimit");
  EXPECT_EQ(to_string(SolveStatus::kNumericalError), "kNumericalError");
  EXPECT_EQ(to_string(SolveStatus::kNotRun), "kNotRun");
}

// The artifacts store statuses by name: every value reads back as itself, nothing else reads,
// and only the two solved ones have a point.
TEST(SdpSolveStatus, NamesReadBackAndOnlyTheSolvedOnesHaveASolution) {
  for (SolveStatus s : {SolveStatus::kSolved, SolveStatus::kSolvedInaccurate, SolveStatus::kInfeasible,
                        SolveStatus::kDualInfeasible, SolveStatus::kIterationLimit, SolveStatus::kNumericalError,
                        SolveStatus::kNotRun}) {
    EXPECT_EQ(SolveStatusFromName(to_string(s)), s) << to_string(s);
    EXPECT_EQ(HasSolution(s), s == SolveStatus::kSolved || s == SolveStatus::kSolvedInaccurate) << to_string(s);
  }
  EXPECT_FALSE(SolveStatusFromName("pdOPT").has_value());
  EXPECT_FALSE(SolveStatusFromName("ksolved").has_value());
  EXPECT_FALSE(SolveStatusFromName("").has_value());
}

TEST(SdpSolveResult, DefaultSaysSolveWasNotCalled) {
  const SolveResult r;
  EXPECT_EQ(r.status, SolveStatus::kNotRun);
  EXPECT_EQ(r.message, "Solve was not called.");
  EXPECT_FALSE(r.HasSolution());
  EXPECT_THROW((void)r.GetSolution(Variable{0}), std::invalid_argument);
}

// One row per SDPA phase: the whole table of docs/sdp.md.
TEST(MapSdpaPhase, MapsEveryPhase) {
  const double tol = 1e-4;
  EXPECT_EQ(MapSdpaPhase(SdpaPhase::kPdOpt, 1e-9, false, tol), SolveStatus::kSolved);
  EXPECT_EQ(MapSdpaPhase(SdpaPhase::kPdFeas, 1e-6, false, tol), SolveStatus::kSolvedInaccurate);
  EXPECT_EQ(MapSdpaPhase(SdpaPhase::kPdFeas, 1e-2, true, tol), SolveStatus::kIterationLimit);
  EXPECT_EQ(MapSdpaPhase(SdpaPhase::kPdFeas, 1e-2, false, tol), SolveStatus::kNumericalError);
  EXPECT_EQ(MapSdpaPhase(SdpaPhase::kPInfDFeas, 1.0, false, tol), SolveStatus::kInfeasible);
  EXPECT_EQ(MapSdpaPhase(SdpaPhase::kDUnbd, 1.0, false, tol), SolveStatus::kInfeasible);
  EXPECT_EQ(MapSdpaPhase(SdpaPhase::kPdInf, 1.0, false, tol), SolveStatus::kInfeasible);
  EXPECT_EQ(MapSdpaPhase(SdpaPhase::kPFeasDInf, 1.0, false, tol), SolveStatus::kDualInfeasible);
  EXPECT_EQ(MapSdpaPhase(SdpaPhase::kPUnbd, 1.0, false, tol), SolveStatus::kDualInfeasible);
  EXPECT_EQ(MapSdpaPhase(SdpaPhase::kPFeas, 1.0, true, tol), SolveStatus::kIterationLimit);
  EXPECT_EQ(MapSdpaPhase(SdpaPhase::kDFeas, 1.0, false, tol), SolveStatus::kNumericalError);
  EXPECT_EQ(MapSdpaPhase(SdpaPhase::kNoInfo, 1.0, false, tol), SolveStatus::kNumericalError);
  EXPECT_EQ(internal::to_string(SdpaPhase::kPInfDFeas), "pINF_dFEAS");
}

TEST(MapDsdpOutcome, MapsReasonsAndSolutionTypes) {
  const double tol = 1e-4;
  EXPECT_EQ(MapDsdpOutcome(DsdpStopReason::kConverged, DsdpSolutionType::kPdFeasible, 1e-9, tol),
            SolveStatus::kSolved);
  EXPECT_EQ(MapDsdpOutcome(DsdpStopReason::kConverged, DsdpSolutionType::kInfeasible, 1.0, tol),
            SolveStatus::kInfeasible);
  EXPECT_EQ(MapDsdpOutcome(DsdpStopReason::kConverged, DsdpSolutionType::kUnbounded, 1.0, tol),
            SolveStatus::kDualInfeasible);
  EXPECT_EQ(MapDsdpOutcome(DsdpStopReason::kUpperBound, DsdpSolutionType::kUnknown, 1.0, tol),
            SolveStatus::kDualInfeasible);
  EXPECT_EQ(MapDsdpOutcome(DsdpStopReason::kMaxIterations, DsdpSolutionType::kPdFeasible, 1e-6, tol),
            SolveStatus::kSolvedInaccurate);
  EXPECT_EQ(MapDsdpOutcome(DsdpStopReason::kMaxIterations, DsdpSolutionType::kUnknown, 1e-6, tol),
            SolveStatus::kIterationLimit);
  EXPECT_EQ(MapDsdpOutcome(DsdpStopReason::kSmallSteps, DsdpSolutionType::kPdFeasible, 1e-6, tol),
            SolveStatus::kSolvedInaccurate);
  EXPECT_EQ(MapDsdpOutcome(DsdpStopReason::kSmallSteps, DsdpSolutionType::kPdFeasible, 1e-2, tol),
            SolveStatus::kNumericalError);
  EXPECT_EQ(MapDsdpOutcome(DsdpStopReason::kIndefiniteSchurMatrix, DsdpSolutionType::kUnknown, 1.0, tol),
            SolveStatus::kNumericalError);
  EXPECT_EQ(MapDsdpOutcome(DsdpStopReason::kUserTermination, DsdpSolutionType::kPdFeasible, 0.0, tol),
            SolveStatus::kNumericalError);
}

TEST(SdpMakeBackend, KnowsSdpaAndDsdpAndRejectsOthers) {
  EXPECT_EQ(MakeBackend("sdpa")->name(), "sdpa");
  EXPECT_EQ(MakeBackend("dsdp")->name(), "dsdp");
  try {
    (void)MakeBackend("csdp");
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()),
              "MakeBackend: unknown SDP backend 'csdp'; the backends are \"sdpa\" or \"dsdp\".");
  }
  EXPECT_EQ(BackendNames(), (std::vector<std::string>{"sdpa", "dsdp"}));
}

TEST(SdpSolverBackend, InvalidOptionsThrowBeforeSolving) {
  Program prog;
  prog.NewScalarVariable("x");
  SolverOptions o;
  o.max_iterations = -3;
  for (const std::string& name : BackendNames()) {
    EXPECT_THROW((void)MakeBackend(name)->Solve(prog, o), std::invalid_argument) << name;
  }
}

// Presolve answers the same whichever backend was asked, without calling it.
TEST(SdpSolverBackend, InconsistentEqualitiesAreInfeasibleInPresolve) {
  Program prog;
  const Variable x = prog.NewScalarVariable("x");
  const Variable y = prog.NewScalarVariable("y");
  prog.AddLinearEquality(AffineExpr(x) + AffineExpr(y), 1.0, "x + y = 1");
  prog.AddLinearInequality(AffineExpr(x), "x >= 0");
  prog.AddLinearEquality(2.0 * AffineExpr(x) + 2.0 * AffineExpr(y), 3.0, "2x + 2y = 3");
  for (const std::string& name : BackendNames()) {
    const SolveResult r = MakeBackend(name)->Solve(prog, SolverOptions{});
    EXPECT_EQ(r.status, SolveStatus::kInfeasible);
    EXPECT_EQ(r.backend, "presolve");
    EXPECT_EQ(r.message,
              "The problem is infeasible: the linear equalities 'x + y = 1', '2x + 2y = 3' "
              "contradict each other. Relax one or more of: 'x + y = 1', '2x + 2y = 3'.");
  }
}

TEST(SdpSolverBackend, ConstantViolatedLmiNamesItAndTheEqualityThatFixedIt) {
  Program prog;
  const Variable x = prog.NewScalarVariable("x");
  const Variable y = prog.NewScalarVariable("y");
  prog.AddLinearEquality(AffineExpr(x), 2.0, "x = 2");
  AffineMatrix M(1, 1);
  M(0, 0) = 1.0 - AffineExpr(x);
  prog.AddLmi(M, "x <= 1");
  prog.AddLinearInequality(AffineExpr(y), "y >= 0");
  prog.AddLinearCost(AffineExpr(y));
  const SolveResult r = MakeSdpaBackend()->Solve(prog, SolverOptions{});
  EXPECT_EQ(r.status, SolveStatus::kInfeasible);
  EXPECT_EQ(r.InfeasibleConstraintNames(prog), (std::vector<std::string>{"x <= 1", "x = 2"}));
}

TEST(SdpSolverBackend, FullyDeterminedProblemIsSolvedInPresolve) {
  Program prog;
  const Variable x = prog.NewScalarVariable("x");
  prog.AddLinearEquality(AffineExpr(x), 2.0, "x = 2");
  AffineMatrix M(1, 1);
  M(0, 0) = 3.0 - AffineExpr(x);
  prog.AddLmi(M, "x <= 3");
  prog.AddLinearCost(5.0 * AffineExpr(x));
  const SolveResult r = MakeDsdpBackend()->Solve(prog, SolverOptions{});
  ASSERT_EQ(r.status, SolveStatus::kSolved) << r.message;
  EXPECT_EQ(r.backend, "presolve");
  EXPECT_DOUBLE_EQ(r.GetSolution(x), 2.0);
  EXPECT_DOUBLE_EQ(r.primal_objective, 10.0);
  EXPECT_DOUBLE_EQ(r.GetDual(LinearConstraintId{0}), 5.0);
}

TEST(SdpSolverBackend, CostOnAnUnconstrainedVariableIsUnboundedInPresolve) {
  Program prog;
  const Variable x = prog.NewScalarVariable("x");
  prog.AddLinearCost(AffineExpr(x));
  const SolveResult r = MakeSdpaBackend()->Solve(prog, SolverOptions{});
  EXPECT_EQ(r.status, SolveStatus::kDualInfeasible);
  EXPECT_EQ(r.message,
            "The cost is unbounded below: variable 'x' has a nonzero cost coefficient but appears "
            "in no constraint. Constrain those variables or remove them from the cost.");
}

}  // namespace
}  // namespace rcvs::sdp

namespace rcvs::sdp {
namespace {

TEST(PhaseFromSdpaString, ParsesPaddedNamesAndSwapsPrimalDual) {
  using internal::PhaseFromSdpaString;
  using internal::SwapPrimalDual;
  EXPECT_EQ(PhaseFromSdpaString("pdOPT     "), SdpaPhase::kPdOpt);
  EXPECT_EQ(PhaseFromSdpaString("pINF_dFEAS"), SdpaPhase::kPInfDFeas);
  EXPECT_EQ(PhaseFromSdpaString("dUNBD"), SdpaPhase::kDUnbd);
  EXPECT_EQ(PhaseFromSdpaString("garbage"), SdpaPhase::kNoInfo);
  EXPECT_EQ(SwapPrimalDual(SdpaPhase::kPFeasDInf), SdpaPhase::kPInfDFeas);
  EXPECT_EQ(SwapPrimalDual(SdpaPhase::kPUnbd), SdpaPhase::kDUnbd);
  EXPECT_EQ(SwapPrimalDual(SdpaPhase::kPdOpt), SdpaPhase::kPdOpt);
}

}  // namespace
}  // namespace rcvs::sdp
