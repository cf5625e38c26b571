#!/usr/bin/env bash
# tests/e2e_progress_logs.sh: what a user watches on a real farm (master + worker on ipc://):
# stf wait and stf submit --wait draw one progress line in place on a terminal (a pty from
# python3's pty module; on a narrow one it must fit in a row) and write no carriage return when
# their output is a pipe; stf logs (and --follow, and --json) prints the job's events with their
# times, the same after a restart of the master, and --follow goes on through one (a SIGTERM, and
# a SIGKILL with the master away longer than a reply may take); a running job with no worker
# connected shows "no workers" instead of an ETA. Every wait is bounded; every process started
# here is killed on exit.
set -u
cd "$(dirname "$0")/.." || exit 1
BIN=$(pwd)/bin
for p in stf stf-master stf-worker; do
  [ -x "$BIN/$p" ] || { echo "e2e_progress_logs: $BIN/$p not built"; exit 1; }
done
. tests/lib_e2e.sh
watchdog e2e_progress_logs 180

ep="ipc://$tmp/m.sock"
start_master() {
  "$BIN/stf-master" --bind "$ep" --state "$tmp/state.db" --out-root "$tmp" --heartbeat-ms 200 >>"$tmp/m.log" 2>&1 &
  pids+=("$!")
  master_pid=$!
}
start_master
stf() { timeout 60 "$BIN/stf" "$@" --master "$ep"; }
wait_for 5 stf status --timeout 0.5
check "master up" 0 $?
"$BIN/stf-worker" --connect "$ep" --heartbeat-ms 200 --name w1 >"$tmp/w1.log" 2>&1 &
pids+=("$!")
echo $! >"$tmp/w1.pid"
# About 0.5 s a frame on one worker (0.15 s a frame at spp 48 was too short once the renderer got
# faster): several polls see the job running.
SLOW=(--set image.width=96 --set image.height=72 --set render.spp=160)

# ontty OUT CMD...: runs CMD with stdin, stdout and stderr on a new pty (COLS=N columns wide,
# else of unknown size); its bytes go to OUT and its exit status is ours.
ontty() {
  local out=$1; shift
  COLS=${COLS:-0} python3 - "$out" "$@" <<'EOF'
import fcntl, os, pty, struct, sys, termios
out, argv = sys.argv[1], sys.argv[2:]
pid, fd = pty.fork()
if pid == 0:
    cols = int(os.environ.pop("COLS"))
    if cols:
        fcntl.ioctl(0, termios.TIOCSWINSZ, struct.pack("HHHH", 24, cols, 0, 0))
    os.execvp(argv[0], argv)
data = b""
while True:
    try:
        chunk = os.read(fd, 65536)
    except OSError:
        break
    if not chunk:
        break
    data += chunk
open(out, "wb").write(data)
sys.exit(os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1]))
EOF
}
# progress_ok FILE: carriage returns, and a redrawn line with frames, tiles per second and ETA.
progress_ok() {
  python3 - "$1" <<'EOF'
import re, sys
d = open(sys.argv[1], "rb").read().decode()
lines = [l for l in d.split("\r") if re.search(r"job \d+ running: \d+/6 frames, frame \d+ \d+/\d+ tiles, [0-9.]+ tiles/s, ETA \d+:\d\d:\d\d", l)]
sys.exit(0 if d.count("\r") >= 3 and len(lines) >= 2 else 1)
EOF
}

# --- progress on a terminal, and none in a pipe ----------------------------------------------------
ontty "$tmp/submit.tty" "$BIN/stf" submit --master "$ep" --frames 1-6 --out "$tmp/a_%04d.png" "${SLOW[@]}" --wait
check "submit --wait on a pty exits 0" 0 $?
progress_ok "$tmp/submit.tty"
check "submit --wait on a pty redraws a progress line (frames, tiles/s, ETA) with CRs" 0 $?
# The pty turns each newline into CR LF; what is left after the last bare CR is what shows.
check "and the line is blanked before the job's state" "blank state=done" \
  "$(python3 -c 'import sys; d = open(sys.argv[1], "rb").read().decode().replace("\r\n", "\n")
