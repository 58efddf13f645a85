// Q_max and R_max (paper Eq. 38, docs/theory.md § Feasibility): per node, the maximum-volume
// ellipsoid inside the linearised state polytope intersected with the perception safe-set ball,
// and the maximum-volume ellipsoid inside the torque box shifted by ū(t).  Scaled coordinates.
//
// Every node stands for the two intervals adjacent to it (its window): the certificate holds Q,
// Q_max and R_max by first-order hold between nodes, and a node value that is valid for every t of
// both intervals keeps the hold valid for every t too (docs/theory.md § Feasibility).
// State polytope {η̃ : aᵢᵀη̃ ≤ bᵢ}:
//   * rate limits |ω̄ᵢ(t) + δωᵢ| ≤ ω_max for every t of the window (6 half-spaces), with
//     ω̄ᵢ(t) bounded between nominal rows by the Bernstein control points of its cubic Hermite;
//   * field of view: for each of the image's four border planes n (camera::FovBorderPlanes: the
//     axis-angle box with the margin, exact for undistorted cameras, inside the distorted border
//     otherwise) and each nominal row segment in the window, the facet f σ_s gᵀδσ̃ ≤ b of Lemma B1
//     (funnel/fov_border.h, docs/theory.md § State limits for every t): on E_Qmax it is the
//     lemma's margin ≥ 0 for every t of the segment, with the remainder taken at the design
//     radius ρ_d (FovDesignRadius) that Q_max's attitude block is kept within.
// E_Q ⊂ {aᵀη̃ ≤ b} ⟺ aᵀQa ≤ b² (b > 0), and E_Q ⊂ {‖η̃‖ ≤ r} ⟺ Q ⪯ r²I, so
//   Q_max = argmax log det Q  s.t.  aᵢᵀQaᵢ ≤ bᵢ², Q ⪯ r²I.
// R_max has a closed form: the box is axis-aligned, so the optimum is diagonal (Hadamard):
//   R̃_max = diag((1 − Uᵢ/u_max)²), Uᵢ = max |ūᵢ(t)| over the window (PeakNominalTorque).
#pragma once

#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include "funnel/problem.h"
#include "sdp/solver.h"

namespace rcvs::funnel {

struct Halfspace {
  Vec6 a = Vec6::Zero();  ///< scaled normal
  double b = 0.0;         ///< aᵀη̃ ≤ b
  std::string name;
  double t = NAN;         ///< [s] nominal row the field-of-view facet is linearised at (NaN: rate limit)
};

struct NodeBounds {
  Mat6 Q_max = Mat6::Zero();  ///< scaled
  Mat3 R_max = Mat3::Zero();  ///< scaled
  std::vector<Halfspace> halfspaces;
};

/// [-] Every half-space's b is shrunk by this fraction: the SDP meets aᵀQa ≤ b² to its accuracy
/// only (and provenance accepts Q_bound − Q_max up to 10⁻⁶ λmax), while verify proves the limits on
/// the funnel with b itself and no tolerance.
inline constexpr double kHalfspaceDesignShrink = 1e-5;

/// Gnomonic image-plane coordinates (t_y/t_x, t_z/t_x) of the unit line of sight l_N seen from
/// attitude σ_BN, and their exact Jacobian with respect to σ_BN.
Eigen::Vector2d ImagePlane(const Vec3& sigma_BN, const Vec3& l_N);
Eigen::Matrix<double, 2, 3> ImagePlaneJacobian(const Vec3& sigma_BN, const Vec3& l_N);

/// [t_a, t_b] of node k's window: the union of its adjacent intervals.
std::pair<double, double> NodeWindow(const FunnelProblem& problem, int k);
/// Uᵢ = max over node k's window of |ūᵢ(t)| [N·m], per axis (exact: ū is linear between rows).
Vec3 PeakNominalTorque(const FunnelProblem& problem, int k);

/// [MRP] The design radius ρ_d of the field-of-view facets: σ_s r (the safe-set ball's bound on
/// the attitude block), halved until on every row segment and border plane the lemma's remainder
/// at ρ_d leaves at least half of the nominal's own part n·t̄ − T to the funnel.  Throws RunError
/// (naming constraints.fov_margin_deg) when the nominal's own part is not positive somewhere.
double FovDesignRadius(const FunnelProblem& problem);

/// The half-spaces at node k: the rate limits with the window's bounds on ω̄, and the
/// field-of-view facets of every nominal row segment overlapping the window at design radius
/// `fov_rho` (h.t the segment's first row).
std::vector<Halfspace> LinearizedStateConstraints(const FunnelProblem& problem, int k, double fov_rho);

/// True field-of-view constraint value at attitude σ_BN and time t (≤ 0 inside, with margin):
/// camera::FovConstraint (camera/fov.h) of the line of sight in body axes, t_B = dcm_BN l̂_N:
/// max(|u_y|, |u_z|) − tan(fov/2 − margin) for the square fov_deg pinhole; otherwise the
/// distance outside the image (pixels / f) of the worst corner of the margin box around the
/// line of sight, projected through the camera's intrinsics and distortion.
double FovConstraint(const Scenario& s, const Vec3& sigma_BN, double t);
/// The same with the line of sight l_N (unit, N) given, e.g. PointingGuidance::LineOfSightN(t).
double FovConstraintAlong(const Scenario& s, const Vec3& sigma_BN, const Vec3& l_N);

/// Computes Q_max, R_max at every node.  Throws RunError (naming the node and constraint) if the
/// nominal violates a constraint or the SDP fails.
std::vector<NodeBounds> ComputeNodeBounds(const FunnelProblem& problem, const sdp::SolverBackend& backend,
                                          const sdp::SolverOptions& options);

/// max det Q s.t. aᵢᵀQaᵢ ≤ bᵢ², Q ⪯ r²I and Q_σσ ⪯ sigma_radius² I (scaled; exposed for tests).
Mat6 MaxVolumeEllipsoid(const std::vector<Halfspace>& hs, double r, const sdp::SolverBackend& backend,
                        const sdp::SolverOptions& options, const std::string& what,
                        double sigma_radius = INFINITY);

}  // namespace rcvs::funnel
