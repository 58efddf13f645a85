#include "core/log.h"

#include <cstdio>
#include <unistd.h>

#include <spdlog/sinks/stdout_color_sinks.h>

namespace rcvs {

namespace {
bool g_quiet = false;
thread_local bool t_progress_quiet = false;
}

void SetThreadProgressQuiet(bool quiet) { t_progress_quiet = quiet; }

void InitLogging(bool quiet) {
  g_quiet = quiet;
  // Callable again (the Python module switches quiet per call): the logger is made once.
  auto logger = spdlog::get("rcvs");
  if (!logger) {
    logger = spdlog::stderr_color_mt("rcvs");
    logger->set_pattern("[%H:%M:%S.%e] %^%l%$ %v");
  }
  logger->set_level(quiet ? spdlog::level::warn : spdlog::level::info);
  spdlog::set_default_logger(logger);
}

bool LoggingQuiet() { return g_quiet; }

std::string FormatDuration(double s) {
  if (!(s >= 0.0)) return "--:--";
  const long total = static_cast<long>(s + 0.5);
  char buf[32];
  if (total >= 3600) {
    std::snprintf(buf, sizeof buf, "%ld:%02ld:%02ld", total / 3600, (total / 60) % 60, total % 60);
  } else {
    std::snprintf(buf, sizeof buf, "%ld:%02ld", total / 60, total % 60);
  }
  return buf;
}

Progress::Progress(std::string label, std::int64_t total)
    : label_(std::move(label)), total_(total > 0 ? total : 1), tty_(::isatty(2) != 0),
      quiet_(g_quiet || t_progress_quiet) {}

Progress::~Progress() {
  if (!finished_ && last_done_ >= 0 && tty_ && !quiet_) std::fprintf(stderr, "\n");
}

void Progress::Update(std::int64_t done) {
  if (quiet_ || done == last_done_) return;
  last_done_ = done;
  const double frac = static_cast<double>(done) / static_cast<double>(total_);
  const double elapsed = clock_.Seconds();
  const double eta = done > 0 ? elapsed * (1.0 - frac) / frac : -1.0;
  const int decile = static_cast<int>(frac * 10.0);
  if (tty_) {
    if (done < total_ && elapsed - last_draw_s_ < 0.1) return;
    last_draw_s_ = elapsed;
    const int width = 30;
    const int fill = static_cast<int>(frac * width);
    std::string bar(static_cast<size_t>(fill), '#');
    bar.resize(width, '.');
    std::fprintf(stderr, "\r%s [%s] %3d%% %lld/%lld ETA %s ", label_.c_str(), bar.c_str(), static_cast<int>(frac * 100),
                 static_cast<long long>(done), static_cast<long long>(total_), FormatDuration(eta).c_str());
  } else if (decile != last_decile_) {
    last_decile_ = decile;
    std::fprintf(stderr, "%s %3d%% %lld/%lld elapsed %s ETA %s\n", label_.c_str(), static_cast<int>(frac * 100),
                 static_cast<long long>(done), static_cast<long long>(total_), FormatDuration(elapsed).c_str(),
                 FormatDuration(eta).c_str());
  }
  std::fflush(stderr);
}

void Progress::Finish() {
  if (finished_) return;
  Update(total_);
  finished_ = true;
  if (tty_ && !quiet_) std::fprintf(stderr, "\n");
}

}  // namespace rcvs
