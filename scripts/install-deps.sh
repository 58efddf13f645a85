#!/usr/bin/env bash
# Installs the Debian packages RCVS needs: all of them, or with --run only those `rcvs run`
# needs (scripts/run.sh: the first run does not wait for the test-only packages, chromium
# above all).  Idempotent and non-interactive; run as root (or with sudo) on Debian 12.
set -euo pipefail

# What `rcvs run` needs: the compiler and the libraries the CLI links, gnuplot for the report's
# figures, and Open MPI (the CLI is built with it, docs/sweep.md).
RUN_PACKAGES=(
  # build
  build-essential cmake ninja-build pkg-config git
  # core: linear algebra, CLI, files, logging
  libeigen3-dev libcli11-dev nlohmann-json3-dev libtomlplusplus-dev libspdlog-dev libfmt-dev
  # SDP solvers (funnel synthesis)
  libsdpa-dev libdsdp-dev liblapack-dev libblas-dev
  # rendering: ray tracer, Earth texture, PNG/JPEG I/O
  libembree-dev xplanet-images libstb-dev
  # target meshes (OBJ, glTF 2.0, STL, PLY): read only by src/render/mesh_file.cc
  libassimp-dev
  # perception: CNN training and inference
  libtorch-dev
  # report: figures (gnuplot pngcairo/svg terminals)
  gnuplot-nox
  # sweeps and split verification over MPI ranks (docs/sweep.md)
  libopenmpi-dev openmpi-bin
)
# What the tests, benchmarks and the Python module add (scripts/test.sh installs them).
TEST_PACKAGES=(
  # tests and benchmarks
  libgtest-dev libgmock-dev libbenchmark-dev
  # the exact oracle of the SDP tests
  python3-cvxopt python3-numpy
  # the report test's headless-browser page check
  chromium
  # the Python module rcvs (pybind11, for /usr/bin/python3) and its example's plots
  pybind11-dev python3-dev python3-matplotlib
)

PACKAGES=("${RUN_PACKAGES[@]}" "${TEST_PACKAGES[@]}")
case "${1:-}" in
  --run) PACKAGES=("${RUN_PACKAGES[@]}") ;;
  "") ;;
  *) echo "install-deps: unknown argument '$1' (expected --run or nothing)" >&2; exit 2 ;;
esac

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ "${#missing[@]}" -eq 0 ]; then
  echo "install-deps: all ${#PACKAGES[@]} packages already installed"
  exit 0
fi

echo "install-deps: installing ${#missing[@]} packages: ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
echo "install-deps: done"
