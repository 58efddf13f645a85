#!/usr/bin/env bash
# Installs what the run needs (scripts/install-deps.sh --run: not the test-only packages),
# builds it (Release: the CLI and its libraries; scripts/test.sh later installs the rest and
# builds the tests, benchmarks and the Python module in the same tree, reusing these objects)
# and runs `rcvs run` on the default scenario.
# Extra arguments are passed to `rcvs run` (e.g. --scenario FILE --out DIR).
# Ends with a table of each phase's wall time (README § First run).
set -euo pipefail
cd "$(dirname "$0")/.."
phases=()
phase() {  # phase NAME COMMAND...: runs COMMAND and records its wall time
  local name=$1 t0=$SECONDS
  shift
  "$@"
  phases+=("$(printf '%-34s %5d s' "$name" $((SECONDS - t0)))")
}
phase "install packages" bash scripts/install-deps.sh --run
phase "configure" cmake --preset release
phase "build (rcvs)" cmake --build --preset release -j 2 --target rcvs
phase "rcvs run" ./build/release/rcvs run "$@"
echo "run.sh: wall time by phase"
printf '  %s\n' "${phases[@]}"
