#include "core/scenario.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <sstream>
#include <variant>

#include <spdlog/spdlog.h>
#include <toml++/toml.h>

#include "core/error.h"

namespace rcvs {

double FovFocalPx(double fov_deg, int width_px) { return 0.5 * width_px / std::tan(0.5 * fov_deg * M_PI / 180.0); }

double CameraConfig::Fx() const { return HasIntrinsics() ? fx_px : FovFocalPx(fov_deg, width_px); }
double CameraConfig::Fy() const { return HasIntrinsics() ? fy_px : Fx(); }
double CameraConfig::Cx() const { return HasIntrinsics() ? cx_px : 0.5 * width_px; }
double CameraConfig::Cy() const { return HasIntrinsics() ? cy_px : 0.5 * height_px; }

double CameraConfig::MinHalfFovDeg() const {
  if (!HasIntrinsics() && width_px == height_px) return 0.5 * fov_deg;
  const double to_deg = 180.0 / M_PI;
  return to_deg * std::min({std::atan(Cx() / Fx()), std::atan((width_px - Cx()) / Fx()), std::atan(Cy() / Fy()),
                            std::atan((height_px - Cy()) / Fy())});
}

double OrbitConfig::MeanMotion() const {
  const double a = SemiMajorAxis();
  return std::sqrt(mu_m3_s2 / (a * a * a));
}

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

using DoubleRef = double& (*)(Scenario&);
using IntRef = int& (*)(Scenario&);
using Int64Ref = std::int64_t& (*)(Scenario&);
using BoolRef = bool& (*)(Scenario&);
using StringRef = std::string& (*)(Scenario&);
using Vec3Ref = Vec3& (*)(Scenario&);
using Mat3Ref = Mat3& (*)(Scenario&);
// A choice (an enum, or an optional enum whose nullopt is "auto"), seen through its names.
struct EnumRef {
  std::string (*get)(Scenario&);                  // the value's name
  void (*set)(Scenario&, const std::string&);     // from one of names()
  std::vector<std::string> (*names)();            // the allowed names, "auto" first for an optional
};
using Ref = std::variant<DoubleRef, IntRef, Int64Ref, BoolRef, StringRef, Vec3Ref, Mat3Ref, EnumRef>;

template <class T>
struct IsOptionalEnum : std::false_type {};
template <class E>
struct IsOptionalEnum<std::optional<E>> : std::is_enum<E> {};

// The Ref of a field given its accessor (a captureless lambda returning the member): a plain
// pointer for numbers, strings and arrays, an EnumRef for a choice.
template <class Access>
Ref MakeRef(Access access) {
  using T = std::decay_t<decltype(access(std::declval<Scenario&>()))>;
  if constexpr (std::is_enum_v<T>) {
    return EnumRef{[](Scenario& s) { return std::string(EnumName(Access{}(s))); },
                   [](Scenario& s, const std::string& v) { Access{}(s) = *TryParseEnum<T>(v); },
                   [] { return EnumNameList<T>(); }};
  } else if constexpr (IsOptionalEnum<T>::value) {
    using E = typename T::value_type;
    return EnumRef{[](Scenario& s) { return std::string(ChoiceName(Access{}(s))); },
                   [](Scenario& s, const std::string& v) { Access{}(s) = ParseChoice<E>(v, "choice"); },
                   [] {
                     std::vector<std::string> names = {"auto"};
                     for (auto& n : EnumNameList<E>()) names.push_back(n);
                     return names;
                   }};
  } else {
    return static_cast<T& (*)(Scenario&)>(access);
  }
}

// One scenario field: where it lives, what it means, and its admissible range.
struct Field {
  std::string section;
  std::string key;
  Ref ref{DoubleRef{nullptr}};
  std::string unit;  // "" for dimensionless
  std::string doc;
  double lo = -kInf;
  double hi = kInf;
  bool lo_open = false;  // lo < v instead of lo <= v
  bool hi_open = false;
  std::vector<std::string> choices;  // for a choice (an EnumRef): its names
  bool unit_vector = false;          // Vec3 fields that are directions (normalised on use)

