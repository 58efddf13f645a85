// rcvs sweep: the flags of a sweep (src/sweep/ holds the sweep).  Under mpirun/srun the cases
// are spread over the ranks; the same command resumes an interrupted sweep.
#include <cstdio>

#include "app/common.h"
#include "core/cluster.h"
#include "core/error.h"
#include "sweep/sweep.h"

namespace rcvs::app {

void RegisterSweepCommand(CLI::App& app, int* exit_code) {
  struct Flags {
    std::string sweep_file;
    std::string out_dir;
    int threads = 2;
    int jobs = 0;
    bool quiet = false;
  };
  static Flags flags_storage;  // flag storage: lives as long as the process
  auto* f = &flags_storage;
  auto* cmd = app.add_subcommand("sweep", "Run every case of a sweep file (grid or list of cases) and summarise them; "
                                          "under mpirun the cases are spread over the ranks (docs/sweep.md)");
  cmd->add_option("--sweep", f->sweep_file, "Sweep file (TOML: base, [set], [grid] or [[case]])")->required();
  cmd->add_option("--out", f->out_dir, "Sweep directory: cases/<name>/, store/, summary.json, summary.csv, sweep.html")
      ->required();
  cmd->add_option("--threads", f->threads, "Threads of this host, shared by the cases (or ranks) running on it")
      ->capture_default_str();
  cmd->add_option("--jobs", f->jobs, "Cases at once in one process without MPI (0: as many as --threads)")
      ->capture_default_str();
  cmd->add_flag("--quiet", f->quiet, "No progress bar and no result table");
  cmd->callback([f, exit_code] {
    // Every rank reads and checks the whole file, so a bad case stops all of them before anything
    // runs; rank 0 alone says why.
    sweep::SweepSpec spec;
    try {
      spec = sweep::LoadSweep(f->sweep_file);
      RequireWritableLocation("--out", f->out_dir);
    } catch (const InputError&) {
      if (Cluster::Job().is_root()) throw;
      *exit_code = 2;
      return;
    }
    sweep::SweepOptions opt;
    opt.out_dir = f->out_dir;
    opt.threads = f->threads;
    opt.jobs = f->jobs;
    opt.quiet = f->quiet;
    if (auto err = opt.Validate()) throw InputError(*err);
    const sweep::SweepOutcome out = sweep::RunSweep(spec, opt);
    if (!out.root) {
      *exit_code = sweep::SweepExitStatus(out);  // rank 0 reports; every rank returns the job's status
      return;
    }
    if (!opt.quiet) {
      std::printf("sweep: %d cases, %d failed, %d kept from an earlier run; %d %s, %.1f s\n", out.cases, out.failed,
                  out.kept, out.ranks, out.ranks == 1 ? "process" : "ranks", out.seconds);
      std::printf("  summary: %s/summary.json, summary.csv, sweep.html\n", opt.out_dir.c_str());
    }
    *exit_code = sweep::SweepExitStatus(out);
  });
}

}  // namespace rcvs::app
