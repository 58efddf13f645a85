#include "funnel/terminal_bound.h"

#include <algorithm>
#include <cmath>

#include "core/eigenvalues.h"
#include "dynamics/mrp.h"

namespace rcvs::funnel {

namespace {

// The funnel's part of the bound, 4/(1+m²)² (c₁ + ρ³/3 + ρ²p), from its ingredients (p ≥ ‖P⊥σ̄‖,
// m ≤ the smallest |σ| on the paths).  [rad]
double PointingDeviationBound(double c1, double rho, double m, double perp) {
  const double g = 4.0 / ((1.0 + m * m) * (1.0 + m * m));
  // ∫₀¹ of the path's second-order terms s²ρ³ and 2sρ²p (docs/theory.md § Certified terminal
  // pointing bound).
  return g * (c1 + rho * rho * rho / 3.0 + rho * rho * perp);
}

}  // namespace

TerminalPointingBound ComputeTerminalPointingBound(const Mat6& Q_tf, const Vec3& sigma_nom, double nominal_error_deg) {
  TerminalPointingBound out;
  const Mat3 Qss = 0.5 * (Q_tf.topLeftCorner<3, 3>() + Q_tf.topLeftCorner<3, 3>().transpose());
  const Mat3 Qww = 0.5 * (Q_tf.bottomRightCorner<3, 3>() + Q_tf.bottomRightCorner<3, 3>().transpose());
  const double rho = std::sqrt(std::max(0.0, LambdaMax(Qss)));
  Mat3 P = Mat3::Zero();
  P(1, 1) = P(2, 2) = 1.0;  // off-boresight components (boresight +x_B)
  const Mat3 W = P * dynamics::MrpBMatrix(sigma_nom).transpose();
  const Mat3 WQW = W * Qss * W.transpose();
  const double c1 = std::sqrt(std::max(0.0, SymmetricLambdaMax(WQW)));
  const double m = std::max(0.0, sigma_nom.norm() - rho);
  const double deg = 180.0 / M_PI;
  const double sn2 = (1.0 + sigma_nom.squaredNorm()) * (1.0 + sigma_nom.squaredNorm());
  out.first_order_deg = 4.0 * c1 / sn2 * deg;
  out.nominal_error_deg = nominal_error_deg;
  out.max_sigma_dev = rho;
  out.bound_deg = nominal_error_deg + PointingDeviationBound(c1, rho, m, (P * sigma_nom).norm()) * deg;
  out.max_rate_dev_rad_s = std::sqrt(std::max(0.0, LambdaMax(Qww)));
  return out;
}

}  // namespace rcvs::funnel
