// The shared store of stage outputs (docs/sweep.md § What shares what): DIR/store/<stage>/<input
// hash>/ holds the outputs of one successful stage, keyed by the stage runner's input hash (its
// scenario sections and the content of its upstream artifacts, core/stage_runner.h).  A case
// whose stage has an input hash already in the store hard-links those outputs into its own
// directory and stamps the stage, instead of running it; so cases whose upstream sections are
// equal render and train once.  One file lock per input hash (flock, released by the kernel when
// its holder dies) makes a second case with the same inputs wait for the first instead of
// computing the same outputs again, on any rank that sees the same file system.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "core/stage_runner.h"

namespace rcvs::sweep {

enum class StageSource {
  kRan,     ///< this case ran the stage (and published its outputs)
  kShared,  ///< linked from the store: another case ran it on the same inputs
  kCached,  ///< already current in the case directory (a resumed sweep)
};
std::string_view to_string(StageSource s);

struct StoreOutcome {
  StageSource source = StageSource::kRan;
  int status = -1;       ///< the stage's exit status (0 when shared or cached)
  double seconds = 0.0;  ///< [s] wall time in this call, waiting for the lock included
};

class ArtifactStore {
 public:
  explicit ArtifactStore(std::filesystem::path root) : root_(std::move(root)) {}

  /// Removes the entries an interrupted sweep left half-published.  Call before any case runs.
  void RemoveIncomplete() const;

  /// Runs stage `def` of `runner` in ctx.out_dir through the store (see the file comment).
  /// Exceptions of the stage propagate; nothing is published for a failed stage.
  StoreOutcome Run(const StageRunner& runner, const StageDef& def, const RunContext& ctx) const;

  /// The run-directory entries a stage writes: the first path component of each artifact
  /// ("dataset" for dataset/S0/labels.csv), so a stage's whole output tree is shared.
  static std::vector<std::string> Outputs(const StageDef& def);

  const std::filesystem::path& root() const { return root_; }

 private:
  std::filesystem::path root_;
};

}  // namespace rcvs::sweep
