#!/usr/bin/env bash
# The TBP-Former graphs end to end through the `tbp` tool on a generated world:
# per-sample outputs and their shapes, seeded vs checkpointed runs bit for bit, a checkpoint
# Python's torch.load reads, checkpoint errors naming tensors, the paper-size graph's shapes
# (paper channels, levels and layers on a reduced grid and image) and the Warp mode.
# Usage: tbp_former_run_test.sh <tbp binary> <repo root> <scratch dir>
set -uo pipefail
tbp=$1 root=$2 scratch=$3
py=/usr/bin/python3
rm -rf "$scratch" && mkdir -p "$scratch"
source "$(dirname "${BASH_SOURCE[0]}")/../lib/checks.sh"  # check, contains, exit_code


world=$scratch/world
check "generate" exit_code 0 "$scratch/gen.txt" "$tbp" generate --out "$world" --scenes 2 --samples-per-scene 4 \
  --image-size 256x128
data=(--dataroot "$world" --version v1.0-mini --split train)
tiny=$root/configs/tbp_former_tiny.pbtxt

# 1. Seeded run: every sample gets the five outputs, with the right shapes and meanings.
check "tiny seeded run" exit_code 0 "$scratch/seeded.txt" "$tbp" run --graph "$tiny" "${data[@]}" --out "$scratch/seeded"
check "seeded run says so" contains "$scratch/seeded.txt" "no --checkpoint, encoder weights are seeded"
check "tiny outputs" "$py" - "$scratch/seeded" "$world" <<'PY'
import json, os, sys, numpy as np
out, world = sys.argv[1], sys.argv[2]
done = [json.loads(l) for l in open(os.path.join(out, "manifest.jsonl"))]
tokens = [d["sample_token"] for d in done if d.get("status") == "done"]
assert len(tokens) == len(done) and len(tokens) > 0, done
shapes = {"segmentation": (5, 2, 50, 50), "centerness": (5, 1, 50, 50), "offset": (5, 2, 50, 50),
          "flow": (5, 2, 50, 50), "hdmap": (2, 50, 50)}
for t in tokens:
    for name, shape in shapes.items():
        a = np.load(os.path.join(out, t, name + ".npy"))
        assert a.dtype == np.float32 and a.shape == shape, (t, name, a.dtype, a.shape)
        assert np.isfinite(a).all(), (t, name)
    seg = np.load(os.path.join(out, t, "segmentation.npy"))
    assert np.allclose(seg.sum(1), 1, atol=1e-5), "segmentation is a softmax over classes"
    c = np.load(os.path.join(out, t, "centerness.npy"))
    assert (c > 0).all() and (c < 1).all(), "centerness is a sigmoid"
    h = np.load(os.path.join(out, t, "hdmap.npy"))
    assert (h > 0).all() and (h < 1).all(), "hdmap channels are sigmoids"
print("ok", len(tokens))
PY

# 2. A checkpoint of the same seeds reproduces the seeded run bit for bit.
ckpt=$scratch/tiny.pt
check "init-checkpoint" exit_code 0 "$scratch/init.txt" "$tbp" init-checkpoint --graph "$tiny" --out "$ckpt"
check "init-checkpoint lists parts" contains "$scratch/init.txt" "5 parts"
check "run with checkpoint" exit_code 0 "$scratch/ckpt.txt" "$tbp" run --graph "$tiny" "${data[@]}" \
  --checkpoint "$ckpt" --out "$scratch/ckpt"
