#include "funnel/problem.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "core/error.h"
#include "guidance/controller.h"
#include "guidance/pointing.h"
#include "core/interp.h"
#include "core/stamp_cells.h"

namespace rcvs::funnel {

namespace {
// ∂u/∂x of the tracking law at the nominal (central differences; the law is smooth there, and
// the certificate does not depend on how K was obtained: K is data of the funnel).
MatX TrackingGain(const guidance::TrackingLaw& law, const guidance::PointingGuidance& guidance, const Vec6& x, double t) {
  const guidance::ReferenceState ref = guidance.Reference(t);
  MatX K(3, 6);
  for (int i = 0; i < 6; ++i) {
    const double h = i < 3 ? 1e-6 : 1e-7;
    Vec6 xp = x, xm = x;
    xp[i] += h;
    xm[i] -= h;
    K.col(i) = (law.UnclippedTorque(xp.head<3>(), xp.tail<3>(), ref) - law.UnclippedTorque(xm.head<3>(), xm.tail<3>(), ref)) /
               (2.0 * h);
  }
  return K;
}
}  // namespace

MatX HeldGain(GainSource gain, const MatX& K0, const MatX& K1, const MatX& Y0, const MatX& Y1, const Mat6& Q0,
              const Mat6& Q1, double w) {
  switch (gain) {
    case GainSource::kTracking:
      return FirstOrderHold(K0, K1, w);
    case GainSource::kLmi:
      return FirstOrderHold(Y0, Y1, w) * FirstOrderHold(Q0, Q1, w).inverse();
  }
  throw std::invalid_argument("HeldGain: unknown gain source");
}

MatX FunnelProblem::FixedGainAt(double t) const {
  double sg;
  const int j = IntervalAt(t, &sg);
  return FirstOrderHold(nodes_[j].K_fixed, nodes_[j + 1].K_fixed, sg);
}

void MarginedChannelBounds(const FunnelInterval& iv, const std::array<double, 4>& m, std::array<double, 3>* s_c,
                           std::array<double, 3>* l_c) {
  double ssum = 0.0, lsum = 0.0;
  for (int c = 0; c < errormodel::kNumErrorChannels; ++c) {
    ssum += m[static_cast<size_t>(c) + 1] * iv.s_c_own[c];
    lsum += m[static_cast<size_t>(c) + 1] * iv.l_c_own[c];
  }
  for (int c = 0; c < errormodel::kNumErrorChannels; ++c) {
    (*s_c)[c] = m[static_cast<size_t>(c) + 1] * iv.s_c_own[c] + iv.basis_rotation * ssum;
    (*l_c)[c] = m[static_cast<size_t>(c) + 1] * iv.l_c_own[c] + iv.basis_rotation * lsum;
  }
}

FunnelProblem::FunnelProblem(const Scenario& s, const guidance::NominalTrajectory& nominal, const errormodel::ErrorProfile& errors,
                             NonlinearityChannel channel, GainSource gain)
    : scenario_(s), errors_(errors), nominal_(nominal, s.ego.inertia_kg_m2), body_(s.ego.inertia_kg_m2),
      channel_(channel), gain_(gain) {
  if (auto err = errors.Validate()) throw InputError(*err);
  const auto& scl = s.scaling;
  D_ = Mat6::Zero();
  D_.diagonal() << Vec3::Constant(1.0 / scl.sigma_scale), Vec3::Constant(1.0 / scl.omega_scale_rad_s);
  Dinv_ = D_.inverse();
  Du_ = Mat3::Identity() / s.constraints.u_max_Nm;
  B_phys_ = body_.InputJacobian();
  B_ = D_ * B_phys_ * Du_.inverse();

  // The HCW relative orbit (docs/frames.md) has |x| ≤ ρx, |y| ≤ |ρy| + 2ρx, |z| ≤ ρz at every t;
  // the rows' own ranges too, for a nominal that left the ellipse.
  const RelativeOrbitConfig& ro = s.relative_orbit;
  max_range_m_ = std::hypot(std::hypot(ro.rho_x_m, std::abs(ro.rho_y_m) + 2.0 * std::abs(ro.rho_x_m)), ro.rho_z_m);
  for (const auto& row : nominal.samples) max_range_m_ = std::max(max_range_m_, row.r_BT_H.norm());
  const int n = s.horizon.nodes;
  const double T = s.horizon.duration_s;
  if (nominal_.tf() < T - 1e-9) throw InputError("nominal.csv: ends at t = " + std::to_string(nominal_.tf()) + " s before the horizon");
  // The fixed gain's law (synthesis.tracking_*): the tracking law's form at a bandwidth that
  // scales with the spacecraft.
  const double J_mean = s.ego.inertia_kg_m2.trace() / 3.0, zeta = s.synthesis.tracking_damping;
  auto law_at = [&](double wn) {
    return guidance::TrackingLaw(s.ego.inertia_kg_m2, {4.0 * wn * wn * J_mean, 2.0 * zeta * wn * J_mean, s.constraints.u_max_Nm});
  };
  const guidance::TrackingLaw law = law_at(s.synthesis.tracking_bandwidth_rad_s);
  const guidance::TrackingLaw roll_law = law_at(s.synthesis.tracking_roll_bandwidth_rad_s);
  const guidance::PointingGuidance guidance(s);
  for (int k = 0; k < n; ++k) {
    FunnelNode node;
    node.t = T * k / (n - 1);
    const Vec6 x = nominal_.State(node.t);
    node.sigma_nom = x.head<3>();
    node.omega_nom = x.tail<3>();
    node.u_nom = nominal_.Torque(node.t);
    node.A_phys = body_.StateJacobian(x);
    node.A = D_ * node.A_phys * Dinv_;
    if (gain_ == GainSource::kTracking) {
      // Rows y, z (the pointing torques) of the pointing law, row x (roll about the boresight)
      // of the roll law: the diagonal-gain law u = −diag(K_r, K_p, K_p)σ_BR − diag(P_r, P_p, P_p)ω_BR + ….
      node.K_fixed_phys = TrackingGain(law, guidance, x, node.t);
      node.K_fixed_phys.row(0) = TrackingGain(roll_law, guidance, x, node.t).row(0);
      node.K_fixed = Du_ * node.K_fixed_phys * Dinv_;
    }
    nodes_.push_back(node);
  }
  for (int j = 0; j + 1 < n; ++j) {
    FunnelInterval iv;
    // The frames include every node time (docs/theory.md § Sampled-data feedback), so the frame fed
    // back at t ∈ [t_j, t_j+1) was taken in the same interval — unless frames may be late or lost
    // (§ The real world in the proof): then it was exposed at most the reach back r before t_j,
    // and the interval's bound covers the errors of [t_j − r, t_j+1].
    const double t0 = std::max(nodes_.front().t, nodes_[j].t - frame_reach_back()), t1 = nodes_[j + 1].t;
    iv.s = errors.MaxSlope(t0, t1);
    iv.l = errors.MaxOffset(t0, t1);
    // Per-channel bounds in one basis for the interval: T = T(σ̄(t_mid)).  A stamp's bound is in
    // its own basis T_i; ‖P_c ẽ‖ ≤ ‖P_c,i ẽ‖ + ‖(T − T_i)ẽ‖ ≤ s_c,i‖η̃‖ + l_c,i + δ Σ_c'(s_c'‖η̃‖ + l_c')
    // with ‖ẽ‖ ≤ Σ_c' ‖P_c',i ẽ‖.  δ bounds the basis change over the interval's stamps and every t
    // of the interval (the nominal rotates slowly: δ ~ 1e-3 per 2 s interval).
    iv.basis = errormodel::ErrorChannelBasis(nominal_.State(0.5 * (nodes_[j].t + t1)).head<3>());
    double delta = 0.0;
    auto widen = [&](double t) {
      const Mat6 dT = errormodel::ErrorChannelBasis(nominal_.State(std::clamp(t, 0.0, nominal_.tf())).head<3>()) - iv.basis;
      delta = std::max(delta, Eigen::JacobiSVD<Mat6>(dT).singularValues()(0));
    };
    // The stamps whose bounds MaxChannelSlope/MaxChannelOffset take: those whose time cells meet
    // [t0, t1] (each bound is in its stamp's basis T_i).
    const auto& ts = errors.t;
    for (size_t i = 0; i < ts.size(); ++i)
      if (StampCellMeets(ts, i, t0, t1)) widen(ts[i]);
    for (const auto& row : nominal.samples)
      if (row.t >= t0 && row.t <= t1) widen(row.t);
    // Every t between the rows (docs/theory.md § Per-channel error model): σ̄(t) lies in its row
    // segment's Bernstein hull, and σ ↦ B(σ)ᵀ/(1+|σ|²) (the rotation whose Rodrigues parameters are
    // σ) is 2-Lipschitz in the 2-norm, so ‖T(σ̄(t)) − T‖ ≤ ‖T(σ̄(t_r)) − T‖ + 2 max_c |P_c − σ̄(t_r)|.
    for (const size_t k : nominal_.SegmentsOverlapping(t0, t1)) {
      const Eigen::Matrix<double, 6, 4> C = nominal_.SegmentControlPoints(k);
      double d = 0.0;
      for (int c = 0; c < 4; ++c) d = std::max(d, (C.col(c) - C.col(0)).head<3>().norm());
      const Mat6 dT = errormodel::ErrorChannelBasis(C.col(0).head<3>()) - iv.basis;
      delta = std::max(delta, Eigen::JacobiSVD<Mat6>(dT).singularValues()(0) + 2.0 * d);
    }
    iv.basis_rotation = delta;
    double ssum = 0.0, lsum = 0.0;
    for (int c = 0; c < errormodel::kNumErrorChannels; ++c) {
      iv.s_c[c] = errors.MaxChannelSlope(c, t0, t1);
      iv.l_c[c] = errors.MaxChannelOffset(c, t0, t1);
      iv.s_c_own[c] = iv.s_c[c];
      iv.l_c_own[c] = iv.l_c[c];
      ssum += iv.s_c[c];
      lsum += iv.l_c[c];
    }
    for (int c = 0; c < errormodel::kNumErrorChannels; ++c) {
      iv.s_c[c] += delta * ssum;
      iv.l_c[c] += delta * lsum;
    }
    intervals_.push_back(iv);
  }

  if (channel_ == NonlinearityChannel::kPaper) {
    const Mat3 I = Mat3::Identity();
    F_ = MatX::Zero(12, 6);
    F_.block<3, 3>(0, 0) = I;
    for (int c = 1; c < 4; ++c) {
      F_.block<3, 3>(3 * c, 0) = I;
      F_.block<3, 3>(3 * c, 3) = I;
    }
    E_ = MatX::Zero(6, 12);
    E_.block<3, 3>(0, 0) = I;
    for (int c = 1; c < 4; ++c) E_.block<3, 3>(3, 3 * c) = I;
  } else {
    E_ = MatX::Identity(6, 6);
    F_ = MatX::Identity(6, 6);
  }
  G_ = MatX::Zero(F_.rows(), 3);
  G_tilde_ = MatX::Zero(F_.rows(), 6);
}

int FunnelProblem::IntervalAt(double t, double* sigma) const {
  const int n = num_nodes();
  const double T = nodes_.back().t;
  const double x = std::clamp(t / T, 0.0, 1.0) * (n - 1);
  int j = std::min(static_cast<int>(std::floor(x)), n - 2);
  *sigma = std::clamp((t - nodes_[j].t) / (nodes_[j + 1].t - nodes_[j].t), 0.0, 1.0);
  return j;
}

Mat6 FunnelProblem::A_at(double t) const {
  double sg;
  const int j = IntervalAt(t, &sg);
  return FirstOrderHold(nodes_[j].A, nodes_[j + 1].A, sg);
}

Vec6 FunnelProblem::Remainder(const Vec6& eta_scaled, double t) const {
  const Vec6 eta = Dinv_ * eta_scaled;
  const Vec6 xbar = nominal_.State(t);
  const Vec3 ubar = nominal_.Torque(t);
  const Vec6 A_eta = Dinv_ * (A_at(t) * eta_scaled);  // physical A_FOH η
  const Vec6 g = body_.AttitudeRhs(xbar + eta, ubar) - body_.AttitudeRhs(xbar, ubar) - A_eta;
  return D_ * g;
}

}  // namespace rcvs::funnel
