// funnel/certificate.h FunnelRecordFromJson: funnel.json as the report and the run summary read
// it, every failure named by file and field.
#include <cmath>
#include <functional>
#include <string>
#include <utility>
#include <vector>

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

json Vector(int n, double v) { return json(std::vector<double>(n, v)); }

// A kappa_history record with every field FunnelToJson writes.
json HistoryRecord(int iteration, double kappa, double kappa_original, double gamma_max) {
  return {{"iteration", iteration}, {"kappa", kappa}, {"kappa_original", kappa_original}, {"gamma_max", gamma_max},
          {"gamma", {gamma_max}}, {"gamma_sampled", json::array()}, {"log_det_Q0_scaled", -3.0}, {"status", "kSolved"},
          {"qproblem_seconds", 0.5}, {"mproblem_seconds", 0.25}, {"solver_iterations", 20}, {"note", ""}};
}

// A two-node funnel.json with every field FunnelToJson writes (an LMI gain).
json GoodFunnelJson() {
  json nodes = json::array();
  for (double t : {0.0, 10.0}) {
    json hold = json::object();
    for (const char* k : {"h", "a_sigma", "a_omega", "g_sigma", "g_omega", "defect", "a_cl", "b", "c0", "phi", "c1", "p", "q",
                          "p_sigma", "q_sigma", "p_omega", "q_omega", "s", "l"}) {
      hold[k] = 0.1;
    }
    json node = {{"t", t}, {"sigma_nom", Vector(3, 0.0)}, {"omega_nom", Vector(3, 0.0)}, {"u_nom", Vector(3, 0.0)},
                 {"A", Matrix(6, 6, 0.0)}, {"B", Matrix(6, 3, 1.0)}, {"Q", Matrix(6, 6, 1e-4)}, {"Y", Matrix(3, 6, 0.0)},
                 {"K", Matrix(3, 6, 0.0)}, {"Q_max", Matrix(6, 6, 1e-2)}, {"Q_bound", Matrix(6, 6, 1e-2)},
                 {"R_max", Matrix(3, 3, 1.0)}, {"hold", hold}};
    for (const char* k : {"gamma", "gamma_e", "s", "l", "tau", "tau_e", "alpha", "lambda", "eps", "beta", "beta_interval",
                          "q_lo", "nu", "s_q", "R", "offset", "defect_multiplier", "defect_bound"}) {
      node[k] = 0.01;
    }
    node["gamma"] = 0.0;
    node["s"] = 0.1;
    nodes.push_back(node);
  }
  json history = json::array();
  history.push_back(HistoryRecord(0, 0.9, 0.5, 0.0));
  history.back()["note"] = "mu = 0.050000";
  history.back()["mu"] = 0.05;
  history.push_back(HistoryRecord(1, 0.95, 0.6, 0.01));
  json nominal = {{"t", {0.0, 5.0, 10.0}}, {"sigma_BN", json::array()}, {"omega_BN_B", json::array()}, {"u_B", json::array()}};
  for (int i = 0; i < 3; ++i) {
    for (const char* k : {"sigma_BN", "omega_BN_B", "u_B"}) nominal[k].push_back(Vector(3, 0.0));
  }
  return {{"format", "rcvs.funnel/3"}, {"coordinates", "physical and scaled"}, {"inertia", Matrix(3, 3, 10.0)},
          {"scaling", Vector(6, 1.0)}, {"control_scaling", Vector(3, 1.0)}, {"C_mu", Matrix(6, 6, 1.0)},
          {"nonlinearity_channel", "full"}, {"gain_schedule", "lmi"}, {"terminal_pointing_deg", 5.0},
          {"E", Matrix(6, 3, 1.0)}, {"F", Matrix(3, 6, 1.0)}, {"G", Matrix(6, 6, 1.0)}, {"G_tilde", Matrix(6, 6, 1.0)},
          {"eps_setting", 0.1}, {"control_period_s", 0.2}, {"channel_search", json::array()},
          {"converged", true}, {"message", "converged"}, {"error_model", "synthetic"},
          {"safe_set_radius", 1.0}, {"mu", 0.05}, {"formulation", "paper"}, {"offset_budget", 0.0},
          {"error_margin", 1.0}, {"entry_fraction", 1.0}, {"lambda_V", 0.1}, {"k_bar", 2.0}, {"kappa_history", history},
          {"solver", {{"name", "sdpa"}, {"status", "kSolved"}, {"phase", "pdOPT"}, {"iterations", 20}, {"solve_time_s", 0.5},
                      {"gap", nullptr}, {"max_violation", 1e-9}, {"total_seconds", 1.5}}},
          {"nominal", nominal}, {"nodes", nodes}};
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
    history.push_back(HistoryRecord(it, 0.9, 0.5, 0.0));
    history.back().erase("note");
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
  j["format"] = "rcvs.funnel/2";  // the format before the control condition was per axis
  EXPECT_EQ(InputErrorOf(j).rfind("runs/x/funnel.json: format is \"rcvs.funnel/2\", expected \"rcvs.funnel/3\"", 0), 0u);
  j = GoodFunnelJson();
  j["kappa_history"][0]["status"] = "pdOPT";  // SDPA's own phase name, not a solver status
  EXPECT_EQ(InputErrorOf(j).rfind("runs/x/funnel.json: kappa_history[0].status: 'pdOPT' is not a solver status (", 0), 0u)
      << InputErrorOf(j);
}

