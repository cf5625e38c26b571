#!/usr/bin/env bash
# tests/e2e_particles.sh: imported particles (gas.source = files). Frames dumped by stf particles
# as CSV and as PLY, read back and rendered, are pixel-identical to the dynamics' own frames, in
# one process and on a real farm (master + worker on ipc://); bad rows exit 2 in stf render with
# FILE:LINE: message and fail the farm's job with it; a file missing when its frame comes up fails
# the job with a message naming it. Every wait is bounded; every process is killed on exit.
set -u
cd "$(dirname "$0")/.." || exit 1
BIN=$(pwd)/bin
for p in stf stf-master stf-worker; do
  [ -x "$BIN/$p" ] || { echo "e2e_particles: $BIN/$p not built"; exit 1; }
done
command -v idiff >/dev/null || { echo "e2e_particles: idiff (openimageio-tools) not installed"; exit 1; }
. tests/lib_e2e.sh
watchdog e2e_particles 120

SMALL=(--set image.width=80 --set image.height=60 --set render.spp=2 --set image.exr_half=0)
FILES=(--set gas.source=files)
render() { timeout 60 "$BIN/stf" render --quiet "${SMALL[@]}" "$@"; }

# --- one process ---------------------------------------------------------------------------------
render --frames 30-32 --out "$tmp/ref_%04d.exr" >/dev/null
check "stf render of the dynamics (the reference)" 0 $?
for fmt in csv ply; do
  timeout 60 "$BIN/stf" particles --frames 30-32 --out "$tmp/p_%04d.$fmt" "${SMALL[@]}"
  check "stf particles wrote $fmt" 0 $?
  render --frames 30-32 --out "$tmp/$fmt-local_%04d.exr" "${FILES[@]}" --set "gas.particles=$tmp/p_%04d.$fmt"
  check "stf render from $fmt exits 0" 0 $?
  same_frames "$tmp/$fmt-local" "$tmp/ref" 30 32
  check "one process: frames from $fmt are pixel-identical to the dynamics' frames" 0 $?
done
# A relative pattern is relative to the working directory.
(cd "$tmp" && render --frames 31 --out "$tmp/rel_%04d.exr" "${FILES[@]}" --set gas.particles=p_%04d.csv)
same_frames "$tmp/rel" "$tmp/ref" 31 31
check "a relative gas.particles reads from the working directory" 0 $?
# Negative control: another frame's particles give another picture.
cp "$tmp/p_0030.csv" "$tmp/q_0031.csv"
render --frames 31 --out "$tmp/ctl_%04d.exr" "${FILES[@]}" --set "gas.particles=$tmp/q_%04d.csv"
same_frames "$tmp/ctl" "$tmp/ref" 31 31
check "the comparison tells frame 30's particles at frame 31 from the real ones" 1 $?

