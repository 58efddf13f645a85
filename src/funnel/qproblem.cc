#include "funnel/qproblem.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include "core/error.h"
#include "core/io.h"
#include "dynamics/mrp.h"
#include "guidance/pointing.h"

namespace rcvs {

using sdp::AffineExpr;
using sdp::AffineMatrix;

namespace {

double LambdaMin(const Mat6& Q) { return Eigen::SelfAdjointEigenSolver<Mat6>(Q).eigenvalues().minCoeff(); }
double LambdaMax(const Mat6& Q) { return Eigen::SelfAdjointEigenSolver<Mat6>(Q).eigenvalues().maxCoeff(); }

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
struct SchurColumnsNumeric {
  MatX* M;
  int c = 6;
  void Put(const MatX& col, double diag) {  // diagonal block −diag·I
    M->block(0, c, 6, col.cols()) = col;
    M->block(c, 0, col.cols(), 6) = col.transpose();
    M->block(c, c, col.cols(), col.cols()) = -diag * MatX::Identity(col.cols(), col.cols());
    c += static_cast<int>(col.cols());
  }
};

// M(A, Q, Y) of the header, as an affine matrix in (Q, Y, multipliers).
AffineMatrix DmiMatrix(const FunnelProblem& p, const Mat6& A, const AffineMatrix& Q, const AffineMatrix& Y,
                       const AffineMatrix& Qdot, const std::array<sdp::Variable, 4>& m, double gamma, double s_q,
                       double lambda_V) {
  const bool nonlinear = gamma > 0.0;
  const int nw = static_cast<int>(p.E().cols()), nh = static_cast<int>(p.F().rows());
  const int n = 6 + (nonlinear ? nw + nh : 0) + 3 + 6 + 6;
  AffineMatrix M(n, n);
  const MatX B = p.B();
  const AffineMatrix BY = B * Y;
  M.SetBlock(0, 0, Q * A.transpose() + A * Q + BY + BY.transpose() - Qdot + lambda_V * Q);
  SchurColumns cols{&M};
  auto put = [&](const AffineMatrix& col, const AffineMatrix& diag) { cols.Put(col, diag); };
  const auto [tau, tau_e, alpha, lambda] = m;
  if (nonlinear) put(tau * p.E(), -AffineMatrix::Identity(nw, tau));
  put(tau_e * B, -AffineMatrix::Identity(3, tau_e));
  if (nonlinear) put(gamma * (Q * MatX(p.F().transpose())), -AffineMatrix::Identity(nh, tau));
  put(Q, -AffineMatrix::Identity(6, alpha));  // Q C_μᵀ with C_μ = I
  put(std::sqrt(s_q) * Q, -AffineMatrix::Identity(6, lambda));
  return M;
}

// The same matrix, numerically (an independent implementation used by verification).
MatX DmiNumeric(const FunnelProblem& p, const Mat6& A, const Mat6& Q, const MatX& Y, const Mat6& Qdot,
                const IntervalMultipliers& m, double gamma, double s_q, double lambda_V) {
  const bool nonlinear = gamma > 0.0;
  const int n = 6 + (nonlinear ? static_cast<int>(p.E().cols() + p.F().rows()) : 0) + 3 + 6 + 6;
  MatX M = MatX::Zero(n, n);
  const MatX BY = p.B() * Y;
  M.topLeftCorner(6, 6) = Q * A.transpose() + A * Q + BY + BY.transpose() - Qdot + lambda_V * Q;
  SchurColumnsNumeric cols{&M};
  auto put = [&](const MatX& col, double diag) { cols.Put(col, diag); };
  if (nonlinear) put(m.tau * p.E(), m.tau);
  put(m.tau_e * MatX(p.B()), m.tau_e);
  if (nonlinear) put(gamma * Q * p.F().transpose(), m.tau);
  put(Q, m.alpha);
  put(std::sqrt(s_q) * Q, m.lambda);
  return M;
}

// The fixed-gain decrease matrix (docs/theory.md § Fixed-gain funnel) as an affine matrix in
// (Q, multipliers): `K` is data, so A_cl = A + BK and the error column B K P_cᵀ are constant.
// mult = [τ̃, λ̃_roll, λ̃_los, λ̃_rate, α̃_roll, α̃_los, α̃_rate].
AffineMatrix FixedGainDmi(const FunnelProblem& p, const Mat6& A, const MatX& K, const AffineMatrix& Q,
                          const AffineMatrix& Qdot, const Mat6& basis, const Mat6& C_mu,
                          const std::array<double, 3>& s_qc, const std::array<sdp::Variable, 7>& m, double gamma,
                          double lambda_V) {
  const bool nonlinear = gamma > 0.0;
  const int nw = static_cast<int>(p.E().cols()), nh = static_cast<int>(p.F().rows());
  const int n = 6 + (nonlinear ? nw + nh : 0) + 6 + 12 * kNumErrorChannels;
  AffineMatrix M(n, n);
  const Mat6 Acl = A + p.B() * K;
  M.SetBlock(0, 0, Q * Acl.transpose() + Acl * Q - Qdot + lambda_V * Q);
  SchurColumns cols{&M};
  auto put = [&](const AffineMatrix& col, const AffineMatrix& diag) { cols.Put(col, diag); };
  if (nonlinear) put(m[0] * p.E(), -AffineMatrix::Identity(nw, m[0]));
  if (nonlinear) put(gamma * (Q * MatX(p.F().transpose())), -AffineMatrix::Identity(nh, m[0]));
  const MatX BK = p.B() * K;
  for (int ch = 0; ch < kNumErrorChannels; ++ch) {
    const MatX col = BK * basis.middleRows(ErrorChannelFirstRow(ch), ErrorChannelSize(ch)).transpose();
    put(m[1 + ch] * col, -AffineMatrix::Identity(ErrorChannelSize(ch), m[1 + ch]));
    put(std::sqrt(s_qc[ch]) * Q, -AffineMatrix::Identity(6, m[1 + ch]));
    put(Q * MatX(C_mu.transpose()), -AffineMatrix::Identity(6, m[4 + ch]));
  }
  return M;
}

// Which scenario setting to relax for each constraint family (by description prefix).
std::string Advice(const std::string& family) {
  static const std::map<std::string, std::string> advice = {
      {"decrease condition", "the decrease condition dV/dt <= -lambda_V V cannot hold: lower synthesis.decay_rate_per_s, "
                             "reduce the perception error (s, l), or raise synthesis.gain_bound"},
      {"state bound", "the funnel does not fit the feasible set Q_max: relax the rate/field-of-view constraints or "
                      "raise scaling.safe_set_radius"},
      {"lower bound", "Q >= max(q_lo, mu) I cannot hold: lower synthesis.mu or synthesis.q_lo_fraction"},
      {"control bound", "the control ellipsoid does not fit E_Rmax: raise constraints.u_max_Nm, lower the nominal "
                        "torque (guidance.slew_time_s) or reduce the perception error l"},
      {"gain bound", "the gain bound |K| <= k_bar is too tight: raise synthesis.gain_bound"},
      {"error offset", "the ultimate-bound region cannot absorb the error offset (R alpha <= mu lambda): raise "
                       "synthesis.mu, or reduce l or raise synthesis.eps"},
      {"error gain", "tau_e >= k_bar^2 lambda cannot hold: raise synthesis.multiplier_max or lower synthesis.gain_bound"},
      {"multiplier <=", "the multipliers hit synthesis.multiplier_max: raise it"},
      {"exit constraint", "the funnel cannot shrink to synthesis.terminal_pointing_deg at tf: raise it, or raise "
                          "synthesis.decay_rate_per_s / synthesis.gain_bound, or lower synthesis.mu (the mu-ball stays "
                          "inside the funnel)"},
  };
  for (const auto& [prefix, text] : advice)
    if (family.rfind(prefix, 0) == 0) return text;
  return "relax: " + family;
}

}  // namespace

Mat6 QAt(const FunnelProblem& p, const std::vector<Mat6>& Q, double t) {
  double sg;
  const int j = p.IntervalAt(t, &sg);
  return (1 - sg) * Q[j] + sg * Q[j + 1];
}

MatX YAt(const FunnelProblem& p, const std::vector<MatX>& Y, double t) {
  double sg;
  const int j = p.IntervalAt(t, &sg);
  return (1 - sg) * Y[j] + sg * Y[j + 1];
}

ExitConstraint MakeExitConstraint(const FunnelProblem& p, const Mat6& bound_tf, double deg) {
  ExitConstraint out;
  const FunnelNode& last = p.nodes().back();
  const Vec3& sb = last.sigma_nom;
  const double sigma_s = p.scenario().scaling.sigma_scale;
  const Mat3 Bt = MrpBMatrix(sb).transpose();
  out.W = MatX::Zero(2, 6);
  out.W.leftCols(3) = sigma_s * Bt.bottomRows(2);
  // Higher-order terms of the bound on the largest funnel the bound allows: ρ_b = σ_s √λmax.
  const double rho = sigma_s * std::sqrt(LambdaMax(bound_tf));
  const double m = std::max(0.0, sb.norm() - rho);
  const double g = 4.0 / ((1.0 + m * m) * (1.0 + m * m));
  const double nominal = PointingGuidance(p.scenario()).PointingErrorDeg(sb, last.t) * M_PI / 180.0;
  out.c = (deg * M_PI / 180.0 - nominal) / g - rho * rho * rho - 2.0 * rho * rho * sb.tail<2>().norm();
  return out;
}

QProblemConstants ComputeQProblemConstants(const FunnelProblem& p, const QProblemInput& in) {
  const auto& syn = p.scenario().synthesis;
  const int n = p.num_nodes();
  QProblemConstants c;
  c.lambda_V = syn.decay_rate_per_s;
  c.eps_setting = syn.eps;
  c.mu = in.mu > 0.0 ? in.mu : syn.mu;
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
  for (int j = 0; j + 1 < n; ++j) {
    const auto& iv = p.intervals()[j];
    // ‖e‖ ≤ s‖η‖ + l ≤ s √λmax(Q) + l = ρ_e on E_Q; the ball of radius ρ_e lies in E_{β²Q} for
    // β = ρ_e/√λmin(Q), with λmax, λmin bounded over the interval (SPEC §8 item 2).
    const double lam_max = std::max(lmax[j], lmax[j + 1]);
    // Item 1: ‖e‖² ≤ (1+ε)s²‖η‖² + (1+1/ε)l².  ε = l/(s‖η‖) minimises the right-hand side at
    // ‖η‖ (where it equals (s‖η‖ + l)²); with ‖η‖ = √λmax(bound) it is exact on the funnel's
    // outermost points, where the decrease condition is hardest (1-D search solved in closed form).
    double eps = syn.eps;
    if (!(eps > 0.0)) eps = std::clamp(iv.l / std::max(iv.s * std::sqrt(lam_max), 1e-300), 1e-12, 1e12);
    c.eps.push_back(eps);
    c.s_q.push_back((1.0 + eps) * iv.s * iv.s);
    c.R.push_back((1.0 + 1.0 / eps) * iv.l * iv.l);
    const double lam_min = std::min(c.q_lo[j], c.q_lo[j + 1]);
    double rho_e = iv.s * std::sqrt(lam_max) + iv.l;
    if (p.fixed_gain()) {
      // ‖ẽ‖² = Σ_c ‖P_c ẽ‖² ≤ Σ_c (s_c √λmax + l_c)² on E_Q; ε_c as above, per channel.
      std::array<double, 3> ec{}, sq{}, rc{};
      double r2 = 0.0;
      for (int ch = 0; ch < kNumErrorChannels; ++ch) {
        const double sc = iv.s_c[ch], lc = iv.l_c[ch];
        double e = syn.eps;
        if (!(e > 0.0)) e = std::clamp(lc / std::max(sc * std::sqrt(lam_max), 1e-300), 1e-12, 1e12);
        ec[ch] = e;
        sq[ch] = (1.0 + e) * sc * sc;
        rc[ch] = (1.0 + 1.0 / e) * lc * lc;
        r2 += (sc * std::sqrt(lam_max) + lc) * (sc * std::sqrt(lam_max) + lc);
      }
      c.eps_c.push_back(ec);
      c.s_qc.push_back(sq);
      c.R_c.push_back(rc);
      rho_e = std::sqrt(r2);
      // ‖K̃ẽ‖ ≤ Σ_c ‖K̃P_cᵀ‖ ‖P_c ẽ‖ with ‖K̃(t)P_cᵀ‖ ≤ max of the nodes' (the norm is convex
      // along the FOH) and λmin(R(t)) ≥ min of the nodes' (λmin is concave).
      double share = 0.0;
      for (int ch = 0; ch < kNumErrorChannels; ++ch) {
        const MatX Pt = iv.basis.middleRows(ErrorChannelFirstRow(ch), ErrorChannelSize(ch)).transpose();
        const double k0 = Eigen::JacobiSVD<MatX>(p.nodes()[j].K_fixed * Pt).singularValues()(0);
        const double k1 = Eigen::JacobiSVD<MatX>(p.nodes()[j + 1].K_fixed * Pt).singularValues()(0);
        share += std::max(k0, k1) * (iv.s_c[ch] * std::sqrt(lam_max) + iv.l_c[ch]);
      }
      const double rmin = std::min(Eigen::SelfAdjointEigenSolver<Mat3>(in.R_max[j]).eigenvalues().minCoeff(),
                                   Eigen::SelfAdjointEigenSolver<Mat3>(in.R_max[j + 1]).eigenvalues().minCoeff());
      const double cfrac = share / std::sqrt(std::max(rmin, 1e-300));
      c.ctrl_shrink.push_back(cfrac < 1.0 ? (1.0 - cfrac) * (1.0 - cfrac) : 0.0);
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

Mat6 MuRegionShape(const QProblemConstants& c) {
  const Mat6 CtC = c.C_mu.transpose() * c.C_mu;
  return c.mu * CtC.inverse();
}

namespace {
// The constraints every funnel shares: the exit constraint and the objective.
void AddExitAndObjective(const FunnelProblem& p, const QProblemInput& in, sdp::Program* prog,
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
    prog->AddLmi(AffineMatrix(Eigen::Matrix2d(ex.c * ex.c * Eigen::Matrix2d::Identity())) - ex.W * Qf * MatX(ex.W.transpose()),
                 "exit constraint: pointing over E_Q(tf) <= synthesis.terminal_pointing_deg");
  }
  prog->AddMaximizeLogDet(AffineMatrix(Qv[0]), "logdet_Q0");
}

// The fixed-gain funnel (docs/theory.md § Fixed-gain funnel): Q_k only (Y_k = K_k Q_k), the
// per-channel error S-procedure, the control bound on the whole interval by its Bernstein
// coefficients (K(t)Q(t) is quadratic in t), no gain bound.
void BuildFixedGainProblem(const FunnelProblem& p, const QProblemInput& in, const QProblemConstants& c,
                           sdp::Program* prog, std::vector<sdp::SymmetricVariable>* Qv,
                           std::vector<std::array<sdp::Variable, 7>>* mult) {
  const auto& syn = p.scenario().synthesis;
  const int n = p.num_nodes();
  for (int k = 0; k < n; ++k) Qv->push_back(prog->NewSymmetricVariable(6, "Q" + std::to_string(k)));
  for (int k = 0; k < n; ++k) {
    const std::string at = " (node " + std::to_string(k) + ", t = " + FormatFull(p.nodes()[k].t) + " s)";
    const AffineMatrix Q((*Qv)[k]);
    prog->AddLmi(AffineMatrix(in.bound[k]) - Q, "state bound Q <= Q_max" + at);
    prog->AddLmi(Q - AffineMatrix(MuRegionShape(c)), "lower bound Q >= mu (C_mu^T C_mu)^-1" + at);
  }
  // [Q, QKᵀ; KQ, (1 − c)²R] ⪰ 0 ⟺ KQKᵀ ⪯ (1 − c)²R: the torque of K̃η̃ over E_Q(t) leaves the
  // error's share c of the room (ComputeQProblemConstants).
  auto ctrl = [&](const AffineMatrix& Qa, const AffineMatrix& KQ, const Mat3& R, double shrink) {
    AffineMatrix m(9, 9);
    m.SetBlock(0, 0, Qa);
    m.SetBlock(0, 6, KQ.transpose());
    m.SetBlock(6, 0, KQ);
    m.SetBlock(6, 6, AffineMatrix(Mat3(shrink * R)));
    return m;
  };
  for (int j = 0; j + 1 < n; ++j) {
    const std::string at = " (interval " + std::to_string(j) + ")";
    std::array<sdp::Variable, 7> m;
    m[0] = prog->NewScalarVariable("tau" + std::to_string(j));
    for (int ch = 0; ch < kNumErrorChannels; ++ch) {
      m[1 + ch] = prog->NewScalarVariable(std::string("lambda_") + ErrorChannelName(ch) + std::to_string(j));
      m[4 + ch] = prog->NewScalarVariable(std::string("alpha_") + ErrorChannelName(ch) + std::to_string(j));
    }
    mult->push_back(m);
    for (const auto& v : m) {
      prog->AddLinearInequality(AffineExpr(v), "multiplier >= 0" + at);
      prog->AddLinearInequality(syn.multiplier_max - AffineExpr(v), "multiplier <= multiplier_max" + at);
    }
    for (int ch = 0; ch < kNumErrorChannels; ++ch) {
      // λ_c R_c ≤ α_c μ: the channel's offset is absorbed outside the μ-region.
      prog->AddLinearInequality(c.mu * AffineExpr(m[1 + ch]) - c.R_c[j][ch] * AffineExpr(m[4 + ch]),
                                std::string("error offset (") + ErrorChannelName(ch) + " channel) R alpha <= mu lambda" + at);
    }
    const double dt = p.nodes()[j + 1].t - p.nodes()[j].t;
    const AffineMatrix Q0((*Qv)[j]), Q1((*Qv)[j + 1]);
    const AffineMatrix Qdot = (1.0 / dt) * (Q1 - Q0);
    const double g = in.gamma[j], lv = c.lambda_V;
    const Mat6& A0 = p.nodes()[j].A;
    const Mat6& A1 = p.nodes()[j + 1].A;
    const MatX& K0 = p.nodes()[j].K_fixed;
    const MatX& K1 = p.nodes()[j + 1].K_fixed;
    const Mat6& T = p.intervals()[j].basis;
    const Mat6& C = c.C_mu;
    const auto& sq = c.s_qc[j];
    prog->AddLmi(-FixedGainDmi(p, A0, K0, Q0, Qdot, T, C, sq, m, g, lv), "decrease condition at the start" + at);
    prog->AddLmi(-FixedGainDmi(p, A1, K1, Q1, Qdot, T, C, sq, m, g, lv), "decrease condition at the end" + at);
    prog->AddLmi(-0.5 * (FixedGainDmi(p, A0, K0, Q1, Qdot, T, C, sq, m, g, lv) +
                         FixedGainDmi(p, A1, K1, Q0, Qdot, T, C, sq, m, g, lv)),
                 "decrease condition cross term" + at);
    const double shrink = c.ctrl_shrink[j];
    if (!(shrink > 0.0)) {
      throw RunError("synthesis: interval " + std::to_string(j) + ": the perception error's torque K e alone exceeds the "
                     "torque room R_max (fixed gain): raise constraints.u_max_Nm or lower the [controller] gains");
    }
    const Mat3& R0 = in.R_max[j];
    const Mat3& R1 = in.R_max[j + 1];
    prog->AddLmi(ctrl(Q0, K0 * Q0, R0, shrink), "control bound K Q_y K^T <= R_max at the start" + at);
    prog->AddLmi(ctrl(Q1, K1 * Q1, R1, shrink), "control bound K Q_y K^T <= R_max at the end" + at);
    prog->AddLmi(ctrl(0.5 * (Q0 + Q1), 0.5 * (K0 * Q1 + K1 * Q0), Mat3(0.5 * (R0 + R1)), shrink),
                 "control bound K Q_y K^T <= R_max cross term" + at);
  }
  AddExitAndObjective(p, in, prog, *Qv);
}
}  // namespace

void BuildQProblem(const FunnelProblem& p, const QProblemInput& in, const QProblemConstants& c, sdp::Program* prog,
                   std::vector<sdp::SymmetricVariable>* Qv, std::vector<sdp::MatrixVariable>* Yv,
                   std::vector<std::array<sdp::Variable, 4>>* mult) {
  Qv->clear();
  Yv->clear();
  mult->clear();
  if (p.fixed_gain()) {
    std::vector<std::array<sdp::Variable, 7>> fixed;
    BuildFixedGainProblem(p, in, c, prog, Qv, &fixed);
    return;
  }
  const auto& syn = p.scenario().synthesis;
  const int n = p.num_nodes();
  for (int k = 0; k < n; ++k) {
    Qv->push_back(prog->NewSymmetricVariable(6, "Q" + std::to_string(k)));
    Yv->push_back(prog->NewMatrixVariable(3, 6, "Y" + std::to_string(k)));
  }
  const Mat6 I6 = Mat6::Identity();
  for (int k = 0; k < n; ++k) {
    const std::string at = " (node " + std::to_string(k) + ", t = " + FormatFull(p.nodes()[k].t) + " s)";
    const AffineMatrix Q((*Qv)[k]), Y((*Yv)[k]);
    prog->AddLmi(AffineMatrix(in.bound[k]) - Q, "state bound Q <= Q_max" + at);
    const double lo = std::max(c.q_lo[k], c.mu);
    prog->AddLmi(Q - AffineMatrix(Mat6(lo * I6)), "lower bound Q >= max(q_lo, mu) I" + at);
    AffineMatrix ctrl(9, 9);
    ctrl.SetBlock(0, 0, (1.0 / ((1.0 + c.beta[k]) * (1.0 + c.beta[k]))) * Q);
    ctrl.SetBlock(0, 6, Y.transpose());
    ctrl.SetBlock(6, 0, Y);
    ctrl.SetBlock(6, 6, AffineMatrix(in.R_max[k]));
    prog->AddLmi(ctrl, "control bound K Q_y K^T <= R_max" + at);
    AffineMatrix gain(9, 9);
    gain.SetBlock(0, 0, AffineMatrix(Mat3(c.k_bar * c.k_bar * Mat3::Identity())));
    gain.SetBlock(0, 3, Y);
    gain.SetBlock(3, 0, Y.transpose());
    gain.SetBlock(3, 3, 2.0 * c.nu[k] * Q - AffineMatrix(Mat6(c.nu[k] * c.nu[k] * I6)));
    prog->AddLmi(gain, "gain bound |K| <= k_bar" + at);
  }
  for (int j = 0; j + 1 < n; ++j) {
    const std::string at = " (interval " + std::to_string(j) + ")";
    std::array<sdp::Variable, 4> m = {prog->NewScalarVariable("tau" + std::to_string(j)),
                                      prog->NewScalarVariable("tau_e" + std::to_string(j)),
                                      prog->NewScalarVariable("alpha" + std::to_string(j)),
                                      prog->NewScalarVariable("lambda" + std::to_string(j))};
    mult->push_back(m);
    for (const auto& v : m) {
      prog->AddLinearInequality(AffineExpr(v), "multiplier >= 0" + at);
      prog->AddLinearInequality(syn.multiplier_max - AffineExpr(v), "multiplier <= multiplier_max" + at);
    }
    prog->AddLinearInequality(AffineExpr(m[1]) - c.k_bar * c.k_bar * AffineExpr(m[3]),
                              "error gain tau_e >= k_bar^2 lambda" + at);
    prog->AddLinearInequality(c.mu * AffineExpr(m[3]) - c.R[j] * AffineExpr(m[2]), "error offset R alpha <= mu lambda" + at);
    const double dt = p.nodes()[j + 1].t - p.nodes()[j].t;
    const AffineMatrix Q0((*Qv)[j]), Q1((*Qv)[j + 1]), Y0((*Yv)[j]), Y1((*Yv)[j + 1]);
    const AffineMatrix Qdot = (1.0 / dt) * (Q1 - Q0);
    const double g = in.gamma[j], sq = c.s_q[j], lv = c.lambda_V;
    const Mat6& A0 = p.nodes()[j].A;
    const Mat6& A1 = p.nodes()[j + 1].A;
    prog->AddLmi(-DmiMatrix(p, A0, Q0, Y0, Qdot, m, g, sq, lv), "decrease condition at the start" + at);
    prog->AddLmi(-DmiMatrix(p, A1, Q1, Y1, Qdot, m, g, sq, lv), "decrease condition at the end" + at);
    prog->AddLmi(-0.5 * (DmiMatrix(p, A0, Q1, Y1, Qdot, m, g, sq, lv) + DmiMatrix(p, A1, Q0, Y0, Qdot, m, g, sq, lv)),
                 "decrease condition cross term" + at);
  }
  AddExitAndObjective(p, in, prog, *Qv);
}

QProblemSolution SolveQProblem(const FunnelProblem& p, const QProblemInput& in, const sdp::SolverBackend& backend,
                               const sdp::SolverOptions& options) {
  QProblemSolution sol;
  sol.constants = ComputeQProblemConstants(p, in);
  sol.gamma = in.gamma;
  sdp::Program prog;
  std::vector<sdp::SymmetricVariable> Qv;
  std::vector<sdp::MatrixVariable> Yv;
  std::vector<std::array<sdp::Variable, 4>> mv;
  std::vector<std::array<sdp::Variable, 7>> fixed_mv;
  if (p.fixed_gain()) {
    BuildFixedGainProblem(p, in, sol.constants, &prog, &Qv, &fixed_mv);
  } else {
    BuildQProblem(p, in, sol.constants, &prog, &Qv, &Yv, &mv);
  }
  sol.result = backend.Solve(prog, options);
  if (!sol.result.HasSolution()) {
    std::string msg = "Q-problem " + std::string(to_string(sol.result.status)) + " (" + sol.result.backend_phase + ")";
    if (sol.result.status == sdp::SolveStatus::kInfeasible) {
      std::set<std::string> families;
      for (const auto& name : sol.result.InfeasibleConstraintNames(prog)) {
        // The objective's auxiliary constraints and sign rows cannot be relaxed by a user.
        if (name.rfind("logdet", 0) == 0 || name.rfind("multiplier >=", 0) == 0) continue;
        families.insert(Advice(name));
      }
      for (const auto& f : families) msg += "; " + f;
    }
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
  for (const auto& m : fixed_mv) {
    IntervalMultipliers im;
    im.tau = sol.result.GetSolution(m[0]);
    for (int ch = 0; ch < kNumErrorChannels; ++ch) {
      im.lambda_c[ch] = sol.result.GetSolution(m[1 + ch]);
      im.alpha_c[ch] = sol.result.GetSolution(m[4 + ch]);
    }
    sol.multipliers.push_back(im);
  }
  for (const auto& m : mv) {
    sol.multipliers.push_back({sol.result.GetSolution(m[0]), sol.result.GetSolution(m[1]), sol.result.GetSolution(m[2]),
                               sol.result.GetSolution(m[3])});
  }
  sol.log_det_Q0 = std::log(sol.Q[0].determinant());
  sol.message = "ok";
  return sol;
}

MatX DmiMatrixNumeric(const FunnelProblem& p, const Mat6& A, const Mat6& Q, const MatX& Y, const Mat6& Qdot,
                      const IntervalMultipliers& m, double gamma, double s_q, double lambda_V) {
  return DmiNumeric(p, A, Q, Y, Qdot, m, gamma, s_q, lambda_V);
}

MatX DecreaseConditionMatrix(const FunnelProblem& p, const QProblemSolution& sol, double t) {
  double sg;
  const int j = p.IntervalAt(t, &sg);
  const double dt = p.nodes()[j + 1].t - p.nodes()[j].t;
  const Mat6 Q = (1 - sg) * sol.Q[j] + sg * sol.Q[j + 1];
  const MatX Y = (1 - sg) * sol.Y[j] + sg * sol.Y[j + 1];
  const Mat6 Qdot = (sol.Q[j + 1] - sol.Q[j]) / dt;
  const Mat6 A = (1 - sg) * p.nodes()[j].A + sg * p.nodes()[j + 1].A;
  if (p.fixed_gain()) {
    return FixedGainDmiNumeric(p, A, p.FixedGainAt(t), Q, Qdot, p.intervals()[j].basis, sol.constants.C_mu,
                               sol.constants.s_qc[j], sol.multipliers[j], sol.gamma[j], sol.constants.lambda_V);
  }
  return DmiNumeric(p, A, Q, Y, Qdot, sol.multipliers[j], sol.gamma[j], sol.constants.s_q[j], sol.constants.lambda_V);
}

MatX FixedGainDmiNumeric(const FunnelProblem& p, const Mat6& A, const MatX& K, const Mat6& Q, const Mat6& Qdot,
                         const Mat6& basis, const Mat6& C_mu, const std::array<double, 3>& s_qc,
                         const IntervalMultipliers& m, double gamma, double lambda_V) {
  const bool nonlinear = gamma > 0.0;
  const int nw = static_cast<int>(p.E().cols()), nh = static_cast<int>(p.F().rows());
  const int n = 6 + (nonlinear ? nw + nh : 0) + 6 + 12 * kNumErrorChannels;
  MatX M = MatX::Zero(n, n);
  const Mat6 Acl = A + p.B() * K;
  M.topLeftCorner(6, 6) = Q * Acl.transpose() + Acl * Q - Qdot + lambda_V * Q;
  SchurColumnsNumeric cols{&M};
  auto put = [&](const MatX& col, double diag) { cols.Put(col, diag); };
  if (nonlinear) {
    put(m.tau * p.E(), m.tau);
    put(gamma * Q * p.F().transpose(), m.tau);
  }
  for (int ch = 0; ch < kNumErrorChannels; ++ch) {
    const MatX Pt = basis.middleRows(ErrorChannelFirstRow(ch), ErrorChannelSize(ch)).transpose();
    put(m.lambda_c[ch] * p.B() * K * Pt, m.lambda_c[ch]);
    put(std::sqrt(s_qc[ch]) * Q, m.lambda_c[ch]);
    put(Q * C_mu.transpose(), m.alpha_c[ch]);
  }
  return M;
}

MatX GainAt(const FunnelProblem& p, const QProblemSolution& sol, double t) {
  if (p.fixed_gain()) return p.FixedGainAt(t);
  return YAt(p, sol.Y, t) * QAt(p, sol.Q, t).inverse();
}

}  // namespace rcvs
