// Integrators: RK4's fourth order, Dormand–Prince's error control, the post-step hook.
#include "dynamics/integrator.h"

#include <gtest/gtest.h>

#include "core/types.h"

namespace rcvs::dynamics {
namespace {

using V2 = Eigen::Vector2d;
V2 Oscillator(double, const V2& x) { return V2(x[1], -x[0]); }

TEST(Rk4, IsFourthOrder) {
  const V2 x0(1.0, 0.0);
  const double T = 10.0;
  const V2 exact(std::cos(T), -std::sin(T));
  const double e1 = (IntegrateRk4(Oscillator, 0.0, x0, T, 0.1) - exact).norm();
  const double e2 = (IntegrateRk4(Oscillator, 0.0, x0, T, 0.05) - exact).norm();
  EXPECT_NEAR(e1 / e2, 16.0, 1.0);
}

TEST(Rk4, LandsExactlyOnTheFinalTime) {
  // 1.05 / 0.1 is not an integer: the last step is shortened.
  auto f = [](double, const Eigen::Matrix<double, 1, 1>&) { return Eigen::Matrix<double, 1, 1>(1.0); };
  const auto x = IntegrateRk4(f, 0.0, Eigen::Matrix<double, 1, 1>(0.0), 1.05, 0.1);
  EXPECT_NEAR(x[0], 1.05, 1e-14);
}

TEST(Dopri, MeetsItsToleranceOnTheOscillator) {
  const V2 x0(1.0, 0.0);
  const double T = 20 * kPi;
  for (double tol : {1e-6, 1e-9, 1e-12}) {
    DopriOptions opt;
    opt.rtol = tol;
    opt.atol = tol;
    DopriStats st;
    const V2 x = IntegrateDopri(Oscillator, 0.0, x0, T, opt, &st);
    EXPECT_LT((x - V2(1.0, 0.0)).norm(), 200 * tol) << tol;
    EXPECT_GT(st.accepted, 10);
  }
}

TEST(Dopri, AppliesThePostStepHook) {
  int calls = 0;
  auto post = [&](V2&) { ++calls; };
  DopriStats st;
  IntegrateDopri(Oscillator, 0.0, V2(1.0, 0.0), 1.0, DopriOptions{}, &st, post);
  EXPECT_EQ(calls, st.accepted);
}

TEST(Dopri, ThrowsWhenTheStepBudgetIsExhausted) {
  DopriOptions opt;
  opt.max_steps = 3;
  opt.rtol = 1e-12;
  opt.atol = 1e-12;
  EXPECT_THROW(IntegrateDopri(Oscillator, 0.0, V2(1.0, 0.0), 100.0, opt), RunError);
}

}  // namespace
}  // namespace rcvs::dynamics
