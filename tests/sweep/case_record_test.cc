// case.json, the sweep case's record (sweep/case_record.h): every field survives a write and a
// read; a record missing or mistyping any field is one InputError line naming the file and the
// field; another format version is refused; the summary turns an absent record into "did not
// finish" and an unreadable one into its reader's line, never into a dropped number.
#include <filesystem>
#include <fstream>
#include <string>
#include <unistd.h>

#include <gtest/gtest.h>

#include "core/error.h"
#include "sweep/case_record.h"
#include "sweep/sweep.h"

namespace rcvs::sweep {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// A record with every optional field set and no two numbers equal, so a field read into another
// one's place is caught by the comparison.
CaseRecord FullRecord() {
  CaseRecord r;
  r.name = "decay_rate_per_s=0.01";
  r.scenario_hash = "e479f20731c5ab71";
  r.values = {{"synthesis.decay_rate_per_s", "0.01"}, {"train.epochs", "3"}};
  r.passed = true;
  r.certified = true;
  r.entry_volume = 1.7153335265633038e-4;
  r.kappa = 0.9610865834162448;
  r.mu = 0.05;
  r.entry_volume_ratio_to_uniform = 3.035735948089806;
  r.error_model = "learned";
  CampaignHeadline model{1000, 0.999, 0.998, 1.4550020658563287, true, Percentiles{0.051, 0.091, 0.1394}};
  CampaignHeadline baseline{50, 0.97, 0.96, 1.17, false, std::nullopt};
  r.monte_carlo = std::map<std::string, CampaignHeadline>{{"model", model}, {"vision_baseline", baseline}};
  r.terminal_pointing_error_max_deg = 0.1394;
  r.peak_torque_Nm = 1.4550020658563287;
  r.stages = {{"nominal", "ran", 0, 0.029}, {"train", "shared", 0, 553.9}, {"synthesize", "cached", 0, 0.002}};
  r.rank = 1;
  r.threads = 2;
  r.wall_time_s = 1963.5;
  return r;
}

std::string ErrorOf(const json& j) {
  try {
    CaseRecordFromJson(j, "cases/a/case.json");
  } catch (const InputError& e) {
    return e.what();
  }
  return "no error";
}

fs::path ScratchDir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("rcvs_case_record_" + std::to_string(::getpid())) / name;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

TEST(CaseRecord, EveryFieldSurvivesAWriteAndARead) {
  const CaseRecord r = FullRecord();
  EXPECT_EQ(CaseRecordFromJson(ToJson(r), "case.json"), r);
  const fs::path dir = ScratchDir("full");
  WriteCaseRecord(dir, r);
  const std::optional<CaseRecord> back = ReadCaseRecord(dir);
  ASSERT_TRUE(back.has_value());
  EXPECT_EQ(*back, r);
  // The comparison itself sees each field.
  CaseRecord other = r;
  other.monte_carlo->at("model").terminal_pointing_error_deg->p95 = 0.092;
  EXPECT_FALSE(other == r);
  other = r;
  other.stages[1].source = "ran";
  EXPECT_FALSE(other == r);
}

TEST(CaseRecord, AFailedCaseKeepsOnlyTheFieldsItHas) {
  CaseRecord r;
  r.name = "decay_rate_per_s=0.5";
  r.scenario_hash = "00";
  r.values = {{"synthesis.decay_rate_per_s", "0.5"}};
  r.failed_stage = "synthesize";
  r.reason = "synthesize: infeasible at every gamma";
  r.stages = {{"synthesize", "threw", -1, 1.0}};
  const json j = ToJson(r);
  EXPECT_EQ(j["status"], "failed");
  for (const char* k : {"entry_volume", "kappa", "mu", "error_model", "monte_carlo", "peak_torque_Nm", "headline_error"}) {
    EXPECT_FALSE(j.contains(k)) << k;
  }
  const CaseRecord back = CaseRecordFromJson(j, "case.json");
  EXPECT_EQ(back, r);
  EXPECT_FALSE(back.passed);
  EXPECT_FALSE(back.entry_volume.has_value());
  EXPECT_FALSE(back.monte_carlo.has_value());
}

TEST(CaseRecord, AMissingOrMistypedFieldIsNamed) {
  const json good = ToJson(FullRecord());
  ASSERT_EQ(ErrorOf(good), "no error");
  for (const char* k : {"name", "scenario_hash", "values", "status", "failed_stage", "reason", "certified", "stages",
                        "rank", "threads", "wall_time_s"}) {
    json j = good;
    j.erase(k);
    EXPECT_EQ(ErrorOf(j), std::string("cases/a/case.json: ") + k + ": missing");
  }
  json j = good;
  j["stages"][1].erase("seconds");
  EXPECT_EQ(ErrorOf(j), "cases/a/case.json: stages[1].seconds: missing");
  j = good;
  j["stages"][2]["status"] = 0.5;
  EXPECT_EQ(ErrorOf(j), "cases/a/case.json: stages[2].status: not an integer");
  j = good;
  j["monte_carlo"]["model"]["runs"] = "1000";
  EXPECT_EQ(ErrorOf(j), "cases/a/case.json: monte_carlo.model.runs: not an integer");
  j = good;
  j["monte_carlo"]["model"]["terminal_pointing_error_deg"].erase("p95");
  EXPECT_EQ(ErrorOf(j), "cases/a/case.json: monte_carlo.model.terminal_pointing_error_deg.p95: missing");
  j = good;
  j["monte_carlo"]["vision_baseline"].erase("certified_law");
  EXPECT_EQ(ErrorOf(j), "cases/a/case.json: monte_carlo.vision_baseline.certified_law: missing");
  j = good;
  j["entry_volume"] = "big";
  EXPECT_EQ(ErrorOf(j), "cases/a/case.json: entry_volume: not a number");
  j = good;
  j["values"]["train.epochs"] = 3;
  EXPECT_EQ(ErrorOf(j), "cases/a/case.json: values.train.epochs: not a string");
  j = good;
  j["status"] = "done";
  EXPECT_EQ(ErrorOf(j), "cases/a/case.json: status: 'done' is neither \"passed\" nor \"failed\"");
}

TEST(CaseRecord, AnotherFormatVersionIsRefused) {
  json j = ToJson(FullRecord());
  j["format"] = "rcvs.sweep-case/2";
  EXPECT_NE(ErrorOf(j).find("cases/a/case.json: format is \"rcvs.sweep-case/2\", expected \"rcvs.sweep-case/1\""),
            std::string::npos)
      << ErrorOf(j);
  j.erase("format");
  EXPECT_EQ(ErrorOf(j), "cases/a/case.json: format: missing");
}

TEST(CaseRecord, AbsentIsNoRecordAndTruncatedIsAnError) {
  const fs::path dir = ScratchDir("truncated");
  EXPECT_FALSE(ReadCaseRecord(dir).has_value());
  const std::string text = ToJson(FullRecord()).dump(2);
  std::ofstream(dir / "case.json") << text.substr(0, text.size() / 2);
  try {
    ReadCaseRecord(dir);
    ADD_FAILURE() << "a truncated record was read";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("case.json: not valid JSON"), std::string::npos) << e.what();
  }
}

