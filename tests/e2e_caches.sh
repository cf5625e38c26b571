#!/usr/bin/env bash
# tests/e2e_caches.sh: caches as Blender and Houdini write them. One time step a file (stf
# particles --steps 1) rendered at gas.history = 5 is pixel-identical to the dynamics at history
# 5, in one process and on a farm (master + worker on ipc://); the same files as OpenVDB points
# (written by OpenVDB's own API in tests/vdb_write.cpp: Blosc or not, int32, int64 or no id)
# render exactly as the positions OpenVDB reads back, written as CSV, and within a measured
# tolerance of the original CSV; other layouts (P vec3d or through Houdini's codecs, several
# grids and an empty one, a non-uniform transform) read back within their closed-form bounds;
# bad VDB files (truncated, no point grid, a NaN position, not a VDB at all, a leaf whose
# offsets claim 4e9 points) are FILE: message and exit 2, and fail a farm job with that message;
# so is one id twice in one file (CSV, VDB) of a frame's history.
set -u
cd "$(dirname "$0")/.." || exit 1
BIN=$(pwd)/bin
BUILD=${BUILD:-build/release}
VW=$(pwd)/$BUILD/tests/vdb_write
for p in "$BIN/stf" "$BIN/stf-master" "$BIN/stf-worker" "$BIN/stf-vdb.so" "$VW"; do
  [ -e "$p" ] || { echo "e2e_caches: $p not built (make tests-build)"; exit 1; }
done
command -v idiff >/dev/null || { echo "e2e_caches: idiff (openimageio-tools) not installed"; exit 1; }
. tests/lib_e2e.sh
watchdog e2e_caches 240

SMALL=(--set image.width=80 --set image.height=60 --set render.spp=2 --set image.exr_half=0)
FILES=(--set gas.source=files --set gas.history=5)
render() { timeout 60 "$BIN/stf" render --quiet "${SMALL[@]}" "$@"; }
# rmse A B: RMSE and largest difference of RGB, printed as "RMSE MAX"
rmse() {
  /usr/bin/python3 -c '
import sys, numpy as np, OpenImageIO as oiio
def rd(p):
    i = oiio.ImageInput.open(p); a = np.asarray(i.read_image(format="float")); i.close(); return a[:, :, :3]
a, b = rd(sys.argv[1]), rd(sys.argv[2])
print("%.3g %.3g" % (float(np.sqrt(np.mean((a - b) ** 2))), float(np.max(np.abs(a - b)))))' "$1" "$2"
}

