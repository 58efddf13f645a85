#!/usr/bin/env bash
# Installs the dependencies, builds (Release: the CLI, the libraries and the Python module in
# build/release/python, docs/python.md) and runs `rcvs run` on the default scenario.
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
phase "install packages" bash scripts/install-deps.sh
phase "configure" cmake --preset release
# Only what the run needs (the CLI and the Python module); scripts/test.sh builds the rest into
# the same tree, reusing these objects.
targets=(rcvs)
if grep -q '^RCVS_WITH_PYTHON:BOOL=ON' build/release/CMakeCache.txt 2>/dev/null; then targets+=(rcvs_python); fi
phase "build (${targets[*]})" cmake --build --preset release -j 2 --target "${targets[@]}"
phase "rcvs run" ./build/release/rcvs run "$@"
echo "run.sh: wall time by phase"
printf '  %s\n' "${phases[@]}"
