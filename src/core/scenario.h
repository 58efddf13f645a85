// The scenario: every physical and numerical setting of a run (docs/scenario.md), read from TOML.
//
// A scenario file only needs the fields it changes; every other field takes the built-in
// default (DefaultScenario()).  ParseScenario validates as it reads: a wrong type, a value out
// of range, NaN/inf, an unknown key (with a "did you mean" suggestion), a non-positive-definite
// inertia or an inconsistent combination raises InputError with one line naming the field.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "core/enum_names.h"
#include "core/types.h"

namespace rcvs {

// The scenario's choices, parsed once into these enums (core/enum_names.h: each spelling is in its
// table only).  A choice that may be left to the pipeline ("auto") is a std::optional of its enum,
// nullopt meaning "auto".

/// Truth dynamics of the verification campaigns (orbit.truth_model).
enum class TruthModel { kHcw, kTwoBody };
template <>
struct EnumNames<TruthModel> {
  static constexpr std::array<std::pair<TruthModel, const char*>, 2> kTable = {
      {{TruthModel::kHcw, "hcw"}, {TruthModel::kTwoBody, "two-body"}}};
};

/// How s(t), l(t) are fitted to the S1 errors (errmodel.method; docs/errormodel.md).
enum class ErrorModelMethod { kLipschitz, kEnvelope };
template <>
struct EnumNames<ErrorModelMethod> {
  static constexpr std::array<std::pair<ErrorModelMethod, const char*>, 2> kTable = {
      {{ErrorModelMethod::kEnvelope, "envelope"}, {ErrorModelMethod::kLipschitz, "lipschitz"}}};
};

/// The SDP backend (synthesis.solver; docs/sdp.md).
enum class SdpBackendKind { kSdpa, kDsdp };
template <>
struct EnumNames<SdpBackendKind> {
  static constexpr std::array<std::pair<SdpBackendKind, const char*>, 2> kTable = {
      {{SdpBackendKind::kSdpa, "sdpa"}, {SdpBackendKind::kDsdp, "dsdp"}}};
};

/// Where the funnel's perception error profile comes from (synthesis.error_model; "auto": the
/// learned error_model.json of the run directory when it exists, else the synthetic profile).
enum class ErrorModelSource { kLearned, kSynthetic };
template <>
struct EnumNames<ErrorModelSource> {
  static constexpr std::array<std::pair<ErrorModelSource, const char*>, 2> kTable = {
      {{ErrorModelSource::kSynthetic, "synthetic"}, {ErrorModelSource::kLearned, "learned"}}};
};

/// Channel of the model nonlinearity g̃ in the S-procedure (synthesis.nonlinearity_channel;
/// docs/theory.md § Nonlinearity channels).
enum class NonlinearityChannel { kPaper, kDirect };
template <>
struct EnumNames<NonlinearityChannel> {
  static constexpr std::array<std::pair<NonlinearityChannel, const char*>, 2> kTable = {
      {{NonlinearityChannel::kPaper, "paper"}, {NonlinearityChannel::kDirect, "direct"}}};
};

/// The form of the Q-problem's decrease condition (synthesis.formulation; docs/theory.md
/// § Bounded-disturbance form): kIss (the perception offsets and the interpolation defect are
/// bounded disturbances paid from an offset budget α on ∂E_Q, no μ-region) or kPaper (the
/// paper's form: the offsets as a sector bound outside the μ-ball, Q ⪰ μI).
enum class Formulation { kIss, kPaper };
template <>
struct EnumNames<Formulation> {
  static constexpr std::array<std::pair<Formulation, const char*>, 2> kTable = {
      {{Formulation::kIss, "iss"}, {Formulation::kPaper, "paper"}}};
};

/// Where the feedback gain of the funnel comes from (synthesis.gain_schedule; docs/theory.md
/// § Fixed-gain funnel).
enum class GainSource { kLmi, kTracking };
template <>
struct EnumNames<GainSource> {
  static constexpr std::array<std::pair<GainSource, const char*>, 2> kTable = {
      {{GainSource::kLmi, "lmi"}, {GainSource::kTracking, "tracking"}}};
};

/// Whether the synthesis may change its design freedoms when the torque budget binds
/// (synthesis.design; docs/funnel.md § Design search).
enum class DesignMode { kAuto, kFixed };
template <>
struct EnumNames<DesignMode> {
  static constexpr std::array<std::pair<DesignMode, const char*>, 2> kTable = {
      {{DesignMode::kAuto, "auto"}, {DesignMode::kFixed, "fixed"}}};
};

/// D0, where the calibration flights start (verify.flight_start; docs/verify.md § Per-flight
/// calibration): uniform in the volume of E_Q(t0), or on its boundary ∂E_Q(t0).
enum class FlightStart { kUniform, kBoundary };
template <>
struct EnumNames<FlightStart> {
  static constexpr std::array<std::pair<FlightStart, const char*>, 2> kTable = {
      {{FlightStart::kUniform, "uniform"}, {FlightStart::kBoundary, "boundary"}}};
};

/// The name of an optional choice: "auto" for nullopt.
template <class E>
std::string_view ChoiceName(const std::optional<E>& c) {
  return c ? EnumName(*c) : std::string_view("auto");
}
/// "auto" → nullopt, a name of E → that value; InputError naming `field` and the allowed values otherwise.
template <class E>
std::optional<E> ParseChoice(std::string_view text, const std::string& field) {
  if (text == "auto") return std::nullopt;
  if (auto v = TryParseEnum<E>(text)) return v;
  throw InputError(field + ": '" + std::string(text) + "' is not one of \"auto\", " + EnumChoicesText<E>());
}

struct OrbitConfig {
  double mu_m3_s2 = 3.986004418e14;     ///< [m^3/s^2] Earth's gravitational parameter
  double earth_radius_m = 6378137.0;    ///< [m] Earth's equatorial radius
  double altitude_m = 500e3;            ///< [m] altitude of the target's circular orbit
  double inclination_deg = 51.6;        ///< [deg] target orbit inclination
  double raan_deg = 0.0;                ///< [deg] right ascension of the ascending node
  double arg_latitude_deg = 0.0;        ///< [deg] target's argument of latitude at t = 0
  TruthModel truth_model = TruthModel::kHcw;  ///< verification truth dynamics
  bool j2 = false;                      ///< add J2 to the two-body truth model
  double j2_coefficient = 1.08262668e-3;  ///< [-] Earth's J2

