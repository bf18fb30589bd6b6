#!/usr/bin/env bash
# Builds the libFuzzer targets of fuzz/ (clang 14, ASan + UBSan, the torch-free build, in
# build-fuzz/) and runs each for SECONDS (default 60) from a copy of its seed corpus in
# fuzz/corpus/<target>/, so the repository's corpus is never modified. Prints executions per
# second and exits 1 on the first target that finds a crash (its input is kept in
# build-fuzz/findings/). CI runs it with 30.
# Usage: scripts/fuzz.sh [SECONDS] [TARGET...]   targets: npy graph_config nuscenes_tables tensor_proto
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
seconds=${1:-60}
shift || true
targets=("$@")
((${#targets[@]})) || targets=(npy graph_config nuscenes_tables tensor_proto)
bash "$root/scripts/setup.sh" >/dev/null
build=$root/build-fuzz
cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER=clang++-14 \
  -DTBP_TORCH_FREE_ONLY=ON -DTBP_FUZZ=ON -DTBP_SANITIZE=address,undefined >/dev/null
cmake --build "$build" -j "${TBP_JOBS:-$(nproc)}" --target $(printf 'tbp_fuzz_%s ' "${targets[@]}") >/dev/null
mkdir -p "$build/findings"
status=0
for t in "${targets[@]}"; do
  work=$(mktemp -d)
  cp "$root/fuzz/corpus/$t/"* "$work/"
  log=$build/findings/$t.log
  if "$build/bin/tbp_fuzz_$t" -max_total_time="$seconds" -print_final_stats=1 \
       -artifact_prefix="$build/findings/$t-" "$work" >"$log" 2>&1; then
    echo "fuzz $t: ${seconds} s, $(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$') runs," \
         "$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$log" | grep -o '[0-9]*$') per second, no crash"
  else
    echo "fuzz $t: FOUND A CRASH (input in $build/findings/$t-*):"
    grep -A12 "ERROR\|runtime error" "$log" | head -30
    status=1
  fi
  rm -rf "$work"
done
exit $status
