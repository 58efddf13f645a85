#include "funnel/qmax.h"

#include <array>
#include <cmath>
#include <random>

#include "core/error.h"
#include "core/io.h"
#include "dynamics/mrp.h"
#include "funnel/mproblem.h"
#include "guidance/pointing.h"
#include "render/camera.h"

namespace rcvs {

// Image-plane coordinates of the target and their Jacobian with respect to σ.
Eigen::Vector2d ImagePlane(const Vec3& sigma_BN, const Vec3& l_N) {
  const Vec3 t = MrpToDcm(sigma_BN) * l_N;
  return Eigen::Vector2d(t.y() / t.x(), t.z() / t.x());
}
Eigen::Matrix<double, 2, 3> ImagePlaneJacobian(const Vec3& sigma, const Vec3& l_N) {
  // δt_B = [t_B×] δθ with δθ = 4 B(σ)ᵀ δσ / (1 + σ²)²   (dC = −[δθ×]C, σ̇ = ¼Bω, B⁻¹ = Bᵀ/(1+σ²)²).
  const Vec3 t = MrpToDcm(sigma) * l_N;
  const double d = 1.0 + sigma.squaredNorm();
  const Mat3 dt = Skew(t) * 4.0 * MrpBMatrix(sigma).transpose() / (d * d);
  Eigen::Matrix<double, 2, 3> J;
  J.row(0) = (dt.row(1) * t.x() - t.y() * dt.row(0)) / (t.x() * t.x());
  J.row(1) = (dt.row(2) * t.x() - t.z() * dt.row(0)) / (t.x() * t.x());
  return J;
}

namespace {
// The square fov_deg pinhole keeps its original constraint (bit for bit); a camera with
// intrinsics or distortion has its own image border (docs/rendering.md § Field of view).
bool IsSquarePinhole(const CameraConfig& c) {
  return !c.HasIntrinsics() && c.width_px == c.height_px && render::PinholeCamera::FromConfig(c).distortion.IsZero();
}

// Limits of the gnomonic coordinates (t_y/t_x, t_z/t_x) along the image axes through the
// principal point, lim[axis][side] with side 0 for "+" and 1 for "−": the border's half-angle
// there minus the margin.  (t_y/t_x > 0 is left of the principal point, t_z/t_x > 0 above it.)
std::array<std::array<double, 2>, 2> FovGnomonicLimits(const Scenario& s) {
  const double margin_deg = s.constraints.fov_margin_deg;
  if (IsSquarePinhole(s.camera)) {
    const double lim = std::tan((0.5 * s.camera.fov_deg - margin_deg) * kDegToRad);
    return {{{lim, lim}, {lim, lim}}};
  }
  const render::PinholeCamera cam = render::PinholeCamera::FromConfig(s.camera);
  auto half_angle = [&](double u, double v) {  // undistorted angle of pixel (u, v) from the boresight axis
    const Eigen::Vector2d xy = cam.distortion.UndistortNewton({(u - cam.Cx()) / cam.Fx(), (v - cam.Cy()) / cam.Fy()});
    return std::atan(xy.norm());
  };
  auto lim = [&](double angle_rad) { return std::tan(angle_rad - margin_deg * kDegToRad); };
  return {{{lim(half_angle(0.0, cam.Cy())), lim(half_angle(cam.width_px, cam.Cy()))},
           {lim(half_angle(cam.Cx(), 0.0)), lim(half_angle(cam.Cx(), cam.height_px))}}};
}
}  // namespace

double FovConstraint(const Scenario& s, const Vec3& sigma_BN, double t) {
  const PointingGuidance g(s);
  const Vec3 l_N = g.LineOfSightN(t);
  const Vec3 tb = MrpToDcm(sigma_BN) * l_N;
  if (tb.x() <= 0.0) return 1e9;  // behind the camera
  if (IsSquarePinhole(s.camera)) {
    const double lim = std::tan((0.5 * s.camera.fov_deg - s.constraints.fov_margin_deg) * kDegToRad);
    return std::max(std::abs(tb.y() / tb.x()), std::abs(tb.z() / tb.x())) - lim;
  }
  // The real border: the four corners of the margin box around the line of sight, in axis
  // angles (α ± m, β ± m) of the normalised coordinates (x, y) = (−t_y/t_x, −t_z/t_x), must
  // project (with distortion) into [0, W] × [0, H].  Value: the worst corner's distance outside
  // the image in normalised distorted units (pixels / f), ≤ 0 inside.
  const render::PinholeCamera cam = render::PinholeCamera::FromConfig(s.camera);
  const double m = s.constraints.fov_margin_deg * kDegToRad;
  const double alpha = std::atan(-tb.y() / tb.x()), beta = std::atan(-tb.z() / tb.x());
  double worst = -1e9;
  for (const double da : {-m, m}) {
    for (const double db : {-m, m}) {
      if (std::abs(alpha + da) >= 0.5 * M_PI || std::abs(beta + db) >= 0.5 * M_PI) return 1e9;
      const auto uv = cam.Project(Vec3(1.0, -std::tan(alpha + da), -std::tan(beta + db)));
      if (!uv) return 1e9;  // beyond the lens model's one-to-one radius
      worst = std::max({worst, -uv->x() / cam.Fx(), (uv->x() - cam.width_px) / cam.Fx(), -uv->y() / cam.Fy(),
                        (uv->y() - cam.height_px) / cam.Fy()});
    }
  }
  return worst;
}

std::vector<Halfspace> LinearizedStateConstraints(const FunnelProblem& prob, int k) {
  const Scenario& s = prob.scenario();
  const FunnelNode& node = prob.nodes()[k];
  std::vector<Halfspace> hs;
  const double ws = s.scaling.omega_scale_rad_s, wmax = s.constraints.omega_max_rad_s;
  for (int i = 0; i < 3; ++i) {
    Halfspace up, lo;
    up.a[3 + i] = ws;  // ω̄ᵢ + ω_s δω̃ᵢ ≤ ω_max
    up.b = wmax - node.omega_nom[i];
    up.name = "rate limit +omega_" + std::to_string(i + 1);
    lo.a[3 + i] = -ws;
    lo.b = wmax + node.omega_nom[i];
    lo.name = "rate limit -omega_" + std::to_string(i + 1);
    hs.push_back(up);
    hs.push_back(lo);
  }
  const PointingGuidance g(s);
  const Vec3 l_N = g.LineOfSightN(node.t);
  const Eigen::Vector2d u = ImagePlane(node.sigma_nom, l_N);
  const Eigen::Matrix<double, 2, 3> J = ImagePlaneJacobian(node.sigma_nom, l_N) * s.scaling.sigma_scale;
  const auto lim = FovGnomonicLimits(s);
  const char* names[2] = {"y", "z"};
  for (int i = 0; i < 2; ++i) {
    for (double sign : {1.0, -1.0}) {
      Halfspace h;
      h.a.head<3>() = sign * J.row(i).transpose();
      h.b = lim[i][sign > 0 ? 0 : 1] - sign * u[i];
      h.name = std::string("field of view ") + (sign > 0 ? "+" : "-") + names[i];
      hs.push_back(h);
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
  std::mt19937_64 rng(s.seeds.base * 7919ull + 17);
  for (int k = 0; k < prob.num_nodes(); ++k) {
    const FunnelNode& node = prob.nodes()[k];
    const std::string what = "Q_max at node " + std::to_string(k) + " (t = " + FormatFull(node.t) + " s)";
    NodeBounds nb;
    nb.halfspaces = LinearizedStateConstraints(prob, k);
    // Project-and-linearise correction: pull FOV facets in until the sampled boundary of the
    // ellipsoid satisfies the nonlinear constraint.
    for (int round = 0; round < 8; ++round) {
      nb.Q_max = MaxVolumeEllipsoid(nb.halfspaces, r, backend, options, what);
      const Mat6 L = Eigen::LLT<Mat6>(nb.Q_max).matrixL();
      double worst = -1e9;
      for (int i = 0; i < 400; ++i) {
        const Vec6 eta = L * SampleUnitBall6(rng, true);
        const Vec3 sigma = node.sigma_nom + s.scaling.sigma_scale * eta.head<3>();
        worst = std::max(worst, FovConstraint(s, sigma, node.t));
      }
      // Also the linear extreme point of each FOV facet.
      for (auto& h : nb.halfspaces) {
        if (h.name.rfind("field of view", 0) != 0) continue;
        const Vec6 eta = nb.Q_max * h.a / std::sqrt(h.a.dot(nb.Q_max * h.a));
        worst = std::max(worst, FovConstraint(s, node.sigma_nom + s.scaling.sigma_scale * eta.head<3>(), node.t));
      }
      nb.fov_worst = worst;
      if (worst <= 0.0) break;
      for (auto& h : nb.halfspaces)
        if (h.name.rfind("field of view", 0) == 0) h.b -= 1.5 * worst;  // both in image-plane units
    }
    if (nb.fov_worst > 0.0) throw RunError(what + ": could not make the field-of-view constraint hold on E_Qmax");
    // R_max: closed form.
    nb.R_max = Mat3::Zero();
    for (int i = 0; i < 3; ++i) {
      const double room = 1.0 - std::abs(node.u_nom[i]) / s.constraints.u_max_Nm;
      if (!(room > 0.0)) {
        throw RunError("R_max at node " + std::to_string(k) + ": the nominal torque u_" + std::to_string(i + 1) +
                       " is at the limit; lower the nominal torque (guidance.slew_time_s) or raise constraints.u_max_Nm");
      }
      nb.R_max(i, i) = room * room;
    }
    out.push_back(nb);
  }
  return out;
}

}  // namespace rcvs
