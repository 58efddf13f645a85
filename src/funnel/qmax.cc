#include "funnel/qmax.h"

#include <algorithm>
#include <array>
#include <cmath>

#include "camera/fov.h"
#include "core/error.h"
#include "core/io.h"
#include "dynamics/mrp.h"
#include "funnel/fov_border.h"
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

double FovDesignRadius(const FunnelProblem& prob) {
  const Scenario& s = prob.scenario();
  const camera::FovBorder border = camera::FovBorderPlanes(s.camera, s.constraints.fov_margin_deg);
  const guidance::PointingGuidance guidance(s);
  std::vector<FovSegment> segs;
  for (const size_t k : prob.nominal().SegmentsOverlapping(prob.nodes().front().t, prob.nodes().back().t))
    segs.push_back(FovSegmentAt(prob, guidance, k));
  // The nominal's own part n·t̄(t_r) − T must be positive on every segment: the funnel's share
  // comes out of it.
  for (const FovSegment& seg : segs) {
    for (int plane = 0; plane < 4; ++plane) {
      const double inside = seg.t_nom_C.dot(border.normal[plane]);
      if (!(inside - seg.turn > 0.0)) {
        throw RunError("field of view: at t = " + FormatShort(seg.t_r) + " s the nominal keeps the target " +
                       FormatShort(std::asin(std::clamp(inside, -1.0, 1.0)) * kRadToDeg) + " deg inside the image's " +
                       camera::FovBorder::PlaneName(plane) + " border (constraints.fov_margin_deg " +
                       FormatFull(s.constraints.fov_margin_deg) + " deg taken off), not more than its turn over the row (" +
                       FormatShort(seg.turn * kRadToDeg) + " deg) that the proof for every t needs: lower "
                       "constraints.fov_margin_deg, widen the camera or aim the nominal nearer the boresight");
      }
    }
  }
  double rho = s.scaling.sigma_scale * s.scaling.safe_set_radius;
  for (int halving = 0; halving < 30; ++halving, rho *= 0.5) {
    bool room = true;
    for (const FovSegment& seg : segs) {
      const double rest = FovBorderRemainder(seg, rho) + kFovBorderRoundingPad;
      for (int plane = 0; plane < 4 && room; ++plane) {
        const double nominal = seg.t_nom_C.dot(border.normal[plane]) - seg.turn;
        room = nominal - rest >= 0.5 * nominal;
      }
      if (!room) break;
    }
    if (room) return rho;
  }
  return rho;
}

std::vector<Halfspace> LinearizedStateConstraints(const FunnelProblem& prob, int k, double fov_rho) {
  const Scenario& s = prob.scenario();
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
    up.b = (1.0 - kHalfspaceDesignShrink) * (wmax - x_hi[3 + i]);
    up.name = "rate limit +omega_" + std::to_string(i + 1);
    lo.a[3 + i] = -ws;
    lo.b = (1.0 - kHalfspaceDesignShrink) * (wmax + x_lo[3 + i]);
    lo.name = "rate limit -omega_" + std::to_string(i + 1);
    hs.push_back(up);
    hs.push_back(lo);
  }
  // Field of view: per border plane n (camera::FovBorderPlanes) and nominal row segment
  // overlapping the window, the facet f(ρ_d) σ_s gᵀδσ̃ ≤ b of Lemma B1 (funnel/fov_border.h) with
  // the remainder taken at the design radius ρ_d ≥ every funnel's σ-radius: on E_Qmax the facet is
  // f c ≤ b, which is the lemma's margin ≥ 0 on the whole segment.  Both nodes of an interval
  // carry the facets of every segment overlapping it, and aᵀQa is affine in the FOH weight.
  const camera::FovBorder border = camera::FovBorderPlanes(s.camera, s.constraints.fov_margin_deg);
  const guidance::PointingGuidance guidance(s);
  for (const size_t seg_k : prob.nominal().SegmentsOverlapping(t_a, t_b)) {
    const FovSegment seg = FovSegmentAt(prob, guidance, seg_k);
    const double f = FovBorderFactor(seg, fov_rho);
    const double rest = FovBorderRemainder(seg, fov_rho) + kFovBorderRoundingPad;
    for (int plane = 0; plane < 4; ++plane) {
      const Vec3& n = border.normal[plane];
      Halfspace h;
      h.a.head<3>() = f * s.scaling.sigma_scale * FovBorderGradient(seg, n);
      h.b = (1.0 - kHalfspaceDesignShrink) * (n.dot(seg.t_nom_C) - seg.turn - rest);
      h.name = std::string("field of view ") + camera::FovBorder::PlaneName(plane) + " border over the row at t = " +
               FormatShort(seg.t_r) + " s";
      h.t = seg.t_r;
      hs.push_back(h);
    }
  }
  return hs;
}

Mat6 MaxVolumeEllipsoid(const std::vector<Halfspace>& hs, double r, const sdp::SolverBackend& backend,
                        const sdp::SolverOptions& options, const std::string& what, double sigma_radius) {
  sdp::Program prog;
  const auto Q = prog.NewSymmetricVariable(6, "Q");
  const sdp::AffineMatrix Qm(Q);
  prog.AddLmi(sdp::AffineMatrix(Mat6(r * r * Mat6::Identity())) - Qm, what + ": inside the safe-set ball");
  if (sigma_radius < r * (1.0 - 1e-12)) {  // below the ball's own bound on the block
    sdp::AffineMatrix block(3, 3);
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) block(i, j) = (i == j ? sdp::AffineExpr(sigma_radius * sigma_radius) : sdp::AffineExpr(0.0)) - Qm(i, j);
    prog.AddLmi(block, what + ": attitude block within the field of view's design radius");
  }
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
  const double fov_rho = FovDesignRadius(prob);
  for (int k = 0; k < prob.num_nodes(); ++k) {
    const FunnelNode& node = prob.nodes()[k];
    const std::string what = "Q_max at node " + std::to_string(k) + " (t = " + FormatFull(node.t) + " s)";
    NodeBounds nb;
    nb.halfspaces = LinearizedStateConstraints(prob, k, fov_rho);
    nb.Q_max = MaxVolumeEllipsoid(nb.halfspaces, r, backend, options, what, fov_rho / s.scaling.sigma_scale);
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
