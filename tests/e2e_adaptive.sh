#!/usr/bin/env bash
# tests/e2e_adaptive.sh: adaptive sampling (render.target_error) as files and log lines. stf
# render's frames carry stf:target_error and their own mean samples a pixel (stf:spp_mean, the
# log line's "S spp on average"), while stf:spp stays render.spp (what --skip-existing
# compares); a frame's line says "above its target" exactly when its stf:error is, as with an
# unreachable target under a render.max_spp that stops it; a frame whose first pass ends above
# its target takes a second that meets it; and a farm of two one-thread workers renders the
# same frames bit for bit, with the same error and samples, in other tiles. Every wait is bounded
# and every process started here is killed on exit.
set -u
cd "$(dirname "$0")/.." || exit 1
BIN=$(pwd)/bin
. tests/lib_e2e.sh
watchdog e2e_adaptive 240
S=(--set image.width=64 --set image.height=48 --set image.exr_half=0)
first=44 last=48 target=0.004
meta() { iinfo -v "$1" | awk -v k="$2" '$1 == k":" {print $2}'; }

"$BIN/stf" render --frames "$first-$last" "${S[@]}" --target-error $target --threads 1 \
  --out "$tmp/r_%04d.exr" >"$tmp/render.log" 2>&1
check "stf render renders adaptive frames" 0 $?
above=0 met=0
for f in $(seq $first $last); do
  x=$(printf "%s/r_%04d.exr" "$tmp" "$f")
  line=$(grep "^frame $f: " "$tmp/render.log")
  check "frame $f: stf:target_error is the target" $target "$(meta "$x" stf:target_error)"
  check "frame $f: stf:spp is render.spp" 8 "$(meta "$x" stf:spp)"
  spp=$(echo "$line" | sed -n 's/.* \([0-9.]*\) spp on average.*/\1/p')
  check "frame $f: stf:spp_mean is the line's mean samples ($spp)" "$spp" \
    "$(awk -v m="$(meta "$x" stf:spp_mean)" 'BEGIN {printf "%.1f", m}')"
  e=$(meta "$x" stf:error)
  if awk -v e="$e" -v t=$target 'BEGIN {exit !(e > t)}'; then want=1; above=$((above + 1))
  else want=0; met=$((met + 1)); fi
  check "frame $f: 'above its target' said exactly when stf:error $e is" $want \
    "$(echo "$line" | grep -c ', above its target')"
done
# Frame 12 of the default 320x240, to 0.001: its pilot (1/8 of the blocks) under-predicts the
# frame's error, and the first pass ends near 0.0016 although the plan aims at 0.85 of the
# target; a second pass, planned for a lower target, meets it. The frame's line counts the
# passes, and its job log on the farm has the pass.
"$BIN/stf" render --frames 12 --target-error 0.001 --set image.exr_half=0 --threads 1 --tile 40 \
  --out "$tmp/p_%04d.exr" >"$tmp/p.log" 2>&1
check "the default frame 12 renders to 0.001" 0 $?
e=$(meta "$tmp/p_0012.exr" stf:error)
awk -v e="$e" 'BEGIN {exit !(e > 0 && e <= 0.001)}'
check "it meets its target (stf:error $e)" 0 $?
check "its line says it took 2 passes, and not that it is above its target" "1 0" \
  "$(grep -c '^frame 12: .*, 2 passes)' "$tmp/p.log") $(grep -c 'above its target' "$tmp/p.log")"
echo "($met frames met the target, $above ended above it)"

# An unreachable target, with max_spp at the first round's 8: stopped there, and above it,
# after one pass.
"$BIN/stf" render --frames 48 "${S[@]}" --target-error 1e-9 --set render.max_spp=8 --threads 1 \
  --out "$tmp/u.exr" >"$tmp/u.log" 2>&1
check "an unreachable target renders" 0 $?
grep -q 'stopped at max_spp 8 for 3072 pixels, above its target' "$tmp/u.log"
check "and its line says it stopped at max_spp, above its target" 0 $?
check "in one pass: its plan was at the floor, and no later pass could do better" 0 \
  "$(grep -c 'passes' "$tmp/u.log")"

# The same job on a farm of two one-thread workers.
ep="ipc://$tmp/m.sock"
"$BIN/stf-master" --bind "$ep" --state :memory: --out-root "$tmp" --heartbeat-ms 200 \
  >"$tmp/m.log" 2>&1 &
pids+=("$!")
for w in w1 w2; do
  "$BIN/stf-worker" --connect "$ep" --threads 1 --heartbeat-ms 200 --name $w >"$tmp/$w.log" 2>&1 &
  pids+=("$!")
done
wait_for 20 grep -q 'worker w2 joined' "$tmp/m.log" && wait_for 20 grep -q 'worker w1 joined' "$tmp/m.log"
check "two workers join" 0 $?
timeout 200 "$BIN/stf" submit --master "$ep" --frames "$first-$last" "${S[@]}" --target-error $target \
  --out "$tmp/f_%04d.exr" --wait --timeout 5 >"$tmp/submit.out" 2>&1
check "the farm renders the adaptive job" 0 $?
same_frames "$tmp/r" "$tmp/f" $first $last
check "its frames are stf render's bit for bit" 0 $?
# Frame 12's two passes on the farm, in 64-pixel tiles (stf render's were 40): the same bits.
timeout 200 "$BIN/stf" submit --master "$ep" --frames 12 --target-error 0.001 --set image.exr_half=0 \
  --out "$tmp/q_%04d.exr" --wait --timeout 5 >"$tmp/submit2.out" 2>&1
check "the farm renders frame 12 to 0.001" 0 $?
same_frames "$tmp/p" "$tmp/q" 12 12
check "its two passes give stf render's frame bit for bit" 0 $?
check "the same stf:error" "$(meta "$tmp/p_0012.exr" stf:error)" "$(meta "$tmp/q_0012.exr" stf:error)"
job=$(sed -n 's/^job=\([0-9]*\).*/\1/p' "$tmp/submit2.out" | head -1)
timeout 20 "$BIN/stf" logs "$job" --master "$ep" >"$tmp/logs2.out" 2>&1
check "its job log has the second pass" 1 "$(grep -c 'frame_pass frame 12: error .* above its target 0.001: pass 2 plans for' "$tmp/logs2.out")"
for f in $(seq $first $last); do
  a=$(printf "%s/r_%04d.exr" "$tmp" "$f") b=$(printf "%s/f_%04d.exr" "$tmp" "$f")
  check "frame $f: the same stf:error and stf:spp_mean" "$(meta "$a" stf:error) $(meta "$a" stf:spp_mean)" \
    "$(meta "$b" stf:error) $(meta "$b" stf:spp_mean)"
done
[ $fail = 0 ] && echo "e2e_adaptive: all passed"
exit $fail
