#!/usr/bin/env bash
# Sets up, builds and runs the main job: the default graph over its source, writing the
# run folder (manifest, outputs, latency profile) to out/demo (or $1).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
out=${1:-$root/out/demo}
bash "$root/scripts/build.sh"
"$root/build/bin/tbp" run --graph "$root/configs/demo.pbtxt" --out "$out" --profile
echo "demo: outputs in $out (open $out/profile.json in https://ui.perfetto.dev)"