  double SemiMajorAxis() const { return earth_radius_m + altitude_m; }  ///< [m]
  double MeanMotion() const;                                            ///< [rad/s] n = √(μ/a³)
};

/// Passive closed HCW relative orbit in phase–magnitude form (docs/frames.md, corrected Eq. 58):
/// x = ρx sin(nt+αx), y = ρy + 2ρx cos(nt+αx), z = ρz sin(nt+αz).
struct RelativeOrbitConfig {
  double rho_x_m = 15.0;     ///< [m] radial amplitude
  double rho_y_m = 0.0;      ///< [m] along-track offset of the ellipse centre
  double rho_z_m = 15.0;     ///< [m] cross-track amplitude
  double alpha_x_deg = 0.0;  ///< [deg] in-plane phase at t = 0
  double alpha_z_deg = 0.0;  ///< [deg] cross-track phase at t = 0
};

struct TargetConfig {
  Vec3 sigma_TH = Vec3::Zero();  ///< [-] MRP of the target body relative to the Hill frame (fixed)
  /// Mesh file of the target (OBJ, glTF 2.0, STL, PLY; docs/rendering.md); "" = the procedural
  /// satellite.  LoadScenario makes a relative path relative to the scenario file's directory.
  std::string mesh;
  double mesh_scale_m = 1.0;          ///< [m] metres per mesh-file unit
  Vec3 mesh_sigma_TM = Vec3::Zero();  ///< [-] MRP of the target body frame T relative to the mesh frame M
  Vec3 mesh_r_MT_T_m = Vec3::Zero();  ///< [m] mesh-frame origin M relative to T, T components
};

struct EgoConfig {
  Mat3 inertia_kg_m2 = Mat3::Identity() * 900.0;  ///< [kg·m²] ego inertia J in body axes
};

/// Pinhole camera with optional intrinsics and Brown–Conrady distortion (docs/rendering.md (P1)–(P3)).
struct CameraConfig {
  double fov_deg = 40.0;  ///< [deg] full horizontal field of view (used when fx_px = 0)
  int width_px = 128;     ///< [px] image width
  int height_px = 128;    ///< [px] image height
  double fx_px = 0.0;     ///< [px] focal length along columns; 0: fx = fy = (W/2)/tan(fov/2), (cx, cy) = (W/2, H/2)
  double fy_px = 0.0;     ///< [px] focal length along rows (set with fx_px)
  double cx_px = 0.0;     ///< [px] principal point column (set with fx_px)
  double cy_px = 0.0;     ///< [px] principal point row (set with fx_px)
  double k1 = 0.0, k2 = 0.0, k3 = 0.0;  ///< [-] radial distortion coefficients
  double p1 = 0.0, p2 = 0.0;            ///< [-] tangential distortion coefficients

