// Split-conformal calibration of the learned error bound on the held-out S2 samples
// (docs/theory.md § Calibrated error bound; docs/errormodel.md § Calibration).
//   score      r_i = max( ‖ẽ_i‖ / (s(t_i)‖η̃_i‖ + l(t_i)),  max_c ‖P_c ẽ_i‖ / (s_c(t_i)‖η̃_i‖ + l_c(t_i)) )
//   allowance  j   = the largest j ≥ 0 with P(Bin(n, α) ≤ j) ≤ δ   (and j ≤ max(0, ⌊nα − 1⌋))
//   factor     c   = max(1, r_(n−j))   (the (n−j)-th smallest score)
// Every s and l (scalar and per channel, every stamp) is multiplied by c.  Then, if the S2
// scores are i.i.d. like a fresh measurement's, P_S2( P(fresh score > c) > α ) ≤ δ.
#pragma once

#include <vector>

#include <nlohmann/json.hpp>

#include "errormodel/error_model.h"
#include "errormodel/error_profile.h"

namespace rcvs::errormodel {

/// P(Bin(n, p) ≤ k) = Σ_{i ≤ k} C(n, i) pⁱ (1 − p)ⁿ⁻ⁱ, summed in log space (lgamma and a running
/// log-sum-exp), so that n in the thousands and tails of 1e-300 neither overflow nor cancel.
/// 0 for k < 0, 1 for k ≥ n.  Throws std::invalid_argument for n < 0 or p outside [0, 1].
double BinomialCdf(long k, long n, double p);

/// The largest j in 0..j_max with P(Bin(n, α) ≤ j) ≤ δ; −1 when even j = 0 fails.  The i.i.d.
/// allowance (AllowedExceedances caps it further for S2; the per-flight statement does not).
int AllowedExceedancesUpTo(int n, double alpha, double delta, int j_max);

/// j: the largest j ≥ 0 with P(Bin(n, α) ≤ j) ≤ δ, at most max(0, ⌊nα − 1⌋) (the condition under
/// which the statement also holds for S2's equal samples per stamp, docs/theory.md); −1 when even
/// j = 0 fails, i.e. (1 − α)ⁿ > δ.
int AllowedExceedances(int n, double alpha, double delta);

/// The least α that n samples allow at confidence 1 − δ: (1 − α)ⁿ = δ, α = 1 − δ^(1/n).
double LeastAttainableAlpha(int n, double delta);

/// One-sided Clopper–Pearson upper confidence bound on a binomial proportion from k successes
/// in n trials at confidence 1 − δ: the p with P(Bin(n, p) ≤ k) = δ (1 when k = n).
double ClopperPearsonUpper(long k, long n, double delta);

/// The score of every sample: observed norm / its bound at the sample's ‖η̃‖ and stamp, the
/// maximum over the scalar bound and every channel of `profile` (the scalar only when it has none).
/// A zero bound gives 0 for a zero error and +∞ otherwise.
std::vector<double> CalibrationScores(const ErrorProfile& profile, const std::vector<ErrorSample>& samples);

/// r_(n−j): the (n−j)-th smallest of `scores` (1-based).
/// Throws std::invalid_argument unless 0 ≤ j < scores.size().
double OrderStatistic(std::vector<double> scores, int j);

/// max(1, r_(n−j)) (OrderStatistic), never below 1.
/// Throws std::invalid_argument unless 0 ≤ j < scores.size().
double CalibrationFactor(std::vector<double> scores, int j);

/// AllowedExceedances(n, α, δ), or an InputError naming errmodel.alpha and errmodel.delta and the
/// least α that n allows when it is −1 (checked before the composed map runs, and by
/// CalibrateErrorModel).
int RequireAttainable(int n, double alpha, double delta);

/// Calibrates `profile` on `held_out` (S2: never the samples the bound was fitted on) and
/// multiplies every s and l by the factor; sets profile->calibration and returns it
/// (measurements_per_run, vision_rate_hz and per_run_bound are left for the caller).
/// Throws InputError naming errmodel.alpha and errmodel.delta when (α, δ) is not attainable with
/// held_out.size() samples, RunError when the factor is infinite (a zero bound on a non-zero error).
ErrorCalibration CalibrateErrorModel(ErrorProfile* profile, const std::vector<ErrorSample>& held_out, double alpha,
                                     double delta);

/// min(1, N α): the probability bound on any of a run's N measurements exceeding (union bound).
double PerRunExceedanceBound(int measurements_per_run, double alpha);

/// error_model.json → "calibration" and back; the reader's InputError names the field under
/// `where` ("runs/x/error_model.json: calibration.factor: missing").
nlohmann::json ErrorCalibrationToJson(const ErrorCalibration& c);
ErrorCalibration ErrorCalibrationFromJson(const nlohmann::json& j, const std::string& where);

}  // namespace rcvs::errormodel
