// The perception error bound used by the synthesis (paper §II.B, SPEC §7):
//   ‖D e‖ ≤ s(t) ‖D η‖ + l(t),    l(t) = r s(t) + γ(t),
// per time stamp, in the scaled norm of the synthesis (D = diag(1/σ_s I, 1/ω_s I)).  Until a
// learned model exists (error_model.json, stage errmodel) the synthesis uses the documented
// synthetic profile below.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "core/scenario.h"
#include "guidance/nominal.h"

namespace rcvs {

struct ErrorProfile {
  std::string source = "none";  ///< "synthetic" or "learned"
  double r = 0.0;               ///< [-] safe-set radius (scaled)
  std::vector<double> t;        ///< [s] time stamps, increasing
  std::vector<double> s;        ///< [-] slope bound per stamp
  std::vector<double> gamma;    ///< [-] training error bound per stamp
  std::vector<double> l;        ///< [-] offset l = r s + γ per stamp

  /// Conservative bounds on [t0, t1]: the maximum over every stamp in the closed interval and
  /// the stamps just outside it (the bound is only known at the stamps).
  double MaxSlope(double t0, double t1) const;
  double MaxOffset(double t0, double t1) const;
  /// The uniform baseline: one s and one l for the whole horizon (their maxima).
  ErrorProfile Uniform() const;
  /// One-line message if the profile is unusable (sizes, negative or non-finite values).
  [[nodiscard]] std::optional<std::string> Validate() const;
};

/// s(t) = s0 (ρ(t)/ρ_ref)^p, l(t) = l0 (ρ(t)/ρ_ref)^p at every nominal row, γ = max(0, l − r s).
ErrorProfile SyntheticErrorProfile(const Scenario& s, const NominalTrajectory& nominal);

}  // namespace rcvs
