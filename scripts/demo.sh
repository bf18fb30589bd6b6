#!/usr/bin/env bash
# Sets up, builds and runs the main job into out/demo (or $1):
#   1. generates the built-in synthetic nuScenes-format world and checks it,
#   2. writes its FIERY-protocol labels on the `tiny` model's grid (50 x 50 cells of 1 m),
#   3. batch-processes it through the data stages (decode every camera) with the latency
#      profile,
#   4. evaluates the shipped trained TBP-Former on it with `tbp eval`: the full tiny graph
#      (PoseSync + STPT, configs/tbp_former_tiny.pbtxt, models/tiny_tbp_former.pt): per-sample
#      outputs and instance maps, metrics.json / metrics.md and the latency profile,
#   5. evaluates the other shipped model, the Warp + 3D-conv ablation
#      (models/tiny_warp_conv3d.pt), for comparison,
#   6. draws a picture per sample and a video per scene of TBP-Former's predictions,
#   7. runs the engine demo graph, also profiled.
# The world is rendered at the training world's image size (256x144) with another seed, so
# none of its scenes was seen in training.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
out=${1:-$root/out/demo}
tbp=$root/build/bin/tbp
bash "$root/scripts/build.sh"
mkdir -p "$out"
"$tbp" generate --out "$out/world" --scenes 2 --samples-per-scene 10 --image-size 256x144 --seed 1
"$tbp" check --dataroot "$out/world" --version v1.0-mini
"$tbp" labels --dataroot "$out/world" --version v1.0-mini --split train --range 25 --resolution 1.0 \
  --out "$out/labels"
"$tbp" run --graph "$root/configs/dataset_decode.pbtxt" --dataroot "$out/world" --version v1.0-mini \
  --split train --out "$out/decode" --profile
"$tbp" eval --graph "$root/configs/tbp_former_tiny.pbtxt" --dataroot "$out/world" --version v1.0-mini --split train \
  --checkpoint "$root/models/tiny_tbp_former.pt" --out "$out/tbp_former" --profile
"$tbp" eval --graph "$root/configs/tbp_former_tiny_warp.pbtxt" --overlay "$root/configs/ablations/temporal_conv3d.pbtxt" \
  --dataroot "$out/world" --version v1.0-mini --split train --checkpoint "$root/models/tiny_warp_conv3d.pt" \
  --out "$out/warp_conv3d" --profile
"$tbp" visualize --dataroot "$out/world" --version v1.0-mini --split train --pred "$out/tbp_former/instances" \
  --gt "$out/labels" --resolution 1.0 --video --out "$out/pictures"
"$tbp" run --graph "$root/configs/demo.pbtxt" --out "$out/engine" --profile
echo "demo: outputs in $out (world/, labels/, decode/, tbp_former/ with metrics.md, warp_conv3d/, pictures/, engine/; open */profile.json in https://ui.perfetto.dev)"
