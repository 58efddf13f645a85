// A sweep case's record, DIR/cases/<name>/case.json (format "rcvs.sweep-case/1", docs/sweep.md
// § Layout): what the case's pipeline did and its headline numbers.  The case runner writes it
// last; the resume check and the summary read it back through CaseRecordFromJson, so a record
// that another binary or a hand edit left malformed is one line naming the field
// ("cases/a/case.json: stages[2].seconds: missing"), never a silently dropped number.
#pragma once

#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/stats.h"

namespace rcvs::sweep {

inline constexpr const char* kCaseFormat = "rcvs.sweep-case/1";

/// One Monte Carlo campaign of the case's verify.json, as the summary shows it.
struct CampaignHeadline {
  int runs = 0;                           ///< [-]
  double fraction_in_funnel = 0.0;        ///< [-]
  double fraction_control_in_Rmax = 0.0;  ///< [-]
  double max_torque_Nm = 0.0;             ///< [N m] max over runs and axes of |u_i|
  bool certified_law = true;              ///< false for the uncertified vision_baseline
  std::optional<Percentiles> terminal_pointing_error_deg;  ///< [deg] over the runs
  bool operator==(const CampaignHeadline&) const;
};

/// One stage of the case: how it was obtained and its exit status.
struct StageRecord {
  std::string stage;     ///< "nominal" … "report"
  std::string source;    ///< "ran", "shared", "cached", or "threw" (an exception)
  int status = 0;        ///< the stage's exit status; -1 when it threw
  double seconds = 0.0;  ///< [s]
  bool operator==(const StageRecord&) const = default;
};

struct CaseRecord {
  std::string name;
  std::string scenario_hash;                  ///< ScenarioHash of the resolved scenario
  std::map<std::string, std::string> values;  ///< varied field → its value, as text
  bool passed = false;                        ///< status "passed" (every stage's checks held)
  std::string failed_stage;                   ///< empty when passed
  std::string reason;                         ///< one line; empty when passed
  bool certified = false;
  // The headline numbers, present only for the stages that completed in this case.
  std::optional<double> entry_volume;  ///< (det Q(t0))^(1/6)
  std::optional<double> kappa;         ///< the final fill ratio
  std::optional<double> mu;            ///< the tracking law's μ
  std::optional<double> entry_volume_ratio_to_uniform;
  std::optional<std::string> error_model;  ///< the synthesis's error model, when it synthesised
  std::optional<std::map<std::string, CampaignHeadline>> monte_carlo;  ///< when it verified
  std::optional<double> terminal_pointing_error_max_deg;  ///< [deg] over the certified law's campaigns
  std::optional<double> peak_torque_Nm;                   ///< [N m] over the certified law's campaigns
  std::optional<std::string> headline_error;  ///< why the headline numbers could not be read
  std::vector<StageRecord> stages;
  int rank = 0;              ///< the MPI rank (0 without MPI) that ran the case
  int threads = 1;           ///< [-] its threads
  double wall_time_s = 0.0;  ///< [s]
  bool operator==(const CaseRecord&) const;
};

nlohmann::json ToJson(const CaseRecord& record);
/// InputError naming the field ("<source>: monte_carlo.model.runs: missing", "<source>: format
/// is ..., expected \"rcvs.sweep-case/1\"").
CaseRecord CaseRecordFromJson(const nlohmann::json& j, const std::string& source);

/// Writes case_dir/case.json atomically (a temp name, then rename).
void WriteCaseRecord(const std::filesystem::path& case_dir, const CaseRecord& record);
/// case_dir/case.json; std::nullopt when there is none (the case did not finish).  A record that
/// is there but malformed is an InputError naming the file and the field.
std::optional<CaseRecord> ReadCaseRecord(const std::filesystem::path& case_dir);

}  // namespace rcvs::sweep
