#!/usr/bin/env bash
# tests/e2e_lib.sh: tests/lib_e2e.sh's exited helper against a process in each state it must
# tell apart: running; a zombie leader whose other thread still runs and holds a flock (what a
# SIGKILLed multi-threaded master is for a moment while its threads tear down, made lasting
# here by a main thread that leaves alone, with SYS_exit rather than exit_group); a zombie with
# no thread left, whose parent has not reaped it; and gone. Every wait is bounded.
set -u
cd "$(dirname "$0")/.." || exit 1
. tests/lib_e2e.sh
watchdog e2e_lib 60
# SYS_exit ends the calling thread only (exit_group would end them all).
sys_exit=$(python3 -c 'import platform; print({"x86_64": 60, "aarch64": 93}.get(platform.machine(), ""))')
[ -n "$sys_exit" ] || { echo "e2e_lib: no SYS_exit number for $(uname -m)"; exit 1; }
: >"$tmp/lock"
python3 -c '
import ctypes, fcntl, os, sys, threading, time
fd = os.open(sys.argv[1], os.O_RDONLY)
fcntl.flock(fd, fcntl.LOCK_EX)
threading.Thread(target=time.sleep, args=(60,)).start()
open(sys.argv[1] + ".ready", "w").close()
ctypes.CDLL(None).syscall(int(sys.argv[2]), 0)
' "$tmp/lock" "$sys_exit" &
pid=$!
pids+=("$pid")
leader_gone() { [ -e "$tmp/lock.ready" ] && grep -q '^State:.*Z' "/proc/$pid/status"; }
wait_for 10 leader_gone
check "the leader has exited, its thread runs on" "Z 2" \
  "$(awk '$1 == "State:" {s = $2} $1 == "Threads:" {t = $2} END {print s, t}' "/proc/$pid/status")"
flock -n "$tmp/lock" true
check "and holds the flock" 1 $?
exited "$pid"
check "exited: a zombie leader with a thread left is not gone" 1 $?
kill -9 "$pid"
wait_for 10 exited "$pid"
check "exited once SIGKILL ended its last thread" 0 $?
flock -n "$tmp/lock" true
check "and by then the flock is free" 0 $?
{ wait "$pid"; } 2>/dev/null
check "wait reaps it, killed by SIGKILL" 137 $?
exited "$pid"
check "exited: gone" 0 $?

sleep 60 &
pid=$!
pids+=("$pid")
exited "$pid"
check "exited: a running process is not gone" 1 $?

# A zombie no one reaps: a child that ends once its shell has become a sleep, which never waits.
sh -c 'sleep 0.3 & echo $! >"$1"; exec sleep 60' sh "$tmp/child" &
pids+=("$!")
wait_for 10 test -s "$tmp/child"
child=$(cat "$tmp/child")
is_zombie() { grep -q '^State:.*Z' "/proc/$child/status"; }
wait_for 10 is_zombie
check "the unreaped child is a zombie" 0 $?
exited "$child"
check "exited: a zombie with no thread left is gone" 0 $?
exit $fail
