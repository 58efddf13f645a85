// The sweep's summary (docs/sweep.md § Summary): summary.json, summary.csv and sweep.html (one
// self-contained page: the case table and the figure of the headline numbers against the varied
// parameter, embedded as base64 SVG and checked by the page's own load handler).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "core/error.h"
#include "core/io.h"
#include "core/log.h"
#include "report/gnuplot.h"
#include "report/report.h"
#include "sweep/sweep.h"

namespace rcvs::sweep {

namespace fs = std::filesystem;

namespace {

std::string CsvField(const std::string& v) {
  if (v.find_first_of(",\"\n") == std::string::npos) return v;
  std::string q = "\"";
  for (char ch : v) q += ch == '"' ? std::string("\"\"") : std::string(1, ch);
  return q + "\"";
}

std::string Num(const nlohmann::json& j, const char* key) {
  return j.contains(key) && j[key].is_number() ? FormatFull(j[key].get<double>()) : "";
}

std::string Short(const nlohmann::json& j, const char* key, const char* fmt = "%.4g") {
  if (!j.contains(key) || !j[key].is_number()) return "–";
  char buf[64];
  std::snprintf(buf, sizeof buf, fmt, j[key].get<double>());
  return buf;
}

bool ParseNumber(const std::string& s, double* v) {
  if (s.empty()) return false;
  char* end = nullptr;
  *v = std::strtod(s.c_str(), &end);
  return end && *end == '\0' && std::isfinite(*v);
}

// The figure: entry volume, κ, terminal pointing error and peak torque per case, against the
// varied parameter when there is one numeric one, else against the case.
std::string DrawFigure(const SweepSpec& spec, const nlohmann::json& cases, const fs::path& dir) {
  report::GnuplotSession gp;
  bool numeric = spec.varied.size() == 1 && spec.varied[0] != "scenario";
  std::vector<double> xs;
  for (size_t i = 0; i < cases.size(); ++i) {
    double x = static_cast<double>(i + 1);
    if (numeric) {
      const auto& v = cases[i].value("values", nlohmann::json::object());
      numeric = v.contains(spec.varied[0]) && ParseNumber(v[spec.varied[0]].get<std::string>(), &x);
    }
    xs.push_back(x);
  }
  if (!numeric)
    for (size_t i = 0; i < xs.size(); ++i) xs[i] = static_cast<double>(i + 1);
  struct Panel {
    const char* key;
    const char* title;
  };
  const Panel panels[] = {{"entry_volume", "funnel entry volume (det Q(t_0))^{1/6}"},
                          {"kappa", "fill ratio {/Symbol k}"},
                          {"terminal_pointing_error_max_deg", "terminal pointing error, max over runs [deg]"},
                          {"peak_torque_Nm", "peak torque |u_i| [N m]"}};
  std::string body =
      "set encoding utf8\nset grid lc rgb '#dddddd'\nset border lc rgb '#444444'\nset key top right font ',8' samplen 2\n"
      "set multiplot layout 2,2 title " +
      report::GnuplotQuote(spec.title + ": " + std::to_string(cases.size()) + " cases") + "\n";
  // Names keep their underscores (noenhanced); the range takes in the failed cases' marks.
  if (numeric) {
    double lo = xs.empty() ? 0.0 : *std::min_element(xs.begin(), xs.end());
    double hi = xs.empty() ? 1.0 : *std::max_element(xs.begin(), xs.end());
    const double pad = hi > lo ? 0.05 * (hi - lo) : 0.5 * std::max(1.0, std::abs(lo));
    body += "set xlabel " + report::GnuplotQuote(spec.varied[0]) + " noenhanced\nset xrange [" + FormatFull(lo - pad) +
            ":" + FormatFull(hi + pad) + "]\n";
  } else {
    std::string tics;
    for (size_t i = 0; i < cases.size(); ++i) {
      tics += (i ? ", " : "") + report::GnuplotQuote(cases[i]["name"].get<std::string>()) + " " + std::to_string(i + 1);
    }
    body += "set xtics (" + tics + ") rotate by -25 font ',7' noenhanced\nset xrange [0.5:" + std::to_string(cases.size() + 0.5) +
            "]\nunset xlabel\n";
  }
  int p = 0;
  for (const auto& panel : panels) {
    std::vector<std::vector<double>> ok, bad;
    std::string labels;
    for (size_t i = 0; i < cases.size(); ++i) {
      const auto& c = cases[i];
      if (c.contains(panel.key) && c[panel.key].is_number()) {
        (c.value("certified", false) ? ok : bad).push_back({xs[i], c[panel.key].get<double>()});
      } else if (c.value("status", "") != "passed") {
        labels += "set label " + report::GnuplotQuote("failed: " + c.value("failed_stage", std::string("?"))) +
                  " at first " + FormatFull(xs[i]) + ", graph 0.5 center rotate by 90 tc rgb '#c03030' font ',8' noenhanced\n";
      }
    }
    if (ok.empty() && bad.empty()) ok.push_back({xs.empty() ? 0.0 : xs[0], NAN});
    const std::string fok = gp.Data(std::string(panel.key) + "_ok.dat", ok);
    const std::string fbad = gp.Data(std::string(panel.key) + "_bad.dat", bad);
    body += "unset label\n" + labels + "set title " + report::GnuplotQuote(panel.title) + " font ',10'\n";
    body += std::string(p == 0 ? "set key below\n" : "unset key\n");
    body += "plot " + fok + " using 1:2 with points pt 7 ps 1.2 lc rgb '#2a7a2a' title 'certified'";
    if (!bad.empty()) body += ", " + fbad + " using 1:2 with points pt 2 ps 1.4 lc rgb '#c03030' title 'not certified'";
    body += "\n";
    ++p;
  }
  body += "unset multiplot\n";
  fs::create_directories(dir);
  gp.Render("sweep", body, 1100, 800, dir);
  return ReadFile(dir / "sweep.svg", "sweep.svg");
}

}  // namespace

// The numbers of a case the summary keeps (nothing that depends on where or when it ran,
// except wall_time_s): two runs of one sweep have equal summaries up to the wall times.
nlohmann::json SummaryEntry(const std::string& name, const fs::path& case_dir) {
  nlohmann::json s = {{"name", name}};
  std::optional<CaseRecord> rec;
  std::string unreadable;
  try {
    rec = ReadCaseRecord(case_dir);
  } catch (const InputError& e) {
    unreadable = e.what();
  }
  if (!rec) {
    s["status"] = "missing";
    s["certified"] = false;
    s["failed_stage"] = "sweep";
    s["reason"] = unreadable.empty() ? "no record: the case did not finish" : "unreadable record: " + unreadable;
    return s;
  }
  const nlohmann::json r = ToJson(*rec);
  for (const char* k : {"values", "status", "certified", "failed_stage", "reason", "entry_volume", "kappa",
                        "entry_volume_ratio_to_uniform", "error_model", "terminal_pointing_error_max_deg",
                        "peak_torque_Nm", "monte_carlo", "wall_time_s"}) {
    if (r.contains(k)) s[k] = r[k];
  }
  return s;
}

void WriteSummary(const SweepSpec& spec, const SweepOptions& opt, int ranks, double seconds) {
  nlohmann::json cases = nlohmann::json::array();
  int failed = 0, certified = 0;
  for (const auto& c : spec.cases) {
    const nlohmann::json s = SummaryEntry(c.name, opt.out_dir / "cases" / c.name);
    failed += s.value("status", "") != "passed";
    certified += s.value("certified", false);
    cases.push_back(s);
  }
  nlohmann::json sum = {{"format", "rcvs.sweep/1"},
                        {"sweep", spec.file.string()},
                        {"title", spec.title},
                        {"base", spec.base_file.empty() ? "built-in default" : spec.base_file},
                        {"varied", spec.varied},
                        {"cases_total", cases.size()},
                        {"cases_failed", failed},
                        {"cases_certified", certified},
                        {"ranks", ranks},
                        {"wall_time_s", seconds},
                        {"cases", cases}};
  WriteFileAtomic(opt.out_dir / "summary.json", sum.dump(2) + "\n");

  std::ostringstream csv;
  csv << "name";
  for (const auto& f : spec.varied) csv << "," << CsvField(f);
  csv << ",status,certified,failed_stage,reason,entry_volume,kappa,terminal_pointing_error_max_deg,peak_torque_Nm,"
         "wall_time_s\n";
  for (const auto& c : cases) {
    csv << CsvField(c["name"].get<std::string>());
    const auto values = c.value("values", nlohmann::json::object());
    for (const auto& f : spec.varied) csv << "," << CsvField(values.value(f, std::string()));
    csv << "," << c.value("status", "") << "," << (c.value("certified", false) ? "true" : "false") << ","
        << CsvField(c.value("failed_stage", "")) << "," << CsvField(c.value("reason", "")) << "," << Num(c, "entry_volume")
        << "," << Num(c, "kappa") << "," << Num(c, "terminal_pointing_error_max_deg") << "," << Num(c, "peak_torque_Nm")
        << "," << Num(c, "wall_time_s") << "\n";
  }
  WriteFileAtomic(opt.out_dir / "summary.csv", csv.str());

  std::string svg, figure_note;
  try {
    svg = DrawFigure(spec, cases, opt.out_dir / "figures");
  } catch (const std::exception& e) {  // the tables are still worth a page
    figure_note = e.what();
    spdlog::warn("sweep: the figure could not be drawn: {}", e.what());
  }
  std::string h = "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>" +
                  report::HtmlEscape(spec.title) + " — RCVS sweep</title>\n<style>\n"
                  "body{font-family:'DejaVu Sans',sans-serif;max-width:1250px;margin:1.5em auto;color:#222}\n"
                  "table{border-collapse:collapse;font-size:0.88em} td,th{border:1px solid #bbb;padding:3px 7px;"
                  "text-align:left} th{background:#eef} tr.failed td{background:#fdecec} tr.uncert td{background:#fff6e0}\n"
                  "figure img{max-width:100%;border:1px solid #ddd} #figure-check{font-size:0.8em;color:#666}\n"
                  "</style>\n</head>\n<body>\n";
  char line[256];
  std::snprintf(line, sizeof line, "%zu cases: %d certified, %d failed; %d %s, %.1f s", cases.size(), certified, failed,
                ranks, ranks == 1 ? "process" : "MPI ranks", seconds);
  h += "<h1>" + report::HtmlEscape(spec.title) + "</h1>\n<p>" + report::HtmlEscape(line) + ". Base scenario: " +
       report::HtmlEscape(spec.base_file.empty() ? "built-in default" : spec.base_file) + ". Sweep file: " +
       report::HtmlEscape(spec.file.string()) + ".</p>\n<h2>Cases</h2>\n<table>\n<tr><th>case</th>";
  for (const auto& f : spec.varied) h += "<th>" + report::HtmlEscape(f) + "</th>";
  h += "<th>result</th><th>entry volume</th><th>&kappa;</th><th>terminal pointing error max [deg]</th>"
       "<th>peak torque [N m]</th><th>wall time [s]</th><th>reason</th></tr>\n";
  for (const auto& c : cases) {
    const bool passed = c.value("status", "") == "passed";
    const bool cert = c.value("certified", false);
    h += std::string("<tr class=\"") + (passed ? (cert ? "ok" : "uncert") : "failed") + "\"><td>" +
         report::HtmlEscape(c["name"].get<std::string>()) + "</td>";
    const auto values = c.value("values", nlohmann::json::object());
    for (const auto& f : spec.varied) h += "<td>" + report::HtmlEscape(values.value(f, std::string())) + "</td>";
    const std::string result =
        passed ? (cert ? "certified" : "passed, not certified") : "failed at " + c.value("failed_stage", std::string("?"));
    h += "<td>" + report::HtmlEscape(result) + "</td><td>" + Short(c, "entry_volume") + "</td><td>" + Short(c, "kappa", "%.3f") +
         "</td><td>" + Short(c, "terminal_pointing_error_max_deg") + "</td><td>" + Short(c, "peak_torque_Nm") + "</td><td>" +
         Short(c, "wall_time_s", "%.1f") + "</td><td>" + report::HtmlEscape(c.value("reason", "")) + "</td></tr>\n";
  }
  h += "</table>\n<h2>Headline numbers against the varied parameter</h2>\n";
  if (!svg.empty()) {
    h += "<figure>\n<img class=\"rcvs-figure\" alt=\"sweep figure\" src=\"data:image/svg+xml;base64," +
         report::Base64(svg) +
         "\">\n<figcaption>Per case: funnel entry volume, fill ratio, terminal pointing error (max over the Monte Carlo "
         "runs of every campaign) and peak torque; green: certified, red: not certified; a failed case is marked with "
         "its stage (files: figures/sweep.png, figures/sweep.svg).</figcaption>\n</figure>\n";
  } else {
    h += "<p>No figure: " + report::HtmlEscape(figure_note) + "</p>\n";
  }
  h += "<p id=\"figure-check\">figure check pending</p>\n"
       "<script>\n"
       "window.addEventListener('load', function () {\n"
       "  var imgs = document.querySelectorAll('img.rcvs-figure'), ok = 0;\n"
       "  for (var i = 0; i < imgs.length; ++i) if (imgs[i].complete && imgs[i].naturalWidth > 0) ++ok;\n"
       "  document.getElementById('figure-check').textContent = 'figures-loaded ' + ok + '/' + imgs.length;\n"
       "});\n"
       "</script>\n</body>\n</html>\n";
  WriteFileAtomic(opt.out_dir / "sweep.html", h);
}

}  // namespace rcvs::sweep
