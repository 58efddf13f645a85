// The per-flight statement (docs/theory.md § Per-flight statement): the allowance j, the order
// statistic c_run, the verdict against the proved margin, the record's round trip, and the
// theorem's coverage on scores of a known distribution.
#include "verify/flight_calibration.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <random>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

#include "core/error.h"
#include "errormodel/calibration.h"

namespace {

using rcvs::verify::CalibrateFlights;
using rcvs::verify::FlightAllowedExceedances;
using rcvs::verify::FlightCalibration;
using rcvs::verify::FlightFactor;
using rcvs::verify::MonteCarloResult;

TEST(FlightCalibration, TheAllowanceIsTheLargestJWhoseBinomialTailIsAtMostDelta) {
  // Hand values (the binomial CDF summed exactly): (0.99)^459 = 0.00992 <= 0.01 < (0.99)^458.
  EXPECT_EQ(FlightAllowedExceedances(459, 0.01, 0.01), 0);
  EXPECT_EQ(FlightAllowedExceedances(458, 0.01, 0.01), -1);
  EXPECT_EQ(FlightAllowedExceedances(1000, 0.01, 0.01), 2);  // P(<= 2) = 0.00268, P(<= 3) = 0.0101
  EXPECT_EQ(FlightAllowedExceedances(2000, 0.01, 0.01), 9);  // P(<= 9) = 0.00484, P(<= 10) = 0.0105
  EXPECT_EQ(FlightAllowedExceedances(6, 0.4, 0.1), 0);       // 0.6^6 = 0.047, P(<= 1) = 0.233
  // Against a brute-force search, where the S2 allowance's cap j <= n alpha - 1 would bind.
  for (int m : {10, 50, 200, 777}) {
    for (double a : {0.05, 0.2, 0.5}) {
      for (double d : {0.01, 0.1, 0.6}) {
        int j = -1;
        for (int k = 0; k < m; ++k)
          if (rcvs::errormodel::BinomialCdf(k, m, a) <= d) j = k;
        EXPECT_EQ(FlightAllowedExceedances(m, a, d), j) << m << " " << a << " " << d;
      }
    }
  }
}

TEST(FlightCalibration, TheFactorIsTheOrderStatisticNotFlooredAtOne) {
  const std::vector<double> scores = {0.4, 0.9, 0.2, 0.7, 0.5};
  EXPECT_EQ(FlightFactor(scores, 0), 0.9);  // the largest
  EXPECT_EQ(FlightFactor(scores, 1), 0.7);  // the 4th smallest
  EXPECT_EQ(FlightFactor(scores, 4), 0.2);
  EXPECT_EQ(FlightFactor({0.3, INFINITY, 1.2}, 0), INFINITY);
  EXPECT_EQ(FlightFactor({0.3, INFINITY, 1.2}, 1), 1.2);
  EXPECT_THROW(FlightFactor(scores, 5), std::invalid_argument);
  EXPECT_THROW(FlightFactor(scores, -1), std::invalid_argument);
}

MonteCarloResult Flights(const std::vector<double>& scores, const std::vector<bool>& contained) {
  MonteCarloResult mc;
  mc.campaign = "flights";
  mc.runs = static_cast<int>(scores.size());
  mc.control_rate_hz = 5.0;
  mc.run_scores = scores;
  mc.run_contained = contained;
  mc.perception.measurements = 10 * mc.runs;
  mc.perception.within_every_bound = 10 * mc.runs - 3;
  return mc;
}

TEST(FlightCalibration, AFactorWithinTheDesignedMarginIsCoveredWithoutAReproof) {
  // 6 flights at alpha 0.4, delta 0.1: j = 0, c_run = the largest score.
  bool asked = false;
  const FlightCalibration f = CalibrateFlights(Flights({0.5, 1.1, 0.8, 0.9, 1.05, 0.3}, std::vector<bool>(6, true)), 0.4,
                                               0.1, "uniform", 77, 1.2, true, [&](double, std::string*) {
                                                 asked = true;
                                                 return false;
                                               });
  EXPECT_FALSE(asked);
  EXPECT_EQ(f.allowed_exceedances, 0);
  EXPECT_EQ(f.c_run, 1.1);
  EXPECT_EQ(f.margin, 1.2);
  EXPECT_TRUE(f.certified_per_flight);
  EXPECT_EQ(f.flights_contained, 6);
  EXPECT_EQ(f.measurements_above, 3);
  const std::string line = rcvs::verify::FlightStatementLine(f);
  EXPECT_NE(line.find("with confidence 0.9, a flight started from D0 stays in E_Q(t)"), std::string::npos) << line;
  EXPECT_NE(line.find("probability >= 0.6"), std::string::npos) << line;
  // The certificate itself must hold too.
  EXPECT_FALSE(CalibrateFlights(Flights({0.5, 1.1, 0.8, 0.9, 1.05, 0.3}, std::vector<bool>(6, true)), 0.4, 0.1, "uniform",
                                77, 1.2, false, [](double, std::string*) { return true; })
                   .certified_per_flight);
}

TEST(FlightCalibration, AFactorAboveTheMarginIsReprovedOrReportedWithBothNumbers) {
  const std::vector<double> scores = {0.5, 1.3, 0.8, 0.9, 1.05, 0.3};
  double asked_at = 0.0;
  const FlightCalibration no = CalibrateFlights(Flights(scores, std::vector<bool>(6, true)), 0.4, 0.1, "boundary", 77, 1.0,
                                                true, [&](double c, std::string* why) {
                                                  asked_at = c;
                                                  *why = "decrease condition on interval 0";
                                                  return false;
                                                });
  EXPECT_EQ(asked_at, 1.3);
  EXPECT_TRUE(no.reproved);
  EXPECT_FALSE(no.reproof_holds);
  EXPECT_EQ(no.margin, 0.0);
  EXPECT_FALSE(no.certified_per_flight);
  const std::string line = rcvs::verify::FlightStatementLine(no);
  EXPECT_NE(line.find("NOT certified per flight: c_run 1.3 exceeds the margin this funnel is proved at (x 1 = "
                      "synthesis.error_margin; re-proved at c_run: fails, decrease condition on interval 0)"),
            std::string::npos)
      << line;
  EXPECT_NE(line.find("D0 = boundary"), std::string::npos) << line;

  const FlightCalibration yes = CalibrateFlights(Flights(scores, std::vector<bool>(6, true)), 0.4, 0.1, "uniform", 77, 1.0,
                                                 true, [](double, std::string*) { return true; });
  EXPECT_TRUE(yes.reproof_holds);
  EXPECT_EQ(yes.margin, 1.3);
  EXPECT_TRUE(yes.certified_per_flight);
  // An infinite factor (a flight with a non-finite estimate) is never re-proved nor covered.
  const FlightCalibration inf = CalibrateFlights(Flights({0.5, INFINITY}, {true, false}), 0.6, 0.5, "uniform", 77, 1.0,
                                                 true, [](double, std::string*) { return true; });
  EXPECT_FALSE(inf.reproved);
  EXPECT_FALSE(inf.certified_per_flight);
}

TEST(FlightCalibration, EachBoundsOrderStatisticNamesTheMarginToRaise) {
  // Per flight, the parts of its score (scalar, roll, line of sight, rate, each over its margin):
  // the score is their maximum; each bound's c_run is the same order statistic of its parts.
  const std::vector<std::array<double, 4>> parts = {{0.9, 1.3, 0.4, 0.2}, {1.15, 0.7, 0.5, 0.1}, {0.6, 0.9, 0.95, 0.3},
                                                    {1.0, 1.2, 0.2, 0.2}, {0.5, 0.5, 0.5, 0.5}, {0.7, 1.25, 0.3, 0.1}};
  std::vector<double> scores;
  for (const auto& p : parts) scores.push_back(*std::max_element(p.begin(), p.end()));
  MonteCarloResult mc = Flights(scores, std::vector<bool>(6, true));
  mc.run_bound_scores = parts;
  const std::array<double, 4> margins = {1.0, 1.5, 1.0, 1.0};
  // alpha 0.3, delta 0.45 over 6 flights: j = 1 (P(Bin(6, 0.3) <= 1) = 0.42), the second largest.
  const FlightCalibration f = CalibrateFlights(mc, 0.3, 0.45, "uniform", 77, 1.0, true,
                                               [](double, std::string* why) {
                                                 *why = "x";
                                                 return false;
                                               },
                                               margins);
  ASSERT_EQ(f.allowed_exceedances, 1);
  EXPECT_EQ(f.c_run, 1.25);
  EXPECT_EQ(f.bound_margins, margins);
  EXPECT_EQ(f.bound_c_run[0], 1.0);
  EXPECT_EQ(f.bound_c_run[1], 1.25);
  EXPECT_EQ(f.bound_c_run[2], 0.5);
  EXPECT_EQ(f.bound_c_run[3], 0.3);
  // Only roll's exceeds c_design: its margin needs m_roll × 1.25 = 1.875.
  const std::string line = rcvs::verify::FlightStatementLine(f);
  EXPECT_NE(line.find("raise synthesis.margin_roll to at least 1.875 (or synthesis.error_margin to 1.25)"), std::string::npos)
      << line;
  EXPECT_EQ(line.find("margin_scalar"), std::string::npos) << line;
  // The record round trip keeps both arrays; a file without them reads as margins 1.
  const FlightCalibration back = rcvs::verify::FlightCalibrationFromJson(rcvs::verify::FlightCalibrationToJson(f), "f");
  EXPECT_EQ(back.bound_margins, margins);
  EXPECT_EQ(back.bound_c_run, f.bound_c_run);
  nlohmann::json old = rcvs::verify::FlightCalibrationToJson(f);
  old.erase("bound_margins");
  old.erase("bound_c_run");
  const FlightCalibration o = rcvs::verify::FlightCalibrationFromJson(old, "f");
  EXPECT_EQ(o.bound_margins, (std::array<double, 4>{1.0, 1.0, 1.0, 1.0}));
  EXPECT_TRUE(std::isnan(o.bound_c_run[1]));
}

TEST(FlightCalibration, AFlightInsideTheProvedMarginThatLeftTheFunnelWithdrawsTheStatement) {
  // Flight 2 (score 0.8 <= the margin 1.2) left the funnel: the proof says it cannot.
  const FlightCalibration f = CalibrateFlights(Flights({0.5, 1.1, 0.8, 0.9, 1.05, 0.3}, {true, true, false, true, true, true}),
                                               0.4, 0.1, "uniform", 77, 1.2, true, [](double, std::string*) { return true; });
  EXPECT_EQ(f.contradictions, 1);
  EXPECT_FALSE(f.certified_per_flight);
  EXPECT_NE(rcvs::verify::FlightStatementLine(f).find("1 flights within the proved margin left the funnel"), std::string::npos);
}

TEST(FlightCalibration, TooFewFlightsAreAnInputErrorNamingTheField) {
  try {
    CalibrateFlights(Flights({0.5, 0.6}, {true, true}), 0.01, 0.01, "uniform", 1, 1.0, true,
                     [](double, std::string*) { return true; });
    FAIL() << "no error";
  } catch (const rcvs::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("verify.flight_runs: 2 flights cannot state flight_alpha = 0.01"), std::string::npos)
        << e.what();
  }
}

