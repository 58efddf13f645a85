// The stage registry's section declarations (src/pipeline/stages.cc) are what the runner hashes
// to decide that a cached stage is current: a section a stage reads but does not declare would
// let `rcvs run` keep a stale artifact after that section changed.  This test runs every stage
// of MakeStageRunner() on the tiny sweep scenario (bench/sweep/tiny.toml) twice: once with the
// scenario itself (all stages in order in one run directory), once alone with every field of every
// section the stage does NOT declare perturbed to another valid value, in that directory emptied
// and given only the files the first run of its declared upstream stages wrote, so an undeclared
// upstream stage is caught as well.  Every file the stage writes must come out the same, wall
// times aside.  A failure names the sections that change the stage's output on their own.
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>
#include <unistd.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/io.h"
#include "core/log.h"
#include "core/scenario.h"
#include "core/stage_runner.h"
#include "pipeline/pipeline.h"

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

std::vector<std::string> Split(const std::string& text, char sep) {
  std::vector<std::string> out;
  std::string cur;
  std::istringstream is(text);
  while (std::getline(is, cur, sep)) out.push_back(cur);
  return out;
}

/// Every regular file under `dir`, relative to it, with its bytes.
std::map<std::string, std::string> Files(const fs::path& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    const std::string rel = fs::relative(e.path(), dir).generic_string();
    if (rel.rfind(".rcvs/", 0) == 0) continue;  // the runner's stamps (this test calls def.run directly)
    out[rel] = rcvs::ReadFile(e.path(), rel);
  }
  return out;
}

/// The files of `after` that are new or changed since `before`: what one stage wrote.
std::map<std::string, std::string> Written(const std::map<std::string, std::string>& before,
                                           const std::map<std::string, std::string>& after) {
  std::map<std::string, std::string> out;
  for (const auto& [rel, bytes] : after) {
    auto it = before.find(rel);
    if (it == before.end() || it->second != bytes) out[rel] = bytes;
  }
  return out;
}

// Keys and CSV columns that hold wall-clock times (measured, so they differ between any two runs):
// "seconds", "*_seconds" (funnel.json's kappa_history, solver.total_seconds), and these.
const std::set<std::string> kWallTimeKeys = {"wall_time_s", "solve_time_s"};
bool IsWallTime(const std::string& key) {
  const std::string suffix = "seconds";
  return kWallTimeKeys.count(key) ||
         (key.size() >= suffix.size() && key.compare(key.size() - suffix.size(), suffix.size(), suffix) == 0);
}

void DropWallTimes(json& j) {
  if (j.is_object()) {
    std::vector<std::string> drop;
    for (auto& [k, v] : j.items())
      if (IsWallTime(k)) drop.push_back(k);
    for (const auto& k : drop) j.erase(k);
    for (auto& [k, v] : j.items()) DropWallTimes(v);
  } else if (j.is_array()) {
    for (auto& v : j) DropWallTimes(v);
  }
}

/// gnuplot names its data files in an SVG's <title>s: a scratch directory named after the process
/// and a counter (src/report/gnuplot.cc), different for every call.
std::string MaskScratchNames(const std::string& text) {
  // By hand: std::regex recurses per character and overflows the stack on a large SVG.
  const std::string prefix = "rcvs_report_";
  std::string out;
  size_t last = 0;
  for (size_t at = text.find(prefix); at != std::string::npos; at = text.find(prefix, last)) {
    size_t end = at + prefix.size();
    while (end < text.size() && (std::isdigit(static_cast<unsigned char>(text[end])) || text[end] == '_')) ++end;
    out += text.substr(last, at - last) + prefix + "N";
    last = end;
  }
  return out + text.substr(last);
}

