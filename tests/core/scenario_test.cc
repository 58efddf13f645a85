// Tests of src/core/scenario.cc: the corpus of bad scenario files (docs/scenario.md § Errors), the
// TOML round trip, partial files, and docs/scenario.md staying in step with the schema.
//
// Corpus (tests/core/data/bad_scenarios/NN_name.toml).  Line 1 of every file is
//   # expect: <message without the leading file name>
// e.g. "# expect: :3:14: orbit.altitude_m: expected a number, got a string".  The test requires the
// InputError's message to be exactly "<source>" followed by text that starts with <expect>, so the
// line:col is asserted too (": field: ..." with no line:col when the file does not set the field
// the message names).  Optional further lines "# not: <text>" must not appear in the message
// (used to check that no "did you mean" is offered when nothing is close).
#include "core/scenario.h"

#include <algorithm>
#include <cmath>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/bad_scenarios.h"
#include "core/error.h"

namespace rcvs {
namespace {

namespace fs = std::filesystem;

using testing::CorpusDir;
using testing::ReadText;

std::vector<std::string> CorpusFiles() {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(CorpusDir())) {
    if (e.path().extension() == ".toml") names.push_back(e.path().filename().string());
  }
  std::sort(names.begin(), names.end());
  return names;
}

struct Expectation {
  std::string expect;            // the message after the source name starts with this
  std::vector<std::string> not_;  // none of these may appear
};

Expectation ReadExpectation(const std::string& text) {
  Expectation e;
  std::istringstream in(text);
  std::string line;
  bool first = true;
  while (std::getline(in, line)) {
    const std::string expect_tag = "# expect: ";
    const std::string not_tag = "# not: ";
    if (first) {
      if (line.rfind(expect_tag, 0) == 0) e.expect = line.substr(expect_tag.size());
      first = false;
    } else if (line.rfind(not_tag, 0) == 0) {
      e.not_.push_back(line.substr(not_tag.size()));
    } else {
      break;
    }
  }
  return e;
}

// Runs `f`, which must throw InputError; returns its message ("" and a failure otherwise).
template <typename F>
std::string InputErrorMessage(F&& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "threw something other than InputError: " << e.what();
    return "";
  }
  ADD_FAILURE() << "did not throw";
  return "";
}

void ExpectCorpusMessage(const std::string& message, const std::string& source, const Expectation& e) {
  EXPECT_EQ(message.find('\n'), std::string::npos) << "not a single line: " << message;
  EXPECT_EQ(message.find('\r'), std::string::npos) << "not a single line: " << message;
  ASSERT_EQ(message.rfind(source, 0), 0u) << "does not start with the source '" << source << "': " << message;
  const std::string rest = message.substr(source.size());
  EXPECT_EQ(rest.rfind(e.expect, 0), 0u) << "expected <source>" << e.expect << "\n     got " << message;
  for (const auto& n : e.not_) EXPECT_EQ(message.find(n), std::string::npos) << "must not contain '" << n << "': " << message;
}

TEST(ScenarioCorpus, HasAtLeastTwentyFilesEachWithAnExpectation) {
  const auto files = CorpusFiles();
  EXPECT_GE(files.size(), 20u);
  for (const auto& name : files) {
    const Expectation e = ReadExpectation(ReadText(CorpusDir() / name));
    EXPECT_FALSE(e.expect.empty()) << name << ": line 1 must be '# expect: <message>'";
    // The expectation names the problem, not just a location.
    EXPECT_GT(e.expect.size(), 12u) << name;
  }
}

class BadScenario : public ::testing::TestWithParam<std::string> {};

TEST_P(BadScenario, ParseScenarioThrowsOneLineInputErrorWithTheExpectedMessage) {
  const std::string text = ReadText(CorpusDir() / GetParam());
  const Expectation e = ReadExpectation(text);
  ASSERT_FALSE(e.expect.empty());
  const std::string msg = InputErrorMessage([&] { ParseScenario(text, GetParam()); });
  ExpectCorpusMessage(msg, GetParam(), e);
}

