#!/usr/bin/env bash
# `tbp eval` end to end: the tiny TBP-Former graph plus post-processing, labels and
# metrics in one graph. Checks the metrics.json schema and ranges, that every sample is
# accounted for (scored, or not scored with a reason), the instance maps in tbp labels'
# layout, and that the in-graph result equals the independent path `tbp labels` +
# `tbp metrics` on the written instance maps, as does `tbp metrics` on the raw heads
# (post-processed there; other NMS options change the instances). The graph carries the shipped trained model, so
# the compared IoU and VPQ are far from 0 (an untrained graph scores 0 on both paths alike).
# Usage: eval_command_test.sh <tbp binary> <repo root> <scratch dir>
set -uo pipefail
tbp=$1 root=$2 scratch=$3
py=/usr/bin/python3
rm -rf "$scratch" && mkdir -p "$scratch"
source "$(dirname "${BASH_SOURCE[0]}")/../lib/checks.sh"  # check, contains, exit_code

world=$scratch/world
check "generate" exit_code 0 "$scratch/gen.txt" "$tbp" generate --out "$world" --scenes 2 --samples-per-scene 9 \
  --image-size 256x144
data=(--dataroot "$world" --version v1.0-mini --split train)
check "eval" exit_code 0 "$scratch/eval.txt" "$tbp" eval --graph "$root/configs/tbp_former_tiny.pbtxt" "${data[@]}" \
  --checkpoint "$root/models/tiny_tbp_former.pt" --out "$scratch/eval"
check "eval prints the table" contains "$scratch/eval.txt" "VPQ"
check "metrics.json" "$py" - "$scratch/eval" <<'PY'
import json, os, sys, numpy as np
out = sys.argv[1]
m = json.load(open(os.path.join(out, "metrics.json")))
for k in ("iou", "vpq", "vrq", "vsq"):
    for r in ("short", "long"):
        assert 0.0 <= m[k][r] <= 1.0, (k, r, m[k][r])
manifest = [json.loads(l) for l in open(os.path.join(out, "manifest.jsonl"))]
assert all(r["status"] == "done" for r in manifest)
# 9 key frames per scene, window 3 + 4: samples 2..4 have full windows.
assert m["num_samples"] == 3, m["num_samples"]
assert len(m["not_scored"]) == len(manifest) - 3, (len(m["not_scored"]), len(manifest))
assert all("no full window" in r["reason"] for r in m["not_scored"])
for r in manifest:
    inst = np.load(os.path.join(out, "instances", r["sample_token"], "instance.npy"))
    seg = np.load(os.path.join(out, "instances", r["sample_token"], "segmentation.npy"))
    assert inst.dtype == np.int32 and inst.shape == (5, 50, 50), inst.shape
    assert seg.dtype == np.uint8 and seg.shape == (5, 50, 50)
    assert ((inst > 0) <= (seg > 0)).all(), "instances lie inside the predicted foreground"
print("ok")
PY
check "labels" exit_code 0 "$scratch/labels.txt" "$tbp" labels "${data[@]}" --range 25 --resolution 1.0 \
  --out "$scratch/labels"
check "metrics" exit_code 0 "$scratch/metrics.txt" "$tbp" metrics --pred "$scratch/eval/instances" \
  --gt "$scratch/labels" --resolution 1.0 --out "$scratch/metrics.json"
check "in-graph equals tbp labels + tbp metrics" "$py" - "$scratch/eval/metrics.json" "$scratch/metrics.json" <<'PY'
import json, sys
a, b = (json.load(open(p)) for p in sys.argv[1:3])
assert a["num_samples"] == b["num_samples"] == 3, (a["num_samples"], b["num_samples"])
# The trained model finds the vehicles: the equality below compares real scores, not zeros.
assert a["iou"]["short"] > 0.2 and a["vpq"]["short"] > 0.1, (a["iou"], a["vpq"])
for k in ("iou", "vpq", "vrq", "vsq"):
    for r in ("short", "long"):
        assert abs(a[k][r] - b[k][r]) < 1e-12, (k, r, a[k][r], b[k][r])
