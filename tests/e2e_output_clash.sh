#!/usr/bin/env bash
# tests/e2e_output_clash.sh: two unended jobs never write the same file. A submit (and a submit
# --check) whose output pattern and frames meet those of a queued or running job is refused,
# exit 2 naming the frame and the job, and makes no job; disjoint frames of one pattern, a job
# --after the one it would clash with, or a clash with a job that ended are accepted. The refusal
# holds across a master SIGKILL and restart on its state file. A requeue, which brings an ended job
# back on its old pattern, meets the same check (stf requeue exit 2, the HTTP API 400), counting
# the frames the job never wrote and not those it wrote outside --frames. No worker joins until the
# last part, so nothing renders before it (the first job is running, waiting for one). Every wait
# is bounded; what it starts is killed on exit.
set -u
cd "$(dirname "$0")/.." || exit 1
BIN=$(pwd)/bin
for p in stf stf-master stf-worker; do
  [ -x "$BIN/$p" ] || { echo "e2e_output_clash: $BIN/$p not built"; exit 1; }
done
. tests/lib_e2e.sh
watchdog e2e_output_clash 180
root="$tmp/root"
mkdir -p "$root"
ep="ipc://$tmp/m.sock"
small=(--set image.width=16 --set image.height=12 --set render.spp=1)
master() {
  : >"$tmp/m.log"
  "$BIN/stf-master" --bind "$ep" --state "$tmp/m.db" --out-root "$root" --http 127.0.0.1:0 \
    >"$tmp/m.log" 2>&1 &
  master=$!
  pids+=("$master")
  wait_for 10 grep -q 'dashboard on http://' "$tmp/m.log" &&
    wait_for 10 "$BIN/stf" workers --master "$ep" --timeout 0.5
}
stf() { "$BIN/stf" "$1" --master "$ep" "${@:2}"; }
state() { stf status "$1" | sed -n 's/^state=//p'; }
post() {  # post PATH: the HTTP status of a POST to the master's API
  local port
  port=$(grep -o 'dashboard on http://[^ ]*' "$tmp/m.log" | sed 's|.*:\([0-9]*\)/$|\1|')
  curl -s -m 10 -o /dev/null -w '%{http_code}' -X POST -H 'X-STF-Request: 1' \
    "http://127.0.0.1:$port$1"
}
submit() { timeout 20 "$BIN/stf" submit --master "$ep" "${small[@]}" "$@"; }
master
check "the master answers" 0 $?

a=$(submit --frames 1-4 --out "$root/x_%04d.exr" | sed 's/^job=//')
check "job 1 is made" 1 "$a"
submit --frames 3-6 --out "$root/x_%04d.exr" >"$tmp/o" 2>"$tmp/e"
check "an overlapping submit of the same pattern: exit 2" 2 $?
check "the refusal names the frame and the job" \
  "stf: error: master refused the job: output $root/x_%04d.exr: frame 3 is also written by job 1 (running)" \
  "$(cat "$tmp/e")"
check "and prints no job" "" "$(cat "$tmp/o")"
submit --frames 4 --out "$root/x_%04d.exr" --check --json >"$tmp/o" 2>/dev/null
check "submit --check refuses it too: exit 2" 2 $?
python3 -m json.tool "$tmp/o" >/dev/null
check "with one valid JSON document" 0 $?
check "no job was made" 1 "$(stf status --json | python3 -c 'import json,sys; print(len(json.load(sys.stdin)))')"

b=$(submit --frames 5-8 --out "$root/x_%04d.exr" | sed 's/^job=//')
check "the same pattern on frames of its own is accepted" 2 "$b"
c=$(submit --frames 1-8x2 --out "$root/y_%04d.exr" | sed 's/^job=//')
d=$(submit --frames 2-8x2 --out "$root/y_%04d.exr" | sed 's/^job=//')
check "frame lists that do not meet are accepted" "3 4" "$c $d"
submit --frames 7 --out "$root/y_%04d.exr" >/dev/null 2>&1
check "a frame one of the lists holds is refused" 2 $?
e=$(submit --frames 1-4 --out "$root/x_%04d.exr" --after "$a" | sed 's/^job=//')
check "a job --after the one it would clash with is accepted" 5 "$e"

kill -9 "$master"; wait "$master" 2>/dev/null
master
check "the master restarted on its state file" 0 $?
submit --frames 2 --out "$root/x_%04d.exr" >/dev/null 2>"$tmp/e"
check "after a restart the clash is still refused" 2 $?
grep -q "frame 2 is also written by job 1 (running)" "$tmp/e"
check "naming job 1" 0 $?