  std::string Name() const { return section + "." + key; }
};

struct FieldBuilder {
  Field f;
  FieldBuilder& range(double lo, double hi) {
    f.lo = lo;
    f.hi = hi;
    return *this;
  }
  FieldBuilder& positive() {
    f.lo = 0.0;
    f.lo_open = true;
    return *this;
  }
  FieldBuilder& nonnegative() {
    f.lo = 0.0;
    return *this;
  }
  FieldBuilder& open_lo() {
    f.lo_open = true;
    return *this;
  }
  FieldBuilder& open_hi() {
    f.hi_open = true;
    return *this;
  }
  FieldBuilder& direction() {
    f.unit_vector = true;
    return *this;
  }
};

FieldBuilder MakeField(std::string section, std::string key, Ref ref, std::string unit, std::string doc) {
  FieldBuilder b;
  b.f.section = std::move(section);
  b.f.key = std::move(key);
  b.f.ref = ref;
  if (const auto* e = std::get_if<EnumRef>(&ref)) b.f.choices = e->names();
  b.f.unit = std::move(unit);
  b.f.doc = std::move(doc);
  return b;
}

#define RCVS_FIELD(sec, member, key, unit, doc) \
  MakeField(sec, key, MakeRef([](Scenario& s) -> auto& { return s.member; }), unit, doc)

const std::vector<Field>& Fields() {
  static const std::vector<Field> fields = [] {
    std::vector<FieldBuilder> b = {
        // [orbit]
        RCVS_FIELD("orbit", orbit.mu_m3_s2, "mu_m3_s2", "m^3/s^2", "Earth's gravitational parameter").positive(),
        RCVS_FIELD("orbit", orbit.earth_radius_m, "earth_radius_m", "m", "Earth's equatorial radius").positive(),
        RCVS_FIELD("orbit", orbit.altitude_m, "altitude_m", "m", "altitude of the target's circular orbit").range(100e3, 100e6),
        RCVS_FIELD("orbit", orbit.inclination_deg, "inclination_deg", "deg", "inclination of the target orbit").range(0, 180),
        RCVS_FIELD("orbit", orbit.raan_deg, "raan_deg", "deg", "right ascension of the ascending node").range(-360, 360),
        RCVS_FIELD("orbit", orbit.arg_latitude_deg, "arg_latitude_deg", "deg", "target's argument of latitude at t = 0").range(-360, 360),
        RCVS_FIELD("orbit", orbit.truth_model, "truth_model", "", "truth dynamics for verification: \"hcw\" (closed-form HCW) or \"two-body\" (both spacecraft propagated inertially)"),
        RCVS_FIELD("orbit", orbit.j2, "j2", "", "add the J2 perturbation to the two-body truth model"),
        RCVS_FIELD("orbit", orbit.j2_coefficient, "j2_coefficient", "", "Earth's second zonal harmonic J2").range(0, 1e-2),
        // [relative_orbit]
        RCVS_FIELD("relative_orbit", relative_orbit.rho_x_m, "rho_x_m", "m", "radial amplitude rho_x of the passive HCW orbit: x = rho_x sin(nt + alpha_x)").range(-1e4, 1e4),
        RCVS_FIELD("relative_orbit", relative_orbit.rho_y_m, "rho_y_m", "m", "along-track offset rho_y: y = rho_y + 2 rho_x cos(nt + alpha_x)").range(-1e4, 1e4),
        RCVS_FIELD("relative_orbit", relative_orbit.rho_z_m, "rho_z_m", "m", "cross-track amplitude rho_z: z = rho_z sin(nt + alpha_z)").range(-1e4, 1e4),
        RCVS_FIELD("relative_orbit", relative_orbit.alpha_x_deg, "alpha_x_deg", "deg", "in-plane phase alpha_x at t = 0").range(-360, 360),
        RCVS_FIELD("relative_orbit", relative_orbit.alpha_z_deg, "alpha_z_deg", "deg", "cross-track phase alpha_z at t = 0").range(-360, 360),
        // [target]
        RCVS_FIELD("target", target.sigma_TH, "sigma_TH", "", "MRP of the target body frame relative to the Hill frame (held fixed; |sigma| <= 1)").range(-1, 1),
        RCVS_FIELD("target", target.mesh, "mesh", "", "mesh file of the target (OBJ, glTF 2.0 .gltf/.glb, STL, PLY), relative to the scenario file; \"\": the procedural satellite"),
        RCVS_FIELD("target", target.mesh_scale_m, "mesh_scale_m", "m", "metres per mesh-file unit").range(0, 1e6).open_lo(),
        RCVS_FIELD("target", target.mesh_sigma_TM, "mesh_sigma_TM", "", "MRP of the target body frame T relative to the mesh frame M: p_T = dcm_TM scale p_M + r_MT_T").range(-1, 1),
        RCVS_FIELD("target", target.mesh_r_MT_T_m, "mesh_r_MT_T_m", "m", "origin of the mesh frame M relative to the target body frame T, T components").range(-1e3, 1e3),
        // [ego]
        RCVS_FIELD("ego", ego.inertia_kg_m2, "inertia_kg_m2", "kg m^2", "ego inertia tensor J in body axes (symmetric positive definite, rows)"),
        // [camera]
        RCVS_FIELD("camera", camera.fov_deg, "fov_deg", "deg", "full field of view of the square pinhole camera on body +x").range(1, 120),
        RCVS_FIELD("camera", camera.width_px, "width_px", "px", "image width").range(8, 4096),
        RCVS_FIELD("camera", camera.height_px, "height_px", "px", "image height").range(8, 4096),
        RCVS_FIELD("camera", camera.fx_px, "fx_px", "px", "focal length along the image columns; 0: from fov_deg (square pixels, principal point at the image centre)").range(0, 1e6),
        RCVS_FIELD("camera", camera.fy_px, "fy_px", "px", "focal length along the image rows (set together with fx_px, cx_px, cy_px)").range(0, 1e6),
        RCVS_FIELD("camera", camera.cx_px, "cx_px", "px", "principal point column (continuous pixel coordinates, pixel centres at i + 0.5)").range(0, 1e5),
        RCVS_FIELD("camera", camera.cy_px, "cy_px", "px", "principal point row").range(0, 1e5),
        RCVS_FIELD("camera", camera.k1, "k1", "", "Brown-Conrady radial distortion coefficient of r^2").range(-10, 10),
        RCVS_FIELD("camera", camera.k2, "k2", "", "Brown-Conrady radial distortion coefficient of r^4").range(-100, 100),
        RCVS_FIELD("camera", camera.k3, "k3", "", "Brown-Conrady radial distortion coefficient of r^6").range(-1000, 1000),
        RCVS_FIELD("camera", camera.p1, "p1", "", "Brown-Conrady tangential distortion coefficient p1").range(-1, 1),
        RCVS_FIELD("camera", camera.p2, "p2", "", "Brown-Conrady tangential distortion coefficient p2").range(-1, 1),
        // [horizon]
        RCVS_FIELD("horizon", horizon.duration_s, "duration_s", "s", "horizon T (t0 = 0, tf = T)").positive().range(0, 1e5).open_lo(),
        RCVS_FIELD("horizon", horizon.nodes, "nodes", "", "number of funnel time nodes (first-order hold between nodes)").range(2, 2001),
        RCVS_FIELD("horizon", horizon.output_step_s, "output_step_s", "s", "row spacing of nominal.csv").range(0, 10).open_lo(),
        RCVS_FIELD("horizon", horizon.integration_step_s, "integration_step_s", "s", "fixed RK4 step of the nominal simulation").range(0, 1).open_lo(),
        // [constraints]
        RCVS_FIELD("constraints", constraints.u_max_Nm, "u_max_Nm", "N m", "torque limit per body axis, |u_i| <= u_max").range(0, 1e4).open_lo(),
        RCVS_FIELD("constraints", constraints.omega_max_rad_s, "omega_max_rad_s", "rad/s", "body-rate limit per axis, |omega_BN_B_i| <= omega_max").range(0, 10).open_lo(),
        RCVS_FIELD("constraints", constraints.fov_margin_deg, "fov_margin_deg", "deg", "the target is kept this far inside the half field of view").range(0, 60),
        // [initial]
        RCVS_FIELD("initial", initial.pointing_error_deg, "pointing_error_deg", "deg", "angle between the boresight and the target at t = 0").range(0, 90),
        RCVS_FIELD("initial", initial.offset_direction_deg, "offset_direction_deg", "deg", "direction of the initial offset rotation axis in the y_P-z_P plane (0 = about +y_P)").range(-360, 360),
        RCVS_FIELD("initial", initial.omega_BR_B_rad_s, "omega_BR_B_rad_s", "rad/s", "initial body rate relative to the guidance reference (zero: no relative rate)").range(-1, 1),
        // [guidance]
        RCVS_FIELD("guidance", guidance.slew_time_s, "slew_time_s", "s", "duration of the shaped (septic polynomial) slew onto the target (0: track the target directly)").range(0, 1e5),
        RCVS_FIELD("guidance", guidance.nominal_torque_share, "nominal_torque_share", "", "the nominal's peak torque is kept at or below this fraction of constraints.u_max_Nm by lengthening the slew (1: only the limit itself)").range(0, 1).open_lo(),
        RCVS_FIELD("guidance", guidance.slew_time_max_fraction, "slew_time_max_fraction", "", "the longest slew the torque budget may choose, as a fraction of horizon.duration_s").range(0, 1).open_lo(),
        RCVS_FIELD("guidance", guidance.roll_reference_H, "roll_reference_H", "", "Hill-frame axis the body y axis is kept perpendicular to (body z as close to it as possible)").direction(),
        RCVS_FIELD("guidance", guidance.settle_tolerance_deg, "settle_tolerance_deg", "deg", "acceptance of the nominal: final pointing error below this").range(0, 10).open_lo(),
        // [controller]
        RCVS_FIELD("controller", controller.K_Nm, "K_Nm", "N m", "MRP attitude gain K of the nominal tracking law").range(0, 1e6).open_lo(),
        RCVS_FIELD("controller", controller.P_Nms, "P_Nms", "N m s", "rate gain P of the nominal tracking law").range(0, 1e7).open_lo(),
        // [render]
        RCVS_FIELD("render", render.sun_direction_N, "sun_direction_N", "", "direction towards the sun in the inertial frame N (non-zero; normalised on use)").range(-1e3, 1e3),
        RCVS_FIELD("render", render.samples_per_pixel, "samples_per_pixel", "", "stratified anti-aliasing samples per pixel (a square: 1, 4, 9, 16, ...)").range(1, 256),
        RCVS_FIELD("render", render.exposure, "exposure", "", "sensor exposure: 1 puts a white Lambertian surface facing the sun at full scale").range(0, 1e3).open_lo(),
        RCVS_FIELD("render", render.full_well_e, "full_well_e", "e-", "electrons at full scale (sets the shot noise)").range(1, 1e9),
        RCVS_FIELD("render", render.read_noise_e, "read_noise_e", "e-", "standard deviation of the Gaussian read noise").range(0, 1e6),
        RCVS_FIELD("render", render.noise, "noise", "", "sensor noise (Poisson shot noise + Gaussian read noise) on"),
        RCVS_FIELD("render", render.earth, "earth", "", "draw the textured Earth (and let it eclipse the sun)"),
        RCVS_FIELD("render", render.earth_albedo_scale, "earth_albedo_scale", "", "Earth reflectance = texture value * scale").range(0, 10),
        RCVS_FIELD("render", render.foil_albedo, "foil_albedo", "", "RGB diffuse reflectance of the bus's gold foil").range(0, 1),
        RCVS_FIELD("render", render.cell_specular, "cell_specular", "", "Blinn-Phong specular coefficient of the solar cells").range(0, 10),
        RCVS_FIELD("render", render.cell_shininess, "cell_shininess", "", "Blinn-Phong exponent of the solar cells").range(1, 10000),
        RCVS_FIELD("render", render.exposure_time_s, "exposure_time_s", "s", "motion blur: the camera turns with the body rate over this exposure (0: off)").range(0, 1),
        RCVS_FIELD("render", render.stars, "stars", "", "draw the star background (a generated bright-star list, docs/rendering.md)"),
        RCVS_FIELD("render", render.star_magnitude_limit, "star_magnitude_limit", "mag", "faintest visual magnitude of the stars drawn").range(-2, 8),
        RCVS_FIELD("render", render.star_gain, "star_gain", "", "star flux multiplier (1: the physical flux relative to the sun's)").range(0, 1e12),
        RCVS_FIELD("render", render.earth_limb_glow, "earth_limb_glow", "", "add the Earth's atmospheric limb glow"),
        // [dataset]
        RCVS_FIELD("dataset", dataset.s0_stamps, "s0_stamps", "", "S0 (training) time stamps, evenly over [0, T]").range(1, 100000),
        RCVS_FIELD("dataset", dataset.s0_per_stamp, "s0_per_stamp", "", "S0 images per stamp: one on the nominal, the rest perturbed uniformly in |eta~| <= s0_radius_factor * r").range(1, 100000),
        RCVS_FIELD("dataset", dataset.s0_radius_factor, "s0_radius_factor", "", "S0 perturbations fill the scaled ball of radius factor * scaling.safe_set_radius").range(0, 100),
        RCVS_FIELD("dataset", dataset.stamps, "stamps", "", "error-model time stamps of S1 and S2, evenly over [0, T]").range(2, 100000),
        RCVS_FIELD("dataset", dataset.s1_per_stamp, "s1_per_stamp", "", "S1 attitude deviations per stamp for the slope bound (plus one image on the nominal)").range(1, 100000),
        RCVS_FIELD("dataset", dataset.s2_per_stamp, "s2_per_stamp", "", "S2 held-out samples per stamp, uniform in the scaled ball B_r (all six states)").range(1, 100000),
        // [train]
        RCVS_FIELD("train", train.epochs, "epochs", "", "maximum CNN training epochs (cosine learning-rate schedule over them)").range(1, 10000),
        RCVS_FIELD("train", train.batch, "batch", "", "images per optimiser step").range(1, 4096),
        RCVS_FIELD("train", train.learning_rate, "learning_rate", "", "initial Adam step size").range(0, 1).open_lo(),
        RCVS_FIELD("train", train.val_fraction, "val_fraction", "", "fraction of S0 held out for validation and early stopping").range(0, 0.9).open_lo(),
        RCVS_FIELD("train", train.patience, "patience", "", "early stopping: epochs without a better validation loss").range(1, 10000),
        RCVS_FIELD("train", train.threads, "threads", "", "workers computing the gradient shards in parallel (the weights do not depend on it)").range(1, 256),
        RCVS_FIELD("train", train.shards, "shards", "", "gradient shards per batch, each computed on one worker and summed in a fixed order (the weights depend on it; at most train.batch)").range(1, 256),
        RCVS_FIELD("train", train.portable_kernels, "portable_kernels", "", "pin LibTorch's and OpenBLAS's CPU kernels to AVX2 so that every x86-64 CPU with AVX2 trains the same weights (docs/perception.md, Reproducibility)"),
        RCVS_FIELD("train", train.max_minutes, "max_minutes", "min", "stop training after the epoch that crosses this wall time").range(0, 1e5).open_lo(),
        // [gyro]
        RCVS_FIELD("gyro", gyro.bias_max_rad_s, "bias_max_rad_s", "rad/s", "gyro bias bound per axis (bias uniform in [-b, b])").range(0, 1),
        RCVS_FIELD("gyro", gyro.noise_sigma_rad_s, "noise_sigma_rad_s", "rad/s", "gyro white-noise standard deviation (truncated at 3 sigma)").range(0, 1),
        // [errmodel]
        RCVS_FIELD("errmodel", errmodel.method, "method", "", "how s(t), l(t) are fitted to the S1 errors: \"envelope\" (the tightest bound |e| <= s|eta| + l over the stamp's S1 samples, docs/errormodel.md) or \"lipschitz\" (paper Sect. II.B: s = largest slope, l = r s + gamma)"),
        RCVS_FIELD("errmodel", errmodel.slope_safety, "slope_safety", "", "safety factor: s(t) (lipschitz) or both s(t) and l(t) (envelope) = factor * the fitted value").range(1, 100),
        RCVS_FIELD("errmodel", errmodel.envelope_weight, "envelope_weight", "", "envelope: (s, l) minimise the bound s*w*r + l at |eta| = w*r").range(0, 1),
        RCVS_FIELD("errmodel", errmodel.min_coverage, "min_coverage", "", "acceptance: fraction of held-out S2 samples the fitted bound must cover (before the calibration factor)").range(0, 1),
        RCVS_FIELD("errmodel", errmodel.alpha, "alpha", "", "calibration on S2: every s, l is scaled so that a fresh measurement drawn like S2 exceeds the bound with probability <= alpha (docs/theory.md, Calibrated error bound); needs (1 - alpha)^n <= delta for the n S2 samples").range(0, 1).open_lo().open_hi(),
        RCVS_FIELD("errmodel", errmodel.delta, "delta", "", "calibration: the probability statement holds with confidence 1 - delta over the draw of S2").range(0, 1).open_lo().open_hi(),
        // [scaling]
        RCVS_FIELD("scaling", scaling.sigma_scale, "sigma_scale", "", "MRP deviation sigma_s that counts as 1 in the scaled norm (D = diag(1/sigma_s, 1/omega_s))").range(0, 1).open_lo(),
        RCVS_FIELD("scaling", scaling.omega_scale_rad_s, "omega_scale_rad_s", "rad/s", "rate deviation omega_s that counts as 1 in the scaled norm").range(0, 10).open_lo(),
        RCVS_FIELD("scaling", scaling.safe_set_radius, "safe_set_radius", "", "perception safe set |D eta| <= r (scaled)").range(0, 1e3).open_lo(),
        // [synthesis]
        RCVS_FIELD("synthesis", synthesis.decay_rate_per_s, "decay_rate_per_s", "1/s", "lambda_V: the funnel certifies dV/dt <= -lambda_V V on its boundary (formulation iss) or outside the mu-region (paper)").range(0, 10),
        RCVS_FIELD("synthesis", synthesis.eps, "eps", "", "epsilon of |e|^2 <= (1+eps) s^2 |eta|^2 + (1+1/eps) l^2; 0: per interval eps = l/(s sqrt(lambda_max(bound)))").range(0, 1e3),
        RCVS_FIELD("synthesis", synthesis.formulation, "formulation", "", "decrease condition of the Q-problem: iss (perception offsets and the interpolation defect as bounded disturbances paid from the offset budget alpha on the funnel's boundary; no mu-region) or paper (the paper's form: offsets as a sector bound outside the mu-ball, Q >= mu I); docs/theory.md Bounded-disturbance form"),
        RCVS_FIELD("synthesis", synthesis.offset_budget_per_s, "offset_budget_per_s", "1/s", "formulation iss: alpha, the rate budget from which the perception offsets and the interpolation defect are paid on the funnel's boundary").range(0, 10).open_lo(),
        RCVS_FIELD("synthesis", synthesis.offset_budget_search, "offset_budget_search", "", "formulation iss: search alpha over offset_budget_per_s * 2^k, k = -2..2, at the first Q-problem and keep the largest funnel"),
        RCVS_FIELD("synthesis", synthesis.error_margin, "error_margin", "", "c_design: the funnel is synthesised and verified with every perception bound multiplied by this factor (its robustness margin is at least c_design)").range(1, 100),
        RCVS_FIELD("synthesis", synthesis.margin_scalar, "margin_scalar", "", "m: the scalar perception bound's own design factor on top of error_margin (a flight's score divides its ratio by it; raised by design_flights)").range(1, 100),
        RCVS_FIELD("synthesis", synthesis.margin_roll, "margin_roll", "", "m: the roll channel's own design factor on top of error_margin").range(1, 100),
        RCVS_FIELD("synthesis", synthesis.margin_line_of_sight, "margin_line_of_sight", "", "m: the line-of-sight channel's own design factor on top of error_margin").range(1, 100),
        RCVS_FIELD("synthesis", synthesis.margin_rate, "margin_rate", "", "m: the rate channel's own design factor on top of error_margin").range(1, 100),
        RCVS_FIELD("synthesis", synthesis.design_flights, "design_flights", "", "pilot flights with the CNN in the loop (verify's vision loop, their own seed) on each synthesised funnel: a bound whose worst pilot ratio x design_flight_headroom exceeds its margin gets that margin, and the funnel is re-synthesised (docs/funnel.md, Margins from design flights); 0: none").range(0, 100000),
        RCVS_FIELD("synthesis", synthesis.design_flight_headroom, "design_flight_headroom", "", "design flights: the margin asked for is the pilots' worst ratio times this").range(1, 10),
        RCVS_FIELD("synthesis", synthesis.design_flight_rounds, "design_flight_rounds", "", "design flights: re-syntheses they may ask for").range(1, 10),
        RCVS_FIELD("synthesis", synthesis.design_max_margin, "design_max_margin", "", "design flights: the largest bound margin they may choose (the declared range of margin_* is [its value, this])").range(1, 100),
        RCVS_FIELD("synthesis", synthesis.entry_fraction, "entry_fraction", "", "the exported funnel minimises the certified terminal pointing bound's first-order term among funnels with entry volume (det Q(t0))^(1/6) at least this fraction of the largest; 1: the largest-entry funnel").range(0, 1).open_lo(),
        RCVS_FIELD("synthesis", synthesis.exit_refinements, "exit_refinements", "", "entry_fraction < 1: rounds that re-prove gamma on a bound between the tightened funnel and the previous bound, and tighten the exit again").range(0, 10),
        RCVS_FIELD("synthesis", synthesis.mu_search, "mu_search", "", "search mu over mu * 2^k, k = -3..3, at the first Q-problem and keep the largest funnel"),
        RCVS_FIELD("synthesis", synthesis.mu, "mu", "", "formulation paper: ultimate-bound region |eta|^2 < mu (scaled), kept inside the funnel").range(0, 1e3).open_lo(),
        RCVS_FIELD("synthesis", synthesis.gain_bound, "gain_bound", "", "k_bar: bound on the scaled feedback gain |K|, used as gamma_e").range(0, 1e3).open_lo(),
        RCVS_FIELD("synthesis", synthesis.kappa_tol, "kappa_tol", "", "fill-ratio tolerance of the gamma-iteration (Algorithm 1)").range(0, 1).open_lo(),
        RCVS_FIELD("synthesis", synthesis.contraction, "contraction", "", "zeta: Q_max <- zeta Q_max when the iteration has not converged").range(0, 1).open_lo().open_hi(),
        RCVS_FIELD("synthesis", synthesis.max_iterations, "max_iterations", "", "gamma-iteration limit").range(1, 100),
        RCVS_FIELD("synthesis", synthesis.samples_per_interval, "samples_per_interval", "", "M-problem samples (time and state) per interval: the sampled lower bound of gamma reported beside the rigorous bound used").range(10, 10000000),
        RCVS_FIELD("synthesis", synthesis.q_lo_fraction, "q_lo_fraction", "", "Q >= q_lo I with q_lo = fraction * lambda_min of the current bound").range(0, 1).open_lo().open_hi(),
        RCVS_FIELD("synthesis", synthesis.multiplier_max, "multiplier_max", "", "upper bound on the inverse multipliers tau~, tau_e~, alpha~, lambda~ (and the others of the Q-problem: beta, the input channel's)").range(0, 1e6).open_lo(),
        RCVS_FIELD("synthesis", synthesis.solver, "solver", "", "SDP backend"),
        RCVS_FIELD("synthesis", synthesis.error_model, "error_model", "", "perception error model of the funnel: auto (default: the learned error_model.json of the run directory when it exists, else the synthetic profile), learned (error_model.json, required) or synthetic ([synthetic_error])"),
        RCVS_FIELD("synthesis", synthesis.terminal_pointing_deg, "terminal_pointing_deg", "deg", "exit constraint: every state of the funnel at tf points within this angle of the target (certified bound); 0: none").range(0, 90),
        RCVS_FIELD("synthesis", synthesis.nonlinearity_channel, "nonlinearity_channel", "", "channel of the model nonlinearity in the S-procedure: paper (structured E, F of the paper), direct (E = F = I: |g| <= gamma |eta|) or auto (both, the larger certified funnel is kept)"),
        RCVS_FIELD("synthesis", synthesis.gain_schedule, "gain_schedule", "", "feedback gain: lmi (K = Y Q^-1 synthesised with the funnel, |K| <= k_bar, scalar error bound), tracking (the nominal tracking law of [controller] linearised at the nominal, certified with the per-channel error bound) or auto (tracking, and lmi when tracking does not converge)"),
        RCVS_FIELD("synthesis", synthesis.tracking_bandwidth_rad_s, "tracking_bandwidth_rad_s", "rad/s", "gain_schedule tracking: natural frequency omega_n of the linearised MRP tracking law, K = 4 omega_n^2 J_mean, P = 2 zeta omega_n J_mean (J_mean = trace(J)/3)").range(0, 10).open_lo(),
        RCVS_FIELD("synthesis", synthesis.tracking_roll_bandwidth_rad_s, "tracking_roll_bandwidth_rad_s", "rad/s", "gain_schedule tracking: natural frequency of the roll loop about the boresight (the +x_B torque row)").range(0, 10).open_lo(),
        RCVS_FIELD("synthesis", synthesis.tracking_damping, "tracking_damping", "", "gain_schedule tracking: damping ratio zeta of the linearised MRP tracking law").range(0, 10).open_lo(),
        RCVS_FIELD("synthesis", synthesis.control_period_s, "control_period_s", "s", "h: the longest time between two camera frames the certificate covers (frames at every node time; between frames the measurement is propagated with the certificate's linear closed loop, docs/theory.md Sampled-data feedback); 0: continuous-time feedback").range(0, 10),
        RCVS_FIELD("synthesis", synthesis.design, "design", "", "auto: when the synthesis fails on the torque budget (control bound, or the error's torque alone above the room), search the design freedoms in their declared ranges and keep the certified design (docs/funnel.md Design search); fixed: the settings as given"),
        RCVS_FIELD("synthesis", synthesis.design_min_bandwidth_fraction, "design_min_bandwidth_fraction", "", "design auto: the lowest fraction of tracking_bandwidth_rad_s and tracking_roll_bandwidth_rad_s the search may try (both scaled together)").range(0, 1).open_lo(),
        RCVS_FIELD("synthesis", synthesis.design_max_syntheses, "design_max_syntheses", "", "design auto: syntheses the search may run after the first").range(0, 20),
        // [synthetic_error]
        RCVS_FIELD("synthetic_error", synthetic_error.s0, "s0", "", "synthetic slope bound s at the reference range").range(0, 10),
        RCVS_FIELD("synthetic_error", synthetic_error.l0, "l0", "", "synthetic offset bound l at the reference range (scaled units)").range(0, 10),
        RCVS_FIELD("synthetic_error", synthetic_error.range_ref_m, "range_ref_m", "m", "reference range rho_ref of the synthetic profile").range(0, 1e6).open_lo(),
        RCVS_FIELD("synthetic_error", synthetic_error.range_exponent, "range_exponent", "", "p: s and l scale as (range/rho_ref)^p").range(0, 4),
        // [verify]
        RCVS_FIELD("verify", verify.dense_points_per_interval, "dense_points_per_interval", "", "time points per interval of the a-posteriori certificate check").range(2, 10000),
        RCVS_FIELD("verify", verify.gamma_sample_factor, "gamma_sample_factor", "", "gamma is re-estimated with this many times the M-problem samples").range(1, 1000),
        RCVS_FIELD("verify", verify.mc_runs, "mc_runs", "", "closed-loop Monte Carlo runs with errors from the error model").range(0, 1000000),
        RCVS_FIELD("verify", verify.boundary_fraction, "boundary_fraction", "", "fraction of Monte Carlo runs started on the boundary of E_Q(t0)").range(0, 1),
        RCVS_FIELD("verify", verify.control_rate_hz, "control_rate_hz", "Hz", "frame rate of the model-error closed loop (each measurement propagated to the next frame by the certified law); at least 1/synthesis.control_period_s and a frame at every node").range(0, 1e4).open_lo(),
        RCVS_FIELD("verify", verify.worst_case_fraction, "worst_case_fraction", "", "fraction of Monte Carlo runs with worst-case (not random) error directions").range(0, 1),
        RCVS_FIELD("verify", verify.vision_runs, "vision_runs", "", "vision-in-the-loop runs: every control step renders the image at the true state and runs the CNN and the composed map (needs model.rcvsnet); 0: none").range(0, 100000),
        RCVS_FIELD("verify", verify.vision_baseline, "vision_baseline", "", "beside the certified law, fly the nominal tracking law of [controller] fed by the same CNN + gyro estimate (uncertified baseline, same starts and noise seeds) and report it as campaign vision_baseline"),
        RCVS_FIELD("verify", verify.flight_runs, "flight_runs", "", "per-flight statement: closed-loop flights with the CNN in the loop (needs vision_runs > 0), each scored by its worst frame's error over the bound; needs (1 - flight_alpha)^flight_runs <= flight_delta (459 at 0.01, 0.01); 0: none (docs/verify.md, Per-flight calibration)").range(0, 1000000),
        RCVS_FIELD("verify", verify.flight_alpha, "flight_alpha", "", "per-flight statement: a new flight leaves the funnel's premise with probability <= flight_alpha").range(0, 1).open_lo().open_hi(),
        RCVS_FIELD("verify", verify.flight_delta, "flight_delta", "", "per-flight statement: with confidence 1 - flight_delta over the calibration flights").range(0, 1).open_lo().open_hi(),
        RCVS_FIELD("verify", verify.flight_start, "flight_start", "", "D0, where the calibration flights start: uniform (in the volume of E_Q(t0)) or boundary (on its surface)"),
        RCVS_FIELD("verify", verify.vision_rate_hz, "vision_rate_hz", "Hz", "camera frame rate of the vision runs (one image per run per frame; docs/verify.md); at least 1/synthesis.control_period_s and a frame at every node").range(0, 1e3).open_lo(),
        // [seeds]
        // [uncertainty]
        RCVS_FIELD("uncertainty", uncertainty.inertia_fraction, "inertia_fraction", "", "f: the true inertia J is any symmetric matrix with (1 - f) J0 <= J <= (1 + f) J0, J0 = ego.inertia_kg_m2 (each principal moment within +-f of its own, products of inertia up to f sqrt(J_ii J_jj); docs/theory.md The real world in the proof)").range(0, 1).open_hi(),
        RCVS_FIELD("uncertainty", uncertainty.gravity_gradient, "gravity_gradient", "", "bound the gravity-gradient torque of the orbit on the inertia set in the proof (and fly it in the Monte Carlo)"),
        RCVS_FIELD("uncertainty", uncertainty.torque_residual_Nm, "torque_residual_Nm", "N m", "bound on the norm of every other environmental torque (drag, solar pressure, magnetic)").range(0, 1e4),
        RCVS_FIELD("uncertainty", uncertainty.actuator_scale, "actuator_scale", "", "scale-factor error of each wheel: the applied torque is (1 + s_i) u_i + b_i with |s_i| <= this").range(0, 0.5),
        RCVS_FIELD("uncertainty", uncertainty.actuator_bias_Nm, "actuator_bias_Nm", "N m", "bias of each wheel's torque, |b_i| <= this").range(0, 1e4),
        RCVS_FIELD("uncertainty", uncertainty.latency_s, "latency_s", "s", "longest time from a frame's exposure to the torque it commands").range(0, 10),
        RCVS_FIELD("uncertainty", uncertainty.dropped_frames, "dropped_frames", "", "up to this many consecutive frames may be lost (the longest gap is (k + 1) synthesis.control_period_s)").range(0, 100),
        RCVS_FIELD("seeds", seeds.base, "base", "", "base random seed; every stage derives its own stream from it (StageSeed, src/core/seeds.h)").range(0, 9.007199254740992e15),
    };
    std::vector<Field> out;
    out.reserve(b.size());
    for (auto& x : b) out.push_back(std::move(x.f));
    return out;
  }();
  return fields;
}
#undef RCVS_FIELD

// ---- formatting --------------------------------------------------------------------------

std::string FormatDouble(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buf[64];
  auto res = std::to_chars(buf, buf + sizeof(buf), v);  // shortest round-trip representation
  std::string s(buf, res.ptr);
  if (s.find_first_of(".eEn") == std::string::npos) s += ".0";  // keep it a TOML float
  return s;
}

std::string FormatValue(const Field& f, Scenario& s) {
  return std::visit(
      [&](auto ref) -> std::string {
        if constexpr (std::is_same_v<decltype(ref), EnumRef>) {
          return "\"" + ref.get(s) + "\"";
        } else {
          const auto& v = ref(s);
          using T = std::decay_t<decltype(v)>;
          if constexpr (std::is_same_v<T, double>) {
            return FormatDouble(v);
          } else if constexpr (std::is_same_v<T, int> || std::is_same_v<T, std::int64_t>) {
            return std::to_string(v);
          } else if constexpr (std::is_same_v<T, bool>) {
            return v ? "true" : "false";
          } else if constexpr (std::is_same_v<T, std::string>) {
            return "\"" + v + "\"";
          } else if constexpr (std::is_same_v<T, Vec3>) {
            return "[" + FormatDouble(v.x()) + ", " + FormatDouble(v.y()) + ", " + FormatDouble(v.z()) + "]";
          } else {
            std::string out = "[";
            for (int r = 0; r < 3; ++r) {
              out += r ? ", [" : "[";
              for (int c = 0; c < 3; ++c) out += (c ? ", " : "") + FormatDouble(v(r, c));
              out += "]";
            }
            return out + "]";
          }
        }
      },
      f.ref);
}

std::string TypeName(const Field& f) {
  return std::visit(
      [](auto ref) -> std::string {
        if constexpr (std::is_same_v<decltype(ref), EnumRef>) {
          return "string";
        } else {
        Scenario dummy;
        using T = std::decay_t<decltype(ref(dummy))>;
        if constexpr (std::is_same_v<T, double>) return "number";
        if constexpr (std::is_same_v<T, int> || std::is_same_v<T, std::int64_t>) return "integer";
        if constexpr (std::is_same_v<T, bool>) return "boolean";
        if constexpr (std::is_same_v<T, std::string>) return "string";
        if constexpr (std::is_same_v<T, Vec3>) return "array of 3 numbers";
        return "3x3 array of numbers";
        }
      },
      f.ref);
}

bool IsInteger(const Field& f) {
  return std::holds_alternative<IntRef>(f.ref) || std::holds_alternative<Int64Ref>(f.ref);
}

// A bound or value of the field as text: integers without ".0" for integer fields.
std::string FormatNumber(const Field& f, double v) {
  if (IsInteger(f) && std::isfinite(v) && v == std::floor(v) && std::abs(v) < 1e18) {
    return std::to_string(static_cast<long long>(v));
  }
  return FormatDouble(v);
}

std::string RangeText(const Field& f) {
  if (!f.choices.empty()) {
    std::string s = "one of ";
    for (size_t i = 0; i < f.choices.size(); ++i) s += (i ? ", \"" : "\"") + f.choices[i] + "\"";
    return s;
  }
  const bool has_lo = std::isfinite(f.lo), has_hi = std::isfinite(f.hi);
  if (!has_lo && !has_hi) return "";
  std::string s;
  if (has_lo) s += FormatNumber(f, f.lo) + (f.lo_open ? " < " : " <= ");
  s += "value";
  if (has_hi) s += (f.hi_open ? " < " : " <= ") + FormatNumber(f, f.hi);
  return s;
}

// ---- parsing -----------------------------------------------------------------------------

// Messages are one line: control characters that came from the file (a "\n" inside a string
// value or a quoted key) or from the path are shown escaped.
std::string OneLine(const std::string& msg) {
  std::string out;
  out.reserve(msg.size());
  for (const char ch : msg) {
    const auto c = static_cast<unsigned char>(ch);
    if (c == '\n') {
      out += "\\n";
    } else if (c == '\r') {
      out += "\\r";
    } else if (c == '\t') {
      out += "\\t";
    } else if (c < 0x20 || c == 0x7f) {
      char buf[8];
      std::snprintf(buf, sizeof(buf), "\\x%02x", c);
      out += buf;
    } else {
      out += ch;
    }
  }
  return out;
}

size_t EditDistance(const std::string& a, const std::string& b) {
  std::vector<size_t> prev(b.size() + 1), cur(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) prev[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    cur[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (a[i - 1] == b[j - 1] ? 0 : 1)});
    }
    std::swap(prev, cur);
  }
  return prev[b.size()];
}

