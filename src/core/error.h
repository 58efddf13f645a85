// Error types and assertion macros.  InputError is bad user input (exit code 2), RunError a
// failure of the run (exit code 1); API misuse throws std::invalid_argument.
#pragma once

#include <stdexcept>
#include <string>

namespace rcvs {

/// Bad user input: a scenario field, a flag, a missing or malformed file.  The message is one
/// line that names the field and says what is wrong.  The CLI exits with status 2.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The run failed (infeasible problem, acceptance check not met, I/O failure).  Exit status 1.
class RunError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

[[noreturn]] void DemandFailed(const char* cond, const char* file, int line);

}  // namespace rcvs

/// Always-on internal invariant (Drake's DRAKE_DEMAND tier).
#define RCVS_DEMAND(cond)                                     \
  do {                                                        \
    if (!(cond)) ::rcvs::DemandFailed(#cond, __FILE__, __LINE__); \
  } while (0)

/// Debug-only internal invariant.
#ifdef NDEBUG
#define RCVS_ASSERT(cond) ((void)0)
#else
#define RCVS_ASSERT(cond) RCVS_DEMAND(cond)
#endif
