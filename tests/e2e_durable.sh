#!/usr/bin/env bash
# tests/e2e_durable.sh: what the master acknowledges is on disk first. Under strace, a submit's
# reply leaves only after an fsync or fdatasync of the state file; with that sync made to fail
# (tests/failsync.c, LD_PRELOAD), a submit is refused with no id handed out, and a cancel says
# it is not recorded yet; once the disk recovers the cancel is recorded by the next persist
# (the transaction that failed was rolled back, not half committed), survives SIGKILL, and ids
# go on without reuse. A statement made to fail inside a transaction (a trigger) leaves nothing
# of it in the file, and the next persist records it once the statement can run. The
# --on-job-end hook of a job whose end is recorded only at a later persist runs once, not at
# every retry. Every wait is bounded and every process started here is killed on exit.
set -u
cd "$(dirname "$0")/.." || exit 1
top=$(pwd)
BIN=$top/bin
BUILD=${BUILD:-build/release}
preload=$top/$BUILD/tests/failsync.so
[ -f "$preload" ] || { echo "e2e_durable: $preload not built (make tests-build)"; exit 1; }
for c in strace sqlite3; do
  command -v $c >/dev/null || { echo "e2e_durable: $c is not installed (make deps)"; exit 1; }
done
. tests/lib_e2e.sh
watchdog e2e_durable 120
root="$tmp/root"
mkdir -p "$root"
ep="ipc://$tmp/m.sock"
flag="$tmp/failing"
small=(--set image.width=8 --set image.height=8 --frames 1-2)
stf() { timeout 30 "$BIN/stf" "$@" --master "$ep"; }
sql() { sqlite3 "$root/state.db" "$1"; }
# master LOG: a master (with the failing-sync library preloaded) on $root/state.db; no worker
# joins, so no frame is written and nothing but the store syncs.
master() {
  (cd "$root" && exec env LD_PRELOAD="$preload" STF_FAILSYNC="$flag" \
     ASAN_OPTIONS="${ASAN_OPTIONS:-}${ASAN_OPTIONS:+:}verify_asan_link_order=0" \
     "$BIN/stf-master" --bind "$ep" --heartbeat-ms 200 --state state.db \
       --on-job-end 'echo "$STF_JOB" >>hooks.txt') >"$tmp/$1" 2>&1 &
  master=$!
  pids+=("$master")
  wait_for 10 stf status
}
master m1.log
check "the master answers" 0 $?

# --- the reply waits for the sync (strace) ---------------------------------------------------------
strace -f -qq -s 256 -e trace=recvfrom,sendto,fsync,fdatasync -p "$master" -o "$tmp/st.log" &
strace_pid=$!
pids+=("$strace_pid")
wait_for 10 sh -c "timeout 5 $BIN/stf status --master $ep >/dev/null; grep -q recvfrom $tmp/st.log"
check "strace is attached to the master" 0 $?
stf submit "${small[@]}" --set scene.name=durable_probe --out "$root/a_%04d.exr" >"$tmp/s1.out"
check "job 1 is submitted" "job=1" "$(cat "$tmp/s1.out")"
# The SUBMIT's arrival (its scene holds the probe), then the first sync and the first send after it.
cat >"$tmp/order.py" <<'PY'
import sys
lines = open(sys.argv[1]).read().splitlines()
got = next(i for i, l in enumerate(lines) if "recvfrom" in l and "durable_probe" in l)
sync = next((i for i in range(got, len(lines)) if "sync(" in lines[i] and "= 0" in lines[i]), None)
send = next((i for i in range(got, len(lines)) if "sendto(" in lines[i]), None)
assert sync is not None, "no successful fsync/fdatasync after the SUBMIT arrived"
assert send is not None, "no reply seen"
assert sync < send, "the reply went out before the sync:\n" + "\n".join(lines[got:send + 1])
PY
wait_for 5 python3 "$tmp/order.py" "$tmp/st.log"   # strace may write its last lines late
kill "$strace_pid"; wait "$strace_pid" 2>/dev/null
python3 "$tmp/order.py" "$tmp/st.log"
check "the submit's reply follows an fsync or fdatasync of the state" 0 $?

