// Verification of a funnel certificate (docs/theory.md § Verification, docs/verify.md): every
// matrix inequality on a dense time grid,
// γ and γ_e re-estimated by far denser sampling, and closed-loop Monte Carlo on the nonlinear
// attitude dynamics with perception errors drawn from the error model (random and worst-case
// directions) at a zero-order-hold control rate.
#pragma once

#include <array>
#include <cmath>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "funnel/gamma_iteration.h"
#include "funnel/terminal_bound.h"

namespace rcvs {
class Cluster;
}

namespace rcvs::verify {

struct ConditionCheck {
  std::string name;
  double worst = 0.0;    ///< worst value of the condition's margin (≥ −tol holds), see below
  double t_worst = 0.0;  ///< [s]
  double tolerance = 0.0;
  bool holds = false;
  /// false: reported, but not part of DenseCheckResult::holds — a proof that can fail where the
  /// sampled check of the same limit beside it holds (the field of view for every t), so that
  /// its failure turns that limit into a sampled statement instead of failing the certificate.
  bool required = true;
};

/// The certificate's conditions, in the order of DenseCheckResult::conditions (the state limits
/// follow them, StateLimitChecks).
/// All but kDecrease are proofs for every t (docs/theory.md § Rounding-safe definiteness): worst
/// is the proof's scaled margin (> 0 proved) or a row's exact lower bound (≥ 0), tolerance 0.
enum CertificateCondition : int {
  kDecrease,          ///< −λmax(M(t))/‖M(t)‖ on the dense grid (sampled, tolerance 1e-6)
  kStateBound,        ///< Q_bound − Q ≻ 0 at the nodes
  kLowerBound,        ///< Q − max(q_lo, μ)I ≻ 0 at the nodes (fixed gain: Q − μ(C_μᵀC_μ)⁻¹, "iss" Q)
  kControlBound,      ///< the control LMI at the nodes (LMI gain) or on its Bernstein coefficients
  kGainBound,         ///< the gain LMI at the nodes (0 for a fixed gain: data, not bounded)
  kMultiplierRows,    ///< the LP rows of the multipliers (exact lower bound of the smallest)
  kVertexDecrease,    ///< the decrease condition's vertex matrices (the proof for every t)
  kNumCertificateConditions
};

struct DenseCheckResult {
  std::vector<ConditionCheck> conditions;
  int points = 0;
  bool holds = false;
};

/// Proves every matrix condition of the certificate for every t with its rounding bounded (the
/// affine ones at the nodes, the fixed gain's control condition on its Bernstein coefficients,
/// the decrease condition on its vertex matrices) and the LP rows exactly, and samples −λmax of
/// the decrease matrix M(t) (relative to its norm) at `points_per_interval` + 1 points of every
/// interval.
DenseCheckResult DenseCertificateCheck(const funnel::FunnelProblem& problem, const funnel::QProblemSolution& sol,
                                       const std::vector<Mat6>& bound, const std::vector<Mat3>& R_max,
                                       int points_per_interval);

/// Names of the state-limit conditions in verify.json (docs/verify.md § State limits on E_Q(t)).
inline constexpr const char* kRateLimitCondition =
    "rate limit 1 - max_i(sup|omega_nom_i| + sqrt(Q_ww_ii))/omega_max on E_Q(t), every t";
inline constexpr const char* kFieldOfViewProvedCondition =
    "field of view: min over the image's border planes of the angle inside on E_Q(t) [deg], every t";
inline constexpr const char* kFieldOfViewCondition =
    "field of view -max(FOV constraint) on boundary points of E_Q(t) (sampled)";

/// A lower bound (Lemma B1, funnel/fov_border.h) on n·t_C, the sine of the angle by which the
/// target is inside border plane `plane` (camera::FovBorderPlanes), over a piece [t_a, t_b] of an
/// interval within one nominal row segment, for every t there and every state of E_Q(t)
/// (docs/theory.md § State limits for every t).
struct FovBorderBound {
  double t_a = 0.0, t_b = 0.0;  ///< [s]
  int plane = 0;                ///< camera::FovBorder::PlaneName
  double nominal = 0.0;         ///< n·t̄(t_r) − T: the nominal's own part
  double deviation = 0.0;       ///< f c + the remainder + the rounding pad: the funnel's part
  double margin() const { return nominal - deviation; }
  double margin_deg() const;    ///< asin(margin) in degrees (clamped to [−1, 1])
};
/// Every piece of every interval and every plane; `Q` the scaled node matrices of the first-order hold.
std::vector<FovBorderBound> FieldOfViewBorderBounds(const funnel::FunnelProblem& problem, const std::vector<Mat6>& Q);

/// The state limits on E_Q(t), appended to the dense check's conditions, in this order:
/// - the rate limit for every t: max over E_Q(t) of |ω̄ᵢ(t) + η_ω,i| ≤ ω_max on each row segment's
///   piece of an interval, with |ω̄ᵢ| bounded by its cubic's Bernstein control points and Q̃_ωω,ii
///   by its value at the piece's ends (margin relative to ω_max);
/// - the field of view for every t: the smallest FieldOfViewBorderBounds margin (degrees), required;
/// - the true nonlinear field of view (FovConstraint, the synthesis's model with
///   constraints.fov_margin_deg) on sampled boundary points of the attitude projection of E_Q(t)
///   at `points_per_interval` + 1 points of every interval, plus a local ascent from the worst
///   (margin −max, in the constraint's image-plane units): a sampled statement of the exact
///   constraint beside the proof (with a distorted lens the border box is inside it).
std::vector<ConditionCheck> StateLimitChecks(const funnel::FunnelProblem& problem, const funnel::QProblemSolution& sol,
                                             int points_per_interval);

struct GammaCheckResult {
  std::vector<double> gamma_used;     ///< the rigorous bound the decrease condition uses (provenance: recomputed)
  std::vector<double> gamma_sampled;  ///< sampled maximum on E_Q(t) with factor× the samples: a lower bound
  double min_margin = 0.0;            ///< min_j (γ_used − γ_sampled)/max(γ_used, tiny): < 0 would refute the bound
  double conservatism_median = 0.0;   ///< median_j γ_used/γ_sampled (≥ 1; how far the proof is from the samples)
  double conservatism_max = 0.0;      ///< max_j γ_used/γ_sampled
  double k_bar = 0.0;               ///< γ_e used
  double max_gain_scaled = 0.0;     ///< max_t ‖K̃(t)‖ on the dense grid
  bool holds = false;
  double seconds = 0.0;
};

GammaCheckResult RecheckGamma(const funnel::FunnelProblem& problem, const funnel::QProblemSolution& sol, int samples_per_interval,
                              int threads, std::uint64_t seed, int dense_points);

/// A Monte Carlo campaign.  The scenario's [verify] section holds the defaults (VerifyConfig);
/// FromConfig takes the model campaign's from it, and the vision campaign overrides its rate and
/// run count (pipeline/verify_stage.cc).
struct MonteCarloOptions {
  static MonteCarloOptions FromConfig(const VerifyConfig& vc, std::uint64_t seed, int threads);

