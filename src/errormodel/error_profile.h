// The perception error bound used by the synthesis (paper Sect. II.B, Eq. 12; docs/errormodel.md):
//   ‖D e‖ ≤ s(t) ‖D η‖ + l(t),    l(t) = r s(t) + γ(t),
// per time stamp, in the scaled norm of the synthesis (D = diag(1/σ_s I, 1/ω_s I)).  Until a
// learned model exists (error_model.json, stage errmodel) the synthesis uses the documented
// synthetic profile below.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "core/scenario.h"
#include "core/types.h"
#include "guidance/nominal.h"

namespace rcvs::errormodel {

/// The channels of the direction-aware bound (docs/theory.md § Per-channel error model): the
/// rows of the orthogonal basis T(σ̄) of ErrorChannelBasis grouped as roll about the boresight
/// (+x_B, row 0), line of sight (rows 1–2) and rate (rows 3–5).
inline constexpr int kNumErrorChannels = 3;
enum class ErrorChannel { kRoll = 0, kLineOfSight = 1, kRate = 2 };
const char* ErrorChannelName(int c);
int ErrorChannelFirstRow(int c);
int ErrorChannelSize(int c);
/// T(σ̄) (6×6, orthogonal): rows 0–2 = B(σ̄)ᵀ/(1 + |σ̄|²) on the MRP part (a small rotation δθ_B
/// of the body gives δσ = ¼B(σ̄)δθ_B and BᵀB = (1 + |σ̄|²)²I, so these rows read
/// (1 + |σ̄|²)δθ_B/4 in body axes), rows 3–5 = I on the rate part.  The scaling D is uniform on each part, so T applies to scaled vectors as well.
Mat6 ErrorChannelBasis(const Vec3& sigma_nom);

/// One channel's bound ‖P_c ẽ‖ ≤ s_c‖η̃‖ + l_c per stamp (P_c: its rows of T(σ̄(t))).
struct ChannelProfile {
  std::vector<double> s;
  std::vector<double> l;
};

/// The split-conformal calibration of a learned bound on the held-out S2 samples (docs/theory.md
/// § Calibrated error bound): with probability ≥ 1 − δ over the S2 draw, a fresh measurement
/// drawn like S2 exceeds the (scaled) bound with probability ≤ α.
struct ErrorCalibration {
  double alpha = 0.0;            ///< [-] per-measurement exceedance probability α
  double delta = 0.0;            ///< [-] 1 − δ: confidence over the calibration draw
  int n = 0;                     ///< [-] calibration samples (S2)
  int allowed_exceedances = 0;   ///< [-] j: the largest with P(Bin(n, α) ≤ j) ≤ δ
  double factor = 1.0;           ///< [-] c_cal = max(1, r_(n−j)), applied to every s and l
  int exceedances_before = 0;    ///< [-] S2 samples with score > 1 before the factor
  int measurements_per_run = 0;  ///< [-] N: measurements of one vision run (horizon × verify.vision_rate_hz)
  double vision_rate_hz = 0.0;   ///< [Hz] the rate N was counted at
  double per_run_bound = 0.0;    ///< [-] min(1, N α): the union bound on one run's exceedance probability
};

struct ErrorProfile {
  std::string source = "none";  ///< "synthetic" or "learned"
  double r = 0.0;               ///< [-] safe-set radius (scaled)
  std::vector<double> t;        ///< [s] time stamps, increasing
  std::vector<double> s;        ///< [-] slope bound per stamp
  std::vector<double> gamma;    ///< [-] training error bound per stamp
  std::vector<double> l;        ///< [-] offset l = r s + γ per stamp
  /// Direction-aware bounds, kNumErrorChannels entries (or none: then every channel is bounded
  /// by the scalar bound, which is valid because ‖P_c ẽ‖ ≤ ‖ẽ‖).
  std::vector<ChannelProfile> channels;
  std::vector<Vec3> sigma_nom;  ///< per stamp with channels: σ̄(t) of the basis T(σ̄) the channels use
  /// Set when s, l (and the channels') carry the calibration factor; absent in synthetic
  /// profiles and in files written before the calibration existed.
  std::optional<ErrorCalibration> calibration;

  /// The channels, filled with the scalar bound when the profile has none.
  std::vector<ChannelProfile> ChannelsOrScalar() const;

  /// Bounds on [t0, t1]: the maximum over the stamps whose time cells meet [t0, t1] (core/stamp_cells.h:
  /// a stamp's bound is calibrated on S2 samples drawn over its whole cell).
  double MaxSlope(double t0, double t1) const;
  double MaxOffset(double t0, double t1) const;
  double MaxChannelSlope(int c, double t0, double t1) const;
  double MaxChannelOffset(int c, double t0, double t1) const;
  /// The uniform baseline: one s and one l for the whole horizon (their maxima).
  ErrorProfile Uniform() const;
  /// One-line message if the profile is unusable (sizes, negative or non-finite values).
  [[nodiscard]] std::optional<std::string> Validate() const;
};

/// s(t) = s0 (ρ(t)/ρ_ref)^p, l(t) = l0 (ρ(t)/ρ_ref)^p at every nominal row, γ = max(0, l − r s).
ErrorProfile SyntheticErrorProfile(const Scenario& s, const guidance::NominalTrajectory& nominal);

}  // namespace rcvs::errormodel
