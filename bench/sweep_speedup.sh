#!/usr/bin/env bash
# Speed-up of `rcvs sweep` on 2 MPI ranks over 1 rank, on the tiny sweeps of bench/sweep/ (the CI
# sweep, whose four cases share one upstream, and four cases that share nothing).  Both rank
# counts run in this one script, one after the other, on the same machine; the ratio is
# time(1 rank) / time(2 ranks); the rank occupancy says how much of that time the ranks were busy
# (on a machine other work also loads, the speed-up is bounded by the share of the cores this
# job gets, whatever the scheduling).  Usage: bench/sweep_speedup.sh [build dir] (default build/release).
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build/release}
rcvs="$(realpath "$build/rcvs")"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
work=$(mktemp -d /tmp/rcvs_sweep_bench.XXXXXX)
trap 'rm -rf "$work"' EXIT
cp bench/sweep/*.toml "$work/"
echo "machine: $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg)"
for sweep in tiny_sweep tiny_independent; do
  declare -A seconds=()
  for ranks in 1 2; do
    out="$work/$sweep.$ranks"
    start=$(date +%s.%N)
    status=0
    mpirun -n "$ranks" --oversubscribe --bind-to none "$rcvs" sweep --sweep "$work/$sweep.toml" --out "$out" \
      --threads 2 --quiet || status=$?
    end=$(date +%s.%N)
    seconds[$ranks]=$(python3 -c "print($end - $start)")
    printf '%-18s %d rank(s): %6.1f s (exit %d)\n' "$sweep" "$ranks" "${seconds[$ranks]}" "$status"
  done
  # The two summaries must agree but for wall times and ranks.
  if ! python3 - "$work/$sweep.1/summary.json" "$work/$sweep.2/summary.json" <<'PY'
import json, sys
def norm(path):
    s = json.load(open(path))
    s.pop("wall_time_s"); s.pop("ranks")
    for c in s["cases"]: c.pop("wall_time_s", None)
    return s
sys.exit(0 if norm(sys.argv[1]) == norm(sys.argv[2]) else 1)
PY
  then
    echo "$sweep: the 1-rank and 2-rank summaries differ" >&2
    exit 1
  fi
  # Rank occupancy: the cases' wall time over ranks x the sweep's wall time (1: no rank idle).
  for ranks in 1 2; do
    python3 - "$work/$sweep.$ranks" "$ranks" "${seconds[$ranks]}" <<'PY'
import glob, json, sys
busy = sum(json.load(open(f))["wall_time_s"] for f in glob.glob(sys.argv[1] + "/cases/*/case.json"))
print("%-18s %s rank(s): cases busy %.1f s, rank occupancy %.2f" % (sys.argv[1].split("/")[-1].split(".")[0], sys.argv[2], busy, busy / (int(sys.argv[2]) * float(sys.argv[3]))))
PY
  done
  printf '%-18s speed-up 2 ranks / 1 rank: %.2fx (load now %s)\n' "$sweep" \
    "$(python3 -c "print(${seconds[1]} / ${seconds[2]})")" "$(cut -d' ' -f1 /proc/loadavg)"
done
