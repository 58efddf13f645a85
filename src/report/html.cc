#include "report/internal/html.h"

#include "report/report.h"

namespace rcvs::report {

std::string Base64(const std::string& bytes) {
  static const char* kAlphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const unsigned v = (static_cast<unsigned char>(bytes[i]) << 16) | (static_cast<unsigned char>(bytes[i + 1]) << 8) |
                       static_cast<unsigned char>(bytes[i + 2]);
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += kAlphabet[(v >> 6) & 63];
    out += kAlphabet[v & 63];
  }
  if (i + 1 == bytes.size()) {
    const unsigned v = static_cast<unsigned char>(bytes[i]) << 16;
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += "==";
  } else if (i + 2 == bytes.size()) {
    const unsigned v = (static_cast<unsigned char>(bytes[i]) << 16) | (static_cast<unsigned char>(bytes[i + 1]) << 8);
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += kAlphabet[(v >> 6) & 63];
    out += '=';
  }
  return out;
}

std::string HtmlEscape(const std::string& s) {
  std::string out;
  out.reserve(s.size());
  for (char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

namespace internal {

std::string HtmlEscape(const std::string& s) { return report::HtmlEscape(s); }

std::string BuildHtml(const HtmlPage& page) {
  std::string h;
  h += "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>" + HtmlEscape(page.title) +
       "</title>\n<style>\n"
       "body{font-family:'DejaVu Sans',sans-serif;max-width:1150px;margin:1.5em auto;color:#222;background:#fff}\n"
       "h1{font-size:1.6em;margin-bottom:0.2em} h2{font-size:1.25em;margin-top:1.6em;border-bottom:1px solid #ccc}\n"
       "table.headline{border-collapse:collapse;margin:0.5em 0} table.headline td,table.headline th{border:1px solid #bbb;"
       "padding:3px 8px;text-align:left;font-size:0.92em} table.headline th{background:#eef}\n"
       "td.src{color:#666;font-size:0.85em} .notes li{color:#8a4b00}\n"
       "figure{margin:1em 0} figure img{max-width:100%;border:1px solid #ddd} figcaption{font-size:0.9em;color:#333}\n"
       "#figure-check{font-size:0.8em;color:#666}\n"
       "</style>\n</head>\n<body>\n";
  h += "<h1>" + HtmlEscape(page.title) + "</h1>\n<p>" + HtmlEscape(page.subtitle) + "</p>\n";
  h += "<h2>Headline numbers</h2>\n<table class=\"headline\">\n<tr><th>quantity</th><th>value</th><th>source</th></tr>\n";
  for (const auto& r : page.headline) {
    h += "<tr><td>" + HtmlEscape(r.label) + "</td><td>" + HtmlEscape(r.value) + "</td><td class=\"src\">" +
         HtmlEscape(r.note) + "</td></tr>\n";
  }
  h += "</table>\n";
  if (!page.notes.empty()) {
    h += "<h2>Notes</h2>\n<ul class=\"notes\">\n";
    for (const auto& n : page.notes) h += "<li>" + HtmlEscape(n) + "</li>\n";
    h += "</ul>\n";
  }
  for (const auto& f : page.figures) {
    h += "<h2 id=\"" + HtmlEscape(f.stem) + "\">" + HtmlEscape(f.title) + "</h2>\n<figure>\n";
    h += "<img class=\"rcvs-figure\" alt=\"" + HtmlEscape(f.title) + "\" src=\"data:image/svg+xml;base64," + Base64(f.svg) +
         "\">\n";
    h += "<figcaption>" + HtmlEscape(f.caption) + " (files: <a href=\"" + HtmlEscape(f.stem) + ".png\">" +
         HtmlEscape(f.stem) + ".png</a>, <a href=\"" + HtmlEscape(f.stem) + ".svg\">" + HtmlEscape(f.stem) +
         ".svg</a>)</figcaption>\n</figure>\n";
  }
  h += "<p id=\"figure-check\">figure check pending</p>\n"
       "<script>\n"
       "window.addEventListener('load', function () {\n"
       "  var imgs = document.querySelectorAll('img.rcvs-figure'), ok = 0, bad = [];\n"
       "  for (var i = 0; i < imgs.length; ++i) {\n"
       "    if (imgs[i].complete && imgs[i].naturalWidth > 0) ++ok; else bad.push(imgs[i].alt);\n"
       "  }\n"
       "  document.getElementById('figure-check').textContent =\n"
       "    'figures-loaded ' + ok + '/' + imgs.length + (bad.length ? ' failed: ' + bad.join('; ') : '');\n"
       "});\n"
       "</script>\n</body>\n</html>\n";
  return h;
}

}  // namespace internal
}  // namespace rcvs::report
