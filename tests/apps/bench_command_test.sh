#!/usr/bin/env bash
# `tbp bench` end to end: the real graph benchmark through the tool, then stand-in programs
# (shell scripts under the real names in a scratch --bin-dir) for what a real one does rarely:
# miss a target, crash, be missing.
# Usage: bench_command_test.sh <tbp binary> <scratch dir>
set -uo pipefail
tbp=$1 scratch=$2
rm -rf "$scratch" && mkdir -p "$scratch/bin"
source "$(dirname "${BASH_SOURCE[0]}")/../lib/checks.sh"  # check, contains, exit_code

check "--list" exit_code 0 "$scratch/list.txt" "$tbp" bench --list
for name in graph nuscenes_load training_hotspots deform_attn paper memory scaling; do
  check "--list names $name" contains "$scratch/list.txt" "^$name "
done
check "--list says what graph measures" contains "$scratch/list.txt" "per-packet cost of a 5-node pass-through graph"

# The real program, found next to tbp. Its verdict is a timing on a shared machine, so the
# checks hold whichever way it comes out: the tool's exit code must agree with the summary.
real=$scratch/real
"$tbp" bench --only graph --out "$real" >"$scratch/real.txt" 2>&1
real_code=$?
check "real: exit code 0 or 1" test "$real_code" -le 1
verdict=$([ "$real_code" -eq 0 ] && echo PASS || echo FAIL)
check "real: the program's own verdict agrees with the exit code" contains "$real/graph.log" "target < 2: $verdict"
check "real: verdict line echoed" contains "$scratch/real.txt" "ratio .* (target < 2: "
check "real: summary line" contains "$scratch/real.txt" "1 programs, $((1 - real_code)) met their targets, $real_code did not"
check "real: log kept" contains "$real/graph.log" "BM_"
check "real: Google Benchmark timings" contains "$real/graph.json" '"benchmarks"'
check "real: summary.md row" contains "$real/summary.md" "^| graph | per-packet cost .* | \(pass\|fail (exit 1)\) | "
check "real: summary.json" /usr/bin/python3 -c "
import json, sys
s = json.load(open(sys.argv[1]))['benchmarks']
assert [b['name'] for b in s] == ['graph'] and s[0]['passed'] == (sys.argv[2] == '0'), s
assert s[0]['exit_code'] == int(sys.argv[2]) and s[0]['timings'] == 'graph.json', s
assert any('target < 2' in line for line in s[0]['report']), s
" "$real/summary.json" "$real_code"

# Stand-ins: print a table like Google Benchmark's (its rows must not count as verdicts) and a
# verdict, write the --benchmark_out file when given one, exit as told.
stand_in() {  # name, verdict line, exit code (or "crash")
  cat >"$scratch/bin/$1" <<EOF
#!/usr/bin/env bash
for a in "\$@"; do case \$a in --benchmark_out=*) echo '{"benchmarks": []}' >"\${a#--benchmark_out=}";; esac; done
printf 'Benchmark          Time   CPU\nBM_fail_ratio    1 ms  1 ms\n\na pass-through graph, bypassing nothing\n$2\n'
[ "$3" = crash ] && kill -SEGV \$\$
exit $3
EOF
  chmod +x "$scratch/bin/$1"
}
stand_in tbp_bench_graph "ratio 1.50 (target < 2: PASS)" 0
stand_in tbp_bench_nuscenes_load "extrapolated to v1.0-trainval: 9 s | 0.7 GB" 0
stand_in tbp_bench_training_hotspots "STPT: 1.05x (target >= 1.2x: FAIL)" 1
stand_in tbp_bench_deform_attn "L=1: ratio 3.00x" crash
stand_in tbp_bench_paper "PASS end to end 9.9 s per sample (target <= 16)" 0
stand_in tbp_bench_memory "PASS memory flat: RSS after 1000 samples 101.0% of RSS after 200; target <= 105%" 0
stand_in tbp_bench_scaling "ratio 2 ranks / 1 process 1.20x" 0
out=$scratch/all
check "a missed target fails the run" exit_code 1 "$scratch/all.txt" "$tbp" bench --bin-dir "$scratch/bin" --out "$out"
check "every program ran, in order" contains "$scratch/all.txt" "7/7 scaling"
check "the miss is reported" contains "$scratch/all.txt" "target >= 1.2x: FAIL"
check "the miss's verdict" contains "$scratch/all.txt" "fail (exit 1)"
check "the crash's verdict" contains "$scratch/all.txt" "crashed (signal 11)"
check "the count" contains "$scratch/all.txt" "7 programs, 5 met their targets, 2 did not"
check "summary.md marks the miss" contains "$out/summary.md" "^| training_hotspots | .* | fail (exit 1) | "
check "summary.md escapes a | in a report line" contains "$out/summary.md" "9 s \\\\| 0.7 GB |$"
check "table rows are not verdicts" /usr/bin/python3 -c "
import json, sys
s = {b['name']: b for b in json.load(open(sys.argv[1]))['benchmarks']}
assert list(s) == ['graph', 'nuscenes_load', 'training_hotspots', 'deform_attn', 'paper', 'memory', 'scaling'], list(s)  # the run order
assert s['paper']['report'] == ['PASS end to end 9.9 s per sample (target <= 16)'], s['paper']
assert s['graph']['report'] == ['ratio 1.50 (target < 2: PASS)'], s['graph']
assert s['nuscenes_load']['report'] == ['extrapolated to v1.0-trainval: 9 s | 0.7 GB'], s['nuscenes_load']
assert s['nuscenes_load']['timings'] is None and s['graph']['timings'] == 'graph.json', s
assert not s['training_hotspots']['passed'] and s['training_hotspots']['exit_code'] == 1, s
assert s['deform_attn']['exit_code'] == 128 + 11, s
" "$out/summary.json"
check "--only runs just that one" exit_code 0 "$scratch/only.txt" "$tbp" bench --bin-dir "$scratch/bin" --only nuscenes_load --out "$scratch/only"
check "--only count" contains "$scratch/only.txt" "1 programs, 1 met their targets"

check "unknown name is a usage error" exit_code 2 "$scratch/unknown.txt" "$tbp" bench --only graf --out "$scratch/unknown"
check "unknown name message" contains "$scratch/unknown.txt" "unknown benchmark 'graf' (known: graph nuscenes_load training_hotspots deform_attn paper memory scaling)"
rm "$scratch/bin/tbp_bench_deform_attn"
check "a program not built is a usage error" exit_code 2 "$scratch/missing.txt" "$tbp" bench --bin-dir "$scratch/bin" --out "$scratch/missing"
check "not-built message names the file" contains "$scratch/missing.txt" "deform_attn: $scratch/bin/tbp_bench_deform_attn is not built"
check "nothing ran then" test ! -e "$scratch/missing"

finish
