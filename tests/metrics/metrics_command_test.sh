#!/usr/bin/env bash
# `tbp metrics` end to end: label-style .npy folders written by numpy, a prediction folder
# missing one token, holding one mis-shaped file and one token the labels lack; and .npy files
# whose headers lie (shapes larger than the file, non-integer or negative dimensions).
# Usage: metrics_command_test.sh <tbp binary> <scratch dir>
set -uo pipefail
tbp=$1 scratch=$2
rm -rf "$scratch" && mkdir -p "$scratch"
source "$(dirname "${BASH_SOURCE[0]}")/../lib/checks.sh"  # check, contains, exit_code

json_value() {  # json_value <file> <python expression on d> <expected>: |value - expected| < 1e-9
  /usr/bin/python3 - "$@" <<'EOF'
import json, sys
d = json.load(open(sys.argv[1]))
v = eval(sys.argv[2])
if abs(v - float(sys.argv[3])) > 1e-9:
    print(f"  {sys.argv[2]} = {v}, expected {sys.argv[3]}")
    sys.exit(1)
EOF
}

# gt: tokens a, b, c, d (50 x 50 @ 1 m, 3 frames); pred: a, b equal to gt, c missing,
# d with a mis-shaped instance.npy, e with no gt folder. hdmap.npy on a in both.
/usr/bin/python3 - "$scratch" <<'EOF' || { echo "FAIL: writing the .npy folders"; exit 1; }
import os, sys
import numpy as np
root = sys.argv[1]
def sample(seed):
    rng = np.random.default_rng(seed)
    inst = np.zeros((3, 50, 50), np.int32)
    for k in range(4):
        r, c = rng.integers(5, 40, 2)
        for t in range(3):
            inst[t, r:r + 4, c + t:c + t + 5] = 3 + k
    inst[:, 22:27, 22:27] = 9  # one vehicle inside the 30 m crop
    return inst, (inst > 0).astype(np.uint8)
def write(side, token, inst, seg, hd=None):
    d = os.path.join(root, side, token)
    os.makedirs(d, exist_ok=True)
    np.save(os.path.join(d, "instance.npy"), inst)
    np.save(os.path.join(d, "segmentation.npy"), seg)
    if hd is not None:
        np.save(os.path.join(d, "hdmap.npy"), hd)
hd = np.zeros((2, 50, 50), np.uint8); hd[0, :25] = 1; hd[1, 30] = 1
for i, token in enumerate("abcd"):
    inst, seg = sample(i)
    write("gt", token, inst, seg, hd if token == "a" else None)
    if token in "ab":
        write("pred", token, inst, seg, hd if token == "a" else None)
    if token == "d":
        write("pred", token, inst[:, :40], seg)
write("pred", "e", *sample(9))
open(os.path.join(root, "gt", "manifest.jsonl"), "w").write("{}\n")  # files are not tokens
# A prediction with one id switch on token a: vehicle 9 changes id at t = 2.
inst, seg = sample(0)
inst[2][inst[2] == 9] = 99
write("switch", "a", inst, seg)
EOF

out=$scratch/out/metrics.json
check "metrics runs" exit_code 0 "$scratch/run.txt" "$tbp" metrics --pred "$scratch/pred" --gt "$scratch/gt" \
  --out "$out" --resolution 1.0
check "summary line" contains "$scratch/run.txt" "scored 2 samples; 3 not scored:"
check "missing prediction named" contains "$scratch/run.txt" "  c: no prediction folder"
check "mis-shaped file named" contains "$scratch/run.txt" "  d: .*pred/d/instance.npy: shape \[3, 40, 50\]"
check "pred-only token named" contains "$scratch/run.txt" "  e: no ground-truth folder"
check "table printed" contains "$scratch/run.txt" "| tbp | 2 | 100.0 | 100.0 | 100.0 | 100.0 |"
check "metrics.md beside metrics.json" contains "$scratch/out/metrics.md" "| Method | Samples | IoU Short | IoU Long |"
check "hd map table" contains "$scratch/out/metrics.md" "Drivable Short"
for m in iou vpq vrq vsq; do
  for r in short long; do
    check "pred == gt: $m $r = 1" json_value "$out" "d['$m']['$r']" 1.0
  done
