// core/stats.h (the reports' percentiles) and core/interp.h (the first-order hold).
#include <stdexcept>
#include <vector>

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include "core/interp.h"
#include "core/stats.h"

namespace rcvs {
namespace {

TEST(Quantile, IsTheOrderStatisticOfRankFloorQn) {
  const std::vector<double> ten = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10};
  EXPECT_EQ(QuantileOfSorted(ten, 0.0), 1.0);
  EXPECT_EQ(QuantileOfSorted(ten, 0.5), 6.0);   // rank 5: the upper middle element
  EXPECT_EQ(QuantileOfSorted(ten, 0.95), 10.0);  // rank ⌊9.5⌋ = 9
  EXPECT_EQ(QuantileOfSorted(ten, 0.94), 10.0);  // rank ⌊9.4⌋ = 9
  EXPECT_EQ(QuantileOfSorted(ten, 0.89), 9.0);   // rank ⌊8.9⌋ = 8
  EXPECT_EQ(QuantileOfSorted(ten, 1.0), 10.0);   // capped at n − 1
  const std::vector<double> five = {1, 2, 3, 4, 5};
  EXPECT_EQ(QuantileOfSorted(five, 0.5), 3.0);
  EXPECT_EQ(QuantileOfSorted(std::vector<double>{7.0}, 0.95), 7.0);
  EXPECT_THROW(QuantileOfSorted({}, 0.5), std::invalid_argument);
  EXPECT_THROW(QuantileOfSorted(ten, 1.5), std::invalid_argument);
}

TEST(Quantile, SummarizeSampleSortsItsCopy) {
  std::vector<double> v;
  for (int i = 100; i >= 1; --i) v.push_back(i);  // descending 100 … 1
  const Percentiles p = SummarizeSample(v);
  EXPECT_EQ(p.median, 51.0);
  EXPECT_EQ(p.p95, 96.0);
  EXPECT_EQ(p.max, 100.0);
  EXPECT_EQ(v.front(), 100.0);  // the caller's sample is untouched
  const Percentiles empty = SummarizeSample({});
  EXPECT_EQ(empty.median, 0.0);
  EXPECT_EQ(empty.max, 0.0);
}

TEST(FirstOrderHold, InterpolatesLinearlyBetweenItsEnds) {
  EXPECT_EQ(FirstOrderHold(2.0, 6.0, 0.0), 2.0);
  EXPECT_EQ(FirstOrderHold(2.0, 6.0, 1.0), 6.0);
  EXPECT_EQ(FirstOrderHold(2.0, 6.0, 0.25), 3.0);
  Eigen::Matrix3d a = Eigen::Matrix3d::Identity(), b = 3.0 * Eigen::Matrix3d::Ones();
  const Eigen::Matrix3d m = FirstOrderHold(a, b, 0.5);
  EXPECT_EQ(m(0, 0), 2.0);
  EXPECT_EQ(m(0, 1), 1.5);
  const Eigen::MatrixXd x = FirstOrderHold(Eigen::MatrixXd(a), Eigen::MatrixXd(b), 0.75);
  EXPECT_EQ(x.rows(), 3);
  EXPECT_EQ(x(2, 2), 0.25 + 2.25);
  EXPECT_EQ(x(1, 0), 2.25);
}

}  // namespace
}  // namespace rcvs
