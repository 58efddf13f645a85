// Program, AffineExpr and AffineMatrix (see program.h for the conventions).
#include "sdp/program.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <stdexcept>

#include <Eigen/Eigenvalues>

namespace rcvs::sdp {
namespace {

std::string Quote(const std::string& s) { return "'" + s + "'"; }

std::string FormatNumber(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.17g", v);
  return buf;
}

// Sorts by index, sums duplicates, drops exact zeros: the canonical form every AffineExpr keeps.
void Canonicalize(std::vector<Term>& terms) {
  std::sort(terms.begin(), terms.end(),
            [](const Term& a, const Term& b) { return a.index < b.index; });
  std::size_t out = 0;
  for (std::size_t i = 0; i < terms.size();) {
    Term t = terms[i];
    std::size_t j = i + 1;
    while (j < terms.size() && terms[j].index == t.index) t.coefficient += terms[j++].coefficient;
    if (t.coefficient != 0.0) terms[out++] = t;
    i = j;
  }
  terms.resize(out);
}

// Two affine functions are equal to a relative tolerance (used for the symmetry check).
bool NearlyEqual(const AffineExpr& a, const AffineExpr& b, double rel_tol) {
  double scale = std::max(std::abs(a.constant()), std::abs(b.constant()));
  for (const Term& t : a.terms()) scale = std::max(scale, std::abs(t.coefficient));
  for (const Term& t : b.terms()) scale = std::max(scale, std::abs(t.coefficient));
  const double tol = rel_tol * std::max(scale, 1e-300);
  if (std::abs(a.constant() - b.constant()) > tol) return false;
  const AffineExpr d = a - b;
  for (const Term& t : d.terms()) {
    if (std::abs(t.coefficient) > tol) return false;
  }
  return true;
}

}  // namespace

// ---------------------------------------------------------------------------- variables

Variable SymmetricVariable::operator()(int i, int j) const {
  if (i < 0 || j < 0 || i >= n_ || j >= n_) {
    throw std::invalid_argument("SymmetricVariable " + Quote(name_) + ": index (" +
                                std::to_string(i) + ", " + std::to_string(j) +
                                ") is outside the " + std::to_string(n_) + "x" +
                                std::to_string(n_) + " matrix.");
  }
  if (i < j) std::swap(i, j);
  // Lower triangle by columns: column j starts after Σ_{c<j} (n − c) entries.
  const int offset = j * n_ - j * (j - 1) / 2;
  return Variable{indices_[offset + (i - j)]};
}

Variable MatrixVariable::operator()(int i, int j) const {
  if (i < 0 || j < 0 || i >= rows_ || j >= cols_) {
    throw std::invalid_argument("MatrixVariable " + Quote(name_) + ": index (" +
                                std::to_string(i) + ", " + std::to_string(j) +
                                ") is outside the " + std::to_string(rows_) + "x" +
                                std::to_string(cols_) + " matrix.");
  }
  return Variable{indices_[j * rows_ + i]};
}

// ---------------------------------------------------------------------------- AffineExpr

AffineExpr::AffineExpr(Variable v) : AffineExpr(v, 1.0) {}

AffineExpr::AffineExpr(Variable v, double coefficient) {
  if (v.index < 0) {
    throw std::invalid_argument(
        "AffineExpr: the variable has index " + std::to_string(v.index) +
        "; create variables with Program::NewScalarVariable and friends.");
  }
  if (coefficient != 0.0) terms_.push_back(Term{v.index, coefficient});
}

AffineExpr AffineExpr::FromTerms(std::vector<Term> terms, double constant) {
  for (const Term& t : terms) {
    if (t.index < 0) {
      throw std::invalid_argument("AffineExpr::FromTerms: a term has variable index " +
                                  std::to_string(t.index) + "; indices must be >= 0.");
    }
  }
  AffineExpr e(constant);
  Canonicalize(terms);
  e.terms_ = std::move(terms);
  return e;
}

double AffineExpr::coefficient(int index) const {
  auto it = std::lower_bound(terms_.begin(), terms_.end(), index,
                             [](const Term& t, int i) { return t.index < i; });
  return (it != terms_.end() && it->index == index) ? it->coefficient : 0.0;
}

double AffineExpr::Evaluate(const VecX& x) const {
  double v = constant_;
  for (const Term& t : terms_) {
    if (t.index >= x.size()) {
      throw std::invalid_argument("AffineExpr::Evaluate: the expression uses variable index " +
                                  std::to_string(t.index) + " but x has only " +
                                  std::to_string(x.size()) + " entries.");
    }
    v += t.coefficient * x[t.index];
  }
  return v;
}

AffineExpr& AffineExpr::operator+=(const AffineExpr& other) {
  constant_ += other.constant_;
  if (other.terms_.empty()) return *this;
  // Merge of two sorted lists: O(a + b).
  std::vector<Term> merged;
  merged.reserve(terms_.size() + other.terms_.size());
  std::size_t i = 0, j = 0;
  while (i < terms_.size() || j < other.terms_.size()) {
    if (j == other.terms_.size() || (i < terms_.size() && terms_[i].index < other.terms_[j].index)) {
      merged.push_back(terms_[i++]);
    } else if (i == terms_.size() || other.terms_[j].index < terms_[i].index) {
      merged.push_back(other.terms_[j++]);
    } else {
      const double c = terms_[i].coefficient + other.terms_[j].coefficient;
      if (c != 0.0) merged.push_back(Term{terms_[i].index, c});
      ++i;
      ++j;
    }
  }
  terms_ = std::move(merged);
  return *this;
}

AffineExpr& AffineExpr::operator-=(const AffineExpr& other) { return *this += (-1.0) * other; }

AffineExpr& AffineExpr::operator*=(double scale) {
  constant_ *= scale;
  if (scale == 0.0) {
    terms_.clear();
  } else {
    for (Term& t : terms_) t.coefficient *= scale;
  }
  return *this;
}

AffineExpr operator+(AffineExpr a, const AffineExpr& b) { return a += b; }
AffineExpr operator-(AffineExpr a, const AffineExpr& b) { return a -= b; }
AffineExpr operator-(AffineExpr a) { return a *= -1.0; }
AffineExpr operator*(double s, AffineExpr a) { return a *= s; }
AffineExpr operator*(AffineExpr a, double s) { return a *= s; }
LinearInequality operator>=(const AffineExpr& a, const AffineExpr& b) { return {a - b}; }
LinearInequality operator<=(const AffineExpr& a, const AffineExpr& b) { return {b - a}; }

// ---------------------------------------------------------------------------- AffineMatrix

AffineMatrix::AffineMatrix(int rows, int cols) : rows_(rows), cols_(cols) {
  if (rows < 0 || cols < 0) {
    throw std::invalid_argument("AffineMatrix: size " + std::to_string(rows) + "x" +
                                std::to_string(cols) + " is negative.");
  }
  entries_.resize(static_cast<std::size_t>(rows) * cols);
}

AffineMatrix::AffineMatrix(const SymmetricVariable& v) : AffineMatrix(v.rows(), v.cols()) {
  for (int j = 0; j < cols_; ++j)
    for (int i = 0; i < rows_; ++i) (*this)(i, j) = AffineExpr(v(i, j));
}

AffineMatrix::AffineMatrix(const MatrixVariable& v) : AffineMatrix(v.rows(), v.cols()) {
  for (int j = 0; j < cols_; ++j)
    for (int i = 0; i < rows_; ++i) (*this)(i, j) = AffineExpr(v(i, j));
}

AffineMatrix AffineMatrix::FromConstant(const MatX& constant) {
  AffineMatrix m(static_cast<int>(constant.rows()), static_cast<int>(constant.cols()));
  for (int j = 0; j < m.cols_; ++j)
    for (int i = 0; i < m.rows_; ++i) m(i, j) = AffineExpr(constant(i, j));
  return m;
}

AffineMatrix AffineMatrix::Identity(int n, const AffineExpr& scale) {
  AffineMatrix m(n, n);
  for (int i = 0; i < n; ++i) m(i, i) = scale;
  return m;
}

AffineMatrix AffineMatrix::Diagonal(const std::vector<AffineExpr>& d) {
  const int n = static_cast<int>(d.size());
  AffineMatrix m(n, n);
  for (int i = 0; i < n; ++i) m(i, i) = d[i];
  return m;
}

const AffineExpr& AffineMatrix::operator()(int i, int j) const {
  if (i < 0 || j < 0 || i >= rows_ || j >= cols_) {
    throw std::invalid_argument("AffineMatrix: index (" + std::to_string(i) + ", " +
                                std::to_string(j) + ") is outside the " + std::to_string(rows_) +
                                "x" + std::to_string(cols_) + " matrix.");
  }
  return entries_[static_cast<std::size_t>(j) * rows_ + i];
}

AffineExpr& AffineMatrix::operator()(int i, int j) {
  return const_cast<AffineExpr&>(static_cast<const AffineMatrix&>(*this)(i, j));
}

AffineMatrix& AffineMatrix::SetBlock(int row, int col, const AffineMatrix& block) {
  if (row < 0 || col < 0 || row + block.rows_ > rows_ || col + block.cols_ > cols_) {
    throw std::invalid_argument("AffineMatrix::SetBlock: a " + std::to_string(block.rows_) + "x" +
                                std::to_string(block.cols_) + " block at (" +
                                std::to_string(row) + ", " + std::to_string(col) +
                                ") does not fit in the " + std::to_string(rows_) + "x" +
                                std::to_string(cols_) + " matrix.");
  }
  for (int j = 0; j < block.cols_; ++j)
    for (int i = 0; i < block.rows_; ++i) (*this)(row + i, col + j) = block(i, j);
  return *this;
}

AffineMatrix AffineMatrix::Block(int row, int col, int rows, int cols) const {
  if (row < 0 || col < 0 || rows < 0 || cols < 0 || row + rows > rows_ || col + cols > cols_) {
    throw std::invalid_argument("AffineMatrix::Block: the " + std::to_string(rows) + "x" +
                                std::to_string(cols) + " block at (" + std::to_string(row) +
                                ", " + std::to_string(col) + ") is outside the " +
                                std::to_string(rows_) + "x" + std::to_string(cols_) + " matrix.");
  }
  AffineMatrix b(rows, cols);
  for (int j = 0; j < cols; ++j)
    for (int i = 0; i < rows; ++i) b(i, j) = (*this)(row + i, col + j);
  return b;
}

AffineMatrix AffineMatrix::transpose() const {
  AffineMatrix t(cols_, rows_);
  for (int j = 0; j < cols_; ++j)
    for (int i = 0; i < rows_; ++i) t(j, i) = (*this)(i, j);
  return t;
}

MatX AffineMatrix::Evaluate(const VecX& x) const {
  MatX v(rows_, cols_);
  for (int j = 0; j < cols_; ++j)
    for (int i = 0; i < rows_; ++i) v(i, j) = (*this)(i, j).Evaluate(x);
  return v;
}

bool AffineMatrix::is_constant() const {
  return std::all_of(entries_.begin(), entries_.end(),
                     [](const AffineExpr& e) { return e.is_constant(); });
}

AffineMatrix& AffineMatrix::operator+=(const AffineMatrix& other) {
  if (other.rows_ != rows_ || other.cols_ != cols_) {
    throw std::invalid_argument("AffineMatrix: cannot add a " + std::to_string(other.rows_) +
                                "x" + std::to_string(other.cols_) + " matrix to a " +
                                std::to_string(rows_) + "x" + std::to_string(cols_) + " matrix.");
  }
  for (std::size_t k = 0; k < entries_.size(); ++k) entries_[k] += other.entries_[k];
  return *this;
}

AffineMatrix& AffineMatrix::operator-=(const AffineMatrix& other) {
  return *this += (-1.0) * other;
}

AffineMatrix& AffineMatrix::operator*=(double scale) {
  for (AffineExpr& e : entries_) e *= scale;
  return *this;
}

AffineMatrix AffineMatrix::LeftMultiply(const MatX& A, const AffineMatrix& M) {
  if (A.cols() != M.rows_) {
    throw std::invalid_argument("AffineMatrix: cannot multiply a " + std::to_string(A.rows()) +
                                "x" + std::to_string(A.cols()) + " constant by a " +
                                std::to_string(M.rows_) + "x" + std::to_string(M.cols_) +
                                " affine matrix.");
  }
  const int r = static_cast<int>(A.rows());
  AffineMatrix out(r, M.cols_);
  std::vector<Term> acc;
  for (int j = 0; j < M.cols_; ++j) {
    for (int i = 0; i < r; ++i) {
      acc.clear();
      double c = 0.0;
      for (int k = 0; k < M.rows_; ++k) {
        const double a = A(i, k);
        if (a == 0.0) continue;
        const AffineExpr& e = M(k, j);
        c += a * e.constant();
        for (const Term& t : e.terms()) acc.push_back(Term{t.index, a * t.coefficient});
      }
      out(i, j) = AffineExpr::FromTerms(acc, c);
    }
  }
  return out;
}

AffineMatrix AffineMatrix::RightMultiply(const AffineMatrix& M, const MatX& A) {
  if (M.cols_ != A.rows()) {
    throw std::invalid_argument("AffineMatrix: cannot multiply a " + std::to_string(M.rows_) +
                                "x" + std::to_string(M.cols_) + " affine matrix by a " +
                                std::to_string(A.rows()) + "x" + std::to_string(A.cols()) +
                                " constant.");
  }
  // M·A = (Aᵀ·Mᵀ)ᵀ.
  return LeftMultiply(A.transpose(), M.transpose()).transpose();
}

AffineMatrix operator+(AffineMatrix a, const AffineMatrix& b) { return a += b; }
AffineMatrix operator-(AffineMatrix a, const AffineMatrix& b) { return a -= b; }
AffineMatrix operator-(AffineMatrix a) { return a *= -1.0; }
AffineMatrix operator*(double s, AffineMatrix a) { return a *= s; }
AffineMatrix operator*(AffineMatrix a, double s) { return a *= s; }

AffineMatrix ScaleConstant(const AffineExpr& s, const MatX& A) {
  AffineMatrix m(static_cast<int>(A.rows()), static_cast<int>(A.cols()));
  for (int j = 0; j < m.cols(); ++j)
    for (int i = 0; i < m.rows(); ++i) m(i, j) = A(i, j) * s;
  return m;
}

// ---------------------------------------------------------------------------- Program

std::string_view to_string(LinearConstraintKind kind) {
  switch (kind) {
    case LinearConstraintKind::kGreaterEqualZero:
      return "kGreaterEqualZero";
    case LinearConstraintKind::kEqualZero:
      return "kEqualZero";
  }
  return "unknown";
}

int Program::AddVariable(std::string name) {
  variable_names_.push_back(std::move(name));
  return static_cast<int>(variable_names_.size()) - 1;
}

Variable Program::NewScalarVariable(std::string name) { return Variable{AddVariable(std::move(name))}; }

SymmetricVariable Program::NewSymmetricVariable(int n, std::string name) {
  if (n < 1) {
    throw std::invalid_argument("Program::NewSymmetricVariable(" + Quote(name) + "): size n = " +
                                std::to_string(n) + " must be at least 1.");
  }
  SymmetricVariable v;
  v.n_ = n;
  v.name_ = name;
  for (int j = 0; j < n; ++j)
    for (int i = j; i < n; ++i)
      v.indices_.push_back(
          AddVariable(name + "(" + std::to_string(i) + "," + std::to_string(j) + ")"));
  return v;
}

MatrixVariable Program::NewMatrixVariable(int rows, int cols, std::string name) {
  if (rows < 1 || cols < 1) {
    throw std::invalid_argument("Program::NewMatrixVariable(" + Quote(name) + "): size " +
                                std::to_string(rows) + "x" + std::to_string(cols) +
                                " must be at least 1x1.");
  }
  MatrixVariable v;
  v.rows_ = rows;
  v.cols_ = cols;
  v.name_ = name;
  for (int j = 0; j < cols; ++j)
    for (int i = 0; i < rows; ++i)
      v.indices_.push_back(
          AddVariable(name + "(" + std::to_string(i) + "," + std::to_string(j) + ")"));
  return v;
}

void Program::CheckExpr(const AffineExpr& e, const std::string& what) const {
  if (!std::isfinite(e.constant())) {
    throw std::invalid_argument(what + ": the constant term is " + FormatNumber(e.constant()) +
                                "; every coefficient must be finite.");
  }
  for (const Term& t : e.terms()) {
    if (t.index >= num_variables()) {
      throw std::invalid_argument(what + ": a term uses variable index " +
                                  std::to_string(t.index) + " but the program has only " +
                                  std::to_string(num_variables()) +
                                  " variables (was it created by another Program?).");
    }
    if (!std::isfinite(t.coefficient)) {
      throw std::invalid_argument(what + ": the coefficient of " + Quote(variable_name(t.index)) +
                                  " is " + FormatNumber(t.coefficient) +
                                  "; every coefficient must be finite.");
    }
  }
}

LmiId Program::AddLmi(const AffineMatrix& M, std::string description) {
  const std::string what = "Program::AddLmi(" + Quote(description) + ")";
  if (M.rows() != M.cols() || M.rows() == 0) {
    throw std::invalid_argument(what + ": the matrix is " + std::to_string(M.rows()) + "x" +
                                std::to_string(M.cols()) + "; an LMI needs a non-empty square matrix.");
  }
  for (int j = 0; j < M.cols(); ++j)
    for (int i = 0; i < M.rows(); ++i) CheckExpr(M(i, j), what);
  // The backends read the upper triangle only, so an asymmetric matrix would silently be a
  // different constraint: refuse it.
  for (int j = 0; j < M.cols(); ++j) {
    for (int i = j + 1; i < M.rows(); ++i) {
      if (!NearlyEqual(M(i, j), M(j, i), 1e-9)) {
        throw std::invalid_argument(what + ": the matrix is not symmetric: entry (" +
                                    std::to_string(i) + "," + std::to_string(j) + ") is " +
                                    ToString(M(i, j)) + " but entry (" + std::to_string(j) + "," +
                                    std::to_string(i) + ") is " + ToString(M(j, i)) + ".");
      }
    }
  }
  lmis_.push_back(Lmi{M, std::move(description)});
  return LmiId{static_cast<int>(lmis_.size()) - 1};
}

LinearConstraintId Program::AddLinearInequality(const AffineExpr& expr, std::string description) {
  CheckExpr(expr, "Program::AddLinearInequality(" + Quote(description) + ")");
  linear_.push_back(
      LinearConstraint{expr, LinearConstraintKind::kGreaterEqualZero, std::move(description)});
  return LinearConstraintId{static_cast<int>(linear_.size()) - 1};
}

LinearConstraintId Program::AddLinearInequality(const LinearInequality& ineq,
                                                std::string description) {
  return AddLinearInequality(ineq.expr, std::move(description));
}

LinearConstraintId Program::AddLinearEquality(const AffineExpr& expr, std::string description) {
  CheckExpr(expr, "Program::AddLinearEquality(" + Quote(description) + ")");
  linear_.push_back(LinearConstraint{expr, LinearConstraintKind::kEqualZero, std::move(description)});
  return LinearConstraintId{static_cast<int>(linear_.size()) - 1};
}

LinearConstraintId Program::AddLinearEquality(const AffineExpr& lhs, const AffineExpr& rhs,
                                              std::string description) {
  return AddLinearEquality(lhs - rhs, std::move(description));
}

void Program::AddLinearCost(const AffineExpr& cost) {
  CheckExpr(cost, "Program::AddLinearCost");
  cost_ += cost;
}

Variable Program::AddGeometricMeanLowerBound(const AffineMatrix& Q, const std::string& name) {
  const std::string what = "Program::AddGeometricMeanLowerBound(" + Quote(name) + ")";
  if (Q.rows() != Q.cols() || Q.rows() == 0) {
    throw std::invalid_argument(what + ": Q is " + std::to_string(Q.rows()) + "x" +
                                std::to_string(Q.cols()) + "; it must be a non-empty square matrix.");
  }
  const int n = Q.rows();
  // L lower triangular: only the n(n+1)/2 entries with i ≥ j are variables.
  AffineMatrix L(n, n);
  std::vector<AffineExpr> diag;
  for (int j = 0; j < n; ++j) {
    for (int i = j; i < n; ++i) {
      L(i, j) = NewScalarVariable(name + ".L(" + std::to_string(i) + "," + std::to_string(j) + ")");
    }
    diag.push_back(L(j, j));
  }
  const Variable t = NewScalarVariable(name + ".t");

  // [Q L; Lᵀ diag(L)] ⪰ 0  ⇒  diag(L) ⪰ 0 and Q ⪰ L diag(L)⁻¹ Lᵀ, so det Q ≥ Π Lᵢᵢ² / Π Lᵢᵢ.
  AffineMatrix big(2 * n, 2 * n);
  big.SetBlock(0, 0, Q);
  big.SetBlock(0, n, L);
  big.SetBlock(n, 0, L.transpose());
  big.SetBlock(n, n, AffineMatrix::Diagonal(diag));
  AddLmi(big, name + ": [Q L; L' diag(L)] >= 0 (geometric mean of det Q)");

  if (n == 1) {
    AddLinearInequality(diag[0] - AffineExpr(t), name + ": t <= L(0,0) (geometric mean of det Q)");
    return t;
  }
  // Leaves: L₀₀ … L_{n−1,n−1}, padded with t up to k = 2^⌈log₂ n⌉.
  int k = 1;
  while (k < n) k *= 2;
  std::vector<AffineExpr> level = diag;
  while (static_cast<int>(level.size()) < k) level.emplace_back(t);
  int depth = 0;
  while (level.size() > 2) {
    std::vector<AffineExpr> next;
    for (std::size_t p = 0; p + 1 < level.size(); p += 2) {
      const Variable w = NewScalarVariable(name + ".w" + std::to_string(depth) + "_" +
                                           std::to_string(p / 2));
      AffineMatrix m(2, 2);
      m(0, 0) = level[p];
      m(1, 1) = level[p + 1];
      m(0, 1) = w;
      m(1, 0) = w;
      AddLmi(m, name + ": geometric-mean tower level " + std::to_string(depth) + " pair " +
                    std::to_string(p / 2) + " (w <= sqrt(a b))");
      next.emplace_back(w);
    }
    level = std::move(next);
    ++depth;
  }
  AffineMatrix top(2, 2);
  top(0, 0) = level[0];
  top(1, 1) = level[1];
  top(0, 1) = t;
  top(1, 0) = t;
  AddLmi(top, name + ": geometric-mean tower top (t <= sqrt(a b))");
  return t;
}

Variable Program::AddMaximizeGeometricMean(const AffineMatrix& Q, const std::string& name,
                                           double weight) {
  if (!(weight > 0.0) || !std::isfinite(weight)) {
    throw std::invalid_argument("Program::AddMaximizeGeometricMean(" + Quote(name) +
                                "): weight = " + FormatNumber(weight) + " must be positive and finite.");
  }
  const Variable t = AddGeometricMeanLowerBound(Q, name);
  AddLinearCost(-weight * AffineExpr(t));
  return t;
}

const std::string& Program::variable_name(int index) const {
  if (index < 0 || index >= num_variables()) {
    throw std::invalid_argument("Program::variable_name: index " + std::to_string(index) +
                                " is outside [0, " + std::to_string(num_variables()) + ").");
  }
  return variable_names_[index];
}

const Program::Lmi& Program::lmi(LmiId id) const {
  if (id.index < 0 || id.index >= static_cast<int>(lmis_.size())) {
    throw std::invalid_argument("Program::lmi: LmiId " + std::to_string(id.index) +
                                " is outside [0, " + std::to_string(lmis_.size()) + ").");
  }
  return lmis_[id.index];
}

const Program::LinearConstraint& Program::linear_constraint(LinearConstraintId id) const {
  if (id.index < 0 || id.index >= static_cast<int>(linear_.size())) {
    throw std::invalid_argument("Program::linear_constraint: LinearConstraintId " +
                                std::to_string(id.index) + " is outside [0, " +
                                std::to_string(linear_.size()) + ").");
  }
  return linear_[id.index];
}

std::string Program::ToString(const AffineExpr& e) const {
  std::ostringstream os;
  os.precision(6);
  bool first = true;
  for (const Term& t : e.terms()) {
    const std::string name =
        t.index < num_variables() ? variable_names_[t.index] : "x#" + std::to_string(t.index);
    double c = t.coefficient;
    if (!first) {
      os << (c < 0 ? " - " : " + ");
      c = std::abs(c);
    } else if (c < 0) {
      os << "-";
      c = -c;
    }
    if (c != 1.0) os << c << "*";
    os << name;
    first = false;
  }
  if (first) {
    os << e.constant();
  } else if (e.constant() != 0.0) {
    os << (e.constant() < 0 ? " - " : " + ") << std::abs(e.constant());
  }
  return os.str();
}

const VecX& Program::CheckSize(const VecX& x) const {
  if (x.size() != num_variables()) {
    throw std::invalid_argument("Program: x has " + std::to_string(x.size()) +
                                " entries but the program has " + std::to_string(num_variables()) +
                                " variables.");
  }
  return x;
}

MatX Program::EvaluateLmi(LmiId id, const VecX& x) const {
  return lmi(id).matrix.Evaluate(CheckSize(x));
}

PointCheck Program::CheckPoint(const VecX& x) const {
  CheckSize(x);
  PointCheck worst;
  auto magnitude = [&x](const AffineExpr& e) {
    double m = std::abs(e.constant());
    for (const Term& t : e.terms()) m += std::abs(t.coefficient * x[t.index]);
    return m;
  };
  auto consider = [&worst](double violation, double scale, const std::string& what) {
    const double rel = scale > 0.0 ? violation / scale : 0.0;
    if (rel > worst.worst_violation) {
      worst.worst_violation = rel;
      worst.worst_constraint = what;
    }
  };
  for (const Lmi& lmi : lmis_) {
    const MatX value = lmi.matrix.Evaluate(x);
    double scale = 0.0;
    for (int j = 0; j < lmi.matrix.cols(); ++j)
      for (int i = 0; i < lmi.matrix.rows(); ++i) scale = std::max(scale, magnitude(lmi.matrix(i, j)));
    const double lmin = Eigen::SelfAdjointEigenSolver<MatX>(value, Eigen::EigenvaluesOnly)
                            .eigenvalues()
                            .minCoeff();
    consider(std::max(0.0, -lmin), scale, lmi.description);
  }
  for (const LinearConstraint& c : linear_) {
    const double v = c.expr.Evaluate(x);
    const double violation =
        c.kind == LinearConstraintKind::kEqualZero ? std::abs(v) : std::max(0.0, -v);
    consider(violation, magnitude(c.expr), c.description);
  }
  return worst;
}

}  // namespace rcvs::sdp
