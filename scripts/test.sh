#!/usr/bin/env bash
# Installs the dependencies, builds (Release) and runs the whole test suite.
# --sanitize: the same suite built with AddressSanitizer + UndefinedBehaviorSanitizer (the
# `sanitize` preset, build/sanitize; halts on the first report).  Not part of CI: it takes far
# longer (README § Building by hand: 17 min to build and 33 min to test on a 2-core machine).
set -euo pipefail
cd "$(dirname "$0")/.."
preset=release
for arg in "$@"; do
  case "$arg" in
    --sanitize) preset=sanitize ;;
    *) echo "scripts/test.sh: unknown argument '$arg' (expected --sanitize or nothing)" >&2; exit 2 ;;
  esac
done
bash scripts/install-deps.sh
# ON, not AUTO: a suite without its tests or Python module must fail here, not pass empty.  The
# tree scripts/run.sh configured (without the test packages) is reconfigured and reused.
extra=(-DRCVS_BUILD_TESTS=ON -DRCVS_WITH_PYTHON=ON)
if [ "$preset" = release ]; then extra+=(-DRCVS_BUILD_BENCH=ON); fi
cmake --preset "$preset" "${extra[@]}"
cmake --build --preset "$preset" -j 2
ctest --preset "$preset"
