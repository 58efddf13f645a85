#include "funnel/qmax.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <random>

#include "camera/fov.h"
#include "core/error.h"
#include "core/io.h"
#include "core/seeds.h"
#include "dynamics/mrp.h"
#include "funnel/mproblem.h"
#include "guidance/pointing.h"

namespace rcvs::funnel {

// Image-plane coordinates of the target and their Jacobian with respect to σ.
Eigen::Vector2d ImagePlane(const Vec3& sigma_BN, const Vec3& l_N) {
  const Vec3 t = dynamics::MrpToDcm(sigma_BN) * l_N;
  return Eigen::Vector2d(t.y() / t.x(), t.z() / t.x());
}
Eigen::Matrix<double, 2, 3> ImagePlaneJacobian(const Vec3& sigma, const Vec3& l_N) {
  // δt_B = [t_B×] δθ with δθ = 4 B(σ)ᵀ δσ / (1 + σ²)²   (dC = −[δθ×]C, σ̇ = ¼Bω, B⁻¹ = Bᵀ/(1+σ²)²).
  const Vec3 t = dynamics::MrpToDcm(sigma) * l_N;
  const double d = 1.0 + sigma.squaredNorm();
  const Mat3 dt = Skew(t) * 4.0 * dynamics::MrpBMatrix(sigma).transpose() / (d * d);
  Eigen::Matrix<double, 2, 3> J;
  J.row(0) = (dt.row(1) * t.x() - t.y() * dt.row(0)) / (t.x() * t.x());
  J.row(1) = (dt.row(2) * t.x() - t.z() * dt.row(0)) / (t.x() * t.x());
  return J;
}

double FovConstraint(const Scenario& s, const Vec3& sigma_BN, double t) {
  return FovConstraintAlong(s, sigma_BN, guidance::PointingGuidance(s).LineOfSightN(t));
}

double FovConstraintAlong(const Scenario& s, const Vec3& sigma_BN, const Vec3& l_N) {
  return camera::FovConstraint(s.camera, s.constraints.fov_margin_deg, dynamics::MrpToDcm(sigma_BN) * l_N);
}

std::pair<double, double> NodeWindow(const FunnelProblem& prob, int k) {
  const auto& nodes = prob.nodes();
  return {nodes[std::max(k - 1, 0)].t, nodes[std::min(k + 1, prob.num_nodes() - 1)].t};
}

Vec3 PeakNominalTorque(const FunnelProblem& prob, int k) {
  const auto [t_a, t_b] = NodeWindow(prob, k);
  return prob.nominal().MaxAbsTorque(t_a, t_b);
}

std::vector<Halfspace> LinearizedStateConstraints(const FunnelProblem& prob, int k) {
  const Scenario& s = prob.scenario();
  const FunnelNode& node = prob.nodes()[k];
  const auto [t_a, t_b] = NodeWindow(prob, k);
  std::vector<Halfspace> hs;
  // Rate limits for every t of the window: ω̄ᵢ(t) ≤ hi_i and ≥ lo_i there (Bernstein bound of the
  // interpolant), so ω_s δω̃ᵢ ≤ ω_max − hi_i implies ω̄ᵢ(t) + δωᵢ ≤ ω_max at every such t.
  Vec6 x_lo, x_hi;
  prob.nominal().StateBounds(t_a, t_b, &x_lo, &x_hi);
  const double ws = s.scaling.omega_scale_rad_s, wmax = s.constraints.omega_max_rad_s;
  for (int i = 0; i < 3; ++i) {
    Halfspace up, lo;
    up.a[3 + i] = ws;  // ω̄ᵢ(t) + ω_s δω̃ᵢ ≤ ω_max
    up.b = wmax - x_hi[3 + i];
    up.name = "rate limit +omega_" + std::to_string(i + 1);
    lo.a[3 + i] = -ws;
    lo.b = wmax + x_lo[3 + i];
    lo.name = "rate limit -omega_" + std::to_string(i + 1);
    hs.push_back(up);
    hs.push_back(lo);
  }
  // Field of view: the facets linearised at every nominal row of the window (and at the node),
  // so that a Q(t) on the FOH between two nodes that both satisfy them satisfies the facets of
  // each row between them (aᵀQa is affine in the FOH weight).
  std::vector<double> times;
  for (const double t : prob.nominal().row_times())
    if (t >= t_a - 1e-9 && t <= t_b + 1e-9) times.push_back(t);
  bool node_is_row = false;
  for (const double t : times) node_is_row = node_is_row || std::abs(t - node.t) <= 1e-9;
  if (!node_is_row) {
    times.push_back(node.t);
    std::sort(times.begin(), times.end());
  }
  const guidance::PointingGuidance g(s);
  const auto lim = camera::FovGnomonicLimits(s.camera, s.constraints.fov_margin_deg);
  const char* names[2] = {"y", "z"};
  for (const double t : times) {
    const Vec3 l_N = g.LineOfSightN(t);
    const Vec3 sigma = prob.nominal().State(t).head<3>();
    const Eigen::Vector2d u = ImagePlane(sigma, l_N);
    const Eigen::Matrix<double, 2, 3> J = ImagePlaneJacobian(sigma, l_N) * s.scaling.sigma_scale;
    for (int i = 0; i < 2; ++i) {
      for (double sign : {1.0, -1.0}) {
        Halfspace h;
        h.a.head<3>() = sign * J.row(i).transpose();
        h.b = lim[i][sign > 0 ? 0 : 1] - sign * u[i];
        h.name = std::string("field of view ") + (sign > 0 ? "+" : "-") + names[i] + " at t = " + FormatShort(t) + " s";
        h.t = t;
        hs.push_back(h);
      }
    }
  }
  return hs;
}

Mat6 MaxVolumeEllipsoid(const std::vector<Halfspace>& hs, double r, const sdp::SolverBackend& backend,
                        const sdp::SolverOptions& options, const std::string& what) {
  sdp::Program prog;
  const auto Q = prog.NewSymmetricVariable(6, "Q");
  const sdp::AffineMatrix Qm(Q);
  prog.AddLmi(sdp::AffineMatrix(Mat6(r * r * Mat6::Identity())) - Qm, what + ": inside the safe-set ball");
  for (const auto& h : hs) {
    if (!(h.b > 0.0)) {
      throw RunError(what + ": the nominal violates the " + h.name + " constraint (margin " + FormatFull(h.b) + ")");
    }
    sdp::AffineExpr aQa = h.b * h.b;
    for (int i = 0; i < 6; ++i)
      for (int j = 0; j < 6; ++j)
        if (h.a[i] != 0.0 && h.a[j] != 0.0) aQa -= h.a[i] * h.a[j] * Qm(i, j);
    prog.AddLinearInequality(aQa, what + ": " + h.name);
  }
  prog.AddMaximizeLogDet(Qm, "logdet");
  const sdp::SolveResult res = backend.Solve(prog, options);
  if (!res.HasSolution()) throw RunError(what + ": maximum-volume ellipsoid SDP failed: " + res.message);
  Mat6 out = res.GetSolution(Q);
  return 0.5 * (out + out.transpose());
}

std::vector<NodeBounds> ComputeNodeBounds(const FunnelProblem& prob, const sdp::SolverBackend& backend,
                                          const sdp::SolverOptions& options) {
  const Scenario& s = prob.scenario();
  const double r = s.scaling.safe_set_radius;
  std::vector<NodeBounds> out;
  std::mt19937_64 rng(StageSeed(s.seeds.base, "synthesize.qmax"));
  const guidance::PointingGuidance guidance(s);
  for (int k = 0; k < prob.num_nodes(); ++k) {
    const FunnelNode& node = prob.nodes()[k];
    const std::string what = "Q_max at node " + std::to_string(k) + " (t = " + FormatFull(node.t) + " s)";
    NodeBounds nb;
    nb.halfspaces = LinearizedStateConstraints(prob, k);
    // Project-and-linearise correction: pull each row's FOV facets in until the sampled boundary
    // of the ellipsoid satisfies the nonlinear constraint at that row's time.
    std::vector<double> times;  // the rows' times, in the order of their facets
    for (const auto& h : nb.halfspaces)
      if (std::isfinite(h.t) && (times.empty() || times.back() != h.t)) times.push_back(h.t);
    std::vector<Vec3> los(times.size()), sigma_nom(times.size());
    for (size_t j = 0; j < times.size(); ++j) {
      los[j] = guidance.LineOfSightN(times[j]);
      sigma_nom[j] = prob.nominal().State(times[j]).head<3>();
    }
    for (int round = 0; round < 8; ++round) {
      nb.Q_max = MaxVolumeEllipsoid(nb.halfspaces, r, backend, options, what);
      const Mat6 L = Eigen::LLT<Mat6>(nb.Q_max).matrixL();
      std::vector<Vec3> dsigma;  // attitude deviations of the samples
      for (int i = 0; i < 400; ++i) dsigma.push_back(s.scaling.sigma_scale * (L * SampleUnitBall6(rng, true)).head<3>());
      std::vector<double> worst(times.size(), -1e9);
      for (size_t j = 0; j < times.size(); ++j)
        for (const Vec3& d : dsigma) worst[j] = std::max(worst[j], FovConstraintAlong(s, sigma_nom[j] + d, los[j]));
      // Also the linear extreme point of each FOV facet, at its own row.
      for (const auto& h : nb.halfspaces) {
        if (!std::isfinite(h.t)) continue;
        const size_t j = std::lower_bound(times.begin(), times.end(), h.t) - times.begin();
        const Vec6 eta = nb.Q_max * h.a / std::sqrt(h.a.dot(nb.Q_max * h.a));
        worst[j] = std::max(worst[j], FovConstraintAlong(s, sigma_nom[j] + s.scaling.sigma_scale * eta.head<3>(), los[j]));
      }
      nb.fov_worst = *std::max_element(worst.begin(), worst.end());
      if (nb.fov_worst <= 0.0) break;
      for (auto& h : nb.halfspaces) {
        if (!std::isfinite(h.t)) continue;
        const size_t j = std::lower_bound(times.begin(), times.end(), h.t) - times.begin();
        if (worst[j] > 0.0) h.b -= 1.5 * worst[j];  // both in image-plane units
      }
    }
    if (nb.fov_worst > 0.0) throw RunError(what + ": could not make the field-of-view constraint hold on E_Qmax");
    // R_max: closed form, with the largest |ū_i| of the window, so that the FOH between two nodes
    // stays inside the room the torque box leaves at every t of the interval.
    const Vec3 u_peak = PeakNominalTorque(prob, k);
    nb.R_max = Mat3::Zero();
    for (int i = 0; i < 3; ++i) {
      const double room = 1.0 - u_peak[i] / s.constraints.u_max_Nm;
      if (!(room > 0.0)) {
        throw RunError("R_max at node " + std::to_string(k) + ": the nominal torque u_" + std::to_string(i + 1) +
                       " reaches the limit near the node; lower the nominal torque (guidance.slew_time_s) or raise constraints.u_max_Nm");
      }
      nb.R_max(i, i) = room * room;
    }
    out.push_back(nb);
  }
  return out;
}

}  // namespace rcvs::funnel
