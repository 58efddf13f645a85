#include "funnel/qproblem.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <memory>

#include "core/error.h"
#include "core/io.h"
#include "core/log.h"
#include "dynamics/mrp.h"
#include "funnel/qmax.h"
#include "guidance/pointing.h"
#include "core/interp.h"

namespace rcvs::funnel {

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
  const int n = 6 + (nonlinear ? nw + nh : 0) + 6 + 12 * errormodel::kNumErrorChannels;
  AffineMatrix M(n, n);
  const Mat6 Acl = A + p.B() * K;
  M.SetBlock(0, 0, Q * Acl.transpose() + Acl * Q - Qdot + lambda_V * Q);
  SchurColumns cols{&M};
  auto put = [&](const AffineMatrix& col, const AffineMatrix& diag) { cols.Put(col, diag); };
  if (nonlinear) put(m[0] * p.E(), -AffineMatrix::Identity(nw, m[0]));
  if (nonlinear) put(gamma * (Q * MatX(p.F().transpose())), -AffineMatrix::Identity(nh, m[0]));
  const MatX BK = p.B() * K;
  for (int ch = 0; ch < errormodel::kNumErrorChannels; ++ch) {
    const MatX col = BK * basis.middleRows(errormodel::ErrorChannelFirstRow(ch), errormodel::ErrorChannelSize(ch)).transpose();
    put(m[1 + ch] * col, -AffineMatrix::Identity(errormodel::ErrorChannelSize(ch), m[1 + ch]));
    put(std::sqrt(s_qc[ch]) * Q, -AffineMatrix::Identity(6, m[1 + ch]));
    put(Q * MatX(C_mu.transpose()), -AffineMatrix::Identity(6, m[4 + ch]));
  }
  return M;
}

}  // namespace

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
  out.c = (deg * M_PI / 180.0 - nominal) / g - rho * rho * rho - 2.0 * rho * rho * sb.tail<2>().norm();
  return out;
}

