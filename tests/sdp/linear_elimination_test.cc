#include "sdp/internal/linear_elimination.h"

#include <gtest/gtest.h>

#include <random>

namespace rcvs::sdp::internal {
namespace {

VecX MapToX(const LinearElimination& e, const VecX& z) {
  VecX x = e.offset;
  for (std::size_t j = 0; j < e.map.size(); ++j)
    for (const auto& [k, c] : e.map[j]) x[j] += c * z[k];
  return x;
}

TEST(SdpLinearElimination, EveryReducedPointSatisfiesTheEqualities) {
  // 3 random equalities over 6 variables, plus a redundant one (sum of the first two).
  std::mt19937 gen(7);
  std::normal_distribution<double> normal;
  std::vector<AffineExpr> eqs;
  for (int r = 0; r < 3; ++r) {
    std::vector<Term> terms;
    for (int j = 0; j < 6; ++j) terms.push_back({j, normal(gen)});
    eqs.push_back(AffineExpr::FromTerms(terms, normal(gen)));
  }
  eqs.push_back(eqs[0] + eqs[1]);
  const LinearElimination e = EliminateEqualities(6, eqs);
  ASSERT_TRUE(e.consistent);
  EXPECT_EQ(e.free.size(), 3u);
  EXPECT_EQ(e.redundant, std::vector<int>{3});
  for (int trial = 0; trial < 5; ++trial) {
    VecX z(3);
    for (int k = 0; k < 3; ++k) z[k] = normal(gen);
    const VecX x = MapToX(e, z);
    for (const AffineExpr& q : eqs) EXPECT_NEAR(q.Evaluate(x), 0.0, 1e-12);
    // Free variables are themselves.
    for (int k = 0; k < 3; ++k) EXPECT_DOUBLE_EQ(x[e.free[k]], z[k]);
  }
}

TEST(SdpLinearElimination, VariablesOutsideEqualitiesStayFree) {
  const std::vector<AffineExpr> eqs = {AffineExpr::FromTerms({{1, 2.0}}, -4.0)};  // 2 x1 = 4
  const LinearElimination e = EliminateEqualities(3, eqs);
  ASSERT_TRUE(e.consistent);
  EXPECT_EQ(e.free, (std::vector<int>{0, 2}));
  EXPECT_DOUBLE_EQ(e.offset[1], 2.0);
  EXPECT_TRUE(e.map[1].empty());
}

TEST(SdpLinearElimination, InconsistentRowsAreNamedWithTheirCombination) {
  // x + y = 1, z = 0, 2x + 2y = 3: rows 0 and 2 contradict, row 1 is innocent.
  const std::vector<AffineExpr> eqs = {
      AffineExpr::FromTerms({{0, 1.0}, {1, 1.0}}, -1.0),
      AffineExpr::FromTerms({{2, 1.0}}, 0.0),
      AffineExpr::FromTerms({{0, 2.0}, {1, 2.0}}, -3.0),
  };
  const LinearElimination e = EliminateEqualities(3, eqs);
  EXPECT_FALSE(e.consistent);
  EXPECT_EQ(e.conflicting, (std::vector<int>{0, 2}));
  ASSERT_EQ(e.conflict_weights.size(), 2u);
  // Row 2 − 2·row 0 reads 0 = −1 (up to the pivot scaling).
  EXPECT_NEAR(e.conflict_weights[0] / e.conflict_weights[1], -2.0, 1e-12);
}

}  // namespace
}  // namespace rcvs::sdp::internal
