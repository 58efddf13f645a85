// The field of view for every t against the image's border planes (docs/theory.md § State limits
// for every t, "The border planes"): a lower bound on n·t_C, the sine of the angle by which the
// target direction t_C is inside a border plane with unit normal n (camera::FovBorderPlanes), for
// every t of a nominal row segment and every attitude deviation of an ellipsoid.  The synthesis
// builds Q_max's field-of-view facets from it (so that the bound holds on E_Qmax by construction,
// § Feasibility) and `verify` proves it on the funnel itself, with the same terms.
//
// Lemma (B1).  Let t̄ = C(σ̄) l̂ be unit, δ with δᵀQ_σσ⁻¹δ ≤ 1, ρ² ≥ λmax(Q_σσ), m = max(0, |σ̄| − ρ),
// f = 4/(1+m²)², g = B(σ̄)(t̄ × n) and c = sup over the ellipsoid of |g·δ| = √(gᵀQ_σσ g).  Then
//   n·C(σ̄ + δ) l̂ ≥ n·t̄ − f (c + ρ³/3 + ρ²|σ̄|) − 8ρ²/(1+m²)².
// On a row segment [t_r, t_r+1] with Bernstein control points P_c of σ̄, d₀ = max |P_c − P₀|,
// S = max |P_c| and T the bound on the nominal direction's turn (4d₀ plus the line of sight's),
// the same holds for every t of the segment with n·t̄ replaced by n·t̄(t_r) − T, c by
// c(t_r) + ((2 + 6S)d₀ + (1 + |P₀|²)T)ρ, |σ̄| by S and m by max(0, |P₀| − d₀ − ρ).
#pragma once

#include <cstddef>

#include "core/types.h"
#include "funnel/problem.h"
#include "guidance/pointing.h"

namespace rcvs::funnel {

/// What the bound needs of nominal row segment k.
struct FovSegment {
  double t_r = 0.0, t_r1 = 0.0;  ///< [s] the segment's rows
  Vec3 sigma_r = Vec3::Zero();   ///< σ̄(t_r) = P₀
  Vec3 t_nom_C = Vec3::Zero();   ///< unit target direction of the nominal at t_r, C(σ̄(t_r)) l̂_N(t_r)
  Mat3 B_r = Mat3::Zero();       ///< B(σ̄(t_r))
  double d0 = 0.0;               ///< max_c |P_c − P₀| (MRP)
  double S = 0.0;                ///< max_c |P_c|
  double turn = 0.0;             ///< T [rad]: |t̄(t) − t̄(t_r)| ≤ T on the segment
};

/// The segment's terms from the certificate's nominal interpolant and the HCW line of sight of
/// `guidance` (the problem's scenario's; built once by the caller, it plans the slew).
FovSegment FovSegmentAt(const FunnelProblem& problem, const guidance::PointingGuidance& guidance, size_t k);

/// g = B(σ̄(t_r)) (t̄ × n): c = √(gᵀQ_σσ g) is the ellipsoid's first-order share.
Vec3 FovBorderGradient(const FovSegment& seg, const Vec3& n);

/// f = 4/(1+m²)², m = max(0, |P₀| − d₀ − ρ): the factor of c.
double FovBorderFactor(const FovSegment& seg, double rho);

/// Everything but f c: f((2 + 6S)d₀ + (1 + |P₀|²)T)ρ + f(ρ³/3 + ρ²S) + 8ρ²/(1+m²)².
double FovBorderRemainder(const FovSegment& seg, double rho);

/// Added to each margin for the rounding of its < 100 floating-point operations on terms of size
/// below 20 (γ₁₀₀ · 20 < 2.3e-13; the computed normals are within 1e-15 of the box's).
inline constexpr double kFovBorderRoundingPad = 1e-12;

/// The lower bound on n·t_C on the segment: n·t̄(t_r) − T − f c − remainder − the rounding pad.
double FovBorderMargin(const FovSegment& seg, const Vec3& n, double c, double rho);

}  // namespace rcvs::funnel
