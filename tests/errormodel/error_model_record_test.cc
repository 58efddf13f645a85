// errormodel/error_model.h ErrorModelRecord and error_samples.csv: the errmodel stage's artifacts
// written and read back field for field, every malformed field named by file and field.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>
#include <unistd.h>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "core/error.h"
#include "errormodel/error_model.h"

namespace rcvs::errormodel {
namespace {

// Three stamps with per-channel bounds and a calibration, as the errmodel stage writes them.
ErrorModelRecord StageLikeRecord() {
  ErrorModelRecord r;
  ErrorProfile& p = r.profile;
  p.r = 1.0;
  p.t = {0.0, 25.0, 50.0};
  p.s = {0.12, 0.08, 0.05};
  p.gamma = {0.01, 0.005, 0.004};
  p.l = {0.13, 0.085, 0.054};
  p.sigma_nom = {Vec3(0.1, 0.0, 0.0), Vec3(0.1, 0.01, 0.0), Vec3(0.1, 0.02, 0.0)};
  for (int c = 0; c < kNumErrorChannels; ++c) p.channels.push_back({{0.1, 0.07, 0.04}, {0.11, 0.08, 0.05}});
  ErrorCalibration cal;
  cal.alpha = 0.01;
  cal.delta = 0.01;
  cal.n = 1020;
  cal.allowed_exceedances = 3;
  cal.factor = 1.185;
  cal.exceedances_before = 5;
  cal.measurements_per_run = 250;
  cal.vision_rate_hz = 5.0;
  cal.per_run_bound = 1.0;
  p.calibration = cal;
  r.options.method = ErrorModelMethod::kEnvelope;
  r.options.r = 1.0;
  r.options.slope_safety = 1.2;
  r.options.envelope_weight = 0.5;
  r.coverage.samples = 10;
  r.coverage.covered = 9;
  r.coverage.fraction = 0.9;
  r.coverage.violations = {"stamp 1 (t = 25.000000 s): |e| = 0.2 > s|eta| + l = 0.1"};
  r.coverage.channel_covered = {10, 9, 10};
  r.channel_coverage = {1.0, 0.9, 1.0};
  r.fit_coverage = {8, 0.8};
  r.alternative = {ErrorModelMethod::kLipschitz, 0.2, 0.3, 0.95};
  r.perception.s2_samples = 10;
  r.perception.attitude_error_deg = {0.5, 1.0, 2.0};
  r.perception.cnn_attitude_error_deg = {0.4, 0.9, 1.9};
  r.perception.direction_error_deg = {0.01, 0.02, 0.03};
  r.perception.range_error_m = {0.1, 0.2, 0.3};
  r.perception.range_error_percent = {1.0, 2.0, 3.0};
  r.gyro = {1e-4, 1e-5, 3.0};
  r.min_coverage = 0.95;
  return r;
}

std::string RecordErrorOf(const nlohmann::json& j) {
  try {
    ErrorModelRecordFromJson(j, "runs/x/error_model.json");
  } catch (const InputError& e) {
    return e.what();
  }
  return "no InputError";
}

TEST(ErrorModelRecord, WrittenAndReadBackIsTheSameFile) {
  const nlohmann::json written = ErrorModelRecordToJson(StageLikeRecord());
  const ErrorModelRecord back = ErrorModelRecordFromJson(nlohmann::json::parse(written.dump(2)), "e.json");
  EXPECT_EQ(ErrorModelRecordToJson(back).dump(2), written.dump(2));
  EXPECT_EQ(back.method(), "envelope");
  EXPECT_EQ(back.s2_coverage(), 0.9);
  EXPECT_EQ(back.fit_coverage.fraction, 0.8);
  EXPECT_EQ(back.perception.attitude_error_deg.p95, 1.0);
  EXPECT_EQ(back.alternative.method, ErrorModelMethod::kLipschitz);
  EXPECT_EQ(back.channel_coverage[1], 0.9);
  ASSERT_TRUE(back.profile.calibration.has_value());
  EXPECT_EQ(back.profile.calibration->factor, 1.185);
}

TEST(ErrorModelRecord, NamesEveryMissingOrMistypedField) {
  const std::vector<std::pair<std::function<void(nlohmann::json&)>, std::string>> cases = {
      {[](nlohmann::json& j) { j["stamps"][1].erase("l"); }, "runs/x/error_model.json: stamps[1].l: missing"},
      {[](nlohmann::json& j) { j["method"] = "spline"; },
       "runs/x/error_model.json: method: \"spline\" is not a method (\"envelope\" or \"lipschitz\")"},
      {[](nlohmann::json& j) { j["coverage"]["violations"][0] = 3; },
       "runs/x/error_model.json: coverage.violations[0]: not a string"},
      {[](nlohmann::json& j) { j["perception"]["range_error_m"].erase("p95"); },
       "runs/x/error_model.json: perception.range_error_m.p95: missing"},
      {[](nlohmann::json& j) { j["perception"]["s2_samples"] = "ten"; },
       "runs/x/error_model.json: perception.s2_samples: not an integer"},
      {[](nlohmann::json& j) { j["gyro"]["noise_sigma_rad_s"] = nullptr; },
       "runs/x/error_model.json: gyro.noise_sigma_rad_s: not a number"},
      {[](nlohmann::json& j) { j["alternative"]["method"] = 1; }, "runs/x/error_model.json: alternative.method: not a string"},
      {[](nlohmann::json& j) { j["calibration"]["fit_coverage"]["covered"] = 0.5; },
       "runs/x/error_model.json: calibration.fit_coverage.covered: not an integer"},
      {[](nlohmann::json& j) { j["channels"]["bounds"]["rate"]["coverage_fraction"] = "all"; },
       "runs/x/error_model.json: channels.bounds.rate.coverage_fraction: not a number"},
      {[](nlohmann::json& j) { j.erase("min_coverage"); }, "runs/x/error_model.json: min_coverage: missing"},
      {[](nlohmann::json& j) { j = nlohmann::json::array(); },
       "runs/x/error_model.json: format: missing (the file is not a JSON object)"},
  };
  for (const auto& [edit, expected] : cases) {
    nlohmann::json j = ErrorModelRecordToJson(StageLikeRecord());
    edit(j);
    EXPECT_EQ(RecordErrorOf(j), expected);
  }
}

std::filesystem::path WriteSamplesFile(const std::string& name, const std::string& text) {
  const std::filesystem::path p = std::filesystem::temp_directory_path() / (name + "_" + std::to_string(::getpid()) + ".csv");
  std::ofstream(p, std::ios::binary) << text;
  return p;
}

TEST(ErrorSamplesCsv, WrittenAndReadBackIsTheSameFile) {
  const ErrorProfile p = StageLikeRecord().profile;
  std::vector<ErrorSample> s1 = {{0, Vec6::Constant(0.1), Vec6::Constant(0.01)}, {2, Vec6::Constant(0.3), Vec6::Zero()}};
  std::vector<ErrorSample> s2 = {{1, Vec6::Constant(1.0 / 3.0), Vec6::Constant(0.02)}};
  std::vector<ErrorSampleRow> rows = ErrorSampleRows(p, 1, s1);
  for (const auto& r : ErrorSampleRows(p, 2, s2)) rows.push_back(r);
  std::ostringstream out;
  WriteErrorSamplesCsv(out, rows);
  EXPECT_EQ(out.str().substr(0, out.str().find('\n')), "split,stamp,t,eta_norm,e_norm,bound");
  const std::filesystem::path path = WriteSamplesFile("rcvs_error_samples_roundtrip", out.str());
  const std::vector<ErrorSampleRow> back = ReadErrorSamplesCsv(path);
  ASSERT_EQ(back.size(), 3u);
  EXPECT_EQ(back[2].split, 2);
  EXPECT_EQ(back[2].stamp, 1);
  EXPECT_EQ(back[2].t, 25.0);
  std::ostringstream again;
  WriteErrorSamplesCsv(again, back);
  EXPECT_EQ(again.str(), out.str());
  std::filesystem::remove(path);
}

TEST(ErrorSamplesCsv, NamesTheFileAndTheColumnOfABadRow) {
  auto error_of = [](const std::string& text) -> std::string {
    const std::filesystem::path path = WriteSamplesFile("rcvs_error_samples_bad", text);
    std::string what = "no InputError";
    try {
      ReadErrorSamplesCsv(path);
    } catch (const InputError& e) {
      what = e.what();
    }
    std::filesystem::remove(path);
    return what.substr(what.find("rcvs_error_samples_bad"));
  };
  const std::string header = "split,stamp,t,eta_norm,e_norm,bound\n";
  const std::string pid = std::to_string(::getpid());
  EXPECT_EQ(error_of("split,stamp,t\n1,0,0\n"),
            "rcvs_error_samples_bad_" + pid + ".csv:1: expected the header 'split,stamp,t,eta_norm,e_norm,bound'");
  EXPECT_EQ(error_of(header + "3,0,0,0.1,0.1,0.2\n"),
            "rcvs_error_samples_bad_" + pid + ".csv: row 1: column 'split': 3 is not 1 or 2");
  EXPECT_EQ(error_of(header + "1,0.5,0,0.1,0.1,0.2\n"),
            "rcvs_error_samples_bad_" + pid + ".csv: row 1: column 'stamp': 0.5 is not an index");
  EXPECT_EQ(error_of(header + "1,0,0,x,0.1,0.2\n"),
            "rcvs_error_samples_bad_" + pid + ".csv:2: column 'eta_norm': 'x' is not a number");
}

}  // namespace
}  // namespace rcvs::errormodel