std::string Suggest(const std::string& word, const std::vector<std::string>& candidates) {
  std::string best;
  size_t best_d = std::numeric_limits<size_t>::max();
  for (const auto& c : candidates) {
    const size_t d = EditDistance(word, c);
    if (d < best_d) {
      best_d = d;
      best = c;
    }
  }
  if (best.empty() || best_d > std::max<size_t>(2, word.size() / 3)) return "";
  return " (did you mean '" + best + "'?)";
}

class Parser {
 public:
  explicit Parser(std::string source) : source_(std::move(source)) {}

  [[noreturn]] void Fail(const toml::source_region* where, const std::string& field, const std::string& what) const {
    std::ostringstream os;
    os << source_;
    if (where && where->begin) os << ":" << where->begin.line << ":" << where->begin.column;
    os << ": " << field << ": " << what;
    throw InputError(OneLine(os.str()));
  }
  [[noreturn]] void Fail(const toml::node* where, const std::string& field, const std::string& what) const {
    Fail(where ? &where->source() : nullptr, field, what);
  }

  double Number(const toml::node& n, const Field& f, const std::string& name) const {
    double v;
    if (auto d = n.as_floating_point()) {
      v = d->get();
    } else if (auto i = n.as_integer()) {
      v = static_cast<double>(i->get());
    } else {
      Fail(&n, name, "expected a number, got " + NodeKind(n));
    }
    if (!std::isfinite(v)) Fail(&n, name, "must be a finite number, got " + FormatDouble(v));
    CheckRange(n, f, name, v);
    return v;
  }

