#!/usr/bin/env bash
# `tbp train` and `tbp ablate` end to end on a small generated world: the files a
# run writes (checkpoint, state, JSON-lines log, validation loss and metrics), the trained
# checkpoint loading into `tbp eval`, resuming, option errors, and ablation tables (one and two
# seeds, refused overwrite and changed resume, SIGINT then --resume equal to a straight run).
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
# configs/train/tiny_synthetic.pbtxt: lr 1e-3 after a warm-up of 50 steps, which rises linearly
# from the first step (step k runs at lr * k / 50), not from 0
lrs = [r["lr"] for r in log]
assert all(abs(lr - 1e-3 * k / 50) < 1e-12 for k, lr in zip((1, 2, 3), lrs)), lrs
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

ablate=("$tbp" ablate --base "$root/configs/tbp_former_tiny.pbtxt" --overlay "$root/configs/ablations/bev_warp.pbtxt"
        --overlay "$root/configs/ablations/temporal_identity.pbtxt" "${data[@]}" --split train --val-split val
        "${sets[@]}" --train-set max_steps=2)
check "ablate" exit_code 0 "$scratch/ablate.txt" "${ablate[@]}" --out "$scratch/ablate"
check "ablate prints the table" contains "$scratch/ablate.txt" "| Variant | BEV | Temporal | IoU Short | IoU Long | VPQ Short | VPQ Long | Drivable | Lane"
table_check=$(cat <<'PY'
import json, os, sys
out, seeds = sys.argv[1], int(sys.argv[2])
rows = json.load(open(os.path.join(out, "ablation.json")))
assert [r["variant"] for r in rows] == ["tbp_former_tiny", "bev_warp", "temporal_identity"], rows
assert [r["bev"] for r in rows] == ["PoseSync", "Warp", "PoseSync"], [r.get("bev") for r in rows]
assert [r["temporal"] for r in rows] == ["StptTemporalModel", "StptTemporalModel", "IdentityTemporalModel"]
for r in rows:
    assert r["seeds_done"] == seeds and r["steps"] == 2, r
    assert [run["seed"] for run in r["seeds"]] == list(range(1, seeds + 1)), r["seeds"]
    for run in r["seeds"]:
        assert run["exit_code"] == 0 and run["steps"] == 2 and run["train_seconds"] > 0, run
        metrics = json.load(open(os.path.join(out, r["variant"], f"seed_{run['seed']}", "eval", "metrics.json")))
        assert run["iou"] == metrics["iou"] and run["vpq"] == metrics["vpq"], run
        assert run["present_iou"]["short"] == metrics["per_frame"]["iou"]["short"][0], run
        warped = json.load(open(os.path.join(out, r["variant"], f"seed_{run['seed']}", "eval", "flow_warp",
                                             "metrics.json")))
        assert warped["num_samples"] == metrics["num_samples"] > 0, (warped["num_samples"], metrics["num_samples"])
        assert run["vpq_flow_warp"] == warped["vpq"] and run["iou_flow_warp"] == warped["iou"], run
    for k in ("iou", "vpq", "present_iou", "vpq_flow_warp"):
        for area in ("short", "long"):
            mean = sum(run[k][area] for run in r["seeds"]) / seeds
            assert 0 <= r[k][area] <= 1 and abs(r[k][area] - mean) < 1e-12, (k, area, r)
md = open(os.path.join(out, "ablation.md")).read()
assert md.count("\n| ") == 4, md  # header + 3 rows
row = [l for l in md.splitlines() if l.startswith("| bev_warp |")][0].split(" | ")
assert row[-3] == f"{seeds}/{seeds}", row
assert row[-5] == "%.1f" % (100 * rows[1]["vpq_flow_warp"]["short"]) or seeds > 1, (row, rows[1])
if seeds > 1:  # "mean (seed 1, seed 2)" in every metric cell
    r = rows[1]
    expect = "%.1f (%s)" % (100 * r["iou"]["short"], ", ".join("%.1f" % (100 * s["iou"]["short"]) for s in r["seeds"]))
    assert row[3] == expect, (row, expect)
PY
)
check "ablation table" "$py" -c "$table_check" "$scratch/ablate" 1
check "ablate refuses to overwrite an ablation" exit_code 2 "$scratch/ablate_again.txt" "${ablate[@]}" \
  --out "$scratch/ablate"
check "overwrite refusal names the setup file and --resume" contains "$scratch/ablate_again.txt" \
  "ablate/ablation_setup.json exists: .* pass --resume"
check "resume of a finished ablation keeps every run" exit_code 0 "$scratch/ablate_resume.txt" "${ablate[@]}" \
  --out "$scratch/ablate" --resume
