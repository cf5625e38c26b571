#!/usr/bin/env bash
# tests/e2e_jobs.sh: jobs side by side (issue 23). With a long priority-0 job running on one
# worker, a priority-5 two-frame job submitted later finishes first while the long one still
# runs, and, in the master's own log, the first tile that goes out once its first frame is
# ready is its, with at most one tile result in between (the one that freed the credit).
# Every wait is bounded and every process started here is killed on exit.
set -u
cd "$(dirname "$0")/.." || exit 1
BIN=$(pwd)/bin
. tests/lib_e2e.sh
watchdog e2e_jobs 240
ep="ipc://$tmp/m.sock"
small=(--set image.width=64 --set image.height=48)
"$BIN/stf-master" --bind "$ep" --heartbeat-ms 200 --state "$tmp/m.db" --out-root "$tmp" -v \
  >"$tmp/m.log" 2>&1 &
pids+=("$!")
"$BIN/stf-worker" --connect "$ep" --heartbeat-ms 200 --threads 1 --name w1 >"$tmp/w.log" 2>&1 &
pids+=("$!")
stf() { "$BIN/stf" "$1" --master "$ep" "${@:2}"; }
state() { stf status "$1" 2>/dev/null | awk -F= '$1 == "state" {print $2}'; }
a=$(stf submit --frames 1-500 "${small[@]}" --set render.spp=32 --out "$tmp/a_%04d.exr" | sed 's/^job=//')
wait_for 60 test -e "$tmp/a_0002.exr"
check "the long job writes frames" 0 $?
b=$(stf submit --frames 1-2 --priority 5 "${small[@]}" --set render.spp=4 --out "$tmp/b_%04d.exr" | sed 's/^job=//')
stf wait "$b" --timeout 60 >/dev/null 2>&1
check "the priority-5 job ends done beside the long one" 0 $?
check "the long job is still running" running "$(state "$a")"
check "the long job has frames left" 1 "$([ ! -e "$tmp/a_0500.exr" ] && echo 1)"
# From the master's log: after "job B frame 1 ready", the first tile out is B's, and at most
# one tile came back before it.
order=$(awk -v b="$b" '
  $0 ~ "job " b " frame 1 ready" { on = 1; next }
  on && /tile back:/ { back++ }
  on && /tile out:/ { split($0, f, "tile out: job "); split(f[2], g, " "); print g[1], back + 0; exit }
' "$tmp/m.log")
check "the first tile out after its frame is ready is the priority job's" "$b" "${order% *}"
[ "${order#* }" -le 1 ] 2>/dev/null
check "with at most one tile back in between (${order#* })" 0 $?
stf cancel "$a" >/dev/null 2>&1
check "the long job is cancelled" cancelled "$(state "$a")"
[ "$fail" = 0 ] && echo "e2e_jobs: all passed"
exit "$fail"
