// SolveCache: an identical backend input is answered from the earlier outcome (the same result
// as solving again, finished for the asking program); any other input is solved.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "core/parallel.h"
#include "sdp_examples.h"

namespace rcvs::sdp {
namespace {

using testing::ExpectSameResult;

// max (det Q)^{1/n} s.t. Q ⪯ Qmax (sdp_examples.h: the optimum is Q = Qmax).
struct MaxDet {
  Program prog;
  SymmetricVariable Q;
  explicit MaxDet(const MatX& Qmax, const std::string& name = "Q <= Qmax") {
    Q = prog.NewSymmetricVariable(static_cast<int>(Qmax.rows()), "Q");
    prog.AddLmi(Qmax - Q, name);
    prog.AddMaximizeLogDet(Q, "logdet");
  }
};

class SolveCacheTest : public ::testing::TestWithParam<std::string> {
 protected:
  std::unique_ptr<SolverBackend> backend_ = MakeBackend(GetParam());
};

TEST_P(SolveCacheTest, AnIdenticalSolveIsAnsweredWithTheResultOfSolvingAgain) {
  const MaxDet a(testing::RandomSpd(4, 7, 0.5, 2.0));
  const SolveResult fresh = backend_->Solve(a.prog, SolverOptions{});
  SolverOptions o;
  o.cache = std::make_shared<SolveCache>();
  const SolveResult first = backend_->Solve(a.prog, o);
  const MaxDet again(testing::RandomSpd(4, 7, 0.5, 2.0));  // a second Program, equal data
  const SolveResult second = backend_->Solve(again.prog, o);
  ASSERT_TRUE(first.HasSolution()) << first.message;
  EXPECT_FALSE(first.reused);
  EXPECT_TRUE(second.reused);
  EXPECT_EQ(second.solve_time_s, 0.0);
  EXPECT_GT(first.solve_time_s, 0.0);
  EXPECT_EQ(o.cache->hits(), 1);
  EXPECT_EQ(o.cache->misses(), 1);
  EXPECT_EQ(o.cache->size(), 1u);
  ExpectSameResult(second, first);
  // The backend is deterministic: solving without the cache gives the same bits.
  ExpectSameResult(first, fresh);
}

TEST_P(SolveCacheTest, AnyChangeOfTheDataOrOfAnOptionIsSolved) {
  const MatX Qmax = testing::RandomSpd(3, 11, 0.5, 2.0);
  SolverOptions o;
  o.cache = std::make_shared<SolveCache>();
  const SolveResult base = backend_->Solve(MaxDet(Qmax).prog, o);
  ASSERT_TRUE(base.HasSolution()) << base.message;

  MatX nudged = Qmax;  // one coefficient, one ulp
  nudged(1, 0) = nudged(0, 1) = std::nextafter(Qmax(1, 0), 10.0);
  const SolveResult r1 = backend_->Solve(MaxDet(nudged).prog, o);
  EXPECT_FALSE(r1.reused);
  EXPECT_EQ(o.cache->misses(), 2);

  SolverOptions tighter = o;
  tighter.gap_tolerance = 1e-8;
  EXPECT_FALSE(backend_->Solve(MaxDet(Qmax).prog, tighter).reused);
  SolverOptions longer = o;
  longer.max_iterations = o.max_iterations + 1;
  EXPECT_FALSE(backend_->Solve(MaxDet(Qmax).prog, longer).reused);
  SolverOptions lower = o;
  lower.inaccurate_gap_tolerance = 1e-3;
  EXPECT_FALSE(backend_->Solve(MaxDet(Qmax).prog, lower).reused);
  SolverOptions unscaled = o;
  unscaled.scale_problem = false;
  EXPECT_FALSE(backend_->Solve(MaxDet(Qmax).prog, unscaled).reused);
  EXPECT_EQ(o.cache->hits(), 0);
  EXPECT_EQ(o.cache->misses(), 6);

  // Not consulted at all: more than one thread (not known to be deterministic), verbose.
  SolverOptions threaded = o;
  threaded.threads = 2;
  EXPECT_FALSE(backend_->Solve(MaxDet(Qmax).prog, threaded).reused);
  SolverOptions blas = o;
  blas.blas_threads = 0;
  EXPECT_FALSE(backend_->Solve(MaxDet(Qmax).prog, blas).reused);
  EXPECT_EQ(o.cache->hits() + o.cache->misses(), 6);

  // The original again: answered.
  const SolveResult back = backend_->Solve(MaxDet(Qmax).prog, o);
  EXPECT_TRUE(back.reused);
  ExpectSameResult(back, base);
}

// The names are not part of the key: a program with the same numbers and other names reuses the
// outcome, and its result speaks of its own constraints.
// violation_tolerance only grades the finished point (FinishResult, run for every asker), so it
// is not in the key: the outcome is reused, and graded by the asker's tolerance as a fresh solve
// with that tolerance is.  The two equalities (eliminated before the solve) are met only up to
// rounding (~1e-17 relative), which a tolerance of 1e-300 grades as a violation.
TEST_P(SolveCacheTest, TheViolationToleranceGradesAReusedOutcomeForTheAsker) {
  const auto boundary = [] {
    Program prog;
    const Variable x = prog.NewScalarVariable("x");
    const Variable y = prog.NewScalarVariable("y");
    const Variable z = prog.NewScalarVariable("z");
    prog.AddLmi(AffineMatrix::Diagonal({AffineExpr(x), AffineExpr(y) + 2.0, AffineExpr(z) + 5.0, 3.0 - AffineExpr(x)}), "diag");
    prog.AddLinearEquality(0.3 * AffineExpr(x) + 0.7 * AffineExpr(y) + 0.11 * AffineExpr(z), 0.1, "first");
    prog.AddLinearEquality(0.2 * AffineExpr(x) - 0.9 * AffineExpr(z), 0.37, "second");
    prog.AddLinearCost(AffineExpr(x) + AffineExpr(y) + AffineExpr(z));
    return prog;
  };
  SolverOptions o;
  o.cache = std::make_shared<SolveCache>();
  const SolveResult base = backend_->Solve(boundary(), o);
  ASSERT_TRUE(base.HasSolution()) << base.message;
  SolverOptions strict = o;
  strict.violation_tolerance = 1e-300;
  const SolveResult reused = backend_->Solve(boundary(), strict);
  EXPECT_TRUE(reused.reused);
  strict.cache = nullptr;
  ExpectSameResult(reused, backend_->Solve(boundary(), strict));
  EXPECT_GT(reused.max_violation, 1e-300);  // the stricter tolerance is not vacuous here
  EXPECT_NE(reused.status, base.status);
  EXPECT_NE(reused.message, base.message);
}

TEST_P(SolveCacheTest, AReusedResultNamesTheConstraintsOfTheAskingProgram) {
  const auto contradiction = [](const std::string& lo, const std::string& hi) {
    auto prog = std::make_unique<Program>();
    const Variable x = prog->NewScalarVariable("x");
    AffineMatrix a(1, 1), b(1, 1);
    a(0, 0) = AffineExpr(x) - 1.0;
    b(0, 0) = -AffineExpr(x);
    prog->AddLmi(a, lo);
    prog->AddLmi(b, hi);
    prog->AddLinearCost(AffineExpr(x));
    return prog;
  };
  SolverOptions o;
  o.cache = std::make_shared<SolveCache>();
  const auto p1 = contradiction("x >= 1", "x <= 0");
  const auto p2 = contradiction("thrust floor", "thrust ceiling");
  const SolveResult r1 = backend_->Solve(*p1, o);
  const SolveResult r2 = backend_->Solve(*p2, o);
  ASSERT_EQ(r1.status, SolveStatus::kInfeasible) << r1.message;
  EXPECT_TRUE(r2.reused);
  EXPECT_EQ(r2.status, SolveStatus::kInfeasible);
  EXPECT_EQ(r2.InfeasibleConstraintNames(*p2), (std::vector<std::string>{"thrust floor", "thrust ceiling"}));
  EXPECT_NE(r2.message.find("'thrust floor', 'thrust ceiling'"), std::string::npos) << r2.message;
  EXPECT_EQ(r2.message.find("x >= 1"), std::string::npos) << r2.message;
}

TEST_P(SolveCacheTest, ConcurrentSolvesShareOneCache) {
  const MatX Qmax = testing::RandomSpd(3, 5, 0.5, 2.0);
  const SolveResult fresh = backend_->Solve(MaxDet(Qmax).prog, SolverOptions{});
  SolverOptions o;
  o.cache = std::make_shared<SolveCache>();
  std::vector<SolveResult> results(6);
  ParallelFor(static_cast<int>(results.size()), 3, [&](int i) { results[i] = backend_->Solve(MaxDet(Qmax).prog, o); });
  // One solve: a thread asking while another solves the same input waits for its outcome.
  EXPECT_EQ(o.cache->misses(), 1);
  EXPECT_EQ(o.cache->hits(), 5);
  for (const SolveResult& r : results) ExpectSameResult(r, fresh);
}

INSTANTIATE_TEST_SUITE_P(Backends, SolveCacheTest, ::testing::Values("sdpa", "dsdp"),
                         [](const ::testing::TestParamInfo<std::string>& info) { return info.param; });

}  // namespace
}  // namespace rcvs::sdp
