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

#include <array>
#include <filesystem>
#include <ostream>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/scenario.h"  // ErrorModelMethod
#include "core/stats.h"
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

/// error_model.json as the errmodel stage writes it: the profile (ErrorModelToJson) and the S2
/// summary the stage adds, for every consumer: synthesize and verify (LoadErrorProfile), the
/// report, the run summary.
struct ErrorModelRecord {
  ErrorProfile profile;
  ErrorModelOptions options;      ///< method, slope_safety, envelope_weight of the fit (r: the profile's)
  CoverageReport coverage;        ///< S2 within the calibrated bound (the file keeps the fraction per channel)
  std::array<double, 3> channel_coverage{};  ///< [-] per channel, when the profile has channels
  /// The S1 fit's coverage of S2 before the calibration factor (calibration.fit_coverage; with a
  /// calibration only).
  struct FitCoverage {
    int covered = 0;
    double fraction = 0.0;  ///< [-]
  };
  FitCoverage fit_coverage;
  /// The other construction on the same samples, for comparison only (not used by the synthesis).
  struct Alternative {
    ErrorModelMethod method = ErrorModelMethod::kEnvelope;
    double s_max = 0.0, l_max = 0.0;  ///< [-] its uniform s and l
    double coverage_fraction = 0.0;   ///< [-] on S2
  };
  Alternative alternative;
  /// The composed map's errors on S2.
  struct Perception {
    long s2_samples = 0;
    Percentiles attitude_error_deg, cnn_attitude_error_deg, direction_error_deg;  ///< [deg]
    Percentiles range_error_m;        ///< [m]
    Percentiles range_error_percent;  ///< [%]
  };
  Perception perception;
  /// The modelled gyro of the rate estimate.
  struct Gyro {
    double bias_max_rad_s = 0.0;         ///< [rad/s]
    double noise_sigma_rad_s = 0.0;      ///< [rad/s]
    double noise_truncation_sigma = 3.0; ///< [-]
  };
  Gyro gyro;
  double min_coverage = 0.0;  ///< [-] errmodel.min_coverage, the acceptance on the fit's S2 coverage

  std::string method() const { return ErrorModelMethodName(options.method); }
  double s2_coverage() const { return coverage.fraction; }  ///< [-] S2 within the calibrated bound
};
/// error_model.json (the text is `.dump(2)` of it plus a newline).
nlohmann::json ErrorModelRecordToJson(const ErrorModelRecord& record);
/// Every field read and type-checked, the profile's first (ErrorModelFromJson): InputError naming
/// the file and the field ("<source>: perception.range_error_m.p95: missing").
ErrorModelRecord ErrorModelRecordFromJson(const nlohmann::json& j, const std::string& source);
/// The same from the file (InputError when it is missing or not JSON).
ErrorModelRecord ReadErrorModelRecord(const std::filesystem::path& path);

/// One row of error_samples.csv: a sample of the composed map, its norms and its bound.
struct ErrorSampleRow {
  int split = 1;        ///< 1 = S1 (the fit), 2 = S2 (held out)
  int stamp = 0;        ///< index of the time stamp
  double t = 0.0;       ///< [s] the stamp's time
  double eta_norm = 0.0;  ///< [-] ‖D η‖
  double e_norm = 0.0;    ///< [-] ‖D e‖
  double bound = 0.0;     ///< [-] s‖D η‖ + l at the stamp
};
/// The rows of `samples` (of split 1 or 2) against `profile`'s bound.
std::vector<ErrorSampleRow> ErrorSampleRows(const ErrorProfile& profile, int split, const std::vector<ErrorSample>& samples);
/// error_samples.csv (docs/errormodel.md): header `split,stamp,t,eta_norm,e_norm,bound`, numbers
/// with 9 significant digits.
void WriteErrorSamplesCsv(std::ostream& os, const std::vector<ErrorSampleRow>& rows);
/// InputError "<path>:<line>: ..." naming the column of a malformed row.
std::vector<ErrorSampleRow> ReadErrorSamplesCsv(const std::filesystem::path& path);

}  // namespace rcvs::errormodel
