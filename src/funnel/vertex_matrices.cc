// The decrease condition's matrices (the header of funnel/qproblem.h): M(A, Q, Y) and its
// fixed-gain form as affine matrices for the builders, the same numerically (an independent
// implementation used by verification), and the three vertex matrices of the temporal
// decomposition with the exact check on them.
#include <algorithm>
#include <cmath>

#include "core/definiteness.h"
#include "core/eigenvalues.h"
#include "core/interp.h"
#include "funnel/qproblem.h"

namespace rcvs::funnel {

using sdp::AffineMatrix;

namespace {

// The S-procedure matrices are [X, T₃; T₃ᵀ, T₄] with T₄ block diagonal: each call appends one
// column block `col` to the right of the 6×6 corner and its diagonal block.
struct SchurColumns {
  AffineMatrix* M;
  int c = 6;
  void Put(const AffineMatrix& col, const AffineMatrix& diag) {
    M->SetBlock(0, c, col);
    M->SetBlock(c, 0, col.transpose());
    M->SetBlock(c, c, diag);
    c += col.cols();
  }
};
// The numeric matrices are evaluated either as they are (Evaluation::kValue) or as the same
// expression of the absolute values of every input with every minus sign a plus
// (Evaluation::kAbsolute): the rounding of a sum of products computed in binary64 is at most
// γ_k times that expression (docs/theory.md § Rounding-safe definiteness).
struct Operands {
  bool absolute;
  MatX operator()(const MatX& x) const { return absolute ? MatX(x.cwiseAbs()) : x; }
  double operator()(double x) const { return absolute ? std::abs(x) : x; }
  double minus() const { return absolute ? 1.0 : -1.0; }
};
struct SchurColumnsNumeric {
  MatX* M;
  Operands in;
  int c = 6;
  void Put(const MatX& col, double diag) {  // diagonal block −diag·I
    M->block(0, c, 6, col.cols()) = col;
    M->block(c, 0, col.cols(), 6) = col.transpose();
    M->block(c, c, col.cols(), col.cols()) = in.minus() * in(diag) * MatX::Identity(col.cols(), col.cols());
    c += static_cast<int>(col.cols());
  }
};

// G = [0; I₃]: the real world's input channel enters the rate rows.
MatX RateRows() {
  MatX G = MatX::Zero(6, 3);
  G.bottomRows(3).setIdentity();
  return G;
}
// The width of the input channel's columns on interval j (0 without [uncertainty]).
int InputColumns(const QProblemConstants& c, int j) {
  if (!(c.input_gain > 0.0)) return 0;
  return 2 * 3 + (c.input_error_slope[j] > 0.0 ? 3 + 6 : 0);
}
bool InputChannel(const QProblemConstants& c) { return c.input_gain > 0.0; }
bool InputErrorSlope(const QProblemConstants& c, int j) { return InputChannel(c) && c.input_error_slope[j] > 0.0; }

}  // namespace

bool LmiGainMultiplierUsed(const QProblemConstants& c, int j, int index) {
  switch (index) {
    case 4: return c.iss();
    case 5: return InputChannel(c);
    case 6: return InputErrorSlope(c, j);
    default: return index >= 0 && index < 4;
  }
}

bool FixedGainMultiplierUsed(const QProblemConstants& c, int j, int index) {
  switch (index) {
    case 7: return c.iss();
    case 8: return InputChannel(c);
    case 9: return InputErrorSlope(c, j);
    default: return index >= 0 && index < 7;
  }
}

// Formulation "iss" (docs/theory.md § Bounded-disturbance form) and "paper" share the corner and
// the remainder and slope columns; they differ in the offsets: "paper" absorbs them outside the
// μ-ball (the QC_μᵀ column with −α̃ I), "iss" pays them from the budget α (the corner's αQ, the
// offset column with −β I and the defect column d̄ I with −β_d I).
AffineMatrix DmiMatrix(const FunnelProblem& p, const Mat6& A, const AffineMatrix& Q, const AffineMatrix& Y,
                       const AffineMatrix& Qdot, const LmiGainMultiplierVariables& m, double gamma,
                       const QProblemConstants& c, int j) {
  const bool nonlinear = gamma > 0.0, iss = c.iss();
  const int nw = static_cast<int>(p.E().cols()), nh = static_cast<int>(p.F().rows());
  const int n = 6 + (nonlinear ? nw + nh : 0) + 3 + (iss ? 3 : 6) + 6 + (iss ? 6 : 0) + InputColumns(c, j);
  AffineMatrix M(n, n);
  const MatX B = p.B();
  const AffineMatrix BY = B * Y;
  const double rate = c.lambda_V + (iss ? c.offset_budget : 0.0);
  M.SetBlock(0, 0, Q * A.transpose() + A * Q + BY + BY.transpose() - Qdot + rate * Q);
  SchurColumns cols{&M};
  auto put = [&](const AffineMatrix& col, const AffineMatrix& diag) { cols.Put(col, diag); };
  const auto [tau, tau_e, alpha, lambda, beta_d, tau_u, tau_w] = m;
  if (nonlinear) put(tau * p.E(), -AffineMatrix::Identity(nw, tau));
  put(tau_e * B, -AffineMatrix::Identity(3, tau_e));
  if (nonlinear) put(gamma * (Q * MatX(p.F().transpose())), -AffineMatrix::Identity(nh, tau));
  if (iss) {
    put(AffineMatrix(MatX(c.k_bar * std::sqrt(c.R[j]) * B)), -AffineMatrix::Identity(3, alpha));  // β: the offset
  } else {
    put(Q, -AffineMatrix::Identity(6, alpha));  // Q C_μᵀ with C_μ = I
  }
  put(std::sqrt(c.s_q[j]) * Q, -AffineMatrix::Identity(6, lambda));
  if (iss) put(AffineMatrix(MatX(c.defect[j] * MatX::Identity(6, 6))), -AffineMatrix::Identity(6, beta_d));
  if (InputChannel(c)) {
    // The real world's input channel, each part with its own multiplier: w₁ (‖w₁‖ ≤ ε‖B̃_ωK̃η̃‖,
    // QK̃ᵀB̃_ωᵀ = YᵀB̃_ωᵀ) with τ̃_u and w₂ (‖w₂‖ ≤ slope‖η̃‖) with τ̃_w, both in the rate rows G = [0; I₃].
    put(tau_u * RateRows(), -AffineMatrix::Identity(3, tau_u));
    put(c.input_gain * (Y.transpose() * MatX(B.bottomRows(3).transpose())), -AffineMatrix::Identity(3, tau_u));
    if (InputErrorSlope(c, j)) {
      put(tau_w * RateRows(), -AffineMatrix::Identity(3, tau_w));
      put(c.input_error_slope[j] * Q, -AffineMatrix::Identity(6, tau_w));
    }
  }
  return M;
}

MatX DmiMatrixNumeric(const FunnelProblem& p, const Mat6& A, const Mat6& Q, const MatX& Y, const Mat6& Qdot,
                      const IntervalMultipliers& m, double gamma, const QProblemConstants& c, int j, Evaluation evaluation) {
  const Operands in{evaluation == Evaluation::kAbsolute};
  const bool nonlinear = gamma > 0.0, iss = c.iss();
  const int n = 6 + (nonlinear ? static_cast<int>(p.E().cols() + p.F().rows()) : 0) + 3 + (iss ? 3 : 6) + 6 + (iss ? 6 : 0) +
                InputColumns(c, j);
  MatX M = MatX::Zero(n, n);
  const MatX B = in(MatX(p.B())), Qi = in(MatX(Q)), Ai = in(MatX(A));
  const MatX BY = B * in(Y);
  const double decay = in(c.lambda_V) + (iss ? in(c.offset_budget) : 0.0);
  M.topLeftCorner(6, 6) = Qi * Ai.transpose() + Ai * Qi + BY + BY.transpose() + in.minus() * in(MatX(Qdot)) + decay * Qi;
  SchurColumnsNumeric cols{&M, in};
  auto put = [&](const MatX& col, double diag) { cols.Put(col, diag); };
  if (nonlinear) put(in(m.tau) * in(p.E()), m.tau);
  put(in(m.tau_e) * B, m.tau_e);
  if (nonlinear) put(in(gamma) * Qi * in(p.F()).transpose(), m.tau);
  if (iss) {
    put(in(c.k_bar) * std::sqrt(c.R[j]) * B, m.offset);
  } else {
    put(Qi, m.alpha);
  }
  put(std::sqrt(c.s_q[j]) * Qi, m.lambda);
  if (iss) put(in(c.defect[j]) * MatX::Identity(6, 6), m.defect);
  if (InputChannel(c)) {
    put(in(m.tau_input) * RateRows(), m.tau_input);
    put(in(c.input_gain) * in(Y).transpose() * B.bottomRows(3).transpose(), m.tau_input);
    if (InputErrorSlope(c, j)) {
      put(in(m.tau_input_error) * RateRows(), m.tau_input_error);
      put(in(c.input_error_slope[j]) * Qi, m.tau_input_error);
    }
  }
  return M;
}

AffineMatrix FixedGainDmi(const FunnelProblem& p, const Mat6& A, const MatX& K, const AffineMatrix& Q,
                          const AffineMatrix& Qdot, const Mat6& basis, const FixedGainMultiplierVariables& m,
                          double gamma, const QProblemConstants& c, int j) {
  const bool nonlinear = gamma > 0.0, iss = c.iss();
  const int nw = static_cast<int>(p.E().cols()), nh = static_cast<int>(p.F().rows());
  const int n = 6 + (nonlinear ? nw + nh : 0) + 6 + (iss ? 6 * errormodel::kNumErrorChannels + 6 + 6 : 12 * errormodel::kNumErrorChannels) +
                InputColumns(c, j);
  AffineMatrix M(n, n);
  const Mat6 Acl = A + p.B() * K;
  const double corner_rate = c.lambda_V + (iss ? c.offset_budget : 0.0);
  M.SetBlock(0, 0, Q * Acl.transpose() + Acl * Q - Qdot + corner_rate * Q);
  SchurColumns cols{&M};
  auto put = [&](const AffineMatrix& col, const AffineMatrix& diag) { cols.Put(col, diag); };
  if (nonlinear) put(m[0] * p.E(), -AffineMatrix::Identity(nw, m[0]));
  if (nonlinear) put(gamma * (Q * MatX(p.F().transpose())), -AffineMatrix::Identity(nh, m[0]));
  const MatX BK = p.B() * K;
  for (int ch = 0; ch < errormodel::kNumErrorChannels; ++ch) {
    const int size = errormodel::ErrorChannelSize(ch);
    const MatX col = BK * basis.middleRows(errormodel::ErrorChannelFirstRow(ch), size).transpose();
    put(m[1 + ch] * col, -AffineMatrix::Identity(size, m[1 + ch]));
    put(std::sqrt(c.s_qc[j][ch]) * Q, -AffineMatrix::Identity(6, m[1 + ch]));
    if (iss) {
      put(AffineMatrix(MatX(std::sqrt(c.R_c[j][ch]) * col)), -AffineMatrix::Identity(size, m[4 + ch]));
    } else {
      put(Q * MatX(c.C_mu.transpose()), -AffineMatrix::Identity(6, m[4 + ch]));
    }
  }
  if (iss) put(AffineMatrix(MatX(c.defect[j] * MatX::Identity(6, 6))), -AffineMatrix::Identity(6, m[7]));
  if (InputChannel(c)) {
    // The real world's input channel as in DmiMatrix (τ̃_u = m[8], τ̃_w = m[9]): QK̃ᵀB̃_ωᵀ.
    put(m[8] * RateRows(), -AffineMatrix::Identity(3, m[8]));
    put(c.input_gain * (Q * MatX(K.transpose() * p.B().bottomRows<3>().transpose())), -AffineMatrix::Identity(3, m[8]));
    if (InputErrorSlope(c, j)) {
      put(m[9] * RateRows(), -AffineMatrix::Identity(3, m[9]));
      put(c.input_error_slope[j] * Q, -AffineMatrix::Identity(6, m[9]));
    }
  }
  return M;
}

Mat6 QAt(const FunnelProblem& p, const std::vector<Mat6>& Q, double t) {
  double sg;
  const int j = p.IntervalAt(t, &sg);
  return FirstOrderHold(Q[j], Q[j + 1], sg);
}

MatX YAt(const FunnelProblem& p, const std::vector<MatX>& Y, double t) {
  double sg;
  const int j = p.IntervalAt(t, &sg);
  return FirstOrderHold(Y[j], Y[j + 1], sg);
}

double WorstVertexViolation(const FunnelProblem& p, const QProblemSolution& sol, double* absolute) {
  double worst = -INFINITY, worst_abs = 0.0;
  for (int j = 0; j + 1 < p.num_nodes(); ++j) {
    for (const MatX& M : DecreaseVertexMatrices(p, sol, j)) {
      const double lmax = SymmetricLambdaMax(M);
      worst = std::max(worst, lmax / std::max(1.0, M.norm()));
      worst_abs = std::max(worst_abs, lmax);
    }
  }
  if (absolute) *absolute = worst_abs;
  return worst;
}

MatX DecreaseConditionMatrix(const FunnelProblem& p, const QProblemSolution& sol, double t) {
  double sg;
  const int j = p.IntervalAt(t, &sg);
  const double dt = p.nodes()[j + 1].t - p.nodes()[j].t;
  const Mat6 Q = FirstOrderHold(sol.Q[j], sol.Q[j + 1], sg);
  const MatX Y = FirstOrderHold(sol.Y[j], sol.Y[j + 1], sg);
  const Mat6 Qdot = (sol.Q[j + 1] - sol.Q[j]) / dt;
  const Mat6 A = FirstOrderHold(p.nodes()[j].A, p.nodes()[j + 1].A, sg);
  if (p.fixed_gain()) {
    return FixedGainDmiNumeric(p, A, p.FixedGainAt(t), Q, Qdot, p.intervals()[j].basis, sol.multipliers[j], sol.gamma[j],
                               sol.constants, j);
  }
  return DmiMatrixNumeric(p, A, Q, Y, Qdot, sol.multipliers[j], sol.gamma[j], sol.constants, j);
}

std::array<MatX, 3> DecreaseVertexMatrices(const FunnelProblem& p, const QProblemSolution& sol, int j, Evaluation evaluation) {
  const bool absolute = evaluation == Evaluation::kAbsolute;
  const double dt = p.nodes()[j + 1].t - p.nodes()[j].t;
  const Mat6& Q0 = sol.Q[j];
  const Mat6& Q1 = sol.Q[j + 1];
  const Mat6 Qdot = absolute ? Mat6((Q1.cwiseAbs() + Q0.cwiseAbs()) / dt) : Mat6((Q1 - Q0) / dt);
  const Mat6& A0 = p.nodes()[j].A;
  const Mat6& A1 = p.nodes()[j + 1].A;
  const auto& c = sol.constants;
  const auto& m = sol.multipliers[j];
  const double g = sol.gamma[j];
  if (p.fixed_gain()) {
    const MatX& K0 = p.nodes()[j].K_fixed;
    const MatX& K1 = p.nodes()[j + 1].K_fixed;
    const Mat6& T = p.intervals()[j].basis;
    auto M = [&](const Mat6& A, const MatX& K, const Mat6& Q) {
      return FixedGainDmiNumeric(p, A, K, Q, Qdot, T, m, g, c, j, evaluation);
    };
    return {M(A0, K0, Q0), M(A1, K1, Q1), MatX(0.5 * (M(A0, K0, Q1) + M(A1, K1, Q0)))};
  }
  auto M = [&](const Mat6& A, const Mat6& Q, const MatX& Y) { return DmiMatrixNumeric(p, A, Q, Y, Qdot, m, g, c, j, evaluation); };
  return {M(A0, Q0, sol.Y[j]), M(A1, Q1, sol.Y[j + 1]), MatX(0.5 * (M(A0, Q1, sol.Y[j + 1]) + M(A1, Q0, sol.Y[j])))};
}

MatX RoundingBound(const MatX& absolute_value, int depth) {
  // |fl(M) − M| ≤ γ_k·|M|_abs ≤ γ_k/(1 − γ_k)·fl(|M|_abs) ≤ 2γ_k·fl(|M|_abs) entrywise, plus the
  // underflow allowance (docs/theory.md § Rounding-safe definiteness).
  const double factor = MulUp(2.0, GammaRounding(depth));
  MatX bound(absolute_value.rows(), absolute_value.cols());
  // An entry whose every term is exactly zero is computed exactly (zero rows stay droppable).
  for (Eigen::Index i = 0; i < bound.size(); ++i) {
    bound(i) = absolute_value(i) == 0.0 ? 0.0 : AddUp(MulUp(absolute_value(i), factor), kRoundingUnderflowAllowance);
  }
  return bound;
}

VertexProof ProveDecreaseVertices(const FunnelProblem& p, const QProblemSolution& sol) {
  VertexProof out;
  for (int j = 0; j + 1 < p.num_nodes(); ++j) {
    const std::array<MatX, 3> value = DecreaseVertexMatrices(p, sol, j);
    const std::array<MatX, 3> absolute = DecreaseVertexMatrices(p, sol, j, Evaluation::kAbsolute);
    for (int v = 0; v < 3; ++v) {
      const DefinitenessProof proof = ProveNegativeSemidefinite(value[v], RoundingBound(absolute[v], kVertexRoundingDepth));
      out.abs_violation = std::max(out.abs_violation, SymmetricLambdaMax(value[v]));
      if (proof.margin < out.margin) {
        out.margin = proof.margin;
        out.interval = j;
      }
      if (!proof.proved) {
        out.proved = false;
        // The corner's diagonal is scaled by d_i² ≥ 1/(2|M_ii|): a corner margin m raises the
        // scaled spectrum by at least m/(2 max_i |M_ii|); twice the shortfall, for the re-solve.
        const double corner = value[v].diagonal().head(6).cwiseAbs().maxCoeff();
        const double shortfall = std::isfinite(proof.margin) ? -proof.margin : 1.0;
        out.corner_margin_needed = std::max(out.corner_margin_needed, 4.0 * std::max(shortfall, proof.required) * corner);
      }
    }
  }
  return out;
}

MatX FixedGainDmiNumeric(const FunnelProblem& p, const Mat6& A, const MatX& K, const Mat6& Q, const Mat6& Qdot,
                         const Mat6& basis, const IntervalMultipliers& m, double gamma, const QProblemConstants& c,
                         int j, Evaluation evaluation) {
  const Operands in{evaluation == Evaluation::kAbsolute};
  const bool nonlinear = gamma > 0.0, iss = c.iss();
  const int nw = static_cast<int>(p.E().cols()), nh = static_cast<int>(p.F().rows());
  const int n = 6 + (nonlinear ? nw + nh : 0) + 6 + (iss ? 6 * errormodel::kNumErrorChannels + 6 + 6 : 12 * errormodel::kNumErrorChannels) +
                InputColumns(c, j);
  MatX M = MatX::Zero(n, n);
  const MatX B = in(MatX(p.B())), Ki = in(K), Qi = in(MatX(Q));
  const MatX Acl = in(MatX(A)) + B * Ki;
  const double corner_decay = in(c.lambda_V) + (iss ? in(c.offset_budget) : 0.0);
  M.topLeftCorner(6, 6) = Qi * Acl.transpose() + Acl * Qi + in.minus() * in(MatX(Qdot)) + corner_decay * Qi;
  SchurColumnsNumeric cols{&M, in};
  auto put = [&](const MatX& col, double diag) { cols.Put(col, diag); };
  if (nonlinear) {
    put(in(m.tau) * in(p.E()), m.tau);
    put(in(gamma) * Qi * in(p.F()).transpose(), m.tau);
  }
  for (int ch = 0; ch < errormodel::kNumErrorChannels; ++ch) {
    const MatX Pt = in(MatX(basis.middleRows(errormodel::ErrorChannelFirstRow(ch), errormodel::ErrorChannelSize(ch)).transpose()));
    put(in(m.lambda_c[ch]) * B * Ki * Pt, m.lambda_c[ch]);
    put(std::sqrt(c.s_qc[j][ch]) * Qi, m.lambda_c[ch]);
    if (iss) {
      put(std::sqrt(c.R_c[j][ch]) * B * Ki * Pt, m.offset_c[ch]);
    } else {
      put(Qi * in(c.C_mu).transpose(), m.alpha_c[ch]);
    }
  }
  if (iss) put(in(c.defect[j]) * MatX::Identity(6, 6), m.defect);  // d̄ I with −β_d I
  if (InputChannel(c)) {
    put(in(m.tau_input) * RateRows(), m.tau_input);
    put(in(c.input_gain) * Qi * Ki.transpose() * B.bottomRows(3).transpose(), m.tau_input);
    if (InputErrorSlope(c, j)) {
      put(in(m.tau_input_error) * RateRows(), m.tau_input_error);
      put(in(c.input_error_slope[j]) * Qi, m.tau_input_error);
    }
  }
  return M;
}

MatX GainAt(const FunnelProblem& p, const QProblemSolution& sol, double t) {
  double sg;
  const int j = p.IntervalAt(t, &sg);
  static const MatX kUnread;
  static const Mat6 kUnread6 = Mat6::Zero();
  if (p.fixed_gain()) {
    return HeldGain(GainSource::kTracking, p.nodes()[j].K_fixed, p.nodes()[j + 1].K_fixed, kUnread, kUnread, kUnread6,
                    kUnread6, sg);
  }
  return HeldGain(GainSource::kLmi, kUnread, kUnread, sol.Y[j], sol.Y[j + 1], sol.Q[j], sol.Q[j + 1], sg);
}

}  // namespace rcvs::funnel
