// The synthetic scalar error profile with per-channel bounds (roll ≫ line of sight > rate), the
// small problems' error model of the fixed-gain tests (diagnosis_test.cc, uncertainty_test.cc).
#pragma once

#include <vector>

#include "core/scenario.h"
#include "errormodel/error_profile.h"
#include "guidance/nominal.h"

namespace rcvs::funnel::testing {

inline errormodel::ErrorProfile ChannelErrors(const Scenario& s, const guidance::NominalTrajectory& nominal) {
  errormodel::ErrorProfile errors = errormodel::SyntheticErrorProfile(s, nominal);
  const size_t n = errors.t.size();
  const double sc[3] = {0.1, 0.02, 0.005}, lc[3] = {0.02, 0.004, 0.002};
  for (int c = 0; c < 3; ++c) errors.channels.push_back({std::vector<double>(n, sc[c]), std::vector<double>(n, lc[c])});
  const guidance::NominalInterpolator interp(nominal, s.ego.inertia_kg_m2);
  for (double t : errors.t) errors.sigma_nom.push_back(interp.State(t).head<3>());
  return errors;
}

}  // namespace rcvs::funnel::testing
