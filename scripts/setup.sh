#!/usr/bin/env bash
# Installs every build and test dependency of tbp from Debian 12 packages.
# Idempotent: installs only what is missing and runs `apt-get update` at most once.
# Usage: scripts/setup.sh [--cuda]
#   --cuda  also the CUDA configuration's LibTorch 2.11 (scripts/setup_cuda.sh, docs/gpu.md)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cuda=0
for arg in "$@"; do
  case "$arg" in
    --cuda) cuda=1 ;;
    *) echo "setup.sh: unknown argument '$arg' (expected --cuda)" >&2; exit 2 ;;
  esac
done

packages=(
  build-essential cmake ninja-build ccache pkg-config
  libtorch-dev            # LibTorch 1.13.1, CPU-only, with oneDNN
  libopenblas0-pthread    # matrix multiply ~20x faster than the reference BLAS
  libtbb-dev              # oneTBB flow graphs
  libeigen3-dev           # small fixed-size geometry (poses, quaternions)
  libopencv-dev           # JPEG/PNG I/O, resize, video writer
  libprotobuf-dev protobuf-compiler   # tensor/graph/profile messages, pbtxt configs
  libgtest-dev libgmock-dev           # unit tests
  libbenchmark-dev        # Google Benchmark (tbp bench, bench/)
  libdnnl-dev             # oneDNN headers: the inference matmuls (model/kernels/dense.h)
  libgloo-dev             # Gloo headers for c10d's ProcessGroupGloo (torch.distributed from C++)
  nlohmann-json3-dev      # nuScenes tables, JSON outputs
  libcli11-dev            # the tbp command line
  python3-torch python3-torchvision python3-numpy   # test-only independent references
  python3-matplotlib      # scripts/plot_training.py: the training curves beside the results tables
  chromium                # test-only: opens the pictures' index.html headless and screenshots it
  clang-format            # scripts/format.sh and the tbp_format test
  clang-14 libclang-rt-14-dev   # scripts/fuzz.sh: libFuzzer targets with ASan + UBSan
  python3-venv            # scripts/setup_cuda.sh: the CUDA configuration's LibTorch wheel
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if ((${#missing[@]} == 0)); then
  echo "setup: all ${#packages[@]} packages already installed"
else
  echo "setup: installing ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  if [ "$(id -u)" -ne 0 ]; then SUDO=sudo; else SUDO=; fi
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

if ((cuda)); then
  bash "$root/scripts/setup_cuda.sh"
fi
