#!/usr/bin/env bash
# The shipped checkpoints, each in its graph, still compute what they computed when their outputs
# were pinned: on a fixed generated world (pinned_models.sh) each model's vehicle IoU and VPQ
# (short and long range, pooled and per frame), HD-map IoU and statistics of its raw heads must
# equal tests/pinned/expected/<model>.json within the measured tolerances stored there. A change
# that moves any of them fails with the pinned and the new values side by side; a change meant to
# move them re-pins with `scripts/pin_outputs.sh --why "..."` (docs/testing.md).
# Usage: pinned_outputs_test.sh <tbp binary> <repo root> <scratch dir>
set -uo pipefail
tbp=$1 root=$2 scratch=$3
py=/usr/bin/python3
rm -rf "$scratch" && mkdir -p "$scratch"
source "$root/tests/lib/checks.sh"
source "$root/tests/pinned/pinned_models.sh"

world=$scratch/world
check "generate the pinned world" exit_code 0 "$scratch/gen.txt" "$tbp" generate --out "$world" "${pinned_world_args[@]}"

for line in "${pinned_models[@]}"; do
  read -r name graph overlay checkpoint resolution <<<"$line"
  check "$name eval" exit_code 0 "$scratch/$name.txt" \
    pinned_eval "$tbp" "$root" "$world" "$scratch/$name" "$graph" "$overlay" "$checkpoint"
  check "$name outputs as pinned" "$py" "$root/tests/pinned/pinned_outputs.py" compare \
    "$root/tests/pinned/expected/$name.json" "$scratch/$name" "$world"
done

# A checkpoint given to a graph it was not trained for is refused with the parameter's name.
check "wrong graph refused" exit_code 1 "$scratch/wrong.txt" "$tbp" eval \
  --graph "$root/configs/tbp_former_tiny_warp.pbtxt" --dataroot "$world" --version v1.0-mini --split "$pinned_split" \
  --checkpoint "$root/models/tiny_tbp_former.pt" --out "$scratch/wrong"
check "wrong graph names the file and the parameters" contains "$scratch/wrong.txt" \
  "models/tiny_tbp_former.pt: part 'encoder': state_dict does not match the module: missing: depth_net.weight"
finish
