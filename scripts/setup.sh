#!/usr/bin/env bash
# Installs the Debian packages polyelastic builds with, if any is missing.
# Idempotent: on a machine that has them all it only checks (dpkg-query).
set -euo pipefail
packages=(cmake g++ make libeigen3-dev libceres-dev libgsl-dev libcli11-dev libgtest-dev
          nlohmann-json3-dev libbenchmark-dev)
# Optional (tests and extra commands; everything builds and runs without them,
# their tests skip with a message): VTK's Python module to read back the VTK
# files in tests/vis, gnuplot for `polyelastic plot`, LAMMPS for the round-trip
# test, Open MPI for the MPI campaign farming. SETUP_NO_OPTIONAL=1 skips them.
optional=(python3-vtk9 gnuplot-nox lammps libopenmpi-dev openmpi-bin)
# Extra packages a caller may ask for (e.g. lammps for the benchmarks).
packages+=("$@")
missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
if ((${#missing[@]})); then
  echo "setup: installing ${missing[*]}" >&2
  SUDO=""
  if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >&2
fi

if [ "${SETUP_NO_OPTIONAL:-0}" != 1 ]; then
  missing=()
  for p in "${optional[@]}"; do
    if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
      missing+=("$p")
    fi
  done
  if ((${#missing[@]})); then
    echo "setup: installing optional ${missing[*]}" >&2
    SUDO=""
    if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
    if ! { $SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq \
           --no-install-recommends "${missing[@]}" >&2; }; then
      echo "setup: warning: optional packages not installed (${missing[*]}); their tests will be skipped" >&2
    fi
  fi
fi
