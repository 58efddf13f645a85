// SolverOptions::own_process: an SDPA solve in a forked child process returns the outcome of the
// same solve in this process bit for bit (solved, infeasible, with LP rows and equalities), solves
// asked for from several threads at once all come back, and a child that dies is reported as a
// failed solve, not a crash or a hang.
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/types.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "core/parallel.h"
#include "sdp_examples.h"

namespace rcvs::sdp {
namespace {

using testing::ExpectSameResult;

SolverOptions InChild() {
  SolverOptions o;
  o.own_process = true;
  return o;
}

TEST(OwnProcess, ASolvedProblemComesBackBitForBit) {
  const auto sdpa = MakeSdpaBackend();
  SymmetricVariable Q;
  const Program prog = testing::MediumLogDetProblem(5, 20, 3, &Q);
  const SolveResult here = sdpa->Solve(prog, SolverOptions{});
  const SolveResult child = sdpa->Solve(prog, InChild());
  ASSERT_TRUE(here.HasSolution()) << here.message;
  ExpectSameResult(child, here);
  EXPECT_GT(child.solve_time_s, 0.0);
}

TEST(OwnProcess, InfeasibleAndEqualityConstrainedProblemsComeBackBitForBit) {
  const auto sdpa = MakeSdpaBackend();
  // x ≥ 1 against x ≤ 0: the Farkas certificate (the duals) comes back too.
  const Program bad = testing::ContradictoryProgram();
  const SolveResult here = sdpa->Solve(bad, SolverOptions{});
  ASSERT_EQ(here.status, SolveStatus::kInfeasible) << here.message;
  ExpectSameResult(sdpa->Solve(bad, InChild()), here);

  // An LMI, an LP row and an equality.
  Program mixed;
  const Variable u = mixed.NewScalarVariable("u"), v = mixed.NewScalarVariable("v");
  mixed.AddLmi(AffineMatrix::Diagonal({AffineExpr(u), AffineExpr(v) + 2.0, 3.0 - AffineExpr(u)}), "diag");
  mixed.AddLinearInequality(AffineExpr(u) + AffineExpr(v) <= 1.5, "row");
  mixed.AddLinearEquality(0.3 * AffineExpr(u) - 0.7 * AffineExpr(v), 0.1, "eq");
  mixed.AddLinearCost(-AffineExpr(u) + 0.2 * AffineExpr(v));
  const SolveResult m_here = sdpa->Solve(mixed, SolverOptions{});
  ASSERT_TRUE(m_here.HasSolution()) << m_here.message;
  ExpectSameResult(sdpa->Solve(mixed, InChild()), m_here);
}

TEST(OwnProcess, SolvesFromSeveralThreadsAtOnceEachComeBack) {
  const auto sdpa = MakeSdpaBackend();
  std::vector<Program> programs;
  std::vector<SolveResult> here;
  for (unsigned seed = 1; seed <= 6; ++seed) {
    programs.push_back(testing::MediumLogDetProblem(4, 16, seed, nullptr));
    here.push_back(sdpa->Solve(programs.back(), SolverOptions{}));
  }
  std::vector<SolveResult> child(programs.size());
  ParallelFor(static_cast<int>(programs.size()), 3, [&](int i) { child[i] = sdpa->Solve(programs[i], InChild()); });
  for (size_t i = 0; i < programs.size(); ++i) {
    SCOPED_TRACE("program " + std::to_string(i));
    ExpectSameResult(child[i], here[i]);
  }
}

// The children of this process (every thread's), from /proc.
std::vector<pid_t> ChildProcesses() {
  std::vector<pid_t> out;
  std::error_code ec;
  for (const auto& task : std::filesystem::directory_iterator("/proc/self/task", ec)) {
    std::ifstream in(task.path() / "children");
    pid_t pid = 0;
    while (in >> pid) out.push_back(pid);
  }
  return out;
}

TEST(OwnProcess, AChildThatDiesIsAFailedSolveNamingTheSignal) {
  if (!std::filesystem::exists("/proc/self/task")) GTEST_SKIP() << "no /proc/self/task to find the child";
  const auto sdpa = MakeSdpaBackend();
  // Large enough that the solve lasts while the child is found and killed.
  const Program prog = testing::MediumLogDetProblem(24, 600, 9, nullptr);
  SolveResult r;
  std::atomic<bool> done{false};
  std::thread solver([&] {
    r = sdpa->Solve(prog, InChild());
    done = true;
  });
  bool killed = false;
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (!done && !killed && std::chrono::steady_clock::now() < give_up) {
    for (pid_t pid : ChildProcesses()) killed = killed || ::kill(pid, SIGKILL) == 0;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  solver.join();
  ASSERT_TRUE(killed) << "the solve ended before its process was found (" << r.message << ")";
  EXPECT_EQ(r.status, SolveStatus::kNumericalError) << r.message;
  EXPECT_FALSE(r.HasSolution());
  EXPECT_NE(r.message.find("killed by signal 9"), std::string::npos) << r.message;
  // The backend is usable afterwards, in a child and here.
  const Program small = testing::MediumLogDetProblem(3, 8, 2, nullptr);
  ExpectSameResult(sdpa->Solve(small, InChild()), sdpa->Solve(small, SolverOptions{}));
}

}  // namespace
}  // namespace rcvs::sdp