# --- a history from one step a file ---------------------------------------------------------------
render --frames 30-32 --out "$tmp/ref_%04d.exr" --set gas.history=5 >/dev/null
check "stf render of the dynamics at history 5 (the reference)" 0 $?
timeout 60 "$BIN/stf" particles --frames 26-32 --steps 1 --out "$tmp/p_%04d.csv" >/dev/null
check "stf particles --steps 1" 0 $?
check "--steps 1 writes one time step a file" 1 "$(tail -n +2 "$tmp/p_0032.csv" | cut -d, -f5 | sort -u | wc -l)"
render --frames 30-32 --out "$tmp/csv_%04d.exr" "${FILES[@]}" --set "gas.particles=$tmp/p_%04d.csv"
check "render from one-step files at history 5 exits 0" 0 $?
same_frames "$tmp/csv" "$tmp/ref" 30 32
check "one process: history 5 assembled from one-step files is pixel-identical to the dynamics'" 0 $?
render --frames 30 --out "$tmp/h1_%04d.exr" "${FILES[@]}" --set gas.history=1 --set "gas.particles=$tmp/p_%04d.csv"
same_frames "$tmp/h1" "$tmp/ref" 30 30
check "negative control: the same files at history 1 differ from the reference" 1 $?
# Files before frame 28 missing: frame 30's history is 30, 29, 28, as the dynamics' at history 3.
mkdir "$tmp/short"
for f in 28 29 30; do cp "$tmp/p_00$f.csv" "$tmp/short/"; done
render --frames 30 --out "$tmp/short3_%04d.exr" --set gas.history=3 >/dev/null
render --frames 30 --out "$tmp/short_%04d.exr" "${FILES[@]}" --set "gas.particles=$tmp/short/p_%04d.csv"
same_frames "$tmp/short" "$tmp/short3" 30 30
check "the history stops at the first missing earlier file (= dynamics at history 3)" 0 $?
# Without ids, and frame 29 a row short: each frame alone, and a warning says so.
tail -n +3 "$tmp/p_0029.csv" | cut -d, -f2-5 >"$tmp/noid_0029.csv"
tail -n +2 "$tmp/p_0030.csv" | cut -d, -f2-5 >"$tmp/noid_0030.csv"
render --frames 30 --out "$tmp/noid_%04d.exr" "${FILES[@]}" --set "gas.particles=$tmp/noid_%04d.csv" 2>"$tmp/noid.err"
check "files without ids render" 0 $?
grep -q "frame 30: no particle ids: its frames' counts differ, so it renders alone" "$tmp/noid.err"
check "with a warning that the history was not assembled" 0 $?
same_frames "$tmp/noid" "$tmp/h1" 30 30
check "as the frame alone (history 1)" 0 $?
# The way is decided per frame: a job whose frames go both ways says so at each change (frame
# 30 alone, 29 being a row short; 31 and 32 assembled), not once for the whole job.
for f in 29 30 31 32; do
  tail -n +2 "$tmp/p_00$f.csv" | head -n $([ $f = 29 ] && echo 99 || echo 100) | cut -d, -f2-5 >"$tmp/noidb_00$f.csv"
done
render --frames 30-32 --out "$tmp/noidb_%04d.exr" "${FILES[@]}" --set gas.history=2 \
  --set "gas.particles=$tmp/noidb_%04d.csv" 2>"$tmp/noidb.err"
check "a job without ids whose frames go both ways: a warning at each change" \
  "0 frame 30 alone, frame 31 assembled" \
  "$? $(sed -n 's/.*: frame \([0-9]*\): no particle ids: \(its frames. counts differ\|the history is assembled\).*/frame \1 \2/p' "$tmp/noidb.err" \
       | sed "s/its frames. counts differ/alone/; s/the history is assembled/assembled/" | paste -sd, | sed 's/,/, /g')"

# --- VDB points -------------------------------------------------------------------------------------
for f in 26 27 28 29 30 31 32; do
  "$VW" write "$tmp/p_00$f.csv" "$tmp/v_00$f.vdb" >/dev/null || { echo "FAIL vdb_write $f"; fail=1; }
  "$VW" write "$tmp/p_00$f.csv" "$tmp/u_00$f.vdb" --compress none --id int64 >/dev/null || { echo "FAIL vdb_write none $f"; fail=1; }
  "$VW" read "$tmp/v_00$f.vdb" "$tmp/r_00$f.csv" 0 || { echo "FAIL vdb_write read $f"; fail=1; }
done
render --frames 30-32 --out "$tmp/vdb_%04d.exr" "${FILES[@]}" --set "gas.particles=$tmp/v_%04d.vdb"
check "render from Blosc VDB points (P vec3s, int32 id) at history 5 exits 0" 0 $?
render --frames 30-32 --out "$tmp/rb_%04d.exr" "${FILES[@]}" --set "gas.particles=$tmp/r_%04d.csv"
same_frames "$tmp/vdb" "$tmp/rb" 30 32
check "the VDB frames equal the positions OpenVDB reads back, as CSV, pixel for pixel" 0 $?
render --frames 30-32 --out "$tmp/unc_%04d.exr" "${FILES[@]}" --set "gas.particles=$tmp/u_%04d.vdb"
same_frames "$tmp/unc" "$tmp/vdb" 30 32
check "uncompressed VDB with int64 ids: the same frames" 0 $?
for f in 30 31 32; do
  e=$(rmse "$tmp/csv_00$f.exr" "$tmp/vdb_00$f.exr")
  echo "     measured: frame $f, VDB against the original CSV: RMSE and largest difference $e"
  awk -v e="${e%% *}" 'BEGIN{exit !(e <= 1e-4)}'
  check "frame $f: VDB within RMSE 1e-4 of the original" 0 $?