std::string Base64Decode(const std::string& in) {
  static const std::string chars = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  int bits = 0, acc = 0;
  for (const char c : in) {
    const auto v = chars.find(c);
    if (v == std::string::npos) continue;  // padding
    acc = (acc << 6) | static_cast<int>(v);
    bits += 6;
    if (bits >= 8) {
      bits -= 8;
      out += static_cast<char>((acc >> bits) & 0xff);
    }
  }
  return out;
}

/// report.html embeds its SVG figures as base64 (decoded here, so their scratch names can be
/// masked) and shows the report stage's own wall time in the headline table.
std::string ComparableHtml(const std::string& html) {
  const std::string svg = "data:image/svg+xml;base64,";
  std::string out;
  size_t last = 0;
  for (size_t at = html.find(svg); at != std::string::npos; at = html.find(svg, last)) {
    const size_t begin = at + svg.size();
    const size_t end = html.find('"', begin);
    out += html.substr(last, at - last) + "data:image/svg+xml," + MaskScratchNames(Base64Decode(html.substr(begin, end - begin)));
    last = end;
  }
  out += html.substr(last);
  const std::string own_time = "<td>report: figures and renders</td>";
  const size_t row = out.find(own_time);
  if (row != std::string::npos) {
    const size_t value = out.find("<td>", row + own_time.size());
    const size_t value_end = out.find("</td>", value);
    if (value != std::string::npos && value_end != std::string::npos) out.replace(value, value_end - value, "<td>(wall time)");
  }
  return out;
}

/// A file's content with its wall times removed, for comparison: JSON without the wall-time keys,
/// CSV without the wall-time columns, anything else as it is.
std::string Comparable(const std::string& rel, const std::string& bytes) {
  const std::string ext = fs::path(rel).extension().string();
  if (ext == ".json") {
    json j = json::parse(bytes);
    DropWallTimes(j);
    return j.dump(1);
  }
  if (ext == ".csv") {
    std::vector<std::string> lines = Split(bytes, '\n');
    if (lines.empty()) return bytes;
    const std::vector<std::string> header = Split(lines[0], ',');
    std::vector<bool> keep(header.size(), true);
    for (size_t c = 0; c < header.size(); ++c) keep[c] = !IsWallTime(header[c]);
    std::string out;
    for (const auto& line : lines) {
      const std::vector<std::string> cells = Split(line, ',');
      for (size_t c = 0; c < cells.size(); ++c)
        if (c >= keep.size() || keep[c]) out += cells[c] + ",";
      out += "\n";
    }
    return out;
  }
  if (ext == ".svg") return MaskScratchNames(bytes);
  if (ext == ".html") return ComparableHtml(bytes);
  return bytes;
}

// The admissible values of the string fields that have a fixed list ("one of \"a\", \"b\"" in
// the field table), keyed by section.key.
std::map<std::string, std::vector<std::string>> StringChoices() {
  std::map<std::string, std::vector<std::string>> out;
  for (const auto& row : Split(rcvs::ScenarioFieldsMarkdown(), '\n')) {
    const auto tick = row.find("| `");
    const auto at = row.find("one of ");
    if (tick != 0 || at == std::string::npos) continue;
    const std::string name = row.substr(3, row.find('`', 3) - 3);
    const std::string list = row.substr(at + 7, row.find(" |", at) - at - 7);
    for (std::string c : Split(list, ',')) {
      c.erase(0, c.find_first_not_of(' '));
      out[name].push_back(c);  // with its quotes: a TOML string
    }
  }
  return out;
}

std::string FormatNumber(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  std::string s = buf;
  // A double field needs a TOML float (an integer literal is accepted for numbers too, but keep
  // the token a float when the original was one).
  if (s.find_first_of(".eEn") == std::string::npos) s += ".0";
  return s;
}

