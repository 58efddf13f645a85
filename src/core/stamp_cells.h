// The time cells of an error-model stamp grid (docs/theory.md § Perception error): the bound of
// stamp k covers the closed cell [m_{k−1}, m_k] between the midpoints to its neighbours, the
// grid's first and last stamps closing the first and last cells.  S2 draws each sample's time
// uniformly in its stamp's cell (docs/dataset.md § Sampling), so the calibration of docs/theory.md
// § Calibrated error bound speaks of every time of the horizon, not only of the stamps; a bound on
// [t0, t1] is the largest over the stamps whose cells meet [t0, t1].  One definition for the
// dataset that draws the times and the profile that reads them.
#pragma once

#include <cstddef>
#include <vector>

namespace rcvs {

struct TimeCell {
  double lo = 0.0;  ///< [s]
  double hi = 0.0;  ///< [s]
};

/// The cell of stamp k of the increasing grid t (t non-empty, k < t.size()).
inline TimeCell StampCell(const std::vector<double>& t, std::size_t k) {
  const std::size_t n = t.size();
  return {k == 0 ? t[0] : 0.5 * (t[k - 1] + t[k]), k + 1 == n ? t[k] : 0.5 * (t[k] + t[k + 1])};
}

/// Whether the cell of stamp k meets [t0, t1] (t0 ≤ t1).  Here the first cell reaches down to −∞
/// and the last up to +∞, so that a query beyond the grid takes its end stamp (the grids span the
/// horizon, and nothing is measured outside it).
inline bool StampCellMeets(const std::vector<double>& t, std::size_t k, double t0, double t1) {
  const TimeCell c = StampCell(t, k);
  return (k == 0 || c.lo <= t1) && (k + 1 == t.size() || c.hi >= t0);
}

}  // namespace rcvs
