#!/usr/bin/env bash
# README command 1: set up, build (Release) and run the main job on shipped
# data: an inversion of data/examples/measured-dodecahedra.csv with the paper's
# Table 1 dodecahedra calibration.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/scripts/setup.sh"
"$root/scripts/build.sh" build Release -DPOLYELASTIC_BUILD_TESTS=OFF >/dev/null
"$root/build/apps/polyelastic" invert \
  --calibration "$root/data/calibrations/paper-table1-dodecahedra.json" \
  --measurements "$root/data/examples/measured-dodecahedra.csv"
