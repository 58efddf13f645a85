// The premises verify.json lists (src/verify/premises.h, docs/verify.md § Premises): each names
// real scenario fields with the values verify used, the field of view's status is the record's
// cone proof, and the per-flight premise appears only with calibration flights.
#include "verify/premises.h"

#include <set>
#include <string>

#include <gtest/gtest.h>

#include "core/scenario.h"
#include "errormodel/error_profile.h"
#include "verify/verify.h"

namespace rcvs::verify {
namespace {

const Premise* Find(const std::vector<Premise>& ps, const std::string& name) {
  for (const auto& p : ps)
    if (p.name == name) return &p;
  return nullptr;
}

errormodel::ErrorProfile Calibrated(double alpha, double delta) {
  errormodel::ErrorProfile e;
  e.source = "learned";
  errormodel::ErrorCalibration c;
  c.alpha = alpha;
  c.delta = delta;
  e.calibration = c;
  return e;
}

VerifyRecord RecordWithFov(bool proved) {
  VerifyRecord r;
  r.control_period_s = 0.2;
  ConditionCheck c;
  c.name = kFieldOfViewProvedCondition;
  c.holds = proved;
  c.required = false;
  r.dense_check.conditions.push_back(c);
  return r;
}

TEST(Premises, EachNamesRealFieldsWithTheValuesVerifyUsed) {
  Scenario s = DefaultScenario();
  s.synthesis.margin_roll = 1.5;
  s.synthesis.error_margin = 1.25;
  s.constraints.u_max_Nm = 3.0;
  VerifyRecord r = RecordWithFov(true);
  r.control_period_s = 0.25;
  const std::vector<Premise> ps = CertificatePremises(s, r, Calibrated(0.02, 0.05));
  const std::string table = ScenarioFieldsMarkdown();
  std::set<std::string> names;
  for (const auto& p : ps) {
    EXPECT_TRUE(names.insert(p.name).second) << "duplicate " << p.name;
    EXPECT_FALSE(p.statement.empty()) << p.name;
    EXPECT_TRUE(p.status == "assumed" || p.status == "calibrated" || p.status == "proved" || p.status == "not proved") << p.name;
    ASSERT_FALSE(p.settings.empty()) << p.name;
    for (const auto& [field, value] : p.settings) {
      EXPECT_NE(table.find("| `" + field + "` |"), std::string::npos) << p.name << ": " << field << " is not a scenario field";
      EXPECT_FALSE(value.empty()) << field;
    }
  }
  // The exact-world premises the certificate does not yet absorb are all listed.
  for (const char* n : {"dynamics", "line_of_sight", "timing", "start", "perception", "field_of_view"})
    EXPECT_NE(Find(ps, n), nullptr) << n;
  auto value = [&](const char* premise, const char* field) {
    for (const auto& [f, v] : Find(ps, premise)->settings)
      if (f == field) return v;
    return std::string("absent");
  };
  EXPECT_EQ(value("dynamics", "constraints.u_max_Nm"), "3");
  EXPECT_EQ(value("dynamics", "ego.inertia_kg_m2"), "diag[900, 900, 900]");
  EXPECT_EQ(value("timing", "synthesis.control_period_s"), "0.25");  // the funnel's own h, from the record
  // The real world inside the proof: the [uncertainty] set each premise is proved within.
  EXPECT_EQ(Find(ps, "dynamics")->status, "proved");
  EXPECT_EQ(Find(ps, "timing")->status, "proved");
  EXPECT_EQ(value("dynamics", "uncertainty.inertia_fraction"), "0");
  EXPECT_EQ(value("dynamics", "uncertainty.actuator_bias_Nm"), "0.0001");
  EXPECT_EQ(value("timing", "uncertainty.latency_s"), "0.02");
  EXPECT_EQ(value("timing", "uncertainty.dropped_frames"), "0");
  EXPECT_EQ(value("perception", "synthesis.margin_roll"), "1.5");
  EXPECT_EQ(value("perception", "synthesis.error_margin"), "1.25");
  EXPECT_EQ(Find(ps, "perception")->status, "calibrated");
  // The calibration's α, δ are the error model's own (the file verify loaded), not re-read.
  EXPECT_EQ(value("perception", "errmodel.alpha"), "0.02");
  EXPECT_EQ(value("perception", "errmodel.delta"), "0.05");
  // A synthetic profile is assumed, bounded by its own settings.
  const std::vector<Premise> syn = CertificatePremises(s, r, errormodel::ErrorProfile{});
  EXPECT_EQ(Find(syn, "perception")->status, "assumed");
  EXPECT_EQ(Find(syn, "perception")->settings.front().first, "synthetic_error.s0");
  EXPECT_EQ(Find(ps, "field_of_view")->status, "proved");
  EXPECT_EQ(Find(ps, "flights"), nullptr);
  // Where the border-plane proof fails (and with it the certificate), the premise says so.
  EXPECT_EQ(Find(CertificatePremises(s, RecordWithFov(false), Calibrated(0.01, 0.01)), "field_of_view")->status, "not proved");
  EXPECT_EQ(Find(CertificatePremises(s, VerifyRecord{}, Calibrated(0.01, 0.01)), "field_of_view")->status, "not proved");
}

TEST(Premises, CalibrationFlightsAddTheirOwnPremise) {
  const Scenario s = DefaultScenario();
  VerifyRecord r = RecordWithFov(true);
  FlightCalibration f;
  f.start = "boundary";
  f.flights = 459;
  f.alpha = 0.01;
  f.delta = 0.01;
  r.flight_calibration = f;
  const std::vector<Premise> ps = CertificatePremises(s, r, Calibrated(0.01, 0.01));
  const Premise* fl = Find(ps, "flights");
  ASSERT_NE(fl, nullptr);
  EXPECT_EQ(fl->status, "assumed");
  bool start = false;
  for (const auto& [k, v] : fl->settings) start = start || (k == "verify.flight_start" && v == "boundary");
  EXPECT_TRUE(start);
  const nlohmann::json j = PremisesToJson(ps);
  ASSERT_EQ(j.size(), ps.size());
  EXPECT_EQ(j.back()["name"], "flights");
  EXPECT_EQ(j.back()["settings"]["verify.flight_runs"], "459");
  EXPECT_EQ(j[0]["name"], "dynamics");
  EXPECT_EQ(j[0]["status"], "proved");  // within the [uncertainty] set
  EXPECT_FALSE(j[0]["settings"].contains("uncertainty.latency_s"));  // the timing premise carries it
}

}  // namespace
}  // namespace rcvs::verify
