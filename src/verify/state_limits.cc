// The rate limit and the field of view on the funnel E_Q(t) itself (docs/verify.md § State
// limits on E_Q(t)): the synthesis keeps Q ⪯ Q_max at the nodes and Q_max inside the limits'
// half-spaces (docs/theory.md § Feasibility); these conditions check the limits themselves: the
// rate and the field of view for every t by the bounds of docs/theory.md § State limits for
// every t, and the true (nonlinear) field of view by sampling on the dense grid besides.
#include <algorithm>
#include <cmath>

#include "camera/fov.h"
#include "core/eigenvalues.h"
#include "dynamics/mrp.h"
#include "funnel/qmax.h"
#include "funnel/terminal_bound.h"
#include "guidance/pointing.h"
#include "verify/verify.h"
#include "core/interp.h"

namespace rcvs::verify {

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

// Q(t) of the first-order hold on interval j (scaled).
Mat6 HoldAt(const funnel::FunnelProblem& p, const std::vector<Mat6>& Q, int j, double t) {
  const double t0 = p.nodes()[j].t, t1 = p.nodes()[j + 1].t;
  const double sg = std::clamp((t - t0) / (t1 - t0), 0.0, 1.0);
  return FirstOrderHold(Q[j], Q[j + 1], sg);
}

}  // namespace

std::vector<FovSegmentBound> FieldOfViewBounds(const funnel::FunnelProblem& p, const std::vector<Mat6>& Q) {
  const Scenario& s = p.scenario();
  const double ss = s.scaling.sigma_scale;
  const guidance::PointingGuidance guidance(s);
  const dynamics::HcwPassiveOrbit& hcw = guidance.orbit();
  // |r'_H| ≤ n √(4ρx² + ρz²) for every t: ẋ = nρx cos, ẏ = −2nρx sin (ρx²(cos² + 4 sin²) ≤ 4ρx²), ż = nρz cos.
  const double v_max = hcw.n * std::sqrt(4.0 * hcw.rho_x * hcw.rho_x + hcw.rho_z * hcw.rho_z);
  const double n_hill = s.orbit.MeanMotion();  // the Hill frame turns about a fixed axis at n
  Mat3 Pp = Mat3::Zero();
  Pp(1, 1) = Pp(2, 2) = 1.0;  // off-boresight body axes
  const std::vector<double>& rows = p.nominal().row_times();
  std::vector<FovSegmentBound> out;
  const int m = p.num_nodes() - 1;
  for (int j = 0; j < m; ++j) {
    const double tj = p.nodes()[j].t, tj1 = p.nodes()[j + 1].t;
    for (const size_t k : p.nominal().SegmentsOverlapping(tj, tj1)) {
      const double ta = std::max(rows[k], tj), tb = std::min(rows[k + 1], tj1), h = rows[k + 1] - rows[k];
      const Eigen::Matrix<double, 6, 4> C = p.nominal().SegmentControlPoints(k);
      const Vec3 P0 = C.col(0).head<3>();
      double d0 = 0.0, d3 = 0.0, S = 0.0, perp = 0.0;
      for (int c = 0; c < 4; ++c) {
        const Vec3 Pc = C.col(c).head<3>();
        d0 = std::max(d0, (Pc - P0).norm());
        d3 = std::max(d3, (Pc - C.col(3).head<3>()).norm());
        S = std::max(S, Pc.norm());
        perp = std::max(perp, (Pp * Pc).norm());
      }
      // The nominal's angle off the boresight, from either end row e: the boresight turns by at
      // most 4|σ̄(t) − σ̄_e| (geodesic of the straight MRP path), the line of sight by at most
      // n h (the Hill frame) + asin(v_max h / |r(t_e)|) (the relative position).
      double nominal = INFINITY;
      for (int e = 0; e < 2; ++e) {
        const double te = rows[k + e];
        const Vec3 sigma_e = C.col(3 * e).head<3>();
        const double r_e = hcw.Position(te).norm();
        const double los = n_hill * h + (v_max * h < r_e ? std::asin(v_max * h / r_e) : M_PI);
        nominal = std::min(nominal, guidance.PointingErrorDeg(sigma_e, te) * kDegToRad + 4.0 * (e == 0 ? d0 : d3) + los);
      }
      // The funnel's share (docs/theory.md § Certified terminal pointing bound at every t of the
      // piece): Q(t) lies between its values at ta and tb, λmax and the support functions are
      // convex in Q, and B(σ̄(t)) is within (2 + 6S)|σ̄(t) − P0| of B(P0).
      const Mat3 Qa = ss * ss * HoldAt(p, Q, j, ta).topLeftCorner<3, 3>();
      const Mat3 Qb = ss * ss * HoldAt(p, Q, j, tb).topLeftCorner<3, 3>();
      const double rho = std::sqrt(std::max({SymmetricLambdaMax(Qa), SymmetricLambdaMax(Qb), 0.0}));
      const Mat3 W = Pp * dynamics::MrpBMatrix(P0).transpose();
      const double c1_ref = std::sqrt(std::max({SymmetricLambdaMax(W * Qa * W.transpose()), SymmetricLambdaMax(W * Qb * W.transpose()), 0.0}));
      const double c1 = c1_ref + (2.0 + 6.0 * S) * d0 * rho;
      const double deviation = funnel::PointingDeviationBound(c1, rho, std::max(0.0, P0.norm() - d0 - rho), perp);
      out.push_back({ta, tb, nominal * kRadToDeg, deviation * kRadToDeg});
    }
  }
  return out;
}

std::vector<ConditionCheck> StateLimitChecks(const funnel::FunnelProblem& p, const funnel::QProblemSolution& sol, int ppi) {
  const Scenario& s = p.scenario();
  const double wmax = s.constraints.omega_max_rad_s, ws = s.scaling.omega_scale_rad_s, ss = s.scaling.sigma_scale;
  ConditionCheck rate{kRateLimitCondition}, fov{kFieldOfViewCondition};
  rate.worst = fov.worst = INFINITY;
  rate.tolerance = 1e-6;  // relative to ω_max; the node half-spaces hold to the solver's accuracy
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
        const double margin = 1.0 - peak / wmax;
        if (margin < rate.worst) {
          rate.worst = margin;
          rate.t_worst = ta;
        }
      }
    }
  }
  // Field of view for every t: the cone about the boresight inside the constraint, against the
  // bound on the angle off the boresight over each piece (FieldOfViewBounds).
  ConditionCheck fov_proved{kFieldOfViewProvedCondition};
  fov_proved.worst = INFINITY;
  fov_proved.tolerance = 0.0;
  // A cone gives away the corners of the image: a funnel can lie inside the field of view and
  // outside the cone.  Its failure is reported and leaves the field of view to the sampled check.
  fov_proved.required = false;
  const double cone = camera::FovConeHalfAngleDeg(s.camera, s.constraints.fov_margin_deg);
  for (const FovSegmentBound& b : FieldOfViewBounds(p, sol.Q)) {
    if (cone - b.bound_deg() < fov_proved.worst) {
      fov_proved.worst = cone - b.bound_deg();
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
