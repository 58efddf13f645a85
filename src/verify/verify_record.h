// verify.json (format "rcvs.verify/1", docs/verify.md) as its consumers read it back: the
// report, the run summary, `rcvs sweep`.  The verdicts are typed fields; the per-campaign and
// per-check records stay JSON objects for display, their fields read with core/json_io.h.
#pragma once

#include <filesystem>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

namespace rcvs::verify {

/// The certified terminal pointing bound over E_Q(tf) (docs/theory.md § Terminal pointing).
struct TerminalPointingRecord {
  double certified_bound_deg = 0.0;  ///< [deg]
  double first_order_deg = 0.0;      ///< [deg] the first-order estimate of the same bound
};

struct VerifyRecord {
  std::string path;           ///< the file it was read from
  bool certified = false;     ///< the certificate held (dense check, γ re-check, provenance)
  bool passed = false;        ///< the stage's acceptance (exit 0); `certified` in files that predate it
  int ranks = 1;              ///< processes the Monte Carlo ran on
  /// campaign name ("model", "vision", "vision_baseline") → its record, each an object with
  /// runs, fraction_in_funnel, fraction_control_in_Rmax checked to be numbers.
  nlohmann::json monte_carlo = nlohmann::json::object();
  std::optional<TerminalPointingRecord> terminal_pointing;  ///< absent in files that predate it
  nlohmann::json dense_check;  ///< null when absent
  nlohmann::json gamma_check;  ///< null when absent
};

/// InputError naming the field ("<source>: monte_carlo.model.runs: missing", "<source>: format
/// is ..., expected \"rcvs.verify/1\"").
VerifyRecord VerifyRecordFromJson(const nlohmann::json& j, const std::string& source);
/// The same from the file (InputError when it is missing or not JSON).
VerifyRecord ReadVerifyRecord(const std::filesystem::path& path);

}  // namespace rcvs::verify
