#!/usr/bin/env bash
# executor.deterministic: the shipped tiny TBP-Former's outputs are byte-identical whether one
# or four samples are in flight. Without it the intra-op thread count follows max_in_flight,
# and the number of output files that differ is printed (not asserted: it depends on the
# machine's core count).
# Usage: determinism_test.sh <tbp binary> <repo root> <scratch dir>
set -uo pipefail
tbp=$1 root=$2 scratch=$3
rm -rf "$scratch" && mkdir -p "$scratch"
source "$(dirname "${BASH_SOURCE[0]}")/../lib/checks.sh"  # check, contains, exit_code

check "generate" exit_code 0 "$scratch/gen.txt" "$tbp" generate --out "$scratch/world" --scenes 1 \
  --samples-per-scene 8 --image-size 256x144
run() {  # run OUT ARGS...: the tiny TBP-Former with the shipped weights, 4 threads
  "$tbp" run --graph "$root/configs/tbp_former_tiny.pbtxt" --dataroot "$scratch/world" --version v1.0-mini \
    --split train --checkpoint "$root/models/tiny_tbp_former.pt" --out "$scratch/$1" \
    --set executor.num_threads=4 "${@:2}"
}
for n in 1 4; do
  check "deterministic, max_in_flight $n" exit_code 0 "$scratch/d$n.txt" run "d$n" \
    --set executor.deterministic=true --set "executor.max_in_flight=$n"
  check "default, max_in_flight $n" exit_code 0 "$scratch/p$n.txt" run "p$n" --set "executor.max_in_flight=$n"
done
same_outputs() {  # same_outputs A B: every .npy of A equals B's byte for byte, and there are some
  local n=0
  while IFS= read -r f; do
    cmp -s "$scratch/$1/$f" "$scratch/$2/$f" || { echo "  differs: $f"; return 1; }
    n=$((n + 1))
  done < <(cd "$scratch/$1" && find . -name '*.npy' | sort)
  echo "  $n files identical"
  [ "$n" -gt 0 ]
}
check "deterministic: byte-identical for max_in_flight 1 and 4" same_outputs d1 d4
differing=0
while IFS= read -r f; do cmp -s "$scratch/p1/$f" "$scratch/p4/$f" || differing=$((differing + 1)); done \
  < <(cd "$scratch/p1" && find . -name '*.npy' | sort)
echo "  default executor: $differing output files differ between max_in_flight 1 and 4"
finish
