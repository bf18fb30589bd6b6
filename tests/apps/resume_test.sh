#!/usr/bin/env bash
# `tbp eval --resume` (and so `tbp run --resume`, which it runs) after SIGINT and after
# SIGKILL: the resumed folder equals an uninterrupted eval's: the manifest lists every sample
# done in source order, metrics.json is the same file, every instance and label map has the
# same bytes, and no journal or temporary file is left. Also what --resume refuses.
# Usage: resume_test.sh <tbp binary> <repo root> <scratch dir>
set -uo pipefail
tbp=$1 root=$2 scratch=$3
py=/usr/bin/python3
rm -rf "$scratch" && mkdir -p "$scratch"
source "$(dirname "${BASH_SOURCE[0]}")/../lib/checks.sh"  # check, contains, exit_code
cd "$scratch"

check "generate" exit_code 0 gen.txt "$tbp" generate --out world --scenes 3 --samples-per-scene 10 \
  --image-size 256x144
args=(--graph "$root/configs/tbp_former_tiny.pbtxt" --dataroot world --version v1.0-mini --split train
      --checkpoint "$root/models/tiny_tbp_former.pt" --set executor.max_in_flight=2 --set executor.num_threads=2
      --set executor.deterministic=true)
check "uninterrupted eval" exit_code 0 full.txt "$tbp" eval "${args[@]}" --out full
total=$(wc -l <full/manifest.jsonl)  # the train split's samples

# cut SIGNAL LINES OUT: starts `tbp eval`, sends SIGNAL once the journal holds LINES samples.
cut() {
  "$tbp" eval "${args[@]}" --out "$3" >"$3.txt" 2>&1 &
  local pid=$! waited=0
  until [ "$(cat "$3/manifest.partial.jsonl" 2>/dev/null | wc -l)" -ge "$2" ]; do
    sleep 0.02
    waited=$((waited + 1))
    [ "$waited" -lt 3000 ] || { kill -KILL "$pid"; echo "  no progress in 60 s"; return 1; }
  done
  kill "-$1" "$pid"
  wait "$pid"
  echo $? >"$3.code"
}
same_as_full() {  # same_as_full OUT: the resumed folder holds what the uninterrupted one does
  "$py" - full "$1" <<'PY'
import filecmp, json, os, sys
full, out = sys.argv[1:]
rows = lambda d: [json.loads(l) for l in open(os.path.join(d, "manifest.jsonl"))]
want, got = rows(full), rows(out)
assert [r["sample_token"] for r in got] == [r["sample_token"] for r in want], "samples or their order differ"
assert all(r["status"] == "done" for r in got), [r for r in got if r["status"] != "done"]
assert [r["sequence"] for r in got] == list(range(len(got)))
assert filecmp.cmp(os.path.join(full, "metrics.json"), os.path.join(out, "metrics.json"), shallow=False), \
    "metrics.json differs"
for sub in ("instances", "labels"):  # labels: the samples with a full window
    assert sorted(os.listdir(os.path.join(full, sub))) == sorted(os.listdir(os.path.join(out, sub))), sub
    for token in os.listdir(os.path.join(full, sub)):
        d = os.path.join(full, sub, token)
        for name in os.listdir(d):
            assert filecmp.cmp(os.path.join(d, name), os.path.join(out, sub, token, name),
                               shallow=False), f"{sub}/{token}/{name} differs"
left = [os.path.join(d, f) for d, _, fs in os.walk(out) for f in fs if ".tmp" in f or f.endswith(".partial.jsonl")]
assert not left, left
PY
}

# SIGINT inside the first scene: nothing can be skipped, the cut scene runs again whole.
cut INT 2 sigint
check "SIGINT: exit 130" test "$(cat sigint.code)" = 130
check "SIGINT: no metrics.json for a part" test ! -e sigint/metrics.json
check "SIGINT: resume" exit_code 0 sigint_resume.txt "$tbp" eval "${args[@]}" --out sigint --resume
check "SIGINT: resume said what it ran" contains sigint_resume.txt "resumed sigint: [0-9]* samples run now"
check "SIGINT: resumed folder = uninterrupted" same_as_full sigint

# SIGKILL after the first scene: no manifest.jsonl, only the journal; scene 1 is skipped.
cut KILL 11 sigkill
check "SIGKILL: killed" test "$(cat sigkill.code)" = 137
check "SIGKILL: no manifest, a journal" test ! -e sigkill/manifest.jsonl -a -s sigkill/manifest.partial.jsonl
check "SIGKILL: resume" exit_code 0 sigkill_resume.txt "$tbp" eval "${args[@]}" --out sigkill --resume
check "SIGKILL: the finished scene skipped" contains sigkill_resume.txt "samples run now, [1-9][0-9]* finished earlier"
check "SIGKILL: resumed folder = uninterrupted" same_as_full sigkill

# Resuming a finished eval runs nothing and leaves the same metrics.
check "finished: resume" exit_code 0 again.txt "$tbp" eval "${args[@]}" --out full --resume
check "finished: nothing run" contains again.txt "resumed full: 0 samples run now, $total finished earlier"
check "finished: folder unchanged" same_as_full full

# What --resume refuses.
check "empty folder: exit 2" exit_code 2 empty.txt "$tbp" eval "${args[@]}" --out empty --resume
check "empty folder: named" contains empty.txt "empty holds no earlier run (no graph.pbtxt)"
check "another graph: exit 2" exit_code 2 graph.txt "$tbp" eval "${args[@]}" --out full --resume \
  --set executor.max_in_flight=1
check "another graph: named" contains graph.txt "full/graph.pbtxt is another graph than this command's"
check "another split: exit 1" exit_code 1 split.txt "$tbp" eval "${args[@]/train/val}" --out full --resume
check "another split: named" contains split.txt "$total of the $total samples the earlier run finished are not samples of this run"
check "a demo source: exit 2" exit_code 2 demo.txt "$tbp" run --graph "$root/configs/demo.pbtxt" --out demo --resume
check "a demo source: named" contains demo.txt "needs a NuScenesSourceNode"
finish
