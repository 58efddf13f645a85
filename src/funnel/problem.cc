#include "funnel/problem.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"

namespace rcvs {

std::string_view to_string(NonlinearityChannel c) {
  switch (c) {
    case NonlinearityChannel::kPaper:
      return "paper";
    case NonlinearityChannel::kDirect:
      return "direct";
  }
  return "?";
}

NonlinearityChannel NonlinearityChannelFromName(const std::string& name, const std::string& field) {
  if (name == "paper") return NonlinearityChannel::kPaper;
  if (name == "direct") return NonlinearityChannel::kDirect;
  throw InputError(field + ": \"" + name + "\" is not a nonlinearity channel (paper or direct)");
}

FunnelProblem::FunnelProblem(const Scenario& s, const NominalTrajectory& nominal, const ErrorProfile& errors,
                             NonlinearityChannel channel)
    : scenario_(s), errors_(errors), nominal_(nominal, s.ego.inertia_kg_m2), body_(s.ego.inertia_kg_m2),
      channel_(channel) {
  if (auto err = errors.Validate()) throw InputError(*err);
  const auto& scl = s.scaling;
  D_ = Mat6::Zero();
  D_.diagonal() << Vec3::Constant(1.0 / scl.sigma_scale), Vec3::Constant(1.0 / scl.omega_scale_rad_s);
  Dinv_ = D_.inverse();
  Du_ = Mat3::Identity() / s.constraints.u_max_Nm;
  B_phys_ = body_.InputJacobian();
  B_ = D_ * B_phys_ * Du_.inverse();

  const int n = s.horizon.nodes;
  const double T = s.horizon.duration_s;
  if (nominal_.tf() < T - 1e-9) throw InputError("nominal.csv: ends at t = " + std::to_string(nominal_.tf()) + " s before the horizon");
  for (int k = 0; k < n; ++k) {
    FunnelNode node;
    node.t = T * k / (n - 1);
    const Vec6 x = nominal_.State(node.t);
    node.sigma_nom = x.head<3>();
    node.omega_nom = x.tail<3>();
    node.u_nom = nominal_.Torque(node.t);
    node.A_phys = body_.StateJacobian(x);
    node.A = D_ * node.A_phys * Dinv_;
    nodes_.push_back(node);
  }
  for (int j = 0; j + 1 < n; ++j) {
    FunnelInterval iv;
    iv.s = errors.MaxSlope(nodes_[j].t, nodes_[j + 1].t);
    iv.l = errors.MaxOffset(nodes_[j].t, nodes_[j + 1].t);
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
  return (1 - sg) * nodes_[j].A + sg * nodes_[j + 1].A;
}

Vec6 FunnelProblem::Remainder(const Vec6& eta_scaled, double t) const {
  const Vec6 eta = Dinv_ * eta_scaled;
  const Vec6 xbar = nominal_.State(t);
  const Vec3 ubar = nominal_.Torque(t);
  const Vec6 A_eta = Dinv_ * (A_at(t) * eta_scaled);  // physical A_FOH η
  const Vec6 g = body_.AttitudeRhs(xbar + eta, ubar) - body_.AttitudeRhs(xbar, ubar) - A_eta;
  return D_ * g;
}

}  // namespace rcvs
