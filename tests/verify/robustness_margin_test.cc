// The robustness margin (verify/robustness_margin.h), on the small fixed-gain certificate of
// provenance_certificate.h.
#include "verify/robustness_margin.h"

#include <cmath>
#include <cstdio>
#include <memory>
#include <string>

#include <gtest/gtest.h>

#include "core/error.h"
#include "funnel/certificate.h"
#include "sdp/solver.h"
#include "verify/provenance_certificate.h"

namespace rcvs::verify {
namespace {

// The robustness margin (docs/theory.md § Robustness margin): at the reported factor the funnel is
// still a proof (multipliers re-chosen, the vertex proof), at the first failing factor it is
// not, a funnel that is no proof at all has margin 0, and the design's margin (the final
// Q-problem re-solved) is at least the funnel's up to its 5 % grid.
TEST(Robustness, TheMarginIsAProofAtItsFactorAndNotAboveIt) {
  const auto& c = testing::ProvenanceSmall();
  const funnel::FunnelProblem p(c.s, c.nominal, testing::Errors(c.s, c.nominal), funnel::NonlinearityChannel::kDirect, funnel::GainSource::kTracking);
  const funnel::QProblemSolution sol = funnel::FunnelSolutionFromJson(p, c.funnel, "funnel.json");
  const funnel::FunnelBounds b = funnel::FunnelBoundsFromJson(p, c.funnel, "funnel.json");
  const auto sdpa = sdp::MakeSdpaBackend();
  const RobustnessMargin m = ComputeRobustnessMargin(p, b.bound, b.R_max, sol, *sdpa, {});
  EXPECT_GE(m.factor, 1.0);
  EXPECT_TRUE(HoldsWithErrorScale(p, b.bound, b.R_max, sol, m.factor, *sdpa, {}));
  ASSERT_TRUE(std::isfinite(m.failing)) << "the margin is below 8 on this funnel";
  std::string why;
  EXPECT_FALSE(HoldsWithErrorScale(p, b.bound, b.R_max, sol, m.failing, *sdpa, {}, &why));
  EXPECT_EQ(why, m.limit);
  EXPECT_LE(m.failing, m.factor * 1.0101);
  std::printf("funnel margin %.4f (fails at %.4f: %s), %d proofs\n", m.factor, m.failing, m.limit.c_str(), m.evaluations);

  funnel::QProblemSolution shrunk = sol;
  shrunk.Q[2] *= 0.5;  // Q̇ jumps: the decrease condition of intervals 1 and 2 no longer holds
  const RobustnessMargin none = ComputeRobustnessMargin(p, b.bound, b.R_max, shrunk, *sdpa, {});
  EXPECT_EQ(none.factor, 0.0);
  EXPECT_EQ(none.failing, 1.0);

  const RobustnessMargin design = ComputeSynthesisMargin(p, b.bound, b.R_max, sol, *sdpa, {});
  EXPECT_GE(design.factor, m.factor / 1.06);
  std::printf("design margin %.4f (fails at %.4f: %s)\n", design.factor, design.failing, design.limit.c_str());
}

// The bisection: the factor is bracketed and bisected to the tolerance, and a factor whose
// constants cannot be posed (RunError: e.g. the fixed gain's error torque alone exceeding the
// room) is a failing factor whose message is the limit, not an error of verify.
TEST(Robustness, TheBisectionTreatsAFactorThatCannotBePosedAsFailing) {
  auto holds = [](double f, std::string* why) {
    if (f > 3.0) throw RunError("synthesis: the error torque alone exceeds the room");
    if (f > 2.5) *why = "decrease";
    return f <= 2.5;
  };
  const RobustnessMargin m = BisectMargin(holds, 8.0, 0.01);
  EXPECT_LE(m.factor, 2.5);
  EXPECT_GE(m.factor, 2.5 / 1.0101);
  auto poser = [](double f, std::string*) -> bool {
    if (f > 1.7) throw RunError("synthesis: the error torque alone exceeds the room");
    return true;
  };
  const RobustnessMargin t = BisectMargin(poser, 8.0, 0.01);
  EXPECT_GE(t.factor, 1.7 / 1.0101);
  EXPECT_LE(t.factor, 1.7);
  EXPECT_EQ(t.limit, "synthesis: the error torque alone exceeds the room");
}

}  // namespace
}  // namespace rcvs::verify