# Bad rows: exit 2, FILE:LINE: message, nothing written.
cp "$tmp/p_0031.csv" "$tmp/bad_0031.csv"
cp "$tmp/p_0030.csv" "$tmp/bad_0030.csv"
sed -i '7s/^\([0-9]*\),[^,]*,/\1,nan,/' "$tmp/bad_0031.csv"
render --frames 30-31 --out "$tmp/bad_%04d.exr" "${FILES[@]}" --set "gas.particles=$tmp/bad_%04d.csv" 2>"$tmp/bad.err"
check "a NaN row: stf render exits 2" 2 $?
check "and names the file and line" "stf: error: $tmp/bad_0031.csv:7: x is not a finite number ('nan')" "$(cat "$tmp/bad.err")"
check "and writes no frame, not even the good frame 30" 0 "$(ls "$tmp"/bad_*.exr 2>/dev/null | wc -l)"
cp "$tmp/p_0031.csv" "$tmp/cols_0031.csv"
sed -i '7s/^[^,]*,//' "$tmp/cols_0031.csv"
render --frames 31 --out "$tmp/cols_%04d.exr" "${FILES[@]}" --set "gas.particles=$tmp/cols_%04d.csv" 2>"$tmp/cols.err"
check "a short row: exit 2" 2 $?
check "and its message" "stf: error: $tmp/cols_0031.csv:7: 4 columns, expected 5 (id,x,y,z,t)" "$(cat "$tmp/cols.err")"
{ cat "$tmp/p_0030.csv"; tail -n +2 "$tmp/p_0031.csv"; } >"$tmp/order_0030.csv"
line=$(( $(wc -l <"$tmp/p_0030.csv") + 1 ))
render --frames 30 --out "$tmp/order_%04d.exr" "${FILES[@]}" --set "gas.particles=$tmp/order_%04d.csv" 2>"$tmp/order.err"
check "t out of order: exit 2" 2 $?
grep -q "^stf: error: $tmp/order_0030.csv:$line: t = .* after t = .*: points must be grouped by time, newest first" "$tmp/order.err"
check "and its message names line $line" 0 $?
# A file cut short mid-row: its missing last newline is said, as a hint on the error it leads
# to (here a time step too many), and as a warning when the cut row still parses (some writers
# leave the newline out, so that is not refused); a whole file says nothing.
cp "$tmp/p_0030.csv" "$tmp/cut_0030.csv"
truncate -s -3 "$tmp/cut_0030.csv"
rows=$(wc -l <"$tmp/p_0030.csv")
render --frames 30 --out "$tmp/cut_%04d.exr" "${FILES[@]}" --set "gas.particles=$tmp/cut_%04d.csv" 2>"$tmp/cut.err"
check "a file cut mid-row: exit 2, the error on its last row says so" "2 1" \
  "$? $(grep -c "^stf: error: $tmp/cut_0030.csv:$rows: .* (the last row has no newline: is the file cut short?)$" "$tmp/cut.err")"
head -c -1 "$tmp/p_0030.csv" >"$tmp/nonl_0030.csv"
render --frames 30 --out "$tmp/nonl_%04d.exr" "${FILES[@]}" --set "gas.particles=$tmp/nonl_%04d.csv" 2>"$tmp/nonl.err"
check "a file without its last newline renders, with a warning on that row" "0 1" \
  "$? $(grep -c "^stf: warning: $tmp/nonl_0030.csv:$rows: the last row has no newline: is the file cut short?" "$tmp/nonl.err")"
same_frames "$tmp/nonl" "$tmp/ref" 30 30
check "and its frame is the whole file's" 0 $?
check "a whole file has no such warning" 0 "$(cat "$tmp/bad.err" "$tmp/order.err" | grep -c 'no newline')"
render --frames 30-33 --out "$tmp/miss_%04d.exr" "${FILES[@]}" --set "gas.particles=$tmp/p_%04d.csv" 2>"$tmp/miss.err"
check "a missing frame file: stf render exits 2" 2 $?
check "and names it" "stf: error: $tmp/p_0033.csv: cannot open: No such file or directory" "$(cat "$tmp/miss.err")"
render --frames 31 --out "$tmp/nosrc_%04d.exr" --set "gas.particles=$tmp/p_%04d.csv" 2>"$tmp/nosrc.err"
check "gas.particles without gas.source=files: exit 2, not the dynamics rendered" 2 $?
grep -q "^stf: error: --set gas.particles: gas.particles is set but gas.source is dynamics, .*--set gas.source=files" "$tmp/nosrc.err"
check "and the message gives the fix" 0 $?
check "and nothing is written" 0 "$(find "$tmp" -name 'nosrc_*' | wc -l)"

