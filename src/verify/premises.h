// The premises of the certificate (docs/verify.md § Premises): what "certificate HOLDS" assumes
// rather than proves, each with the settings that bound it and how it stands — assumed (a model
// of the world the proof takes as exact), calibrated (a statistical statement of its own), proved
// (by this verify, so no longer a premise, listed for the field of view whose status varies) or
// sampled (only sampled on this funnel).  verify.json `premises`, README § What the certificate says.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/scenario.h"
#include "errormodel/error_profile.h"
#include "verify/verify_record.h"

namespace rcvs::verify {

struct Premise {
  std::string name;       ///< short key ("dynamics", "timing", …)
  std::string statement;  ///< what the certificate takes as given
  std::string status;     ///< "assumed", "calibrated", "proved", "not proved" (a verdict that holds has none)
  /// The settings that bound it, as (scenario field, the value this verify used).
  std::vector<std::pair<std::string, std::string>> settings;
};

/// The premises of the certificate `record` states for scenario `s` (the scenario verify read,
/// with the design's chosen values applied): the field of view's status is the record's own
/// (proved when its cone condition holds), the per-flight premise only with calibration flights.
/// `errors`: the profile verify loaded (its calibration's α, δ; a synthetic profile is assumed).
std::vector<Premise> CertificatePremises(const Scenario& s, const VerifyRecord& record, const errormodel::ErrorProfile& errors);

nlohmann::json PremisesToJson(const std::vector<Premise>& premises);

}  // namespace rcvs::verify