TEST_P(BadScenario, LoadScenarioThrowsOneLineInputErrorNamingThePath) {
  const std::string path = (CorpusDir() / GetParam()).string();
  const Expectation e = ReadExpectation(ReadText(path));
  ASSERT_FALSE(e.expect.empty());
  const std::string msg = InputErrorMessage([&] { LoadScenario(path); });
  ExpectCorpusMessage(msg, path, e);
}

INSTANTIATE_TEST_SUITE_P(Corpus, BadScenario, ::testing::ValuesIn(CorpusFiles()),
                         [](const ::testing::TestParamInfo<std::string>& info) {
                           std::string n = fs::path(info.param).stem().string();
                           for (char& c : n)
                             if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
                           return "f" + n;
                         });

TEST(Scenario, MeshPathIsRelativeToTheScenarioFile) {
  const fs::path dir = fs::temp_directory_path() / "rcvs_scenario_mesh_path";
  fs::create_directories(dir / "sub");
  {
    std::ofstream out(dir / "sub" / "s.toml");
    out << "[target]\nmesh = \"meshes/sat.obj\"\n";
  }
  // A mesh that is not there is an error of the scenario, named with its resolved path.
  try {
    (void)LoadScenario((dir / "sub" / "s.toml").string());
    ADD_FAILURE() << "a missing mesh file was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("s.toml: target.mesh: '" +
                                         fs::absolute(dir / "sub" / "meshes" / "sat.obj").lexically_normal().string() +
                                         "' is not a file"),
              std::string::npos)
        << e.what();
  }
  fs::create_directories(dir / "sub" / "meshes");
  std::ofstream(dir / "sub" / "meshes" / "sat.obj") << "v 0 0 0\n";
  const Scenario s = LoadScenario((dir / "sub" / "s.toml").string());
  EXPECT_EQ(s.target.mesh, fs::absolute(dir / "sub" / "meshes" / "sat.obj").lexically_normal().string());
  EXPECT_EQ(ParseScenario("[target]\nmesh = \"/abs/sat.obj\"\n").target.mesh, "/abs/sat.obj");
  fs::remove_all(dir);
}

// Every choice is an enum read through its one table: each name parses to a value that writes
// back as the same name, "auto" is nullopt where the pipeline may choose, and an unknown name is
// one line naming the field and the allowed values.
template <class E>
void ExpectTableIsABijection() {
  std::vector<std::string> names = EnumNameList<E>();
  for (const auto& n : names) {
    const auto v = TryParseEnum<E>(n);
    ASSERT_TRUE(v.has_value()) << n;
    EXPECT_EQ(EnumName(*v), n);
  }
  std::sort(names.begin(), names.end());
  EXPECT_EQ(std::adjacent_find(names.begin(), names.end()), names.end()) << "a name twice";
  EXPECT_FALSE(TryParseEnum<E>("auto").has_value()) << "\"auto\" is the optional's, not a value's";
}

