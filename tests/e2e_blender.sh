#!/usr/bin/env bash
# tests/e2e_blender.sh: Blender as a client. Debian's Blender builds a scene (tests/
# blender_scene.py: a particle system, an oblique rolled camera with sensor fit VERTICAL) and
# projects its particles with its own world_to_camera_view; scripts/blender/stf_export.py
# exports the .blend; stf renders the export's scene.ini with a small kernel, and each
# particle's blob must be centred within 1 pixel of Blender's projection (the largest error is
# printed). A camera 3% wider must miss (the negative control). The PLY export renders as the
# CSV one; a missing object is exit 1. SKIP (77) without blender.
set -u
cd "$(dirname "$0")/.." || exit 1
BIN=$(pwd)/bin
command -v blender >/dev/null || { echo "SKIP: e2e_blender: no blender on PATH (make deps installs Debian's)"; exit 77; }
[ -x "$BIN/stf" ] || { echo "e2e_blender: $BIN/stf not built"; exit 1; }
. tests/lib_e2e.sh
watchdog e2e_blender 280

F=6
blend() { timeout 120 blender -b "$@"; }
blend --factory-startup --python tests/blender_scene.py -- "$tmp/s.blend" "$tmp/proj.csv" $F >"$tmp/gen.log" 2>&1
check "blender built the test scene and projected its particles" 0 $?
check "Blender's projection lists 8 particles" 9 "$(wc -l <"$tmp/proj.csv" 2>/dev/null || echo 0)"
blend "$tmp/s.blend" --python scripts/blender/stf_export.py -- --out "$tmp/x" --frames $F-$F >"$tmp/exp.log" 2>&1
check "stf_export.py exits 0" 0 $?
check "it wrote the frame's cache file and scene.ini" "particles_0006.csv scene.ini" "$(ls "$tmp/x" | tr '\n' ' ' | sed 's/ $//')"
blend "$tmp/s.blend" --python scripts/blender/stf_export.py -- --out "$tmp/p" --frames $F --format ply \
  --object Emitter >"$tmp/ply.log" 2>&1
check "--format ply --object Emitter exits 0" 0 $?
blend "$tmp/s.blend" --python scripts/blender/stf_export.py -- --out "$tmp/n" --object Nope >"$tmp/nope.log" 2>&1
check "--object of no object: exit 1" 1 $?
check "with its message" "stf_export: error: --object Nope: no such object" "$(grep '^stf_export:' "$tmp/nope.log")"

# A small kernel, one neighbour, a black sky: each particle is a small round blob.
R=(--frames $F --quiet --set gas.history=1 --set gas.k=1 --set gas.k2=200 --set gas.tau=50
   --set render.spp=16 --set sky.zenith=0,0,0 --set sky.horizon=0,0,0 --set image.exr_half=0)
timeout 60 "$BIN/stf" render "$tmp/x/scene.ini" "${R[@]}" --out "$tmp/csv_%04d.exr"
check "stf render of the exported scene.ini" 0 $?
timeout 60 "$BIN/stf" render "$tmp/x/scene.ini" "${R[@]}" --set "gas.particles=$tmp/p/particles_%04d.ply" --out "$tmp/ply_%04d.exr"
same_frames "$tmp/ply" "$tmp/csv" $F $F
check "the PLY export renders as the CSV one" 0 $?
fov=$(sed -n 's/^fov = //p' "$tmp/x/scene.ini")
timeout 60 "$BIN/stf" render "$tmp/x/scene.ini" "${R[@]}" --set "camera.fov=$(awk -v f="$fov" 'BEGIN{print f * 1.03}')" \
  --out "$tmp/wide_%04d.exr"
# err IMAGE: the largest distance in pixels between a blob's centroid (weights: the image's
# RGB, within 6 px of Blender's projection) and Blender's projection
err() {
  /usr/bin/python3 -c '
import csv, sys, numpy as np, OpenImageIO as oiio
i = oiio.ImageInput.open(sys.argv[1]); a = np.asarray(i.read_image(format="float")); i.close()
w = np.abs(a[:, :, :3]).sum(axis=2)
ys, xs = np.mgrid[0:w.shape[0], 0:w.shape[1]] + 0.5
worst = 0.0
for r in csv.DictReader(open(sys.argv[2])):
    px, py = float(r["px"]), float(r["py"])
    m = (xs - px) ** 2 + (ys - py) ** 2 <= 36
    s = w[m].sum()
    e = float("inf") if s <= 0 else float(np.hypot((w[m] * xs[m]).sum() / s - px, (w[m] * ys[m]).sum() / s - py))
    worst = max(worst, e)
print("%.3f" % worst)' "$1" "$tmp/proj.csv"
}
e=$(err "$tmp/csv_000$F.exr")
echo "     measured: largest distance from Blender's world_to_camera_view: $e px (8 particles)"
awk -v e="$e" 'BEGIN{exit !(e < 1)}'
check "every particle lands within 1 pixel of Blender's projection" 0 $?
e=$(err "$tmp/wide_000$F.exr")
awk -v e="$e" 'BEGIN{exit !(e >= 1)}'
check "negative control: a 3% wider fov misses by $e px" 0 $?

[ $fail = 0 ] && echo "e2e_blender: all passed" || { echo "e2e_blender: FAILED; logs:"; tail -n 5 "$tmp"/*.log; }
exit $fail
