// SDPA and DSDP are independent implementations (primal-dual vs dual-scaling): on the same
// Program they must agree to 1e-6 relative.
#include <gtest/gtest.h>

#include <atomic>
#include <thread>

#include "sdp_examples.h"

namespace rcvs::sdp {
namespace {

TEST(SdpBackends, AgreeOnAMediumLogDetProblem) {
  for (unsigned seed : {1u, 2u}) {
    SymmetricVariable Q;
    const Program prog = testing::MediumLogDetProblem(6, 30, seed, &Q);
    const SolveResult a = MakeSdpaBackend()->Solve(prog, SolverOptions{});
    const SolveResult b = MakeDsdpBackend()->Solve(prog, SolverOptions{});
    ASSERT_TRUE(a.HasSolution()) << a.message;
    ASSERT_TRUE(b.HasSolution()) << b.message;
    EXPECT_LT(testing::RelErr(a.primal_objective, b.primal_objective), 1e-6)
        << a.BriefReport() << "\n" << b.BriefReport();
    // Solutions: SDPA stops at pdFEAS with an absolute gap ~2e-7 on an objective of ~0.12, which
    // leaves its Q good to a few 1e-6 (DSDP's to ~1e-7; measured 3.5e-6 and 6.6e-6 here).
    EXPECT_LT(testing::RelErr(a.GetSolution(Q), b.GetSolution(Q)), 1e-5);
  }
}

TEST(SdpBackends, AgreeOnAMediumLyapunovProblemWithSeveralLmis) {
  // A common quadratic Lyapunov function for three stable matrices with a decay margin:
  // min trace P s.t. AᵢᵀP + PAᵢ + 0.1 P ⪯ −I (i = 1..3), P ⪰ 0.
  std::mt19937 gen(11);
  std::normal_distribution<double> normal(0.0, 0.3);
  const int n = 5;
  std::vector<MatX> As;
  for (int i = 0; i < 3; ++i) {
    MatX A = -1.5 * MatX::Identity(n, n);
    for (int r = 0; r < n; ++r)
      for (int c = 0; c < n; ++c) A(r, c) += normal(gen);
    As.push_back(A);
  }
  Program prog;
  const SymmetricVariable P = prog.NewSymmetricVariable(n, "P");
  const AffineMatrix Pm = P;
  for (int i = 0; i < 3; ++i) {
    prog.AddLmi(-AffineMatrix(MatX::Identity(n, n)) - As[i].transpose() * Pm - Pm * As[i] - 0.1 * Pm,
                "decrease " + std::to_string(i));
  }
  prog.AddLmi(Pm, "P >= 0");
  AffineExpr tr;
  for (int i = 0; i < n; ++i) tr += P(i, i);
  prog.AddLinearCost(tr);
  const SolveResult a = MakeSdpaBackend()->Solve(prog, SolverOptions{});
  const SolveResult b = MakeDsdpBackend()->Solve(prog, SolverOptions{});
  ASSERT_TRUE(a.HasSolution()) << a.message;
  ASSERT_TRUE(b.HasSolution()) << b.message;
  EXPECT_LT(testing::RelErr(a.primal_objective, b.primal_objective), 1e-6)
      << a.BriefReport() << "\n" << b.BriefReport();
  EXPECT_LT(testing::RelErr(a.GetSolution(P), b.GetSolution(P)), 1e-6);
}

// Neither SDPA nor DSDP is reentrant (concurrent solves crashed in a measurement); each backend
// serialises its library calls, so Solve may be called from several threads.
TEST(SdpBackends, ConcurrentSolvesFromSeveralThreadsGiveTheSequentialAnswer) {
  SymmetricVariable Q;
  const Program prog = testing::MediumLogDetProblem(4, 12, 9, &Q);
  const double sdpa_ref = MakeSdpaBackend()->Solve(prog, SolverOptions{}).primal_objective;
  const double dsdp_ref = MakeDsdpBackend()->Solve(prog, SolverOptions{}).primal_objective;
  std::atomic<int> wrong{0};
  std::vector<std::thread> threads;
  for (int k = 0; k < 4; ++k) {
    threads.emplace_back([&, k] {
      for (int i = 0; i < 3; ++i) {
        const bool sdpa = (k + i) % 2 == 0;
        const SolveResult r = (sdpa ? MakeSdpaBackend() : MakeDsdpBackend())->Solve(prog, SolverOptions{});
        if (!r.HasSolution() || r.primal_objective != (sdpa ? sdpa_ref : dsdp_ref)) ++wrong;
      }
    });
  }
  for (std::thread& t : threads) t.join();
  EXPECT_EQ(wrong.load(), 0);
}

}  // namespace
}  // namespace rcvs::sdp
