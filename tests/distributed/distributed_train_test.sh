#!/usr/bin/env bash
# `tbp train` data-parallel under torchrun, on a small generated world:
#   - 2 ranks x batch 1 equal 1 process x batch 2 after 4 steps (losses, gradient norms,
#     parameters and batch-norm statistics), on one torchrun agent and on two (--nnodes 2),
#     and without synchronised batch norm they do not;
#   - rank 1 killed mid-run: rank 0 exits non-zero within the timeout naming rank 1, and no
#     half-written file is left; the killed run resumes under torchrun and still ends equal
#     to the single process;
#   - ranks started with different options refuse to start, naming the rank;
#   - a ResNet backbone's frozen stages stay bit-for-bit unchanged across ranks;
#   - sharded validation: the validation loss and the epoch-end metrics equal one process's;
#   - tbp ablate under torchrun: its runs equal tbp train's, rank 0 keeps the records, --resume,
#     and SIGINT to one rank stops both at the same run.
# Usage: distributed_train_test.sh <tbp binary> <repo root> <scratch dir>
set -uo pipefail
tbp=$1 root=$2 scratch=$3
py=/usr/bin/python3
rm -rf "$scratch" && mkdir -p "$scratch"
source "$root/tests/lib/checks.sh"
source "$root/tests/lib/torchrun.sh"  # free_port, torchrun_2

world=$scratch/world
check "generate" exit_code 0 "$scratch/gen.txt" "$tbp" generate --out "$world" --scenes 4 --samples-per-scene 8 \
  --image-size 256x144 --seed 2
data=(--dataroot "$world" --version v1.0-mini --split train)
# Stochastic depth draws per batch, so B=2 in one process and B=1 on two ranks draw differently:
# it is off here.
cat > "$scratch/no_drop_path.pbtxt" <<'PB'
node {
  name: "temporal"
  options {
    [type.googleapis.com/tbp.TemporalModelOptions] {
      impl: "StptTemporalModel"
      impl_options { [type.googleapis.com/tbp.StptOptions] { drop_path: 0 } }
    }
  }
}
PB
tiny=(--graph "$root/configs/tbp_former_tiny.pbtxt" --overlay "$scratch/no_drop_path.pbtxt")
# Augmentation stays on: its seeds follow the global sample position, so ranks draw the same.
base=(--config "$root/configs/train/tiny_synthetic.pbtxt" --train-set epochs=2 --train-set max_steps=4
      --train-set val_split= --train-set threads=1 --no-eval)

check "one process, batch 2" exit_code 0 "$scratch/single.txt" "$tbp" train "${tiny[@]}" "${data[@]}" "${base[@]}" \
  --train-set batch_size=2 --out "$scratch/single"
check "torchrun, 2 ranks x batch 1" exit_code 0 "$scratch/ddp.txt" torchrun_2 ddp train "${tiny[@]}" "${data[@]}" \
  "${base[@]}" --train-set batch_size=1 --out "$scratch/ddp"
check "torchrun run reports the global steps once" contains "$scratch/ddp.txt" "tbp train \[rank 0/2\]: 4 steps on 6 samples"
check "rank 1 prints no summary" bash -c "! grep -q 'rank 1/2\]: 4 steps' '$scratch/ddp.txt'"
check "torchrun, no synchronised batch norm" exit_code 0 "$scratch/nosync.txt" torchrun_2 nosync train "${tiny[@]}" \
  "${data[@]}" "${base[@]}" --train-set batch_size=1 --train-set sync_batch_norm=false --out "$scratch/nosync"

cat > "$scratch/compare.py" <<'PY'
# compare.py A B [--expect-differ]: two runs' logs and checkpoints agree to float tolerance.
import json, os, sys, torch
a, b = sys.argv[1], sys.argv[2]
expect_differ = "--expect-differ" in sys.argv
def log(run):
    return [json.loads(l) for l in open(os.path.join(run, "train_log.jsonl"))]
problems = []
la, lb = log(a), log(b)
if [r["step"] for r in la] != [r["step"] for r in lb]:
    problems.append("steps %s vs %s" % ([r["step"] for r in la], [r["step"] for r in lb]))