s = d.rstrip("\n").split("\n")[-1].split("\r"); print(("blank" if s[-2].strip() == "" else "dirty"), s[-1])' "$tmp/submit.tty")"
# The job is held until the waiter runs, so that it cannot end before the waiter's first polls
# (under load it once did, and the pty saw one progress line).
job=$(stf submit --frames 1-6 --out "$tmp/b_%04d.png" "${SLOW[@]}" | sed 's/^job=//')
stf pause "$job" >/dev/null
ontty "$tmp/wait.tty" "$BIN/stf" wait "$job" --master "$ep" &
wait_pid=$!
pids+=("$wait_pid")
wait_for 10 pgrep -f "^$BIN/stf wait $job --master"
check "stf wait runs while its job is paused" 0 $?
stf resume "$job" >/dev/null
wait "$wait_pid"
check "stf wait on a pty exits 0" 0 $?
progress_ok "$tmp/wait.tty"
check "stf wait on a pty redraws a progress line" 0 $?
# A narrow terminal: a line as wide as it would wrap, and each redraw would leave a row behind.
# At 50 columns the short form (frames, tiles/s, ETA); at 20 that cut to 19 columns.
job=$(stf submit --frames 1-6 --out "$tmp/n_%04d.png" "${SLOW[@]}" | sed 's/^job=//')
COLS=50 ontty "$tmp/narrow.tty" "$BIN/stf" wait "$job" --master "$ep"
check "stf wait on a 50-column pty exits 0" 0 $?
python3 - "$tmp/narrow.tty" <<'EOF'
import re, sys
d = open(sys.argv[1], "rb").read().decode().replace("\r\n", "\n")
segs = [s for l in d.split("\n") for s in l.split("\r")]
short = [s for s in segs if re.fullmatch(r"job \d+: \d+/6 frames, [0-9.-]+ tiles/s, ETA \d+:\d\d:\d\d *", s)]
assert len(short) >= 2 and max(len(s) for s in segs) <= 49, (len(short), max(len(s) for s in segs), segs[:4])
EOF
check "a 50-column pty: the short form (frames, tiles/s, ETA), no row over 49 columns" 0 $?
job=$(stf submit --frames 1-6 --out "$tmp/m_%04d.png" "${SLOW[@]}" | sed 's/^job=//')
COLS=20 ontty "$tmp/tiny.tty" "$BIN/stf" wait "$job" --master "$ep"
check "a 20-column pty: no row over 19 columns, and the end is printed" "19 state=done" \
  "$(python3 -c 'import sys; d = open(sys.argv[1], "rb").read().decode().replace("\r\n", "\n")
print(max(len(s) for l in d.split("\n") for s in l.split("\r")), d.rstrip("\n").split("\r")[-1])' "$tmp/tiny.tty")"
stf submit --frames 1-6 --out "$tmp/c_%04d.png" "${SLOW[@]}" --wait >"$tmp/submit.out" 2>"$tmp/submit.err"
check "submit --wait into files exits 0" 0 $?
check "and writes no carriage return to stdout or stderr" 0 "$(cat "$tmp/submit.out" "$tmp/submit.err" | tr -cd '\r' | wc -c)"
check "stdout holds the job and its end" "job=5 state=done" "$(echo $(cat "$tmp/submit.out"))"
job=$(stf submit --frames 1-6 --out "$tmp/d_%04d.png" "${SLOW[@]}" | sed 's/^job=//')
stf wait "$job" 2>&1 | cat >"$tmp/wait.pipe"
check "stf wait into a pipe writes no carriage return" "0 state=done" \
  "$(tr -cd '\r' <"$tmp/wait.pipe" | wc -c) $(cat "$tmp/wait.pipe")"
# The progress check can fail: a pipe's output has no progress line.
progress_ok "$tmp/wait.pipe"
check "the progress check fails on output without a progress line" 1 $?

# --- stf logs ------------------------------------------------------------------------------------
job=$(stf submit --frames 1-4 --out "$tmp/e_%04d.png" "${SLOW[@]}" | sed 's/^job=//')
stf logs "$job" --follow >"$tmp/follow.out" 2>&1
check "stf logs --follow exits 0 once the job ends" 0 $?
T='[0-9]{4}-[0-9]{2}-[0-9]{2}T[0-9]{2}:[0-9]{2}:[0-9]{2}\.[0-9]{3}Z'
E='[0-9.]+(e-[0-9]+)?'   # the frame's stf:error
pattern="^$T submitted frames 1-4 -> $tmp/e_%04d.png
$T started
$T frame 1 written in [0-9.]+ s, error $E -> $tmp/e_0001.png
$T frame 2 written in [0-9.]+ s, error $E -> $tmp/e_0002.png
$T frame 3 written in [0-9.]+ s, error $E -> $tmp/e_0003.png
$T frame 4 written in [0-9.]+ s, error $E -> $tmp/e_0004.png
$T done$"
python3 -c 'import re,sys; sys.exit(0 if re.fullmatch(sys.argv[1], open(sys.argv[2]).read().rstrip("\n")) else 1)' \
  "$pattern" "$tmp/follow.out"
