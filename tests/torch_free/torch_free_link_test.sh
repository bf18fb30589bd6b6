#!/usr/bin/env bash
# The torch-free libraries and the test binary that uses them load no LibTorch library:
# ldd lists none of libtorch*, libc10*.
set -euo pipefail
status=0
for binary in "$@"; do
  if ldd "$binary" | grep -E 'lib(torch|c10)[^ ]*\.so' >/dev/null; then
    echo "FAIL: $binary links LibTorch:"
    ldd "$binary" | grep -E 'lib(torch|c10)' | sed 's/^/  /'
    status=1
  else
    echo "ok: $(basename "$binary") links no LibTorch"
  fi
done
exit $status
