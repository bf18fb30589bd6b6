#!/usr/bin/env bash
# Installs the CUDA configuration's LibTorch (docs/gpu.md): PyPI's torch 2.11.0 wheel, the GPU
# machine's version and the first whose default build is CUDA 13.0, into a virtual environment
# that only the build reads (nothing Python runs at run time). Called by `setup.sh --cuda`.
#
# Only the three CUDA libraries that /usr/local/cuda-13.0 lacks come from PyPI's nvidia-* wheels
# (cuFile, cuSPARSELt, NVSHMEM; pins from torch 2.11.0's own requirements); cuBLAS, cuDNN, NCCL
# and the rest resolve against the toolkit, which this script checks with ldd. Skipping the other
# nvidia-* wheels saves about 3 GB. Idempotent: an environment that passes the checks is kept.
#
# Env: TBP_CUDA_VENV (default <repo>/.venv-cuda), TBP_CUDA_HOME (default /usr/local/cuda-13.0).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
venv=${TBP_CUDA_VENV:-$root/.venv-cuda}
cuda_home=${TBP_CUDA_HOME:-/usr/local/cuda-13.0}
wheels=(
  torch==2.11.0
  "nvidia-cufile==1.15.1.6.*"
  nvidia-cusparselt-cu13==0.8.0
  nvidia-nvshmem-cu13==3.4.5
)
site=$venv/lib/python3.11/site-packages

# The wheel's torch/version.py, read as text: torch itself is not importable here (its Python
# dependencies are not installed, on purpose).
wheel_cuda_version() {
  sed -n "s/^cuda: Optional\[str\] = '\(.*\)'$/\1/p" "$site/torch/version.py" 2>/dev/null
}

missing_libraries() {
  LD_LIBRARY_PATH="$cuda_home/lib64:$cuda_home/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}" \
    ldd "$site/torch/lib/libtorch_cuda.so" | awk '/not found/ {print $1}'
}

environment_is_good() {
  [ -f "$site/torch/version.py" ] && grep -q "^__version__ = '2.11.0+cu130'$" "$site/torch/version.py" &&
    [ "$(wheel_cuda_version)" = "13.0" ] && [ -z "$(missing_libraries)" ]
}

if [ ! -x "$cuda_home/bin/nvcc" ]; then
  echo "setup_cuda: no nvcc at $cuda_home/bin/nvcc (set TBP_CUDA_HOME to the CUDA 13.0 toolkit)" >&2
  exit 1
fi
if environment_is_good; then
  echo "setup_cuda: torch 2.11.0+cu130 already in $venv"
  exit 0
fi

echo "setup_cuda: installing ${wheels[*]} into $venv"
/usr/bin/python3 -m venv "$venv"
"$venv/bin/pip" install --quiet --disable-pip-version-check --no-deps "${wheels[@]}"

if [ "$(wheel_cuda_version)" != "13.0" ]; then
  echo "setup_cuda: the torch wheel in $site is built for CUDA '$(wheel_cuda_version)', not 13.0" >&2
  exit 1
fi
missing=$(missing_libraries)
if [ -n "$missing" ]; then
  echo "setup_cuda: libtorch_cuda.so still misses: $missing" >&2
  exit 1
fi
echo "setup_cuda: torch 2.11.0+cu130 in $venv, every library of libtorch_cuda.so resolves"