done
cmp -s <(cut -d, -f2-4 "$tmp/r_0032.csv") <(cut -d, -f2-4 "$tmp/p_0032.csv")
check "negative control: VDB's positions are not the CSV's bits (relative to voxels)" 1 $?
"$VW" write "$tmp/p_0030.csv" "$tmp/n_0030.vdb" --id none >/dev/null
render --frames 30 --out "$tmp/nid_%04d.exr" "${FILES[@]}" --set gas.history=1 --set "gas.particles=$tmp/n_%04d.vdb"
check "VDB points without id render" 0 $?

# Other layouts (P as vec3d or through Houdini's codecs, int64 ids, several point grids and an
# empty one, a non-uniform rotated transform), as stf particles reads them back (what the
# renderer gets): the same ids, and each position within the layout's bound of the CSV's: float
# rounding (1e-6 of its size), plus the codec's step in the voxel (half floats 2^-12, fixed point
# 1/65535 or 1/255) times the grid's reach (vdb_write's: the voxel size, more when transformed).
layout() {  # layout NAME STEP [vdb_write options]
  local n=$1 q=$2 w
  shift 2
  w=$("$VW" write "$tmp/p_0030.csv" "$tmp/L${n}_0030.vdb" "$@")
  check "layout $n: vdb_write $*" 0 $?
  timeout 60 "$BIN/stf" particles --frames 30 --set gas.source=files --set gas.history=1 \
    --set "gas.particles=$tmp/L${n}_%04d.vdb" --out "$tmp/Lo${n}_%04d.csv" 2>"$tmp/L$n.err"
  check "layout $n: stf particles reads it" 0 $?
  r=$(/usr/bin/python3 -c '
import csv, sys
rd = lambda p: {int(r["id"]): [float(r[k]) for k in "xyz"] for r in csv.DictReader(open(p))}
a, b = rd(sys.argv[1]), rd(sys.argv[2])
if set(a) != set(b) or not a:
    print("ids differ: %d written, %d read" % (len(a), len(b))); sys.exit()
bound = lambda x: float(sys.argv[3]) * float(sys.argv[4]) + 1e-6 * (1 + abs(x))
worst = max(abs(p - q) / bound(p) for i in a for p, q in zip(a[i], b[i]))
print("%d points, worst %.3g of the bound" % (len(a), worst))' "$tmp/p_0030.csv" "$tmp/Lo${n}_0030.csv" "$q" "${w##* }")
  echo "     measured: layout $n ($w): $r"
  case $r in *" of the bound") awk -v e="${r#*worst }" 'BEGIN{exit !(e + 0 <= 1)}' ;; *) false ;; esac
  check "layout $n: every id, every position within its bound" 0 $?
}
layout vec3d 0 --p vec3d
layout trnc 0.000244140625 --p trnc
layout fxpt16 0.0000152590219 --p fxpt16 --id int64
layout fxpt8 0.00392156863 --p fxpt8
layout grids 0 --grids 3 --empty --compress none
layout affine 0 --xform affine --grids 2 --p vec3d --id int64
layout affine16 0.0000152590219 --xform affine --p fxpt16
# Negative control: fixed point at 8 bits is not within float rounding.
(fail=0; layout f8tight 0 --p fxpt8; exit $fail) >"$tmp/f8tight.out"
rc=$?
check "negative control: 8-bit positions miss the float bound ($(sed -n 's/.*: \([0-9]* points, worst .*\)/\1/p' "$tmp/f8tight.out"))" \
  "1 FAIL layout f8tight: every id, every position within its bound: expected 0, got 1" "$rc $(grep '^FAIL' "$tmp/f8tight.out")"
