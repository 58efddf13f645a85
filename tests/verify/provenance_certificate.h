// The small fixed-gain certificate of the verify tests that re-check a funnel.json
// (provenance_test.cc, robustness_margin_test.cc): 6 nodes, the synthetic profile plus
// per-channel bounds, the direct channel, SDPA; synthesised once per process.
#pragma once

#include <memory>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/scenario.h"
#include "errormodel/error_model.h"
#include "funnel/certificate.h"
#include "funnel/gamma_iteration.h"
#include "guidance/nominal.h"
#include "sdp/solver.h"

namespace rcvs::verify::testing {

inline Scenario SmallScenario() {
  Scenario s = DefaultScenario();
  s.horizon.nodes = 6;
  s.synthesis.samples_per_interval = 500;
  s.synthesis.mu_search = false;
  s.synthesis.offset_budget_search = false;
  s.synthesis.mu = 0.05;
  s.synthetic_error.range_exponent = 0.0;
  return s;
}

// The synthetic profile plus per-channel bounds; `los_offset_factor` scales the line of sight's l.
inline errormodel::ErrorProfile Errors(const Scenario& s, const guidance::NominalTrajectory& nominal,
                                       double los_offset_factor = 1.0) {
  errormodel::ErrorProfile errors = errormodel::SyntheticErrorProfile(s, nominal);
  const size_t n = errors.t.size();
  const double sc[3] = {0.1, 0.02, 0.005}, lc[3] = {0.02, 0.004 * los_offset_factor, 0.002};
  for (int c = 0; c < 3; ++c) errors.channels.push_back({std::vector<double>(n, sc[c]), std::vector<double>(n, lc[c])});
  const guidance::NominalInterpolator interp(nominal, s.ego.inertia_kg_m2);
  for (double t : errors.t) errors.sigma_nom.push_back(interp.State(t).head<3>());
  return errors;
}

struct ProvenanceCertificate {
  Scenario s;
  guidance::NominalTrajectory nominal;
  nlohmann::json funnel;  ///< as written to funnel.json and parsed back
  std::string gains_csv;  ///< gains.csv as synthesize writes it
  nlohmann::json gains;   ///< gains.json, parsed back
};

inline const ProvenanceCertificate& ProvenanceSmall() {
  static const ProvenanceCertificate* c = [] {
    auto* out = new ProvenanceCertificate;
    out->s = SmallScenario();
    out->nominal = guidance::SimulateNominal(out->s);
    const funnel::FunnelProblem p(out->s, out->nominal, Errors(out->s, out->nominal), funnel::NonlinearityChannel::kDirect,
                          funnel::GainSource::kTracking);
    funnel::GammaIterationOptions o;
    o.threads = 2;
    const funnel::FunnelSynthesis syn = funnel::RunGammaIteration(p, *sdp::MakeSdpaBackend(), o);
    EXPECT_TRUE(syn.converged) << syn.message;
    out->funnel = nlohmann::json::parse(funnel::FunnelToJson(p, syn, out->nominal).dump());
    std::ostringstream csv;
    funnel::WriteGainsCsv(csv, p, syn.solution);
    out->gains_csv = csv.str();
    out->gains = nlohmann::json::parse(funnel::GainsToJson(p, syn.solution).dump());
    return out;
  }();
  return *c;
}

}  // namespace rcvs::verify::testing
