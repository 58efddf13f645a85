// The first-order hold (FOH): linear interpolation between node values, the way the funnel's
// Q̃, Ỹ, Ã, R̃ and the nominal's torque are defined between nodes (docs/theory.md § Dynamics and
// structured nonlinearity, § Invariance).  One definition, so that every reader of a funnel
// evaluates the same matrices bit for bit.
#pragma once

namespace rcvs {

/// The value a fraction `sg` ∈ [0, 1] of the way from `a` (sg = 0) to `b` (sg = 1):
/// (1 − sg)·a + sg·b, evaluated into a's type (a scalar, an Eigen vector or matrix).
template <class T>
T FirstOrderHold(const T& a, const T& b, double sg) {
  return T((1 - sg) * a + sg * b);
}

}  // namespace rcvs
