#include "verify/provenance.h"

#include <algorithm>
#include <cmath>

#include "core/eigenvalues.h"
#include "core/io.h"
#include "core/log.h"
#include "funnel/certificate.h"
#include "funnel/qmax.h"
#include "funnel/remainder_bound.h"

namespace rcvs::verify {

namespace {

// Compares what funnel.json records with what the scenario and the upstream artifacts give.
class Comparer {
 public:
  explicit Comparer(ProvenanceCheck* out) : out_(out) {}

  void Scalar(const std::string& name, double file, double recomputed, double tol = 1e-9) {
    const double scale = std::max({std::abs(file), std::abs(recomputed), 1e-300});
    Record(name, file == recomputed ? 0.0 : std::abs(file - recomputed) / scale, tol,
           "funnel.json " + FormatShort(file, 8) + ", recomputed " + FormatShort(recomputed, 8));
  }
  void Matrix(const std::string& name, const MatX& file, const MatX& recomputed, double tol = 1e-9) {
    const double scale = std::max({file.norm(), recomputed.norm(), 1e-300});
    const double dev = (file - recomputed).norm() / scale;
    Record(name, dev, tol, "relative difference " + FormatShort(dev) + " (Frobenius)");
  }

 private:
  void Record(const std::string& name, double dev, double tol, const std::string& what) {
    ++out_->compared;
    out_->max_relative_deviation = std::max(out_->max_relative_deviation, dev);
    if (!(dev <= tol)) out_->mismatches.push_back(name + ": " + what);
  }
  ProvenanceCheck* out_;
};

}  // namespace

ProvenanceCheck CheckFunnelProvenance(const funnel::FunnelProblem& p, const funnel::QProblemSolution& sol, const funnel::FunnelBounds& bounds,
                                      const nlohmann::json& funnel, const sdp::SolverBackend& backend,
                                      const sdp::SolverOptions& options) {
  Stopwatch clock;
  ProvenanceCheck out;
  Comparer cmp(&out);
  const auto& syn = p.scenario().synthesis;
  const funnel::QProblemConstants& fc = sol.constants;
  const int n = p.num_nodes();

  // The settings the synthesis read from the scenario.
  cmp.Scalar("lambda_V (synthesis.decay_rate_per_s)", fc.lambda_V, syn.decay_rate_per_s);
  cmp.Scalar("k_bar (synthesis.gain_bound)", fc.k_bar, syn.gain_bound);
  cmp.Scalar("eps_setting (synthesis.eps)", fc.eps_setting, syn.eps);
  cmp.Matrix("C_mu", fc.C_mu, Mat6::Identity());
  // μ is one of the μ search's candidates synthesis.mu·2^k, k = −3…3 (k = 0 without the search).
  double mu_rec = syn.mu;
  if (syn.mu_search) {
    const double k = std::clamp(std::round(std::log2(fc.mu / syn.mu)), -3.0, 3.0);
    mu_rec = syn.mu * std::pow(2.0, k);
  }
  const bool iss = syn.formulation == Formulation::kIss;
  cmp.Scalar("formulation (synthesis.formulation; 1 = iss)", fc.iss() ? 1.0 : 0.0, iss ? 1.0 : 0.0);
  cmp.Scalar("error_margin (synthesis.error_margin)", fc.error_scale, syn.error_margin);
  {
    // Each bound's margin (synthesis.margin_*, or design.chosen's): a file without the record
    // was synthesised with every margin 1.
    const std::array<double, 4> rec = funnel.contains("bound_margins")
                                          ? funnel::BoundMarginsFromJson(funnel["bound_margins"], "funnel.json: bound_margins")
                                          : std::array<double, 4>{1.0, 1.0, 1.0, 1.0};
    const std::array<double, 4> want = p.bound_margins();
    const char* names[4] = {"bound_margins.scalar (synthesis.margin_scalar)", "bound_margins.roll (synthesis.margin_roll)",
                            "bound_margins.line_of_sight (synthesis.margin_line_of_sight)",
                            "bound_margins.rate (synthesis.margin_rate)"};
    for (size_t b = 0; b < 4; ++b) cmp.Scalar(names[b], rec[b], want[b]);
  }
  {
    // The real world the funnel is proved for (docs/theory.md § The real world in the proof): a
    // file without the record was proved with none.
    const UncertaintyConfig rec = funnel.contains("uncertainty")
                                      ? funnel::UncertaintyFromJson(funnel["uncertainty"], "funnel.json: uncertainty")
                                      : UncertaintyConfig::None();
    const UncertaintyConfig& want = p.scenario().uncertainty;
    cmp.Scalar("uncertainty.inertia_fraction", rec.inertia_fraction, want.inertia_fraction);
    cmp.Scalar("uncertainty.gravity_gradient (1 = true)", rec.gravity_gradient ? 1.0 : 0.0, want.gravity_gradient ? 1.0 : 0.0);
    cmp.Scalar("uncertainty.torque_residual_Nm", rec.torque_residual_Nm, want.torque_residual_Nm);
    cmp.Scalar("uncertainty.actuator_scale", rec.actuator_scale, want.actuator_scale);
    cmp.Scalar("uncertainty.actuator_bias_Nm", rec.actuator_bias_Nm, want.actuator_bias_Nm);
    cmp.Scalar("uncertainty.latency_s", rec.latency_s, want.latency_s);
    cmp.Scalar("uncertainty.dropped_frames", rec.dropped_frames, want.dropped_frames);
  }
  if (iss) {
    // α is one of the offset-budget search's candidates α₀·2^k, k = −2…2 (k = 0 without it).
    double alpha_rec = syn.offset_budget_per_s;
    if (syn.offset_budget_search && fc.offset_budget > 0.0) {
      const double k = std::clamp(std::round(std::log2(fc.offset_budget / syn.offset_budget_per_s)), -2.0, 2.0);
      alpha_rec = syn.offset_budget_per_s * std::pow(2.0, k);
    }
    cmp.Scalar("offset_budget (a candidate of synthesis.offset_budget_per_s)", fc.offset_budget, alpha_rec);
    cmp.Scalar("mu (formulation iss: 0)", fc.mu, 0.0);
  } else {
    cmp.Scalar("mu (a candidate of synthesis.mu)", fc.mu, mu_rec);
  }

  // Q_max, R_max of Eq. 38 re-solved; the final bound must lie inside Q_max.
  const std::vector<funnel::NodeBounds> nb = funnel::ComputeNodeBounds(p, backend, options);
  for (int k = 0; k < n; ++k) {
    const std::string w = "nodes[" + std::to_string(k) + "].";
    cmp.Matrix(w + "R_max", bounds.R_max[k], nb[k].R_max);
    cmp.Matrix(w + "Q_max", bounds.Q_max[k], nb[k].Q_max, 1e-6);  // an SDP optimum, to the solver's accuracy
    const double lmax = LambdaMax(nb[k].Q_max);
    const double out_k = LambdaMax(Mat6(bounds.bound[k] - nb[k].Q_max)) / lmax;
    out.bound_outside_qmax = std::max(out.bound_outside_qmax, out_k);
  }

  // The Q-problem's constants from the bound the file records, with the error profile and the
  // nominal that verification loaded (ComputeQProblemConstants: the synthesis's own function).
  funnel::QProblemInput in;
  in.bound = bounds.bound;
  in.R_max = bounds.R_max;
  in.gamma = sol.gamma;
  in.mu = fc.mu;
  in.offset_budget = fc.offset_budget;
  in.error_scale = fc.error_scale;
  // γ: the rigorous remainder bound on the recorded bound (docs/theory.md § Rigorous γ), recomputed
  // from nominal.csv, the inertia and μ; the γ of the decrease condition must be exactly it.  In
  // formulation "iss" (μ = 0) the defect is the Q-problem's offset d̄, recomputed here too.
  const std::vector<funnel::RemainderBound> rem = funnel::RigorousRemainderBound(p, bounds.bound, fc.mu);
  std::vector<double> gamma_rec;
  for (const funnel::RemainderBound& rb : rem) {
    gamma_rec.push_back(rb.gamma);
    in.defect.push_back(rb.offset());
  }
  const funnel::QProblemConstants rc = funnel::ComputeQProblemConstants(p, in);
  cmp.Scalar("input_gain ([uncertainty]: inertia_fraction, actuator_scale)", fc.input_gain, rc.input_gain);
  const auto& nodes = funnel.at("nodes");
  for (int k = 0; k < n; ++k) {
    const std::string w = "nodes[" + std::to_string(k) + "].";
    const std::string src = "funnel.json: nodes[" + std::to_string(k) + "]";
    const auto& o = nodes[k];
    const funnel::FunnelNode& node = p.nodes()[k];
    cmp.Scalar(w + "q_lo", fc.q_lo[k], rc.q_lo[k]);
    cmp.Scalar(w + "nu", fc.nu[k], rc.nu[k]);
    cmp.Scalar(w + "beta", fc.beta[k], rc.beta[k]);
    cmp.Matrix(w + "A", JsonMatrix(o, "A", 6, 6, src), node.A_phys);
    if (p.fixed_gain()) cmp.Matrix(w + "K", JsonMatrix(o, "K", 3, 6, src), node.K_fixed_phys);
    if (k + 1 >= n) continue;
    const funnel::FunnelInterval& iv = p.intervals()[k];
    cmp.Scalar(w + "s (error profile)", JsonNumber(o, "s", src), iv.s);
    cmp.Scalar(w + "l (error profile)", JsonNumber(o, "l", src), iv.l);
    cmp.Scalar(w + "gamma (rigorous remainder bound)", sol.gamma[k], gamma_rec[k]);
    cmp.Scalar(w + "defect_bound (interpolation defect + [uncertainty] disturbance)", fc.defect[k], rc.defect[k]);
    cmp.Scalar(w + "eps", fc.eps[k], rc.eps[k]);
    cmp.Scalar(w + "input_error_slope ([uncertainty] input channel)", fc.input_error_slope[k], rc.input_error_slope[k]);
    cmp.Scalar(w + "s_q", fc.s_q[k], rc.s_q[k]);
    cmp.Scalar(w + "R", fc.R[k], rc.R[k]);
    cmp.Scalar(w + "beta_interval", fc.beta_interval[k], rc.beta_interval[k]);
    // The sampled-data hold (docs/theory.md § Sampled-data feedback): its period is the
    // scenario's, and its drift constants and widened bound are recomputed.
    const funnel::SampledDataBound &fh = fc.held[k], &rh = rc.held[k];
    cmp.Scalar(w + "hold.h (the measurement age: synthesis.control_period_s, uncertainty.dropped_frames, uncertainty.latency_s)", fh.h, rh.h);
    cmp.Scalar(w + "hold.c1", fh.c1, rh.c1);
    cmp.Scalar(w + "hold.phi", fh.phi, rh.phi);
    cmp.Scalar(w + "hold.c0", fh.c0, rh.c0);
    cmp.Scalar(w + "hold.s", fh.s, rh.s);
    cmp.Scalar(w + "hold.l", fh.l, rh.l);
    if (!p.fixed_gain()) continue;
    for (int i = 0; i < 3; ++i) cmp.Scalar(w + "ctrl_shrink[" + std::to_string(i) + "]", fc.ctrl_shrink[k](i), rc.ctrl_shrink[k](i));
    for (int c = 0; c < errormodel::kNumErrorChannels; ++c) {
      const std::string wc = w + "error_channels." + errormodel::ErrorChannelName(c) + ".";
      const auto& ch = o.at("error_channels").at(errormodel::ErrorChannelName(c));
      cmp.Scalar(wc + "s (error profile)", JsonNumber(ch, "s", src), iv.s_c[c]);
      cmp.Scalar(wc + "l (error profile)", JsonNumber(ch, "l", src), iv.l_c[c]);
      cmp.Scalar(wc + "s_held", fh.s_c[c], rh.s_c[c]);
      cmp.Scalar(wc + "l_held", fh.l_c[c], rh.l_c[c]);
      cmp.Scalar(wc + "eps", fc.eps_c[k][c], rc.eps_c[k][c]);
      cmp.Scalar(wc + "s_q", fc.s_qc[k][c], rc.s_qc[k][c]);
      cmp.Scalar(wc + "R", fc.R_c[k][c], rc.R_c[k][c]);
    }
  }
  out.holds = out.mismatches.empty() && out.bound_outside_qmax <= 1e-6;
  out.seconds = clock.Seconds();
  return out;
}

}  // namespace rcvs::verify
