// The design search of docs/funnel.md § Design search: it runs only when the synthesis fails on
// the torque budget, changes only its freedoms (the two tracking bandwidths, together) inside
// their declared ranges, keeps a certificate that passes the dense check, records what it chose
// so that verification rebuilds the same problem, and says "no" with the binding limit.
#include "funnel/design_search.h"

#include <cmath>
#include <memory>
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

SearchRun Search(const Scenario& s, GammaIterationOptions o = {}) {
  SearchRun run{s, guidance::SimulateNominal(s), {}, {}, {}};
  run.errors = errormodel::SyntheticErrorProfile(s, run.nominal);
  const auto sdpa = sdp::MakeSdpaBackend();
  o.threads = 2;
  run.r = SynthesizeWithDesignSearch(s, run.nominal, run.errors, *sdpa, o, &run.p);
  return run;
}

TEST(DesignSearch, ChangesOnlyItsFreedomsInTheirRangesAndKeepsACertificate) {
  // 5/3 of the default inertia: the error's torque exceeds the room at the given bandwidths, 0.7
  // of them certifies (with the bounded-disturbance form; at twice the inertia every softer loop
  // fails on the decrease condition first).
  Scenario s = HeavyBody();
  s.ego.inertia_kg_m2 = Mat3::Identity() * 1500.0;
  s.synthesis.design_max_syntheses = 2;  // 0.7, then the step back up (docs/funnel.md § Design search)
  GammaIterationOptions o;
  o.solver.cache = std::make_shared<sdp::SolveCache>();
  const SearchRun run = Search(s, o);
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
  // The design kept is exit-tightened once, after the search; the attempts are synthesised
  // without it: the kept attempt's record is the exported funnel's, no other attempt's message
  // names a tightening.
  ASSERT_TRUE(std::isfinite(r.synthesis.entry_max_log_det_Q0)) << r.synthesis.message;
  EXPECT_LT(r.synthesis.solution.log_det_Q0, r.synthesis.entry_max_log_det_Q0);
  const auto tightenings = [](const std::string& m) {
    int n = 0;
    for (size_t at = m.find("exit tightened"); at != std::string::npos; at = m.find("exit tightened", at + 1)) ++n;
    return n;
  };
  EXPECT_EQ(tightenings(r.synthesis.message), 1) << r.synthesis.message;
  int kept = 0;
  for (const DesignAttempt& a : r.attempts) {
    if (a.converged && a.tracking_bandwidth_rad_s == r.scenario.synthesis.tracking_bandwidth_rad_s) {
      ++kept;
      EXPECT_EQ(a.log_det_Q0, r.synthesis.solution.log_det_Q0);
      EXPECT_EQ(a.message, r.synthesis.message);
      ASSERT_FALSE(r.synthesis.channel_search.empty());
      EXPECT_EQ(a.terminal_bound_deg, r.synthesis.channel_search.back().terminal_bound_deg);
    } else {
      EXPECT_EQ(tightenings(a.message), 0) << "attempt at fraction " << a.bandwidth_fraction << ": " << a.message;
    }
  }
  EXPECT_EQ(kept, 1);
  // The kept funnel is the chosen design's plain synthesis, tightened (the same solve cache: only
  // what differs is re-solved).
  {
    Scenario chosen = r.scenario;
    chosen.synthesis.gain_schedule = GainSource::kTracking;
    const auto sdpa = sdp::MakeSdpaBackend();
    GammaIterationOptions po = o;
    po.threads = 2;
    std::optional<FunnelProblem> pp;
    const FunnelSynthesis plain = SynthesizeOverChannels(chosen, run.nominal, run.errors, *sdpa, po, &pp);
    ASSERT_TRUE(plain.converged) << plain.message;
    EXPECT_EQ(plain.message, r.synthesis.message);
    EXPECT_EQ(plain.entry_max_log_det_Q0, r.synthesis.entry_max_log_det_Q0);
    ASSERT_EQ(plain.solution.Q.size(), r.synthesis.solution.Q.size());
    for (size_t k = 0; k < plain.solution.Q.size(); ++k) EXPECT_TRUE(plain.solution.Q[k] == r.synthesis.solution.Q[k]) << k;
  }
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

// Nothing binds (the default body, the tracking gain): one synthesis, no search, and the funnel
// is the synthesis entry point's own, bit for bit (one solve cache: the second run re-solves
// only what differs).
TEST(DesignSearch, WhenTheFirstSynthesisCertifiesTheFunnelIsThePlainSynthesis) {
  Scenario s = HeavyBody();
  s.ego.inertia_kg_m2 = DefaultScenario().ego.inertia_kg_m2;
  const guidance::NominalTrajectory nominal = guidance::SimulateNominal(s);
  const errormodel::ErrorProfile errors = errormodel::SyntheticErrorProfile(s, nominal);
  const auto sdpa = sdp::MakeSdpaBackend();
  GammaIterationOptions o;
  o.threads = 2;
  o.solver.cache = std::make_shared<sdp::SolveCache>();
  std::optional<FunnelProblem> p_search, p_plain;
  const DesignSearchResult r = SynthesizeWithDesignSearch(s, nominal, errors, *sdpa, o, &p_search);
  const FunnelSynthesis plain = SynthesizeOverChannels(s, nominal, errors, *sdpa, o, &p_plain);
  ASSERT_TRUE(plain.converged) << plain.message;
  ASSERT_EQ(r.attempts.size(), 1u);
  EXPECT_FALSE(r.searched);
  EXPECT_TRUE(r.chosen.empty());
  EXPECT_EQ(ScenarioToToml(r.scenario, false), ScenarioToToml(s, false));
  ASSERT_TRUE(r.synthesis.converged) << r.synthesis.message;
  EXPECT_TRUE(std::isfinite(r.synthesis.entry_max_log_det_Q0));
  EXPECT_EQ(r.synthesis.entry_max_log_det_Q0, plain.entry_max_log_det_Q0);
  EXPECT_EQ(r.synthesis.message, plain.message);
  ASSERT_EQ(r.synthesis.solution.Q.size(), plain.solution.Q.size());
  for (size_t k = 0; k < plain.solution.Q.size(); ++k) {
    EXPECT_TRUE(r.synthesis.solution.Q[k] == plain.solution.Q[k]) << k;
    EXPECT_TRUE(r.synthesis.bound[k] == plain.bound[k]) << k;
  }
  EXPECT_EQ(r.attempts.front().log_det_Q0, plain.solution.log_det_Q0);
  EXPECT_EQ(r.attempts.front().terminal_bound_deg, plain.channel_search.back().terminal_bound_deg);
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