stf cancel "$a" >/dev/null
check "job 1 cancelled" cancelled "$(stf status "$a" | sed -n 's/^state=//p')"
stf cancel "$e" >/dev/null 2>&1   # it failed with job 1 anyway; it ended
f=$(submit --frames 1-4 --out "$root/x_%04d.exr" | sed 's/^job=//')
check "once the other job ended the same frames are accepted" 6 "$f"

# stf requeue brings an ended job back to life on its old pattern: the same check as a submit.
stf requeue "$a" >"$tmp/o" 2>"$tmp/e"
check "requeue of the cancelled job 1 onto job 6's frames: exit 2" 2 $?
check "the refusal names the frame and the job" \
  "stf: error: cannot requeue job $a: output $root/x_%04d.exr: frame 1 is also written by job $f ($(state "$f"))" \
  "$(cat "$tmp/e")"
check "and prints nothing" "" "$(cat "$tmp/o")"
check "job 1 stays cancelled" cancelled "$(state "$a")"
check "POST /api/jobs/1/requeue is refused too: 400" 400 "$(post "/api/jobs/$a/requeue")"
check "POST /api/jobs/1/requeue?frames=2-3: 400" 400 "$(post "/api/jobs/$a/requeue?frames=2-3")"
check "job 1 is still cancelled" cancelled "$(state "$a")"
g=$(submit --frames 1-4 --out "$root/w_%04d.exr" | sed 's/^job=//')
stf cancel "$g" >/dev/null
h=$(submit --frames 3-4 --out "$root/w_%04d.exr" | sed 's/^job=//')
check "a job on the cancelled one's frames 3-4 is accepted" 8 "$h"
stf requeue "$g" --frames 1-3 >/dev/null 2>"$tmp/e"
check "requeue --frames 1-3 of the cancelled one is refused: frame 3 is the live job's" 2 $?
grep -q "frame 3 is also written by job $h" "$tmp/e"
check "naming frame 3 and the job" 0 $?
# An ended job renders only the frames asked, its unwritten rest leaving it: no clash.
check "requeue --frames 1 of it is accepted: its unwritten frames 2-4 leave it" "state=queued frames=1-1" \
  "$(stf requeue "$g" --frames 1 | tr '\n' ' ' | sed 's/ $//')"
k=$(submit --frames 1-2 --out "$root/v_%04d.exr" | sed 's/^job=//')
stf cancel "$k" >/dev/null
submit --frames 5 --out "$root/v_%04d.exr" >/dev/null
check "a requeue whose frames meet no live job's is accepted" "state=queued frames=1-2" \
  "$(stf requeue "$k" | tr '\n' ' ' | sed 's/ $//')"
kill -9 "$master"; wait "$master" 2>/dev/null
master
stf requeue "$a" >/dev/null 2>"$tmp/e"
check "after a restart the requeue is still refused" "2 1" "$? $(grep -c "frame 1 is also written by job $f" "$tmp/e")"
check "nothing was rendered (no worker)" 0 "$(find "$root" -name '*.exr' | wc -l)"

# Frames a job wrote and a requeue leaves out are not rendered again, so they clash with nothing.
# Job X is paused (no worker yet), so that L, --after X, stays queued on frame 2 of W's pattern.
x=$(submit --frames 1 --out "$root/hold_%04d.exr" | sed 's/^job=//')
stf pause "$x" >/dev/null
"$BIN/stf-worker" --connect "$ep" --threads 1 --name w1 >"$tmp/w.log" 2>&1 &
pids+=("$!")
w=$(submit --frames 1-2 --out "$root/u_%04d.exr" | sed 's/^job=//')
stf wait "$w" --timeout 60 >/dev/null 2>&1
check "job W renders its frames 1-2" "0 2" "$? $(find "$root" -name 'u_*.exr' | wc -l)"
l=$(submit --frames 2 --out "$root/u_%04d.exr" --after "$x" | sed 's/^job=//')
check "job L on W's frame 2 (--after the paused X) is queued" queued "$(state "$l")"
stf requeue "$w" >/dev/null 2>"$tmp/e"
check "requeue of all of W is refused: frame 2 is L's" "2 1" \
  "$? $(grep -c "frame 2 is also written by job $l (queued)" "$tmp/e")"
check "requeue of W's frame 1 is accepted: its frame 2 stays written" "state=queued frames=1-1" \
  "$(stf requeue "$w" --frames 1 | tr '\n' ' ' | sed 's/ $//')"
stf wait "$w" --timeout 60 >/dev/null 2>&1
check "W ends done again" 0 $?
stf logs "$w" >"$tmp/log"
check "its log: frame 1 written twice, frame 2 once" "2 1" \
  "$(grep -c ' frame 1 written ' "$tmp/log") $(grep -c ' frame 2 written ' "$tmp/log")"
exit $fail
