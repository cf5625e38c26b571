#!/usr/bin/env bash
# scripts/demo.sh: what `make demo` runs: renders the built-in default scene (the teepee smoke, its
# defaults: frames 1-48 at 320x240) on a local farm of a master and two workers
# (scripts/local-farm.sh), then makes previews with oiiotool.
#
# usage: scripts/demo.sh [--docs]
#   writes out/frame_0001.exr .. out/frame_0048.exr (linear EXR),
#          out/preview.png  (contact sheet: every 4th frame, 4x3, half size, sRGB),
#          out/preview.gif  (all frames animated, half size, when oiiotool can write GIF);
#   --docs also copies frame 48 as an sRGB PNG to docs/preview.png for the README.
# environment: WORKERS=N (default 2) is passed on to scripts/local-farm.sh.
set -euo pipefail

cd "$(dirname "${BASH_SOURCE[0]}")/.."
docs=0
case ${1:-} in
  '') ;;
  --docs) docs=1 ;;
  -h|--help) awk 'NR > 1 && !/^#/ {exit} NR > 1 {sub(/^# ?/, ""); print}' "$0"; exit 0 ;;
  *) echo "demo: unknown option '$1' (usage: scripts/demo.sh [--docs])" >&2; exit 2 ;;
esac
command -v oiiotool >/dev/null || { echo "demo: oiiotool not found (make deps installs openimageio-tools)" >&2; exit 1; }

first=1 last=48
t0=$(date +%s.%N)
mkdir -p out
scripts/local-farm.sh --frames "$first-$last" --out out/frame_%04d.exr
t1=$(date +%s.%N)


# Each preview is one oiiotool run over all its frames: starting oiiotool costs about 0.4 s
# (OpenImageIO's libraries), so a run per frame cost the demo more than its render. Each frame
# is loaded, cut to RGB and shrunk on oiiotool's stack; the sRGB conversion and the 8-bit output
# come once at the end.
frame() { printf "out/frame_%04d.exr" "$1"; }
small() {  # small FRAME...: oiiotool arguments loading each frame as half-size RGB
  local f
  for f in "$@"; do printf '%s\n' "$(frame "$f")" --ch R,G,B --resize 160x120; done
}
mapfile -t sheet < <(small $(seq "$first" 4 "$last"))
oiiotool "${sheet[@]}" --mosaic 4x3 --colorconvert linear sRGB -d uint8 -o out/preview.png

formats=$(oiiotool --help 2>/dev/null | sed -n 's/^Output formats supported: //p')
if [[ ", $formats," == *", gif,"* ]]; then
  mapfile -t anim < <(for f in $(seq "$first" "$last"); do
    small "$f"; printf '%s\n' --colorconvert linear sRGB; done)
  # GIF delays are in 1/100 s, so 12/1 fps becomes 8/100 s per frame (12.5 fps).
  oiiotool "${anim[@]}" --siappendall -d uint8 -a --attrib:type=rational FramesPerSecond 12/1 \
    -o out/preview.gif
  gif="out/preview.gif"
else
  gif="(none: this oiiotool cannot write GIF)"
fi

if [ $docs = 1 ]; then
  mkdir -p docs
  oiiotool "$(frame "$last")" --ch R,G,B --colorconvert linear sRGB -d uint8 -o docs/preview.png
fi
t2=$(date +%s.%N)

echo "demo: frames   out/frame_$(printf %04d $first).exr .. out/frame_$(printf %04d $last).exr"
echo "demo: preview  out/preview.png (contact sheet), $gif"
[ $docs = 1 ] && echo "demo: README   docs/preview.png ($(wc -c <docs/preview.png) bytes)"
awk -v a="$t0" -v b="$t1" -v c="$t2" \
  'BEGIN { printf "demo: %.1f s in all (farm render %.1f s, previews %.1f s)\n", c - a, b - a, c - b }'
