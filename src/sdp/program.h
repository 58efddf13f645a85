// A small semidefinite-program builder in the style of Drake's MathematicalProgram [1]:
// scalar, symmetric-matrix and general matrix decision variables, affine scalar and matrix
// expressions, LMI blocks, LP rows, linear equalities, a linear cost (minimised), and the
// geometric-mean construction that maximises log det through PSD blocks only (docs/theory.md
// item 7).
//
// Sign convention (pinned by tests/sdp/program_test.cc and sdpa_format_test.cc):
//   AddLmi(M, ...)                means  M(x) ⪰ 0   (M(x) = M₀ + Σⱼ xⱼ Mⱼ, symmetric),
//   AddLinearInequality(e, ...)   means  e(x) ≥ 0,
//   AddLinearEquality(e, ...)     means  e(x) = 0,
//   AddLinearCost(e)              adds e to the objective, which is MINIMISED.
// The solver-side standard form (SDPA's X = Σ Fᵢ xᵢ − F₀ ⪰ 0) is an internal matter of
// src/sdp/internal/sdpa_format.h; nothing in this header depends on a solver.
//
// No solver header is included here (third-party headers stay in .cc files and internal/ headers).
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "core/types.h"

namespace rcvs::sdp {

/// A scalar decision variable: an index into its Program's variable list.
struct Variable {
  int index = -1;
};

/// An n×n symmetric matrix of decision variables (n(n+1)/2 scalars, lower triangle by columns).
class SymmetricVariable {
 public:
  SymmetricVariable() = default;
  int rows() const { return n_; }
  int cols() const { return n_; }
  /// The scalar variable at (i, j); (i, j) and (j, i) are the same variable.
  Variable operator()(int i, int j) const;
  const std::string& name() const { return name_; }
  /// Program indices of the n(n+1)/2 scalars, ordered (0,0), (1,0), …, (n−1,0), (1,1), ….
  const std::vector<int>& indices() const { return indices_; }

 private:
  friend class Program;
  int n_ = 0;
  std::vector<int> indices_;
  std::string name_;
};

/// A general rows×cols matrix of decision variables (column-major).
class MatrixVariable {
 public:
  MatrixVariable() = default;
  int rows() const { return rows_; }
  int cols() const { return cols_; }
  Variable operator()(int i, int j) const;
  const std::string& name() const { return name_; }
  const std::vector<int>& indices() const { return indices_; }

 private:
  friend class Program;
  int rows_ = 0;
  int cols_ = 0;
  std::vector<int> indices_;
  std::string name_;
};

/// One term cᵢ·xᵢ of an affine expression.
struct Term {
  int index = -1;           ///< program variable index
  double coefficient = 0.0;  ///< [-]
};

/// constant + Σ coefficient·x[index]: a sparse affine function of the decision variables.
/// Terms are kept sorted by index with duplicates merged and exact zeros dropped, so two
/// expressions that are equal as functions have equal term lists.
class AffineExpr {
 public:
  AffineExpr() = default;
  AffineExpr(double constant) : constant_(constant) {}  // NOLINT: implicit on purpose
  AffineExpr(int constant) : constant_(constant) {}     // NOLINT: lets `e >= 0` read naturally
  AffineExpr(Variable v);                                // NOLINT: implicit on purpose
  AffineExpr(Variable v, double coefficient);
  /// Builds an expression from arbitrary terms (any order, duplicates allowed: they are summed).
  static AffineExpr FromTerms(std::vector<Term> terms, double constant);

  double constant() const { return constant_; }
  const std::vector<Term>& terms() const { return terms_; }
  bool is_constant() const { return terms_.empty(); }
  /// Coefficient of x[index] (0 when absent).
  double coefficient(int index) const;
  /// Value at x; throws std::invalid_argument when a term's index is outside x.
  double Evaluate(const VecX& x) const;

  AffineExpr& operator+=(const AffineExpr& other);
  AffineExpr& operator-=(const AffineExpr& other);
  AffineExpr& operator*=(double scale);

 private:
  double constant_ = 0.0;
  std::vector<Term> terms_;
};

AffineExpr operator+(AffineExpr a, const AffineExpr& b);
AffineExpr operator-(AffineExpr a, const AffineExpr& b);
AffineExpr operator-(AffineExpr a);
AffineExpr operator*(double s, AffineExpr a);
AffineExpr operator*(AffineExpr a, double s);

/// "expr ≥ 0", produced by `a >= b` (a − b ≥ 0) and `a <= b` (b − a ≥ 0).
struct LinearInequality {
  AffineExpr expr;
};
LinearInequality operator>=(const AffineExpr& a, const AffineExpr& b);
LinearInequality operator<=(const AffineExpr& a, const AffineExpr& b);

/// A rows×cols matrix whose entries are affine expressions.  Built from constants (any Eigen
/// matrix), from matrix variables, blockwise with SetBlock, and by sums, scalings, transposes
/// and products with constant matrices (A*Q, Q*Aᵀ, A*Q*Aᵀ).
class AffineMatrix {
 public:
  AffineMatrix() = default;
  /// A rows×cols matrix of zeros.
  AffineMatrix(int rows, int cols);
  AffineMatrix(const SymmetricVariable& v);  // NOLINT: implicit on purpose
  AffineMatrix(const MatrixVariable& v);     // NOLINT: implicit on purpose
  template <typename Derived>
  AffineMatrix(const Eigen::MatrixBase<Derived>& constant)  // NOLINT: implicit on purpose
      : AffineMatrix(FromConstant(MatX(constant))) {}

