#!/usr/bin/env bash
# End-to-end checks of the `tbp` tool: what a user types and what they get back.
# Usage: cli_test.sh <tbp binary> <repo root> <scratch dir>
set -uo pipefail
tbp=$1 root=$2 scratch=$3
rm -rf "$scratch" && mkdir -p "$scratch"
source "$(dirname "${BASH_SOURCE[0]}")/../lib/checks.sh"  # check, contains, exit_code


check "--version" exit_code 0 "$scratch/version.txt" "$tbp" --version
check "--version text" contains "$scratch/version.txt" "tbp 0.1.0 (plugin ABI"
check "--version names LibTorch and the devices" contains "$scratch/version.txt" "; LibTorch [0-9.]*; devices: CPU"
check "--help lists subcommands" exit_code 0 "$scratch/help.txt" "$tbp" --help
check "--help names run" contains "$scratch/help.txt" "run"

check "list" exit_code 0 "$scratch/list.txt" "$tbp" list --plugin libtbp_demo.so --plugin libtbp_test_plugin.so
check "list shows a contract" contains "$scratch/list.txt" "in  TENSOR : Tensors"
check "list shows options with defaults" contains "$scratch/list.txt" "double factor = 1.0"
check "list shows ordered nodes" contains "$scratch/list.txt" "RunningMeanNode  \[serial, ordered"
check "list shows plugin nodes" contains "$scratch/list.txt" "PluginOffsetNode"
check "list shows implementations" contains "$scratch/list.txt" "TensorOp / square"
check "list shows impl options" contains "$scratch/list.txt" "impl_options tbp.ClampOpOptions"
check "list: missing plugin" exit_code 2 "$scratch/list_bad.txt" "$tbp" list --plugin libnope.so
check "list: missing plugin message" contains "$scratch/list_bad.txt" "plugin library 'libnope.so' not found"

out=$scratch/demo
check "run demo" exit_code 0 "$scratch/run.txt" "$tbp" run --graph "$root/configs/demo.pbtxt" --out "$out" --profile
check "run summary" contains "$scratch/run.txt" "24 samples: 24 done, 0 failed"
check "run prints the table" contains "$scratch/run.txt" "end-to-end per sample"
for f in graph.pbtxt manifest.jsonl latency.json latency.txt profile.json samples/synthetic-2-7/x.npy; do
  check "run writes $f" test -s "$out/$f"
done
check "manifest has 24 lines" test "$(wc -l <"$out/manifest.jsonl")" -eq 24
check "resolved config reparses" exit_code 0 "$scratch/rerun.txt" "$tbp" run --graph "$out/graph.pbtxt" --out "$scratch/rerun"
check "same outputs from the resolved config" cmp "$out/samples/synthetic-1-3/x.npy" "$scratch/rerun/samples/synthetic-1-3/x.npy"

check "overlay swaps the TensorOp" exit_code 0 "$scratch/clamp.txt" "$tbp" run --graph "$root/configs/demo.pbtxt" \
  --overlay "$root/configs/overlays/demo_clamp.pbtxt" --out "$scratch/clamp"
check "overlay lands in the resolved config" contains "$scratch/clamp/graph.pbtxt" 'impl: "clamp"'
check "--set lands in the resolved config" exit_code 0 "$scratch/set.txt" "$tbp" run --graph "$root/configs/demo.pbtxt" \
  --set scale.factor=0.25 --set source.num_samples=5 --out "$scratch/set"
check "--set value" contains "$scratch/set/graph.pbtxt" "factor: 0.25"
check "--set count" contains "$scratch/set.txt" "5 samples: 5 done"

check "bad --set is a usage error" exit_code 2 "$scratch/badset.txt" "$tbp" run --graph "$root/configs/demo.pbtxt" \
  --set scale.factr=2 --out "$scratch/badset"
check "bad --set message" contains "$scratch/badset.txt" "tbp.ScaleOptions has no field 'factr'"
printf 'node { name: "a" node: "NoSuchNode" }\n' >"$scratch/bad.pbtxt"
check "invalid graph is a usage error" exit_code 2 "$scratch/badgraph.txt" "$tbp" run --graph "$scratch/bad.pbtxt" --out "$scratch/bad"
check "invalid graph message" contains "$scratch/badgraph.txt" "node 'a': unknown node type 'NoSuchNode'"
# A GPU asked for where there is none is refused before anything runs, naming the device.
check "--device cuda without a GPU is a usage error" exit_code 2 "$scratch/cuda.txt" "$tbp" run \
  --graph "$root/configs/demo.pbtxt" --out "$scratch/cuda" --device cuda