  bool HasIntrinsics() const { return fx_px > 0.0; }
  /// [px] the intrinsics in use: the fields when set, else those of the fov_deg pinhole.
  double Fx() const;
  double Fy() const;
  double Cx() const;
  double Cy() const;
  /// [deg] smallest angle from the boresight to the image border along the image axes of the
  /// undistorted pinhole; exactly fov_deg / 2 for the square fov_deg camera.
  double MinHalfFovDeg() const;
};

/// [px] focal length of the fov_deg pinhole, f = (W/2) / tan(fov/2) (docs/rendering.md (P1)):
/// the one formula behind CameraConfig::Fx and camera::PinholeCamera.
double FovFocalPx(double fov_deg, int width_px);

/// The checks every camera passes before it is used, by the scenario and by the camera model
/// (camera::PinholeCamera::Validate): a field of view in (0°, 179°) and an image of 1 to 8192
/// pixels a side, the intrinsics all or none, the principal point inside the image and a lens
/// model that maps the whole image one-to-one (docs/rendering.md § Camera model).  The message
/// names the field ("camera.k1: ...").
[[nodiscard]] std::optional<std::string> ValidateCamera(const CameraConfig& c);

struct HorizonConfig {
  double duration_s = 50.0;          ///< [s] horizon T = tf − t0 (t0 = 0)
  int nodes = 26;                    ///< [-] funnel time nodes (first-order hold between them)
  double output_step_s = 0.1;        ///< [s] row spacing of nominal.csv
  double integration_step_s = 0.01;  ///< [s] RK4 step of the nominal simulation
};

struct ConstraintsConfig {
  double u_max_Nm = 2.0;           ///< [N·m] torque limit per body axis |u_i| ≤ u_max
  double omega_max_rad_s = 0.02;   ///< [rad/s] rate limit per body axis |ω_i| ≤ ω_max
  double fov_margin_deg = 4.0;     ///< [deg] target kept this far inside the half field of view
};

struct InitialConfig {
  double pointing_error_deg = 8.0;      ///< [deg] angle between boresight and target at t = 0
  double offset_direction_deg = 30.0;   ///< [deg] direction of that offset (0 = +y_P, 90 = +z_P)
  Vec3 omega_BR_B_rad_s = Vec3::Zero();  ///< [rad/s] initial rate relative to the reference
};

struct GuidanceConfig {
  double slew_time_s = 30.0;  ///< [s] duration of the shaped (septic) slew onto the target
  /// [-] the nominal's peak torque is kept at or below this fraction of constraints.u_max_Nm by
  /// lengthening the slew, so that the feedback keeps the rest (docs/nominal.md § Torque budget).
  double nominal_torque_share = 0.6;
  /// [-] the longest slew that re-plan may choose, as a fraction of horizon.duration_s.
  double slew_time_max_fraction = 0.8;
  Vec3 roll_reference_H = Vec3(0.0, 0.0, 1.0);  ///< [-] body y is kept ⟂ to this Hill axis
  double settle_tolerance_deg = 0.05;  ///< [deg] acceptance: final pointing error below this
};

/// Nominal MRP tracking law (Schaub & Junkins, Analytical Mechanics of Space Systems, §8.4):
/// u = −K σ_BR − P ω_BR + J(ω̇_RN − ω_BN × ω_RN) + ω_BN × J ω_BN, clipped to ±u_max.
struct ControllerConfig {
  double K_Nm = 36.0;    ///< [N·m] attitude (MRP) gain
  double P_Nms = 180.0;  ///< [N·m·s] rate gain
};

/// The camera simulator (docs/rendering.md): sun, samples per pixel, sensor and materials.  Used
/// by the dataset, the report and vision in the loop.
struct RenderConfig {
  /// [-] direction towards the sun, N components (normalised on use).  Default: 32° from the line
  /// of sight behind the ego at t = 0 of the default orbit, so the camera sees the lit side.
  Vec3 sun_direction_N = Vec3(0.3491, 0.2140, 0.9123);
  int samples_per_pixel = 4;        ///< [-] stratified anti-aliasing samples (a square: 1, 4, 9, ...)
  double exposure = 1.0;            ///< [-] 1: a white Lambertian surface facing the sun reaches full scale
  double full_well_e = 20000.0;     ///< [e⁻] electrons at full scale (shot noise)
  double read_noise_e = 20.0;       ///< [e⁻] Gaussian read noise
  bool noise = true;                ///< sensor noise on
  bool earth = true;                ///< draw the Earth (and its eclipse)
  double earth_albedo_scale = 1.0;  ///< [-] Earth texture value × scale = reflectance
  Vec3 foil_albedo = Vec3(0.75, 0.55, 0.20);  ///< [-] RGB diffuse reflectance of the bus foil
  double cell_specular = 0.6;       ///< [-] Blinn–Phong k_s of the solar cells
  double cell_shininess = 80.0;     ///< [-] Blinn–Phong exponent of the solar cells
  double exposure_time_s = 0.0;     ///< [s] motion blur from the body rate over this exposure; 0: off
  bool stars = false;               ///< draw the star background (generated bright-star list)
  double star_magnitude_limit = 6.0;  ///< [mag] faintest star drawn
  double star_gain = 1.0;           ///< [-] star flux × gain (1: physical flux relative to the sun)
  bool earth_limb_glow = false;     ///< add the Earth's atmospheric limb glow
};

/// Image sets S0, S1, S2 (perturbations of the scaled η̃ = Dη: S0 uniform in a ball, S1 and S2
/// with radii uniform on [0, r]; docs/dataset.md).
struct DatasetConfig {
  int s0_stamps = 201;            ///< [-] S0 (training) time stamps, evenly over [0, T]
  int s0_per_stamp = 20;          ///< [-] S0 images per stamp: one on the nominal, the rest perturbed
  double s0_radius_factor = 1.25; ///< [-] S0 perturbations fill ‖η̃‖ ≤ factor · r (train a little beyond B_r)
  int stamps = 51;                ///< [-] error-model time stamps of S1 and S2, evenly over [0, T]
  int s1_per_stamp = 100;         ///< [-] S1 attitude deviations per stamp (plus one image on the nominal)
  int s2_per_stamp = 20;          ///< [-] S2 held-out samples per stamp, uniform in B_r (full 6-D η̃)
};

/// CNN training (stage train, docs/perception.md).
struct TrainConfig {
  int epochs = 30;                ///< [-] maximum epochs (cosine learning-rate schedule over them)
  int batch = 32;                 ///< [-] images per optimiser step
  double learning_rate = 2e-3;    ///< [-] initial Adam step size
  double val_fraction = 0.1;      ///< [-] fraction of S0 held out for validation / early stopping
  int patience = 8;               ///< [-] early stopping: epochs without a better validation loss
  int threads = 2;                ///< [-] workers computing the gradient shards (the weights do not depend on it)
  int shards = 2;                 ///< [-] gradient shards per batch, summed in a fixed order (the weights depend on it)
  bool portable_kernels = true;   ///< pin LibTorch's and OpenBLAS's CPU kernels to AVX2 (docs/perception.md § Reproducibility)
  double max_minutes = 9.0;       ///< [min] stop after the epoch that crosses this wall time
};

/// The rate gyro of the composed perception map (docs/perception.md): ω̂ = ω + b + n.
struct GyroConfig {
  double bias_max_rad_s = 2e-5;     ///< [rad/s] |b_i| ≤ bias_max (b uniform per measurement set)
  double noise_sigma_rad_s = 1e-5;  ///< [rad/s] σ_g of the white noise, truncated at 3 σ_g
};

/// The learned error model (stage errmodel, docs/errormodel.md).
struct ErrmodelConfig {
  /// kEnvelope: the tightest affine bound on S1; kLipschitz: the paper's slopes, Sect. II.B.
  ErrorModelMethod method = ErrorModelMethod::kEnvelope;
  double slope_safety = 1.2;     ///< [-] safety factor on s(t) (and on l(t) for "envelope")
  double envelope_weight = 0.5;  ///< [-] "envelope": minimise s·w·r + l, the bound at ‖η̃‖ = w·r
  double min_coverage = 0.99;    ///< [-] acceptance: fraction of S2 covered by ‖e‖ ≤ s‖η‖ + l (before calibration)
  double alpha = 0.01;           ///< [-] calibration: per-measurement exceedance probability α (docs/theory.md § Calibrated error bound)
  double delta = 0.01;           ///< [-] calibration: the statement holds with probability ≥ 1 − δ over the S2 draw
};

/// The documented diagonal scaling of η (docs/theory.md § Coordinates and scaling): every norm of
/// η and e — in the dataset's perturbations, the error model and the LMIs — is taken in η̃ = D η,
/// D = diag(1/σ_s·I, 1/ω_s·I).  Its own section so that the dataset and error model do not depend
/// on synthesis settings.
struct ScalingConfig {
  double sigma_scale = 0.05;            ///< [-] σ_s: MRP deviation that counts as 1 in the scaled norm (≈ 11.5°)
  double omega_scale_rad_s = 0.01;      ///< [rad/s] ω_s
  double safe_set_radius = 0.8;         ///< [-] r: perception safe set ‖D η‖ ≤ r (Theorem 6)
};

/// Funnel synthesis (docs/theory.md): constants of the corrected LMIs, the γ-iteration.
/// All norms of η and e are taken in the scaled coordinates η̃ = D η, D = diag(1/σ_s·I, 1/ω_s·I).
struct SynthesisConfig {
  double decay_rate_per_s = 0.002;      ///< [1/s] λ_V: V̇ ≤ −λ_V V on ∂E_Q (iss) or outside the μ-region (paper) (docs/theory.md item 6)
  double eps = 0.0;                     ///< [-] ε of ‖e‖² ≤ (1+ε)s²‖η‖² + (1+1/ε)l² (docs/theory.md item 1); 0: per interval
  /// The decrease condition's form (docs/theory.md § Bounded-disturbance form).
  Formulation formulation = Formulation::kIss;
  double mu = 0.1;                      ///< [-] μ: ultimate-bound region ‖η̃‖² < μ (formulation "paper"; docs/theory.md item 3)
  bool mu_search = true;                ///< search μ·2^k, k = −3..3, keep the largest funnel
  /// [1/s] α: the offset budget of formulation "iss" (the perception offsets and the
  /// interpolation defect are paid from α V on ∂E_Q; docs/theory.md § Bounded-disturbance form).
  double offset_budget_per_s = 0.01;
  bool offset_budget_search = true;     ///< search α·2^k, k = −2..2, keep the largest funnel
  /// [-] c_design ≥ 1: the funnel is synthesised and verified with every perception bound (s, l,
  /// each channel's s_c, l_c) multiplied by this factor, so the exported funnel's robustness
  /// margin is at least c_design (docs/theory.md § Robustness margin).  1.11: a margin designed in
  /// (the exported funnel's robustness margin > 1.1), docs/theory.md § Bounded-disturbance form.
  double error_margin = 1.11;
  /// [-] m_b ≥ 1: each bound's own design factor on top of error_margin — the scalar bound
  /// (s, l) and each channel's (s_c, l_c) — so that one channel the flights exceed can carry a
  /// margin without the others paying for it (docs/theory.md § Per-flight statement, "Margins by
  /// bound").  The funnel proves the scalar bound × error_margin × m_scalar and each channel's
  /// stamp bound × error_margin × m_c (before the basis rotation mixes the channels:
  /// funnel::MarginedChannelBounds); a flight's score is against those bounds.  design_flights > 0
  /// raises them from pilot flights.
  double margin_scalar = 1.0;
  double margin_roll = 1.0;
  double margin_line_of_sight = 1.0;
  double margin_rate = 1.0;
  /// [-] design flights: pilot closed-loop flights with the camera and the CNN in the loop
  /// (verify's vision loop and rate, their own seed) flown on each synthesised funnel; a bound
  /// whose worst pilot ratio × design_flight_headroom exceeds its margin gets that margin and the
  /// funnel is re-synthesised (at most design_flight_rounds times; docs/funnel.md § Margins from
  /// design flights).  0: none.
  int design_flights = 0;
  double design_flight_headroom = 1.1;  ///< [-] the pilot's worst ratio × this is the margin asked for
  int design_flight_rounds = 2;         ///< [-] re-syntheses the design flights may ask for
  double design_max_margin = 2.0;       ///< [-] the largest m_b the design flights may choose
  /// The margins in the order of verify's scores: the scalar bound, then the channels
  /// (errormodel::ErrorChannel: roll, line of sight, rate).
  std::array<double, 4> BoundMargins() const { return {margin_scalar, margin_roll, margin_line_of_sight, margin_rate}; }
  /// [-] f ∈ (0, 1]: the exported funnel minimises the first-order term of the certified terminal
  /// pointing bound among the funnels whose entry volume (det Q̃(t0))^(1/6) is at least f times
  /// the largest (the same bound, γ and constraints; docs/theory.md § Bounded-disturbance form,
  /// "Funnels that shrink"); 1: the largest-entry funnel itself.
  double entry_fraction = 0.8;
  /// [-] entry_fraction < 1: rounds that re-prove γ on a bound between the tightened funnel and
  /// the previous bound and tighten the exit again (docs/theory.md § Bounded-disturbance form).
  int exit_refinements = 2;
  double gain_bound = 0.5;              ///< [-] k̄: ‖K̃‖ ≤ k̄ in scaled coordinates, γ_e = k̄ (docs/theory.md item 8)
  double kappa_tol = 0.5;               ///< [-] fill-ratio tolerance of Algorithm 1
  double contraction = 0.8;             ///< [-] ζ: Q_max ← ζ Q_max when not converged (docs/theory.md item 5)
  int max_iterations = 10;              ///< [-] γ-iteration limit
  int samples_per_interval = 2000;      ///< [-] N_s: M-problem samples per interval (a lower bound of γ, reported)
  double q_lo_fraction = 0.15;          ///< [-] Q ⪰ q_lo I with q_lo = fraction·λmin(bound) (docs/theory.md item 2)
  double multiplier_max = 100.0;        ///< [-] bound on τ̃, τ̃_e, α̃, λ̃ (docs/theory.md § Invariance)
  SdpBackendKind solver = SdpBackendKind::kSdpa;  ///< the SDP backend
  std::optional<ErrorModelSource> error_model;     ///< nullopt ("auto"): learned if error_model.json exists
  /// Channel of the model nonlinearity g̃ in the S-procedure (docs/theory.md § Nonlinearity
  /// channels): kPaper (the structured E 6×12, F 12×6 of the paper's §IV), kDirect
  /// (E = F = I₆: ‖g̃‖ ≤ γ‖η̃‖), or nullopt ("auto": both; the larger certified funnel is kept).
  std::optional<NonlinearityChannel> nonlinearity_channel;
  /// [deg] exit constraint: every state of E_Q(tf) points within this angle of the target (the
  /// certified bound of docs/theory.md § Certified terminal pointing bound); 0: no constraint.
  double terminal_pointing_deg = 0.0;
  /// Where the feedback gain comes from (docs/theory.md § Fixed-gain funnel): kLmi (K = Y Q⁻¹
  /// synthesised with the funnel, ‖K̃‖ ≤ k̄, scalar error bound), kTracking (K(t) = the
  /// linearisation of the nominal tracking law of [controller] at the nominal, first-order hold
  /// between nodes, certified with the per-channel error bound), or nullopt ("auto": kTracking,
  /// and kLmi when kTracking does not converge).
  std::optional<GainSource> gain_schedule;
  /// The fixed gain's law: the MRP tracking law of [controller]'s form with K = 4 ω_n² J̄ and
  /// P = 2 ζ ω_n J̄, J̄ = trace(J)/3, so that the bandwidth, not the gains, carries over between
  /// spacecraft (docs/theory.md § Fixed-gain funnel).
  double tracking_bandwidth_rad_s = 0.12;
  /// The roll about the boresight (+x_B torque row) has its own bandwidth: the CNN's roll error is
  /// ~10× its line-of-sight error, and a softer roll loop lets the pointing axes be stiffer.
  double tracking_roll_bandwidth_rad_s = 0.04;
  double tracking_damping = 1.0;
  /// [s] h: the longest time between two camera frames the certificate covers (frames at every
  /// node time).  The law is u(t) = ū(t) + K(t) ŷ(t) with ŷ the frame's measurement propagated
  /// by the certificate's linear closed loop until the next frame (docs/theory.md § Sampled-data
  /// feedback).  0: continuous-time feedback.  Default: the camera's 5 Hz.
  double control_period_s = 0.2;
  /// kAuto: when the synthesis fails on the torque budget (the control bound binds, or the
  /// error's torque alone exceeds the room), search the design freedoms below in their declared
  /// ranges and keep the certified design (docs/funnel.md § Design search); kFixed: the
  /// settings as given.
  DesignMode design = DesignMode::kAuto;
  /// [-] the search may lower tracking_bandwidth_rad_s and tracking_roll_bandwidth_rad_s together
  /// down to this fraction of their values.
  double design_min_bandwidth_fraction = 0.4;
  /// [-] syntheses the search may run after the first.
  int design_max_syntheses = 4;
};

/// The synthetic perception-error profile used until a learned error model exists:
/// s(t) = s0 (ρ(t)/ρ_ref)^p, l(t) = l0 (ρ(t)/ρ_ref)^p, with ρ the range to the target.
struct SyntheticErrorConfig {
  double s0 = 0.1;           ///< [-] slope bound at the reference range
  double l0 = 0.02;          ///< [-] offset bound at the reference range (scaled units)
  double range_ref_m = 30.0; ///< [m] ρ_ref
  double range_exponent = 1.0;  ///< [-] p: errors grow with range
};

/// Verification (docs/verify.md).
struct VerifyConfig {
  int dense_points_per_interval = 20;  ///< [-] grid for the a-posteriori LMI check
  int gamma_sample_factor = 10;        ///< [-] γ re-estimated with this many times N_s
  int mc_runs = 1000;                  ///< [-] Monte Carlo runs with errors from the error model
  double boundary_fraction = 0.5;      ///< [-] fraction of runs started on ∂E_Q(t0)
  double control_rate_hz = 5.0;        ///< [Hz] frame rate of the model-error closed loop (≥ 1/synthesis.control_period_s)
  double worst_case_fraction = 0.5;    ///< [-] fraction of runs with worst-case error directions
  int vision_runs = 50;                ///< [-] vision-in-the-loop runs (rendered image → CNN → u); 0: none
  double vision_rate_hz = 5.0;         ///< [Hz] camera frame rate of the vision runs (≥ 1/synthesis.control_period_s)
  bool vision_baseline = true;         ///< also fly the uncertified nominal tracking law on the CNN + gyro estimate
  /// The per-flight calibration (docs/theory.md § Per-flight statement): M closed-loop flights
  /// with the CNN in the loop, scored by their worst frame; with the vision runs only.
  /// [-] M; 0 (the default, docs/verify.md § Per-flight calibration says why): no per-flight
  /// statement; 459 is the least for α = δ = 0.01.
  int flight_runs = 0;
  double flight_alpha = 0.01;          ///< [-] α_run: a flight leaves the statement with probability ≤ α_run
  double flight_delta = 0.01;          ///< [-] 1 − δ: the confidence over the calibration flights
  FlightStart flight_start = FlightStart::kUniform;  ///< D0 on E_Q(t0)
};

/// What the flying spacecraft may differ by from the model the funnel is proved for, each a
/// bounded term of the proof (docs/theory.md § The real world in the proof; the defaults and why:
/// docs/funnel.md § The real world).
struct UncertaintyConfig {
  /// [-] f < 1: the true inertia J is any symmetric matrix with (1 − f)J̄ ⪯ J ⪯ (1 + f)J̄, J̄ =
  /// ego.inertia_kg_m2, i.e. J = J̄^½(I + Δ̂)J̄^½ with ‖Δ̂‖₂ ≤ f (each principal moment within ±f
  /// of its own value; products of inertia up to f√(J_ii J_jj); docs/theory.md § The real world).
  double inertia_fraction = 0.0;
  bool gravity_gradient = true;      ///< bound the gravity-gradient torque of the orbit on the inertia set
  double torque_residual_Nm = 1e-4;  ///< [N·m] ‖τ_res‖ ≤ this: every other environmental torque
  double actuator_scale = 0.0;       ///< [-] |s_i| ≤ this: the wheels apply (1 + s_i)u_i + b_i
  double actuator_bias_Nm = 1e-4;    ///< [N·m] |b_i| ≤ this
  double latency_s = 0.02;           ///< [s] τ̄: from a frame's exposure to the torque it commands
  int dropped_frames = 0;            ///< [-] k: up to k consecutive frames may be lost

