#!/usr/bin/env bash
# tests/run.sh: runs every cmocka unit-test binary, replays each fuzz target's corpus
# (tests/corpus/NAME through $BUILD/replay/fuzz_NAME, built with ASan and UBSan) and runs every
# end-to-end script; exit 1 if any fails, if the binary of a tests/test_*.c or tests/fuzz_*.c is
# missing, or if no test ran. An end-to-end script that cannot run here (e2e_slurm.sh without
# root) prints "SKIP: why" and exits 77; it is counted and named in the summary, neither passed
# nor failed.
# TESTS_E2E=0 runs the unit tests only (tests/e2e_runsh.sh uses it on fake build folders).
set -u
BUILD=${BUILD:-build/release}
fail=0
ran=0
skipped=()
for src in tests/test_*.c; do
  [ -f "$src" ] || continue
  t="$BUILD/tests/$(basename "$src" .c)"
  if [ ! -x "$t" ]; then
    echo "FAILED: $t is missing (build it with make tests-build)"
    fail=1
    continue
  fi
  echo "== $(basename "$t")"
  ran=$((ran + 1))
  if ! timeout 300 "$t"; then echo "FAILED: $t"; fail=1; fi
done
for src in tests/fuzz_*.c; do
  [ -f "$src" ] || continue
  name=$(basename "$src" .c)
  [ "$name" = fuzz_replay ] && continue
  t="$BUILD/replay/$name"
  if [ ! -x "$t" ]; then
    echo "FAILED: $t is missing (build it with make tests-build)"
    fail=1
    continue
  fi
  echo "== $name (corpus replay)"
  ran=$((ran + 1))
  if ! timeout 300 "$t" "tests/corpus/${name#fuzz_}"; then echo "FAILED: $t on tests/corpus/${name#fuzz_}"; fail=1; fi
done
if [ "${TESTS_E2E:-1}" != 0 ]; then
  for t in tests/e2e_*.sh; do
    [ -f "$t" ] || continue
    echo "== $(basename "$t")"
    BUILD=$BUILD timeout 300 bash "$t"
    rc=$?
    if [ $rc = 77 ]; then skipped+=("$(basename "$t")"); continue; fi
    ran=$((ran + 1))
    if [ $rc != 0 ]; then echo "FAILED: $t"; fail=1; fi
  done
fi
if [ $ran = 0 ]; then echo "FAILED: no test ran (BUILD=$BUILD)"; fail=1; fi
skips=""
[ ${#skipped[@]} = 0 ] || skips=", ${#skipped[@]} skipped (${skipped[*]}: see SKIP above)"
[ $fail = 0 ] && echo "all $ran tests passed$skips" || echo "some tests FAILED$skips"
exit $fail
