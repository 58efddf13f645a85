#include "verify/robustness_margin.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <optional>

#include "core/definiteness.h"
#include "core/eigenvalues.h"
#include "core/error.h"
#include "core/io.h"
#include "core/log.h"
#include "funnel/remainder_bound.h"
#include "verify/internal/control_proof.h"

namespace rcvs::verify {

using funnel::FunnelProblem;
using funnel::IntervalMultipliers;
using funnel::FixedGainMultiplierUsed;
using funnel::FixedGainMultiplierVariables;
using funnel::LmiGainMultiplierUsed;
using funnel::LmiGainMultiplierVariables;
using funnel::QProblemConstants;
using funnel::QProblemInput;
using funnel::QProblemSolution;
using funnel::Evaluation;
using funnel::RoundingBound;
using funnel::ProveDecreaseVertices;
using funnel::kVertexRoundingDepth;
using sdp::AffineExpr;
using sdp::AffineMatrix;

namespace {

// The remainder's offsets on the recorded bound (the interpolation defect and [uncertainty]'s
// disturbance, RemainderBound::offset, as provenance recomputes them): the Q-problem's own input
// d̄, to which ComputeQProblemConstants adds the input channel's share of the (scaled) error
// offset. The recorded `defect_bound` already holds that share at the calibrated bound, so it is
// not the input: fed back, the share would count twice (and not scale with the error).
std::vector<double> RemainderOffsetsOn(const FunnelProblem& p, const std::vector<Mat6>& bound, const QProblemSolution& sol) {
  if (!sol.constants.iss()) return {};  // "paper" carries them in γ, as recorded
  return funnel::RemainderOffsets(funnel::RigorousRemainderBound(p, bound, 0.0));
}

// The input of the Q-problem that produced `sol` (its state bound, R_max, γ, μ, λ_V, the
// remainder's offsets) with the perception bound scaled.
QProblemInput FinalInput(const std::vector<Mat6>& bound, const std::vector<Mat3>& R_max, const QProblemSolution& sol,
                         const std::vector<double>& remainder_offsets, double error_scale) {
  QProblemInput in;
  in.bound = bound;
  in.R_max = R_max;
  in.gamma = sol.gamma;
  in.mu = sol.constants.mu;
  in.offset_budget = sol.constants.offset_budget;
  in.defect = remainder_offsets;
  in.decay_rate = sol.constants.lambda_V;
  in.error_scale = error_scale;
  return in;
}

// −M − t[I₆ 0; 0 0] ⪰ 0: the decrease condition with its 6×6 corner kept the margin variable t
// below zero.
AffineMatrix WithCornerMargin(const AffineMatrix& negM, const sdp::Variable& t) {
  MatX N = MatX::Zero(negM.rows(), negM.rows());
  N.topLeftCorner(6, 6).setIdentity();
  return negM - t * N;
}

// The margin variable t ≤ 1 of the multipliers' SDP, maximised, so that a feasible choice is
// interior and passes the exact check.
sdp::Variable AddCornerMargin(sdp::Program& prog) {
  const sdp::Variable t = prog.NewScalarVariable("margin");
  prog.AddLinearInequality(1.0 - AffineExpr(t), "margin <= 1");
  prog.AddLinearCost(-1.0 * AffineExpr(t));
  return t;
}

// The check of interval j, for either gain: what both read, computed once.
// The three vertex matrices of an interval proved ⪯ 0 with their rounding bounded (docs/theory.md
// § Rounding-safe definiteness): `at(v, e)` evaluates vertex v (0 the start, 1 the end, 2 the
// cross term) as a value or as its absolute evaluation.
template <typename At>
bool VerticesProved(const At& at) {
  for (int v = 0; v < 3; ++v) {
    if (!ProveNegativeSemidefinite(at(v, Evaluation::kValue), RoundingBound(at(v, Evaluation::kAbsolute), kVertexRoundingDepth)).proved) {
      return false;
    }
  }
  return true;
}

struct IntervalCheck {
  IntervalCheck(const FunnelProblem& p, const std::vector<Mat3>& R_max, const QProblemSolution& sol,
                const QProblemConstants& c, int j, const sdp::SolverBackend& backend,
                const sdp::SolverOptions& options)
      : p(p), R_max(R_max), sol(sol), c(c), j(j), backend(backend), options(options),
        at(" on interval " + std::to_string(j)),
        g(sol.gamma[j]),
        mmax(p.scenario().synthesis.multiplier_max),
        lv(c.lambda_V),
        Q0(0.5 * (sol.Q[j] + sol.Q[j].transpose())),
        Q1(0.5 * (sol.Q[j + 1] + sol.Q[j + 1].transpose())),
        Qdot((Q1 - Q0) / (p.nodes()[j + 1].t - p.nodes()[j].t)),
        Qdot_abs((Q1.cwiseAbs() + Q0.cwiseAbs()) / (p.nodes()[j + 1].t - p.nodes()[j].t)),
        A0(p.nodes()[j].A),
        A1(p.nodes()[j + 1].A) {}

