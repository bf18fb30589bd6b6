#!/usr/bin/env bash
# tbp_temporal_conformance refuses what it cannot check: no --plugin, a missing library, a
# library that registers no temporal model, a --constant-future no plugin registers.
# Usage: conformance_usage_test.sh <tbp_temporal_conformance> <build lib dir>
set -uo pipefail
program=$1 lib=$2
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
source "$(dirname "${BASH_SOURCE[0]}")/../lib/checks.sh"

check "no plugin: usage" exit_code 2 "$scratch/none.txt" "$program"
check "says usage" contains "$scratch/none.txt" "usage: tbp_temporal_conformance --plugin"
check "missing library fails" exit_code 2 "$scratch/missing.txt" "$program" --plugin "$scratch/libnope.so"
check "names the missing library" contains "$scratch/missing.txt" "libnope.so"
check "node-only plugin fails" exit_code 2 "$scratch/nodes.txt" "$program" --plugin "$lib/libtbp_test_plugin.so"
check "says it registers no temporal model" contains "$scratch/nodes.txt" "registers no TemporalModel implementation"
check "unknown constant-future fails" exit_code 2 "$scratch/cf.txt" "$program" \
  --plugin "$lib/libtbp_temporal_identity.so" --constant-future NopeTemporalModel
check "names it" contains "$scratch/cf.txt" "NopeTemporalModel is not registered"
check "one plugin's suite passes" exit_code 0 "$scratch/one.txt" "$program" \
  --plugin "$lib/libtbp_temporal_identity.so" --constant-future IdentityTemporalModel
check "runs the five checks" contains "$scratch/one.txt" "5 tests from 1 test suite ran"
check "without --constant-future the identity baseline fails the futures check" exit_code 1 "$scratch/strict.txt" \
  "$program" --plugin "$lib/libtbp_temporal_identity.so" --gtest_filter='*IndexZero*'
finish
