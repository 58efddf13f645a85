#!/usr/bin/env bash
# Installs the dependencies, builds (Release) and runs the whole test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cmake --preset release
cmake --build --preset release -j 2
ctest --preset release
