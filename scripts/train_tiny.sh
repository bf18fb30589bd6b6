#!/usr/bin/env bash
# Reproduces models/tiny_tbp_former.pt, models/tiny_warp_conv3d.pt and the results table of docs/results.md into
# out/train_tiny (or $1); about two hours on 2 cores:
#   1. generates the synthetic training world (40 scenes x 40 samples, 256x144 images, seed 11;
#      scenes 5, 10, ..., 40 are its held-out val split),
#   2. trains the tiny Warp graph with the 3D-conv temporal model (models/tiny_warp_conv3d.pt),
#      configs/train/tiny_synthetic.pbtxt (6000 steps, ~23 minutes),
#   3. trains the tiny PoseSync + STPT graph (models/tiny_tbp_former.pt) with the same options on two
#      ranks of one thread (torchrun; 8704 steps of 2 samples, 16 epochs; about 94 minutes at
#      1.72 steps/s with its 16 validations on an unloaded 2-core machine: docs/training.md),
#   4. evaluates on the held-out val split: each graph untrained (seeded), each trained
#      model's present frame copied to every future frame, both trained models, and the
#      TBP-Former with flow-warped future instances (--future-instances flow-warp),
#   5. writes out/train_tiny/results.md and the training curves out/train_tiny/curves.png.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
out=${1:-$root/out/train_tiny}
tbp=$root/build/bin/tbp
bash "$root/scripts/build.sh"
mkdir -p "$out"
world=$out/world
[ -f "$world/v1.0-mini/sample.json" ] || "$tbp" generate --out "$world" --scenes 40 --samples-per-scene 40 \
  --image-size 256x144 --seed 11
warp=(--graph "$root/configs/tbp_former_tiny_warp.pbtxt" --overlay "$root/configs/ablations/temporal_conv3d.pbtxt")
posesync=(--graph "$root/configs/tbp_former_tiny.pbtxt")
data=(--dataroot "$world" --version v1.0-mini)
config=(--config "$root/configs/train/tiny_synthetic.pbtxt")
"$tbp" train "${warp[@]}" "${data[@]}" --split train "${config[@]}" --out "$out/train_warp_conv3d"
# Two ranks of one thread, batch 1 each: every step sees two samples (docs/scaling.md).
torchrun --nnodes 1 --nproc_per_node 2 --master_addr 127.0.0.1 --master_port 29500 --redirects 1 --tee 1 \
  --no_python "$tbp" train "${posesync[@]}" "${data[@]}" --split train "${config[@]}" --train-set max_steps=8704 \
  --train-set epochs=16 --train-set threads=1 --out "$out/train_posesync_stpt"
"$tbp" eval "${warp[@]}" "${data[@]}" --split val --out "$out/eval_warp_conv3d_untrained"
"$tbp" eval "${warp[@]}" "${data[@]}" --split val --checkpoint "$out/train_warp_conv3d/checkpoint.pt" \
  --set heads.copy_present=true --out "$out/eval_warp_conv3d_copy_present"
"$tbp" eval "${warp[@]}" "${data[@]}" --split val --checkpoint "$out/train_warp_conv3d/checkpoint.pt" \
  --out "$out/eval_warp_conv3d_trained"
"$tbp" eval "${posesync[@]}" "${data[@]}" --split val --out "$out/eval_posesync_stpt_untrained"
"$tbp" eval "${posesync[@]}" "${data[@]}" --split val --checkpoint "$out/train_posesync_stpt/checkpoint.pt" \
  --set heads.copy_present=true --out "$out/eval_posesync_stpt_copy_present"
"$tbp" eval "${posesync[@]}" "${data[@]}" --split val --checkpoint "$out/train_posesync_stpt/checkpoint.pt" \
  --out "$out/eval_posesync_stpt_trained"
"$tbp" eval "${posesync[@]}" "${data[@]}" --split val --checkpoint "$out/train_posesync_stpt/checkpoint.pt" \
  --future-instances flow-warp --out "$out/eval_posesync_stpt_flow_warp"
/usr/bin/python3 "$root/scripts/results_table.py" "$out/results.md" \
  "Warp + 3D conv, untrained (seeded)=$out/eval_warp_conv3d_untrained/metrics.json" \
  "Warp + 3D conv, present frame copied to the future=$out/eval_warp_conv3d_copy_present/metrics.json" \
  "Warp + 3D conv, trained 6000 steps=$out/eval_warp_conv3d_trained/metrics.json" \
  "PoseSync + STPT, untrained (seeded)=$out/eval_posesync_stpt_untrained/metrics.json" \
  "PoseSync + STPT, present frame copied to the future=$out/eval_posesync_stpt_copy_present/metrics.json" \
  "PoseSync + STPT, trained 8704 steps (shipped)=$out/eval_posesync_stpt_trained/metrics.json" \
  "PoseSync + STPT, shipped, flow-warped future instances=$out/eval_posesync_stpt_flow_warp/metrics.json"
/usr/bin/python3 "$root/scripts/plot_training.py" --out "$out/curves.png" \
  --title "tiny graphs on the synthetic world: training curves" \
  "$out/train_warp_conv3d=Warp + 3D conv" "$out/train_posesync_stpt=PoseSync + STPT"
cat "$out/results.md"
echo "train_tiny: to ship them, copy $out/train_posesync_stpt/checkpoint.pt to models/tiny_tbp_former.pt and"
echo "  $out/train_warp_conv3d/checkpoint.pt to models/tiny_warp_conv3d.pt"
