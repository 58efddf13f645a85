#!/usr/bin/env bash
# Mutation harness of the certificate path: applies each mutation of scripts/mutations.txt,
# rebuilds the test binaries and runs the ctest label `certificate` (docs/verify.md § How the
# verifier itself is tested).  Not part of ctest; two workers, 18 min on 2 cores for the 69.  Flags: scripts/mutate.py --help.
# Needs a configured build: cmake --preset release.
set -euo pipefail
cd "$(dirname "$0")/.."
exec /usr/bin/python3 scripts/mutate.py "$@"
