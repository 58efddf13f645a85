// The report page: a self-contained HTML document (no external resources).  Figures are
// embedded as <img src="data:image/svg+xml;base64,...">; an inline script checks after load that
// every figure decoded (naturalWidth > 0) and writes the verdict into #figure-check, which the
// headless-Chromium test reads back with --dump-dom.
#pragma once

#include <string>
#include <vector>

namespace rcvs::report::internal {

struct HtmlRow {
  std::string label;
  std::string value;
  std::string note;  ///< source artifact / field
};

struct HtmlFigure {
  std::string stem;     ///< file stem (links to <stem>.png, <stem>.svg beside the page)
  std::string title;
  std::string caption;
  std::string svg;      ///< the SVG bytes
};

struct HtmlPage {
  std::string title;
  std::string subtitle;
  std::vector<HtmlRow> headline;
  std::vector<std::string> notes;
  std::vector<HtmlFigure> figures;
};

/// Escapes &, <, >, " for HTML text and attributes.
std::string HtmlEscape(const std::string& s);

std::string BuildHtml(const HtmlPage& page);

}  // namespace rcvs::report::internal
