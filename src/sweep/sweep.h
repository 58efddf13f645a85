// `rcvs sweep` (docs/sweep.md): every case of a sweep file runs the full pipeline in
// DIR/cases/<name>/ through the shared store of stage outputs (sweep/store.h); cases are handed
// out dynamically — to local threads in one process, or to MPI ranks under mpirun/srun
// (core/cluster.h) — and the summary (DIR/summary.json, summary.csv, sweep.html) is written by
// rank 0 from the per-case records DIR/cases/<name>/case.json.  A case that fails is recorded with
// its stage and reason and the others go on; an interrupted sweep resumes with the same command
// (a case with a current case.json is kept, any other is redone from its stage cache).
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "sweep/case_record.h"
#include "sweep/sweep_file.h"

namespace rcvs::sweep {

struct SweepOptions {
  std::filesystem::path out_dir;  ///< DIR
  int threads = 2;                ///< [-] threads of the host, shared by the ranks (or local jobs) on it
  int jobs = 0;                   ///< [-] cases at once in one process without MPI; 0: min(threads, cases)
  bool quiet = false;             ///< no progress bar and no result table
  [[nodiscard]] std::optional<std::string> Validate() const;
};

struct SweepOutcome {
  int cases = 0;      ///< [-] cases in the sweep
  int failed = 0;     ///< [-] cases whose pipeline did not pass (a stage failed or threw)
  int kept = 0;       ///< [-] cases finished by an earlier, interrupted invocation and kept
  int ranks = 1;      ///< [-] processes of the job
  double seconds = 0.0;  ///< [s] wall time of this invocation
  bool root = true;   ///< this process wrote the summary (rank 0)
};

/// Runs the sweep on the job of this process (Cluster::Job()).  Bad options: InputError.
SweepOutcome RunSweep(const SweepSpec& spec, const SweepOptions& options);

/// The exit status of `rcvs sweep`: 0 when every case passed, else 10 + min(failed, 99)
/// (2 stays "bad input, nothing ran"; 1 an internal error).
int SweepExitStatus(const SweepOutcome& outcome);

/// A case's entry in summary.json (docs/sweep.md § Summary): its record's name, values, status,
/// verdict, reason and headline numbers; status "missing" with the reason when case_dir has no
/// record (the case did not finish) or one that does not read (the reader's one line).
nlohmann::json SummaryEntry(const std::string& name, const std::filesystem::path& case_dir);

/// Writes summary.json, summary.csv and sweep.html (with its figure) into options.out_dir from
/// the cases' records.  `ranks` and `seconds` describe the invocation.
void WriteSummary(const SweepSpec& spec, const SweepOptions& options, int ranks, double seconds);

/// The hash of a case's resolved scenario and the code version (its record is current when the
/// hashes agree).
std::string ScenarioHash(const Scenario& s);

/// Case indices in the order the scheduler gives them out: the next case whose upstream
/// (nominal … errmodel sections) no running case shares, else the next case.  Thread-safe.
class CaseQueue {
 public:
  /// share_keys[i]: case i's upstream key; `todo`: the cases to run, in order.
  CaseQueue(std::vector<std::string> share_keys, std::vector<int> todo);
  std::optional<int> Next();
  void Done(int c);
  int finished() const;

 private:
  struct State;
  std::shared_ptr<State> s_;
};

/// Case i's upstream key: its nominal, dataset, train and errmodel sections.
std::string UpstreamKey(const Scenario& s);

}  // namespace rcvs::sweep
