#!/usr/bin/env bash
# Speed-up of `rcvs sweep` on 2 MPI ranks over 1 rank, on the tiny sweeps of bench/sweep/ (the CI
# sweep, whose four cases share one upstream, and four cases that share nothing).  Both rank
# counts run in this one script, one after the other, on the same machine; the ratio is
# time(1 rank) / time(2 ranks); the rank occupancy says how much of that time the ranks were busy
# (on a machine other work also loads, the speed-up is bounded by the share of the cores this
# job gets, whatever the scheduling).  Each rank count runs `repeats` times (default 3), the two
# alternating, and the fastest run counts, the usual guard against a moment of other load on the
# machine; each run also reports the CPU time the hypervisor stole from this virtual machine.  Two ratios:
# end to end (mpirun's whole process time) and the sweep's own wall time from summary.json.
# Usage: bench/sweep_speedup.sh [build dir] [repeats] (default build/release 3).
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build/release}
repeats=${2:-3}
rcvs="$(realpath "$build/rcvs")"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
work=$(mktemp -d /tmp/rcvs_sweep_bench.XXXXXX)
trap 'rm -rf "$work"' EXIT
cp bench/sweep/*.toml "$work/"
echo "machine: $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg)"
# CPU time the hypervisor gave to other guests (the "steal" column of /proc/stat), in seconds:
# on a virtual machine it slows a run by an amount no scheduling controls, so each run reports it.
steal() { awk '/^cpu /{print $9 / 100}' /proc/stat; }
for sweep in tiny_sweep tiny_independent; do
  declare -A seconds=() best_steal=()
  # The rank counts alternate (1, 2, 1, 2, ...), so that a slow spell of the machine falls on both.
  for ((r = 1; r <= repeats; ++r)); do
    for ranks in 1 2; do
      out="$work/$sweep.$ranks"
      rm -rf "$out"
      s0=$(steal)
      start=$(date +%s.%N)
      status=0
      mpirun -n "$ranks" --oversubscribe --bind-to none "$rcvs" sweep --sweep "$work/$sweep.toml" --out "$out" \
        --threads 2 --quiet >"$work/log.txt" 2>&1 || status=$?
      end=$(date +%s.%N)
      t=$(python3 -c "print($end - $start)")
      st=$(python3 -c "print(round($(steal) - $s0, 1))")
      printf '%-18s %d rank(s), run %d: %6.1f s (exit %d; CPU stolen by the host %s s)\n' "$sweep" "$ranks" "$r" "$t" "$status" "$st"
      if [[ -z "${seconds[$ranks]:-}" ]] || python3 -c "import sys; sys.exit(0 if $t < ${seconds[$ranks]} else 1)"; then
        seconds[$ranks]=$t
        best_steal[$ranks]=$st
        rm -rf "$out.best" && cp -r "$out" "$out.best"
      fi
    done
  done
  for ranks in 1 2; do
    out="$work/$sweep.$ranks"
    rm -rf "$out" && mv "$out.best" "$out"
    printf '%-18s %d rank(s): fastest of %d %6.1f s (stolen %s s)\n' "$sweep" "$ranks" "$repeats" "${seconds[$ranks]}" "${best_steal[$ranks]}"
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
  printf '%-18s speed-up 2 ranks / 1 rank: %.2fx end to end (load now %s)\n' "$sweep" \
    "$(python3 -c "print(${seconds[1]} / ${seconds[2]})")" "$(cut -d' ' -f1 /proc/loadavg)"
  # The sweep's own wall time (summary.json: from the start of scheduling to the last case's
  # end) leaves out what mpirun adds whatever the number of ranks: MPI start-up and loading
  # (~1.5 s here) and, when a case failed (the CI sweep's infeasible one, exit status non-zero),
  # the job's abort (~2 s).
  python3 - "$sweep" "$work/$sweep.1/summary.json" "$work/$sweep.2/summary.json" <<'PY'
import json, sys
t1, t2 = (json.load(open(f))["wall_time_s"] for f in sys.argv[2:4])
print("%-18s sweep wall time (summary.json) %.1f s / %.1f s: speed-up %.2fx" % (sys.argv[1], t1, t2, t1 / t2))
PY
done
