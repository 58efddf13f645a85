// File output that never leaves a half-written artifact looking complete: everything is
// written to "<path>.tmp.<pid>" and renamed into place only once complete.
#pragma once

#include <filesystem>
#include <functional>
#include <ostream>
#include <string>
#include <vector>

namespace rcvs {

/// Writes `content` to `path` atomically (temp file + rename).  Throws RunError on failure.
void WriteFileAtomic(const std::filesystem::path& path, const std::string& content);

/// Streams into a temp file via `writer`, then renames to `path`.  If `writer` throws, the temp
/// file is removed and the exception propagates; `path` is untouched.
void WriteFileAtomic(const std::filesystem::path& path, const std::function<void(std::ostream&)>& writer);

/// Reads a whole file; InputError naming `what` if it is missing.
std::string ReadFile(const std::filesystem::path& path, const std::string& what);

/// Full-precision (round-trip) decimal text of a double.
std::string FormatFull(double v);

/// Short text of a double for messages: `digits` significant digits ("%.3g").
std::string FormatShort(double v, int digits = 3);
/// One number in a printf format with text around it, e.g. FormatPrintf("%.2f deg", x).
std::string FormatPrintf(const char* format, double v);

/// A simple numeric CSV table: header + rows of doubles.
struct CsvTable {
  std::vector<std::string> header;
  std::vector<std::vector<double>> rows;

  /// Column index by name; InputError naming `source` if absent.
  int Column(const std::string& name, const std::string& source = "csv") const;
};

void WriteCsv(std::ostream& os, const CsvTable& table);
/// Parses a numeric CSV with a header row; InputError with "<source>:<line>: ..." on bad input.
CsvTable ParseCsv(const std::string& text, const std::string& source);

/// InputError "<flag>: '<path>' is under '<file>', which is not a directory" (or "... is not
/// writable") when `path` could not be created: checked before a stage runs, so that a bad
/// output path is exit 2 with nothing written.
void RequireWritableLocation(const std::string& flag, const std::filesystem::path& path);

}  // namespace rcvs
