// Propagation throughput: RK4 steps per second of the attitude model (Eq. 57, MRP with
// shadow switching) together with the closed-form HCW relative orbit, and of the 12-state
// two-body truth model.  Reported as items/s = steps/s.
#include <benchmark/benchmark.h>

#include "core/scenario.h"
#include "dynamics/attitude.h"
#include "dynamics/integrator.h"
#include "dynamics/mrp.h"
#include "dynamics/truth.h"
#include "guidance/controller.h"
#include "guidance/pointing.h"

namespace rcvs {
namespace {

// Torque-free attitude + HCW position at every step (what a Monte Carlo run propagates).
void BM_AttitudePlusHcwRk4(benchmark::State& state) {
  const Scenario s = DefaultScenario();
  Mat3 J;
  J << 900, 10, -5, 10, 700, 20, -5, 20, 500;
  const dynamics::RigidBody body(J);
  const dynamics::HcwPassiveOrbit hcw = dynamics::MakeHcwOrbit(s);
  const double h = 0.01;
  auto f = [&](double, const Vec6& x) { return body.AttitudeRhs(x, Vec3(0.01, -0.02, 0.005)); };
  Vec6 x;
  x << 0.1, 0.2, -0.1, 0.01, 0.02, 0.005;
  double t = 0.0;
  Vec3 r_sum = Vec3::Zero();
  for (auto _ : state) {
    x = dynamics::Rk4Step(f, t, x, h);
    x.head<3>() = dynamics::MrpToShortSet(x.head<3>());
    r_sum += hcw.Position(t);
    t += h;
    benchmark::DoNotOptimize(x);
    benchmark::DoNotOptimize(r_sum);
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_AttitudePlusHcwRk4);

// The nominal closed loop: the tracking law and the pointing reference evaluated at every RK4 stage.
void BM_NominalClosedLoopRk4(benchmark::State& state) {
  const Scenario s = DefaultScenario();
  const guidance::PointingGuidance g(s);
  const dynamics::RigidBody body(s.ego.inertia_kg_m2);
  const guidance::TrackingLaw law(s.ego.inertia_kg_m2, guidance::TrackingLawOptions::FromScenario(s));
  auto f = [&](double t, const Vec6& x) {
    return body.AttitudeRhs(x, law.Torque(x.head<3>(), x.tail<3>(), g.Reference(t)));
  };
  Vec6 x;
  x << g.InitialSigmaBN(), g.InitialOmegaBN_B();
  double t = 0.0;
  for (auto _ : state) {
    x = dynamics::Rk4Step(f, t, x, 0.01);
    t += 0.01;
    if (t > 50.0) t = 0.0;
    benchmark::DoNotOptimize(x);
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_NominalClosedLoopRk4);

// Two-body truth model (target + ego, 12 states), fixed-step RK4 at 0.1 s.
void BM_TwoBodyTruthRk4(benchmark::State& state) {
  dynamics::GravityModel g;
  g.use_j2 = state.range(0) != 0;
  const dynamics::InertialState tgt = dynamics::CircularOrbitState(g.mu, 6.878e6, 0.9, 0.0, 0.0);
  Vec12 x;
  x << tgt.r_N, tgt.v_N, tgt.r_N + Vec3(10, 20, 5), tgt.v_N + Vec3(0.01, 0.0, -0.01);
  auto f = [&](double, const Vec12& y) {
    Vec12 d;
    d.head<6>() = dynamics::TwoBodyRhs(y.head<6>(), g);
    d.tail<6>() = dynamics::TwoBodyRhs(y.tail<6>(), g);
    return d;
  };
  double t = 0.0;
  for (auto _ : state) {
    x = dynamics::Rk4Step(f, t, x, 0.1);
    t += 0.1;
    benchmark::DoNotOptimize(x);
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_TwoBodyTruthRk4)->Arg(0)->Arg(1);

}  // namespace
}  // namespace rcvs
