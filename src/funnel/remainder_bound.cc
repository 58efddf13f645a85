#include "funnel/remainder_bound.h"

#include <algorithm>
#include <cmath>

#include "core/bernstein.h"
#include "core/eigenvalues.h"
#include "core/interp.h"

namespace rcvs::funnel {
namespace {

// Values of a polynomial quantity (rows: s_i = i/n on [a, b]) → the max |coefficient| of each
// column (componentwise bound of the quantity on [a, b]).
Eigen::VectorXd ColumnBounds(const Eigen::MatrixXd& from_values, const Eigen::MatrixXd& values) {
  const Eigen::MatrixXd coef = from_values * values;
  return coef.cwiseAbs().colwise().maxCoeff().transpose();
}

struct PieceBound {
  double sigma_nom = 0, omega_nom = 0, linearisation = 0, defect = 0;
};

}  // namespace

std::vector<double> RemainderOffsets(const std::vector<RemainderBound>& remainder) {
  std::vector<double> d;
  for (const RemainderBound& rb : remainder) d.push_back(rb.offset());
  return d;
}

double EulerQuadraticBound(const Mat3& J) {
  const Eigen::Vector3d lam = Eigen::SelfAdjointEigenSolver<Mat3>(J).eigenvalues();
  return (lam.maxCoeff() - lam.minCoeff()) / (2.0 * lam.minCoeff());
}

InertiaSet InertiaSetOf(const Scenario& s) {
  const Mat3& J0 = s.ego.inertia_kg_m2;
  const Eigen::SelfAdjointEigenSolver<Mat3> es(J0);
  const double f = s.uncertainty.inertia_fraction;
  InertiaSet i;
  i.lmin = es.eigenvalues().minCoeff();
  i.lmax = es.eigenvalues().maxCoeff();
  i.fraction = f;
  i.sqrt_J = es.operatorSqrt();
  i.delta = f * i.lmax;                          // ΔJ = J̄^½ Δ̂ J̄^½, ‖Δ̂‖ ≤ f: ‖ΔJ‖₂ ≤ f λmax
  i.ell = (1.0 - f) * i.lmin;                    // J ⪰ (1 − f)J̄: λmin(J) ≥ ℓ, ‖J⁻¹‖ ≤ 1/ℓ
  i.inv_diff = f / ((1.0 - f) * i.lmin);         // ‖J⁻¹ − J̄⁻¹‖ = ‖J̄^-½ (I + Δ̂)⁻¹Δ̂ J̄^-½‖
  i.relative_gain = std::sqrt(i.lmax / i.lmin) * f / (1.0 - f);  // ‖J⁻¹ΔJ‖ = ‖J̄^-½ (I + Δ̂)⁻¹Δ̂ J̄^½‖
  return i;
}

double InputGainFraction(const Scenario& s) {
  const InertiaSet i = InertiaSetOf(s);
  // E_ω = J⁻¹(S J̄ − ΔJ): ‖J⁻¹ΔJ‖ ≤ √(λmax/λmin) f/(1 − f), ‖J⁻¹ S J̄‖ ≤ s̄ λmax/ℓ.
  return i.relative_gain + s.uncertainty.actuator_scale * i.lmax / i.ell;
}

DisturbanceBound BoundedDisturbance(const Scenario& s, double omega_bound_rad_s, double u_nom_Nm, double range_max_m) {
  const UncertaintyConfig& u = s.uncertainty;
  const InertiaSet i = InertiaSetOf(s);
  DisturbanceBound d;
  // (J⁻¹ − J̄⁻¹)ū, on the nominal torque.
  d.inertia_torque = i.inv_diff * u_nom_Nm;
  // J⁻¹(ω × Jω) − J̄⁻¹(ω × J̄ω) = J⁻¹(ω × ΔJω) + (J⁻¹ − J̄⁻¹)(ω × J̄ω), and
  // ‖ω × J̄ω‖ = ‖ω × (J̄ − cI)ω‖ ≤ (λmax − λmin)/2 ‖ω‖² (c the mid-moment).
  const double w2 = omega_bound_rad_s * omega_bound_rad_s;
  d.inertia_gyro = w2 * (i.delta / i.ell + i.inv_diff * 0.5 * (i.lmax - i.lmin));
  d.actuator = (u.actuator_scale * u_nom_Nm + std::sqrt(3.0) * u.actuator_bias_Nm) / i.ell;
  if (u.gravity_gradient) {
    // τ_gg = 3μ/R³ r̂ × Jr̂, ‖r̂ × Jr̂‖ ≤ (λmax(J) − λmin(J))/2 ≤ ((1 + f)λmax − (1 − f)λmin)/2.
    const double R = s.orbit.SemiMajorAxis() - range_max_m;
    const double spread = 0.5 * (i.lmax - i.lmin) + 0.5 * i.fraction * (i.lmax + i.lmin);
    d.gravity_gradient = 3.0 * s.orbit.mu_m3_s2 / (R * R * R) * spread / i.ell;
  }
  d.residual = u.torque_residual_Nm / i.ell;
  return d;
}

std::vector<RemainderBound> RigorousRemainderBound(const FunnelProblem& p, const std::vector<Mat6>& bound, double mu) {
  static const Eigen::MatrixXd kCubic = BernsteinFromValues(3);    // x̄ on a row segment
  static const Eigen::MatrixXd kSextic = BernsteinFromValues(6);   // A(x̄(t)): bilinear in (σ̄, ω̄), quadratic in σ̄
  static const Eigen::MatrixXd kNonic = BernsteinFromValues(9);    // f(x̄(t), ū(t)): cubic in x̄
  const guidance::NominalInterpolator& nom = p.nominal();
  const dynamics::RigidBody& body = p.body();
  const Mat6& D = p.D();
  const Mat6 Dinv = D.inverse();
  const double sigma_s = 1.0 / D(0, 0), omega_s = 1.0 / D(3, 3);
  const double c_J = EulerQuadraticBound(body.J());
  // Paper channel: ‖E⁺g̃‖ ≤ ‖E⁺‖‖g̃‖ and ‖Fη̃‖ ≥ σmin(F)‖η̃‖.
  const Eigen::VectorXd sv_E = Eigen::JacobiSVD<MatX>(p.E()).singularValues();
  const Eigen::VectorXd sv_F = Eigen::JacobiSVD<MatX>(p.F()).singularValues();
  const double channel_factor = (1.0 / sv_E.minCoeff()) / sv_F.minCoeff();
  const std::vector<double>& rows = nom.row_times();

  const int m = p.num_nodes() - 1;
  std::vector<RemainderBound> out(m);
  for (int j = 0; j < m; ++j) {
    const double tj = p.nodes()[j].t, tj1 = p.nodes()[j + 1].t;
    const Mat6& A0 = p.nodes()[j].A;
    const Mat6& A1 = p.nodes()[j + 1].A;
    auto A_foh = [&](double t) {
      const double sg = std::clamp((t - tj) / (tj1 - tj), 0.0, 1.0);
      return FirstOrderHold(Mat6(A0), Mat6(A1), sg);
    };
    RemainderBound& rb = out[j];
    for (const int k : {j, j + 1}) {
      const Mat6& B = bound[k];
      rb.rho_sigma = std::max(rb.rho_sigma, std::sqrt(LambdaMax(Mat3(B.topLeftCorner<3, 3>()))));
      rb.rho_omega = std::max(rb.rho_omega, std::sqrt(LambdaMax(Mat3(B.bottomRightCorner<3, 3>()))));
    }
    // The box ã ≤ ρ_σ, b̃ ≤ ρ_ω contains the (ã, b̃) = (|η̃_σ|, |η̃_ω|) of every point of E_bound(t)
    // (λmax of a principal block is convex, so the FOH bound's is at most the nodes' larger one).
    // On that box each term's ratio to ‖η̃‖ = √(ã² + b̃²) is monotone in ã and b̃, so its supremum
    // is at a corner: ã²/‖η̃‖ ≤ ρ_σ, b̃²/‖η̃‖ ≤ ρ_ω, ã b̃/‖η̃‖ ≤ ρ_σρ_ω/ρ, ã² b̃/‖η̃‖ ≤ ρ_σ²ρ_ω/ρ.
    const double rs = rb.rho_sigma, ro = rb.rho_omega, rho = std::hypot(rs, ro);
    const double corner_ab = rho > 0 ? rs * ro / rho : 0.0, corner_aab = rho > 0 ? rs * rs * ro / rho : 0.0;

    std::vector<double> cuts = {tj};
    for (double r : rows)
      if (r > tj && r < tj1) cuts.push_back(r);
    cuts.push_back(tj1);
    double worst = 0.0;
    for (size_t q = 0; q + 1 < cuts.size(); ++q) {
      const double a = cuts[q], b = cuts[q + 1];
      if (!(b > a)) continue;
      auto at = [&](int i, int n) { return a + (b - a) * static_cast<double>(i) / n; };
      Eigen::MatrixXd xs(4, 6);
      for (int i = 0; i <= 3; ++i) xs.row(i) = nom.State(at(i, 3)).transpose();
      const Eigen::MatrixXd xc = kCubic * xs;  // Bernstein control points of x̄ on [a, b]
      PieceBound pb;
      for (int i = 0; i <= 3; ++i) {
        pb.sigma_nom = std::max(pb.sigma_nom, xc.row(i).head<3>().norm());
        pb.omega_nom = std::max(pb.omega_nom, xc.row(i).tail<3>().norm());
      }
      Eigen::MatrixXd dA(7, 36);
      for (int i = 0; i <= 6; ++i) {
        const double t = at(i, 6);
        const Mat6 M = D * body.StateJacobian(nom.State(t)) * Dinv - A_foh(t);
        dA.row(i) = Eigen::Map<const Eigen::RowVectorXd>(M.data(), 36);
      }
      const Eigen::VectorXd dA_abs = ColumnBounds(kSextic, dA);
      // |M_ik| ≤ N_ik entrywise ⇒ ‖M‖₂ ≤ ‖N‖₂ (‖Mx‖ ≤ ‖N|x|‖).
      const Mat6 N = Eigen::Map<const Mat6>(dA_abs.data());
      pb.linearisation = Eigen::JacobiSVD<Mat6>(N).singularValues()(0);
      Eigen::MatrixXd d(10, 6);
      for (int i = 0; i <= 9; ++i) {
        const double t = at(i, 9);
        const Vec6 x = nom.State(t);
        d.row(i) = (D * (nom.StateRate(t) - body.AttitudeRhs(x, nom.Torque(t)))).transpose();
      }
      pb.defect = ColumnBounds(kNonic, d).norm();

      // Taylor terms in scaled coordinates (docs/theory.md § Rigorous γ), ã = |η̃_σ|, b̃ = |η̃_ω|:
      //   ‖g̃_σ‖ ≤ ¼[W σ_s ã² + 2(1+S) ω_s ã b̃ + σ_s ω_s ã² b̃],  ‖g̃_ω‖ ≤ c_J ω_s b̃².
      const double S = pb.sigma_nom, W = pb.omega_nom;
      const double higher_sigma =
          0.25 * (W * sigma_s * rs + 2.0 * (1.0 + S) * omega_s * corner_ab + sigma_s * omega_s * corner_aab);
      const double higher_omega = c_J * omega_s * ro;
      const double higher = higher_sigma + higher_omega;
      rb.higher_order_sigma = std::max(rb.higher_order_sigma, higher_sigma);
      rb.higher_order_omega = std::max(rb.higher_order_omega, higher_omega);
      rb.sigma_nom_max = std::max(rb.sigma_nom_max, S);
      rb.omega_nom_max = std::max(rb.omega_nom_max, W);
      rb.linearisation = std::max(rb.linearisation, pb.linearisation);
      rb.higher_order = std::max(rb.higher_order, higher);
      rb.defect = std::max(rb.defect, pb.defect);
      worst = std::max(worst, pb.linearisation + higher);
    }
    // The real world's offset (docs/theory.md § The real world in the proof) on E_bound: body rates
    // up to sup|ω̄| + ω_s ρ_ω, the interval's nominal torque; only the ω rows, scaled by 1/ω_s.
    rb.disturbance = BoundedDisturbance(p.scenario(), rb.omega_nom_max + omega_s * ro, nom.MaxAbsTorque(tj, tj1).norm(),
                                        p.max_range_m()).total() / omega_s * (1.0 + kRoundoffInflation);
    // Outside the μ-region ‖d̃‖ ≤ (‖d̃‖/√μ)‖η̃‖, so the defect joins the direct channel's ratio
    // (formulation "paper"); μ ≤ 0 (formulation "iss"): the defect is its own offset d̄ of the
    // Q-problem (docs/theory.md § Bounded-disturbance form) and γ bounds ‖g̃‖/‖η̃‖ alone.
    rb.gamma_direct = (worst + (mu > 0.0 ? rb.offset() / std::sqrt(mu) : 0.0)) * (1.0 + kRoundoffInflation);
    rb.gamma = rb.gamma_direct * (p.channel() == NonlinearityChannel::kDirect ? 1.0 : channel_factor);
  }
  return out;
}

std::vector<double> RigorousGamma(const FunnelProblem& p, const std::vector<Mat6>& bound, double mu) {
  std::vector<double> g;
  for (const RemainderBound& rb : RigorousRemainderBound(p, bound, mu)) g.push_back(rb.gamma);
  return g;
}

}  // namespace rcvs::funnel
