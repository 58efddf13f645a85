// The stage runner (README.md § What is there today): stages run in data-flow order in one run
// directory; a stage is skipped when its inputs — its scenario sections and its upstream artifacts
// — hash to what its stamp recorded and its artifacts are intact.  Stamps are written after the
// artifacts, each atomically, so an interrupted stage is simply re-run.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "core/scenario.h"

namespace rcvs {

class Cluster;

/// FNV-1a 64-bit content hash, as 16 hex digits.
std::string HashHex(const std::string& data);
std::string HashFile(const std::filesystem::path& path);
/// The hash of every regular file below `dir`, by relative path (sorted) and bytes; "missing"
/// when `dir` is not a folder.
std::string HashDirectory(const std::filesystem::path& dir);

struct RunContext {
  Scenario scenario;
  std::filesystem::path out_dir = "runs/default";
  int threads = 2;
  bool force = false;
  bool quiet = false;
  /// Non-null: the job whose ranks share this stage's work (`rcvs verify` under mpirun splits
  /// its Monte Carlo runs); rank 0 alone writes the artifacts.  Null: this process does it all.
  const Cluster* job = nullptr;
};

/// What a front end (the CLI's common flags, the Python module's arguments) gives to make a
/// RunContext; MakeRunContext checks it once for both.
struct RunContextRequest {
  Scenario scenario;
  std::string out_dir = "runs/default";
  int threads = 2;
  bool force = false;
  bool quiet = false;
  std::string seed;  ///< "": the scenario's seeds.base; else its replacement, parsed by ParseSeed
  /// How the front end names its options in messages: "--" for the CLI's flags ("--threads"),
  /// "" for Python's keyword arguments ("threads").
  std::string option_prefix = "--";
};

/// The checked context: threads in 1..256, the seed a whole number in the range of seeds.base,
/// the run directory non-empty, not a file and writable (InputError naming the option).
RunContext MakeRunContext(RunContextRequest request);

/// A seed given as text (a flag's value): a whole number in 0..2^53 written in decimal digits
/// only, so that what is read is exactly what was typed (no sign, exponent, fraction or
/// rounding); InputError naming `option` otherwise.
std::int64_t ParseSeed(const std::string& text, const std::string& option);

struct StageDef {
  std::string name;
  std::vector<std::string> sections;   ///< scenario sections the stage reads
  std::vector<std::string> upstream = {};  ///< stages whose artifacts it reads
  std::vector<std::string> artifacts;  ///< files it writes, relative to the run directory
  /// Runs the stage; returns the exit status (0: acceptance checks passed).
  std::function<int(const RunContext&)> run;
  /// Inputs read only for some scenarios (verify reads model.rcvsnet, [target], [render], [gyro]
  /// and [controller] only when verify.vision_runs > 0): they enter the input hash when
  /// `when(scenario)` holds.
  struct Conditional {
    std::function<bool(const Scenario&)> when;
    std::vector<std::string> sections;
    std::vector<std::string> upstream;
  };
  std::vector<Conditional> conditional = {};  // (= {}: may be left out of an initializer)
  /// The stage's own code version ("" for none): enters its input hash, so a change of what the
  /// stage computes from the same inputs re-runs it (and, through the artifacts' bytes, every
  /// stage downstream) without invalidating the stages upstream.
  std::string code_version = {};
  /// Folders of the run directory whose every file is an artifact too (the dataset's images
  /// beside its labels.csv): each is hashed by its files' names and bytes, so that a deleted or
  /// changed image makes the stages that read it stale.
  std::vector<std::string> artifact_dirs = {};
};

struct StageOutcome {
  std::string name;
  bool skipped = false;
  int status = -1;
  double seconds = 0.0;
};

class StageRunner {
 public:
  void Add(StageDef def);
  const std::vector<StageDef>& stages() const { return stages_; }

  /// Runs the named stage, or skips it when its stamp is current (unless ctx.force).
  StageOutcome Run(const std::string& name, const RunContext& ctx) const;

  /// Runs all stages in order starting at `from` (empty: the first); stages before `from` must
  /// be current.  Stops at the first stage that returns non-zero.
  std::vector<StageOutcome> RunAll(const RunContext& ctx, const std::string& from = "") const;

  /// The hash of a stage's inputs as they are now.
  std::string InputHash(const StageDef& def, const RunContext& ctx) const;
  bool IsCurrent(const StageDef& def, const RunContext& ctx) const;
  /// Every stage's code version, "name-version" joined by spaces in stage order (the stages
  /// without one left out): what a record of the whole pipeline's code keys on (the sweep's case
  /// records).
  std::string CodeVersions() const;
  /// Records a successful stage whose artifacts are in place (Run does this after the stage;
  /// `rcvs sweep` after linking the artifacts another case computed from the same inputs).
  void WriteStamp(const StageDef& def, const RunContext& ctx, const std::string& input_hash, double seconds) const;
  /// The stage named `name` (InputError listing the stages when there is none).
  const StageDef& Find(const std::string& name) const;

 private:
  std::vector<StageDef> stages_;
};

/// Code version that enters every stage hash (bump when an artifact's meaning changes; the
/// versions and what each one changed: docs/sweep.md § Code versions).
inline constexpr const char* kArtifactVersion = "rcvs-0.3";

}  // namespace rcvs
