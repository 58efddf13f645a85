#include "funnel/fov_border.h"

#include <algorithm>
#include <cmath>

#include "dynamics/mrp.h"

namespace rcvs::funnel {

FovSegment FovSegmentAt(const FunnelProblem& p, const guidance::PointingGuidance& guidance, size_t k) {
  const Scenario& s = p.scenario();
  const dynamics::HcwPassiveOrbit& hcw = guidance.orbit();
  const std::vector<double>& rows = p.nominal().row_times();
  FovSegment seg;
  seg.t_r = rows[k];
  seg.t_r1 = rows[k + 1];
  const Eigen::Matrix<double, 6, 4> C = p.nominal().SegmentControlPoints(k);
  seg.sigma_r = C.col(0).head<3>();
  for (int c = 0; c < 4; ++c) {
    seg.d0 = std::max(seg.d0, (C.col(c).head<3>() - seg.sigma_r).norm());
    seg.S = std::max(seg.S, C.col(c).head<3>().norm());
  }
  seg.t_nom_C = (dynamics::MrpToDcm(seg.sigma_r) * guidance.LineOfSightN(seg.t_r)).normalized();
  seg.B_r = dynamics::MrpBMatrix(seg.sigma_r);
  // The boresight turns by at most 4|σ̄(t) − σ̄(t_r)| ≤ 4d₀ (the straight MRP path), the line of
  // sight by n h (the Hill frame) + asin(v_max h / |r_H(t_r)|) (the relative position; v_max as
  // in docs/theory.md § State limits for every t); a unit vector moves by at most its turn.
  const double h = seg.t_r1 - seg.t_r;
  const double v_max = hcw.n * std::sqrt(4.0 * hcw.rho_x * hcw.rho_x + hcw.rho_z * hcw.rho_z);
  const double r = hcw.Position(seg.t_r).norm();
  const double los = s.orbit.MeanMotion() * h + (v_max * h < r ? std::asin(v_max * h / r) : M_PI);
  seg.turn = 4.0 * seg.d0 + los;
  return seg;
}

Vec3 FovBorderGradient(const FovSegment& seg, const Vec3& n) { return seg.B_r * seg.t_nom_C.cross(n); }

namespace {
double MinRadius(const FovSegment& seg, double rho) { return std::max(0.0, seg.sigma_r.norm() - seg.d0 - rho); }
}  // namespace

double FovBorderFactor(const FovSegment& seg, double rho) {
  const double m = MinRadius(seg, rho);
  return 4.0 / ((1.0 + m * m) * (1.0 + m * m));
}

double FovBorderRemainder(const FovSegment& seg, double rho) {
  const double m = MinRadius(seg, rho), f = FovBorderFactor(seg, rho);
  const double drift = ((2.0 + 6.0 * seg.S) * seg.d0 + (1.0 + seg.sigma_r.squaredNorm()) * seg.turn) * rho;
  return f * (drift + rho * rho * rho / 3.0 + rho * rho * seg.S) + 8.0 * rho * rho / ((1.0 + m * m) * (1.0 + m * m));
}

double FovBorderMargin(const FovSegment& seg, const Vec3& n, double c, double rho) {
  return n.dot(seg.t_nom_C) - seg.turn - FovBorderFactor(seg, rho) * c - FovBorderRemainder(seg, rho) -
         kFovBorderRoundingPad;
}

}  // namespace rcvs::funnel