  /// nullopt when the interval holds, else what fails.
  std::optional<std::string> FixedGainFailure() const;
  std::optional<std::string> LmiGainFailure() const;

  const FunnelProblem& p;
  const std::vector<Mat3>& R_max;
  const QProblemSolution& sol;
  const QProblemConstants& c;
  const int j;
  const sdp::SolverBackend& backend;
  const sdp::SolverOptions& options;
  const std::string at;  // " on interval j", for the failure's words
  const double g, mmax, lv;
  // Symmetric to the last bit (a Q read back from funnel.json is symmetric only to rounding):
  // the Program takes the LMIs with Q as data.
  const Mat6 Q0, Q1, Qdot;
  const Mat6 Qdot_abs;  // Q̇'s absolute evaluation (|Q₁| + |Q₀|)/Δt, for the rounding bound
  const Mat6& A0;
  const Mat6& A1;
};

std::optional<std::string> IntervalCheck::FixedGainFailure() const {
  const Mat3 &R0 = R_max[j], &R1 = R_max[j + 1];
  sdp::Program prog;
  // The control condition has no multiplier: its three Bernstein coefficients, evaluated.
  const Vec3& shrink = c.ctrl_shrink[j];
  if (!(shrink.minCoeff() > 0.0)) return "control bound" + at + ": the error's torque alone exceeds the room";
  const MatX &K0 = p.nodes()[j].K_fixed, &K1 = p.nodes()[j + 1].K_fixed;
  if (!(internal::FixedGainControlProofMargin(Q0, Q1, K0, K1, R0, R1, shrink) > 0.0)) {
    return "control bound" + at;
  }
  const Mat6& T = p.intervals()[j].basis;
  // Accepted only through the vertex proof (and the error rows) with the multipliers.
  auto passes = [&](const IntervalMultipliers& im) {
    if (c.iss()) {  // Σ_c β_c + β_d ≤ α
      const double spent_abs = std::abs(im.offset_c[0]) + std::abs(im.offset_c[1]) + std::abs(im.offset_c[2]) + std::abs(im.defect);
      if (RowLowerBound(c.offset_budget - im.OffsetBudgetSpent(true), c.offset_budget + spent_abs, 8) < 0.0) return false;
    }
    for (int ch = 0; ch < errormodel::kNumErrorChannels && !c.iss(); ++ch) {
      const double a = c.mu * im.lambda_c[ch], b = c.R_c[j][ch] * im.alpha_c[ch];
      if (RowLowerBound(a - b, std::abs(a) + std::abs(b), 8) < 0.0) return false;
    }
    auto M = [&](const Mat6& A, const MatX& K, const Mat6& Q, Evaluation e) {
      return FixedGainDmiNumeric(p, A, K, Q, e == Evaluation::kValue ? Qdot : Qdot_abs, T, im, g, c, j, e);
    };
    return VerticesProved([&](int v, Evaluation e) {
      if (v < 2) return v == 0 ? M(A0, K0, Q0, e) : M(A1, K1, Q1, e);
      return MatX(0.5 * (M(A0, K0, Q1, e) + M(A1, K1, Q0, e)));
    });
  };
  if (passes(sol.multipliers[j])) return std::nullopt;  // the certificate's own multipliers still do
  // Re-chosen by an SDP that maximises the decrease corner's margin t (−M ⪰ t[I₆ 0; 0 0]), so
  // that a feasible choice is interior and passes the exact check.
  FixedGainMultiplierVariables m;
  for (int i = 0; i < static_cast<int>(m.size()); ++i) {
    if (!FixedGainMultiplierUsed(c, j, i)) continue;
    m[i] = prog.NewScalarVariable("m" + std::to_string(i));
    prog.AddLinearInequality(AffineExpr(m[i]), "multiplier >= 0");
    prog.AddLinearInequality(mmax - AffineExpr(m[i]), "multiplier <= multiplier_max");
  }
  if (c.iss()) {
    AffineExpr budget(c.offset_budget);
    for (int i = 4; i < 8; ++i) budget = budget - AffineExpr(m[i]);
    prog.AddLinearInequality(budget, "offset budget");
  }
  for (int ch = 0; ch < errormodel::kNumErrorChannels && !c.iss(); ++ch) {
    prog.AddLinearInequality(c.mu * AffineExpr(m[1 + ch]) - c.R_c[j][ch] * AffineExpr(m[4 + ch]), "error offset");
  }
  const sdp::Variable t = AddCornerMargin(prog);
  const AffineMatrix q0(Q0), q1(Q1), qd(Qdot);
  auto corner = [&](const AffineMatrix& negM) { return WithCornerMargin(negM, t); };
  prog.AddLmi(corner(-FixedGainDmi(p, A0, K0, q0, qd, T, m, g, c, j)), "decrease at the start");
  prog.AddLmi(corner(-FixedGainDmi(p, A1, K1, q1, qd, T, m, g, c, j)), "decrease at the end");
  prog.AddLmi(corner(-0.5 * (FixedGainDmi(p, A0, K0, q1, qd, T, m, g, c, j) +
                             FixedGainDmi(p, A1, K1, q0, qd, T, m, g, c, j))),
              "decrease cross term");
  const sdp::SolveResult r = backend.Solve(prog, options);
  if (!r.HasSolution()) return "decrease condition" + at + " (no multipliers: " + std::string(to_string(r.status)) + ")";
  IntervalMultipliers im;
  im.tau = r.GetSolution(m[0]);
  for (int ch = 0; ch < errormodel::kNumErrorChannels; ++ch) {
    im.lambda_c[ch] = r.GetSolution(m[1 + ch]);
    (c.iss() ? im.offset_c : im.alpha_c)[ch] = r.GetSolution(m[4 + ch]);
  }
  if (c.iss()) im.defect = r.GetSolution(m[7]);
  if (m[8].index >= 0) im.tau_input = r.GetSolution(m[8]);
  if (m[9].index >= 0) im.tau_input_error = r.GetSolution(m[9]);
  if (!passes(im)) return "decrease condition" + at + " (vertex check, margin " + FormatShort(r.GetSolution(t)) + ")";
  return std::nullopt;
}

std::optional<std::string> IntervalCheck::LmiGainFailure() const {
  sdp::Program prog;
  // The LMI gain: its control LMI at the nodes with the scaled β, evaluated.
  for (const int k : {j, j + 1}) {
    const double b = c.beta[k];  // the larger β of the node's intervals, as the builder imposes
    MatX M(9, 9), Ma(9, 9);
    M << sol.Q[k] / ((1 + b) * (1 + b)), sol.Y[k].transpose(), sol.Y[k], R_max[k];
    Ma << sol.Q[k].cwiseAbs() / ((1 + b) * (1 + b)), sol.Y[k].cwiseAbs().transpose(), sol.Y[k].cwiseAbs(), R_max[k].cwiseAbs();
    if (!ProvePositiveDefinite(M, RoundingBound(Ma, 4)).proved) return "control bound at node " + std::to_string(k);
  }
  const MatX &Y0 = sol.Y[j], &Y1 = sol.Y[j + 1];
  auto passes = [&](const IntervalMultipliers& im) {
    const double k2l = c.k_bar * c.k_bar * im.lambda;
    if (RowLowerBound(im.tau_e - k2l, std::abs(im.tau_e) + std::abs(k2l), 8) < 0.0) return false;
    if (c.iss()) {
      if (RowLowerBound(c.offset_budget - im.OffsetBudgetSpent(false), c.offset_budget + std::abs(im.offset) + std::abs(im.defect), 8) < 0.0) {
        return false;
      }
    } else {
      const double a = c.mu * im.lambda, b = c.R[j] * im.alpha;
      if (RowLowerBound(a - b, std::abs(a) + std::abs(b), 8) < 0.0) return false;
    }
    auto M = [&](const Mat6& A, const Mat6& Q, const MatX& Y, Evaluation e) {
      return DmiMatrixNumeric(p, A, Q, Y, e == Evaluation::kValue ? Qdot : Qdot_abs, im, g, c, j, e);
    };
    return VerticesProved([&](int v, Evaluation e) {
      if (v < 2) return v == 0 ? M(A0, Q0, Y0, e) : M(A1, Q1, Y1, e);
      return MatX(0.5 * (M(A0, Q1, Y1, e) + M(A1, Q0, Y0, e)));
    });
  };
  if (passes(sol.multipliers[j])) return std::nullopt;
  LmiGainMultiplierVariables m;
  for (int i = 0; i < static_cast<int>(m.size()); ++i) {
    if (!LmiGainMultiplierUsed(c, j, i)) continue;
    m[i] = prog.NewScalarVariable("m" + std::to_string(i));
    prog.AddLinearInequality(AffineExpr(m[i]), "multiplier >= 0");
    prog.AddLinearInequality(mmax - AffineExpr(m[i]), "multiplier <= multiplier_max");
  }
  prog.AddLinearInequality(AffineExpr(m[1]) - c.k_bar * c.k_bar * AffineExpr(m[3]), "error gain");
  if (c.iss()) {
    prog.AddLinearInequality(c.offset_budget - AffineExpr(m[2]) - AffineExpr(m[4]), "offset budget");
  } else {
    prog.AddLinearInequality(c.mu * AffineExpr(m[3]) - c.R[j] * AffineExpr(m[2]), "error offset");
  }
  const sdp::Variable t = AddCornerMargin(prog);
  auto corner = [&](const AffineMatrix& negM) { return WithCornerMargin(negM, t); };
  const AffineMatrix q0(Q0), q1(Q1), y0(Y0), y1(Y1), qd(Qdot);
  prog.AddLmi(corner(-DmiMatrix(p, A0, q0, y0, qd, m, g, c, j)), "decrease at the start");
  prog.AddLmi(corner(-DmiMatrix(p, A1, q1, y1, qd, m, g, c, j)), "decrease at the end");
  prog.AddLmi(corner(-0.5 * (DmiMatrix(p, A0, q1, y1, qd, m, g, c, j) + DmiMatrix(p, A1, q0, y0, qd, m, g, c, j))),
              "decrease cross term");
  const sdp::SolveResult r = backend.Solve(prog, options);
  if (!r.HasSolution()) return "decrease condition" + at + " (no multipliers: " + std::string(to_string(r.status)) + ")";
  IntervalMultipliers im{r.GetSolution(m[0]), r.GetSolution(m[1]), c.iss() ? 0.0 : r.GetSolution(m[2]), r.GetSolution(m[3])};
  if (c.iss()) {
    im.offset = r.GetSolution(m[2]);
    im.defect = r.GetSolution(m[4]);
  }
  if (m[5].index >= 0) im.tau_input = r.GetSolution(m[5]);
  if (m[6].index >= 0) im.tau_input_error = r.GetSolution(m[6]);
  if (!passes(im)) return "decrease condition" + at + " (vertex check, margin " + FormatShort(r.GetSolution(t)) + ")";
  return std::nullopt;
}


}  // namespace

RobustnessMargin BisectMargin(const std::function<bool(double, std::string*)>& holds_at, double c_max, double rel_tol) {
  Stopwatch clock;
  RobustnessMargin out;
  auto holds = [&](double f) {
    ++out.evaluations;
    std::string w;
    bool ok = false;
    try {
      ok = holds_at(f, &w);
    } catch (const RunError& e) {
      // The constants at this factor cannot be posed (e.g. the fixed gain's error torque alone
      // exceeds the room): the proof fails there, and that is the margin's limit.
      w = e.what();
    }
    if (!ok && (out.failing == 0.0 || f < out.failing)) {
      out.failing = f;
      out.limit = w;
    }
    return ok;
  };
  if (!holds(1.0)) {
    out.seconds = clock.Seconds();
    return out;
  }
  // Bracket by doubling, then bisect the bracket to the relative tolerance.
  double lo = 1.0, hi = 2.0;
  while (hi <= c_max && holds(hi)) {
    lo = hi;
    hi *= 2.0;
  }
  if (hi > c_max) {
    out.factor = lo;
    out.failing = INFINITY;
    out.seconds = clock.Seconds();
    return out;
  }
  while (hi - lo > rel_tol * lo) {
    const double mid = 0.5 * (lo + hi);
    (holds(mid) ? lo : hi) = mid;
  }
  out.factor = lo;
  out.seconds = clock.Seconds();
  return out;
}

namespace {

bool HoldsWithErrorScaleAndOffsets(const FunnelProblem& p, const std::vector<Mat6>& bound, const std::vector<Mat3>& R_max,
                                   const QProblemSolution& sol, const std::vector<double>& remainder_offsets,
                                   double error_scale, const sdp::SolverBackend& backend,
                                   const sdp::SolverOptions& options, std::string* why) {
  const QProblemConstants c = ComputeQProblemConstants(p, FinalInput(bound, R_max, sol, remainder_offsets, error_scale));
  std::optional<std::string> failure;
  if (!c.hold_failure.empty()) failure = c.hold_failure;
  for (int j = 0; !failure && j + 1 < p.num_nodes(); ++j) {
    const IntervalCheck check(p, R_max, sol, c, j, backend, options);
    failure = p.fixed_gain() ? check.FixedGainFailure() : check.LmiGainFailure();
  }
  if (failure && why) *why = *failure;
  return !failure;
}

}  // namespace

bool HoldsWithErrorScale(const FunnelProblem& p, const std::vector<Mat6>& bound, const std::vector<Mat3>& R_max,
                         const QProblemSolution& sol, double error_scale, const sdp::SolverBackend& backend,
                         const sdp::SolverOptions& options, std::string* why) {
  return HoldsWithErrorScaleAndOffsets(p, bound, R_max, sol, RemainderOffsetsOn(p, bound, sol), error_scale, backend,
                                       options, why);
}

RobustnessMargin ComputeRobustnessMargin(const FunnelProblem& p, const std::vector<Mat6>& bound,
                                         const std::vector<Mat3>& R_max, const QProblemSolution& sol,
                                         const sdp::SolverBackend& backend, const sdp::SolverOptions& options,
                                         double c_max, double rel_tol) {
  const std::vector<double> offsets = RemainderOffsetsOn(p, bound, sol);
  return BisectMargin(
      [&](double f, std::string* w) {
        return HoldsWithErrorScaleAndOffsets(p, bound, R_max, sol, offsets, f, backend, options, w);
      },
      c_max, rel_tol);
}

RobustnessMargin ComputeSynthesisMargin(const FunnelProblem& p, const std::vector<Mat6>& bound,
                                        const std::vector<Mat3>& R_max, const QProblemSolution& sol,
                                        const sdp::SolverBackend& backend, const sdp::SolverOptions& options,
                                        double c_max, double rel_tol) {
  const std::vector<double> offsets = RemainderOffsetsOn(p, bound, sol);
  auto feasible = [&](double f, std::string* w) {
    const QProblemSolution r = SolveQProblem(p, FinalInput(bound, R_max, sol, offsets, f), backend, options);
    if (!r.ok()) {
      *w = r.message;
      return false;
    }
    // SolveQProblem keeps only solutions that pass the vertex proof; proved again here
    // because a margin is a claim about the proof.
    if (!ProveDecreaseVertices(p, r).proved) {
      *w = "decrease condition (vertex proof of the re-solved funnel)";
      return false;
    }
    return true;
  };
  return BisectMargin(feasible, c_max, rel_tol);
}

}  // namespace rcvs::verify
