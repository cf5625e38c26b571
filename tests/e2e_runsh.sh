#!/usr/bin/env bash
# tests/e2e_runsh.sh: tests/run.sh itself fails on an empty build folder, on a missing test
# binary, on a failing one and when no test ran (none there, or the only one skipped), and
# passes when every binary is there and passes (fake binaries
# stand in for the real ones, and TESTS_E2E=0 keeps it from running the e2e scripts again).
set -u
cd "$(dirname "$0")/.." || exit 1
. tests/lib_e2e.sh
mkdir -p "$tmp/empty/tests" "$tmp/fake/tests" "$tmp/fake/replay"
TESTS_E2E=0 BUILD="$tmp/empty" tests/run.sh >"$tmp/empty.out" 2>&1
check "run.sh fails on an empty build folder" 1 $?
grep -q 'is missing' "$tmp/empty.out"
check "and names the missing binary" 0 $?
n=0
for src in tests/test_*.c; do
  printf '#!/bin/sh\nexit 0\n' >"$tmp/fake/tests/$(basename "$src" .c)"
  chmod +x "$tmp/fake/tests/$(basename "$src" .c)"
  n=$((n + 1))
done
for src in tests/fuzz_*.c; do
  [ "$(basename "$src")" = fuzz_replay.c ] && continue
  printf '#!/bin/sh\nexit 0\n' >"$tmp/fake/replay/$(basename "$src" .c)"
  chmod +x "$tmp/fake/replay/$(basename "$src" .c)"
  n=$((n + 1))
done
TESTS_E2E=0 BUILD="$tmp/fake" tests/run.sh >"$tmp/fake.out" 2>&1
check "run.sh passes when every binary is there and passes" 0 $?
grep -q "all $n tests passed" "$tmp/fake.out"
check "and counts them" 0 $?
one=$(ls "$tmp/fake/tests" | head -1)
printf '#!/bin/sh\nexit 1\n' >"$tmp/fake/tests/$one"
TESTS_E2E=0 BUILD="$tmp/fake" tests/run.sh >/dev/null 2>&1
check "run.sh fails when one binary fails" 1 $?
rm "$tmp/fake/tests/$one"
TESTS_E2E=0 BUILD="$tmp/fake" tests/run.sh >"$tmp/miss.out" 2>&1
check "run.sh fails when one binary is missing" 1 $?
grep -q "$one is missing" "$tmp/miss.out"
check "and names it" 0 $?
# A checkout with nothing to run: no test sources at all, or only an end-to-end script that
# skips (exit 77). Nothing is missing, yet nothing ran: that fails too.
run=$(pwd)/tests/run.sh
mkdir -p "$tmp/nosrc/tests" "$tmp/skiponly/tests"
(cd "$tmp/nosrc" && BUILD="$tmp/empty" bash "$run") >"$tmp/nosrc.out" 2>&1
check "run.sh fails when there is no test at all" 1 $?
grep -q 'no test ran' "$tmp/nosrc.out"
check "and says no test ran" 0 $?
printf 'echo "SKIP: not here"\nexit 77\n' >"$tmp/skiponly/tests/e2e_skip.sh"
(cd "$tmp/skiponly" && BUILD="$tmp/empty" bash "$run") >"$tmp/skiponly.out" 2>&1
check "run.sh fails when the only test skips" 1 $?
grep -q 'no test ran' "$tmp/skiponly.out"
check "and says no test ran" 0 $?
[ "$fail" = 0 ] && echo "e2e_runsh: all passed" || echo "e2e_runsh: FAILED"
exit "$fail"
