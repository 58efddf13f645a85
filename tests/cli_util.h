// Running the real `rcvs` binary (or any shell command) from a test and capturing what it printed.
// tests/ is on every test executable's include path; RCVS_BINARY_PATH is defined for each.
#pragma once

#include <cstdio>
#include <filesystem>
#include <functional>
#include <string>
#include <fcntl.h>
#include <sys/file.h>
#include <sys/wait.h>
#include <unistd.h>

namespace rcvs::testing {

/// True in the AddressSanitizer + UBSan build (the `sanitize` preset): an end-to-end test that
/// flies the full default scenario may use a smaller campaign there (the same funnel), so that
/// the instrumented suite fits its per-test timeout (README § Building by hand).
inline constexpr bool kSanitizerBuild = RCVS_SANITIZER_BUILD;

struct CmdResult {
  int status = -1;   ///< exit status; -1 if the command did not exit normally (or could not start)
  std::string out;   ///< stdout and stderr, interleaved
};

/// Runs `cmd` through the shell with stderr merged into stdout.
inline CmdResult Shell(const std::string& cmd) {
  CmdResult r;
  FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  if (!p) return r;
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
  const int st = pclose(p);
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

/// `rcvs ARGS` (the binary of this build).
inline CmdResult Rcvs(const std::string& args) { return Shell(std::string(RCVS_BINARY_PATH) + " " + args); }

/// The prefix that runs the next command as `ranks` Open MPI processes on this host (as root
/// too, more ranks than cores, unbound).  In the sanitizer build the ranks run without leak
/// detection; their memory errors and undefined behaviour still halt them.  Open MPI 4.1 leaves
/// allocations at MPI_Finalize, many in components it has unloaded by then, which LeakSanitizer
/// can neither attribute nor suppress.  The tests that use this run the same stages leak-checked
/// in one process too (README § Building by hand).
inline std::string Mpirun(int ranks) {
  std::string env = "OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 ";
  if (kSanitizerBuild) env += "ASAN_OPTIONS=detect_leaks=0:abort_on_error=1 ";
  return env + RCVS_MPIEXEC + " -n " + std::to_string(ranks) + " --oversubscribe --bind-to none ";
}

/// ctest runs every TEST in its own process; a run several of them read is made once per build
/// of the binary: the directory `<tmp>/<prefix><build id>` (the binary's path, size and mtime
/// name it), where `fill(dir)` runs under a file lock (so it is called by one process at a time
/// and should skip what an earlier process made).  Directories of older builds are removed.
inline std::filesystem::path SharedRunDir(const std::string& prefix,
                                          const std::function<void(const std::filesystem::path&)>& fill) {
  namespace fs = std::filesystem;
  const fs::path bin(RCVS_BINARY_PATH);
  const std::string who = std::to_string(std::hash<std::string>{}(bin.string()) % 1000000007);
  const std::string build =
      std::to_string(fs::file_size(bin)) + "_" + std::to_string(fs::last_write_time(bin).time_since_epoch().count());
  const std::string stem = prefix + who + "_";
  const fs::path dir = fs::temp_directory_path() / (stem + std::to_string(std::hash<std::string>{}(build) % 1000000007));
  const fs::path lock_path = fs::temp_directory_path() / (stem + "lock");
  const int lock = ::open(lock_path.c_str(), O_CREAT | O_RDWR, 0644);
  if (lock < 0) throw std::runtime_error("cannot open " + lock_path.string());
  ::flock(lock, LOCK_EX);
  for (const auto& e : fs::directory_iterator(fs::temp_directory_path())) {  // older builds' runs
    const std::string name = e.path().filename().string();
    if (name.rfind(stem, 0) == 0 && e.path() != dir && e.path() != lock_path) fs::remove_all(e.path());
  }
  fs::create_directories(dir);
  try {
    fill(dir);
  } catch (...) {
    ::flock(lock, LOCK_UN);
    ::close(lock);
    throw;
  }
  ::flock(lock, LOCK_UN);
  ::close(lock);
  return dir;
}

}  // namespace rcvs::testing
