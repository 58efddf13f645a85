// Sound bounds of a polynomial on an interval from its values (docs/theory.md § Rigorous γ).
// A polynomial p of degree ≤ n on [a, b] is p(a + s(b − a)) = Σ_k c_k C(n,k) s^k (1 − s)^(n−k);
// the Bernstein basis is a partition of unity with non-negative weights on [0, 1], so p lies in
// the convex hull of its coefficients c_k: |p| ≤ max_k |c_k| (componentwise, and in any norm for a
// vector-valued p).  The coefficients follow exactly from n + 1 values at s_i = i/n.
#pragma once

#include <array>
#include <cmath>

#include <Eigen/Dense>

namespace rcvs {

/// The (n+1)×(n+1) matrix mapping values at s_i = i/n to Bernstein coefficients (inverse of
/// V_ik = C(n,k) s_i^k (1 − s_i)^(n−k)).  Its condition number for n ≤ 9 is below 2e3, so the
/// coefficients carry a relative round-off ~1e-13, which the callers cover with kRoundoffInflation.
inline Eigen::MatrixXd BernsteinFromValues(int n) {
  Eigen::MatrixXd V(n + 1, n + 1);
  for (int i = 0; i <= n; ++i) {
    const double s = static_cast<double>(i) / n;
    double binom = 1.0;
    for (int k = 0; k <= n; ++k) {
      if (k > 0) binom = binom * (n - k + 1) / k;
      V(i, k) = binom * std::pow(s, k) * std::pow(1.0 - s, n - k);
    }
  }
  return V.fullPivLu().inverse();
}

/// Relative inflation applied to every bound computed from Bernstein coefficients in floating
/// point (the solve's error is ~1e-13 relative; tests/funnel/remainder_bound_test.cc measures it).
inline constexpr double kRoundoffInflation = 1e-9;

}  // namespace rcvs
