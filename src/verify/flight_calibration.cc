#include "verify/flight_calibration.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <stdexcept>
#include <utility>

#include "core/error.h"
#include "core/io.h"
#include "core/json_io.h"
#include "errormodel/calibration.h"
#include "funnel/design_search.h"

namespace rcvs::verify {

using nlohmann::json;

namespace {
// A score or factor is +∞ for a flight whose estimate was not finite; JSON has no infinity.
constexpr const char* kInfinite = "inf";

json ScoreToJson(double v) { return std::isfinite(v) ? json(v) : json(kInfinite); }

double ScoreFromJson(const json& v, const std::string& where) {
  if (v.is_string() && v.get<std::string>() == kInfinite) return INFINITY;
  if (v.is_number() && std::isfinite(v.get<double>())) return v.get<double>();
  throw InputError(where + ": not a number or \"" + std::string(kInfinite) + "\"");
}
// Which setting covers c_run: the bounds whose own order statistic exceeds c_design, each with
// the margin it needs (m_b × c_run_b / c_design), else the global error_margin.
std::string RaiseAdvice(const FlightCalibration& f) {
  std::string out;
  for (size_t b = 0; b < 4; ++b) {
    if (!(f.bound_c_run[b] > f.c_design)) continue;
    out += std::string(out.empty() ? "" : ", ") + funnel::BoundMarginField(static_cast<int>(b)) + " to at least " +
           (std::isfinite(f.bound_c_run[b]) ? FormatShort(f.bound_margins[b] * f.bound_c_run[b] / f.c_design, 4) : std::string("inf"));
  }
  if (out.empty()) return "raise synthesis.error_margin to at least " + FormatShort(f.c_run, 4);
  return "raise " + out + " (or synthesis.error_margin to " + FormatShort(f.c_run, 4) +
         "), or let synthesis.design_flights choose the margins";
}

json MarginArrayToJson(const std::array<double, 4>& m) {
  json a = json::array();
  for (double v : m) a.push_back(std::isnan(v) ? json() : ScoreToJson(v));
  return a;
}
}  // namespace

int FlightAllowedExceedances(int flights, double alpha, double delta) {
  return errormodel::AllowedExceedancesUpTo(flights, alpha, delta, flights - 1);
}

double FlightFactor(std::vector<double> scores, int j) { return errormodel::OrderStatistic(std::move(scores), j); }

FlightCalibration CalibrateFlights(const MonteCarloResult& flights, double alpha, double delta, const std::string& start,
                                   std::uint64_t seed, double c_design, bool certificate_holds,
                                   const std::function<bool(double, std::string*)>& reprove,
                                   const std::array<double, 4>& bound_margins) {
  FlightCalibration f;
  f.alpha = alpha;
  f.delta = delta;
  f.flights = flights.runs;
  f.start = start;
  f.seed = seed;
  f.rate_hz = flights.control_rate_hz;
  f.scores = flights.run_scores;
  f.c_design = c_design;
  if (static_cast<int>(f.scores.size()) != f.flights || static_cast<int>(flights.run_contained.size()) != f.flights) {
    throw RunError("verify: the calibration flights' campaign has " + std::to_string(f.scores.size()) + " scores and " +
                   std::to_string(flights.run_contained.size()) + " outcomes for " + std::to_string(f.flights) + " flights");
  }
  f.allowed_exceedances = FlightAllowedExceedances(f.flights, alpha, delta);
  if (f.allowed_exceedances < 0) {
    throw InputError("verify.flight_runs: " + std::to_string(f.flights) + " flights cannot state flight_alpha = " +
                     FormatFull(alpha) + " at flight_delta = " + FormatFull(delta) +
                     " ((1 - flight_alpha)^flight_runs <= flight_delta is needed)");
  }
  f.c_run = FlightFactor(f.scores, f.allowed_exceedances);
  f.bound_margins = bound_margins;
  if (flights.run_bound_scores.size() == f.scores.size()) {
    for (size_t b = 0; b < 4; ++b) {
      std::vector<double> part;
      for (const auto& r : flights.run_bound_scores) part.push_back(r[b]);
      f.bound_c_run[b] = FlightFactor(std::move(part), f.allowed_exceedances);
    }
  }
  // The scale that covers c_run: the certificate's own (c_design) when it is enough, else this
  // funnel re-proved at c_run.
  if (f.c_run <= c_design) {
    f.margin = c_design;
  } else if (std::isfinite(f.c_run)) {
    f.reproved = true;
    f.reproof_holds = reprove(f.c_run, &f.reproof_limit);
    if (f.reproof_holds) f.reproof_limit.clear();
    f.margin = f.reproof_holds ? f.c_run : 0.0;
  }
  for (int i = 0; i < f.flights; ++i) {
    f.flights_contained += flights.run_contained[static_cast<size_t>(i)];
    // A flight whose every frame was within margin × the bounds is inside the proof's premise.
    if (f.margin > 0.0 && f.scores[static_cast<size_t>(i)] <= f.margin && !flights.run_contained[static_cast<size_t>(i)])
      ++f.contradictions;
  }
  f.measurements = flights.perception.measurements;
  f.measurements_above = flights.perception.measurements - flights.perception.within_every_bound;
  f.certified_per_flight = certificate_holds && f.margin > 0.0 && f.contradictions == 0;
  return f;
}

std::string FlightStatementLine(const FlightCalibration& f) {
  const std::string head = "per flight (" + std::to_string(f.flights) + " calibration flights from D0 = " + f.start +
                           " on E_Q(t0), j = " + std::to_string(f.allowed_exceedances) + ", c_run = " +
                           FormatShort(f.c_run, 4) + "): ";
  if (f.certified_per_flight) {
    return head + "with confidence " + FormatShort(1.0 - f.delta, 4) +
           ", a flight started from D0 stays in E_Q(t), within the torque, rate and field-of-view limits, and ends "
           "within the certified terminal bound with probability >= " + FormatShort(1.0 - f.alpha, 4) +
           " (the funnel proved with every perception bound x " + FormatShort(f.margin, 4) + " >= c_run)";
  }
  std::string why;
  if (f.margin <= 0.0) {
    why = "c_run " + FormatShort(f.c_run, 4) + " exceeds the margin this funnel is proved at (x " + FormatShort(f.c_design, 4) +
          " = synthesis.error_margin" +
          (f.reproved ? std::string("; re-proved at c_run: fails, ") + f.reproof_limit : std::string()) +
          "): " + RaiseAdvice(f);
  } else if (f.contradictions > 0) {
    why = std::to_string(f.contradictions) + " flights within the proved margin left the funnel or a limit (a contradiction of the proof)";
  } else {
    why = "the certificate itself does not hold";
  }
  return head + "NOT certified per flight: " + why;
}

json FlightCalibrationToJson(const FlightCalibration& f) {
  json scores = json::array();
  for (double s : f.scores) scores.push_back(ScoreToJson(s));
  return json{{"alpha", f.alpha},
              {"delta", f.delta},
              {"flights", f.flights},
              {"allowed_exceedances", f.allowed_exceedances},
              {"c_run", ScoreToJson(f.c_run)},
              {"start_distribution", f.start},
              {"seed", f.seed},
              {"rate_hz", f.rate_hz},
              {"flights_contained", f.flights_contained},
              {"c_design", f.c_design},
              {"reproved", f.reproved},
              {"reproof_holds", f.reproof_holds},
              {"reproof_limit", f.reproof_limit},
              {"margin", f.margin},
              {"contradictions", f.contradictions},
              {"measurements", f.measurements},
              {"measurements_above_bound", f.measurements_above},
              {"certified_per_flight", f.certified_per_flight},
              {"statement", FlightStatementLine(f)},
              {"bound_order", {"scalar", "roll", "line_of_sight", "rate"}},
              {"bound_margins", MarginArrayToJson(f.bound_margins)},
              {"bound_c_run", MarginArrayToJson(f.bound_c_run)},
              {"scores", scores}};
}

FlightCalibration FlightCalibrationFromJson(const json& j, const std::string& w) {
  FlightCalibration f;
  f.alpha = JsonNumber(j, "alpha", w);
  f.delta = JsonNumber(j, "delta", w);
  f.flights = static_cast<int>(JsonInteger(j, "flights", w));
  f.allowed_exceedances = static_cast<int>(JsonInteger(j, "allowed_exceedances", w));
  f.c_run = ScoreFromJson(JsonMember(j, "c_run", w), JsonFieldName(w, "c_run"));
  f.start = JsonString(j, "start_distribution", w);
  const json& seed = JsonMember(j, "seed", w);
  if (!seed.is_number_unsigned()) throw InputError(JsonFieldName(w, "seed") + ": not an unsigned integer");
  f.seed = seed.get<std::uint64_t>();
  f.rate_hz = JsonNumber(j, "rate_hz", w);
  f.flights_contained = static_cast<int>(JsonInteger(j, "flights_contained", w));
  f.c_design = JsonNumber(j, "c_design", w);
  f.reproved = JsonBool(j, "reproved", w);
  f.reproof_holds = JsonBool(j, "reproof_holds", w);
  f.reproof_limit = JsonString(j, "reproof_limit", w);
  f.margin = JsonNumber(j, "margin", w);
  f.contradictions = static_cast<int>(JsonInteger(j, "contradictions", w));
  f.measurements = JsonInteger(j, "measurements", w);
  f.measurements_above = JsonInteger(j, "measurements_above_bound", w);
  f.certified_per_flight = JsonBool(j, "certified_per_flight", w);
  // Additive fields: a file written before the bounds' margins reads as every margin 1.
  for (const auto& [key, arr] : {std::pair<const char*, std::array<double, 4>*>{"bound_margins", &f.bound_margins},
                                 {"bound_c_run", &f.bound_c_run}}) {
    if (!j.contains(key)) continue;
    const json& a = JsonArray(j, key, w);
    if (a.size() != 4) throw InputError(JsonFieldName(w, key) + ": " + std::to_string(a.size()) + " entries, not 4");
    for (size_t b = 0; b < 4; ++b)
      (*arr)[b] = a[b].is_null() ? NAN : ScoreFromJson(a[b], JsonFieldName(w, key) + "[" + std::to_string(b) + "]");
  }
  const json& scores = JsonArray(j, "scores", w);
  for (size_t i = 0; i < scores.size(); ++i)
    f.scores.push_back(ScoreFromJson(scores[i], JsonFieldName(w, "scores") + "[" + std::to_string(i) + "]"));
  if (static_cast<int>(f.scores.size()) != f.flights) {
    throw InputError(JsonFieldName(w, "scores") + ": " + std::to_string(f.scores.size()) + " scores for " +
                     std::to_string(f.flights) + " flights");
  }
  return f;
}

}  // namespace rcvs::verify
