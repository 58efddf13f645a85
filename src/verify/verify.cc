#include "verify/verify.h"

#include <algorithm>
#include <atomic>
#include <mutex>
#include <cmath>
#include <random>
#include <thread>

#include "core/io.h"
#include "core/log.h"
#include "dynamics/integrator.h"
#include "dynamics/mrp.h"
#include "funnel/mproblem.h"
#include "guidance/pointing.h"

namespace rcvs {

namespace {
double MinEig(const MatX& M) { return Eigen::SelfAdjointEigenSolver<MatX>(0.5 * (M + M.transpose())).eigenvalues().minCoeff(); }
double MaxEig(const MatX& M) { return Eigen::SelfAdjointEigenSolver<MatX>(0.5 * (M + M.transpose())).eigenvalues().maxCoeff(); }

template <class F>
void ParallelFor(int n, int threads, F&& f) {
  std::atomic<int> next{0};
  std::vector<std::thread> pool;
  for (int w = 0; w < std::max(1, threads); ++w) {
    pool.emplace_back([&] {
      for (int i = next++; i < n; i = next++) f(i);
    });
  }
  for (auto& t : pool) t.join();
}
}  // namespace

DenseCheckResult DenseCertificateCheck(const FunnelProblem& p, const QProblemSolution& sol, const std::vector<Mat6>& bound,
                                       const std::vector<Mat3>& R_max, int ppi) {
  DenseCheckResult out;
  const auto& c = sol.constants;
  std::vector<ConditionCheck> conds = {{"decrease condition -lambda_max(M(t))/|M(t)|"},
                                       {"state bound lambda_min(Q_bound - Q)"},
                                       {"lower bound lambda_min(Q - max(q_lo, mu) I)"},
                                       {"control bound lambda_min([(1+beta)^-2 Q, Y'; Y, R_max])"},
                                       {"gain bound lambda_min([k^2 I, Y; Y', 2 nu Q - nu^2 I])"},
                                       {"multiplier rows min(tau_e - k^2 lambda, mu lambda - R alpha)"}};
  for (auto& cd : conds) {
    cd.worst = INFINITY;
    cd.tolerance = 1e-6;
  }
  auto upd = [&](int i, double v, double t) {
    if (v < conds[i].worst) {
      conds[i].worst = v;
      conds[i].t_worst = t;
    }
  };
  const int m = p.num_nodes() - 1;
  for (int j = 0; j < m; ++j) {
    const double t0 = p.nodes()[j].t, t1 = p.nodes()[j + 1].t;
    const auto& mu = sol.multipliers[j];
    upd(5, std::min(mu.tau_e - c.k_bar * c.k_bar * mu.lambda, c.mu * mu.lambda - c.R[j] * mu.alpha), t0);
    for (int i = 0; i <= ppi; ++i) {
      const double sg = static_cast<double>(i) / ppi;
      const double t = t0 + sg * (t1 - t0);
      const MatX M = DecreaseConditionMatrix(p, sol, std::min(t, t1 - 1e-12 * (t1 - t0)));
      upd(0, -MaxEig(M) / std::max(1.0, M.norm()), t);
      const Mat6 Q = (1 - sg) * sol.Q[j] + sg * sol.Q[j + 1];
      const MatX Y = (1 - sg) * sol.Y[j] + sg * sol.Y[j + 1];
      const Mat6 Bd = (1 - sg) * bound[j] + sg * bound[j + 1];
      const Mat3 R = (1 - sg) * R_max[j] + sg * R_max[j + 1];
      upd(1, MinEig(Bd - Q), t);
      upd(2, MinEig(Q - std::max(std::min(c.q_lo[j], c.q_lo[j + 1]), c.mu) * Mat6::Identity()), t);
      // The interval's β: the node LMIs used max(adjacent intervals) ≥ this, which implies it.
      const double beta = c.beta_interval[j];
      MatX ctrl(9, 9);
      ctrl << Q / ((1 + beta) * (1 + beta)), Y.transpose(), Y, R;
      upd(3, MinEig(ctrl), t);
      const double nu = c.nu[j];  // constant over the horizon
      MatX gain(9, 9);
      gain << c.k_bar * c.k_bar * Mat3::Identity(), Y, Y.transpose(), 2 * nu * Q - nu * nu * Mat6::Identity();
      upd(4, MinEig(gain), t);
      out.points++;
    }
  }
  out.holds = true;
  for (auto& cd : conds) {
    // LMIs hold to the solver's accuracy: worst ≥ −tol (relative for M, absolute for the rest).
    cd.holds = cd.worst >= -cd.tolerance;
    out.holds = out.holds && cd.holds;
  }
  out.conditions = conds;
  return out;
}

GammaCheckResult RecheckGamma(const FunnelProblem& p, const QProblemSolution& sol, int samples, int threads,
                              std::uint64_t seed, int dense_points) {
  Stopwatch clock;
  GammaCheckResult out;
  MProblemOptions mo;
  mo.samples_per_interval = samples;
  mo.threads = threads;
  mo.seed = seed * 31 + 7;
  const MProblemResult mp = SolveMProblem(p, sol.Q, mo);  // on the funnel E_Q(t) itself
  out.gamma_used = sol.gamma;
  out.gamma_dense = mp.gamma;
  out.min_margin = INFINITY;
  for (size_t j = 0; j < sol.gamma.size(); ++j) {
    const double denom = std::max(sol.gamma[j], 1e-300);
    out.min_margin = std::min(out.min_margin, (sol.gamma[j] - mp.gamma[j]) / denom);
  }
  out.k_bar = sol.constants.k_bar;
  const int m = p.num_nodes() - 1;
  for (int j = 0; j < m; ++j) {
    for (int i = 0; i <= dense_points; ++i) {
      const double sg = static_cast<double>(i) / dense_points;
      const Mat6 Q = (1 - sg) * sol.Q[j] + sg * sol.Q[j + 1];
      const MatX Y = (1 - sg) * sol.Y[j] + sg * sol.Y[j + 1];
      const MatX K = Y * Q.inverse();
      out.max_gain_scaled = std::max(out.max_gain_scaled, Eigen::JacobiSVD<MatX>(K).singularValues()(0));
    }
  }
  out.holds = out.min_margin >= 0.0 && out.max_gain_scaled <= out.k_bar * (1 + 1e-6);
  out.seconds = clock.Seconds();
  return out;
}

MonteCarloResult RunModelMonteCarlo(const FunnelProblem& p, const QProblemSolution& sol, const std::vector<Mat3>& R_max,
                                    const MonteCarloOptions& opt) {
  Stopwatch clock;
  MonteCarloResult out;
  out.runs = opt.runs;
  const Scenario& s = p.scenario();
  const PointingGuidance guidance(s);
  const double T = p.nodes().back().t;
  const double dt = 1.0 / opt.control_rate_hz;
  const long steps = std::lround(T / dt);
  const Mat6 D = p.D(), Dinv = D.inverse();
  const Mat3 Du = p.Du(), Duinv = Du.inverse();
  const Mat63 Bs = p.B();
  struct RunOut {
    bool in_funnel = true, in_control = true;
    double max_V = 0, max_c = 0, terminal_deg = 0, max_torque = 0;
    std::string why;
    std::vector<McTrajectorySample> kept;
  };
  // Kept trajectories: every `stride`-th run (at most record_runs), every `every`-th control step.
  const int n_keep = std::clamp(opt.record_runs, 0, opt.runs);
  const int stride = n_keep > 0 ? opt.runs / n_keep : 0;
  const long every = std::max(1L, std::lround(opt.control_rate_hz / std::max(opt.record_rate_hz, 1e-9)));
  std::vector<RunOut> runs(opt.runs);
  const int n_boundary = static_cast<int>(std::lround(opt.boundary_fraction * opt.runs));
  Progress progress("verify: Monte Carlo", opt.runs);
  std::mutex progress_mutex;  // Progress is not thread-safe
  std::atomic<int> done{0};
  ParallelFor(opt.runs, opt.threads, [&](int r) {
    std::mt19937_64 rng(opt.seed * 2654435761ull + static_cast<std::uint64_t>(r));
    // Low-discrepancy split (golden ratio) of the runs into worst-case and random error
    // directions, independent of the boundary/interior split.
    const double frac = std::fmod(0.6180339887498949 * (r + 1), 1.0);
    const bool worst_case = frac < opt.worst_case_fraction;
    RunOut ro;
    const Mat6 Q0 = sol.Q[0];
    const Mat6 L0 = Eigen::LLT<Mat6>(Q0).matrixL();
    const Vec6 eta0_s = L0 * SampleUnitBall6(rng, r < n_boundary) * (r < n_boundary ? (1.0 - 1e-9) : 1.0);
    Vec6 x = p.nominal().State(0.0) + Dinv * eta0_s;
    std::normal_distribution<double> n01(0.0, 1.0);
    const bool keep = stride > 0 && r % stride == 0 && r / stride < n_keep;
    Vec3 u_held = p.nominal().Torque(0.0);
    for (long k = 0; k <= steps; ++k) {
      const double t = std::min(k * dt, T);
      const Vec6 xbar = p.nominal().State(t);
      const Vec6 eta_s = D * (x - xbar);
      const Mat6 Q = QAt(p, sol.Q, t);
      const MatX Y = YAt(p, sol.Y, t);
      const Mat6 Qinv = Q.inverse();
      const MatX K = Y * Qinv;  // scaled
      const double V = eta_s.dot(Qinv * eta_s);
      ro.max_V = std::max(ro.max_V, V);
      if (V > 1.0 + 1e-6 && ro.in_funnel) {
        ro.in_funnel = false;
        ro.why = "run " + std::to_string(r) + " left the funnel at t = " + std::to_string(t) + " s (V = " + std::to_string(V) + ")";
      }
      const bool keep_step = keep && (k % every == 0 || k == steps);
      if (k == steps) {
        if (keep_step) ro.kept.push_back({r, t, Dinv * eta_s, u_held, V});  // the last command is held to T
        break;
      }
      // Perception error on the bound ‖ẽ‖ = s‖η̃‖ + l.
      double sg;
      const int j = p.IntervalAt(t, &sg);
      const double bound = p.intervals()[j].s * eta_s.norm() + p.intervals()[j].l;
      Vec6 dir;
      if (worst_case) {
        dir = (Bs * K).transpose() * (Qinv * eta_s);  // maximises 2 η̃ᵀQ⁻¹B̃K̃ẽ
        if (dir.norm() < 1e-300) dir = Vec6::UnitX();
      } else {
        for (int i = 0; i < 6; ++i) dir[i] = n01(rng);
      }
      const Vec6 e_s = bound * dir.normalized();
      const Vec3 xi_s = K * (eta_s + e_s);
      const Mat3 R = (1 - sg) * R_max[j] + sg * R_max[j + 1];
      const double cval = xi_s.dot(R.inverse() * xi_s);
      ro.max_c = std::max(ro.max_c, cval);
      if (cval > 1.0 + 1e-6 && ro.in_control) {
        ro.in_control = false;
        if (ro.why.empty()) ro.why = "run " + std::to_string(r) + ": control left E_Rmax at t = " + std::to_string(t) + " s";
      }
      // Zero-order hold of the whole command over one control period.
      const Vec3 u = p.nominal().Torque(t) + Duinv * xi_s;
      ro.max_torque = std::max(ro.max_torque, u.cwiseAbs().maxCoeff());
      u_held = u;
      if (keep_step) ro.kept.push_back({r, t, Dinv * eta_s, u, V});
      auto f = [&](double, const Vec6& xx) { return p.body().AttitudeRhs(xx, u); };
      const double h = std::min(dt, T - t);
      x = Rk4Step(f, t, x, 0.5 * h);
      x = Rk4Step(f, t + 0.5 * h, x, 0.5 * h);
    }
    ro.terminal_deg = guidance.PointingErrorDeg(x.head<3>(), T);
    runs[r] = std::move(ro);
    const int d = ++done;
    if (r % 16 == 0) {
      std::lock_guard<std::mutex> lock(progress_mutex);
      progress.Update(d);
    }
  });
  progress.Finish();
  int in_f = 0, in_c = 0;
  std::vector<double> term;
  for (const auto& ro : runs) {
    in_f += ro.in_funnel;
    in_c += ro.in_control;
    out.worst_max_V = std::max(out.worst_max_V, ro.max_V);
    out.worst_max_control = std::max(out.worst_max_control, ro.max_c);
    out.max_torque_Nm = std::max(out.max_torque_Nm, ro.max_torque);
    term.push_back(ro.terminal_deg);
    out.trajectories.insert(out.trajectories.end(), ro.kept.begin(), ro.kept.end());
    if (!ro.why.empty() && out.failures.size() < 10) out.failures.push_back(ro.why);
  }
  std::sort(term.begin(), term.end());
  if (!term.empty()) {
    out.terminal_error_median_deg = term[term.size() / 2];
    out.terminal_error_p95_deg = term[std::min(term.size() - 1, static_cast<size_t>(0.95 * term.size()))];
    out.terminal_error_max_deg = term.back();
  }
  out.fraction_in_funnel = opt.runs ? static_cast<double>(in_f) / opt.runs : 0.0;
  out.fraction_control_in_Rmax = opt.runs ? static_cast<double>(in_c) / opt.runs : 0.0;
  out.seconds = clock.Seconds();
  return out;
}

std::string McTrajectoriesToCsv(const std::vector<MonteCarloResult>& campaigns) {
  std::string out = "campaign,run,t,eta_1,eta_2,eta_3,eta_4,eta_5,eta_6,u_B_1,u_B_2,u_B_3,V\n";
  for (const auto& c : campaigns) {
    for (const auto& s : c.trajectories) {
      out += c.campaign + "," + std::to_string(s.run) + "," + FormatFull(s.t);
      for (int i = 0; i < 6; ++i) out += "," + FormatFull(s.eta[i]);
      for (int i = 0; i < 3; ++i) out += "," + FormatFull(s.u_B[i]);
      out += "," + FormatFull(s.V) + "\n";
    }
  }
  return out;
}

nlohmann::json VerifyToJson(const DenseCheckResult& dense, const GammaCheckResult& gamma,
                            const std::vector<MonteCarloResult>& campaigns, bool certified) {
  using nlohmann::json;
  json j;
  j["format"] = "rcvs.verify/1";
  j["certified"] = certified;
  json conds = json::array();
  for (const auto& c : dense.conditions) {
    conds.push_back({{"name", c.name}, {"worst", c.worst}, {"t_worst", c.t_worst}, {"tolerance", c.tolerance}, {"holds", c.holds}});
  }
  j["dense_check"] = {{"points", dense.points}, {"holds", dense.holds}, {"conditions", conds}};
  j["gamma_check"] = {{"gamma_used", gamma.gamma_used}, {"gamma_dense", gamma.gamma_dense},
                      {"min_relative_margin", gamma.min_margin}, {"gamma_e_used", gamma.k_bar},
                      {"max_gain_scaled", gamma.max_gain_scaled}, {"holds", gamma.holds}, {"seconds", gamma.seconds}};
  json mc = json::object();
  for (const auto& c : campaigns) {
    mc[c.campaign] = {{"runs", c.runs},
                      {"fraction_in_funnel", c.fraction_in_funnel},
                      {"fraction_control_in_Rmax", c.fraction_control_in_Rmax},
                      {"worst_max_V", c.worst_max_V},
                      {"worst_max_control", c.worst_max_control},
                      {"max_torque_Nm", c.max_torque_Nm},
                      {"terminal_pointing_error_deg", {{"median", c.terminal_error_median_deg},
                                                       {"p95", c.terminal_error_p95_deg},
                                                       {"max", c.terminal_error_max_deg}}},
                      {"wall_time_s", c.seconds},
                      {"failures", c.failures}};
  }
  j["monte_carlo"] = mc;
  return j;
}

}  // namespace rcvs
