#include "core/stage_runner.h"

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/hash.h"
#include "core/io.h"
#include "core/log.h"

namespace rcvs {

namespace fs = std::filesystem;

std::string HashHex(const std::string& data) {
  const std::uint64_t h = Fnv1a64(data);
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

std::string HashFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return "missing";
  std::ostringstream ss;
  ss << in.rdbuf();
  return HashHex(ss.str());
}

std::int64_t ParseSeed(const std::string& text, const std::string& option) {
  constexpr std::int64_t kMax = std::int64_t{1} << 53;  // seeds.base's range: exact in a double
  const bool digits = !text.empty() && text.size() <= 16 &&
                      std::all_of(text.begin(), text.end(), [](char c) { return c >= '0' && c <= '9'; });
  const std::int64_t v = digits ? std::stoll(text) : -1;
  if (!digits || v > kMax) {
    throw InputError(option + ": '" + text + "' is not a whole number in 0.." + std::to_string(kMax) +
                     " (the range of seeds.base)");
  }
  return v;
}

RunContext MakeRunContext(RunContextRequest r) {
  const std::string& pre = r.option_prefix;
  if (r.threads < 1 || r.threads > 256) {
    throw InputError(pre + "threads: " + std::to_string(r.threads) + " is not in 1..256");
  }
  if (!r.seed.empty()) r.scenario.seeds.base = ParseSeed(r.seed, pre + "seed");
  if (r.out_dir.empty()) throw InputError(pre + "out: the run directory must not be empty");
  std::error_code ec;
  if (fs::exists(r.out_dir, ec) && !fs::is_directory(r.out_dir, ec)) {
    throw InputError(pre + "out: '" + r.out_dir + "' exists and is not a directory");
  }
  RequireWritableLocation(pre + "out", r.out_dir);
  RunContext ctx;
  ctx.scenario = std::move(r.scenario);
  ctx.out_dir = r.out_dir;
  ctx.threads = r.threads;
  ctx.force = r.force;
  ctx.quiet = r.quiet;
  return ctx;
}

std::string HashDirectory(const fs::path& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return "missing";
  std::vector<std::string> files;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (e.is_regular_file()) files.push_back(fs::relative(e.path(), dir).generic_string());
  }
  std::sort(files.begin(), files.end());
  std::string data;
  for (const auto& f : files) data += f + " " + HashFile(dir / f) + "\n";
  return HashHex(data);
}

namespace {
fs::path StampPath(const RunContext& ctx, const std::string& stage) {
  return ctx.out_dir / ".rcvs" / (stage + ".stamp.json");
}
}  // namespace

void StageRunner::Add(StageDef def) {
  for (const auto& up : def.upstream) Find(up);  // upstream must already be registered
  for (const auto& c : def.conditional)
    for (const auto& up : c.upstream) Find(up);
  stages_.push_back(std::move(def));
}

const StageDef& StageRunner::Find(const std::string& name) const {
  for (const auto& s : stages_)
    if (s.name == name) return s;
  std::string known;
  for (const auto& s : stages_) known += (known.empty() ? "" : ", ") + s.name;
  throw InputError("--from: unknown stage '" + name + "' (stages: " + known + ")");
}

std::string StageRunner::InputHash(const StageDef& def, const RunContext& ctx) const {
  std::string data = std::string(kArtifactVersion) + "\nstage " + def.name + "\n";
  if (!def.code_version.empty()) data += "code " + def.code_version + "\n";
  std::vector<std::string> sections = def.sections, upstream = def.upstream;
  for (const auto& c : def.conditional) {
    if (!c.when(ctx.scenario)) continue;
    sections.insert(sections.end(), c.sections.begin(), c.sections.end());
    upstream.insert(upstream.end(), c.upstream.begin(), c.upstream.end());
  }
  for (const auto& sec : sections) data += SectionToToml(ctx.scenario, sec);
  // A mesh target is a file: its bytes, not only its name, decide the images.
  const bool uses_target = std::find(sections.begin(), sections.end(), "target") != sections.end();
  if (uses_target && !ctx.scenario.target.mesh.empty()) data += "mesh " + HashFile(ctx.scenario.target.mesh) + "\n";
  for (const auto& up : upstream) {
    const StageDef& u = Find(up);
    for (const auto& a : u.artifacts) data += up + "/" + a + " " + HashFile(ctx.out_dir / a) + "\n";
    for (const auto& d : u.artifact_dirs) data += up + "/" + d + "/ " + HashDirectory(ctx.out_dir / d) + "\n";
  }
  return HashHex(data);
}

