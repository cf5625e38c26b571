#!/usr/bin/env bash
# tests/run.sh: runs every cmocka unit-test binary and every end-to-end script; exit 1 if any fails.
set -u
BUILD=${BUILD:-build/release}
fail=0
for t in "$BUILD"/tests/test_*; do
  [ -x "$t" ] || continue
  case "$t" in *.o|*.d) continue;; esac
  echo "== $(basename "$t")"
  if ! timeout 300 "$t"; then echo "FAILED: $t"; fail=1; fi
done
for t in tests/e2e_*.sh; do
  [ -f "$t" ] || continue
  echo "== $(basename "$t")"
  if ! BUILD=$BUILD timeout 300 bash "$t"; then echo "FAILED: $t"; fail=1; fi
done
[ $fail = 0 ] && echo "all tests passed" || echo "some tests FAILED"
exit $fail
