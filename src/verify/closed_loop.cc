#include "verify/internal/closed_loop.h"

#include <algorithm>
#include <cmath>

#include "camera/fov.h"
#include "dynamics/integrator.h"
#include "dynamics/mrp.h"
#include "dynamics/truth.h"
#include "funnel/mproblem.h"
#include "funnel/qmax.h"
#include "funnel/remainder_bound.h"
#include "core/interp.h"
#include "core/stats.h"

namespace rcvs::verify::internal {

ClosedLoop::ClosedLoop(const funnel::FunnelProblem& p, const funnel::QProblemSolution& sol, const std::vector<Mat3>& R_max,
                       const MonteCarloOptions& opt)
    : p_(p), sol_(sol), R_max_(R_max), opt_(opt), guidance_(p.scenario()) {
  T_ = p.nodes().back().t;
  dt_ = 1.0 / opt.control_rate_hz;
  steps_ = std::lround(T_ / dt_);
  substeps_ = std::max(2, static_cast<int>(std::ceil(dt_ / p.scenario().horizon.integration_step_s - 1e-9)));
  // Kept trajectories: every `stride`-th run (at most record_runs), every `every`-th control step.
  n_keep_ = std::clamp(opt.record_runs, 0, opt.runs);
  stride_ = n_keep_ > 0 ? opt.runs / n_keep_ : 0;
  every_ = std::max(1L, std::lround(opt.control_rate_hz / std::max(opt.record_rate_hz, 1e-9)));
  n_boundary_ = static_cast<int>(std::lround(opt.boundary_fraction * opt.runs));
  D_ = p.D();
  Dinv_ = D_.inverse();
  Duinv_ = p.Du().inverse();
  L0_ = Eigen::LLT<Mat6>(sol.Q[0]).matrixL();
  // The image's border planes the certificate proves the field of view against: a direction on
  // the inner side of all four satisfies the field-of-view constraint.
  fov_border_ = camera::FovBorderPlanes(p.scenario().camera, p.scenario().constraints.fov_margin_deg);
  omega_max_ = p.scenario().constraints.omega_max_rad_s;
  const funnel::InertiaSet inertia = funnel::InertiaSetOf(p.scenario());
  inertia_fraction_ = inertia.fraction;  // the runs' ‖Δ̂‖₂ at the corners
  inertia_sqrt_ = inertia.sqrt_J;
}

std::mt19937_64 ClosedLoop::RunRng(int r) const {
  return std::mt19937_64(opt_.seed * 2654435761ull + static_cast<std::uint64_t>(r));
}

LoopRun ClosedLoop::Start(int r, std::mt19937_64& rng) const {
  LoopRun run;
  run.index = r;
  const bool boundary = r < n_boundary_;
  const Vec6 eta0_s = L0_ * funnel::SampleUnitBall6(rng, boundary) * (boundary ? (1.0 - 1e-9) : 1.0);
  run.x = p_.nominal().State(0.0) + Dinv_ * eta0_s;
  run.u_held = p_.nominal().Torque(0.0);
  run.keep = stride_ > 0 && r % stride_ == 0 && r / stride_ < n_keep_;
  // The run's world, from its own stream (the start and the errors keep theirs): every other run
  // at its set's corners (J = J̄^½(I + Δ̂)J̄^½ with Δ̂'s eigenvalues ±f, |s_i| = s̄, |b_i| = b̄, ‖τ_res‖ = τ̄,
  // the latency τ̄, k of every k + 1 frames lost), the others inside it.
  const UncertaintyConfig& u = p_.scenario().uncertainty;
  std::mt19937_64 w(opt_.seed * 0x9E3779B97F4A7C15ull + 0x7275C1D0ull + static_cast<std::uint64_t>(r));
  std::uniform_real_distribution<double> U(0.0, 1.0);
  auto sign = [&]() { return U(w) < 0.5 ? -1.0 : 1.0; };
  run.corner = r % 2 == 0;
  auto amount = [&]() { return run.corner ? sign() : 2.0 * U(w) - 1.0; };
  const Mat3& J0 = p_.body().J();
  // A random rotation from the stream: the QR of a Gaussian matrix.
  std::normal_distribution<double> N(0.0, 1.0);
  Mat3 G;
  for (int i = 0; i < 9; ++i) G(i % 3, i / 3) = N(w);
  const Mat3 Rot = Eigen::HouseholderQR<Mat3>(G).householderQ();
  const Vec3 eig(amount(), amount(), amount());
  // J = J̄ + J̄^½ Δ̂ J̄^½ (= J̄^½(I + Δ̂)J̄^½), written so that f = 0 is J̄ bit for bit.
  run.J = J0 + inertia_sqrt_ * (inertia_fraction_ * Rot * eig.asDiagonal() * Rot.transpose()) * inertia_sqrt_;
  run.J = 0.5 * (run.J + run.J.transpose());
  run.J_inv = run.J.inverse();
  for (int i = 0; i < 3; ++i) {
    run.wheel_scale[i] = u.actuator_scale * amount();
    run.wheel_bias[i] = u.actuator_bias_Nm * amount();
  }
  Vec3 dir;
  for (int i = 0; i < 3; ++i) dir[i] = N(w);
  const double tn = dir.norm();
  run.tau_residual = tn > 0.0 ? Vec3(u.torque_residual_Nm * (run.corner ? 1.0 : U(w)) * dir / tn) : Vec3::Zero();
  run.latency_s = u.latency_s * (run.corner ? 1.0 : U(w));
  run.loss_probability = u.dropped_frames > 0 ? (run.corner ? 1.0 : 0.25) : 0.0;
  run.loss_state = w();
  return run;
}

Vec6 ClosedLoop::TruthRhs(const LoopRun& run, double t, const Vec6& x, const Vec3& u_B) const {
  Vec3 tau = u_B + run.wheel_scale.cwiseProduct(u_B) + run.wheel_bias + run.tau_residual;
  if (p_.scenario().uncertainty.gravity_gradient) {
    // τ_gg = 3μ/R³ r̂ × J r̂, r̂ the ego's direction from the Earth's centre in B (the target on its
    // circular orbit, the ego at the nominal's HCW offset from it).
    const OrbitConfig& o = p_.scenario().orbit;
    const Vec3 r_H = Vec3(o.SemiMajorAxis(), 0.0, 0.0) + guidance_.orbit().Position(t);
    const double R = r_H.norm();
    const Vec3 r_B = dynamics::MrpToDcm(x.head<3>()) * (dynamics::CircularHillDcm(o, t).transpose() * (r_H / R));
    tau += 3.0 * o.mu_m3_s2 / (R * R * R) * r_B.cross(run.J * r_B);
  }
  Vec6 f;
  f.head<3>() = dynamics::MrpRate(x.head<3>(), x.tail<3>());
  const Vec3 w = x.tail<3>();
  f.tail<3>() = run.J_inv * ((run.J * w).cross(w) + tau);
  return f;
}

LoopStep ClosedLoop::Observe(LoopRun* run, long k) const {
  LoopStep st;
  st.k = k;
  st.t = std::min(k * dt_, T_);
  st.last = k >= steps_;
  st.xbar = p_.nominal().State(st.t);
  st.eta_s = D_ * (run->x - st.xbar);
  const Mat6 Q = funnel::QAt(p_, sol_.Q, st.t);
  st.Qinv = Q.inverse();
  st.K = funnel::GainAt(p_, sol_, st.t);
  st.interval = p_.IntervalAt(st.t, &st.sg);
  st.V = st.eta_s.dot(st.Qinv * st.eta_s);
  run->max_V = std::max(run->max_V, st.V);
  const Vec3 rate = run->x.tail<3>().cwiseAbs();
  run->max_rate = std::max(run->max_rate, rate.maxCoeff());
  run->max_rate_axis = run->max_rate_axis.cwiseMax(rate);
  const double off = guidance_.PointingErrorDeg(run->x.head<3>(), st.t);
  st.off_boresight_deg = off;
  run->max_off_boresight_deg = std::max(run->max_off_boresight_deg, std::isfinite(off) ? off : INFINITY);
  if (!st.last) {
    const Vec3 t_C = dynamics::MrpToDcm(run->x.head<3>()) * guidance_.LineOfSightN(st.t);
    bool inside = true;
    for (const Vec3& n : fov_border_.normal) inside = inside && n.dot(t_C) >= 0.0;
    if (!inside) run->outside_fov_s += std::min(dt_, T_ - st.t);
  }
  // The limits the certificate claims for every state of E_Q(t) (docs/theory.md § Feasibility):
  // |ω_i| ≤ ω_max and the synthesis's field-of-view model; a run outside either fails, as a
  // torque above u_max does.
  const double fov = funnel::FovConstraintAlong(p_.scenario(), run->x.head<3>(), guidance_.LineOfSightN(st.t));
  run->max_fov = std::max(run->max_fov, std::isfinite(fov) ? fov : INFINITY);
  if (!(rate.maxCoeff() <= omega_max_) && run->within_rate_limit) {  // NaN counts as outside
    run->within_rate_limit = false;
    if (run->why.empty()) {
      run->why = "run " + std::to_string(run->index) + ": body rate above constraints.omega_max_rad_s at t = " +
                 std::to_string(st.t) + " s (|omega| = " + std::to_string(rate.maxCoeff()) + " rad/s)";
    }
  }
  if (!(fov <= 0.0) && run->within_fov) {
    run->within_fov = false;
    if (run->why.empty()) {
      run->why = "run " + std::to_string(run->index) + ": the target left the field of view at t = " + std::to_string(st.t) +
                 " s (" + std::to_string(off) + " deg off the boresight)";
    }
  }
  if (!(st.V <= 1.0 + 1e-6) && run->in_funnel) {  // NaN counts as outside
    run->in_funnel = false;
    run->why = "run " + std::to_string(run->index) + " left the funnel at t = " + std::to_string(st.t) +
               " s (V = " + std::to_string(st.V) + ")";
  }
  if (st.last && run->keep) {  // the command held to T
    run->kept.push_back({run->index, st.t, Dinv_ * st.eta_s, run->u_held, st.V, run->x.tail<3>(), off});
  }
  return st;
}

void ClosedLoop::Apply(LoopRun* run, const LoopStep& st, const Vec6& y_s) const {
  // The certified sampled-data law (docs/theory.md § Sampled-data feedback): the last frame
  // received, ỹ_k, propagated from its exposure with the certificate's linear closed loop,
  // dŷ/dt = (Ã(t) + B̃K̃(t))ŷ, and u(t) = ū(t) + D_u⁻¹K̃(t)ŷ(t).  With [uncertainty] (§ The real
  // world in the proof) a frame after the first may be lost (the run's probability, at most
  // dropped_frames in a row) and takes effect latency_s after its exposure: until then the
  // previous prediction is applied, while the new one is propagated from the exposure.  The
  // plant and both predictions are integrated together, so the command is the law's at every
  // RK4 stage.
  using X18 = Eigen::Matrix<double, 18, 1>;
  const int k_max = p_.scenario().uncertainty.dropped_frames;
  bool received = true;
  if (st.k > 0 && run->lost_in_row < k_max && run->loss_probability > 0.0) {
    std::uint64_t& z = run->loss_state;  // xorshift64*: the run's own frame-loss stream
    z ^= z >> 12;
    z ^= z << 25;
    z ^= z >> 27;
    received = !(static_cast<double>((z * 0x2545F4914F6CDD1Dull) >> 11) * 0x1.0p-53 < run->loss_probability);
  }
  run->lost_in_row = received ? 0 : run->lost_in_row + 1;
  const double dt = std::min(dt_, T_ - st.t);
  const double tau = received && st.k > 0 ? std::min(run->latency_s, dt) : 0.0;
  if (st.k == 0 || (received && !(tau > 0.0))) run->y_active = y_s;
  auto u_of = [&](double t, const Vec6& y) -> Vec3 { return p_.nominal().Torque(t) + Duinv_ * (funnel::GainAt(p_, sol_, t) * y); };
  auto f = [&](double t, const X18& z) -> X18 {
    const MatX K = funnel::GainAt(p_, sol_, t);
    const Vec6 ya = z.segment<6>(6), yn = z.tail<6>();
    const Vec3 u = p_.nominal().Torque(t) + Duinv_ * (K * ya);
    const Mat6 A = p_.A_at(t);
    X18 dz;
    dz.head<6>() = TruthRhs(*run, t, z.head<6>(), u);
    dz.segment<6>(6) = A * ya + p_.B() * (K * ya);
    dz.tail<6>() = A * yn + p_.B() * (K * yn);
    return dz;
  };
  Record(run, st, u_of(st.t, run->y_active));
  X18 z;
  z << run->x, run->y_active, y_s;
  const double step = p_.scenario().horizon.integration_step_s;
  bool first = true;
  auto integrate = [&](double a, double b, int n) {
    const double h = (b - a) / n;
    for (int i = 0; i < n; ++i) {
      const double t = a + i * h;
      if (!first) CheckControl(run, t, u_of(t, z.segment<6>(6)));
      first = false;
      z = dynamics::Rk4Step(f, t, z, h);
    }
  };
  if (tau > 0.0) {
    // Until the frame's result arrives, the previous prediction; then the frame's own.
    integrate(st.t, st.t + tau, std::max(1, static_cast<int>(std::ceil(tau / step - 1e-9))));
    z.segment<6>(6) = z.tail<6>();
    if (dt - tau > 0.0) integrate(st.t + tau, st.t + dt, std::max(2, static_cast<int>(std::ceil((dt - tau) / step - 1e-9))));
  } else {
    integrate(st.t, st.t + dt, substeps_);
  }
  run->x = z.head<6>();
  run->y_active = z.segment<6>(6);
}

void ClosedLoop::ApplyTorque(LoopRun* run, const LoopStep& st, const Vec3& u) const {
  // The uncertified baseline: its command is held over the period (zero-order hold), on the
  // run's true spacecraft.
  Record(run, st, u);
  auto f = [&](double t, const Vec6& xx) { return TruthRhs(*run, t, xx, u); };
  const double h = std::min(dt_, T_ - st.t) / substeps_;
  for (int i = 0; i < substeps_; ++i) run->x = dynamics::Rk4Step(f, st.t + i * h, run->x, h);
}

void ClosedLoop::CheckControl(LoopRun* run, double t, const Vec3& u) const {
  double sg;
  const int j = p_.IntervalAt(t, &sg);
  const Mat3 R = FirstOrderHold(R_max_[j], R_max_[j + 1], sg);
  const Vec3 xi_s = p_.Du() * (u - p_.nominal().Torque(t));
  // Each axis within its room, ξ̃_i² ≤ R̃_ii(t) (the box the fixed gain's control condition proves,
  // and that E_Rmax ⊂ box of the LMI gain implies; docs/theory.md § Fixed-gain funnel).
  const double cval = xi_s.cwiseAbs2().cwiseQuotient(R.diagonal()).maxCoeff();
  run->max_c = std::max(run->max_c, cval);
  if (!(cval <= 1.0 + 1e-6) && run->in_control) {
    run->in_control = false;
    if (run->why.empty()) {
      run->why = "run " + std::to_string(run->index) + ": control left R_max at t = " + std::to_string(t) + " s";
    }
  }
  run->max_torque = std::max(run->max_torque, u.cwiseAbs().maxCoeff());
}

void ClosedLoop::Record(LoopRun* run, const LoopStep& st, const Vec3& u0) const {
  CheckControl(run, st.t, u0);
  run->u_held = u0;
  if (run->keep && st.k % every_ == 0) {
    run->kept.push_back({run->index, st.t, Dinv_ * st.eta_s, u0, st.V, run->x.tail<3>(), st.off_boresight_deg});
  }
}

void ClosedLoop::Finish(LoopRun* run) const {
  const double deg = guidance_.PointingErrorDeg(run->x.head<3>(), T_);
  run->terminal_deg = std::isfinite(deg) ? deg : INFINITY;  // a diverged run sorts last
}

MonteCarloResult ClosedLoop::Summarize(const std::string& campaign, std::vector<LoopRun>* runs) const {
  MonteCarloResult out;
  out.campaign = campaign;
  out.runs = static_cast<int>(runs->size());
  out.control_rate_hz = opt_.control_rate_hz;
  int in_f = 0, in_c = 0;
  std::vector<double> term;
  for (auto& ro : *runs) {
    in_f += ro.in_funnel;
    in_c += ro.in_control;
    out.worst_max_V = std::max(out.worst_max_V, ro.max_V);
    out.worst_max_control = std::max(out.worst_max_control, ro.max_c);
    out.max_torque_Nm = std::max(out.max_torque_Nm, ro.max_torque);
    out.max_rate_rad_s = std::max(out.max_rate_rad_s, ro.max_rate);
    out.max_off_boresight_deg = std::max(out.max_off_boresight_deg, ro.max_off_boresight_deg);
    out.max_outside_fov_s = std::max(out.max_outside_fov_s, ro.outside_fov_s);
    out.runs_outside_fov += ro.outside_fov_s > 0.0;
    out.max_rate_axis_rad_s = out.max_rate_axis_rad_s.cwiseMax(ro.max_rate_axis);
    out.runs_above_rate_limit += !ro.within_rate_limit;
    out.max_fov_constraint = std::max(out.max_fov_constraint, ro.max_fov);
    out.runs_leaving_fov += !ro.within_fov;
    term.push_back(ro.terminal_deg);
    out.trajectories.insert(out.trajectories.end(), ro.kept.begin(), ro.kept.end());
    ro.kept.clear();
    if (!ro.why.empty() && out.failures.size() < 10) out.failures.push_back(ro.why);
    out.run_contained.push_back(ro.in_funnel && ro.in_control && ro.within_rate_limit && ro.within_fov &&
                                ro.max_torque <= p_.scenario().constraints.u_max_Nm);
  }
  std::sort(term.begin(), term.end());
  if (!term.empty()) {
    out.terminal_error_median_deg = QuantileOfSorted(term, 0.5);
    out.terminal_error_p95_deg = QuantileOfSorted(term, 0.95);
    out.terminal_error_max_deg = term.back();
  }
  out.fraction_in_funnel = out.runs ? static_cast<double>(in_f) / out.runs : 0.0;
  out.fraction_control_in_Rmax = out.runs ? static_cast<double>(in_c) / out.runs : 0.0;
  return out;
}

}  // namespace rcvs::verify::internal
