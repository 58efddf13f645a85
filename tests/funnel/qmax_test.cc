// Q_max and R_max for every t (funnel/qmax.cc, docs/theory.md § Feasibility): on a nominal whose
// torque and rate peak between nodes, the first-order hold of the node values stays inside the
// true room of the torque box and of the rate limit at 1000 random t, and the node-only rule
// (the nominal at the node alone) does not.  The field-of-view facets of every row segment hold on
// the hold at its first row, and where they bind the hold meets verify's border-plane proof.
#include <algorithm>
#include <cmath>
#include <random>
#include <string>

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/scenario.h"
#include "errormodel/error_profile.h"
#include "funnel/problem.h"
#include "funnel/qmax.h"
#include "sdp/solver.h"
#include "verify/verify.h"

namespace rcvs::funnel {
namespace {

struct Bounds {
  Scenario s;
  guidance::NominalTrajectory nominal;
  std::unique_ptr<FunnelProblem> p;
  std::vector<NodeBounds> nb;
};

// The default slew on 6 nodes (10-s intervals): the torque peaks at t = 8.3 s and the rate at
// t = 15 s, both between nodes; ω_max = 0.012 rad/s makes the rate limit bind (the safe-set ball
// alone allows ω_s r = 0.008 rad/s of deviation, the nominal reaches 0.0083 rad/s).
const Bounds& Peaks() {
  static const Bounds* b = [] {
    auto* out = new Bounds;
    out->s = DefaultScenario();
    out->s.horizon.nodes = 6;
    out->s.constraints.omega_max_rad_s = 0.012;
    out->nominal = guidance::SimulateNominal(out->s);
    out->p = std::make_unique<FunnelProblem>(out->s, out->nominal, errormodel::SyntheticErrorProfile(out->s, out->nominal),
                                             NonlinearityChannel::kDirect);
    out->nb = ComputeNodeBounds(*out->p, *sdp::MakeSdpaBackend(), sdp::SolverOptions{});
    return out;
  }();
  return *b;
}

template <class M>
M Foh(const FunnelProblem& p, const std::vector<M>& v, double t) {
  double sg;
  const int j = p.IntervalAt(t, &sg);
  return (1 - sg) * v[j] + sg * v[j + 1];
}

TEST(NodeBoundsEveryT, TheHoldOfRmaxAndQmaxStaysInTheTrueRoomWhereTheNodeOnlyRuleDoesNot) {
  const Bounds& b = Peaks();
  const FunnelProblem& p = *b.p;
  const double u_max = b.s.constraints.u_max_Nm, w_max = b.s.constraints.omega_max_rad_s;
  const double ws = b.s.scaling.omega_scale_rad_s, T = b.s.horizon.duration_s;
  std::vector<Mat3> R_new, R_old;
  std::vector<Mat6> Q_new;
  std::vector<Vec3> w_room_old;  // node-only rule: ω_max − |ω̄ᵢ(t_k)| at the node
  for (int k = 0; k < p.num_nodes(); ++k) {
    R_new.push_back(b.nb[k].R_max);
    Q_new.push_back(b.nb[k].Q_max);
    Mat3 R = Mat3::Zero();
    for (int i = 0; i < 3; ++i) R(i, i) = std::pow(1.0 - std::abs(p.nodes()[k].u_nom[i]) / u_max, 2);
    R_old.push_back(R);
    w_room_old.push_back((Vec3::Constant(w_max) - p.nodes()[k].omega_nom.cwiseAbs()));
  }
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> t_of(0.0, T);
  double worst_new_u = -INFINITY, worst_old_u = -INFINITY, worst_new_w = -INFINITY, worst_old_w = -INFINITY;
  for (int n = 0; n < 1000; ++n) {
    const double t = t_of(rng);
    const Vec3 u = p.nominal().Torque(t).cwiseAbs();
    const Vec3 w = p.nominal().State(t).tail<3>().cwiseAbs();
    const Mat3 Rn = Foh(p, R_new, t), Ro = Foh(p, R_old, t);
    const Mat6 Qn = Foh(p, Q_new, t);
    double sg;
    const int j = p.IntervalAt(t, &sg);
    for (int i = 0; i < 3; ++i) {
      const double room = std::pow(1.0 - u[i] / u_max, 2);
      worst_new_u = std::max(worst_new_u, Rn(i, i) - room);
      worst_old_u = std::max(worst_old_u, Ro(i, i) - room);
      // |ω̄ᵢ(t)| + max over E_Qmax(t) of |δωᵢ| against ω_max.
      worst_new_w = std::max(worst_new_w, (w[i] + ws * std::sqrt(Qn(3 + i, 3 + i))) / w_max - 1.0);
      // The node-only rule's half-spaces held by the FOH: aᵀQ(t)a ≤ (1−σ)b_j² + σb_{j+1}².
      const double b2 = (1 - sg) * std::pow(w_room_old[j][i], 2) + sg * std::pow(w_room_old[j + 1][i], 2);
      worst_old_w = std::max(worst_old_w, (w[i] + std::sqrt(b2)) / w_max - 1.0);
    }
  }
  EXPECT_LE(worst_new_u, 1e-12);
  EXPECT_LE(worst_new_w, 1e-6);  // Q_max is an SDP optimum: its half-spaces (shrunk by 1e-5) hold to the solver's accuracy
  EXPECT_GT(worst_old_u, 1e-3) << "the construction must put the torque peak between nodes";
  EXPECT_GT(worst_old_w, 1e-3) << "the construction must put the rate peak between nodes";
  // The rate limit binds at a node next to the peak (else the test shows nothing about Q_max).
  double tightest = INFINITY;
  for (int k = 0; k < p.num_nodes(); ++k)
    for (int i = 0; i < 3; ++i) {
      Vec6 lo, hi;
      const auto [ta, tb] = NodeWindow(p, k);
      p.nominal().StateBounds(ta, tb, &lo, &hi);
      const double room = w_max - std::max(hi[3 + i], -lo[3 + i]);
      tightest = std::min(tightest, room - ws * std::sqrt(b.nb[k].Q_max(3 + i, 3 + i)));
    }
  EXPECT_LT(std::abs(tightest), 1.2e-5 * w_max);  // within the half-spaces' design shrink 1e-5
}

// The field-of-view facets of each nominal row segment hold on the FOH of Q_max at the segment's
// first row: both nodes of the row's interval carry them, and aᵀQa is affine in σ.
TEST(NodeBoundsEveryT, EachRowsLinearisedFieldOfViewHoldsOnTheHoldAtThatRow) {
  const Bounds& b = Peaks();
  const FunnelProblem& p = *b.p;
  std::vector<Mat6> Q;
  for (const auto& nb : b.nb) Q.push_back(nb.Q_max);
  int checked = 0;
  const double rho = FovDesignRadius(p);
  for (int k = 0; k < p.num_nodes(); ++k) {
    for (const Halfspace& h : LinearizedStateConstraints(p, k, rho)) {
      if (!std::isfinite(h.t)) continue;
      const Mat6 Qt = Foh(p, Q, h.t);
      EXPECT_LE(h.a.dot(Qt * h.a), h.b * h.b * (1 + 1e-6)) << h.name << " (node " << k << ")";
      ++checked;
    }
  }
  EXPECT_GT(checked, 4 * 100);
}

// With the safe-set ball widened (r = 5) the field of view binds at the start (the default's 8°
// initial offset against the 16° half-angle): the hold of Q_max meets the border-plane proof of
// verify (Lemma B1 on every piece and plane) by construction, and only just — the facets are
// that bound at the design radius, not a looser one.
TEST(NodeBoundsEveryT, TheFieldOfViewFacetsMakeTheBorderProofHoldOnTheHoldOfQmaxWhereTheyBind) {
  Scenario s = DefaultScenario();
  s.horizon.nodes = 6;
  s.scaling.safe_set_radius = 5.0;
  const guidance::NominalTrajectory nom = guidance::SimulateNominal(s);
  const FunnelProblem p(s, nom, errormodel::SyntheticErrorProfile(s, nom), NonlinearityChannel::kDirect);
  const double rho_d = FovDesignRadius(p);
  EXPECT_LT(rho_d, s.scaling.sigma_scale * s.scaling.safe_set_radius);  // halved: the ball is too wide for the lemma
  std::vector<Mat6> Q;
  for (const NodeBounds& nb : ComputeNodeBounds(p, *sdp::MakeSdpaBackend(), sdp::SolverOptions{})) {
    Q.push_back(nb.Q_max);
    const double ss = s.scaling.sigma_scale;
    EXPECT_LE(Eigen::SelfAdjointEigenSolver<Mat3>(Mat3(ss * ss * nb.Q_max.topLeftCorner<3, 3>())).eigenvalues().maxCoeff(),
              rho_d * rho_d * (1 + 1e-6));
  }
  double worst = INFINITY;
  for (const verify::FovBorderBound& b : verify::FieldOfViewBorderBounds(p, Q)) worst = std::min(worst, b.margin());
  EXPECT_GE(worst, 0.0);
  EXPECT_LT(worst, 2e-3) << "the facets bind";  // sine units
}

// A nominal that starts 0.005° inside the border box (the margin raised to leave 8.005° of the
// 20° half-angle for the default's 8° initial offset, turned onto an image axis) has less room than its own turn over the
// first row: the synthesis stops with an error that names the time, the side and the margin.
TEST(FovDesign, ANominalTooNearABorderIsAnErrorNamingTheMargin) {
  Scenario s = DefaultScenario();
  s.horizon.nodes = 6;
  s.initial.offset_direction_deg = 0.0;  // the offset along one image axis
  s.constraints.fov_margin_deg = 0.5 * s.camera.fov_deg - s.initial.pointing_error_deg - 0.005;
  ASSERT_FALSE(s.Validate().has_value()) << *s.Validate();
  const guidance::NominalTrajectory nom = guidance::SimulateNominal(s);
  const FunnelProblem p(s, nom, errormodel::SyntheticErrorProfile(s, nom), NonlinearityChannel::kDirect);
  try {
    FovDesignRadius(p);
    FAIL() << "no error";
  } catch (const RunError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("field of view: at t = 0 s"), std::string::npos) << what;
    EXPECT_NE(what.find("constraints.fov_margin_deg"), std::string::npos) << what;
  }
}

}  // namespace
}  // namespace rcvs::funnel
