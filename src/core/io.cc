#include "core/io.h"

#include <charconv>
#include <cstdio>
#include <cmath>
#include <fstream>
#include <sstream>
#include <unistd.h>

#include "core/error.h"

namespace rcvs {

namespace fs = std::filesystem;

void DemandFailed(const char* cond, const char* file, int line) {
  throw std::logic_error(std::string("internal error: RCVS_DEMAND(") + cond + ") failed at " + file + ":" +
                         std::to_string(line));
}

void WriteFileAtomic(const fs::path& path, const std::function<void(std::ostream&)>& writer) {
  if (path.has_parent_path()) fs::create_directories(path.parent_path());
  const fs::path tmp = path.string() + ".tmp." + std::to_string(::getpid());
  try {
    {
      std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
      if (!out) throw RunError("cannot write '" + tmp.string() + "'");
      writer(out);
      out.flush();
      if (!out) throw RunError("write to '" + tmp.string() + "' failed (disk full?)");
    }
    fs::rename(tmp, path);
  } catch (...) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw;
  }
}

void WriteFileAtomic(const fs::path& path, const std::string& content) {
  WriteFileAtomic(path, [&](std::ostream& os) { os << content; });
}

std::string ReadFile(const fs::path& path, const std::string& what) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(what + ": cannot open '" + path.string() + "'");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string FormatFull(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buf[64];
  auto res = std::to_chars(buf, buf + sizeof(buf), v);
  return std::string(buf, res.ptr);
}

std::string FormatShort(double v, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*g", digits, v);
  return buf;
}

std::string FormatPrintf(const char* format, double v) {
  char buf[128];
  std::snprintf(buf, sizeof(buf), format, v);
  return buf;
}

int CsvTable::Column(const std::string& name, const std::string& source) const {
  for (size_t i = 0; i < header.size(); ++i)
    if (header[i] == name) return static_cast<int>(i);
  throw InputError(source + ": missing column '" + name + "'");
}

void WriteCsv(std::ostream& os, const CsvTable& t) {
  for (size_t i = 0; i < t.header.size(); ++i) os << (i ? "," : "") << t.header[i];
  os << "\n";
  for (const auto& row : t.rows) {
    for (size_t i = 0; i < row.size(); ++i) os << (i ? "," : "") << FormatFull(row[i]);
    os << "\n";
  }
}

CsvTable ParseCsv(const std::string& text, const std::string& source) {
  CsvTable t;
  std::istringstream in(text);
  std::string line;
  int lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    std::vector<std::string> cells;
    std::string cell;
    std::istringstream ls(line);
    while (std::getline(ls, cell, ',')) cells.push_back(cell);
    if (t.header.empty()) {
      t.header = cells;
      continue;
    }
    if (cells.size() != t.header.size()) {
      throw InputError(source + ":" + std::to_string(lineno) + ": expected " + std::to_string(t.header.size()) +
                       " columns, got " + std::to_string(cells.size()));
    }
    std::vector<double> row(cells.size());
    for (size_t i = 0; i < cells.size(); ++i) {
      const char* b = cells[i].data();
      const char* e = b + cells[i].size();
      auto res = std::from_chars(b, e, row[i]);
      if (res.ec != std::errc() || res.ptr != e) {
        throw InputError(source + ":" + std::to_string(lineno) + ": column '" + t.header[i] + "': '" + cells[i] +
                         "' is not a number");
      }
      // Every artifact's table holds finite numbers: a NaN or inf is a damaged file, named here
      // rather than as a NaN margin far downstream.
      if (!std::isfinite(row[i])) {
        throw InputError(source + ":" + std::to_string(lineno) + ": column '" + t.header[i] + "': '" + cells[i] +
                         "' is not a finite number");
      }
    }
    t.rows.push_back(std::move(row));
  }
  if (t.header.empty()) throw InputError(source + ": empty file (no header row)");
  return t;
}

void RequireWritableLocation(const std::string& flag, const std::filesystem::path& path) {
  // The nearest existing ancestor must be a writable directory: otherwise the first artifact
  // would fail half-way through the stage with a filesystem error.
  std::error_code ec;
  for (std::filesystem::path p = std::filesystem::absolute(path, ec).parent_path(); !p.empty(); p = p.parent_path()) {
    if (std::filesystem::exists(p, ec)) {
      if (!std::filesystem::is_directory(p, ec)) {
        throw InputError(flag + ": '" + path.string() + "' is under '" + p.string() + "', which is not a directory");
      }
      if (::access(p.c_str(), W_OK) != 0) throw InputError(flag + ": '" + p.string() + "' is not writable");
      return;
    }
    if (p == p.parent_path()) return;
  }
}

}  // namespace rcvs