"$VW" write "$tmp/p_0030.csv" "$tmp/e_0030.vdb" --grids 0 --empty >/dev/null
timeout 60 "$BIN/stf" particles --frames 30 --set gas.source=files --set gas.history=1 \
  --set "gas.particles=$tmp/e_%04d.vdb" --out "$tmp/eo_%04d.csv"
check "a file whose one point grid is empty: no points, exit 0" "0 1" "$? $(wc -l <"$tmp/eo_0030.csv")"

# Bad files: exit 2, FILE: message, nothing written.
bad() {  # bad NAME EXPECTED_MESSAGE_REGEX: frame 30 from $tmp/NAME_0030.vdb
  render --frames 30 --out "$tmp/$1_%04d.exr" "${FILES[@]}" --set gas.history=1 \
    --set "gas.particles=$tmp/$1_%04d.vdb" 2>"$tmp/$1.err"
  check "$1: exit 2" 2 $?
  grep -qE "^stf: error: $tmp/$1_0030.vdb: $2" "$tmp/$1.err"
  check "$1: the message names the file: $(head -c 160 "$tmp/$1.err")" 0 $?
  check "$1: no frame written" 0 "$(ls "$tmp/$1"_*.exr 2>/dev/null | wc -l)"
}
head -c $(( $(stat -c %s "$tmp/v_0030.vdb") / 2 )) "$tmp/v_0030.vdb" >"$tmp/trunc_0030.vdb"
bad trunc "not a readable VDB file: "
head -c 100 "$tmp/v_0030.vdb" >"$tmp/stub_0030.vdb"
bad stub "not a readable VDB file: "
"$VW" float "$tmp/float_0030.vdb"
bad float "no point grid \(PointDataGrid\) in the file: it holds density \(float\)"
"$VW" write "$tmp/p_0030.csv" "$tmp/nan_0030.vdb" --nan 3 >/dev/null
bad nan "point [0-9]+ \(id [0-9]+\): the position \(nan, .*\) is not finite"
echo "id,x,y,z,t" >"$tmp/text_0030.vdb"
bad text "not a readable VDB file: "
# Crafted: the first leaf's offsets claim 4e9 points over arrays of a few (the old reader
# allocated for the claim first: an abort in xmalloc, or OpenVDB's assertion past the array).
"$VW" write "$tmp/p_0030.csv" "$tmp/claim_0030.vdb" --claim 4000000000 >/dev/null
bad claim "grid 'points': a leaf's point offsets \(4000000000 points\) do not match its attribute arrays: "
"$VW" write "$tmp/p_0030.csv" "$tmp/claimb_0030.vdb" --claim 3000 >/dev/null
bad claimb "grid 'points': a leaf's point offsets \(3000 points\) do not match its attribute arrays: "

# --- duplicate ids ----------------------------------------------------------------------------------
# Row 3 of frame 29's file given row 1's id: frame 30's history at 5 reads it, and refuses it.
mkdir "$tmp/dup"
for f in 26 27 28 30; do cp "$tmp/p_00$f.csv" "$tmp/dup/"; done
awk -F, -v OFS=, 'NR == 2 { id = $1 } NR == 4 { $1 = id } { print }' "$tmp/p_0029.csv" >"$tmp/dup/p_0029.csv"
dupid=$(sed -n 2p "$tmp/p_0029.csv" | cut -d, -f1)
render --frames 30 --out "$tmp/dup_%04d.exr" "${FILES[@]}" --set "gas.particles=$tmp/dup/p_%04d.csv" 2>"$tmp/dup.err"
check "a CSV with one id twice in the history: exit 2" 2 $?
check "named by its file, id and rows" "stf: error: $tmp/dup/p_0029.csv: duplicate particle id $dupid (rows 1 and 3)" \
  "$(cat "$tmp/dup.err")"