  int runs = VerifyConfig{}.mc_runs;                              ///< [-]
  double boundary_fraction = VerifyConfig{}.boundary_fraction;    ///< [-] runs started on ∂E_Q(t0)
  double worst_case_fraction = VerifyConfig{}.worst_case_fraction;  ///< [-] runs with worst-case errors
  double control_rate_hz = VerifyConfig{}.control_rate_hz;        ///< [Hz] frame rate of the held loop
  int threads = 1;
  std::uint64_t seed = 1;
  int record_runs = 20;          ///< [-] runs whose trajectory is kept (evenly spaced over the run index, so
                                 ///<     boundary and interior starts are both represented); 0: none
  double record_rate_hz = 5.0;   ///< [Hz] sample rate of the kept trajectories (decimated control steps)
  /// Non-null with several ranks: RunModelMonteCarlo splits the runs over them (run r on rank
  /// r mod N, the same seeds) and gathers every run's record on rank 0, whose result is bitwise
  /// the one-process result (verify/internal/run_share.h); the other ranks' results are partial.
  /// RunVisionMonteCarlo splits each control step's frames over them in fixed groups and every
  /// rank gets every estimate, so every rank's result is the one-process result bit for bit.
  const Cluster* job = nullptr;
};

/// One sample of a kept Monte Carlo trajectory (mc_trajectories.csv).
struct McTrajectorySample {
  int run = 0;                  ///< [-] run index
  double t = 0.0;               ///< [s]
  Vec6 eta = Vec6::Zero();      ///< [-, rad/s] η = x − x̄(t) = [δσ_BN; δω_BN_B], physical units
  Vec3 u_B = Vec3::Zero();      ///< [N·m] torque command held over the control period containing t
  double V = 0.0;               ///< [-] η̃ᵀ Q̃(t)⁻¹ η̃ (≤ 1 inside the funnel)
  Vec3 omega_BN_B = Vec3::Zero();  ///< [rad/s] the true body rate ω̄(t) + δω
  double off_boresight_deg = 0.0;  ///< [deg] the target's angle off the boresight +x_B
};

/// The perception errors measured along the vision runs (the model campaign has none): ẽ = D (x̂ − x)
/// against the bound of the error model the funnel was synthesised with, ‖ẽ‖ ≤ s(t)‖η̃‖ + l(t).
struct PerceptionErrorStats {
  long measurements = 0;              ///< [-] images (one per run and control step)
  double max_error_scaled = 0.0;      ///< [-] max ‖D e‖
  double max_error_over_bound = 0.0;  ///< [-] max ‖D e‖ / (s(t)‖D η‖ + l(t)) (≤ 1: within the error model)
  double t_max_over_bound = 0.0;      ///< [s] where that maximum was
  int run_max_over_bound = -1;        ///< [-] and in which run
  double fraction_within_bound = 0.0; ///< [-] measurements with ‖D e‖ ≤ s‖D η‖ + l
  /// [-] measurements within the scalar bound and every channel's: the event whose probability
  /// the error model's calibration bounds (docs/theory.md § Calibrated error bound).
  long within_every_bound = 0;
  double attitude_error_median_deg = 0.0;  ///< [deg] angle of dcm(σ̂) dcm(σ)ᵀ
  double attitude_error_p95_deg = 0.0;
  double attitude_error_max_deg = 0.0;
  double rate_error_max_rad_s = 0.0;  ///< [rad/s] max ‖ω̂ − ω‖
  /// Per error channel c (roll, line of sight, rate; docs/theory.md § Per-channel error model):
  /// ‖P_c T ẽ‖ against the interval's s_c‖η̃‖ + l_c, T the interval's channel basis.
  std::array<double, 3> channel_fraction_within_bound{};
  std::array<double, 3> channel_max_error_over_bound{};
  double seconds = 0.0;               ///< [s] wall time spent in the measurement (rendering + CNN)
};

struct MonteCarloResult {
  std::string campaign = "model";
  int runs = 0;
  double control_rate_hz = 0.0;      ///< [Hz] zero-order-hold rate of the campaign
  double fraction_in_funnel = 0.0;
  double fraction_control_in_Rmax = 0.0;
  double worst_max_V = 0.0;          ///< max over runs of max_t V(η(t)) (≤ 1 inside)
  double worst_max_control = 0.0;    ///< max over runs, times and axes of ξ̃_i² / R̃_max,ii(t)
  double max_torque_Nm = 0.0;        ///< max over runs and axes of |u_i| (the torque limit)
  double max_rate_rad_s = 0.0;       ///< max over runs, steps and axes of |ω_i| (constraints.omega_max_rad_s)
  double max_off_boresight_deg = 0.0;  ///< max over runs and steps of the target's angle off the boresight
  double max_outside_fov_s = 0.0;    ///< [s] max over runs of the time outside the image's border planes (camera::FovBorderPlanes)
  int runs_outside_fov = 0;          ///< runs that spent any time there
  Vec3 max_rate_axis_rad_s = Vec3::Zero();  ///< [rad/s] per body axis, max over runs and steps of |ω_i|
  int runs_above_rate_limit = 0;     ///< runs with |ω_i| > constraints.omega_max_rad_s at some step (a failure)
  double max_fov_constraint = -INFINITY;  ///< max over runs and steps of FovConstraint (≤ 0: in the field of view)
  int runs_leaving_fov = 0;          ///< runs with FovConstraint > 0 at some step (the synthesis's model; a failure)
  bool certified_law = true;         ///< false for the uncertified baseline (vision_baseline)
  double terminal_error_median_deg = 0.0;
  double terminal_error_p95_deg = 0.0;
  double terminal_error_max_deg = 0.0;
  double seconds = 0.0;
  std::vector<std::string> failures;  ///< first few failing runs, described
  std::vector<McTrajectorySample> trajectories;  ///< the kept runs (MonteCarloOptions::record_runs), by run then t
  PerceptionErrorStats perception;   ///< vision campaign only (measurements = 0 otherwise)
  /// Per run, in run order (not written to verify.json as a campaign's field):
  /// whether it stayed in the funnel, the control ellipsoid, the torque, rate and field-of-view limits;
  std::vector<bool> run_contained;
  /// vision campaigns: its score, the largest over its frames of ‖D e‖/(s‖D η‖ + l)/m_scalar and,
  /// per channel, ‖P_c T D e‖ over the channel's margined bound (funnel::MarginedChannelBounds;
  /// s_c‖D η‖ + l_c with every margin 1) (+∞ for a non-finite estimate; docs/theory.md
  /// § Per-flight statement, "Margins by bound").
  std::vector<double> run_scores;
  /// vision campaigns: per run, each bound's part of the score (max over frames of ratio_b / m_b),
  /// in the order of SynthesisConfig::BoundMargins; run_scores is their maximum.
  std::vector<std::array<double, 4>> run_bound_scores;
};

/// Closed loop u = ū(t) + K(t)(η + e) on Eq. 57, errors ‖D e‖ = s(t)‖D η‖ + l(t) (on the bound)
/// in random or worst-case (maximising V̇) directions, resampled every control step.
MonteCarloResult RunModelMonteCarlo(const funnel::FunnelProblem& problem, const funnel::QProblemSolution& sol,
                                    const std::vector<Mat3>& R_max, const MonteCarloOptions& opt);

/// mc_trajectories.csv (docs/verify.md): header
/// `campaign,run,t,eta_1..eta_6,u_B_1..u_B_3,V,omega_BN_B_1..omega_BN_B_3,off_boresight_deg`, then one
/// row per kept sample of every campaign; numbers full precision.
std::string McTrajectoriesToCsv(const std::vector<MonteCarloResult>& campaigns);
/// mc_trajectories.csv read back: one result per campaign in the order of its first row, with its
/// `campaign` and `trajectories` (every column type-checked); files written before the state-limit
/// columns (the first 13 columns alone) read with ω and the off-boresight angle 0.  InputError
/// "<source>:<line>: ..." naming the field of a malformed row.
std::vector<MonteCarloResult> McTrajectoriesFromCsv(const std::string& text, const std::string& source);

struct CalibrationInLoopRecord;
struct SampledDataRecord;

/// verify.json → monte_carlo.vision.perception_error.calibration (verify/verify_record.h): the
/// error model's calibrated statement (α, δ, n, N α) beside the vision campaign's measured
/// exceedance k/N (a measurement above the scalar bound or any channel's) and its one-sided
/// Clopper–Pearson (1 − δ) upper bound.  A statement, not a certificate condition (docs/verify.md).
CalibrationInLoopRecord CompareCalibrationInLoop(const errormodel::ErrorCalibration& cal, const MonteCarloResult& vision);
/// The one line `rcvs verify` prints for it.
std::string CalibrationInLoopLine(const errormodel::ErrorCalibration& cal, const MonteCarloResult& vision);

/// verify.json → sampled_data: the measurement periods of the proof and of the campaigns, the
/// hold's largest c1 and, for a fixed gain, how far the hold widens each channel's s and l.
SampledDataRecord SampledDataOf(const funnel::FunnelProblem& problem, const funnel::QProblemSolution& sol,
                                const VerifyConfig& vc);

}  // namespace rcvs::verify
