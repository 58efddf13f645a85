#!/usr/bin/env bash
# Installs every Debian package RCVS needs. Idempotent and non-interactive; run as root
# (or with sudo) on Debian 12. Later stages add their packages to PACKAGES below.
set -euo pipefail

PACKAGES=(
  # build
  build-essential cmake ninja-build pkg-config git
  # core: linear algebra, CLI, files, logging
  libeigen3-dev libcli11-dev nlohmann-json3-dev libtomlplusplus-dev libspdlog-dev libfmt-dev
  # tests and benchmarks
  libgtest-dev libgmock-dev libbenchmark-dev
  # SDP solvers (funnel synthesis) and the exact oracle used by the tests
  libsdpa-dev libdsdp-dev liblapack-dev libblas-dev python3-cvxopt python3-numpy
  # rendering: ray tracer, Earth texture, PNG/JPEG I/O
  libembree-dev xplanet-images libstb-dev
  # target meshes (OBJ, glTF 2.0, STL, PLY): read only by src/render/mesh_file.cc
  libassimp-dev
  # perception: CNN training and inference
  libtorch-dev
  # report: figures (gnuplot pngcairo/svg terminals) and the headless-browser page check
  gnuplot-nox chromium
  # the Python module rcvs (pybind11, for /usr/bin/python3) and its example's plots
  pybind11-dev python3-dev python3-matplotlib   # (python3-numpy: above)
  # sweeps and split verification over MPI ranks (docs/sweep.md)
  libopenmpi-dev openmpi-bin
)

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
