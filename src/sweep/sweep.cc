#include "sweep/sweep.h"

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <fstream>
#include <map>
#include <mutex>
#include <set>
#include <thread>

#include <spdlog/sinks/base_sink.h>

#include "core/cluster.h"
#include "core/error.h"
#include "core/io.h"
#include "core/log.h"
#include "pipeline/pipeline.h"
#include "sweep/store.h"

namespace rcvs::sweep {

namespace fs = std::filesystem;

namespace {

// ---- per-case log: every message a case's thread logs goes to DIR/cases/<name>/log.txt, and
// the last error (else warning) is the case's one-line reason when a stage fails.
struct CaseLog {
  std::ofstream file;
  std::string last_error, last_warning;
};
thread_local CaseLog* t_case_log = nullptr;

class CaseLogSink : public spdlog::sinks::base_sink<std::mutex> {
 protected:
  void sink_it_(const spdlog::details::log_msg& msg) override {
    CaseLog* log = t_case_log;
    if (log == nullptr) return;
    spdlog::memory_buf_t line;
    formatter_->format(msg, line);
    log->file.write(line.data(), static_cast<std::streamsize>(line.size()));
    const std::string text(msg.payload.data(), msg.payload.size());
    if (msg.level >= spdlog::level::err) {
      log->last_error = text;
    } else if (msg.level == spdlog::level::warn) {
      log->last_warning = text;
    }
  }
  void flush_() override {}
};

// The console keeps warnings and errors (and the progress bar); the stage messages of the cases
// go to their own log files.
void InstallCaseLogging() {
  static std::once_flag once;
  std::call_once(once, [] {
    auto logger = spdlog::default_logger();
    for (auto& s : logger->sinks()) s->set_level(spdlog::level::warn);
    auto sink = std::make_shared<CaseLogSink>();
    sink->set_pattern("[%H:%M:%S.%e] %l %v");
    logger->sinks().push_back(sink);
  });
}

class ScopedCaseLog {
 public:
  explicit ScopedCaseLog(const fs::path& path) {
    log_.file.open(path, std::ios::app);
    t_case_log = &log_;
    SetThreadProgressQuiet(true);
  }
  ~ScopedCaseLog() {
    t_case_log = nullptr;
    SetThreadProgressQuiet(false);
  }
  CaseLog& log() { return log_; }

