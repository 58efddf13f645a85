"""RCVS from Python: certified robust vision-based attitude control (docs/python.md).

    import rcvs
    s = rcvs.Scenario.default().with_overrides({"verify.vision_runs": 0})
    rcvs.run(s, "runs/py")                       # every stage, cached as `rcvs run`
    f = rcvs.Funnel.load("runs/py/funnel.json", s)
    f.contains(10.0, f.nominal(10.0)[0])         # True: the nominal is inside the funnel

Scenario, the stage functions (run, nominal, dataset, train, errmodel, synthesize, verify,
report), Funnel, GainSchedule, propagate, render, PoseNet, PerceptionMap and the exceptions
InputError (bad input; the CLI's exit status 2) and RunError (a failed run; exit status 1) are
the C++ library's own, through the extension module rcvs._rcvs.
"""

from ._rcvs import (  # noqa: F401  (the public API)
    Funnel,
    GainSchedule,
    InputError,
    PerceptionMap,
    PoseNet,
    RunError,
    Scenario,
    dataset,
    errmodel,
    gyro_measurement,
    nominal,
    propagate,
    quiet,
    render,
    report,
    run,
    run_summary,
    set_quiet,
    stages,
    synthesize,
    train,
    verify,
)

__all__ = [name for name in dir() if not name.startswith("_")]
