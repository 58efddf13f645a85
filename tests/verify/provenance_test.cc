// verify from first principles (docs/verify.md § Provenance): a funnel.json whose recorded
// constants disagree with the scenario and the upstream artifacts is rejected, naming what
// disagrees; a missing key is an InputError naming it.  On the small fixed-gain certificate of
// provenance_certificate.h.
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <sstream>

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/io.h"
#include "funnel/certificate.h"
#include "funnel/gamma_iteration.h"
#include "guidance/nominal.h"
#include "sdp/solver.h"
#include "verify/provenance.h"
#include "verify/provenance_certificate.h"

namespace rcvs::verify {
namespace {

using testing::Errors;
using testing::ProvenanceCertificate;
using testing::ProvenanceSmall;
using testing::SmallScenario;

// Reads `j` back for the problem of `s` and `errors` (what `rcvs verify` does) and checks it.
ProvenanceCheck Check(const Scenario& s, const errormodel::ErrorProfile& errors, const nlohmann::json& j) {
  const funnel::FunnelProblem p(s, ProvenanceSmall().nominal, errors, funnel::NonlinearityChannel::kDirect, funnel::GainSource::kTracking);
  const funnel::QProblemSolution sol = funnel::FunnelSolutionFromJson(p, j, "funnel.json");
  const funnel::FunnelBounds bounds = funnel::FunnelBoundsFromJson(p, j, "funnel.json");
  return CheckFunnelProvenance(p, sol, bounds, j, *sdp::MakeSdpaBackend(), {});
}

// A ProvenanceCheck's or an ExportCheck's mismatches: one starts with `what`; all of them.
template <class Check>
bool Names(const Check& c, const std::string& what) {
  for (const auto& m : c.mismatches)
    if (m.rfind(what, 0) == 0) return true;
  return false;
}

template <class Check>
std::string All(const Check& c) {
  std::string s;
  for (const auto& m : c.mismatches) s += m + "\n";
  return s;
}

TEST(Provenance, TheSynthesisedFileAgreesToRounding) {
  const auto& c = ProvenanceSmall();
  const ProvenanceCheck r = Check(c.s, Errors(c.s, c.nominal), c.funnel);
  EXPECT_TRUE(r.holds) << All(r);
  EXPECT_GE(r.compared, 157);  // 6 nodes, 5 intervals, 3 channels, 5 settings
  EXPECT_LT(r.max_relative_deviation, 1e-12);
  EXPECT_LE(r.bound_outside_qmax, 1e-9);
}

TEST(Provenance, AnEditedConstantIsNamed) {
  const auto& c = ProvenanceSmall();
  nlohmann::json j = c.funnel;
  j["nodes"][3]["s_q"] = j["nodes"][3]["s_q"].get<double>() * 1.01;
  j["nodes"][2]["error_channels"]["line_of_sight"]["R"] = j["nodes"][2]["error_channels"]["line_of_sight"]["R"].get<double>() * 1.001;
  const ProvenanceCheck r = Check(c.s, Errors(c.s, c.nominal), j);
  EXPECT_FALSE(r.holds);
  EXPECT_TRUE(Names(r, "nodes[3].s_q")) << All(r);
  EXPECT_TRUE(Names(r, "nodes[2].error_channels.line_of_sight.R")) << All(r);
  EXPECT_EQ(r.mismatches.size(), 2u) << All(r);
}

// γ is recomputed (docs/theory.md § Rigorous γ), not read: a lowered γ is named, and alone.
TEST(Provenance, AnEditedGammaIsNamed) {
  const auto& c = ProvenanceSmall();
  nlohmann::json j = c.funnel;
  j["nodes"][1]["gamma"] = j["nodes"][1]["gamma"].get<double>() * 0.9;
  const ProvenanceCheck r = Check(c.s, Errors(c.s, c.nominal), j);
  EXPECT_FALSE(r.holds);
  EXPECT_TRUE(Names(r, "nodes[1].gamma (rigorous remainder bound)")) << All(r);
  EXPECT_EQ(r.mismatches.size(), 1u) << All(r);
}

// The sampled-data hold's widened bound (docs/theory.md § Sampled-data feedback) is recomputed,
// not read: an edited scalar bound and an edited channel bound are each named, and alone.
TEST(Provenance, AnEditedHoldBoundIsNamed) {
  const auto& c = ProvenanceSmall();
  ASSERT_GT(c.funnel["control_period_s"].get<double>(), 0.0);
  nlohmann::json j = c.funnel;
  j["nodes"][2]["hold"]["s"] = j["nodes"][2]["hold"]["s"].get<double>() * 0.9;
  j["nodes"][4]["error_channels"]["rate"]["l_held"] = j["nodes"][4]["error_channels"]["rate"]["l_held"].get<double>() * 0.9;
  const ProvenanceCheck r = Check(c.s, Errors(c.s, c.nominal), j);
  EXPECT_FALSE(r.holds);
  EXPECT_TRUE(Names(r, "nodes[2].hold.s")) << All(r);
  EXPECT_TRUE(Names(r, "nodes[4].error_channels.rate.l_held")) << All(r);
  EXPECT_EQ(r.mismatches.size(), 2u) << All(r);
  // A funnel synthesised for another period disagrees with the scenario's.
  Scenario longer = c.s;
  longer.synthesis.control_period_s = 0.4;
  const ProvenanceCheck p = Check(longer, Errors(c.s, c.nominal), c.funnel);
  EXPECT_FALSE(p.holds);
  EXPECT_TRUE(Names(p, "nodes[0].hold.h (the measurement age: synthesis.control_period_s")) << All(p);
}

// The funnel was synthesised with another error model than the one verification loads: the
// profile's own numbers and everything derived from them disagree.
TEST(Provenance, AStaleErrorModelIsNamed) {
  const auto& c = ProvenanceSmall();
  const ProvenanceCheck r = Check(c.s, Errors(c.s, c.nominal, 1.5), c.funnel);
  EXPECT_FALSE(r.holds);
  EXPECT_TRUE(Names(r, "nodes[0].error_channels.line_of_sight.l (error profile)")) << All(r);
  EXPECT_TRUE(Names(r, "nodes[0].error_channels.line_of_sight.R")) << All(r);
}

TEST(Provenance, AChangedSettingIsNamed) {
  const auto& c = ProvenanceSmall();
  Scenario s = c.s;
  s.synthesis.decay_rate_per_s *= 2.0;
  const ProvenanceCheck r = Check(s, Errors(s, c.nominal), c.funnel);
  EXPECT_FALSE(r.holds);
  EXPECT_TRUE(Names(r, "lambda_V (synthesis.decay_rate_per_s)")) << All(r);
  Scenario u = c.s;
  u.constraints.u_max_Nm = 2.5;  // R_max and the error's torque share follow
  const ProvenanceCheck ru = Check(u, Errors(u, c.nominal), c.funnel);
  EXPECT_TRUE(Names(ru, "nodes[0].R_max")) << All(ru);
}

// A bound's own margin (synthesis.margin_*): the file records them; a file whose record differs
// from the scenario's, or that was synthesised without the margin verification is asked to use,
// is named — the margin record and the constants it scales.
TEST(Provenance, AnEditedOrMissingBoundMarginIsNamed) {
  const auto& c = ProvenanceSmall();
  ASSERT_TRUE(c.funnel.contains("bound_margins"));
  EXPECT_EQ(c.funnel["bound_margins"]["roll"].get<double>(), 1.0);
  nlohmann::json j = c.funnel;
  j["bound_margins"]["roll"] = 1.3;
  const ProvenanceCheck r = Check(c.s, Errors(c.s, c.nominal), j);
  EXPECT_FALSE(r.holds);
  EXPECT_TRUE(Names(r, "bound_margins.roll (synthesis.margin_roll)")) << All(r);
  EXPECT_EQ(r.mismatches.size(), 1u) << All(r);
  // Verified with a roll margin the file was not synthesised with: the record and the held
  // roll bounds disagree.
  Scenario s = c.s;
  s.synthesis.margin_roll = 1.3;
  const ProvenanceCheck rs = Check(s, Errors(s, c.nominal), c.funnel);
  EXPECT_FALSE(rs.holds);
  EXPECT_TRUE(Names(rs, "bound_margins.roll (synthesis.margin_roll)")) << All(rs);
  EXPECT_TRUE(Names(rs, "nodes[0].error_channels.roll.s_held")) << All(rs);
  nlohmann::json bad = c.funnel;
  bad["bound_margins"]["rate"] = 0.5;
  EXPECT_THROW(Check(c.s, Errors(c.s, c.nominal), bad), InputError);
}

// The real world the funnel was proved for ([uncertainty], docs/theory.md § The real world in the
// proof): an edited setting in the file, a file without the record (proved for none), and a
// scenario verifying with a longer latency are each named; the latency also moves the hold.
TEST(Provenance, AnEditedOrMissingUncertaintyIsNamed) {
  const auto& c = ProvenanceSmall();
  ASSERT_TRUE(c.funnel.contains("uncertainty"));
  EXPECT_EQ(c.funnel["uncertainty"]["latency_s"].get<double>(), c.s.uncertainty.latency_s);
  nlohmann::json j = c.funnel;
  j["uncertainty"]["latency_s"] = 0.03;
  const ProvenanceCheck r = Check(c.s, Errors(c.s, c.nominal), j);
  EXPECT_FALSE(r.holds);
  EXPECT_TRUE(Names(r, "uncertainty.latency_s")) << All(r);
  nlohmann::json none = c.funnel;
  none.erase("uncertainty");
  const ProvenanceCheck rn = Check(c.s, Errors(c.s, c.nominal), none);
  EXPECT_FALSE(rn.holds);
  EXPECT_TRUE(Names(rn, "uncertainty.torque_residual_Nm")) << All(rn);
  Scenario s = c.s;
  s.uncertainty.latency_s = 0.03;
  const ProvenanceCheck rs = Check(s, Errors(s, c.nominal), c.funnel);
  EXPECT_FALSE(rs.holds);
  EXPECT_TRUE(Names(rs, "uncertainty.latency_s")) << All(rs);
  EXPECT_TRUE(Names(rs, "nodes[0].hold.h (the measurement age: synthesis.control_period_s, uncertainty.dropped_frames, uncertainty.latency_s)"))
      << All(rs);
  nlohmann::json bad = c.funnel;
  bad["uncertainty"]["dropped_frames"] = 1.5;
  EXPECT_THROW(Check(c.s, Errors(c.s, c.nominal), bad), InputError);
}

// A bound outside the feasible set Q_max of Eq. 38 (re-solved) fails even if every constant is
// made consistent with it.
TEST(Provenance, ABoundOutsideQmaxFails) {
  const auto& c = ProvenanceSmall();
  nlohmann::json j = c.funnel;
  const auto& q = j["nodes"][2]["Q_max"];
  nlohmann::json grown = q;
  for (auto& row : grown)
    for (auto& v : row) v = v.get<double>() * 1.05;
  j["nodes"][2]["Q_bound"] = grown;
  const ProvenanceCheck r = Check(c.s, Errors(c.s, c.nominal), j);
  EXPECT_FALSE(r.holds);
  EXPECT_GT(r.bound_outside_qmax, 0.04);
  EXPECT_LT(r.bound_outside_qmax, 0.06);
}

TEST(Provenance, AMissingKeyIsAnInputErrorNamingIt) {
  const auto& c = ProvenanceSmall();
  const funnel::FunnelProblem p(c.s, c.nominal, Errors(c.s, c.nominal), funnel::NonlinearityChannel::kDirect, funnel::GainSource::kTracking);
  auto expect_named = [&](nlohmann::json j, const std::string& what, bool bounds) {
    try {
      if (bounds) {
        funnel::FunnelBoundsFromJson(p, j, "f.json");
      } else {
        funnel::FunnelSolutionFromJson(p, j, "f.json");
      }
      ADD_FAILURE() << "no error for " << what;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  nlohmann::json j = c.funnel;
  j["nodes"][5].erase("Y");
  expect_named(j, "f.json: nodes[5].Y: missing", false);
  j = c.funnel;
  j["nodes"][1]["error_channels"].erase("rate");
  expect_named(j, "f.json: nodes[1].error_channels.rate: missing", false);
  j = c.funnel;
  j["nodes"][4]["tau"] = "0.5";
  expect_named(j, "f.json: nodes[4].tau: not a number", false);
  j = c.funnel;
  j["nodes"][1].erase("Q_bound");
  expect_named(j, "f.json: nodes[1].Q_bound: missing", true);
}

// ---- The exported controller (docs/verify.md § The exported controller) -----------------------

// A run directory holding the fixture's funnel.json, gains.csv and gains.json, each possibly
// edited; CheckExportedController on it.
ExportCheck CheckExport(const nlohmann::json& funnel, const std::string& gains_csv, const nlohmann::json& gains) {
  const ProvenanceCertificate& c = ProvenanceSmall();
  const std::filesystem::path dir = std::filesystem::temp_directory_path() /
                                    ("rcvs_export_" + std::to_string(::getpid()) + "_" +
                                     ::testing::UnitTest::GetInstance()->current_test_info()->name());
  std::filesystem::create_directories(dir);
  WriteFileAtomic(dir / "gains.csv", gains_csv);
  WriteFileAtomic(dir / "gains.json", gains.dump(1) + "\n");
  const funnel::FunnelCertificate cert =
      funnel::FunnelCertificateFromJson(c.s, c.nominal, Errors(c.s, c.nominal), funnel, "funnel.json");
  ExportCheck out = CheckExportedController(*cert.problem, funnel, c.nominal, dir);
  std::filesystem::remove_all(dir);
  return out;
}

// Row `row` (1-based, after the header), column `name` of a CSV text, multiplied by `factor`.
std::string ScaleCsvCell(const std::string& text, int row, const std::string& name, double factor) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  auto split = [](const std::string& l) {
    std::vector<std::string> f;
    std::string cell;
    std::istringstream ls(l);
    while (std::getline(ls, cell, ',')) f.push_back(cell);
    return f;
  };
  const std::vector<std::string> header = split(lines[0]);
  const size_t col = static_cast<size_t>(std::find(header.begin(), header.end(), name) - header.begin());
  std::vector<std::string> cells = split(lines[static_cast<size_t>(row)]);
  cells[col] = FormatFull(std::stod(cells[col]) * factor);
  std::string joined;
  for (size_t i = 0; i < cells.size(); ++i) joined += (i ? "," : "") + cells[i];
  lines[static_cast<size_t>(row)] = joined;
  std::string out;
  for (const auto& l : lines) out += l + "\n";
  return out;
}

TEST(Provenance, TheExportedControllerIsTheOneVerifiedBitForBit) {
  const ProvenanceCertificate& c = ProvenanceSmall();
  const ExportCheck r = CheckExport(c.funnel, c.gains_csv, c.gains);
  EXPECT_TRUE(r.holds) << All(r);
  // 6 nodes: t, σ̄, ω̄, ū, A, B, K, Y in funnel.json, the nominal's table, gains.csv and gains.json.
  EXPECT_GT(r.compared, 6 * (1 + 9 + 36 + 18 + 18) + 3 * 36);
}

// The tampering corpus: each edit of what a consumer reads is named, the verdict fails.
TEST(Provenance, EveryEditOfTheExportedControllerIsNamed) {
  const ProvenanceCertificate& c = ProvenanceSmall();
  struct Case {
    std::string what, expect;
    nlohmann::json funnel, gains;
    std::string csv;
  };
  std::vector<Case> cases;
  auto add = [&](const std::string& what, const std::string& expect) {
    cases.push_back({what, expect, c.funnel, c.gains, c.gains_csv});
    return &cases.back();
  };
  add("gains.csv K x 0.5", "gains.csv row 2 K_12")->csv = ScaleCsvCell(c.gains_csv, 2, "K_12", 0.5);
  add("gains.csv Q x 1.1", "gains.csv row 4 Q_11")->csv = ScaleCsvCell(c.gains_csv, 4, "Q_11", 1.1);
  {
    Case* k = add("gains.json K x 0.5", "gains.json nodes[2].K_11");
    k->gains["nodes"][2]["K"][0][0] = 0.5 * k->gains["nodes"][2]["K"][0][0].get<double>();
  }
  add("gains.json control_period_s", "gains.json control_period_s")->gains["control_period_s"] = 0.05;
  add("funnel.json control_period_s", "funnel.json control_period_s")->funnel["control_period_s"] = 0.5;
  {
    Case* k = add("funnel.json u_nom x 1.1", "funnel.json nodes[3].u_nom[1]");
    k->funnel["nodes"][3]["u_nom"][1] = 1.1 * k->funnel["nodes"][3]["u_nom"][1].get<double>();
  }
  {
    Case* k = add("funnel.json sigma_nom x 1.1", "funnel.json nodes[3].sigma_nom[0]");
    k->funnel["nodes"][3]["sigma_nom"][0] = 1.1 * k->funnel["nodes"][3]["sigma_nom"][0].get<double>();
  }
  {
    Case* k = add("the fine nominal's u x 1.1", "funnel.json nominal.u_B[7]");
    for (int i = 0; i < 3; ++i) k->funnel["nominal"]["u_B"][7][i] = 1.1 * k->funnel["nominal"]["u_B"][7][i].get<double>();
  }
  add("a node time shifted", "funnel.json nodes[2].t")->funnel["nodes"][2]["t"] = c.funnel["nodes"][2]["t"].get<double>() + 0.01;
  {
    Case* k = add("Y x 0.5 (tracking gain)", "funnel.json nodes[1].Y");
    for (auto& row : k->funnel["nodes"][1]["Y"])
      for (auto& v : row) v = 0.5 * v.get<double>();
  }
  {
    Case* k = add("funnel.json K x 0.5", "funnel.json nodes[2].K_11");
    k->funnel["nodes"][2]["K"][0][0] = 0.5 * k->funnel["nodes"][2]["K"][0][0].get<double>();
  }
  {
    Case* k = add("gains.csv a row short", "gains.csv: 5 rows");
    k->csv = k->csv.substr(0, k->csv.rfind('\n', k->csv.size() - 2) + 1);
  }
  for (const Case& k : cases) {
    const ExportCheck r = CheckExport(k.funnel, k.csv, k.gains);
    EXPECT_FALSE(r.holds) << k.what;
    EXPECT_TRUE(Names(r, k.expect)) << k.what << ": " << All(r);
  }
}

}  // namespace
}  // namespace rcvs::verify