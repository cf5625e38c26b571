#!/usr/bin/env bash
# tests/e2e_composite.sh: the compositing outputs as files. image.passes writes the gas layer and
# Z under their layer.channel names (and Z in float in a half file), the transparent frame has
# coverage in A, image.deep writes a deep scanline file that oiiotool flattens to the flat frame,
# a farm (master + worker on ipc://) writes the same bits as one process, and a PNG with extra
# passes or deep is refused with exit 2, naming the key, before anything is rendered.
# Every wait is bounded; every process is killed on exit.
set -u
cd "$(dirname "$0")/.." || exit 1
BIN=$(pwd)/bin
for p in stf stf-master stf-worker; do
  [ -x "$BIN/$p" ] || { echo "e2e_composite: $BIN/$p not built"; exit 1; }
done
command -v iinfo >/dev/null || { echo "e2e_composite: iinfo (openimageio-tools) not installed"; exit 1; }
. tests/lib_e2e.sh
watchdog e2e_composite 120

SMALL=(--set image.width=64 --set image.height=48 --set render.spp=2)
LAYERS=(--set image.transparent=1 --set image.passes=beauty,gas,z)
render() { timeout 60 "$BIN/stf" render --quiet "${SMALL[@]}" "$@"; }

render --frames 40 --out "$tmp/l_%04d.exr" "${LAYERS[@]}"
check "stf render with gas and z exits 0" 0 $?
info=$(iinfo -v "$tmp/l_0040.exr")
check "the file has R G B A, Z and the gas layer, Z in float in a half file" \
  "R (half), G (half), B (half), A (half), Z (float), gas.R (half), gas.G (half), gas.B (half), gas.A (half)" \
  "$(echo "$info" | sed -n 's/^ *channel list: //p')"
stats=$(iinfo --stats "$tmp/l_0040.exr")
amin=$(echo "$stats" | sed -n 's/^ *Stats Min: //p' | awk '{print $1}')
check "transparent: the open sky has A = 0 (A is the first channel's min)" 0.000000 "$amin"
render --frames 40 --out "$tmp/b_%04d.exr"
check "the default writes only R G B A" "R, G, B, A" \
  "$(iinfo -v "$tmp/b_0040.exr" | sed -n 's/^ *channel list: //p')"

# oiiotool's --over: the transparent frame over the sky alone is the opaque frame (sky and gas
# only, so that every pixel is above the horizon).
OFF=(--set ground.enabled=0 --set teepee.enabled=0 --set sphere.enabled=0 --set image.exr_half=0)
render --frames 40 --out "$tmp/to_%04d.exr" "${OFF[@]}"
render --frames 40 --out "$tmp/tt_%04d.exr" "${OFF[@]}" --set image.transparent=1
render --frames 40 --out "$tmp/ts_%04d.exr" "${OFF[@]}" --set gas.rate=0
oiiotool "$tmp/tt_0040.exr" "$tmp/ts_0040.exr" --over -o "$tmp/tov_0040.exr"
check "oiiotool --over of the transparent frame and the sky" 0 $?
idiff -fail 2e-3 -failpercent 0 -warn 2e-3 "$tmp/tov_0040.exr" "$tmp/to_0040.exr" >"$tmp/over.idiff" 2>&1
check "gives the opaque frame, every value within 2e-3" 0 $?
idiff -fail 2e-3 -failpercent 0 -warn 2e-3 "$tmp/tt_0040.exr" "$tmp/to_0040.exr" >"$tmp/over2.idiff" 2>&1
check "which the transparent frame alone is not" 1 $(( $? != 0 ))

render --frames 40 --out "$tmp/p_%04d.png" --set image.passes=gas 2>"$tmp/png.err"
check "a PNG with the gas layer: exit 2" 2 $?
check "naming the key" 1 "$(grep -c 'image.passes beyond beauty need an .exr output' "$tmp/png.err")"
check "and nothing written" 0 "$(ls "$tmp"/p_*.png 2>/dev/null | wc -l)"
render --frames 40 --out "$tmp/q_%04d.exr" --set image.passes=beauty,smoke 2>"$tmp/bad.err"
check "an unknown layer: exit 2" 2 $?
check "naming it" 1 "$(grep -c "unknown layer 'smoke'" "$tmp/bad.err")"

