#!/usr/bin/env bash
# tests/e2e_reconnect.sh: a worker started before its master joins when the master comes up, and
# rejoins after the master is killed and restarted on the same endpoint; the farm then finishes a
# job; after a long outage (12 s, longer than its --give-up) it rejoins within 2 s of the master
# coming back; with no master at all, --give-up ends a worker (exit 1); a --connect
# or --master host that does not resolve is named (exit 2); a worker given another heartbeat
# interval than its master adopts the master's. Every wait is bounded and every process started
# here is killed on exit.
set -u
cd "$(dirname "$0")/.." || exit 1
BIN=$(pwd)/bin
. tests/lib_e2e.sh
ep="ipc://$tmp/m.sock"
# joined SECONDS: polls the master's log until the worker has joined N times (N = $2).
joined() {
  local n
  for _ in $(seq $(( $1 * 10 ))); do
    n=$(cat "$tmp"/m*.log 2>/dev/null | grep -c 'worker w1 joined')
    [ "$n" -ge "$2" ] && return 0
    sleep 0.1
  done
  return 1
}

"$BIN/stf-worker" --connect "$ep" --heartbeat-ms 200 --name w1 >"$tmp/w.log" 2>&1 &
pids+=("$!")
sleep 1.5                                   # well past the worker's 600 ms liveness
"$BIN/stf-master" --bind "$ep" --state :memory: --out-root "$tmp" --heartbeat-ms 200 >"$tmp/m1.log" 2>&1 &
m1=$!
pids+=("$m1")
joined 10 1
check "a worker started before the master joins it" 0 $?
sleep 1
check "and is not dropped as a stale connection" 0 "$(grep -c 'presumed' "$tmp/m1.log")"

kill -9 "$m1"; wait "$m1" 2>/dev/null
sleep 1                                     # the worker notices the silence and backs off
"$BIN/stf-master" --bind "$ep" --state :memory: --out-root "$tmp" --heartbeat-ms 200 >"$tmp/m2.log" 2>&1 &
m2=$!
pids+=("$m2")
joined 15 2
check "the worker rejoins a restarted master" 0 $?
grep -q 'master silent' "$tmp/w.log"
check "the worker logged the master's silence" 0 $?

timeout 60 "$BIN/stf" submit --master "$ep" --frames 2 --set image.width=48 --set image.height=36 \
  --set render.spp=1 --out "$tmp/f_%04d.exr" --wait --timeout 5 >"$tmp/submit.out" 2>&1
check "a job on the restarted master completes" 0 $?
[ -f "$tmp/f_0002.exr" ]
check "its frame is written" 0 $?

# A long outage, over tcp (where libzmq's doubling retries, 1 s up to 32 s, bit): the master
# away 12 s, after which the old retries (at 1, 2, 4, 8, 16 s) waited 4-5 s more. The worker
# rejoins within 2 s of the new master binding, as the master's own log times it.
ep5="tcp://127.0.0.1:$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')"
"$BIN/stf-master" --bind "$ep5" --state :memory: --out-root "$tmp" --heartbeat-ms 200 >"$tmp/m5.log" 2>&1 &
m5=$!
pids+=("$m5")
# --give-up 5 only bounds the wait for a first master: the 12 s outage below, after w5 joined,
# must not end it.
"$BIN/stf-worker" --connect "$ep5" --heartbeat-ms 200 --name w5 --give-up 5 >"$tmp/w5.log" 2>&1 &
pids+=("$!")
wait_for 10 grep -q 'worker w5 joined' "$tmp/m5.log"
check "a worker joins over tcp" 0 $?
kill -9 "$m5"; wait "$m5" 2>/dev/null
wait_for 10 grep -q 'master silent' "$tmp/w5.log"
check "the worker notices the loss" 0 $?
sleep 12                                    # the outage itself: a duration by definition
"$BIN/stf-master" --bind "$ep5" --state :memory: --out-root "$tmp" --heartbeat-ms 200 >"$tmp/m6.log" 2>&1 &
pids+=("$!")
wait_for 20 grep -q 'worker w5 joined' "$tmp/m6.log"
check "the worker (--give-up 5) rejoins after a long outage" 0 $?
python3 - "$tmp/m6.log" <<'PY'
import datetime, sys
t = lambda l: datetime.datetime.fromisoformat(l.split()[0].rstrip("Z")).timestamp()
lines = open(sys.argv[1]).read().splitlines()
up = t(next(l for l in lines if "listening on" in l))
joined = t(next(l for l in lines if "worker w5 joined" in l))
print("rejoined %.2f s after the master was listening" % (joined - up))
sys.exit(0 if joined - up <= 2.0 else 1)
PY
check "within 2 s of the master coming back" 0 $?

