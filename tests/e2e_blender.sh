#!/usr/bin/env bash
# tests/e2e_blender.sh: Blender as a client. Debian's Blender builds a scene (tests/
# blender_scene.py: a particle system, an oblique rolled camera with sensor fit VERTICAL) and
# projects its particles with its own world_to_camera_view; scripts/blender/stf_export.py
# exports the .blend; stf renders the export's scene.ini with a small kernel, and each
# particle's blob must be centred within 1 pixel of Blender's projection (the largest error is
# printed). A camera 3% wider must miss (the negative control). The PLY export renders as the
# CSV one; a missing object is exit 1. Then the cameras of tests/blender_cameras.py (sensor fits
# AUTO, HORIZONTAL and VERTICAL on wide and tall images, a resolution percentage, a rotated
# parent, a camera that moved before the frames exported, one whose parent did, depth of field,
# a clip range short of the particles): each export's camera, through our projection, puts 27
# points within 0.5 px of Blender's world_to_camera_view (a 1% wider fov must miss), and the
# depth of field and the clip range are a warning each (none for the others), the blur the
# first gives within 5% of Cycles' render of an out-of-focus sphere; a moving,
# turning, mirrored, sheared, shifted or orthographic camera, an empty as the active camera, a
# cropped render border and an --out that cannot be made are exit 1 with their message. SKIP
# (77) without blender.
set -u
cd "$(dirname "$0")/.." || exit 1
BIN=$(pwd)/bin
BUILD=${BUILD:-build/release}
command -v blender >/dev/null || { echo "SKIP: e2e_blender: no blender on PATH (make deps installs Debian's)"; exit 77; }
[ -x "$BIN/stf" ] || { echo "e2e_blender: $BIN/stf not built"; exit 1; }
. tests/lib_e2e.sh
watchdog e2e_blender 280

F=6
blend() { timeout 120 blender -b "$@"; }
blend --factory-startup --python-exit-code 1 --python tests/blender_scene.py -- "$tmp/s.blend" "$tmp/proj.csv" $F >"$tmp/gen.log" 2>&1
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

# Cameras (tests/blender_cameras.py): each export's [camera], through our projection
# (geom_camera_project, by $BUILD/tests/cam_project), against Blender's world_to_camera_view of
# the same 27 points; and the cameras a pinhole cannot be, refused.
CP=$(pwd)/$BUILD/tests/cam_project
[ -x "$CP" ] || { echo "e2e_blender: $CP not built (make tests-build)"; exit 1; }
blend --factory-startup --python-exit-code 1 --python tests/blender_cameras.py -- "$tmp/cams" >"$tmp/cams.log" 2>&1
check "blender built the camera scenes" 0 $?
# worst NAME [SCENE.ini]: the largest distance in pixels between our projection of NAME's points
# and Blender's ("inf" if ours puts one behind the camera or fewer than 20 are in front)
worst() {
  awk '{print $1, $2, $3}' "$tmp/cams/$1.proj" | "$CP" "${2:-$tmp/c_$1/scene.ini}" | paste -d' ' "$tmp/cams/$1.proj" - |
    awk '$6 == "behind" {bad = 1} {dx = $4 - $6; dy = $5 - $7; e = sqrt(dx * dx + dy * dy); if (e > m) m = e}
         END {if (bad || NR < 20) print "inf"; else printf "%.4f\n", m}'
}
for c in auto_wide:1-2 auto_tall:1-2 horizontal_tall:1-2 vertical_wide:1-2 percent:1-2 rig:1-2 held:5-6 \
         parent_moving:5-6 dof:1 clipped:1; do
  name=${c%%:*}
  blend "$tmp/cams/$name.blend" --python scripts/blender/stf_export.py -- --out "$tmp/c_$name" --frames "${c#*:}" \
    >"$tmp/c_$name.log" 2>&1
  check "camera $name: stf_export exits 0" 0 $?
  e=$(worst "$name")
  echo "     measured: camera $name: largest distance from Blender's projection: $e px"
  awk -v e="$e" 'BEGIN{exit !(e < 0.5)}'
  check "camera $name: every point within 0.5 px of Blender's" 0 $?
done
# What a pinhole renders otherwise but at the same pixels: a warning each, exit 0 (above).
check "camera dof: a warning with Blender's blur" 1 "$(grep -c "^stf_export: warning: camera Cam has depth of field \
(f/1.4, focused at 3): Blender blurs the particles by up to [0-9.]* px, stf's pinhole renders them sharp at the same pixels$" \
  "$tmp/c_dof.log")"