check "--device cuda message" contains "$scratch/cuda.txt" "executor.device 'cuda': "
if ! grep -q "devices: CPU, CUDA" "$scratch/version.txt"; then
  check "--device cuda: no CUDA in this build" contains "$scratch/cuda.txt" "this build of tbp has no CUDA"
fi
check "--device wins over --set" exit_code 2 "$scratch/tpu.txt" "$tbp" run --graph "$root/configs/demo.pbtxt" \
  --out "$scratch/tpu" --set executor.device=cpu --device tpu
check "--device tpu message" contains "$scratch/tpu.txt" "executor.device 'tpu': expected cpu, cuda or cuda:N"
# BF16 is CUDA autocast: refused on the CPU; a precision it does not know is named.
check "--precision bf16 on the CPU is a usage error" exit_code 2 "$scratch/bf16.txt" "$tbp" run \
  --graph "$root/configs/demo.pbtxt" --out "$scratch/bf16" --precision bf16
check "--precision bf16 message" contains "$scratch/bf16.txt" "executor.precision BF16 runs on a CUDA device only"
check "--precision half is a usage error" exit_code 2 "$scratch/half.txt" "$tbp" run \
  --graph "$root/configs/demo.pbtxt" --out "$scratch/half" --precision half
check "--precision half message" contains "$scratch/half.txt" "--precision 'half': expected FP32 or BF16"
# tbp bench: a device is checked before anything runs, and only the paper graph takes one.
check "bench --device cuda without a GPU" exit_code 2 "$scratch/bench_cuda.txt" "$tbp" bench --only paper \
  --device cuda --out "$scratch/bench_cuda"
check "bench --device cuda message" contains "$scratch/bench_cuda.txt" "tbp bench: --device: executor.device 'cuda': "
check "bench --precision on a CPU-only benchmark" exit_code 2 "$scratch/bench_graph.txt" "$tbp" bench --only graph \
  --device cpu --precision bf16 --out "$scratch/bench_graph"
check "bench names the benchmarks that take a device" contains "$scratch/bench_graph.txt" \
  "tbp bench: graph measures the CPU only; --device and --precision apply to: paper"
check "missing graph file" exit_code 2 "$scratch/nofile.txt" "$tbp" run --graph "$scratch/none.pbtxt" --out "$scratch/none"
check "missing graph message" contains "$scratch/nofile.txt" "cannot read graph config"

# A failing sample: by default the run goes on, records it and exits 3; --fail-fast exits 1.
cat >"$scratch/fault.pbtxt" <<'PB'
plugin { path: "libtbp_demo.so" }
node { name: "source" node: "SyntheticTensorSource" output_stream: "TENSORS:raw"
  options { [type.googleapis.com/tbp.SyntheticTensorSourceOptions] { num_samples: 10 shape: [3] } } }
node { name: "fault" node: "FaultInjectNode" input_stream: "IN:raw" output_stream: "OUT:ok"
  options { [type.googleapis.com/tbp.FaultInjectOptions] { fail_on_sequence: 4 message: "corrupt image" } } }
node { name: "dump" node: "TensorDumpNode" input_stream: "TENSORS:ok" }
PB
check "failed sample: exit 3" exit_code 3 "$scratch/fault.txt" "$tbp" run --graph "$scratch/fault.pbtxt" --out "$scratch/fault"
check "failed sample summary" contains "$scratch/fault.txt" "10 samples: 9 done, 1 failed"
check "failed sample in manifest" contains "$scratch/fault/manifest.jsonl" '"node":"fault","reason":"INTERNAL: node '"'"'fault'"'"' (FaultInjectNode) failed on sample '"'"'synthetic-1-0'"'"' (sequence 4): corrupt image"'
check "--fail-fast: exit 1" exit_code 1 "$scratch/ff.txt" "$tbp" run --graph "$scratch/fault.pbtxt" --out "$scratch/ff" --fail-fast
check "--fail-fast names node and sample" contains "$scratch/ff.txt" "node 'fault' (FaultInjectNode) failed on sample 'synthetic-1-0'"

# The dataset tools on a generated world: generate -> check -> labels -> run.
world=$scratch/world
check "generate" exit_code 0 "$scratch/gen.txt" "$tbp" generate --out "$world" --scenes 2 --samples-per-scene 8 \
  --image-size 320x180 --seed 5
check "generate is deterministic" exit_code 0 "$scratch/gen2.txt" "$tbp" generate --out "$scratch/world2" --scenes 2 \
  --samples-per-scene 8 --image-size 320x180 --seed 5
