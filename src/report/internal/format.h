// Number formatting shared by the report's figures and its headline table.
#pragma once

#include <cstdio>
#include <string>

namespace rcvs::report::internal {

/// printf-style formatting of one number, e.g. Fmt("%.2f deg", x).
inline std::string Fmt(const char* f, double x) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, x);
  return buf;
}

/// A fraction as a percentage with one decimal: 0.9991 → "99.9 %".
inline std::string Pct(double x) { return Fmt("%.1f %%", 100.0 * x); }

}  // namespace rcvs::report::internal
