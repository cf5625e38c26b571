#!/usr/bin/env bash
# tests/e2e_delta.sh: FRAME_DELTA on a real farm. A one-thread worker gets a job's first frame
# whole and the next ones as deltas; it is killed (SIGKILL) mid-job and replaced by a new
# worker, which gets the frame it starts on whole (it holds nothing) and deltas after that; every
# frame is pixel-identical to bin/stf render's. Every wait is bounded and every process started
# here is killed on exit.
set -u
cd "$(dirname "$0")/.." || exit 1
BIN=$(pwd)/bin
. tests/lib_e2e.sh
watchdog e2e_delta 240
ep="ipc://$tmp/m.sock"
# 2,000 particles a second, history 5: about 8,000 points a frame, so the FRAME dominates.
S=(--set gas.rate=2000 --set gas.R=0.06 --set gas.rp=0.024 --set gas.k2=200 --set render.step=0.07
   --set image.width=64 --set image.height=48 --set render.spp=1 --set gas.history=5)
first=21 last=32
"$BIN/stf" render --frames "$first-$last" "${S[@]}" --threads 1 --out "$tmp/r_%04d.exr" \
  >"$tmp/render.log" 2>&1
check "stf render makes the reference frames" 0 $?

"$BIN/stf-master" --bind "$ep" --state :memory: --out-root "$tmp" --heartbeat-ms 200 \
  >"$tmp/m.log" 2>&1 &
pids+=("$!")
"$BIN/stf-worker" --connect "$ep" --threads 1 --heartbeat-ms 200 --name w1 >"$tmp/w1.log" 2>&1 &
w1=$!
pids+=("$w1")
wait_for 20 grep -q 'worker w1 joined' "$tmp/m.log"
check "w1 joins" 0 $?
"$BIN/stf" submit --master "$ep" --frames "$first-$last" "${S[@]}" --out "$tmp/f_%04d.exr" \
  --wait --timeout 5 >"$tmp/submit.out" 2>&1 &
sub=$!
pids+=("$sub")
# frame_line F: the master's log line of frame F written
frame_line() { grep -E "job 1 frame $1: .* bytes to workers" "$tmp/m.log"; }
wait_for 120 frame_line $((first + 3))
check "the job's first frames are written" 0 $?
kill -9 "$w1"
wait "$w1" 2>/dev/null
killed_after=$(grep -cE 'job 1 frame [0-9]+: .* bytes to workers' "$tmp/m.log")
"$BIN/stf-worker" --connect "$ep" --threads 1 --heartbeat-ms 200 --name w2 >"$tmp/w2.log" 2>&1 &
pids+=("$!")
wait_for 180 exited "$sub"
check "the job ends" 0 $?
wait "$sub"
check "and succeeds, on the replacement worker" 0 $?
grep -q 'worker w2 joined' "$tmp/m.log"
check "w2 joined" 0 $?

# sets LINES: "FRAMES DELTAS" summed over the master's frame lines (each counts what went out
# since the frame before was written).
sets() { sed -n 's/.*sets sent: \([0-9]*\) FRAME, \([0-9]*\) FRAME_DELTA.*/\1 \2/p' | awk '{f += $1; d += $2} END {print f + 0, d + 0}'; }
all=$(grep -E 'job 1 frame [0-9]+: .* bytes to workers' "$tmp/m.log")
read -r f_before d_before < <(echo "$all" | head -n "$killed_after" | sets)
read -r f_after d_after < <(echo "$all" | tail -n +"$((killed_after + 1))" | sets)
# Before the kill: one whole FRAME, then deltas to the worker that held the frame before.
check "before the kill: one whole FRAME" 1 "$f_before"
[ "$d_before" -ge 3 ]
check "and the next frames as deltas ($d_before)" 0 $?
# After it: the replacement holds nothing, so it gets a whole FRAME, then deltas again.
[ "$f_after" -ge 1 ] && [ "$f_after" -le 2 ] && [ "$d_after" -ge 4 ]
check "after it: $f_after whole FRAME(s) for the replacement, then $d_after deltas" 0 $?
# The bytes to workers of the whole job: under half of one whole FRAME a frame (about a third
# here; every frame whole would be over 1).
b_first=$(frame_line "$first" | sed -n 's/.* \([0-9]*\) bytes to workers.*/\1/p')
b_all=$(echo "$all" | sed -n 's/.* \([0-9]*\) bytes to workers.*/\1/p' | awk '{s += $1} END {print s + 0}')
n=$((last - first + 1))
[ -n "$b_first" ] && [ $((2 * b_all)) -lt $((n * b_first)) ]
check "the job sent $b_all bytes for $n frames, against $b_first for the first frame" 0 $?

same_frames "$tmp/f" "$tmp/r" "$first" "$last"
check "every frame equals stf render's, the killed worker's and the replacement's" 0 $?
grep -q 'not cached\|malformed' "$tmp/w1.log" "$tmp/w2.log"
check "no worker was sent a delta it could not decode" 1 $?
exit $fail