# Both sum the samples' counts in token order, so even the floating-point IoU sums agree
# exactly. (The hd map is scored in the graph only: the instance maps carry none.)
def vehicle(counts):
    return {r: {k: v for k, v in counts[r].items() if k != "hdmap"} for r in ("short", "long")}
assert vehicle(a["counts"]) == vehicle(b["counts"]), (a["counts"], b["counts"])
print("ok")
PY
# The raw heads tbp eval writes beside its instances, post-processed by tbp metrics, score what
# the graph scored: a saved run is re-scored without its model.
check "metrics of the raw heads" exit_code 0 "$scratch/raw.txt" "$tbp" metrics --pred "$scratch/eval" \
  --gt "$scratch/labels" --resolution 1.0 --out "$scratch/raw.json"
check "raw heads' metrics equal the graph's" "$py" - "$scratch/eval/metrics.json" "$scratch/raw.json" <<'PY'
import json, sys
a, b = (json.load(open(p)) for p in sys.argv[1:3])
assert a["num_samples"] == b["num_samples"] == 3, (a["num_samples"], b["num_samples"])
def vehicle(counts):
    return {r: {k: v for k, v in counts[r].items() if k != "hdmap"} for r in ("short", "long")}
assert vehicle(a["counts"]) == vehicle(b["counts"]), (a["counts"], b["counts"])
assert a["vpq"]["short"] > 0.1, a["vpq"]
print("ok")
PY
# One side of the two comparisons above, against numpy: FIERY's per-frame decoding written out
# independently of eval/postprocess/ (argmax foreground; centres above 0.1 in float32 that are
# the maximum of their 3 x 3 window, the first 100 in raster order; every foreground pixel joins
# the centre nearest to itself plus its offset). Frame 0's ids are the decoding's own; later
# frames' ids are relinked over time, so they are compared as partitions of the pixels.
check "the graph's instances equal a numpy decoding of its raw heads" "$py" - "$scratch/eval" <<'PY'
import os, sys, numpy as np
out = sys.argv[1]
def decode(seg, heat, offset):
    X, Y = heat.shape
    fg = seg[1] > seg[0]
    h = np.where(heat > np.float32(0.1), heat, np.float32(-1))
    padded = np.full((X + 2, Y + 2), -np.inf, np.float32); padded[1:-1, 1:-1] = h
    pooled = np.max([padded[i:i + X, j:j + Y] for i in range(3) for j in range(3)], axis=0)
    centres = np.argwhere((h == pooled) & (h > 0))[:100].astype(np.float32)
    ids = np.zeros((X, Y), np.int32)
    if len(centres):
        rows, cols = np.meshgrid(np.arange(X, dtype=np.float32), np.arange(Y, dtype=np.float32), indexing="ij")
        target = np.stack([rows + offset[0], cols + offset[1]], -1)
        d = ((target[:, :, None, :] - centres[None, None]) ** 2).sum(-1)
        ids = (d.argmin(-1) + 1).astype(np.int32) * fg
    _, consecutive = np.unique(ids, return_inverse=True)  # 0..K by sorted unique value, as FIERY
    return consecutive.reshape(X, Y).astype(np.int32)
def same_partition(a, b):
    pairs = set(zip(a.ravel().tolist(), b.ravel().tolist()))
    return len(pairs) == len(set(a.ravel().tolist())) == len(set(b.ravel().tolist())) and ((a == 0) == (b == 0)).all()
tokens = sorted(os.listdir(os.path.join(out, "instances")))
instances = 0
for tok in tokens:
    got = np.load(os.path.join(out, "instances", tok, "instance.npy"))
    seg, heat, off = (np.load(os.path.join(out, tok, n + ".npy")) for n in ("segmentation", "centerness", "offset"))
    for t in range(got.shape[0]):
        want = decode(seg[t], heat[t, 0], off[t])
        if t == 0:
            assert (want == got[0]).all(), (tok, "frame 0", int((want != got[0]).sum()), "pixels differ")
        else:
            assert same_partition(want, got[t]), (tok, "frame", t)
        instances += int(want.max())
