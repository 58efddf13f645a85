// One stage run by every rank of a job (`rcvs verify` under mpirun): the ranks must agree on
// whether the stage runs, since its body gathers their work; rank 0's stamp check decides.
#include "core/cluster.h"
#include "core/log.h"
#include "pipeline/pipeline.h"

namespace rcvs::pipeline {

StageOutcome RunStageOnJob(const StageRunner& runner, const std::string& name, const RunContext& ctx) {
  if (ctx.job == nullptr || ctx.job->size() == 1) return runner.Run(name, ctx);
  const StageDef& def = runner.Find(name);
  if (ctx.job->is_root()) {
    const bool current = !ctx.force && runner.IsCurrent(def, ctx);
    ctx.job->Broadcast(current ? "skip" : "run");
    return runner.Run(name, ctx);  // skips exactly when `current` (nothing changed in between)
  }
  StageOutcome out{name};
  if (ctx.job->Broadcast("") == "skip") {
    out.skipped = true;
    out.status = 0;
    return out;
  }
  Stopwatch clock;
  out.status = def.run(ctx);  // writes nothing on this rank
  out.seconds = clock.Seconds();
  return out;
}

}  // namespace rcvs::pipeline