# The gradient norm amplifies reduction-order noise as the parameters drift apart: between 2
# ranks and one process it differed by 7e-6, 2e-5 and 1.2e-4 (relative) at steps 1, 2 and 3 on a
# 2-core AVX-512 machine, while without synchronised batch norm it differs by 1e-2 from step 1
# (and the losses by 1e-4 and more), so it gets 1e-3 and the losses 1e-4.
tolerance = {"grad_norm": 1e-3}
for ra, rb in zip(la, lb):
    for k in ("loss", "segmentation", "centerness", "offset", "flow", "hdmap", "grad_norm"):
        if abs(ra[k] - rb[k]) > tolerance.get(k, 1e-4) * max(1.0, abs(ra[k])):
            problems.append("step %d %s: %.7g vs %.7g" % (ra["step"], k, ra[k], rb[k]))
ca = torch.load(os.path.join(a, "checkpoint.pt"))
cb = torch.load(os.path.join(b, "checkpoint.pt"))
if sorted(ca) != sorted(cb):
    problems.append("different tensor names")
worst = (0.0, "")
for k in ca:
    if ca[k].dtype.is_floating_point:
        d = (ca[k] - cb[k]).abs().max().item() if ca[k].numel() else 0.0
        if d > worst[0]:
            worst = (d, k)
# Adam divides by the gradient's RMS, so reduction-order noise in near-zero gradients moves a
# parameter by up to ~lr * warm-up (4e-5 here); a real difference (per-rank batch norm) is larger.
if worst[0] > 2e-4:
    problems.append("largest parameter difference %.3g in %s" % worst)
if expect_differ:
    if not problems:
        sys.exit("expected the runs to differ, but they agree")
    print("differ as expected: " + "; ".join(problems[:3]))
else:
    if problems:
        sys.exit("; ".join(problems[:8]))
    print("equal: %d steps, %d tensors, largest difference %.3g (%s)" % (len(la), len(ca), worst[0], worst[1]))
PY
check "2 ranks x 1 equal 1 x 2" "$py" "$scratch/compare.py" "$scratch/single" "$scratch/ddp"

# Two "machines": two torchrun agents of one worker each, node 0's agent hosting the store.
nodes_port=$(free_port)
for node in 0 1; do
  /usr/bin/torchrun --nnodes 2 --node_rank "$node" --nproc_per_node 1 --master_addr 127.0.0.1 \
    --master_port "$nodes_port" --redirects 1 --tee 1 --log_dir "$scratch/torchrun_logs/node$node" --no_python \
    "$tbp" train "${tiny[@]}" "${data[@]}" "${base[@]}" --train-set batch_size=1 --out "$scratch/nodes" \
    >"$scratch/node$node.txt" 2>&1 &
  eval "node${node}_pid=$!"
done
wait "$node0_pid"; n0=$?
wait "$node1_pid"; n1=$?
check "torchrun --nnodes 2 (node 0: $n0, node 1: $n1)" test "$n0" -eq 0 -a "$n1" -eq 0
check "2 nodes x 1 equal 1 x 2" "$py" "$scratch/compare.py" "$scratch/single" "$scratch/nodes"
check "per-rank batch norm is not batch 2" "$py" "$scratch/compare.py" "$scratch/single" "$scratch/nosync" --expect-differ
check "rank 0 alone writes the run folder" "$py" - "$scratch/ddp" <<'PY'
import json, os, sys
out = sys.argv[1]
names = sorted(os.listdir(out))
assert "checkpoint.pt" in names and "train_state.pt" in names, names
assert not [n for n in names if ".tmp" in n], names
log = [json.loads(l) for l in open(os.path.join(out, "train_log.jsonl"))]
assert [r["step"] for r in log] == [1, 2, 3, 4], log            # one line per step, not per rank
assert all(r["allreduce_s"] >= 0 for r in log), log
PY

