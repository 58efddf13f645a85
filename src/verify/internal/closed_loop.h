// The closed loop shared by the model-error and the vision Monte Carlo campaigns (verify.h):
// u = ū(t) + D_u⁻¹ K̃(t) ŷ(t), ŷ the frame's measurement ỹ_k propagated over one period, on the nonlinear
// attitude dynamics of Eq. 57, with the funnel (V = η̃ᵀ Q̃(t)⁻¹ η̃ ≤ 1) and control-ellipsoid
// (ξ̃ᵀ R̃_max(t)⁻¹ ξ̃ ≤ 1) bookkeeping of every run.  A campaign only decides where the scaled
// measurement ỹ = D (x̂ − x̄(t)) = η̃ + ẽ of each step comes from.
#pragma once

#include <cmath>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "camera/fov.h"
#include "core/parallel.h"
#include "funnel/qproblem.h"
#include "guidance/pointing.h"
#include "verify/verify.h"

namespace rcvs::verify::internal {

/// What one run of a campaign records.
struct LoopRun {
  int index = 0;                       ///< [-] run index
  Vec6 x = Vec6::Zero();               ///< [-, rad/s] true state [σ_BN; ω_BN_B] at the current step
  Vec3 u_held = Vec3::Zero();          ///< [N·m] command of the last control period
  bool keep = false;                   ///< the run's trajectory is kept (mc_trajectories.csv)
  bool in_funnel = true, in_control = true;
  double max_V = 0.0, max_c = 0.0, terminal_deg = 0.0, max_torque = 0.0;
  double max_rate = 0.0;               ///< [rad/s] max_t max_i |ω_i|
  double max_off_boresight_deg = 0.0;  ///< [deg] max_t angle of the target off the boresight
  double outside_fov_s = 0.0;          ///< [s] time with the target outside the image's border planes (camera::FovBorderPlanes)
  Vec3 max_rate_axis = Vec3::Zero();   ///< [rad/s] max_t |ω_i| per body axis
  double max_fov = -INFINITY;          ///< [-] max_t FovConstraint (the synthesis's field-of-view model; ≤ 0 inside)
  bool within_rate_limit = true, within_fov = true;
  std::string why;                     ///< the first failure, described
  std::vector<McTrajectorySample> kept;
  // The run's real world, drawn in its set of [uncertainty] (docs/theory.md § The real world in
  // the proof): inertia, each wheel's scale and bias, a residual torque, the frames' latency and
  // how often they are lost.
  Mat3 J = Mat3::Identity(), J_inv = Mat3::Identity();  ///< [kg·m²] the true inertia and its inverse
  Vec3 wheel_scale = Vec3::Zero();     ///< [-] s_i: applied (1 + s_i)u_i + b_i
  Vec3 wheel_bias = Vec3::Zero();      ///< [N·m] b_i
  Vec3 tau_residual = Vec3::Zero();    ///< [N·m] constant residual torque (body axes)
  double latency_s = 0.0;              ///< [s] exposure to torque of every frame after the first
  bool corner = false;                 ///< the run's world at its set's corners (lose every frame it may)
  double loss_probability = 0.0;       ///< [-] a frame is lost with this probability (at most k in a row)
  int lost_in_row = 0;                 ///< frames lost since the last one received
  Vec6 y_active = Vec6::Zero();        ///< the prediction the law applies (the last frame received)
  std::uint64_t loss_state = 0;        ///< the frame-loss stream's state
};

/// One control step of a run, as Observe() found it.
struct LoopStep {
  long k = 0;                  ///< [-] step index
  double t = 0.0;              ///< [s]
  Vec6 xbar = Vec6::Zero();    ///< x̄(t)
  Vec6 eta_s = Vec6::Zero();   ///< η̃ = D (x − x̄(t))
  Mat6 Qinv = Mat6::Identity();  ///< Q̃(t)⁻¹
  MatX K;                      ///< K̃(t) = Ỹ(t) Q̃(t)⁻¹ (3×6, scaled)
  int interval = 0;            ///< j with t in [t_j, t_j+1]
  double sg = 0.0;             ///< FOH weight on the interval
  bool last = false;           ///< t = T: nothing to apply
  double V = 0.0;              ///< η̃ᵀ Q̃⁻¹ η̃
  double off_boresight_deg = 0.0;  ///< [deg] the target's angle off +x_B at the run's state
};

class ClosedLoop {
 public:
  /// opt.control_rate_hz, runs, boundary_fraction, record_runs and record_rate_hz are used.
  ClosedLoop(const funnel::FunnelProblem& problem, const funnel::QProblemSolution& sol, const std::vector<Mat3>& R_max,
             const MonteCarloOptions& opt);

