// Elimination of linear equalities before an SDP is handed to a solver.
//
// SDPA's and DSDP's standard forms have free variables x and conic constraints only; an
// equality a·x + a₀ = 0 written as two opposite inequalities leaves the conic slack with no
// interior, which interior-point methods handle badly.  So equalities are solved for a subset
// of the variables (Gauss–Jordan with the largest pivot in each row) and substituted:
//   x = offset + T·z,   z = the variables that stay free.
// Inconsistent equalities are reported with the combination of rows that proves it.
#pragma once

#include <utility>
#include <vector>

#include "core/types.h"
#include "sdp/program.h"

namespace rcvs::sdp::internal {

struct LinearElimination {
  /// Program indices of the variables that remain decision variables: z_k ↔ free[k].
  std::vector<int> free;
  /// For every program variable j: x_j = offset[j] + Σ (k, c) ∈ map[j]  c·z_k.
  VecX offset;
  std::vector<std::vector<std::pair<int, double>>> map;
  /// False when the equalities have no solution; then `conflicting` lists the indices (into
  /// the `equalities` argument) of a set of rows whose combination reads 0 = nonzero.
  bool consistent = true;
  std::vector<int> conflicting;
  /// Combination weights of the conflicting rows (same order as `conflicting`).
  std::vector<double> conflict_weights;
  /// Rows that were linear combinations of earlier rows (dropped).
  std::vector<int> redundant;
};

/// Solves the equalities e_r(x) = 0 (r = 0..R−1) over `num_variables` program variables.
/// `rel_tol` decides when a reduced row counts as zero, relative to the row's original size.
LinearElimination EliminateEqualities(int num_variables, const std::vector<AffineExpr>& equalities,
                                      double rel_tol = 1e-10);

}  // namespace rcvs::sdp::internal
