#include "sdp/internal/linear_elimination.h"

#include <algorithm>
#include <cmath>
#include <map>

#include "core/error.h"

namespace rcvs::sdp::internal {

LinearElimination EliminateEqualities(int num_variables, const std::vector<AffineExpr>& equalities,
                                      double rel_tol) {
  LinearElimination out;
  out.offset = VecX::Zero(num_variables);
  out.map.resize(num_variables);

  // Dense work on the columns that appear in some equality only.
  std::vector<int> cols;
  for (const AffineExpr& e : equalities)
    for (const Term& t : e.terms()) cols.push_back(t.index);
  std::sort(cols.begin(), cols.end());
  cols.erase(std::unique(cols.begin(), cols.end()), cols.end());
  std::map<int, int> col_of;
  for (int c = 0; c < static_cast<int>(cols.size()); ++c) col_of[cols[c]] = c;

  const int R = static_cast<int>(equalities.size());
  const int C = static_cast<int>(cols.size());
  MatX A = MatX::Zero(R, C);
  VecX b(R);                          // A x = b, b = −constant
  MatX W = MatX::Identity(R, R);      // reduced row r = Σ_e W(r, e) · original row e
  VecX row_size(R);
  for (int r = 0; r < R; ++r) {
    for (const Term& t : equalities[r].terms()) A(r, col_of[t.index]) = t.coefficient;
    b[r] = -equalities[r].constant();
    row_size[r] = std::max(A.row(r).cwiseAbs().maxCoeff(), std::abs(b[r]));
  }

  std::vector<int> pivot_col(R, -1);
  std::vector<bool> is_pivot(C, false);
  for (int r = 0; r < R; ++r) {
    int p = -1;
    double best = 0.0;
    for (int c = 0; c < C; ++c) {
      if (!is_pivot[c] && std::abs(A(r, c)) > best) {
        best = std::abs(A(r, c));
        p = c;
      }
    }
    const double zero_level = rel_tol * std::max(row_size[r], 1e-300);
    if (p < 0 || best <= zero_level) {
      // A dependent row: 0 = b[r].  It either repeats earlier rows or contradicts them.
      if (std::abs(b[r]) <= zero_level) {
        out.redundant.push_back(r);
      } else if (out.consistent) {
        out.consistent = false;
        const double wmax = W.row(r).cwiseAbs().maxCoeff();
        for (int e = 0; e < R; ++e) {
          if (std::abs(W(r, e)) > 1e-9 * wmax) {
            out.conflicting.push_back(e);
            out.conflict_weights.push_back(W(r, e));
          }
        }
      }
      A.row(r).setZero();
      continue;
    }
    const double piv = A(r, p);
    A.row(r) /= piv;
    b[r] /= piv;
    W.row(r) /= piv;
    A(r, p) = 1.0;
    for (int s = 0; s < R; ++s) {
      if (s == r) continue;
      const double f = A(s, p);
      if (f == 0.0) continue;
      A.row(s) -= f * A.row(r);
      b[s] -= f * b[r];
      W.row(s) -= f * W.row(r);
      A(s, p) = 0.0;
    }
    pivot_col[r] = p;
    is_pivot[p] = true;
  }

  // Free variables: every program variable that is not a pivot, in index order.
  std::vector<int> z_of(num_variables, -1);
  std::vector<bool> eliminated(num_variables, false);
  for (int r = 0; r < R; ++r)
    if (pivot_col[r] >= 0) eliminated[cols[pivot_col[r]]] = true;
  for (int j = 0; j < num_variables; ++j) {
    if (eliminated[j]) continue;
    z_of[j] = static_cast<int>(out.free.size());
    out.free.push_back(j);
    out.map[j].push_back({z_of[j], 1.0});
  }
  // Pivot rows: x_p = b_r − Σ_{free f} A(r, f) x_f.
  for (int r = 0; r < R; ++r) {
    if (pivot_col[r] < 0) continue;
    const int p = cols[pivot_col[r]];
    out.offset[p] = b[r];
    for (int c = 0; c < C; ++c) {
      if (c == pivot_col[r] || A(r, c) == 0.0) continue;
      RCVS_DEMAND(!is_pivot[c]);
      out.map[p].push_back({z_of[cols[c]], -A(r, c)});
    }
  }
  return out;
}

}  // namespace rcvs::sdp::internal