assert instances > 20, instances  # the trained model finds vehicles: the comparison is not of empty maps
print("ok:", len(tokens), "samples,", instances, "decoded instances")
PY
check "an even --nms-kernel is refused" exit_code 2 "$scratch/nms4.txt" "$tbp" metrics --pred "$scratch/eval" \
  --gt "$scratch/labels" --nms-kernel 4 --out "$scratch/nms4.json"
check "the refusal names the flag" contains "$scratch/nms4.txt" "nms-kernel a positive odd number"
check "a wider NMS window changes the instances" exit_code 0 "$scratch/nms9.txt" "$tbp" metrics \
  --pred "$scratch/eval" --gt "$scratch/labels" --resolution 1.0 --nms-kernel 9 --centre-threshold 0.5 \
  --out "$scratch/nms9.json"
check "and so the instance counts" "$py" -c '
import json, sys
a, b = (json.load(open(p))["counts"]["long"] for p in sys.argv[1:3])
assert a["iou_tp"] == b["iou_tp"], "the segmentation does not depend on the centres"
assert (a["pq_tp"], a["pq_fp"], a["pq_fn"]) != (b["pq_tp"], b["pq_fp"], b["pq_fn"]), (a, b)' \
  "$scratch/raw.json" "$scratch/nms9.json"
# Flow-warped future instances: the graph's (tbp eval --future-instances flow-warp) equal the
# same decoding of the raw heads by tbp metrics; the present frame is scored as before, and
# IoU, which reads the segmentation head, not the instances, is FIERY's at every frame.
check "eval --future-instances flow-warp" exit_code 0 "$scratch/evalfw.txt" "$tbp" eval \
  --graph "$root/configs/tbp_former_tiny.pbtxt" "${data[@]}" --checkpoint "$root/models/tiny_tbp_former.pt" \
  --future-instances flow-warp --out "$scratch/evalfw"
check "metrics --future-instances flow-warp" exit_code 0 "$scratch/rawfw.txt" "$tbp" metrics \
  --pred "$scratch/eval" --gt "$scratch/labels" --resolution 1.0 --future-instances flow-warp \
  --out "$scratch/rawfw.json"
check "both flow-warped decodings agree, differ from FIERY's in the future's VPQ only" "$py" - \
  "$scratch/evalfw/metrics.json" "$scratch/rawfw.json" "$scratch/eval/metrics.json" <<'PY'
import json, sys
graph, raw, fiery = (json.load(open(p)) for p in sys.argv[1:4])
for r in ("short", "long"):
    g, w, f = graph["counts"][r], raw["counts"][r], fiery["counts"][r]
    assert g["per_frame"] == w["per_frame"], (r, g["per_frame"], w["per_frame"])
    assert g["per_frame"][0] == f["per_frame"][0], (r, g["per_frame"][0], f["per_frame"][0])
    assert g["per_frame"][1:] != f["per_frame"][1:], r
    for t, (gt, ft) in enumerate(zip(g["per_frame"], f["per_frame"])):  # IoU: the head's segmentation
        assert [gt[k] for k in ("iou_tp", "iou_fp", "iou_fn")] == [ft[k] for k in ("iou_tp", "iou_fp", "iou_fn")], (r, t)