  /// scale·I (n×n), e.g. Identity(n, t) for t·I.
  static AffineMatrix Identity(int n, const AffineExpr& scale = 1.0);
  /// diag(d₀, …, d_{n−1}).
  static AffineMatrix Diagonal(const std::vector<AffineExpr>& d);

  int rows() const { return rows_; }
  int cols() const { return cols_; }
  /// Entry access; throws std::invalid_argument when (i, j) is outside the matrix.
  const AffineExpr& operator()(int i, int j) const;
  AffineExpr& operator()(int i, int j);

  /// Writes `block` with its top-left corner at (row, col); it must fit.
  AffineMatrix& SetBlock(int row, int col, const AffineMatrix& block);
  /// The rows×cols sub-matrix starting at (row, col).
  AffineMatrix Block(int row, int col, int rows, int cols) const;
  AffineMatrix transpose() const;
  /// Value at x.
  MatX Evaluate(const VecX& x) const;
  /// True when every entry is constant.
  bool is_constant() const;

  AffineMatrix& operator+=(const AffineMatrix& other);
  AffineMatrix& operator-=(const AffineMatrix& other);
  AffineMatrix& operator*=(double scale);

  /// Constant matrix times this: A·M.  (A.cols() must equal rows().)
  static AffineMatrix LeftMultiply(const MatX& A, const AffineMatrix& M);
  /// This times a constant matrix: M·A.
  static AffineMatrix RightMultiply(const AffineMatrix& M, const MatX& A);

 private:
  static AffineMatrix FromConstant(const MatX& constant);
  int rows_ = 0;
  int cols_ = 0;
  std::vector<AffineExpr> entries_;  // column-major
};

AffineMatrix operator+(AffineMatrix a, const AffineMatrix& b);
AffineMatrix operator-(AffineMatrix a, const AffineMatrix& b);
AffineMatrix operator-(AffineMatrix a);
AffineMatrix operator*(double s, AffineMatrix a);
AffineMatrix operator*(AffineMatrix a, double s);
/// s·A for an affine scalar s and a constant matrix A (e.g. t·I).  Templates on purpose: a
/// plain `const MatX&` overload would make `2.0 * matrix` ambiguous with Eigen's own operator.
AffineMatrix ScaleConstant(const AffineExpr& s, const MatX& A);
template <typename Derived>
AffineMatrix operator*(const AffineExpr& s, const Eigen::MatrixBase<Derived>& A) {
  return ScaleConstant(s, MatX(A));
}
template <typename Derived>
AffineMatrix operator*(Variable s, const Eigen::MatrixBase<Derived>& A) {
  return ScaleConstant(AffineExpr(s), MatX(A));
}
template <typename Derived>
AffineMatrix operator*(const Eigen::MatrixBase<Derived>& A, const AffineMatrix& M) {
  return AffineMatrix::LeftMultiply(MatX(A), M);
}
template <typename Derived>
AffineMatrix operator*(const AffineMatrix& M, const Eigen::MatrixBase<Derived>& A) {
  return AffineMatrix::RightMultiply(M, MatX(A));
}

struct LmiId {
  int index = -1;
};
struct LinearConstraintId {
  int index = -1;
};

enum class LinearConstraintKind {
  kGreaterEqualZero,  ///< expr ≥ 0 (an LP row)
  kEqualZero,         ///< expr = 0
};
std::string_view to_string(LinearConstraintKind kind);

/// Where a candidate point violates the program most (see Program::CheckPoint).
struct PointCheck {
  double worst_violation = 0.0;  ///< [-] relative: violation / magnitude of the summed terms
  std::string worst_constraint;  ///< description of the constraint attaining it ("" if none)
};

/// The problem: decision variables, constraints and a linear cost to minimise.
class Program {
 public:
  struct Lmi {
    AffineMatrix matrix;  ///< symmetric; the constraint is matrix ⪰ 0
    std::string description;
  };
  struct LinearConstraint {
    AffineExpr expr;
    LinearConstraintKind kind = LinearConstraintKind::kGreaterEqualZero;
    std::string description;
  };

  Variable NewScalarVariable(std::string name);
  /// n×n symmetric matrix variable (n ≥ 1): n(n+1)/2 scalars named "name(i,j)", i ≥ j.
  SymmetricVariable NewSymmetricVariable(int n, std::string name);
  /// General rows×cols matrix variable: rows·cols scalars named "name(i,j)".
  MatrixVariable NewMatrixVariable(int rows, int cols, std::string name);

