#!/usr/bin/env bash
# `tbp train` and `tbp ablate` end to end on a small generated world: the files a
# run writes (checkpoint, state, JSON-lines log, validation loss and metrics), the trained
# checkpoint loading into `tbp eval`, resuming, option errors, and an ablation table.
# Usage: train_command_test.sh <tbp binary> <repo root> <scratch dir>
set -uo pipefail
tbp=$1 root=$2 scratch=$3
py=/usr/bin/python3
rm -rf "$scratch" && mkdir -p "$scratch"
source "$root/tests/lib/checks.sh"

world=$scratch/world
check "generate" exit_code 0 "$scratch/gen.txt" "$tbp" generate --out "$world" --scenes 4 --samples-per-scene 8 \
  --image-size 256x144 --seed 2
data=(--dataroot "$world" --version v1.0-mini)
tiny=(--graph "$root/configs/tbp_former_tiny.pbtxt" --overlay "$root/configs/ablations/temporal_identity.pbtxt")
sets=(--config "$root/configs/train/tiny_synthetic.pbtxt" --train-set max_steps=3 --train-set epochs=1
      --train-set checkpoint_every=2 --train-set val_max_samples=2)

check "train" exit_code 0 "$scratch/train.txt" "$tbp" train "${tiny[@]}" "${data[@]}" --split train "${sets[@]}" \
  --out "$scratch/run"
check "train reports its steps" contains "$scratch/train.txt" "tbp train: 3 steps on 6 samples"
check "train reports the validation loss" contains "$scratch/train.txt" "validation loss"
check "run folder" "$py" - "$scratch/run" <<'PY'
import json, os, sys, torch
out = sys.argv[1]
for f in ("checkpoint.pt", "train_state.pt", "train_log.jsonl", "val_log.jsonl", "metrics.json", "metrics.md",
          "graph.pbtxt", "train_options.pbtxt", "val/epoch_1/metrics.json"):
    assert os.path.exists(os.path.join(out, f)), f
assert not [f for f in os.listdir(out) if f.endswith(".tmp")], os.listdir(out)
log = [json.loads(l) for l in open(os.path.join(out, "train_log.jsonl"))]
assert [r["step"] for r in log] == [1, 2, 3], log
for r in log:
    for k in ("loss", "segmentation", "centerness", "offset", "flow", "hdmap", "lr", "grad_norm", "samples_per_s", "step_s"):
        assert k in r and r[k] == r[k], (k, r)
# warm-up of 50 steps: the rate grows linearly over the first steps
assert log[0]["lr"] < log[1]["lr"] < log[2]["lr"], [r["lr"] for r in log]
val = [json.loads(l) for l in open(os.path.join(out, "val_log.jsonl"))]
assert len(val) == 1 and val[0]["samples"] == 2 and val[0]["step"] == 3, val
m = json.load(open(os.path.join(out, "metrics.json")))
assert 0 <= m["iou"]["short"] <= 1 and m["num_samples"] == 2, m["num_samples"]
ckpt = torch.load(os.path.join(out, "checkpoint.pt"))
prefixes = sorted({k.split(".")[0] for k in ckpt})
assert prefixes == ["backbone", "encoder", "heads", "map_head", "temporal"], prefixes
PY
check "eval loads the trained checkpoint" exit_code 0 "$scratch/eval.txt" "$tbp" eval "${tiny[@]}" "${data[@]}" \
  --split val --checkpoint "$scratch/run/checkpoint.pt" --out "$scratch/eval"
check "resume of a finished run runs nothing" exit_code 0 "$scratch/resume.txt" "$tbp" train "${tiny[@]}" "${data[@]}" \
  --split train "${sets[@]}" --out "$scratch/run" --resume --no-eval
check "resume says where it started" contains "$scratch/resume.txt" "3 steps (resumed at step 3)"
check "resume without a state" exit_code 2 "$scratch/noresume.txt" "$tbp" train "${tiny[@]}" "${data[@]}" \
  --split train "${sets[@]}" --out "$scratch/empty" --resume
check "resume error names the file" contains "$scratch/noresume.txt" "empty/train_state.pt does not exist"
check "bad train option" exit_code 2 "$scratch/badset.txt" "$tbp" train "${tiny[@]}" "${data[@]}" --split train \
  --train-set optimizer.learning_rat=1 --out "$scratch/bad"
check "bad train option is named" contains "$scratch/badset.txt" "optimizer.learning_rat=1"
check "unknown split" exit_code 1 "$scratch/badsplit.txt" "$tbp" train "${tiny[@]}" "${data[@]}" --split nosuch \
  "${sets[@]}" --out "$scratch/bad2"
check "unknown split is named" contains "$scratch/badsplit.txt" "nosuch"

check "ablate" exit_code 0 "$scratch/ablate.txt" "$tbp" ablate --base "$root/configs/tbp_former_tiny.pbtxt" \
  --overlay "$root/configs/ablations/bev_warp.pbtxt" --overlay "$root/configs/ablations/temporal_identity.pbtxt" \
  "${data[@]}" --split train --val-split val "${sets[@]}" --train-set max_steps=2 --out "$scratch/ablate"
check "ablate prints the table" contains "$scratch/ablate.txt" "| Variant | BEV | Temporal | IoU Short | IoU Long | VPQ Short | VPQ Long | Drivable | Lane"
check "ablation table" "$py" - "$scratch/ablate" <<'PY'
import json, os, sys
out = sys.argv[1]
rows = json.load(open(os.path.join(out, "ablation.json")))
assert [r["variant"] for r in rows] == ["tbp_former_tiny", "bev_warp", "temporal_identity"], rows
assert [r["bev"] for r in rows] == ["PoseSync", "Warp", "PoseSync"], [r.get("bev") for r in rows]
assert [r["temporal"] for r in rows] == ["StptTemporalModel", "StptTemporalModel", "IdentityTemporalModel"]
for r in rows:
    assert r["exit_code"] == 0 and r["steps"] == 2, r
    for k in ("iou", "vpq"):
        assert 0 <= r[k]["short"] <= 1 and 0 <= r[k]["long"] <= 1, r
    assert os.path.exists(os.path.join(out, r["variant"], "eval", "metrics.json"))
md = open(os.path.join(out, "ablation.md")).read()
assert md.count("\n| ") == 4, md  # header + 3 rows
PY
check "ablate refuses a bad overlay before training" exit_code 2 "$scratch/ablate_bad.txt" "$tbp" ablate \
  --base "$root/configs/tbp_former_tiny.pbtxt" --overlay "$scratch/nosuch.pbtxt" "${data[@]}" --split train \
  --val-split val --out "$scratch/ablate_bad"
check "bad overlay is named" contains "$scratch/ablate_bad.txt" "nosuch.pbtxt"

finish
