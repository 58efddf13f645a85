// The design search (docs/funnel.md § Design search): when the synthesis fails on the torque
// budget, the design freedoms the scenario lets it change are tried in their declared ranges,
// around the synthesis entry point (SynthesizeOverChannels) and its diagnosis, and the
// certified design is kept.  The freedoms change neither the nominal nor the error model, so
// the upstream artifacts stay valid: the tracking law's bandwidths, lowered together.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "funnel/gamma_iteration.h"

namespace rcvs::funnel {

/// One synthesis of the search.
struct DesignAttempt {
  double bandwidth_fraction = 1.0;            ///< [-] f: both tracking bandwidths × f
  double tracking_bandwidth_rad_s = 0.0;      ///< [rad/s] as tried
  double tracking_roll_bandwidth_rad_s = 0.0;  ///< [rad/s] as tried
  std::string gain_schedule;                  ///< as tried ("auto", "tracking", "lmi")
  bool converged = false;
  /// Why it failed: "control bound" (the torque budget), "error torque" (the error's torque alone
  /// exceeds the room), or the binding family / message of another cause; "" when converged.
  std::string binding;
  bool torque_bound = false;        ///< the failure is the torque budget's
  double torque_needed_Nm = NAN;    ///< [N·m] the u_max at which the control bound alone would hold (diagnosis)
  double log_det_Q0 = 0.0;          ///< scaled; meaningful when converged
  double terminal_bound_deg = NAN;  ///< [deg] the certified terminal pointing bound when converged
  double seconds = 0.0;
  std::string message;
};

struct DesignSearchResult {
  FunnelSynthesis synthesis;  ///< the kept design's (the first attempt's when none certified)
  Scenario scenario;          ///< the kept design's scenario (the chosen values applied)
  std::vector<DesignAttempt> attempts;  ///< every synthesis, the first (the settings as given) first
  bool searched = false;      ///< the search ran (the first synthesis failed on the torque budget)
  /// The freedoms the kept design changed, as (scenario field, value); empty: the settings as given.
  std::vector<std::pair<std::string, double>> chosen;
  /// One line: what the search did, or the honest "no" naming the hardware limit that binds, by
  /// how much, for the best design found.
  std::string verdict;
};

/// The synthesis of `scenario` (SynthesizeOverChannels), then, when synthesis.design is "auto"
/// and it failed on the torque budget, the search of docs/funnel.md § Design search (at most
/// synthesis.design_max_syntheses more syntheses).  `problem` receives the kept design's problem.
DesignSearchResult SynthesizeWithDesignSearch(const Scenario& scenario, const guidance::NominalTrajectory& nominal,
                                              const errormodel::ErrorProfile& errors, const sdp::SolverBackend& backend,
                                              const GammaIterationOptions& options, std::optional<FunnelProblem>* problem);

/// The scenario fields the search may change, each with its declared range for `s`:
/// [design_min_bandwidth_fraction × value, value].
struct DesignFreedom {
  std::string field;
  double lo = 0.0, hi = 0.0;
};
std::vector<DesignFreedom> DesignFreedoms(const Scenario& s);

/// The scenario field of bound b's margin, in the order of SynthesisConfig::BoundMargins
/// ("synthesis.margin_scalar", "synthesis.margin_roll", …).
std::string BoundMarginField(int b);

/// funnel.json's "design" record: the mode, the declared ranges, the chosen values, every attempt, the verdict.
nlohmann::json DesignToJson(const Scenario& requested, const DesignSearchResult& r);

/// `s` with the values funnel.json's design.chosen records (the scenario the certificate was
/// synthesised for; unchanged when the file has no design record).  InputError naming the file
/// and the field when a value is not a number, not a declared freedom, or outside its range.
Scenario ScenarioOfDesign(const Scenario& s, const nlohmann::json& funnel, const std::string& source);

}  // namespace rcvs::funnel
