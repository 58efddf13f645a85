// The data of the funnel synthesis (docs/theory.md § Coordinates and scaling, § Dynamics and
// structured nonlinearity), in scaled coordinates:
//   η̃ = D η,  D = diag(1/σ_s I₃, 1/ω_s I₃);   ξ̃ = D_u ξ,  D_u = I₃/u_max.
// The linearised error dynamics η̇ = A(t)η + Bξ + g become η̃̇ = Ã η̃ + B̃ ξ̃ + g̃ with
// Ã = D A D⁻¹, B̃ = D B D_u⁻¹, g̃ = D g.  A(t) is first-order hold between the nodes (the
// certified model, docs/funnel.md); the remainder g is taken against that A, so the M-problem's γ
// also covers the difference between the FOH and the exact Jacobian.
//
// Nonlinearity channel g̃ = E w, w = Δ F η̃, ‖Δ‖₂ ≤ γ (docs/theory.md § Nonlinearity channels):
//   kPaper  (paper §IV, n_h = 4 channels of size 3): F = [I 0; I I; I I; I I] (12×6),
//           E = [I 0 0 0; 0 I I I] (6×12);
//   kDirect E = F = I₆, so γ bounds ‖g̃‖/‖η̃‖ itself.
// G = 0, G̃ = 0 in both: g depends on the true η only (f is affine in u and B is constant), so
// the perception error enters only through the exact channel B K e.
#pragma once

#include <array>
#include <string>
#include <string_view>
#include <vector>

#include "core/scenario.h"
#include "core/types.h"
#include "dynamics/attitude.h"
#include "errormodel/error_profile.h"
#include "guidance/nominal.h"

namespace rcvs::funnel {

struct FunnelNode {
  double t = 0.0;                   ///< [s]
  Vec3 sigma_nom = Vec3::Zero();    ///< σ̄_BN
  Vec3 omega_nom = Vec3::Zero();    ///< ω̄_BN_B [rad/s]
  Vec3 u_nom = Vec3::Zero();        ///< ū_B [N·m]
  Mat6 A_phys = Mat6::Zero();       ///< exact ∂f/∂x at the node, physical units
  Mat6 A = Mat6::Zero();            ///< scaled D A D⁻¹
  /// GainSource::kTracking: the fixed gain ∂u/∂x of the nominal tracking law at the node,
  /// physical (N·m per unit of x) and scaled K̃ = D_u K D⁻¹ (3×6).  Empty for kLmi.
  MatX K_fixed_phys;
  MatX K_fixed;
};

// The gain schedule and the nonlinearity channel are the scenario's choices (core/scenario.h),
// named by their tables there.
using ::rcvs::GainSource;
using ::rcvs::NonlinearityChannel;

/// The gain the certified law applies at weight w ∈ [0, 1] of an interval, in the coordinates
/// K, Y and Q are given in (docs/theory.md § Fixed-gain funnel): kTracking, the first-order hold
/// of the nodes' K; kLmi, K = Y(w) Q(w)⁻¹ with Y and Q held.  The one rule the certificate and
/// its readers (the report) share; K0, K1 are read for kTracking only, Y0, Y1, Q0, Q1 for kLmi only.
MatX HeldGain(GainSource gain, const MatX& K0, const MatX& K1, const MatX& Y0, const MatX& Y1, const Mat6& Q0,
              const Mat6& Q1, double w);

/// Per-interval constants (interval j spans nodes j and j+1).
struct FunnelInterval {
  double s = 0.0;  ///< max slope bound on the interval
  double l = 0.0;  ///< max offset bound on the interval
  /// Per-channel bounds ‖P_c ẽ‖ ≤ s_c‖η̃‖ + l_c on the whole interval, with P_c the rows of the
  /// interval's constant basis T = T(σ̄(t_mid)): the stamps' bounds (in their own bases T(σ̄(t_i)))
  /// plus the basis rotation δ_c·(Σ s, Σ l) (docs/theory.md § Per-channel error model).
  std::array<double, 3> s_c{};
  std::array<double, 3> l_c{};
  /// The stamps' own per-channel bounds before the basis rotation's widening (s_c = s_c_own +
  /// δ Σ s_c_own): a margin per channel scales these first (SampledDataErrorBounds).
  std::array<double, 3> s_c_own{};
  std::array<double, 3> l_c_own{};
  double basis_rotation = 0.0;  ///< δ ≥ ‖T(σ̄(t)) − T‖₂ at the interval's stamps and every t of the interval
  Mat6 basis = Mat6::Identity();
};

/// The interval's per-channel bound with each bound's own margin m (in the order of
/// SynthesisConfig::BoundMargins: the scalar bound, then the channels): a channel's margin scales
/// the stamps' own bound before the basis rotation δ mixes the channels,
/// s_c = m_c s_c,own + δ Σ_c' m_c' s_c',own and likewise l_c (docs/theory.md § Per-flight statement,
/// "Margins by bound"); every m = 1 gives the interval's s_c, l_c bit for bit.
void MarginedChannelBounds(const FunnelInterval& iv, const std::array<double, 4>& m, std::array<double, 3>* s_c,
                           std::array<double, 3>* l_c);

class FunnelProblem {
 public:
  /// `channel`: the nonlinearity channel (synthesis.nonlinearity_channel resolved; "auto" is
  /// the caller's choice between the two).
  FunnelProblem(const Scenario& s, const guidance::NominalTrajectory& nominal, const errormodel::ErrorProfile& errors,
                NonlinearityChannel channel = NonlinearityChannel::kPaper, GainSource gain = GainSource::kLmi);