# Rank 1 killed mid-run, ranks launched by hand the way torchrun sets them (rank 0 hosts the store).
kill_out=$scratch/killed
port=$(free_port)
launch() {  # launch RANK LOGFILE extra-args...
  RANK=$1 WORLD_SIZE=2 LOCAL_RANK=$1 MASTER_ADDR=127.0.0.1 MASTER_PORT=$port TBP_DIST_TIMEOUT_S=20 \
    "$tbp" train "${tiny[@]}" "${data[@]}" "${base[@]}" --train-set batch_size=1 --train-set checkpoint_every=1 \
    "${@:3}" >"$2" 2>&1 &
}
launch 0 "$scratch/kill0.txt" --train-set max_steps=40 --out "$kill_out"; pid0=$!
launch 1 "$scratch/kill1.txt" --train-set max_steps=40 --out "$kill_out"; pid1=$!
for _ in $(seq 600); do
  [ -s "$kill_out/train_log.jsonl" ] && [ "$(wc -l <"$kill_out/train_log.jsonl")" -ge 2 ] && break
  sleep 0.1
done
kill -9 "$pid1"
start=$(date +%s)
wait "$pid0"; code0=$?
elapsed=$(( $(date +%s) - start ))
wait "$pid1" 2>/dev/null
check "rank 0 fails when rank 1 is killed" test "$code0" -eq 1
check "within the 20 s timeout (took ${elapsed} s)" test "$elapsed" -lt 20
check "rank 0 names the lost rank" contains "$scratch/kill0.txt" "rank 1 stopped responding"
check "no half-written file after the kill" "$py" - "$kill_out" <<'PY'
import os, sys, torch
out = sys.argv[1]
names = os.listdir(out)
assert not [n for n in names if ".tmp" in n], names
torch.load(os.path.join(out, "checkpoint.pt"))  # complete and readable
PY
check "the killed run resumes under torchrun" exit_code 0 "$scratch/resume.txt" torchrun_2 resume train "${tiny[@]}" \
  "${data[@]}" "${base[@]}" --train-set batch_size=1 --train-set checkpoint_every=1 --out "$kill_out" --resume
check "resume says where it started" contains "$scratch/resume.txt" "4 steps (resumed at step [1-3])"
# The warm-up (50 steps) makes steps 1-4 the same whether the run was planned for 4 or 40.
check "the resumed run ends equal to one process" "$py" "$scratch/compare.py" "$scratch/single" "$kill_out"

# Ranks that disagree refuse to start, naming the rank.
port=$(free_port)
launch 0 "$scratch/mismatch0.txt" --out "$scratch/mismatch"; m0=$!
launch 1 "$scratch/mismatch1.txt" --train-set optimizer.learning_rate=0.5 --out "$scratch/mismatch"; m1=$!
wait "$m0"; c0=$?
wait "$m1"; c1=$?
check "mismatched ranks exit 2 (rank 0: $c0, rank 1: $c1)" test "$c0" -eq 2 -a "$c1" -eq 2
check "the message names the rank and what differs" contains "$scratch/mismatch0.txt" \
  "rank 1's train options differ from rank 0's"

# Frozen parameters stay frozen across ranks: a ResNet-18 backbone (frozen stem and layer1,
# batch norm in eval mode) after 2 steps under torchrun still holds its initial values there,
# while layer2 moved. (Zero gradients on frozen layers would let AdamW's weight decay move them.)
cat > "$scratch/resnet18.pbtxt" <<'PB'
node {
  name: "backbone"
  options { [type.googleapis.com/tbp.BackboneOptions] { kind: RESNET_FPN depth: 18 stage_indices: [1, 2] } }
}
PB
check "seeded ResNet-18 weights" exit_code 0 "$scratch/r18_init.txt" "$tbp" init-checkpoint "${tiny[@]}" \
  --overlay "$scratch/resnet18.pbtxt" --out "$scratch/r18_init.pt"
check "2 ranks with a frozen ResNet-18 stem" exit_code 0 "$scratch/r18.txt" torchrun_2 r18 train "${tiny[@]}" \
  --overlay "$scratch/resnet18.pbtxt" "${data[@]}" "${base[@]}" --train-set max_steps=2 --train-set batch_size=1 \
  --out "$scratch/r18"
