#!/usr/bin/env bash
# Reproduces the ablation tables of docs/results.md into out/ablate_tiny (or $1), on the
# training world of scripts/train_tiny.sh (generated here unless $2 names one):
#   Table 1  the tiny PoseSync + STPT graph against its Warp (lift-splat) BEV, both with STPT;
#   Table 3  STPT against GRU, 3D conv and identity temporal models on the PoseSync base,
#            and STPT with one shared query instead of per-time ones (SLQ) or without the
#            HD-map prior on its queries (SPE).
# One `tbp ablate`: 7 variants x 2 seeds, each trained with configs/train/tiny_synthetic.pbtxt
# for 3 epochs (1632 steps of 2 samples) on two ranks of one thread under torchrun, about
# 17 minutes a run with its evaluation on the val split: about 5 hours on 2 cores (4.7 h of training, measured).
# Interrupted (Ctrl-C, a closed session), the same command continues it: the finished runs
# are kept and the interrupted one resumes from its last saved step. At the end it draws every
# run's training curves into out/ablate_tiny/curves.png.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
out=${1:-$root/out/ablate_tiny}
world=${2:-$root/out/train_tiny/world}
tbp=$root/build/bin/tbp
bash "$root/scripts/build.sh"
[ -f "$world/v1.0-mini/sample.json" ] || "$tbp" generate --out "$world" --scenes 40 --samples-per-scene 40 \
  --image-size 256x144 --seed 11
resume=()
[ -f "$out/ablation_setup.json" ] && resume=(--resume)
ablations=$root/configs/ablations
code=0
torchrun --nnodes 1 --nproc_per_node 2 --master_addr 127.0.0.1 --master_port 29502 --redirects 1 --tee 1 \
  --no_python "$tbp" ablate --base "$root/configs/tbp_former_tiny.pbtxt" \
  --overlay "$ablations/bev_warp.pbtxt" --overlay "$ablations/temporal_gru.pbtxt" \
  --overlay "$ablations/temporal_conv3d.pbtxt" --overlay "$ablations/temporal_identity.pbtxt" \
  --overlay "$ablations/temporal_stpt_no_slq.pbtxt" --overlay "$ablations/temporal_stpt_no_spe.pbtxt" \
  --dataroot "$world" --version v1.0-mini --split train --val-split val --seeds 2 \
  --config "$root/configs/train/tiny_synthetic.pbtxt" --train-set epochs=3 --train-set max_steps=1632 \
  --train-set threads=1 --out "$out" "${resume[@]}" || code=$?
# The curves of every finished run, also after a failed or interrupted ablation.
curves=()
for run in "$out"/*/seed_*/; do
  [ -f "$run/ablate_run.json" ] && curves+=("$run=$(basename "$(dirname "$run")")/$(basename "$run")")
done
if [ "${#curves[@]}" -gt 0 ]; then
  /usr/bin/python3 "$root/scripts/plot_training.py" --out "$out/curves.png" \
    --title "tbp ablate: tiny variants, 2 seeds each" "${curves[@]}"
fi
exit "$code"
