#!/usr/bin/env bash
# Installs the dependencies, builds (Release: the CLI, the libraries and the Python module in
# build/release/python, docs/python.md) and runs `rcvs run` on the default scenario.
# Extra arguments are passed to `rcvs run` (e.g. --scenario FILE --out DIR).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cmake --preset release
# Only what the run needs (the CLI and the Python module); scripts/test.sh builds the rest into
# the same tree, reusing these objects.
targets=(rcvs)
if grep -q '^RCVS_WITH_PYTHON:BOOL=ON' build/release/CMakeCache.txt 2>/dev/null; then targets+=(rcvs_python); fi
cmake --build --preset release -j 2 --target "${targets[@]}"
./build/release/rcvs run "$@"
