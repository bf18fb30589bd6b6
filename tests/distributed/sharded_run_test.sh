#!/usr/bin/env bash
# Sharded batch runs on a small generated world: `tbp eval` under torchrun (2
# ranks into one folder) and as two `--shard I/N` jobs merged by `tbp metrics --merge` give
# the unsharded run's metric counts and a manifest that accounts for every sample; a missing
# shard's samples are listed as failed; `tbp run` under torchrun writes every sample's outputs;
# SIGINT to one rank of a sharded eval stops both ranks' shards (exit 130), and --resume then
# finishes the split with the unsharded run's counts.
# Usage: sharded_run_test.sh <tbp binary> <repo root> <scratch dir>
set -uo pipefail
tbp=$1 root=$2 scratch=$3
py=/usr/bin/python3
rm -rf "$scratch" && mkdir -p "$scratch"
source "$root/tests/lib/checks.sh"
source "$root/tests/lib/torchrun.sh"  # free_port, torchrun_2

# close(a, b, path): two metrics documents agree, integer counts exactly, floats (the matched-IoU
# sums, added in another order by shards and resumes) to 1e-9.
cat > "$scratch/same_counts.py" <<'PY'
import math
def close(a, b, path=""):
    if isinstance(a, dict):
        assert sorted(a) == sorted(b), (path, sorted(a), sorted(b))
        for k in a: close(a[k], b[k], path + "." + k)
    elif isinstance(a, list):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)): close(x, y, "%s[%d]" % (path, i))
    elif isinstance(a, float) or isinstance(b, float):
        assert math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-9), (path, a, b)
    else:
        assert a == b, (path, a, b)
PY

world=$scratch/world
# Scenes of unequal length, so balancing by samples matters.
check "generate" exit_code 0 "$scratch/gen.txt" "$tbp" generate --out "$world" --scenes 5 --samples-per-scene 9 \
  --image-size 256x144 --seed 3
# The shipped weights, so that the counts compared below are of found vehicles, not of an
# untrained graph's zeros; deterministic, so that equal counts are a fair demand whatever the
# ranks' thread counts.
eval_args=(--graph "$root/configs/tbp_former_tiny.pbtxt" --dataroot "$world" --version v1.0-mini --split train
  --checkpoint "$root/models/tiny_tbp_former.pt" --set executor.deterministic=true)

check "unsharded eval" exit_code 0 "$scratch/single.txt" "$tbp" eval "${eval_args[@]}" --out "$scratch/single"
check "eval under torchrun" exit_code 0 "$scratch/ddp.txt" torchrun_2 eval eval "${eval_args[@]}" --out "$scratch/ddp"
check "rank 0 prints the merged manifest" contains "$scratch/ddp.txt" "samples in 2 shards: .* done, 0 failed"
# SIGINT to rank 1 alone, once it has finished two samples: it tells rank 0 through the store,
# and rank 0 cancels the rest of its shard too instead of running it to the end.
int_out=$scratch/ddp_int
slow=(--set executor.max_in_flight=1 --set executor.num_threads=1)
torchrun_2 eval_int eval "${eval_args[@]}" "${slow[@]}" --out "$int_out" >"$scratch/ddp_int.txt" 2>&1 &
launcher=$!
rank1=
for _ in $(seq 1200); do
  if [ -z "$rank1" ]; then
    for p in $(pgrep -f "$int_out"); do
      tr '\0' '\n' <"/proc/$p/environ" 2>/dev/null | grep -qx 'RANK=1' && rank1=$p
    done
  fi
  journal=$int_out/manifest.partial.shard-1-of-2.jsonl
  [ -n "$rank1" ] && [ -s "$journal" ] && [ "$(wc -l <"$journal")" -ge 2 ] && break
  sleep 0.05
done
check "rank 1 of the eval found (pid ${rank1:-none})" test -n "$rank1"
kill -INT "$rank1"
wait "$launcher"
check "rank 0 says which rank stopped it" contains "$scratch/ddp_int.txt" \
  "rank 0/2\]: stopped because rank 1 was interrupted by SIGINT"
