#!/usr/bin/env bash
# Installs the dependencies (scripts/setup.sh) and builds everything into build/.
# Usage: scripts/build.sh [--cuda [--target T]] [extra cmake args]
#   --cuda      the CUDA configuration (LibTorch 2.11 + CUDA 13, docs/gpu.md) into build-cuda/
#   --target T  build only T (e.g. tbp_cuda_compile_check, the part CI compiles)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
jobs=${TBP_JOBS:-$(nproc)}
build_dir=$root/build
setup_args=()
config_args=()
target_args=()
while (($#)); do
  case "$1" in
    --cuda) build_dir=$root/build-cuda setup_args=(--cuda) config_args+=(-DTBP_CUDA=ON) ;;
    --target) target_args=(--target "$2"); shift ;;
    *) config_args+=("$1") ;;
  esac
  shift
done
bash "$root/scripts/setup.sh" "${setup_args[@]}"
cmake -S "$root" -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo "${config_args[@]}" >/dev/null
cmake --build "$build_dir" -j "$jobs" "${target_args[@]}"