TEST(Scenario, ChoicesAreEnumsNamedByOneTable) {
  ExpectTableIsABijection<TruthModel>();
  ExpectTableIsABijection<ErrorModelMethod>();
  ExpectTableIsABijection<SdpBackendKind>();
  ExpectTableIsABijection<ErrorModelSource>();
  ExpectTableIsABijection<NonlinearityChannel>();
  ExpectTableIsABijection<GainSource>();
  const Scenario s = ParseScenario(
      "[orbit]\ntruth_model = \"two-body\"\n[errmodel]\nmethod = \"lipschitz\"\n[synthesis]\nsolver = \"dsdp\"\n"
      "error_model = \"learned\"\nnonlinearity_channel = \"paper\"\ngain_schedule = \"lmi\"\n");
  EXPECT_EQ(s.orbit.truth_model, TruthModel::kTwoBody);
  EXPECT_EQ(s.errmodel.method, ErrorModelMethod::kLipschitz);
  EXPECT_EQ(s.synthesis.solver, SdpBackendKind::kDsdp);
  EXPECT_EQ(s.synthesis.error_model, ErrorModelSource::kLearned);
  EXPECT_EQ(s.synthesis.nonlinearity_channel, NonlinearityChannel::kPaper);
  EXPECT_EQ(s.synthesis.gain_schedule, GainSource::kLmi);
  EXPECT_EQ(ScenarioToToml(ParseScenario(ScenarioToToml(s, false)), false), ScenarioToToml(s, false));
  const Scenario d = DefaultScenario();
  EXPECT_FALSE(d.synthesis.error_model.has_value());
  EXPECT_FALSE(d.synthesis.nonlinearity_channel.has_value());
  EXPECT_FALSE(d.synthesis.gain_schedule.has_value());
  const std::string text = ScenarioToToml(d, false);
  EXPECT_NE(text.find("gain_schedule = \"auto\""), std::string::npos);
  EXPECT_NE(text.find("solver = \"sdpa\""), std::string::npos);
  EXPECT_EQ(ParseScenario("[synthesis]\ngain_schedule = \"auto\"\n").synthesis.gain_schedule, std::nullopt);
  try {
    (void)ParseScenario("[synthesis]\ngain_schedule = \"lqr\"\n", "x.toml");
    ADD_FAILURE() << "an unknown gain schedule was accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()),
              "x.toml:2:17: synthesis.gain_schedule: 'lqr' is not one of \"auto\", \"lmi\", \"tracking\" (did you mean "
              "'lmi'?)");
  }
  EXPECT_THROW((void)ParseChoice<GainSource>("lqr", "--gain"), InputError);
  EXPECT_EQ(ParseChoice<GainSource>("tracking", "--gain"), GainSource::kTracking);
}

TEST(CameraConfig, DefaultHalfFieldOfViewIsExactlyHalfTheFov) {
  EXPECT_EQ(CameraConfig{}.MinHalfFovDeg(), 20.0);
  EXPECT_EQ(CameraConfig{}.Cx(), 64.0);
  EXPECT_EQ(CameraConfig{}.Fx(), CameraConfig{}.Fy());
}

TEST(CameraConfig, NonSquareCalibratedCameraIsAcceptedWithItsSmallestHalfAngle) {
  const Scenario s = ParseScenario(
      "[camera]\nwidth_px = 160\nheight_px = 120\nfx_px = 180.0\nfy_px = 176.0\ncx_px = 78.5\ncy_px = 58.0\nk1 = -0.08\n");
  EXPECT_NEAR(s.camera.MinHalfFovDeg(), std::atan(58.0 / 176.0) * 180.0 / M_PI, 1e-12);
  // The fov_deg camera with a non-square sensor: the vertical half-angle is the smaller.
  const Scenario wide = ParseScenario("[camera]\nwidth_px = 160\nheight_px = 96\n");
  EXPECT_NEAR(wide.camera.MinHalfFovDeg(), std::atan(48.0 / wide.camera.Fy()) * 180.0 / M_PI, 1e-12);
  EXPECT_LT(wide.camera.MinHalfFovDeg(), 20.0);
}

// A removed setting in a file of an older version is ignored (with a warning), not an error; an
// unknown key still is.
TEST(Scenario, ARemovedKeyIsIgnoredAndAnUnknownOneIsNot) {
  const Scenario s = ParseScenario("[synthesis]\ngamma_safety_factor = 1.25\nmu = 0.2\n", "old.toml");
  EXPECT_EQ(s.synthesis.mu, 0.2);
  EXPECT_EQ(ScenarioToToml(s, false), ScenarioToToml(ParseScenario("[synthesis]\nmu = 0.2\n"), false));
  EXPECT_THROW(ParseScenario("[synthesis]\ngamma_safety_fact = 1.25\n", "typo.toml"), InputError);
}

TEST(Scenario, DefaultPassesValidate) {
  const auto err = DefaultScenario().Validate();
  EXPECT_FALSE(err.has_value()) << *err;
}

TEST(Scenario, DefaultRoundTripsThroughToml) {
  for (const bool comments : {true, false}) {
    const std::string text = ScenarioToToml(DefaultScenario(), comments);
    EXPECT_EQ(ScenarioToToml(ParseScenario(text, "default.toml"), comments), text) << "comments=" << comments;
  }
}

