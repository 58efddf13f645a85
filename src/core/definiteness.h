// Rounding-safe proofs of positive definiteness (docs/theory.md § Rounding-safe definiteness).
//
// A matrix inequality of the certificate is a statement about exact real numbers; the matrix
// `verify` holds is their floating-point evaluation, and an eigenvalue solver's λmin of it is
// itself rounded.  `ProvePositiveDefinite` turns "λmin looks positive" into a proof: the matrix is
// scaled by powers of two (exact) to a unit diagonal, shifted by a constant c larger than every
// rounding the argument admits, and factored by a plain Cholesky in binary64; if that factorization
// runs to completion, the exact matrix — any symmetric matrix within the given entrywise error
// bound of the one passed — is positive definite (Higham, Accuracy and Stability of Numerical
// Algorithms, Thm 10.3, with the bounds written out in docs/theory.md).
#pragma once

#include "core/types.h"

namespace rcvs {

struct DefinitenessProof {
  bool proved = false;
  /// Proved: λmin(D S D) ≥ margin > 0 for every symmetric S within the error bound of the matrix
  /// given, with D = diag(2^k_i) the scaling to a diagonal in [½, 2).  Not proved: < 0, the
  /// estimate λmin(D S D) − required where the rounding leaves no room, −inf for a diagonal
  /// entry that is not positive or a non-finite entry.
  double margin = 0.0;
  /// The rounding the argument admits, in the scaled units: λmin(D S D) must exceed it.
  double required = 0.0;
};

/// Proves S ≻ 0 for every symmetric S with |S_ij − M_ij| ≤ error_bound_ij, with M's lower
/// triangle read (its upper triangle is the transpose's to rounding; the bound is taken as
/// max(error_bound_ij, error_bound_ji)).  `error_bound` empty: M's entries are exact.
DefinitenessProof ProvePositiveDefinite(const MatX& M, const MatX& error_bound = MatX());

/// The same for −M: proves M ≺ 0.
DefinitenessProof ProveNegativeDefinite(const MatX& M, const MatX& error_bound = MatX());

/// M ⪯ 0: its rows and columns that are exactly zero, error bound included, are dropped (the
/// matrix is the rest's direct sum with a zero block) and the rest is proved negative definite.
DefinitenessProof ProveNegativeSemidefinite(const MatX& M, const MatX& error_bound = MatX());

/// An exact lower bound of a scalar evaluated in at most `depth` roundings per term (`absolute`:
/// the sum of its terms' absolute values as computed): value − 2γ_depth·absolute, less the
/// underflow allowance, rounded down (docs/theory.md § Rounding-safe definiteness).
double RowLowerBound(double value, double absolute, int depth);

/// u·n/(1 − u·n) with u = 2⁻⁵³, rounded up: the γ_n of the rounding lemmas.
double GammaRounding(int n);

/// x + y, x·y and Σ rounded upwards (for non-negative bounds computed in round-to-nearest): the
/// neighbour above the rounded result is at least the exact value.
double AddUp(double x, double y);
double MulUp(double x, double y);

}  // namespace rcvs
