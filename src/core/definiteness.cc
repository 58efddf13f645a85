#include "core/definiteness.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "core/eigenvalues.h"

namespace rcvs {

namespace {

constexpr double kUnitRoundoff = 0x1p-53;  // u of binary64, round to nearest
// Every underflow of the argument (the power-of-two scaling, the Cholesky's products and
// quotients) errs by at most 2⁻¹⁰⁷⁴ per operation; n²·(n + 2)·4 of them stay far below this
// for any n a certificate has (docs/theory.md § Rounding-safe definiteness).
constexpr double kUnderflowAllowance = 0x1p-1000;

double Up(double x) { return std::nextafter(x, std::numeric_limits<double>::infinity()); }
double Down(double x) { return std::nextafter(x, -std::numeric_limits<double>::infinity()); }

// Plain Cholesky of the lower triangle of A (the algorithm of the rounding lemma: inner products
// of at most n terms, one division or square root per entry). False when a pivot is not positive
// or an entry is not finite.
bool CholeskyRunsToCompletion(MatX A) {
  const int n = static_cast<int>(A.rows());
  for (int j = 0; j < n; ++j) {
    double d = A(j, j);
    for (int k = 0; k < j; ++k) d -= A(j, k) * A(j, k);
    if (!(d > 0.0) || !std::isfinite(d)) return false;
    const double ljj = std::sqrt(d);
    A(j, j) = ljj;
    for (int i = j + 1; i < n; ++i) {
      double s = A(i, j);
      for (int k = 0; k < j; ++k) s -= A(i, k) * A(j, k);
      A(i, j) = s / ljj;
      if (!std::isfinite(A(i, j))) return false;
    }
  }
  return true;
}

// The exponent k with 2^(2k)·a in [½, 2) for a > 0.
int HalfExponent(double a) {
  int e = 0;
  std::frexp(a, &e);  // a = f·2^e, f in [½, 1)
  return -static_cast<int>(std::floor(0.5 * e));
}

}  // namespace

double AddUp(double x, double y) { return Up(x + y); }
double MulUp(double x, double y) { return Up(x * y); }

double RowLowerBound(double value, double absolute, int depth) {
  const double err = AddUp(MulUp(std::abs(absolute), MulUp(2.0, GammaRounding(depth))), kUnderflowAllowance);
  return Down(value - err);
}

double GammaRounding(int n) {
  const double nu = static_cast<double>(n) * kUnitRoundoff;  // exact: n < 2⁵³, u a power of two
  return Up(nu / Down(1.0 - nu));
}

DefinitenessProof ProvePositiveDefinite(const MatX& M, const MatX& error_bound) {
  DefinitenessProof out;
  const int n = static_cast<int>(M.rows());
  const bool has_bound = error_bound.size() > 0;
  if (M.cols() != n || (has_bound && (error_bound.rows() != n || error_bound.cols() != n))) {
    out.margin = -std::numeric_limits<double>::infinity();
    return out;
  }
  if (n == 0) {
    out.proved = true;
    out.margin = std::numeric_limits<double>::infinity();
    return out;
  }
  std::vector<int> k(n);
  for (int i = 0; i < n; ++i) {
    const double d = M(i, i);
    if (!(d > 0.0) || !std::isfinite(d)) {
      out.margin = -std::numeric_limits<double>::infinity();
      return out;
    }
    k[i] = HalfExponent(d);
  }
  // S = D M D with D = diag(2^k): exact (but for underflow), so S is M's congruent image.
  MatX S(n, n), E(n, n);
  for (int j = 0; j < n; ++j) {
    for (int i = j; i < n; ++i) {
      S(i, j) = S(j, i) = std::ldexp(M(i, j), k[i] + k[j]);
      const double bij = has_bound ? error_bound(i, j) : 0.0, bji = has_bound ? error_bound(j, i) : 0.0;
      E(i, j) = E(j, i) = std::ldexp(std::max(bij, bji), k[i] + k[j]);
      if (!std::isfinite(S(i, j)) || !(bij >= 0.0) || !(bji >= 0.0) || !std::isfinite(E(i, j))) {
        out.margin = -std::numeric_limits<double>::infinity();
        return out;
      }
    }
  }
  // ρ ≥ ‖ΔS‖₂ for every symmetric |ΔS| ≤ E: the largest row sum of E, rounded up.
  double rho = 0.0;
  for (int i = 0; i < n; ++i) {
    double row = 0.0;
    for (int j = 0; j < n; ++j) row = AddUp(row, E(i, j));
    rho = std::max(rho, row);
  }
  double trace = 0.0;  // ≥ tr(S) ≥ tr(fl(S − cI))
  for (int i = 0; i < n; ++i) trace = AddUp(trace, S(i, i));
  // Cholesky's backward error: ‖ΔA‖₂ ≤ γ_{n+1} tr(A)/(1 − γ_{n+1}); the shift's rounding on the
  // diagonal: u·|s_ii − c| ≤ 2u (s_ii < 2, 0 < c < λmin ≤ s_ii).
  const double g = GammaRounding(n + 1);
  const double cholesky = MulUp(trace, Up(g / Down(1.0 - g)));
  out.required = AddUp(AddUp(AddUp(rho, cholesky), 4.0 * kUnitRoundoff), kUnderflowAllowance);
  const double estimate = LambdaMin(S);
  if (!(estimate > out.required)) {
    out.margin = std::min(estimate - out.required, -std::numeric_limits<double>::denorm_min());
    return out;
  }
  // The shift halfway between the rounding and the estimate, then (should the estimate be
  // optimistic) one just above the rounding: any c > required that factors is a proof.
  for (const double c : {out.required + 0.5 * (estimate - out.required), out.required + (estimate - out.required) / 64.0}) {
    if (!(c > out.required)) continue;
    MatX A = S;
    for (int i = 0; i < n; ++i) A(i, i) = S(i, i) - c;
    if (CholeskyRunsToCompletion(A)) {
      out.proved = true;
      out.margin = Down(c - out.required);
      return out;
    }
  }
  out.margin = -out.required;  // the estimate said yes, the factorization no: not proved
  return out;
}

DefinitenessProof ProveNegativeDefinite(const MatX& M, const MatX& error_bound) {
  return ProvePositiveDefinite(-M, error_bound);  // negation is exact
}

DefinitenessProof ProveNegativeSemidefinite(const MatX& M, const MatX& error_bound) {
  const int n = static_cast<int>(M.rows());
  const bool has_bound = error_bound.size() > 0;
  if (M.cols() != n || (has_bound && (error_bound.rows() != n || error_bound.cols() != n))) return ProveNegativeDefinite(M, error_bound);
  std::vector<int> keep;
  for (int i = 0; i < n; ++i) {
    const bool zero = (M.row(i).array() == 0.0).all() && (M.col(i).array() == 0.0).all() &&
                      (!has_bound || ((error_bound.row(i).array() == 0.0).all() && (error_bound.col(i).array() == 0.0).all()));
    if (!zero) keep.push_back(i);
  }
  const int m = static_cast<int>(keep.size());
  MatX S(m, m), E = has_bound ? MatX(m, m) : MatX();
  for (int a = 0; a < m; ++a) {
    for (int b = 0; b < m; ++b) {
      S(a, b) = M(keep[a], keep[b]);
      if (has_bound) E(a, b) = error_bound(keep[a], keep[b]);
    }
  }
  return ProveNegativeDefinite(S, E);
}

}  // namespace rcvs