# torchrun lists the workers that had exited when it looked (every 5 s); the ranks leave
# together, so that is usually both, and rank 0's own line says how it ended either way.
check "the ranks exit 130" "$py" -c '
import re, sys; t = open(sys.argv[1]).read()
codes = re.findall(r"^\s+exitcode\s+:\s+(-?\d+)", t, re.M)  # the failure summary: one line per rank
assert 1 <= len(codes) <= 2 and set(codes) == {"130"}, codes' "$scratch/ddp_int.txt"
check "rank 0 cancelled part of its shard" "$py" - "$int_out/manifest.shard-0-of-2.jsonl" <<'PY'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
status = [r["status"] for r in rows]
assert "cancelled" in status and set(status) <= {"done", "cancelled"}, status
PY
torchrun_2 eval_int_other eval "${eval_args[@]}" --out "$int_out" --resume >"$scratch/ddp_int_other.txt" 2>&1
other_code=$?
check "a resume without the run's --set values is refused (torchrun exit $other_code)" test "$other_code" -ne 0
check "the refusal names the graph" contains "$scratch/ddp_int_other.txt" "is another graph than this command's"
check "no merge is tried after the refusal" bash -c "! grep -q 'merging the shards' '$scratch/ddp_int_other.txt'"
check "the stopped eval resumes under torchrun" exit_code 0 "$scratch/ddp_int_resume.txt" torchrun_2 eval_int_resume \
  eval "${eval_args[@]}" "${slow[@]}" --out "$int_out" --resume
check "the resumed eval equals the unsharded run" "$py" - "$scratch" "$scratch/single/metrics.json" \
  "$int_out/metrics.json" <<'PY'
import json, sys
sys.path.insert(0, sys.argv[1]); from same_counts import close
a, b = (json.load(open(p)) for p in sys.argv[2:])
assert a["num_samples"] == b["num_samples"], (a["num_samples"], b["num_samples"])
close(a["counts"], b["counts"], "counts")
assert a["counts"]["long"]["pq_tp"] > 10, a["counts"]["long"]
PY

check "shard 0 job" exit_code 0 "$scratch/s0.txt" "$tbp" eval "${eval_args[@]}" --shard 0/2 --out "$scratch/s0"
check "shard 1 job" exit_code 0 "$scratch/s1.txt" "$tbp" eval "${eval_args[@]}" --shard 1/2 --out "$scratch/s1"
check "a shard job says how to merge" contains "$scratch/s1.txt" "tbp metrics --merge"
check "merge the shard jobs" exit_code 0 "$scratch/merge.txt" "$tbp" metrics --merge "$scratch/s0" "$scratch/s1" \
  --out "$scratch/merged"
check "--shard under torchrun is refused" exit_code 0 "$scratch/both.txt" bash -c \
  "! RANK=0 WORLD_SIZE=2 MASTER_ADDR=127.0.0.1 MASTER_PORT=1 '$tbp' eval ${eval_args[*]} --shard 0/2 --out '$scratch/both' >'$scratch/both_out.txt' 2>&1"
check "the refusal says why" contains "$scratch/both_out.txt" "the rank already picks the shard"

check "sharded metrics and manifests equal the unsharded run" "$py" - "$scratch" <<'PY'
import json, os, sys
root = sys.argv[1]
sys.path.insert(0, root); from same_counts import close
def load(d):
    return json.load(open(os.path.join(root, d, "metrics.json")))
def manifest(d):
    return [json.loads(l) for l in open(os.path.join(root, d, "manifest.jsonl"))]
