// The M-problem's closed-form inner solution against an independent solver of the unreduced
// problem: data/inner_reference.json is written by generate_inner_reference.py (CVXOPT SDP
// min t s.t. [tI Δ; Δᵀ tI] ⪰ 0, EΔa = g, tolerances 1e-11), 9 random instances including the
// paper's E.  Agreement required: 1e-8 relative (observed ~1e-13).
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "funnel/mproblem.h"

namespace rcvs::funnel {
namespace {

TEST(MProblem, InnerClosedFormMatchesTheCvxoptReferenceTo1e8) {
  std::ifstream in(std::string(RCVS_TEST_DATA_DIR) + "/inner_reference.json");
  ASSERT_TRUE(in.good());
  const auto j = nlohmann::json::parse(in);
  ASSERT_GE(j["cases"].size(), 9u);
  for (const auto& c : j["cases"]) {
    const int nx = static_cast<int>(c["E"].size()), nw = static_cast<int>(c["E"][0].size());
    const int nh = static_cast<int>(c["a"].size());
    MatX E(nx, nw);
    VecX a(nh), g(nx);
    for (int r = 0; r < nx; ++r)
      for (int k = 0; k < nw; ++k) E(r, k) = c["E"][r][k].get<double>();
    for (int k = 0; k < nh; ++k) a[k] = c["a"][k].get<double>();
    for (int k = 0; k < nx; ++k) g[k] = c["g"][k].get<double>();
    const MatX Ep = E.transpose() * (E * E.transpose()).inverse();
    const double ref = c["optimum"].get<double>();
    EXPECT_NEAR(InnerGamma(Ep, g, a), ref, 1e-8 * ref) << nx << "x" << nw;
  }
}

}  // namespace
}  // namespace rcvs::funnel
