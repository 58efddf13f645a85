// Both backends against optima computed independently by CVXOPT (generate_reference.py; its
// docstring states the problems and the tolerances used here).
#include <gtest/gtest.h>

#include <fstream>
#include <map>
#include <sstream>

#include "sdp_examples.h"

namespace rcvs::sdp {
namespace {

// "key v1 v2 …" lines; repeated keys (a, A) keep every line in order.
std::multimap<std::string, std::vector<double>> ReadReference(const std::string& name) {
  std::ifstream in(std::string(RCVS_TEST_DATA_DIR) + "/" + name);
  EXPECT_TRUE(in.good()) << name;
  std::multimap<std::string, std::vector<double>> out;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ls(line);
    std::string key;
    ls >> key;
    std::vector<double> v;
    double d;
    while (ls >> d) v.push_back(d);
    out.emplace(key, v);
  }
  return out;
}

double Scalar(const std::multimap<std::string, std::vector<double>>& r, const std::string& key) {
  return r.find(key)->second.at(0);
}

std::vector<std::vector<double>> All(const std::multimap<std::string, std::vector<double>>& r,
                                     const std::string& key) {
  std::vector<std::vector<double>> v;
  for (auto [it, end] = r.equal_range(key); it != end; ++it) v.push_back(it->second);
  return v;
}

MatX RowMajor(const std::vector<double>& v, int n) {
  MatX m(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) m(i, j) = v.at(i * n + j);
  return m;
}

TEST(SdpReference, BothBackendsMatchCvxoptOnTheMediumLogDetProblem) {
  const auto ref = ReadReference("medium_logdet.txt");
  const int n = static_cast<int>(Scalar(ref, "n"));
  Program prog;
  const SymmetricVariable Q = prog.NewSymmetricVariable(n, "Q");
  int r = 0;
  for (const std::vector<double>& a : All(ref, "a")) {
    AffineExpr aQa;
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) aQa += a.at(i) * a.at(j) * AffineExpr(Q(i, j));
    prog.AddLinearInequality(aQa <= 1.0, "face " + std::to_string(r++));
  }
  prog.AddLmi(Scalar(ref, "qhi") * AffineMatrix(MatX::Identity(n, n)) - Q, "Q <= qhi I");
  const Variable t = prog.AddMaximizeLogDet(Q, "logdet");
  const MatX Q_ref = RowMajor(All(ref, "Q").at(0), n);
  for (const std::string& name : BackendNames()) {
    SCOPED_TRACE(name);
    const SolveResult res = MakeBackend(name)->Solve(prog, SolverOptions{});
    ASSERT_TRUE(res.HasSolution()) << res.message;
    EXPECT_LT(testing::RelErr(res.GetSolution(t), Scalar(ref, "geomean")), 1e-6) << res.BriefReport();
    // SDPA's pdFEAS stop (absolute gap ~2e-7 on t ≈ 0.18) leaves Q good to ~3e-5; DSDP ~1e-7.
    EXPECT_LT(testing::RelErr(res.GetSolution(Q), Q_ref), 5e-5);
  }
}

TEST(SdpReference, BothBackendsMatchCvxoptOnACommonLyapunovProblem) {
  const auto ref = ReadReference("common_lyapunov.txt");
  const int n = static_cast<int>(Scalar(ref, "n"));
  const double decay = Scalar(ref, "decay");
  Program prog;
  const SymmetricVariable P = prog.NewSymmetricVariable(n, "P");
  const AffineMatrix Pm = P;
  int i = 0;
  for (const std::vector<double>& a : All(ref, "A")) {
    const MatX A = RowMajor(a, n);
    prog.AddLmi(-AffineMatrix(MatX::Identity(n, n)) - A.transpose() * Pm - Pm * A - decay * Pm,
                "decrease " + std::to_string(i++));
  }
  prog.AddLmi(Pm, "P >= 0");
  AffineExpr tr;
  for (int k = 0; k < n; ++k) tr += P(k, k);
  prog.AddLinearCost(tr);
  const MatX P_ref = RowMajor(All(ref, "P").at(0), n);
  for (const std::string& name : BackendNames()) {
    SCOPED_TRACE(name);
    const SolveResult res = MakeBackend(name)->Solve(prog, SolverOptions{});
    ASSERT_TRUE(res.HasSolution()) << res.message;
    EXPECT_LT(testing::RelErr(res.primal_objective, Scalar(ref, "trace")), 1e-6) << res.BriefReport();
    EXPECT_LT(testing::RelErr(res.GetSolution(P), P_ref), 1e-5);
  }
}

}  // namespace
}  // namespace rcvs::sdp