check "resume says which runs it kept" "$py" -c '
import sys; t = open(sys.argv[1]).read(); assert t.count("finished earlier, kept") == 3, t' "$scratch/ablate_resume.txt"
# A run kept from an ablation made before the flow-warped columns gets them on resume.
"$py" - "$scratch/ablate/bev_warp/seed_1" <<'PY'
import json, os, shutil, sys
run = sys.argv[1]
record = json.load(open(os.path.join(run, "ablate_run.json")))
record.pop("vpq_flow_warp"); record.pop("iou_flow_warp")
json.dump(record, open(os.path.join(run, "ablate_run.json"), "w"))
shutil.rmtree(os.path.join(run, "eval", "flow_warp"))
PY
check "resume scores a kept run's flow-warped instances" exit_code 0 "$scratch/ablate_backfill.txt" "${ablate[@]}" \
  --out "$scratch/ablate" --resume
check "and the table holds them again" "$py" -c "$table_check" "$scratch/ablate" 1
check "resume with other options is refused" exit_code 2 "$scratch/ablate_other.txt" "${ablate[@]}" \
  --train-set max_steps=3 --out "$scratch/ablate" --resume
check "the refusal names what changed" contains "$scratch/ablate_other.txt" "'train_options' differs"
# A config edited after a run started: its folder's graph.pbtxt no longer matches the variant.
warp_graph=$scratch/ablate/bev_warp/seed_1/graph.pbtxt
cp "$warp_graph" "$scratch/warp_graph.saved"
sed -i '0,/depth_max: 33/s//depth_max: 41/' "$warp_graph"
check "resume after a config changed is refused" exit_code 2 "$scratch/ablate_edited.txt" "${ablate[@]}" \
  --out "$scratch/ablate" --resume
check "that refusal names the run's graph" contains "$scratch/ablate_edited.txt" \
  "bev_warp/seed_1/graph.pbtxt differs from variant 'bev_warp'"
cp "$scratch/warp_graph.saved" "$warp_graph"
check "resume without an ablation" exit_code 2 "$scratch/ablate_none.txt" "${ablate[@]}" --out "$scratch/none" --resume
check "that refusal names the file" contains "$scratch/ablate_none.txt" "none/ablation_setup.json does not exist"

# Two seeds: seed 2 trains with seed 2 and draws its first weights with every part's init seed + 1;
# SIGINT in the middle, then --resume finishes it with the same table an uninterrupted run gives.
seeded=("$tbp" ablate --base "$root/configs/tbp_former_tiny.pbtxt" --overlay "$root/configs/ablations/bev_warp.pbtxt"
        --overlay "$root/configs/ablations/temporal_identity.pbtxt" "${data[@]}" --split train --val-split val
        "${sets[@]}" --train-set max_steps=2 --seeds 2)
check "ablate --seeds 2" exit_code 0 "$scratch/seeds.txt" "${seeded[@]}" --out "$scratch/seeds"
check "two-seed table" "$py" -c "$table_check" "$scratch/seeds" 2
check "seed 2's graph draws its weights with seed 2" "$py" -c '
import re, sys
for seed, want in (("seed_1", "1"), ("seed_2", "2")):
    text = open(f"{sys.argv[1]}/bev_warp/{seed}/graph.pbtxt").read()
    seeds = re.findall(r"init \{\s*seed: (\d+)", text)  # seed 1 is the default: maybe not printed
    assert set(seeds) <= {"1"} if want == "1" else (len(seeds) == 5 and set(seeds) == {want}), (seed, seeds)' "$scratch/seeds"
"${seeded[@]}" --out "$scratch/cut" >"$scratch/cut.txt" 2>&1 &
pid=$!
for _ in $(seq 1200); do grep -q "run 3/6" "$scratch/cut.txt" && break; sleep 0.05; done
check "the ablation reached its third run" contains "$scratch/cut.txt" "run 3/6"
kill -INT "$pid"
wait "$pid"
check "SIGINT stops the ablation with 130" test $? -eq 130
check "the interruption says how to go on" contains "$scratch/cut.txt" "the same command with --resume continues it"
check "resume finishes the cut ablation" exit_code 0 "$scratch/cut_resume.txt" "${seeded[@]}" --out "$scratch/cut" \
  --resume
check "resume kept the runs finished before the signal" contains "$scratch/cut_resume.txt" \
  "run 1/6: 'tbp_former_tiny' seed 1: finished earlier, kept"
check "the resumed ablation equals the uninterrupted one" "$py" -c '
import json, sys
def table(out):
    rows = json.load(open(f"{out}/ablation.json"))
    for r in rows:
        r.pop("train_seconds")
        for run in r["seeds"]:
            run.pop("train_seconds")
            # the last loss to 4 places: the warp variant splats with sums in thread order
            run["final_train_loss"] = round(run["final_train_loss"], 4)
    return rows
a, b = table(sys.argv[1]), table(sys.argv[2])
assert a == b, (a, b)' "$scratch/seeds" "$scratch/cut"
check "ablate refuses a bad overlay before training" exit_code 2 "$scratch/ablate_bad.txt" "$tbp" ablate \
  --base "$root/configs/tbp_former_tiny.pbtxt" --overlay "$scratch/nosuch.pbtxt" "${data[@]}" --split train \
  --val-split val --out "$scratch/ablate_bad"
check "bad overlay is named" contains "$scratch/ablate_bad.txt" "nosuch.pbtxt"

finish
