// Second-order forward-mode automatic differentiation in one variable (time): a Jet carries a
// value and its first and second derivatives, propagated exactly by the chain rule.  Used to
// get the pointing reference's ω and ω̇ exactly from its DCM (no finite differences).
#pragma once

#include <array>
#include <cmath>

namespace rcvs::dynamics {

struct Jet {
  double v = 0.0;   ///< value
  double d = 0.0;   ///< first derivative
  double dd = 0.0;  ///< second derivative

  constexpr Jet() = default;
  constexpr Jet(double value) : v(value) {}  // NOLINT: constants promote implicitly
  constexpr Jet(double value, double d1, double d2) : v(value), d(d1), dd(d2) {}

  static constexpr Jet Variable(double t) { return Jet(t, 1.0, 0.0); }
};

inline Jet operator+(Jet a, Jet b) { return {a.v + b.v, a.d + b.d, a.dd + b.dd}; }
inline Jet operator-(Jet a, Jet b) { return {a.v - b.v, a.d - b.d, a.dd - b.dd}; }
inline Jet operator-(Jet a) { return {-a.v, -a.d, -a.dd}; }
inline Jet operator*(Jet a, Jet b) { return {a.v * b.v, a.d * b.v + a.v * b.d, a.dd * b.v + 2.0 * a.d * b.d + a.v * b.dd}; }
inline Jet operator/(Jet a, Jet b) {
  const double c = a.v / b.v;
  const double cd = (a.d - c * b.d) / b.v;
  return {c, cd, (a.dd - 2.0 * cd * b.d - c * b.dd) / b.v};
}
inline Jet& operator+=(Jet& a, Jet b) { return a = a + b; }
inline Jet& operator-=(Jet& a, Jet b) { return a = a - b; }
inline Jet& operator*=(Jet& a, Jet b) { return a = a * b; }

inline Jet sin(Jet a) {
  const double s = std::sin(a.v), c = std::cos(a.v);
  return {s, c * a.d, c * a.dd - s * a.d * a.d};
}
inline Jet cos(Jet a) {
  const double s = std::sin(a.v), c = std::cos(a.v);
  return {c, -s * a.d, -s * a.dd - c * a.d * a.d};
}
inline Jet sqrt(Jet a) {
  const double r = std::sqrt(a.v);
  const double rd = a.d / (2.0 * r);
  return {r, rd, (a.dd - 2.0 * rd * rd) / (2.0 * r)};
}

using JetVec3 = std::array<Jet, 3>;
using JetMat3 = std::array<JetVec3, 3>;  // row-major: m[row][col]

inline Jet Dot(const JetVec3& a, const JetVec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
inline JetVec3 Cross(const JetVec3& a, const JetVec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
inline JetVec3 Scale(const JetVec3& a, Jet k) { return {a[0] * k, a[1] * k, a[2] * k}; }
inline JetVec3 Normalized(const JetVec3& a) { return Scale(a, Jet(1.0) / sqrt(Dot(a, a))); }
inline JetMat3 MatMul(const JetMat3& a, const JetMat3& b) {
  JetMat3 c{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) c[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
  return c;
}

}  // namespace rcvs::dynamics
