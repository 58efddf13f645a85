// Order statistics for the reports' percentiles (terminal pointing error, perception error,
// γ conservatism): one definition, so that every printed median and p95 means the same thing.
// These are descriptive statistics of a sample; the certificate's probability statements use
// their own ranks (errormodel/calibration.h, docs/theory.md § Calibrated error bound).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <stdexcept>
#include <vector>

namespace rcvs {

/// The empirical q-quantile of an ascending sample: its element of 0-based rank
/// min(n − 1, ⌊q·n⌋).  q = 0.5 is the median (the upper middle element for even n), q = 1 the
/// maximum.  Throws std::invalid_argument for an empty sample or q outside [0, 1].
inline double QuantileOfSorted(const std::vector<double>& sorted, double q) {
  if (sorted.empty()) throw std::invalid_argument("QuantileOfSorted: empty sample");
  if (!(q >= 0.0 && q <= 1.0)) throw std::invalid_argument("QuantileOfSorted: q outside [0, 1]");
  const auto n = sorted.size();
  return sorted[std::min(n - 1, static_cast<std::size_t>(std::floor(q * static_cast<double>(n))))];
}

/// Median, 95th percentile and maximum of a sample (QuantileOfSorted); zeros for an empty one.
struct Percentiles {
  double median = 0.0;
  double p95 = 0.0;
  double max = 0.0;
};

inline Percentiles SummarizeSample(std::vector<double> v) {
  Percentiles p;
  if (v.empty()) return p;
  std::sort(v.begin(), v.end());
  p.median = QuantileOfSorted(v, 0.5);
  p.p95 = QuantileOfSorted(v, 0.95);
  p.max = v.back();
  return p;
}

}  // namespace rcvs