/// Candidate perturbations of one TOML value of SectionToToml, nearest first.  Numbers: a 5 %
/// relative change (0.01 from zero), integers ±1, then larger steps; arrays: the first element only (a direction is
/// normalised on use, so scaling a whole vector would change nothing; one element keeps the
/// inertia symmetric); booleans flipped; strings with a fixed list: the other values.
std::vector<std::string> Perturbations(const std::string& value, const std::vector<std::string>& choices) {
  if (value == "true") return {"false"};
  if (value == "false") return {"true"};
  if (!value.empty() && value[0] == '"') {
    std::vector<std::string> out;
    for (const auto& c : choices)
      if (c != value) out.push_back(c);
    return out;
  }
  // The first number token (of a scalar, a vector or a matrix).
  const auto begin = value.find_first_of("-0123456789");
  if (begin == std::string::npos) return {};
  const auto end = value.find_first_not_of("+-0123456789.eE", begin);
  const std::string token = value.substr(begin, end == std::string::npos ? std::string::npos : end - begin);
  const bool is_integer = token.find_first_of(".eE") == std::string::npos;
  std::vector<std::string> tokens;
  if (is_integer) {
    const long long v = std::stoll(token);
    // ×4 keeps a square (render.samples_per_pixel), ×2 a whole number of frames per interval.
    tokens = {std::to_string(v + 1), std::to_string(v - 1), std::to_string(4 * v), std::to_string(2 * v)};
  } else {
    const double v = std::stod(token);
    if (v == 0.0) {
      tokens = {FormatNumber(0.01), FormatNumber(-0.01)};
    } else {
      // ×2 and ×0.5 where 5 % breaks a whole-multiple rule (the horizon, the frame rates).
      tokens = {FormatNumber(v * 1.05), FormatNumber(v * 0.95), FormatNumber(v * 2), FormatNumber(v * 0.5)};
    }
  }
  std::vector<std::string> out;
  for (const auto& t : tokens) out.push_back(value.substr(0, begin) + t + (end == std::string::npos ? "" : value.substr(end)));
  return out;
}

struct Perturbed {
  rcvs::Scenario scenario;
  std::vector<std::string> changed;  ///< section.key
  std::vector<std::string> skipped;  ///< section.key: no perturbation passes validation
};

/// `base` with every field of the sections not in `declared` moved to another valid value.  A
/// field none of whose candidate values validates (with the fields changed before it) keeps its
/// value and is listed in `skipped` (and printed): on the tiny scenario only target.mesh, a file
/// name with no list of values.
Perturbed PerturbUndeclared(const rcvs::Scenario& base, const std::set<std::string>& declared) {
  static const auto choices = StringChoices();
  Perturbed p{base, {}, {}};
  for (const auto& section : rcvs::ScenarioSections()) {
    if (declared.count(section)) continue;
    for (const auto& line : Split(rcvs::SectionToToml(base, section), '\n')) {
      const auto eq = line.find(" = ");
      if (eq == std::string::npos) continue;
      const std::string key = line.substr(0, eq), value = line.substr(eq + 3);
      const std::string name = section + "." + key;
      auto it = choices.find(name);
      bool done = false;
      for (const auto& v : Perturbations(value, it == choices.end() ? std::vector<std::string>{} : it->second)) {
        try {
          p.scenario = rcvs::WithOverrides(p.scenario, {{name, v}});
          done = true;
          break;
        } catch (const rcvs::InputError&) {
          // out of range or inconsistent with another field: try the next candidate
        }
      }
      (done ? p.changed : p.skipped).push_back(name);
    }
  }
  return p;
}

