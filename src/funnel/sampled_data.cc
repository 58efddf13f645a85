#include "funnel/sampled_data.h"

#include <algorithm>
#include <cmath>

#include "core/io.h"
#include "funnel/remainder_bound.h"

namespace rcvs::funnel {
namespace {
double Norm2(const MatX& M) { return Eigen::JacobiSVD<MatX>(M).singularValues()(0); }
}  // namespace

double SampledDataBound::longest_period() const {
  const double a = a_sigma + a_omega + g_sigma + g_omega;
  // φ(h)(a + b) = 1 ⟺ e^{ah} = 1 + a/(a + b)  (b itself grows slowly with h, through e^{a_cl h}).
  if (!(a + b > 0.0)) return INFINITY;
  return a > 1e-12 ? std::log1p(a / (a + b)) / a : 1.0 / (a + b);
}

std::vector<SampledDataBound> SampledDataErrorBounds(const FunnelProblem& p, const std::vector<Mat6>& bound,
                                                     double k_bar, double error_scale) {
  // The longest prediction the law may run: a period, the frames lost in a row and the latency
  // (docs/theory.md § The real world in the proof); h alone when every frame arrives on time.
  const double h = p.measurement_age(), reach = p.frame_reach_back();
  const double eps_u = InputGainFraction(p.scenario());
  const int m = p.num_nodes() - 1;
  std::vector<SampledDataBound> out(m);
  // The remainder's parts on E_bound; μ only enters its γ, which is not used here.
  const std::vector<RemainderBound> rem = h > 0.0 ? RigorousRemainderBound(p, bound, 1.0) : std::vector<RemainderBound>{};
  for (int j = 0; j < m; ++j) {
    FunnelInterval iv = p.intervals()[j];
    // Each bound × its own margin m_b, then all × error_scale.  A channel's margin scales the
    // stamps' own bound before the basis rotation mixes the channels (docs/theory.md § Per-channel
    // error model): s_c = m_c s_c,own + δ Σ_c' m_c' s_c',own — with every m = 1 the same bits as
    // the problem's s_c.
    const std::array<double, 4> m = p.bound_margins();
    iv.s *= m[0] * error_scale;
    iv.l *= m[0] * error_scale;
    MarginedChannelBounds(iv, m, &iv.s_c, &iv.l_c);
    for (int c = 0; c < errormodel::kNumErrorChannels; ++c) {
      iv.s_c[c] *= error_scale;
      iv.l_c[c] *= error_scale;
    }
    SampledDataBound& hb = out[j];
    hb.h = h;
    hb.s = iv.s;
    hb.l = iv.l;
    hb.s_c = iv.s_c;
    hb.l_c = iv.l_c;
    if (!(h > 0.0)) continue;
    // A state at t ∈ [t_j, t_j+1) was measured at t_k ∈ [max(t_j, t − h), t]: the frames include
    // every node time.  The period lies in interval j, whose FOH data are convex combinations of
    // nodes j and j+1 (a norm is convex along the FOH).  With late or lost frames t_k ≥ t_j − r:
    // the nodes back to the one at or before t_j − r.
    int k0 = j;
    while (k0 > 0 && p.nodes()[k0].t > p.nodes()[j].t - reach) --k0;
    const int k1 = j + 1;
    const double norm_B = Norm2(p.B());
    double a_s = 0.0, a_o = 0.0, kB = 0.0, a_cl = 0.0;
    double a_ss = 0.0, a_so = 0.0, a_os = 0.0, a_oo = 0.0;  // ‖blocks of Ã‖ (rows, columns σ/ω)
    std::array<double, 3> kB_c{};  // ‖B̃K̃P_cᵀ‖: the error's torque per channel (the interval's basis)
    for (int k = k0; k <= k1; ++k) {
      const Mat6& A = p.nodes()[k].A;
      a_s = std::max(a_s, Norm2(A.topRows<3>()));
      a_o = std::max(a_o, Norm2(A.bottomRows<3>()));
      a_ss = std::max(a_ss, Norm2(A.topLeftCorner<3, 3>()));
      a_so = std::max(a_so, Norm2(A.topRightCorner<3, 3>()));
      a_os = std::max(a_os, Norm2(A.bottomLeftCorner<3, 3>()));
      a_oo = std::max(a_oo, Norm2(A.bottomRightCorner<3, 3>()));
      if (p.fixed_gain()) {
        const MatX BK = p.B() * p.nodes()[k].K_fixed;
        kB = std::max(kB, Norm2(BK));
        a_cl = std::max(a_cl, Norm2(A + BK));
        for (int c = 0; c < errormodel::kNumErrorChannels; ++c) {
          const MatX Pt = iv.basis.middleRows(errormodel::ErrorChannelFirstRow(c), errormodel::ErrorChannelSize(c)).transpose();
          kB_c[c] = std::max(kB_c[c], Norm2(BK * Pt));
        }
      } else {
        a_cl = std::max(a_cl, Norm2(A) + norm_B * k_bar);  // ‖K̃(t)‖ ≤ k̄ on the whole interval
      }
    }
    if (!p.fixed_gain()) kB = norm_B * k_bar;
    double gs = 0.0, go = 0.0, d = 0.0;
    for (int i = k0; i <= j; ++i) {
      // Rows of the remainder: ‖[D(A(x̄) − A_FOH)D⁻¹]_rows‖ ≤ Λ, plus each block's Taylor terms.
      gs = std::max(gs, rem[i].linearisation + rem[i].higher_order_sigma);
      go = std::max(go, rem[i].linearisation + rem[i].higher_order_omega);
      d = std::max(d, rem[i].offset());  // the defect and the real world's difference
    }
    hb.a_sigma = a_s;
    hb.a_omega = a_o;
    hb.g_sigma = gs;
    hb.g_omega = go;
    hb.defect = d;
    hb.a_cl = a_cl;
    // ‖e_k‖ ≤ Σ_c ‖P_c e_k‖ ≤ S‖η̃_k‖ + L in any orthogonal basis; the scalar bound for an LMI gain.
    double S = iv.s, L = iv.l;
    if (p.fixed_gain()) {
      S = L = 0.0;
      for (int c = 0; c < errormodel::kNumErrorChannels; ++c) {
        S += iv.s_c[c];
        L += iv.l_c[c];
      }
    }
    // The state's drift: η̃̇ = Ãη̃ + g̃ − d̃ + B̃K̃ŷ, ŷ(s) = Φ(s, t_k)(η̃_k + e_k) with Φ the
    // predictor's transition matrix, ‖Φ‖ ≤ e^{a_cl h} and ‖Φ − I‖ ≤ e^{a_cl h} − 1, so
    // ‖B̃K̃ŷ‖ ≤ kB e^{a_cl h}‖η̃_k‖ + Σ_c ‖B̃K̃P_cᵀ‖‖P_c e_k‖ + kB (e^{a_cl h} − 1)‖e_k‖.
    const double grow = std::exp(a_cl * h);
    double err_s = kB * S, err_l = kB * L;  // Σ_c ‖B̃K̃P_cᵀ‖(s_c, l_c); the LMI gain: ‖B̃K̃‖(s, l)
    if (p.fixed_gain()) {
      err_s = err_l = 0.0;
      for (int c = 0; c < errormodel::kNumErrorChannels; ++c) {
        err_s += kB_c[c] * iv.s_c[c];
        err_l += kB_c[c] * iv.l_c[c];
      }
    }
    const double a = a_s + a_o + gs + go;
    // The real world applies the feedback torque as (I + E_ω)B̃K̃ŷ, ‖E_ω‖ ≤ ε (docs/theory.md § The
    // real world in the proof): the state's drift grows by the factor 1 + ε and the prediction
    // error, whose dynamics the torque no longer leaves, gains ε‖B̃K̃ŷ‖ ≤ ε(b_K‖η̃_k‖ + c_K).
    const double b_K = kB * grow + err_s + kB * (grow - 1.0) * S, c_K = err_l + kB * (grow - 1.0) * L;
    hb.b = (1.0 + eps_u) * b_K;
    hb.c0 = (1.0 + eps_u) * c_K + 2.0 * d;
    hb.phi = a > 1e-12 ? std::expm1(a * h) / a : h;
    hb.c1 = hb.phi * (a + hb.b);
    // sup over the period of ‖η̃(s)‖ ≤ (1 + c₁)‖η̃_k‖ + φc₀.
    const double eta_p = 1.0 + hb.c1, eta_q = hb.phi * hb.c0;
    // The prediction error: ė = Ãe − g̃ + d̃, e(t_k) = e_k, so E = ‖e − e_k‖ obeys
    // Ė ≤ a_A(‖e_k‖ + E) + (g_σ + g_ω) sup‖η̃‖ + 2‖d̃‖ (Grönwall with a_A = a_σ + a_ω).
    const double a_A = a_s + a_o, phi_A = a_A > 1e-12 ? std::expm1(a_A * h) / a_A : h;
    hb.p = phi_A * (a_A * S + (gs + go) * eta_p + eps_u * b_K);
    hb.q = phi_A * (a_A * L + (gs + go) * eta_q + 2.0 * d + eps_u * c_K);
    // Each block of rows integrated over at most h, with ‖e(s)‖ ≤ ‖e_k‖ + p‖η̃_k‖ + q.
    // Each block of rows integrated over at most h: ė_σ = Ã_σσe_σ + Ã_σωe_ω − g̃_σ + d̃_σ (and the
    // ω rows likewise), with ‖e_σ(s)‖ ≤ ‖e_k,σ‖ + E, ‖e_ω(s)‖ ≤ ‖e_k,ω‖ + E, and the error's
    // σ and ω parts bounded by the attitude channels (roll, line of sight) and the rate channel.
    double S_s = S, L_s = L, S_o = S, L_o = L;
    if (p.fixed_gain()) {
      S_s = L_s = S_o = L_o = 0.0;
      for (int c = 0; c < errormodel::kNumErrorChannels; ++c) {
        const bool attitude = errormodel::ErrorChannelFirstRow(c) < 3;
        (attitude ? S_s : S_o) += iv.s_c[c];
        (attitude ? L_s : L_o) += iv.l_c[c];
      }
    }
    hb.p_sigma = h * (a_ss * (S_s + hb.p) + a_so * (S_o + hb.p) + gs * eta_p);
    hb.q_sigma = h * (a_ss * (L_s + hb.q) + a_so * (L_o + hb.q) + gs * eta_q + d);
    hb.p_omega = h * (a_os * (S_s + hb.p) + a_oo * (S_o + hb.p) + go * eta_p + eps_u * b_K);
    hb.q_omega = h * (a_os * (L_s + hb.q) + a_oo * (L_o + hb.q) + go * eta_q + d + eps_u * c_K);
    if (!hb.ok()) continue;
    // ‖η̃_k‖ ≤ (‖η̃(t)‖ + φc₀)/(1 − c₁) turns a bound in ‖η̃_k‖ into one in ‖η̃(t)‖.
    const double inv = 1.0 / (1.0 - hb.c1), shift = hb.phi * hb.c0 * inv;
    for (int c = 0; c < errormodel::kNumErrorChannels; ++c) {
      // Roll and line of sight read rows σ only, the rate rows ω (the basis is block-diagonal).
      const bool attitude = errormodel::ErrorChannelFirstRow(c) < 3;
      const double pc = attitude ? hb.p_sigma : hb.p_omega, qc = attitude ? hb.q_sigma : hb.q_omega;
      hb.s_c[c] = (iv.s_c[c] + pc) * inv;
      hb.l_c[c] = iv.l_c[c] + qc + (iv.s_c[c] + pc) * shift;
    }
    hb.s = (iv.s + hb.p) * inv;
    hb.l = iv.l + hb.q + (iv.s + hb.p) * shift;
  }
  return out;
}

std::string SampledDataFailure(const FunnelProblem& p, const std::vector<SampledDataBound>& held) {
  for (size_t j = 0; j < held.size(); ++j) {
    if (held[j].ok()) continue;
    double longest = INFINITY;
    for (const auto& hb : held) longest = std::min(longest, hb.longest_period());
    // The age is (k + 1)h + τ̄: the h at which it reaches the longest age this funnel closes with.
    const UncertaintyConfig& u = p.scenario().uncertainty;
    const double h_max = (0.9 * longest - u.latency_s) / (u.dropped_frames + 1);
    const std::string age = u.LateOrLostFrames() ? " (measurement age " + FormatShort(p.measurement_age()) +
                                                       " s with uncertainty.latency_s and uncertainty.dropped_frames)"
                                                 : "";
    return "synthesis.control_period_s: h = " + FormatShort(p.control_period()) + " s is too long to certify" + age +
           ": on interval " + std::to_string(j) + " (t = " + FormatShort(p.nodes()[j].t) +
           "-" + FormatShort(p.nodes()[j + 1].t) + " s) the state can drift by its own size within one period (c1 = " +
           FormatShort(held[j].c1) + " >= 1; docs/theory.md § Sampled-data feedback); " +
           (h_max > 0.0 ? "use at most about " + FormatShort(h_max) + " s or a stiffer funnel"
                        : "the latency alone exceeds the longest measurement age this funnel closes with (" +
                              FormatShort(longest) + " s): lower uncertainty.latency_s or use a stiffer funnel");
  }
  return "";
}

}  // namespace rcvs::funnel
