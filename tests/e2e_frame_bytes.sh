#!/usr/bin/env bash
# tests/e2e_frame_bytes.sh: a frame too large for this machine is refused, never allowed to abort
# a process. A 16384 x 16384 deep frame of 64 samples (about 842 GB) is refused by a real
# master's SUBMIT (exit 2, the keys and the byte count named, no job made) and by stf render
# (exit 2, nothing written); the master stays up and renders the next job. A frame under the
# ceiling that still cannot be allocated (a master and a stf render under ulimit -v) fails its
# job (exit 1 for stf render), and that master too serves the next job. Every wait is bounded;
# what it starts is killed on exit.
set -u
cd "$(dirname "$0")/.." || exit 1
BIN=$(pwd)/bin
for p in stf stf-master stf-worker; do
  [ -x "$BIN/$p" ] || { echo "e2e_frame_bytes: $BIN/$p not built"; exit 1; }
done
. tests/lib_e2e.sh
watchdog e2e_frame_bytes 120
root="$tmp/root"
mkdir -p "$root"
ep="ipc://$tmp/m.sock"
small=(--set image.width=16 --set image.height=12 --set render.spp=1)
huge=(--set image.width=16384 --set image.height=16384 --set image.deep=1 --set image.deep_samples=64)
master() {  # master EP STATE: starts one and waits until it answers
  "$BIN/stf-master" --bind "$1" --state "$2" --out-root "$root" >>"$tmp/m.log" 2>&1 &
  pids+=("$!")
  wait_for 10 "$BIN/stf" workers --master "$1" --timeout 0.5
}
state() { "$BIN/stf" status --master "$1" "$2" | sed -n 's/^state=//p'; }
done_or_failed() { case $(state "$1" "$2") in done|failed) return 0 ;; esac; return 1; }

master "$ep" "$tmp/m.db"
check "the master answers" 0 $?
m=${pids[-1]}
"$BIN/stf-worker" --connect "$ep" --threads 1 >"$tmp/w.log" 2>&1 &
pids+=("$!")

timeout 20 "$BIN/stf" submit --master "$ep" "${huge[@]}" --frames 1 --out "$root/h_%04d.exr" \
  >"$tmp/o" 2>"$tmp/e"
check "a 16384 x 16384 x 64-sample deep submit: exit 2" 2 $?
check "and prints no job" "" "$(cat "$tmp/o")"
grep -Eq "^stf: error: master refused the job: image.width 16384 x image.height 16384 with image.passes beauty and image.deep 1 \(image.deep_samples 64\) needs 841813590016 bytes a frame, more than the [0-9]+ allowed \(half this machine's memory\)$" "$tmp/e"
rc=$?
echo "     (it read: $(cat "$tmp/e"))"
check "the refusal names the keys and the bytes" 0 $rc
exited "$m"
check "the master is still running" 1 $?
check "no job was made" 0 "$("$BIN/stf" status --master "$ep" --json | python3 -c 'import json,sys; print(len(json.load(sys.stdin)))')"
job=$(timeout 20 "$BIN/stf" submit --master "$ep" "${small[@]}" --frames 1 --out "$root/s_%04d.exr" | sed 's/^job=//')
wait_for 60 done_or_failed "$ep" "$job"
check "the next job is rendered" done "$(state "$ep" "$job")"
check "to its file" 1 "$(find "$root" -name 's_0001.exr' | wc -l)"

"$BIN/stf" render "${huge[@]}" --frames 1 --out "$tmp/r/h_%04d.exr" >"$tmp/o" 2>"$tmp/e"
check "stf render of the same scene: exit 2" 2 $?
grep -q "^stf: error: image.width 16384 x image.height 16384 .* needs 841813590016 bytes a frame" "$tmp/e"
check "with the same message" 0 $?
check "and nothing written" 0 "$(find "$tmp" -name 'h_*' | wc -l)"

# Under the ceiling but more than the address space allows: an 8192 x 8192 frame (1 GiB of
# RGBA) under ulimit -v 900 MB. The sanitizers' shadow memory needs terabytes of address space,
# so a sanitized build skips this part.
case ${BUILD:-build/release} in
  *san-*) echo "skip the ulimit -v part under the sanitizers" ;;
  *)
    big=(--set image.width=8192 --set image.height=8192 --set render.spp=1)
    ep2="ipc://$tmp/m2.sock"
    (ulimit -v 900000
     exec "$BIN/stf-master" --bind "$ep2" --state "$tmp/m2.db" --out-root "$root") >>"$tmp/m.log" 2>&1 &
    pids+=("$!")
    wait_for 10 "$BIN/stf" workers --master "$ep2" --timeout 0.5
    check "a master under ulimit -v answers" 0 $?
    job=$(timeout 20 "$BIN/stf" submit --master "$ep2" "${big[@]}" --frames 1 --out "$root/b_%04d.exr" | sed 's/^job=//')
    wait_for 30 done_or_failed "$ep2" "$job"
    check "a frame that cannot be allocated fails its job" failed "$(state "$ep2" "$job")"
    check "with the reason" "message=cannot allocate a 8192 x 8192 frame buffer" \
      "$("$BIN/stf" status --master "$ep2" "$job" | grep '^message=')"
    job=$(timeout 20 "$BIN/stf" submit --master "$ep2" "${small[@]}" --frames 1 --out "$root/t_%04d.exr" | sed 's/^job=//')
    check "and that master takes the next job" 2 "$job"
    (ulimit -v 900000; exec "$BIN/stf" render "${big[@]}" --frames 1 --out "$tmp/r/b_%04d.exr") \
      >"$tmp/o" 2>"$tmp/e"
    check "stf render of a frame it cannot allocate: exit 1" 1 $?
    check "with the reason" "stf: error: frame 1: cannot allocate a 8192 x 8192 frame buffer" "$(cat "$tmp/e")"
    ;;
esac
exit $fail
