// The rate limit and the field of view on the funnel E_Q(t) itself (docs/verify.md § State
// limits on E_Q(t)): the synthesis keeps Q ⪯ Q_max at the nodes and Q_max inside the limits'
// half-spaces (docs/theory.md § Feasibility); these conditions check the limits themselves, the
// rate in closed form and the true (nonlinear) field of view by sampling, on the dense grid.
#include <algorithm>
#include <cmath>

#include "funnel/qmax.h"
#include "guidance/pointing.h"
#include "verify/verify.h"

namespace rcvs {

namespace {

// Unit vectors spread over S² (Fibonacci lattice): deterministic, so the check is reproducible.
std::vector<Vec3> SphereDirections(int n) {
  std::vector<Vec3> out;
  const double golden = M_PI * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < n; ++i) {
    const double z = 1.0 - 2.0 * (i + 0.5) / n, r = std::sqrt(1.0 - z * z);
    out.emplace_back(r * std::cos(golden * i), r * std::sin(golden * i), z);
  }
  return out;
}

}  // namespace

std::vector<ConditionCheck> StateLimitChecks(const FunnelProblem& p, const QProblemSolution& sol, int ppi) {
  const Scenario& s = p.scenario();
  const double wmax = s.constraints.omega_max_rad_s, ws = s.scaling.omega_scale_rad_s, ss = s.scaling.sigma_scale;
  ConditionCheck rate{kRateLimitCondition}, fov{kFieldOfViewCondition};
  rate.worst = fov.worst = INFINITY;
  rate.tolerance = 1e-6;  // relative to ω_max; the node half-spaces hold to the solver's accuracy
  fov.tolerance = 0.0;    // a sampled statement: any sampled point outside fails it
  const PointingGuidance guidance(s);
  const std::vector<Vec3> dirs = SphereDirections(96);
  const int m = p.num_nodes() - 1;
  for (int j = 0; j < m; ++j) {
    const double t0 = p.nodes()[j].t, t1 = p.nodes()[j + 1].t;
    for (int i = 0; i <= ppi; ++i) {
      const double sg = static_cast<double>(i) / ppi;
      const double t = t0 + sg * (t1 - t0);
      const Mat6 Q = (1 - sg) * sol.Q[j] + sg * sol.Q[j + 1];
      const Vec6 xbar = p.nominal().State(t);
      // max over E_Q(t) of |ω̄ᵢ(t) + η_ω,i| = |ω̄ᵢ(t)| + ω_s √Q̃_ωω,ii(t) (support function of an ellipsoid).
      for (int a = 0; a < 3; ++a) {
        const double peak = std::abs(xbar[3 + a]) + ws * std::sqrt(std::max(Q(3 + a, 3 + a), 0.0));
        const double margin = 1.0 - peak / wmax;
        if (margin < rate.worst) {
          rate.worst = margin;
          rate.t_worst = t;
        }
      }
      // Field of view: the constraint depends on σ only, so on the σ-projection E_{Q̃_σσ(t)};
      // boundary points σ̄ + σ_s L v, |v| = 1, L Lᵀ = Q̃_σσ: a spread of directions, the extreme
      // points of the linearised facets, then a few steps of ascent on the sphere from the worst.
      const Mat3 Qs = Q.topLeftCorner<3, 3>();
      const Mat3 L = Eigen::LLT<Mat3>(Qs).matrixL();
      const Vec3 l_N = guidance.LineOfSightN(t);
      const Vec3 sigma_nom = xbar.head<3>();
      auto value = [&](const Vec3& v) { return FovConstraintAlong(s, sigma_nom + ss * (L * v.normalized()), l_N); };
      std::vector<Vec3> starts = dirs;
      const Eigen::Matrix<double, 2, 3> J = ImagePlaneJacobian(sigma_nom, l_N);
      for (int r = 0; r < 2; ++r)
        for (const double sign : {1.0, -1.0}) starts.push_back(sign * L.transpose() * J.row(r).transpose());
      Vec3 best_v = starts.front();
      double best = -INFINITY;
      for (const Vec3& v : starts) {
        if (v.norm() < 1e-300) continue;
        const double f = value(v);
        if (f > best) {
          best = f;
          best_v = v.normalized();
        }
      }
      double step = 0.1;
      for (int it = 0; it < 20 && step > 1e-6; ++it) {
        // Central-difference gradient on the tangent plane, then a step along it (halved on failure).
        Vec3 g = Vec3::Zero();
        const double h = 1e-5;
        for (int c = 0; c < 3; ++c) {
          Vec3 e = Vec3::Zero();
          e[c] = h;
          g[c] = (value(best_v + e) - value(best_v - e)) / (2 * h);
        }
        g -= g.dot(best_v) * best_v;
        if (g.norm() < 1e-300) break;
        const Vec3 trial = (best_v + step * g.normalized()).normalized();
        const double f = value(trial);
        if (f > best) {
          best = f;
          best_v = trial;
          step *= 1.5;
        } else {
          step *= 0.5;
        }
      }
      if (-best < fov.worst) {
        fov.worst = -best;
        fov.t_worst = t;
      }
    }
  }
  return {rate, fov};
}

}  // namespace rcvs
