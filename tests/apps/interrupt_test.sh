#!/usr/bin/env bash
# SIGINT and SIGTERM during a batch run: the command stops its source, lets the samples in
# flight finish, writes a manifest that records each of them, leaves no partial file, and
# exits 130 or 143. `tbp eval` writes no metrics.json for the part of the split it saw.
# Usage: interrupt_test.sh <tbp binary> <repo root> <scratch dir>
set -uo pipefail
tbp=$1 root=$2 scratch=$3
py=/usr/bin/python3
rm -rf "$scratch" && mkdir -p "$scratch"
source "$(dirname "${BASH_SOURCE[0]}")/../lib/checks.sh"  # check, contains, exit_code
cd "$scratch"

check "generate" exit_code 0 gen.txt "$tbp" generate --out world --scenes 2 --samples-per-scene 12 \
  --image-size 256x144
args=(--graph "$root/configs/tbp_former_tiny.pbtxt" --dataroot world --version v1.0-mini --split train
      --checkpoint "$root/models/tiny_tbp_former.pt" --set executor.max_in_flight=1 --set executor.num_threads=1)
check "uninterrupted eval" exit_code 0 full.txt "$tbp" eval "${args[@]}" --out full
total=$(wc -l <full/manifest.jsonl)

# interrupted SIGNAL OUT: starts `tbp eval`, sends SIGNAL once two samples are done, waits.
interrupted() {
  "$tbp" eval "${args[@]}" --out "$2" >"$2.txt" 2>&1 &
  local pid=$! waited=0
  until grep -q ' [2-9]/[0-9]* samples\| 1[0-9]/[0-9]* samples' "$2.txt" 2>/dev/null; do
    sleep 0.05
    waited=$((waited + 1))
    [ "$waited" -lt 1200 ] || { kill -KILL "$pid"; echo "  no progress in 60 s"; return 1; }
  done
  kill "-$1" "$pid"
  wait "$pid"
  echo $? >"$2.code"
}
accounted() {  # accounted OUT: every started sample recorded as done, fewer than all, nothing partial
  "$py" - "$1" "$total" <<'PY'
import json, os, sys
out, total = sys.argv[1], int(sys.argv[2])
rows = [json.loads(l) for l in open(os.path.join(out, "manifest.jsonl"))]
assert 2 <= len(rows) < total, f"{len(rows)} samples recorded of {total}"
assert all(r["status"] == "done" for r in rows), rows
for r in rows:  # the finished samples' outputs are complete
    for name in ("instance.npy", "segmentation.npy"):
        assert os.path.getsize(os.path.join(out, "instances", r["sample_token"], name)) > 0
leftovers = [os.path.join(d, f) for d, _, fs in os.walk(out) for f in fs if f.endswith(".tmp")]
assert not leftovers, leftovers
assert not os.path.exists(os.path.join(out, "metrics.json")), "metrics.json of a part of the split"
PY
}
for spec in INT:130 TERM:143; do
  IFS=: read -r signal code <<<"$spec"
  interrupted "$signal" "sig_$signal"
  check "SIG$signal: exit $code" test "$(cat "sig_$signal.code")" = "$code"
  check "SIG$signal: said so" contains "sig_$signal.txt" "interrupted by SIG$signal: the [0-9]* samples it had started"
  check "SIG$signal: every started sample recorded, nothing partial" accounted "sig_$signal"
done
finish
