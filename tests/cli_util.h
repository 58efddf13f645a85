// Running the real `rcvs` binary (or any shell command) from a test and capturing what it printed.
// tests/ is on every test executable's include path; RCVS_BINARY_PATH is defined for each.
#pragma once

#include <cstdio>
#include <string>
#include <sys/wait.h>

namespace rcvs::testing {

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

}  // namespace rcvs::testing
