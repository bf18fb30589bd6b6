#!/usr/bin/env bash
# Re-pins the shipped models' outputs (tests/pinned/expected/<model>.json), which the ctest
# tbp_pinned_outputs compares against. Run it only when a change is meant to move them (new
# weights, a fixed bug, a protocol change), and commit the new files saying why.
#
#   bash scripts/pin_outputs.sh --why "what changed and why the numbers move"
#
# Builds first (scripts/build.sh), generates the pinned world, and for each model of
# tests/pinned/pinned_models.sh runs `tbp eval` once as pinned (executor.deterministic, OpenBLAS
# as the ctest runs it) and four times more to measure the variation the tolerances cover: the
# same run again (run to run); 2 intra-op threads instead of 1 (another summation order); ATen's
# kernels and oneDNN limited to AVX2 (an AVX2 machine); ATen's baseline kernels, oneDNN limited to
# AVX and OpenBLAS's Sandybridge kernels, AVX without FMA (an older machine). The project's own
# vector kernels pick their ISA from the CPU (GCC target_clones) and cannot be switched here; the
# noise trials that follow stand in for them. tests/pinned/pinned_outputs.py then re-scores noisy
# copies of the raw heads and writes values, tolerances and the measurements behind them. About
# a minute on 2 cores.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
why=
while [ $# -gt 0 ]; do
  case $1 in
    --why) why=${2:-}; shift 2 ;;
    *) echo "pin_outputs.sh: unknown argument '$1' (usage: pin_outputs.sh --why \"...\")" >&2; exit 2 ;;
  esac
done
if [ -z "$why" ]; then
  echo "pin_outputs.sh: say why the pinned outputs change: --why \"...\"" >&2
  exit 2
fi
bash "$root/scripts/build.sh" >/dev/null
tbp=$root/build/bin/tbp
export OPENBLAS_CORETYPE=${OPENBLAS_CORETYPE:-Haswell}  # as ctest runs tbp_pinned_outputs
source "$root/tests/pinned/pinned_models.sh"
scratch=$root/build/pin_outputs
rm -rf "$scratch" && mkdir -p "$scratch"
world=$scratch/world
"$tbp" generate --out "$world" "${pinned_world_args[@]}" >/dev/null
mkdir -p "$root/tests/pinned/expected"
for line in "${pinned_models[@]}"; do
  read -r name graph overlay checkpoint resolution <<<"$line"
  run() {  # run DIR [tbp eval args...]: the model's pinned eval into $scratch/$name/DIR
    local out=$scratch/$name/$1
    shift
    pinned_eval "$tbp" "$root" "$world" "$out" "$graph" "$overlay" "$checkpoint" "$@" >"$out.log" 2>&1 ||
      { echo "pin_outputs.sh: $name: tbp eval failed ($out.log):" >&2; tail -20 "$out.log" >&2; exit 1; }
  }
  mkdir -p "$scratch/$name"
  run base
  run repeat
  run intra_op_2 --set executor.intra_op_threads=2
  ATEN_CPU_CAPABILITY=avx2 ONEDNN_MAX_CPU_ISA=AVX2 run avx2
  ATEN_CPU_CAPABILITY=default ONEDNN_MAX_CPU_ISA=AVX OPENBLAS_CORETYPE=Sandybridge run avx
  describe=$(printf '{"graph": "%s", "overlay": "%s", "checkpoint": "%s", "world": "%s", "split": "%s"}' \
    "$graph" "$overlay" "$checkpoint" "${pinned_world_args[*]}" "$pinned_split")
  /usr/bin/python3 "$root/tests/pinned/pinned_outputs.py" pin --tbp "$tbp" --model "$name" --resolution "$resolution" \
    --world "$world" --base "$scratch/$name/base" --variant "repeat=$scratch/$name/repeat" \
    --variant "intra_op_threads=2=$scratch/$name/intra_op_2" \
    --variant "ATen and oneDNN at AVX2=$scratch/$name/avx2" \
    --variant "ATen baseline, oneDNN AVX, OpenBLAS Sandybridge=$scratch/$name/avx" \
    --why "$why" --date "$(date -u +%Y-%m-%d)" --describe "$describe" --out "$root/tests/pinned/expected/$name.json"
done
echo "pinned; commit tests/pinned/expected/ with the reason: $why"
