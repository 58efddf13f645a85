#include "verify/verify.h"

#include "verify/verify_record.h"

#include <algorithm>
#include <charconv>
#include <sstream>
#include <atomic>
#include <mutex>
#include <cmath>
#include <random>

#include "core/definiteness.h"
#include "core/eigenvalues.h"
#include "core/error.h"
#include "core/io.h"
#include "core/log.h"
#include "dynamics/integrator.h"
#include "dynamics/mrp.h"
#include "errormodel/calibration.h"
#include "funnel/mproblem.h"
#include "guidance/pointing.h"
#include "verify/internal/closed_loop.h"
#include "verify/internal/control_proof.h"
#include "verify/internal/run_share.h"
#include "core/interp.h"
#include "core/stats.h"

namespace rcvs::verify {

namespace {
double MinEig(const MatX& M) { return SymmetricLambdaMin(M); }  // every check's matrix as MatX
double MaxEig(const MatX& M) { return SymmetricLambdaMax(M); }

// The LP rows are evaluated in at most 8 roundings per term (the offset budget's five-term sum).
double ProvedRowLowerBound(double value, double absolute) { return RowLowerBound(value, absolute, 8); }

}  // namespace

DenseCheckResult DenseCertificateCheck(const funnel::FunnelProblem& p, const funnel::QProblemSolution& sol, const std::vector<Mat6>& bound,
                                       const std::vector<Mat3>& R_max, int ppi) {
  DenseCheckResult out;
  const auto& c = sol.constants;
  std::vector<ConditionCheck> conds(kNumCertificateConditions);
  conds[kDecrease].name = "decrease condition -lambda_max(M(t))/|M(t)| (sampled)";
  conds[kStateBound].name = "state bound Q_bound - Q > 0 (proved at the nodes, every t)";
  conds[kLowerBound].name = "lower bound Q - max(q_lo, mu) I > 0 (proved at the nodes, every t)";
  conds[kControlBound].name = "control bound [(1+beta)^-2 Q, Y'; Y, R_max] > 0 (proved at the nodes, every t)";
  conds[kGainBound].name = "gain bound [k^2 I, Y; Y', 2 nu Q - nu^2 I] > 0 (proved at the nodes, every t)";
  conds[kMultiplierRows].name = "multiplier rows min(tau_e - k^2 lambda, mu lambda - R alpha) (exact lower bound)";
  conds[kVertexDecrease].name = "decrease condition at the interval vertices, proved with rounding (every t)";
  if (p.fixed_gain()) {  // docs/theory.md § Fixed-gain funnel
    conds[kLowerBound].name = "lower bound Q - mu (C_mu' C_mu)^-1 > 0 (proved at the nodes, every t)";
    conds[kControlBound].name = "control bound [Q, Q k_i; k_i' Q, (1-c_i)^2 R_max,ii] > 0 per axis (proved on its Bernstein coefficients, every t)";
    conds[kGainBound].name = "gain (fixed schedule: data of the certificate, not bounded)";
    conds[kMultiplierRows].name = "multiplier rows min_c(mu lambda_c - R_c alpha_c) (exact lower bound)";
  }
  if (c.iss()) {  // docs/theory.md § Bounded-disturbance form: no μ-region, the offset budget
    conds[kLowerBound].name = p.fixed_gain() ? "lower bound Q > 0 (proved at the nodes, every t)"
                                             : "lower bound Q - q_lo I > 0 (proved at the nodes, every t)";
    conds[kMultiplierRows].name = p.fixed_gain() ? "offset budget alpha - sum_c beta_c - beta_d (exact lower bound)"
                                                 : "multiplier rows min(tau_e - k^2 lambda, alpha - beta - beta_d) (exact lower bound)";
  }
  for (auto& cd : conds) {
    cd.worst = INFINITY;
    cd.tolerance = 0.0;  // proofs (worst > 0) and exact row bounds (worst ≥ 0)
  }
  conds[kDecrease].tolerance = 1e-6;  // the sampled M(t), relative to ‖M(t)‖
  // The vertex check is the proof for every t (docs/theory.md § Temporal decomposition): each
  // vertex matrix proved negative (semi)definite with its evaluation's rounding bounded
  // (§ Rounding-safe definiteness); worst is the proof's scaled margin, > 0 where proved, so no
  // tolerance (the synthesis keeps only solutions that pass the same proof).
  conds[kVertexDecrease].tolerance = 0.0;
  auto upd = [&](CertificateCondition i, double v, double t) {
    if (v < conds[i].worst) {
      conds[i].worst = v;
      conds[i].t_worst = t;
    }
  };
  // Every condition but the sampled kDecrease is proved for every t with its rounding bounded
  // (docs/theory.md § Rounding-safe definiteness, § Verification): Q, Y, Q_bound, R_max are
  // first-order holds, so a condition affine in them holds on an interval iff it holds at both
  // nodes with the interval's constants; the fixed gain's control condition is quadratic (K(t)
  // and Q(t) both held): its three Bernstein coefficients.  worst is the proof's scaled margin
  // (> 0 proved; the row's exact lower bound for the scalar rows), so the tolerance is 0.
  auto psd = [](const MatX& value, const MatX& absolute, int depth) {
    return ProvePositiveDefinite(value, funnel::RoundingBound(absolute, depth)).margin;
  };
  const int m = p.num_nodes() - 1;
  for (int j = 0; j < m; ++j) {
    const double t0 = p.nodes()[j].t, t1 = p.nodes()[j + 1].t;
    const auto& mu = sol.multipliers[j];
    // The LP rows: exact values ≥ the computed ones less 2γ₈ of their absolute terms.
    if (c.iss()) {
      const double spent_abs = p.fixed_gain() ? std::abs(mu.offset_c[0]) + std::abs(mu.offset_c[1]) + std::abs(mu.offset_c[2]) + std::abs(mu.defect)
                                              : std::abs(mu.offset) + std::abs(mu.defect);
      const double budget = ProvedRowLowerBound(c.offset_budget - mu.OffsetBudgetSpent(p.fixed_gain()), std::abs(c.offset_budget) + spent_abs);
      upd(kMultiplierRows, budget, t0);
    } else if (p.fixed_gain()) {
      for (int ch = 0; ch < errormodel::kNumErrorChannels; ++ch) {
        upd(kMultiplierRows, ProvedRowLowerBound(c.mu * mu.lambda_c[ch] - c.R_c[j][ch] * mu.alpha_c[ch],
                                                 std::abs(c.mu * mu.lambda_c[ch]) + std::abs(c.R_c[j][ch] * mu.alpha_c[ch])), t0);
      }
    } else {
      upd(kMultiplierRows, ProvedRowLowerBound(c.mu * mu.lambda - c.R[j] * mu.alpha, std::abs(c.mu * mu.lambda) + std::abs(c.R[j] * mu.alpha)), t0);
    }
    if (!p.fixed_gain()) {
      const double k2 = c.k_bar * c.k_bar;
      upd(kMultiplierRows, ProvedRowLowerBound(mu.tau_e - k2 * mu.lambda, std::abs(mu.tau_e) + std::abs(k2 * mu.lambda)), t0);
    }
    for (const int k : {j, j + 1}) {
      const double tk = p.nodes()[k].t;
      const Mat6& Q = sol.Q[k];
      upd(kStateBound, psd(bound[k] - Q, bound[k].cwiseAbs() + Q.cwiseAbs(), 1), tk);
      if (p.fixed_gain()) {
        if (c.iss()) {
          upd(kLowerBound, ProvePositiveDefinite(Q).margin, tk);
        } else {
          const Mat6 shape = funnel::MuRegionShape(c);  // the μ-region's shape as computed (docs/theory.md)
          upd(kLowerBound, psd(Q - shape, Q.cwiseAbs() + shape.cwiseAbs(), 1), tk);
        }
        continue;
      }
      // The interval's lower bound and β; the node LMIs used max(adjacent intervals) ≥ these.
      const double q = std::max(std::min(c.q_lo[j], c.q_lo[j + 1]), c.iss() ? 0.0 : c.mu);
      upd(kLowerBound, psd(Q - q * Mat6::Identity(), Q.cwiseAbs() + std::abs(q) * Mat6::Identity(), 1), tk);
      const double beta = c.beta_interval[j];
      const double shrink = (1 + beta) * (1 + beta);
      MatX ctrl(9, 9), ctrl_abs(9, 9);
      ctrl << Q / shrink, sol.Y[k].transpose(), sol.Y[k], R_max[k];
      ctrl_abs << Q.cwiseAbs() / shrink, sol.Y[k].cwiseAbs().transpose(), sol.Y[k].cwiseAbs(), R_max[k].cwiseAbs();
      upd(kControlBound, psd(ctrl, ctrl_abs, 4), tk);
      const double nu = c.nu[j];
      MatX gain(9, 9), gain_abs(9, 9);
      gain << c.k_bar * c.k_bar * Mat3::Identity(), sol.Y[k], sol.Y[k].transpose(), 2 * nu * Q - nu * nu * Mat6::Identity();
      gain_abs << c.k_bar * c.k_bar * Mat3::Identity(), sol.Y[k].cwiseAbs(), sol.Y[k].cwiseAbs().transpose(),
          2 * std::abs(nu) * Q.cwiseAbs() + nu * nu * Mat6::Identity();
      upd(kGainBound, psd(gain, gain_abs, 4), tk);
    }
    if (p.fixed_gain()) {
      // [Q(s), Q(s)k_i(s); k_i(s)ᵀQ(s), (1−c_i)²R_ii(s)] per axis on its Bernstein coefficients,
      // (1 − c_i)² the interval's ctrl_shrink; t_worst the coefficient's end or middle.
      int where = 0;
      const double margin = internal::FixedGainControlProofMargin(sol.Q[j], sol.Q[j + 1], p.nodes()[j].K_fixed, p.nodes()[j + 1].K_fixed,
                                                                  R_max[j], R_max[j + 1], c.ctrl_shrink[j], &where);
      upd(kControlBound, margin, where == 0 ? t0 : (where == 1 ? t1 : 0.5 * (t0 + t1)));
      upd(kGainBound, 0.0, t0);
    }
    // The decrease matrix M(t) itself on the dense grid: sampled, beside the vertex proof.
    for (int i = 0; i <= ppi; ++i) {
      const double sg = static_cast<double>(i) / ppi;
      const double t = t0 + sg * (t1 - t0);
      const MatX M = funnel::DecreaseConditionMatrix(p, sol, std::min(t, t1 - 1e-12 * (t1 - t0)));
      upd(kDecrease, -MaxEig(M) / std::max(1.0, M.norm()), t);
      out.points++;
    }
  }
  const funnel::VertexProof vertex = funnel::ProveDecreaseVertices(p, sol);
  if (m > 0) upd(kVertexDecrease, vertex.margin, p.nodes()[std::max(vertex.interval, 0)].t);
  for (const ConditionCheck& cd : StateLimitChecks(p, sol, ppi)) conds.push_back(cd);
  out.holds = true;
  for (auto& cd : conds) {
    // LMIs hold to the solver's accuracy: worst ≥ −tol (relative for M, absolute for the rest).
    cd.holds = cd.worst >= -cd.tolerance;
    out.holds = out.holds && (cd.holds || !cd.required);
  }
  out.conditions = conds;
  return out;
}

GammaCheckResult RecheckGamma(const funnel::FunnelProblem& p, const funnel::QProblemSolution& sol, int samples, int threads,
                              std::uint64_t seed, int dense_points) {
  Stopwatch clock;
  GammaCheckResult out;
  funnel::MProblemOptions mo;
  mo.samples_per_interval = samples;
  mo.threads = threads;
  mo.seed = seed * 31 + 7;
  const funnel::MProblemResult mp = funnel::SolveMProblem(p, sol.Q, mo);  // on the funnel E_Q(t) itself
  out.gamma_used = sol.gamma;
  out.gamma_sampled = mp.gamma;
  out.min_margin = INFINITY;
  std::vector<double> ratio;
  for (size_t j = 0; j < sol.gamma.size(); ++j) {
    const double denom = std::max(sol.gamma[j], 1e-300);
    out.min_margin = std::min(out.min_margin, (sol.gamma[j] - mp.gamma[j]) / denom);
    if (mp.gamma[j] > 0) ratio.push_back(sol.gamma[j] / mp.gamma[j]);
  }
  if (!ratio.empty()) {
    std::sort(ratio.begin(), ratio.end());
    out.conservatism_median = QuantileOfSorted(ratio, 0.5);
    out.conservatism_max = ratio.back();
  }
  out.k_bar = sol.constants.k_bar;
  const int m = p.num_nodes() - 1;
  for (int j = 0; j < m; ++j) {
    for (int i = 0; i <= dense_points; ++i) {
      const double sg = static_cast<double>(i) / dense_points;
      const Mat6 Q = FirstOrderHold(sol.Q[j], sol.Q[j + 1], sg);
      const MatX Y = FirstOrderHold(sol.Y[j], sol.Y[j + 1], sg);
      const MatX K = p.fixed_gain() ? p.FixedGainAt(p.nodes()[j].t + sg * (p.nodes()[j + 1].t - p.nodes()[j].t)) : MatX(Y * Q.inverse());
      out.max_gain_scaled = std::max(out.max_gain_scaled, Eigen::JacobiSVD<MatX>(K).singularValues()(0));
    }
  }
  // A fixed gain is data of the certificate, not bounded by k̄ (docs/theory.md § Fixed-gain funnel).
  out.holds = out.min_margin >= 0.0 && (p.fixed_gain() || out.max_gain_scaled <= out.k_bar * (1 + 1e-6));
  out.seconds = clock.Seconds();
  return out;
}

MonteCarloOptions MonteCarloOptions::FromConfig(const VerifyConfig& vc, std::uint64_t seed, int threads) {
  MonteCarloOptions o;
  o.runs = vc.mc_runs;
  o.boundary_fraction = vc.boundary_fraction;
  o.worst_case_fraction = vc.worst_case_fraction;
  o.control_rate_hz = vc.control_rate_hz;
  o.threads = threads;
  o.seed = seed;
  return o;
}

MonteCarloResult RunModelMonteCarlo(const funnel::FunnelProblem& p, const funnel::QProblemSolution& sol, const std::vector<Mat3>& R_max,
                                    const MonteCarloOptions& opt) {
  Stopwatch clock;
  const internal::ClosedLoop loop(p, sol, R_max, opt);
  const Mat63 Bs = p.B();
  std::vector<internal::LoopRun> runs(opt.runs);
  const internal::RunShare share(opt);  // this rank's runs (all of them in one process)
  Progress progress("verify: Monte Carlo", share.count());
  std::mutex progress_mutex;  // Progress is not thread-safe
  std::atomic<int> done{0};
  // Errors on the bound the funnel is proved for: the calibrated one × synthesis.error_margin
  // (the bounds' own margins are already in p's error profile).
  const double scale = sol.constants.error_scale;
  ParallelFor(share.count(), opt.threads, [&](int i) {
    const int r = share.run(i);
    std::mt19937_64 rng = loop.RunRng(r);
    // Low-discrepancy split (golden ratio) of the runs into worst-case and random error
    // directions, independent of the boundary/interior split.
    const double frac = std::fmod(0.6180339887498949 * (r + 1), 1.0);
    const bool worst_case = frac < opt.worst_case_fraction;
    internal::LoopRun ro = loop.Start(r, rng);
    std::normal_distribution<double> n01(0.0, 1.0);
    for (long k = 0;; ++k) {
      const internal::LoopStep st = loop.Observe(&ro, k);
      if (st.last) break;
      const funnel::FunnelInterval& iv = p.intervals()[st.interval];
      // The direction that maximises 2 η̃ᵀQ⁻¹B̃K̃ẽ, the growth of V.
      const Vec6 worst = (Bs * st.K).transpose() * (st.Qinv * st.eta_s);
      Vec6 e_s = Vec6::Zero();
      if (p.fixed_gain()) {
        // Every channel on its own bound ‖P_c ẽ‖ = s_c‖η̃‖ + l_c (docs/theory.md § Per-channel error model).
        for (int c = 0; c < errormodel::kNumErrorChannels; ++c) {
          const MatX Pc = iv.basis.middleRows(errormodel::ErrorChannelFirstRow(c), errormodel::ErrorChannelSize(c));
          VecX d = worst_case ? VecX(Pc * worst) : VecX(Pc.rows());
          if (!worst_case)
            for (int i = 0; i < d.size(); ++i) d[i] = n01(rng);
          if (d.norm() < 1e-300) d = VecX::Unit(Pc.rows(), 0);
          e_s += Pc.transpose() * (scale * (iv.s_c[c] * st.eta_s.norm() + iv.l_c[c]) * d.normalized());
        }
      } else {
        // Perception error on the bound ‖ẽ‖ = s‖η̃‖ + l.
        Vec6 dir = worst;
        if (worst_case) {
          if (dir.norm() < 1e-300) dir = Vec6::UnitX();
        } else {
          for (int i = 0; i < 6; ++i) dir[i] = n01(rng);
        }
        e_s = scale * (iv.s * st.eta_s.norm() + iv.l) * dir.normalized();
      }
      loop.Apply(&ro, st, st.eta_s + e_s);
    }
    loop.Finish(&ro);
    runs[r] = std::move(ro);
    const int d = ++done;
    if (i % 16 == 0) {
      std::lock_guard<std::mutex> lock(progress_mutex);
      progress.Update(d);
    }
  });
  progress.Finish();
  share.Gather(&runs);
  MonteCarloResult out = loop.Summarize("model", &runs);
  out.seconds = clock.Seconds();
  return out;
}

std::string McTrajectoriesToCsv(const std::vector<MonteCarloResult>& campaigns) {
  std::string out =
      "campaign,run,t,eta_1,eta_2,eta_3,eta_4,eta_5,eta_6,u_B_1,u_B_2,u_B_3,V,omega_BN_B_1,omega_BN_B_2,omega_BN_B_3,"
      "off_boresight_deg\n";
  for (const auto& c : campaigns) {
    for (const auto& s : c.trajectories) {
      out += c.campaign + "," + std::to_string(s.run) + "," + FormatFull(s.t);
      for (int i = 0; i < 6; ++i) out += "," + FormatFull(s.eta[i]);
      for (int i = 0; i < 3; ++i) out += "," + FormatFull(s.u_B[i]);
      out += "," + FormatFull(s.V);
      for (int i = 0; i < 3; ++i) out += "," + FormatFull(s.omega_BN_B[i]);
      out += "," + FormatFull(s.off_boresight_deg) + "\n";
    }
  }
  return out;
}

std::vector<MonteCarloResult> McTrajectoriesFromCsv(const std::string& text, const std::string& src) {
  std::vector<MonteCarloResult> out;
  std::istringstream in(text);
  std::string line;
  int lineno = 0;
  const std::string header = "campaign,run,t,eta_1,eta_2,eta_3,eta_4,eta_5,eta_6,u_B_1,u_B_2,u_B_3,V";
  const std::string header_limits = header + ",omega_BN_B_1,omega_BN_B_2,omega_BN_B_3,off_boresight_deg";
  size_t fields = 13;
  while (std::getline(in, line)) {
    ++lineno;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (lineno == 1) {
      if (line != header && line != header_limits) {
        throw InputError(src + ":1: expected the header '" + header_limits + "' (or its first 13 columns)");
      }
      fields = line == header ? 13 : 17;
      continue;
    }
    if (line.empty()) continue;
    std::vector<std::string> cells;
    std::stringstream ss(line);
    std::string c;
    while (std::getline(ss, c, ',')) cells.push_back(c);
    if (cells.size() != fields) {
      throw InputError(src + ":" + std::to_string(lineno) + ": expected " + std::to_string(fields) + " fields, got " +
                       std::to_string(cells.size()));
    }
    double v[16] = {};
    for (size_t i = 1; i < fields; ++i) {
      const char* b = cells[i].data();
      const char* e = b + cells[i].size();
      const auto res = std::from_chars(b, e, v[i - 1]);
      if (res.ec != std::errc() || res.ptr != e || !std::isfinite(v[i - 1])) {
        throw InputError(src + ":" + std::to_string(lineno) + ": field " + std::to_string(i + 1) + " ('" + cells[i] +
                         "') is not a finite number");
      }
    }
    if (v[0] != std::floor(v[0]) || v[0] < 0) {
      throw InputError(src + ":" + std::to_string(lineno) + ": field 2 ('" + cells[1] + "') is not a run index");
    }
    auto it = std::find_if(out.begin(), out.end(), [&](const MonteCarloResult& r) { return r.campaign == cells[0]; });
    if (it == out.end()) {
      out.emplace_back();
      out.back().campaign = cells[0];
      it = out.end() - 1;
    }
    McTrajectorySample s;
    s.run = static_cast<int>(v[0]);
    s.t = v[1];
    for (int i = 0; i < 6; ++i) s.eta[i] = v[2 + i];
    for (int i = 0; i < 3; ++i) s.u_B[i] = v[8 + i];
    s.V = v[11];
    for (int i = 0; i < 3; ++i) s.omega_BN_B[i] = v[12 + i];
    s.off_boresight_deg = v[15];
    it->trajectories.push_back(s);
  }
  if (lineno == 0) throw InputError(src + ":1: expected the header '" + header_limits + "' (or its first 13 columns)");
  return out;
}

namespace {
struct InLoopExceedance {
  long k = 0;            // measurements above a bound
  long N = 0;            // measurements
  int per_run = 0;       // measurements of one run
  double upper = 1.0;    // Clopper–Pearson (1 − δ) upper bound on k/N
};
InLoopExceedance CountInLoop(const errormodel::ErrorCalibration& cal, const MonteCarloResult& vision) {
  InLoopExceedance x;
  x.N = vision.perception.measurements;
  x.k = x.N - vision.perception.within_every_bound;
  x.per_run = vision.runs > 0 ? static_cast<int>(x.N / vision.runs) : 0;
  x.upper = x.N > 0 ? errormodel::ClopperPearsonUpper(x.k, x.N, cal.delta) : 1.0;
  return x;
}
}  // namespace

CalibrationInLoopRecord CompareCalibrationInLoop(const errormodel::ErrorCalibration& cal, const MonteCarloResult& vision) {
  const InLoopExceedance x = CountInLoop(cal, vision);
  CalibrationInLoopRecord r;
  r.alpha = cal.alpha;
  r.delta = cal.delta;
  r.n = cal.n;
  r.allowed_exceedances = cal.allowed_exceedances;
  r.factor = cal.factor;
  r.measurements_per_run = x.per_run;
  r.per_run_bound = errormodel::PerRunExceedanceBound(x.per_run, cal.alpha);
  r.measured_exceedances = x.k;
  r.measurements = x.N;
  r.measured_fraction = x.N > 0 ? static_cast<double>(x.k) / x.N : 0.0;
  r.clopper_pearson_upper = x.upper;
  return r;
}

SampledDataRecord SampledDataOf(const funnel::FunnelProblem& p, const funnel::QProblemSolution& sol, const VerifyConfig& vc) {
  SampledDataRecord r;
  r.control_period_s = p.control_period();
  r.model_period_s = 1.0 / vc.control_rate_hz;
  r.vision_period_s = 1.0 / vc.vision_rate_hz;
  std::array<double, 3> widen_s{}, widen_l{};
  for (size_t j = 0; j < sol.constants.held.size(); ++j) {
    const funnel::SampledDataBound& hb = sol.constants.held[j];
    r.c1_max = std::max(r.c1_max, hb.c1);
    for (int c = 0; c < errormodel::kNumErrorChannels; ++c) {
      widen_s[c] = std::max(widen_s[c], hb.s_c[c] - p.intervals()[j].s_c[c]);
      widen_l[c] = std::max(widen_l[c], hb.l_c[c] - p.intervals()[j].l_c[c]);
    }
  }
  // Only a fixed gain has per-channel bounds for the hold to widen.
  if (p.fixed_gain()) {
    r.widening_s = widen_s;
    r.widening_l = widen_l;
  }
  return r;
}

std::string CalibrationInLoopLine(const errormodel::ErrorCalibration& cal, const MonteCarloResult& vision) {
  const InLoopExceedance x = CountInLoop(cal, vision);
  return fmt::format("calibrated bound: P(exceed) <= alpha = {:g} per measurement at confidence 1 - delta = {:g} "
                     "(n = {}); vision in the loop measured {:.3g} ({}/{}, upper {:.3g} at 1 - delta); "
                     "a run's {} measurements: <= {:.3g} (union bound)",
                     cal.alpha, 1.0 - cal.delta, cal.n, x.N > 0 ? static_cast<double>(x.k) / x.N : 0.0, x.k, x.N,
                     x.upper, x.per_run, errormodel::PerRunExceedanceBound(x.per_run, cal.alpha));
}

}  // namespace rcvs::verify
