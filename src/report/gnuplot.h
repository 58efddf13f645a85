// Figures drawn by gnuplot (Debian's gnuplot-nox: pngcairo and svg terminals).  A figure is a
// gnuplot script body plus data files written into a private temporary directory; Render runs
// gnuplot once per terminal, checks that each output exists and is non-empty and that gnuplot
// reported no error, and only then moves the outputs atomically into place.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace rcvs::report {

/// A private temporary directory for one report's data and script files (removed on destruction).
class GnuplotSession {
 public:
  /// Throws RunError if gnuplot cannot be run at all.
  explicit GnuplotSession(std::string gnuplot = "");
  ~GnuplotSession();
  GnuplotSession(const GnuplotSession&) = delete;
  GnuplotSession& operator=(const GnuplotSession&) = delete;

  /// Writes whitespace-separated numeric rows to a data file; a row that is empty writes a blank
  /// line (gnuplot breaks the curve there).  Returns the path as a quoted gnuplot string.
  std::string Data(const std::string& name, const std::vector<std::vector<double>>& rows);
  /// Writes raw text (already formatted) to a data file; returns the quoted gnuplot string.
  std::string DataText(const std::string& name, const std::string& text);

  /// Renders `body` (gnuplot commands after `set terminal`/`set output`) to `<out_dir>/<stem>.png`
  /// and `<out_dir>/<stem>.svg` at width × height pixels.  On failure: RunError "report: figure
  /// <stem>: ..." with gnuplot's first error line; nothing is left under the final names.
  void Render(const std::string& stem, const std::string& body, int width, int height,
              const std::filesystem::path& out_dir) const;

  const std::filesystem::path& dir() const { return dir_; }

 private:
  std::string gnuplot_;
  std::filesystem::path dir_;
  mutable bool keep_ = false;  ///< a figure failed: keep the scripts for inspection
};

/// A string literal for a gnuplot script: single quotes, ' doubled.
std::string GnuplotQuote(const std::string& s);
/// A word for /bin/sh: single quotes, ' as '\''.
std::string ShellQuote(const std::string& s);

}  // namespace rcvs::report
