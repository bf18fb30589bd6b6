# The pinned world and the shipped models in their graphs: sourced by pinned_outputs_test.sh
# and by scripts/pin_outputs.sh, so the test and the command that re-pins it run the same evals.
# The world: 4 scenes x 12 samples of 256x144 images, seed 29 (no shipped model trained on it;
# they trained on seed 11), generator version in its synthetic_manifest.json; its train split
# holds 3 scenes, 36 samples, 18 of them with the full 3 + 4 key-frame window that is scored.
pinned_world_args=(--scenes 4 --samples-per-scene 12 --image-size 256x144 --seed 29)
pinned_split=train

# One line per shipped checkpoint: name, graph, overlay ("-" for none), checkpoint, BEV cell (m).
pinned_models=(
  "tiny_tbp_former configs/tbp_former_tiny.pbtxt - models/tiny_tbp_former.pt 1.0"
  "tiny_warp_conv3d configs/tbp_former_tiny_warp.pbtxt configs/ablations/temporal_conv3d.pbtxt models/tiny_warp_conv3d.pt 1.0"
)

# pinned_eval TBP ROOT WORLD OUT GRAPH OVERLAY CHECKPOINT [extra tbp eval args...]: the model's
# eval on the pinned world with executor.deterministic (outputs independent of max_in_flight).
pinned_eval() {
  local tbp=$1 root=$2 world=$3 out=$4 graph=$5 overlay=$6 checkpoint=$7
  shift 7
  local overlay_args=()
  [ "$overlay" != "-" ] && overlay_args=(--overlay "$root/$overlay")
  "$tbp" eval --graph "$root/$graph" "${overlay_args[@]}" --dataroot "$world" --version v1.0-mini \
    --split "$pinned_split" --checkpoint "$root/$checkpoint" --out "$out" \
    --set executor.deterministic=true "$@"
}
