// The fixed gain's control condition per torque axis i, [Q, Qk_i; k_iᵀQ, shrink_i·R_ii] ⪰ 0 on one
// interval (k_iᵀ row i of K), proved for every t on its three Bernstein coefficients (Q, K, R
// first-order holds; docs/theory.md § Fixed-gain funnel, § Verification) with each coefficient's
// rounding bounded (§ Rounding-safe definiteness).  Shared by the dense check and the robustness
// margin.
#pragma once

#include <algorithm>
#include <cmath>

#include "core/definiteness.h"
#include "funnel/qproblem.h"

namespace rcvs::verify::internal {

/// The nine proofs' (three axes × three coefficients) smallest margin (> 0: proved), and in
/// `where` the coefficient it came from (0 the start, 1 the end, 2 the middle), in `axis` its axis.
inline double FixedGainControlProofMargin(const Mat6& Q0, const Mat6& Q1, const MatX& K0, const MatX& K1, const Mat3& R0,
                                          const Mat3& R1, const Vec3& shrink, int* where = nullptr, int* axis = nullptr) {
  auto margin = [&](int i, const Mat6& Q, const MatX& KQ, double R, const Mat6& Qa, const MatX& KQa, double Ra) {
    MatX M(7, 7), Ma(7, 7);
    M << Q, KQ.row(i).transpose(), KQ.row(i), shrink(i) * R;
    Ma << Qa, KQa.row(i).transpose(), KQa.row(i), std::abs(shrink(i)) * Ra;
    return ProvePositiveDefinite(M, funnel::RoundingBound(Ma, 16)).margin;
  };
  const Mat6 Q0a = Q0.cwiseAbs(), Q1a = Q1.cwiseAbs();
  const MatX K0a = K0.cwiseAbs(), K1a = K1.cwiseAbs();
  const MatX KQ0 = K0 * Q0, KQ1 = K1 * Q1, KQx = 0.5 * (K0 * Q1 + K1 * Q0);
  const MatX KQ0a = K0a * Q0a, KQ1a = K1a * Q1a, KQxa = 0.5 * (K0a * Q1a + K1a * Q0a);
  const Mat6 Qx = 0.5 * (Q0 + Q1), Qxa = 0.5 * (Q0a + Q1a);
  double best = INFINITY;
  for (int i = 0; i < 3; ++i) {
    const double m[3] = {margin(i, Q0, KQ0, R0(i, i), Q0a, KQ0a, std::abs(R0(i, i))),
                         margin(i, Q1, KQ1, R1(i, i), Q1a, KQ1a, std::abs(R1(i, i))),
                         margin(i, Qx, KQx, 0.5 * (R0(i, i) + R1(i, i)), Qxa, KQxa, 0.5 * (std::abs(R0(i, i)) + std::abs(R1(i, i))))};
    for (int v = 0; v < 3; ++v) {
      if (!(m[v] >= best)) {  // NaN is the worst
        best = m[v];
        if (where) *where = v;
        if (axis) *axis = i;
      }
    }
  }
  return best;
}

}  // namespace rcvs::verify::internal
