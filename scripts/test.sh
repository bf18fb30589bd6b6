#!/usr/bin/env bash
# Sets up, builds and runs the whole test suite through ctest (what CI runs).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bash "$root/scripts/build.sh"
cd "$root/build"
ctest --output-on-failure -j "${TBP_JOBS:-$(nproc)}" --timeout 300
