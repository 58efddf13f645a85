// verify/verify_record.h: verify.json written by VerifyToJson and read back by
// VerifyRecordFromJson, every field typed and every failure named by file and field.
#include "verify/verify_record.h"

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <functional>
#include <string>

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/io.h"
#include "core/stage_runner.h"

namespace rcvs::verify {
namespace {

using nlohmann::json;

MonteCarloResult Campaign(const std::string& name, bool vision) {
  MonteCarloResult c;
  c.campaign = name;
  c.runs = 4;
  c.control_rate_hz = 5.0;
  c.fraction_in_funnel = 1.0;
  c.fraction_control_in_Rmax = 0.75;
  c.worst_max_V = 0.5;
  c.worst_max_control = 0.25;
  c.max_torque_Nm = 0.01;
  c.max_rate_rad_s = 0.02;
  c.max_off_boresight_deg = 3.5;
  c.max_outside_fov_s = 0.0;
  c.max_rate_axis_rad_s = Vec3(0.01, 0.02, 0.005);
  c.max_fov_constraint = -INFINITY;  // no step recorded: written as null
  c.certified_law = name != "vision_baseline";
  c.terminal_error_median_deg = 0.1;
  c.terminal_error_p95_deg = 0.2;
  c.terminal_error_max_deg = 0.3;
  c.seconds = 1.25;
  c.failures = {"run 3 left the funnel at t = 4 s"};
  if (vision) {
    c.perception.measurements = 1000;
    c.perception.max_error_scaled = 0.4;
    c.perception.max_error_over_bound = 0.9;
    c.perception.t_max_over_bound = 12.0;
    c.perception.run_max_over_bound = 2;
    c.perception.fraction_within_bound = 1.0;
    c.perception.within_every_bound = 998;
    c.perception.attitude_error_median_deg = 0.5;
    c.perception.attitude_error_p95_deg = 1.0;
    c.perception.attitude_error_max_deg = 2.0;
    c.perception.rate_error_max_rad_s = 1e-4;
    c.perception.channel_fraction_within_bound = {1.0, 0.999, 1.0};
    c.perception.channel_max_error_over_bound = {0.5, 1.01, 0.2};
    c.perception.seconds = 30.0;
  }
  return c;
}

// A record with every optional part present (vision, its calibration, the fixed gain's widening).
VerifyRecord GoodRecord() {
  VerifyRecord r;
  r.certified = true;
  r.passed = false;
  r.ranks = 2;
  r.dense_check.points = 20;
  r.dense_check.holds = true;
  r.dense_check.conditions = {{"decrease", -1e-3, 2.0, 1e-6, true, true}, {"field of view", INFINITY, 0.0, 1e-6, true, false}};
  r.gamma_check.gamma_used = {0.1, 0.2};
  r.gamma_check.gamma_sampled = {0.05, 0.1};
  r.gamma_check.min_margin = 0.5;
  r.gamma_check.conservatism_median = 2.0;
  r.gamma_check.conservatism_max = 2.0;
  r.gamma_check.k_bar = 3.0;
  r.gamma_check.max_gain_scaled = 2.5;
  r.gamma_check.holds = true;
  r.gamma_check.seconds = 0.5;
  r.campaigns = {Campaign("model", false), Campaign("vision", true), Campaign("vision_baseline", true)};
  r.vision_calibration = CalibrationInLoopRecord{0.01, 0.01, 1020, 3, 1.185, 250, 1.0, 2, 1000, 0.002, 0.006};
  r.terminal_pointing = {4.97, 4.5, 1e-3, 0.02, 1e-4};
  r.provenance.holds = true;
  r.provenance.compared = 1234;
  r.provenance.max_relative_deviation = 1e-12;
  r.provenance.mismatches = {"nodes[3].s_q: funnel.json 0.0123, recomputed 0.0456"};
  r.provenance.bound_outside_qmax = -0.1;
  r.provenance.seconds = 2.0;
  r.nonlinearity_channel = "full";
  r.robustness_funnel = {1.5, INFINITY, "", 9, 4.0};
  r.robustness_design = {1.25, 1.3125, "decrease at t = 4 s", 5, 6.0};
  r.control_period_s = 0.2;
  r.sampled_data.control_period_s = 0.2;
  r.sampled_data.model_period_s = 0.2;
  r.sampled_data.vision_period_s = 0.2;
  r.sampled_data.c1_max = 0.3;
  r.sampled_data.widening_s = std::array<double, 3>{0.01, 0.02, 0.03};
  r.sampled_data.widening_l = std::array<double, 3>{0.001, 0.002, 0.003};
  return r;
}

json GoodVerifyJson() { return VerifyToJson(GoodRecord()); }

std::string InputErrorOf(const json& j) {
  try {
    VerifyRecordFromJson(j, "runs/x/verify.json");
  } catch (const InputError& e) {
    return e.what();
  }
  return "no InputError";
}

TEST(VerifyRecord, WrittenAndReadBackIsTheSameFile) {
  const json written = GoodVerifyJson();
  const VerifyRecord back = VerifyRecordFromJson(json::parse(written.dump(2)), "runs/x/verify.json");
  EXPECT_EQ(VerifyToJson(back).dump(2), written.dump(2));
  EXPECT_EQ(back.path, "runs/x/verify.json");
  EXPECT_TRUE(back.certified);
  EXPECT_FALSE(back.passed);
  EXPECT_EQ(back.ranks, 2);
  ASSERT_EQ(back.campaigns.size(), 3u);
  EXPECT_EQ(back.campaigns[0].campaign, "model");
  EXPECT_EQ(back.campaigns[2].campaign, "vision_baseline");
  EXPECT_FALSE(back.campaigns[2].certified_law);
  EXPECT_EQ(back.campaigns[0].max_fov_constraint, -INFINITY);
  EXPECT_EQ(back.dense_check.conditions[1].worst, INFINITY);
  EXPECT_FALSE(back.dense_check.conditions[1].required);
  EXPECT_EQ(back.robustness_funnel.failing, INFINITY);
  EXPECT_EQ(back.robustness_design.limit, "decrease at t = 4 s");
  ASSERT_TRUE(back.vision_calibration.has_value());
  EXPECT_EQ(back.vision_calibration->measurements, 1000);
  EXPECT_EQ(back.terminal_pointing.bound_deg, 4.97);
  ASSERT_NE(back.Campaign("vision"), nullptr);
  EXPECT_EQ(back.Campaign("vision")->perception.channel_max_error_over_bound[1], 1.01);
  EXPECT_EQ(back.Campaign("nothing"), nullptr);
}

// A verdict names the funnel.json it judged: the hash round-trips, and JudgedFunnel holds for that
// file only (an edited file, a record without the hash, and another file do not).
TEST(VerifyRecord, AVerdictSpeaksForTheFunnelItJudgedOnly) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / ("rcvs_judged_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  WriteFileAtomic(dir / "funnel.json", "{\"a\": 1}\n");
  VerifyRecord r = GoodRecord();
  r.funnel_hash = HashFile(dir / "funnel.json");
  const VerifyRecord back = VerifyRecordFromJson(json::parse(VerifyToJson(r).dump(2)), "verify.json");
  EXPECT_EQ(back.funnel_hash, r.funnel_hash);
  EXPECT_TRUE(JudgedFunnel(back, dir / "funnel.json"));
  WriteFileAtomic(dir / "funnel.json", "{\"a\": 2}\n");
  EXPECT_FALSE(JudgedFunnel(back, dir / "funnel.json"));
  EXPECT_FALSE(JudgedFunnel(back, dir / "other.json"));
  json old = VerifyToJson(r);
  old.erase("funnel_json_hash");
  EXPECT_FALSE(JudgedFunnel(VerifyRecordFromJson(old, "verify.json"), dir / "funnel.json"));
  std::filesystem::remove_all(dir);
}

TEST(VerifyRecord, AModelOnlyContinuousTimeRecordRoundTrips) {
  VerifyRecord r = GoodRecord();
  r.campaigns.resize(1);
  r.vision_calibration.reset();
  r.sampled_data.widening_s.reset();
  r.sampled_data.widening_l.reset();
  r.sampled_data.control_period_s = 0.0;
  r.control_period_s = 0.0;
  const json written = VerifyToJson(r);
  EXPECT_FALSE(written["sampled_data"].contains("widening"));
  EXPECT_EQ(VerifyToJson(VerifyRecordFromJson(written, "v.json")).dump(2), written.dump(2));
}

TEST(VerifyRecord, FilesBeforePassedAndRanksTakeTheCertificateAndOneRank) {
  json old = GoodVerifyJson();
  old.erase("passed");
  old.erase("ranks");
  const VerifyRecord o = VerifyRecordFromJson(old, "v.json");
  EXPECT_TRUE(o.passed);
  EXPECT_EQ(o.ranks, 1);
}

TEST(VerifyRecord, NamesAMissingOrMistypedField) {
  const std::vector<std::pair<std::function<void(json&)>, std::string>> cases = {
      {[](json& j) { j["certified"] = "yes"; }, "runs/x/verify.json: certified: not true/false"},
      {[](json& j) { j["monte_carlo"]["model"].erase("runs"); }, "runs/x/verify.json: monte_carlo.model.runs: missing"},
      {[](json& j) { j["monte_carlo"]["vision"] = 3; }, "runs/x/verify.json: monte_carlo.vision: not an object"},
      {[](json& j) { j["monte_carlo"]["vision"]["certified_law"] = "yes"; },
       "runs/x/verify.json: monte_carlo.vision.certified_law: not true/false"},
      {[](json& j) { j["monte_carlo"]["vision"]["perception_error"]["channels"]["rate"].erase("max_error_over_bound"); },
       "runs/x/verify.json: monte_carlo.vision.perception_error.channels.rate.max_error_over_bound: missing"},
      {[](json& j) { j["monte_carlo"]["vision"]["perception_error"]["calibration"]["n"] = 3.5; },
       "runs/x/verify.json: monte_carlo.vision.perception_error.calibration.n: not an integer"},
      {[](json& j) { j["terminal_pointing"].erase("first_order_deg"); },
       "runs/x/verify.json: terminal_pointing.first_order_deg: missing"},
      {[](json& j) { j["dense_check"]["conditions"][1]["required"] = 1; },
       "runs/x/verify.json: dense_check.conditions[1].required: not true/false"},
      {[](json& j) { j["gamma_check"]["gamma_sampled"][0] = "x"; }, "runs/x/verify.json: gamma_check.gamma_sampled[0]: not a number"},
      {[](json& j) { j["provenance"]["mismatches"][0] = 7; }, "runs/x/verify.json: provenance.mismatches[0]: not a string"},
      {[](json& j) { j["robustness"]["funnel"]["failing_factor"] = "none"; },
       "runs/x/verify.json: robustness.funnel.failing_factor: not a number or \"none up to 8\""},
      {[](json& j) { j["sampled_data"]["widening"]["roll"]["s_max"] = nullptr; },
       "runs/x/verify.json: sampled_data.widening.roll.s_max: not a number"},
      {[](json& j) { j["control_period_s"] = "fast"; }, "runs/x/verify.json: control_period_s: not a number"},
      {[](json& j) { j["ranks"] = 1.5; }, "runs/x/verify.json: ranks: not an integer"},
      {[](json& j) { j = json::array(); }, "runs/x/verify.json: format: missing (the file is not a JSON object)"},
  };
  for (const auto& [edit, expected] : cases) {
    json j = GoodVerifyJson();
    edit(j);
    EXPECT_EQ(InputErrorOf(j), expected);
  }
  json j = GoodVerifyJson();
  j["format"] = "rcvs.verify/0";
  EXPECT_EQ(InputErrorOf(j).rfind("runs/x/verify.json: format is \"rcvs.verify/0\", expected \"rcvs.verify/2\"", 0), 0u);
}

}  // namespace
}  // namespace rcvs::verify