  void CheckRange(const toml::node& n, const Field& f, const std::string& name, double v) const {
    const bool bad_lo = f.lo_open ? !(v > f.lo) : !(v >= f.lo);
    const bool bad_hi = f.hi_open ? !(v < f.hi) : !(v <= f.hi);
    if (bad_lo || bad_hi) Fail(&n, name, "out of range: " + FormatNumber(f, v) + " (must satisfy " + RangeText(f) + ")");
  }

  static std::string NodeKind(const toml::node& n) {
    switch (n.type()) {
      case toml::node_type::table: return "a table";
      case toml::node_type::array: return "an array";
      case toml::node_type::string: return "a string";
      case toml::node_type::integer: return "an integer";
      case toml::node_type::floating_point: return "a float";
      case toml::node_type::boolean: return "a boolean";
      case toml::node_type::date: return "a date";
      case toml::node_type::time: return "a time";
      case toml::node_type::date_time: return "a date-time";
      default: return "nothing";
    }
  }

  void Assign(const toml::node& n, const Field& f, Scenario& s) const {
    const std::string name = f.Name();
    std::visit(
        [&](auto ref) {
          if constexpr (std::is_same_v<decltype(ref), EnumRef>) {
            auto str = n.as_string();
            if (!str) Fail(&n, name, "expected a string, got " + NodeKind(n));
            const std::string val = str->get();
            if (std::find(f.choices.begin(), f.choices.end(), val) == f.choices.end()) {
              Fail(&n, name, "'" + val + "' is not " + RangeText(f) + Suggest(val, f.choices));
            }
            ref.set(s, val);
            return;
          } else {
          auto& v = ref(s);
          using T = std::decay_t<decltype(v)>;
          if constexpr (std::is_same_v<T, double>) {
            v = Number(n, f, name);
          } else if constexpr (std::is_same_v<T, int> || std::is_same_v<T, std::int64_t>) {
            auto i = n.as_integer();
            if (!i) Fail(&n, name, "expected an integer, got " + NodeKind(n));
            CheckRange(n, f, name, static_cast<double>(i->get()));
            v = static_cast<T>(i->get());
          } else if constexpr (std::is_same_v<T, bool>) {
            auto b = n.as_boolean();
            if (!b) Fail(&n, name, "expected true or false, got " + NodeKind(n));
            v = b->get();
          } else if constexpr (std::is_same_v<T, std::string>) {
            auto str = n.as_string();
            if (!str) Fail(&n, name, "expected a string, got " + NodeKind(n));
            v = str->get();
          } else if constexpr (std::is_same_v<T, Vec3>) {
            auto arr = n.as_array();
            if (!arr || arr->size() != 3) Fail(&n, name, "expected an array of 3 numbers, got " + Describe(n));
            for (int k = 0; k < 3; ++k) v[k] = Number(*arr->get(k), f, name + "[" + std::to_string(k) + "]");
            if (f.unit_vector) {
              if (!(v.norm() > 1e-12)) Fail(&n, name, "must be a non-zero direction");
              v.normalize();
            }
          } else {
            auto arr = n.as_array();
            if (!arr || arr->size() != 3) Fail(&n, name, "expected 3 rows of 3 numbers, got " + Describe(n));
            for (int r = 0; r < 3; ++r) {
              auto row = arr->get(r)->as_array();
              if (!row || row->size() != 3) Fail(arr->get(r), name, "row " + std::to_string(r) + ": expected 3 numbers, got " + Describe(*arr->get(r)));
              for (int c = 0; c < 3; ++c) v(r, c) = Number(*row->get(c), f, name + "[" + std::to_string(r) + "][" + std::to_string(c) + "]");
            }
          }
          }
        },
        f.ref);
  }

