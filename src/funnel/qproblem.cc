// The Q-problem's constants (ComputeQProblemConstants, the exit constraint) and its solve loop:
// one solve, and the re-solves of a solution that fails the vertex proof.  The builders
// are in qproblem_build.cc, the decrease matrices in vertex_matrices.cc and the infeasibility
// diagnosis in diagnosis.cc.
#include "funnel/qproblem.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "core/eigenvalues.h"
#include "core/io.h"
#include "core/log.h"
#include "dynamics/mrp.h"
#include "funnel/internal/qproblem_build.h"
#include "funnel/remainder_bound.h"
#include "guidance/pointing.h"

namespace rcvs::funnel {

ExitConstraint MakeExitConstraint(const FunnelProblem& p, const Mat6& bound_tf, double deg) {
  ExitConstraint out;
  const FunnelNode& last = p.nodes().back();
  const Vec3& sb = last.sigma_nom;
  const double sigma_s = p.scenario().scaling.sigma_scale;
  const Mat3 Bt = dynamics::MrpBMatrix(sb).transpose();
  out.W = MatX::Zero(2, 6);
  out.W.leftCols(3) = sigma_s * Bt.bottomRows(2);
  // Higher-order terms of the bound on the largest funnel the bound allows: ρ_b = σ_s √λmax.
  const double rho = sigma_s * std::sqrt(LambdaMax(bound_tf));
  const double m = std::max(0.0, sb.norm() - rho);
  const double g = 4.0 / ((1.0 + m * m) * (1.0 + m * m));
  const double nominal = guidance::PointingGuidance(p.scenario()).PointingErrorDeg(sb, last.t) * M_PI / 180.0;
  out.c = (deg * M_PI / 180.0 - nominal) / g - rho * rho * rho / 3.0 - rho * rho * sb.tail<2>().norm();
  return out;
}

QProblemConstants ComputeQProblemConstants(const FunnelProblem& p, const QProblemInput& in) {
  const auto& syn = p.scenario().synthesis;
  const int n = p.num_nodes();
  QProblemConstants c;
  c.lambda_V = in.decay_rate >= 0.0 ? in.decay_rate : syn.decay_rate_per_s;
  c.eps_setting = syn.eps;
  c.formulation = syn.formulation;
  const bool iss = c.iss();
  c.mu = iss ? 0.0 : (in.mu > 0.0 ? in.mu : syn.mu);
  c.offset_budget = iss ? (in.offset_budget > 0.0 ? in.offset_budget : syn.offset_budget_per_s) : 0.0;
  c.error_scale = in.error_scale;
  c.k_bar = syn.gain_bound;
  std::vector<double> lmax(n);
  double nu = INFINITY;
  for (int k = 0; k < n; ++k) {
    c.q_lo.push_back(syn.q_lo_fraction * LambdaMin(in.bound[k]));
    lmax[k] = LambdaMax(in.bound[k]);
    // ν ≤ 2 q_lo keeps 2νQ − ν²I ⪰ 0 on Q ⪰ q_lo I; √(q_lo λmax) is the typical eigenvalue.
    nu = std::min(nu, std::min(2.0 * c.q_lo[k], std::sqrt(c.q_lo[k] * lmax[k])));
  }
  // One ν for all nodes: with ν constant the gain LMI is linear along each interval, so
  // 2νQ(t) − ν²I ⪯ Q(t)² gives ‖Y(t)Q(t)⁻¹‖ ≤ k̄ on the whole interval, not only at nodes.
  c.nu.assign(n, nu);
  c.input_gain = InputGainFraction(p.scenario());
  c.held = SampledDataErrorBounds(p, in.bound, c.k_bar, in.error_scale);
  c.hold_failure = SampledDataFailure(p, c.held);
  for (int j = 0; j + 1 < n; ++j) {
    // The error the feedback sees: the perception bound widened by the hold's drift.
    const SampledDataBound& iv = c.held[j];
    // ‖e‖ ≤ s‖η‖ + l ≤ s √λmax(Q) + l = ρ_e on E_Q; the ball of radius ρ_e lies in E_{β²Q} for
    // β = ρ_e/√λmin(Q), with λmax, λmin bounded over the interval (docs/theory.md item 2).
    const double lam_max = std::max(lmax[j], lmax[j + 1]);
    // Item 1: ‖e‖² ≤ (1+ε)s²‖η‖² + (1+1/ε)l².  ε = l/(s‖η‖) minimises the right-hand side at
    // ‖η‖ (where it equals (s‖η‖ + l)²); with ‖η‖ = √λmax(bound) it is exact on the funnel's
    // outermost points, where the decrease condition is hardest (1-D search solved in closed form).
    // Formulation "iss": the Minkowski split e = e^s + e^l (‖e^s‖ ≤ s‖η‖, ‖e^l‖ ≤ l) is exact, so
    // s_q = s², R = l² and ε is not used (recorded as 0); the defect is the interval's d̄.
    c.defect.push_back(iss && j < static_cast<int>(in.defect.size()) ? in.defect[j] : 0.0);
    {
      // The error's share of the real world's input channel: ‖E_ω B̃_ω K̃ ẽ‖ ≤ ε Σ_c k_c ‖P_c ẽ‖ ≤
      // ε Σ_c k_c (s'_c‖η̃‖ + l'_c), k_c = max of the nodes' ‖B̃K̃P_cᵀ‖ (‖B̃‖k̄(s'‖η̃‖ + l') for an
      // LMI gain): its slope a column, its offset joins d̄ ("iss") or the slope over √μ ("paper").
      double slope = 0.0, offset = 0.0;
      if (c.input_gain > 0.0) {
        if (p.fixed_gain()) {
          for (int ch = 0; ch < errormodel::kNumErrorChannels; ++ch) {
            const MatX Pt = p.intervals()[j].basis.middleRows(errormodel::ErrorChannelFirstRow(ch), errormodel::ErrorChannelSize(ch)).transpose();
            double kc = 0.0;
            for (const int k : {j, j + 1})
              kc = std::max(kc, Eigen::JacobiSVD<MatX>(p.B() * p.nodes()[k].K_fixed * Pt).singularValues()(0));
            slope += kc * iv.s_c[ch];
            offset += kc * iv.l_c[ch];
          }
        } else {
          const double kb = Eigen::JacobiSVD<MatX>(MatX(p.B())).singularValues()(0) * c.k_bar;
          slope = kb * iv.s;
          offset = kb * iv.l;
        }
        slope *= c.input_gain;
        offset *= c.input_gain;
        if (iss) {
          c.defect.back() += offset;
        } else {
          slope += offset / std::sqrt(c.mu);
        }
      }
      c.input_error_slope.push_back(slope);
    }
    double eps = syn.eps;
    if (!(eps > 0.0)) eps = std::clamp(iv.l / std::max(iv.s * std::sqrt(lam_max), 1e-300), 1e-12, 1e12);
    if (iss) eps = 0.0;
    c.eps.push_back(eps);
    c.s_q.push_back(iss ? iv.s * iv.s : (1.0 + eps) * iv.s * iv.s);
    c.R.push_back(iss ? iv.l * iv.l : (1.0 + 1.0 / eps) * iv.l * iv.l);
    const double lam_min = std::min(c.q_lo[j], c.q_lo[j + 1]);
    double rho_e = iv.s * std::sqrt(lam_max) + iv.l;
    if (p.fixed_gain()) {
      // ‖ẽ‖² = Σ_c ‖P_c ẽ‖² ≤ Σ_c (s_c √λmax + l_c)² on E_Q; ε_c as above, per channel.
      std::array<double, 3> ec{}, sq{}, rc{};
      double r2 = 0.0;
      for (int ch = 0; ch < errormodel::kNumErrorChannels; ++ch) {
        const double sc = iv.s_c[ch], lc = iv.l_c[ch];
        double e = syn.eps;
        if (!(e > 0.0)) e = std::clamp(lc / std::max(sc * std::sqrt(lam_max), 1e-300), 1e-12, 1e12);
        ec[ch] = iss ? 0.0 : e;
        sq[ch] = iss ? sc * sc : (1.0 + e) * sc * sc;
        rc[ch] = iss ? lc * lc : (1.0 + 1.0 / e) * lc * lc;
        r2 += (sc * std::sqrt(lam_max) + lc) * (sc * std::sqrt(lam_max) + lc);
      }
      c.eps_c.push_back(ec);
      c.s_qc.push_back(sq);
      c.R_c.push_back(rc);
      rho_e = std::sqrt(r2);
      // Per torque axis i (the box |ũ_i + ξ̃_i| ≤ 1 is per axis): |k̃_iᵀẽ| ≤ Σ_c ‖P_c k̃_i‖ ‖P_c ẽ‖
      // with ‖P_c k̃_i(t)‖ ≤ max of the nodes' (a norm is convex along the FOH) and R̃_ii(t) ≥
      // min of the nodes' (the FOH of two numbers).
      Vec3 share = Vec3::Zero(), shrink;
      for (int ch = 0; ch < errormodel::kNumErrorChannels; ++ch) {
        const MatX Pt = p.intervals()[j].basis.middleRows(errormodel::ErrorChannelFirstRow(ch), errormodel::ErrorChannelSize(ch)).transpose();
        // Row i of K̃P_cᵀ is (P_c k̃_i)ᵀ: its norm per axis, the larger of the two nodes'.
        const Vec3 k = (p.nodes()[j].K_fixed * Pt).rowwise().norm().cwiseMax((p.nodes()[j + 1].K_fixed * Pt).rowwise().norm());
        share += k * (iv.s_c[ch] * std::sqrt(lam_max) + iv.l_c[ch]);
      }
      for (int i = 0; i < 3; ++i) {
        const double rmin = std::min(in.R_max[j](i, i), in.R_max[j + 1](i, i));
        const double cfrac = share(i) / std::sqrt(std::max(rmin, 1e-300));
        shrink(i) = cfrac < 1.0 ? (1.0 - cfrac) * (1.0 - cfrac) : 0.0;
      }
      c.ctrl_shrink.push_back(shrink);
    }
    c.beta_interval.push_back(rho_e / std::sqrt(lam_min));
  }
  for (int k = 0; k < n; ++k) {
    double b = 0.0;
    if (k > 0) b = std::max(b, c.beta_interval[k - 1]);
    if (k + 1 < n) b = std::max(b, c.beta_interval[k]);
    c.beta.push_back(b);
  }
  return c;
}

ErrorSplit SplitError(const VecX& e, double a) {
  const double n = e.norm();
  ErrorSplit out;
  out.slope = n > a ? VecX(e * (a / n)) : e;
  out.offset = e - out.slope;
  return out;
}

Mat6 MuRegionShape(const QProblemConstants& c) {
  const Mat6 CtC = c.C_mu.transpose() * c.C_mu;
  return c.mu * CtC.inverse();
}

namespace {
QProblemSolution SolveQProblemOnce(const FunnelProblem& p, const QProblemInput& in, const sdp::SolverBackend& backend,
                                   const sdp::SolverOptions& options) {
  QProblemSolution sol;
  sol.constants = ComputeQProblemConstants(p, in);
  sol.gamma = in.gamma;
  if (!sol.constants.hold_failure.empty()) {  // no funnel covers this period (not run: kNotRun)
    sol.message = sol.constants.hold_failure;
    return sol;
  }
  sdp::Program prog;
  std::vector<sdp::SymmetricVariable> Qv;
  std::vector<sdp::MatrixVariable> Yv;
  std::vector<LmiGainMultiplierVariables> mv;
  std::vector<FixedGainMultiplierVariables> fixed_mv;
  internal::ConstraintSink sink(&prog, 0u);
  internal::BuildInto(p, in, sol.constants, sink, &Qv, &Yv, &mv, &fixed_mv);
  sol.result = backend.Solve(prog, options);
  if (!sol.result.HasSolution()) {
    // Which constraint binds is DiagnoseQProblem's job (an elastic re-solve): the Farkas
    // certificate of an interior-point method weights nearly every family.
    std::string msg = "Q-problem " + std::string(to_string(sol.result.status)) + " (" + sol.result.backend_phase + ")";
    sol.message = msg;
    return sol;
  }
  for (size_t k = 0; k < Qv.size(); ++k) {
    Mat6 Q = sol.result.GetSolution(Qv[k]);
    Q = 0.5 * (Q + Q.transpose());
    sol.Q.push_back(Q);
    if (p.fixed_gain()) {
      sol.K.push_back(p.nodes()[k].K_fixed);
      sol.Y.push_back(sol.K.back() * Q);
    } else {
      sol.Y.push_back(sol.result.GetSolution(Yv[k]));
      sol.K.push_back(sol.Y.back() * Q.inverse());
    }
  }
  const bool iss = sol.constants.iss();
  for (const auto& m : fixed_mv) {
    IntervalMultipliers im;
    im.tau = sol.result.GetSolution(m[0]);
    for (int ch = 0; ch < errormodel::kNumErrorChannels; ++ch) {
      im.lambda_c[ch] = sol.result.GetSolution(m[1 + ch]);
      (iss ? im.offset_c : im.alpha_c)[ch] = sol.result.GetSolution(m[4 + ch]);
    }
    if (iss) im.defect = sol.result.GetSolution(m[7]);
    if (m[8].index >= 0) im.tau_input = sol.result.GetSolution(m[8]);
    if (m[9].index >= 0) im.tau_input_error = sol.result.GetSolution(m[9]);
    sol.multipliers.push_back(im);
  }
  for (const auto& m : mv) {
    IntervalMultipliers im;
    im.tau = sol.result.GetSolution(m[0]);
    im.tau_e = sol.result.GetSolution(m[1]);
    (iss ? im.offset : im.alpha) = sol.result.GetSolution(m[2]);
    im.lambda = sol.result.GetSolution(m[3]);
    if (iss) im.defect = sol.result.GetSolution(m[4]);
    if (m[5].index >= 0) im.tau_input = sol.result.GetSolution(m[5]);
    if (m[6].index >= 0) im.tau_input_error = sol.result.GetSolution(m[6]);
    sol.multipliers.push_back(im);
  }
  sol.log_det_Q0 = std::log(sol.Q[0].determinant());
  sol.message = "ok";
  return sol;
}
}  // namespace

QProblemSolution SolveQProblem(const FunnelProblem& p, const QProblemInput& in, const sdp::SolverBackend& backend,
                               const sdp::SolverOptions& options) {
  // An interior-point solution (often kSolvedInaccurate) is kept only when its decrease vertex
  // matrices pass the proof `verify` applies (ProveDecreaseVertices: negative definite with the
  // evaluation's rounding bounded, docs/theory.md § Rounding-safe definiteness); otherwise it is
  // re-solved with the solver's gap and feasibility tolerances 100× tighter, and if that is not
  // enough once more, also with the decrease condition's corner kept below zero by what the
  // proof found missing (docs/theory.md § Verification).
  QProblemInput q = in;
  sdp::SolverOptions opt = options;
  QProblemSolution sol = SolveQProblemOnce(p, q, backend, opt);
  if (!in.polish) return sol;
  for (int attempt = 0; sol.ok(); ++attempt) {
    const VertexProof proof = ProveDecreaseVertices(p, sol);
    sol.vertex_violation = WorstVertexViolation(p, sol);
    sol.vertex_proof_margin = proof.margin;
    sol.decrease_margin = q.decrease_margin;
    sol.resolves = attempt;
    if (proof.proved) return sol;
    if (attempt == 2) {
      sol.result.status = sdp::SolveStatus::kNumericalError;
      sol.message = "Q-problem solution fails the vertex proof (margin " + FormatShort(proof.margin) + " on interval " +
                    std::to_string(proof.interval) + ", lambda_max/|M| = " + FormatShort(sol.vertex_violation) +
                    ") after two re-solves with a decrease margin up to " + FormatShort(q.decrease_margin);
      return sol;
    }
    if (attempt > 0) q.decrease_margin += std::max(2.0 * proof.abs_violation, proof.corner_margin_needed);
    opt.gap_tolerance = std::max(1e-10, 0.01 * opt.gap_tolerance);
    opt.feasibility_tolerance = std::max(1e-10, 0.01 * opt.feasibility_tolerance);
    spdlog::info("synthesize: the Q-problem's vertex proof fails (margin {:.2e}, lambda_max/|M| {:.2e}): re-solving with a "
                 "decrease margin {:.2e} and tolerances {:.0e}",
                 proof.margin, sol.vertex_violation, q.decrease_margin, opt.feasibility_tolerance);
    sol = SolveQProblemOnce(p, q, backend, opt);
  }
  return sol;
}

}  // namespace rcvs::funnel
