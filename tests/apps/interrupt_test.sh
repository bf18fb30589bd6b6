#!/usr/bin/env bash
# SIGINT and SIGTERM during a batch run: the command stops its source, lets the samples in
# flight finish, writes a manifest that records each of them, leaves no partial file, and
# exits 130 or 143. `tbp eval` writes no metrics.json for the part of the split it saw.
# `tbp labels` records the samples it did not start as cancelled; `tbp train` saves its
# state at the last completed step, from which --resume goes on.
# Usage: interrupt_test.sh <tbp binary> <repo root> <scratch dir>
set -uo pipefail
tbp=$1 root=$2 scratch=$3
py=/usr/bin/python3
rm -rf "$scratch" && mkdir -p "$scratch"
source "$(dirname "${BASH_SOURCE[0]}")/../lib/checks.sh"  # check, contains, exit_code
cd "$scratch"

check "generate" exit_code 0 gen.txt "$tbp" generate --out world --scenes 2 --samples-per-scene 12 \
  --image-size 256x144
args=(--graph "$root/configs/tbp_former_tiny.pbtxt" --dataroot world --version v1.0-mini --split train
      --checkpoint "$root/models/tiny_tbp_former.pt" --set executor.max_in_flight=1 --set executor.num_threads=1)
check "uninterrupted eval" exit_code 0 full.txt "$tbp" eval "${args[@]}" --out full
total=$(wc -l <full/manifest.jsonl)

# interrupted SIGNAL OUT: starts `tbp eval`, sends SIGNAL once two samples are done, waits.
interrupted() {
  "$tbp" eval "${args[@]}" --out "$2" >"$2.txt" 2>&1 &
  local pid=$! waited=0
  until grep -q ' [2-9]/[0-9]* samples\| 1[0-9]/[0-9]* samples' "$2.txt" 2>/dev/null; do
    sleep 0.05
    waited=$((waited + 1))
    [ "$waited" -lt 1200 ] || { kill -KILL "$pid"; echo "  no progress in 60 s"; return 1; }
  done
  kill "-$1" "$pid"
  [ "${3:-}" = twice ] && { sleep 0.2; kill "-$1" "$pid"; }  # torchrun's echo of a terminal's Ctrl-C
  wait "$pid"
  echo $? >"$2.code"
}
accounted() {  # accounted OUT: every sample recorded, started ones done, the rest cancelled, nothing partial
  "$py" - "$1" "$total" <<'PY'
import json, os, sys
out, total = sys.argv[1], int(sys.argv[2])
rows = [json.loads(l) for l in open(os.path.join(out, "manifest.jsonl"))]
assert len(rows) == total, f"{len(rows)} samples recorded of {total}"
status = [r["status"] for r in rows]
done = [r for r in rows if r["status"] == "done"]
assert len(done) >= 2 and status.count("cancelled") >= 1, status
assert status == sorted(status, key=lambda s: s != "done"), "cancelled samples come after the started ones"
assert set(status) <= {"done", "cancelled"}, status
assert [r["sequence"] for r in rows] == list(range(total))
for r in rows:
    if r["status"] == "cancelled":
        assert r["reason"] == "cancelled: the run was interrupted before it started", r
        assert not os.path.exists(os.path.join(out, "instances", r["sample_token"])), r
for r in done:  # the finished samples' outputs are complete
    for name in ("instance.npy", "segmentation.npy"):
        assert os.path.getsize(os.path.join(out, "instances", r["sample_token"], name)) > 0
leftovers = [os.path.join(d, f) for d, _, fs in os.walk(out) for f in fs if f.endswith(".tmp")]
assert not leftovers, leftovers
assert not os.path.exists(os.path.join(out, "metrics.json")), "metrics.json of a part of the split"
PY
}
for spec in INT:130 TERM:143; do
  IFS=: read -r signal code <<<"$spec"
  interrupted "$signal" "sig_$signal"
  check "SIG$signal: exit $code" test "$(cat "sig_$signal.code")" = "$code"
  check "SIG$signal: said so" contains "sig_$signal.txt" \
    "interrupted by SIG$signal: the [0-9]* samples it had started finished; they and the [0-9]* it had not"
  check "SIG$signal: every started sample recorded, nothing partial" accounted "sig_$signal"
