#!/usr/bin/env bash
# The temporal-model ablation overlays through the tool: each overlay swaps the temporal
# plugin of the tiny TBP-Former graph without a rebuild and the run writes outputs; every
# shipped temporal plugin (the list in plugins/CMakeLists.txt) has its overlay
# configs/ablations/temporal_<name>.pbtxt, and `tbp list` shows its implementation with its
# options; an unregistered implementation, a missing plugin file and a plugin of another ABI
# fail before any sample runs, naming it.
# Usage: ablation_configs_test.sh <tbp binary> <repo root> <scratch dir> <plugin names, comma-separated>
set -uo pipefail
tbp=$1 root=$2 scratch=$3
IFS=',' read -ra plugin_names <<<"$4"
py=/usr/bin/python3
rm -rf "$scratch" && mkdir -p "$scratch"
lib=$(cd "$(dirname "${BASH_SOURCE[0]}")/../lib" && pwd)
source "$lib/checks.sh"  # check, contains, exit_code

world=$scratch/world
check "generate" exit_code 0 "$scratch/gen.txt" "$tbp" generate --out "$world" --scenes 2 --samples-per-scene 4 \
  --image-size 256x128
run=("$tbp" run --graph "$root/configs/tbp_former_tiny.pbtxt" --dataroot "$world" --version v1.0-mini --split train
     --set dataset.max_samples=2)

for overlay in "$root"/configs/ablations/temporal_*.pbtxt; do
  name=$(basename "$overlay" .pbtxt)
  check "$name runs" exit_code 0 "$scratch/$name.txt" "${run[@]}" --overlay "$overlay" --out "$scratch/$name"
  check "$name outputs" "$py" "$lib/tiny_run_outputs.py" "$scratch/$name" 2
  impl=$(grep -o 'impl: "[A-Za-z0-9]*"' "$overlay" | head -1 | cut -d'"' -f2)
  check "$name uses $impl" contains "$scratch/$name/graph.pbtxt" "impl: \"$impl\""
done
check "no-time-embedding overlay reaches STPT" contains "$scratch/temporal_stpt_no_time_embedding/graph.pbtxt" \
  "decoder_time_embedding: false"
check "the tiny graph's STPT moves its skips" contains "$scratch/temporal_stpt/graph.pbtxt" "decoder_skip_motion: true"
check "no-skip-motion overlay reaches STPT" contains "$scratch/temporal_stpt_no_skip_motion/graph.pbtxt" \
  "decoder_skip_motion: false"

check "the build names its temporal plugins" test "${#plugin_names[@]}" -ge 4
plugins=()
for p in "${plugin_names[@]}"; do plugins+=(--plugin "libtbp_temporal_$p.so"); done
check "list" exit_code 0 "$scratch/list.txt" "$tbp" list "${plugins[@]}"
for p in "${plugin_names[@]}"; do
  overlay=$root/configs/ablations/temporal_$p.pbtxt
  check "plugin $p has its ablation overlay" test -f "$overlay"
  impl=$(grep -o 'impl: "[A-Za-z0-9]*"' "$overlay" 2>/dev/null | head -1 | cut -d'"' -f2)
  check "list shows $p's ${impl:-implementation}" contains "$scratch/list.txt" "TemporalModel / ${impl:-?}"
done
check "list shows STPT options" contains "$scratch/list.txt" "bool separate_queries = true"
check "list shows GRU options" contains "$scratch/list.txt" "impl_options tbp.GruOptions"

check "unregistered implementation fails" exit_code 1 "$scratch/nope.txt" "${run[@]}" \
  --set temporal.impl=NopeTemporalModel --out "$scratch/nope"
check "names the implementation" contains "$scratch/nope.txt" "NopeTemporalModel"
check "before any sample" contains "$scratch/nope.txt" "0 samples"

printf 'plugin { path: "libtbp_temporal_missing.so" }\n' >"$scratch/missing.pbtxt"
check "missing plugin fails" exit_code 2 "$scratch/missing.txt" "${run[@]}" --overlay "$scratch/missing.pbtxt" \
  --out "$scratch/missing"
check "names the missing plugin" contains "$scratch/missing.txt" "libtbp_temporal_missing.so"

printf 'plugin { path: "libtbp_test_abi_mismatch_plugin.so" }\n' >"$scratch/abi.pbtxt"
check "other-ABI plugin fails" exit_code 2 "$scratch/abi.txt" "${run[@]}" --overlay "$scratch/abi.pbtxt" --out "$scratch/abi"
check "names the other-ABI plugin" contains "$scratch/abi.txt" "libtbp_test_abi_mismatch_plugin.so"
check "says ABI" contains "$scratch/abi.txt" "ABI"

echo "ablation_configs_test: $passed passed, $failures failed"
[ "$failures" -eq 0 ]