  /// [s] the oldest measurement the law may still be applying: (k + 1) h + τ̄ (h the frame period).
  double MeasurementAge(double h) const { return (dropped_frames + 1) * h + latency_s; }
  /// Whether a frame is no longer guaranteed at every node time, on time.
  bool LateOrLostFrames() const { return latency_s > 0.0 || dropped_frames > 0; }
  /// The exact model: every bound 0, no gravity gradient (a funnel proved before [uncertainty]).
  static UncertaintyConfig None() { return {0.0, false, 0.0, 0.0, 0.0, 0.0, 0}; }
};

struct SeedsConfig {
  std::int64_t base = 1;  ///< [-] base seed; every stage derives its own stream from it
};

struct Scenario {
  OrbitConfig orbit;
  RelativeOrbitConfig relative_orbit;
  TargetConfig target;
  EgoConfig ego;
  CameraConfig camera;
  HorizonConfig horizon;
  ConstraintsConfig constraints;
  InitialConfig initial;
  GuidanceConfig guidance;
  ControllerConfig controller;
  RenderConfig render;
  DatasetConfig dataset;
  TrainConfig train;
  GyroConfig gyro;
  ErrmodelConfig errmodel;
  ScalingConfig scaling;
  SynthesisConfig synthesis;
  SyntheticErrorConfig synthetic_error;
  VerifyConfig verify;
  UncertaintyConfig uncertainty;
  SeedsConfig seeds;