struct TempDir {
  fs::path path;
  explicit TempDir(const std::string& prefix) {
    path = fs::temp_directory_path() / (prefix + std::to_string(::getpid()));
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() { fs::remove_all(path); }
};

using FileMap = std::map<std::string, std::string>;  // relative path -> bytes

struct StageRun {
  int status = -1;
  std::string error;  ///< the exception's message when the stage threw
  FileMap written;    ///< the files it wrote (new or changed)
};

/// Runs one stage function (no stamp, no skipping: what the stage itself writes) in `dir`, made
/// to hold exactly `inputs` first.
StageRun RunStageIn(const rcvs::StageDef& def, const rcvs::Scenario& scenario, const fs::path& dir, const FileMap& inputs) {
  fs::remove_all(dir);
  fs::create_directories(dir);
  for (const auto& [rel, bytes] : inputs) {
    fs::create_directories((dir / rel).parent_path());
    std::ofstream(dir / rel, std::ios::binary) << bytes;
  }
  rcvs::RunContext ctx;
  ctx.scenario = scenario;
  ctx.out_dir = dir;
  ctx.threads = 2;
  ctx.force = true;
  ctx.quiet = true;
  StageRun r;
  const FileMap before = Files(dir);
  try {
    r.status = def.run(ctx);
  } catch (const std::exception& e) {
    r.error = e.what();
  }
  r.written = Written(before, Files(dir));
  return r;
}

/// The files on which two runs of one stage differ (wall times aside); "" when they agree.
std::string Differences(const StageRun& a, const StageRun& b) {
  if (a.error != b.error) return "exception '" + a.error + "' vs '" + b.error + "'";
  if (a.status != b.status) return "exit status " + std::to_string(a.status) + " vs " + std::to_string(b.status);
  std::set<std::string> names;
  for (const auto& [rel, bytes] : a.written) names.insert(rel);
  for (const auto& [rel, bytes] : b.written) names.insert(rel);
  std::string out;
  for (const auto& rel : names) {
    const auto x = a.written.find(rel);
    const auto y = b.written.find(rel);
    if (x == a.written.end() || y == b.written.end()) {
      out += " " + rel + " (written by one run only)";
    } else if (Comparable(rel, x->second) != Comparable(rel, y->second)) {
      out += " " + rel;
    }
  }
  return out;
}

/// The stages run once, in data-flow order, on `scenario` in `work`: what each one wrote.
struct RealRun {
  std::map<std::string, FileMap> written;  // stage -> its files
  FileMap all;                             // every file of the run
};

RealRun RunAll(const rcvs::StageRunner& runner, const rcvs::Scenario& scenario, const fs::path& work) {
  RealRun r;
  for (const auto& def : runner.stages()) {
    const StageRun run = RunStageIn(def, scenario, work, r.all);
    if (!run.error.empty() || run.status != 0) {
      throw std::runtime_error(def.name + " failed on the unperturbed scenario: " + run.error);
    }
    r.written[def.name] = run.written;
    for (const auto& [rel, bytes] : run.written) r.all[rel] = bytes;
  }
  return r;
}

/// Runs `def` with the sections it does not declare perturbed, in `work` holding only what its
/// declared upstream stages wrote in `real`, and fails when it writes anything else than `expected`.
void CheckStage(const rcvs::StageDef& def, const rcvs::Scenario& scenario, const RealRun& real, const StageRun& expected,
                const fs::path& work, const std::string& tag) {
  SCOPED_TRACE("stage " + def.name + " (" + tag + ")");
  std::set<std::string> declared(def.sections.begin(), def.sections.end());
  std::vector<std::string> upstream = def.upstream;
  for (const auto& c : def.conditional) {
    if (!c.when(scenario)) continue;
    declared.insert(c.sections.begin(), c.sections.end());
    upstream.insert(upstream.end(), c.upstream.begin(), c.upstream.end());
  }
  FileMap inputs;
  for (const auto& up : upstream) inputs.insert(real.written.at(up).begin(), real.written.at(up).end());

  const Perturbed p = PerturbUndeclared(scenario, declared);
  ASSERT_FALSE(p.changed.empty()) << def.name << ": nothing to perturb";
  const StageRun moved = RunStageIn(def, p.scenario, work, inputs);
  const std::string diff = Differences(expected, moved);
  if (!diff.empty()) {
    // Name the culprit: the same inputs unperturbed (a stage that is not reproducible, or that
    // reads an undeclared upstream stage's file), then one undeclared section at a time.
    const StageRun control = RunStageIn(def, scenario, work, inputs);
    std::string culprits;
    for (const auto& section : rcvs::ScenarioSections()) {
      if (declared.count(section)) continue;
      std::set<std::string> all_but_one;
      for (const auto& s : rcvs::ScenarioSections())
        if (s != section) all_but_one.insert(s);
      const StageRun one = RunStageIn(def, PerturbUndeclared(scenario, all_but_one).scenario, work, inputs);
      if (!Differences(control, one).empty()) culprits += " [" + section + "]";
    }
    const std::string unperturbed = Differences(expected, control);
    ADD_FAILURE() << def.name << " changes when the sections it does not declare change:" << diff
                  << "\nwith only its declared upstream stages' files and nothing perturbed: "
                  << (unperturbed.empty() ? "equal" : unperturbed)
                  << "\nundeclared sections that change it alone:" << (culprits.empty() ? " none" : culprits)
                  << "\n(declare them in src/pipeline/stages.cc)";
  }
  std::string skipped;
  for (const auto& n : p.skipped) skipped += " " + n;
  std::printf("[sections] %s %s: %zu files, %s; %zu fields perturbed; not perturbable:%s\n", tag.c_str(),
              def.name.c_str(), expected.written.size(), diff.empty() ? "equal" : "DIFFERENT", p.changed.size(),
              skipped.empty() ? " none" : skipped.c_str());
}

rcvs::Scenario Tiny() {
  spdlog::set_level(spdlog::level::warn);  // the stages' progress lines would bury the findings
  return rcvs::LoadScenario(std::string(RCVS_SOURCE_DIR) + "/bench/sweep/tiny.toml");
}

// One directory for every run: a stage may write its run directory's name into an artifact
// (report.html does), which must not count as a difference.
struct Shared {
  TempDir work{"rcvs_sections_"};
  rcvs::StageRunner runner = rcvs::pipeline::MakeStageRunner();
  rcvs::Scenario tiny = Tiny();
  RealRun real = RunAll(runner, tiny, work.path);
};
Shared& SharedRun() {
  static Shared s;
  return s;
}

// Vision in the loop off (the tiny scenario's verify.vision_runs = 0): verify must not depend on
// [target], [render], [gyro], [controller] or the CNN.
TEST(SectionDeclarations, EveryStageReadsOnlyTheSectionsItDeclares) {
  Shared& s = SharedRun();
  for (const auto& def : s.runner.stages()) {
    StageRun expected;
    expected.status = 0;
    expected.written = s.real.written.at(def.name);
    CheckStage(def, s.tiny, s.real, expected, s.work.path, "vision off");
  }
}

// Vision in the loop on: verify then declares [target], [render], [gyro], [controller] and the
// train stage, and must still read nothing else.  The two scenarios differ in verify.vision_runs
// and verify.mc_runs only, which no upstream stage reads (errmodel declares [verify] for
// verify.vision_rate_hz alone), so the upstream files of the run above serve here too.
TEST(SectionDeclarations, VerifyWithVisionReadsOnlyTheSectionsItDeclares) {
  Shared& s = SharedRun();
  const rcvs::Scenario vision = rcvs::WithOverrides(s.tiny, {{"verify.vision_runs", "1"}, {"verify.mc_runs", "4"}});
  const rcvs::StageDef& verify = s.runner.Find("verify");
  const StageRun expected = RunStageIn(verify, vision, s.work.path, s.real.all);
  ASSERT_EQ(expected.error, "");
  // 0, or 1 when the tiny scenario's CNN (a few epochs) takes its one vision run out of the
  // funnel: either way the stage ran to its verdict, which the perturbed runs must reproduce.
  ASSERT_LE(expected.status, 1);
  CheckStage(verify, vision, s.real, expected, s.work.path, "vision on");
}

}  // namespace
