#include "report/gnuplot.h"

#include <atomic>
#include <cctype>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <sys/wait.h>
#include <unistd.h>

#include "core/error.h"
#include "core/io.h"
#include "core/log.h"

#ifndef RCVS_GNUPLOT_PATH
#define RCVS_GNUPLOT_PATH "gnuplot"
#endif

namespace rcvs::report {

namespace fs = std::filesystem;

std::string GnuplotQuote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += (c == '\'') ? std::string("''") : std::string(1, c);
  return out + "'";
}

std::string ShellQuote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += (c == '\'') ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

namespace {

std::string Slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// Runs a shell command; returns its exit status (-1 if it did not exit normally).
int RunShell(const std::string& cmd) {
  const int st = std::system(cmd.c_str());
  if (st == -1) return -1;
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

/// gnuplot's stderr, minus the lines that are only warnings; "" when clean.
std::string FirstError(const std::string& err) {
  std::istringstream in(err);
  std::string line, context;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    std::string lower = line;
    for (char& c : lower) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    if (lower.find("warning:") != std::string::npos) continue;
    // gnuplot prints the offending command, a caret line, then `"file" line N: message`.
    if (line.find(" line ") != std::string::npos && line.find(':') != std::string::npos) return line;
    if (context.empty()) context = line;
  }
  return context;
}

}  // namespace

GnuplotSession::GnuplotSession(std::string gnuplot) : gnuplot_(gnuplot.empty() ? RCVS_GNUPLOT_PATH : std::move(gnuplot)) {
  static std::atomic<int> counter{0};
  dir_ = fs::temp_directory_path() /
         ("rcvs_report_" + std::to_string(::getpid()) + "_" + std::to_string(counter++));
  fs::remove_all(dir_);
  fs::create_directories(dir_);
  const int st = RunShell(ShellQuote(gnuplot_) + " --version > " + ShellQuote((dir_ / "version.txt").string()) + " 2>&1");
  if (st != 0) {
    fs::remove_all(dir_);
    throw RunError("report: cannot run gnuplot ('" + gnuplot_ + "', exit status " + std::to_string(st) +
                   "); install gnuplot-nox (scripts/install-deps.sh)");
  }
}

GnuplotSession::~GnuplotSession() {
  std::error_code ec;
  if (!keep_) fs::remove_all(dir_, ec);
}

std::string GnuplotSession::Data(const std::string& name, const std::vector<std::vector<double>>& rows) {
  std::string text;
  text.reserve(rows.size() * 64);
  char buf[40];
  for (const auto& r : rows) {
    for (size_t i = 0; i < r.size(); ++i) {
      std::snprintf(buf, sizeof buf, "%s%.10g", i ? " " : "", r[i]);
      text += buf;
    }
    text += '\n';
  }
  return DataText(name, text);
}

std::string GnuplotSession::DataText(const std::string& name, const std::string& text) {
  const fs::path p = dir_ / name;
  std::ofstream out(p, std::ios::binary);
  out << text;
  out.close();
  if (!out) throw RunError("report: cannot write the data file " + p.string());
  return GnuplotQuote(p.string());
}

void GnuplotSession::Render(const std::string& stem, const std::string& body, int width, int height,
                            const fs::path& out_dir) const {
  Stopwatch clock;
  struct Term {
    const char* ext;
    std::string set;
  };
  const std::string size = std::to_string(width) + "," + std::to_string(height);
  const Term terms[] = {
      {"png", "set terminal pngcairo size " + size + " enhanced font 'DejaVu Sans,10' background rgb 'white'"},
      {"svg", "set terminal svg size " + size + " fixed enhanced font 'DejaVu Sans,10' background rgb 'white'"},
  };
  std::vector<std::pair<fs::path, std::string>> outputs;
  for (const auto& term : terms) {
    const fs::path out = dir_ / (stem + "." + term.ext);
    const fs::path script = dir_ / (stem + "." + term.ext + ".gp");
    const fs::path err = dir_ / (stem + "." + term.ext + ".err");
    fs::remove(out);
    {
      std::ofstream s(script, std::ios::binary);
      s << term.set << "\nset output " << GnuplotQuote(out.string()) << "\n" << body << "\nunset output\n";
      if (!s) throw RunError("report: figure " + stem + ": cannot write " + script.string());
    }
    const int st = RunShell(ShellQuote(gnuplot_) + " " + ShellQuote(script.string()) + " > /dev/null 2> " +
                            ShellQuote(err.string()));
    const std::string error = FirstError(Slurp(err));
    std::error_code ec;
    const auto bytes = fs::exists(out, ec) ? fs::file_size(out, ec) : 0;
    if (st != 0 || !error.empty() || bytes == 0) {
      keep_ = true;
      throw RunError("report: figure " + stem + ": gnuplot " +
                     (bytes == 0 ? std::string("wrote no ") + term.ext : std::string("failed on the ") + term.ext) +
                     " (exit " + std::to_string(st) + (error.empty() ? "" : ": " + error) + "; script " +
                     script.string() + ")");
    }
    outputs.emplace_back(out_dir / (stem + "." + term.ext), Slurp(out));
  }
  for (const auto& [path, content] : outputs) WriteFileAtomic(path, content);
  spdlog::info("report: figure {} ({}x{}) in {:.2f} s", stem, width, height, clock.Seconds());
}

}  // namespace rcvs::report
