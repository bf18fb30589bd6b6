#!/usr/bin/env bash
# Sanitizer builds, each in a build folder of its own:
#   scripts/sanitize.sh torch-free  ASan + UBSan on the parts that need no LibTorch and their
#                                   suites (build-asan-torch-free/; a few minutes; CI runs it)
#   scripts/sanitize.sh address     ASan + UBSan on everything, whole suite (build-asan/; slow)
#   scripts/sanitize.sh thread      TSan on everything, the engine's and runtime's tests
#                                   (build-tsan/; tbp_core_tests)
# Debian's LibTorch, oneTBB and OpenMP are not instrumented: scripts/sanitizer_suppressions/
# holds the entries that silence reports inside them, each with its reason.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
mode=${1:-torch-free}
jobs=${TBP_JOBS:-$(nproc)}
bash "$root/scripts/setup.sh" >/dev/null
supp=$root/scripts/sanitizer_suppressions
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1:suppressions=$supp/ubsan.supp"
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:suppressions=$supp/asan.supp"
export LSAN_OPTIONS="suppressions=$supp/lsan.supp"
export TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:suppressions=$supp/tsan.supp"
export OPENBLAS_CORETYPE=${OPENBLAS_CORETYPE:-Haswell}
configure() {  # configure BUILD_DIR CMAKE_ARGS...
  local dir=$1; shift
  cmake -S "$root" -B "$dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo "$@" >/dev/null
}
case $mode in
  torch-free)
    build=$root/build-asan-torch-free
    configure "$build" -DTBP_TORCH_FREE_ONLY=ON -DTBP_SANITIZE=address,undefined
    cmake --build "$build" -j "$jobs"
    (cd "$build" && ctest --output-on-failure -j "$jobs" --timeout 600)
    ;;
  address)
    build=$root/build-asan
    configure "$build" -DTBP_SANITIZE=address,undefined
    cmake --build "$build" -j "$jobs"
    (cd "$build" && ctest --output-on-failure -j "$jobs" --timeout 1800)
    ;;
  thread)
    build=$root/build-tsan
    configure "$build" -DTBP_SANITIZE=thread
    cmake --build "$build" -j "$jobs" --target tbp_core_tests
    # The engine: fan-out, joins, failure packets, cancellation, max_in_flight 1..16.
    "$build/bin/tbp_core_tests" --gtest_filter='RuntimeTest.*:RegistryTest.*:CachingCpuAllocator*'
    ;;
  *)
    echo "usage: scripts/sanitize.sh [torch-free|address|thread]" >&2
    exit 2
    ;;
esac