single = load("single")
assert single["num_samples"] > 0
assert single["counts"]["long"]["pq_tp"] > 10 and single["counts"]["long"]["iou_tp"] > 100, single["counts"]["long"]
plan = json.load(open(os.path.join(root, "ddp", "shard_plan.json")))
per_shard = [sum(1 for s in plan["samples"] if s["shard"] == k) for k in (0, 1)]
assert min(per_shard) > 0, per_shard
for d in ("ddp", "merged"):
    close(single["counts"], load(d)["counts"], d)
    close(single["iou"], load(d)["iou"], d)
    m, s = manifest(d), manifest("single")
    assert [x["sample_token"] for x in m] == [x["sample_token"] for x in s], d + ": manifest order"
    assert all(x["status"] == "done" for x in m), d
    assert [x["sequence"] for x in m] == list(range(len(s))), d
    # each scene stays on one shard
    by_scene = {}
    for x in m: by_scene.setdefault(x["scene_token"], set()).add(x["shard"])
    assert all(len(v) == 1 for v in by_scene.values()), by_scene
for d in ("ddp", "s0", "s1"):
    names = os.listdir(os.path.join(root, d))
    assert not [n for n in names if ".tmp" in n], names
for k in (0, 1):
    assert os.path.exists(os.path.join(root, "ddp", "manifest.shard-%d-of-2.jsonl" % k))
    assert os.path.exists(os.path.join(root, "ddp", "metrics.shard-%d-of-2.json" % k))
print("equal over %d samples; shards of %s samples" % (single["num_samples"], per_shard))
PY

check "a missing shard fails the merge" exit_code 1 "$scratch/partial.txt" "$tbp" metrics --merge "$scratch/s0" \
  --out "$scratch/partial"
check "the missing shard is named" contains "$scratch/partial.txt" "shard 1 has no metrics file"
check "its samples are in the manifest as failed" "$py" - "$scratch/partial/manifest.jsonl" <<'PY'
import json, sys
lines = [json.loads(l) for l in open(sys.argv[1])]
lost = [l for l in lines if l["shard"] == 1]
assert lost and all(l["status"] == "failed" and "shard 1 of 2 did not finish" in l["reason"] for l in lost), lost[:2]
assert all(l["status"] == "done" for l in lines if l["shard"] == 0)
PY

check "run under torchrun" exit_code 0 "$scratch/run.txt" torchrun_2 run run --graph "$root/configs/tbp_former_tiny.pbtxt" \
  --dataroot "$world" --version v1.0-mini --split train --out "$scratch/run"
check "every sample's outputs, one manifest" "$py" - "$scratch/run" <<'PY'
import json, os, sys
out = sys.argv[1]
lines = [json.loads(l) for l in open(os.path.join(out, "manifest.jsonl"))]
assert lines and all(l["status"] == "done" for l in lines), lines[:2]
for l in lines:  # the graph's TensorDump writes <out>/<token>/*.npy
    d = os.path.join(out, l["sample_token"])
    assert os.path.isdir(d) and [f for f in os.listdir(d) if f.endswith(".npy")], l["sample_token"]
assert {l["shard"] for l in lines} == {0, 1}, "both ranks ran"
PY
# Separate `tbp run --shard` jobs write manifests only; the merge then merges just those.
run_args=(--graph "$root/configs/tbp_former_tiny.pbtxt" --dataroot "$world" --version v1.0-mini --split train)
check "run shard 0" exit_code 0 "$scratch/r0.txt" "$tbp" run "${run_args[@]}" --shard 0/2 --out "$scratch/r0"
check "run shard 1" exit_code 0 "$scratch/r1.txt" "$tbp" run "${run_args[@]}" --shard 1/2 --out "$scratch/r1"
check "merge of run shards" exit_code 0 "$scratch/rmerge.txt" "$tbp" metrics --merge "$scratch/r0" "$scratch/r1" \
  --out "$scratch/rmerged"
check "the run shards' manifest is whole" "$py" - "$scratch/rmerged/manifest.jsonl" "$scratch/run/manifest.jsonl" <<'PY'
import json, sys
a = [json.loads(l) for l in open(sys.argv[1])]
b = [json.loads(l) for l in open(sys.argv[2])]
assert [x["sample_token"] for x in a] == [x["sample_token"] for x in b] and all(x["status"] == "done" for x in a)
PY
finish
