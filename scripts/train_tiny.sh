#!/usr/bin/env bash
# Reproduces models/tbp_former_tiny.pt and the README's "Training" table into out/train_tiny
# (or $1), about 25 minutes on 2 cores:
#   1. generates the synthetic training world (40 scenes x 40 samples, 256x144 images, seed 11;
#      scenes 5, 10, ..., 40 are its held-out val split),
#   2. trains the tiny graph (configs/tbp_former_tiny.pbtxt, PoseSync + STPT) with
#      configs/train/tiny_synthetic.pbtxt,
#   3. evaluates on the held-out val split: the untrained (seeded) model, the trained model's
#      present frame copied to every future frame, and the trained model,
#   4. writes out/train_tiny/results.md with the three rows.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
out=${1:-$root/out/train_tiny}
tbp=$root/build/bin/tbp
bash "$root/scripts/build.sh"
mkdir -p "$out"
world=$out/world
[ -f "$world/v1.0-mini/sample.json" ] || "$tbp" generate --out "$world" --scenes 40 --samples-per-scene 40 \
  --image-size 256x144 --seed 11
graph=(--graph "$root/configs/tbp_former_tiny.pbtxt")
data=(--dataroot "$world" --version v1.0-mini)
"$tbp" train "${graph[@]}" "${data[@]}" --split train --config "$root/configs/train/tiny_synthetic.pbtxt" \
  --out "$out/train"
"$tbp" eval "${graph[@]}" "${data[@]}" --split val --out "$out/eval_untrained"
"$tbp" eval "${graph[@]}" "${data[@]}" --split val --checkpoint "$out/train/checkpoint.pt" \
  --set heads.copy_present=true --out "$out/eval_copy_present"
"$tbp" eval "${graph[@]}" "${data[@]}" --split val --checkpoint "$out/train/checkpoint.pt" --out "$out/eval_trained"
/usr/bin/python3 "$root/scripts/results_table.py" "$out/results.md" \
  "untrained (seeded weights)=$out/eval_untrained/metrics.json" \
  "present frame copied to the future=$out/eval_copy_present/metrics.json" \
  "trained (models/tbp_former_tiny.pt)=$out/eval_trained/metrics.json"
cat "$out/results.md"
echo "train_tiny: checkpoint $out/train/checkpoint.pt (copy it to models/tbp_former_tiny.pt to ship it)"
