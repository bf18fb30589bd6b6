# Shared helpers of the shell tests: source it, call `check "what" command...` for each
# assertion and `finish` at the end (exit 1 when any check failed).
failures=0 passed=0
check() {
  local what=$1; shift
  if "$@"; then passed=$((passed + 1)); else echo "FAIL: $what"; failures=$((failures + 1)); fi
}
# contains FILE PATTERN: the file has a line matching PATTERN (grep basic regex).
contains() { grep -q -- "$2" "$1" || { echo "  '$2' not in $1:"; head -30 "$1"; return 1; }; }
# exit_code WANT OUTFILE command...: runs the command into OUTFILE and checks its exit code.
exit_code() {
  local want=$1 out=$2; shift 2
  "$@" >"$out" 2>&1
  local got=$?
  [ "$got" -eq "$want" ] || { echo "  exit $got, expected $want:"; tail -30 "$out"; return 1; }
}
finish() {
  echo "$passed checks passed, $failures failed"
  [ "$failures" -eq 0 ]
}