TEST(SummaryEntry, NamesAMissingOrUnreadableRecordAndKeepsAGoodOnesHeadline) {
  const fs::path dir = ScratchDir("summary");
  json e = SummaryEntry("a", dir);
  EXPECT_EQ(e["status"], "missing");
  EXPECT_EQ(e["failed_stage"], "sweep");
  EXPECT_EQ(e["reason"], "no record: the case did not finish");
  EXPECT_FALSE(e["certified"].get<bool>());

  json bad = ToJson(FullRecord());
  bad["stages"][0].erase("seconds");
  std::ofstream(dir / "case.json") << bad.dump(2);
  e = SummaryEntry("a", dir);
  EXPECT_EQ(e["status"], "missing");
  EXPECT_EQ(e["reason"], "unreadable record: " + (dir / "case.json").string() + ": stages[0].seconds: missing");
  EXPECT_FALSE(e.contains("entry_volume"));

  WriteCaseRecord(dir, FullRecord());
  e = SummaryEntry("a", dir);
  EXPECT_EQ(e["status"], "passed");
  EXPECT_TRUE(e["certified"].get<bool>());
  EXPECT_EQ(e["entry_volume"].get<double>(), *FullRecord().entry_volume);
  EXPECT_EQ(e["monte_carlo"]["model"]["runs"], 1000);
  EXPECT_EQ(e["values"]["train.epochs"], "3");
  // Where and how it ran stays in the case's record only.
  for (const char* k : {"scenario_hash", "stages", "rank", "threads", "mu", "format"}) EXPECT_FALSE(e.contains(k)) << k;
}

}  // namespace
}  // namespace rcvs::sweep
