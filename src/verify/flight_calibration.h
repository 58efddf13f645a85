// The per-flight statement (docs/theory.md § Per-flight statement; docs/verify.md § Per-flight
// calibration): M closed-loop flights with the certified law and the CNN in the loop, started
// from D0 on E_Q(t0), each scored by its worst frame
//   R_i = max over frames k and channels c of ‖P_c T D e_k‖ / (s_c‖D η_k‖ + l_c)  (and the scalar bound's ratio),
// j = the largest j with P(Bin(M, α) ≤ j) ≤ δ, c_run = R_(M−j) (the (M−j)-th smallest).  If the
// funnel is proved with every perception bound × c_run, then with confidence 1 − δ over the
// calibration flights a new flight from D0 stays in the funnel with probability ≥ 1 − α.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "verify/verify.h"

namespace rcvs::verify {

/// j: the largest j ≥ 0 with P(Bin(M, α) ≤ j) ≤ δ; −1 when even j = 0 fails ((1 − α)^M > δ).
/// (Flights are independent draws, so unlike the S2 calibration no cap on j applies.)
int FlightAllowedExceedances(int flights, double alpha, double delta);

/// R_(M−j): the (M−j)-th smallest of `scores` (1-based), not floored at 1 — a factor below 1
/// means the flights stayed inside the calibrated bound by that much.  Throws
/// std::invalid_argument unless 0 ≤ j < scores.size().
double FlightFactor(std::vector<double> scores, int allowed_exceedances);

/// verify.json → flight_calibration.
struct FlightCalibration {
  double alpha = 0.0;             ///< [-] α_run
  double delta = 0.0;             ///< [-] δ
  int flights = 0;                ///< [-] M
  int allowed_exceedances = 0;    ///< [-] j
  double c_run = 0.0;             ///< [-] R_(M−j)
  std::string start;              ///< D0: "uniform" or "boundary" (verify.flight_start)
  std::uint64_t seed = 0;         ///< [-] the flights' stream (StageSeed "verify.flights"), not the vision campaign's
  double rate_hz = 0.0;           ///< [Hz] camera frame rate of the flights (verify.vision_rate_hz)
  std::vector<double> scores;     ///< [-] R_i in flight order
  int flights_contained = 0;      ///< [-] flights that stayed in the funnel and every limit
  /// [-] synthesis.error_margin: the scale of every perception bound the certificate itself proves.
  double c_design = 1.0;
  /// c_run > c_design: this funnel was re-proved with every bound × c_run (HoldsWithErrorScale).
  bool reproved = false;
  bool reproof_holds = false;
  std::string reproof_limit;      ///< what fails in the re-proof ("" when it holds)
  /// [-] the scale this funnel is proved at that covers c_run: c_design, or c_run when re-proved
  /// and it holds; 0 when neither covers it.
  double margin = 0.0;
  /// Flights with R_i ≤ margin that nevertheless left the funnel or a limit: the proof says there
  /// are none, so one is a contradiction and the statement is withdrawn.
  int contradictions = 0;
  long measurements = 0;          ///< [-] frames of the flights
  long measurements_above = 0;    ///< [-] frames with an error above a bound (score > 1), per measurement
  bool certified_per_flight = false;
  /// [-] m_b: each bound's own margin the scores were divided by (synthesis.margin_* or the
  /// design flights'), in the order of SynthesisConfig::BoundMargins.
  std::array<double, 4> bound_margins{1.0, 1.0, 1.0, 1.0};
  /// [-] per bound, the same order statistic of the flights' parts of the score (which bound
  /// sets c_run; NaN when the campaign has no per-bound scores).
  std::array<double, 4> bound_c_run{NAN, NAN, NAN, NAN};
};

/// The statement from the flights' campaign (run_scores, run_contained): j, c_run and the flights'
/// bookkeeping; `reprove(c)` is asked only when c_run > c_design and must say whether this funnel
/// proves the certificate with every perception bound × c (`why`: what fails).  certified_per_flight
/// also needs `certificate_holds` (the dense check, provenance, γ and the model campaign).
/// Throws InputError naming verify.flight_runs when (M, α, δ) allows no statement.
FlightCalibration CalibrateFlights(const MonteCarloResult& flights, double alpha, double delta, const std::string& start,
                                   std::uint64_t seed, double c_design, bool certificate_holds,
                                   const std::function<bool(double c, std::string* why)>& reprove,
                                   const std::array<double, 4>& bound_margins = {1.0, 1.0, 1.0, 1.0});

/// The sentence `rcvs verify` prints and the report shows: the statement, or "not certified per
/// flight" with c_run and the margin.
std::string FlightStatementLine(const FlightCalibration& f);

nlohmann::json FlightCalibrationToJson(const FlightCalibration& f);
/// InputError naming the field under `where`.
FlightCalibration FlightCalibrationFromJson(const nlohmann::json& j, const std::string& where);

}  // namespace rcvs::verify
