#!/usr/bin/env bash
# docs-images.sh: regenerates docs/modes.png and docs/modes_crop.png: the default frame 48 at
# 640x480 in both transmittance modes side by side (left: analytic, the default; right: cylinder,
# the paper's eq. 3), and the same 160x120 patch of the plume from each, enlarged 4x by pixel
# replication so that single pixels stay visible; and docs/composite.png: the opaque frame 48 at
# 320x240 (left) next to its gas layer (image.passes = gas) laid over a plate, a checker made by
# oiiotool that stands for another renderer's frame (right).
# usage: scripts/docs-images.sh [SPP]   (default 16, the frame-time setting; needs bin/stf and oiiotool)
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

case ${1:-} in -h|--help) awk 'NR > 1 && !/^#/ {exit} NR > 1 {sub(/^# ?/, ""); print}' "$0"; exit 0 ;; esac
[ $# -le 1 ] || { echo "docs-images.sh: one argument at most, SPP (see --help)" >&2; exit 2; }
spp=${1:-16}
case "$spp" in ''|*[!0-9]*) echo "docs-images.sh: SPP must be a positive integer, got '$spp'" >&2; exit 2 ;; esac
[ -x bin/stf ] || { echo "docs-images.sh: bin/stf is missing; run make first" >&2; exit 1; }
command -v oiiotool >/dev/null || { echo "docs-images.sh: oiiotool is missing (make deps)" >&2; exit 1; }
tmp=$(mktemp -d "${TMPDIR:-/tmp}/stf-docs.XXXXXX")
trap 'rm -rf "$tmp"' EXIT

# The plume patch: 160x120 pixels from (260, 130), around the smoke above the teepee.
crop=160x120+260+130
for mode in analytic cylinder; do
    bin/stf render --frames 48 --set image.width=640 --set image.height=480 --set render.spp="$spp" \
        --set render.transmittance=$mode --out "$tmp/${mode}_%04d.png" --quiet
    oiiotool "$tmp/${mode}_0048.png" --cut "$crop" --resample 640x480 -o "$tmp/${mode}_crop.png"
done
mkdir -p docs
oiiotool "$tmp/analytic_0048.png" "$tmp/cylinder_0048.png" --mosaic 2x1 -o docs/modes.png
oiiotool "$tmp/analytic_crop.png" "$tmp/cylinder_crop.png" --mosaic 2x1 -o docs/modes_crop.png
echo "docs-images.sh: wrote docs/modes.png and docs/modes_crop.png (frame 48, 640x480, spp $spp;" \
    "left analytic, right cylinder; the crop is pixels $crop, 4x)"

# The gas layer over a plate: the layer's four channels renamed R G B A and composited with
# oiiotool's --over (premultiplied, as the layer is), beside the opaque frame.
bin/stf render --frames 48 --set image.width=320 --set image.height=240 --set render.spp="$spp" \
    --set image.passes=gas --set image.exr_half=0 --out "$tmp/layers_%04d.exr" --quiet
oiiotool --pattern checker:width=40:height=40:color1=0.16,0.2,0.12:color2=0.35,0.28,0.2 320x240 3 \
    --ch R,G,B,A=1.0 -o "$tmp/plate.exr"
oiiotool "$tmp/layers_0048.exr" --ch gas.R,gas.G,gas.B,gas.A --chnames R,G,B,A "$tmp/plate.exr" --over \
    --ch R,G,B --colorconvert linear sRGB -d uint8 -o "$tmp/over.png"
oiiotool "$tmp/layers_0048.exr" --ch R,G,B --colorconvert linear sRGB -d uint8 -o "$tmp/opaque.png"
oiiotool "$tmp/opaque.png" "$tmp/over.png" --mosaic 2x1 -o docs/composite.png
echo "docs-images.sh: wrote docs/composite.png (frame 48, 320x240, spp $spp; left the opaque frame," \
    "right its gas layer over a checker plate)"