# A host that does not resolve is named, and stops the worker (exit 2) and the client (exit 2),
# instead of waiting for ever in libzmq's silent retries.
timeout 20 "$BIN/stf-worker" --connect tcp://nosuch.invalid:31555 >"$tmp/nosuch.log" 2>&1
check "stf-worker --connect an unresolvable host: exit 2" 2 $?
grep -q "error: --connect tcp://nosuch.invalid:31555: host nosuch.invalid does not resolve" "$tmp/nosuch.log"
check "naming the host" 0 $?
timeout 20 "$BIN/stf" status --master tcp://nosuch.invalid:31555 2>"$tmp/nosuch.err"
check "stf status --master an unresolvable host: exit 2, naming it" "2 1" \
  "$? $(grep -c 'host nosuch.invalid does not resolve' "$tmp/nosuch.err")"

# A master that never answers: --give-up 1 ends the worker (exit 1), saying so; without it the
# worker would wait for ever (a batch job's nodes idle to its time limit).
timeout 20 "$BIN/stf-worker" --connect "ipc://$tmp/nobody.sock" --heartbeat-ms 100 --give-up 1 \
  >"$tmp/giveup.log" 2>&1
check "stf-worker --give-up 1 with no master: exit 1" 1 $?
check "saying why" 1 "$(grep -c "error: no master answered at ipc://$tmp/nobody.sock in 1 s (--give-up); giving up" "$tmp/giveup.log")"
timeout 10 "$BIN/stf-worker" --give-up -1 >"$tmp/giveup2.log" 2>&1
check "stf-worker --give-up -1: exit 2" 2 $?

# Mismatched intervals: a master at the default 1000 ms and a worker told 200 ms. The worker
# adopts the master's interval from its WELCOME, so it does not take the master's 1 s heartbeats
# for silence past its own 600 ms liveness.
ep3="ipc://$tmp/m3.sock"
"$BIN/stf-master" --bind "$ep3" --state :memory: --out-root "$tmp" >"$tmp/m3.log" 2>&1 &
pids+=("$!")
"$BIN/stf-worker" --connect "$ep3" --heartbeat-ms 200 --name w3 >"$tmp/w3.log" 2>&1 &
pids+=("$!")
for _ in $(seq 100); do grep -q 'worker w3 joined' "$tmp/m3.log" && break; sleep 0.1; done
grep -q 'worker w3 joined' "$tmp/m3.log"
check "a worker with a shorter heartbeat joins" 0 $?
sleep 3                                     # three of the master's heartbeat intervals
grep -q "the master's heartbeat is 1000 ms (ours 200 ms)" "$tmp/w3.log"
check "it adopts the master's interval" 0 $?
check "and never takes the master for silent" 0 "$(grep -c 'master silent' "$tmp/w3.log")"
check "nor rejoins" 1 "$(grep -c 'worker w3 joined' "$tmp/m3.log")"

[ "$fail" = 0 ] && echo "e2e_reconnect: all passed" || { echo "e2e_reconnect: FAILED"; cat "$tmp"/*.log; }
exit "$fail"
