// The report page's table of headline numbers.
#pragma once

#include <vector>

#include "core/log.h"
#include "core/scenario.h"
#include "report/internal/artifacts.h"
#include "report/internal/html.h"

namespace rcvs::report::internal {

/// One row per headline number, each naming the artifact field it comes from; a value an
/// artifact does not record reads "not recorded", a synthesis that found no funnel "infeasible".
/// The last row is the report stage's time so far, on `stage_clock`.  InputError naming the
/// field if a field the table reads is malformed.
std::vector<HtmlRow> HeadlineTable(const Scenario& scenario, const ReportInputs& in, const Stopwatch& stage_clock);

}  // namespace rcvs::report::internal