check "frozen stages unchanged, the rest trained" "$py" - "$scratch/r18_init.pt" "$scratch/r18/checkpoint.pt" <<'PY'
import sys, torch
a, b = torch.load(sys.argv[1]), torch.load(sys.argv[2])
p = "backbone.img_backbone."
frozen = [k for k in a if k.startswith((p + "conv1.", p + "bn1.", p + "layer1."))]
assert len(frozen) >= 30, frozen
changed = [k for k in frozen if not torch.equal(a[k], b[k])]
assert not changed, changed[:5]
assert any(not torch.equal(a[k], b[k]) for k in a if k.startswith(p + "layer2.") and k.endswith("weight"))
PY

# Sharded validation loss and epoch-end eval equal one process's.
val=(--config "$root/configs/train/tiny_synthetic.pbtxt" --train-set epochs=1 --train-set max_steps=1
     --train-set val_split=val --train-set threads=1)
check "one process with validation" exit_code 0 "$scratch/val1.txt" "$tbp" train "${tiny[@]}" "${data[@]}" "${val[@]}" \
  --train-set batch_size=2 --out "$scratch/val1"
check "2 ranks with validation" exit_code 0 "$scratch/val2.txt" torchrun_2 val train "${tiny[@]}" "${data[@]}" \
  "${val[@]}" --train-set batch_size=1 --out "$scratch/val2"
check "sharded validation equals one process's" "$py" - "$scratch/val1" "$scratch/val2" <<'PY'
import json, os, sys
a, b = sys.argv[1], sys.argv[2]
va = [json.loads(l) for l in open(os.path.join(a, "val_log.jsonl"))]
vb = [json.loads(l) for l in open(os.path.join(b, "val_log.jsonl"))]
assert len(va) == len(vb) == 1 and va[0]["samples"] == vb[0]["samples"] > 0, (va, vb)
for k in ("loss", "segmentation", "offset", "flow"):
    assert abs(va[0][k] - vb[0][k]) <= 1e-4 * max(1, abs(va[0][k])), (k, va[0][k], vb[0][k])
ma = json.load(open(os.path.join(a, "metrics.json")))
mb = json.load(open(os.path.join(b, "metrics.json")))
assert ma["num_samples"] == mb["num_samples"] > 0, (ma["num_samples"], mb["num_samples"])
for r in ("short", "long"):
    assert abs(ma["iou"][r] - mb["iou"][r]) < 0.01, (r, ma["iou"][r], mb["iou"][r])
merged = [json.loads(l) for l in open(os.path.join(b, "val", "epoch_1", "manifest.jsonl"))]
single = [json.loads(l) for l in open(os.path.join(a, "val", "epoch_1", "manifest.jsonl"))]
assert sorted(m["sample_token"] for m in merged) == sorted(m["sample_token"] for m in single), "samples differ"
# The val split is one scene: rank 1's shard is empty, and its files still say so.
for k in (0, 1):
    assert os.path.exists(os.path.join(b, "val", "epoch_1", "manifest.shard-%d-of-2.jsonl" % k)), k
    assert os.path.exists(os.path.join(b, "val", "epoch_1", "metrics.shard-%d-of-2.json" % k)), k
PY
# tbp ablate under torchrun: each run trains on both ranks (so seed 1's run equals tbp train's
# 2-rank run above), its eval is sharded, and rank 0 alone keeps the records and the table.
ablate=("$tbp" ablate --base "$root/configs/tbp_former_tiny.pbtxt" --overlay "$scratch/no_drop_path.pbtxt" --no-base
        --dataroot "$world" --version v1.0-mini --split train --val-split val --seeds 2
        --config "$root/configs/train/tiny_synthetic.pbtxt" --train-set epochs=2 --train-set max_steps=4
        --train-set threads=1 --train-set batch_size=1 --out "$scratch/ablate")
check "torchrun ablate, 2 seeds" exit_code 0 "$scratch/ablate.txt" torchrun_2 ablate "${ablate[@]:1}"
check "rank 0 announces each run once" "$py" - "$scratch/ablate.txt" <<'PY'
import sys; t = open(sys.argv[1]).read()
assert t.count("tbp ablate [rank 0/2]: run 1/2: 'no_drop_path' seed 1") == 1, t
assert t.count("tbp ablate [rank 0/2]: run 2/2: 'no_drop_path' seed 2") == 1, t
assert "rank 1/2]: run" not in t, t
assert t.count("| Variant | BEV | Temporal |") == 1, t
PY
check "the ablation's seed-1 run equals tbp train on 2 ranks" "$py" "$scratch/compare.py" "$scratch/ddp" \
  "$scratch/ablate/no_drop_path/seed_1"