  static std::string Describe(const toml::node& n) {
    if (auto a = n.as_array()) return "an array of " + std::to_string(a->size());
    return NodeKind(n);
  }

  // Settings that were removed: a file written by an older version (a sweep case's scenario.toml
  // lists every field) still parses, and the key is ignored with a warning saying why.
  static const char* RemovedKeyReason(const std::string& name) {
    if (name == "synthesis.gamma_safety_factor")
      return "gamma is a proved bound of the model remainder now, not a factor times a sampled maximum "
             "(docs/theory.md, Rigorous gamma)";
    return nullptr;
  }

  Scenario Parse(const std::string& text, std::map<std::string, const toml::node*>* where,
                 const Scenario& base = Scenario{}) {
    toml::table root;
    try {
      root = toml::parse(text, source_);
    } catch (const toml::parse_error& e) {
      std::ostringstream os;
      os << source_ << ":" << e.source().begin.line << ":" << e.source().begin.column
         << ": TOML syntax error: " << e.description();
      throw InputError(OneLine(os.str()));
    }
    table_ = std::move(root);
    Scenario s = base;
    const auto sections = ScenarioSections();
    for (auto&& [sec_key, sec_node] : table_) {
      const std::string sec(sec_key.str());
      if (std::find(sections.begin(), sections.end(), sec) == sections.end()) {
        if (!sec_node.is_table()) {  // a field written above its section header?
          for (const auto& f : Fields())
            if (f.key == sec) Fail(&sec_key.source(), sec, "key outside its section; it belongs under [" + f.section + "]");
        }
        Fail(&sec_key.source(), sec, "unknown section" + Suggest(sec, sections));
      }
      const auto* tbl = sec_node.as_table();
      if (!tbl) Fail(&sec_node, sec, "expected a table [" + sec + "], got " + NodeKind(sec_node));
      std::vector<std::string> keys;
      for (const auto& f : Fields())
        if (f.section == sec) keys.push_back(f.key);
      for (auto&& [key, node] : *tbl) {
        const std::string k(key.str());
        const Field* field = nullptr;
        for (const auto& f : Fields())
          if (f.section == sec && f.key == k) field = &f;
        if (!field) {
          if (const char* why = RemovedKeyReason(sec + "." + k)) {
            spdlog::warn("{}: {} is no longer used and is ignored: {}", source_, sec + "." + k, why);
            continue;
          }
          Fail(&key.source(), sec + "." + k, "unknown key" + Suggest(k, keys));
        }
        Assign(node, *field, s);
        if (where) (*where)[field->Name()] = &node;
      }
    }
    return s;
  }

