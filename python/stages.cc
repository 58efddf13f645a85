// The pipeline from Python: rcvs.run and one function per stage, through the same cached stage
// runner as the CLI (src/pipeline/pipeline.h), with the GIL released while a stage runs.  Each
// returns the stage's outcome and its headline numbers (pipeline::StageSummary) as a dict.
#include <cstdio>
#include <filesystem>

#include <pybind11/stl.h>

#include "bindings.h"
#include "core/error.h"
#include "core/log.h"
#include "pipeline/pipeline.h"

namespace rcvs::python {

namespace {

namespace fs = std::filesystem;

// The checks of the CLI's common flags (MakeRunContext), with the Python names.
RunContext MakeContext(const py::object& scenario, const std::string& out, bool force, int threads) {
  RunContextRequest r;
  r.scenario = ScenarioArg(scenario);
  r.out_dir = out;
  r.threads = threads;
  r.force = force;
  r.option_prefix = "";
  return MakeRunContext(std::move(r));
}

// quiet for one call (None: the module's setting), restored afterwards even on an exception.
class QuietScope {
 public:
  explicit QuietScope(const py::object& quiet) : before_(LoggingQuiet()) {
    now_ = quiet.is_none() ? before_ : quiet.cast<bool>();
    InitLogging(now_);
  }
  ~QuietScope() {
    std::fflush(stdout);  // the stages print with printf: show it before Python prints more
    InitLogging(before_);
  }
  bool quiet() const { return now_; }

 private:
  bool before_, now_ = false;
};

py::dict OutcomeDict(const StageOutcome& o) {
  py::dict d;
  d["stage"] = o.name;
  d["status"] = o.status;
  d["passed"] = o.status == 0;
  d["skipped"] = o.skipped;
  d["seconds"] = o.seconds;
  return d;
}

py::dict RunOneStage(const std::string& stage, const py::object& scenario, const std::string& out, bool force,
                     int threads, const py::object& quiet) {
  RunContext ctx = MakeContext(scenario, out, force, threads);
  QuietScope q(quiet);
  ctx.quiet = q.quiet();
  StageOutcome outcome;
  nlohmann::json summary;
  {
    py::gil_scoped_release release;
    outcome = pipeline::MakeStageRunner().Run(stage, ctx);
    // A failed stage may have left no artifact to summarise; its status says it failed.
    try {
      summary = pipeline::StageSummary(stage, ctx);
    } catch (const InputError&) {
      if (outcome.status == 0) throw;
    }
  }
  py::dict d = OutcomeDict(outcome);
  if (summary.is_object()) d["summary"] = JsonToPython(summary);
  return d;
}

const char* kStageDoc = R"( stage: runs it in the run directory `out` through the cached stage runner
(skipped when its inputs are unchanged, unless force=True), as `rcvs {stage}` does.

Returns {"stage", "status" (0: the stage's acceptance checks passed; 1: they did not — the CLI's
exit status), "passed", "skipped", "seconds", "summary" (the stage's headline numbers read back
from its artifacts)}.  `scenario` is an rcvs.Scenario, a scenario file path or None (the built-in
default); quiet=None uses rcvs.set_quiet's setting.  rcvs.InputError for bad input
or missing upstream artifacts (the CLI's message), rcvs.RunError when the run fails.)";

}  // namespace

void RegisterStages(py::module_& m) {
  const struct {
    const char* name;
    const char* what;
  } stages[] = {
      {"nominal", "The nominal trajectory x̄(t), ū(t) → nominal.csv (docs/nominal.md)."},
      {"dataset", "The image sets S0, S1, S2 rendered along the nominal → dataset/ (docs/dataset.md)."},
      {"train", "The pose CNN trained on S0 → model.rcvsnet, training_curve.csv (docs/perception.md)."},
      {"errmodel", "The learned perception error model → error_model.json (docs/errormodel.md)."},
      {"synthesize", "The funnel synthesis (γ-iteration) → funnel.json, gains.csv (docs/funnel.md)."},
      {"verify", "The re-check of funnel.json and the Monte Carlo campaigns → verify.json (docs/verify.md)."},
      {"report", "The figures and report/report.html (docs/report.md)."},
  };
  for (const auto& s : stages) {
    std::string doc = std::string(s.what) + "\n\nThe " + s.name + kStageDoc;
    const auto at = doc.find("{stage}");
    doc.replace(at, 7, s.name);
    const std::string name = s.name;
    m.def(
        s.name,
        [name](const py::object& scenario, const std::string& out, bool force, int threads, const py::object& quiet) {
          return RunOneStage(name, scenario, out, force, threads, quiet);
        },
        py::arg("scenario"), py::arg("out") = "runs/default", py::arg("force") = false, py::arg("threads") = 2,
        py::arg("quiet") = py::none(), doc.c_str());
  }
  m.def(
      "run",
      [](const py::object& scenario, const std::string& out, bool force, const py::object& from_stage, int threads,
         const py::object& quiet) {
        RunContext ctx = MakeContext(scenario, out, force, threads);
        const std::string from = from_stage.is_none() ? "" : from_stage.cast<std::string>();
        QuietScope q(quiet);
        ctx.quiet = q.quiet();
        std::vector<StageOutcome> outcomes;
        nlohmann::json summary;
        {
          py::gil_scoped_release release;
          outcomes = pipeline::MakeStageRunner().RunAll(ctx, from);
          summary = pipeline::RunSummary(ctx.out_dir);
        }
        py::list stages;
        int status = 0;
        for (const auto& o : outcomes) {
          stages.append(OutcomeDict(o));
          if (o.status != 0) status = o.status;
        }
        py::dict d;
        d["status"] = status;
        d["passed"] = status == 0;
        d["stages"] = stages;
        d["summary"] = JsonToPython(summary);
        return d;
      },
      py::arg("scenario"), py::arg("out") = "runs/default", py::arg("force") = false, py::arg("from_stage") = py::none(),
      py::arg("threads") = 2, py::arg("quiet") = py::none(),
      R"(Every stage in order in the run directory `out`, skipping those whose inputs are unchanged, as
`rcvs run` does: force=True redoes all, from_stage="synthesize" redoes that stage and every later one.
Stops at the first stage whose status is not 0.

Returns {"status" (the first non-zero stage status, else 0), "passed", "stages" (one dict per stage
run: stage, status, passed, skipped, seconds), "summary" (the run's headline numbers, as `rcvs run`
prints them)}.  `scenario` is an rcvs.Scenario, a scenario file path or None (the built-in default).)");
  m.def(
      "stages", [] {
        std::vector<std::string> names;
        const StageRunner runner = pipeline::MakeStageRunner();  // a named object: stages() refers into it
        for (const auto& def : runner.stages()) names.push_back(def.name);
        return names;
      },
      "The stage names in data-flow order.");
  m.def(
      "run_summary", [](const std::string& run_dir) { return JsonToPython(pipeline::RunSummary(run_dir)); },
      py::arg("run_dir"), "The headline numbers of a run directory (what `rcvs run` prints at the end), as a dict.");
}

}  // namespace rcvs::python