done
check "num_samples" json_value "$out" "d['num_samples']" 2
check "counts kept" json_value "$out" "d['counts']['long']['pq_fp'] + d['counts']['long']['pq_fn']" 0
check "hd-map IoU" json_value "$out" "d['hdmap_iou']['lane']['long']" 1.0
check "not_scored recorded" json_value "$out" "len(d['not_scored'])" 3
check "resolution recorded" json_value "$out" "d['resolution']" 1.0
# FIERY's defaults when nothing is said: cells of 0.5 m and a short range of 30 m.
check "metrics with the defaults" exit_code 0 "$scratch/defaults.txt" "$tbp" metrics --pred "$scratch/pred" \
  --gt "$scratch/gt" --out "$scratch/defaults.json"
check "default resolution 0.5 m" json_value "$scratch/defaults.json" "d['resolution']" 0.5
check "default short range 30 m" json_value "$scratch/defaults.json" "d['short_range_m']" 30

# An id switch: token a alone, vehicle 9 switched at t = 2. With n (GT id, frame) pairs,
# all matched at IoU 1 before, the switch leaves TP n - 1, FP 1, FN 1: VPQ (n - 1) / n.
n=$(/usr/bin/python3 -c "import numpy as np; i = np.load('$scratch/gt/a/instance.npy'); print(sum(len(np.unique(f[f > 0])) for f in i))")
sw=$scratch/switch.json
check "switch runs" exit_code 0 "$scratch/switch.txt" "$tbp" metrics --pred "$scratch/switch" --gt "$scratch/gt" \
  --out "$sw" --resolution 1.0
check "switch: tp" json_value "$sw" "d['counts']['long']['pq_tp']" $((n - 1))
check "switch: fp, fn" json_value "$sw" "d['counts']['long']['pq_fp'] * 10 + d['counts']['long']['pq_fn']" 11
check "switch: vpq long" json_value "$sw" "d['vpq']['long']" "$(/usr/bin/python3 -c "print(($n - 1) / $n)")"
check "switch: iou unchanged" json_value "$sw" "d['iou']['long']" 1.0

# Hostile .npy headers: a shape far larger than the file, a non-integer and a negative
# dimension. Each sample is not scored, with the file and the problem named; nothing crashes
# (before the header was checked, the first allocated 5e13 bytes and the others threw).
/usr/bin/python3 - "$scratch" <<'EOF' || { echo "FAIL: writing the hostile .npy files"; exit 1; }
import os, shutil, sys
d = sys.argv[1]
for token, shape in (("huge", "(3, 100000000, 100000)"), ("word", "(3, abc, 50)"), ("minus", "(-3, 50, 50)")):
    shutil.copytree(os.path.join(d, "pred", "a"), os.path.join(d, "hostile", token))
    shutil.copytree(os.path.join(d, "gt", "a"), os.path.join(d, "hostile_gt", token))
    header = "{'descr': '<i4', 'fortran_order': False, 'shape': %s, }" % shape
    header += " " * ((64 - (10 + len(header) + 1) % 64) % 64) + "\n"
    with open(os.path.join(d, "hostile", token, "instance.npy"), "wb") as f:
        f.write(b"\x93NUMPY\x01\x00" + bytes([len(header) & 255, len(header) >> 8]) + header.encode() + bytes(64))
EOF
check "hostile headers: exit 1, no crash" exit_code 1 "$scratch/hostile.txt" "$tbp" metrics --pred "$scratch/hostile" \
  --gt "$scratch/hostile_gt" --out "$scratch/hostile.json"
check "huge shape named" contains "$scratch/hostile.txt" "huge: .*hostile/huge/instance.npy: truncated data (shape (3, 100000000, 100000)"
check "word dimension named" contains "$scratch/hostile.txt" "word: .*dimension 'abc' that is not a non-negative integer"
check "negative dimension named" contains "$scratch/hostile.txt" "minus: .*dimension '-3' that is not a non-negative integer"

mkdir -p "$scratch/empty"
check "nothing to score: exit 1" exit_code 1 "$scratch/empty.txt" "$tbp" metrics --pred "$scratch/empty" \
  --gt "$scratch/gt" --out "$scratch/empty.json"
check "missing folder: exit 2" exit_code 2 "$scratch/missing.txt" "$tbp" metrics --pred "$scratch/nope" \
  --gt "$scratch/gt" --out "$scratch/x.json"
check "missing folder named" contains "$scratch/missing.txt" "--pred folder '$scratch/nope' does not exist"
check "missing option: exit 2" exit_code 2 "$scratch/usage.txt" "$tbp" metrics --gt "$scratch/gt"
check "--help names the resolution caveat" exit_code 0 "$scratch/help.txt" "$tbp" metrics --help
check "--help text" contains "$scratch/help.txt" "label folders do not record it"

echo "$passed passed, $failures failed"
[ "$failures" -eq 0 ]