check "records and the sharded evals of both seeds" "$py" - "$scratch/ablate" <<'PY'
import json, os, sys
out = sys.argv[1]
rows = json.load(open(os.path.join(out, "ablation.json")))
assert [r["variant"] for r in rows] == ["no_drop_path"] and rows[0]["seeds_done"] == 2, rows
for seed in (1, 2):
    run = os.path.join(out, "no_drop_path", "seed_%d" % seed)
    record = json.load(open(os.path.join(run, "ablate_run.json")))
    assert record["exit_code"] == 0 and record["steps"] == 4, record
    manifest = [json.loads(l) for l in open(os.path.join(run, "eval", "manifest.jsonl"))]
    assert manifest and all(m["status"] == "done" for m in manifest), manifest
    assert os.path.exists(os.path.join(run, "eval", "manifest.shard-1-of-2.jsonl")), run
PY
check "torchrun ablate --resume keeps both runs" exit_code 0 "$scratch/ablate_resume.txt" torchrun_2 ablate_resume \
  "${ablate[@]:1}" --resume
check "kept runs are announced by rank 0 alone" "$py" -c '
import sys; t = open(sys.argv[1]).read(); assert t.count("finished earlier, kept") == 2, t' "$scratch/ablate_resume.txt"

# SIGINT to rank 1 alone in the middle of the first run: the ranks agree to stop (the trainer at
# one step, tbp ablate on how the run ended), rank 0 writes the table of what finished and
# neither starts the next run; --resume then finishes both seeds.
int_out=$scratch/ablate_int
interrupted_ablate=("${ablate[@]:1}")
interrupted_ablate[${#interrupted_ablate[@]}-1]=$int_out  # the last element is --out's value
torchrun_2 ablate_int "${interrupted_ablate[@]}" --train-set max_steps=30 --train-set epochs=100 \
  >"$scratch/ablate_int.txt" 2>&1 &
launcher=$!
rank1=
for _ in $(seq 1200); do
  log=$int_out/no_drop_path/seed_1/train_log.jsonl
  if [ -z "$rank1" ]; then
    for p in $(pgrep -f "$int_out"); do
      tr '\0' '\n' <"/proc/$p/environ" 2>/dev/null | grep -qx 'RANK=1' && rank1=$p
    done
  fi
  [ -n "$rank1" ] && [ -s "$log" ] && [ "$(wc -l <"$log")" -ge 2 ] && break
  sleep 0.1
done
check "rank 1 of the ablation found (pid ${rank1:-none})" test -n "$rank1"
kill -INT "$rank1"
wait "$launcher"
check "rank 0 stops too and says how to go on" contains "$scratch/ablate_int.txt" \
  "rank 0/2\]: 'no_drop_path' seed 1 was interrupted by SIGINT; the same command with --resume continues it"
# torchrun lists the workers that had exited when it looked (every 5 s); the ranks leave
# together, so that is usually both (on a loaded machine sometimes one), and rank 0's own line
# above says how it ended either way.
check "the ranks exit 130" "$py" -c '
import re, sys; t = open(sys.argv[1]).read()
codes = re.findall(r"^\s+exitcode\s+:\s+(-?\d+)", t, re.M)  # the failure summary: one line per rank
assert 1 <= len(codes) <= 2 and set(codes) == {"130"}, codes' "$scratch/ablate_int.txt"
check "no rank started the next run" bash -c "! grep -q 'run 2/2' '$scratch/ablate_int.txt'"
check "the interrupted ablation resumes under torchrun" exit_code 0 "$scratch/ablate_int_resume.txt" \
  torchrun_2 ablate_int_resume "${interrupted_ablate[@]}" --train-set max_steps=30 --train-set epochs=100 --resume
check "both seeds done after the resume" "$py" -c '
import json, sys; rows = json.load(open(sys.argv[1]))
assert rows[0]["seeds_done"] == 2, rows' "$int_out/ablation.json"

finish
