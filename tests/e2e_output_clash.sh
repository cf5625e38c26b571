#!/usr/bin/env bash
# tests/e2e_output_clash.sh: two unended jobs never write the same file. A submit (and a submit
# --check) whose output pattern and frames meet those of a queued or running job is refused,
# exit 2 naming the frame and the job, and makes no job; disjoint frames of one pattern, a job
# --after the one it would clash with, or a clash with a job that ended are accepted. The refusal
# holds across a master SIGKILL and restart on its state file. No worker joins, so nothing renders
# (the first job is running, waiting for one). Every wait is bounded; what it starts is killed on exit.
set -u
cd "$(dirname "$0")/.." || exit 1
BIN=$(pwd)/bin
for p in stf stf-master; do
  [ -x "$BIN/$p" ] || { echo "e2e_output_clash: $BIN/$p not built"; exit 1; }
done
. tests/lib_e2e.sh
watchdog e2e_output_clash 120
root="$tmp/root"
mkdir -p "$root"
ep="ipc://$tmp/m.sock"
small=(--set image.width=16 --set image.height=12 --set render.spp=1)
master() {
  "$BIN/stf-master" --bind "$ep" --state "$tmp/m.db" --out-root "$root" >>"$tmp/m.log" 2>&1 &
  master=$!
  pids+=("$master")
  wait_for 10 "$BIN/stf" workers --master "$ep" --timeout 0.5
}
stf() { "$BIN/stf" "$1" --master "$ep" "${@:2}"; }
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
check "nothing was rendered (no worker)" 0 "$(find "$root" -name '*.exr' | wc -l)"
exit $fail
