#!/usr/bin/env bash
# Sanitizer builds, each in a build folder of its own:
#   scripts/sanitize.sh torch-free  ASan + UBSan on the parts that need no LibTorch and their
#                                   suites (build-asan-torch-free/; a few minutes; CI runs it)
#   scripts/sanitize.sh address     ASan + UBSan on everything, whole suite (build-asan/; slow)
#   scripts/sanitize.sh thread      TSan on everything, the engine's and runtime's tests
#                                   (build-tsan/; tbp_core_tests), against a oneTBB built
#                                   with TSan from Debian's source package (needs deb-src,
#                                   which it adds; about 15 minutes)
# Debian's LibTorch, OpenCV and OpenMP are not instrumented: scripts/sanitizer_suppressions/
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
# history_size=7: the longest access history, so that the earlier access of a race keeps its
# stack and a suppression can match it.
export TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:history_size=7:suppressions=$supp/tsan.supp"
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
    # Debian's oneTBB is not built with TSan, and its hand-offs between workers are where the
    # engine's packets change threads: with it, TSan either reports every hand-off or (with a
    # suppression naming it) sees nothing that runs on a worker. So this builds the same
    # oneTBB release from Debian's source package with -fsanitize=thread and runs against it.
    tbb=$build/onetbb
    if [ ! -e "$tbb/lib/libtbb.so.12" ]; then
      version=$(dpkg-query -W -f='${source:Version}' libtbb12)
      if [ ! -e /etc/apt/sources.list.d/tbp-deb-src.sources ]; then
        sed 's/^Types: deb$/Types: deb-src/' /etc/apt/sources.list.d/debian.sources \
          >/etc/apt/sources.list.d/tbp-deb-src.sources
        apt-get update -qq
      fi
      rm -rf "$tbb" && mkdir -p "$tbb/src" && (cd "$tbb/src" && apt-get source -qq "onetbb=$version" >/dev/null)
      src=$(find "$tbb/src" -mindepth 1 -maxdepth 1 -type d -name 'onetbb-*' | head -1)
      cmake -S "$src" -B "$tbb/build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DTBB_SANITIZE=thread \
        -DTBB_TEST=OFF -DTBB_EXAMPLES=OFF -DTBB_STRICT=OFF >/dev/null
      cmake --build "$tbb/build" -j "$jobs" --target tbb >/dev/null
      mkdir -p "$tbb/lib" && cp -a "$(dirname "$(find "$tbb/build" -name 'libtbb.so.12' | head -1)")"/libtbb.so* "$tbb/lib/"
    fi
    # TSan must see a race between workers under these options and suppressions (exit 66).
    g++ -O1 -g -fsanitize=thread "$root/tests/sanitizers/worker_race.cc" -o "$build/worker_race" -ltbb
    if LD_LIBRARY_PATH=$tbb/lib "$build/worker_race" >/dev/null 2>&1; then
      echo "sanitize.sh: TSan did not report the race of tests/sanitizers/worker_race.cc" >&2
      exit 1
    fi
    configure "$build" -DTBP_SANITIZE=thread
    cmake --build "$build" -j "$jobs" --target tbp_core_tests
    # The engine (fan-out, joins, failure packets, cancellation, max_in_flight 1..16), the
    # registries, the allocator, and the source, decode and dump nodes on a generated world.
    LD_LIBRARY_PATH=$tbb/lib "$build/bin/tbp_core_tests"
    ;;
  *)
    echo "usage: scripts/sanitize.sh [torch-free|address|thread]" >&2
    exit 2
    ;;
esac
