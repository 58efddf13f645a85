// Logging (spdlog behind a tiny interface), stage timing and the progress bar with an ETA.
#pragma once

#include <chrono>
#include <cstdint>
#include <string>

#include <spdlog/spdlog.h>

namespace rcvs {

/// Sets up the process-wide logger on stderr.  quiet: warnings and errors only, no progress bars.
/// May be called again to change quiet.
void InitLogging(bool quiet);
bool LoggingQuiet();

/// Wall-clock stopwatch.
class Stopwatch {
 public:
  Stopwatch() : start_(std::chrono::steady_clock::now()) {}
  double Seconds() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }

 private:
  std::chrono::steady_clock::time_point start_;
};

/// Silences the progress bars created on this thread from now on (`rcvs sweep` runs many cases
/// at once: their bars would interleave; the sweep draws one bar over the cases instead).
void SetThreadProgressQuiet(bool quiet);

/// A progress bar on stderr: "label [#####.....] 42% 420/1000 ETA 0:12".  On a terminal it
/// redraws one line; otherwise it prints a line at each 10 % step.  Silent when quiet.
class Progress {
 public:
  Progress(std::string label, std::int64_t total);
  ~Progress();
  void Update(std::int64_t done);  ///< thread-compatible: call from one thread
  void Finish();

 private:
  std::string label_;
  std::int64_t total_;
  std::int64_t last_done_ = -1;
  int last_decile_ = -1;
  bool tty_;
  bool finished_ = false;
  bool quiet_ = false;
  Stopwatch clock_;
  double last_draw_s_ = -1.0;
};

std::string FormatDuration(double seconds);

}  // namespace rcvs