std::string StageRunner::CodeVersions() const {
  std::string out;
  for (const auto& s : stages_) {
    if (!s.code_version.empty()) out += (out.empty() ? "" : " ") + s.name + "-" + s.code_version;
  }
  return out;
}

bool StageRunner::IsCurrent(const StageDef& def, const RunContext& ctx) const {
  std::ifstream in(StampPath(ctx, def.name));
  if (!in) return false;
  // A stamp that does not parse, or whose fields have the wrong type, is not current: the stage
  // re-runs (it is the runner's cache, not an input).
  try {
    nlohmann::json stamp;
    in >> stamp;
    if (stamp.value("input_hash", "") != InputHash(def, ctx)) return false;
    if (stamp.value("status", -1) != 0) return false;
    for (const auto& a : def.artifacts) {
      if (!stamp.contains("artifacts") || stamp["artifacts"].value(a, "") != HashFile(ctx.out_dir / a)) return false;
    }
    for (const auto& d : def.artifact_dirs) {
      if (!stamp.contains("artifacts") || stamp["artifacts"].value(d + "/", "") != HashDirectory(ctx.out_dir / d)) {
        return false;
      }
    }
  } catch (const nlohmann::json::exception&) {
    return false;
  }
  return true;
}

StageOutcome StageRunner::Run(const std::string& name, const RunContext& ctx) const {
  const StageDef& def = Find(name);
  StageOutcome out{name};
  if (!ctx.force && IsCurrent(def, ctx)) {
    out.skipped = true;
    out.status = 0;
    spdlog::info("stage {}: up to date, skipped", name);
    return out;
  }
  const std::string input_hash = InputHash(def, ctx);
  fs::remove(StampPath(ctx, name));  // an interrupted re-run must not leave a stale stamp
  spdlog::info("stage {}: running", name);
  Stopwatch clock;
  out.status = def.run(ctx);
  out.seconds = clock.Seconds();
  spdlog::info("stage {}: {} in {:.2f} s", name, out.status == 0 ? "done" : "FAILED", out.seconds);
  if (out.status == 0) WriteStamp(def, ctx, input_hash, out.seconds);
  return out;
}

void StageRunner::WriteStamp(const StageDef& def, const RunContext& ctx, const std::string& input_hash,
                             double seconds) const {
  nlohmann::json stamp;
  stamp["stage"] = def.name;
  stamp["input_hash"] = input_hash;
  stamp["status"] = 0;
  stamp["seconds"] = seconds;
  for (const auto& a : def.artifacts) stamp["artifacts"][a] = HashFile(ctx.out_dir / a);
  for (const auto& d : def.artifact_dirs) stamp["artifacts"][d + "/"] = HashDirectory(ctx.out_dir / d);
  WriteFileAtomic(StampPath(ctx, def.name), stamp.dump(2) + "\n");
}

std::vector<StageOutcome> StageRunner::RunAll(const RunContext& ctx, const std::string& from) const {
  std::vector<StageOutcome> outcomes;
  bool started = from.empty();
  if (!from.empty()) Find(from);
  for (const auto& def : stages_) {
    if (!started && def.name == from) started = true;
    RunContext c = ctx;
    // --from STAGE redoes STAGE and everything after it; the stages before it run only if stale.
    if (!from.empty()) c.force = started;
    StageOutcome o = Run(def.name, c);
    outcomes.push_back(o);
    if (o.status != 0) break;
  }
  return outcomes;
}

}  // namespace rcvs
