// The fixed gain's control condition [Q, QKᵀ; KQ, shrink·R] ⪰ 0 on one interval, proved for every
// t on its three Bernstein coefficients (Q, K, R first-order holds; docs/theory.md § Verification)
// with each coefficient's rounding bounded (§ Rounding-safe definiteness).  Shared by the dense
// check and the robustness margin.
#pragma once

#include <algorithm>

#include "core/definiteness.h"
#include "funnel/qproblem.h"

namespace rcvs::verify::internal {

/// The three proofs' smallest margin (> 0: proved), and in `where` the coefficient it came from
/// (0 the start, 1 the end, 2 the middle).
inline double FixedGainControlProofMargin(const Mat6& Q0, const Mat6& Q1, const MatX& K0, const MatX& K1, const Mat3& R0,
                                          const Mat3& R1, double shrink, int* where = nullptr) {
  auto margin = [&](const Mat6& Q, const MatX& KQ, const Mat3& R, const Mat6& Qa, const MatX& KQa, const Mat3& Ra) {
    MatX M(9, 9), Ma(9, 9);
    M << Q, KQ.transpose(), KQ, shrink * R;
    Ma << Qa, KQa.transpose(), KQa, std::abs(shrink) * Ra;
    return ProvePositiveDefinite(M, funnel::RoundingBound(Ma, 16)).margin;
  };
  const Mat6 Q0a = Q0.cwiseAbs(), Q1a = Q1.cwiseAbs();
  const MatX K0a = K0.cwiseAbs(), K1a = K1.cwiseAbs();
  const double m[3] = {
      margin(Q0, K0 * Q0, R0, Q0a, K0a * Q0a, R0.cwiseAbs()), margin(Q1, K1 * Q1, R1, Q1a, K1a * Q1a, R1.cwiseAbs()),
      margin(Mat6(0.5 * (Q0 + Q1)), MatX(0.5 * (K0 * Q1 + K1 * Q0)), Mat3(0.5 * (R0 + R1)), Mat6(0.5 * (Q0a + Q1a)),
             MatX(0.5 * (K0a * Q1a + K1a * Q0a)), Mat3(0.5 * (R0.cwiseAbs() + R1.cwiseAbs())))};
  const int i = static_cast<int>(std::min_element(m, m + 3) - m);
  if (where) *where = i;
  return m[i];
}

}  // namespace rcvs::verify::internal
