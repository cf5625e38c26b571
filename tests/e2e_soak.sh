#!/usr/bin/env bash
# tests/e2e_soak.sh: the fault soak of tests/soak.py in small, for make test: 10 faults (every
# kind at least once: worker SIGKILL, SIGSTOP past 3 heartbeats, master SIGKILL and restart on
# its state file, a late worker, a network freeze through the proxy) on a master and 3 workers
# over loopback TCP; every job done once, every frame identical to stf render's. make soak runs
# the full 100.
set -u
cd "$(dirname "$0")/.." || exit 1
BUILD=${BUILD:-build/release}
out=$(timeout 170 python3 tests/soak.py --faults 10 --seed 7 --gap 1.0 2.5 --build "$BUILD" 2>&1)
rc=$?
echo "$out" | tail -n 4
last=$(echo "$out" | tail -n 1)
case $last in
  "soak: 10 faults, 10 survived, 0 lost, 0 mismatched, recovery max "*) ;;
  *) echo "e2e_soak: FAILED (exit $rc)"; echo "$out" | tail -n 30; exit 1;;
esac
[ $rc = 0 ] || { echo "e2e_soak: FAILED (exit $rc)"; exit 1; }
echo "e2e_soak: all passed"
