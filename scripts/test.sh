#!/usr/bin/env bash
# README command 2: set up, build (RelWithDebInfo) and run the whole test suite.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/scripts/setup.sh"
"$root/scripts/build.sh" build-tests RelWithDebInfo -DPOLYELASTIC_BUILD_BENCH=OFF
cd "$root/build-tests"
ctest --output-on-failure -j "$(nproc 2>/dev/null || echo 2)"
