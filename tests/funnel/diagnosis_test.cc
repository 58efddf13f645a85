// The infeasibility diagnosis (docs/theory.md § Infeasibility diagnosis): an elastic re-solve of
// an infeasible Q-problem names the family that has to give, and the value it suggests for that
// family's setting makes the Q-problem feasible.  A small fixed-gain problem (6 nodes, the
// synthetic profile plus per-channel bounds, the direct channel, γ = 0, SDPA) is made infeasible
// one setting at a time.
#include <cmath>
#include <memory>

#include <gtest/gtest.h>

#include "errormodel/error_model.h"
#include "funnel/channel_errors.h"
#include "funnel/diagnosis.h"
#include "funnel/gamma_iteration.h"
#include "funnel/qmax.h"
#include "funnel/qproblem.h"
#include "guidance/nominal.h"
#include "sdp/solver.h"

namespace rcvs::funnel {
namespace {

// The paper's form: its numbers below were measured on it (the "iss" form, which dominates it,
// has its own control-bound case at the end).
Scenario SmallScenario() {
  Scenario s = DefaultScenario();
  s.synthesis.formulation = Formulation::kPaper;
  s.horizon.nodes = 6;
  s.synthesis.mu_search = false;
  s.synthesis.offset_budget_search = false;
  s.synthesis.mu = 0.05;
  s.synthetic_error.range_exponent = 0.0;
  // One nominal for every torque limit tried: the torque budget would lengthen the slew below
  // u_max = 1.52 N m (docs/nominal.md § Torque budget), and the suggestion is for this nominal.
  s.guidance.nominal_torque_share = 1.0;
  return s;
}

// The γ = 0 Q-problem of `s` (fixed tracking gain), its solution and, if infeasible, its diagnosis.
struct Attempt {
  QProblemSolution sol;
  QProblemDiagnosis diagnosis;
};
using testing::ChannelErrors;  // the synthetic scalar profile plus per-channel bounds (roll ≫ line of sight)

Attempt Try(const Scenario& s, GainSource gain = GainSource::kTracking, bool diagnose_if_feasible = false) {
  const guidance::NominalTrajectory nominal = guidance::SimulateNominal(s);
  const errormodel::ErrorProfile errors = ChannelErrors(s, nominal);
  const FunnelProblem p(s, nominal, errors, NonlinearityChannel::kDirect, gain);
  const auto backend = sdp::MakeSdpaBackend();
  QProblemInput in;
  for (const auto& nb : ComputeNodeBounds(p, *backend, {})) {
    in.bound.push_back(nb.Q_max);
    in.R_max.push_back(nb.R_max);
  }
  in.gamma.assign(p.num_nodes() - 1, 0.0);
  Attempt a;
  a.sol = SolveQProblem(p, in, *backend, {});
  if (!a.sol.ok() || diagnose_if_feasible) a.diagnosis = DiagnoseQProblem(p, in, *backend, {});
  return a;
}

// The diagnosis of an infeasible `a`: its binding family, or nullptr (a failure is recorded).
const FamilyRelaxation* Binding(const Attempt& a) {
  if (a.sol.ok() || !a.diagnosis.solved || a.diagnosis.needed.empty()) {
    ADD_FAILURE() << "expected an infeasible, diagnosed Q-problem: " << a.sol.message << "; " << a.diagnosis.Summary();
    return nullptr;
  }
  return &a.diagnosis.needed.front();
}

// The small scenario with one setting changed.
template <typename Edit>
Scenario With(Edit edit) {
  Scenario s = SmallScenario();
  edit(s);
  return s;
}

// A torque limit too low for the tracking gain's funnel: the elastic re-solve names the control
// bound, and the suggested u_max makes the Q-problem feasible.
TEST(QProblemDiagnosis, NamesTheControlBoundAndItsTorqueLimitMakesTheQProblemFeasible) {
  const Attempt a = Try(With([](Scenario& s) { s.constraints.u_max_Nm = 1.2; }));
  const FamilyRelaxation* b = Binding(a);
  ASSERT_NE(b, nullptr);
  EXPECT_EQ(b->family, QConstraintFamily::kControl);
  EXPECT_TRUE(b->alone);
  EXPECT_EQ(b->setting, "constraints.u_max_Nm");
  EXPECT_NE(b->worst_constraint.find("control bound"), std::string::npos);
  ASSERT_GT(b->suggested, 1.2);
  // Not a blanket "raise it": measured 2.005 N m, a sufficient value (the elastic optimum is feasible
  // there), not the least; 1.81 before R_max took the largest |u_nom| of each node's two intervals.
  EXPECT_LT(b->suggested, 2.2);
  const double u = b->suggested * 1.01;
  EXPECT_TRUE(Try(With([u](Scenario& s) { s.constraints.u_max_Nm = u; })).sol.ok());
}

// The exit constraint's suggestion is its least feasible angle: the elastic re-solve minimises
// its slack alone, so just above the suggestion is feasible and just below is not.
TEST(QProblemDiagnosis, TheExitAngleItSuggestsIsTheLeastFeasibleOne) {
  const Attempt a = Try(With([](Scenario& s) { s.synthesis.terminal_pointing_deg = 1.0; }));
  const FamilyRelaxation* b = Binding(a);
  ASSERT_NE(b, nullptr);
  EXPECT_EQ(a.diagnosis.needed.size(), 1u) << a.diagnosis.Summary();
  EXPECT_EQ(b->family, QConstraintFamily::kExit);
  ASSERT_GT(b->suggested, 1.1);
  const double above = b->suggested * 1.01, below = b->suggested * 0.97;
  EXPECT_TRUE(Try(With([above](Scenario& s) { s.synthesis.terminal_pointing_deg = above; })).sol.ok());
  EXPECT_FALSE(Try(With([below](Scenario& s) { s.synthesis.terminal_pointing_deg = below; })).sol.ok());
}

// Too fast a decay: the decrease condition binds, and the decay rate it suggests was re-solved
// feasible (and is below the one asked for).
TEST(QProblemDiagnosis, NamesTheDecreaseConditionAndAFeasibleDecayRate) {
  const Attempt a = Try(With([](Scenario& s) { s.synthesis.decay_rate_per_s = 0.2; }));
  const FamilyRelaxation* b = Binding(a);
  ASSERT_NE(b, nullptr);
  EXPECT_EQ(b->family, QConstraintFamily::kDecrease);
  ASSERT_TRUE(std::isfinite(b->suggested)) << b->advice;
  EXPECT_GT(b->suggested, 0.0);
  EXPECT_LT(b->suggested, 0.2);
  const double lv = b->suggested;
  EXPECT_TRUE(Try(With([lv](Scenario& s) { s.synthesis.decay_rate_per_s = lv; })).sol.ok());
}

// A feasible Q-problem needs no slack in any family (the slacks are not spent where nothing binds).
TEST(QProblemDiagnosis, AFeasibleProblemNeedsNoSlack) {
  for (const GainSource gain : {GainSource::kTracking, GainSource::kLmi}) {
    const Attempt a = Try(SmallScenario(), gain, true);
    ASSERT_TRUE(a.sol.ok()) << EnumName(gain) << ": " << a.sol.message;
    ASSERT_TRUE(a.diagnosis.solved) << a.diagnosis.status;
    EXPECT_TRUE(a.diagnosis.needed.empty()) << EnumName(gain) << ": " << a.diagnosis.Summary();
  }
}

// The "iss" form (docs/theory.md § Bounded-disturbance form) is diagnosed the same way: too fast
// a decay names the decrease condition, and the decay rate it suggests was re-solved feasible.
TEST(QProblemDiagnosis, NamesTheDecreaseConditionInTheIssFormToo) {
  auto iss = [](double lv) {
    return With([lv](Scenario& s) {
      s.synthesis.formulation = Formulation::kIss;
      s.synthesis.decay_rate_per_s = lv;
    });
  };
  const Attempt a = Try(iss(0.2));
  const FamilyRelaxation* b = Binding(a);
  ASSERT_NE(b, nullptr);
  EXPECT_EQ(b->family, QConstraintFamily::kDecrease) << a.diagnosis.Summary();
  ASSERT_TRUE(std::isfinite(b->suggested)) << b->advice;
  EXPECT_LT(b->suggested, 0.2);
  EXPECT_TRUE(Try(iss(b->suggested)).sol.ok());
}

// The γ-iteration reports the diagnosis: one line that leads with the binding family and the
// setting to change.
TEST(QProblemDiagnosis, TheGammaIterationMessageLeadsWithTheBindingFamily) {
  Scenario s = SmallScenario();
  s.constraints.u_max_Nm = 1.2;
  const guidance::NominalTrajectory nominal = guidance::SimulateNominal(s);
  const errormodel::ErrorProfile errors = ChannelErrors(s, nominal);
  const FunnelProblem p(s, nominal, errors, NonlinearityChannel::kDirect, GainSource::kTracking);
  GammaIterationOptions o;
  o.threads = 2;
  const FunnelSynthesis syn = RunGammaIteration(p, *sdp::MakeSdpaBackend(), o);
  ASSERT_FALSE(syn.converged);
  ASSERT_TRUE(syn.diagnosis.has_value());
  EXPECT_NE(syn.message.find("binding constraint: control bound"), std::string::npos) << syn.message;
  EXPECT_NE(syn.message.find("constraints.u_max_Nm"), std::string::npos) << syn.message;
  EXPECT_EQ(syn.message.find('\n'), std::string::npos);
}

}  // namespace
}  // namespace rcvs::funnel
