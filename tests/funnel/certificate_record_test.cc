// funnel/certificate.h FunnelRecordFromJson: funnel.json as the report and the run summary read
// it, every failure named by file and field.
#include <cmath>
#include <functional>
#include <string>

#include <gtest/gtest.h>

#include "core/error.h"
#include "funnel/certificate.h"

namespace rcvs::funnel {
namespace {

using nlohmann::json;

json Matrix(int rows, int cols, double diagonal) {
  json m = json::array();
  for (int i = 0; i < rows; ++i) {
    json r = json::array();
    for (int c = 0; c < cols; ++c) r.push_back(i == c ? diagonal : 0.0);
    m.push_back(r);
  }
  return m;
}

json GoodFunnelJson() {
  json nodes = json::array();
  for (double t : {0.0, 10.0}) {
    nodes.push_back({{"t", t}, {"Q", Matrix(6, 6, 1e-4)}, {"Q_max", Matrix(6, 6, 1e-2)}, {"Y", Matrix(3, 6, 0.0)},
                     {"R_max", Matrix(3, 3, 1.0)}, {"s", 0.1}, {"l", 0.01}, {"gamma", 0.0}});
  }
  json history = json::array();
  history.push_back({{"iteration", 0}, {"kappa", 0.9}, {"kappa_original", 0.5}, {"gamma_max", 0.0}, {"status", "kSolved"},
                     {"note", "mu = 0.050000"}, {"mu", 0.05}});
  history.push_back({{"iteration", 1}, {"kappa", 0.95}, {"kappa_original", 0.6}, {"gamma_max", 0.01}, {"status", "kSolved"}});
  return {{"format", "rcvs.funnel/1"}, {"converged", true}, {"message", "converged"}, {"error_model", "synthetic"},
          {"safe_set_radius", 1.0}, {"mu", 0.05}, {"lambda_V", 0.1}, {"k_bar", 2.0}, {"kappa_history", history},
          {"solver", {{"total_seconds", 1.5}}}, {"nodes", nodes}};
}

std::string InputErrorOf(const json& j, bool allow_infeasible = false) {
  try {
    FunnelRecordFromJson(j, "runs/x/funnel.json", allow_infeasible);
  } catch (const InputError& e) {
    return e.what();
  }
  return "no InputError";
}

TEST(FunnelRecord, ReadsTheNodesAndATypedMuPerCandidate) {
  const FunnelRecord f = FunnelRecordFromJson(GoodFunnelJson(), "runs/x/funnel.json");
  ASSERT_EQ(f.t.size(), 2u);
  EXPECT_NEAR(f.EntryVolume(), 1e-4, 1e-18);
  ASSERT_EQ(f.history.size(), 2u);
  EXPECT_EQ(f.history[0].mu, 0.05);  // the record that opens the μ candidate
  EXPECT_TRUE(std::isnan(f.history[1].mu));
  EXPECT_EQ(f.history[1].status, sdp::SolveStatus::kSolved);
}

TEST(FunnelRecord, FilesBeforeTheTypedMuTakeItFromTheMuSearch) {
  // The γ-iteration tries the solved candidates in decreasing log det Q0: 0.2, then 0.1.
  json j = GoodFunnelJson();
  json history = json::array();
  for (int it : {0, 1, 0, 1}) {
    history.push_back({{"iteration", it}, {"kappa", 0.9}, {"kappa_original", 0.5}, {"gamma_max", 0.0}, {"status", "kSolved"}});
  }
  j["kappa_history"] = history;
  j["mu_search"] = {{{"mu", 0.05}, {"status", "kSolvedInaccurate"}, {"log_det_Q0_scaled", -9.0}},
                    {{"mu", 0.1}, {"status", "kSolvedInaccurate"}, {"log_det_Q0_scaled", -5.9}},
                    {{"mu", 0.2}, {"status", "kSolvedInaccurate"}, {"log_det_Q0_scaled", -4.7}},
                    {{"mu", 0.4}, {"status", "kInfeasible"}, {"log_det_Q0_scaled", 0.0}}};
  const FunnelRecord f = FunnelRecordFromJson(j, "old/funnel.json");
  EXPECT_EQ(f.history[0].mu, 0.2);
  EXPECT_TRUE(std::isnan(f.history[1].mu));
  EXPECT_EQ(f.history[2].mu, 0.1);
  EXPECT_TRUE(std::isnan(f.history[3].mu));
}

TEST(FunnelRecord, NamesAMissingOrMistypedField) {
  json j = GoodFunnelJson();
  j["nodes"][1].erase("Y");
  EXPECT_EQ(InputErrorOf(j), "runs/x/funnel.json: nodes[1].Y: missing");
  j = GoodFunnelJson();
  j["mu"] = "fast";
  EXPECT_EQ(InputErrorOf(j), "runs/x/funnel.json: mu: not a number");
  j = GoodFunnelJson();
  j["kappa_history"][1]["kappa"] = nullptr;
  EXPECT_EQ(InputErrorOf(j), "runs/x/funnel.json: kappa_history[1].kappa: not a number");
  j = GoodFunnelJson();
  j["nodes"][0]["Q"][2][2] = -1.0;
  EXPECT_EQ(InputErrorOf(j), "runs/x/funnel.json: nodes[0].Q: not positive definite");
  j = GoodFunnelJson();
  j["nodes"][1]["t"] = 0.0;
  EXPECT_EQ(InputErrorOf(j), "runs/x/funnel.json: nodes[1].t: node times must increase");
  j = GoodFunnelJson();
  j["format"] = "rcvs.funnel/2";
  EXPECT_EQ(InputErrorOf(j).rfind("runs/x/funnel.json: format is \"rcvs.funnel/2\", expected \"rcvs.funnel/1\"", 0), 0u);
  j = GoodFunnelJson();
  j["kappa_history"][0]["status"] = "pdOPT";  // SDPA's own phase name, not a solver status
  EXPECT_EQ(InputErrorOf(j).rfind("runs/x/funnel.json: kappa_history[0].status: 'pdOPT' is not a solver status (", 0), 0u)
      << InputErrorOf(j);
}

TEST(FunnelRecord, AcceptsAnInfeasibleBaselineOnlyWhenAllowed) {
  const json fail = {{"format", "rcvs.funnel/1"}, {"converged", false}, {"message", "infeasible"}, {"error_model", "synthetic"},
                     {"uniform_s", 0.2}, {"uniform_l", 0.03}, {"nodes", json::array()}};
  const FunnelRecord u = FunnelRecordFromJson(fail, "funnel_uniform.json", /*allow_infeasible=*/true);
  EXPECT_FALSE(u.HasNodes());
  EXPECT_EQ(u.uniform_s, 0.2);
  EXPECT_EQ(InputErrorOf(fail), "runs/x/funnel.json: safe_set_radius: missing");
}

}  // namespace
}  // namespace rcvs::funnel
