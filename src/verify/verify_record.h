// verify.json (format "rcvs.verify/2", docs/verify.md): the one record `rcvs verify` writes and
// its consumers read back (the report, the run summary, `rcvs sweep`).  VerifyToJson writes every
// field, VerifyRecordFromJson reads and type-checks every field before anything uses the file, so
// that a malformed file is one InputError line naming the file and the field.
#pragma once

#include <array>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "funnel/terminal_bound.h"
#include "verify/flight_calibration.h"
#include "verify/provenance.h"
#include "verify/robustness_margin.h"
#include "verify/verify.h"

namespace rcvs::verify {

/// monte_carlo.vision.perception_error.calibration: the error model's calibrated statement beside
/// the vision campaign's measured exceedance (CompareCalibrationInLoop, verify.h).
struct CalibrationInLoopRecord {
  double alpha = 0.0;                 ///< [-] per-measurement exceedance probability of the model
  double delta = 0.0;                 ///< [-] 1 − δ: the calibration's confidence
  int n = 0;                          ///< [-] calibration samples
  int allowed_exceedances = 0;        ///< [-] j
  double factor = 1.0;                ///< [-] the calibration factor on every s and l
  int measurements_per_run = 0;       ///< [-] measurements of one vision run
  double per_run_bound = 0.0;         ///< [-] min(1, N α)
  long measured_exceedances = 0;      ///< [-] k: measurements above a bound
  long measurements = 0;              ///< [-] N
  double measured_fraction = 0.0;     ///< [-] k/N
  double clopper_pearson_upper = 1.0; ///< [-] one-sided (1 − δ) upper bound on k/N
};

/// sampled_data: the measurement periods the proof and the campaigns use (docs/theory.md
/// § Sampled-data feedback).
struct SampledDataRecord {
  double control_period_s = 0.0;  ///< [s] the proof's hold (0: continuous-time feedback)
  double model_period_s = 0.0;    ///< [s] 1/verify.control_rate_hz
  double vision_period_s = 0.0;   ///< [s] 1/verify.vision_rate_hz
  double c1_max = 0.0;            ///< [-] max over the intervals of the hold's c1
  /// per error channel (roll, line_of_sight, rate), fixed gain only: how far the hold widens the
  /// channel's s and l at most.
  std::optional<std::array<double, 3>> widening_s, widening_l;
};

struct VerifyRecord {
  std::string path;        ///< the file it was read from ("" for a record to write)
  bool certified = false;  ///< the certificate held (dense check, γ re-check, provenance, model campaign)
  bool passed = false;     ///< the stage's acceptance (exit 0); `certified` in files that predate it
  int ranks = 1;           ///< processes the Monte Carlo ran on; 1 in files that predate it
  DenseCheckResult dense_check;
  GammaCheckResult gamma_check;
  /// "model", then "vision" and "vision_baseline" when they ran, in the file's order; without
  /// trajectories (mc_trajectories.csv holds them).
  std::vector<MonteCarloResult> campaigns;
  std::optional<CalibrationInLoopRecord> vision_calibration;  ///< with a vision campaign and a calibrated error model
  /// flight_calibration: the per-flight statement (with the calibration flights; campaign "flights").
  std::optional<FlightCalibration> flight_calibration;
  funnel::TerminalPointingBound terminal_pointing;
  ProvenanceCheck provenance;
  std::string nonlinearity_channel;  ///< "linear", "full", ... (funnel/problem.h)
  /// robustness.funnel / robustness.design (docs/theory.md § Robustness margin); factor 0: not computed.
  RobustnessMargin robustness_funnel, robustness_design;
  double control_period_s = 0.0;     ///< [s] the same as sampled_data.control_period_s
  SampledDataRecord sampled_data;
  /// HashFile (core/stage_runner.h) of the funnel.json this record judged; "" in files that
  /// predate it.  A verdict speaks for that file only (JudgedFunnel).
  std::string funnel_hash;

  /// The campaign of that name, or nullptr.
  const MonteCarloResult* Campaign(const std::string& name) const;
};

/// Whether `record` judged the funnel.json at `funnel_json` (its hash is the one recorded): a
/// verdict read beside another funnel.json (a re-synthesis after verify, or verify interrupted)
/// says nothing about it.
bool JudgedFunnel(const VerifyRecord& record, const std::filesystem::path& funnel_json);

/// verify.json (the text is `.dump(2)` of it plus a newline).
nlohmann::json VerifyToJson(const VerifyRecord& record);
/// The "monte_carlo" object alone (the run summary copies it).
nlohmann::json MonteCarloToJson(const VerifyRecord& record);

/// InputError naming the field ("<source>: monte_carlo.model.runs: missing", "<source>: format
/// is ..., expected \"rcvs.verify/2\"", "<source>: monte_carlo.vision.certified_law: not
/// true/false").
VerifyRecord VerifyRecordFromJson(const nlohmann::json& j, const std::string& source);
/// The same from the file (InputError when it is missing or not JSON).
VerifyRecord ReadVerifyRecord(const std::filesystem::path& path);

}  // namespace rcvs::verify
