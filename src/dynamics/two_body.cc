#include "dynamics/two_body.h"

#include <cmath>

namespace rcvs::dynamics {

Vec3 GravityModel::Acceleration(const Vec3& r) const {
  const double rn = r.norm();
  const double r2 = rn * rn;
  Vec3 a = -mu / (r2 * rn) * r;
  if (use_j2) {
    // a_J2 = −(3/2) J2 μ R² / r⁵ · [x(1 − 5z²/r²), y(1 − 5z²/r²), z(3 − 5z²/r²)]
    const double k = -1.5 * j2 * mu * radius * radius / (r2 * r2 * rn);
    const double zr = 5.0 * r.z() * r.z() / r2;
    a += k * Vec3(r.x() * (1.0 - zr), r.y() * (1.0 - zr), r.z() * (3.0 - zr));
  }
  return a;
}

InertialState CircularOrbitState(double mu, double a, double inc, double raan, double u) {
  // Perifocal-like frame: position along (cos u, sin u, 0) in the orbit plane, rotated by
  // R3(−Ω) R1(−i) into N.
  const double v = std::sqrt(mu / a);
  const Vec3 r_orb(a * std::cos(u), a * std::sin(u), 0.0);
  const Vec3 v_orb(-v * std::sin(u), v * std::cos(u), 0.0);
  const Mat3 rot = (Eigen::AngleAxisd(raan, Vec3::UnitZ()) * Eigen::AngleAxisd(inc, Vec3::UnitX())).toRotationMatrix();
  return {rot * r_orb, rot * v_orb};
}

Mat3 HillDcm(const InertialState& t) {
  const Vec3 x = t.r_N.normalized();
  const Vec3 z = t.r_N.cross(t.v_N).normalized();
  const Vec3 y = z.cross(x);
  Mat3 dcm_HN;
  dcm_HN.row(0) = x.transpose();
  dcm_HN.row(1) = y.transpose();
  dcm_HN.row(2) = z.transpose();
  return dcm_HN;
}

Vec3 HillRate(const InertialState& t, const Vec3& accel_N) {
  const Vec3 h = t.r_N.cross(t.v_N);
  const double rn = t.r_N.norm(), hn = h.norm();
  const Vec3 zhat = h / hn;
  return Vec3(rn / hn * accel_N.dot(zhat), 0.0, hn / (rn * rn));
}

Vec6 InertialToHill(const InertialState& target, const InertialState& ego, const Vec3& accel_N) {
  const Mat3 dcm_HN = HillDcm(target);
  const Vec3 w_H = HillRate(target, accel_N);
  Vec6 rel;
  rel.head<3>() = dcm_HN * (ego.r_N - target.r_N);
  rel.tail<3>() = dcm_HN * (ego.v_N - target.v_N) - w_H.cross(rel.head<3>());
  return rel;
}

InertialState HillToInertial(const InertialState& target, const Vec6& rel, const Vec3& accel_N) {
  const Mat3 dcm_NH = HillDcm(target).transpose();
  const Vec3 w_H = HillRate(target, accel_N);
  InertialState ego;
  ego.r_N = target.r_N + dcm_NH * rel.head<3>();
  ego.v_N = target.v_N + dcm_NH * (rel.tail<3>() + w_H.cross(rel.head<3>()));
  return ego;
}

Vec6 TwoBodyRhs(const Vec6& rv, const GravityModel& g) {
  Vec6 f;
  f.head<3>() = rv.tail<3>();
  f.tail<3>() = g.Acceleration(rv.head<3>());
  return f;
}

}  // namespace rcvs::dynamics
