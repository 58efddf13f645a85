#include "verify/internal/closed_loop.h"

#include <algorithm>
#include <cmath>

#include "camera/fov.h"
#include "dynamics/integrator.h"
#include "funnel/mproblem.h"
#include "funnel/qmax.h"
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
  // The field-of-view cone of the camera model: every direction less than this off the
  // boresight satisfies the field-of-view constraint (fov/2 − margin for the square pinhole).
  fov_limit_deg_ = camera::FovConeHalfAngleDeg(p.scenario().camera, p.scenario().constraints.fov_margin_deg);
  omega_max_ = p.scenario().constraints.omega_max_rad_s;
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
  return run;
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
  if (!st.last && !(off <= fov_limit_deg_)) run->outside_fov_s += std::min(dt_, T_ - st.t);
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
  // The certified sampled-data law (docs/theory.md § Sampled-data feedback): the frame's
  // measurement ỹ_k is propagated to t with the certificate's linear closed loop,
  // dŷ/dt = (Ã(t) + B̃K̃(t))ŷ, and u(t) = ū(t) + D_u⁻¹K̃(t)ŷ(t).  The plant and the predictor are
  // integrated together, so the command is the law's at every RK4 stage.
  using X12 = Eigen::Matrix<double, 12, 1>;
  auto u_of = [&](double t, const Vec6& y) -> Vec3 { return p_.nominal().Torque(t) + Duinv_ * (funnel::GainAt(p_, sol_, t) * y); };
  auto f = [&](double t, const X12& z) -> X12 {
    const MatX K = funnel::GainAt(p_, sol_, t);
    const Vec6 y = z.tail<6>();
    const Vec3 u = p_.nominal().Torque(t) + Duinv_ * (K * y);
    X12 dz;
    dz.head<6>() = p_.body().AttitudeRhs(z.head<6>(), u);
    dz.tail<6>() = p_.A_at(t) * y + p_.B() * (K * y);
    return dz;
  };
  const Vec3 u0 = u_of(st.t, y_s);
  Record(run, st, u0);
  X12 z;
  z << run->x, y_s;
  const double h = std::min(dt_, T_ - st.t) / substeps_;
  for (int i = 0; i < substeps_; ++i) {
    const double t = st.t + i * h;
    if (i > 0) CheckControl(run, t, u_of(t, z.tail<6>()));
    z = dynamics::Rk4Step(f, t, z, h);
  }
  run->x = z.head<6>();
}

void ClosedLoop::ApplyTorque(LoopRun* run, const LoopStep& st, const Vec3& u) const {
  // The uncertified baseline: its command is held over the period (zero-order hold).
  Record(run, st, u);
  auto f = [&](double, const Vec6& xx) { return p_.body().AttitudeRhs(xx, u); };
  const double h = std::min(dt_, T_ - st.t) / substeps_;
  for (int i = 0; i < substeps_; ++i) run->x = dynamics::Rk4Step(f, st.t + i * h, run->x, h);
}

void ClosedLoop::CheckControl(LoopRun* run, double t, const Vec3& u) const {
  double sg;
  const int j = p_.IntervalAt(t, &sg);
  const Mat3 R = FirstOrderHold(R_max_[j], R_max_[j + 1], sg);
  const Vec3 xi_s = p_.Du() * (u - p_.nominal().Torque(t));
  const double cval = xi_s.dot(R.inverse() * xi_s);
  run->max_c = std::max(run->max_c, cval);
  if (!(cval <= 1.0 + 1e-6) && run->in_control) {
    run->in_control = false;
    if (run->why.empty()) {
      run->why = "run " + std::to_string(run->index) + ": control left E_Rmax at t = " + std::to_string(t) + " s";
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