check "same bytes for the same seed" cmp "$world/v1.0-mini/sample_annotation.json" "$scratch/world2/v1.0-mini/sample_annotation.json"
check "bad image size is a usage error" exit_code 2 "$scratch/genbad.txt" "$tbp" generate --out "$scratch/w3" --image-size 12x
check "check a generated world" exit_code 0 "$scratch/check.txt" "$tbp" check --dataroot "$world" --version v1.0-mini
cp -r "$world" "$scratch/broken"
rm "$(find "$scratch/broken/samples/CAM_BACK" -name '*.jpg' | head -1)"
check "check finds a missing image" exit_code 1 "$scratch/checkbad.txt" "$tbp" check --dataroot "$scratch/broken" --version v1.0-mini
check "check names the table" contains "$scratch/checkbad.txt" "sample_data"
check "labels" exit_code 0 "$scratch/labels.txt" "$tbp" labels --dataroot "$world" --version v1.0-mini --split train --out "$scratch/labels"
first=$(head -1 "$scratch/labels/manifest.jsonl" | sed 's/.*"sample_token":"\([0-9a-f]*\)".*/\1/')
for f in segmentation instance centerness offset flow hdmap; do
  check "labels write $f.npy" test -s "$scratch/labels/$first/$f.npy"
done
check "labels shapes (numpy)" /usr/bin/python3 -c "
import numpy as np, sys
d = '$scratch/labels/$first/'
s = np.load(d + 'segmentation.npy'); i = np.load(d + 'instance.npy'); c = np.load(d + 'centerness.npy')
o = np.load(d + 'offset.npy'); f = np.load(d + 'flow.npy'); h = np.load(d + 'hdmap.npy')
assert s.dtype == np.uint8 and s.shape == (5, 200, 200), s.shape
assert i.dtype == np.int32 and i.shape == (5, 200, 200)
assert c.dtype == np.float32 and c.shape == (5, 1, 200, 200)
assert o.shape == (5, 2, 200, 200) and f.shape == (5, 2, 200, 200)
assert h.dtype == np.uint8 and h.shape == (2, 200, 200) and h[0].sum() > 0
assert ((i > 0) == (s > 0)).all()
"
check "labels on a smaller grid" exit_code 0 "$scratch/labels_small.txt" "$tbp" labels --dataroot "$world" --version v1.0-mini \
  --split train --out "$scratch/labels_small" --range 15 --resolution 0.25
check "smaller grid shape" /usr/bin/python3 -c "
import numpy as np; s = np.load('$scratch/labels_small/$first/segmentation.npy'); assert s.shape == (5, 120, 120), s.shape"
check "labels skip short windows in the manifest" contains "$scratch/labels/manifest.jsonl" '"status":"skipped"'
check "labels: unknown split" exit_code 2 "$scratch/labelsbad.txt" "$tbp" labels --dataroot "$world" --version v1.0-mini --split nope --out "$scratch/l2"
check "labels: unknown split message" contains "$scratch/labelsbad.txt" "nope"
cat >"$scratch/dataset.pbtxt" <<'PB'
node { name: "dataset" node: "NuScenesSourceNode" output_stream: "SAMPLE:sample" }
node { name: "sink" node: "DiscardNode" input_stream: "IN:sample" }
PB
check "run over a dataset split" exit_code 0 "$scratch/ds.txt" "$tbp" run --graph "$scratch/dataset.pbtxt" \
  --dataroot "$world" --version v1.0-mini --split train --out "$scratch/ds"
check "run: one manifest line per full-window sample" test "$(grep -c '"status":"done"' "$scratch/ds/manifest.jsonl")" -eq \
  "$(grep -c '"status":"done"' "$scratch/labels/manifest.jsonl")"
check "run the decode config over the world" exit_code 0 "$scratch/decode.txt" "$tbp" run --graph "$root/configs/dataset_decode.pbtxt" \
  --dataroot "$world" --version v1.0-mini --split train --out "$scratch/decode" --profile
check "decode config: every sample done" contains "$scratch/decode.txt" "samples: .* done, 0 failed"
check "decode config: decode is profiled" contains "$scratch/decode/latency.txt" "ImageDecodeNode"
sed 's/"DiscardNode" input_stream: "IN:sample"/"TensorDumpNode" input_stream: "TENSORS:sample"/' "$scratch/dataset.pbtxt" >"$scratch/dataset_bad.pbtxt"
check "run over a dataset (type check)" exit_code 2 "$scratch/ds_bad.txt" "$tbp" run --graph "$scratch/dataset_bad.pbtxt" --out "$scratch/ds2"
check "run: port types are checked" contains "$scratch/ds_bad.txt" "output SAMPLE is tbp.SampleRef, but node 'sink' input TENSORS expects Tensors"

echo "$passed passed, $failures failed"
[ "$failures" -eq 0 ]
