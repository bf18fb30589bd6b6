#!/usr/bin/env bash
# Sets up, builds and runs the main job into out/demo (or $1):
#   1. generates the built-in synthetic nuScenes-format world and checks it,
#   2. writes its FIERY-protocol labels,
#   3. batch-processes it through the data stages (decode every camera) with the latency
#      profile,
#   4. runs the full TBP-Former graph (`tiny` size, PoseSync) over it: per-sample
#      segmentation / centerness / offset / flow / hdmap .npy files and the latency profile,
#   5. runs the engine demo graph, also profiled.
# The weights are seeded until a trained checkpoint ships (issue 7); metrics and pictures
# come with the evaluation (issue 6).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
out=${1:-$root/out/demo}
tbp=$root/build/bin/tbp
bash "$root/scripts/build.sh"
mkdir -p "$out"
"$tbp" generate --out "$out/world" --scenes 2 --samples-per-scene 10 --image-size 800x450 --seed 1
"$tbp" check --dataroot "$out/world" --version v1.0-mini
"$tbp" labels --dataroot "$out/world" --version v1.0-mini --split train --out "$out/labels"
"$tbp" run --graph "$root/configs/dataset_decode.pbtxt" --dataroot "$out/world" --version v1.0-mini \
  --split train --out "$out/decode" --profile
"$tbp" run --graph "$root/configs/tbp_former_tiny.pbtxt" --dataroot "$out/world" --version v1.0-mini \
  --split train --out "$out/tbp_former" --profile
"$tbp" run --graph "$root/configs/demo.pbtxt" --out "$out/engine" --profile
echo "demo: outputs in $out (world/, labels/, decode/, tbp_former/, engine/; open */profile.json in https://ui.perfetto.dev)"
