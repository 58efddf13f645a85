// The extreme eigenvalues of symmetric matrices, written once for every stage.  The argument is
// evaluated once into its own plain matrix type (a 6×6 stays fixed-size, a MatX dynamic, a
// product is computed in full), and the solver works on that type: a caller gets the numbers
// Eigen::SelfAdjointEigenSolver of that type gives.
#pragma once

#include <Eigen/Eigenvalues>

namespace rcvs {

/// λmin of a symmetric matrix (Eigen's solver reads its lower triangle only).
template <typename Derived>
double LambdaMin(const Eigen::MatrixBase<Derived>& A) {
  const auto& a = A.eval();
  return Eigen::SelfAdjointEigenSolver<typename Derived::PlainObject>(a).eigenvalues().minCoeff();
}

/// λmax of a symmetric matrix (Eigen's solver reads its lower triangle only).
template <typename Derived>
double LambdaMax(const Eigen::MatrixBase<Derived>& A) {
  const auto& a = A.eval();
  return Eigen::SelfAdjointEigenSolver<typename Derived::PlainObject>(a).eigenvalues().maxCoeff();
}

/// λmin of the symmetric part ½(M + Mᵀ): for a matrix assembled in floating point, which is
/// symmetric only to rounding.
template <typename Derived>
double SymmetricLambdaMin(const Eigen::MatrixBase<Derived>& M) {
  const auto& m = M.eval();
  return Eigen::SelfAdjointEigenSolver<typename Derived::PlainObject>(0.5 * (m + m.transpose())).eigenvalues().minCoeff();
}

/// λmax of the symmetric part ½(M + Mᵀ).
template <typename Derived>
double SymmetricLambdaMax(const Eigen::MatrixBase<Derived>& M) {
  const auto& m = M.eval();
  return Eigen::SelfAdjointEigenSolver<typename Derived::PlainObject>(0.5 * (m + m.transpose())).eigenvalues().maxCoeff();
}

}  // namespace rcvs
