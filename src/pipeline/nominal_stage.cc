// rcvs nominal: the nominal trajectory {x̄(t), ū(t)} → nominal.csv (docs/nominal.md).
#include <cstdio>

#include "pipeline/pipeline.h"
#include "core/io.h"
#include "core/log.h"
#include "guidance/nominal.h"
#include "guidance/pointing.h"

namespace rcvs::pipeline {

int RunNominalStage(const RunContext& ctx) {
  Stopwatch clock;
  const guidance::NominalTrajectory traj = guidance::SimulateNominal(ctx.scenario);
  const guidance::NominalSummary sum = guidance::SummarizeNominal(ctx.scenario, traj);
  const auto path = ctx.out_dir / "nominal.csv";
  guidance::WriteNominalCsv(path, traj);
  spdlog::info("nominal: {} rows written to {} in {:.3f} s", traj.samples.size(), path.string(), clock.Seconds());
  if (!ctx.quiet) {
    std::printf("nominal trajectory (%zu rows, %s)\n", traj.samples.size(), path.c_str());
    const guidance::SlewPlan plan = guidance::PlanSlew(ctx.scenario);
    if (plan.replanned()) {
      // docs/nominal.md § Torque budget.
      std::printf("  slew time             %.2f s (guidance.slew_time_s = %.2f s peaks at %.4f N m, above the budget "
                  "%.4f N m = guidance.nominal_torque_share x u_max%s)\n",
                  plan.slew_time_s, plan.requested_s, plan.requested_peak_Nm, plan.budget_Nm,
                  plan.within_budget() ? "" : "; the longest slew in range does not meet it either");
    }
    if (sum.time_within_0p1deg_s >= 0.0) {
      std::printf("  target within 0.1 deg of the boresight from t = %.2f s\n", sum.time_within_0p1deg_s);
    } else {
      std::printf("  target within 0.1 deg of the boresight: never\n");
    }
    std::printf("  final pointing error  %.3e deg\n", sum.final_pointing_error_deg);
    std::printf("  peak torque           %.4f N m (limit %.4f)%s\n", sum.peak_torque_Nm, ctx.scenario.constraints.u_max_Nm,
                sum.saturated ? ", saturated" : "");
    std::printf("  peak rate             %.5f rad/s (limit %.5f)\n", sum.peak_rate_rad_s,
                ctx.scenario.constraints.omega_max_rad_s);
    std::printf("  max pointing error    %.3f deg, min range %.2f m\n", sum.max_pointing_error_deg, sum.min_range_m);
    std::printf("  acceptance            %s\n", sum.passed ? "passed" : sum.message.c_str());
  }
  if (!sum.passed) {
    spdlog::error("nominal: {}", sum.message);
    return 1;
  }
  return 0;
}

}  // namespace rcvs::pipeline