  const Scenario& scenario() const { return scenario_; }
  const std::vector<FunnelNode>& nodes() const { return nodes_; }
  const std::vector<FunnelInterval>& intervals() const { return intervals_; }
  int num_nodes() const { return static_cast<int>(nodes_.size()); }
  const errormodel::ErrorProfile& errors() const { return errors_; }
  const guidance::NominalInterpolator& nominal() const { return nominal_; }
  const dynamics::RigidBody& body() const { return body_; }
  /// [m] the largest ego–target range of the nominal's rows (the gravity gradient's R_min).
  double max_range_m() const { return max_range_m_; }

  /// synthesis.margin_* in the order of SynthesisConfig::BoundMargins (scalar, then the channels).
  std::array<double, 4> bound_margins() const { return scenario_.synthesis.BoundMargins(); }

  const Mat6& D() const { return D_; }          ///< state scaling (diagonal)
  const Mat3& Du() const { return Du_; }        ///< control scaling (diagonal)
  const Mat63& B() const { return B_; }         ///< scaled input matrix (constant)
  const Mat63& B_phys() const { return B_phys_; }
  NonlinearityChannel channel() const { return channel_; }
  GainSource gain_schedule() const { return gain_; }
  bool fixed_gain() const { return gain_ == GainSource::kTracking; }
  /// [s] h = synthesis.control_period_s: the longest time between two frames the funnel covers
  /// (the frames include every node time).
  double control_period() const { return scenario_.synthesis.control_period_s; }
  /// [s] the oldest measurement the law may be applying at any t: (k + 1)h + τ̄ with k =
  /// uncertainty.dropped_frames and τ̄ = uncertainty.latency_s (docs/theory.md § The real world in
  /// the proof); the sampled-data hold covers a prediction over this long.
  double measurement_age() const { return scenario_.uncertainty.MeasurementAge(control_period()); }
  /// [s] how long before an interval's start the frame fed back in it may have been exposed: 0
  /// when every node's frame arrives on time, else the measurement age.  Each interval's error
  /// bound and hold constants cover [t_j − reach back, t_j+1].
  double frame_reach_back() const { return scenario_.uncertainty.LateOrLostFrames() ? measurement_age() : 0.0; }
  /// Fixed gain K̃(t) (scaled, first-order hold between the nodes); only when fixed_gain().
  MatX FixedGainAt(double t) const;
  const MatX& E() const { return E_; }
  const MatX& F() const { return F_; }
  const MatX& G() const { return G_; }
  const MatX& G_tilde() const { return G_tilde_; }

  /// Scaled FOH Ã(t).
  Mat6 A_at(double t) const;
  /// Index j of the interval containing t and the FOH weight σ ∈ [0, 1].
  int IntervalAt(double t, double* sigma) const;

  /// Scaled remainder g̃(η̃, t) = D [f(x̄ + η, ū) − f(x̄, ū) − A_FOH(t) η] (independent of ξ).
  Vec6 Remainder(const Vec6& eta_scaled, double t) const;

 private:
  Scenario scenario_;
  errormodel::ErrorProfile errors_;
  guidance::NominalInterpolator nominal_;
  dynamics::RigidBody body_;
  std::vector<FunnelNode> nodes_;
  std::vector<FunnelInterval> intervals_;
  Mat6 D_, Dinv_;
  Mat3 Du_;
  Mat63 B_, B_phys_;
  NonlinearityChannel channel_;
  GainSource gain_;
  double max_range_m_ = 0.0;
  MatX E_, F_, G_, G_tilde_;
};

}  // namespace rcvs::funnel