bitwise() {
  local n=0
  for f in "$scratch"/seeded/*/*.npy; do
    cmp -s "$f" "$scratch/ckpt/${f#"$scratch"/seeded/}" || { echo "  differs: $f"; return 1; }
    n=$((n + 1))
  done
  [ "$n" -gt 0 ]
}
check "checkpoint round trip is bit for bit" bitwise

# 3. Python's torch.load reads the checkpoint; names are prefixed by part.
check "torch.load reads the checkpoint" "$py" - "$ckpt" <<'PY'
import sys, torch
sd = torch.load(sys.argv[1])
parts = {k.split(".")[0] for k in sd}
assert parts == {"backbone", "encoder", "map_head", "temporal", "heads"}, parts
assert "encoder.bev_queries.weight" in sd and tuple(sd["encoder.bev_queries.weight"].shape) == (2500, 32)
assert all(isinstance(v, torch.Tensor) for v in sd.values())
print("ok", len(sd))
PY

# 4. A checkpoint with a missing, an extra and a mis-shaped tensor: the run refuses it and
#    names each one.
bad=$scratch/bad.pt
check "make a bad checkpoint" "$py" - "$ckpt" "$bad" <<'PY'
import sys, torch
sd = torch.load(sys.argv[1])
missing = sorted(k for k in sd if k.startswith("encoder.layers.0.ffn"))[0]
del sd[missing]
sd["encoder.not_a_tensor"] = torch.zeros(3)
sd["encoder.bev_queries.weight"] = torch.zeros(10, 32)
torch.save(sd, sys.argv[2])
open(sys.argv[2] + ".missing", "w").write(missing[len("encoder."):])
PY
check "bad checkpoint fails to open" exit_code 1 "$scratch/bad.txt" "$tbp" run --graph "$tiny" "${data[@]}" \
  --checkpoint "$bad" --out "$scratch/bad"
check "names the missing tensor" contains "$scratch/bad.txt" "$(cat "$bad.missing" 2>/dev/null)"
check "names the extra tensor" contains "$scratch/bad.txt" "not_a_tensor"
check "names the mis-shaped tensor" contains "$scratch/bad.txt" "bev_queries.weight"
check "names the file" contains "$scratch/bad.txt" "$bad"

# 5. Paper-size graph: paper channels, levels, layers and heads on a reduced grid and image.
check "paper-size shapes" exit_code 0 "$scratch/paper.txt" "$tbp" run --graph "$root/configs/tbp_former_paper.pbtxt" \
  --overlay "$root/tests/model/paper_reduced.pbtxt" "${data[@]}" --set dataset.max_samples=2 --out "$scratch/paper"
check "paper outputs" "$py" - "$scratch/paper" <<'PY'
import json, os, sys, numpy as np
out = sys.argv[1]
tokens = [json.loads(l)["sample_token"] for l in open(os.path.join(out, "manifest.jsonl"))]
assert len(tokens) == 2
for t in tokens:
    # The paper graph stores compactly: the class map as uint8, the rest in half precision.
    seg = np.load(os.path.join(out, t, "segmentation.npy"))
    assert seg.shape == (5, 20, 20) and seg.dtype == np.uint8 and set(np.unique(seg)) <= {0, 1}, (seg.shape, seg.dtype)
    for name, shape in [("centerness", (5, 1, 20, 20)), ("offset", (5, 2, 20, 20)), ("flow", (5, 2, 20, 20)),
                        ("hdmap", (2, 20, 20))]:
        a = np.load(os.path.join(out, t, name + ".npy"))
        assert a.shape == shape and a.dtype == np.float16 and np.isfinite(a).all(), (name, a.shape, a.dtype)
print("ok")
PY

# 6. Warp mode (the ablation baseline), tiny size.
check "tiny warp run" exit_code 0 "$scratch/warp.txt" "$tbp" run --graph "$root/configs/tbp_former_tiny_warp.pbtxt" \
  "${data[@]}" --out "$scratch/warp"
check "warp outputs" "$py" - "$scratch/warp" <<'PY'
import json, os, sys, numpy as np
out = sys.argv[1]
tokens = [json.loads(l)["sample_token"] for l in open(os.path.join(out, "manifest.jsonl"))]
assert len(tokens) > 0
for t in tokens:
    assert np.load(os.path.join(out, t, "flow.npy")).shape == (5, 2, 50, 50)
print("ok")
PY

echo "tbp_former_run_test: $passed passed, $failures failed"
[ "$failures" -eq 0 ]
