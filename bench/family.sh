#!/usr/bin/env bash
# The family of scenarios/family/ through the whole pipeline with the default synthesis settings
# (sweeps/family.toml: a dataset, a CNN and the learned error model per scenario, the funnel, 1000
# model-error Monte Carlo runs and 10 vision-in-the-loop runs each), then one line per case:
# status, the stage and reason of a failure, gain schedule, the design search's chosen values
# (docs/funnel.md § Design search), entry volume, certified terminal
# pointing bound and the measured terminal errors.  ~5 min per case on 2 cores (most of it the
# dataset and the CNN; a re-run reuses them from the sweep's store).
# Usage: bench/family.sh [out dir] (default runs/family) [build dir] (default build/release).
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-runs/family}
build=${2:-build/release}
start=$(date +%s)
"$build/rcvs" sweep --sweep sweeps/family.toml --out "$out" --threads 2 --jobs 1 --quiet || true
/usr/bin/python3 - "$out" <<'PY'
import json, pathlib, sys
out = pathlib.Path(sys.argv[1])
ok = 0
cases = sorted((out / "cases").glob("*/case.json"))
for c in cases:
    d = json.loads(c.read_text())
    name, status = d["name"], d["status"]
    ok += status == "passed" and bool(d.get("certified"))
    line = f"{name:24s} {status:7s}"
    run = c.parent
    fj = run / "funnel.json"
    if fj.exists():
        f = json.loads(fj.read_text())
        line += f" gain {f.get('gain_schedule', 'lmi'):8s} channel {f.get('nonlinearity_channel', '?'):6s}"
        d = f.get("design")
        if d:  # docs/funnel.md § Design search
            ch = ", ".join(f"{k.split('.')[-1]} {v:.4g}" for k, v in d["chosen"].items()) or "as given"
            line += f" design: {ch} ({len(d['attempts'])} syntheses, {sum(a['seconds'] for a in d['attempts']):.0f} s)"
    if d.get("entry_volume") is not None:
        line += f" entry {d['entry_volume']:.3e}"
    vj = run / "verify.json"
    if vj.exists():
        v = json.loads(vj.read_text())
        tb = v.get("terminal_pointing", {}).get("certified_bound_deg")
        if tb is not None:
            line += f" bound {tb:.2f} deg"
        for camp in ("model", "vision", "vision_baseline"):
            m = v.get("monte_carlo", {}).get(camp)
            if m:
                t = m["terminal_pointing_error_deg"]
                line += f" | {camp} {m['fraction_in_funnel']*100:.0f}% in, terminal {t['median']:.3f}/{t['max']:.3f} deg"
    if status != "passed":
        line += f" | {d.get('failed_stage')}: {(d.get('reason') or '')[:160]}"
    print(line)
print(f"certified: {ok}/{len(cases)}")
PY
echo "bench/family.sh: $(( $(date +%s) - start )) s"