 private:
  std::string source_;
  toml::table table_;
};

}  // namespace

std::vector<std::string> ScenarioSections() {
  std::vector<std::string> out;
  for (const auto& f : Fields())
    if (std::find(out.begin(), out.end(), f.section) == out.end()) out.push_back(f.section);
  return out;
}

Scenario DefaultScenario() { return Scenario{}; }

// A field of view and an image size the pinhole's formulas are defined for (the scenario's field
// ranges are narrower), the intrinsics all or none, the principal point inside the image, and a
// lens model that maps the whole image one-to-one: the radial factor
// ρ(r) = r (1 + k1 r² + k2 r⁴ + k3 r⁶) must increase up to the image corners (a folding lens
// would show one direction at two pixels).
std::optional<std::string> ValidateCamera(const CameraConfig& c) {
  if (!(c.fov_deg > 0.0 && c.fov_deg < 179.0))
    return "camera.fov_deg: " + FormatDouble(c.fov_deg) + " must satisfy 0 < fov_deg < 179";
  if (c.width_px < 1 || c.width_px > 8192)
    return "camera.width_px: " + std::to_string(c.width_px) + " must satisfy 1 <= width_px <= 8192";
  if (c.height_px < 1 || c.height_px > 8192)
    return "camera.height_px: " + std::to_string(c.height_px) + " must satisfy 1 <= height_px <= 8192";
  const bool any = c.fx_px > 0 || c.fy_px > 0 || c.cx_px > 0 || c.cy_px > 0;
  if (any && !(c.fx_px > 0 && c.fy_px > 0 && c.cx_px > 0 && c.cy_px > 0)) {
    return "camera.fx_px: set all four intrinsics fx_px, fy_px, cx_px, cy_px (> 0) or none";
  }
  if (c.HasIntrinsics() && !(c.cx_px < c.width_px && c.cy_px < c.height_px)) {
    return "camera.cx_px: the principal point (" + FormatDouble(c.cx_px) + ", " + FormatDouble(c.cy_px) +
           ") px must lie inside the " + std::to_string(c.width_px) + "x" + std::to_string(c.height_px) + " image";
  }
  // Largest distorted radius in the image (normalised coordinates): the farthest corner.
  double rho_corner = 0.0;
  for (const double u : {0.0, static_cast<double>(c.width_px)})
    for (const double v : {0.0, static_cast<double>(c.height_px)})
      rho_corner = std::max(rho_corner, std::hypot((u - c.Cx()) / c.Fx(), (v - c.Cy()) / c.Fy()));
  // Tangential terms shift the radius by at most ~3 (|p1| + |p2|) r²; allow for them.
  const double rho_needed = rho_corner * (1.0 + 3.0 * (std::abs(c.p1) + std::abs(c.p2)) * rho_corner) * 1.02;
  for (double r = 0.0;; r += 1e-3) {
    const double r2 = r * r;
    const double drho = 1.0 + r2 * (3.0 * c.k1 + r2 * (5.0 * c.k2 + r2 * 7.0 * c.k3));
    if (!(drho > 0.0)) {
      char buf[96];
      std::snprintf(buf, sizeof(buf), "%.3g, inside the image (corner radius %.3g)", r, rho_corner);
      return std::string("camera.k1: the lens distortion (k1, k2, k3) folds back at normalised radius ") + buf +
             "; the lens model must be one-to-one";
    }
    if (r * (1.0 + r2 * (c.k1 + r2 * (c.k2 + r2 * c.k3))) >= rho_needed) break;
    if (r > 100.0) return "camera.k1: the lens distortion never reaches the image corners";
  }
  return std::nullopt;
}