TEST(FlightCalibration, TheRecordRoundTripsWithInfiniteScores) {
  FlightCalibration f = CalibrateFlights(Flights({0.5, INFINITY, 0.7}, {true, false, true}), 0.6, 0.5, "boundary",
                                         (std::uint64_t{1} << 52) + 3, 1.1, true, [](double, std::string*) { return false; });
  const nlohmann::json j = rcvs::verify::FlightCalibrationToJson(f);
  const FlightCalibration g = rcvs::verify::FlightCalibrationFromJson(nlohmann::json::parse(j.dump()), "verify.json: x");
  EXPECT_EQ(rcvs::verify::FlightCalibrationToJson(g).dump(), j.dump());
  EXPECT_EQ(g.scores[1], INFINITY);
  EXPECT_EQ(g.seed, (std::uint64_t{1} << 52) + 3);
  nlohmann::json bad = j;
  bad["scores"][0] = "big";
  EXPECT_THROW(rcvs::verify::FlightCalibrationFromJson(bad, "verify.json: x"), rcvs::InputError);
  bad = j;
  bad["scores"].erase(0);
  EXPECT_THROW(rcvs::verify::FlightCalibrationFromJson(bad, "verify.json: x"), rcvs::InputError);
}

// The theorem on scores whose distribution is known: R ~ Exp(1), so P(R > c) = e^{-c}.  Over many
// calibrations of M = 459 flights (j = 0) the fraction whose true exceedance is above alpha is at
// most delta (plus three binomial standard deviations); with M = 1000 (j = 2) likewise.  A factor
// one order statistic too low (R_(M-j-1)) fails it at M = 459: P(Bin(459, 0.01) <= 1) = 0.056.
TEST(FlightCalibration, TheFactorsTrueExceedanceIsAboveAlphaInAtMostADeltaOfCalibrations) {
  std::mt19937_64 rng(20261224);
  std::exponential_distribution<double> exp1(1.0);
  const double alpha = 0.01, delta = 0.01;
  const int reps = 2000;
  for (int m : {459, 1000}) {
    const int j = FlightAllowedExceedances(m, alpha, delta);
    int above = 0, above_one_lower = 0;
    std::vector<double> scores(static_cast<size_t>(m));
    for (int r = 0; r < reps; ++r) {
      for (double& s : scores) s = exp1(rng);
      above += std::exp(-FlightFactor(scores, j)) > alpha;
      above_one_lower += std::exp(-FlightFactor(scores, j + 1)) > alpha;
    }
    const double sd = std::sqrt(delta * (1 - delta) / reps);
    EXPECT_LE(above / static_cast<double>(reps), delta + 3 * sd) << "M = " << m;
    if (j == 0) EXPECT_GT(above_one_lower / static_cast<double>(reps), delta + 3 * sd) << "M = " << m;
  }
}

}  // namespace
