#!/usr/bin/env bash
# Installs the Debian packages polyelastic builds with, if any is missing.
# Idempotent: on a machine that has them all it only checks (dpkg-query).
set -euo pipefail
packages=(cmake g++ make libeigen3-dev libceres-dev libgsl-dev libcli11-dev libgtest-dev
          nlohmann-json3-dev libbenchmark-dev)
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
