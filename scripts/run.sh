#!/usr/bin/env bash
# Installs the dependencies, builds (Release: the CLI, the libraries and the Python module in
# build/release/python, docs/python.md) and runs `rcvs run` on the default scenario.
# Extra arguments are passed to `rcvs run` (e.g. --scenario FILE --out DIR).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cmake --preset release
cmake --build --preset release -j 2
./build/release/rcvs run "$@"