  /// Cross-field checks (the per-field ranges are checked while parsing).  Returns the one-line
  /// message of the first violation, naming the field, or nullopt.
  [[nodiscard]] std::optional<std::string> Validate() const;
};

/// The built-in default scenario.
Scenario DefaultScenario();

/// Parses TOML text; `source` names it in messages ("<file>:<line>:<col>: field: problem").
/// Throws InputError.
Scenario ParseScenario(const std::string& toml_text, const std::string& source = "scenario");

/// As ParseScenario, but the fields the text does not set keep their values in `base`.
Scenario ParseScenarioOver(const Scenario& base, const std::string& toml_text, const std::string& source);

/// `base` with fields replaced: each override is ("section.key", TOML value text), e.g.
/// {"camera.fov_deg", "30"} or {"synthesis.solver", "\"dsdp\""}; validated as a file would be
/// (InputError naming `source` and the field).  Used by `rcvs sweep` and the Python module.
Scenario WithOverrides(const Scenario& base, const std::vector<std::pair<std::string, std::string>>& overrides,
                       const std::string& source = "override");

/// Reads and parses a file; a missing or unreadable file is an InputError.
Scenario LoadScenario(const std::string& path);

/// The scenario as TOML.  With comments, each field gets "# meaning [unit], range".  The text
/// parses back to an identical Scenario (full-precision numbers).
std::string ScenarioToToml(const Scenario& s, bool with_comments = true);

/// One section of the scenario as canonical TOML (no comments), for content hashing.
std::string SectionToToml(const Scenario& s, const std::string& section);

/// The list of fields, as Markdown (docs/scenario.md is this text).
std::string ScenarioFieldsMarkdown();

/// The names of all sections, in file order.
std::vector<std::string> ScenarioSections();

}  // namespace rcvs
