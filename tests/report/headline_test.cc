// The report's headline table (src/report/headline.cc) on hand-built artifacts, without gnuplot or a
// run: a value an artifact does not record reads "not recorded", a uniform baseline that found no
// funnel "infeasible", and no cell holds a "?".
#include <algorithm>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "core/log.h"
#include "core/scenario.h"
#include "report/internal/artifacts.h"
#include "report/internal/headline.h"

namespace {

using rcvs::report::internal::HtmlRow;
using rcvs::report::internal::json;
using rcvs::report::internal::ReportInputs;

/// A two-node funnel on [0, 1] s with Q = I and no feedback, and a uniform baseline that found no
/// funnel; verify.json with one dense-check condition and no Monte Carlo campaign.
ReportInputs MinimalInputs() {
  ReportInputs in;
  for (double t : {0.0, 1.0}) {
    rcvs::guidance::NominalSample s;
    s.t = t;
    s.u_B = rcvs::Vec3(0.1, -0.2, 0.05);
    in.nominal.samples.push_back(s);
    in.funnel.t.push_back(t);
    in.funnel.Q.push_back(rcvs::Mat6::Identity());
    in.funnel.Q_max.push_back(rcvs::Mat6::Identity());
    in.funnel.Y.push_back(rcvs::MatX::Zero(3, 6));
    in.funnel.R_max.push_back(rcvs::Mat3::Identity());
    for (auto* v : {&in.funnel.s, &in.funnel.l, &in.funnel.gamma}) v->push_back(0.1);
  }
  in.funnel.converged = true;
  rcvs::funnel::IterationRecord last;
  last.kappa = 0.9;
  last.kappa_original = 0.5;
  in.funnel.history = {last};
  in.uniform.converged = false;  // no nodes: infeasible
  in.verify.certified = true;
  in.verify.dense_check.holds = true;
  in.verify.dense_check.points = 4;
  rcvs::verify::ConditionCheck unnamed;
  unnamed.worst = 0.5;
  in.verify.dense_check.conditions = {unnamed};
  in.gains.num_nodes = 2;
  return in;
}

/// The table of `in`, and each `expected` {label, value} checked against its row.
std::vector<HtmlRow> ExpectRows(const ReportInputs& in, const std::vector<std::pair<std::string, std::string>>& expected) {
  const rcvs::Stopwatch clock;
  const std::vector<HtmlRow> rows = rcvs::report::internal::HeadlineTable(rcvs::DefaultScenario(), in, clock);
  for (const auto& [label, value] : expected) {
    const auto it = std::find_if(rows.begin(), rows.end(), [&](const HtmlRow& r) { return r.label == label; });
    if (it == rows.end()) {
      ADD_FAILURE() << "no row '" << label << "'";
    } else {
      EXPECT_EQ(it->value, value) << label;
    }
  }
  return rows;
}

TEST(HeadlineTable, SaysNotRecordedOrInfeasibleInsteadOfAQuestionMark) {
  const auto rows = ExpectRows(MinimalInputs(),
                               {{"synthesis message", "not recorded"},
                                {"error model", "not recorded (no error_model.json)"},
                                {"dense certificate check", "holds on 4 points; smallest margin 0.5 (name not recorded)"},
                                {"entry volume ratio vs uniform baseline", "uniform baseline infeasible"},
                                {"synthesis time (state-dependent / uniform)", "not recorded / infeasible"},
                                {"controller export", "format not recorded, 2 nodes"}});
  for (const auto& r : rows) EXPECT_EQ(r.value.find('?'), std::string::npos) << r.label << ": " << r.value;
}

TEST(HeadlineTable, PrintsTheRecordedValuesAndADenseCheckWithoutConditions) {
  ReportInputs in = MinimalInputs();
  in.funnel.message = "converged in 1 iterations";
  in.funnel.error_model = "learned";
  in.funnel.solver = {{"total_seconds", 12.34}};
  in.gains.format = "rcvs.gains/1";
  in.verify.dense_check.conditions.clear();
  ExpectRows(in, {{"synthesis message", "converged in 1 iterations"},
                  {"error model", "learned (no error_model.json)"},
                  {"dense certificate check", "holds on 4 points; no conditions recorded"},
                  {"synthesis time (state-dependent / uniform)", "12.3 s / infeasible"},
                  {"controller export", "rcvs.gains/1, 2 nodes"},
                  {"κ (vs contracted bound / vs original Q_max)", "0.9000 / 0.5000"}});
}

}  // namespace