check "camera clipped: a warning with the particles it hides" 1 "$(grep -c "^stf_export: warning: camera Cam clips its \
view to depths 0.1..5: 4 of the 4 particle positions in its view lie outside (0 nearer, 4 farther) and are hidden" "$tmp/c_clipped.log")"
check "no warning for the other cameras" "" "$(grep -l warning "$tmp"/c_{auto,horizontal,vertical,percent,rig,held,parent}*.log)"
# The warning's blur against Blender's own: Cycles renders a small emitting sphere out of focus
# around the one particle (tests/blender_dof.py); the blob's second moment about its centroid is
# a²/2 for a uniform disk of radius a, plus b²/2 for the sphere's own disk of radius b and 1/6
# for the pixels' box, so its diameter 2a is taken out of it and must be within 5% of the
# warning's figure.
blend --factory-startup --python-exit-code 1 --python tests/blender_dof.py -- "$tmp/dof" >"$tmp/dofgen.log" 2>&1
check "blender rendered the out-of-focus sphere with Cycles" 0 $?
blend "$tmp/dof.blend" --python scripts/blender/stf_export.py -- --out "$tmp/c_dofr" >"$tmp/c_dofr.log" 2>&1
check "its export exits 0" 0 $?
est=$(sed -n 's/^stf_export: warning: .* Blender blurs the particles by up to \([0-9.]*\) px.*/\1/p' "$tmp/c_dofr.log")
got=$(/usr/bin/python3 -c '
import sys, numpy as np, OpenImageIO as oiio
i = oiio.ImageInput.open(sys.argv[1]); a = np.asarray(i.read_image(format="float")); i.close()
w = a[:, :, :3].sum(axis=2)
ys, xs = np.mgrid[0:w.shape[0], 0:w.shape[1]] + 0.5
s = w.sum(); cx, cy = (w * xs).sum() / s, (w * ys).sum() / s
m2 = (w * ((xs - cx) ** 2 + (ys - cy) ** 2)).sum() / s
b = float(open(sys.argv[2]).read())
print("%.3f" % (2 * np.sqrt(2 * (m2 - b * b / 2 - 1 / 6))))' "$tmp/dof.exr" "$tmp/dof.txt")
echo "     measured: depth of field: the warning's blur ${est:-none} px, Cycles' render ${got:-none} px"
awk -v e="${est:-0}" -v g="${got:-0}" 'BEGIN{exit !(g > 0 && e > 0.95 * g && e < 1.05 * g)}'
check "the warning's blur is within 5% of Cycles' render" 0 $?
fov=$(sed -n 's/^fov = //p' "$tmp/c_auto_wide/scene.ini")
sed "s/^fov = .*/fov = $(awk -v f="$fov" 'BEGIN{print f * 1.01}')/" "$tmp/c_auto_wide/scene.ini" >"$tmp/wide1.ini"
e=$(worst auto_wide "$tmp/wide1.ini")
awk -v e="$e" 'BEGIN{exit !(e >= 0.5)}'
check "negative control: auto_wide with a 1% wider fov misses by $e px" 0 $?
refuse() {  # refuse NAME FRAMES MESSAGE: exit 1, the message, no scene.ini
  blend "$tmp/cams/$1.blend" --python scripts/blender/stf_export.py -- --out "$tmp/c_$1" --frames "$2" \
    >"$tmp/c_$1.log" 2>&1
  check "camera $1: exit 1" 1 $?
  grep -qF "stf_export: error: $3" "$tmp/c_$1.log"
  check "camera $1: $3..." 0 $?
  [ ! -e "$tmp/c_$1/scene.ini" ]
  check "camera $1: no scene.ini" 0 $?
}
refuse moving 1-4 "camera Cam moves or changes between frames 1 and 2 "
refuse mirrored 1 "camera Cam has a zero or negative scale"
refuse sheared 1 "camera Cam's transform is sheared"
refuse shifted 1 "camera Cam has a lens shift (0.1, 0)"
refuse ortho 1 "camera Cam is ORTHO: only perspective cameras are supported"
refuse empty 1 "the active camera Rig is not a camera but an object of type EMPTY"
refuse turning 1-4 "camera Cam moves or changes between frames 1 and 2 (view direction -0.7"
refuse border 1 "the render border is cropped (Crop to Render Region): Blender's image is a part of the 200x120 frame"
: >"$tmp/afile"
blend "$tmp/cams/held.blend" --python scripts/blender/stf_export.py -- --out "$tmp/afile/x" --frames 5 >"$tmp/nodir.log" 2>&1
check "an --out under a file: exit 1, not Blender's 0 after a traceback" 1 $?
check "with its message" "stf_export: error: $tmp/afile/x: Not a directory" "$(grep '^stf_export:' "$tmp/nodir.log")"

[ $fail = 0 ] && echo "e2e_blender: all passed" || { echo "e2e_blender: FAILED; logs:"; tail -n 5 "$tmp"/*.log; }
exit $fail
