// The rate limit and the field of view on the funnel E_Q(t) itself (docs/verify.md § State
// limits on E_Q(t)): the synthesis keeps Q ⪯ Q_max at the nodes and Q_max inside the limits'
// half-spaces (docs/theory.md § Feasibility); these conditions check the limits themselves: the
// rate and the field of view for every t by the bounds of docs/theory.md § State limits for
// every t, and the true (nonlinear) field of view by sampling on the dense grid besides.
#include <algorithm>
#include <cmath>

#include "camera/fov.h"
#include "core/eigenvalues.h"
#include "funnel/fov_border.h"
#include "funnel/qmax.h"
#include "guidance/pointing.h"
#include "verify/verify.h"
#include "core/interp.h"

namespace rcvs::verify {

namespace {

constexpr double kRateRoundingPad = 1e-12;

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

// Q(t) of the first-order hold on interval j (scaled).
Mat6 HoldAt(const funnel::FunnelProblem& p, const std::vector<Mat6>& Q, int j, double t) {
  const double t0 = p.nodes()[j].t, t1 = p.nodes()[j + 1].t;
  const double sg = std::clamp((t - t0) / (t1 - t0), 0.0, 1.0);
  return FirstOrderHold(Q[j], Q[j + 1], sg);
}

}  // namespace

double FovBorderBound::margin_deg() const { return std::asin(std::clamp(margin(), -1.0, 1.0)) * kRadToDeg; }

std::vector<FovBorderBound> FieldOfViewBorderBounds(const funnel::FunnelProblem& p, const std::vector<Mat6>& Q) {
  const Scenario& s = p.scenario();
  const double ss = s.scaling.sigma_scale;
  const camera::FovBorder border = camera::FovBorderPlanes(s.camera, s.constraints.fov_margin_deg);
  const guidance::PointingGuidance guidance(s);
  const std::vector<double>& rows = p.nominal().row_times();
  std::vector<FovBorderBound> out;
  const int m = p.num_nodes() - 1;
  for (int j = 0; j < m; ++j) {
    const double tj = p.nodes()[j].t, tj1 = p.nodes()[j + 1].t;
    for (const size_t k : p.nominal().SegmentsOverlapping(tj, tj1)) {
      const double ta = std::max(rows[k], tj), tb = std::min(rows[k + 1], tj1);
      const funnel::FovSegment seg = funnel::FovSegmentAt(p, guidance, k);
      // Q(t) lies between its values at ta and tb: λmax and the support functions, convex in Q,
      // are at most their larger value there (docs/theory.md § State limits for every t, (ii)).
      const Mat3 Qa = ss * ss * HoldAt(p, Q, j, ta).topLeftCorner<3, 3>();
      const Mat3 Qb = ss * ss * HoldAt(p, Q, j, tb).topLeftCorner<3, 3>();
      const double rho = std::sqrt(std::max({SymmetricLambdaMax(Qa), SymmetricLambdaMax(Qb), 0.0}));
      for (int plane = 0; plane < 4; ++plane) {
        const Vec3& n = border.normal[plane];
        const Vec3 g = funnel::FovBorderGradient(seg, n);
        const double c = std::sqrt(std::max({g.dot(Qa * g), g.dot(Qb * g), 0.0}));
        FovBorderBound b;
        b.t_a = ta;
        b.t_b = tb;
        b.plane = plane;
        b.nominal = n.dot(seg.t_nom_C) - seg.turn;
        b.deviation = b.nominal - funnel::FovBorderMargin(seg, n, c, rho);
        out.push_back(b);
      }
    }
  }
  return out;
}

std::vector<ConditionCheck> StateLimitChecks(const funnel::FunnelProblem& p, const funnel::QProblemSolution& sol, int ppi) {
  const Scenario& s = p.scenario();
  const double wmax = s.constraints.omega_max_rad_s, ws = s.scaling.omega_scale_rad_s, ss = s.scaling.sigma_scale;
  ConditionCheck rate{kRateLimitCondition}, fov{kFieldOfViewCondition};
  rate.worst = fov.worst = INFINITY;
  rate.tolerance = 0.0;  // the rounding is inside the margin; Q_max's half-spaces are shrunk by 1e-5
  fov.tolerance = 0.0;    // a sampled statement: any sampled point outside fails it
  const guidance::PointingGuidance guidance(s);
  const std::vector<Vec3> dirs = SphereDirections(96);
  const int m = p.num_nodes() - 1;
  // Rate limit for every t: on each row segment's piece [ta, tb] of an interval, |ω̄ᵢ(t)| is at
  // most the largest |control point| of its cubic (convex hull), and Q̃_ωω,ii(t) at most its
  // value at ta or tb (affine in t); max over E_Q(t) of |ω̄ᵢ(t) + η_ω,i| is |ω̄ᵢ(t)| + ω_s √Q̃_ωω,ii(t)
  // (the support function of an ellipsoid).
  const std::vector<double>& rows = p.nominal().row_times();
  for (int j = 0; j < m; ++j) {
    const double t0 = p.nodes()[j].t, t1 = p.nodes()[j + 1].t;
    for (const size_t k : p.nominal().SegmentsOverlapping(t0, t1)) {
      const double ta = std::max(rows[k], t0), tb = std::min(rows[k + 1], t1);
      const Eigen::Matrix<double, 6, 4> C = p.nominal().SegmentControlPoints(k);
      const Mat6 Qa = HoldAt(p, sol.Q, j, ta), Qb = HoldAt(p, sol.Q, j, tb);
      for (int a = 0; a < 3; ++a) {
        const double peak = C.row(3 + a).cwiseAbs().maxCoeff() +
                            ws * std::sqrt(std::max({Qa(3 + a, 3 + a), Qb(3 + a, 3 + a), 0.0}));
        // Its fewer than 10 operations on terms below 2 round by less than 1e-15: 1e-12 covers it.
        const double margin = 1.0 - peak / wmax - kRateRoundingPad;
        if (margin < rate.worst) {
          rate.worst = margin;
          rate.t_worst = ta;
        }
      }
    }
  }
  // Field of view for every t: each border plane against Lemma B1's bound over each piece
  // (FieldOfViewBorderBounds); required.
  ConditionCheck fov_proved{kFieldOfViewProvedCondition};
  fov_proved.worst = INFINITY;
  fov_proved.tolerance = 0.0;  // the rounding is inside the margin (kFovBorderRoundingPad)
  for (const FovBorderBound& b : FieldOfViewBorderBounds(p, sol.Q)) {
    if (b.margin_deg() < fov_proved.worst) {
      fov_proved.worst = b.margin_deg();
      fov_proved.t_worst = b.t_a;
    }
  }
  for (int j = 0; j < m; ++j) {
    const double t0 = p.nodes()[j].t, t1 = p.nodes()[j + 1].t;
    for (int i = 0; i <= ppi; ++i) {
      const double sg = static_cast<double>(i) / ppi;
      const double t = t0 + sg * (t1 - t0);
      const Mat6 Q = FirstOrderHold(sol.Q[j], sol.Q[j + 1], sg);
      const Vec6 xbar = p.nominal().State(t);
      // Field of view: the constraint depends on σ only, so on the σ-projection E_{Q̃_σσ(t)};
      // boundary points σ̄ + σ_s L v, |v| = 1, L Lᵀ = Q̃_σσ: a spread of directions, the extreme
      // points of the linearised facets, then a few steps of ascent on the sphere from the worst.
      const Mat3 Qs = Q.topLeftCorner<3, 3>();
      const Mat3 L = Eigen::LLT<Mat3>(Qs).matrixL();
      const Vec3 l_N = guidance.LineOfSightN(t);
      const Vec3 sigma_nom = xbar.head<3>();
      auto value = [&](const Vec3& v) { return funnel::FovConstraintAlong(s, sigma_nom + ss * (L * v.normalized()), l_N); };
      std::vector<Vec3> starts = dirs;
      const Eigen::Matrix<double, 2, 3> J = funnel::ImagePlaneJacobian(sigma_nom, l_N);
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
  return {rate, fov_proved, fov};
}

}  // namespace rcvs::verify
