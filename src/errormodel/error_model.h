// The state-dependent perception error model of paper Sect. II.B (Eqs. 9–12; docs/errormodel.md),
// computed from samples of the composed perception map.  Everything is in the scaled coordinates of
// the synthesis (η̃ = Dη, ẽ = De): e(x) = p(Q(x)) − Cx.
//   γ(t) = ‖e(x̄(t))‖                                   (S0 point on the nominal at stamp t)
//   s(t) = safety · max_{x ∈ S1(t)} ‖e(x) − e(x̄(t))‖ / ‖x − x̄(t)‖   (S1 samples with ‖η̃‖ ≥ r/2)
//   l(t) = r s(t) + γ(t)
// ("lipschitz", the paper's construction), or — "envelope" — the tightest affine bound on the
// same samples: (s, l) = safety · argmin_{s ≥ 0} { s·w·r + l(s) },  l(s) = max_i (‖e_i‖ − s‖η_i‖)
// over the stamp's S1 samples and its nominal sample (docs/errormodel.md § Envelope).
// Coverage on held-out S2: the fraction with ‖e‖ ≤ s(t)‖η‖ + l(t), every violation listed.
// The perception map itself (CNN, docs/perception.md) produces the samples; this file only needs
// (t, η, e).
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/scenario.h"  // ErrorModelMethod
#include "core/types.h"
#include "errormodel/error_profile.h"

namespace rcvs::errormodel {

struct ErrorSample {
  int stamp = 0;                  ///< index of the time stamp
  Vec6 eta = Vec6::Zero();        ///< scaled deviation from the nominal, D(x − x̄(t))
  Vec6 e = Vec6::Zero();          ///< scaled perception error D(p(z) − Cx)
};

using ::rcvs::ErrorModelMethod;  // errmodel.method (core/scenario.h)

struct ErrorModelOptions {
  ErrorModelMethod method = ErrorModelMethod::kLipschitz;
  double r = 1.0;               ///< safe-set radius (scaled)
  double slope_safety = 1.2;    ///< factor on the largest observed slope (and on l for kEnvelope)
  double envelope_weight = 0.5; ///< kEnvelope: the fitted bound is tightest at ‖η̃‖ = w·r
  double slope_min_radius = 0.0; ///< kLipschitz: slopes only from samples with ‖η̃ − η̃_d‖ ≥ this × r
};

/// "envelope" or "lipschitz" (the enum's table, core/scenario.h).
inline std::string ErrorModelMethodName(ErrorModelMethod m) { return std::string(EnumName(m)); }

/// The envelope fit of one stamp: (s, l) ≥ 0 minimising s·rho_ref + l subject to
/// b_i ≤ s a_i + l for every point (a_i, b_i) = (‖η̃_i‖, ‖ẽ_i‖), no safety factor.
struct AffineBound {
  double s = 0.0;
  double l = 0.0;
};
AffineBound TightestAffineBound(const std::vector<double>& a, const std::vector<double>& b, double rho_ref);

struct CoverageReport {
  int samples = 0;
  int covered = 0;
  double fraction = 0.0;
  std::vector<std::string> violations;  ///< every violating sample, described
  /// Per channel (when the profile has channels): samples within ‖P_c ẽ‖ ≤ s_c‖η̃‖ + l_c.
  std::vector<int> channel_covered;
};

/// stamps: the time of each stamp; nominal: one S0 sample per stamp with η = 0 (index = stamp);
/// slope: the S1 samples.  With `sigma_nom` (σ̄ at each stamp) the per-channel bounds are fitted
/// as well, each channel c on (‖η̃‖, ‖P_c ẽ‖) the same way as the scalar bound (docs/theory.md
/// § Per-channel error model).  Throws std::invalid_argument on inconsistent input.
ErrorProfile BuildErrorModel(const std::vector<double>& stamps, const std::vector<ErrorSample>& nominal,
                             const std::vector<ErrorSample>& slope, const ErrorModelOptions& options,
                             const std::vector<Vec3>& sigma_nom = {});

/// Coverage of held-out samples by the bound ‖e‖ ≤ s‖η‖ + l at their stamp.
CoverageReport Coverage(const ErrorProfile& profile, const std::vector<ErrorSample>& held_out);

/// error_model.json (format "rcvs.error_model/1") and back.
nlohmann::json ErrorModelToJson(const ErrorProfile& profile, const CoverageReport& coverage,
                                const ErrorModelOptions& options);
/// InputError naming the field ("<source>: stamps[3].l: missing", "<source>: format is ...").
ErrorProfile ErrorModelFromJson(const nlohmann::json& j, const std::string& source);

/// error_model.json as the errmodel stage writes it (the profile and the S2 summary the stage adds),
/// for the consumers that report it: the report, the run summary.
struct ErrorModelRecord {
  ErrorProfile profile;
  std::string method;                       ///< "envelope" or "lipschitz" (absent in older files: "lipschitz")
  double s2_coverage = 0.0;                 ///< [-] fraction of S2 within the (calibrated) bound
  /// The composed map's attitude error on S2 (the stage's "perception" record; absent in a file
  /// written by ErrorModelToJson alone).
  struct AttitudeError {
    double median_deg = 0.0;  ///< [deg]
    double p95_deg = 0.0;     ///< [deg]
  };
  std::optional<AttitudeError> s2_attitude_error;
  std::optional<double> s2_coverage_of_fit; ///< [-] S2 coverage of the fit before the calibration factor
};
ErrorModelRecord ErrorModelRecordFromJson(const nlohmann::json& j, const std::string& source);
/// The same from the file (InputError when it is missing or not JSON).
ErrorModelRecord ReadErrorModelRecord(const std::filesystem::path& path);

}  // namespace rcvs::errormodel
