// The design search of docs/funnel.md § Design search: it runs only when the synthesis fails on
// the torque budget, changes only its freedoms (the two tracking bandwidths, together) inside
// their declared ranges, keeps a certificate that passes the dense check, records what it chose
// so that verification rebuilds the same problem, and says "no" with the binding limit.
#include "funnel/design_search.h"

#include <optional>

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/scenario.h"
#include "errormodel/error_profile.h"
#include "funnel/certificate.h"
#include "guidance/nominal.h"
#include "sdp/solver.h"
#include "verify/verify.h"

namespace rcvs::funnel {
namespace {

// Twice the default inertia at the default torque, the tracking gain, the synthetic profile, a
// coarse grid: at the given bandwidths the error's torque alone exceeds the room.
Scenario HeavyBody() {
  Scenario s = DefaultScenario();
  s.ego.inertia_kg_m2 = Mat3::Identity() * 1800.0;
  s.horizon.nodes = 11;
  s.synthesis.samples_per_interval = 300;
  s.synthesis.nonlinearity_channel = NonlinearityChannel::kDirect;
  s.synthesis.gain_schedule = GainSource::kTracking;
  return s;
}

struct SearchRun {
  Scenario s;
  guidance::NominalTrajectory nominal;
  errormodel::ErrorProfile errors;
  DesignSearchResult r;
  std::optional<FunnelProblem> p;
};

SearchRun Search(const Scenario& s) {
  SearchRun run{s, guidance::SimulateNominal(s), {}, {}, {}};
  run.errors = errormodel::SyntheticErrorProfile(s, run.nominal);
  const auto sdpa = sdp::MakeSdpaBackend();
  GammaIterationOptions o;
  o.threads = 2;
  run.r = SynthesizeWithDesignSearch(s, run.nominal, run.errors, *sdpa, o, &run.p);
  return run;
}

TEST(DesignSearch, ChangesOnlyItsFreedomsInTheirRangesAndKeepsACertificate) {
  Scenario s = HeavyBody();
  s.synthesis.design_max_syntheses = 2;  // 0.7, then the floor 0.4 (docs/funnel.md § Design search)
  const SearchRun run = Search(s);
  const DesignSearchResult& r = run.r;
  ASSERT_GE(r.attempts.size(), 2u);
  EXPECT_FALSE(r.attempts.front().converged);
  EXPECT_TRUE(r.attempts.front().torque_bound) << r.attempts.front().message;
  EXPECT_TRUE(r.searched);
  EXPECT_LE(static_cast<int>(r.attempts.size()), 1 + s.synthesis.design_max_syntheses);
  const double fmin = s.synthesis.design_min_bandwidth_fraction;
  for (const DesignAttempt& a : r.attempts) {
    EXPECT_GE(a.bandwidth_fraction, fmin - 1e-12);
    EXPECT_LE(a.bandwidth_fraction, 1.0);
    EXPECT_NEAR(a.tracking_bandwidth_rad_s, a.bandwidth_fraction * s.synthesis.tracking_bandwidth_rad_s, 1e-15);
    EXPECT_NEAR(a.tracking_roll_bandwidth_rad_s, a.bandwidth_fraction * s.synthesis.tracking_roll_bandwidth_rad_s, 1e-15);
  }
  ASSERT_TRUE(r.synthesis.converged) << r.verdict << "\n" << r.synthesis.message;
  // The kept scenario is the given one but for the chosen freedoms, each inside its range.
  const std::vector<DesignFreedom> freedoms = DesignFreedoms(s);
  ASSERT_EQ(r.chosen.size(), freedoms.size());
  for (size_t i = 0; i < freedoms.size(); ++i) {
    EXPECT_EQ(r.chosen[i].first, freedoms[i].field);
    EXPECT_GE(r.chosen[i].second, freedoms[i].lo);
    EXPECT_LE(r.chosen[i].second, freedoms[i].hi);
  }
  Scenario back = r.scenario;
  back.synthesis.tracking_bandwidth_rad_s = s.synthesis.tracking_bandwidth_rad_s;
  back.synthesis.tracking_roll_bandwidth_rad_s = s.synthesis.tracking_roll_bandwidth_rad_s;
  EXPECT_EQ(ScenarioToToml(back, false), ScenarioToToml(s, false));
  EXPECT_LT(r.scenario.synthesis.tracking_bandwidth_rad_s, s.synthesis.tracking_bandwidth_rad_s);
  // The certificate of the kept design holds (dense check on its own problem).
  std::vector<Mat3> R;
  for (const auto& b : r.synthesis.original) R.push_back(b.R_max);
  const verify::DenseCheckResult dense = verify::DenseCertificateCheck(*run.p, r.synthesis.solution, r.synthesis.bound, R, 8);
  for (const auto& c : dense.conditions) EXPECT_TRUE(c.holds || !c.required) << c.name << " worst " << c.worst;
  // funnel.json's record gives verification the same problem: the same fixed gain at every node.
  nlohmann::json fj = FunnelToJson(*run.p, r.synthesis, run.nominal);
  fj["design"] = DesignToJson(s, r);
  EXPECT_NO_THROW(CheckFunnelJson(fj, "funnel.json"));
  const FunnelCertificate cert = FunnelCertificateFromJson(s, run.nominal, run.errors, fj, "funnel.json");
  ASSERT_EQ(cert.problem->num_nodes(), run.p->num_nodes());
  for (int k = 0; k < run.p->num_nodes(); ++k)
    EXPECT_EQ(cert.problem->nodes()[k].K_fixed_phys, run.p->nodes()[k].K_fixed_phys) << "node " << k;
  // The summary's reader sees the chosen values and every attempt.
  const FunnelRecord rec = FunnelRecordFromJson(fj, "funnel.json");
  EXPECT_EQ(rec.design_chosen, r.chosen);
  EXPECT_EQ(rec.design_syntheses, static_cast<int>(r.attempts.size()));
}

TEST(DesignSearch, FixedKeepsTheSettingsAndOneSynthesis) {
  Scenario s = HeavyBody();
  s.synthesis.design = DesignMode::kFixed;
  const SearchRun run = Search(s);
  ASSERT_EQ(run.r.attempts.size(), 1u);
  EXPECT_FALSE(run.r.searched);
  EXPECT_FALSE(run.r.synthesis.converged);
  EXPECT_TRUE(run.r.chosen.empty());
  EXPECT_EQ(ScenarioToToml(run.r.scenario, false), ScenarioToToml(s, false));
}

TEST(DesignSearch, WhenNoDesignInRangeCertifiesItSaysWhichLimitBinds) {
  Scenario s = HeavyBody();
  s.synthesis.design_min_bandwidth_fraction = 0.9;  // too little room to soften the loop
  s.synthesis.design_max_syntheses = 1;
  const SearchRun run = Search(s);
  EXPECT_FALSE(run.r.synthesis.converged);
  EXPECT_TRUE(run.r.searched);
  EXPECT_EQ(run.r.attempts.size(), 2u);
  EXPECT_DOUBLE_EQ(run.r.attempts.back().bandwidth_fraction, 0.9);
  EXPECT_NE(run.r.verdict.find("no design in range certifies"), std::string::npos) << run.r.verdict;
  EXPECT_NE(run.r.verdict.find("constraints.u_max_Nm = 2"), std::string::npos) << run.r.verdict;
  EXPECT_NE(run.r.verdict.find("0.108 rad/s"), std::string::npos) << run.r.verdict;  // the best design found
}

TEST(DesignSearch, ScenarioOfDesignAcceptsOnlyFreedomsInRange) {
  const Scenario s = DefaultScenario();
  nlohmann::json fj = {{"design", {{"chosen", {{"synthesis.tracking_bandwidth_rad_s", 0.06}}}}}};
  EXPECT_DOUBLE_EQ(ScenarioOfDesign(s, fj, "f").synthesis.tracking_bandwidth_rad_s, 0.06);
  EXPECT_EQ(ScenarioToToml(ScenarioOfDesign(s, nlohmann::json::object(), "f"), false), ScenarioToToml(s, false));
  auto message = [&](const nlohmann::json& chosen) {
    try {
      ScenarioOfDesign(s, {{"design", {{"chosen", chosen}}}}, "f.json");
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  // Below the floor 0.4 × 0.12, above the given value, not a freedom, not a number.
  EXPECT_NE(message({{"synthesis.tracking_bandwidth_rad_s", 0.04}}).find("f.json: design.chosen.synthesis.tracking_bandwidth_rad_s"),
            std::string::npos);
  EXPECT_NE(message({{"synthesis.tracking_roll_bandwidth_rad_s", 0.05}}).find("outside the declared range"),
            std::string::npos);
  EXPECT_NE(message({{"synthesis.gain_bound", 0.3}}).find("not a freedom"), std::string::npos);
  EXPECT_NE(message({{"synthesis.tracking_bandwidth_rad_s", "0.1"}}).find("not a number"), std::string::npos);
}

}  // namespace
}  // namespace rcvs::funnel
