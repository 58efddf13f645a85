// verify.json's perception_error.calibration (src/verify/verify.h CompareCalibrationInLoop): the
// error model's calibrated statement beside a vision campaign's measured exceedance, on a
// campaign record with known counts (50 runs × 250 measurements, 3 above a bound).
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "errormodel/calibration.h"
#include "verify/verify.h"
#include "verify/verify_record.h"

namespace rcvs::verify {
namespace {

TEST(CalibrationInLoop, ReportsTheStatementBesideTheMeasuredExceedance) {
  errormodel::ErrorCalibration cal;
  cal.alpha = 0.01;
  cal.delta = 0.01;
  cal.n = 1020;
  cal.allowed_exceedances = 3;
  cal.factor = 1.185;
  MonteCarloResult vision;
  vision.campaign = "vision";
  vision.runs = 50;
  vision.perception.measurements = 12500;
  vision.perception.within_every_bound = 12497;
  const CalibrationInLoopRecord r = CompareCalibrationInLoop(cal, vision);
  EXPECT_EQ(r.alpha, 0.01);
  EXPECT_EQ(r.delta, 0.01);
  EXPECT_EQ(r.n, 1020);
  EXPECT_EQ(r.measurements_per_run, 250);
  EXPECT_EQ(r.per_run_bound, 1.0);  // 250 × 0.01 = 2.5, capped
  EXPECT_EQ(r.measured_exceedances, 3);
  EXPECT_EQ(r.measurements, 12500);
  EXPECT_DOUBLE_EQ(r.measured_fraction, 3.0 / 12500);
  const double upper = r.clopper_pearson_upper;
  EXPECT_NEAR(errormodel::BinomialCdf(3, 12500, upper), 0.01, 1e-9);
  EXPECT_NEAR(upper, 8.03e-4, 1e-6);
  EXPECT_THAT(CalibrationInLoopLine(cal, vision),
              ::testing::HasSubstr("calibrated bound: P(exceed) <= alpha = 0.01 per measurement at confidence "
                                   "1 - delta = 0.99 (n = 1020); vision in the loop measured 0.00024 (3/12500"));
  // A small alpha: the per-run bound is N alpha.
  cal.alpha = 1e-4;
  EXPECT_DOUBLE_EQ(CompareCalibrationInLoop(cal, vision).per_run_bound, 0.025);
}

}  // namespace
}  // namespace rcvs::verify