  long steps() const { return steps_; }    ///< control periods; steps are k = 0..steps()
  double dt() const { return dt_; }        ///< [s]
  const funnel::FunnelProblem& problem() const { return p_; }

  /// The per-run stream: seeds the initial deviation (and, for the model campaign, the errors).
  std::mt19937_64 RunRng(int r) const;
  /// Run r starting at x̄(0) + D⁻¹ L₀ v with Q̃(0) = L₀L₀ᵀ and v uniform in the unit ball, or on
  /// its boundary for the first round(boundary_fraction · runs) runs.
  LoopRun Start(int r, std::mt19937_64& rng) const;

  /// V at the run's current state and step k (funnel check; at t = T also the last kept sample).
  LoopStep Observe(LoopRun* run, long k) const;
  /// The certified sampled-data law (docs/theory.md § Sampled-data feedback): the measurement
  /// ỹ of this step propagated over [t, t + dt) by dŷ/ds = (Ã(s) + B̃K̃(s))ŷ, the command
  /// u(s) = ū(s) + D_u⁻¹ K̃(s) ŷ(s); Eq. 57 and the predictor integrated together with RK4 at
  /// ≤ horizon.integration_step_s (at least 2 sub-steps); the torque room and the torque
  /// are checked at every sub-step.
  void Apply(LoopRun* run, const LoopStep& step, const Vec6& y_s) const;
  /// Holds the torque u_B over [t, t + dt) and integrates (the uncertified baseline's law), with
  /// the same bookkeeping as Apply: ξ̃ = D_u (u − ū(t)) against R_max, the torque, the funnel.
  void ApplyTorque(LoopRun* run, const LoopStep& step, const Vec3& u_B) const;
  /// ω̇ and σ̇ of the run's true spacecraft under the commanded torque u_B at t: its inertia, its
  /// wheels, the gravity gradient of the orbit and the residual torque (Eq. 57 when [uncertainty]
  /// is all zero).
  Vec6 TruthRhs(const LoopRun& run, double t, const Vec6& x, const Vec3& u_B) const;
  /// Terminal pointing error.
  void Finish(LoopRun* run) const;

  /// The campaign's statistics (runs in index order; kept trajectories moved out).
  MonteCarloResult Summarize(const std::string& campaign, std::vector<LoopRun>* runs) const;

 private:
  const funnel::FunnelProblem& p_;
  const funnel::QProblemSolution& sol_;
  const std::vector<Mat3>& R_max_;
  MonteCarloOptions opt_;
  guidance::PointingGuidance guidance_;
  /// ξ̃ = D_u(u − ū(t)) against R_max(t) (each axis, ξ̃_i² ≤ R̃_ii(t)) and the torque's peak.
  void CheckControl(LoopRun* run, double t, const Vec3& u_B) const;
  /// The period's first command: control check, held-command record, kept sample.
  void Record(LoopRun* run, const LoopStep& step, const Vec3& u0_B) const;

  double T_ = 0.0, dt_ = 0.0, omega_max_ = 0.0;
  double inertia_fraction_ = 0.0;   ///< f of the inertia set (funnel::InertiaSetOf)
  Mat3 inertia_sqrt_ = Mat3::Zero();  ///< J̄^½
  camera::FovBorder fov_border_;
  long steps_ = 0, every_ = 1;
  int substeps_ = 2, n_keep_ = 0, stride_ = 0, n_boundary_ = 0;
  Mat6 D_, Dinv_;
  Mat3 Duinv_;
  Mat6 L0_;
};

}  // namespace rcvs::verify::internal
