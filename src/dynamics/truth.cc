#include "dynamics/truth.h"

#include "core/types.h"
#include "dynamics/integrator.h"

namespace rcvs::dynamics {

HcwPassiveOrbit MakeHcwOrbit(const Scenario& s) {
  HcwPassiveOrbit o;
  o.n = s.orbit.MeanMotion();
  o.rho_x = s.relative_orbit.rho_x_m;
  o.rho_y = s.relative_orbit.rho_y_m;
  o.rho_z = s.relative_orbit.rho_z_m;
  o.alpha_x = s.relative_orbit.alpha_x_deg * kDegToRad;
  o.alpha_z = s.relative_orbit.alpha_z_deg * kDegToRad;
  return o;
}

namespace {
JetMat3 M1(Jet a) {
  const Jet c = cos(a), s = sin(a);
  return {{{1.0, 0.0, 0.0}, {0.0, c, s}, {0.0, -s, c}}};
}
JetMat3 M3(Jet a) {
  const Jet c = cos(a), s = sin(a);
  return {{{c, s, 0.0}, {-s, c, 0.0}, {0.0, 0.0, 1.0}}};
}
}  // namespace

JetMat3 CircularHillDcmJet(const OrbitConfig& orbit, double t) {
  const Jet u = Jet::Variable(t) * orbit.MeanMotion() + orbit.arg_latitude_deg * kDegToRad;
  return MatMul(MatMul(M3(u), M1(Jet(orbit.inclination_deg * kDegToRad))), M3(Jet(orbit.raan_deg * kDegToRad)));
}

Mat3 CircularHillDcm(const OrbitConfig& orbit, double t) {
  const JetMat3 j = CircularHillDcmJet(orbit, t);
  Mat3 m;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m(r, c) = j[r][c].v;
  return m;
}

TwoBodyTruth::TwoBodyTruth(const GravityModel& g, const InertialState& t0, const InertialState& e0)
    : gravity_(g), target0_(t0), ego0_(e0) {}

TwoBodyTruth::TwoBodyTruth(const Scenario& s) {
  gravity_.mu = s.orbit.mu_m3_s2;
  gravity_.radius = s.orbit.earth_radius_m;
  gravity_.use_j2 = s.orbit.j2;
  gravity_.j2 = s.orbit.j2_coefficient;
  target0_ = CircularOrbitState(s.orbit.mu_m3_s2, s.orbit.SemiMajorAxis(), s.orbit.inclination_deg * kDegToRad,
                                s.orbit.raan_deg * kDegToRad, s.orbit.arg_latitude_deg * kDegToRad);
  ego0_ = HillToInertial(target0_, MakeHcwOrbit(s).State(0.0), Vec3::Zero());
}

void TwoBodyTruth::InertialStates(const std::vector<double>& times, std::vector<InertialState>* target,
                                  std::vector<InertialState>* ego) const {
  // Both spacecraft in one 12-state ODE so that they share the step sequence.  The separation is
  // tiny compared with |r|, so the tolerance is set on absolute position to well below a
  // millimetre (relative 1e-13 of 6.9e6 m ≈ 0.7 µm).
  using X = Vec12;
  auto f = [&](double, const X& x) {
    X d;
    d.head<6>() = TwoBodyRhs(x.head<6>(), gravity_);
    d.tail<6>() = TwoBodyRhs(x.tail<6>(), gravity_);
    return d;
  };
  X x;
  x << target0_.r_N, target0_.v_N, ego0_.r_N, ego0_.v_N;
  DopriOptions opt;
  opt.rtol = 1e-13;
  opt.atol = 1e-9;
  double t = 0.0;
  target->clear();
  ego->clear();
  for (double tk : times) {
    x = IntegrateDopri(f, t, x, tk, opt);
    t = tk;
    target->push_back({x.segment<3>(0), x.segment<3>(3)});
    ego->push_back({x.segment<3>(6), x.segment<3>(9)});
  }
}

std::vector<Vec6> TwoBodyTruth::RelativeStates(const std::vector<double>& times) const {
  std::vector<InertialState> tgt, ego;
  InertialStates(times, &tgt, &ego);
  std::vector<Vec6> out;
  out.reserve(times.size());
  for (size_t i = 0; i < times.size(); ++i) {
    const Vec3 a_pert = gravity_.Acceleration(tgt[i].r_N) + gravity_.mu / std::pow(tgt[i].r_N.norm(), 3) * tgt[i].r_N;
    out.push_back(InertialToHill(tgt[i], ego[i], a_pert));
  }
  return out;
}

}  // namespace rcvs::dynamics