# Deep: a deep scanline file whose flattening is the flat frame.
render --frames 40 --out "$tmp/flat_%04d.exr" --set image.exr_half=0
render --frames 40 --out "$tmp/other_%04d.exr" --set image.exr_half=0 --set render.seed=2
render --frames 40 --out "$tmp/deep_%04d.exr" --set image.deep=1
check "stf render with image.deep exits 0" 0 $?
check "it is a deep file" 1 "$(iinfo -v "$tmp/deep_0040.exr" | grep -c ' deep .* openexr')"
check "its channels: colour in half (image.exr_half), depths in float" \
  "R (half), G (half), B (half), A (half), Z (float), ZBack (float)" \
  "$(iinfo -v "$tmp/deep_0040.exr" | sed -n 's/^ *channel list: //p')"
oiiotool "$tmp/deep_0040.exr" --flatten -d float -o "$tmp/flatd_0040.exr"
check "oiiotool --flatten reads it" 0 $?
oiiotool "$tmp/flatd_0040.exr" --ch R,G,B,A -o "$tmp/flatd4_0040.exr"
# Every value within 1e-3 (stronger than an RMSE of 1e-3); idiff prints the RMS error.
idiff -fail 1e-3 -failpercent 0 -warn 1e-3 "$tmp/flatd4_0040.exr" "$tmp/flat_0040.exr" >"$tmp/deep.idiff" 2>&1
check "flattened, its R G B A are the flat frame's, every value within 1e-3" 0 $?
idiff -fail 1e-3 -failpercent 0 -warn 1e-3 "$tmp/flatd4_0040.exr" "$tmp/other_0040.exr" >"$tmp/deep2.idiff" 2>&1
check "the comparison tells the flat frame from another seed's" 1 $(( $? != 0 ))
render --frames 40 --out "$tmp/d_%04d.png" --set image.deep=1 2>"$tmp/dpng.err"
check "a deep PNG: exit 2" 2 $?
check "naming the key" 1 "$(grep -c 'image.deep = 1 needs an .exr output' "$tmp/dpng.err")"
render --frames 40 --out "$tmp/dz_%04d.exr" --set image.deep=1 --set image.passes=z 2>"$tmp/dz.err"
check "deep with a flat layer: exit 2" 2 $?

ep="ipc://$tmp/m.sock"
"$BIN/stf-master" --bind "$ep" --state "$tmp/state.db" --out-root "$tmp" --heartbeat-ms 200 >"$tmp/m.log" 2>&1 &
pids+=("$!")
stf() { timeout 30 "$BIN/stf" "$@" --master "$ep"; }
wait_for 5 stf status --timeout 0.5
check "master up" 0 $?
"$BIN/stf-worker" --connect "$ep" --heartbeat-ms 200 --name w1 --threads 2 >"$tmp/w1.log" 2>&1 &
pids+=("$!")
out=$(stf submit --frames 40 --out "$tmp/f_%04d.exr" "${SMALL[@]}" "${LAYERS[@]}" --wait --timeout 30)
check "farm job with layers completes" "state=done" "$(echo "$out" | tail -1)"
same_frames "$tmp/f" "$tmp/l" 40 40
check "farm: every channel is the one-process frame's, bit for bit" 0 $?
out=$(stf submit --frames 40 --out "$tmp/fd_%04d.exr" "${SMALL[@]}" --set image.deep=1 --wait --timeout 30)
check "farm deep job completes" "state=done" "$(echo "$out" | tail -1)"
oiiotool "$tmp/fd_0040.exr" --flatten -d float -o "$tmp/fdflat_0040.exr"
same_frames "$tmp/fdflat" "$tmp/flatd" 40 40
check "farm: the deep frame flattens to the one-process deep frame's bits" 0 $?

[ $fail = 0 ] && echo "e2e_composite: all passed" || { echo "e2e_composite: FAILED; logs:"; tail -n 20 "$tmp"/*.log; }
exit $fail
