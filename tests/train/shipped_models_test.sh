#!/usr/bin/env bash
# The shipped checkpoints (models/) still load into their graphs and still see vehicles: each
# is evaluated on a small generated world no model trained on (seed 5) and must reach a
# vehicle IoU (short range) of at least 0.15, where an untrained graph scores about 0
# (docs/results.md). A change to a model's architecture or options that breaks its weights fails
# here, not in the README's main command.
# Usage: shipped_models_test.sh <tbp binary> <repo root> <scratch dir>
set -uo pipefail
tbp=$1 root=$2 scratch=$3
py=/usr/bin/python3
rm -rf "$scratch" && mkdir -p "$scratch"
source "$root/tests/lib/checks.sh"

world=$scratch/world
check "generate" exit_code 0 "$scratch/gen.txt" "$tbp" generate --out "$world" --scenes 2 --samples-per-scene 10 \
  --image-size 256x144 --seed 5
data=(--dataroot "$world" --version v1.0-mini --split train)

iou_at_least() {  # iou_at_least METRICS.json MIN
  "$py" - "$1" "$2" <<'PY'
import json, sys
m = json.load(open(sys.argv[1]))
assert m["num_samples"] >= 4, m["num_samples"]
assert m["iou"]["short"] >= float(sys.argv[2]), ("vehicle IoU short", m["iou"]["short"])
assert m["hdmap_iou"]["drivable"]["long"] >= 0.6, ("drivable IoU", m["hdmap_iou"]["drivable"])
PY
}

check "TBP-Former (PoseSync + STPT) eval" exit_code 0 "$scratch/tbp_former.txt" "$tbp" eval \
  --graph "$root/configs/tbp_former_tiny.pbtxt" "${data[@]}" --checkpoint "$root/models/tiny_tbp_former.pt" \
  --out "$scratch/tbp_former"
check "TBP-Former sees vehicles" iou_at_least "$scratch/tbp_former/metrics.json" 0.15

check "Warp + 3D conv eval" exit_code 0 "$scratch/warp.txt" "$tbp" eval \
  --graph "$root/configs/tbp_former_tiny_warp.pbtxt" --overlay "$root/configs/ablations/temporal_conv3d.pbtxt" \
  "${data[@]}" --checkpoint "$root/models/tiny_warp_conv3d.pt" --out "$scratch/warp"
check "Warp + 3D conv sees vehicles" iou_at_least "$scratch/warp/metrics.json" 0.15

# A checkpoint given to a graph it was not trained for is refused with the parameter's name.
check "wrong graph refused" exit_code 1 "$scratch/wrong.txt" "$tbp" eval \
  --graph "$root/configs/tbp_former_tiny_warp.pbtxt" "${data[@]}" --checkpoint "$root/models/tiny_tbp_former.pt" \
  --out "$scratch/wrong"
check "wrong graph names the file and the parameters" contains "$scratch/wrong.txt" \
  "models/tiny_tbp_former.pt: part 'encoder': state_dict does not match the module: missing: depth_net.weight"
finish