# --- the farm -------------------------------------------------------------------------------------
ep="ipc://$tmp/m.sock"
"$BIN/stf-master" --bind "$ep" --state "$tmp/state.db" --out-root "$tmp" --heartbeat-ms 200 >"$tmp/m.log" 2>&1 &
pids+=("$!")
stf() { timeout 30 "$BIN/stf" "$@" --master "$ep"; }
wait_for 5 stf status --timeout 0.5
check "master up" 0 $?
"$BIN/stf-worker" --connect "$ep" --heartbeat-ms 200 --name w1 >"$tmp/w1.log" 2>&1 &
pids+=("$!")
for fmt in csv ply; do
  out=$(stf submit --frames 30-32 --out "$tmp/$fmt-farm_%04d.exr" "${SMALL[@]}" "${FILES[@]}" \
        --set "gas.particles=$tmp/p_%04d.$fmt" --wait --timeout 30)
  check "farm job from $fmt completes" "state=done" "$(echo "$out" | tail -1)"
  same_frames "$tmp/$fmt-farm" "$tmp/ref" 30 32
  check "farm: frames from $fmt are pixel-identical to the dynamics' frames" 0 $?
done
out=$(cd "$tmp" && stf submit --frames 31 --out "$tmp/relfarm_%04d.exr" "${SMALL[@]}" "${FILES[@]}" \
      --set gas.particles=p_%04d.ply --wait --timeout 30)
check "farm: a relative gas.particles is resolved where stf submit runs" "state=done" "$(echo "$out" | tail -1)"
out=$(stf submit --frames 30-31 --out "$tmp/badfarm_%04d.exr" "${SMALL[@]}" "${FILES[@]}" \
      --set "gas.particles=$tmp/bad_%04d.csv" --wait --timeout 30 2>"$tmp/badfarm.err")
check "farm: a bad row fails the job (exit 3)" 3 $?
check "farm: with the file and line as its message" \
  "message=$tmp/bad_0031.csv:7: x is not a finite number ('nan')" "$(echo "$out" | grep '^message=')"
check "farm: the good frame before it was written" 1 "$(ls "$tmp"/badfarm_*.exr 2>/dev/null | wc -l)"
out=$(stf submit --frames 32-33 --out "$tmp/missfarm_%04d.exr" "${SMALL[@]}" "${FILES[@]}" \
      --set "gas.particles=$tmp/p_%04d.csv" --wait --timeout 30 2>/dev/null)
check "farm: a file missing when its frame comes up fails the job (exit 3)" 3 $?
check "farm: naming the file" "message=$tmp/p_0033.csv: cannot open: No such file or directory" \
  "$(echo "$out" | grep '^message=')"
# submit --check asks the master, which looks at every frame's file before any job is made
stf submit --check --frames 30-33 --out "$tmp/chk_%04d.exr" "${SMALL[@]}" "${FILES[@]}" \
  --set "gas.particles=$tmp/p_%04d.csv" >"$tmp/chk.out" 2>"$tmp/chk.err"
check "submit --check with frame 33's file missing: exit 2, no check=ok" "2 0" "$? $(grep -c check=ok "$tmp/chk.out")"
check "submit --check: the master names the file" \
  "stf: error: master refused the job: $tmp/p_0033.csv: cannot open: No such file or directory" "$(cat "$tmp/chk.err")"
stf submit --check --frames 30-32 --out "$tmp/chk_%04d.exr" "${SMALL[@]}" "${FILES[@]}" \
  --set "gas.particles=$tmp/p_%04d.csv" >"$tmp/chk.out" 2>&1
check "submit --check with every file there: exit 0, the master's check too" "0 1" \
  "$? $(grep -c '^master_check=ok$' "$tmp/chk.out")"
mkdir -p "$tmp.outside"
stf submit --check --frames 30 --out "$tmp.outside/x_%04d.exr" "${SMALL[@]}" >"$tmp/chk.out" 2>"$tmp/chk.err"
check "submit --check outside the master's --out-root: exit 2" 2 $?
grep -q "^stf: error: master refused the job: .*outside the output root" "$tmp/chk.err"
check "submit --check: the master names its root" 0 $?
rmdir "$tmp.outside"
check "and no job was made by the checks" "$(stf status --long | grep -c '^id=')" \
  "$(stf status --long | awk -F= '$1 == "id" {n = $2} END {print n}')"

[ $fail = 0 ] && echo "e2e_particles: all passed" || { echo "e2e_particles: FAILED; logs:"; tail -n 20 "$tmp"/*.log; }
exit $fail