std::optional<std::string> Scenario::Validate() const {
  auto fmt = [](double v) { return FormatDouble(v); };
  // Inertia: symmetric, positive definite, physically realisable (triangle inequality).
  const Mat3& J = ego.inertia_kg_m2;
  if ((J - J.transpose()).cwiseAbs().maxCoeff() > 1e-9 * J.cwiseAbs().maxCoeff()) {
    return "ego.inertia_kg_m2: not symmetric (J[i][j] must equal J[j][i])";
  }
  Eigen::SelfAdjointEigenSolver<Mat3> eig(0.5 * (J + J.transpose()));
  const Vec3 lam = eig.eigenvalues();
  if (!(lam.minCoeff() > 0.0)) {
    return "ego.inertia_kg_m2: not positive definite (eigenvalues " + fmt(lam[0]) + ", " + fmt(lam[1]) + ", " +
           fmt(lam[2]) + " kg m^2)";
  }
  if (lam[0] + lam[1] < lam[2] * (1.0 - 1e-12)) {
    return "ego.inertia_kg_m2: principal moments " + fmt(lam[0]) + ", " + fmt(lam[1]) + ", " + fmt(lam[2]) +
           " violate the triangle inequality J1 + J2 >= J3 of a rigid body";
  }
  if (target.sigma_TH.norm() > 1.0) return "target.sigma_TH: |sigma| must be <= 1 (use the shadow set)";
  if (auto err = ValidateCamera(camera)) return err;
  const double half_fov = camera.MinHalfFovDeg();
  if (constraints.fov_margin_deg >= half_fov) {
    return "constraints.fov_margin_deg: " + fmt(constraints.fov_margin_deg) + " must be below half the field of view (" +
           fmt(half_fov) + " deg)";
  }
  if (initial.pointing_error_deg >= half_fov - constraints.fov_margin_deg) {
    return "initial.pointing_error_deg: " + fmt(initial.pointing_error_deg) +
           " deg puts the target outside the usable field of view (half FOV " + fmt(half_fov) + " deg minus margin " +
           fmt(constraints.fov_margin_deg) + " deg)";
  }
  if (horizon.integration_step_s > horizon.output_step_s * (1 + 1e-12)) {
    return "horizon.integration_step_s: " + fmt(horizon.integration_step_s) + " must not exceed output_step_s (" +
           fmt(horizon.output_step_s) + ")";
  }
  auto is_multiple = [](double big, double small) {
    const double k = big / small;
    return std::abs(k - std::round(k)) < 1e-9 * std::max(1.0, k);
  };
  if (!is_multiple(horizon.output_step_s, horizon.integration_step_s)) {
    return "horizon.output_step_s: " + fmt(horizon.output_step_s) + " must be a whole multiple of integration_step_s (" +
           fmt(horizon.integration_step_s) + ")";
  }
  if (!is_multiple(horizon.duration_s, horizon.output_step_s)) {
    return "horizon.duration_s: " + fmt(horizon.duration_s) + " must be a whole multiple of output_step_s (" +
           fmt(horizon.output_step_s) + ")";
  }
  if (guidance.slew_time_s > horizon.duration_s) {
    return "guidance.slew_time_s: " + fmt(guidance.slew_time_s) + " s is longer than the horizon (" +
           fmt(horizon.duration_s) + " s); the target would not be centred by tf";
  }
  const double range_min_sq = relative_orbit.rho_y_m * relative_orbit.rho_y_m;
  if (std::abs(relative_orbit.rho_x_m) < 1e-3 && std::abs(relative_orbit.rho_z_m) < 1e-3 && range_min_sq < 1e-6) {
    return "relative_orbit: rho_x_m, rho_y_m and rho_z_m are all zero; the ego would sit on the target";
  }
  if (!(render.sun_direction_N.norm() > 1e-9)) return "render.sun_direction_N: must be a non-zero direction";
  {
    const int n = static_cast<int>(std::lround(std::sqrt(static_cast<double>(render.samples_per_pixel))));
    if (n * n != render.samples_per_pixel) {
      return "render.samples_per_pixel: " + std::to_string(render.samples_per_pixel) +
             " is not a square (stratified N x N samples: 1, 4, 9, 16, ...)";
    }
  }
  // The campaigns fly the loop the certificate covers (docs/theory.md § Sampled-data feedback):
  // frames at every node time and at most h apart, so h is at most an interval and each
  // campaign's period divides the interval and is at most h.
  // The campaigns apply a frame's measurement latency_s after its exposure, before the next frame.
  for (const auto& [name, rate] : {std::pair<const char*, double>{"verify.control_rate_hz", verify.control_rate_hz},
                                   {"verify.vision_rate_hz", verify.vision_rate_hz}}) {
    if (uncertainty.latency_s * rate >= 1.0) {
      return "uncertainty.latency_s: " + fmt(uncertainty.latency_s) + " s is not shorter than the frame period of " + name +
             " (" + fmt(1.0 / rate) + " s); the Monte Carlo flies one frame in flight at a time";
    }
  }
  if (synthesis.control_period_s > 0.0) {
    const double h = synthesis.control_period_s, dt_node = horizon.duration_s / (horizon.nodes - 1);
    if (h > dt_node * (1 + 1e-12)) {
      return "synthesis.control_period_s: " + fmt(h) + " s is longer than one interval of the funnel (" + fmt(dt_node) +
             " s = horizon.duration_s / (horizon.nodes - 1))";
    }
    for (const auto& [name, rate] : {std::pair<const char*, double>{"verify.control_rate_hz", verify.control_rate_hz},
                                     {"verify.vision_rate_hz", verify.vision_rate_hz}}) {
      if (rate * h < 1.0 - 1e-9) {
        return std::string(name) + ": " + fmt(rate) + " Hz takes frames further apart than the certified period " +
               "synthesis.control_period_s = " + fmt(h) + " s (needs at least " + fmt(1.0 / h) + " Hz)";
      }
      if (!is_multiple(dt_node * rate, 1.0)) {
        return std::string(name) + ": " + fmt(rate) + " Hz does not take a frame at every node (the interval " + fmt(dt_node) +
               " s must be a whole number of periods; the certificate needs a frame at every node time)";
      }
    }
  }
  // (1 − α)^M ≤ δ: with no flight above the order statistic the statement needs at least this
  // many flights (docs/theory.md § Per-flight statement).
  if (verify.flight_runs > 0 && verify.flight_runs * std::log1p(-verify.flight_alpha) > std::log(verify.flight_delta)) {
    const long least = std::lround(std::ceil(std::log(verify.flight_delta) / std::log1p(-verify.flight_alpha)));
    return "verify.flight_runs: " + std::to_string(verify.flight_runs) + " flights cannot state flight_alpha = " +
           fmt(verify.flight_alpha) + " at flight_delta = " + fmt(verify.flight_delta) + " (needs at least " + std::to_string(least) +
           ": (1 - flight_alpha)^flight_runs <= flight_delta)";
  }
  if (train.shards > train.batch) {
    return "train.shards: " + std::to_string(train.shards) + " exceeds train.batch = " + std::to_string(train.batch) +
           " (every gradient shard holds at least one image of the batch)";
  }
  if (orbit.j2 && orbit.truth_model != TruthModel::kTwoBody) {
    return "orbit.j2: J2 is only modelled by truth_model = \"two-body\" (truth_model is \"" +
           std::string(EnumName(orbit.truth_model)) + "\")";
  }
  return std::nullopt;
}

