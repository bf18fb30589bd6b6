#!/usr/bin/env bash
# A disk that fills up, made with `ulimit -f` (writes past the limit fail with EFBIG): outputs
# fail cleanly. A sample whose file cannot be written is failed in the manifest, naming the
# file and "File too large"; no final name holds a half-written file; no temporary file is
# left; a run whose first file cannot be written does not start, and says why.
# Usage: disk_full_test.sh <tbp binary> <repo root> <scratch dir>
set -uo pipefail
tbp=$1 root=$2 scratch=$3
py=/usr/bin/python3
rm -rf "$scratch" && mkdir -p "$scratch"
source "$(dirname "${BASH_SOURCE[0]}")/../lib/checks.sh"  # check, contains, exit_code
cd "$scratch"

check "generate" exit_code 0 gen.txt "$tbp" generate --out world --scenes 1 --samples-per-scene 8 \
  --image-size 256x144
args=(--graph "$root/configs/tbp_former_tiny.pbtxt" --dataroot world --version v1.0-mini --split train
      --checkpoint "$root/models/tiny_tbp_former.pt" --set executor.max_in_flight=1)
limited() {  # limited KB command...: the command under a file-size limit of KB kilobytes
  local kb=$1; shift
  (ulimit -f "$kb" && exec "$@")
}
clean() {  # clean DIR: every .npy under DIR loads whole, and no temporary file is left
  "$py" - "$1" <<'PY'
import os, sys
import numpy as np
out = sys.argv[1]
left = [os.path.join(d, f) for d, _, fs in os.walk(out) for f in fs if ".tmp" in f]
assert not left, left
for d, _, fs in os.walk(out):
    for f in fs:
        if f.endswith(".npy"):
            np.load(os.path.join(d, f))  # raises on a truncated file
PY
}
failed_for_size() {  # failed_for_size MANIFEST N: N samples, all failed naming a file too large
  "$py" - "$1" "$2" <<'PY'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
assert len(rows) == int(sys.argv[2]), f"{len(rows)} samples recorded"
for r in rows:
    assert r["status"] == "failed", r
    assert "short write to " in r["reason"] and ".npy: File too large" in r["reason"], r["reason"]
PY
}

# 64 KB: the heads' 50x50 maps fit, the float segmentation scores [5, 2, 50, 50] (100 KB) do not.
check "eval under 64 KB: exit 3" exit_code 3 eval64.txt limited 64 "$tbp" eval "${args[@]}" --out e64
check "eval under 64 KB: every sample failed for the file" failed_for_size e64/manifest.jsonl 8
check "eval under 64 KB: nothing half-written" clean e64
check "eval under 64 KB: the failure named" contains eval64.txt "npy: File too large"

# 1 KB: not even the resolved graph fits. The run does not start, and says why.
check "eval under 1 KB: exit 2" exit_code 2 eval1.txt limited 1 "$tbp" eval "${args[@]}" --out e1
check "eval under 1 KB: the file named" contains eval1.txt "short write to e1/graph.pbtxt: File too large"
check "eval under 1 KB: no manifest.jsonl" test ! -e e1/manifest.jsonl
check "eval under 1 KB: no metrics.json" test ! -e e1/metrics.json
check "eval under 1 KB: nothing half-written" clean e1

# tbp labels: its 200x200 maps do not fit 64 KB.
check "labels under 64 KB: exit 3" exit_code 3 labels64.txt limited 64 "$tbp" labels --dataroot world \
  --version v1.0-mini --split train --out l64
check "labels under 64 KB: every labelled sample failed" "$py" - l64/manifest.jsonl <<'PY'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
tried = [r for r in rows if r["status"] != "skipped"]
assert tried and all(r["status"] == "failed" and "File too large" in r["reason"] for r in tried), tried
PY
check "labels under 64 KB: nothing half-written" clean l64
finish
