#!/usr/bin/env bash
# Loads a sample_data.json of trainval's size (default 1000 MB) with `tbp check` and reports
# its time and peak memory against the same world before it was grown
# (tests/nuscenes/large_table_test.py; ctest's tbp_large_table runs it at 64 MB).
# Usage: scripts/large_table.sh [megabytes] [build folder]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
megabytes=${1:-1000}
build=${2:-$root/build}
exec /usr/bin/python3 "$root/tests/nuscenes/large_table_test.py" --tool "$build/bin/tbp" \
  --scratch "$build/large_table_$megabytes" --megabytes "$megabytes" --max-ratio 1.5
