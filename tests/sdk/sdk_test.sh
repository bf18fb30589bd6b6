#!/usr/bin/env bash
# The SDK end to end: `cmake --install` into a scratch prefix, the out-of-tree example plugin
# (examples/temporal_plugin) built against that prefix only, then run from the prefix with no
# path into the build or source tree: the installed conformance program on the plugin, and
# the installed tbp over a generated world with the shipped tiny graph and the example's
# ablation overlay.
# Usage: sdk_test.sh <build dir> <repo root> <scratch dir>
set -uo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/installed_prefix.sh"
for f in bin/tbp bin/tbp_temporal_conformance lib/libtbp_core.so lib/libtbp_stages.so \
         lib/libtbp_temporal_stpt.so lib/libtbp_temporal_identity.so lib/cmake/tbp/tbpConfig.cmake \
         lib/cmake/tbp/TbpPlugin.cmake include/tbp/core/plugin_api.h include/tbp/model/temporal/temporal_model_adapter.h \
         include/tbp/tbp_build_config.h include/tbp/proto/tensor.pb.h \
         share/tbp/configs/tbp_former_tiny.pbtxt share/tbp/configs/ablations/temporal_gru.pbtxt \
         share/tbp/models/tiny_tbp_former.pt share/tbp/LICENSE; do
  check "installs $f" test -e "$prefix/$f"
done
# The installed binaries find their libraries in the prefix, not in the build tree.
ldd "$prefix/bin/tbp" >"$scratch/ldd.txt" 2>&1
check "tbp resolves its libraries" bash -c "! grep -q 'not found' '$scratch/ldd.txt'"
check "tbp's libraries come from the prefix" contains "$scratch/ldd.txt" "$prefix/bin/../lib/libtbp_core.so"
check "nothing from the build tree" bash -c "! grep -q '$build/lib' '$scratch/ldd.txt'"

build_example temporal_plugin
plugin=$example/libtbp_example_temporal.so
check "the example plugin exists" test -f "$plugin"
check "the overlay sits beside it" test -f "$example/temporal_small_conv.pbtxt"

cd "$scratch"  # nothing below may depend on the working directory being a tbp tree
check "conformance suite passes on the example" exit_code 0 "$scratch/conformance.txt" \
  "$prefix/bin/tbp_temporal_conformance" --plugin "$plugin"
check "conformance ran the five checks" contains "$scratch/conformance.txt" "5 tests from 1 test suite ran"
check "on SmallConvTemporalModel" contains "$scratch/conformance.txt" "SmallConvTemporalModel"
check "list shows the example" exit_code 0 "$scratch/list.txt" "$prefix/bin/tbp" list --plugin "$plugin"
check "list names it" contains "$scratch/list.txt" "TemporalModel / SmallConvTemporalModel"
check "list shows its options" contains "$scratch/list.txt" "tbp.example.SmallConvOptions"

check "generate a world" exit_code 0 "$scratch/gen.txt" "$prefix/bin/tbp" generate --out "$scratch/world" \
  --scenes 2 --samples-per-scene 4 --image-size 256x128
check "run the shipped graph with the example overlay" exit_code 0 "$scratch/run.txt" \
  "$prefix/bin/tbp" run --graph "$prefix/share/tbp/configs/tbp_former_tiny.pbtxt" \
  --overlay "$example/temporal_small_conv.pbtxt" --dataroot "$scratch/world" --version v1.0-mini --split train \
  --set dataset.max_samples=2 --out "$scratch/run"
check "the run used the example model" contains "$scratch/run/graph.pbtxt" 'impl: "SmallConvTemporalModel"'
check "the run loaded the built-in plugin from the prefix" contains "$scratch/run/graph.pbtxt" \
  "$prefix/lib/libtbp_temporal_stpt.so\|$prefix/bin/../lib/libtbp_temporal_stpt.so"
check "outputs for every sample" "$py" "$lib/tiny_run_outputs.py" "$scratch/run" 2
finish