TEST(Scenario, NonDefaultValuesRoundTripAtFullPrecision) {
  Scenario s = DefaultScenario();
  s.orbit.altitude_m = 512345.678901234567;
  s.orbit.inclination_deg = 0.1 + 0.2;  // 0.30000000000000004
  s.orbit.truth_model = TruthModel::kTwoBody;
  s.orbit.j2 = true;
  s.ego.inertia_kg_m2 << 900.0, 1.0 / 3.0, 0.0,  //
      1.0 / 3.0, 800.0, -2.5,                    //
      0.0, -2.5, 700.0;
  s.target.sigma_TH = Vec3(0.1, -0.2, 1e-17);
  s.initial.omega_BR_B_rad_s = Vec3(1e-4, 0.0, -3e-5);
  s.seeds.base = 9007199254740991;  // 2^53 - 1
  ASSERT_FALSE(s.Validate().has_value()) << *s.Validate();
  const std::string text = ScenarioToToml(s);
  const Scenario back = ParseScenario(text, "roundtrip.toml");
  EXPECT_EQ(ScenarioToToml(back), text);
  EXPECT_EQ(back.orbit.altitude_m, s.orbit.altitude_m);
  EXPECT_EQ(back.orbit.inclination_deg, s.orbit.inclination_deg);
  EXPECT_EQ(back.ego.inertia_kg_m2, s.ego.inertia_kg_m2);
  EXPECT_EQ(back.target.sigma_TH, s.target.sigma_TH);
  EXPECT_EQ(back.seeds.base, s.seeds.base);
}

TEST(Scenario, PartialFileOverridesOnlyTheFieldsItSets) {
  const Scenario s = ParseScenario(
      "[orbit]\n"
      "altitude_m = 700e3\n"
      "[camera]\n"
      "width_px = 256\n"
      "height_px = 256\n",
      "partial.toml");
  Scenario expected = DefaultScenario();
  expected.orbit.altitude_m = 700e3;
  expected.camera.width_px = 256;
  expected.camera.height_px = 256;
  EXPECT_EQ(ScenarioToToml(s, false), ScenarioToToml(expected, false));
  EXPECT_EQ(s.orbit.altitude_m, 700e3);
  EXPECT_EQ(s.orbit.inclination_deg, DefaultScenario().orbit.inclination_deg);
}

TEST(Scenario, WithOverridesChangesOnlyTheNamedFieldsOnTopOfTheBase) {
  Scenario base = DefaultScenario();
  base.orbit.altitude_m = 650e3;  // not the default: the base must survive the overrides
  const Scenario s = WithOverrides(base, {{"camera.fov_deg", "30"}, {"synthesis.solver", "\"dsdp\""},
                                          {"camera.fov_deg", "32.5"}});
  Scenario expected = base;
  expected.camera.fov_deg = 32.5;  // applied in order
  expected.synthesis.solver = SdpBackendKind::kDsdp;
  EXPECT_EQ(ScenarioToToml(s, false), ScenarioToToml(expected, false));
}

TEST(Scenario, WithOverridesRejectsUnknownFieldsBadValuesAndBadKeysInOneLine) {
  const Scenario base = DefaultScenario();
  std::string msg = InputErrorMessage([&] { WithOverrides(base, {{"camera.fov_dg", "30"}}, "case a"); });
  EXPECT_NE(msg.find("case a"), std::string::npos) << msg;
  EXPECT_NE(msg.find("camera.fov_dg: unknown key"), std::string::npos) << msg;
  msg = InputErrorMessage([&] { WithOverrides(base, {{"camera.fov_deg", "-5"}}, "case b"); });
  EXPECT_NE(msg.find("camera.fov_deg"), std::string::npos) << msg;
  msg = InputErrorMessage([&] { WithOverrides(base, {{"fov_deg", "30"}}, "case c"); });
  EXPECT_NE(msg.find("section.key"), std::string::npos) << msg;
  EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
}

TEST(Scenario, EmptyFileIsTheDefault) {
  EXPECT_EQ(ScenarioToToml(ParseScenario("", "empty.toml")), ScenarioToToml(DefaultScenario()));
  EXPECT_EQ(ScenarioToToml(ParseScenario("# only a comment\n\n[orbit]\n", "c.toml")),
            ScenarioToToml(DefaultScenario()));
}

