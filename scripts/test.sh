#!/usr/bin/env bash
# Sets up, builds and runs the whole test suite through ctest (what CI runs).
# A skipped test fails the run too: every check in the suite must really run.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bash "$root/scripts/build.sh"
cd "$root/build"
log=$(mktemp)
trap 'rm -f "$log"' EXIT
ctest --output-on-failure -j "${TBP_JOBS:-$(nproc)}" --timeout 300 | tee "$log"
if grep -q '\*\*\*Skipped\|Not Run' "$log"; then
  echo "test.sh: some tests were skipped or did not run (see above); failing" >&2
  exit 1
fi