Scenario ParseScenario(const std::string& toml_text, const std::string& source) {
  return ParseScenarioOver(DefaultScenario(), toml_text, source);
}

Scenario ParseScenarioOver(const Scenario& base, const std::string& toml_text, const std::string& source) {
  Parser parser(source);
  std::map<std::string, const toml::node*> where;
  Scenario s = parser.Parse(toml_text, &where, base);
  if (auto err = s.Validate()) {
    // Point at the line of the named field when the file set it.
    const std::string field = err->substr(0, err->find(':'));
    auto it = where.find(field);
    std::ostringstream os;
    os << source;
    if (it != where.end() && it->second->source().begin) {
      os << ":" << it->second->source().begin.line << ":" << it->second->source().begin.column;
    }
    os << ": " << *err;
    throw InputError(OneLine(os.str()));
  }
  return s;
}

Scenario WithOverrides(const Scenario& base, const std::vector<std::pair<std::string, std::string>>& overrides,
                       const std::string& source) {
  // Each override is parsed on its own, in order: TOML forbids re-opening a table, and two
  // overrides may name the same section.
  Scenario s = base;
  for (const auto& [dotted, value] : overrides) {
    const auto dot = dotted.find('.');
    if (dot == std::string::npos || dot == 0 || dot + 1 == dotted.size() || dotted.find('.', dot + 1) != std::string::npos) {
      throw InputError(OneLine(source + ": " + dotted + ": an override names one field as section.key"));
    }
    s = ParseScenarioOver(s, "[" + dotted.substr(0, dot) + "]\n" + dotted.substr(dot + 1) + " = " + value + "\n",
                          source + " (" + dotted + ")");
  }
  return s;
}

Scenario LoadScenario(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) {
    // An ifstream opens a directory without error and reads nothing, which would pass for an
    // empty (all-default) scenario.
    throw InputError(OneLine("--scenario: '" + path + "' is a directory, not a scenario file"));
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(OneLine("--scenario: cannot open scenario file '" + path + "' (no such file or not readable)"));
  std::ostringstream ss;
  ss << in.rdbuf();
  Scenario s = ParseScenario(ss.str(), path);
  // The mesh is named relative to the scenario file, so that a scenario and its mesh move together.
  namespace fs = std::filesystem;
  if (!s.target.mesh.empty() && fs::path(s.target.mesh).is_relative()) {
    s.target.mesh = fs::absolute(fs::path(path).parent_path() / s.target.mesh).lexically_normal().string();
  }
  // Checked here, not when the renderer first opens it: `scenario --check` and the stages before
  // the dataset would otherwise accept a scenario the dataset stage cannot run.
  if (!s.target.mesh.empty() && !fs::is_regular_file(s.target.mesh, ec)) {
    throw InputError(OneLine(path + ": target.mesh: '" + s.target.mesh + "' is not a file (the path is relative to the scenario file)"));
  }
  return s;
}

std::string ScenarioToToml(const Scenario& s_in, bool with_comments) {
  Scenario s = s_in;
  std::ostringstream os;
  if (with_comments) {
    os << "# RCVS scenario (TOML).  Every field is optional: a missing field takes the value shown.\n"
       << "# Units are in the comment above each field; angles named *_deg are in degrees.\n";
  }
  std::string current;
  for (const auto& f : Fields()) {
    if (f.section != current) {
      if (!current.empty() || with_comments) os << "\n";
      os << "[" << f.section << "]\n";
      current = f.section;
    }
    if (with_comments) {
      os << "# " << f.doc;
      if (!f.unit.empty()) os << " [" << f.unit << "]";
      const std::string range = RangeText(f);
      if (!range.empty()) os << "; " << range;
      os << "\n";
    }
    os << f.key << " = " << FormatValue(f, s) << "\n";
  }
  return os.str();
}

std::string SectionToToml(const Scenario& s_in, const std::string& section) {
  Scenario s = s_in;
  std::ostringstream os;
  os << "[" << section << "]\n";
  bool found = false;
  for (const auto& f : Fields()) {
    if (f.section != section) continue;
    found = true;
    os << f.key << " = " << FormatValue(f, s) << "\n";
  }
  if (!found) throw std::invalid_argument("SectionToToml: no scenario section named '" + section + "'");
  return os.str();
}

std::string ScenarioFieldsMarkdown() {
  // A "|" inside a cell (as in "|u_i| <= u_max") would end the cell.
  auto cell = [](const std::string& text) {
    std::string out;
    for (const char c : text) out += (c == '|') ? std::string("\\|") : std::string(1, c);
    return out;
  };
  Scenario s = DefaultScenario();
  std::ostringstream os;
  os << "| field | type | unit | default | admissible | meaning |\n|---|---|---|---|---|---|\n";
  for (const auto& f : Fields()) {
    std::string range = RangeText(f);
    if (f.unit_vector) range = "non-zero (normalised)";
    os << "| `" << f.Name() << "` | " << TypeName(f) << " | " << (f.unit.empty() ? "-" : f.unit) << " | `"
       << FormatValue(f, s) << "` | " << (range.empty() ? "-" : cell(range)) << " | " << cell(f.doc) << " |\n";
  }
  return os.str();
}

}  // namespace rcvs
