// The Q-problem's constraints (funnel/qproblem.h, docs/theory.md items 1–3, 6–8): the LMI-gain
// and the fixed-gain builders, into a ConstraintSink (internal/qproblem_build.h).
#include <algorithm>
#include <cmath>
#include <string>

#include "core/eigenvalues.h"
#include "core/error.h"
#include "core/io.h"
#include "funnel/internal/qproblem_build.h"
#include "funnel/qproblem.h"

namespace rcvs::funnel {

using internal::BuildInto;
using internal::ConstraintSink;
using sdp::AffineExpr;
using sdp::AffineMatrix;

namespace {

double MaxEig(const Mat6& A, const Mat6& B) { return std::max(LambdaMax(A), LambdaMax(B)); }

// −M − margin·[I₆ 0; 0 0] ⪰ 0: the decrease condition with its 6×6 corner kept `margin` below
// zero (QProblemInput::decrease_margin; 0: as posed).
AffineMatrix WithMargin(const AffineMatrix& negM, double margin) {
  if (!(margin > 0.0)) return negM;
  MatX N = MatX::Zero(negM.rows(), negM.rows());
  N.topLeftCorner(6, 6).setIdentity();
  return negM - AffineMatrix(MatX(margin * N));
}

// The rate that sets the decrease slack's unit: λ_V, or one over the horizon when λ_V is smaller
// (a funnel with λ_V = 0 still needs a scale).
double DecreaseScaleRate(const FunnelProblem& p) {
  const double horizon = p.nodes().back().t - p.nodes().front().t;
  return std::max(p.scenario().synthesis.decay_rate_per_s, 1.0 / horizon);
}

// The constraints every funnel shares: the exit constraint and the objective — max (det Q̃0)^(1/6),
// or with QProblemInput::entry_floor the exit's first-order term z = λmax(W Q̃(tf) Wᵀ) minimised
// subject to (det Q̃0)^(1/6) ≥ floor (synthesis.entry_fraction).
void AddExitAndObjective(const FunnelProblem& p, const QProblemInput& in, ConstraintSink& sink,
                         const std::vector<sdp::SymmetricVariable>& Qv) {
  const auto& syn = p.scenario().synthesis;
  const int n = p.num_nodes();
  if (syn.terminal_pointing_deg > 0.0) {
    const ExitConstraint ex = MakeExitConstraint(p, in.bound.back(), syn.terminal_pointing_deg);
    if (!(ex.c > 0.0)) {
      throw RunError("synthesis.terminal_pointing_deg: " + FormatFull(syn.terminal_pointing_deg) +
                     " deg is below the nominal's own pointing error at tf plus the bound's curvature terms");
    }
    const AffineMatrix Qf(Qv[n - 1]);
    sink.Lmi(QConstraintFamily::kExit,
             AffineMatrix(Eigen::Matrix2d(ex.c * ex.c * Eigen::Matrix2d::Identity())) - ex.W * Qf * MatX(ex.W.transpose()),
             "exit constraint: pointing over E_Q(tf) <= synthesis.terminal_pointing_deg",
             std::max(ex.c * ex.c, (ex.W * in.bound.back() * ex.W.transpose()).trace() / 2.0), n - 1);
  }
  if (sink.elastic()) return;  // the diagnosis minimises the slacks only
  sdp::Program* prog = sink.prog();
  if (in.entry_floor > 0.0) {
    const ExitConstraint ex = MakeExitConstraint(p, in.bound.back(), 1.0);  // W does not depend on the angle
    const AffineMatrix Qf(Qv[n - 1]);
    const sdp::Variable z = prog->NewScalarVariable("exit_first_order");
    prog->AddLmi(AffineMatrix::Identity(2, in.exit_scale_z * AffineExpr(z)) - ex.W * Qf * MatX(ex.W.transpose()),
                 "exit objective: W Q(tf) W^T <= z z0 I");
    AffineExpr cost = in.exit_weight_z * AffineExpr(z);
    if (in.exit_weight_r > 0.0) {
      const sdp::Variable r = prog->NewScalarVariable("exit_attitude_extent");
      MatX Psig = MatX::Zero(3, 6);
      Psig.leftCols(3).setIdentity();
      prog->AddLmi(AffineMatrix::Identity(3, in.exit_scale_r * AffineExpr(r)) - Psig * Qf * MatX(Psig.transpose()),
                   "exit objective: Q_sigma(tf) <= r r0 I");
      cost = cost + in.exit_weight_r * AffineExpr(r);
    }
    const sdp::Variable g = prog->AddGeometricMeanLowerBound(AffineMatrix(Qv[0]), "entry");
    prog->AddLinearInequality(AffineExpr(g) - in.entry_floor, "entry volume >= synthesis.entry_fraction of the largest");
    prog->AddLinearCost(cost);
    return;
  }
  prog->AddMaximizeLogDet(AffineMatrix(Qv[0]), "logdet_Q0");
}

// The fixed-gain funnel (docs/theory.md § Fixed-gain funnel): Q_k only (Y_k = K_k Q_k), the
// per-channel error S-procedure, the control bound on the whole interval by its Bernstein
// coefficients (K(t)Q(t) is quadratic in t), no gain bound.
void BuildFixedGainProblem(const FunnelProblem& p, const QProblemInput& in, const QProblemConstants& c,
                           ConstraintSink& sink, std::vector<sdp::SymmetricVariable>* Qv,
                           std::vector<FixedGainMultiplierVariables>* mult) {
  sdp::Program* prog = sink.prog();
  const auto& syn = p.scenario().synthesis;
  const double lambda_ref = DecreaseScaleRate(p);
  const int n = p.num_nodes();
  for (int k = 0; k < n; ++k) Qv->push_back(prog->NewSymmetricVariable(6, "Q" + std::to_string(k)));
  for (int k = 0; k < n; ++k) {
    const std::string at = " (node " + std::to_string(k) + ", t = " + FormatFull(p.nodes()[k].t) + " s)";
    const AffineMatrix Q((*Qv)[k]);
    sink.Lmi(QConstraintFamily::kStateBound, AffineMatrix(in.bound[k]) - Q, "state bound Q <= Q_max" + at,
             LambdaMax(in.bound[k]), k);
    if (c.iss()) {
      sink.HardLmi(Q, "Q >= 0" + at);  // no μ-region (docs/theory.md § Bounded-disturbance form)
    } else {
      sink.HardLmi(Q - AffineMatrix(MuRegionShape(c)), "lower bound Q >= mu (C_mu^T C_mu)^-1" + at);
    }
  }
  // [Q, Qk̃_i; k̃_iᵀQ, (1 − c_i)²R̃_ii] ⪰ 0 ⟺ k̃_iᵀQk̃_i ≤ (1 − c_i)²R̃_ii: the torque of k̃_iᵀη̃ over
  // E_Q(t) leaves axis i's error share c_i of its room (ComputeQProblemConstants).
  auto ctrl = [&](const AffineMatrix& Qa, const AffineMatrix& KQ, double R_ii, double shrink, int i) {
    AffineMatrix m(7, 7);
    const AffineMatrix kQ = KQ.Block(i, 0, 1, 6);
    m.SetBlock(0, 0, Qa);
    m.SetBlock(0, 6, kQ.transpose());
    m.SetBlock(6, 0, kQ);
    m.SetBlock(6, 6, AffineMatrix(MatX::Constant(1, 1, shrink * R_ii)));
    return m;
  };
  for (int j = 0; j + 1 < n; ++j) {
    const std::string at = " (interval " + std::to_string(j) + ")";
    FixedGainMultiplierVariables m;
    m[0] = prog->NewScalarVariable("tau" + std::to_string(j));
    for (int ch = 0; ch < errormodel::kNumErrorChannels; ++ch) {
      m[1 + ch] = prog->NewScalarVariable(std::string("lambda_") + errormodel::ErrorChannelName(ch) + std::to_string(j));
      m[4 + ch] = prog->NewScalarVariable(std::string(c.iss() ? "beta_" : "alpha_") + errormodel::ErrorChannelName(ch) +
                                          std::to_string(j));
    }
    if (c.iss()) m[7] = prog->NewScalarVariable("beta_defect" + std::to_string(j));
    if (FixedGainMultiplierUsed(c, j, 8)) m[8] = prog->NewScalarVariable("tau_input" + std::to_string(j));
    if (FixedGainMultiplierUsed(c, j, 9)) m[9] = prog->NewScalarVariable("tau_input_error" + std::to_string(j));
    mult->push_back(m);
    for (const auto& v : m) {
      if (v.index < 0) continue;  // not in this problem (β_d of the paper form, the input channel's)
      sink.HardLinear(AffineExpr(v), "multiplier >= 0" + at);
      sink.Linear(QConstraintFamily::kMultiplierMax, syn.multiplier_max - AffineExpr(v),
                  "multiplier <= multiplier_max" + at, syn.multiplier_max, j);
    }
    if (c.iss()) {
      // Σ_c β_c + β_d ≤ α: the offsets' and the defect's share of the budget α V on ∂E_Q.
      AffineExpr budget(c.offset_budget);
      for (int ch = 4; ch < 8; ++ch) budget = budget - AffineExpr(m[ch]);
      sink.Linear(QConstraintFamily::kErrorOffset, budget, "offset budget sum beta <= alpha" + at, c.offset_budget, j);
    }
    for (int ch = 0; ch < errormodel::kNumErrorChannels && !c.iss(); ++ch) {
      // λ_c R_c ≤ α_c μ: the channel's offset is absorbed outside the μ-region.
      sink.Linear(QConstraintFamily::kErrorOffset, c.mu * AffineExpr(m[1 + ch]) - c.R_c[j][ch] * AffineExpr(m[4 + ch]),
                  std::string("error offset (") + errormodel::ErrorChannelName(ch) + " channel) R alpha <= mu lambda" + at, c.mu, j,
                  m[1 + ch].index);
    }
    const double dt = p.nodes()[j + 1].t - p.nodes()[j].t;
    const AffineMatrix Q0((*Qv)[j]), Q1((*Qv)[j + 1]);
    const AffineMatrix Qdot = (1.0 / dt) * (Q1 - Q0);
    const double g = in.gamma[j];
    const Mat6& A0 = p.nodes()[j].A;
    const Mat6& A1 = p.nodes()[j + 1].A;
    const MatX& K0 = p.nodes()[j].K_fixed;
    const MatX& K1 = p.nodes()[j + 1].K_fixed;
    const Mat6& T = p.intervals()[j].basis;
    // Decrease slack on the 6×6 corner, in units of λ_ref λmax(bound): s = 1 is about the
    // decay rate λ_ref withdrawn on the largest admissible funnel.
    const double rho_dec = lambda_ref * MaxEig(in.bound[j], in.bound[j + 1]);
    const auto dec = QConstraintFamily::kDecrease;
    const double dm = in.decrease_margin;
    sink.Lmi(dec, WithMargin(-FixedGainDmi(p, A0, K0, Q0, Qdot, T, m, g, c, j), dm),
             "decrease condition at the start" + at, rho_dec, j, 0, 6, 0);
    sink.Lmi(dec, WithMargin(-FixedGainDmi(p, A1, K1, Q1, Qdot, T, m, g, c, j), dm),
             "decrease condition at the end" + at, rho_dec, j, 0, 6, 1);
    sink.Lmi(dec,
             WithMargin(-0.5 * (FixedGainDmi(p, A0, K0, Q1, Qdot, T, m, g, c, j) +
                                FixedGainDmi(p, A1, K1, Q0, Qdot, T, m, g, c, j)),
                        dm),
             "decrease condition cross term" + at, rho_dec, j, 0, 6, 2);
    const Mat3& R0 = in.R_max[j];
    const Mat3& R1 = in.R_max[j + 1];
    const auto ctl = QConstraintFamily::kControl;
    const AffineMatrix KQ0 = K0 * Q0, KQ1 = K1 * Q1, KQx = 0.5 * (K0 * Q1 + K1 * Q0);
    for (int i = 0; i < 3; ++i) {
      const double shrink = c.ctrl_shrink[j](i);
      if (!(shrink > 0.0)) {
        throw RunError("synthesis: interval " + std::to_string(j) + ": the perception error's torque K e alone exceeds the "
                       "torque room R_max on axis " + std::string(1, "xyz"[i]) +
                       " (fixed gain): raise constraints.u_max_Nm or lower synthesis.tracking_bandwidth_rad_s");
      }
      // Control slack on the axis's entry, in units of (1 − c_i)² λmax(R̃_max), so that one slack
      // s is the same room s λmax(R̃_max) added to every axis's R̃_ii (diagnosis.cc
      // SuggestTorque); the tag is the axis.
      const double rho_u = shrink * std::max(R0.maxCoeff(), R1.maxCoeff());
      const std::string axis = std::string(" (axis ") + "xyz"[i] + ")";
      sink.Lmi(ctl, ctrl(Q0, KQ0, R0(i, i), shrink, i), "control bound k_i^T Q k_i <= (1-c_i)^2 R_ii at the start" + axis + at,
               rho_u, j, 6, 1, i);
      sink.Lmi(ctl, ctrl(Q1, KQ1, R1(i, i), shrink, i), "control bound k_i^T Q k_i <= (1-c_i)^2 R_ii at the end" + axis + at,
               rho_u, j, 6, 1, i);
      sink.Lmi(ctl, ctrl(0.5 * (Q0 + Q1), KQx, 0.5 * (R0(i, i) + R1(i, i)), shrink, i),
               "control bound k_i^T Q k_i <= (1-c_i)^2 R_ii cross term" + axis + at, rho_u, j, 6, 1, i);
    }
  }
  AddExitAndObjective(p, in, sink, *Qv);
}

void BuildLmiGainProblem(const FunnelProblem& p, const QProblemInput& in, const QProblemConstants& c,
                         ConstraintSink& sink, std::vector<sdp::SymmetricVariable>* Qv,
                         std::vector<sdp::MatrixVariable>* Yv, std::vector<LmiGainMultiplierVariables>* mult) {
  sdp::Program* prog = sink.prog();
  const auto& syn = p.scenario().synthesis;
  const double lambda_ref = DecreaseScaleRate(p);
  const int n = p.num_nodes();
  for (int k = 0; k < n; ++k) {
    Qv->push_back(prog->NewSymmetricVariable(6, "Q" + std::to_string(k)));
    Yv->push_back(prog->NewMatrixVariable(3, 6, "Y" + std::to_string(k)));
  }
  const Mat6 I6 = Mat6::Identity();
  for (int k = 0; k < n; ++k) {
    const std::string at = " (node " + std::to_string(k) + ", t = " + FormatFull(p.nodes()[k].t) + " s)";
    const AffineMatrix Q((*Qv)[k]), Y((*Yv)[k]);
    sink.Lmi(QConstraintFamily::kStateBound, AffineMatrix(in.bound[k]) - Q, "state bound Q <= Q_max" + at,
             LambdaMax(in.bound[k]), k);
    const double lo = c.iss() ? c.q_lo[k] : std::max(c.q_lo[k], c.mu);
    sink.HardLmi(Q - AffineMatrix(Mat6(lo * I6)), std::string(c.iss() ? "lower bound Q >= q_lo I" : "lower bound Q >= max(q_lo, mu) I") + at);
    AffineMatrix ctrl(9, 9);
    ctrl.SetBlock(0, 0, (1.0 / ((1.0 + c.beta[k]) * (1.0 + c.beta[k]))) * Q);
    ctrl.SetBlock(0, 6, Y.transpose());
    ctrl.SetBlock(6, 0, Y);
    ctrl.SetBlock(6, 6, AffineMatrix(in.R_max[k]));
    sink.Lmi(QConstraintFamily::kControl, ctrl, "control bound K Q_y K^T <= R_max" + at, in.R_max[k].maxCoeff(), k, 6,
             3);
    AffineMatrix gain(9, 9);
    gain.SetBlock(0, 0, AffineMatrix(Mat3(c.k_bar * c.k_bar * Mat3::Identity())));
    gain.SetBlock(0, 3, Y);
    gain.SetBlock(3, 0, Y.transpose());
    gain.SetBlock(3, 3, 2.0 * c.nu[k] * Q - AffineMatrix(Mat6(c.nu[k] * c.nu[k] * I6)));
    sink.Lmi(QConstraintFamily::kGainBound, gain, "gain bound |K| <= k_bar" + at, c.k_bar * c.k_bar, k, 0, 3);
  }
  for (int j = 0; j + 1 < n; ++j) {
    const std::string at = " (interval " + std::to_string(j) + ")";
    LmiGainMultiplierVariables m = {prog->NewScalarVariable("tau" + std::to_string(j)),
                                    prog->NewScalarVariable("tau_e" + std::to_string(j)),
                                    prog->NewScalarVariable((c.iss() ? "beta" : "alpha") + std::to_string(j)),
                                    prog->NewScalarVariable("lambda" + std::to_string(j))};
    if (c.iss()) m[4] = prog->NewScalarVariable("beta_defect" + std::to_string(j));
    if (LmiGainMultiplierUsed(c, j, 5)) m[5] = prog->NewScalarVariable("tau_input" + std::to_string(j));
    if (LmiGainMultiplierUsed(c, j, 6)) m[6] = prog->NewScalarVariable("tau_input_error" + std::to_string(j));
    mult->push_back(m);
    for (const auto& v : m) {
      if (v.index < 0) continue;  // not in this problem (β_d of the paper form, the input channel's)
      sink.HardLinear(AffineExpr(v), "multiplier >= 0" + at);
      sink.Linear(QConstraintFamily::kMultiplierMax, syn.multiplier_max - AffineExpr(v),
                  "multiplier <= multiplier_max" + at, syn.multiplier_max, j);
    }
    sink.Linear(QConstraintFamily::kErrorGain, AffineExpr(m[1]) - c.k_bar * c.k_bar * AffineExpr(m[3]),
                "error gain tau_e >= k_bar^2 lambda" + at, c.k_bar * c.k_bar, j);
    if (c.iss()) {
      sink.Linear(QConstraintFamily::kErrorOffset, c.offset_budget - AffineExpr(m[2]) - AffineExpr(m[4]),
                  "offset budget beta + beta_d <= alpha" + at, c.offset_budget, j);
    } else {
      sink.Linear(QConstraintFamily::kErrorOffset, c.mu * AffineExpr(m[3]) - c.R[j] * AffineExpr(m[2]),
                  "error offset R alpha <= mu lambda" + at, c.mu, j, m[3].index);
    }
    const double dt = p.nodes()[j + 1].t - p.nodes()[j].t;
    const AffineMatrix Q0((*Qv)[j]), Q1((*Qv)[j + 1]), Y0((*Yv)[j]), Y1((*Yv)[j + 1]);
    const AffineMatrix Qdot = (1.0 / dt) * (Q1 - Q0);
    const double g = in.gamma[j];
    const Mat6& A0 = p.nodes()[j].A;
    const Mat6& A1 = p.nodes()[j + 1].A;
    const double rho_dec = lambda_ref * MaxEig(in.bound[j], in.bound[j + 1]);
    const auto dec = QConstraintFamily::kDecrease;
    const double dm = in.decrease_margin;
    sink.Lmi(dec, WithMargin(-DmiMatrix(p, A0, Q0, Y0, Qdot, m, g, c, j), dm), "decrease condition at the start" + at,
             rho_dec, j, 0, 6, 0);
    sink.Lmi(dec, WithMargin(-DmiMatrix(p, A1, Q1, Y1, Qdot, m, g, c, j), dm), "decrease condition at the end" + at,
             rho_dec, j, 0, 6, 1);
    sink.Lmi(dec,
             WithMargin(-0.5 * (DmiMatrix(p, A0, Q1, Y1, Qdot, m, g, c, j) + DmiMatrix(p, A1, Q0, Y0, Qdot, m, g, c, j)),
                        dm),
             "decrease condition cross term" + at, rho_dec, j, 0, 6, 2);
  }
  AddExitAndObjective(p, in, sink, *Qv);
}

}  // namespace

namespace internal {

void BuildInto(const FunnelProblem& p, const QProblemInput& in, const QProblemConstants& c, ConstraintSink& sink,
               std::vector<sdp::SymmetricVariable>* Qv, std::vector<sdp::MatrixVariable>* Yv,
               std::vector<LmiGainMultiplierVariables>* mult,
               std::vector<FixedGainMultiplierVariables>* fixed_mult) {
  Qv->clear();
  Yv->clear();
  mult->clear();
  fixed_mult->clear();
  if (p.fixed_gain()) {
    BuildFixedGainProblem(p, in, c, sink, Qv, fixed_mult);
  } else {
    BuildLmiGainProblem(p, in, c, sink, Qv, Yv, mult);
  }
}

}  // namespace internal

void BuildQProblem(const FunnelProblem& p, const QProblemInput& in, const QProblemConstants& c, sdp::Program* prog,
                   std::vector<sdp::SymmetricVariable>* Qv, std::vector<sdp::MatrixVariable>* Yv,
                   std::vector<LmiGainMultiplierVariables>* mult) {
  ConstraintSink sink(prog, 0u);
  std::vector<FixedGainMultiplierVariables> fixed;
  BuildInto(p, in, c, sink, Qv, Yv, mult, &fixed);
}

}  // namespace rcvs::funnel