done

# A second SIGINT 0.2 s after the first is the same Ctrl-C (terminal + torchrun): still graceful.
interrupted INT sig_echo twice
check "SIGINT twice within 2 s: exit 130" test "$(cat sig_echo.code)" = 130
check "SIGINT twice within 2 s: still the orderly stop" contains sig_echo.txt \
  "interrupted by SIGINT: the [0-9]* samples it had started finished"
check "SIGINT twice within 2 s: every started sample recorded" accounted sig_echo

# wait_for PATTERN FILE PID: until FILE matches PATTERN (grep -E), or 60 s (then kills PID).
wait_for() {
  local waited=0
  until grep -qE "$1" "$2" 2>/dev/null; do
    sleep 0.02
    waited=$((waited + 1))
    [ "$waited" -lt 3000 ] || { kill -KILL "$3"; echo "  '$1' not in $2 after 60 s"; return 1; }
  done
}

# tbp labels on a fine grid (slow enough to be cut): done, then cancelled, all in the manifest.
"$tbp" labels --dataroot world --version v1.0-mini --split train --out labels --threads 1 \
  --range 100 --resolution 0.25 >labels.txt 2>&1 &
pid=$!
wait_for ' [2-9]/[0-9]+ samples' labels.txt "$pid" && kill -INT "$pid"
wait "$pid"
check "labels: exit 130" test $? = 130
check "labels: said so" contains labels.txt "tbp labels: interrupted by SIGINT: [0-9]* samples labelled or failed"
check "labels: every sample in the manifest" "$py" - labels <<'PY'
import json, os, sys
out = sys.argv[1]
rows = [json.loads(l) for l in open(os.path.join(out, "manifest.jsonl"))]
status = [r["status"] for r in rows]
assert len(rows) == 12, len(rows)  # the train split's scene: 6 with a full window, 6 skipped without one
assert status.count("skipped") == 6, status
assert status.count("done") >= 2 and status.count("cancelled") >= 1, status
assert all(r["reason"] == "interrupted by SIGINT" for r in rows if r["status"] == "cancelled")
for r in rows:
    d = os.path.join(out, r["sample_token"])
    if r["status"] == "done":
        assert sorted(os.listdir(d)) == sorted(n + ".npy" for n in
            ("segmentation", "instance", "centerness", "offset", "flow", "hdmap")), os.listdir(d)
    elif r["status"] == "cancelled":
        assert not os.path.exists(d), d
leftovers = [f for d, _, fs in os.walk(out) for f in fs if ".tmp" in f]
assert not leftovers, leftovers
PY

# tbp train: the step under way finishes and the state is saved at it.
train=(train --graph "$root/configs/tbp_former_tiny.pbtxt" --dataroot world --version v1.0-mini --split train
       --config "$root/configs/train/tiny_synthetic.pbtxt" --train-set val_split= --train-set epochs=100
       --train-set checkpoint_every=100000 --out run)
"$tbp" "${train[@]}" --train-set max_steps=400 >train.txt 2>&1 &
pid=$!
wait_for '"step":2,' run/train_log.jsonl "$pid" && kill -TERM "$pid"
wait "$pid"
check "train: exit 143" test $? = 143
check "train: said so" contains train.txt "interrupted by SIGTERM after step [0-9]*: .*checkpoint.pt and train_state.pt"
steps=$(sed -n 's/.*interrupted by SIGTERM after step \([0-9]*\).*/\1/p' train.txt)
check "train: the log ends at that step" test "$(wc -l <run/train_log.jsonl)" = "${steps:-x}"
check "train: resume goes on from it" exit_code 0 train_resume.txt "$tbp" "${train[@]}" --resume \
  --train-set max_steps=$((steps + 1))
check "train: one step after the saved one" contains train_resume.txt "$((steps + 1)) steps (resumed at step $steps)"
finish