# --- a sync that fails -----------------------------------------------------------------------------
touch "$flag"
stf submit "${small[@]}" --out "$root/b_%04d.exr" >"$tmp/s2.out" 2>&1
rc=$?
check "a submit whose commit cannot sync fails (exit 1)" 1 "$rc"
check "and is given no job id" 0 "$(grep -c 'job=' "$tmp/s2.out")"
check "the sync was the one that failed" 1 "$([ -s "$flag.count" ] && echo 1)"
stf cancel 1 >"$tmp/c1.out" 2>&1
check "a cancel that cannot be recorded fails (exit 1)" 1 $?
check "and says so" 1 "$(grep -c 'cannot record it yet' "$tmp/c1.out")"
check "the job is cancelled all the same" cancelled "$(stf status 1 | sed -n 's/^state=//p')"
check "the store still says running (the failed transaction was rolled back)" running "$(sql 'SELECT state FROM jobs WHERE id = 1')"
rm -f "$flag"
wait_for 10 grep -q 'the state file records again' "$tmp/m1.log"
check "once the disk recovers, the next persist records the cancel" 0 $?
check "the store says cancelled" cancelled "$(sql 'SELECT state FROM jobs WHERE id = 1')"
check "with one cancelled event" 1 "$(sql "SELECT count(*) FROM events WHERE job = 1 AND kind = 'cancelled'")"
# hook_started LOG JOB: how many times the master logged starting job JOB's hook.
hook_started() { grep -c -- "--on-job-end for job $2 (.*): started" "$tmp/$1"; }
check "its --on-job-end started once, though the persist failed and was retried" 1 "$(hook_started m1.log 1)"
wait_for 10 grep -qx 1 "$root/hooks.txt"
check "and ran once" 1 "$(grep -cx 1 "$root/hooks.txt")"
stf submit "${small[@]}" --out "$root/c_%04d.exr" >"$tmp/s3.out"
check "the next submit is job 2: the refused one took no id" "job=2" "$(cat "$tmp/s3.out")"

# --- SIGKILL: what was acknowledged is there -------------------------------------------------------
kill -9 "$master"; wait "$master" 2>/dev/null
check "after SIGKILL the store holds jobs 1 and 2" "1|cancelled 2|running" "$(sql 'SELECT id, state FROM jobs ORDER BY id' | tr '\n' ' ' | sed 's/ $//')"
check "and the next id is 3" 3 "$(sql "SELECT value FROM meta WHERE key = 'next_job_id'")"
master m2.log
stf submit "${small[@]}" --out "$root/d_%04d.exr" >"$tmp/s4.out"
check "a restarted master goes on with job 3" "job=3" "$(cat "$tmp/s4.out")"
check "and job 1 is still cancelled" cancelled "$(stf status 1 | sed -n 's/^state=//p')"

# --- a statement that fails inside a transaction ----------------------------------------------------
# A trigger fails the insert of job 3's "cancelled" event with RAISE(ROLLBACK), which ends the
# transaction as SQLITE_FULL or an I/O error may: the job's update before it must not stay, nor
# may the statements after it (the hook_ran update) run in autocommit; once the trigger is gone
# the next persist records all of it.
sqlw() { sqlite3 -cmd '.timeout 5000' "$root/state.db" "$1"; }
sqlw "CREATE TRIGGER inject BEFORE INSERT ON events WHEN NEW.kind = 'cancelled' AND NEW.job = 3
      BEGIN SELECT RAISE(ROLLBACK, 'injected failure'); END"
check "the failing trigger is in the file" 1 "$(sql "SELECT count(*) FROM sqlite_master WHERE name = 'inject'")"
stf cancel 3 >"$tmp/c3.out" 2>&1
check "a cancel whose transaction fails midway fails (exit 1)" 1 $?
check "and says it is not recorded yet" 1 "$(grep -c 'cannot record it yet' "$tmp/c3.out")"
wait_for 5 grep -q 'injected failure' "$tmp/m2.log"
check "the master logged the failed statement" 0 $?
check "nothing of the transaction is in the file, and nothing after the failure ran" "running 0 0" \
  "$(sql "SELECT state, hook_ran, (SELECT count(*) FROM events WHERE job = 3 AND kind = 'cancelled') FROM jobs WHERE id = 3" | tr '|' ' ')"
sqlw "DROP TRIGGER inject"
wait_for 10 sh -c "[ \"\$(sqlite3 '$root/state.db' 'SELECT state FROM jobs WHERE id = 3')\" = cancelled ]"
check "once the statement can run, the next persist records the cancel" 0 $?
check "with its event and the hook's mark, once" "cancelled 1 1" \
  "$(sql "SELECT state, hook_ran, (SELECT count(*) FROM events WHERE job = 3 AND kind = 'cancelled') FROM jobs WHERE id = 3" | tr '|' ' ')"
# (Here the failing statement comes before the hook would start, so this guards the order: the
# retried fsync above is the case that started it at every retry.)
check "and its hook started once" 1 "$(hook_started m2.log 3)"

[ $fail = 0 ] && echo "e2e_durable: all passed" || { echo "e2e_durable: FAILED; logs:"; tail -n 20 "$tmp"/*.log; }
exit $fail
