#include "dynamics/hcw.h"

#include <cmath>

namespace rcvs::dynamics {

Vec3 HcwPassiveOrbit::Position(double t) const {
  const double px = n * t + alpha_x, pz = n * t + alpha_z;
  return Vec3(rho_x * std::sin(px), rho_y + 2.0 * rho_x * std::cos(px), rho_z * std::sin(pz));
}

Vec3 HcwPassiveOrbit::Velocity(double t) const {
  const double px = n * t + alpha_x, pz = n * t + alpha_z;
  return Vec3(n * rho_x * std::cos(px), -2.0 * n * rho_x * std::sin(px), n * rho_z * std::cos(pz));
}

Vec3 HcwPassiveOrbit::Acceleration(double t) const {
  const double px = n * t + alpha_x, pz = n * t + alpha_z;
  const double n2 = n * n;
  return Vec3(-n2 * rho_x * std::sin(px), -2.0 * n2 * rho_x * std::cos(px), -n2 * rho_z * std::sin(pz));
}

Vec6 HcwPassiveOrbit::State(double t) const {
  Vec6 s;
  s << Position(t), Velocity(t);
  return s;
}

JetVec3 HcwPassiveOrbit::PositionJet(double t) const {
  const Jet tj = Jet::Variable(t);
  const Jet px = tj * n + alpha_x, pz = tj * n + alpha_z;
  return {sin(px) * rho_x, cos(px) * (2.0 * rho_x) + rho_y, sin(pz) * rho_z};
}

Vec6 HcwRhs(const Vec6& s, double n, const Vec3& a) {
  Vec6 f;
  f.head<3>() = s.tail<3>();
  f[3] = 3.0 * n * n * s[0] + 2.0 * n * s[4] + a.x();
  f[4] = -2.0 * n * s[3] + a.y();
  f[5] = -n * n * s[2] + a.z();
  return f;
}

Mat6 HcwStm(double n, double t) {
  const double s = std::sin(n * t), c = std::cos(n * t);
  Mat6 P;
  // rows: x, y, z, x', y', z'; columns: x0, y0, z0, x0', y0', z0'
  P << 4 - 3 * c, 0, 0, s / n, 2 * (1 - c) / n, 0,  //
      6 * (s - n * t), 1, 0, -2 * (1 - c) / n, (4 * s - 3 * n * t) / n, 0,  //
      0, 0, c, 0, 0, s / n,  //
      3 * n * s, 0, 0, c, 2 * s, 0,  //
      -6 * n * (1 - c), 0, 0, -2 * s, 4 * c - 3, 0,  //
      0, 0, -n * s, 0, 0, c;
  return P;
}

}  // namespace rcvs::dynamics