check "--follow printed submitted, started, each frame with its seconds, done (with times)" 0 $?
stf logs "$job" >"$tmp/logs.out"
done_job=$job
check "stf logs afterwards prints the same lines" "" "$(diff "$tmp/follow.out" "$tmp/logs.out")"
stf logs "$job" --json | python3 -c '
import json, re, sys
ev = json.load(sys.stdin)
kinds = [e["event"] for e in ev]
assert kinds == ["submitted", "started", "frame", "frame", "frame", "frame", "done"], kinds
assert all(ev[i]["seq"] < ev[i + 1]["seq"] for i in range(6))
assert all(ev[i]["unix_time"] <= ev[i + 1]["unix_time"] for i in range(6))
frames = [re.match(r"(\d+) written in ([0-9.]+) s, error ([0-9.e-]+) -> ", e["text"]) for e in ev if e["event"] == "frame"]
assert [int(m.group(1)) for m in frames] == [1, 2, 3, 4], frames
assert all(float(m.group(2)) > 0 for m in frames)
assert all(float(m.group(3)) > 0 for m in frames)
'
check "stf logs --json: the same events, in order, with frames, seconds and errors" 0 $?
# stf status gives the latest frame's error, as the log's last frame line has it.
last=$(stf logs "$job" --json | python3 -c '
import json, re, sys
print([re.search(r", error ([0-9.e-]+) -> ", e["text"]).group(1) for e in json.load(sys.stdin) if e["event"] == "frame"][-1])')
check "stf status --json: error is the last frame's" "$last" \
  "$(stf status "$job" --json | python3 -c 'import json, sys; print("%.4g" % json.load(sys.stdin)["error"])')"
check "stf status: error= the same" "$last" \
  "$(stf status "$job" | sed -n 's/^error=//p' | python3 -c 'import sys; print("%.4g" % float(sys.stdin.read()))')"
# A cancelled job's log ends with cancelled.
job=$(stf submit --frames 1-40 --out "$tmp/f_%04d.png" "${SLOW[@]}" | sed 's/^job=//')
wait_for 10 sh -c "$BIN/stf logs $job --master $ep | grep -q ' started'"
stf cancel "$job" >/dev/null
check "cancelled job's log ends with cancelled" cancelled "$(stf logs "$job" | tail -1 | cut -d' ' -f2)"
stf logs 999 >/dev/null 2>&1
check "stf logs of an unknown job exits 6" 6 $?
stf logs >/dev/null 2>&1
check "stf logs without JOB exits 2" 2 $?

# --- the log survives a restart of the master; --follow goes on through it ------------------------
# The worker is stopped (SIGSTOP) once the follower has seen a frame, and continued only after
# the restart, so the job is certainly mid-way when the master goes, however fast frames render.
# A master that outlives the stopped worker's heartbeats (slow runs: sanitizers, a loaded machine)
# logs worker_lost, which is true and is left out of the sequences compared below.
w1=$(cat "$tmp/w1.pid")
job=$(stf submit --frames 1-20 --out "$tmp/g_%04d.png" "${SLOW[@]}" | sed 's/^job=//')
stf logs "$job" --follow >"$tmp/restart.out" 2>"$tmp/restart.err" &
follow_pid=$!
pids+=("$follow_pid")
wait_for 20 grep -q " frame 2 written" "$tmp/restart.out"
stf logs "$done_job" >"$tmp/done.before"
done_error=$(stf status "$done_job" --json | python3 -c 'import json, sys; print(repr(json.load(sys.stdin)["error"]))')
# The master goes right after the worker stops: 3 heartbeats (600 ms) of a stopped worker would
# log a worker_lost in the job's events (it did on a loaded machine).
kill -STOP "$w1"
kill -TERM "$master_pid"
wait_for 10 exited "$master_pid"
check "the master stops on SIGTERM mid-job" 0 $?
start_master
kill -CONT "$w1"
wait_for 60 exited "$follow_pid"
check "stf logs --follow ended once the job did, after the restart" 0 $?
wait "$follow_pid"
check "and exited 0" 0 $?
check "a finished job's log is the same after the restart" "" "$(stf logs "$done_job" | diff "$tmp/done.before" -)"
# Its latest frame's error is kept in the store (schema 6): the same number, not none.
check "a finished job's stf status error is the same after the restart" "$done_error" \
  "$(stf status "$done_job" --json | python3 -c 'import json, sys; print(repr(json.load(sys.stdin)["error"]))')"
check "the followed log: submitted, started, frames, resumed, frames, done; every frame once" \
  "submitted started frame resumed frame done $(seq -s ' ' 1 20)" \
  "$(cut -d' ' -f2 "$tmp/restart.out" | grep -vx worker_lost | uniq | tr '\n' ' ')$(sed -n 's/.* frame \([0-9]*\) written.*/\1/p' "$tmp/restart.out" | sort -n | tr '\n' ' ' | sed 's/ $//')"
check "and it is what stf logs prints now" "" "$(stf logs "$job" | diff "$tmp/restart.out" -)"

# --- and through a SIGKILL, with the master away longer than a reply may take -------------------
job=$(stf submit --frames 1-20 --out "$tmp/k_%04d.png" "${SLOW[@]}" | sed 's/^job=//')
"$BIN/stf" logs "$job" --follow --timeout 1 --master "$ep" >"$tmp/kill.out" 2>"$tmp/kill.err" &
follow_pid=$!
pids+=("$follow_pid")
wait_for 20 grep -q " frame 1 written" "$tmp/kill.out"
kill -STOP "$w1"
kill -9 "$master_pid"
wait "$master_pid" 2>/dev/null
# Restarted only once the follower found the master silent: a follower that gives up is gone.
wait_for 20 grep -q "no reply from .* asking again" "$tmp/kill.err"
check "logs --follow finds the killed master silent and asks again" 0 $?
exited "$follow_pid"
check "and is still running" 1 $?
start_master
kill -CONT "$w1"
wait_for 60 exited "$follow_pid"
wait "$follow_pid"
check "logs --follow exits 0 once the job ends after the restart" 0 $?
check "every frame once, every event once" "submitted started frame resumed frame done $(seq -s ' ' 1 20) 0" \
  "$(cut -d' ' -f2 "$tmp/kill.out" | grep -vx worker_lost | uniq | tr '\n' ' ')$(sed -n 's/.* frame \([0-9]*\) written.*/\1/p' "$tmp/kill.out" | sort -n | tr '\n' ' ')$(sort "$tmp/kill.out" | uniq -d | wc -l)"
check "and it is what stf logs prints now" "" "$(stf logs "$job" | diff "$tmp/kill.out" -)"

# --- no worker: no ETA, and the status says why --------------------------------------------------
job=$(stf submit --frames 1-400 --out "$tmp/h_%04d.png" "${SLOW[@]}" | sed 's/^job=//')
wait_for 20 sh -c "$BIN/stf logs $job --master $ep | grep -q ' frame 1 written'"
kill -9 "$(cat "$tmp/w1.pid")"
wait_for 10 sh -c "$BIN/stf status $job --master $ep | grep -qx 'eta=no workers'"
check "a running job with no worker connected: eta=no workers" 0 $?
check "and --json: eta null, no_workers true" "None True" \
  "$(stf status "$job" --json | python3 -c 'import json,sys; d=json.load(sys.stdin); print(d["eta"], d["no_workers"])')"
check "and the one-line status says so" "no workers" "$(stf status | awk -v j="$job" '$1 == j {print $6, $7}')"
"$BIN/stf-worker" --connect "$ep" --heartbeat-ms 200 --name w2 >"$tmp/w2.log" 2>&1 &
pids+=("$!")
wait_for 20 sh -c "$BIN/stf status $job --master $ep | grep -q '^eta=[0-9]'"
check "a worker joins: an ETA in seconds again" 0 $?
stf cancel "$job" >/dev/null

[ $fail = 0 ] && echo "e2e_progress_logs: all passed" || { echo "e2e_progress_logs: FAILED; logs:"; tail -n 20 "$tmp"/*.log; }
exit $fail