QProblemConstants ComputeQProblemConstants(const FunnelProblem& p, const QProblemInput& in) {
  const auto& syn = p.scenario().synthesis;
  const int n = p.num_nodes();
  QProblemConstants c;
  c.lambda_V = in.decay_rate >= 0.0 ? in.decay_rate : syn.decay_rate_per_s;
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
      for (int ch = 0; ch < errormodel::kNumErrorChannels; ++ch) {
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
      for (int ch = 0; ch < errormodel::kNumErrorChannels; ++ch) {
        const MatX Pt = p.intervals()[j].basis.middleRows(errormodel::ErrorChannelFirstRow(ch), errormodel::ErrorChannelSize(ch)).transpose();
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
// Where the Q-problem's constraints go.  Normally straight into the Program.  For the
// infeasibility diagnosis (DiagnoseQProblem) every constraint of a relaxable family f becomes
// M + s_f ρ N ⪰ 0 (an LP row e + s_f ρ ≥ 0): s_f ≥ 0 is one dimensionless slack per family, ρ
// the constraint's own scale and N the identity on the block the family's setting moves; the
// cost is Σ_f s_f and the objective log det is left out.
class ConstraintSink {
 public:
  struct Row {
    QConstraintFamily family;
    bool lmi = true;
    int index = -1;   // LmiId or LinearConstraintId
    double rho = 1.0;
    std::string description;
    int where = 0;    // node k (node constraints) or interval j (interval constraints)
    int tag = -1;     // decrease rows: 0 start, 1 end, 2 cross term; error offset rows: λ̃'s index
  };
  /// `relax`: bit f set ⟺ family f gets a slack (0: the Q-problem as posed).
  ConstraintSink(sdp::Program* prog, unsigned relax) : prog_(prog), relax_(relax) {}
  sdp::Program* prog() const { return prog_; }
  bool elastic() const { return relax_ != 0; }

  void Lmi(QConstraintFamily f, const AffineMatrix& M, const std::string& desc, double rho, int where, int first = 0,
           int size = -1, int tag = -1) {
    if (!Relaxed(f)) {
      prog_->AddLmi(M, desc);
      return;
    }
    if (size < 0) size = M.rows() - first;
    MatX N = MatX::Zero(M.rows(), M.rows());
    N.block(first, first, size, size).setIdentity();
    const sdp::LmiId id = prog_->AddLmi(M + sdp::ScaleConstant(AffineExpr(Slack(f)), rho * N), desc);
    rows_.push_back({f, true, id.index, rho, desc, where, tag});
  }
  void Linear(QConstraintFamily f, const AffineExpr& e, const std::string& desc, double rho, int where, int tag = -1) {
    if (!Relaxed(f)) {
      prog_->AddLinearInequality(e, desc);
      return;
    }
    const sdp::LinearConstraintId id = prog_->AddLinearInequality(e + rho * AffineExpr(Slack(f)), desc);
    rows_.push_back({f, false, id.index, rho, desc, where, tag});
  }
  void HardLmi(const AffineMatrix& M, const std::string& desc) { prog_->AddLmi(M, desc); }
  void HardLinear(const AffineExpr& e, const std::string& desc) { prog_->AddLinearInequality(e, desc); }

  const std::vector<Row>& rows() const { return rows_; }
  /// The slack variable of family f (index −1 if the family has no constraint).
  sdp::Variable slack(QConstraintFamily f) const { return slack_[static_cast<int>(f)]; }

 private:
  sdp::Variable Slack(QConstraintFamily f) {
    sdp::Variable& v = slack_[static_cast<int>(f)];
    if (v.index < 0) {
      v = prog_->NewScalarVariable(std::string("slack of ") + to_string(f));
      prog_->AddLinearInequality(AffineExpr(v), "slack >= 0");
      prog_->AddLinearCost(AffineExpr(v));
    }
    return v;
  }
  bool Relaxed(QConstraintFamily f) const { return (relax_ >> static_cast<int>(f)) & 1u; }
  sdp::Program* prog_;
  unsigned relax_;
  std::vector<Row> rows_;
  std::array<sdp::Variable, kNumQConstraintFamilies> slack_{};
};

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

// The constraints every funnel shares: the exit constraint and the objective.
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
  if (!sink.elastic()) sink.prog()->AddMaximizeLogDet(AffineMatrix(Qv[0]), "logdet_Q0");
}

// The fixed-gain funnel (docs/theory.md § Fixed-gain funnel): Q_k only (Y_k = K_k Q_k), the
// per-channel error S-procedure, the control bound on the whole interval by its Bernstein
// coefficients (K(t)Q(t) is quadratic in t), no gain bound.
void BuildFixedGainProblem(const FunnelProblem& p, const QProblemInput& in, const QProblemConstants& c,
                           ConstraintSink& sink, std::vector<sdp::SymmetricVariable>* Qv,
                           std::vector<std::array<sdp::Variable, 7>>* mult) {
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
    sink.HardLmi(Q - AffineMatrix(MuRegionShape(c)), "lower bound Q >= mu (C_mu^T C_mu)^-1" + at);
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
    for (int ch = 0; ch < errormodel::kNumErrorChannels; ++ch) {
      m[1 + ch] = prog->NewScalarVariable(std::string("lambda_") + errormodel::ErrorChannelName(ch) + std::to_string(j));
      m[4 + ch] = prog->NewScalarVariable(std::string("alpha_") + errormodel::ErrorChannelName(ch) + std::to_string(j));
    }
    mult->push_back(m);
    for (const auto& v : m) {
      sink.HardLinear(AffineExpr(v), "multiplier >= 0" + at);
      sink.Linear(QConstraintFamily::kMultiplierMax, syn.multiplier_max - AffineExpr(v),
                  "multiplier <= multiplier_max" + at, syn.multiplier_max, j);
    }
    for (int ch = 0; ch < errormodel::kNumErrorChannels; ++ch) {
      // λ_c R_c ≤ α_c μ: the channel's offset is absorbed outside the μ-region.
      sink.Linear(QConstraintFamily::kErrorOffset, c.mu * AffineExpr(m[1 + ch]) - c.R_c[j][ch] * AffineExpr(m[4 + ch]),
                  std::string("error offset (") + errormodel::ErrorChannelName(ch) + " channel) R alpha <= mu lambda" + at, c.mu, j,
                  m[1 + ch].index);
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
    // Decrease slack on the 6×6 corner, in units of λ_ref λmax(bound): s = 1 is about the
    // decay rate λ_ref withdrawn on the largest admissible funnel.
    const double rho_dec = lambda_ref * MaxEig(in.bound[j], in.bound[j + 1]);
    const auto dec = QConstraintFamily::kDecrease;
    const double dm = in.decrease_margin;
    sink.Lmi(dec, WithMargin(-FixedGainDmi(p, A0, K0, Q0, Qdot, T, C, sq, m, g, lv), dm),
             "decrease condition at the start" + at, rho_dec, j, 0, 6, 0);
    sink.Lmi(dec, WithMargin(-FixedGainDmi(p, A1, K1, Q1, Qdot, T, C, sq, m, g, lv), dm),
             "decrease condition at the end" + at, rho_dec, j, 0, 6, 1);
    sink.Lmi(dec,
             WithMargin(-0.5 * (FixedGainDmi(p, A0, K0, Q1, Qdot, T, C, sq, m, g, lv) +
                                FixedGainDmi(p, A1, K1, Q0, Qdot, T, C, sq, m, g, lv)),
                        dm),
             "decrease condition cross term" + at, rho_dec, j, 0, 6, 2);
    const double shrink = c.ctrl_shrink[j];
    if (!(shrink > 0.0)) {
      throw RunError("synthesis: interval " + std::to_string(j) + ": the perception error's torque K e alone exceeds the "
                     "torque room R_max (fixed gain): raise constraints.u_max_Nm or lower synthesis.tracking_bandwidth_rad_s");
    }
    const Mat3& R0 = in.R_max[j];
    const Mat3& R1 = in.R_max[j + 1];
    // Control slack on the torque block, in units of the room (1 − c)² λmax(R_max).
    const double rho_u = shrink * std::max(R0.maxCoeff(), R1.maxCoeff());
    const auto ctl = QConstraintFamily::kControl;
    sink.Lmi(ctl, ctrl(Q0, K0 * Q0, R0, shrink), "control bound K Q_y K^T <= R_max at the start" + at, rho_u, j, 6, 3);
    sink.Lmi(ctl, ctrl(Q1, K1 * Q1, R1, shrink), "control bound K Q_y K^T <= R_max at the end" + at, rho_u, j, 6, 3);
    sink.Lmi(ctl, ctrl(0.5 * (Q0 + Q1), 0.5 * (K0 * Q1 + K1 * Q0), Mat3(0.5 * (R0 + R1)), shrink),
             "control bound K Q_y K^T <= R_max cross term" + at, rho_u, j, 6, 3);
  }
  AddExitAndObjective(p, in, sink, *Qv);
}

void BuildLmiGainProblem(const FunnelProblem& p, const QProblemInput& in, const QProblemConstants& c,
                         ConstraintSink& sink, std::vector<sdp::SymmetricVariable>* Qv,
                         std::vector<sdp::MatrixVariable>* Yv, std::vector<std::array<sdp::Variable, 4>>* mult) {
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
    const double lo = std::max(c.q_lo[k], c.mu);
    sink.HardLmi(Q - AffineMatrix(Mat6(lo * I6)), "lower bound Q >= max(q_lo, mu) I" + at);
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
    std::array<sdp::Variable, 4> m = {prog->NewScalarVariable("tau" + std::to_string(j)),
                                      prog->NewScalarVariable("tau_e" + std::to_string(j)),
                                      prog->NewScalarVariable("alpha" + std::to_string(j)),
                                      prog->NewScalarVariable("lambda" + std::to_string(j))};
    mult->push_back(m);
    for (const auto& v : m) {
      sink.HardLinear(AffineExpr(v), "multiplier >= 0" + at);
      sink.Linear(QConstraintFamily::kMultiplierMax, syn.multiplier_max - AffineExpr(v),
                  "multiplier <= multiplier_max" + at, syn.multiplier_max, j);
    }
    sink.Linear(QConstraintFamily::kErrorGain, AffineExpr(m[1]) - c.k_bar * c.k_bar * AffineExpr(m[3]),
                "error gain tau_e >= k_bar^2 lambda" + at, c.k_bar * c.k_bar, j);
    sink.Linear(QConstraintFamily::kErrorOffset, c.mu * AffineExpr(m[3]) - c.R[j] * AffineExpr(m[2]),
                "error offset R alpha <= mu lambda" + at, c.mu, j, m[3].index);
    const double dt = p.nodes()[j + 1].t - p.nodes()[j].t;
    const AffineMatrix Q0((*Qv)[j]), Q1((*Qv)[j + 1]), Y0((*Yv)[j]), Y1((*Yv)[j + 1]);
    const AffineMatrix Qdot = (1.0 / dt) * (Q1 - Q0);
    const double g = in.gamma[j], sq = c.s_q[j], lv = c.lambda_V;
    const Mat6& A0 = p.nodes()[j].A;
    const Mat6& A1 = p.nodes()[j + 1].A;
    const double rho_dec = lambda_ref * MaxEig(in.bound[j], in.bound[j + 1]);
    const auto dec = QConstraintFamily::kDecrease;
    const double dm = in.decrease_margin;
    sink.Lmi(dec, WithMargin(-DmiMatrix(p, A0, Q0, Y0, Qdot, m, g, sq, lv), dm), "decrease condition at the start" + at,
             rho_dec, j, 0, 6, 0);
    sink.Lmi(dec, WithMargin(-DmiMatrix(p, A1, Q1, Y1, Qdot, m, g, sq, lv), dm), "decrease condition at the end" + at,
             rho_dec, j, 0, 6, 1);
    sink.Lmi(dec,
             WithMargin(-0.5 * (DmiMatrix(p, A0, Q1, Y1, Qdot, m, g, sq, lv) + DmiMatrix(p, A1, Q0, Y0, Qdot, m, g, sq, lv)),
                        dm),
             "decrease condition cross term" + at, rho_dec, j, 0, 6, 2);
  }
  AddExitAndObjective(p, in, sink, *Qv);
}

// Either builder, into `sink`.
void BuildInto(const FunnelProblem& p, const QProblemInput& in, const QProblemConstants& c, ConstraintSink& sink,
               std::vector<sdp::SymmetricVariable>* Qv, std::vector<sdp::MatrixVariable>* Yv,
               std::vector<std::array<sdp::Variable, 4>>* mult,
               std::vector<std::array<sdp::Variable, 7>>* fixed_mult) {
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
}  // namespace

void BuildQProblem(const FunnelProblem& p, const QProblemInput& in, const QProblemConstants& c, sdp::Program* prog,
                   std::vector<sdp::SymmetricVariable>* Qv, std::vector<sdp::MatrixVariable>* Yv,
                   std::vector<std::array<sdp::Variable, 4>>* mult) {
  ConstraintSink sink(prog, 0u);
  std::vector<std::array<sdp::Variable, 7>> fixed;
  BuildInto(p, in, c, sink, Qv, Yv, mult, &fixed);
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
  std::vector<std::array<sdp::Variable, 4>> mv;
  std::vector<std::array<sdp::Variable, 7>> fixed_mv;
  ConstraintSink sink(&prog, 0u);
  BuildInto(p, in, sol.constants, sink, &Qv, &Yv, &mv, &fixed_mv);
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
  for (const auto& m : fixed_mv) {
    IntervalMultipliers im;
    im.tau = sol.result.GetSolution(m[0]);
    for (int ch = 0; ch < errormodel::kNumErrorChannels; ++ch) {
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
}  // namespace

double WorstVertexViolation(const FunnelProblem& p, const QProblemSolution& sol, double* absolute) {
  double worst = -INFINITY, worst_abs = 0.0;
  for (int j = 0; j + 1 < p.num_nodes(); ++j) {
    for (const MatX& M : DecreaseVertexMatrices(p, sol, j)) {
      const double lmax = Eigen::SelfAdjointEigenSolver<MatX>(0.5 * (M + M.transpose())).eigenvalues().maxCoeff();
      worst = std::max(worst, lmax / std::max(1.0, M.norm()));
      worst_abs = std::max(worst_abs, lmax);
    }
  }
  if (absolute) *absolute = worst_abs;
  return worst;
}

QProblemSolution SolveQProblem(const FunnelProblem& p, const QProblemInput& in, const sdp::SolverBackend& backend,
                               const sdp::SolverOptions& options) {
  // An interior-point solution (often kSolvedInaccurate) is kept only when its decrease vertex
  // matrices pass the exact check `verify` applies (λmax ≤ 1e-9 of ‖M‖); otherwise it is
  // re-solved with the solver's gap and feasibility tolerances 100× tighter, and if that is not
  // enough once more, also with the decrease condition kept below zero by twice the violation
  // found (docs/theory.md § Verification).
  QProblemInput q = in;
  sdp::SolverOptions opt = options;
  QProblemSolution sol = SolveQProblemOnce(p, q, backend, opt);
  if (!in.polish) return sol;
  for (int attempt = 0; sol.ok(); ++attempt) {
    double abs_violation = 0.0;
    const double rel = WorstVertexViolation(p, sol, &abs_violation);
    sol.vertex_violation = rel;
    sol.decrease_margin = q.decrease_margin;
    sol.resolves = attempt;
    if (rel <= kVertexTolerance) return sol;
    if (attempt == 2) {
      sol.result.status = sdp::SolveStatus::kNumericalError;
      sol.message = "Q-problem solution fails the exact vertex check (lambda_max/|M| = " + FormatShort(rel) +
                    ") after two re-solves with a decrease margin up to " + FormatShort(q.decrease_margin);
      return sol;
    }
    if (attempt > 0) q.decrease_margin += 2.0 * abs_violation;  // the tighter solve alone did not do it
    opt.gap_tolerance = std::max(1e-10, 0.01 * opt.gap_tolerance);
    opt.feasibility_tolerance = std::max(1e-10, 0.01 * opt.feasibility_tolerance);
    spdlog::info("synthesize: the Q-problem's vertex check fails by {:.2e}: re-solving with a decrease margin {:.2e} and "
                 "tolerances {:.0e}",
                 rel, q.decrease_margin, opt.feasibility_tolerance);
    sol = SolveQProblemOnce(p, q, backend, opt);
  }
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
  const Mat6 Q = FirstOrderHold(sol.Q[j], sol.Q[j + 1], sg);
  const MatX Y = FirstOrderHold(sol.Y[j], sol.Y[j + 1], sg);
  const Mat6 Qdot = (sol.Q[j + 1] - sol.Q[j]) / dt;
  const Mat6 A = FirstOrderHold(p.nodes()[j].A, p.nodes()[j + 1].A, sg);
  if (p.fixed_gain()) {
    return FixedGainDmiNumeric(p, A, p.FixedGainAt(t), Q, Qdot, p.intervals()[j].basis, sol.constants.C_mu,
                               sol.constants.s_qc[j], sol.multipliers[j], sol.gamma[j], sol.constants.lambda_V);
  }
  return DmiNumeric(p, A, Q, Y, Qdot, sol.multipliers[j], sol.gamma[j], sol.constants.s_q[j], sol.constants.lambda_V);
}

std::array<MatX, 3> DecreaseVertexMatrices(const FunnelProblem& p, const QProblemSolution& sol, int j) {
  const double dt = p.nodes()[j + 1].t - p.nodes()[j].t;
  const Mat6& Q0 = sol.Q[j];
  const Mat6& Q1 = sol.Q[j + 1];
  const Mat6 Qdot = (Q1 - Q0) / dt;
  const Mat6& A0 = p.nodes()[j].A;
  const Mat6& A1 = p.nodes()[j + 1].A;
  const auto& c = sol.constants;
  const auto& m = sol.multipliers[j];
  const double g = sol.gamma[j], lv = c.lambda_V;
  if (p.fixed_gain()) {
    const MatX& K0 = p.nodes()[j].K_fixed;
    const MatX& K1 = p.nodes()[j + 1].K_fixed;
    const Mat6& T = p.intervals()[j].basis;
    auto M = [&](const Mat6& A, const MatX& K, const Mat6& Q) {
      return FixedGainDmiNumeric(p, A, K, Q, Qdot, T, c.C_mu, c.s_qc[j], m, g, lv);
    };
    return {M(A0, K0, Q0), M(A1, K1, Q1), MatX(0.5 * (M(A0, K0, Q1) + M(A1, K1, Q0)))};
  }
  auto M = [&](const Mat6& A, const Mat6& Q, const MatX& Y) { return DmiNumeric(p, A, Q, Y, Qdot, m, g, c.s_q[j], lv); };
  return {M(A0, Q0, sol.Y[j]), M(A1, Q1, sol.Y[j + 1]), MatX(0.5 * (M(A0, Q1, sol.Y[j + 1]) + M(A1, Q0, sol.Y[j])))};
}

MatX FixedGainDmiNumeric(const FunnelProblem& p, const Mat6& A, const MatX& K, const Mat6& Q, const Mat6& Qdot,
                         const Mat6& basis, const Mat6& C_mu, const std::array<double, 3>& s_qc,
                         const IntervalMultipliers& m, double gamma, double lambda_V) {
  const bool nonlinear = gamma > 0.0;
  const int nw = static_cast<int>(p.E().cols()), nh = static_cast<int>(p.F().rows());
  const int n = 6 + (nonlinear ? nw + nh : 0) + 6 + 12 * errormodel::kNumErrorChannels;
  MatX M = MatX::Zero(n, n);
  const Mat6 Acl = A + p.B() * K;
  M.topLeftCorner(6, 6) = Q * Acl.transpose() + Acl * Q - Qdot + lambda_V * Q;
  SchurColumnsNumeric cols{&M};
  auto put = [&](const MatX& col, double diag) { cols.Put(col, diag); };
  if (nonlinear) {
    put(m.tau * p.E(), m.tau);
    put(gamma * Q * p.F().transpose(), m.tau);
  }
  for (int ch = 0; ch < errormodel::kNumErrorChannels; ++ch) {
    const MatX Pt = basis.middleRows(errormodel::ErrorChannelFirstRow(ch), errormodel::ErrorChannelSize(ch)).transpose();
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

const char* to_string(QConstraintFamily f) {
  switch (f) {
    case QConstraintFamily::kDecrease: return "decrease condition";
    case QConstraintFamily::kStateBound: return "state bound";
    case QConstraintFamily::kControl: return "control bound";
    case QConstraintFamily::kGainBound: return "gain bound";
    case QConstraintFamily::kErrorGain: return "error gain";
    case QConstraintFamily::kErrorOffset: return "error offset";
    case QConstraintFamily::kMultiplierMax: return "multiplier bound";
    case QConstraintFamily::kExit: return "exit constraint";
  }
  return "?";
}

std::string QProblemDiagnosis::Summary() const {
  if (!solved) return "the elastic re-solve that names the binding constraint failed (" + status + ")";
  if (needed.empty()) return "the elastic re-solve needs no slack (the Q-problem is feasible to its tolerance)";
  const FamilyRelaxation& b = needed.front();
  std::string out;
  if (b.alone) {
    out = "binding constraint: " + std::string(to_string(b.family)) + " (relaxed alone, slack " + FormatShort(b.slack) +
          ", worst: " + b.worst_constraint + "): " + b.advice;
    std::string others;
    for (size_t i = 1; i < needed.size(); ++i)
      if (needed[i].alone) others += (others.empty() ? "" : ", ") + std::string(to_string(needed[i].family));
    if (!others.empty()) out += "; relaxing " + others + " alone would also do";
  } else {
    out = "no single constraint family restores feasibility; relaxed together:";
    for (size_t i = 0; i < needed.size(); ++i)
      out += (i ? ", " : " ") + std::string(to_string(needed[i].family)) + " (slack " + FormatShort(needed[i].slack) + ")";
    out += "; the largest, " + std::string(to_string(b.family)) + " (worst: " + b.worst_constraint + "): " + b.advice;
  }
  return out;
}

namespace {

// One elastic re-solve: the Q-problem with the families of `relax` relaxed, min Σ s_f.
struct ElasticSolve {
  sdp::Program prog;
  std::unique_ptr<ConstraintSink> sink;
  std::vector<sdp::SymmetricVariable> Qv;
  sdp::SolveResult result;
  VecX x0;  // the optimum with the slacks zeroed: each constraint's own value
};

std::unique_ptr<ElasticSolve> SolveElastic(const FunnelProblem& p, const QProblemInput& in, const QProblemConstants& c,
                                           unsigned relax, const sdp::SolverBackend& backend,
                                           const sdp::SolverOptions& options) {
  auto e = std::make_unique<ElasticSolve>();
  e->sink = std::make_unique<ConstraintSink>(&e->prog, relax);
  std::vector<sdp::MatrixVariable> Yv;
  std::vector<std::array<sdp::Variable, 4>> mv;
  std::vector<std::array<sdp::Variable, 7>> fixed_mv;
  BuildInto(p, in, c, *e->sink, &e->Qv, &Yv, &mv, &fixed_mv);
  e->result = backend.Solve(e->prog, options);
  if (!e->result.HasSolution() && e->result.status != sdp::SolveStatus::kInfeasible) {
    // The elastic problem can be badly scaled where the original is far from feasible: the
    // other interior-point method gets a second try.
    const std::string other = backend.name() == "sdpa" ? "dsdp" : "sdpa";
    spdlog::info("synthesize: elastic re-solve {} with {}; trying {}", to_string(e->result.status), backend.name(), other);
    e->result = sdp::MakeBackend(other)->Solve(e->prog, options);
  }
  if (e->result.HasSolution()) {
    e->x0 = e->result.x;
    for (int f = 0; f < kNumQConstraintFamilies; ++f) {
      const sdp::Variable v = e->sink->slack(static_cast<QConstraintFamily>(f));
      if (v.index >= 0) e->x0(v.index) = 0.0;
    }
  }
  return e;
}

// The family's share of an elastic optimum: where it binds and what its setting would need.
FamilyRelaxation Relaxation(const FunnelProblem& p, const QProblemInput& in, const QProblemConstants& c,
                            const ElasticSolve& e, QConstraintFamily fam, const sdp::SolverBackend& backend,
                            const sdp::SolverOptions& options, const std::vector<double>& other_mus) {
  const Scenario& s = p.scenario();
  const auto& syn = s.synthesis;
  const sdp::Program& prog = e.prog;
  const ConstraintSink& sink = *e.sink;
  const VecX& x0 = e.x0;
  const sdp::SolveResult& r = e.result;
  auto Qnode = [&](int k) {
    Mat6 Q = r.GetSolution(e.Qv[k]);
    return Mat6(0.5 * (Q + Q.transpose()));
  };
  const double slack = r.GetSolution(sink.slack(fam));
  // The family's constraint that is furthest from holding without its slack.
  const ConstraintSink::Row* worst = nullptr;
  double worst_violation = -INFINITY;
  for (const auto& row : sink.rows()) {
    if (row.family != fam) continue;
    double value;
    if (row.lmi) {
      const MatX M = prog.EvaluateLmi(sdp::LmiId{row.index}, x0);
      value = Eigen::SelfAdjointEigenSolver<MatX>(0.5 * (M + M.transpose())).eigenvalues().minCoeff();
    } else {
      value = prog.linear_constraints()[row.index].expr.Evaluate(x0);
    }
    const double violation = -value / row.rho;
    if (violation > worst_violation) {
      worst_violation = violation;
      worst = &row;
    }
  }
  FamilyRelaxation fr;
  fr.family = fam;
  fr.slack = slack;
  fr.worst_constraint = worst->description;
  const int w = worst->where;
  const int nn = p.num_nodes();
  // Each row's needed room s ρ; the suggestions take the largest requirement over the rows.
  std::vector<const ConstraintSink::Row*> rows;
  for (const auto& row : sink.rows())
    if (row.family == fam) rows.push_back(&row);
  switch (fam) {
    case QConstraintFamily::kDecrease: {
      // With λ' = λ_V − δ the row is N + δ[D 0; 0 0] ⪰ 0 at the elastic optimum, N the row
      // without slack and D its Q (Q_j, Q_{j+1} or their mean for the cross term).  N₂₂ is
      // the diagonal of multipliers, so by the Schur complement the least δ is
      // λmax(−D^{-1/2}(N₁₁ − N₁₂N₂₂⁻¹N₂₁)D^{-1/2}).
      double delta = 0.0;
      for (const auto* row : rows) {
        const MatX N = prog.EvaluateLmi(sdp::LmiId{row->index}, x0);
        const int m2 = static_cast<int>(N.rows()) - 6;
        const MatX N22 = N.bottomRightCorner(m2, m2) + 1e-12 * MatX::Identity(m2, m2);
        const Mat6 S = N.topLeftCorner(6, 6) - N.topRightCorner(6, m2) * N22.ldlt().solve(N.bottomLeftCorner(m2, 6));
        const Mat6 D = row->tag == 0 ? Qnode(row->where)
                       : row->tag == 1 ? Qnode(row->where + 1)
                                       : Mat6(0.5 * (Qnode(row->where) + Qnode(row->where + 1)));
        const Eigen::GeneralizedSelfAdjointEigenSolver<Mat6> ges(Mat6(-0.5 * (S + S.transpose())), D);
        delta = std::max(delta, ges.eigenvalues().maxCoeff());
      }
      // δ holds at the elastic optimum's Q and multipliers, which were not chosen for λ': the
      // value is confirmed (or found, by bisection on [0, λ_V]) with re-solves of the Q-problem.
      // The decay rate is one setting for every μ the search tries: a rate that is feasible at
      // another candidate μ restores the synthesis too, so each is tried (the diagnosed μ first).
      const double lv0 = c.lambda_V;
      double mu_found = in.mu;
      auto feasible_at = [&](double lv) {
        std::vector<double> mus = {in.mu};
        for (double m : other_mus)
          if (m != in.mu) mus.push_back(m);
        for (double m : mus) {
          QProblemInput q = in;
          q.decay_rate = lv;
          q.mu = m;
          if (SolveQProblem(p, q, backend, options).ok()) {
            mu_found = m;
            return true;
          }
        }
        return false;
      };
      double lv = lv0 - delta;
      if (!(lv > 0.0) || !feasible_at(lv)) {
        // Decay rates span decades: bisect the exponent of λ_V 2^e on [−10, 0] (4 steps, a
        // factor ≤ 1.6), once λ_V 2^−10 is known to work; else 0, if that works.
        lv = std::nan("");
        if (feasible_at(lv0 * std::pow(2.0, -10.0))) {
          double lo = -10.0, hi = 0.0;
          for (int it = 0; it < 4; ++it) {
            const double mid = 0.5 * (lo + hi);
            (feasible_at(lv0 * std::pow(2.0, mid)) ? lo : hi) = mid;
          }
          lv = lv0 * std::pow(2.0, lo);
        } else if (feasible_at(0.0)) {
          lv = 0.0;
        }
      }
      fr.setting = "synthesis.decay_rate_per_s";
      if (std::isfinite(lv)) {
        fr.suggested = lv;
        fr.advice = "lower synthesis.decay_rate_per_s to about " + FormatShort(lv) + " 1/s (from " +
                    FormatShort(lv0) + "; re-solved feasible there" +
                    (mu_found != in.mu ? ", at mu = " + FormatShort(mu_found) : std::string()) + ")";
      } else {
        fr.advice = "no decay rate helps (infeasible at 0 too): the feedback cannot absorb the perception error "
                    "(s, l) with multipliers up to synthesis.multiplier_max; reduce the error (a CNN trained on more "
                    "images or epochs), change the gain (synthesis.gain_schedule, "
                    "synthesis.tracking_bandwidth_rad_s) or raise synthesis.multiplier_max";
      }
      break;
    }
    case QConstraintFamily::kStateBound: {
      const double need = slack * worst->rho;
      Eigen::SelfAdjointEigenSolver<Mat6> es(Mat6(in.bound[w] - Qnode(w)));
      const Vec6 dir = es.eigenvectors().col(0);
      const double axis2 = dir.dot(in.bound[w] * dir);
      const double grow = std::sqrt((axis2 + need) / std::max(axis2, 1e-300));
      if (dir.tail<3>().norm() > dir.head<3>().norm()) {
        fr.setting = "constraints.omega_max_rad_s";
        fr.suggested = grow * s.constraints.omega_max_rad_s;
        fr.advice = "the rate limit binds: raise constraints.omega_max_rad_s to about " + FormatShort(fr.suggested) +
                    " rad/s (from " + FormatShort(s.constraints.omega_max_rad_s) + ")";
      } else {
        fr.setting = "constraints.fov_margin_deg";
        fr.advice = "the field of view binds: the funnel needs about " + FormatShort(grow) +
                    "x the attitude room; lower constraints.fov_margin_deg (now " +
                    FormatShort(s.constraints.fov_margin_deg) + ") or the perception error";
      }
      break;
    }
    case QConstraintFamily::kControl: {
      // The slack adds sρ I to the torque block (1 − c)²R (c = 0 for the LMI gain): axis i needs
      // (u_max' − |ū_i|)² ≥ u_max² (R_ii + sρ/(1 − c)²) at each node of the row; the physical
      // feedback K = K̃ u_max does not change with u_max, and c only falls as the room grows.
      double u_needed = 0.0;
      for (const auto* row : rows) {
        const double shrink = p.fixed_gain() ? c.ctrl_shrink[row->where] : 1.0;
        const int last = p.fixed_gain() ? std::min(row->where + 1, nn - 1) : row->where;
        for (int k = row->where; k <= last; ++k) {
          const Vec3 u_peak = PeakNominalTorque(p, k);  // R_max's room is from the window's peak |ū_i|
          for (int i = 0; i < 3; ++i) {
            const double room = std::sqrt(in.R_max[k](i, i) + slack * row->rho / shrink);
            u_needed = std::max(u_needed, u_peak[i] + room * s.constraints.u_max_Nm);
          }
        }
      }
      fr.setting = "constraints.u_max_Nm";
      fr.suggested = u_needed;
      fr.advice = "raise constraints.u_max_Nm to about " + FormatShort(u_needed) + " N m (from " +
                  FormatShort(s.constraints.u_max_Nm) + ")" +
                  (p.fixed_gain() ? ", or lower synthesis.tracking_bandwidth_rad_s" : "");
      break;
    }
    case QConstraintFamily::kGainBound:
      fr.setting = "synthesis.gain_bound";
      fr.suggested = c.k_bar * std::sqrt(1.0 + slack);
      fr.advice = "raise synthesis.gain_bound to about " + FormatShort(fr.suggested) + " (from " + FormatShort(c.k_bar) + ")";
      break;
    case QConstraintFamily::kErrorGain:
      fr.setting = "synthesis.multiplier_max";
      fr.advice = "raise synthesis.multiplier_max or lower synthesis.gain_bound";
      break;
    case QConstraintFamily::kErrorOffset: {
      // μλ − Rα + sμ ≥ 0: μ'λ ≥ Rα for μ' = μ(1 + s/λ), λ the row's multiplier.
      const double lambda = x0(worst->tag);
      fr.setting = "synthesis.mu";
      if (lambda > 1e-9) fr.suggested = c.mu * (1.0 + slack / lambda);
      fr.advice = lambda > 1e-9 ? "raise synthesis.mu to about " + FormatShort(fr.suggested) + " (from " +
                                      FormatShort(c.mu) + "), or reduce the error offset l"
                                : "raise synthesis.mu, or reduce the error offset l";
      break;
    }
    case QConstraintFamily::kMultiplierMax:
      fr.setting = "synthesis.multiplier_max";
      fr.suggested = (1.0 + slack) * syn.multiplier_max;
      fr.advice = "raise synthesis.multiplier_max to about " + FormatShort(fr.suggested) + " (from " +
                  FormatShort(syn.multiplier_max) + ")";
      break;
    case QConstraintFamily::kExit: {
      // c(deg) is affine in deg (MakeExitConstraint): the budget c' = √(c² + sρ) is met at
      // deg' = deg + (c' − c)/(dc/ddeg).
      const double d0 = syn.terminal_pointing_deg;
      const double c0 = MakeExitConstraint(p, in.bound.back(), d0).c;
      const double slope = MakeExitConstraint(p, in.bound.back(), d0 + 1.0).c - c0;
      fr.setting = "synthesis.terminal_pointing_deg";
      fr.suggested = d0 + (std::sqrt(c0 * c0 + slack * worst->rho) - c0) / slope;
      fr.advice = "raise synthesis.terminal_pointing_deg to about " + FormatShort(fr.suggested) + " deg (from " +
                  FormatShort(d0) + ")";
      break;
    }
  }
  return fr;
}

}  // namespace

QProblemDiagnosis DiagnoseQProblem(const FunnelProblem& p, const QProblemInput& input, const sdp::SolverBackend& backend,
                                   const sdp::SolverOptions& options, const std::vector<double>& mu_candidates) {
  QProblemDiagnosis out;
  // 1. Every family relaxed at once (at each μ candidate; the least total slack is kept): which
  // families the cheapest relaxation touches.
  const unsigned all = (1u << kNumQConstraintFamilies) - 1u;
  std::vector<double> mus = mu_candidates;
  if (mus.empty()) mus.push_back(input.mu);
  QProblemInput in = input;
  QProblemConstants c;
  std::unique_ptr<ElasticSolve> joint;
  double best_total = INFINITY;
  for (const double mu : mus) {
    QProblemInput trial = input;
    trial.mu = mu;
    const QProblemConstants ct = ComputeQProblemConstants(p, trial);
    auto e = SolveElastic(p, trial, ct, all, backend, options);
    out.status = std::string(to_string(e->result.status));
    if (!e->result.HasSolution()) continue;
    double total = 0.0;
    for (int f = 0; f < kNumQConstraintFamilies; ++f) {
      const sdp::Variable v = e->sink->slack(static_cast<QConstraintFamily>(f));
      if (v.index >= 0) total += e->result.GetSolution(v);
    }
    if (total < best_total) {
      best_total = total;
      joint = std::move(e);
      in = trial;
      c = ct;
    }
  }
  if (!joint) return out;
  out.status = std::string(to_string(joint->result.status));
  out.solved = true;
  out.mu = c.mu;
  out.total_slack = best_total;
  std::vector<QConstraintFamily> touched;
  for (int f = 0; f < kNumQConstraintFamilies; ++f) {
    const auto fam = static_cast<QConstraintFamily>(f);
    const sdp::Variable v = joint->sink->slack(fam);
    if (v.index >= 0 && joint->result.GetSolution(v) > 1e-5) touched.push_back(fam);
  }
  if (touched.empty()) return out;
  // 2. Each of those families relaxed alone: the ones that restore feasibility by themselves
  // are single causes, and their suggestions are those of docs/theory.md § Infeasibility
  // diagnosis (exact where that section says so).  The least relaxation first.
  if (touched.size() == 1) {
    FamilyRelaxation fr = Relaxation(p, in, c, *joint, touched[0], backend, options, mus);
    fr.alone = true;
    out.needed.push_back(fr);
    return out;
  }
  for (const QConstraintFamily fam : touched) {
    const auto one = SolveElastic(p, in, c, 1u << static_cast<int>(fam), backend, options);
    if (!one->result.HasSolution()) continue;
    FamilyRelaxation fr = Relaxation(p, in, c, *one, fam, backend, options, mus);
    fr.alone = true;
    out.needed.push_back(fr);
  }
  std::sort(out.needed.begin(), out.needed.end(),
            [](const FamilyRelaxation& a, const FamilyRelaxation& b) { return a.slack < b.slack; });
  if (!out.needed.empty()) return out;
  // 3. No single family: report the joint relaxation, largest slack first.
  for (const QConstraintFamily fam : touched) out.needed.push_back(Relaxation(p, in, c, *joint, fam, backend, options, mus));
  std::sort(out.needed.begin(), out.needed.end(),
            [](const FamilyRelaxation& a, const FamilyRelaxation& b) { return a.slack > b.slack; });
  return out;
}

}  // namespace rcvs::funnel

namespace rcvs::funnel {
namespace {
// The input of the Q-problem that produced `sol` (its state bound, R_max, γ, μ, λ_V) with the
// perception bound scaled.
QProblemInput FinalInput(const std::vector<Mat6>& bound, const std::vector<Mat3>& R_max, const QProblemSolution& sol,
                         double error_scale) {
  QProblemInput in;
  in.bound = bound;
  in.R_max = R_max;
  in.gamma = sol.gamma;
  in.mu = sol.constants.mu;
  in.decay_rate = sol.constants.lambda_V;
  in.error_scale = error_scale;
  return in;
}
}  // namespace

bool HoldsWithErrorScale(const FunnelProblem& p, const std::vector<Mat6>& bound, const std::vector<Mat3>& R_max,
                         const QProblemSolution& sol, double error_scale, const sdp::SolverBackend& backend,
                         const sdp::SolverOptions& options, std::string* why) {
  auto fail = [&](const std::string& w) {
    if (why) *why = w;
    return false;
  };
  const QProblemConstants c = ComputeQProblemConstants(p, FinalInput(bound, R_max, sol, error_scale));
  if (!c.hold_failure.empty()) return fail(c.hold_failure);
  const double mmax = p.scenario().synthesis.multiplier_max, lv = c.lambda_V, tol = kVertexTolerance;
  auto min_eig = [](const MatX& M) { return Eigen::SelfAdjointEigenSolver<MatX>(0.5 * (M + M.transpose())).eigenvalues().minCoeff(); };
  auto max_eig = [](const MatX& M) { return Eigen::SelfAdjointEigenSolver<MatX>(0.5 * (M + M.transpose())).eigenvalues().maxCoeff(); };
  const int n = p.num_nodes();
  for (int j = 0; j + 1 < n; ++j) {
    const std::string at = " on interval " + std::to_string(j);
    const double dt = p.nodes()[j + 1].t - p.nodes()[j].t, g = sol.gamma[j];
    // Symmetric to the last bit (a Q read back from funnel.json is symmetric only to rounding):
    // the Program takes the LMIs with Q as data.
    const Mat6 Q0 = 0.5 * (sol.Q[j] + sol.Q[j].transpose()), Q1 = 0.5 * (sol.Q[j + 1] + sol.Q[j + 1].transpose());
    const Mat6 Qdot = (Q1 - Q0) / dt;
    const Mat6 &A0 = p.nodes()[j].A, &A1 = p.nodes()[j + 1].A;
    const Mat3 &R0 = R_max[j], &R1 = R_max[j + 1];
    sdp::Program prog;
    if (p.fixed_gain()) {
      // The control condition has no multiplier: its three Bernstein coefficients, evaluated.
      const double shrink = c.ctrl_shrink[j];
      if (!(shrink > 0.0)) return fail("control bound" + at + ": the error's torque alone exceeds the room");
      const MatX &K0 = p.nodes()[j].K_fixed, &K1 = p.nodes()[j + 1].K_fixed;
      auto ctrl = [&](const Mat6& Q, const MatX& KQ, const Mat3& R) {
        MatX M(9, 9);
        M << Q, KQ.transpose(), KQ, shrink * R;
        return min_eig(M);
      };
      if (std::min({ctrl(Q0, K0 * Q0, R0), ctrl(Q1, K1 * Q1, R1),
                    ctrl(Mat6(0.5 * (Q0 + Q1)), MatX(0.5 * (K0 * Q1 + K1 * Q0)), Mat3(0.5 * (R0 + R1)))}) < -tol) {
        return fail("control bound" + at);
      }
      const Mat6& T = p.intervals()[j].basis;
      // Accepted only through the exact vertex check (and the error rows) with the multipliers.
      auto passes = [&](const IntervalMultipliers& im) {
        for (int ch = 0; ch < errormodel::kNumErrorChannels; ++ch) {
          if (c.mu * im.lambda_c[ch] - c.R_c[j][ch] * im.alpha_c[ch] < -tol * std::max(1.0, c.mu * im.lambda_c[ch])) return false;
        }
        for (const MatX& M : {FixedGainDmiNumeric(p, A0, K0, Q0, Qdot, T, c.C_mu, c.s_qc[j], im, g, lv),
                              FixedGainDmiNumeric(p, A1, K1, Q1, Qdot, T, c.C_mu, c.s_qc[j], im, g, lv),
                              MatX(0.5 * (FixedGainDmiNumeric(p, A0, K0, Q1, Qdot, T, c.C_mu, c.s_qc[j], im, g, lv) +
                                          FixedGainDmiNumeric(p, A1, K1, Q0, Qdot, T, c.C_mu, c.s_qc[j], im, g, lv)))}) {
          if (max_eig(M) > tol * std::max(1.0, M.norm())) return false;
        }
        return true;
      };
      if (passes(sol.multipliers[j])) continue;  // the certificate's own multipliers still do
      // Re-chosen by an SDP that maximises the decrease corner's margin t (−M ⪰ t[I₆ 0; 0 0]), so
      // that a feasible choice is interior and passes the exact check.
      std::array<sdp::Variable, 7> m;
      for (int i = 0; i < 7; ++i) {
        m[i] = prog.NewScalarVariable("m" + std::to_string(i));
        prog.AddLinearInequality(AffineExpr(m[i]), "multiplier >= 0");
        prog.AddLinearInequality(mmax - AffineExpr(m[i]), "multiplier <= multiplier_max");
      }
      for (int ch = 0; ch < errormodel::kNumErrorChannels; ++ch) {
        prog.AddLinearInequality(c.mu * AffineExpr(m[1 + ch]) - c.R_c[j][ch] * AffineExpr(m[4 + ch]), "error offset");
      }
      const sdp::Variable t = prog.NewScalarVariable("margin");
      prog.AddLinearInequality(1.0 - AffineExpr(t), "margin <= 1");
      prog.AddLinearCost(-1.0 * AffineExpr(t));
      const AffineMatrix q0(Q0), q1(Q1), qd(Qdot);
      auto corner = [&](const AffineMatrix& negM) {
        MatX N = MatX::Zero(negM.rows(), negM.rows());
        N.topLeftCorner(6, 6).setIdentity();
        return negM - t * N;
      };
      prog.AddLmi(corner(-FixedGainDmi(p, A0, K0, q0, qd, T, c.C_mu, c.s_qc[j], m, g, lv)), "decrease at the start");
      prog.AddLmi(corner(-FixedGainDmi(p, A1, K1, q1, qd, T, c.C_mu, c.s_qc[j], m, g, lv)), "decrease at the end");
      prog.AddLmi(corner(-0.5 * (FixedGainDmi(p, A0, K0, q1, qd, T, c.C_mu, c.s_qc[j], m, g, lv) +
                                 FixedGainDmi(p, A1, K1, q0, qd, T, c.C_mu, c.s_qc[j], m, g, lv))),
                  "decrease cross term");
      const sdp::SolveResult r = backend.Solve(prog, options);
      if (!r.HasSolution()) return fail("decrease condition" + at + " (no multipliers: " + std::string(to_string(r.status)) + ")");
      IntervalMultipliers im;
      im.tau = r.GetSolution(m[0]);
      for (int ch = 0; ch < errormodel::kNumErrorChannels; ++ch) {
        im.lambda_c[ch] = r.GetSolution(m[1 + ch]);
        im.alpha_c[ch] = r.GetSolution(m[4 + ch]);
      }
      if (!passes(im)) return fail("decrease condition" + at + " (vertex check, margin " + FormatShort(r.GetSolution(t)) + ")");
    } else {
      // The LMI gain: its control LMI at the nodes with the scaled β, evaluated.
      for (const int k : {j, j + 1}) {
        const double b = c.beta[k];  // the larger β of the node's intervals, as the builder imposes
        MatX M(9, 9);
        M << sol.Q[k] / ((1 + b) * (1 + b)), sol.Y[k].transpose(), sol.Y[k], R_max[k];
        if (min_eig(M) < -tol) return fail("control bound at node " + std::to_string(k));
      }
      const MatX &Y0 = sol.Y[j], &Y1 = sol.Y[j + 1];
      const double sq = c.s_q[j];
      auto passes = [&](const IntervalMultipliers& im) {
        if (im.tau_e - c.k_bar * c.k_bar * im.lambda < -tol * std::max(1.0, im.tau_e) ||
            c.mu * im.lambda - c.R[j] * im.alpha < -tol * std::max(1.0, c.mu * im.lambda)) {
          return false;
        }
        for (const MatX& M : {DmiNumeric(p, A0, Q0, Y0, Qdot, im, g, sq, lv), DmiNumeric(p, A1, Q1, Y1, Qdot, im, g, sq, lv),
                              MatX(0.5 * (DmiNumeric(p, A0, Q1, Y1, Qdot, im, g, sq, lv) +
                                          DmiNumeric(p, A1, Q0, Y0, Qdot, im, g, sq, lv)))}) {
          if (max_eig(M) > tol * std::max(1.0, M.norm())) return false;
        }
        return true;
      };
      if (passes(sol.multipliers[j])) continue;
      std::array<sdp::Variable, 4> m;
      for (int i = 0; i < 4; ++i) {
        m[i] = prog.NewScalarVariable("m" + std::to_string(i));
        prog.AddLinearInequality(AffineExpr(m[i]), "multiplier >= 0");
        prog.AddLinearInequality(mmax - AffineExpr(m[i]), "multiplier <= multiplier_max");
      }
      prog.AddLinearInequality(AffineExpr(m[1]) - c.k_bar * c.k_bar * AffineExpr(m[3]), "error gain");
      prog.AddLinearInequality(c.mu * AffineExpr(m[3]) - c.R[j] * AffineExpr(m[2]), "error offset");
      const sdp::Variable t = prog.NewScalarVariable("margin");
      prog.AddLinearInequality(1.0 - AffineExpr(t), "margin <= 1");
      prog.AddLinearCost(-1.0 * AffineExpr(t));
      auto corner = [&](const AffineMatrix& negM) {
        MatX N = MatX::Zero(negM.rows(), negM.rows());
        N.topLeftCorner(6, 6).setIdentity();
        return negM - t * N;
      };
      const AffineMatrix q0(Q0), q1(Q1), y0(Y0), y1(Y1), qd(Qdot);
      prog.AddLmi(corner(-DmiMatrix(p, A0, q0, y0, qd, m, g, sq, lv)), "decrease at the start");
      prog.AddLmi(corner(-DmiMatrix(p, A1, q1, y1, qd, m, g, sq, lv)), "decrease at the end");
      prog.AddLmi(corner(-0.5 * (DmiMatrix(p, A0, q1, y1, qd, m, g, sq, lv) + DmiMatrix(p, A1, q0, y0, qd, m, g, sq, lv))),
                  "decrease cross term");
      const sdp::SolveResult r = backend.Solve(prog, options);
      if (!r.HasSolution()) return fail("decrease condition" + at + " (no multipliers: " + std::string(to_string(r.status)) + ")");
      const IntervalMultipliers im{r.GetSolution(m[0]), r.GetSolution(m[1]), r.GetSolution(m[2]), r.GetSolution(m[3])};
      if (!passes(im)) return fail("decrease condition" + at + " (vertex check, margin " + FormatShort(r.GetSolution(t)) + ")");
    }
  }
  return true;
}

namespace {
// Doubling from 1 (at most c_max), then bisection to rel_tol, of a monotone predicate.
RobustnessMargin Bisect(const std::function<bool(double, std::string*)>& holds_at, double c_max, double rel_tol) {
  Stopwatch clock;
  RobustnessMargin out;
  auto holds = [&](double f) {
    ++out.evaluations;
    std::string w;
    const bool ok = holds_at(f, &w);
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
}  // namespace

RobustnessMargin ComputeRobustnessMargin(const FunnelProblem& p, const std::vector<Mat6>& bound,
                                         const std::vector<Mat3>& R_max, const QProblemSolution& sol,
                                         const sdp::SolverBackend& backend, const sdp::SolverOptions& options,
                                         double c_max, double rel_tol) {
  return Bisect([&](double f, std::string* w) { return HoldsWithErrorScale(p, bound, R_max, sol, f, backend, options, w); },
                c_max, rel_tol);
}

RobustnessMargin ComputeSynthesisMargin(const FunnelProblem& p, const std::vector<Mat6>& bound,
                                        const std::vector<Mat3>& R_max, const QProblemSolution& sol,
                                        const sdp::SolverBackend& backend, const sdp::SolverOptions& options,
                                        double c_max, double rel_tol) {
  auto feasible = [&](double f, std::string* w) {
    const QProblemSolution r = SolveQProblem(p, FinalInput(bound, R_max, sol, f), backend, options);
    if (!r.ok()) {
      *w = r.message;
      return false;
    }
    // SolveQProblem keeps only solutions that pass the exact vertex check; checked again here
    // because a margin is a claim about the proof.
    if (WorstVertexViolation(p, r) > kVertexTolerance) {
      *w = "decrease condition (vertex check of the re-solved funnel)";
      return false;
    }
    return true;
  };
  return Bisect(feasible, c_max, rel_tol);
}

}  // namespace rcvs::funnel
