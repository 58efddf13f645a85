// The stamps' time cells (core/stamp_cells.h): the midpoints between neighbours, the grid's ends,
// and which cells an interval meets (closed cells, the end cells open outwards).
#include "core/stamp_cells.h"

#include <gtest/gtest.h>

namespace rcvs {
namespace {

TEST(StampCells, AreTheMidpointsToTheNeighboursAndTheGridsEnds) {
  const std::vector<double> t = {0.0, 1.0, 3.0, 3.5};
  EXPECT_EQ(StampCell(t, 0).lo, 0.0);
  EXPECT_EQ(StampCell(t, 0).hi, 0.5);
  EXPECT_EQ(StampCell(t, 1).lo, 0.5);
  EXPECT_EQ(StampCell(t, 1).hi, 2.0);
  EXPECT_EQ(StampCell(t, 2).lo, 2.0);
  EXPECT_EQ(StampCell(t, 2).hi, 3.25);
  EXPECT_EQ(StampCell(t, 3).lo, 3.25);
  EXPECT_EQ(StampCell(t, 3).hi, 3.5);
  const std::vector<double> one = {2.0};
  EXPECT_EQ(StampCell(one, 0).lo, 2.0);
  EXPECT_EQ(StampCell(one, 0).hi, 2.0);
  EXPECT_TRUE(StampCellMeets(one, 0, -1.0, 0.0));  // the only stamp covers everything
}

TEST(StampCells, AnIntervalMeetsTheClosedCellsItTouches) {
  const std::vector<double> t = {0.0, 1.0, 3.0, 3.5};
  auto meets = [&](double t0, double t1) {
    std::vector<int> k;
    for (size_t i = 0; i < t.size(); ++i)
      if (StampCellMeets(t, i, t0, t1)) k.push_back(static_cast<int>(i));
    return k;
  };
  EXPECT_EQ(meets(0.6, 1.9), (std::vector<int>{1}));
  EXPECT_EQ(meets(0.5, 0.5), (std::vector<int>{0, 1}));  // a boundary is in both cells
  EXPECT_EQ(meets(0.49, 2.0), (std::vector<int>{0, 1, 2}));
  EXPECT_EQ(meets(2.01, 3.2), (std::vector<int>{2}));
  EXPECT_EQ(meets(-3.0, -2.0), (std::vector<int>{0}));  // beyond the grid: its end stamp
  EXPECT_EQ(meets(4.0, 9.0), (std::vector<int>{3}));
  EXPECT_EQ(meets(-1.0, 9.0), (std::vector<int>{0, 1, 2, 3}));
}

}  // namespace
}  // namespace rcvs
