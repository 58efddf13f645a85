// Stage `report`: reads the run directory's artifacts and writes report/report.html — one
// self-contained page (every figure embedded as a base64 SVG <img>) — plus every figure as PNG and
// SVG in report/.  Figures (paper Figs. 3, 5–8) are drawn by gnuplot (report/gnuplot.h).
// docs/report.md describes the page and the files.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "core/scenario.h"

namespace rcvs::report {

struct ReportOptions {
  int threads = 1;               ///< [-] threads for the sample renders
  int render_spp = 0;            ///< [-] samples per pixel of the sample renders (a square; 0: render.samples_per_pixel)
  std::string gnuplot;           ///< gnuplot executable; empty: the one found at build time
  [[nodiscard]] std::optional<std::string> Validate() const;
};

struct ReportResult {
  std::filesystem::path html;            ///< report/report.html
  std::vector<std::string> figures;      ///< figure stems, in page order
  std::vector<std::string> notes;        ///< optional artifacts that were absent, and similar
  double seconds = 0.0;                  ///< [s] wall time of the whole stage
};

/// The figure stems the report writes (each as <stem>.png and <stem>.svg under report/).
const std::vector<std::string>& FigureStems();
/// Every file the report writes, relative to the run directory (report/report.html first).
std::vector<std::string> ReportArtifacts();

/// Builds the report of the run in `run_dir`.  Required: nominal.csv, funnel.json,
/// funnel_uniform.json, verify.json, gains.json (InputError naming the file if one is missing or
/// malformed).  Optional: error_model.json, mc_trajectories.csv (a note in the page if absent).
/// RunError naming the figure if a figure cannot be drawn.  Nothing is written under its final
/// name until it is complete; report.html is written last.
ReportResult WriteReport(const Scenario& scenario, const std::filesystem::path& run_dir, const ReportOptions& options);

/// RFC 4648 base64 (used to embed the figures).
std::string Base64(const std::string& bytes);
/// Escapes &, <, >, " for HTML text and attributes (the report's page and `rcvs sweep`'s).
std::string HtmlEscape(const std::string& s);

}  // namespace rcvs::report