 private:
  CaseLog log_;
};

std::string OneLine(std::string s) {
  std::replace(s.begin(), s.end(), '\n', ' ');
  while (!s.empty() && (s.back() == ' ' || s.back() == '\r')) s.pop_back();
  return s;
}

// The headline numbers of a case from its run directory, taking only the artifacts of stages
// that completed in this case (a failed stage may leave older artifacts of an edited case).
void FillHeadline(const fs::path& dir, bool synthesized, bool verified, CaseRecord* rec) {
  const nlohmann::json s = pipeline::RunSummary(dir);
  if (synthesized && s.contains("funnel")) {
    const auto& f = s["funnel"];
    if (f.contains("entry_volume")) rec->entry_volume = f["entry_volume"].get<double>();
    if (f.contains("kappa")) rec->kappa = f["kappa"].get<double>();
    if (f.contains("mu")) rec->mu = f["mu"].get<double>();
    rec->error_model = f.value("error_model", "");
    if (s.contains("uniform_baseline") && s["uniform_baseline"].contains("entry_volume") && rec->entry_volume) {
      rec->entry_volume_ratio_to_uniform = *rec->entry_volume / s["uniform_baseline"]["entry_volume"].get<double>();
    }
  }
  if (verified && s.contains("verify")) {
    const auto& v = s["verify"];
    rec->certified = v.value("certified", false);
    double terminal_max = -1.0, torque = -1.0;
    rec->monte_carlo.emplace();
    for (const auto& [name, mc] : v["monte_carlo"].items()) {
      CampaignHeadline c;
      c.runs = mc.value("runs", 0);
      c.fraction_in_funnel = mc.value("fraction_in_funnel", 0.0);
      c.fraction_control_in_Rmax = mc.value("fraction_control_in_Rmax", 0.0);
      c.max_torque_Nm = mc.value("max_torque_Nm", 0.0);
      c.certified_law = mc.value("certified_law", true);
      if (mc.contains("terminal_pointing_error_deg")) {
        const auto& te = mc["terminal_pointing_error_deg"];
        c.terminal_pointing_error_deg = Percentiles{te.value("median", 0.0), te.value("p95", 0.0), te.value("max", 0.0)};
      }
      // The case's headline numbers are the certified law's; the uncertified baseline
      // (verify.vision_baseline) is kept in its campaign entry only.
      if (c.certified_law) {
        if (c.terminal_pointing_error_deg) terminal_max = std::max(terminal_max, c.terminal_pointing_error_deg->max);
        torque = std::max(torque, c.max_torque_Nm);
      }
      (*rec->monte_carlo)[name] = c;
    }
    if (terminal_max >= 0.0) rec->terminal_pointing_error_max_deg = terminal_max;
    if (torque >= 0.0) rec->peak_torque_Nm = torque;
  }
}

fs::path CaseDir(const SweepOptions& o, const SweepCase& c) { return o.out_dir / "cases" / c.name; }

// Runs one case: every stage through the store, in order, until one fails.  Never throws: a
// failure of any kind is the case's record.
bool RunCase(const SweepSpec& spec, int index, const SweepOptions& opt, int threads, int rank,
             const ArtifactStore& store, const StageRunner& runner) {
  const SweepCase& c = spec.cases[static_cast<size_t>(index)];
  const fs::path dir = CaseDir(opt, c);
  Stopwatch clock;
  CaseRecord rec;
  rec.name = c.name;
  rec.scenario_hash = ScenarioHash(c.scenario);
  for (const auto& f : spec.varied) rec.values[f] = CaseValue(spec, c, f);
  std::string failed_stage, reason;
  bool synthesized = false, verified = false;
  try {
    fs::create_directories(dir);
    fs::remove(dir / "case.json");
    WriteFileAtomic(dir / "scenario.toml", ScenarioToToml(c.scenario, false));
    ScopedCaseLog scoped(dir / "log.txt");
    spdlog::info("sweep: case {} (rank {}, {} threads)", c.name, rank, threads);
    RunContext ctx;
    ctx.scenario = c.scenario;
    ctx.out_dir = dir;
    ctx.threads = threads;
    ctx.quiet = true;
    for (const StageDef& def : runner.stages()) {
      scoped.log().last_error.clear();
      scoped.log().last_warning.clear();
      StoreOutcome so;
      std::string thrown;
      try {
        so = store.Run(runner, def, ctx);
      } catch (const InputError& e) {
        thrown = std::string("bad input: ") + e.what();
      } catch (const std::exception& e) {
        thrown = e.what();
      }
      rec.stages.push_back({def.name, thrown.empty() ? std::string(to_string(so.source)) : "threw",
                            thrown.empty() ? so.status : -1, so.seconds});
      if (!thrown.empty() || so.status != 0) {
        failed_stage = def.name;
        if (!thrown.empty()) {
          reason = thrown;
        } else if (!scoped.log().last_error.empty()) {
          reason = scoped.log().last_error;
        } else if (!scoped.log().last_warning.empty()) {
          reason = scoped.log().last_warning;
        } else {
          reason = def.name + " exited with status " + std::to_string(so.status);
        }
        // verify writes verify.json before it decides: its numbers are this case's.
        if (def.name == "verify" && thrown.empty()) verified = true;
        spdlog::error("sweep: case {} failed at stage {}: {}", c.name, failed_stage, OneLine(reason));
        break;
      }
      if (def.name == "synthesize") synthesized = true;
      if (def.name == "verify") verified = true;
    }
  } catch (const std::exception& e) {  // the case directory itself (disk full, permissions)
    if (failed_stage.empty()) failed_stage = "sweep";
    reason = e.what();
  }
  if (failed_stage == "verify" && reason.empty()) reason = "verify failed";
  rec.passed = failed_stage.empty();
  rec.failed_stage = failed_stage;
  rec.reason = OneLine(reason);
  try {
    CaseRecord with_headline = rec;
    FillHeadline(dir, synthesized, verified, &with_headline);
    rec = with_headline;
  } catch (const std::exception& e) {
    rec.certified = false;
    rec.headline_error = OneLine(e.what());
  }
  rec.rank = rank;
  rec.threads = threads;
  rec.wall_time_s = clock.Seconds();
  try {
    WriteCaseRecord(dir, rec);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rcvs sweep: case %s: cannot write its record: %s\n", c.name.c_str(), e.what());
  }
  return failed_stage.empty();
}

// A case's record is current when it was written for the same resolved scenario.  A record this
// binary cannot read (another format version, a truncated file) is not: the case is redone.
bool RecordCurrent(const SweepOptions& o, const SweepCase& c) {
  try {
    const std::optional<CaseRecord> r = ReadCaseRecord(CaseDir(o, c));
    return r && r->scenario_hash == ScenarioHash(c.scenario);
  } catch (const InputError& e) {
    spdlog::warn("sweep: case {}: {}; running the case again", c.name, e.what());
    return false;
  }
}

constexpr const char* kStop = "stop";

}  // namespace

std::optional<std::string> SweepOptions::Validate() const {
  if (out_dir.empty()) return "--out: the sweep directory must not be empty";
  if (threads < 1 || threads > 256) return "--threads: " + std::to_string(threads) + " is not in 1..256";
  if (jobs < 0 || jobs > 256) return "--jobs: " + std::to_string(jobs) + " is not in 0..256";
  return std::nullopt;
}

int SweepExitStatus(const SweepOutcome& o) { return o.failed == 0 ? 0 : 10 + std::min(o.failed, 99); }

// The code versions enter too: a record of an older binary is not kept (its artifacts may mean
// something else, core/stage_runner.h kArtifactVersion, StageDef::code_version).
std::string ScenarioHash(const Scenario& s) {
  static const std::string code_versions = pipeline::MakeStageRunner().CodeVersions();
  return HashHex(std::string(kArtifactVersion) + "\n" + code_versions + "\n" + ScenarioToToml(s, false));
}

std::string UpstreamKey(const Scenario& s) {
  const StageRunner runner = pipeline::MakeStageRunner();
  std::set<std::string> sections;
  for (const char* st : {"nominal", "dataset", "train", "errmodel"}) {
    for (const auto& sec : runner.Find(st).sections) sections.insert(sec);
  }
  std::string text;
  for (const auto& sec : sections) text += SectionToToml(s, sec);
  return HashHex(text);
}

// ---- the queue
struct CaseQueue::State {
  std::mutex m;
  std::vector<std::string> keys;
  std::vector<int> pending;
  std::multiset<std::string> running;
  std::map<int, std::string> running_key;
  int finished = 0;
};

CaseQueue::CaseQueue(std::vector<std::string> share_keys, std::vector<int> todo) : s_(std::make_shared<State>()) {
  s_->keys = std::move(share_keys);
  s_->pending = std::move(todo);
}

std::optional<int> CaseQueue::Next() {
  std::lock_guard<std::mutex> lock(s_->m);
  if (s_->pending.empty()) return std::nullopt;
  // A case whose upstream another running case is computing would only wait for its lock.
  auto it = std::find_if(s_->pending.begin(), s_->pending.end(),
                         [&](int c) { return s_->running.count(s_->keys[static_cast<size_t>(c)]) == 0; });
  if (it == s_->pending.end()) it = s_->pending.begin();
  const int c = *it;
  s_->pending.erase(it);
  s_->running.insert(s_->keys[static_cast<size_t>(c)]);
  s_->running_key[c] = s_->keys[static_cast<size_t>(c)];
  return c;
}

void CaseQueue::Done(int c) {
  std::lock_guard<std::mutex> lock(s_->m);
  auto it = s_->running_key.find(c);
  if (it == s_->running_key.end()) return;
  s_->running.erase(s_->running.find(it->second));
  s_->running_key.erase(it);
  ++s_->finished;
}

int CaseQueue::finished() const {
  std::lock_guard<std::mutex> lock(s_->m);
  return s_->finished;
}

SweepOutcome RunSweep(const SweepSpec& spec, const SweepOptions& opt) {
  if (auto err = opt.Validate()) throw InputError(*err);
  Stopwatch clock;
  const Cluster& job = Cluster::Job();
  SweepOutcome out;
  out.cases = static_cast<int>(spec.cases.size());
  out.ranks = job.size();
  out.root = job.is_root();
  const StageRunner runner = pipeline::MakeStageRunner();
  const ArtifactStore store(opt.out_dir / "store");
  InstallCaseLogging();
  // The share of the host's threads: one case at a time per rank under MPI (one rank
  // included: `mpirun -n 1` is the baseline of the speed-up), `jobs` cases at once in one
  // process started without MPI.
  const int ranks_here = std::max(1, job.ranks_on_node());
  auto run_case = [&](int c, int threads) { RunCase(spec, c, opt, threads, job.rank(), store, runner); };

  if (job.is_root()) {
    fs::create_directories(opt.out_dir / "cases");
    store.RemoveIncomplete();
    std::vector<int> todo;
    std::vector<std::string> keys;
    for (int i = 0; i < out.cases; ++i) {
      keys.push_back(UpstreamKey(spec.cases[static_cast<size_t>(i)].scenario));
      if (RecordCurrent(opt, spec.cases[static_cast<size_t>(i)])) {
        ++out.kept;
      } else {
        todo.push_back(i);
      }
    }
    const int n_todo = static_cast<int>(todo.size());
    if (!opt.quiet) {
      std::fprintf(stderr, "sweep: %d cases (%d kept from an earlier run, %d to run) on %d %s in %s\n", out.cases, out.kept,
                   n_todo, job.size(), job.size() == 1 ? "process" : "ranks", opt.out_dir.c_str());
    }
    CaseQueue queue(keys, todo);
    const int local_workers =
        job.launched() ? 1 : std::max(1, std::min(opt.jobs > 0 ? opt.jobs : opt.threads, std::max(1, n_todo)));
    const int threads_per_case = std::max(1, opt.threads / (job.launched() ? ranks_here : local_workers));
    std::atomic<int> local_running{local_workers};
    std::vector<std::thread> workers;
    for (int w = 0; w < local_workers; ++w) {
      workers.emplace_back([&] {
        while (auto c = queue.Next()) {
          run_case(*c, threads_per_case);
          queue.Done(*c);
        }
        --local_running;
      });
    }
    Progress progress("sweep", std::max(1, n_todo));
    int stopped = 0;
    const int remote = job.size() - 1;
    while (local_running.load() > 0 || stopped < remote) {
      // Ranks ask for work with "ready" or "done <i>"; each gets a case index or "stop".
      bool any = false;
      while (auto m = job.TryReceive()) {
        any = true;
        const auto& [from, text] = *m;
        if (text.rfind("done ", 0) == 0) queue.Done(std::stoi(text.substr(5)));
        if (auto c = queue.Next()) {
          job.Send(from, std::to_string(*c));
        } else {
          job.Send(from, kStop);
          ++stopped;
        }
      }
      if (!opt.quiet) progress.Update(queue.finished());
      if (!any) std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    for (auto& t : workers) t.join();
    if (!opt.quiet) progress.Finish();
    out.seconds = clock.Seconds();
    WriteSummary(spec, opt, job.size(), out.seconds);
    for (const auto& c : spec.cases) {
      try {
        const std::optional<CaseRecord> r = ReadCaseRecord(CaseDir(opt, c));
        if (!r || !r->passed) ++out.failed;
      } catch (const InputError&) {  // summary.json names it (SummaryEntry)
        ++out.failed;
      }
    }
  } else {
    const int threads_per_case = std::max(1, opt.threads / ranks_here);
    job.Send(0, "ready");
    for (;;) {
      const std::string msg = job.Receive(0);
      if (msg == kStop) break;
      const int c = std::stoi(msg);
      run_case(c, threads_per_case);
      job.Send(0, "done " + std::to_string(c));
    }
    out.seconds = clock.Seconds();
  }
  // Every rank returns the sweep's exit status: when rank 0's is the job's only non-zero one,
  // mpirun aborts the job it sees as failed, which took 1.5-2.6 s here against 1.5 s when all
  // ranks agree (a trivial MPI program, 5 runs each; docs/sweep.md).
  if (job.launched() && job.size() > 1) out.failed = std::stoi(job.Broadcast(std::to_string(out.failed)));
  return out;
}

}  // namespace rcvs::sweep