// Every field is type-checked, also those no consumer of FunnelRecord reads (verification, the
// Python Funnel and the report read the same file through CheckFunnelJson).
TEST(FunnelRecord, NamesAMistypedFieldNoConsumerReads) {
  const std::vector<std::pair<std::function<void(json&)>, std::string>> cases = {
      {[](json& j) { j = json::array(); }, "runs/x/funnel.json: format: missing (the file is an array, not an object)"},
      {[](json& j) { j = "funnel"; }, "runs/x/funnel.json: format: missing (the file is a string, not an object)"},
      {[](json& j) { j["nodes"][1]["t"] = "6.0"; }, "runs/x/funnel.json: nodes[1].t: not a number"},
      {[](json& j) { j["converged"] = "yes"; }, "runs/x/funnel.json: converged: not true/false"},
      {[](json& j) { j["control_period_s"] = "fast"; }, "runs/x/funnel.json: control_period_s: not a number"},
      {[](json& j) { j["nodes"][1]["u_nom"] = "x"; }, "runs/x/funnel.json: nodes[1].u_nom: not an array"},
      {[](json& j) { j["nodes"][0]["u_nom"] = {1.0, 2.0}; }, "runs/x/funnel.json: nodes[0].u_nom: expected 3 numbers"},
      {[](json& j) { j["nodes"][0]["hold"].erase("c1"); }, "runs/x/funnel.json: nodes[0].hold.c1: missing"},
      {[](json& j) { j["nodes"][1]["K"][2] = {0.0}; }, "runs/x/funnel.json: nodes[1].K: row 2 must have 6 numbers"},
      {[](json& j) { j["nominal"]["t"].erase(0); }, "runs/x/funnel.json: nominal.t: 2 entries, nominal.sigma_BN has 3"},
      {[](json& j) { j["nominal"]["u_B"][1] = {0.0, "x", 0.0}; }, "runs/x/funnel.json: nominal.u_B[1]: expected 3 numbers"},
      {[](json& j) { j["solver"]["iterations"] = 2.5; }, "runs/x/funnel.json: solver.iterations: not an integer"},
      {[](json& j) { j["kappa_history"][1]["solver_iterations"] = "20"; },
       "runs/x/funnel.json: kappa_history[1].solver_iterations: not an integer"},
      {[](json& j) { j["gain_schedule"] = 3; }, "runs/x/funnel.json: gain_schedule: not a string"},
      {[](json& j) { j["kappa_history"][0]["gamma"] = {"x"}; }, "runs/x/funnel.json: kappa_history[0].gamma[0]: not a number"},
      {[](json& j) { j["E"][0] = {1.0}; }, "runs/x/funnel.json: E: row 0 must have 3 numbers"},
  };
  for (const auto& [edit, expected] : cases) {
    json j = GoodFunnelJson();
    edit(j);
    EXPECT_EQ(InputErrorOf(j), expected);
  }
}

TEST(FunnelRecord, TheFailureRecordIsReadAsAnInfeasibleBaseline) {
  const json fail = FunnelFailureToJson("infeasible", "synthetic", 0.2, 0.03);
  const FunnelRecord u = FunnelRecordFromJson(json::parse(fail.dump(1)), "funnel_uniform.json", /*allow_infeasible=*/true);
  EXPECT_FALSE(u.converged);
  EXPECT_FALSE(u.HasNodes());
  EXPECT_EQ(u.message, "infeasible");
  EXPECT_EQ(u.error_model, "synthetic");
  EXPECT_EQ(u.uniform_s, 0.2);
  EXPECT_EQ(u.uniform_l, 0.03);
  EXPECT_EQ(fail.dump(1), json({{"format", "rcvs.funnel/3"}, {"converged", false}, {"message", "infeasible"},
                                {"error_model", "synthetic"}, {"uniform_s", 0.2}, {"uniform_l", 0.03},
                                {"nodes", json::array()}}).dump(1));
}

TEST(FunnelRecord, AcceptsAnInfeasibleBaselineOnlyWhenAllowed) {
  const json fail = {{"format", "rcvs.funnel/3"}, {"converged", false}, {"message", "infeasible"}, {"error_model", "synthetic"},
                     {"uniform_s", 0.2}, {"uniform_l", 0.03}, {"nodes", json::array()}};
  const FunnelRecord u = FunnelRecordFromJson(fail, "funnel_uniform.json", /*allow_infeasible=*/true);
  EXPECT_FALSE(u.HasNodes());
  EXPECT_EQ(u.uniform_s, 0.2);
  EXPECT_EQ(InputErrorOf(fail), "runs/x/funnel.json: safe_set_radius: missing");
}

}  // namespace
}  // namespace rcvs::funnel