TEST(Scenario, IntegersAreAcceptedForFloatFields) {
  const Scenario s = ParseScenario(
      "[orbit]\n"
      "altitude_m = 600000\n"
      "[ego]\n"
      "inertia_kg_m2 = [[900, 0, 0], [0, 800, 0], [0, 0, 700]]\n"
      "[target]\n"
      "sigma_TH = [0, 0, 1]\n"
      "[horizon]\n"
      "duration_s = 40\n"
      "output_step_s = 1\n"
      "integration_step_s = 1\n",
      "ints.toml");
  EXPECT_EQ(s.orbit.altitude_m, 600000.0);
  EXPECT_EQ(s.ego.inertia_kg_m2(1, 1), 800.0);
  EXPECT_EQ(s.ego.inertia_kg_m2(2, 2), 700.0);
  EXPECT_EQ(s.target.sigma_TH, Vec3(0.0, 0.0, 1.0));
  EXPECT_EQ(s.horizon.duration_s, 40.0);
  EXPECT_EQ(s.horizon.output_step_s, 1.0);
}

TEST(Scenario, MissingFileGivesInputErrorNamingThePath) {
  const std::string path = (fs::temp_directory_path() / "rcvs_no_such_dir" / "no_such_scenario.toml").string();
  const std::string msg = InputErrorMessage([&] { LoadScenario(path); });
  EXPECT_NE(msg.find("'" + path + "'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("cannot open"), std::string::npos) << msg;
  EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
}

TEST(Scenario, DirectoryIsNotAcceptedAsAnEmptyScenario) {
  const std::string path = CorpusDir().string();
  const std::string msg = InputErrorMessage([&] { LoadScenario(path); });
  EXPECT_NE(msg.find("'" + path + "' is a directory"), std::string::npos) << msg;
}

TEST(Scenario, ControlCharactersInTheSourceNameAreEscaped) {
  const std::string msg = InputErrorMessage([] { ParseScenario("[orbit]\nj2 = 1\n", "a\nb.toml"); });
  EXPECT_EQ(msg.rfind("a\\nb.toml:2:6: orbit.j2: ", 0), 0u) << msg;
}

TEST(Scenario, FieldsMarkdownEqualsTheTableInDocsScenarioMd) {
  const std::string doc = ReadText(fs::path(RCVS_SOURCE_DIR) / "docs" / "scenario.md");
  const std::string begin = "<!-- BEGIN FIELDS (generated by: rcvs scenario --print-docs) -->\n";
  const std::string end = "<!-- END FIELDS -->";
  const auto b = doc.find(begin);
  ASSERT_NE(b, std::string::npos) << "docs/scenario.md lacks the line " << begin;
  const auto e = doc.find(end, b);
  ASSERT_NE(e, std::string::npos) << "docs/scenario.md lacks the line " << end;
  const std::string table = doc.substr(b + begin.size(), e - b - begin.size());
  EXPECT_EQ(table, ScenarioFieldsMarkdown())
      << "docs/scenario.md is out of date: replace the table between the markers with the output of "
         "`rcvs scenario --print-docs`";
}

TEST(Scenario, FieldsMarkdownListsEveryFieldOfTheDefaultToml) {
  // Every "key = value" line of the default TOML appears as a row `section.key`.
  const std::string md = ScenarioFieldsMarkdown();
  std::istringstream in(ScenarioToToml(DefaultScenario(), false));
  std::string line, section;
  int rows = 0;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    if (line.front() == '[') {
      section = line.substr(1, line.size() - 2);
      continue;
    }
    const std::string key = line.substr(0, line.find(" = "));
    EXPECT_NE(md.find("| `" + section + "." + key + "` |"), std::string::npos) << section << "." << key;
    ++rows;
  }
  EXPECT_EQ(static_cast<long>(std::count(md.begin(), md.end(), '\n')), rows + 2);  // + header and rule
}

}  // namespace
}  // namespace rcvs
