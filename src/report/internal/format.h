// Number formatting shared by the report's figures and its headline table.
#pragma once

#include <string>

#include "core/io.h"

namespace rcvs::report::internal {

/// printf-style formatting of one number, e.g. Fmt("%.2f deg", x) (core/io.h FormatPrintf).
inline std::string Fmt(const char* f, double x) { return FormatPrintf(f, x); }

/// A fraction as a percentage with one decimal: 0.9991 → "99.9 %".
inline std::string Pct(double x) { return Fmt("%.1f %%", 100.0 * x); }

}  // namespace rcvs::report::internal
