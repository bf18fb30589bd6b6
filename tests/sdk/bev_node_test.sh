#!/usr/bin/env bash
# A weighted node from outside the tree, end to end through the installed SDK: `cmake
# --install` into a scratch prefix, examples/bev_node built against that prefix only, its
# overlay inserted into the shipped tiny graph, then, from the prefix with no path into the
# build or source tree:
#   - `tbp list` names the node and its model part;
#   - at its first weights the block is the identity, so `tbp eval` of the graph with it gives
#     the base graph's outputs bit for bit (the node is wired in and passes its tensors on);
#   - `tbp train` trains it with the rest of the model: its tensors are in the checkpoint under
#     the part's prefix and every one of them moved;
#   - `tbp eval` runs the trained block: the seeded weights with only the trained block put in
#     give other outputs than the seeded weights, and the log says no weights were seeded;
#   - the graph without the block refuses that checkpoint, naming the block's tensors.
# Usage: bev_node_test.sh <build dir> <repo root> <scratch dir>
set -uo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/installed_prefix.sh"
tbp=$prefix/bin/tbp
tiny=$prefix/share/tbp/configs/tbp_former_tiny.pbtxt
check "installs tbp's protos for plugins to import" test -f "$prefix/include/tbp/proto/model_options.proto"

build_example bev_node
plugin=$example/libtbp_example_bev_node.so
overlay=$example/bev_residual.pbtxt
check "the example plugin exists" test -f "$plugin"
check "the overlay sits beside it" test -f "$overlay"

cd "$scratch"  # nothing below may depend on the working directory being a tbp tree
check "list shows the example" exit_code 0 "$scratch/list.txt" "$tbp" list --plugin "$plugin"
check "list names the node" contains "$scratch/list.txt" "BevResidualNode  \[unlimited; plugin $plugin\]"
check "list names its model part" contains "$scratch/list.txt" "model part bev_residual "
check "list shows its options" contains "$scratch/list.txt" "tbp.example.BevResidualOptions"

# One scene of 9 samples: 3 with a full window of 3 past and 4 future frames to train on.
check "generate a world" exit_code 0 "$scratch/gen.txt" "$tbp" generate --out "$scratch/world" \
  --scenes 1 --samples-per-scene 9 --image-size 256x144 --seed 5
data=(--dataroot "$scratch/world" --version v1.0-mini --split train)

check "seeded weights of the graph with the block" exit_code 0 "$scratch/init.txt" \
  "$tbp" init-checkpoint --graph "$tiny" --overlay "$overlay" --out "$scratch/init.pt"
check "eval of the base graph, seeded" exit_code 0 "$scratch/eval_base.txt" \
  "$tbp" eval --graph "$tiny" "${data[@]}" --out "$scratch/eval_base"
check "eval of the graph with the block, seeded" exit_code 0 "$scratch/eval_init.txt" \
  "$tbp" eval --graph "$tiny" --overlay "$overlay" --checkpoint "$scratch/init.pt" "${data[@]}" \
  --out "$scratch/eval_init"
check "the run went through the block" contains "$scratch/eval_init/graph.pbtxt" 'type: "BevResidualNode"'

check "train the graph with the block" exit_code 0 "$scratch/train.txt" \
  "$tbp" train --graph "$tiny" --overlay "$overlay" --config "$prefix/share/tbp/configs/train/tiny_synthetic.pbtxt" \
  --train-set max_steps=3 --train-set epochs=1 --no-eval "${data[@]}" --out "$scratch/train"
check "trained 3 steps" contains "$scratch/train.txt" "3 steps on 3 samples"

check "the checkpoint holds the block, trained" "$py" - "$scratch/init.pt" "$scratch/train/checkpoint.pt" \
  "$scratch/mixed.pt" <<'PY'
import sys, torch
init, trained = torch.load(sys.argv[1]), torch.load(sys.argv[2])
parts = {k.split(".")[0] for k in trained}
assert parts == {"backbone", "encoder", "bev_residual", "map_head", "temporal", "heads"}, parts
block = sorted(k for k in trained if k.startswith("bev_residual."))
assert block == ["bev_residual.expand.bias", "bev_residual.expand.weight", "bev_residual.project.bias",
                 "bev_residual.project.weight"], block
assert tuple(trained["bev_residual.expand.weight"].shape) == (32, 32, 3, 3)
assert float(init["bev_residual.project.weight"].abs().max()) == 0.0  # starts as the identity
for k in block:
    moved = float((trained[k] - init[k]).abs().max())
    assert moved > 0, (k, "did not move")
    print(k, "moved by up to", moved)
# The seeded model with the trained block only: what eval must run differently from the seed.
mixed = dict(init)
mixed.update({k: trained[k] for k in block})
torch.save(mixed, sys.argv[3])
PY
check "eval with the trained block" exit_code 0 "$scratch/eval_mixed.txt" \
  "$tbp" eval --graph "$tiny" --overlay "$overlay" --checkpoint "$scratch/mixed.pt" "${data[@]}" \
  --out "$scratch/eval_mixed"
check "eval with the trained checkpoint" exit_code 0 "$scratch/eval_trained.txt" \
  "$tbp" eval --graph "$tiny" --overlay "$overlay" --checkpoint "$scratch/train/checkpoint.pt" "${data[@]}" \
  --out "$scratch/eval_trained"
check "the base graph refuses the checkpoint with the block" exit_code 1 "$scratch/eval_base_trained.txt" \
  "$tbp" eval --graph "$tiny" --checkpoint "$scratch/train/checkpoint.pt" "${data[@]}" --out "$scratch/eval_refused"
check "naming the block's tensors and the file" contains "$scratch/eval_base_trained.txt" \
  "$scratch/train/checkpoint.pt: tensors outside every model part (.*): bev_residual.expand.bias"
check "no weights seeded when the checkpoint is given" bash -c "! grep -q 'weights are seeded' '$scratch/eval_trained.txt'"
check "the eval scored every sample" "$py" - "$scratch/eval_trained" <<'PY'
import json, os, sys
m = json.load(open(os.path.join(sys.argv[1], "metrics.json")))
assert m["num_samples"] == 3, m["num_samples"]
PY

check "outputs: identity at the seed, the trained block changes them" "$py" - "$scratch" <<'PY'
import json, os, sys, numpy as np
root = sys.argv[1]
def outputs(run):  # every sample gets outputs; the 3 with a full window are scored
    d = os.path.join(root, run)
    tokens = [json.loads(line)["sample_token"] for line in open(os.path.join(d, "manifest.jsonl"))]
    assert len(tokens) == 9, (run, tokens)
    return {(t, f): np.load(os.path.join(d, t, f)) for t in tokens
            for f in ("segmentation.npy", "centerness.npy", "offset.npy", "flow.npy", "hdmap.npy")}
base, init, mixed = outputs("eval_base"), outputs("eval_init"), outputs("eval_mixed")
assert base.keys() == init.keys() == mixed.keys()
for k in base:
    assert base[k].dtype == init[k].dtype and np.array_equal(base[k], init[k]), ("identity block changed", k)
changed = max(float(np.abs(mixed[k].astype(np.float64) - init[k]).max()) for k in base)
assert changed > 1e-6, ("the trained block changed nothing", changed)
print("identity at the seed; the trained block moves the outputs by up to", changed)
PY
finish