check "and no frame written" 0 "$(ls "$tmp"/dup_*.exr 2>/dev/null | wc -l)"
"$VW" write "$tmp/dup/p_0029.csv" "$tmp/vdup_0030.vdb" >/dev/null
bad vdup "duplicate particle id $dupid \(rows [0-9]+ and [0-9]+\)$"
# Without ids there is nothing to match, so nothing to check: the same rows, ids cut off, render.
cut -d, -f2-5 "$tmp/dup/p_0029.csv" >"$tmp/dupn_0030.csv"
render --frames 30 --out "$tmp/dupn_%04d.exr" "${FILES[@]}" --set gas.history=1 --set "gas.particles=$tmp/dupn_%04d.csv"
check "the same rows without ids render" 0 $?

# --- the farm ---------------------------------------------------------------------------------------
ep="ipc://$tmp/m.sock"
"$BIN/stf-master" --bind "$ep" --state "$tmp/state.db" --out-root "$tmp" --heartbeat-ms 200 >"$tmp/m.log" 2>&1 &
pids+=("$!")
stf() { timeout 60 "$BIN/stf" "$@" --master "$ep"; }
wait_for 5 stf status --timeout 0.5
check "master up" 0 $?
"$BIN/stf-worker" --connect "$ep" --heartbeat-ms 200 --name w1 >"$tmp/w1.log" 2>&1 &
pids+=("$!")
out=$(stf submit --frames 30-32 --out "$tmp/fcsv_%04d.exr" "${SMALL[@]}" "${FILES[@]}" \
      --set "gas.particles=$tmp/p_%04d.csv" --wait --timeout 60)
check "farm: a job from one-step CSV files at history 5 completes" "state=done" "$(echo "$out" | tail -1)"
same_frames "$tmp/fcsv" "$tmp/ref" 30 32
check "farm: its frames are pixel-identical to the dynamics' at history 5" 0 $?
out=$(stf submit --frames 30-32 --out "$tmp/fvdb_%04d.exr" "${SMALL[@]}" "${FILES[@]}" \
      --set "gas.particles=$tmp/v_%04d.vdb" --wait --timeout 60)
check "farm: a job from VDB points completes" "state=done" "$(echo "$out" | tail -1)"
same_frames "$tmp/fvdb" "$tmp/vdb" 30 32
check "farm: its frames equal the one-process VDB frames" 0 $?
out=$(stf submit --frames 30 --out "$tmp/ftrunc_%04d.exr" "${SMALL[@]}" "${FILES[@]}" \
      --set "gas.particles=$tmp/trunc_%04d.vdb" --wait --timeout 60 2>/dev/null)
check "farm: a truncated VDB fails the job (exit 3)" 3 $?
echo "$out" | grep -q "^message=$tmp/trunc_0030.vdb: not a readable VDB file: "
check "farm: with the file named in its message: $(echo "$out" | grep '^message=' | head -c 160)" 0 $?
out=$(stf submit --frames 30 --out "$tmp/fdup_%04d.exr" "${SMALL[@]}" "${FILES[@]}" \
      --set "gas.particles=$tmp/dup/p_%04d.csv" --wait --timeout 60 2>/dev/null)
check "farm: a duplicate id in the history fails the job (exit 3)" 3 $?
check "farm: with the same message" "message=$tmp/dup/p_0029.csv: duplicate particle id $dupid (rows 1 and 3)" \
  "$(echo "$out" | grep '^message=')"

[ $fail = 0 ] && echo "e2e_caches: all passed" || { echo "e2e_caches: FAILED; logs:"; tail -n 20 "$tmp"/*.log; }
exit $fail