  /// Adds M ⪰ 0.  M must be square, non-empty, finite and symmetric (entry (i,j) equal to
  /// entry (j,i) as affine functions, to 1e-9 relative); otherwise std::invalid_argument.
  /// The description names the constraint in infeasibility reports: make it specific
  /// ("decrease condition at node k=3").
  LmiId AddLmi(const AffineMatrix& M, std::string description);
  /// Adds expr ≥ 0 as an LP row.
  LinearConstraintId AddLinearInequality(const AffineExpr& expr, std::string description);
  LinearConstraintId AddLinearInequality(const LinearInequality& ineq, std::string description);
  /// Adds expr = 0 (eliminated before the solver sees the problem, see docs/sdp.md).
  LinearConstraintId AddLinearEquality(const AffineExpr& expr, std::string description);
  LinearConstraintId AddLinearEquality(const AffineExpr& lhs, const AffineExpr& rhs,
                                       std::string description);
  /// Adds `cost` to the objective (minimised).
  void AddLinearCost(const AffineExpr& cost);

  /// Adds the geometric-mean construction of docs/theory.md item 7 for the n×n symmetric affine
  /// matrix Q and returns a new scalar t with  0 ≤ t ≤ (det Q)^{1/n}  on the feasible set
  /// (and Q ⪰ 0).  It adds a lower-triangular n×n matrix variable L, the LMI
  /// [Q L; Lᵀ diag(L)] ⪰ 0 (so det Q ≥ Π Lᵢᵢ), and a binary tower of 2×2 LMIs
  /// [a w; w b] ⪰ 0 (w ≤ √(ab)) whose leaves are L₀₀…L_{n−1,n−1} padded to a power of two
  /// with t itself, so that tᵏ ≤ Π Lᵢᵢ · t^{k−n}, i.e. tⁿ ≤ Π Lᵢᵢ [2, §4.2], [3, Lecture 4].
  /// For n = 1 it is the LP row L₀₀ − t ≥ 0.  `name` prefixes the auxiliary variables and
  /// the descriptions of the auxiliary constraints.  The cost is not touched.
  Variable AddGeometricMeanLowerBound(const AffineMatrix& Q, const std::string& name);
  /// As above and adds −weight·t to the cost: maximises (det Q)^{1/n}, which has the same
  /// maximisers as log det Q.  The optimal objective is −weight·(det Q*)^{1/n}, not log det.
  Variable AddMaximizeGeometricMean(const AffineMatrix& Q, const std::string& name,
                                    double weight = 1.0);
  /// Same as AddMaximizeGeometricMean (named for the reader who thinks in log det).
  Variable AddMaximizeLogDet(const AffineMatrix& Q, const std::string& name, double weight = 1.0) {
    return AddMaximizeGeometricMean(Q, name, weight);
  }

  int num_variables() const { return static_cast<int>(variable_names_.size()); }
  const std::string& variable_name(int index) const;
  const std::vector<Lmi>& lmis() const { return lmis_; }
  const Lmi& lmi(LmiId id) const;
  const std::vector<LinearConstraint>& linear_constraints() const { return linear_; }
  const LinearConstraint& linear_constraint(LinearConstraintId id) const;
  const AffineExpr& cost() const { return cost_; }

  /// "2*x + 3*P(1,0) - 1" with the program's variable names.
  std::string ToString(const AffineExpr& e) const;

  /// M(x) of an LMI.
  MatX EvaluateLmi(LmiId id, const VecX& x) const;
  double EvaluateCost(const VecX& x) const { return cost_.Evaluate(CheckSize(x)); }
  /// The worst relative violation of any constraint at x: for an LMI max(0, −λmin(M(x))), for
  /// an LP row max(0, −e(x)), for an equality |e(x)|, each divided by the magnitude of the
  /// terms summed at x (max entry of |M₀| + Σ|xⱼ Mⱼ|), so it reads as a relative rounding
  /// level and does not depend on how a constraint is scaled.
  PointCheck CheckPoint(const VecX& x) const;

 private:
  int AddVariable(std::string name);
  void CheckExpr(const AffineExpr& e, const std::string& what) const;
  const VecX& CheckSize(const VecX& x) const;

  std::vector<std::string> variable_names_;
  std::vector<Lmi> lmis_;
  std::vector<LinearConstraint> linear_;
  AffineExpr cost_;
};

/// Writes the program in SDPA sparse format (.dat-s) so that any SDP solver can be run on it
/// (see docs/sdp.md "Export format").  Linear equalities are eliminated first, exactly as the
/// backends see the problem; the header comments give the map back to program variables.
/// Throws RunError when the file cannot be written.
void WriteSdpaFile(const Program& program, const std::string& path);

}  // namespace rcvs::sdp

// References
// [1] Drake, solvers/mathematical_program.h (AddLinearMatrixInequalityConstraint, AddMaximizeLogDeterminantCost).
// [2] A. Ben-Tal, A. Nemirovski, Lectures on Modern Convex Optimization, SIAM 2001, §4.2
//     (geometric mean of eigenvalues / (det X)^{1/n} as an SDP-representable function).
// [3] L. Vandenberghe, S. Boyd, S.-P. Wu, "Determinant maximization with linear matrix
//     inequality constraints", SIAM J. Matrix Anal. Appl. 19(2), 1998.
