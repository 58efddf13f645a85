// Relative translational motion models of the ego about the target (docs/frames.md § Relative
// orbit):
//   * the design model: the closed-form passive HCW orbit about a circular target orbit;
//   * the truth model: both spacecraft propagated inertially (two-body, optionally J2) from the
//     HCW initial condition, then expressed in the target's Hill frame.
#pragma once

#include <vector>

#include "core/scenario.h"
#include "dynamics/hcw.h"
#include "dynamics/jet.h"
#include "dynamics/two_body.h"

namespace rcvs::dynamics {

/// The passive HCW orbit of the scenario.
HcwPassiveOrbit MakeHcwOrbit(const Scenario& s);

/// dcm_HN(t) of the target's circular orbit: M3(u0 + n t) M1(i) M3(Ω) (3-1-3 sequence), as a Jet
/// in t so that its first and second time derivatives are exact.
JetMat3 CircularHillDcmJet(const OrbitConfig& orbit, double t);
Mat3 CircularHillDcm(const OrbitConfig& orbit, double t);

/// Target and ego propagated inertially; relative state sampled at given times.
class TwoBodyTruth {
 public:
  /// Starts both spacecraft at t = 0: the target on its circular orbit, the ego at the HCW
  /// relative state of the scenario.
  explicit TwoBodyTruth(const Scenario& s);
  TwoBodyTruth(const GravityModel& gravity, const InertialState& target0, const InertialState& ego0);

  /// [r_BT_H; rPrime_BT_H] at each (non-decreasing) time in `times` [s].
  std::vector<Vec6> RelativeStates(const std::vector<double>& times) const;
  /// Inertial states at each time (target, ego).
  void InertialStates(const std::vector<double>& times, std::vector<InertialState>* target,
                      std::vector<InertialState>* ego) const;

  const GravityModel& gravity() const { return gravity_; }

 private:
  GravityModel gravity_;
  InertialState target0_, ego0_;
};

}  // namespace rcvs::dynamics