print("ok")
PY
check "flow-warped instances equal a numpy re-implementation on the raw heads" "$py" - "$scratch/evalfw" <<'PY'
# Independent of eval/postprocess/flow_warp_instances.cc: each present instance moves by the
# running sum of its mean flow (read over its shifted cells inside the grid), rounded half to
# even once per instance; smaller ids claim cells first; gone once no cell is inside.
import os, sys, numpy as np
out = sys.argv[1]
tokens = sorted(os.listdir(os.path.join(out, "instances")))
assert tokens
moved_any = False
for tok in tokens:
    got = np.load(os.path.join(out, "instances", tok, "instance.npy"))
    flow = np.load(os.path.join(out, tok, "flow.npy")).astype(np.float64)
    T, X, Y = got.shape
    want = np.zeros_like(got); want[0] = got[0]
    shift = {i: np.zeros(2) for i in np.unique(got[0]) if i}
    gone = set()
    for t in range(1, T):
        for i in sorted(shift):
            if i in gone: continue
            cells = np.argwhere(got[0] == i)
            at = cells + np.rint(shift[i]).astype(int)
            inside = (at[:, 0] >= 0) & (at[:, 0] < X) & (at[:, 1] >= 0) & (at[:, 1] < Y)
            if not inside.any(): gone.add(i); continue
            shift[i] = shift[i] + flow[t - 1][:, at[inside, 0], at[inside, 1]].mean(1)
            new = cells + np.rint(shift[i]).astype(int)
            ok = (new[:, 0] >= 0) & (new[:, 0] < X) & (new[:, 1] >= 0) & (new[:, 1] < Y)
            for r, c in new[ok]:
                if want[t, r, c] == 0: want[t, r, c] = i
        moved_any |= bool((want[t] != want[0]).any())
    assert (got == want).all(), (tok, np.argwhere(got != want)[:5])
assert moved_any, "no instance moved: the comparison would not test the flow"
print("ok: %d samples" % len(tokens))
PY
check "a bad --future-instances is refused" exit_code 2 "$scratch/badfw.txt" "$tbp" eval \
  --graph "$root/configs/tbp_former_tiny.pbtxt" "${data[@]}" --future-instances warp --out "$scratch/badfw"
check "the refusal names the choices" contains "$scratch/badfw.txt" "must be per-frame or flow-warp"
bad_raw=$scratch/bad_raw
token=$(ls "$scratch/labels" | head -1)
mkdir -p "$bad_raw/$token" && cp "$scratch/eval/$token"/*.npy "$bad_raw/$token/"
"$py" -c 'import numpy as np, sys; np.save(sys.argv[1], np.zeros((5, 2, 50, 50), np.float32))' \
  "$bad_raw/$token/centerness.npy"
check "a mis-shaped raw head is not scored" exit_code 1 "$scratch/bad_raw.txt" "$tbp" metrics --pred "$bad_raw" \
  --gt "$scratch/labels" --resolution 1.0 --out "$scratch/bad_raw.json"
check "its file and the expected shape are named" contains "$scratch/bad_raw.txt" \
  "$token/centerness.npy: shape \[5, 2, 50, 50\], expected \[5, 1, 50, 50\]"
labels_equal() {  # the in-graph labels of the scored samples are tbp labels' files, byte for byte
  local n=0
  for f in "$scratch"/eval/labels/*/*.npy; do
    cmp -s "$f" "$scratch/labels/${f#"$scratch"/eval/labels/}" || { echo "  differs: $f"; return 1; }
    n=$((n + 1))
  done
  [ "$n" -eq 9 ]  # 3 scored samples x instance, segmentation, hdmap
}
check "eval writes the scored samples' labels as tbp labels does" labels_equal
check "eval --visualize" exit_code 0 "$scratch/evalvis.txt" "$tbp" eval --graph "$root/configs/tbp_former_tiny.pbtxt" \
  "${data[@]}" --set dataset.max_samples=4 --visualize --out "$scratch/evalvis"
pictures() {
  [ "$(ls "$scratch"/evalvis/pictures/*.png | wc -l)" -eq 4 ] && ls "$scratch"/evalvis/pictures/scene-0061.* >/dev/null
}
check "eval --visualize draws every sample and the scene video" pictures
check "not a TBP-Former graph" exit_code 2 "$scratch/bad.txt" "$tbp" eval --graph "$root/configs/demo.pbtxt" \
  "${data[@]}" --out "$scratch/bad"
check "names what is missing" contains "$scratch/bad.txt" "NuScenesSourceNode"

echo "eval_command_test: $passed passed, $failures failed"
[ "$failures" -eq 0 ]
