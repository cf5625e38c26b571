#!/usr/bin/env bash
# tests/run.sh: runs every cmocka unit-test binary, replays each fuzz target's corpus
# (tests/corpus/NAME through $BUILD/replay/fuzz_NAME, built with ASan and UBSan) and runs every
# end-to-end script; exit 1 if any fails, if the binary of a tests/test_*.c or tests/fuzz_*.c is
# missing, or if no test ran. An end-to-end script that cannot run here (e2e_slurm.sh without
# root) prints "SKIP: why" and exits 77; it is counted and named in the summary, neither passed
# nor failed. One that leaves a process of this checkout's bin/ running fails (and it is killed).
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
# The pids of running processes whose program is one of this checkout's bin/stf*: after an
# end-to-end script has exited, any such process is one it failed to kill.
bindir=$(pwd)/bin
leftovers() {
  local p exe
  for p in /proc/[0-9]*; do
    exe=$(readlink "$p/exe" 2>/dev/null) || continue
    case $exe in "$bindir"/stf*) echo "${p#/proc/}" ;; esac
  done
}
if [ "${TESTS_E2E:-1}" != 0 ]; then
  for t in tests/e2e_*.sh; do
    [ -f "$t" ] || continue
    echo "== $(basename "$t")"
    BUILD=$BUILD timeout 300 bash "$t"
    rc=$?
    left=$(leftovers | xargs)
    if [ -n "$left" ]; then
      echo "FAILED: $t left processes running (killed now):"
      for p in $left; do echo "  $p $(tr '\0' ' ' <"/proc/$p/cmdline" 2>/dev/null | cut -c1-200)"; done
      # shellcheck disable=SC2086
      kill -9 $left 2>/dev/null
      rc=1
    fi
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
